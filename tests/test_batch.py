"""Lockstep batches (ftc_pin.batch) against simulate() run alone."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

import ftc_pin
from ftc_pin.actuators import BiasFault, FloatFault, HardOver, LockInPlace, LossOfEffectiveness
from ftc_pin.arms import default_gains, default_scenario, with_payload
from ftc_pin.batch import BatchRun, force_probe, simulate_batch
from ftc_pin.controllers import CONTROLLER_KINDS
from ftc_pin.disturbances import ExternalForce
from ftc_pin.exceptions import InitialErrorOutsideFunnel, SimulationDiverged
from ftc_pin.metrics import run_metrics
from ftc_pin.paper import PAPER_GAINS
from ftc_pin.scenario import paper_scenario
from ftc_pin.simulator import simulate

STATE_KEYS = ("q", "v", "e", "z", "u", "tau", "x_hat", "outside", "saturated")


@pytest.fixture(scope="module")
def arm():
    return ftc_pin.RobotModel.from_urdf(ftc_pin.two_link_urdf(), load_visuals=False)


@pytest.fixture(scope="module")
def payload_plant(arm):
    return with_payload(arm, 0.5)


@pytest.fixture(scope="module")
def samples(arm, payload_plant):
    """1 s paper-scenario samples: every fault kind, a force from 0.5 s, a 0.5 kg payload."""
    base = paper_scenario(duration=1.0, metrics_window=(0.2, 1.0),
                          external_force=ExternalForce((5.0, 0.0, 0.0), onset=0.5))
    scenarios = [
        (base, None),
        (dataclasses.replace(base, faults=(
            LossOfEffectiveness(onset=0.3, effectiveness=0.7, inclusive=False),
            LockInPlace(onset=0.7, joints=("joint1",)))), payload_plant),
        (dataclasses.replace(base, faults=(
            BiasFault(onset=0.2, bias=3.0),
            HardOver(onset=0.8, end=0.9, joints=("joint2",), direction=-1.0))), None),
        (dataclasses.replace(base, faults=(FloatFault(onset=0.4, end=0.6),)), payload_plant),
    ]
    return [BatchRun(PAPER_GAINS.controller(kind, arm), sc, plant)
            for kind in CONTROLLER_KINDS for sc, plant in scenarios]


@pytest.fixture(scope="module")
def alone(samples):
    return [simulate(r.controller, r.scenario, plant=r.plant) for r in samples]


def _metric_error(a, b) -> float:
    a, b = a.as_dict(), b.as_dict()
    return max(abs(a[k] - b[k]) / max(abs(a[k]), 1e-300) for k in a if k != "window")


def test_exact_batch_reproduces_simulate_bit_for_bit(samples, alone):
    """Exact mode: every state, command, torque and funnel flag equals simulate()'s, bit for bit."""
    outcomes = simulate_batch(samples, exact=True, record=True)
    for run, ref, out in zip(samples, alone, outcomes):
        assert out.status == "ok"
        for key in STATE_KEYS:
            assert np.array_equal(ref.arrays[key], out.result.arrays[key]), (run.controller.name,
                                                                             key)
        for key in ("disturbance", "disturbance_estimate"):   # one kernel: lumped_disturbance
            assert np.array_equal(out.result.arrays[key], ref.arrays[key]), key
        assert _metric_error(run_metrics(ref, run.scenario.metrics_window), out.metrics) < 1e-12


def test_fast_batch_matches_simulate_to_1e9_for_bc_and_bceso(samples, alone):
    """Fast mode (parallel RNEA/ABA): BC and BCESO trajectories within 1e-9 of simulate()'s."""
    picked = [i for i, r in enumerate(samples) if r.controller.name != "ftbceso"]
    outcomes = simulate_batch([samples[i] for i in picked], record=True)
    for i, out in zip(picked, outcomes):
        ref = alone[i]
        for key in ("q", "v", "e", "tau"):
            scale = max(1.0, np.abs(ref.arrays[key]).max())
            assert np.abs(ref.arrays[key] - out.result.arrays[key]).max() <= 1e-9 * scale, key
        assert np.array_equal(ref.arrays["outside"], out.result.arrays["outside"])


def test_fast_batch_metrics_match_simulate_for_every_controller(samples, alone):
    """Fast mode, streamed metrics: every RunMetrics field within 1e-6 (relative) of simulate()'s.

    (FTBCESO's |e2|^β term is not Lipschitz at e2 = 0, so the discrete loop amplifies
    rounding differences; a one-ulp change of simulate()'s own initial state moves its
    trajectory as much. Exact mode is bit for bit, see the test above.)
    """
    outcomes = simulate_batch(samples)
    for run, ref, out in zip(samples, alone, outcomes):
        m = run_metrics(ref, run.scenario.metrics_window)
        assert out.metrics.funnel_violations == m.funnel_violations
        assert _metric_error(m, out.metrics) < 1e-6, run.controller.name


def test_a_run_gives_the_same_numbers_in_any_batch(samples):
    """Columns are independent: a run's metrics in a batch equal those of the run alone, exactly."""
    together = simulate_batch(samples)
    for run, out in zip(samples[::3], together[::3]):
        solo = simulate_batch([run])[0]
        assert solo.metrics == out.metrics


def test_a_diverging_run_is_reported_like_simulate_and_spares_the_others(arm, samples):
    """A blown-up run is 'diverged' with simulate()'s time, joint, quantity; others are untouched."""
    base = samples[0].scenario
    runaway = BatchRun(samples[0].controller,
                       dataclasses.replace(base, faults=(BiasFault(onset=0.1, bias=1e300),)))
    too_fast = BatchRun(samples[4].controller, dataclasses.replace(base, max_velocity=0.5))
    bad_start = BatchRun(PAPER_GAINS.controller("bc", arm),
                         dataclasses.replace(base, initial_offset=np.array([2.0, 0.0])))
    good = samples[8]
    outcomes = simulate_batch([runaway, good, too_fast, bad_start])
    for run, out in ((runaway, outcomes[0]), (too_fast, outcomes[2])):
        with pytest.raises(SimulationDiverged) as info:
            simulate(run.controller, run.scenario, plant=run.plant)
        assert out.status == "diverged" and out.diverged
        assert (out.error.time, out.error.joint, out.error.quantity) == (
            info.value.time, info.value.joint, info.value.quantity)
        assert out.metrics.ise == np.inf and out.metrics.max_abs_error == np.inf
    assert outcomes[3].status == "error"
    assert isinstance(outcomes[3].error, InitialErrorOutsideFunnel)
    assert outcomes[1].status == "ok"
    assert outcomes[1].metrics == simulate_batch([good])[0].metrics


def test_force_probe_gravity_is_the_jacobian_transpose():
    """The force probe's generalised gravity is J_eeᵀ e_axis (world-aligned linear rows), UR5."""
    robot = ftc_pin.RobotModel.from_example("ur5", load_visuals=False)
    rng = np.random.default_rng(0)
    for _ in range(3):
        q = robot.integrate(np.asarray(robot.home), rng.uniform(-1, 1, robot.nv))
        J = robot.ee_jacobian(q)[:3]
        for axis in range(3):
            probe = force_probe(robot, axis)
            g = pin.computeGeneralizedGravity(probe, probe.createData(), q)
            np.testing.assert_allclose(g, J[axis], atol=1e-12)


@pytest.mark.parametrize("name", ["ur5", "kinova"])
def test_batch_matches_simulate_on_6_dof_arms(name):
    """UR5 and Kinova (continuous joints, nq ≠ nv): exact mode bit for bit, fast within 1e-9."""
    robot = ftc_pin.RobotModel.from_example(name, load_visuals=False)
    sc = default_scenario(robot, duration=0.25)
    sc = dataclasses.replace(sc, external_force=dataclasses.replace(sc.external_force, onset=0.1),
                             faults=(LockInPlace(onset=0.15, joints=(robot.joint_names[1],)),))
    gains = default_gains(robot, sc)
    runs = [BatchRun(gains.controller(kind, robot), sc) for kind in ("bc", "ftbceso")]
    exact = simulate_batch(runs, exact=True, record=True)
    fast = simulate_batch(runs, record=True)
    for run, ex, fa in zip(runs, exact, fast):
        ref = simulate(run.controller, sc)
        for key in ("q", "v", "u", "tau", "x_hat"):
            assert np.array_equal(ref.arrays[key], ex.result.arrays[key]), key
            scale = max(1.0, np.abs(ref.arrays[key]).max())
            assert np.abs(ref.arrays[key] - fa.result.arrays[key]).max() <= 1e-9 * scale, key
