"""The campaign table: CSV cells, reading back, summary statistics, Parquet and plots.

One row per run (columns: :meth:`ftc_pin.campaign.Campaign.columns`). Cells are
written so that a table is byte-identical for identical numbers: floats as
their shortest exact ``repr`` (``inf`` for inf), booleans as True/False, a
missing value (e.g. ``diverged_at`` of a run that did not diverge) as an empty
cell; :func:`read_table` types them back and skips an incomplete last line (a
killed writer).
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ftc_pin._outputs import atomic_write, save_figure, write_text
from ftc_pin.exceptions import CampaignError  # noqa: F401  (re-exported: ftc_pin.campaign.CampaignError)
from ftc_pin.sim.degenerate import FINISHED
from ftc_pin.sim.diagnosis_events import SCORE_COLUMNS

METRIC_COLUMNS = ("ise", "iae", "ise_deg", "iae_deg", "max_abs_error", "funnel_violations",
                   "funnel_violation_samples", "saturation_time", "control_effort",
                   "max_abs_torque", "eso_rms_error", "torque_variation")
#: Fault-tolerance columns (:mod:`ftc_pin.sim.fault_metrics`): funnel re-initialisations,
#: seconds from a transient fault's end until e1 is back inside the nominal funnel for good
#: (empty for a fault that is not transient), whether the run recovered (no divergence, and back
#: within RECOVERY_LIMIT after a transient fault), joints outside the nominal funnel over the
#: last second, joints that left their URDF position range (space-separated names).
FAULT_COLUMNS = ("funnel_resets", "recovery_time", "recovered", "lost_joints",
                 "left_position_range")
RECOVERY_LIMIT = 2.0    # [s] a transient fault counts as recovered within this
#: Diagnosis columns (:func:`ftc_pin.sim.diagnosis_events.diagnosis_score`): detected, detection delay
#: [s], joints alarmed, isolation correct, share of the faulted joints alarmed, kinds named, kind
#: correct, right only by the lock/float equivalence, |α̂ − α| (loss of effectiveness), false
#: alarms.
DIAGNOSIS_COLUMNS = SCORE_COLUMNS
INT_COLUMNS = {"sample", "seed", "funnel_violations", "funnel_violation_samples", "funnel_resets",
               "diag_false_alarms"}
STR_COLUMNS = {"controller", "fault_kind", "fault_joint", "status", "error", "lost_joints",
               "left_position_range", "diag_joints", "diag_kind", "fault_phase"}
BOOL_COLUMNS = {"diverged", "permanent", "recovered", "diag_detected", "diag_isolated",
                "diag_kind_ok", "diag_kind_equivalent"}
#: a diagnosis row of a run that could not start
FAILED_DIAGNOSIS = {"diag_detected": False, "diag_delay": None, "diag_joints": "",
                    "diag_isolated": False, "diag_coverage": None, "diag_kind": "",
                    "diag_kind_ok": False, "diag_kind_equivalent": False,
                    "diag_alpha_error": None, "diag_false_alarms": 0}




def format_value(value) -> str:
    """A CSV cell: floats as their shortest exact repr ('inf' for inf), None as empty."""
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "True" if value else "False"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)


def parse_row(raw: dict, columns: Sequence[str]) -> dict | None:
    """A row read back from the CSV (typed), or None if it is incomplete or malformed."""
    if raw is None or any(c not in raw or raw[c] is None for c in columns):
        return None
    row = {}
    try:
        for c in columns:
            text = raw[c]
            if c in STR_COLUMNS:
                row[c] = text
            elif c in BOOL_COLUMNS:
                if text not in ("True", "False"):
                    return None
                row[c] = text == "True"
            elif c in INT_COLUMNS:
                row[c] = int(text)
            else:
                row[c] = None if text == "" else float(text)
    except ValueError:
        return None
    return row


def read_table(path, columns: Sequence[str] | None = None) -> list[dict]:
    """Rows of a campaign CSV; incomplete trailing lines (a killed writer) are skipped."""
    path = Path(path)
    if not path.is_file():
        return []
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        cols = list(columns) if columns is not None else list(reader.fieldnames or [])
        if reader.fieldnames is None or list(reader.fieldnames) != cols:
            raise CampaignError(f"{path} has columns {reader.fieldnames}, expected {cols}.")
        rows = []
        for raw in reader:
            row = parse_row(raw, cols)
            if row is not None:
                rows.append(row)
    return rows


def csv_text(columns, rows, *, header: bool) -> str:
    """Rows (dicts keyed by columns) as CSV lines, one per row, the header first if asked."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    if header:
        writer.writerow(columns)
    for row in rows:
        writer.writerow([format_value(row[c]) for c in columns])
    return buffer.getvalue()


def write_rows(path: Path, columns, rows, *, header: bool) -> None:
    """Append rows (dicts keyed by columns) to the CSV at path, header first if asked, then fsync."""
    with path.open("a", newline="") as fh:
        fh.write(csv_text(columns, rows, header=header))
        fh.flush()
        os.fsync(fh.fileno())


def repair_tail(path: Path) -> None:
    """Cut a partial last line left by a killed writer, so appends start on a new line."""
    if not path.is_file():
        return
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        path.write_bytes(data[:data.rfind(b"\n") + 1])


def open_table(path: Path, columns: Sequence[str]) -> list[dict]:
    """The rows a campaign CSV holds, the file made ready for appending.

    A partial last line is cut (:func:`repair_tail`); a new or empty file gets the header.
    """
    repair_tail(path)
    rows = read_table(path, columns) if path.is_file() else []
    if not path.is_file() or path.stat().st_size == 0:
        write_rows(path, columns, [], header=True)
    return rows


def close_table(path: Path, columns: Sequence[str], rows: list, *,
                parquet: Path | None = None) -> Path | None:
    """Rewrite the CSV with ``rows`` (sorted by the caller), atomically; Parquet too if asked.

    The rewrite makes the table the same whatever ran it; ``parquet`` (returned) is where the
    same rows go as Parquet, or None.
    """
    write_text(path, csv_text(columns, rows, header=True))
    return write_parquet(rows, columns, parquet) if parquet is not None else None




def summarize(rows: list, controllers: Sequence[str]) -> dict:
    """Per controller: runs, ok / diverged / degenerate / error counts, ISE quantiles, violation rate.

    The ISE quantiles and the violation rate are over the finished runs (ok and degenerate:
    :data:`~ftc_pin.sim.degenerate.FINISHED`); "ok" counts the ok ones only.
    """
    out = {}
    for kind in controllers:
        rs = [r for r in rows if r["controller"] == kind]
        ok = [r for r in rs if r["status"] in FINISHED]
        ise = np.array([r["ise"] for r in ok])
        out[kind] = {
            "runs": len(rs), "ok": sum(r["status"] == "ok" for r in rs),
            "diverged": sum(r["status"] == "diverged" for r in rs),
            "degenerate": sum(r["status"] == "degenerate" for r in rs),
            "error": sum(r["status"] == "error" for r in rs),
            "ise_median": float(np.median(ise)) if ise.size else None,
            "ise_p90": float(np.quantile(ise, 0.9)) if ise.size else None,
            "violation_rate": (float(np.mean([r["funnel_violations"] > 0 for r in ok]))
                               if ok else None),
            "diagnosis": diagnosis_summary(rs),
        }
    return out


def diagnosis_summary(rows: list) -> dict:
    """The diagnoser over a controller's rows: rates, delays, α̂ errors and the confusion matrix.

    ``confusion[injected][named]`` counts runs by the injected kind and the kind(s) the first
    alarms named ("undetected" when none; "none" rows count false alarms only). Rates are over
    the detected faults; the delay and |α̂ − α| are medians.
    """
    rows = [r for r in rows if "diag_detected" in r]
    faulty = [r for r in rows if r["fault_kind"] != "none"]
    detected = [r for r in faulty if r["diag_detected"]]
    confusion: dict = {}
    for r in faulty:
        named = r["diag_kind"] if r["diag_detected"] else "undetected"
        cell = confusion.setdefault(r["fault_kind"], {})
        cell[named] = cell.get(named, 0) + 1
    delays = [r["diag_delay"] for r in detected if r["diag_delay"] is not None]
    alpha = [r["diag_alpha_error"] for r in detected if r["diag_alpha_error"] is not None
             and math.isfinite(r["diag_alpha_error"])]    # (tables before 2026-12-17: NaN
    #                                                       when no alarm had named a kind)

    def share(key):
        return float(np.mean([bool(r[key]) for r in detected])) if detected else None
    strict = [bool(r["diag_kind_ok"]) and not r.get("diag_kind_equivalent")
              for r in detected]
    return {"faults": len(faulty), "detected": len(detected),
            "isolated": share("diag_isolated"), "kind_correct": share("diag_kind_ok"),
            "kind_strict": float(np.mean(strict)) if detected else None,
            "delay_median": float(np.median(delays)) if delays else None,
            "alpha_error_median": float(np.median(alpha)) if alpha else None,
            "false_alarm_runs": sum(int(r["diag_false_alarms"]) > 0 for r in rows),
            "runs": len(rows), "confusion": confusion}


def write_parquet(rows: list, columns: Sequence[str], path) -> Path:
    """The table as Parquet (pyarrow); same columns, None for empty cells."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:
        raise CampaignError("Parquet output needs pyarrow: pip install 'ftc-pin[parquet]' "
                            "(the CSV is written regardless).") from exc
    def kind(c):
        if c in INT_COLUMNS:
            return pa.int64()
        if c in STR_COLUMNS:
            return pa.string()
        return pa.bool_() if c in BOOL_COLUMNS else pa.float64()

    schema = pa.schema([(c, kind(c)) for c in columns])
    data = {c: [r[c] for r in rows] for c in columns}
    return atomic_write(path, lambda tmp: pq.write_table(pa.table(data, schema=schema), str(tmp)))


def write_plots(rows: list, campaign, out_dir) -> list[Path]:
    """ISE per controller (histogram of log10 ISE) and funnel-violation rate vs fault magnitude.

    ``campaign``: the :class:`~ftc_pin.campaign.Campaign` (its controllers, spec, runs, seed).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    paths = []
    fig, ax = plt.subplots(figsize=(7, 4))
    finite = [np.log10(r["ise"]) for r in rows if r["status"] in FINISHED and r["ise"] > 0]
    # bin edges, or a bin count when no run succeeded (matplotlib's stubs take no ndarray)
    edges: Any = np.linspace(min(finite), max(finite) + 1e-9, 25) if finite else 10
    for kind in campaign.controllers:
        vals = [np.log10(r["ise"]) for r in rows
                if r["controller"] == kind and r["status"] in FINISHED and r["ise"] > 0]
        bad = sum(r["controller"] == kind and r["status"] not in FINISHED for r in rows)
        ax.hist(vals, bins=edges, histtype="step", linewidth=1.5,
                label=f"{kind} (n={len(vals)}, diverged/failed {bad})")
    ax.set_xlabel("log10 ISE [rad²]  (56)")
    ax.set_ylabel("runs")
    ax.set_title(f"ISE per controller — {campaign.runs} samples, seed {campaign.seed}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / "ise_by_controller.png")
    save_figure(fig, paths[-1], dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4))
    lo, hi = campaign.spec.fault_magnitude
    edges = np.linspace(lo, hi if hi > lo else lo + 1e-9, 6)
    centres = 0.5 * (edges[:-1] + edges[1:])
    styles = ("-o", "--s", ":^", "-.v")
    for n, kind in enumerate(campaign.controllers):
        rs = [r for r in rows if r["controller"] == kind and r["fault_kind"] != "none"]
        rate = []
        for a, b in zip(edges[:-1], edges[1:]):
            sel = [r for r in rs if a <= r["fault_magnitude"] <= b]
            rate.append(np.mean([r["funnel_violations"] > 0 or r["status"] not in FINISHED
                                 for r in sel])
                        if sel else np.nan)
        ax.plot(centres, rate, styles[n % len(styles)], label=kind, markersize=8 - 2 * n)
    ax.set_xlabel("fault magnitude m (LOE α = 1 − m; bias m·scale; transient m·duration)")
    ax.set_ylabel("share of runs leaving the funnel or failing")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title("Funnel violation rate against fault magnitude")
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / "violation_rate_vs_magnitude.png")
    save_figure(fig, paths[-1], dpi=120)
    plt.close(fig)
    path = write_confusion(rows, campaign.controllers, out)
    if path is not None:
        paths.append(path)
    return paths


def write_confusion(rows: list, controllers: Sequence[str], out: Path) -> Path | None:
    """The diagnosis confusion matrix (injected kind × named kind), one panel per controller."""
    import matplotlib.pyplot as plt

    summaries = {k: diagnosis_summary([r for r in rows if r["controller"] == k])
                 for k in controllers}
    injected = sorted({i for s in summaries.values() for i in s["confusion"]})
    if not injected:
        return None
    named = sorted({n for s in summaries.values() for c in s["confusion"].values() for n in c})
    fig, axes = plt.subplots(1, len(controllers), figsize=(4.5 * len(controllers), 4),
                             squeeze=False)
    for ax, kind in zip(axes[0], controllers):
        conf = summaries[kind]["confusion"]
        grid = np.array([[conf.get(i, {}).get(n, 0) for n in named] for i in injected])
        ax.imshow(grid, cmap="Blues")
        for a in range(grid.shape[0]):
            for b in range(grid.shape[1]):
                ax.text(b, a, str(grid[a, b]), ha="center", va="center", fontsize=8)
        ax.set_xticks(range(len(named)), [n.replace("_", " ") for n in named], rotation=60,
                      ha="right", fontsize=7)
        ax.set_yticks(range(len(injected)), [i.replace("_", " ") for i in injected], fontsize=7)
        ax.set_title(f"{kind}: diagnosis", fontsize=9)
        ax.set_xlabel("named", fontsize=8)
        ax.set_ylabel("injected", fontsize=8)
    fig.tight_layout()
    path = out / "diagnosis_confusion.png"
    save_figure(fig, path, dpi=120)
    plt.close(fig)
    return path


def summary_text(rows: list, controllers: Sequence[str]) -> str:
    """Terminal table of :func:`summarize`."""
    s = summarize(rows, controllers)
    degenerate = any(d["degenerate"] for d in s.values())     # a column when any run is
    lines = [(f"{'controller':10s}{'runs':>6s}{'ok':>6s}{'diverged':>10s}"
              + (f"{'degenerate':>12s}" if degenerate else "") + f"{'error':>7s}"
              f"{'median ISE [rad²]':>19s}{'p90 ISE':>12s}{'violation rate':>16s}")]
    for kind, d in s.items():
        med = "-" if d["ise_median"] is None else f"{d['ise_median']:.5g}"
        p90 = "-" if d["ise_p90"] is None else f"{d['ise_p90']:.5g}"
        vr = "-" if d["violation_rate"] is None else f"{d['violation_rate']:.2f}"
        lines.append(f"{kind:10s}{d['runs']:6d}{d['ok']:6d}{d['diverged']:10d}"
                     + (f"{d['degenerate']:12d}" if degenerate else "") + f"{d['error']:7d}"
                     f"{med:>19s}{p90:>12s}{vr:>16s}")
    if degenerate:
        lines.append("degenerate: finished, but saturated most of the fault-free run, out of "
                     "the joint range or diagnosing faults never injected (scored as they ran; "
                     "the cause is in the table's 'error' column)")
    for kind, d in s.items():
        g = d["diagnosis"]
        if not g["runs"]:
            continue

        def pct(x):
            return "-" if x is None else f"{100 * x:.0f} %"
        delay = "-" if g["delay_median"] is None else f"{1000 * g['delay_median']:.0f} ms"
        alpha = "-" if g["alpha_error_median"] is None else f"{g['alpha_error_median']:.3f}"
        lines.append(f"{kind} diagnosis: {g['detected']}/{g['faults']} faults detected, isolated "
                     f"{pct(g['isolated'])}, kind {pct(g['kind_correct'])} "
                     f"({pct(g.get('kind_strict'))} without the lock/float equivalence), median delay "
                     f"{delay}, median |α̂ − α| {alpha}, runs with a false alarm "
                     f"{g['false_alarm_runs']}/{g['runs']}")
    return "\n".join(lines)


__all__ = ["CampaignError", "DIAGNOSIS_COLUMNS", "METRIC_COLUMNS", "close_table",
           "diagnosis_summary", "format_value", "open_table", "parse_row", "read_table",
           "repair_tail", "summarize", "summary_text", "write_parquet", "write_plots",
           "write_confusion", "write_rows"]
