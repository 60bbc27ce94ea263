r"""Set-points and timed joint waypoints: :class:`HoldReference` and :class:`WaypointReference`.

Both satisfy :class:`~ftc_pin.control.reference.Reference`: q_d(t) = centre ⊕ δ(t), δ an
offset in the tangent space (so continuous joints work), sampled by the simulator once on its
time grid (docs/design.md §10).

Between waypoints p_k (at t_k) and p_{k+1} (at t_{k+1}), T = t_{k+1} − t_k, Δ = p_{k+1} − p_k,
u = t − t_k, τ = u / T, every segment rest-to-rest (zero velocity and acceleration at each
waypoint for the quintic, zero velocity for the trapezoid):

* ``quintic`` (minimum jerk): δ = p_k + Δ s(τ), s(τ) = 10τ³ − 15τ⁴ + 6τ⁵, so
  ẋd = Δ s'(τ)/T, ẍd = Δ s''(τ)/T²; peak speed 15/8 |Δ|/T, peak acceleration
  10/√3 |Δ|/T² (Biagiotti & Melchiorri 2008, ch. 2; Siciliano et al. 2009, §4.2.1).
* ``trapezoid`` (trapezoidal velocity), acceleration time t_a (the same for every joint of a
  segment, so the joints start and stop together), cruise speed v_c = Δ/(T − t_a),
  acceleration a = v_c/t_a: δ = p_k + ½ a u² for u < t_a; p_k + v_c (u − t_a/2) up to
  T − t_a; p_{k+1} − ½ a (T − u)² after (Biagiotti & Melchiorri 2008, ch. 3; Siciliano et al.
  2009, §4.2.1). t_a is T/3 (v_c = 1.5 Δ/T) moved into the interval that the limits
  |v_c| ≤ v_max, |a| ≤ a_max allow.

Without times, each segment lasts the least time in which every joint keeps within v_max and
a_max: the largest over joints of 15|Δ|/(8 v_max) and √(10|Δ|/(√3 a_max)) (quintic); with
C = max |Δ|/v_max and A = max |Δ|/a_max over the joints, T = C + A/C (t_a = A/C), or
T = 2√A (t_a = √A, a triangle) when C² < A (trapezoid: one joint alone gives the familiar
|Δ|/v_max + v_max/a_max, or 2√(|Δ|/a_max) when |Δ| < v_max²/a_max). Before the first time the reference holds
the first waypoint, after the last time the last one. At a switch time the right-hand value
is sampled (the trapezoid's acceleration jumps there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ftc_pin._validation import broadcast, numeric_array, per_joint
from ftc_pin.control.reference import ReferenceSample, check_samples
from ftc_pin.exceptions import InvalidReference

PROFILES = ("quintic", "trapezoid")
#: Peak |s'| and |s''| of the quintic s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ on [0, 1].
QUINTIC_PEAK_VELOCITY, QUINTIC_PEAK_ACCELERATION = 15.0 / 8.0, 10.0 / math.sqrt(3.0)


def _centre_array(centre) -> np.ndarray | None:
    if centre is None:
        return None
    c = numeric_array("centre", centre, error=InvalidReference).copy()
    if c.ndim != 1 or not np.all(np.isfinite(c)):
        raise InvalidReference(f"centre must be a finite 1-D configuration, got {c}.")
    c.flags.writeable = False
    return c


def _centre_for(centre: np.ndarray | None, model) -> np.ndarray:
    if centre is None:
        return model.neutral()
    if centre.size != model.nq:
        raise InvalidReference(f"reference centre has {centre.size} entries; the model has "
                               f"nq = {model.nq}.")
    return np.array(centre)


def _times_of(t) -> np.ndarray:
    return np.atleast_1d(np.asarray(t, dtype=float))


@dataclass(frozen=True)
class HoldReference:
    """A set-point: δ(t) = offset, ẋd = ẍd = 0 (regulation to centre ⊕ offset).

    Attributes:
        offset: δ [rad or m], scalar or per joint (nv,).
        centre: centre configuration, shape (nq,); None means the model's neutral one.
    """

    offset: np.ndarray | float = 0.0
    centre: np.ndarray | None = None

    def __post_init__(self):
        object.__setattr__(self, "offset", per_joint("offset", self.offset, error=InvalidReference))
        object.__setattr__(self, "centre", _centre_array(self.centre))

    def centre_for(self, model) -> np.ndarray:
        """The centre configuration for ``model``, shape (nq,)."""
        return _centre_for(self.centre, model)

    def sample(self, t: float, nv: int) -> ReferenceSample:
        """δ, ẋd, ẍd at time t [s], each shape (nv,)."""
        return ReferenceSample(np.array(broadcast("offset", self.offset, nv, InvalidReference)),
                               np.zeros(nv), np.zeros(nv))

    def sample_many(self, t: np.ndarray, nv: int) -> ReferenceSample:
        """:meth:`sample` at each of the times t (n,) [s]: arrays of shape (n, nv)."""
        n = _times_of(t).size
        offset = broadcast("offset", self.offset, nv, InvalidReference)
        return ReferenceSample(np.tile(offset, (n, 1)), np.zeros((n, nv)), np.zeros((n, nv)))

    def check(self, model) -> None:
        """Refuse a set-point beyond the arm's position limits (ReferenceBeyondLimits)."""
        check_samples(model, self.centre_for(model), self.sample_many(np.zeros(1), model.nv),
                      lambda k: "the set-point")


def quintic(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ and its first two derivatives in τ, each the shape of τ."""
    s = tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
    ds = 30.0 * tau * tau * (1.0 - tau) ** 2
    dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
    return s, ds, dds


def least_duration(profile: str, distance: np.ndarray, v_max: np.ndarray,
                   a_max: np.ndarray) -> float:
    """The least segment time [s] in which every joint moves rest to rest with ``profile``.

    ``distance`` (nv,) [rad], under v_max (nv,) [rad/s] and a_max (nv,) [rad/s²].
    """
    d = np.abs(distance)
    if profile == "quintic":
        need = np.maximum(QUINTIC_PEAK_VELOCITY * d / v_max,
                          np.sqrt(QUINTIC_PEAK_ACCELERATION * d / a_max))
        return float(need.max())
    # Synchronised trapezoid: one t_a and T for all joints, c = T − t_a ≥ C = max |Δ|/v_max,
    # t_a c ≥ A = max |Δ|/a_max, t_a ≤ c; T = c + A/c is least at c = max(C, √A).
    C, A = float((d / v_max).max()), float((d / a_max).max())
    c = max(C, math.sqrt(A))
    return c + A / c if c > 0 else 0.0


def _accel_window(duration: float, distance: np.ndarray, v_max, a_max) -> tuple[float, float, int]:
    """[lo, hi] of the acceleration times t_a the limits allow on one trapezoid segment.

    The third value is the joint that sets the tighter bound (for the message).
    """
    d = np.abs(distance)
    lo, hi, joint = 0.0, 0.5 * duration, 0
    for j in range(d.size):
        if a_max is not None:
            disc = duration * duration - 4.0 * d[j] / a_max[j]
            lo_j = 0.5 * (duration - math.sqrt(max(disc, 0.0))) if disc > -1e-12 * duration ** 2 \
                else math.inf
            if lo_j > lo:
                lo, joint = lo_j, j
        if v_max is not None and duration - d[j] / v_max[j] < hi:
            hi, joint = duration - d[j] / v_max[j], j
    return lo, hi, joint


@dataclass(frozen=True)
class WaypointReference:
    """Joint waypoints with times, rest-to-rest with a quintic or trapezoidal profile.

    Attributes:
        points: the waypoints, shape (m, nv), m >= 2: offsets δ from the centre [rad or m],
            or joint positions q when ``absolute``.
        times: t_k of each waypoint, shape (m,) [s], t_0 >= 0 and strictly increasing; None
            derives them from ``v_max`` and ``a_max`` (t_0 = 0, each segment the least time
            its slowest joint needs: module docstring).
        profile: "quintic" (minimum jerk) or "trapezoid" (trapezoidal velocity).
        absolute: the points are joint positions (an arm without continuous joints); the
            centre is then ``centre`` if given, else the first point.
        v_max: speed limit [rad/s], scalar or per joint (> 0), or None.
        a_max: acceleration limit [rad/s²], scalar or per joint (> 0), or None.
        centre: centre configuration, shape (nq,); None means the model's neutral one (the
            first point when ``absolute``).
    """

    points: np.ndarray
    times: np.ndarray | None = None
    profile: str = "quintic"
    absolute: bool = False
    v_max: np.ndarray | float | None = None
    a_max: np.ndarray | float | None = None
    centre: np.ndarray | None = None
    _offsets: np.ndarray = field(init=False, repr=False, compare=False)
    _times: np.ndarray = field(init=False, repr=False, compare=False)
    _accel_time: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        points = self._points()
        nv = points.shape[1]
        if self.profile not in PROFILES:
            raise InvalidReference(f"profile must be one of {', '.join(PROFILES)}, got "
                                   f"{self.profile!r}.")
        if not isinstance(self.absolute, (bool, np.bool_)):
            raise InvalidReference(f"absolute must be true or false, got {self.absolute!r}.")
        centre = _centre_array(self.centre)
        offsets = points
        if self.absolute:
            centre = points[0].copy() if centre is None else centre
            if centre.size != nv:
                raise InvalidReference(f"centre has {centre.size} entries; absolute waypoints "
                                       f"have {nv} (one per joint).")
            offsets = points - centre
            centre.flags.writeable = False
        limits = [None if x is None else broadcast(name, per_joint(name, x, nv, positive=True,
                                                                   error=InvalidReference),
                                                   nv, InvalidReference)
                  for name, x in (("v_max", self.v_max), ("a_max", self.a_max))]
        times = self._timed(offsets, *limits)
        if self.times is not None:
            object.__setattr__(self, "times", times.copy())
            self.times.flags.writeable = False
        for name, value in (("points", points), ("centre", centre), ("_offsets", offsets),
                            ("_times", times), ("v_max", limits[0]), ("a_max", limits[1]),
                            ("_accel_time", self._accel_times(offsets, times, *limits))):
            if value is not None:
                value.flags.writeable = False
            object.__setattr__(self, name, value)

    def _points(self) -> np.ndarray:
        points = numeric_array("points", self.points, error=InvalidReference).copy()
        if points.ndim != 2 or points.shape[0] < 2 or points.shape[1] < 1:
            raise InvalidReference(
                f"points must be a list of at least 2 waypoints, each a list with one value per "
                f"joint (shape (m, nv)), got shape {points.shape}; for one point use a "
                "HoldReference (kind = \"hold\").")
        bad = np.argwhere(~np.isfinite(points))
        if bad.size:
            k, j = bad[0]
            raise InvalidReference(f"points: waypoint {k}, joint {j} is {points[k, j]}; give "
                                   "finite numbers.")
        return points

    def _timed(self, offsets: np.ndarray, v_max, a_max) -> np.ndarray:
        m = offsets.shape[0]
        if self.times is None:
            if v_max is None or a_max is None:
                raise InvalidReference("waypoints without times need v_max and a_max (or use "
                                       "WaypointReference.timed(model, points)); give times, or "
                                       "both limits.")
            steps = [least_duration(self.profile, offsets[k + 1] - offsets[k], v_max, a_max)
                     for k in range(m - 1)]
            for k, step in enumerate(steps):
                if step <= 0:
                    raise InvalidReference(f"waypoints {k} and {k + 1} are equal and no times "
                                           "are given: give times (to pause there) or drop the "
                                           "repeated waypoint.")
            return np.concatenate([[0.0], np.cumsum(steps)])
        times = numeric_array("times", self.times, error=InvalidReference).copy()
        if times.shape != (m,):
            raise InvalidReference(f"times must have one entry per waypoint ({m}), got shape "
                                   f"{times.shape}.")
        bad = np.flatnonzero(~np.isfinite(times))
        if bad.size:
            raise InvalidReference(f"times[{bad[0]}] is {times[bad[0]]}; give finite times [s].")
        if times[0] < 0:
            raise InvalidReference(f"times[0] = {times[0]:g} s is negative; waypoint times "
                                   "start at 0 s or later.")
        back = np.flatnonzero(np.diff(times) <= 0)
        if back.size:
            k = int(back[0]) + 1
            raise InvalidReference(f"times must increase: times[{k}] = {times[k]:g} s is not "
                                   f"after times[{k - 1}] = {times[k - 1]:g} s; give strictly "
                                   "increasing times, one per waypoint.")
        return times

    def _accel_times(self, offsets, times, v_max, a_max) -> np.ndarray:
        """t_a of each segment (trapezoid; the limits checked for either profile)."""
        out = np.zeros(len(times) - 1)
        for k in range(len(out)):
            duration, distance = times[k + 1] - times[k], offsets[k + 1] - offsets[k]
            where = f"segment {k} → {k + 1} ({times[k]:g} … {times[k + 1]:g} s)"
            if self.profile == "quintic":
                self._quintic_fits(where, duration, distance, v_max, a_max)
                continue
            lo, hi, joint = _accel_window(duration, distance, v_max, a_max)
            if not (math.isfinite(lo) and hi > 0 and lo <= hi * (1 + 1e-9) + 1e-12 * duration):
                raise InvalidReference(
                    f"{where}: joint {joint} cannot move {abs(distance[joint]):.6g} in "
                    f"{duration:.6g} s with a trapezoid within v_max and a_max; give a longer "
                    "segment time, larger limits, or no times (derived from the limits).")
            out[k] = min(max(duration / 3.0, lo), max(hi, lo))
        return out

    @staticmethod
    def _quintic_fits(where: str, duration: float, distance, v_max, a_max) -> None:
        d = np.abs(distance)
        for limit, peak, what, unit in ((v_max, QUINTIC_PEAK_VELOCITY * d / duration,
                                         "speed", "rad/s"),
                                        (a_max, QUINTIC_PEAK_ACCELERATION * d / duration ** 2,
                                         "acceleration", "rad/s²")):
            if limit is not None and np.any(peak > limit * (1 + 1e-9)):
                j = int(np.argmax(peak / limit))
                raise InvalidReference(
                    f"{where}: the quintic's peak {what} of joint {j} is {peak[j]:.6g} {unit}, "
                    f"above its limit {limit[j]:.6g}; give a longer segment time, a larger "
                    "limit, or no times (derived from the limits).")

    @classmethod
    def timed(cls, model, points, *, profile: str = "quintic", speed: float = 0.5,
              accel_time: float = 0.5, absolute: bool = False,
              centre=None) -> "WaypointReference":
        """Waypoints timed by the arm's limits (times derived, module docstring).

        v_max = speed × the URDF velocity limit (1 rad/s where unknown), a_max = v_max /
        accel_time [s].
        """
        limit = np.asarray(getattr(model, "velocity_limit", np.zeros(model.nv)), dtype=float)
        limit = np.where(np.isfinite(limit) & (limit > 0), limit, 1.0)
        v_max = speed * limit
        return cls(points=points, profile=profile, absolute=absolute, v_max=v_max,
                   a_max=v_max / accel_time, centre=centre)

    @property
    def final_time(self) -> float:
        """T of the last waypoint [s]: the reference holds it from then on."""
        return float(self._times[-1])

    @property
    def waypoint_times(self) -> np.ndarray:
        """The times [s] of the waypoints after the first (given or derived)."""
        return self._times[1:]

    def rests(self, duration: float) -> list[tuple[float, float]]:
        """The (start, end) [s] of each rest within [0, duration] (:func:`rest_intervals`)."""
        return rest_intervals(self._offsets, self._times, duration)

    def motions(self, duration: float) -> list[tuple[float, float]]:
        """The complement of :meth:`rests` in [0, duration]: the moves."""
        return motion_intervals(self.rests(duration), duration)

    def centre_for(self, model) -> np.ndarray:
        """The centre configuration for ``model``, shape (nq,)."""
        if self._offsets.shape[1] != model.nv:
            raise InvalidReference(f"the waypoints have {self._offsets.shape[1]} values each; "
                                   f"the arm has {model.nv} joints ({', '.join(model.joint_names)}).")
        if self.absolute and not model.is_euclidean:
            raise InvalidReference("absolute waypoints need an arm without continuous joints; "
                                   "give offsets from the centre (absolute = false).")
        return _centre_for(self.centre, model)

    def sample(self, t: float, nv: int) -> ReferenceSample:
        """δ, ẋd, ẍd at time t [s], each shape (nv,)."""
        r = self.sample_many(np.array([float(t)]), nv)
        return ReferenceSample(r.offset[0], r.velocity[0], r.acceleration[0])

    def sample_many(self, t: np.ndarray, nv: int) -> ReferenceSample:
        """δ, ẋd, ẍd at the times t (n,) [s]: arrays of shape (n, nv)."""
        P, T = self._offsets, self._times
        if P.shape[1] != nv:
            raise InvalidReference(f"the waypoints have {P.shape[1]} values each; the arm has "
                                   f"{nv} joints.")
        t = _times_of(t)
        k = np.clip(np.searchsorted(T, t, side="right") - 1, 0, len(T) - 2)
        duration = (T[k + 1] - T[k])[:, None]
        u = np.clip(t - T[k], 0.0, None)[:, None]
        u = np.minimum(u, duration)
        start, distance = P[k], P[k + 1] - P[k]
        if self.profile == "quintic":
            s, ds, dds = quintic(u / duration)
            offset = start + distance * s
            velocity, acceleration = distance * ds / duration, distance * dds / duration ** 2
        else:
            offset, velocity, acceleration = _trapezoid(u, duration, start, distance,
                                                        self._accel_time[k][:, None])
        rest = ((t < T[0]) | (t >= T[-1]))[:, None]
        return ReferenceSample(np.where(t[:, None] >= T[-1], P[-1], offset),
                               np.where(rest, 0.0, velocity), np.where(rest, 0.0, acceleration))

    def check(self, model) -> None:
        """Refuse waypoints beyond the arm's position limits, or segments beyond its speeds.

        Each profile is monotone between waypoints, so the waypoints are the extremes, and the
        peak speed of a segment is closed-form.

        Raises:
            InvalidReference: the waypoints do not fit the arm (count, absolute on continuous
                joints); ReferenceBeyondLimits: the joint and the waypoint or segment named.
        """
        centre = self.centre_for(model)
        P, T = self._offsets, self._times
        zeros = np.zeros_like(P)
        check_samples(model, centre, ReferenceSample(P, zeros, zeros),
                      lambda k: f"waypoint {k} (t = {T[k]:g} s)")
        D = np.diff(P, axis=0)
        if self.profile == "quintic":
            peak = QUINTIC_PEAK_VELOCITY * D / np.diff(T)[:, None]
        else:
            peak = D / (np.diff(T) - self._accel_time)[:, None]
        check_samples(model, centre, ReferenceSample(P[:-1], peak, np.zeros_like(peak)),
                      lambda k: f"segment {k} → {k + 1} ({T[k]:g} … {T[k + 1]:g} s, peak speed)")


def rest_intervals(points: np.ndarray, times: np.ndarray,
                   duration: float) -> list[tuple[float, float]]:
    """The (start, end) [s] of each rest of timed waypoints within [0, duration], in order.

    A rest is a segment between two equal waypoints (a pause), or the hold after the last
    waypoint; adjacent rests are merged. ``points`` (m, d), ``times`` (m,).
    """
    P, T = np.asarray(points), np.asarray(times, dtype=float)
    rests = [(float(T[k]), float(T[k + 1])) for k in range(len(T) - 1)
             if np.array_equal(P[k], P[k + 1]) and T[k] < duration]
    if T[-1] < duration:
        rests.append((float(T[-1]), float(duration)))
    merged: list[tuple[float, float]] = []
    for a, b in rests:
        if merged and a <= merged[-1][1]:
            merged[-1] = (merged[-1][0], min(b, float(duration)))
        else:
            merged.append((a, min(b, float(duration))))
    return merged


def motion_intervals(rests, duration: float) -> list[tuple[float, float]]:
    """The complement of ``rests`` (sorted, disjoint) in [0, duration]: the moves."""
    out, t = [], 0.0
    for a, b in rests:
        if a > t:
            out.append((t, a))
        t = b
    if t < duration:
        out.append((t, float(duration)))
    return out


def _trapezoid(u, duration, start, distance, accel_time):
    """Trapezoidal-velocity δ, ẋd, ẍd at u = t − t_k ∈ [0, T] (module docstring), (n, nv)."""
    cruise = distance / (duration - accel_time)
    a = cruise / accel_time
    rise, fall = u < accel_time, u >= duration - accel_time
    left = duration - u
    offset = np.where(rise, start + 0.5 * a * u * u,
                      np.where(fall, start + distance - 0.5 * a * left * left,
                               start + cruise * (u - 0.5 * accel_time)))
    velocity = np.where(rise, a * u, np.where(fall, a * left, cruise))
    acceleration = np.where(rise, a, np.where(fall, -a, 0.0))
    return offset, velocity, acceleration
