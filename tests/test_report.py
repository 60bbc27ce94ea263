"""``ftc-pin report DIR``: the league's intervals and paired tests, the page, and the page in a
real browser (Selenium + Debian's Chromium, offline)."""

from __future__ import annotations

import itertools
import json
import math
import re
import shutil
import sys

import numpy as np
import pytest

from ftc_pin.campaign.intervals import median_interval, medians_with_losses, paired_test
from ftc_pin.campaign.table import read_table
from ftc_pin.cli.app import main

RUNS, CONTROLLERS = 6, ("bc", "ftbceso")


def _cli(argv, capsys):
    rc = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return rc, captured.out, [ln for ln in captured.err.splitlines() if ln.strip()]


@pytest.fixture(scope="module")
def campaign_dir(tmp_path_factory):
    """A small campaign's folder, as ``ftc-pin campaign`` writes it."""
    out = tmp_path_factory.mktemp("report") / "camp"
    argv = ["campaign", "--paper", "--runs", str(RUNS), "--duration", "1.5",
            "--controllers", ",".join(CONTROLLERS), "--out", str(out), "-q", "--no-report"]
    saved, sys.argv = sys.argv, ["ftc-pin", *argv]     # the command recorded, as a user types it
    try:
        assert main(argv) == 0
    finally:
        sys.argv = saved
    return out


@pytest.fixture
def campaign_copy(campaign_dir, tmp_path):
    """A copy of the campaign folder this test may change (the manifest travels with it)."""
    return shutil.copytree(campaign_dir, tmp_path / "camp")


# --------------------------------------------------------------------- intervals and tests


def test_medians_follow_the_leagues_rule():
    """The median of an even count is the midpoint; ∞ takes part as a loss."""
    x = np.array([[3.0, 1.0, 2.0, 10.0], [1.0, 2.0, math.inf, math.inf], [5.0, 1.0, 2.0, 7.0]])
    assert medians_with_losses(x).tolist() == [2.5, math.inf, 3.5]
    assert medians_with_losses(np.array([[1.0, math.inf, 2.0]]))[0] == 2.0


def test_the_interval_is_scipys_percentile_bootstrap():
    """A second implementation: scipy.stats.bootstrap's percentile interval of the median on the
    same data agrees within 5 % of the interval's width (two independent resamplings)."""
    from scipy import stats

    x = np.random.default_rng(3).lognormal(0.0, 1.0, size=200)
    ours = median_interval(x, seed=1)
    theirs = stats.bootstrap((x,), np.median, confidence_level=0.95, n_resamples=20000,
                             method="percentile", random_state=2).confidence_interval
    width = theirs.high - theirs.low
    assert ours.median == np.median(x)
    assert abs(ours.low - theirs.low) < 0.05 * width and abs(ours.high - theirs.high) < 0.05 * width
    assert ours.low <= ours.median <= ours.high


def test_an_interval_of_lost_runs_is_infinite_above():
    """Half the runs lost: the median may be finite but the interval's top is ∞."""
    iv = median_interval([1.0, 2.0, 3.0, math.inf, math.inf, math.inf, 2.5])
    assert iv.median == 3.0 and math.isfinite(iv.low) and iv.high == math.inf
    with pytest.raises(Exception, match="level"):
        median_interval([1.0], level=1.5)


def _rows(a, b, status_a=None):
    rows = []
    for i, (x, y) in enumerate(zip(a, b)):
        rows.append({"sample": i, "controller": "c", "status": (status_a or {}).get(i, "ok"),
                     "ise": x})
        rows.append({"sample": i, "controller": "ref", "status": "ok", "ise": y})
    return rows


def _exact_wilcoxon_p(d):
    """Two-sided exact signed-rank p-value by enumerating every sign pattern (no ties)."""
    ranks = np.argsort(np.argsort(np.abs(d))) + 1.0
    w = ranks[d > 0].sum()
    total = ranks.sum()
    stats = [sum(r for r, s in zip(ranks, signs) if s)
             for signs in itertools.product((0, 1), repeat=len(d))]
    dev = abs(w - total / 2)
    return float(np.mean([abs(s - total / 2) >= dev - 1e-12 for s in stats]))


def test_paired_tests_against_closed_forms():
    """Sign test: 9 wins, 1 loss → p = 2·(1 + 10)/2¹⁰; Wilcoxon: the exact enumeration."""
    ref = np.arange(1.0, 11.0)
    mine = ref * np.array([0.5, 0.6, 0.7, 0.3, 0.9, 0.8, 0.4, 0.55, 0.65, 1.7])
    t = paired_test(_rows(mine, ref), "c", "ref")
    assert (t.wins, t.losses, t.ties, t.samples) == (9, 1, 0, 10)
    assert t.sign_p == pytest.approx(2 * 11 / 1024, rel=1e-12)
    assert t.wilcoxon_p == pytest.approx(_exact_wilcoxon_p(np.log(mine / ref)), rel=1e-9)
    assert t.median_ratio == pytest.approx(np.median(mine / ref))


def test_a_diverged_run_is_a_loss_in_the_sign_test_and_absent_from_wilcoxon():
    ref = np.arange(1.0, 9.0)
    mine = ref * 0.5
    t = paired_test(_rows(mine, ref, status_a={0: "diverged", 1: "error"}), "c", "ref")
    assert (t.wins, t.losses) == (6, 2)
    assert t.sign_p == pytest.approx(2 * (1 + 8 + 28) / 256, rel=1e-12)
    assert t.wilcoxon_p is not None and t.median_ratio == 0.5


# --------------------------------------------------------------------- the page


@pytest.mark.compat      # jinja2 at its lowest and newest allowed versions
def test_the_report_of_a_campaign(campaign_copy, capsys):
    """exit 0, one line; the league's medians are league.json's, with intervals around them;
    every figure inlined; no URL leaves the page; each run's row and rerun command."""
    rc, out, err = _cli(["report", campaign_copy], capsys)
    assert rc == 0 and err == [] and out.strip() == f"report: {campaign_copy / 'report.html'}"
    html = (campaign_copy / "report.html").read_text()
    league = json.loads((campaign_copy / "league.json").read_text())["league"]
    rows = read_table(campaign_copy / "runs.csv")
    for c in CONTROLLERS:
        iv = median_interval([r["ise"] for r in rows if r["controller"] == c])
        assert iv.median == pytest.approx(league[c]["ISE"], rel=1e-12)
        assert f"{iv.median:.4g}" in html and f"{iv.low:.4g}" in html
    pngs = sorted(p.name for p in campaign_copy.glob("*.png"))
    assert pngs and html.count("data:image/png;base64,") == len(pngs)
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html)
    assert html.count('<tr class="') == len(rows) == RUNS * len(CONTROLLERS)
    assert re.search(rf"--out \S*camp_sample5 [^<]*--runs {RUNS}</pre>", html), "no rerun command"


def test_a_second_report_needs_force_and_a_users_file_is_never_replaced(campaign_copy, capsys):
    assert _cli(["report", campaign_copy], capsys)[0] == 0
    rc, _, err = _cli(["report", campaign_copy], capsys)
    assert rc == 2 and len(err) == 1 and "--force" in err[0], err
    assert _cli(["report", "--force", campaign_copy], capsys)[0] == 0
    mine = campaign_copy / "mine.html"
    mine.write_text("my page\n")
    rc, _, err = _cli(["report", "--force", campaign_copy, "--out", mine], capsys)
    assert rc == 2 and len(err) == 1 and "never replaces" in err[0], err
    assert mine.read_text() == "my page\n"


@pytest.mark.parametrize("edit", ["runs.csv", "league.json", "envelope.png"])
def test_a_file_edited_by_hand_is_refused_and_nothing_written(campaign_copy, capsys, edit):
    """No number on the page that the run did not make: exit 2, one line naming the file."""
    with (campaign_copy / edit).open("ab") as fh:
        fh.write(b"\n")
    rc, out, err = _cli(["report", campaign_copy], capsys)
    assert rc == 2 and len(err) == 1 and out == "", err
    assert edit in err[0] and "changed after ftc-pin campaign wrote it" in err[0], err
    assert not (campaign_copy / "report.html").exists()


def test_a_folder_without_its_manifest_is_reported_from_its_records(campaign_copy, tmp_path,
                                                                     capsys, monkeypatch):
    """A fresh clone has no manifests (never committed): the records' SHA-256 vouch for the
    files. The page goes to --out or beside them; the page there is replaced only with --force;
    a file edited after it was recorded is refused, nothing written."""
    from ftc_pin._outputs import MANIFEST

    def report(*argv):          # the command recorded, as a user types it
        monkeypatch.setattr(sys, "argv", ["ftc-pin", "report", *map(str, argv)])
        return _cli(["report", *argv], capsys)

    (campaign_copy / MANIFEST).unlink()
    rc, _, err = report(campaign_copy, "--out", tmp_path / "page" / "report.html")
    assert rc == 0 and err == [] and (tmp_path / "page" / "report.html").is_file()
    assert report(campaign_copy)[0] == 0
    (campaign_copy / MANIFEST).unlink()                # the page's record vouches for it now
    rc, _, err = report(campaign_copy)
    assert rc == 2 and len(err) == 1 and "wrote report.html here before; pass --force" in err[0]
    rc, _, err = report("--force", campaign_copy)
    assert rc == 0 and err == []
    (campaign_copy / MANIFEST).unlink()
    (campaign_copy / "report.html").unlink()
    with (campaign_copy / "runs.csv").open("a") as fh:
        fh.write("\n")
    rc, out, err = report(campaign_copy)
    assert rc == 2 and len(err) == 1 and "runs.csv" in err[0] and "provenance record" in err[0]
    assert not (campaign_copy / "report.html").exists()


def test_not_a_result_folder_is_one_line(tmp_path, capsys):
    rc, _, err = _cli(["report", tmp_path], capsys)
    assert rc == 2 and len(err) == 1 and "neither runs.csv" in err[0]
    rc, _, err = _cli(["report", tmp_path / "absent"], capsys)
    assert rc == 2 and len(err) == 1 and "is not a folder" in err[0]


def test_the_report_of_a_simulate_run(tmp_path, capsys):
    out = tmp_path / "sim"
    argv = ["simulate", "--paper", "--duration", "1", "--controller", "bc,ftbceso",
            "--out", str(out), "-q", "--no-report"]
    saved, sys.argv = sys.argv, ["ftc-pin", *argv]     # the command recorded, as a user types it
    try:
        assert main(argv) == 0
    finally:
        sys.argv = saved
    capsys.readouterr()
    rc, _, err = _cli(["report", out], capsys)
    assert rc == 0 and err == []
    html = (out / "report.html").read_text()
    metrics = json.loads((out / "metrics.json").read_text())
    for c in ("bc", "ftbceso"):
        assert f"{metrics['controllers'][c]['ise']:.4g}" in html
    assert html.count("data:image/png;base64,") == len(list(out.glob("*.png")))
    assert str(tmp_path) not in html and "--out sim" in html   # no folder of the machine


def test_campaign_and_simulate_write_their_page_unless_told_not_to(tmp_path, capsys):
    """The page is written at the end of both commands (declared before any work, named in the
    provenance record), not with --no-report; ``ftc-pin report --force`` replaces a command's page
    and the command, resumed, replaces the report's in turn."""
    from ftc_pin.provenance import record_for

    sim = tmp_path / "sim"
    rc, out, _ = _cli(["simulate", "--paper", "--duration", "0.5", "--controller", "bc",
                       "--out", sim, "-q"], capsys)
    assert rc == 0 and f"report: {sim / 'report.html'}" in out
    assert record_for(sim / "report.html") is not None and record_for(sim / "metrics.json")
    camp = tmp_path / "camp"
    base = ["campaign", "--paper", "--duration", "0.5", "--controllers", "bc", "--out", camp, "-q"]
    rc, out, _ = _cli([*base, "--runs", "2"], capsys)
    assert rc == 0 and f"report: {camp / 'report.html'}" in out
    assert _cli(["report", "--force", camp], capsys)[0] == 0
    page_record = record_for(camp / "report.html")          # the report's own record now
    assert page_record["files"] == ["report.html"] and "of" in page_record["settings"]
    assert "report.html" not in record_for(camp / "runs.csv")["files"]
    rc, out, _ = _cli([*base, "--runs", "3"], capsys)                 # resumed: one more sample
    assert rc == 0 and "report:" in out
    html = (camp / "report.html").read_text()
    assert html.count('<tr class="') == 3
    none = tmp_path / "none"
    rc, out, _ = _cli([*base[:-3], "--out", none, "-q", "--runs", "1", "--no-report"], capsys)
    assert rc == 0 and "report:" not in out and not (none / "report.html").exists()


def test_a_users_report_html_is_refused_before_any_run(tmp_path, capsys):
    """A report.html of the user's in the folder: refused (exit 2, one line) before anything runs."""
    out = tmp_path / "camp"
    out.mkdir()
    (out / "report.html").write_text("mine\n")
    rc, _, err = _cli(["campaign", "--paper", "--runs", "1", "--duration", "0.5", "--out", out,
                       "-q"], capsys)
    assert rc == 2 and len(err) == 1 and "report.html" in err[0] and "not written by" in err[0]
    assert sorted(p.name for p in out.iterdir()) == ["report.html"]
    assert (out / "report.html").read_text() == "mine\n"


@pytest.mark.render
@pytest.mark.slow
def test_the_page_in_a_real_browser(campaign_copy, tmp_path, capsys):
    """Headless Chromium, offline: no console error, every image decoded, no request leaving the
    machine; a filter changes the rows shown; a click on ISE sorts the runs by it. Saves a
    screenshot (tmp_path/report.png) to look at."""
    from ftc_pin.render.browser import Chromium

    assert _cli(["report", campaign_copy], capsys)[0] == 0
    page = (campaign_copy / "report.html").resolve().as_uri()
    with Chromium((1280, 1600), 60.0, network_log=True) as browser:
        browser.set_offline()
        browser.open(page, "document.readyState === 'complete'")
        severe = [e for e in browser.driver.get_log("browser") if e.get("level") == "SEVERE"]
        widths = browser.evaluate("Array.from(document.images).map(i => i.naturalWidth)")
        shown = "document.querySelectorAll('#runs tbody tr:not([hidden])').length"
        before = browser.evaluate(shown)
        browser.evaluate("(() => { const s = document.getElementById('f-controller');"
                         " s.value = 'bc'; s.dispatchEvent(new Event('change')); return 1; })()")
        after = browser.evaluate(shown)
        controllers = browser.evaluate("Array.from(document.querySelectorAll("
                                       "'#runs tbody tr:not([hidden])')).map(r => r.dataset.controller)")
        ise_col = browser.evaluate("Array.from(document.querySelectorAll('#runs thead th'))"
                                   ".findIndex(th => th.textContent.startsWith('ISE'))")
        browser.evaluate(f"(() => {{ document.querySelectorAll('#runs thead th')[{ise_col}].click();"
                         " return 1; })()")
        keys = browser.evaluate(f"Array.from(document.querySelectorAll('#runs tbody tr'))"
                                f".map(r => r.cells[{ise_col}].dataset.key)")
        browser.driver.save_screenshot(str(tmp_path / "report.png"))
        requested = browser.requested_urls()
    assert severe == [], severe
    assert widths and all(w > 0 for w in widths), widths
    assert before == RUNS * len(CONTROLLERS) and after == RUNS and set(controllers) == {"bc"}
    numbers = [float(k) for k in keys if k != ""]
    assert numbers == sorted(numbers) and len(numbers) == RUNS * len(CONTROLLERS)
    leaving = [u for u in requested if u.startswith(("http:", "https:", "ws:", "wss:"))]
    assert leaving == [], leaving
    assert (tmp_path / "report.png").stat().st_size > 10_000


@pytest.fixture(scope="module")
def survey_dir(tmp_path_factory):
    """A two-arm survey's folder, as ``ftc-pin survey`` writes it."""
    from ftc_pin.resources import two_link_urdf

    out = tmp_path_factory.mktemp("report") / "survey"
    assert main(["survey", str(two_link_urdf()), "ur5", "--duration", "1", "--out", str(out),
                 "-q", "--no-report"]) == 0
    return out


@pytest.mark.slow
def test_the_report_of_a_survey(survey_dir, tmp_path, capsys):
    folder = shutil.copytree(survey_dir, tmp_path / "survey")
    rc, _, err = _cli(["report", folder], capsys)
    assert rc == 0 and err == []
    html = (folder / "report.html").read_text()
    rows = list(read_csv_rows(folder / "survey.csv"))
    assert html.count('<tr data-source="') == len(rows) == 2
    for row in rows:
        assert f">{row['arm']}<" in html and f"{float(row['ise_ftbceso']):.4g}" in html
    assert html.count("data:image/png;base64,") == len(list(folder.glob("*.png")))
    with (folder / "survey.csv").open("a") as fh:      # a row added by hand: refused
        fh.write("fake,mine,1,1,0,urdf,0,0,0,0,0,ok\n")
    rc, _, err = _cli(["report", "--force", folder], capsys)
    assert rc == 2 and len(err) == 1 and "survey.csv" in err[0]


def read_csv_rows(path):
    import csv

    with open(path, newline="") as fh:
        yield from csv.DictReader(fh)


@pytest.mark.render
@pytest.mark.slow
def test_the_survey_page_in_a_real_browser(survey_dir, tmp_path, capsys):
    """The survey's page offline in headless Chromium: no console error, its image decoded, the
    source filter leaving the rows of one source, a header click sorting a column."""
    from ftc_pin.render.browser import Chromium

    folder = shutil.copytree(survey_dir, tmp_path / "survey")
    assert _cli(["report", folder], capsys)[0] == 0
    with Chromium((1280, 1000), 60.0, network_log=True) as browser:
        browser.set_offline()
        browser.open((folder / "report.html").resolve().as_uri(),
                     "document.readyState === 'complete'")
        severe = [e for e in browser.driver.get_log("browser") if e.get("level") == "SEVERE"]
        widths = browser.evaluate("Array.from(document.images).map(i => i.naturalWidth)")
        shown = "document.querySelectorAll('#survey-1 tbody tr:not([hidden])').length"
        before = browser.evaluate(shown)
        browser.evaluate("(() => { const s = document.getElementById('f-source-1');"
                         " s.value = 'example-robot-data'; s.dispatchEvent(new Event('change'));"
                         " return 1; })()")
        after = browser.evaluate(shown)
        sources = browser.evaluate("Array.from(document.querySelectorAll('#survey-1 tbody "
                                   "tr:not([hidden])')).map(r => r.dataset.source)")
        browser.driver.save_screenshot(str(tmp_path / "survey.png"))
        requested = browser.requested_urls()
    assert severe == [], severe
    assert widths and all(w > 0 for w in widths)
    assert (before, after, sources) == (2, 1, ["example-robot-data"])
    assert not [u for u in requested if u.startswith(("http:", "https:", "ws:", "wss:"))]


@pytest.mark.slow
def test_a_simulate_page_links_its_bags(tmp_path, capsys):
    """The page lists the folder's ROS 2 bags (and a replay.html when there is one) as links."""
    out = tmp_path / "sim"
    rc, _, _ = _cli(["simulate", "--paper", "--duration", "0.3", "--controller", "bc,ftbceso",
                     "--bag", "--out", out, "-q"], capsys)
    assert rc == 0
    html = (out / "report.html").read_text()
    for c in ("bc", "ftbceso"):
        assert f'href="{c}_bag/"' in html and (out / f"{c}_bag").is_dir()
    assert "replay.html" not in html                      # none was made: none is linked
