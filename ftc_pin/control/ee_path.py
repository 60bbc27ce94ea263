r"""An end-effector path turned into a joint trajectory: :class:`EndEffectorPath` (docs/design.md §10).

The path p_d(t) [m] is given in the arm's base (world) frame, **relative to the end-effector
position at the arm's home**, p_h = p(q_home), so one preset works on any arm:

* ``line``: p_d = p_h + a + (b − a) s(t), from the offset ``start`` = a to ``end`` = b;
* ``circle``: p_d = p_h + c + r (cos θ u + sin θ w), θ = 2π s(t), one turn of radius ``radius``
  = r about the offset ``centre`` = c, in the plane normal to the axis ``normal`` (u, w the
  other two axes in cyclic order: normal z → u = x, w = y; x → y, z; y → z, x), starting at
  c + r u;
* ``waypoints``: offsets ``points`` p_k at ``times`` t_k (t_0 = 0), p_d = p_k + (p_{k+1} − p_k)
  s((t − t_k)/(t_{k+1} − t_k)) on each segment, at rest at every waypoint.

The time law is the minimum-jerk quintic s(τ) = 10τ³ − 15τ⁴ + 6τ⁵, τ = t / ``duration``
(:func:`~ftc_pin.control.waypoints.quintic`), so the path starts and ends at rest.

**Closed-loop inverse kinematics (CLIK).** At the samples t_k = k·``dt_ik`` the joint
configuration q_k is found by damped least squares (Siciliano et al., *Robotics: Modelling,
Planning and Control*, 2009, §3.7; Nakamura & Hanafusa 1986; Wampler 1986):
err = p(q) − p_d(t_k), J the 3 × nv translational rows of the end-effector frame Jacobian in
the world-aligned frame (``pinocchio.computeFrameJacobian``, ``LOCAL_WORLD_ALIGNED``),

    Δq = −Jᵀ (J Jᵀ + λ² I)⁻¹ err,    q ← clamp(q ⊕ Δq)   (``pinocchio.integrate``),

With ``orientation = "hold"`` the home end-effector orientation R_h is kept too: err gains the
world-frame angle log3(R(q) R_hᵀ) [rad] (``pinocchio.log3``; its residual is refused above
``angle_tolerance``) and J all six rows (an arm needs six joints for it). The step is
repeated (Newton steps, warm-started at q_{k−1}; the first sample from ``seed``, by default
the home) until ‖err‖ < 1e-9 m or the iteration budget is spent. The damping λ [m] keeps the
step bounded near a singularity (where J Jᵀ is singular; a planar arm's J Jᵀ always is), and
clamping keeps every one-coordinate joint inside its URDF range. A sample whose residual
stays above ``tolerance`` (1 mm by default: out of reach, through a singularity, or blocked by
a joint limit) is refused in one line naming the time, the residual and the fix
(:class:`~ftc_pin.exceptions.UnreachablePath`).

The joint samples become a :class:`~ftc_pin.control.recorded.RecordedReference` (the natural
cubic spline through them: C², at rest at both ends as the quintic is), bound to the arm by
joint name, so sampling, the limit checks, both engines and the TOML form are the recorded
kind's. The path is itself a reference: :meth:`EndEffectorPath.bound_to` (called by
:func:`~ftc_pin.control.reference.bound`, which the simulator, the step API and the scenario
call before sampling) runs the CLIK for that arm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from ftc_pin._validation import given, numeric_array
from ftc_pin.control.recorded import RecordedReference
from ftc_pin.control.reference import ReferenceSample, position_ranges
from ftc_pin.control.waypoints import motion_intervals, quintic, rest_intervals
from ftc_pin.exceptions import InvalidReference, UnreachablePath

SHAPES = ("line", "circle", "waypoints")
#: ``orientation``: position only, or the home end-effector orientation held along the path.
ORIENTATIONS = ("free", "hold")
#: The plane-normal axes of a circle and the in-plane axes (u, w) of each.
AXES = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}
_CONVERGED = 1e-9          # [m]: a CLIK solve stops below this residual
_FIRST_ITERATIONS = 500    # Newton steps allowed for the first sample (from the seed)
_ITERATIONS = 50           # per later sample (warm-started)


def _offset(name: str, value, default=None) -> np.ndarray | None:
    """A 3-vector offset [m] (finite), or ``default`` when None."""
    if value is None:
        return default
    arr = numeric_array(name, value, error=InvalidReference).copy()
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InvalidReference(f"{name} must be 3 finite numbers [x, y, z] in metres, got "
                               f"{given(value)}.")
    arr.flags.writeable = False
    return arr


def _positive(name: str, value, unit: str) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)) \
            or not math.isfinite(float(value)) or not float(value) > 0:
        raise InvalidReference(f"{name} must be a finite number > 0 [{unit}], got "
                               f"{given(value)}.")
    return float(value)


class PathSolution(NamedTuple):
    """The CLIK's result for one arm (:func:`ee_path_reference`).

    Attributes:
        reference: the joint trajectory, a :class:`RecordedReference` bound to the arm.
        times: the IK sample times t_k, shape (m,) [s].
        positions: the desired end-effector points p_d(t_k), shape (m, 3) [m], world frame.
        max_error: max over k of ‖p(q_k) − p_d(t_k)‖ [m] (the CLIK residual).
        rms_error: its root mean square over the samples [m].
        max_angle_error: max over k of the orientation error ‖log3(R(q_k) R_dᵀ)‖ [rad] when the
            path holds the orientation (0 otherwise).
    """

    reference: RecordedReference
    times: np.ndarray
    positions: np.ndarray
    max_error: float
    rms_error: float
    max_angle_error: float = 0.0


@dataclass(frozen=True, eq=False)
class EndEffectorPath:
    """An end-effector position path, relative to the home end-effector position (module docstring).

    Attributes:
        shape: ``"line"``, ``"circle"`` or ``"waypoints"``.
        duration: T [s] of a line or a circle (not given for waypoints: their last time).
        start, end: a line's offsets a, b from p_h, each (3,) [m]; start defaults to 0.
        centre: a circle's centre offset c from p_h, (3,) [m].
        radius: a circle's radius r > 0 [m].
        normal: the axis normal to a circle's plane, ``"x"``, ``"y"`` or ``"z"``.
        points: the waypoints' offsets from p_h, shape (m, 3) [m], m >= 2.
        times: the waypoints' times, shape (m,) [s], strictly increasing from 0.
        seed: the configuration the first solve starts from, shape (nq,); None: the home.
        damping: λ > 0 of the damped least squares [m].
        tolerance: the largest CLIK residual accepted at any sample [m].
        orientation: ``"free"`` (position only: 3 task rows) or ``"hold"`` (keep the home
            end-effector orientation too: 6 rows, the angle error log3(R R_dᵀ)).
        angle_tolerance: with ``"hold"``, the largest orientation error accepted [rad].
        dt_ik: the spacing of the IK samples [s].
    """

    shape: str = "line"
    duration: float | None = None
    start: Any = None
    end: Any = None
    centre: Any = None
    radius: float | None = None
    normal: str = "z"
    points: Any = None
    times: Any = None
    seed: Any = None
    damping: float = 1e-2
    tolerance: float = 1e-3
    orientation: str = "free"
    angle_tolerance: float = 1e-3
    dt_ik: float = 0.01
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self):
        if not isinstance(self.shape, str) or self.shape not in SHAPES:
            raise InvalidReference(f"ee_path shape must be one of {', '.join(SHAPES)}, got "
                                   f"{given(self.shape)}.")
        if not isinstance(self.orientation, str) or self.orientation not in ORIENTATIONS:
            raise InvalidReference(f"orientation must be one of {', '.join(ORIENTATIONS)}, got "
                                   f"{given(self.orientation)}.")
        for name, unit in (("damping", "m"), ("tolerance", "m"), ("dt_ik", "s"),
                           ("angle_tolerance", "rad")):
            object.__setattr__(self, name, _positive(name, getattr(self, name), unit))
        if self.seed is not None:
            seed = numeric_array("seed", self.seed, error=InvalidReference).copy()
            if seed.ndim != 1 or not np.all(np.isfinite(seed)):
                raise InvalidReference(f"seed must be a finite configuration (nq numbers), got "
                                       f"{given(self.seed)}.")
            seed.flags.writeable = False
            object.__setattr__(self, "seed", seed)
        getattr(self, f"_check_{self.shape}")()

    def _unused(self, *names: str) -> None:
        given_ = [n for n in names if getattr(self, n) is not None]
        if given_:
            raise InvalidReference(f"a {self.shape} ee_path has no {', '.join(given_)}; drop "
                                   f"{'it' if len(given_) == 1 else 'them'}.")

    def _check_line(self) -> None:
        self._unused("centre", "radius", "points", "times")
        object.__setattr__(self, "duration", _positive("duration", self.duration, "s"))
        object.__setattr__(self, "start", _offset("start", self.start, np.zeros(3)))
        if self.end is None:
            raise InvalidReference("a line ee_path needs end = [x, y, z] (the offset [m] from "
                                   "the home end-effector position).")
        object.__setattr__(self, "end", _offset("end", self.end))

    def _check_circle(self) -> None:
        self._unused("start", "end", "points", "times")
        object.__setattr__(self, "duration", _positive("duration", self.duration, "s"))
        object.__setattr__(self, "centre", _offset("centre", self.centre, np.zeros(3)))
        object.__setattr__(self, "radius", _positive("radius", self.radius, "m"))
        if not isinstance(self.normal, str) or self.normal not in AXES:
            raise InvalidReference(f"normal must be one of x, y, z (the axis normal to the "
                                   f"circle's plane), got {given(self.normal)}.")

    def _check_waypoints(self) -> None:
        self._unused("start", "end", "centre", "radius", "duration")
        if self.points is None or self.times is None:
            raise InvalidReference("a waypoints ee_path needs points = [[x, y, z], ...] [m] and "
                                   "times = [0, ...] [s].")
        p = numeric_array("points", self.points, error=InvalidReference).copy()
        t = numeric_array("times", self.times, error=InvalidReference).copy()
        if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 2 or not np.all(np.isfinite(p)):
            raise InvalidReference(f"points must be at least 2 finite [x, y, z] offsets [m], got "
                                   f"{given(self.points)}.")
        if t.shape != (p.shape[0],) or not np.all(np.isfinite(t)):
            raise InvalidReference(f"times must be {p.shape[0]} finite times [s], one per "
                                   f"point, got {given(self.times)}.")
        if t[0] != 0.0 or np.any(np.diff(t) <= 0):
            raise InvalidReference(f"times must start at 0 and strictly increase, got "
                                   f"{t.tolist()} s.")
        for arr in (p, t):
            arr.flags.writeable = False
        object.__setattr__(self, "points", p)
        object.__setattr__(self, "times", t)

    @property
    def final_time(self) -> float:
        """The path's duration [s] (a waypoint path's last time)."""
        if self.shape == "waypoints":
            return float(self.times[-1])
        return float(self.duration or 0.0)

    def offsets(self, t) -> np.ndarray:
        """p_d(t) − p_h at the times t (n,) [s], shape (n, 3) [m]; held at the end after."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self.shape == "waypoints":
            k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2)
            t0, t1 = self.times[k], self.times[k + 1]
            s = quintic(np.clip((t - t0) / (t1 - t0), 0.0, 1.0))[0]
            return self.points[k] + (self.points[k + 1] - self.points[k]) * s[:, None]
        s = quintic(np.clip(t / self.duration, 0.0, 1.0))[0]
        if self.shape == "line":
            return self.start + (self.end - self.start) * s[:, None]
        iu, iw = AXES[self.normal]
        theta = 2.0 * np.pi * s
        out = np.tile(self.centre, (t.size, 1))
        out[:, iu] += self.radius * np.cos(theta)
        out[:, iw] += self.radius * np.sin(theta)
        return out

    def home_position(self, model) -> np.ndarray:
        """p_h: the end-effector position at ``model.home``, shape (3,) [m], world frame."""
        return np.asarray(model.ee_position(np.asarray(model.home, dtype=float)), dtype=float)

    def desired(self, model, t) -> np.ndarray:
        """p_d(t) for ``model`` (the offsets plus p_h), shape (n, 3) [m]."""
        return self.home_position(model) + self.offsets(t)

    def rests(self, duration: float) -> list[tuple[float, float]]:
        """The (start, end) [s] of each rest within [0, duration] (:func:`rest_intervals`)."""
        if self.shape != "waypoints":
            return [(self.final_time, float(duration))] if self.final_time < duration else []
        return rest_intervals(self.points, self.times, duration)

    def motions(self, duration: float) -> list[tuple[float, float]]:
        """The complement of :meth:`rests` in [0, duration]: the moves."""
        return motion_intervals(self.rests(duration), duration)

    @property
    def waypoint_times(self) -> np.ndarray:
        """The times [s] the path arrives at each of its points after the first (its end)."""
        return self.times[1:] if self.shape == "waypoints" else np.array([self.final_time])

    # ------------------------------------------------------------- reference

    def solve(self, model) -> PathSolution:
        """The CLIK for ``model`` (cached for the last arm): :func:`ee_path_reference`."""
        hit = self._cache.get("model")
        if hit is not None and hit[0] is model:
            return hit[1]
        solution = ee_path_reference(model, self)
        self._cache["model"] = (model, solution)
        return solution

    def bound_to(self, model) -> RecordedReference:
        """The joint trajectory of this path for ``model`` (the CLIK; module docstring).

        Raises:
            UnreachablePath: a sample the arm cannot reach (named by time and residual).
        """
        if not hasattr(model, "model") or not hasattr(model, "ee_frame_id"):
            raise InvalidReference("an ee_path is bound to a Pinocchio arm (a RobotModel); "
                                   f"got {given(model)}.")
        return self.solve(model).reference

    def centre_for(self, model) -> np.ndarray:
        """The first joint sample, as a configuration of ``model``, shape (nq,)."""
        return self.bound_to(model).centre_for(model)

    def check(self, model) -> None:
        """The CLIK for ``model`` and the recorded trajectory's limit checks."""
        self.bound_to(model).check(model)

    def sample(self, t: float, nv: int) -> ReferenceSample:
        """Refused: an ee_path is sampled once bound to an arm (:meth:`bound_to`)."""
        raise InvalidReference("an ee_path is not bound to an arm; bind it with "
                               "path.bound_to(model) (simulate, the step API and Scenario do) "
                               "before sampling.")

    def sample_many(self, t: np.ndarray, nv: int) -> ReferenceSample:
        """Refused like :meth:`sample`."""
        return self.sample(0.0, nv)


def _clamp(q: np.ndarray, ranges) -> tuple[np.ndarray, list[str]]:
    """The configuration with each ranged joint clamped into its range; the joints at a limit."""
    at_limit = []
    for _, iq, name, lo, hi in ranges:
        if q[iq] <= lo or q[iq] >= hi:
            q[iq] = min(max(q[iq], lo), hi)
            at_limit.append(name)
    return q, at_limit


def _clik(model, data, q: np.ndarray, target: np.ndarray, rotation: np.ndarray | None,
          damping: float, iterations: int, ranges) -> tuple[np.ndarray, float, float, list[str]]:
    """Damped least-squares Newton steps from q towards ``target`` (module docstring).

    ``rotation``: the end-effector orientation R_d (3, 3) to hold too, or None (position only).
    Returns (q, residual ‖p(q) − target‖ [m], angle ‖log3(R R_dᵀ)‖ [rad] (0 without
    ``rotation``), the joints clamped at a limit).
    """
    import pinocchio as pin

    pm, frame = model.model, model.ee_frame_id
    rows = 3 if rotation is None else 6
    lam2 = damping * damping * np.eye(rows)
    at_limit: list[str] = []
    for _ in range(iterations + 1):
        pin.framesForwardKinematics(pm, data, q)
        pose = data.oMf[frame]
        err = pose.translation - target
        if rotation is not None:   # world-frame angle, as the LOCAL_WORLD_ALIGNED rows of J
            err = np.concatenate([err, pin.log3(pose.rotation @ rotation.T)])
        residual, angle = float(np.linalg.norm(err[:3])), float(np.linalg.norm(err[3:]))
        if residual + angle < _CONVERGED:
            break
        J = pin.computeFrameJacobian(pm, data, q, frame, pin.LOCAL_WORLD_ALIGNED)[:rows]
        step = -J.T @ np.linalg.solve(J @ J.T + lam2, err)
        q, at_limit = _clamp(pin.integrate(pm, q, step), ranges)
    return q, residual, angle, at_limit


def _refuse(path: EndEffectorPath, t: float, residual: float, angle: float, point, at_limit,
            first: bool) -> UnreachablePath:
    limit = f"; joint(s) {', '.join(at_limit)} held at a limit" if at_limit else ""
    held = path.orientation == "hold"
    turned = (f" and the orientation {angle:.4g} rad off (tolerance {path.angle_tolerance:.4g} "
              "rad)") if held else ""
    free = ", or let the orientation free (orientation = \"free\")" if held else ""
    start = (" (the first solve starts from the arm's home, or seed: a stretched, singular "
             "home needs seed = a bent configuration)") if first else ""
    return UnreachablePath(
        f"the ee_path ({path.shape}) cannot be followed at t = {t:.4g} s: the CLIK residual "
        f"is {residual * 1e3:.4g} mm (tolerance {path.tolerance * 1e3:.4g} mm){turned} at the "
        f"point [{', '.join(f'{x:.4g}' for x in point)}] m{limit}{start}; make the path smaller "
        f"or move it nearer the home end-effector position{free}.")


def ee_path_reference(model, path: EndEffectorPath) -> PathSolution:
    """The joint trajectory that moves ``model``'s end-effector along ``path`` (module docstring).

    Args:
        model: a :class:`~ftc_pin.model.robot_model.RobotModel` (its Pinocchio ``model``,
            ``ee_frame_id``, ``home``, ``joint_names``, position limits).
        path: the end-effector path; its ``dt_ik``, ``damping``, ``tolerance`` set the CLIK.

    Returns:
        A :class:`PathSolution`: the :class:`RecordedReference` of the joint samples (bound to
        ``model``), the sample times, the desired points and the CLIK residual (max, RMS) [m].

    Raises:
        UnreachablePath: a sample whose residual exceeds ``path.tolerance`` (named by time,
            residual and point, and the joints held at a limit).
        InvalidReference: ``path.seed`` is not a configuration of ``model``.
    """
    n = max(2, int(math.ceil(path.final_time / path.dt_ik - 1e-9)) + 1)
    times = np.linspace(0.0, path.final_time, n)
    targets = path.desired(model, times)
    q = np.array(model.home if path.seed is None else path.seed, dtype=float)
    if q.size != model.nq:
        raise InvalidReference(f"seed has {q.size} entries; the arm has nq = {model.nq}.")
    ranges = position_ranges(model)
    neutral = model.neutral()
    data = model.model.createData()
    rotation = None
    if path.orientation == "hold":
        import pinocchio as pin

        pin.framesForwardKinematics(model.model, data, np.asarray(model.home, dtype=float))
        rotation = data.oMf[model.ee_frame_id].rotation.copy()
    joints = np.empty((n, model.nv))
    residuals, angles = np.empty(n), np.empty(n)
    for k in range(n):
        budget = _FIRST_ITERATIONS if k == 0 else _ITERATIONS
        q, residuals[k], angles[k], at_limit = _clik(model, data, q, targets[k], rotation,
                                                     path.damping, budget, ranges)
        if not (residuals[k] <= path.tolerance and angles[k] <= path.angle_tolerance):
            raise _refuse(path, float(times[k]), float(residuals[k]), float(angles[k]),
                          targets[k], at_limit, k == 0)
        joints[k] = model.difference(neutral, q)
    reference = RecordedReference(times=times, names=tuple(model.joint_names),
                                  positions=joints).bound_to(model)
    return PathSolution(reference, times, targets, float(residuals.max()),
                        float(np.sqrt(np.mean(residuals ** 2))), float(angles.max()))


def ee_positions(model, q: np.ndarray) -> np.ndarray:
    """p(q_k) for each row of q (T, nq), shape (T, 3) [m] (Pinocchio's forward kinematics)."""
    import pinocchio as pin

    pm, frame = model.model, model.ee_frame_id
    data = pm.createData()
    out = np.empty((q.shape[0], 3))
    for k in range(q.shape[0]):
        pin.framesForwardKinematics(pm, data, q[k])
        out[k] = data.oMf[frame].translation
    return out


def ee_tracking_error(result, model, path: EndEffectorPath,
                      window: tuple[float, float] | None = None) -> tuple[float, float]:
    """(max, RMS) over a run of ‖p(q(t)) − p_d(t)‖ [m], the end-effector tracking error.

    Args:
        result: a run (:class:`~ftc_pin.sim.result.SimResult` or anything with ``t`` (T,) [s]
            and ``q`` (T, nq)).
        model: the arm it ran (its ``ee_position``).
        path: the path it followed.
        window: (t0, t1) [s], the samples counted (the metrics window, so that the scenario's
            initial tracking error is not counted as tracking); None: the whole run.

    Only the finite samples count (a diverged run's up to its divergence); (nan, nan) if none.
    """
    t = np.asarray(result.t, dtype=float)
    q = np.asarray(result.q, dtype=float)
    finite = np.all(np.isfinite(q), axis=1)
    if window is not None:
        finite &= (t >= window[0]) & (t <= window[1])
    t, q = t[finite], q[finite]
    if t.size == 0:
        return math.nan, math.nan
    dist = np.linalg.norm(ee_positions(model, q) - path.desired(model, t), axis=1)
    return float(dist.max()), float(np.sqrt(np.mean(dist ** 2)))
