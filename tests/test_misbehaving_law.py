"""A controller that misbehaves is a result, not a crash: named, with the step, the rest kept."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from typing import NamedTuple

import numpy as np
import pytest
from numba import njit

from ftc_pin import PAPER_GAINS, paper_scenario, simulate
from ftc_pin.campaign import Campaign, read_table
from ftc_pin.campaign.run import run_campaign
from ftc_pin.campaign.source import RobotSource
from ftc_pin.control import port
from ftc_pin.control.observer import ObserverGains
from ftc_pin.control.port import Controller, register_kernel
from ftc_pin.exceptions import ControllerFailed, SimulationDiverged
from ftc_pin.sim.stepper import ControllerStepper

FAIL_AT = 0.05      # [s] every law below misbehaves from this time on


class RaisingParams(NamedTuple):
    kp: np.ndarray


class ShapeParams(NamedTuple):
    kp: np.ndarray


class NanParams(NamedTuple):
    kp: np.ndarray


class SlowParams(NamedTuple):
    kp: np.ndarray


def _pd(p, e1, v, xd_dot, G, out):
    out[0] = G - p.kp * e1 - 40.0 * (v - xd_dot)
    out[1] = e1


def raising_law(x, p, memory, out):
    if x.t >= FAIL_AT:
        raise KeyError("gain table")
    _pd(p, x.e, x.v, x.v_ref, x.G, out)


def shape_law(x, p, memory, out):
    _pd(p, x.e, x.v, x.v_ref, x.G, out)
    if x.t >= FAIL_AT:
        out[0] = np.zeros(x.e.shape[0] + 3)


def nan_law(x, p, memory, out):
    _pd(p, x.e, x.v, x.v_ref, x.G, out)
    if x.t >= FAIL_AT:
        out[0, 1] = np.nan


def slow_law(x, p, memory, out):
    _pd(p, x.e, x.v, x.v_ref, x.G, out)
    if x.t >= FAIL_AT:
        time.sleep(0.06)


for _cls, _law in ((RaisingParams, raising_law), (ShapeParams, shape_law),
                   (NanParams, nan_law), (SlowParams, slow_law)):
    register_kernel(_cls, _law)


def _controller(model, name, cls):
    return Controller(model, name=name, params=cls(np.full(model.nv, 400.0)),
                      funnel=PAPER_GAINS.funnel,
                      observer_gains=ObserverGains(PAPER_GAINS.eso_bandwidth))


@pytest.mark.parametrize("name, cls, says", [
    ("raising", RaisingParams, r"raising_law \(test_misbehaving_law.py:\d+\) raised KeyError: "
                               r"'gain table' at t = 0.05 s"),
    ("shape", ShapeParams, r"shape_law \(test_misbehaving_law.py:\d+\) raised ValueError: could "
                           r"not broadcast .* at t = 0.05 s"),
])
def test_a_law_that_raises_stops_the_run_named_with_the_step(two_link_urdf_model, name, cls,
                                                             says):
    controller = _controller(two_link_urdf_model, name, cls)
    scenario = paper_scenario(duration=0.2)
    with pytest.raises(ControllerFailed, match=f"the {name} controller's law " + says) as info:
        simulate(controller, scenario)
    assert "\n" not in str(info.value) and info.value.exit_code == 1
    kept = simulate(controller, scenario, on_divergence="record", progress=lambda f: None)
    assert kept.divergence is not None and kept.divergence.quantity == "the controller's law"
    assert kept.divergence.t == pytest.approx(FAIL_AT)
    assert kept.t[-1] < FAIL_AT and np.all(np.isfinite(kept.u))        # up to the step before
    with pytest.raises(ControllerFailed, match=says):
        stepper = ControllerStepper(controller, scenario)
        q, v = scenario.initial_state(two_link_urdf_model)
        for k in range(100):
            stepper.step(k * scenario.dt, q, v)


def test_a_law_that_writes_nan_is_a_divergence_naming_the_joint(two_link_urdf_model):
    controller = _controller(two_link_urdf_model, "nan_pd", NanParams)
    with pytest.raises(SimulationDiverged, match="nan_pd law's commanded torque u of joint "
                                                 "'joint2' is not finite"):
        simulate(controller, paper_scenario(duration=0.2))


def test_a_law_slower_than_its_limit_stops_the_run(two_link_urdf_model, monkeypatch):
    monkeypatch.setattr(port, "LAW_STEP_LIMIT", 0.05)
    controller = _controller(two_link_urdf_model, "slow_pd", SlowParams)
    with pytest.raises(ControllerFailed, match=r"slow_pd controller's law slow_law .* took "
                                               r"0.0\d+ s for one step \(the limit of a "
                                               r"plain-Python law is 0.05 s\) at t = 0.05 s"):
        simulate(controller, paper_scenario(duration=0.2))


LAW_FILE = '''
from typing import NamedTuple
import numpy as np
from ftc_pin import Controller, ObserverGains, register_controller, register_kernel

class BrokenParams(NamedTuple):
    kp: np.ndarray

def law(x, p, memory, out):
    if x.t >= 0.05:
        raise RuntimeError("my law broke")
    out[0] = x.G - p.kp * x.e
    out[1] = x.e

def build(model, gains, recovery):
    return Controller(model, name="broken", params=BrokenParams(np.full(model.nv, 400.0)),
                      funnel=gains.funnel, observer_gains=ObserverGains(gains.eso_bandwidth),
                      recovery=recovery)

register_kernel(BrokenParams, law)
register_controller("broken", build, summary="raises after 50 ms", reference="test")
'''


def test_simulate_keeps_the_others_and_says_which_law_failed(tmp_path):
    path = tmp_path / "broken_law.py"
    path.write_text(LAW_FILE)
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "ftc_pin", "simulate", "--paper", "-q",
                           "--controller", f"{path}:broken,bc", "--duration", "0.2",
                           "--out", str(out)], capture_output=True, text=True)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == (
        "ftc-pin: broken (its law failed): the results up to there are written, marked so in "
        "metrics.json")
    assert "law failed at t = 0.05 s" in proc.stdout
    metrics = json.loads((out / "metrics.json").read_text())["controllers"]
    assert metrics["bc"]["status"] == "ok"
    assert metrics["broken"]["stopped_by"] == "law"
    assert "raised RuntimeError: my law broke at t = 0.05 s" in metrics["broken"]["cause"]
    assert (out / "broken.npz").is_file() and (out / "bc.npz").is_file()


def test_a_campaign_row_names_the_failed_law_and_keeps_the_others(tmp_path):
    from ftc_pin.control.registry import parse_controller

    path = tmp_path / "broken_law.py"
    path.write_text(LAW_FILE.replace('"broken"', '"broken_c"'))
    name = parse_controller(f"{path}:broken_c")
    camp = Campaign.create(RobotSource("paper"), controllers=(name, "bc"), runs=2, seed=1,
                           batch_size=1,
                           scenario=paper_scenario(duration=0.2, metrics_window=(0.0, 0.2)))
    rows = read_table(run_campaign(camp, tmp_path / "camp", workers=1, plots=False).table)
    broken = [r for r in rows if r["controller"] == name]
    assert len(broken) == 2 and all(r["status"] != "ok" for r in broken)
    assert all("broken_c controller's law law (broken_law.py:11) raised RuntimeError" in r["error"]
               for r in broken), [r["error"] for r in broken]
    assert all(r["status"] == "ok" for r in rows if r["controller"] == "bc")


class CompiledRaisingParams(NamedTuple):
    kp: np.ndarray


@njit(cache=True)
def compiled_raising_law(x, p, memory, out):
    if x.t >= FAIL_AT:
        raise ValueError("compiled law broke")
    for i in range(x.e.shape[0]):
        out[0, i] = x.G[i] - p.kp[i] * x.e[i] - 40.0 * (x.v[i] - x.v_ref[i])


register_kernel(CompiledRaisingParams, compiled_raising_law)


@pytest.mark.slow
def test_a_compiled_law_that_raises_is_named_not_a_traceback(two_link_urdf_model):
    """numba's exception carries no step: the line names the law, the span and the way to it."""
    controller = _controller(two_link_urdf_model, "compiled_raising", CompiledRaisingParams)
    scenario = paper_scenario(duration=0.2)
    law = (r"the compiled_raising controller's law compiled_raising_law "
           r"\(test_misbehaving_law.py:\d+\) raised ValueError: compiled law broke ")
    with pytest.raises(ControllerFailed, match=law + r"in the compiled engine, at a step from "
                                                     r"t = 0 to 0.2 s \(engine='python' names"):
        simulate(controller, scenario, engine="compiled")
    stepper = ControllerStepper(controller, scenario)
    q, v = scenario.initial_state(two_link_urdf_model)
    with pytest.raises(ControllerFailed, match=law + r"at t = 0.05 s; fix the law"):
        for k in range(100):
            stepper.step(k * scenario.dt, q, v)
