"""The step API (issue 25): the simulator's own compiled step, one call per period."""

from __future__ import annotations

import numpy as np
import pytest

import ftc_pin
from ftc_pin.exceptions import InvalidParameter, InvalidType
from ftc_pin.sim.stepper import ControllerStepper


@pytest.fixture(scope="module")
def sampled_run(two_link_urdf_model):
    scenario = ftc_pin.paper_scenario(duration=0.6)
    controller = ftc_pin.PAPER_GAINS.controller("ftbceso", two_link_urdf_model)
    result = ftc_pin.simulate(controller, scenario, observer="sampled")
    return controller, scenario, result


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
