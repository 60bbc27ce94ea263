"""Campaign reporters (ftc_pin.campaign.reporters): what a complete campaign's rows become."""

from __future__ import annotations

import json

import pytest

from ftc_pin.campaign import Campaign
from ftc_pin.campaign.reporters import (
    DEFAULT_LAW,
    League,
    PairedComparison,
    Reported,
    Reporters,
    default_reporters,
    law_label,
)
from ftc_pin.campaign.run import run_campaign
from ftc_pin.campaign.source import RobotSource
from ftc_pin.control.recovery import Recovery
from ftc_pin.provenance import project_command, project_path, record_for
from ftc_pin.sim.scenario import paper_scenario


@pytest.fixture(scope="module")
def small():
    """Three samples of BC, BCESO and FTBCESO on the paper arm, 1 s each, no reporter."""
    camp = Campaign.create(RobotSource("paper"), controllers=("bc", "bceso", "ftbceso"),
                           scenario=paper_scenario(duration=1.0, metrics_window=(0.2, 1.0)),
                           runs=3, seed=3, batch_size=3)
    return camp


def test_the_reference_and_the_baseline_are_parameters(small, tmp_path):
    """A league against BCESO and a comparison with FTBCESO: the summary names them, the
    league's rows are relative to BCESO (its own row has no win rate), and no file of the
    default reporters is written when they are not asked for."""
    chosen = Reporters((PairedComparison("ftbceso"), League("bceso", command="ftc-pin x")))
    result = run_campaign(small, tmp_path, reporters=chosen)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary) == {"paired_vs_ftbceso", "league"}
    assert set(summary["paired_vs_ftbceso"]) == {"bc", "bceso"}      # the others, paired with it
    league = json.loads((tmp_path / "league.json").read_text())
    assert league["command"] == "ftc-pin x"
    assert not (tmp_path / "envelope.png").exists()
    assert not (tmp_path / "ise_by_controller.png").exists()
    rec = record_for(tmp_path / "league.png")
    assert rec["settings"]["law"] == DEFAULT_LAW and result.complete


def test_a_reporter_is_any_callable(small, tmp_path):
    """Any callable(rows, campaign, out, plots=...) returning a Reported plugs in: its keys go
    into summary.json and its files into the provenance record."""
    def count(rows, campaign, out, *, plots):
        path = out / "count.txt"
        path.write_text(str(len(rows)))
        return Reported({"count": len(rows)}, [path])

    run_campaign(small, tmp_path, reporters=count)
    assert json.loads((tmp_path / "summary.json").read_text()) == {"count": 9}
    assert record_for(tmp_path / "count.txt")["command"]


def test_the_default_reporters_are_what_the_campaign_command_writes():
    """Summary, paired comparison with BC, figures, envelope, league against FTBCESO, in order."""
    names = [type(r).__name__ for r in default_reporters().reporters]
    assert names == ["Summary", "PairedComparison", "SummaryPlots", "Envelope", "League"]
    league = default_reporters(reference="bceso", command="c").reporters[-1]
    assert league == League("bceso", "c")


def test_the_law_label_names_what_differs_from_the_default():
    """Recovery() is the default label; another set of mechanisms is named by its changes."""
    assert law_label(Recovery()) == DEFAULT_LAW
    label = law_label(Recovery.accommodating())
    assert label.startswith("Recovery(") and "accommodate_effectiveness=True" in label


def test_a_published_command_names_no_folder_of_the_machine(tmp_path):
    """Paths inside the project become relative to it; the output folder outside it is named
    by its name; other words are kept."""
    command = f"ftc-pin campaign --robot ur5 --out {tmp_path / 'league_ur5'} --runs 200"
    assert project_command(command, folder=tmp_path / "league_ur5") == (
        "ftc-pin campaign --robot ur5 --out league_ur5 --runs 200")
    assert project_command(command) == project_command(command, folder=tmp_path / "league_ur5")
    assert project_command(f"ftc-pin x --out={tmp_path / 'y'} {tmp_path}") == (
        f"ftc-pin x --out=y {tmp_path}")               # --out is the output folder; others kept
    inside = f"ftc-pin simulate --urdf={project_path(__file__)}"
    assert project_command(inside) == inside
    assert project_path(__file__) == "tests/test_reporters.py"
