r"""A campaign on a task (an end-effector path): fault onsets in motion and at rest, EE columns.

The end-effector columns of its rows, and where its faults start.

**Onsets.** A pick-and-place arm spends part of its time moving and part at rest, and a fault
matters differently in each (a lock at rest holds the pose; in motion it stops the move). When
the campaign's reference is an :class:`~ftc_pin.control.ee_path.EndEffectorPath` or joint
waypoints (:class:`~ftc_pin.control.waypoints.WaypointReference`) with rests,
the onset's uniform draw u ∈ [0, 1) picks the phase and the time within it: u < ½ places the
onset at rest, at the fraction 2u along the rests (inside the onset bounds) laid end to end;
u ≥ ½ in motion, at the fraction 2u − 1 along the moves. So half the onsets fall in each phase
whatever their shares of the run, and within a phase the onset is uniform. A reference without
rests (the paper's sinusoid) keeps the plain uniform draw, so its campaigns are unchanged bit
for bit. The phase is the row's ``fault_phase``.

**Columns** (:data:`TASK_COLUMNS`): ``ee_rms_mm``, ``ee_max_mm`` (over the metrics window),
``ee_waypoint_max_mm`` (the worst error at a waypoint's time), ``settle_worst_s`` (the longest
settling time over the rests; ∞ when one did not settle) and ``unsettled_rests``, from
:func:`~ftc_pin.sim.task_metrics.task_metrics`.
"""

from __future__ import annotations

import math

from ftc_pin.campaign.spec import uniform_draw
from ftc_pin.control.ee_path import EndEffectorPath
from ftc_pin.control.waypoints import WaypointReference

#: The columns a task campaign's rows add (module docstring).
TASK_COLUMNS = ("fault_phase", "ee_rms_mm", "ee_max_mm", "ee_waypoint_max_mm",
                "settle_worst_s", "unsettled_rests")


def task_path(scenario) -> EndEffectorPath | WaypointReference | None:
    """The scenario's end-effector path or joint waypoints, or None (no rests, no waypoints)."""
    ref = scenario.reference
    return ref if isinstance(ref, (EndEffectorPath, WaypointReference)) else None


def _clipped(intervals, bounds) -> list[tuple[float, float]]:
    lo, hi = bounds
    return [(max(a, lo), min(b, hi)) for a, b in intervals if min(b, hi) > max(a, lo)]


def _along(intervals, fraction: float) -> float:
    """The time at ``fraction`` ∈ [0, 1) of the intervals' total length, laid end to end."""
    total = sum(b - a for a, b in intervals)
    left = fraction * total
    for a, b in intervals:
        if left < b - a:
            return a + left
        left -= b - a
    return intervals[-1][1]


def onset_draw(u: float, bounds, scenario) -> float:
    """The fault onset [s] for the unit draw ``u`` within ``bounds`` (module docstring)."""
    path = task_path(scenario)
    if path is None:
        return uniform_draw(u, bounds)
    rests = _clipped(path.rests(scenario.duration), bounds)
    moves = _clipped(path.motions(scenario.duration), bounds)
    if not rests or not moves:
        return uniform_draw(u, bounds)
    return _along(rests, 2.0 * u) if u < 0.5 else _along(moves, 2.0 * u - 1.0)


def fault_phase(t: float, scenario) -> str:
    """"rest" or "motion" at time t [s] of the scenario's path ("" without one)."""
    path = task_path(scenario)
    if path is None:
        return ""
    return "rest" if any(a <= t < b for a, b in path.rests(scenario.duration)) else "motion"


def task_columns(result, robot, scenario, onset: float | None) -> dict:
    """The row's task columns (all None for a run without a result)."""
    from ftc_pin.sim.task_metrics import task_metrics

    path = task_path(scenario)
    phase = "" if onset is None or path is None else fault_phase(onset, scenario)
    if path is None or result is None:
        return {"fault_phase": phase, **{c: None for c in TASK_COLUMNS[1:]}}
    m = task_metrics(result, robot, path, scenario.metrics_window)
    points = [x for x in m.waypoint_mm if math.isfinite(x)]
    return {"fault_phase": phase,
            "ee_rms_mm": m.rms_mm if math.isfinite(m.rms_mm) else None,
            "ee_max_mm": m.max_mm if math.isfinite(m.max_mm) else None,
            "ee_waypoint_max_mm": max(points) if points else None,
            "settle_worst_s": (None if math.isnan(m.worst_settling_s)
                               else m.worst_settling_s),
            "unsettled_rests": m.unsettled}


__all__ = ["TASK_COLUMNS", "fault_phase", "onset_draw", "task_columns", "task_path"]
