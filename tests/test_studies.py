"""The two studies of the paper's gains (campaign/pareto.py, campaign/ordering.py), on tiny budgets."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ftc_pin.cli.app import main
from ftc_pin.presets.paper import PAPER_GAINS
from ftc_pin.sim.scenario import paper_scenario
from ftc_pin.studies.ordering import draw, ordering_study, sample_space, wilson
from ftc_pin.studies.paper_eval import score
from ftc_pin.studies.pareto import SEARCH_CENTRE, non_dominated, pareto_search

SHORT = paper_scenario(duration=1.0, metrics_window=(0.5, 1.0))


def _strip(result: dict) -> str:
    return json.dumps({k: v for k, v in result.items() if k != "wall_time_s"}, sort_keys=True)


@pytest.mark.parametrize("k, n", [(0, 10), (3, 10), (10, 10), (250, 500)])
def test_wilson_bounds_solve_the_score_equation(k, n):
    """Each Wilson bound p solves (p − k/n)² = z² p (1 − p) / n (or is clipped at 0 or 1)."""
    z = 1.96
    lo, hi = wilson(k, n, z)
    assert lo <= k / n <= hi
    for p in (lo, hi):
        if 0.0 < p < 1.0:
            assert (p - k / n) ** 2 == pytest.approx(z * z * p * (1 - p) / n, rel=1e-9)
    if k == 0:
        assert lo == 0.0
    if k == n:
        assert hi == pytest.approx(1.0)


def test_non_dominated_on_a_hand_example():
    """(1, 3), (2, 2), (3, 1) are the front; (2, 3) is dominated; an inf row never is on it."""
    pts = np.array([[1, 3], [2, 2], [3, 1], [2, 3], [math.inf, 0]])
    assert sorted(non_dominated(pts).tolist()) == [0, 1, 2]


def test_draws_are_reproducible_and_inside_the_box():
    """The same seed gives the same gains; every log multiplier lies in ±log10(F), β in [0.2, 0.9]."""
    space = sample_space(PAPER_GAINS, 3.0)
    a, b = draw(50, 7, space), draw(50, 7, space)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, draw(50, 8, space))
    for j, v in enumerate(space):
        assert np.all((a[:, j] >= v.low) & (a[:, j] <= v.high)), v.name
    assert [v.name for v in space if not v.log_scale] == ["beta"]


def test_ordering_study_is_reproducible_bit_for_bit_from_its_seed():
    """Two runs of a 3-sample study with one seed give identical JSON (samples, flags, indices);
    the stage-removed variants run on the first ``variant_samples`` gain sets only."""
    first = ordering_study(3, seed=11, workers=1, scenario=SHORT, variant_samples=2)
    second = ordering_study(3, seed=11, workers=1, scenario=SHORT, variant_samples=2)
    assert _strip(first) == _strip(second)
    assert first["n"] == 3 and set(first["fractions"]) == {"paper", "paper (subset)", "no friction",
                                                           "no force", "no LOE", "no bias"}
    for name, f in first["fractions"].items():
        assert f["ise"]["n"] == (3 if name == "paper" else 2) and 0 <= f["ise"]["k"] <= f["ise"]["n"]


def test_the_search_base_scores_as_a_direct_evaluation():
    """The Pareto search's first record is its centre, scored like score(evaluate_gains); rerun = same."""
    from ftc_pin.studies.paper_eval import evaluate_gains

    result = pareto_search(3, batch=2, seed=5, workers=1, scenario=SHORT)
    assert len(result["records"]) == 3
    direct = score(evaluate_gains(SEARCH_CENTRE, SHORT))
    assert json.dumps(result["records"][0]["score"], sort_keys=True) == json.dumps(direct, sort_keys=True)
    again = pareto_search(3, batch=2, seed=5, workers=1, scenario=SHORT)
    assert _strip(result) == _strip(again)


@pytest.mark.slow
def test_cli_study_writes_its_folders(tmp_path, capsys):
    """`ftc-pin study pareto|ordering` on a smoke budget write README.md, the figures and JSON."""
    pareto, ordering = tmp_path / "pareto", tmp_path / "ordering"
    assert main(["study", "pareto", "--budget", "3", "--workers", "1", "--duration", "1",
                 "--quiet", "--law", "default", "--out", str(pareto)]) == 0
    assert main(["study", "ordering", "--samples", "2", "--workers", "1", "--duration", "1",
                 "--quiet", "--out", str(ordering)]) == 0
    for path in ("README.md", "pareto_front.png", "pareto.json", "summary.json"):
        assert (pareto / path).stat().st_size > 0, path
    for path in ("README.md", "ordering_by_gain.png", "ordering_variants.png", "summary.json"):
        assert (ordering / path).stat().st_size > 0, path
    summary = json.loads((ordering / "summary.json").read_text())
    assert summary["command"].startswith("ftc-pin study ordering --samples=2")
    assert "Wilson" in (ordering / "README.md").read_text()
    # each study says which law it ran: summary.json, README.md, provenance.json, the command
    from ftc_pin.provenance import record_for

    for folder, law in ((pareto, "default"), (ordering, "strict")):
        s = json.loads((folder / "summary.json").read_text())
        assert s["law"] == law and f"--law={law}" in s["command"]
        assert f"**Law: {law}**" in (folder / "README.md").read_text()
        for name in ("README.md", "summary.json"):
            rec = record_for(folder / name)
            assert rec["settings"]["law"] == law and rec["command"] == s["command"]


def test_the_study_law_is_the_law_run():
    """law="strict" is Recovery.strict() (the same ISE as a direct run); "default" differs
    (the damping injection acts at every step); an unknown law is refused before any run."""
    from ftc_pin.control.recovery import Recovery
    from ftc_pin.exceptions import InvalidParameter
    from ftc_pin.presets.paper import PAPER_GAINS, paper_robot
    from ftc_pin.sim.metrics import run_metrics
    from ftc_pin.sim.simulator import simulate
    from ftc_pin.studies.paper_eval import Evaluator, evaluate_gains

    strict = evaluate_gains(PAPER_GAINS, SHORT, law="strict")
    default = evaluate_gains(PAPER_GAINS, SHORT, law="default")
    direct = run_metrics(simulate(PAPER_GAINS.controller("ftbceso", paper_robot(),
                                                         recovery=Recovery.strict()), SHORT),
                         SHORT.metrics_window, stage_starts=[s.start for s in SHORT.stages])
    assert strict["ftbceso"]["ise_deg"] == direct.ise_deg
    assert default["ftbceso"]["ise_deg"] != strict["ftbceso"]["ise_deg"]
    with pytest.raises(InvalidParameter, match="law must be one of"):
        Evaluator(1, law="paper")


def test_ordering_study_refuses_zero_variant_samples():
    """variant_samples = 0 is refused (it used to run one variant set silently)."""
    from ftc_pin.exceptions import InvalidParameter

    with pytest.raises(InvalidParameter, match="variant_samples must be >= 1"):
        ordering_study(2, variant_samples=0)
