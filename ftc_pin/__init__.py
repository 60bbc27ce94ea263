"""ftc_pin: finite-time fault-tolerant backstepping control (FTBCESO) on Pinocchio dynamics.

The pieces most users need are re-exported here; see the README for the map of modules.
"""

from .exceptions import *  # noqa: F401,F403
from .exceptions import FtcPinError
from .resources import two_link_urdf, urdf_dir
from .robot_model import DynamicsTerms, RobotModel, example_robot_names
from .two_link import TwoLinkParameters, TwoLinkPointMass
from .funnel import Funnel
from .controllers import BacksteppingController, BacksteppingGains, GainSet
from .scenario import Scenario, paper_scenario
from .simulator import simulate
from .result import SimResult
from .metrics import run_metrics

__version__ = "0.1.0"

__all__ = [
    "BacksteppingController",
    "BacksteppingGains",
    "DynamicsTerms",
    "FtcPinError",
    "Funnel",
    "GainSet",
    "RobotModel",
    "Scenario",
    "SimResult",
    "TwoLinkParameters",
    "TwoLinkPointMass",
    "example_robot_names",
    "paper_scenario",
    "run_metrics",
    "simulate",
    "two_link_urdf",
    "urdf_dir",
]
