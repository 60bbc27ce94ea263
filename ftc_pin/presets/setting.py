"""An arm's default setting by name: the robot, its scenario and its gains, as every tool uses them.

``"paper"`` is the paper's 2-link arm with the paper's scenario (Section IV) and
:data:`~ftc_pin.presets.paper.PAPER_GAINS`; any other name is loaded with the intake rules
(:func:`~ftc_pin.model.intake.load_arm`, an example-robot-data name) with
:func:`~ftc_pin.presets.arms.default_scenario` and :func:`~ftc_pin.presets.arms.default_gains`
— what ``ftc-pin simulate --paper`` / ``--robot NAME`` runs with no other flag.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from ftc_pin.control.gains import GainSet
from ftc_pin.sim.scenario import Scenario


class ArmSetting(NamedTuple):
    """An arm's default setting (:func:`arm_setting`)."""

    robot: Any
    scenario: Scenario
    gains: GainSet


def arm_setting(name: str, *, duration: float = 30.0) -> ArmSetting:
    """The default setting of the arm ``name`` ("paper" or an example-robot-data name).

    Args:
        name: "paper", or an example-robot-data name (the intake's rules apply).
        duration: the scenario's length [s].
    """
    from ftc_pin.model.intake import load_arm
    from ftc_pin.presets.arms import default_gains, default_scenario
    from ftc_pin.presets.paper import PAPER_GAINS, paper_robot
    from ftc_pin.sim.scenario import paper_scenario

    if name == "paper":
        return ArmSetting(paper_robot(), paper_scenario(duration=duration), PAPER_GAINS)
    robot = load_arm(robot=name)
    scenario = default_scenario(robot, duration=duration)
    return ArmSetting(robot, scenario, default_gains(robot, scenario))
