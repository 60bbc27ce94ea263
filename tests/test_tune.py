"""Gain tuning (ftc_pin.tune): differential evolution over the batched simulator."""

from __future__ import annotations

import json
import math
import types

import numpy as np
import pytest

from ftc_pin.campaign.source import RobotSource
from ftc_pin.cli.app import main
from ftc_pin.presets.paper import PAPER_GAINS
from ftc_pin.sim.metrics import run_metrics
from ftc_pin.sim.scenario import paper_scenario
from ftc_pin.sim.scenario_file import load_scenario_file
from ftc_pin.sim.simulator import simulate
from ftc_pin.studies.tune import (
    apply,
    default_space,
    funnel_bound,
    objective,
    start_vector,
    tune,
    write_gains_toml,
)

SCENARIO = paper_scenario(duration=1.5, metrics_window=(0.3, 1.5))


@pytest.fixture(scope="module")
def tuned():
    return tune(RobotSource("paper"), SCENARIO, PAPER_GAINS, controller="ftbceso",
                generations=2, popsize=2, seed=1)


def test_tuning_the_paper_scenario_is_no_worse_than_the_shipped_gains(tuned, two_link_urdf_model):
    """The best FTBCESO gains have an ISE <= that of PAPER_GAINS; both are simulate()'s numbers."""
    shipped = run_metrics(simulate(PAPER_GAINS.controller("ftbceso", two_link_urdf_model),
                                   SCENARIO), SCENARIO.metrics_window)
    assert tuned.base_metrics["ise"] == pytest.approx(shipped.ise, rel=1e-12)
    assert tuned.metrics["funnel_violation_samples"] == 0
    assert tuned.metrics["ise"] <= shipped.ise
    assert tuned.evaluations == 2 * len(tuned.space) * 3 and tuned.wall_time > 0


def test_tuned_gains_round_trip_through_a_scenario_file(tuned, tmp_path, two_link_urdf_model):
    """The written [gains] TOML loads back to the same GainSet, whose run has the reported ISE."""
    path = write_gains_toml(tuned.gains, tmp_path / "best.toml", "test\nsecond line")
    _, gains = load_scenario_file(path, SCENARIO, PAPER_GAINS)
    assert gains.as_dict() == tuned.gains.as_dict()
    ise = run_metrics(simulate(gains.controller("ftbceso", two_link_urdf_model), SCENARIO),
                      SCENARIO.metrics_window).ise
    assert ise == pytest.approx(tuned.metrics["ise"], rel=1e-12)


def test_the_start_vector_is_the_base_gains():
    """apply(base, space, start_vector) is the base GainSet exactly, for every controller."""
    for kind in ("bc", "bceso", "ftbceso"):
        space = default_space(kind, PAPER_GAINS)
        assert apply(PAPER_GAINS, space, start_vector(PAPER_GAINS, space)).as_dict() == \
            PAPER_GAINS.as_dict()


def test_objective_ranks_every_funnel_exit_behind_every_feasible_run():
    """J: ISE inside the funnel (< B); B + samples outside after an exit; more for divergence."""
    bound = funnel_bound(PAPER_GAINS.funnel, SCENARIO, 2)
    window = SCENARIO.times()
    window = window[(window >= 0.3 - 1e-9) & (window <= 1.5 + 1e-9)]
    assert bound == pytest.approx(2 * np.sum(PAPER_GAINS.funnel.mu(window) ** 2))

    def outcome(status, ise=0.0, outside=0):
        metrics = types.SimpleNamespace(ise=ise, funnel_violation_samples=outside)
        return types.SimpleNamespace(status=status, metrics=metrics)

    feasible = objective(outcome("ok", ise=0.999 * bound), bound)
    exit_ = objective(outcome("ok", ise=1e-9, outside=1), bound)
    diverged = objective(outcome("diverged", ise=math.inf), bound)
    assert feasible < exit_ < diverged


def test_cli_tune_writes_loadable_gains(tmp_path):
    """`ftc-pin tune --paper` writes FILE.toml (a [gains] table) and FILE.json with the history."""
    out = tmp_path / "g.toml"
    assert main(["tune", "--paper", "--duration", "0.3", "--controller", "bc",
                              "--generations", "1", "--popsize", "1", "--out", str(out),
                 "--quiet"]) == 0
    _, gains = load_scenario_file(out, SCENARIO, PAPER_GAINS)
    summary = json.loads(out.with_suffix(".json").read_text())
    assert summary["controller"] == "bc" and summary["gains"] == gains.as_dict()
    assert summary["objective"] <= summary["base_objective"]
    assert "tuned on" not in out.read_text()         # the paper's own reference: nothing to add


@pytest.mark.slow
def test_gains_tuned_on_a_task_say_so(tmp_path):
    """The TOML's comment names the task the gains were tuned on (the file holds gains only)."""
    out = tmp_path / "g.toml"
    assert main(["tune", "--robot", "ur5", "--task", "pick-and-place", "--duration", "0.3",
                 "--controller", "bc", "--generations", "1", "--popsize", "1", "--out",
                 str(out), "--quiet"]) == 0
    assert "the task they were tuned on: --task pick-and-place" in out.read_text()


@pytest.mark.parametrize("kwargs, needle", [
    ({"space": []}, "space is empty"), ({"space": ()}, "space is empty"),
    ({"space": "kp"}, "TuningVariable"), ({"generations": 0.5}, "generations"),
    ({"generations": 2.5}, "generations"), ({"generations": -1}, "generations"),
    ({"popsize": 1.5}, "popsize"), ({"popsize": 0}, "popsize"),
])
def test_bad_tuning_arguments_are_one_line_before_any_run(kwargs, needle, monkeypatch):
    """An empty space or a fractional generation count: an FtcPinError, no SciPy error, no run."""
    from ftc_pin.exceptions import FtcPinError
    from ftc_pin.studies import tune as tune_module

    def no_run(task):
        raise AssertionError("a candidate ran")

    monkeypatch.setattr(tune_module, "_evaluate", no_run)
    tiny = paper_scenario(duration=0.05, metrics_window=(0.0, 0.05))
    arguments = {"controller": "bc", "generations": 1, "popsize": 1, **kwargs}
    with pytest.raises(FtcPinError, match=needle):
        tune(RobotSource("paper"), tiny, PAPER_GAINS, **arguments)
