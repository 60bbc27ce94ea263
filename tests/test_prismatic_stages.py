"""Telescoping prismatic stages: the gain rule respects the control period (issue 37, item 9).

A mobile manipulator's arm with several prismatic stages saturated FTBCESO for 99.6 % of the run,
worse than BC, with ``--fractional implicit`` too. The fixture
(``tests/fixtures/urdf/telescope_stages.urdf``: a turret, three 0.08 kg stages in series along
one axis, 0-0.3 m, 50-100 N, a 1.5 kg wrist) reproduced it before the fix, ``ftc-pin simulate
--urdf tests/fixtures/urdf/telescope_stages.urdf``: FTBCESO saturated 29.92 s of 30 s
(99.7 %), BC and BCESO 15.0 s (50 %), all three "degenerate", FTBCESO's ISE on stage1 and
stage3 0.117 and 0.508 m² against BC's 0.017 and 0.188; FTBCESO with the implicit fractional
term 63 %. The cause is not the effort limits (the same gains at dt = 0.1 ms do not saturate)
nor the units: the inertia-normalised K20 = κ20 M_ii, with M_ii ≈ 1.6 kg (the whole tip) on
a stage that slides against its neighbours with 0.08 kg, put the e2 loop's fastest mode at
rate·dt = 2.76, past the sampled loop's stability limit of 2. The rule now keeps it ≤ 1.2
(``presets.arms.sampled_inertia``): nothing saturates after the start, every controller is
"ok", and FTBCESO's ISE is at most BC's on every joint. No arm of the survey moves (all are
revolute; each meets the bound with D = diag(M)).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from ftc_pin.control.recovery import DEFAULT_RECOVERY, Recovery
from ftc_pin.experiments.arm_runs import run_arm
from ftc_pin.model.intake import load_arm
from ftc_pin.presets.arms import (
    ARM_RATES,
    default_gains,
    default_scenario,
    e2_fastest_factor,
    sampled_inertia,
)
from ftc_pin.resources import two_link_urdf

FIXTURE = Path(__file__).parent / "fixtures" / "urdf" / "telescope_stages.urdf"
STAGES = ("stage1_joint", "stage2_joint", "stage3_joint")
UNCAPPED = dataclasses.replace(ARM_RATES, sampling=float("inf"))   # the rule before the fix


@pytest.fixture(scope="module")
def arm():
    robot = load_arm(str(FIXTURE))
    return robot, default_scenario(robot)


def _rate_dt(robot, gains, dt) -> float:
    """The e2 loop's fastest rate times dt: κ20 λ_max(M⁻¹ K20/κ20) + λd, times dt."""
    M = robot.mass_matrix(np.asarray(robot.home))
    fastest = float(np.linalg.eigvals(np.linalg.solve(M, np.diag(gains.k20))).real.max())
    return (fastest + DEFAULT_RECOVERY.damping) * dt


def test_the_stages_are_prismatic_and_controlled(arm):
    robot, _ = arm
    kinds = dict(zip(robot.joint_names, (u.kind for u in robot.joint_units)))
    assert kinds == {"turret": "revolute", "stage1_joint": "prismatic",
                     "stage2_joint": "prismatic", "stage3_joint": "prismatic",
                     "wrist_yaw": "revolute"}


def test_the_default_scenario_is_metre_sized_on_a_prismatic_joint(arm):
    """Amplitude, initial error, start and funnel of a stage lie within its 0.3 m range."""
    robot, scenario = arm
    lo = np.asarray(robot.lower_position_limit)
    hi = np.asarray(robot.upper_position_limit)
    home = np.asarray(robot.home)
    ref = scenario.reference
    amplitude = np.asarray(ref.amplitude)
    qd0 = robot.integrate(ref.centre_for(robot), ref.sample(0.0, robot.nv).offset)
    q0, _ = scenario.initial_state(robot)
    e0 = robot.difference(qd0, q0)
    funnel = default_gains(robot, scenario).funnel
    for name in STAGES:
        i = robot.joint_names.index(name)
        span = hi[i] - lo[i]
        assert span == pytest.approx(0.3)
        assert 0.0 < amplitude[i] <= 0.8 * min(home[i] - lo[i], hi[i] - home[i]) + 1e-12
        assert e0[i] == pytest.approx(amplitude[i] / 3.0)        # not 0.1 m: a third of A
        assert lo[i] <= q0[i] <= hi[i]                            # the run starts in range
        assert lo[i] <= home[i] - amplitude[i] and home[i] + amplitude[i] <= hi[i]
        assert funnel.mu_inf < funnel.mu0 < span                  # 2 cm final, 0.2 m initial
    for name in ("turret", "wrist_yaw"):                          # revolute: as before
        assert e0[robot.joint_names.index(name)] == pytest.approx(0.1)


def test_the_gain_rule_keeps_the_e2_loop_within_the_control_period(arm):
    """Before: rate·dt = 2.76 (the stages' K20 77, 73, 70 N·s/m); now ≤ 1.2, stages only."""
    robot, scenario = arm
    before = default_gains(robot, scenario, UNCAPPED)
    after = default_gains(robot, scenario)
    assert _rate_dt(robot, before, scenario.dt) == pytest.approx(2.76, abs=0.01)
    assert _rate_dt(robot, after, scenario.dt) <= ARM_RATES.sampling + 1e-9
    assert _rate_dt(robot, after, scenario.dt) == pytest.approx(ARM_RATES.sampling, rel=1e-6)
    k_before, k_after = np.asarray(before.k20), np.asarray(after.k20)
    for name in ("turret", "wrist_yaw"):
        i = robot.joint_names.index(name)
        assert k_after[i] == k_before[i]
    stages = [robot.joint_names.index(n) for n in STAGES]
    assert np.all(k_after[stages] < k_before[stages])
    np.testing.assert_allclose(k_before[stages], [76.65, 73.13, 69.60], atol=0.01)
    np.testing.assert_allclose(k_after[stages], [47.89, 23.95, 45.58], atol=0.01)
    # K21 and Λ are normalised by the same inertias as K20
    np.testing.assert_allclose(np.asarray(after.k21) / np.asarray(after.k20),
                               np.asarray(before.k21) / np.asarray(before.k20), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(after.z_weight) / np.asarray(before.z_weight),
                               k_after / k_before, rtol=1e-12)


def test_an_arm_that_meets_the_bound_keeps_diag_m_exactly():
    """The paper's 2-link URDF (and every survey arm, all revolute): D = diag(M), bit for bit."""
    robot = load_arm(str(two_link_urdf()))
    scenario = default_scenario(robot)
    M = robot.mass_matrix(np.asarray(robot.home))
    kappa20 = max(ARM_RATES.kappa20, 35.0)
    assert np.array_equal(sampled_inertia(M, kappa20, scenario.dt), np.diag(M))
    assert default_gains(robot, scenario).as_dict() == \
        default_gains(robot, scenario, UNCAPPED).as_dict()


def test_sampled_inertia_meets_the_bound_and_lowers_only_coupled_joints():
    """Three same-axis stages of 0.02 kg under a 3 kg tip, and a decoupled heavy joint."""
    tip, stage = 3.0, 0.02
    stages = np.array([[tip + 3 * stage, tip + 2 * stage, tip + stage],
                       [tip + 2 * stage, tip + 2 * stage, tip + stage],
                       [tip + stage, tip + stage, tip + stage]])
    M = np.zeros((4, 4))
    M[:3, :3] = stages
    M[3, 3] = 0.5
    dt, kappa20 = 1e-3, 40.0
    D = np.diag(M)
    assert kappa20 * e2_fastest_factor(M, D) * dt > 10      # far past the limit
    capped = sampled_inertia(M, kappa20, dt)
    rate = kappa20 * e2_fastest_factor(M, capped) + DEFAULT_RECOVERY.damping
    assert rate * dt == pytest.approx(ARM_RATES.sampling, rel=1e-6)
    assert capped[3] == D[3]                                # the decoupled joint keeps M_ii
    assert np.all(capped[:3] < D[:3]) and np.all(capped > 0)


@pytest.mark.slow
def test_no_controller_saturates_the_stages_and_ftbceso_is_not_worse_than_bc(arm):
    """30 s runs of BC, BCESO, FTBCESO (and FTBCESO implicit): before and after the fix."""
    robot, scenario = arm

    def runs(gains):
        out = {}
        for key, kind, recovery in (("bc", "bc", None), ("bceso", "bceso", None),
                                    ("ftbceso", "ftbceso", None),
                                    ("implicit", "ftbceso", Recovery(implicit_fractional=True))):
            res = run_arm(robot, controllers=(kind,), scenario=scenario, gains=gains,
                          recovery=recovery)["results"][kind]
            w = res.window_mask(*scenario.metrics_window)
            out[key] = (float(res.arrays["saturated"].any(axis=1).mean()),
                        (res.arrays["e"][w] ** 2).sum(axis=0), res.degenerate,
                        len(res.funnel_violations()))
        return out

    before = runs(default_gains(robot, scenario, UNCAPPED))
    assert before["ftbceso"][0] > 0.99                      # 99.7 %: the 99.6 %
    assert before["bc"][0] == pytest.approx(0.5, abs=0.01)  # BC and BCESO 50 %
    assert before["implicit"][0] > 0.6                      # 63 %: implicit does not help
    assert all(before[k][2] for k in before)                # every run was degenerate
    after = runs(default_gains(robot, scenario))
    for key, (share, _ise, cause, exits) in after.items():
        assert share < 0.001, key                           # was 0.5-0.997
        assert cause == "", key
        assert exits == 0, key
    assert np.all(after["ftbceso"][1] <= after["bc"][1])    # joint by joint
    assert np.all(after["implicit"][1] <= after["bc"][1])
    assert after["ftbceso"][1].sum() < after["bceso"][1].sum()
