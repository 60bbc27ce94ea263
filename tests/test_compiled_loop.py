"""The compiled engine: Pinocchio's C++ through the shim; the same trajectory as the Python loop.

Expectations come from the readable implementation: Pinocchio's Python calls
for the dynamics, ``simulate(..., engine="python")`` for the trajectories.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_configuration

import ftc_pin
import ftc_pin.model.native_kernel as native_kernel
from ftc_pin.control.reference import SinusoidReference
from ftc_pin.exceptions import InvalidParameter, NativeKernelUnavailable, SimulationDiverged
from ftc_pin.model.native_kernel import NativeModel
from ftc_pin.plant.actuators import BiasFault, FloatFault, HardOver, LockInPlace, LossOfEffectiveness
from ftc_pin.plant.disturbances import ExternalForce
from ftc_pin.presets.arms import default_gains, default_scenario
from ftc_pin.presets.paper import PAPER_GAINS, paper_robot
from ftc_pin.sim.scenario import Scenario, paper_scenario
from ftc_pin.sim.simulator import simulate

TRAJECTORY_KEYS = ("q", "v", "u", "tau", "x_hat", "e", "z", "disturbance",
                   "disturbance_estimate", "outside")

pytestmark = pytest.mark.parity  # the engine-parity tests (run twice in CI: docs/design.md §4.1)


@pytest.fixture(scope="module")
def two_link():
    return paper_robot()


@pytest.mark.parametrize("arm", ["ur5", "panda", "z1", "kinova"])
def test_native_dynamics_are_pinocchio(arm, arm_models):
    """ABA, M, C, G of the rebuilt model equal Pinocchio's Python calls (to the last bits)."""
    robot = arm_models[arm]
    native = NativeModel(robot)
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = random_configuration(robot, rng)
        v, tau = rng.normal(size=robot.nv), rng.normal(size=robot.nv)
        M, C, G = native.dynamics_terms(q, v)
        terms = robot.fast_dynamics_terms(q, v)
        for ours, theirs in ((M, terms.mass_matrix), (C, terms.coriolis_matrix),
                             (G, terms.gravity),
                             (native.forward_dynamics(q, v, tau),
                              pin.aba(robot.model, robot.data, q, v, tau, pin.Convention.WORLD))):
            np.testing.assert_allclose(ours, theirs, rtol=1e-13, atol=1e-13 * np.abs(theirs).max())
        assert np.array_equal(native.linear_jacobian(q), robot.ee_jacobian(q)[:3])
        dq = 0.1 * rng.normal(size=robot.nv)
        q2 = native.integrate(q, dq)
        np.testing.assert_array_equal(q2, robot.integrate(q, dq))
        np.testing.assert_allclose(native.difference(q, q2), robot.difference(q, q2), atol=1e-14)


def test_native_two_link_is_bit_identical(two_link):
    """On the paper's arm the shim and the Python bindings give the very same numbers."""
    native = NativeModel(two_link)
    rng = np.random.default_rng(3)
    for _ in range(50):
        q, v, tau = rng.uniform(-3, 3, 2), rng.normal(size=2), rng.normal(size=2)
        terms = two_link.fast_dynamics_terms(q, v)
        M, C, G = native.dynamics_terms(q, v)
        assert np.array_equal(M, terms.mass_matrix) and np.array_equal(C, terms.coriolis_matrix)
        assert np.array_equal(G, terms.gravity)
        assert np.array_equal(native.forward_dynamics(q, v, tau),
                              two_link.fast_forward_dynamics(q, v, tau))


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["bc", "bceso", "ftbceso"])
def test_paper_run_is_bit_identical_in_both_engines(kind, two_link):
    """The 30 s paper scenario (faults, saturation, friction, force): the engines agree exactly."""
    controller = PAPER_GAINS.controller(kind, two_link)
    scenario = paper_scenario() if kind == "ftbceso" else paper_scenario(duration=16.0)
    fast = simulate(controller, scenario, engine="compiled")
    slow = simulate(controller, scenario, engine="python")
    for key in TRAJECTORY_KEYS:
        assert np.array_equal(fast.arrays[key], slow.arrays[key]), key


def _faults(robot, kinds):
    names, limits = robot.joint_names, robot.effort_limit
    every = (LossOfEffectiveness(0.2, effectiveness=0.5),
             BiasFault(0.3, bias=0.05 * limits[0], joints=(names[0],)),
             LockInPlace(0.4, joints=(names[1],), end=0.7),
             FloatFault(0.5, joints=(names[2],), end=0.6),
             HardOver(0.6, joints=(names[0],), direction=-1.0, end=0.62))
    return tuple(f for f in every if type(f).__name__ in kinds)


ALL_FAULTS = ("LossOfEffectiveness", "BiasFault", "LockInPlace", "FloatFault", "HardOver")


# Kinova's float and hard-over runs diverge (in both engines): its ESO blows up after the
# funnel exit they cause, the known issue of the paper's ESO fed the commanded u.
@pytest.mark.parametrize("arm, kinds, direction", [("ur5", ALL_FAULTS, (1.0, -0.6, 0.4)),
                                                   ("kinova", ALL_FAULTS[:3], (1.0, 0.0, 0.0))])
def test_fault_kinds_and_force_agree_across_engines(arm, kinds, direction, arm_models):
    """UR5 (every fault kind) and Kinova (continuous joints, nq != nv), friction and force:
    the engines agree exactly."""
    robot = arm_models[arm]
    base = default_scenario(robot)
    push = np.abs(base.external_force.force).max()
    scenario = dataclasses.replace(
        base, duration=1.0, metrics_window=(0.0, 1.0), faults=_faults(robot, kinds),
        external_force=ExternalForce(force=push * np.array(direction), onset=0.25,
                                     end=0.8))
    assert scenario.friction is not None
    controller = default_gains(robot, scenario).controller("ftbceso", robot)
    fast = simulate(controller, scenario, engine="compiled")
    slow = simulate(controller, scenario, engine="python")
    tau = slow.arrays["tau"]
    k_lock = np.searchsorted(slow.arrays["t"], 0.4 - 1e-9)
    assert np.all(tau[k_lock:700, 1] == tau[k_lock - 1, 1])     # lock-in-place holds its torque
    if "FloatFault" in kinds:
        assert np.all(tau[500:600, 2] == 0.0)                   # float
    for key in TRAJECTORY_KEYS:
        assert np.array_equal(fast.arrays[key], slow.arrays[key]), key


def test_both_engines_report_the_same_divergence(two_link):
    """A run that blows up raises the same SimulationDiverged from either engine."""
    # ω = 40 rad/s with Euler at 50 ms (ω dt = 2) is outside the ESO's stability region
    controller = dataclasses.replace(PAPER_GAINS, eso_bandwidth=40.0).controller("bceso", two_link)
    for scenario in (paper_scenario(duration=2.0, max_velocity=0.5),
                     paper_scenario(duration=2.0, dt=0.05, integrator="euler")):
        errors = []
        for engine in ("compiled", "python"):
            with pytest.raises(SimulationDiverged) as info:
                simulate(controller, scenario, engine=engine)
            errors.append(str(info.value))
        assert errors[0] == errors[1]


def test_non_finite_torque_is_reported_by_the_compiled_engine(two_link):
    """u = inf (absurd gain) stops the run naming the commanded torque, as the Python loop does."""
    gains = dataclasses.replace(PAPER_GAINS, k20=1e308)
    controller = gains.controller("bc", two_link)
    scenario = paper_scenario(duration=0.5)
    messages = []
    for engine in ("compiled", "python"):
        with pytest.raises(SimulationDiverged, match="commanded torque") as info:
            simulate(controller, scenario, engine=engine)
        messages.append(str(info.value))
    assert messages[0] == messages[1]


def test_unknown_engine(two_link):
    with pytest.raises(InvalidParameter, match="engine"):
        simulate(PAPER_GAINS.controller("bc", two_link), paper_scenario(duration=0.05),
                 engine="cuda")


def test_closed_form_arm_runs_compiled_too(two_link, two_link_closed_form):
    """Appendix A in closed form: both engines agree exactly, and the Pinocchio arm's run
    agrees with it to the models' round-off (a check of the shim against the paper)."""
    scenario = paper_scenario(duration=12.0)
    closed = PAPER_GAINS.controller("bceso", two_link_closed_form)
    fast = simulate(closed, scenario, engine="compiled")
    slow = simulate(closed, scenario, engine="python")
    for key in TRAJECTORY_KEYS:
        assert np.array_equal(fast.arrays[key], slow.arrays[key]), key
    urdf = simulate(PAPER_GAINS.controller("bceso", two_link), scenario, engine="compiled")
    np.testing.assert_allclose(urdf.arrays["q"], fast.arrays["q"], atol=1e-9)
    with pytest.raises(NativeKernelUnavailable, match="Pinocchio model"):
        NativeModel(two_link_closed_form)


def test_a_helical_joint_runs_in_the_compiled_engine(two_link):
    """A helical joint (the old joint-by-joint rebuild refused it): the exact model runs, as in Python."""
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelHZ(0.1), pin.SE3.Identity(), "screw")
    model.appendBodyToJoint(j, pin.Inertia.FromBox(1.0, 0.1, 0.1, 0.1), pin.SE3.Identity())
    model.addFrame(pin.Frame("tip", j, 0, pin.SE3.Identity(), pin.OP_FRAME))
    model.effortLimit[:] = 50.0
    robot = ftc_pin.RobotModel(model, name="screw", end_effector="tip")
    NativeModel(robot)
    scenario = Scenario(duration=0.05, initial_offset=np.array([0.1]),
                        reference=SinusoidReference())
    gains = dataclasses.replace(PAPER_GAINS, k10=5.0, k20=5.0, k11=0.1, k21=0.1,
                                eso_bandwidth=5.0, z_weight=1.0)
    fast = simulate(gains.controller("ftbceso", robot), scenario, engine="compiled")
    slow = simulate(gains.controller("ftbceso", robot), scenario, engine="python")
    np.testing.assert_allclose(fast.arrays["q"], slow.arrays["q"], rtol=0, atol=1e-12)


def test_progress_is_reported_by_the_compiled_engine(two_link):
    seen = []
    simulate(PAPER_GAINS.controller("ftbceso", two_link), paper_scenario(duration=0.5),
             engine="compiled", progress=seen.append)
    assert seen == sorted(seen) and seen[-1] == 1.0 and len(seen) >= 50


def test_missing_compiler_is_a_clear_error(tmp_path, monkeypatch):
    """No C++ compiler: NativeKernelUnavailable says so and names the fallback."""
    monkeypatch.setenv("FTC_PIN_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(native_kernel.shutil, "which", lambda name: None)
    with pytest.raises(NativeKernelUnavailable, match="compiler.*engine='python'"):
        native_kernel.library_path()


def test_compile_errors_are_reported(tmp_path, monkeypatch):
    """A source that does not compile: the error carries the compiler's message."""
    monkeypatch.setenv("FTC_PIN_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(native_kernel, "_source", lambda: b"this is not C++;\n")
    with pytest.raises(NativeKernelUnavailable, match="(?s)failed.*error"):
        native_kernel.library_path()
    assert not list(tmp_path.glob("*.so"))
