"""FTBCESO on arms it was never shown on: the default scenario and gain rule, payload mismatch, CLI."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

import ftc_pin
from ftc_pin.experiments.arm_runs import run_arm
from ftc_pin.model.loading import load_robot
from ftc_pin.model.payload import rated_payload, with_payload
from ftc_pin.presets.arms import default_gains, default_scenario
from ftc_pin.sim.metrics import run_metrics
from ftc_pin.sim.scenario_file import apply_overrides

pytestmark = pytest.mark.slow
ARMS = ("ur5", "panda", "z1", "kinova")   # kinova: continuous joints (nq = 9, nv = 6)


class _Runs(dict):
    """Runs each arm on first use, so one arm's failure does not hide the others'."""

    def __missing__(self, name):
        robot, _ = load_robot(robot=name)
        self[name] = (robot, run_arm(robot, controllers=("bc", "ftbceso")))
        return self[name]


@pytest.fixture(scope="module")
def arm_runs():
    return _Runs()


@pytest.mark.slow
@pytest.mark.parametrize("name", ARMS)
def test_ftbceso_stays_in_funnel_and_beats_bc(arm_runs, name):
    """Default scenario: FTBCESO never leaves the funnel after 2 s and its ISE is below BC's."""
    robot, run = arm_runs[name]
    results = run["results"]
    ft, bc = results["ftbceso"], results["bc"]
    after = ft.t >= 2.0
    assert not ft.outside[after].any(), ft.funnel_violations()[:3]
    m_ft = run_metrics(ft, (2.0, 30.0))
    m_bc = run_metrics(bc, (2.0, 30.0))
    assert m_ft.ise < m_bc.ise
    # the four stages really happened: force from 10 s, LOE after 15 s, bias from 20 s
    t = ft.t
    u_m = robot.effort_limit
    bias = np.minimum(0.05 * u_m, 5.0 / 0.16 * np.diag(robot.mass_matrix(robot.home)))
    assert np.allclose(ft.tau[t > 20.5], 0.6 * np.clip(ft.u[t > 20.5], -u_m, u_m) + bias)
    assert np.any(ft.tau[(t > 10.0) & (t < 15.0)] != 0)


def test_kinova_has_continuous_joints(arm_runs):
    """The kinova run exercised nq != nv (continuous joints) end to end."""
    robot, run = arm_runs["kinova"]
    assert robot.nq > robot.nv
    assert run["results"]["ftbceso"].q.shape[1] == robot.nq


def test_gain_rule_scales_with_inertia():
    """K20 = κ20 · M_ii(home), κ20 = max(20, 3 K10 / slowest e2 rate), K21 = κ20/4 · M_ii; K10 fixed."""
    robot, _ = load_robot(robot="ur5")
    sc = default_scenario(robot)
    g = default_gains(robot, sc)
    M = robot.mass_matrix(robot.home)
    D = np.diag(np.diag(M))
    rate = np.linalg.eigvals(np.linalg.solve(M, D)).real.min()   # M⁻¹D ~ D^½M⁻¹D^½
    kappa20 = max(20.0, 3 * 5.0 / rate)
    assert kappa20 > 20.0   # the UR5 is coupled enough for the separation rule to act
    np.testing.assert_allclose(g.k20, kappa20 * np.diag(M), rtol=1e-10)
    np.testing.assert_allclose(g.k21, kappa20 / 4 * np.diag(M), rtol=1e-10)
    assert float(np.asarray(g.k10)) == 5.0
    g.funnel.check_initial_error(np.full(robot.nv, 0.1), robot.joint_names)  # Remark 2


def test_payload_mismatch_keeps_ftbceso_in_funnel():
    """UR5 plant with 20 % of its 5 kg rated payload at the EE: masses differ, FTBCESO stays in."""
    robot, _ = load_robot(robot="ur5")
    payload = 0.2 * rated_payload(robot)
    plant = with_payload(robot, payload)
    assert plant.total_mass == pytest.approx(robot.total_mass + payload)
    q = np.asarray(robot.home)
    assert not np.allclose(plant.gravity(q), robot.gravity(q))
    run = run_arm(robot, controllers=("ftbceso",), plant=plant)
    r = run["results"]["ftbceso"]
    assert r.metadata["plant_mass"] == pytest.approx(robot.total_mass + payload)
    assert r.metadata["controller_model_mass"] == pytest.approx(robot.total_mass)
    assert not r.outside[r.t >= 2.0].any()


def test_scenario_overrides_and_unknown_keys(tmp_path):
    """A TOML override changes the named fields; an unknown key is rejected by name."""
    robot = ftc_pin.TwoLinkPointMass()
    sc = default_scenario(robot, duration=2.0)
    new, gains = apply_overrides({"duration": 1.0, "friction": {"viscous": 2.0},
                                  "gains": {"k10": 7.0, "funnel": {"mu_inf": 0.05}},
                                  "faults": [{"kind": "float", "onset": 0.5,
                                              "joints": ["joint1"]}]},
                                 sc, default_gains(robot, sc))
    assert new.duration == 1.0 and float(new.friction.viscous[0]) == 2.0
    assert float(np.asarray(gains.k10)) == 7.0 and gains.funnel.mu_inf == 0.05
    assert type(new.faults[0]).__name__ == "FloatFault"
    with pytest.raises(ftc_pin.ScenarioError, match="'viscosity'"):
        apply_overrides({"friction": {"viscosity": 2.0}}, sc)
    with pytest.raises(ftc_pin.ScenarioError, match="'durration'"):
        apply_overrides({"durration": 2.0}, sc)


def _cli(*args, cwd=None):
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "ftc_pin.cli", *args], capture_output=True,
                          text=True, env=env, cwd=cwd, timeout=600)


@pytest.mark.slow
def test_urdf_outside_the_package_works_like_robot(tmp_path):
    """`simulate --urdf copy.urdf` (copied elsewhere, no SRDF) runs, its home chosen and stated.

    Same numbers as `--robot` are not expected any more: ur5's SRDF posture is the singular
    stretched q = 0, which the intake's home rule avoids when there is no SRDF.
    """
    robot, _ = load_robot(robot="ur5")
    copy = tmp_path / "elsewhere" / "my_arm.urdf"
    copy.parent.mkdir()
    shutil.copy(robot.urdf_path, copy)
    a = _cli("simulate", "--robot", "ur5", "--controller", "ftbceso", "--duration", "1",
             "--out", str(tmp_path / "a"), "--quiet")
    b = _cli("simulate", "--urdf", str(copy), "--controller", "ftbceso", "--duration", "1",
             "--out", str(tmp_path / "b"), "--quiet")
    assert a.returncode == 0, a.stderr
    assert b.returncode == 0, b.stderr
    ma = json.loads((tmp_path / "a" / "metrics.json").read_text())
    mb = json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert ma["intake"]["home_source"] == "srdf" and mb["intake"]["home_source"] == "chosen"
    assert ma["joint_names"] == mb["joint_names"]
    assert np.isfinite(mb["controllers"]["ftbceso"]["ise"])
    for n in range(4, 9):
        assert (tmp_path / "b" / f"fig{n}.png").is_file()


@pytest.mark.parametrize("case", ["missing", "not_xml", "bad_frame", "bad_key", "negative_mass"])
def test_bad_input_one_line_exit_2_no_output(tmp_path, case):
    """Bad input: one line on stderr, exit code 2, no traceback, and no output folder."""
    out = tmp_path / "out"
    args = ["simulate", "--duration", "0.5", "--out", str(out), "--quiet"]
    if case == "missing":
        args += ["--urdf", str(tmp_path / "nope.urdf")]
    elif case == "not_xml":
        bad = tmp_path / "bad.urdf"
        bad.write_text("this is not xml")
        args += ["--urdf", str(bad)]
    elif case == "bad_frame":
        args += ["--robot", "ur5", "--ee", "no_such_frame"]
    elif case == "bad_key":
        toml = tmp_path / "s.toml"
        toml.write_text("[friction]\nviscosity = 1.0\n")
        args += ["--robot", "ur5", "--scenario", str(toml)]
    elif case == "negative_mass":   # (missing effort limits are now estimated, not refused)
        args += ["--urdf", os.path.join(os.path.dirname(__file__), "fixtures", "urdf",
                                        "negative_mass.urdf")]
    proc = _cli(*args)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("ftc-pin: error:"), proc.stderr
    assert "Traceback" not in proc.stderr
    assert not out.exists()


@pytest.mark.slow
def test_missing_effort_limits_can_be_supplied(tmp_path):
    """--effort-limit supplies u_m for an arm whose URDF has none, and the run completes."""
    proc = _cli("simulate", "--robot", "double_pendulum", "--effort-limit", "20",
                "--controller", "ftbceso", "--duration", "0.5", "--out", str(tmp_path / "o"),
                "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "o" / "metrics.json").is_file()


def test_scenario_file_is_read(tmp_path):
    """load_scenario_file reads TOML into the dataclasses; a file that is not TOML is refused."""
    from ftc_pin.sim.scenario_file import load_scenario_file

    robot = ftc_pin.TwoLinkPointMass()
    sc = default_scenario(robot, duration=2.0)
    good = tmp_path / "s.toml"
    good.write_text('integrator = "rk4"\n[external_force]\nforce = [0.0, 0.0, -3.0]\n'
                    '[[faults]]\nkind = "hard_over"\nonset = 1.0\njoints = ["joint2"]\n'
                    'direction = -1.0\n')
    new, _ = load_scenario_file(good, sc)
    assert new.integrator == "rk4" and new.external_force.force[2] == -3.0
    assert type(new.faults[0]).__name__ == "HardOver" and new.faults[0].joints == ("joint2",)
    bad = tmp_path / "bad.toml"
    bad.write_text("duration = = 3")
    with pytest.raises(ftc_pin.ScenarioError, match="not valid TOML"):
        load_scenario_file(bad, sc)
