"""A run that finished but means nothing: status "degenerate", with its cause.

A run that did not diverge can still be no evidence about its controller (issue 37, class 5:
a forearm of 7.4 kg with 128 kg·m² against a 7 N·m limit was saturated 100 % of the run, a
joint drifted to −22 rad past its ±1.57 rad limit and the diagnoser reported 98 faults, none
injected, and the run said "ok"). :func:`degenerate_cause` names what makes a finished run
degenerate, "" when nothing does. Each test looks at the **fault-free part** of the run
(t before the first onset of any fault of the scenario, the whole run when there is none):
what a fault does afterwards (a floating joint the controller cannot hold, a mis-isolated
diagnosis) is what fault-tolerant control is measured on, not a sign that the set-up is
wrong; before it, the arm is the model and nothing else.

* **saturated**: a joint whose law asked for more than its effort limit (|u| > u_m) during
  at least :data:`SATURATED_FRACTION` of the fault-free steps, once that part lasts
  :data:`MIN_JUDGED_TIME`: the actuators, not the controller, set the motion (or gains
  whose loop the control period cannot carry chatter between the limits: issue 37, item 9,
  :func:`~ftc_pin.presets.arms.sampled_inertia`);
* **out of range**: a joint's position beyond its URDF limits by more than
  :data:`RANGE_MARGIN` of its range (ftc_pin's Pinocchio plant does not enforce position
  limits, so the run swept where the arm cannot go); a joint without finite limits is not
  checked, nor an arm with a continuous joint (its coordinates are cos/sin);
* **spurious diagnoses**: at least :data:`SPURIOUS_DIAGNOSES` fault diagnoses (a
  ``pending`` event is not one) before any fault was injected.

The thresholds leave the paper's runs far inside: on the paper's scenario with
:data:`~ftc_pin.presets.paper.PAPER_GAINS` each of the 13 registered controllers (bc …
pdg_pid) saturates at most 0.03 % of the steps, keeps |q| ≤ 0.77 rad against ±π limits (BC,
BCESO, FTBCESO ≤ 0.54 rad), and diagnoses only after the faults' onsets (15 s and 20 s);
Table 3's strict-law runs are "ok" too (tests/test_degenerate_runs.py). A diverged run stays "diverged".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: A joint saturated during at least this share of the fault-free steps makes the run
#: degenerate. Half the time at the limit means the torque bound, not the law, shapes the
#: motion for most of the run: a tuned law saturates in short transients (the paper's arm 0 %,
#: the campaigns' median duty is a few %), so a majority is out of proportion.
SATURATED_FRACTION = 0.5
#: The saturation test needs a fault-free part at least this long [s]: the start transient
#: (initial error, the funnel's wide μ0) may saturate briefly, and a fault a few tenths of a
#: second in leaves nothing else to judge.
MIN_JUDGED_TIME = 1.0
#: A joint past its limits by more than this share of its range makes the run degenerate.
#: Overshooting a limit a little is a tracking error worth scoring (a reference near the
#: limit); half a range beyond it is motion the real arm cannot make (it would hit its stops).
RANGE_MARGIN = 0.5
#: This many fault diagnoses before any fault was injected make the run degenerate. One or two
#: false alarms are a diagnoser result (campaigns count them); repeated ones mean the model
#: the observer uses does not describe the arm (issue 37's run had 98).
SPURIOUS_DIAGNOSES = 5
_TOL = 1e-9
#: The statuses of a run that finished: its metrics are finite and scored as they ran. A
#: degenerate run is scored too (its ISE is what happened, and its funnel exits and
#: saturation already rate it), but counted apart from "ok" everywhere: the campaign tables
#: and the league have a "degenerate" count, tune's statuses name it, and simulate exits 1.
FINISHED = ("ok", "degenerate")


@dataclass(frozen=True)
class JointRanges:
    """Position limits of a run's joints, in ``SimResult.position`` coordinates (q ⊖ neutral).

    Attributes:
        lower: lower limit per joint [rad or m], shape (nv,); −inf (or a huge value) where
            there is none.
        upper: upper limit per joint [rad or m], shape (nv,).
        units: the position unit per joint ("rad", "m"), for the message.
    """

    lower: np.ndarray
    upper: np.ndarray
    units: tuple = ()


def degenerate_cause(result, faults=(), ranges: JointRanges | None = None) -> str:
    """Why the finished run ``result`` is degenerate (module docstring), "" when it is not.

    Args:
        result: a :class:`~ftc_pin.sim.result.SimResult` (a diverged one gives "").
        faults: the scenario's faults (each with an ``onset`` [s]).
        ranges: the joints' position limits (:func:`joint_ranges`); None: no range check.

    Returns:
        The causes joined by "; ", each naming the joint, the number and the fix.
    """
    if result.divergence is not None:
        return ""
    t = np.asarray(result.arrays["t"], dtype=float)
    onset = first_onset(faults)
    healthy = t < onset - _TOL
    if not healthy.any():
        return ""
    names = list(result.joint_names)
    causes = []
    if t[healthy][-1] - t[0] >= MIN_JUDGED_TIME - _TOL:
        causes += _saturation_causes(np.asarray(result.arrays["saturated"], dtype=bool)[healthy],
                                     names)
    if ranges is not None:
        causes += _range_causes(np.asarray(result.arrays["position"], dtype=float)[healthy],
                                names, ranges)
    spurious = spurious_diagnoses(result, faults)
    if len(spurious) >= SPURIOUS_DIAGNOSES:
        first = spurious[0]
        causes.append(f"{len(spurious)} fault diagnoses with no fault injected (first on "
                      f"{first['joint']} at t = {float(first['t']):.3g} s): the model the "
                      "observer uses does not describe the arm (check the URDF's <inertial>)")
    return "; ".join(causes)


def first_onset(faults=()) -> float:
    """The first onset of the scenario's faults [s] (inf when it has none)."""
    onsets = [getattr(f, "onset", None) for f in faults]
    return min((float(o) for o in onsets if o is not None), default=np.inf)


def _saturation_causes(saturated: np.ndarray, names: list) -> list[str]:
    if not saturated.size:
        return []
    share = saturated.mean(axis=0)
    j = int(np.argmax(share))
    if share[j] < SATURATED_FRACTION:
        return []
    return [f"{names[j]} saturated {100 * share[j]:.0f} % of the fault-free run (the actuators, "
            "not the controller, set the motion: check the URDF's <inertial> and <limit "
            "effort>, the scenario's stages, and gains too fast for the control period dt)"]


def _range_causes(position: np.ndarray, names: list, ranges: JointRanges) -> list[str]:
    lower = np.asarray(ranges.lower, dtype=float)
    upper = np.asarray(ranges.upper, dtype=float)
    units = list(ranges.units) or ["rad"] * len(names)
    out = []
    with np.errstate(over="ignore", invalid="ignore"):
        span = upper - lower
    for j, name in enumerate(names):
        lo, hi = lower[j], upper[j]
        if not (np.isfinite(span[j]) and span[j] > 0):
            continue
        margin = RANGE_MARGIN * span[j]
        low, high = float(position[:, j].min()), float(position[:, j].max())
        if low < lo - margin or high > hi + margin:
            worst = low if lo - low > high - hi else high
            out.append(f"{name} reached {worst:.3g} {units[j]}, past its range [{lo:.3g}, "
                       f"{hi:.3g}] {units[j]} by more than {RANGE_MARGIN:.0%} of it (the plant "
                       "does not stop it there: check the URDF's <inertial> and <limit "
                       "effort>, or the reference)")
    return out


def spurious_diagnoses(result, faults=()) -> list[dict]:
    """The diagnosis events of ``result`` (not ``pending``) before any fault was injected."""
    onset = first_onset(faults)
    return [e for e in result.diagnoses if e.get("kind") != "pending"
            and float(e["t"]) < onset - _TOL]


def joint_ranges(model) -> JointRanges | None:
    """The position limits of ``model`` (a RobotModel) as :class:`JointRanges`, or None.

    None for a model without limits or with a joint whose coordinates are not its position
    (a continuous joint's cos/sin): such an arm is not range-checked.
    """
    lower = getattr(model, "lower_position_limit", None)
    upper = getattr(model, "upper_position_limit", None)
    if lower is None or upper is None or not getattr(model, "is_euclidean", False):
        return None
    neutral = np.asarray(model.neutral(), dtype=float)
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    if lower.shape != neutral.shape or upper.shape != neutral.shape:
        return None
    units = getattr(model, "joint_units", None)
    with np.errstate(over="ignore", invalid="ignore"):
        return JointRanges(lower - neutral, upper - neutral,
                           () if units is None else tuple(u.position for u in units))


__all__ = ["FINISHED", "MIN_JUDGED_TIME", "RANGE_MARGIN", "SATURATED_FRACTION", "SPURIOUS_DIAGNOSES",
           "JointRanges", "degenerate_cause", "first_onset", "joint_ranges",
           "spurious_diagnoses"]
