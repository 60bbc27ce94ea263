"""The controller port: a law added as one module + one registration runs everywhere."""

from __future__ import annotations

import subprocess
import sys
from typing import NamedTuple

import numpy as np
import pytest
import toy_law  # noqa: F401  (registers "toy_pd")

from ftc_pin import PAPER_GAINS, paper_scenario, simulate
from ftc_pin._numba import njit
from ftc_pin.campaign import Campaign, read_table
from ftc_pin.campaign.run import run_campaign
from ftc_pin.campaign.source import RobotSource
from ftc_pin.control.observer import ObserverGains
from ftc_pin.control.port import Controller, apply_law, control_input, register_kernel
from ftc_pin.control.registry import controller_names, parse_controllers, register_controller
from ftc_pin.exceptions import InvalidParameter, InvalidType, SimulationDiverged
from ftc_pin.sim.stepper import ControllerStepper


def test_registry_lists_the_toy_after_the_paper_laws():
    names = controller_names()
    assert names[:3] == ("bc", "bceso", "ftbceso")
    assert "toy_pd" in names
    assert parse_controllers("all") == names
    assert parse_controllers("toy_pd, bc") == ("toy_pd", "bc")
    with pytest.raises(InvalidParameter, match="unknown controller 'pid'"):
        parse_controllers("bc,pid")


@pytest.mark.parity
def test_toy_runs_bit_identical_in_both_engines(two_link_urdf_model):
    two_link = two_link_urdf_model
    controller = PAPER_GAINS.controller("toy_pd", two_link)
    scenario = paper_scenario(duration=0.3)
    fast = simulate(controller, scenario, engine="compiled")
    slow = simulate(PAPER_GAINS.controller("toy_pd", two_link), scenario, engine="python")
    for key in ("q", "v", "u", "tau", "x_hat", "z", "e"):
        assert np.array_equal(getattr(fast, key), getattr(slow, key)), key
    # the law wrote e1 as its error coordinate and G − Kp e − Kd ė as its command
    assert np.array_equal(fast.z, fast.e)
    k = 100
    q, v = fast.q[k], fast.v[k]
    G = two_link.gravity(q)
    expected = G - 400.0 * fast.e[k] - 40.0 * (v - fast.v_ref[k])
    np.testing.assert_allclose(fast.u[k], np.clip(expected, -100, 100), rtol=0, atol=1e-9)


def test_toy_law_state_advances_in_place(two_link_urdf_model):
    two_link = two_link_urdf_model
    controller = PAPER_GAINS.controller("toy_pd", two_link)
    state = controller.initial_law_state(np.zeros(2), np.zeros(2))
    terms = two_link.dynamics_terms(np.zeros(2), np.zeros(2))
    x = control_input(2, dt=0.25, M=terms.mass_matrix, C=terms.coriolis_matrix, G=terms.gravity)
    for _ in range(3):
        controller.evaluate(x, state)
    np.testing.assert_array_equal(state, np.full((1, 2), 0.75))


def test_toy_in_a_four_run_campaign_on_a_process_pool(tmp_path):
    camp = Campaign.create(RobotSource("paper"), controllers=("toy_pd", "ftbceso"), runs=4,
                           seed=3, batch_size=1,
                           scenario=paper_scenario(duration=1.0, metrics_window=(0.2, 1.0)))
    assert "toy_law" in camp.law_modules
    result = run_campaign(camp, tmp_path, workers=2, plots=False)
    toy = [r for r in read_table(result.table) if r["controller"] == "toy_pd"]
    assert len(toy) == 4, toy
    assert all(r["status"] in ("ok", "diverged") for r in toy), [r["error"] for r in toy]


def test_simulate_refuses_what_is_not_a_controller(two_link_urdf_model):
    two_link = two_link_urdf_model
    with pytest.raises(InvalidType, match="controller built for an arm"):
        simulate("ftbceso", paper_scenario(duration=0.1))
    with pytest.raises(InvalidType, match="needs a Scenario"):
        simulate(PAPER_GAINS.controller("bc", two_link), None)


class PlainParams(NamedTuple):
    kp: np.ndarray


def plain_law(x, p, memory, out):
    """PD + gravity as plain Python (no njit): only the Python engine can call it."""
    for i in range(x.e.shape[0]):
        out[0, i] = x.G[i] - p.kp[i] * x.e[i] - 40.0 * (x.v[i] - x.v_ref[i])


class HalfParams(NamedTuple):
    kp: np.ndarray


@njit(cache=True)
def half_law(x, p, memory, out):
    """Writes the first joint's command only: the second is left as the buffer held it."""
    out[0, 0] = x.G[0] - p.kp[0] * x.e[0]


register_kernel(PlainParams, plain_law)
register_kernel(HalfParams, half_law)


def _law(model, name, params):
    return Controller(model, name=name, params=params, funnel=PAPER_GAINS.funnel,
                      observer_gains=ObserverGains(PAPER_GAINS.eso_bandwidth))


def test_a_plain_python_kernel_runs_by_default_and_is_refused_by_the_compiled_engine(
        two_link_urdf_model):
    """The default engine ended in numba's 74-line TypingError, then in a refusal; now "auto"
    runs a plain-Python law in the Python engine, and engine="compiled" refuses it in one line
    naming the fixes (njit, or engine='python')."""
    controller = _law(two_link_urdf_model, "plain_pd", PlainParams(np.full(2, 400.0)))
    scenario = paper_scenario(duration=0.05)
    for run in (lambda: simulate(controller, scenario, engine="compiled"),
                lambda: ControllerStepper(controller, scenario, engine="compiled")):
        with pytest.raises(InvalidParameter, match="plain Python function") as info:
            run()
        message = str(info.value)
        assert "\n" not in message and "njit" in message and "engine='python'" in message
    result = simulate(controller, scenario, engine="python")
    assert np.all(np.isfinite(result.u)) and np.abs(result.u).max() > 0
    assert np.array_equal(simulate(controller, scenario).u, result.u)
    stepper = ControllerStepper(controller, scenario)
    q0, v0 = scenario.initial_state(two_link_urdf_model)
    assert np.array_equal(stepper.step(0.0, q0, v0), result.u[0])


def test_a_command_entry_the_kernel_leaves_unwritten_stops_the_run(two_link_urdf_model):
    """The law's output was np.empty: an unwritten entry sent stale memory (4.7e-310 …) as
    torque and the run said "ok". The buffer is NaN on entry in both engines: the run stops,
    naming the law and the joint."""
    controller = _law(two_link_urdf_model, "half_pd", HalfParams(np.full(2, 400.0)))
    with pytest.raises(SimulationDiverged, match="half_pd law's commanded torque u of joint "
                                                 "'joint2' is not finite"):
        simulate(controller, paper_scenario(duration=0.05), engine="python")

    @njit
    def compiled_call(p, x, out):      # the compiled engine's path: apply_law's overload
        apply_law(p, x, np.zeros((1, 2)), out)

    x = control_input(2, dt=0.001)
    out = np.zeros((2, 2))
    compiled_call(controller.law_params, x, out)
    assert out[0, 0] == 0.0 and np.isnan(out[0, 1]) and out[1].tolist() == [0.0, 0.0]
    out = np.zeros((2, 2))
    apply_law(controller.law_params, x, np.zeros((1, 2)), out)
    assert out[0, 0] == 0.0 and np.isnan(out[0, 1])


@pytest.mark.slow
def test_an_unwritten_command_entry_stops_the_compiled_run_as_the_python_one(
        two_link_urdf_model):
    controller = _law(two_link_urdf_model, "half_pd", HalfParams(np.full(2, 400.0)))
    messages = []
    for engine in ("compiled", "python"):
        with pytest.raises(SimulationDiverged, match="half_pd") as info:
            simulate(controller, paper_scenario(duration=0.05), engine=engine)
        messages.append(str(info.value))
    assert messages[0] == messages[1]


@pytest.mark.parametrize("name", ["my law", "my-law", "My_law", "2pid", "pid,pd", "", "all"])
def test_a_controller_name_is_a_lower_case_identifier(name):
    """Names with spaces (or commas, dashes) were accepted: they name files, table columns and
    the command line's comma-separated lists."""
    with pytest.raises(InvalidParameter, match="lower-case identifier"):
        register_controller(name, toy_law.build_toy_pd, summary="x", reference="y")


def test_registering_a_shipped_name_first_leaves_the_registry_whole():
    """In a fresh interpreter: registering 'ctc' before any look-up was accepted, and loading
    the shipped laws then failed at computed_torque for the rest of the process (the later laws
    never registered). Now the shipped laws load first: the name is refused, every law is there."""
    code = (
        "from ftc_pin.control import registry\n"
        "from ftc_pin.exceptions import InvalidParameter\n"
        "try:\n"
        "    registry.register_controller('ctc', lambda m, g, r: None, summary='mine', "
        "reference='me')\n"
        "    print('accepted')\n"
        "except InvalidParameter as exc:\n"
        "    print('refused:', exc)\n"
        "print(','.join(registry.controller_names()))\n"
        "print(registry.controller_entry('ctc').module)\n")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stderr
    refused, names, module = run.stdout.strip().splitlines()
    assert refused.startswith("refused: controller 'ctc' is registered already"), refused
    assert "another name" in refused
    assert set(names.split(",")) >= {"bc", "bceso", "ftbceso", "pdg", "ctc", "ladrc", "smc",
                                     "stsmc", "nftsm", "ppc"}, names
    assert module == "ftc_pin.control.baselines.computed_torque"
