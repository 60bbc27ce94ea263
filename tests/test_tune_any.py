"""Tuned vs tuned (issue 24): every controller tuned alike, compared on held-out samples."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from ftc_pin.campaign.campaign import Campaign
from ftc_pin.campaign.source import RobotSource
from ftc_pin.cli.app import main
from ftc_pin.control.baselines.tuning_rule import DEFAULT_RULE, TuningRule
from ftc_pin.control.registry import controller_names, register_controller, tuning_space
from ftc_pin.control.tuning_space import RuleSpace, TuningVariable
from ftc_pin.exceptions import InvalidParameter
from ftc_pin.presets.paper import PAPER_GAINS
from ftc_pin.sim.scenario import paper_scenario
from ftc_pin.sim.scenario_file import load_scenario_file
from ftc_pin.sim.simulator import simulate
from ftc_pin.studies.tune import gains_toml, tune_on_samples
from ftc_pin.studies.tuned_league import (
    UNTUNED,
    TunedLeagueSettings,
    comparison_space,
    tune_against_tuned,
)

SHORT = paper_scenario(duration=0.6, metrics_window=(0.2, 0.6))
BASELINES = ("pdg", "ctc", "ladrc", "smc", "stsmc", "nftsm", "ctc_pid", "pdg_pid", "smc_thin")
#: the shipped controllers (a test may have registered a toy law beside them)
SHIPPED = ("bc", "bceso", "ftbceso") + BASELINES


def _params_equal(a, b) -> bool:
    return type(a) is type(b) and all(np.array_equal(np.asarray(x), np.asarray(y))
                                      for x, y in zip(a, b))


def test_every_shipped_controller_declares_a_space_without_the_funnel_for_comparisons():
    """All twelve are tunable; the comparison drops exactly the variables that move the funnel."""
    assert set(SHIPPED) <= set(controller_names())
    for name in SHIPPED:
        declared = tuning_space(name).variables(PAPER_GAINS)
        kept = comparison_space(name, PAPER_GAINS)
        assert kept and all(not v.funnel for v in kept)
        assert {v.name for v in declared} - {v.name for v in kept} == (
            {"mu_inf", "decay"} if name in ("bc", "bceso", "ftbceso") else set())


def test_x0_rebuilds_the_default_controller_bit_for_bit(two_link_urdf_model):
    """At the start vector every controller's packed law parameters and a run equal the default's."""
    m = two_link_urdf_model
    for name in SHIPPED:
        space = tuning_space(name)
        variables = comparison_space(name, PAPER_GAINS)
        g0 = space.apply(PAPER_GAINS, variables, space.start(PAPER_GAINS, variables))
        assert _params_equal(PAPER_GAINS.controller(name, m).law_params,
                             g0.controller(name, m).law_params), name
    for name in ("ladrc", "ftbceso"):      # and the runs themselves, sample for sample
        space = tuning_space(name)
        variables = comparison_space(name, PAPER_GAINS)
        g0 = space.apply(PAPER_GAINS, variables, space.start(PAPER_GAINS, variables))
        a = simulate(PAPER_GAINS.controller(name, m), SHORT)
        b = simulate(g0.controller(name, m), SHORT)
        assert np.array_equal(a.u, b.u) and np.array_equal(a.q, b.q)


@pytest.mark.parametrize("name", BASELINES)
def test_each_tuned_constant_changes_the_baselines_law(name, two_link_urdf_model):
    """Moving any one declared variable changes the packed parameters and the torque of the law."""
    m = two_link_urdf_model
    space = tuning_space(name)
    variables = space.variables(PAPER_GAINS)
    base = PAPER_GAINS.controller(name, m)
    u0 = simulate(base, SHORT).u
    for i, v in enumerate(variables):
        x = np.zeros(len(variables))
        x[i] = 0.3
        moved = space.apply(PAPER_GAINS, variables, x)
        assert moved.rule_for(name) != DEFAULT_RULE
        assert getattr(moved.rule_for(name), v.name) == pytest.approx(
            getattr(DEFAULT_RULE, v.name) * 10 ** 0.3)
        ctrl = moved.controller(name, m)
        assert not _params_equal(base.law_params, ctrl.law_params), (name, v.name)
        assert not np.array_equal(simulate(ctrl, SHORT).u, u0), (name, v.name)
        # the other controllers do not read this controller's rule
        other = "ctc" if name != "ctc" else "pdg"
        assert _params_equal(PAPER_GAINS.controller(other, m).law_params,
                             moved.controller(other, m).law_params)


def test_a_tuned_rule_round_trips_through_a_scenario_file(tmp_path):
    """gains_toml writes [gains.rules.NAME]; the scenario file loads the same GainSet back."""
    g = PAPER_GAINS.with_rule("smc", TuningRule(boundary_scale=0.25, bandwidth_scale=1.7))
    g = g.with_rule("ladrc", TuningRule(observer_ratio=4.0))
    path = tmp_path / "g.toml"
    path.write_text(gains_toml(g, "test"))
    _, loaded = load_scenario_file(path, SHORT, PAPER_GAINS)
    assert loaded.as_dict() == g.as_dict() and loaded.rules == g.rules
    path.write_text("[gains.rules.nope]\nzeta = 2.0\n")
    with pytest.raises(InvalidParameter, match="unknown controller 'nope'"):
        load_scenario_file(path, SHORT, PAPER_GAINS)
    path.write_text("[gains.rules.ctc]\nzeta = -2.0\n")
    with pytest.raises(InvalidParameter, match="zeta"):
        load_scenario_file(path, SHORT, PAPER_GAINS)


def test_held_out_seed_must_differ_and_its_samples_are_other_scenarios():
    """Seed B = A is refused; no held-out sample repeats a tuning sample (ids aside)."""
    with pytest.raises(InvalidParameter, match="held-out seed must differ"):
        TunedLeagueSettings(controllers=("pdg",), tune_seed=3, holdout_seed=3)
    with pytest.raises(InvalidParameter, match="budget"):
        TunedLeagueSettings(controllers=("pdg",), budget=9, population=5)
    src = RobotSource("paper")
    tune_set = Campaign.create(src, scenario=SHORT, runs=40, seed=1)
    held = Campaign.create(src, scenario=SHORT, runs=40, seed=2)

    def key(s):
        return dataclasses.replace(s, id=0)

    assert not {key(tune_set.sample(i)) for i in range(40)} & {key(held.sample(i))
                                                               for i in range(40)}


@pytest.fixture(scope="module")
def small_league():
    """pdg (2 variables) and ftbceso (6): the same 10 candidates on the same 2 samples."""
    settings = TunedLeagueSettings(controllers=("pdg", "ftbceso"), budget=10, population=5,
                                   tune_samples=2, tune_seed=1, holdout_samples=3,
                                   holdout_seed=2)
    return tune_against_tuned(RobotSource("paper"), SHORT, PAPER_GAINS, settings)


def test_every_controller_spends_the_same_budget_on_the_same_samples(small_league):
    """10 candidates × 2 samples each, whatever the number of variables; never worse than x0."""
    spaces = {c: len(r.space) for c, r in small_league.tuned.items()}
    assert spaces == {"pdg": 2, "ftbceso": 6}
    for c, r in small_league.tuned.items():
        assert r.evaluations == 10 and sum(r.statuses.values()) == 20, c
        assert r.samples == 2 and r.sample_seed == 1 and r.seed == 0
        assert r.objective <= r.base_objective


def test_the_held_out_league_has_tuned_and_untuned_rows_on_the_same_samples(small_league):
    """Four rows of 3 held-out samples; the untuned rows are a plain campaign of the base gains."""
    t = small_league.table
    assert small_league.names == ["pdg", "pdg" + UNTUNED, "ftbceso", "ftbceso" + UNTUNED]
    assert t["_reference"] == "ftbceso" and t["_samples"] == 3
    assert all(t[n]["runs"] == 3 for n in small_league.names)
    plain = Campaign.create(RobotSource("paper"), scenario=SHORT, gains=PAPER_GAINS,
                            controllers=("pdg", "ftbceso"), runs=3, seed=2).run_samples(range(3))
    untuned = {(r["sample"], r["controller"].removesuffix(UNTUNED)): r["ise"]
               for r in small_league.rows if r["controller"].endswith(UNTUNED)}
    assert untuned == {(r["sample"], r["controller"]): r["ise"] for r in plain}
    tuned_ftbceso = small_league.tuned["ftbceso"].gains
    assert tuned_ftbceso.funnel == PAPER_GAINS.funnel      # the specification is not tuned


def test_a_diverging_candidate_scores_badly_and_the_search_goes_on():
    """With a 10 rad/s speed limit (the default rule's PD + G peaks at 4.9 rad/s here, at 10× ωn
    above 28) the box up to 100× ωn has candidates that diverge: counted, and a result anyway."""
    space = (TuningVariable("bandwidth_scale", -1.0, 2.0), TuningVariable("zeta", -1.0, 1.0))
    limited = dataclasses.replace(SHORT, max_velocity=10.0)
    camp = Campaign.create(RobotSource("paper"), scenario=limited, runs=1, seed=1)
    r = tune_on_samples(camp, PAPER_GAINS, controller="pdg", budget=10, population=5,
                        space=space)
    assert r.statuses.get("diverged", 0) >= 1 and r.evaluations == 10
    assert r.objective <= r.base_objective < 1e6


def test_a_controller_without_a_space_is_refused_with_the_tunable_ones():
    """Registering without tuning_space is allowed; tuning it is an InvalidParameter naming why."""
    import toy_law  # noqa: F401 - registers toy_pd (imported as test_controller_port does)

    with pytest.raises(InvalidParameter, match="declares no tuning space.*tunable: bc"):
        tuning_space("toy_pd")
    with pytest.raises(InvalidParameter, match="must hold x = 0"):
        RuleSpace("pdg", (TuningVariable("zeta", 0.5, 1.0),))
    with pytest.raises(InvalidParameter, match="not a constant of the tuning rule"):
        RuleSpace("pdg", (TuningVariable("k10", -1.0, 1.0),))
    assert callable(register_controller)


@pytest.mark.parametrize("argv,needle", [
    (["--tune-seed", "4", "--holdout-seed", "4"], "held-out seed must differ"),
    (["--generations", "2"], "--generations belong to tuning one controller"),
    (["--payload", "1"], "--payload belong to tuning one controller"),
    (["--budget", "10", "--population", "6"], "budget must be"),
    (["--population", "3"], "population"),
])
def test_cli_comparison_refuses_bad_options_in_one_line(argv, needle, tmp_path, capsys):
    """Exit code 2 and one stderr line, before any run (nothing is written)."""
    out = tmp_path / "cmp"
    rc = main(["tune", "--paper", "--controllers", "pdg", "--out", str(out), *argv])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert rc == 2 and len(err) == 1 and needle in err[0], err
    assert not out.exists()


def test_cli_single_mode_refuses_comparison_options(tmp_path, capsys):
    """--holdout-seed without --controllers is a usage error naming the mode."""
    rc = main(["tune", "--paper", "--holdout-seed", "3", "--out", str(tmp_path / "g.toml")])
    err = capsys.readouterr().err
    assert rc == 2 and "comparison (--controllers NAMES)" in err


def test_cli_comparison_writes_the_league_with_provenance_and_keeps_foreign_files(tmp_path,
                                                                                  capsys):
    """The folder gets tuned/*.toml, tuning.json, holdout.csv, league.*, provenance.json; a file
    ftc_pin did not write there is never replaced, --force or not."""
    out = tmp_path / "cmp"
    argv = ["tune", "--paper", "--duration", "0.4", "--controllers", "ctc,bc", "--budget", "10",
            "--population", "5", "--tune-samples", "1", "--holdout-samples", "2", "--quiet",
            "--out", str(out)]
    assert main(argv) == 0
    names = {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()}
    assert {"tuned/ctc.toml", "tuned/bc.toml", "tuning.json", "holdout.csv", "league.md",
            "league.json", "league.png", "provenance.json"} <= names
    summary = json.loads((out / "tuning.json").read_text())
    assert {c: s["evaluations"] for c, s in summary["tuned"].items()} == {"ctc": 10, "bc": 10}
    rec = json.loads((out / "provenance.json").read_text())["records"][-1]
    assert "league.md" in rec["files"] and rec["settings"]["holdout_seed"] == 2
    assert "ctc (untuned)" in (out / "league.md").read_text()
    capsys.readouterr()
    assert main(argv) == 2                                  # the earlier run's files: --force
    assert "--force" in capsys.readouterr().err
    (out / "tuned" / "ctc.toml").write_text("mine")
    assert main(argv + ["--force"]) == 2                    # a file ftc_pin did not write
    assert "never replaces" in capsys.readouterr().err
    assert (out / "tuned" / "ctc.toml").read_text() == "mine"


def test_cli_single_mode_tunes_a_baseline_into_a_loadable_rule(tmp_path):
    """`tune --controller pdg` writes [gains.rules.pdg]; simulate --scenario reads it back."""
    out = tmp_path / "pdg.toml"
    assert main(["tune", "--paper", "--duration", "0.3", "--controller", "pdg",
                 "--generations", "1", "--popsize", "2", "--out", str(out), "--quiet"]) == 0
    assert "[gains.rules.pdg]" in out.read_text()
    summary = json.loads(out.with_suffix(".json").read_text())
    _, gains = load_scenario_file(out, SHORT, PAPER_GAINS)
    assert summary["controller"] == "pdg" and summary["gains"] == gains.as_dict()
    assert summary["objective"] <= summary["base_objective"]
