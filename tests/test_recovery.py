"""Fault recovery (Recovery): each mechanism is checked on its own, and each is needed.

The transient-fault scenarios are those of issue 15 on the paper's arm (the paper scenario plus one
fault). The mechanism tests use LEGACY_GAINS, the paper gains before issue 14 (ω = 4 rad/s), under
which each mechanism is necessary; the shipped PAPER_GAINS recover with every mechanism on
(test_shipped_paper_gains_recover_from_the_issue_faults): a 0.2 s hard-over of joint 1 at 7.4 s,
a 0.3 s float of joint 2 at 12.2 s. "Recovers" means max |e1| over the last 10 s below 0.05 rad;
"lost" means the run diverged or that error is above 1 rad. A mechanism's test switches it off
alone (or, where two mechanisms each suffice, with its twin off too: the consistent exit rule and
the funnel reset; the saturated command and the ESO reset) and shows the loss, then switches it on
and shows the recovery. The damping injection makes the loop robust enough that the saturated
command and the ESO reset are not needed for the 0.93 s float any more: their tests hold it off.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from law_probes import alpha1_dot_by_differences, xd

import ftc_pin
from ftc_pin.control.funnel import FUNNEL_EXIT, FUNNEL_RESTORED, Funnel, funnel_check, funnel_mu
from ftc_pin.control.gains import GainSet
from ftc_pin.control.recovery import Recovery
from ftc_pin.plant.actuators import FloatFault, HardOver
from ftc_pin.presets.paper import PAPER_GAINS
from ftc_pin.sim.fault_metrics import recovery_time
from ftc_pin.sim.scenario import paper_scenario
from ftc_pin.sim.simulator import simulate

#: The paper gains before issue 14 (K10 37.7, K20 6.28, ω 3.99 rad/s): the mechanisms' test bed.
LEGACY_GAINS = GainSet(k10=37.7, k20=6.28, k11=0.144, k21=2.41, beta=0.429, eso_bandwidth=3.99,
                       funnel=Funnel(mu0=0.8, mu_inf=0.0257, decay=1.31))
HARD_OVER = HardOver(onset=7.4, end=7.6, direction=1.0, joints=("joint1",))
FLOAT = FloatFault(onset=12.2, end=12.5, joints=("joint2",))


@pytest.fixture(scope="module")
def arm():
    return ftc_pin.RobotModel.from_urdf(ftc_pin.two_link_urdf())


def _run(arm, kind, fault, recovery, gains=LEGACY_GAINS, **scenario):
    base = paper_scenario(**scenario)
    sc = replace(base, faults=base.faults + (fault,))
    return simulate(gains.controller(kind, arm, recovery=recovery), sc, on_divergence="record")


def _final_error(result) -> float:
    """max |e1| over the last 10 s, inf for a run that diverged."""
    if result.divergence is not None:
        return np.inf
    return float(np.abs(result.e[result.t >= result.t[-1] - 10.0]).max())


@pytest.mark.parametrize("fault", [HARD_OVER, FLOAT, FloatFault(onset=12.2, end=13.13,
                                                                  joints=("joint2",))],
                         ids=["hard-over 0.2 s", "float 0.3 s", "float 0.93 s"])
def test_shipped_paper_gains_recover_from_the_issue_faults(arm, fault):
    """Issue 15's cases with the shipped PAPER_GAINS: BC and FTBCESO end with max |e| ≤ 0.05 rad
    over the last 10 s; the strict law loses the arm."""
    for kind in ("bc", "ftbceso"):
        assert _final_error(_run(arm, kind, fault, Recovery(), gains=PAPER_GAINS)) < 0.05, kind
    assert _final_error(_run(arm, "ftbceso", fault, Recovery.strict(), gains=PAPER_GAINS)) > 1.0


def test_the_strict_law_loses_the_arm_and_the_default_recovers(arm):
    """Issue 15's hard-over: all three laws are lost in strict mode; all recover by default."""
    for kind in ("bc", "bceso", "ftbceso"):
        assert _final_error(_run(arm, kind, HARD_OVER, Recovery.strict())) > 1.0, kind
        assert _final_error(_run(arm, kind, HARD_OVER, Recovery())) < 0.05, kind


LONG_FLOAT = FloatFault(onset=12.2, end=13.13, joints=("joint2",))


def test_saturated_command_is_needed_without_the_observer_reset(arm):
    """ESO anti-windup: with the ESO reset off, an ESO driven by the raw u_law does not recover."""
    others = Recovery(reset_observer_on_exit=False, damping=0.0)
    assert _final_error(_run(arm, "ftbceso", LONG_FLOAT, replace(others, saturate_command=False))) > 0.5
    assert _final_error(_run(arm, "ftbceso", LONG_FLOAT, others)) < 0.05


def test_consistent_exit_rule_recovers_without_funnel_reset(arm):
    """With the funnel reset off, the clipped law recovers only if α̇1 is the derivative of its α1."""
    off = Recovery(consistent_exit=False, funnel_reset=False)
    on = Recovery(consistent_exit=True, funnel_reset=False)
    assert _final_error(_run(arm, "ftbceso", HARD_OVER, off)) > 1.0
    assert _final_error(_run(arm, "ftbceso", HARD_OVER, on)) < 0.05


def test_funnel_reset_recovers_without_the_consistent_exit_rule(arm):
    """With the old exit rule, re-initialising the funnel (Remark 2 online) is what recovers."""
    off = Recovery(consistent_exit=False, funnel_reset=False)
    on = Recovery(consistent_exit=False, funnel_reset=True)
    assert _final_error(_run(arm, "ftbceso", HARD_OVER, off)) > 1.0
    result = _run(arm, "ftbceso", HARD_OVER, on)
    assert _final_error(result) < 0.05
    resets = result.metadata["funnel_resets"]
    assert resets and all(r["t"] >= HARD_OVER.onset for r in resets)
    assert {j for r in resets for j in r["joints"]} <= {"joint1", "joint2"}


def test_observer_reset_at_an_exit_prevents_a_stale_compensation(arm):
    """A 0.93 s float of joint 2, raw u_law into the ESO: without the ESO reset FTBCESO does not recover."""
    others = Recovery(saturate_command=False, damping=0.0)
    off = replace(others, reset_observer_on_exit=False)
    assert _final_error(_run(arm, "ftbceso", LONG_FLOAT, off)) > 0.5
    result = _run(arm, "ftbceso", LONG_FLOAT, others)
    assert _final_error(result) < 0.05
    assert result.metadata["observer_resets"]
    assert min(result.metadata["observer_resets"]) >= LONG_FLOAT.onset


def test_monitor_observer_reset_keeps_bc_running(arm):
    """BC never uses its ESO: a diverging monitor ESO is re-initialised (the watchdog) instead of
    ending the run."""
    strict = _run(arm, "bc", HARD_OVER, Recovery.strict())
    assert strict.divergence is not None and "ESO" in strict.divergence.quantity
    kept = _run(arm, "bc", HARD_OVER, replace(Recovery.strict(), reset_diverged_observer=True))
    assert kept.divergence is None and kept.metadata["observer_resets"]
    assert kept.t[-1] == pytest.approx(30.0)


@pytest.fixture(scope="module")
def ur5():
    return ftc_pin.RobotModel.from_example("ur5", load_visuals=False)


def _floating_wrist(ur5, *, duration: float, onset: float):
    """(scenario, FTBCESO result): UR5's default scenario, wrist 3 floating for good from onset."""
    from ftc_pin.presets.arms import default_gains, default_scenario

    base = default_scenario(ur5, duration=duration)
    sc = replace(base, faults=base.faults + (FloatFault(onset=onset, joints=("wrist_3_joint",)),))
    return sc, simulate(default_gains(ur5, base).controller("ftbceso", ur5), sc,
                        on_divergence="record")


def test_permanent_float_completes_with_bounded_commands(ur5):
    """A joint that floats for good: the run ends, |u| ≤ u_m, no NaN, the other joints track."""
    sc, result = _floating_wrist(ur5, duration=20.0, onset=8.0)
    assert result.divergence is None
    limits = sc.saturation.resolve(ur5)
    assert np.all(np.isfinite(result.u)) and np.all(np.abs(result.u) <= limits)
    healthy = np.abs(result.e[result.t >= 15.0, :5]).max()
    assert healthy < 0.05


@pytest.mark.parity
def test_engines_agree_bit_for_bit_with_recovery_active(arm):
    """A run with resets and saturated commands: the compiled loop is the Python loop, bit for bit."""
    fault = HardOver(onset=1.0, end=1.2, direction=1.0, joints=("joint1",))
    base = paper_scenario(duration=2.5, metrics_window=(0.5, 2.5))
    sc = replace(base, faults=base.faults + (fault,))
    controller = LEGACY_GAINS.controller("ftbceso", arm)
    a = simulate(controller, sc, engine="python")
    b = simulate(controller, sc, engine="compiled")
    assert a.metadata["funnel_resets"] and a.saturated.any()
    assert a.metadata["funnel_resets"] == b.metadata["funnel_resets"]
    for key in ("q", "v", "u", "tau", "x_hat", "mu", "disturbance"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)


# ------------------------------------------------------------------ unit level

GAINS = GainSet(k10=4.0, k20=15.0, k11=[2.0, 3.0], k21=1.5, beta=0.6, eso_bandwidth=20.0,
                funnel=Funnel(mu0=0.8, mu_inf=0.05, decay=1.0))


@pytest.mark.parametrize("consistent", [True, False])
def test_alpha1_dot_outside_the_funnel(consistent, two_link_closed_form):
    """Outside the funnel, α̇1 is d/dt of the α1 in use (finite differences) iff the rule is consistent."""
    arm = two_link_closed_form
    recovery = Recovery(consistent_exit=consistent, funnel_reset=False)
    c = GAINS.controller("ftbceso", arm, recovery=recovery)
    f = GAINS.funnel

    def q(t):   # joint 1 above its bound, joint 2 below it, both moving
        return xd(t) + f.mu(t) * np.array([1.5, -1.3]) + np.array([0.2, -0.1]) * t

    out, fd = alpha1_dot_by_differences(c, q, 1.3)
    assert not out.inside.any()
    if consistent:
        np.testing.assert_allclose(out.alpha1_dot, fd, rtol=1e-5, atol=1e-5)
    else:
        assert np.abs(out.alpha1_dot - fd).max() > 0.1     # far beyond the differences' 1e-5


def test_funnel_reset_contains_the_error_with_its_margin():
    """An exit re-initialises that joint's μ to margin × (the width that puts e on the bound)."""
    f = Funnel(mu0=0.8, mu_inf=0.05, decay=1.0, sigma_lower=[1.0, 0.5], sigma_upper=[1.0, 0.5])
    params = f.kernel(reset=True, reset_margin=1.5)     # any margin > 1
    state = f.initial_state(2)
    inside = np.empty(2, dtype=np.bool_)
    mu = np.empty((3, 2))
    t = 4.0
    nominal = f.mu(t)
    e = np.array([0.01, -0.3])            # joint 2 below −σ1 μ
    assert funnel_check(params, state, t, e, np.array([1.0, 0.5]), np.array([1.0, 0.5]),
                        inside, mu)
    assert inside.tolist() == [True, False]
    assert mu[0, 0] == pytest.approx(nominal)                 # joint 1 untouched
    assert mu[0, 1] == pytest.approx(1.5 * 0.3 / 0.5)          # −e/σ1 × margin
    assert -0.5 * mu[0, 1] < e[1] < 0.5 * mu[0, 1]
    later = np.empty((3, 2))
    funnel_mu(params, state, t + 50.0, later)
    np.testing.assert_allclose(later[0], 0.05, rtol=1e-12)   # both decay to μ∞ again (21)


def test_no_reset_when_switched_off():
    """With the reset off, an exit is reported and the funnel is the nominal one (21)."""
    f = Funnel(mu0=0.8, mu_inf=0.05, decay=1.0)
    params, state = f.kernel(reset=False), f.initial_state(1)
    inside, mu = np.empty(1, dtype=np.bool_), np.empty((3, 1))
    assert not funnel_check(params, state, 2.0, np.array([0.5]), np.ones(1), np.ones(1),
                            inside, mu)
    assert not inside[0]
    assert mu[:, 0] == pytest.approx(f.mu_derivatives(2.0))


@pytest.mark.parametrize("kwargs", [dict(reset_margin=1.0), dict(reset_margin=float("nan")),
                                    dict(funnel_reset="yes"), dict(reset_margin=True),
                                    dict(damping=-1.0), dict(damping="10")])
def test_bad_recovery_settings_raise(kwargs):
    """A margin ≤ 1, NaN, or a non-bool switch is an InvalidParameter naming the field."""
    with pytest.raises(ftc_pin.InvalidParameter, match="Recovery"):
        Recovery(**kwargs)


def test_strict_is_every_mechanism_off():
    """Recovery.strict() switches every mechanism off; the default has every one on."""
    assert Recovery.strict().is_strict
    d = Recovery()
    assert d.consistent_exit and d.saturate_command and d.funnel_reset and d.reset_diverged_observer
    assert d.reset_observer_on_exit


def test_a_diverged_controller_is_a_result_of_the_paper_run(arm):
    """run_paper keeps every controller's result: a run that diverges (here: a speed limit the
    arm exceeds at once) stops there, says when and why, and its indices are infinite."""
    from ftc_pin.experiments.paper import run_paper, table3

    scenario = paper_scenario(duration=1.0, metrics_window=(0.2, 1.0), max_velocity=0.05)
    results = run_paper(scenario=scenario, robot=arm)
    assert set(results) == {"bc", "bceso", "ftbceso"}
    for r in results.values():
        assert r.divergence is not None and "max_velocity" in r.divergence.quantity
        assert r.t[-1] < 1.0
    assert all(m.ise == np.inf for m in table3(results, scenario.metrics_window).values())


def test_simulate_table_names_a_lost_joint(ur5):
    """A permanently floating joint is named as lost in the CLI's summary (metrics.json, table)."""
    from ftc_pin.experiments.arm_runs import controller_summary, summary_table

    sc, result = _floating_wrist(ur5, duration=12.0, onset=6.0)
    entry = controller_summary(result, sc)
    assert entry["status"] == "ok" and entry["lost_joints"] == ["wrist_3_joint"]
    table = summary_table({"robot": "ur5", "joint_names": ur5.joint_names, "end_effector": "ee",
                           "window": [2.0, 12.0], "controllers": {"ftbceso": entry}})
    assert "lost joint(s): wrist_3_joint" in table


def test_observer_watchdog_keeps_a_lost_panda_run_going():
    """Panda, every joint locked for good (sample 9 of the 200-sample campaign, seed 0): the arm
    spins and FTBCESO's ESO stops being finite; the watchdog re-initialises it and the run ends
    normally (bounded commands); without it the run ends in a divergence of the ESO."""
    from ftc_pin.campaign import Campaign, RobotSource

    camp = Campaign.create(RobotSource("example", "panda"), runs=200, seed=0)
    robot = camp.robot.load()
    sample = camp.sample(9)
    assert sample.fault_kind == "lock_in_place" and sample.fault_joint == "all" and sample.permanent
    scenario = camp.scenario_for(sample, robot)
    gains = camp.gains
    off = simulate(gains.controller("ftbceso", robot,
                                    recovery=Recovery(reset_diverged_observer=False)),
                   scenario, on_divergence="record")
    assert off.divergence is not None and "ESO" in off.divergence.quantity
    on = simulate(gains.controller("ftbceso", robot), scenario, on_divergence="record")
    assert on.divergence is None and on.metadata["observer_resets"]
    assert np.all(np.abs(on.u) <= scenario.saturation.resolve(robot))


def test_a_recovering_joint_returns_to_the_nominal_funnel():
    """After an exit the joint is recovering (third state row) until margin × |e| fits the
    nominal funnel (21); then its funnel is the nominal one again, exactly."""
    f = Funnel(mu0=0.8, mu_inf=0.05, decay=1.0)
    params, state = f.kernel(reset=True, reset_margin=3.0), f.initial_state(2)
    inside, mu = np.empty(2, dtype=np.bool_), np.empty((3, 2))
    ones = np.ones(2)
    assert funnel_check(params, state, 5.0, np.array([0.0, 0.2]), ones, ones, inside, mu) \
        == FUNNEL_EXIT
    assert state[2].tolist() == [0.0, 1.0] and mu[0, 1] == pytest.approx(0.6)
    nominal = f.mu(6.0)                                  # 0.0551 rad
    small = nominal / 3.0
    assert funnel_check(params, state, 6.0, np.array([0.0, 1.01 * small]), ones, ones,
                        inside, mu) == 0                 # not yet: 3 |e| > μ(t)
    assert state[2, 1] == 1.0 and mu[0, 1] > nominal
    assert funnel_check(params, state, 6.0, np.array([0.0, 0.99 * small]), ones, ones,
                        inside, mu) == FUNNEL_RESTORED
    assert state[2].tolist() == [0.0, 0.0]
    np.testing.assert_allclose(mu[:, 1], f.mu_derivatives(6.0), rtol=1e-12)


def _recovery_time(arm, fault, recovery):
    result = _run(arm, "ftbceso", fault, recovery, gains=PAPER_GAINS)
    return recovery_time(result, fault.end)


def test_damping_brings_the_hard_over_back_within_two_seconds(arm):
    """Issue 15's 0.2 s hard-over with the shipped gains: FTBCESO is back inside the nominal
    funnel 1.1 s after the fault with the damping injection, 2.4 s or later without it."""
    assert _recovery_time(arm, HARD_OVER, Recovery()) < 1.5
    assert _recovery_time(arm, HARD_OVER, Recovery(damping=0.0)) > 2.0


def test_damping_keeps_ftbceso_steady_under_a_loss_of_effectiveness(arm):
    """Joint 2 keeps 21 % of its torque from 12 s on (1 kg payload on the plant, the paper
    scenario's own faults left out): without the damping injection the ESO loop oscillates out
    of the funnel again and again (max |e| over the last 10 s ≈ 1 rad); with it FTBCESO holds
    the arm to 0.005 rad, below BC's 0.02 rad."""
    from ftc_pin.campaign import RobotSource
    from ftc_pin.plant.actuators import LossOfEffectiveness

    plant = RobotSource("paper").plant(1.0)
    sc = replace(paper_scenario(), faults=(LossOfEffectiveness(onset=12.0, joints=("joint2",),
                                                               effectiveness=0.21),))

    def final(kind, recovery):
        r = simulate(PAPER_GAINS.controller(kind, arm, recovery=recovery), sc, plant,
                     on_divergence="record")
        return _final_error(r)

    assert final("ftbceso", Recovery(damping=0.0)) > 0.5
    damped = final("ftbceso", Recovery())
    assert damped < 0.01 and damped < final("bc", Recovery())


def test_recovery_runs_are_identical_in_both_engines(arm):
    """A run that leaves the funnel, resets, is restored to the nominal funnel, with the damping
    injection acting: the compiled and the Python engine agree exactly."""
    base = paper_scenario(duration=10.0)
    sc = replace(base, faults=base.faults + (HARD_OVER,))
    controller = PAPER_GAINS.controller("ftbceso", arm)
    fast = simulate(controller, sc, engine="compiled")
    slow = simulate(controller, sc, engine="python")
    assert fast.metadata["funnel_resets"] and fast.metadata["funnel_restored"]
    assert fast.metadata == slow.metadata
    for key in ("q", "v", "u", "tau", "x_hat", "mu"):
        assert np.array_equal(fast.arrays[key], slow.arrays[key]), key
