"""One static, self-contained HTML page for a result folder (``ftc-pin report DIR``).

The page is rendered from a Jinja2 template (``report.html.j2`` beside this module) with
autoescaping; its figures are the folder's PNGs inlined as ``data:`` URIs and its few lines of
script (sorting a table by a column, filtering the runs) are inline, so it opens from
``file://`` with no server and no network, and can be mailed or moved on its own.

A campaign's page: the league with each median's 95 % bootstrap interval and the paired tests
against the reference (:mod:`ftc_pin.campaign.intervals`), sortable; every figure; every run
with its fault and metrics, filterable by controller, fault kind and status, with the command
that reruns it. A simulate run's page: its metrics per controller (and the end-effector's on a
path) and its figures. A survey's page: each table, sortable and filterable by source and
status, and its figures.
"""

from __future__ import annotations

import math
import shlex
from importlib import resources
from pathlib import Path

import numpy as np

from ftc_pin._outputs import write_text, writing_into
from ftc_pin.campaign.intervals import LEVEL, league_uncertainty, quantile_with_losses, run_score
from ftc_pin.report.folder import CAMPAIGN, REPORT_FILE, SURVEY, ResultFolder, read_folder

#: the runs table's columns: (row key, header, unit)
RUN_COLUMNS = (("sample", "sample", ""), ("controller", "controller", ""),
               ("status", "status", ""), ("fault_kind", "fault", ""),
               ("fault_joint", "joint", ""), ("fault_onset", "onset", "s"),
               ("fault_end", "end", "s"), ("fault_magnitude", "magnitude", ""),
               ("payload_kg", "payload", "kg"), ("ise", "ISE", "rad²"),
               ("max_abs_error", "max |e|", "rad"), ("funnel_violations", "funnel exits", ""),
               ("saturation_time", "saturated", "s"), ("recovery_time", "recovery", "s"),
               ("diag_detected", "diagnosed", ""), ("diag_delay", "delay", "s"))
#: the runs table's columns of a task campaign (campaign/task.py), after the others
TASK_RUN_COLUMNS = (("fault_phase", "phase", ""), ("ee_rms_mm", "EE RMS", "mm"),
                    ("ee_max_mm", "EE max", "mm"), ("settle_worst_s", "worst settling", "s"))
#: a simulate run's end-effector columns, when it followed a path (metrics.json ``ee_error``)
EE_COLUMNS = (("rms_mm", "EE RMS", "mm"), ("max_mm", "EE max", "mm"),
              ("unsettled", "unsettled rests", ""))
#: a simulate run's metrics table: (metrics key, header, unit); ISE and IAE are the paper's
#: (56)-(57), sums over the samples (sim/metrics.py), so rad² and rad, not integrals
SIMULATE_COLUMNS = (("status", "status", ""), ("ise", "ISE", "rad²"), ("iae", "IAE", "rad"),
                    ("max_abs_error", "max |e|", "rad"),
                    ("funnel_violations", "funnel exits", ""),
                    ("saturation_time", "saturated", "s"),
                    ("control_effort", "∫‖u‖²", "N²m²s"),
                    ("torque_variation", "TV(u)", "N·m"))


def cell(value) -> dict:
    """A table cell: its text and its sort key (numbers sort as numbers, ∞ last)."""
    if value is None or value == "":
        return {"text": "–", "key": ""}
    if isinstance(value, bool):
        return {"text": "yes" if value else "no", "key": int(value)}
    if isinstance(value, (int, float)):
        v = float(value)
        if math.isnan(v):
            return {"text": "nan", "key": ""}
        if math.isinf(v):
            return {"text": "∞" if v > 0 else "−∞", "key": "1e308" if v > 0 else "-1e308"}
        text = str(int(v)) if isinstance(value, int) else f"{v:.4g}"
        return {"text": text, "key": repr(v)}
    return {"text": str(value), "key": str(value)}


def rerun_command(command: str, sample: int) -> str:
    """The campaign's command drawing samples 0 … ``sample`` into a new folder.

    Sample i is drawn from (seed, i) alone (``Campaign.sample``), so it is the same run in a
    campaign of any size that holds it.
    """
    words = shlex.split(command)
    out, skip = [], False
    for i, w in enumerate(words):
        if skip:
            skip = False
            continue
        if w in ("--runs", "--out") and i + 1 < len(words):
            skip = True
            if w == "--out":
                out += ["--out", f"{words[i + 1]}_sample{sample}"]
            continue
        if w.startswith(("--runs=", "--out=")):
            continue
        out.append(w)
    if "--out" not in out:
        out += ["--out", f"campaign_sample{sample}"]
    return shlex.join(out + ["--runs", str(sample + 1)])


def _league(folder: ResultFolder) -> tuple[list[dict], str]:
    """The league's rows, and its reference ("" for a campaign without a league).

    Without ``league.json`` (one controller, or no FTBCESO) each controller's counts, median
    and interval come from its rows alone, with no paired column.
    """
    table = folder.league.get("league", {})
    reference = str(table.get("_reference", ""))
    controllers = ([c for c in table if not c.startswith("_")] if table
                   else list(dict.fromkeys(r["controller"] for r in folder.rows)))
    stats = league_uncertainty(folder.rows, controllers, reference, level=LEVEL)
    out = []
    for c in controllers:
        interval, test = stats[c]
        scores = np.array([run_score(r, "ise") for r in folder.rows if r["controller"] == c])
        status = [r["status"] for r in folder.rows if r["controller"] == c]
        out.append({"controller": c, "cells": [
            cell(c), cell(f"{status.count('ok')} / {len(status)}"), cell(status.count("diverged")),
            cell(interval.median), cell(interval.low), cell(interval.high),
            cell(quantile_with_losses(scores, 0.9)),
            cell(table.get(c, {}).get("win_rate_vs_ref")),
            cell(None if test is None else test.sign_p),
            cell(None if test is None else test.wilcoxon_p),
            cell(None if test is None else test.median_ratio)]})
    return out, reference


def run_columns(rows) -> tuple:
    """The runs table's columns: :data:`RUN_COLUMNS`, and the task's when the rows have them."""
    task = any(r.get("ee_rms_mm") not in (None, "") for r in rows)
    return RUN_COLUMNS + (TASK_RUN_COLUMNS if task else ())


def _runs(folder: ResultFolder, columns) -> list[dict]:
    out = []
    for r in folder.rows:
        out.append({"controller": r["controller"], "fault": r["fault_kind"],
                    "status": r["status"], "error": r.get("error") or "",
                    "cells": [cell(r.get(key)) for key, _, _ in columns],
                    "rerun": rerun_command(folder.command, int(r["sample"]))})
    return out


def _number_or_text(text: str):
    """A CSV field as a number where it is one (so the survey's columns sort as numbers)."""
    try:
        return float(text)
    except ValueError:
        return text


def _survey(folder: ResultFolder) -> list[dict]:
    """Each survey table: its name, header and rows (cells, source and status for filtering)."""
    out = []
    for name, header, rows in folder.tables:
        source, status = header.index("source"), header.index("status")
        out.append({"name": name, "header": header,
                    "sources": sorted({r[source] for r in rows}),
                    "statuses": sorted({r[status].split(":")[0] for r in rows}),
                    "rows": [{"source": r[source], "status": r[status].split(":")[0],
                              "cells": [cell(_number_or_text(x)) for x in r]} for r in rows]})
    return out


def context(folder: ResultFolder) -> dict:
    """What the template renders for ``folder``."""
    base = {"folder": folder, "kind": folder.kind, "title": folder.title, "links": folder.links,
            "command": folder.command, "figures": folder.figures, "level": LEVEL,
            "record": folder.records[-1] if folder.records else {}}
    if folder.kind == SURVEY:
        return {**base, "surveys": _survey(folder), "robot": {}}
    if folder.kind == CAMPAIGN:
        league, reference = _league(folder)
        columns = run_columns(folder.rows)
        runs = _runs(folder, columns)
        return {**base, "league": league, "reference": reference, "runs": runs,
                "run_headers": [(h, u) for _, h, u in columns],
                "controllers": sorted({r["controller"] for r in runs}),
                "faults": sorted({r["fault"] for r in runs}),
                "statuses": sorted({r["status"] for r in runs}),
                "robot": folder.campaign.get("robot", {})}
    ee = folder.metrics.get("ee_error") or {}
    extra = EE_COLUMNS if ee else ()
    rows = [{"controller": name, "cells": [cell(name)]
             + [cell(m.get(k)) for k, _, _ in SIMULATE_COLUMNS]
             + [cell(ee.get(name, {}).get(k)) for k, _, _ in extra]}
            for name, m in folder.metrics.get("controllers", {}).items()]
    return {**base, "metrics_rows": rows,
            "metric_headers": [(h, u) for _, h, u in SIMULATE_COLUMNS + extra],
            "robot": {"name": folder.metrics.get("robot")}}


def render(folder: ResultFolder) -> str:
    """The page's HTML text."""
    import jinja2

    template = resources.files("ftc_pin.report").joinpath("report.html.j2").read_text("utf-8")
    env = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined,
                             trim_blocks=True, lstrip_blocks=True)
    return env.from_string(template).render(**context(folder))


def write_report(path, *, out=None) -> Path:
    """Read the result folder ``path`` and write its page (``path/report.html`` by default).

    Returns:
        The page's path.

    Raises:
        ResultFileError: the folder is not a result folder ftc_pin wrote (:func:`read_folder`).
        OutputPathError: ``out`` exists and is not a page this command wrote.
    """
    folder = read_folder(path)
    target = Path(out) if out is not None else folder.path / REPORT_FILE
    html = render(folder)
    with writing_into(target.parent, "report", names=(target.name,)):
        write_text(target, html)
    return target
