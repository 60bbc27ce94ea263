"""The league table (issue 24): paired win rates and quantiles, checked on rows made by hand."""

from __future__ import annotations

import math

import pytest

from ftc_pin.campaign.league import league, league_markdown
from ftc_pin.exceptions import CampaignError


def _row(sample, controller, ise, status="ok", **kw):
    row = {"sample": sample, "controller": controller, "status": status, "ise": ise,
           "iae": 2 * ise, "max_abs_error": ise / 10, "funnel_violations": 1,
           "control_effort": 5.0, "torque_variation": 3.0, "saturation_time": 1.5,
           "recovered": True, "recovery_time": 0.5, "fault_end": 3.0, "permanent": False}
    row.update(kw)
    return row


ROWS = ([_row(s, "ftbceso", 1.0 + s) for s in range(4)]
        + [_row(0, "ctc", 0.5), _row(1, "ctc", 2.15), _row(2, "ctc", 5.0),
           _row(3, "ctc", math.inf, status="diverged", recovered=False)])


def test_paired_win_rates_and_quantiles_equal_a_count_by_hand():
    table = league(ROWS, ["ctc", "ftbceso"], duration=30.0)
    ctc = table["ctc"]
    # ctc beats ftbceso on sample 0 only (0.5 < 1); within 1.1x on 0 and 1 (2.15 <= 2.2)
    assert ctc["win_rate_vs_ref"] == 0.25
    assert ctc["within_1.1_of_ref"] == 0.5
    assert ctc["diverged"] == 1 and ctc["ok"] == 3
    # median over {0.5, 2.15, 5, inf} = (2.15 + 5) / 2; the p90 is inf: null, never a number
    assert ctc["ISE"] == pytest.approx(3.575)
    assert ctc["ISE p90"] is None
    assert table["ftbceso"]["ISE"] == pytest.approx(2.5)
    assert table["ftbceso"]["win_rate_vs_ref"] is None
    assert ctc["recovered_rate"] == 0.75
    assert table["ftbceso"]["saturation_duty"] == pytest.approx(0.05)


def test_markdown_names_the_command_and_every_controller():
    table = league(ROWS, ["ctc", "ftbceso"])
    text = league_markdown(table, ["ctc", "ftbceso"], title="t", command="ftc-pin campaign x")
    assert "`ftc-pin campaign x`" in text
    assert "| ctc |" in text and "| ftbceso |" in text


def test_a_league_without_its_reference_is_refused():
    with pytest.raises(CampaignError, match="reference 'ftbceso'"):
        league(ROWS, ["ctc"])


def test_the_league_carries_intervals_and_paired_tests():
    """ctc wins 1 of 4 paired samples and loses 3: the exact sign test gives 2·(1 + 4)/2⁴; its
    median ISE's interval holds the median, and with one loss in four its top is ∞ (null)."""
    table = league(ROWS, ["ctc", "ftbceso"])
    ctc, ref = table["ctc"], table["ftbceso"]
    assert ctc["sign_p_vs_ref"] == pytest.approx(10 / 16)
    assert ctc["wilcoxon_p_vs_ref"] is None            # 3 finished pairs: too few
    assert ctc["ISE low"] <= ctc["ISE"] and ctc["ISE high"] is None
    assert ref["ISE low"] <= ref["ISE"] <= ref["ISE high"] and ref["sign_p_vs_ref"] is None
    text = league_markdown(table, ["ctc", "ftbceso"], title="t", command="c")
    assert "| [0.5, ∞] | 0.62 |" in text


def test_a_league_names_no_folder_of_the_machine_that_made_it(tmp_path, monkeypatch):
    """The figure's title, league.md and league.json name the output folder by its name and a
    project path relative to the project: an absolute path of the machine is in none of them."""
    import json
    import os

    from ftc_pin.campaign import league as league_module
    from ftc_pin.campaign.league import write_league

    titles = []
    real = league_module.save_figure

    def keep_title(fig, path, **kwargs):
        titles.append("\n".join(ax.get_title() for ax in fig.axes))
        return real(fig, path, **kwargs)

    monkeypatch.setattr(league_module, "save_figure", keep_title)
    out = tmp_path / "league_ur5"
    scenario = os.path.abspath(__file__)       # a file inside the project
    command = f"ftc-pin campaign --robot ur5 --scenario {scenario} --out {out}"
    write_league(ROWS, ["ctc", "ftbceso"], out, title="t", command=command)
    written = {"title": titles[0], "league.md": (out / "league.md").read_text(),
               "league.json": json.loads((out / "league.json").read_text())["command"]}
    for where, text in written.items():
        assert str(tmp_path) not in text and os.path.dirname(scenario) not in text, where
        assert "--scenario tests/test_league.py --out league_ur5" in text, where
