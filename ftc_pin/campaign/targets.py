"""Issue 26's campaign targets, read off a campaign's rows: recovery, paired ISE against BC, diagnosis.

The definitions (issue 26): a transient fault is
*recovered* when the joints are back inside the nominal funnel within 2 s after a lock, float,
loss of effectiveness or bias ends, and within 2 s + 3 d after a hard-over of duration d (a
joint driven at u_m for d seconds cannot come back faster under any law bounded by u_m); the
fault-tolerant law must have ISE ≤ 1.1 × BC's on ≥ 95 % of the same samples, a median ISE ≤
BC's, and no divergence. :func:`fault_tolerance_targets` computes those figures and the
diagnosis rates (:func:`~ftc_pin.campaign.table.diagnosis_summary`) for one controller of a
campaign; the campaign's own ``recovered`` column keeps the flat 2 s of
:data:`~ftc_pin.campaign.table.RECOVERY_LIMIT` that the published league tables use.
"""

from __future__ import annotations

import math

import numpy as np

from ftc_pin.campaign.table import RECOVERY_LIMIT, diagnosis_summary

#: the paired target: the controller's ISE at most this multiple of the baseline's
PAIRED_FACTOR = 1.1
#: extra recovery time per second of hard-over [s/s]
HARD_OVER_ALLOWANCE = 3.0


def recovery_allowance(fault_kind: str, duration: float) -> float:
    """The time a transient fault of ``duration`` [s] leaves to be back in the funnel [s]."""
    extra = HARD_OVER_ALLOWANCE * duration if fault_kind == "hard_over" else 0.0
    return RECOVERY_LIMIT + extra


def fault_tolerance_targets(rows: list, controller: str = "ftbceso",
                            baseline: str = "bc") -> dict:
    """Issue 26's figures for ``controller`` against ``baseline`` on a campaign's rows.

    Returns:
        runs, diverged, errors; transient (runs of a fault that ends within the run) and
        recovered (of those, back inside the nominal funnel within :func:`recovery_allowance`);
        paired (samples where both ran), within_factor (share with ISE ≤ PAIRED_FACTOR × the
        baseline's), median_ise and baseline_median_ise [rad²]; missed (faults no alarm
        saw), missed_largest (their largest magnitude m), missed_below_013 (how many had
        m < 0.13); diagnosis: the
        :func:`~ftc_pin.campaign.table.diagnosis_summary` of the controller's rows.
    """
    mine = [r for r in rows if r["controller"] == controller]
    base = {r["sample"]: r for r in rows if r["controller"] == baseline
            and r["status"] != "error"}
    ok = [r for r in mine if r["status"] != "error"]
    transient = [r for r in ok if r["fault_kind"] != "none" and not r.get("permanent")
                 and math.isfinite(float(r["fault_end"]))]
    recovered = [r for r in transient if not r["diverged"] and r["recovery_time"] is not None
                 and float(r["recovery_time"]) <= recovery_allowance(
                     r["fault_kind"], float(r["fault_end"]) - float(r["fault_onset"]))]
    pairs = [(r, base[r["sample"]]) for r in ok if r["sample"] in base]
    within = [a["ise"] <= PAIRED_FACTOR * b["ise"] for a, b in pairs]
    missed = [float(r["fault_magnitude"]) for r in ok
              if r["fault_kind"] != "none" and not r["diag_detected"]]
    return {"controller": controller, "baseline": baseline, "runs": len(mine),
            "diverged": sum(bool(r["diverged"]) for r in mine),
            "errors": len(mine) - len(ok),
            "transient": len(transient), "recovered": len(recovered),
            "paired": len(pairs),
            "within_factor": float(np.mean(within)) if within else None,
            "median_ise": float(np.median([r["ise"] for r in ok])) if ok else None,
            "baseline_median_ise": (float(np.median([b["ise"] for _, b in pairs]))
                                    if pairs else None),
            "missed": len(missed), "missed_largest": max(missed) if missed else None,
            "missed_below_013": sum(m < 0.13 for m in missed),
            "diagnosis": diagnosis_summary(mine)}


def targets_markdown(named: dict[str, dict]) -> str:
    """One table row per campaign (``{label: fault_tolerance_targets(...)}``)."""
    def pct(x):
        return "–" if x is None else f"{100 * x:.1f} %"
    lines = ["| campaign | recovered (2 s; 2 s + 3d hard-over) | ISE ≤ 1.1 × BC | median ISE "
             "vs BC [rad²] | diverged | detected | isolated | kind (strict) | median delay "
             "| median abs(α̂ − α) | missed (largest m) | runs with a false alarm |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for label, t in named.items():
        g = t["diagnosis"]
        rec = f"{t['recovered']}/{t['transient']}" if t["transient"] else "–"
        med = ("–" if t["median_ise"] is None else
               f"{t['median_ise']:.3g} vs {t['baseline_median_ise']:.3g}"
               if t["baseline_median_ise"] is not None else f"{t['median_ise']:.3g}")
        delay = "–" if g["delay_median"] is None else f"{1000 * g['delay_median']:.1f} ms"
        alpha = "–" if g["alpha_error_median"] is None else f"{g['alpha_error_median']:.1e}"
        missed = (f"{t['missed']} ({t['missed_largest']:.2f})" if t["missed"] else
                  "0" if g["faults"] else "–")
        lines.append(f"| {label} | {rec} | {pct(t['within_factor'])} | {med} | "
                     f"{t['diverged']} | {g['detected']}/{g['faults']} | {pct(g['isolated'])} | "
                     f"{pct(g['kind_correct'])} ({pct(g.get('kind_strict'))}) | {delay} | "
                     f"{alpha} | {missed} | {g['false_alarm_runs']}/{g['runs']} |")
    return "\n".join(lines) + "\n"


__all__ = ["HARD_OVER_ALLOWANCE", "PAIRED_FACTOR", "fault_tolerance_targets",
           "recovery_allowance", "targets_markdown"]
