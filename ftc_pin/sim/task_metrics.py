r"""Metrics that fit a task: the end-effector error, at each waypoint, and settling at each rest.

For a run that follows an :class:`~ftc_pin.control.ee_path.EndEffectorPath` (a line, a circle,
timed waypoints, the pick-and-place preset) or joint waypoints
(:class:`~ftc_pin.control.waypoints.WaypointReference`), with p(q) the end-effector position of
the controller's model and p_d(t) the path (for joint waypoints, p(q_d(t)) of the run's
reference):

* ``rms_mm``, ``max_mm``: ‖p(q(t)) − p_d(t)‖ over the metrics window [mm], as ISE and IAE are
  (so the scenario's initial tracking error is not counted);
* ``waypoint_mm``: the error at each waypoint's time t_k, k ≥ 1 (where the path arrives; the
  start is the initial error) [mm];
* ``settling_s``: for each rest (``rests``: a pause
  between two equal waypoints, or the hold after the last) that starts inside the window, the
  time from the rest's start until the error stays within ``band`` to the rest's end [s]
  (0 if it never leaves it; None if it is outside at the rest's end: not settled). This is
  the control engineer's settling time with an absolute band; ISO 9283:1998 §7.5 (position
  stabilisation time) measures the same from the first entry into the band. The default band
  is 1 mm, a lenient positioning tolerance for an industrial arm (a UR5's rated
  repeatability is ±0.1 mm).

Only the run's finite samples count (a diverged run's up to its divergence); a rest the run
did not reach is None.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ftc_pin.control.ee_path import ee_positions

#: The settling band [m] (module docstring).
DEFAULT_BAND = 1e-3


@dataclass(frozen=True)
class TaskMetrics:
    """A run's end-effector metrics on its path (module docstring). Lengths in mm, times in s.

    Attributes:
        rms_m, max_m: over the metrics window [m] (nan when no sample is finite).
        waypoint_mm: at each waypoint time t_k, k ≥ 1, inside the run (nan where not finite).
        rests: the (start, end) [s] of each rest counted.
        settling_s: per rest, the settling time, or None (not settled or not reached).
        band_mm: the settling band.
    """

    rms_m: float
    max_m: float
    waypoint_mm: tuple[float, ...]
    rests: tuple[tuple[float, float], ...]
    settling_s: tuple[float | None, ...]
    band_mm: float

    @property
    def rms_mm(self) -> float:
        """The RMS error [mm]."""
        return self.rms_m * 1e3

    @property
    def max_mm(self) -> float:
        """The largest error [mm]."""
        return self.max_m * 1e3

    @property
    def unsettled(self) -> int:
        """How many rests did not settle."""
        return sum(s is None for s in self.settling_s)

    @property
    def worst_settling_s(self) -> float:
        """The longest settling time [s]; inf if a rest did not settle, nan without rests."""
        if not self.settling_s:
            return math.nan
        return math.inf if self.unsettled else max(s for s in self.settling_s if s is not None)

    def as_dict(self) -> dict:
        """JSON-ready (nan and inf as None)."""
        def safe(x):
            return None if x is None or not math.isfinite(x) else float(x)

        return {"rms_mm": safe(self.rms_mm), "max_mm": safe(self.max_mm),
                "waypoint_mm": [safe(x) for x in self.waypoint_mm],
                "rests": [list(r) for r in self.rests],
                "settling_s": [safe(s) for s in self.settling_s],
                "unsettled": self.unsettled, "band_mm": self.band_mm}


def has_task_metrics(reference, model) -> bool:
    """Whether a run of ``model`` on ``reference`` gets :func:`task_metrics`.

    An end-effector path or joint waypoints, on a Pinocchio arm (the closed-form model has no
    frames).
    """
    from ftc_pin.control.ee_path import EndEffectorPath
    from ftc_pin.control.waypoints import WaypointReference

    return (isinstance(reference, (EndEffectorPath, WaypointReference))
            and hasattr(model, "model") and hasattr(model, "ee_frame_id"))


def task_metrics(result, model, path, window: tuple[float, float],
                 band: float = DEFAULT_BAND) -> TaskMetrics:
    """The end-effector metrics of ``result`` on ``path`` (module docstring).

    Args:
        result: a run (anything with ``t`` (T,) [s] and ``q`` (T, nq); for joint waypoints
            also the reference ``q_ref`` (T, nq), as a SimResult's ``arrays``).
        model: the arm it ran (a RobotModel).
        path: the :class:`~ftc_pin.control.ee_path.EndEffectorPath` or
            :class:`~ftc_pin.control.waypoints.WaypointReference` it followed.
        window: (t0, t1) [s], the metrics window.
        band: the settling band [m].
    """
    t = np.asarray(result.t, dtype=float)
    q = np.asarray(result.q, dtype=float)
    keep = np.all(np.isfinite(q), axis=1)
    t, q = t[keep], q[keep]
    end = float(t[-1]) if t.size else -math.inf
    if not t.size:
        dist = np.zeros(0)
    elif hasattr(path, "desired"):
        dist = np.linalg.norm(ee_positions(model, q) - path.desired(model, t), axis=1)
    else:                                          # joint waypoints: p(q_d) of the run
        arrays = getattr(result, "arrays", None)
        q_ref = np.asarray(arrays["q_ref"] if arrays is not None else result.q_ref)[keep]
        dist = np.linalg.norm(ee_positions(model, q) - ee_positions(model, q_ref), axis=1)
    inside = (t >= window[0]) & (t <= window[1])
    rms = float(np.sqrt(np.mean(dist[inside] ** 2))) if inside.any() else math.nan
    worst = float(dist[inside].max()) if inside.any() else math.nan
    waypoint = tuple(_at(t, dist, float(tk)) * 1e3 for tk in path.waypoint_times
                     if tk <= window[1])
    rests = tuple((a, b) for a, b in path.rests(window[1]) if a >= window[0])
    settling = tuple(_settling(t, dist, a, b, band) if b <= end + 1e-12 else None
                     for a, b in rests)
    return TaskMetrics(rms, worst, waypoint, rests, settling, band * 1e3)


def _at(t: np.ndarray, dist: np.ndarray, tk: float) -> float:
    """Dist at the sample nearest tk [m] (nan beyond the run)."""
    if t.size == 0 or tk > t[-1] + 1e-12:
        return math.nan
    k = int(np.clip(np.searchsorted(t, tk - 1e-12), 0, t.size - 1))
    return float(dist[k])


def _settling(t: np.ndarray, dist: np.ndarray, a: float, b: float, band: float) -> float | None:
    """Time from a until dist stays within band up to b [s]; None if outside at b."""
    span = np.flatnonzero((t >= a - 1e-12) & (t <= b + 1e-12))
    if span.size == 0:
        return None
    outside = np.flatnonzero(dist[span] > band)
    if outside.size == 0:
        return 0.0
    last = int(outside[-1])
    if last == span.size - 1:
        return None
    return float(t[span[last + 1]] - a)


__all__ = ["DEFAULT_BAND", "TaskMetrics", "has_task_metrics", "task_metrics"]
