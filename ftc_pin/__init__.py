"""ftc_pin: finite-time fault-tolerant backstepping control (FTBCESO) on Pinocchio dynamics.

The pieces most users need are re-exported here and imported on first use (PEP 562), so that
``import ftc_pin.exceptions`` or ``import ftc_pin._validation`` loads neither Pinocchio nor
numba; docs/architecture.md is the map of modules.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from ftc_pin.exceptions import *  # noqa: F401,F403
from ftc_pin.exceptions import FtcPinError

__version__ = "0.1.0"

#: public name → the module that defines it
_EXPORTS = {
    "BacksteppingController": "ftc_pin.control.backstepping",
    "BacksteppingGains": "ftc_pin.control.backstepping",
    "Controller": "ftc_pin.control.port",
    "ControlInput": "ftc_pin.control.port",
    "control_input": "ftc_pin.control.port",
    "DynamicsTerms": "ftc_pin.model.robot_model",
    "EndEffectorPath": "ftc_pin.control.ee_path",
    "Funnel": "ftc_pin.control.funnel",
    "GainSet": "ftc_pin.control.gains",
    "HoldReference": "ftc_pin.control.waypoints",
    "MujocoOptions": "ftc_pin.plant.mujoco_plant",
    "MujocoPlant": "ftc_pin.plant.mujoco_plant",
    "ObserverGains": "ftc_pin.control.observer",
    "ControllerStepper": "ftc_pin.sim.stepper",
    "DesiredState": "ftc_pin.sim.stepper",
    "PickAndPlace": "ftc_pin.presets.tasks",
    "pick_and_place": "ftc_pin.presets.tasks",
    "Campaign": "ftc_pin.campaign.campaign",
    "run_campaign": "ftc_pin.campaign.run",
    "register_controller": "ftc_pin.control.registry",
    "register_law": "ftc_pin.control.registry",
    "register_kernel": "ftc_pin.control.port",
    "build_controller": "ftc_pin.control.registry",
    "PAPER_GAINS": "ftc_pin.presets.paper",
    "RecordedReference": "ftc_pin.control.recorded",
    "Recovery": "ftc_pin.control.recovery",
    "RobotModel": "ftc_pin.model.robot_model",
    "Scenario": "ftc_pin.sim.scenario",
    "SimResult": "ftc_pin.sim.result",
    "SinusoidReference": "ftc_pin.control.reference",
    "TwoLinkParameters": "ftc_pin.model.two_link",
    "TwoLinkPointMass": "ftc_pin.model.two_link",
    "controller_names": "ftc_pin.control.registry",
    "example_robot_names": "ftc_pin.model.robot_model",
    "paper_scenario": "ftc_pin.sim.scenario",
    "run_metrics": "ftc_pin.sim.metrics",
    "simulate": "ftc_pin.sim.simulator",
    "two_link_urdf": "ftc_pin.resources",
    "urdf_dir": "ftc_pin.resources",
    "WaypointReference": "ftc_pin.control.waypoints",
}

__all__ = ["FtcPinError", *sorted(_EXPORTS)]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'ftc_pin' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value          # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


if TYPE_CHECKING:   # for type checkers and IDEs: the same names, eagerly
    from ftc_pin.campaign.campaign import Campaign  # noqa: F401
    from ftc_pin.campaign.run import run_campaign  # noqa: F401
    from ftc_pin.control.backstepping import BacksteppingController, BacksteppingGains  # noqa: F401
    from ftc_pin.control.ee_path import EndEffectorPath  # noqa: F401
    from ftc_pin.control.funnel import Funnel  # noqa: F401
    from ftc_pin.control.gains import GainSet  # noqa: F401
    from ftc_pin.control.observer import ObserverGains  # noqa: F401
    from ftc_pin.control.port import (  # noqa: F401
        ControlInput,
        Controller,
        control_input,
        register_kernel,
    )
    from ftc_pin.control.recorded import RecordedReference  # noqa: F401
    from ftc_pin.control.recovery import Recovery  # noqa: F401
    from ftc_pin.control.reference import SinusoidReference  # noqa: F401
    from ftc_pin.control.registry import (  # noqa: F401
        build_controller,
        controller_names,
        register_controller,
        register_law,
    )
    from ftc_pin.control.waypoints import HoldReference, WaypointReference  # noqa: F401
    from ftc_pin.model.robot_model import DynamicsTerms, RobotModel, example_robot_names  # noqa: F401
    from ftc_pin.model.two_link import TwoLinkParameters, TwoLinkPointMass  # noqa: F401
    from ftc_pin.plant.mujoco_plant import MujocoOptions, MujocoPlant  # noqa: F401
    from ftc_pin.presets.paper import PAPER_GAINS  # noqa: F401
    from ftc_pin.presets.tasks import PickAndPlace, pick_and_place  # noqa: F401
    from ftc_pin.resources import two_link_urdf, urdf_dir  # noqa: F401
    from ftc_pin.sim.metrics import run_metrics  # noqa: F401
    from ftc_pin.sim.result import SimResult  # noqa: F401
    from ftc_pin.sim.scenario import Scenario, paper_scenario  # noqa: F401
    from ftc_pin.sim.simulator import simulate  # noqa: F401
    from ftc_pin.sim.stepper import ControllerStepper, DesiredState  # noqa: F401
