"""A league table of controllers over one campaign's samples (issue 24): who wins, by how much, where.

Every controller of a campaign runs the *same* sampled scenarios, so the comparison is paired:
besides each controller's distribution (median and p90 of ISE, IAE, max |e|; funnel exits, the
output constraint the paper is about; recovery after transient faults; effort ∫‖u‖²; torque
total variation, chattering; saturation duty), the table gives each controller's **paired win
rate against a reference** (FTBCESO by default): the fraction of samples where its ISE is below
the reference's on the same sample, and the fraction where it is within 1.1× of it; the median
ISE's 95 % bootstrap interval and the paired sign and Wilcoxon tests against the reference
(:mod:`ftc_pin.campaign.intervals`). A diverged or failed run is a loss with infinite ISE (it
stays in the table, counted).

``write_league`` writes ``league.json``, ``league.md`` and ``league.png`` (log-ISE per controller
as box plots, the samples' medians marked), each naming the command that made it as a published
result shows it (:func:`~ftc_pin.provenance.project_command`: no folder of the machine).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Sequence

import numpy as np

from ftc_pin._outputs import save_figure, write_text
from ftc_pin.campaign.intervals import (
    median_interval,
    paired_test,
    quantile_with_losses,
    run_score,
)
from ftc_pin.exceptions import CampaignError
from ftc_pin.provenance import project_command
from ftc_pin.sim.degenerate import FINISHED

#: the quantities of the table: (column, label, unit, how it is summarised)
LEAGUE_COLUMNS = (
    ("ise", "ISE", "rad²", "median"), ("ise", "ISE p90", "rad²", "p90"),
    ("iae", "IAE", "rad", "median"), ("max_abs_error", "max abs e", "rad", "median"),
    ("funnel_violations", "funnel exits", "per run", "mean"),
    ("control_effort", "∫‖u‖²", "N²m²s", "median"),
    ("torque_variation", "TV(u)", "N·m", "median"),
)
#: the quantities a task campaign adds (:mod:`ftc_pin.campaign.task`), after the others
TASK_LEAGUE_COLUMNS = (
    ("ee_rms_mm", "EE RMS", "mm", "median"), ("ee_max_mm", "EE max", "mm", "median"),
    ("settle_worst_s", "worst settling", "s", "median"),
    ("unsettled_rests", "unsettled rests", "per run", "mean"),
)


def league_columns(rows: list) -> tuple:
    """The table's quantities: :data:`LEAGUE_COLUMNS`, and the task's when the rows have them."""
    task = any(r.get("ee_rms_mm") not in (None, "") for r in rows)
    return LEAGUE_COLUMNS + (TASK_LEAGUE_COLUMNS if task else ())


def league(rows: list, controllers: Sequence[str], *, reference: str = "ftbceso",
           duration: float | None = None) -> dict:
    """The league of ``controllers`` over campaign ``rows`` (dicts as :func:`read_table` gives).

    Args:
        rows: the campaign's rows (every controller on every sample).
        controllers: the order of the table.
        reference: the controller the paired win rates are taken against.
        duration: the runs' duration [s], for the saturation duty (saturation_time / duration).

    Returns:
        {controller: {"runs", "ok", "diverged", "degenerate", "error", "<label>": value …,
        "recovered_rate", "recovery_median_s", "saturation_duty", "win_rate_vs_ref",
        "within_1.1_of_ref"}} plus "_reference" and "_samples".

    Raises:
        CampaignError: the reference is not among the controllers, or a controller has no rows.
    """
    controllers = list(controllers)
    if reference not in controllers:
        raise CampaignError(f"the league's reference '{reference}' is not among the campaign's "
                            f"controllers ({', '.join(controllers)}).")
    by = {c: {r["sample"]: r for r in rows if r["controller"] == c} for c in controllers}
    empty = [c for c, rs in by.items() if not rs]
    if empty:
        raise CampaignError(f"no rows for {', '.join(empty)}: run the campaign with them first.")
    samples = sorted(set.intersection(*(set(rs) for rs in by.values())))
    ref_ise = np.array([run_score(by[reference][s], "ise") for s in samples])
    columns = league_columns(rows)
    out: dict = {"_reference": reference, "_samples": len(samples)}
    for c in controllers:
        rs = [by[c][s] for s in samples]
        entry: dict = {"runs": len(rs), "ok": sum(r["status"] == "ok" for r in rs),
                       "diverged": sum(r["status"] == "diverged" for r in rs),
                       "degenerate": sum(r["status"] == "degenerate" for r in rs),
                       "error": sum(r["status"] == "error" for r in rs)}
        for column, label, _, how in columns:
            values = np.array([run_score(r, column) for r in rs])
            if how == "mean":
                finite = values[np.isfinite(values)]
                entry[label] = float(finite.mean()) if finite.size else None
            else:
                q = 0.5 if how == "median" else 0.9
                v = quantile_with_losses(values, q)
                entry[label] = v if math.isfinite(v) else None     # null, never a number
        transient = [r for r in rs if r.get("recovered") is not None
                     and r.get("fault_end") not in (None, "") and not r.get("permanent")]
        rec = [r for r in transient if r["status"] in FINISHED and r["recovered"]]
        entry["recovered_rate"] = len(rec) / len(transient) if transient else None
        times = [float(r["recovery_time"]) for r in rec if r.get("recovery_time") is not None]
        entry["recovery_median_s"] = float(np.median(times)) if times else None
        sat = [float(r["saturation_time"]) for r in rs if r["status"] in FINISHED]
        entry["saturation_duty"] = (float(np.median(sat)) / duration
                                    if sat and duration else None)
        ise = np.array([run_score(r, "ise") for r in rs])
        entry["win_rate_vs_ref"] = (None if c == reference
                                    else float(np.mean(ise < ref_ise)) if samples else None)
        entry["within_1.1_of_ref"] = (None if c == reference else
                                      float(np.mean(ise <= 1.1 * ref_ise)) if samples else None)
        entry.update(_uncertainty(rs + [by[reference][s] for s in samples], c, reference, ise))
        out[c] = entry
    return out


def _uncertainty(rows: list, controller: str, reference: str, ise: np.ndarray) -> dict:
    """The median ISE's 95 % interval and the paired tests against the reference.

    ``ise`` holds the controller's scores; ``rows`` both controllers' rows on the same samples.
    The tests are None for the reference itself; an infinite bound is None (null in JSON).
    """
    iv = median_interval(ise)
    finite = lambda x: x if x is not None and math.isfinite(x) else None  # noqa: E731
    entry = {"ISE low": finite(iv.low), "ISE high": finite(iv.high),
             "sign_p_vs_ref": None, "wilcoxon_p_vs_ref": None}
    if controller != reference:
        test = paired_test(rows, controller, reference)
        entry.update(sign_p_vs_ref=test.sign_p, wilcoxon_p_vs_ref=test.wilcoxon_p)
    return entry


def _fmt(x, digits=3) -> str:
    if x is None:
        return "—"
    if isinstance(x, float):
        return f"{x:.{digits}g}"
    return str(x)


def league_markdown(table: dict, controllers: Sequence[str], *, title: str, command: str) -> str:
    """The league as a Markdown table, with the command that made it."""
    ref = table["_reference"]
    present = [col for col in LEAGUE_COLUMNS + TASK_LEAGUE_COLUMNS
               if col[1] in table[controllers[0]]]
    labels = [label for _, label, _, _ in present]
    units = {label: unit for _, label, unit, _ in present}
    degenerate = any(table[c].get("degenerate") for c in controllers)   # a column when any
    head = (["controller", "ok / runs", "diverged"] + (["degenerate"] if degenerate else [])
            + [f"{lab} [{units[lab]}]" for lab in labels]
            + ["recovered", "recovery [s]", "sat. duty", f"wins vs {ref}", f"≤ 1.1× {ref}"]
            + ["ISE 95 % interval", f"sign test p vs {ref}"])
    lines = [f"### {title}", "", f"`{command}` — {table['_samples']} paired samples; medians "
             "unless marked, the median ISE's 95 % bootstrap interval, the two-sided paired sign "
             "test; a diverged run counts as ISE = ∞ (a loss)"
             + ("; a degenerate one (saturated, out of range or diagnosing faults never "
                "injected: sim/degenerate.py) is scored as it ran" if degenerate else "") + ".", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for c in controllers:
        e = table[c]
        cells = [c, f"{e['ok']} / {e['runs']}", str(e["diverged"])]
        cells += [str(e.get("degenerate", 0))] if degenerate else []
        cells += [_fmt(e[lab]) for lab in labels]
        cells += [_fmt(e["recovered_rate"], 2), _fmt(e["recovery_median_s"], 2),
                  _fmt(e["saturation_duty"], 2), _fmt(e["win_rate_vs_ref"], 2),
                  _fmt(e["within_1.1_of_ref"], 2)]
        high = e.get("ISE high")
        cells += [f"[{_fmt(e.get('ISE low'))}, {'∞' if high is None else _fmt(high)}]",
                  _fmt(e.get("sign_p_vs_ref"), 2)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_league(rows: list, controllers: Sequence[str], out_dir, *, title: str, command: str,
                 reference: str = "ftbceso", duration: float | None = None) -> dict:
    """Write league.json, league.md and league.png into ``out_dir`` (atomically); return the table.

    ``command`` is named as a published result shows it: paths inside the project relative to
    it, ``out_dir`` by its name when outside (:func:`~ftc_pin.provenance.project_command`), so
    a figure copied elsewhere carries no folder of the machine that made it.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table = league(rows, controllers, reference=reference, duration=duration)
    out = Path(out_dir)
    command = project_command(command, folder=out)
    write_text(out / "league.json", json.dumps({"command": command, "title": title,
                                                "league": table}, indent=1) + "\n")
    write_text(out / "league.md", league_markdown(table, controllers, title=title,
                                                  command=command))
    fig, ax = plt.subplots(figsize=(1.1 * len(controllers) + 2.5, 4.0))
    data, lost = [], []
    for c in controllers:
        ise = np.array([run_score(r, "ise") for r in rows if r["controller"] == c])
        finite = ise[np.isfinite(ise) & (ise > 0)]
        data.append(np.log10(finite) if finite.size else np.array([np.nan]))
        lost.append(int((~np.isfinite(ise)).sum()))
    ax.boxplot(data, whis=(5, 95), showfliers=True)
    ax.set_xticks(range(1, len(controllers) + 1),
                  [f"{c}\n({n} lost)" if n else c for c, n in zip(controllers, lost)])
    ax.set_ylabel("log10 ISE [rad²] (whiskers 5–95 %)")
    ax.set_title(f"{title}\n{command}", fontsize=8)
    fig.tight_layout()
    save_figure(fig, out / "league.png", dpi=110)
    plt.close(fig)
    return table


__all__ = ["LEAGUE_COLUMNS", "TASK_LEAGUE_COLUMNS", "league", "league_columns", "league_markdown",
           "write_league"]
