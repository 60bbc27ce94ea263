"""`ftc-pin reproduce`: the paper's Table 3 and Figures 4–8 (slow: three 30 s runs)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ftc_pin.control.recovery import Recovery
from ftc_pin.experiments.reproduce import reproduce
from ftc_pin.model.two_link import TwoLinkPointMass
from ftc_pin.presets.paper import PAPER_GAINS, PAPER_TABLE3
from ftc_pin.sim.result import SimResult

pytestmark = pytest.mark.slow
KINDS = ("bc", "bceso", "ftbceso")
REQUIRED_NPZ_KEYS = ("t", "q", "v", "q_ref", "e", "u", "tau", "x_hat", "disturbance", "mu")


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    summary = reproduce(out)
    return out, summary


@pytest.mark.slow
def test_table3_ordering_and_funnel(paper_run):
    """ISE and IAE are strictly ordered BC > BCESO > FTBCESO; BCESO and FTBCESO never exit."""
    _, summary = paper_run
    c = summary["controllers"]
    for key in ("ise", "iae", "ise_deg", "iae_deg"):
        assert c["bc"][key] > c["bceso"][key] > c["ftbceso"][key], key
    assert c["bceso"]["funnel_violations"] == 0
    assert c["ftbceso"]["funnel_violations"] == 0
    assert c["bceso"]["funnel_violation_samples"] == 0


def test_metrics_json_layout(paper_run):
    """metrics.json has the documented layout and per-controller fields."""
    out, _ = paper_run
    data = json.loads((out / "metrics.json").read_text())
    assert data["robot"] == "two_link_point_mass"
    assert data["joint_names"] == ["joint1", "joint2"]
    assert data["window"] == [2.0, 30.0]
    for kind in KINDS:
        for field in ("ise", "iae", "ise_deg", "iae_deg", "max_abs_error", "funnel_violations"):
            assert field in data["controllers"][kind]


def test_reported_indices_equal_recomputation_from_saved_errors(paper_run):
    """ISE/IAE in metrics.json equal (56)–(57) recomputed from the saved e arrays (2 ≤ t ≤ 30)."""
    out, summary = paper_run
    for kind in KINDS:
        with np.load(out / f"{kind}.npz") as data:
            for key in REQUIRED_NPZ_KEYS:
                assert key in data.files, key
            t, e = data["t"], data["e"]
        mask = (t >= 2.0 - 1e-9) & (t <= 30.0 + 1e-9)
        assert mask.sum() == 28001
        m = summary["controllers"][kind]
        assert m["ise"] == pytest.approx(float((e[mask] ** 2).sum()), rel=1e-12)
        assert m["iae"] == pytest.approx(float(np.abs(e[mask]).sum()), rel=1e-12)
        assert m["ise_deg"] == pytest.approx(float((np.degrees(e[mask]) ** 2).sum()), rel=1e-12)


@pytest.mark.slow
def test_same_command_twice_gives_identical_numbers(paper_run, tmp_path):
    """The CLI run in a fresh process gives bit-identical indices to the in-process run."""
    _, summary = paper_run
    env = dict(os.environ, MPLBACKEND="Agg")
    # --strict once chose the paper's law; it is the default now and still accepted
    proc = subprocess.run([sys.executable, "-m", "ftc_pin.cli", "reproduce", "--out",
                           str(tmp_path), "--quiet", "--strict"], capture_output=True, text=True,
                          env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.index("Table 3 — the paper's law") < proc.stdout.index("Extension, not Table 3")
    again = json.loads((tmp_path / "metrics.json").read_text())
    for kind in KINDS:
        for key in ("ise", "iae", "max_abs_error"):
            assert again["controllers"][kind][key] == summary["controllers"][kind][key]


def test_saved_run_obeys_appendix_a_dynamics(paper_run):
    """From saved t, q, v, τ and the scenario's friction and force, Appendix A's dynamics hold.

    Residual r_k = M(q̄) (v_{k+1} − v_k)/dt + C(q̄, v̄) v̄ + G(q̄) + d(q̄, v̄, t) − τ_k at the
    step midpoint (q̄, v̄): τ_k is held over the step, so this is the midpoint rule, with
    error ≈ dt²/24 · M · |d³q/dt³| ~ 1e-4 N·m here. Steps where a joint velocity changes
    sign (Coulomb friction jumps by 0.8 N·m inside the step) are excluded; the median
    residual must be ~1e-5 N·m, 99 % below 1e-3 N·m — far below any modelled term
    (friction 0.4 N·m, force 5 N × 0.9 m, bias 5 N·m). Steps where a joint is slower than
    5e-3 rad/s at either end (at a reversal, where the ODE3 stages' velocities can cross
    zero and back inside the step: |v̇| dt ~ 1e-3 rad/s) are held only to that jump,
    |r| ≤ 0.8 N·m + 1e-3.
    """
    out, _ = paper_run
    arm = TwoLinkPointMass()
    r = SimResult.from_npz(out / "ftbceso.npz")
    t, q, v, tau = r.t, r.q, r.v, r.tau
    dt = t[1] - t[0]
    residuals, reversals = [], []
    for k in range(len(t) - 1):
        if np.any(np.sign(v[k]) != np.sign(v[k + 1])):
            continue
        slow = np.any(np.minimum(np.abs(v[k]), np.abs(v[k + 1])) < 5e-3)
        qm, vm = 0.5 * (q[k] + q[k + 1]), 0.5 * (v[k] + v[k + 1])
        a = (v[k + 1] - v[k]) / dt
        d = 1.0 * vm + 0.4 * np.sign(vm)
        if t[k] >= 10.0 - 1e-9:
            d = d + arm.planar_jacobian(qm).T @ np.array([5.0, 0.0])
        lhs = arm.mass_matrix(qm) @ a + arm.coriolis_matrix(qm, vm) @ vm + arm.gravity(qm) + d
        (reversals if slow else residuals).append(np.abs(lhs - tau[k]).max())
    residuals = np.array(residuals)
    assert max(reversals, default=0.0) <= 0.8 + 1e-3
    assert residuals.size > 25000
    assert np.median(residuals) < 1e-4
    assert np.quantile(residuals, 0.99) < 1e-3


def test_figures_are_real_plots(paper_run):
    """fig4–fig8 exist and are real plots: many non-white pixels, lines in several colours."""
    import matplotlib.image as mpimg

    out, _ = paper_run
    for n in range(4, 9):
        img = mpimg.imread(out / f"fig{n}.png")[..., :3]
        assert img.shape[0] > 300 and img.shape[1] > 600
        nonwhite = (img < 0.95).any(axis=2).mean()
        assert nonwhite > 0.03, f"fig{n} looks blank"
        reds = ((img[..., 0] > 0.6) & (img[..., 1] < 0.4) & (img[..., 2] < 0.4)).sum()
        assert reds > 200, f"fig{n} has no red (FTBCESO / ESO) curve"


def test_report_states_what_matches_and_what_cannot(paper_run):
    """REPORT.md has Table 3 beside the paper's numbers, the gains, the figures, and the gaps."""
    out, _ = paper_run
    text = (out / "REPORT.md").read_text()
    for needle in ("2613", "4989", "225", "2475", "strictly ordered", "Table 2", "units",
                   "fig5.png", "K10", "never leave the funnel"):
        assert needle in text, needle
    assert "NOT strictly" not in text


def test_gain_set_is_the_shipped_one(paper_run):
    """The run used PAPER_GAINS (Remark 7 structure recorded in metrics.json)."""
    _, summary = paper_run
    assert summary["gains"] == PAPER_GAINS.as_dict()


def test_key_moment_snapshots_and_replay(paper_run):
    """reproduce writes key-moment PNGs, a contact sheet and a self-contained replay.html."""
    import matplotlib.image as mpimg

    out, _ = paper_run
    pngs = sorted((out / "snapshots").glob("t_*.png"))
    assert [p.name for p in pngs][:1] == ["t_000.000s.png"] and len(pngs) == 5  # 0, 10, 15, 20, 30 s
    sheet = mpimg.imread(out / "snapshots.png")[..., :3]
    assert (sheet < 0.95).any(axis=2).mean() > 0.2
    html = (out / "replay.html").read_text()
    assert "<script" in html and "http://" not in html.split("<script", 1)[0]


def test_eso_fidelity_is_reported_and_recomputes_from_the_saved_run(paper_run):
    """metrics.json's ESO fidelity equals the index recomputed from ftbceso.npz; REPORT.md shows it."""
    from ftc_pin.sim.metrics import FIDELITY_SETTLE

    out, summary = paper_run
    m = summary["controllers"]["ftbceso"]
    with np.load(out / "ftbceso.npz") as data:
        t = data["t"]
        keep = (t >= 2.0 - 1e-9) & (t <= 30.0 + 1e-9)
        for start in (0.0, 10.0, 15.0, 20.0):
            keep &= ~((t >= start - 1e-9) & (t < start + FIDELITY_SETTLE - 1e-9))
        d, dh = data["disturbance"][keep], data["disturbance_estimate"][keep]
        x1, x1h = data["position"][keep], data["x_hat"][keep, 0, :]
    expected = np.sqrt(np.mean((dh - d) ** 2, axis=0) / np.mean(d ** 2, axis=0))
    np.testing.assert_allclose(m["eso_fidelity"], expected, rtol=1e-12)
    np.testing.assert_allclose(m["eso_position_fidelity"],
                               np.sqrt(np.mean((x1h - x1) ** 2, axis=0)) / x1.std(axis=0), rtol=1e-12)
    text = (out / "REPORT.md").read_text()
    assert "ESO Δd fidelity" in text and f"{m['eso_fidelity'][0]:.3f}" in text
    assert "## How robust is the ordering" in text and "## Choosing the missing gains" in text


def _md_tables(text: str) -> list[tuple[int, list[list[str]]]]:
    """(line index, rows of cells) of each Markdown table in ``text``."""
    lines, out, i = text.splitlines(), [], 0
    while i < len(lines):
        if lines[i].startswith("|"):
            j = i
            while j < len(lines) and lines[j].startswith("|"):
                j += 1
            out.append((i, [[c.strip() for c in row.strip("|").split("|")] for row in lines[i:j]]))
            i = j
        else:
            i += 1
    return out


def test_report_first_table_is_the_paper_law_and_the_extension_is_labelled(paper_run):
    """REPORT.md's first table: the strict law's ISE/IAE (deg, rad), ratios, the paper beside them,
    exits, fidelity; the default law stands later, under a heading that says extension, not Table 3."""
    out, summary = paper_run
    assert summary["law"] == "strict" and summary["recovery"] == Recovery.strict().as_dict()
    assert summary["extension"]["recovery"] == Recovery().as_dict()
    text = (out / "REPORT.md").read_text()
    lines = text.splitlines()
    tables = _md_tables(text)
    first_at, first = tables[0]
    heading = [x for x in lines[:first_at] if x.startswith("## ")][-1]
    assert heading == "## Table 3 — the paper's law"
    head, rows = first[0], first[2:]
    for needle in ("ISE [deg²]", "IAE [deg]", "ISE [rad²]", "IAE [rad]", "paper ISE", "paper IAE",
                   "ISE / FTBCESO", "IAE / FTBCESO", "funnel exits", "ESO Δd fidelity (j1 / j2)"):
        assert needle in head, needle
    c = summary["controllers"]
    for kind, row in zip(KINDS, rows):
        cell = dict(zip(head, row))
        m = c[kind]
        assert float(cell["ISE [deg²]"]) == pytest.approx(m["ise_deg"], abs=0.051)
        assert float(cell["IAE [rad]"]) == pytest.approx(m["iae"], abs=5e-4)
        assert float(cell["paper ISE"]) == PAPER_TABLE3[kind]["ise"]
        assert float(cell["paper IAE"]) == PAPER_TABLE3[kind]["iae"]
        assert float(cell["ISE / FTBCESO"]) == pytest.approx(m["ise_deg"] / c["ftbceso"]["ise_deg"],
                                                             abs=0.006)
        assert int(cell["funnel exits"]) == m["funnel_violations"]
    # the extension: after Table 3 and the figures, labelled, with the default law's numbers
    ext_heading = next(i for i, x in enumerate(lines) if x.startswith("## Extension"))
    assert "not the paper" in lines[ext_heading] and "Table 3" not in lines[ext_heading]
    assert ext_heading > lines.index("## Figures (the paper's law)")
    ext_at, ext = next((i, tb) for i, tb in tables if i > ext_heading)
    e = summary["extension"]["controllers"]
    for kind, row in zip(KINDS, ext[2:]):
        cell = dict(zip(ext[0], row))
        assert float(cell["ISE [deg²] extension"]) == pytest.approx(e[kind]["ise_deg"], abs=0.051)
        assert float(cell["ISE [deg²] paper's law"]) == pytest.approx(c[kind]["ise_deg"], abs=0.051)
    assert "damping injection" in text[text.index(lines[ext_at]):]
    # the two laws differ on this scenario (the damping injection acts at every step)
    assert e["ftbceso"]["ise"] != c["ftbceso"]["ise"]
    assert "chosen under the paper's law" in text


def test_table3_is_the_strict_law_recomputed_independently(paper_run):
    """A fresh FTBCESO run with Recovery.strict() gives metrics.json's Table 3 FTBCESO row exactly."""
    from ftc_pin.experiments.paper import run_paper, table3

    _, summary = paper_run
    alone = table3(run_paper(controllers=("ftbceso",), recovery=Recovery.strict()))["ftbceso"]
    assert alone.ise == summary["controllers"]["ftbceso"]["ise"]
    assert alone.iae == summary["controllers"]["ftbceso"]["iae"]


def test_provenance_covers_every_output(paper_run):
    """provenance.json names every file reproduce wrote, with the law and the command."""
    from ftc_pin._outputs import MANIFEST
    from ftc_pin.provenance import PROVENANCE_FILE, record_for

    out, _ = paper_run     # the manifest of the output rule is bookkeeping, not a result
    files = [p for p in out.rglob("*") if p.is_file() and p.name not in (PROVENANCE_FILE, MANIFEST)]
    assert len(files) >= 10
    for p in files:
        rec = record_for(p)
        assert rec is not None, p
        assert rec["settings"]["law"] == "strict" and rec["command"]


#: The published reproduction (``ftc-pin publish`` of ``reproduce``'s metrics.json) and the
#: write-up whose Table 3 rows quote it.
PUBLISHED = Path(__file__).resolve().parents[1] / "results" / "paper" / "metrics.json"
WRITE_UP = Path(__file__).resolve().parents[1] / "docs" / "results" / "README.md"
ROWS = ("Table 3: the paper's law", "extension: ftc_pin's default law")


def _table3_rows(block: dict) -> list[float]:
    """ISE [deg²] and IAE [deg] of BC, BCESO, FTBCESO, then ISE BCESO / FTBCESO."""
    c = block["controllers"]
    values = [c[k][i] for i in ("ise_deg", "iae_deg") for k in KINDS]
    return values + [c["bceso"]["ise_deg"] / c["ftbceso"]["ise_deg"]]


def test_published_table3_is_todays_reproduction(paper_run):
    """results/paper/metrics.json (Table 3 and the extension, with its provenance record)
    holds this run's ISE/IAE [deg] of every controller, to round-off."""
    from ftc_pin.provenance import record_for

    _, summary = paper_run
    published = json.loads(PUBLISHED.read_text(encoding="utf-8"))
    assert record_for(PUBLISHED)["command"].startswith("ftc-pin reproduce")
    for fresh, kept in ((summary, published), (summary["extension"], published["extension"])):
        assert _table3_rows(kept) == pytest.approx(_table3_rows(fresh), rel=1e-9)


def test_written_up_table3_rows_quote_the_published_file():
    """docs/results/README.md's Table 3 and extension rows are results/paper/metrics.json's
    numbers as printed (to their 0.1): the write-up cannot drift from the result file."""
    published = json.loads(PUBLISHED.read_text(encoding="utf-8"))
    text = WRITE_UP.read_text(encoding="utf-8")
    rows = {line.split("|")[1].strip(): [float(x) for x in line.strip("|\n").split("|")[1:]]
            for line in text.splitlines() if line.startswith(tuple(f"| {r}" for r in ROWS))}
    assert set(rows) == set(ROWS)
    for label, block in zip(ROWS, (published, published["extension"])):
        assert rows[label] == pytest.approx(_table3_rows(block), abs=0.051), label
