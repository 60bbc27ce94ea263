"""ftc_pin: finite-time fault-tolerant backstepping control on Pinocchio dynamics."""

from .exceptions import *  # noqa: F401,F403
from .exceptions import FtcPinError
from .resources import two_link_urdf, urdf_dir
from .robot_model import DynamicsTerms, RobotModel, example_robot_names
from .two_link import TwoLinkParameters, TwoLinkPointMass

__version__ = "0.1.0"

__all__ = [
    "DynamicsTerms",
    "FtcPinError",
    "RobotModel",
    "TwoLinkParameters",
    "TwoLinkPointMass",
    "example_robot_names",
    "two_link_urdf",
    "urdf_dir",
]
