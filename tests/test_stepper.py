"""The step API (issue 25): the simulator's own compiled step, one call per period."""

from __future__ import annotations

import numpy as np
import pytest

import ftc_pin
from ftc_pin.exceptions import FtcPinError, InvalidParameter, InvalidState, InvalidType
from ftc_pin.sim.stepper import ControllerStepper


@pytest.fixture(scope="module")
def sampled_run(two_link_urdf_model):
    scenario = ftc_pin.paper_scenario(duration=0.6)
    controller = ftc_pin.PAPER_GAINS.controller("ftbceso", two_link_urdf_model)
    result = ftc_pin.simulate(controller, scenario, observer="sampled")
    return controller, scenario, result


@pytest.mark.parity
@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_stepping_with_the_simulators_states_gives_its_commands_bit_for_bit(sampled_run,
                                                                            engine):
    controller, scenario, result = sampled_run
    stepper = ControllerStepper(controller, scenario, engine=engine)
    u = np.array([stepper.step(t, q, v) for t, q, v in zip(result.t, result.q, result.v)])
    assert np.array_equal(u, result.u)
    x1, x2, x3 = stepper.observer_state
    assert np.all(np.isfinite(x3))


def test_the_sampled_eso_differs_from_the_continuous_one_but_little(sampled_run):
    """Sampling the ESO's measurement changes the run at O(dt), not its outcome."""
    controller, scenario, sampled = sampled_run
    continuous = ftc_pin.simulate(controller, scenario)
    gap = np.abs(sampled.q - continuous.q).max()
    assert 0 < gap < 1e-3, gap
    assert sampled.metadata["observer"] == "sampled"
    assert continuous.metadata["observer"] == "continuous"


def test_a_registered_baseline_steps_too(two_link_urdf_model):
    import toy_law  # noqa: F401  (registers "toy_pd")

    scenario = ftc_pin.paper_scenario(duration=0.2)
    controller = ftc_pin.PAPER_GAINS.controller("toy_pd", two_link_urdf_model)
    run = ftc_pin.simulate(controller, scenario, observer="sampled")
    stepper = ControllerStepper(controller, scenario)
    u = np.array([stepper.step(t, q, v) for t, q, v in zip(run.t, run.q, run.v)])
    assert np.array_equal(u, run.u)


def test_bad_calls_are_one_line(sampled_run):
    controller, scenario, _ = sampled_run
    stepper = ControllerStepper(controller, scenario)
    with pytest.raises(InvalidParameter, match="k·dt"):
        stepper.step(0.0005, np.zeros(2), np.zeros(2))
    with pytest.raises(InvalidParameter, match="beyond the scenario"):
        stepper.step(10.0, np.zeros(2), np.zeros(2))
    with pytest.raises(InvalidParameter, match="beyond the scenario"):   # t/dt overflows
        stepper.step(1e308, np.zeros(2), np.zeros(2))
    with pytest.raises(InvalidParameter, match="entries"):
        stepper.step(0.0, np.zeros(3), np.zeros(2))
    with pytest.raises(InvalidParameter, match="finite"):
        stepper.step(0.0, np.array([np.nan, 0.0]), np.zeros(2))
    with pytest.raises(InvalidType):
        ControllerStepper("ftbceso", scenario)


def test_the_step_api_diagnoses_and_accommodates_as_the_simulator(two_link_urdf_model):
    """The paper's faults (a loss of effectiveness of both joints at 15 s, then a bias) with
    accommodation on: stepping with the sampled run's states gives its commands bit for bit
    and the same diagnoses, and the findings are readable after each call."""
    from ftc_pin.control.recovery import Recovery

    scenario = ftc_pin.paper_scenario(duration=16.0)
    controller = ftc_pin.PAPER_GAINS.controller("ftbceso", two_link_urdf_model,
                                                recovery=Recovery.accommodating())
    run = ftc_pin.simulate(controller, scenario, observer="sampled")
    assert run.diagnoses, "the paper's faults are diagnosed"
    stepper = ControllerStepper(controller, scenario)
    u = np.array([stepper.step(t, q, v) for t, q, v in zip(run.t, run.q, run.v)])
    assert np.array_equal(u, run.u)
    assert stepper.diagnoses == run.diagnoses
    now = stepper.diagnosis
    assert set(now) == {"joint1", "joint2"}
    assert all(abs(d["effectiveness"] - 0.6) < 0.01 for d in now.values()), now


def _one_line(info) -> str:
    message = str(info.value)
    assert "\n" not in message and isinstance(info.value, FtcPinError)
    return message


def test_times_that_repeat_go_back_or_skip_periods_are_refused(two_link_urdf_model):
    """Each call advances the ESO by one period: a repeated time, one going back, and calls
    every 10 ms on a 1 ms scenario (a 100 Hz loop) were taken, the ESO a period per call. Each
    is refused in one line (the period and how to set it), and nothing has advanced: the next
    period's call gives what an unbroken sequence gives."""
    controller = ftc_pin.PAPER_GAINS.controller("ftbceso", two_link_urdf_model)
    scenario = ftc_pin.paper_scenario(duration=0.05)
    q, v = scenario.initial_state(two_link_urdf_model)
    stepper = ControllerStepper(controller, scenario, engine="python")
    stepper.step(0.0, q, v)
    stepper.step(0.001, q, v)
    with pytest.raises(InvalidParameter, match="not after the last call") as info:
        stepper.step(0.001, q, v)
    _one_line(info)
    with pytest.raises(InvalidParameter, match="not after the last call"):
        stepper.step(0.0, q, v)
    with pytest.raises(InvalidParameter, match="9 periods after") as info:
        stepper.step(0.01, q, v)
    assert "dt = 0.001 s" in _one_line(info) and "paper_scenario(dt=" in str(info.value)
    u = stepper.step(0.002, q, v)
    again = ControllerStepper(controller, scenario, engine="python")
    for t in (0.0, 0.001):
        again.step(t, q, v)
    assert np.array_equal(u, again.step(0.002, q, v))
    stepper.reset()                     # a fresh start may begin anywhere on the grid
    stepper.step(0.0, q, v)


@pytest.mark.parametrize("t", [float("nan"), float("inf"), -float("inf")])
def test_a_time_that_is_not_finite_is_refused(sampled_run, t):
    """step(nan) raised ValueError, step(inf) OverflowError (from int(round(t / dt)))."""
    controller, scenario, _ = sampled_run
    stepper = ControllerStepper(controller, scenario, engine="python")
    with pytest.raises(InvalidState, match="finite") as info:
        stepper.step(t, np.zeros(2), np.zeros(2))
    _one_line(info)


def test_a_continuous_joints_cos_sin_off_the_unit_circle_is_refused(tmp_path):
    """(cos θ, sin θ) = (0, 0) or (0.5, 0.5) was taken and the command saturated; refused in one
    line. A pair within 1e-6 of the unit circle is put on it: the command of θ itself."""
    from pathlib import Path

    text = Path(ftc_pin.two_link_urdf()).read_text().replace(
        'name="joint2" type="revolute"', 'name="joint2" type="continuous"')
    (tmp_path / "cont.urdf").write_text(text)
    arm = ftc_pin.RobotModel.from_urdf(tmp_path / "cont.urdf")
    assert (arm.nq, arm.nv) == (3, 2)
    controller = ftc_pin.PAPER_GAINS.controller("ftbceso", arm)
    scenario = ftc_pin.paper_scenario(duration=0.05)
    q, v = scenario.initial_state(arm)
    for bad in ((0.0, 0.0), (0.5, 0.5)):
        stepper = ControllerStepper(controller, scenario, engine="python")
        with pytest.raises(InvalidState, match="joint2.*unit circle") as info:
            stepper.step(0.0, [q[0], *bad], v)
        _one_line(info)
    near = ControllerStepper(controller, scenario, engine="python")
    exact = ControllerStepper(controller, scenario, engine="python")
    u_near = near.step(0.0, [q[0], q[1] * (1 + 5e-7), q[2] * (1 + 5e-7)], v)
    np.testing.assert_allclose(u_near, exact.step(0.0, q, v), rtol=1e-12)


def test_accommodation_without_the_diagnoser_is_refused(sampled_run, two_link_urdf_model):
    """The step API took an accommodating controller with the diagnoser off (nothing
    accommodated); refused in one line, as simulate() and the command line refuse it."""
    from ftc_pin.control.recovery import Recovery
    from ftc_pin.sim.diagnosis import DiagnosisSettings

    _, scenario, _ = sampled_run
    controller = ftc_pin.PAPER_GAINS.controller("ftbceso", two_link_urdf_model,
                                                recovery=Recovery.accommodating())
    with pytest.raises(InvalidParameter, match="not both") as info:
        ControllerStepper(controller, scenario, engine="python",
                          diagnosis=DiagnosisSettings(enabled=False))
    assert "DiagnosisSettings(enabled=False)" in _one_line(info)


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_a_reference_given_at_each_call_is_the_reference_followed(sampled_run, engine):
    """desired=… at every call gives the commands of the stepper built on that reference."""
    from ftc_pin.sim.simulator import tabulate_reference
    from ftc_pin.sim.stepper import DesiredState

    controller, scenario, result = sampled_run
    model = controller.model
    hold = ftc_pin.WaypointReference(points=[[0.0, 0.0], [0.2, -0.1]], times=[0.0, 0.5])
    built = ControllerStepper(controller, scenario, engine=engine, reference=hold)
    called = ControllerStepper(controller, scenario, engine=engine)
    table = tabulate_reference(scenario.tracking(hold), model, scenario.times())
    u_built, u_called = [], []
    for k, (t, q, v) in enumerate(zip(result.t, result.q, result.v)):
        u_built.append(built.step(t, q, v))
        u_called.append(called.step(t, q, v, desired=DesiredState(table.q[k], table.v[k],
                                                                  table.a[k])))
    assert np.array_equal(np.array(u_built), np.array(u_called))
    assert not np.array_equal(np.array(u_built), result.u)     # not the scenario's reference


def test_the_stepper_on_a_reference_object_matches_the_simulator_on_it(sampled_run):
    controller, scenario, _ = sampled_run
    path = ftc_pin.WaypointReference(points=[[0.0, 0.0], [0.2, -0.1]], times=[0.0, 0.5])
    run = ftc_pin.simulate(controller, scenario.tracking(path), observer="sampled")
    stepper = ControllerStepper(controller, scenario, reference=path)
    u = np.array([stepper.step(t, q, v) for t, q, v in zip(run.t, run.q, run.v)])
    assert np.array_equal(u, run.u)


def test_a_bad_desired_state_is_one_line_and_nothing_advances(sampled_run):
    from ftc_pin.sim.stepper import DesiredState

    controller, scenario, result = sampled_run
    stepper = ControllerStepper(controller, scenario)
    q, v = result.q[0], result.v[0]
    good = DesiredState(np.zeros(2), np.zeros(2), np.zeros(2))
    with pytest.raises(InvalidType, match="DesiredState"):
        stepper.step(0.0, q, v, desired=(np.zeros(2), np.zeros(2), np.zeros(2)))
    with pytest.raises(InvalidParameter, match="desired.v must have 2 entries"):
        stepper.step(0.0, q, v, desired=good._replace(v=np.zeros(3)))
    with pytest.raises(InvalidParameter, match="desired.a must be finite"):
        stepper.step(0.0, q, v, desired=good._replace(a=[0.0, np.nan]))
    with pytest.raises(InvalidType, match="desired.q must be 2 numbers"):
        stepper.step(0.0, q, v, desired=good._replace(q="up"))
    first = stepper.step(0.0, q, v, desired=good)         # t = 0 is still the next call
    assert np.all(np.isfinite(first))
