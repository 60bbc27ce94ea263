"""Closed-loop runs on the MuJoCo plant (issue 25): the gap to the Pinocchio plant, recorded."""

from __future__ import annotations

import numpy as np
import pytest

import ftc_pin
from ftc_pin.model.intake import load_arm
from ftc_pin.plant.mujoco_plant import MujocoOptions, MujocoPlant
from ftc_pin.presets.arms import default_gains, default_scenario

pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def ur5_runs():
    robot = load_arm(None, "ur5")
    scenario = default_scenario(robot, duration=2.0)
    gains = default_gains(robot, scenario)
    reference = ftc_pin.simulate(gains.controller("ftbceso", robot), scenario)
    runs = {}
    for integrator in ("implicitfast", "rk4"):
        plant = MujocoPlant.from_robot(robot, MujocoOptions(integrator=integrator))
        runs[integrator] = ftc_pin.simulate(gains.controller("ftbceso", robot), scenario,
                                            plant=plant)
    return robot, reference, runs


def _rms(a, b):
    return float(np.sqrt(np.mean((a.q - b.q) ** 2)))


def test_ur5_ftbceso_gap_with_parity_settings_is_below_a_milliradian(ur5_runs):
    """MuJoCo's own integrators on the same URDF: the joint gap stays < 1e-3 rad RMS, and is not 0.

    implicitfast is first order in dt (the torque is held over the step, friction at the step's
    start); rk4 with held torques is closer. Neither is the Pinocchio plant's scheme, so neither
    gap can be zero.
    """
    _, reference, runs = ur5_runs
    gap_implicit, gap_rk4 = _rms(runs["implicitfast"], reference), _rms(runs["rk4"], reference)
    assert 0 < gap_implicit < 1e-3, gap_implicit
    assert 0 < gap_rk4 < gap_implicit, (gap_rk4, gap_implicit)


def test_the_result_records_which_plant_ran(ur5_runs):
    _, reference, runs = ur5_runs
    assert reference.metadata["plant"] == {"engine": "pinocchio"}
    settings = runs["implicitfast"].metadata["plant"]
    assert settings["engine"] == "mujoco" and settings["integrator"] == "implicitfast"


def test_armature_the_controller_does_not_know_widens_the_gap():
    """0.1 kg·m² of rotor inertia on every joint of the plant only: a larger gap than parity's."""
    robot = ftc_pin.RobotModel.from_urdf(ftc_pin.two_link_urdf(), load_visuals=False)
    scenario = ftc_pin.paper_scenario(duration=1.0)
    ref = ftc_pin.simulate(ftc_pin.PAPER_GAINS.controller("ftbceso", robot), scenario)
    gaps = []
    for armature in (0.0, 0.1):
        plant = MujocoPlant.from_robot(robot, MujocoOptions(armature=armature))
        run = ftc_pin.simulate(ftc_pin.PAPER_GAINS.controller("ftbceso", robot), scenario,
                               plant=plant)
        gaps.append(_rms(run, ref))
    assert gaps[1] > 10 * gaps[0], gaps


@pytest.mark.parity
@pytest.mark.parametrize("integrator", ["implicitfast", "scenario"])
def test_the_compiled_engine_drives_mujoco_bit_for_bit_as_the_python_one(integrator):
    """numba calls libmujoco (mj_forward, mj_step, mj_jac) on the plant's own MjData: the same
    trajectory as the Python engine's calls through the bindings, on an arm with continuous
    joints (Kinova: q as (cos, sin) in Pinocchio, an angle in MuJoCo)."""
    robot = load_arm(None, "kinova")
    scenario = default_scenario(robot, duration=0.3)
    gains = default_gains(robot, scenario)
    plant = MujocoPlant.from_robot(robot, MujocoOptions(integrator=integrator))
    runs = [ftc_pin.simulate(gains.controller("ftbceso", robot), scenario, plant=plant,
                             engine=engine) for engine in ("compiled", "python")]
    for key in ("q", "v", "u", "tau", "x_hat"):
        assert np.array_equal(getattr(runs[0], key), getattr(runs[1], key)), key


def test_a_campaign_runs_on_the_mujoco_plant_and_says_so(tmp_path):
    """--plant mujoco in a campaign: every run on MuJoCo, recorded in the campaign's identity."""
    from ftc_pin.campaign import Campaign, read_table
    from ftc_pin.campaign.run import run_campaign
    from ftc_pin.campaign.source import RobotSource

    scenario = ftc_pin.paper_scenario(duration=0.5, metrics_window=(0.1, 0.5))
    kw = dict(scenario=scenario, controllers=("ftbceso",), runs=2, seed=1)
    on_mujoco = Campaign.create(RobotSource("paper"), mujoco=MujocoOptions(), **kw)
    on_pinocchio = Campaign.create(RobotSource("paper"), **kw)
    assert on_mujoco.describe()["plant"]["engine"] == "mujoco"
    assert on_mujoco.fingerprint() != on_pinocchio.fingerprint()
    rows = read_table(run_campaign(on_mujoco, tmp_path / "mj", plots=False).table)
    ref = read_table(run_campaign(on_pinocchio, tmp_path / "pin", plots=False).table)
    assert [r["status"] for r in rows] == ["ok", "ok"]
    # the same samples on another engine: close, not identical (implicitfast is first order)
    for a, b in zip(rows, ref):
        assert a["ise"] != b["ise"]
        assert abs(a["ise"] - b["ise"]) < 0.2 * b["ise"] + 1e-9


def test_metrics_json_names_the_plant_and_its_options(tmp_path):
    """`simulate --plant mujoco ...`: metrics.json says "mujoco" and every option; else "pinocchio"."""
    import json

    from ftc_pin.cli.app import main

    base = ["simulate", "--urdf", str(ftc_pin.two_link_urdf()), "--duration", "0.05",
            "--controller", "bc", "--engine", "python", "-q"]
    assert main([*base, "--plant", "mujoco", "--mujoco-integrator", "rk4", "--armature", "0.1",
                 "--joint-damping", "0.2", "--enforce-ranges", "--out", str(tmp_path / "mj")]) == 0
    assert main([*base, "--out", str(tmp_path / "pin")]) == 0
    on_mujoco = json.loads((tmp_path / "mj" / "metrics.json").read_text())
    on_pinocchio = json.loads((tmp_path / "pin" / "metrics.json").read_text())
    assert on_mujoco["plant"] == "mujoco" and on_pinocchio["plant"] == "pinocchio"
    settings = on_mujoco["plant_settings"]
    assert (settings["integrator"], settings["armature"], settings["damping"],
            settings["enforce_ranges"], settings["timestep"]) == ("rk4", 0.1, 0.2, True, 0.001)
