"""The fault-tolerance envelope of a campaign: success per fault kind × controller.

A run **succeeds** when it did not diverge and, after a transient fault (a float,
lock-in-place or hard-over that ends), its error was back inside the nominal funnel
within :data:`~ftc_pin.campaign.table.RECOVERY_LIMIT` seconds of the fault's end for good
(the ``recovered`` column). :func:`fault_summary` tabulates, per fault kind and
controller, the success rate, the median and p90 ISE of the runs that did not diverge,
and the median recovery time; :func:`write_envelope` draws the success rate against the
fault magnitude and, for transient faults, against the fault duration.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

from ftc_pin._outputs import save_figure
from ftc_pin.sim.degenerate import FINISHED

FAULT_ORDER = ("loss_of_effectiveness", "bias", "lock_in_place", "float", "hard_over", "none")


def _kinds(rows) -> list[str]:
    present = {r["fault_kind"] for r in rows}
    return [k for k in FAULT_ORDER if k in present]


def fault_summary(rows: list, controllers: Sequence[str]) -> dict:
    """{fault kind: {controller: {...}}}: runs, success rate, ISE, recovery, diagnosis.

    The diagnoser's cells: detection, isolation, kind and estimate (:func:`_diagnosis_cells`).
    ISE quantiles are over the runs that did not diverge (a diverged run's ISE is inf and is
    counted in the success rate instead); the recovery median is over transient faults.
    """
    out: dict = {}
    for kind in _kinds(rows):
        out[kind] = {}
        for c in controllers:
            rs = [r for r in rows if r["fault_kind"] == kind and r["controller"] == c
                  and r["status"] != "error"]
            ok = [r for r in rs if r["status"] in FINISHED]
            ise = np.array([r["ise"] for r in ok], dtype=float)
            rec = np.array([r["recovery_time"] for r in rs
                            if r.get("recovery_time") is not None], dtype=float)
            out[kind][c] = {
                "runs": len(rs),
                "diverged": sum(r["status"] == "diverged" for r in rs),
                "degenerate": sum(r["status"] == "degenerate" for r in rs),
                "success_rate": float(np.mean([bool(r["recovered"]) for r in rs])) if rs else None,
                "ise_median": float(np.median(ise)) if ise.size else None,
                "ise_p90": float(np.quantile(ise, 0.9)) if ise.size else None,
                "recovery_median": float(np.median(rec)) if rec.size else None,
                "recovered_within_limit": (float(np.mean(rec <= 2.0)) if rec.size else None),
                **_diagnosis_cells(rs),
            }
    return out


def _diagnosis_cells(rows) -> dict:
    """The diagnoser over one (fault kind, controller) cell.

    Detected share; over the detected: isolated and kind-correct shares, median delay [s],
    median |α̂ − α|; runs with a false alarm.
    """
    rows = [r for r in rows if r.get("diag_detected") is not None]
    det = [r for r in rows if r["diag_detected"]]
    delays = [r["diag_delay"] for r in det if r.get("diag_delay") is not None]
    alpha = [r["diag_alpha_error"] for r in det if r.get("diag_alpha_error") is not None]

    def share(sel, key):
        return float(np.mean([bool(r[key]) for r in sel])) if sel else None
    return {"detected_rate": share(rows, "diag_detected"),
            "isolated_rate": share(det, "diag_isolated"),
            "kind_rate": share(det, "diag_kind_ok"),
            "delay_median": float(np.median(delays)) if delays else None,
            "alpha_error_median": float(np.median(alpha)) if alpha else None,
            "false_alarm_runs": sum(int(r.get("diag_false_alarms") or 0) > 0 for r in rows)}


def paired_comparison(rows: list, controllers: Sequence[str], baseline: str = "bc") -> dict:
    """Each controller against ``baseline`` on the same samples: {controller: {kind: {...}}}.

    Per fault kind (and "all"): the share of samples where the controller's ISE is lower than
    the baseline's, and the median of the ratio ISE / baseline ISE, over the samples where both
    ran (a diverged run's ISE is inf, so it loses its comparison). A campaign's ISE values are
    bimodal (runs the fault throws out of the funnel, runs it does not), so an unpaired median
    can flip on a few runs either side of the gap; the paired figures do not.
    """
    base = {(r["sample"]): r for r in rows if r["controller"] == baseline
            and r["status"] != "error"}
    out: dict = {}
    for c in controllers:
        if c == baseline:
            continue
        pairs = [(r, base[r["sample"]]) for r in rows if r["controller"] == c
                 and r["status"] != "error" and r["sample"] in base]
        out[c] = {}
        for kind in ["all"] + _kinds(rows):
            sel = [(a, b) for a, b in pairs if kind == "all" or a["fault_kind"] == kind]
            ratios = np.array([a["ise"] / b["ise"] for a, b in sel
                               if b["ise"] > 0 and math.isfinite(b["ise"])], dtype=float)
            out[c][kind] = {
                "samples": len(sel),
                "share_lower": float(np.mean([a["ise"] < b["ise"] for a, b in sel])) if sel else None,
                "median_ratio": float(np.median(ratios)) if ratios.size else None}
    return out


def fault_summary_text(rows: list, controllers: Sequence[str], baseline: str = "bc") -> str:
    """Terminal table of :func:`fault_summary`, then the comparison with ``baseline``."""
    s = fault_summary(rows, controllers)
    lines = [f"{'fault kind':22s}{'controller':>10s}{'runs':>6s}{'diverged':>9s}{'success':>9s}"
             f"{'median ISE':>12s}{'p90 ISE':>12s}{'median rec. [s]':>16s}"]

    def fmt(x, spec):
        return "-" if x is None else (("inf" if math.isinf(x) else format(x, spec)))

    for kind, per in s.items():
        for c, d in per.items():
            lines.append(f"{kind:22s}{c:>10s}{d['runs']:6d}{d['diverged']:9d}"
                         f"{fmt(d['success_rate'], '.2f'):>9s}{fmt(d['ise_median'], '.4g'):>12s}"
                         f"{fmt(d['ise_p90'], '.4g'):>12s}{fmt(d['recovery_median'], '.3g'):>16s}")
    if baseline in controllers and len(controllers) > 1:
        lines.append(f"paired against {baseline.upper()} (same samples): share of samples with "
                     "a lower ISE, median ISE ratio")
        for c, per in paired_comparison(rows, controllers, baseline=baseline).items():
            lines.append(f"  {c:8s} " + "; ".join(
                f"{kind} {fmt(d['share_lower'], '.2f')} / {fmt(d['median_ratio'], '.3g')}"
                for kind, d in per.items()))
    return "\n".join(lines)


def _rate(rs, key, edges):
    rates = []
    for a, b in zip(edges[:-1], edges[1:]):
        sel = [r for r in rs if a <= key(r) <= b]
        rates.append(np.mean([bool(r["recovered"]) for r in sel]) if sel else np.nan)
    return np.array(rates)


def write_envelope(rows: list, campaign, out_dir, *, bins: int = 5) -> Path:
    """envelope.png: success rate against magnitude (and duration) per fault kind and controller.

    Args:
        rows: the campaign's rows.
        campaign: its :class:`~ftc_pin.campaign.Campaign`.
        out_dir: folder to write into.
        bins: bins per axis.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kinds = [k for k in _kinds(rows) if k != "none"]
    fig, axes = plt.subplots(max(len(kinds), 1), 2, figsize=(10, 2.4 * max(len(kinds), 1) + 0.8),
                             squeeze=False)
    styles = ("-o", "--s", ":^", "-.v")
    lo, hi = campaign.spec.fault_magnitude
    m_edges = np.linspace(lo, hi if hi > lo else lo + 1e-9, bins + 1)
    for row, kind in enumerate(kinds):
        ax_m, ax_d = axes[row]
        transient = kind in ("lock_in_place", "float", "hard_over")
        for n, c in enumerate(campaign.controllers):
            rs = [r for r in rows if r["fault_kind"] == kind and r["controller"] == c
                  and r["status"] != "error"]
            style = dict(markersize=7 - 1.5 * n, label=c)
            ax_m.plot(0.5 * (m_edges[:-1] + m_edges[1:]),
                      _rate(rs, lambda r: r["fault_magnitude"], m_edges), styles[n % 4], **style)
            tr = [r for r in rs if not r.get("permanent") and math.isfinite(r["fault_end"])]
            if transient and tr:
                d = [r["fault_end"] - r["fault_onset"] for r in tr]
                d_edges = np.linspace(0.0, max(max(d), 1e-6), bins + 1)
                ax_d.plot(0.5 * (d_edges[:-1] + d_edges[1:]),
                          _rate(tr, lambda r: r["fault_end"] - r["fault_onset"], d_edges),
                          styles[n % 4], **style)
        ax_m.set_ylabel(f"{kind}\nsuccess rate")
        for ax in (ax_m, ax_d):
            ax.set_ylim(-0.03, 1.03)
            ax.grid(alpha=0.3)
        if transient:
            ax_d.set_xlabel("fault duration [s]")
        else:
            ax_d.set_axis_off()
            ax_d.text(0.5, 0.5, "lasting fault (no end): no duration", ha="center", va="center",
                      transform=ax_d.transAxes, fontsize=8, color="0.4")
        ax_m.set_xlabel("fault magnitude m")
    if not kinds:           # a fault-free campaign (--fault-kinds none): nothing to envelope
        for ax in axes[0]:
            ax.set_axis_off()
        axes[0, 0].text(0.5, 0.5, "no fault sampled (fault kinds: none):\nno envelope to draw; "
                        "see the false alarms in summary.json", ha="center", va="center",
                        transform=axes[0, 0].transAxes, fontsize=9, color="0.3")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.suptitle(f"Fault-tolerance envelope — {campaign.robot.label()}, {campaign.runs} samples\n"
                 "success: no divergence, and back inside the nominal funnel within 2 s after a "
                 "transient fault ends", fontsize=9, y=0.995)
    if labels:
        fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.955),
                   ncol=len(labels), frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    path = Path(out_dir) / "envelope.png"
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
