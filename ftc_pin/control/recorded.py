r"""A recorded joint trajectory as a reference: :class:`RecordedReference` (docs/design.md §10).

The recording gives joint positions q_k [rad or m] at times t_k [s] (k = 0 … m−1, m ≥ 2,
strictly increasing), one column per joint *name*, and optionally the velocities v_k and
accelerations a_k. The reference is one piecewise polynomial P(t) through the samples, and
δ(t) = P(t) − q_0, ẋd = P'(t), ẍd = P''(t), so position, velocity and acceleration are always
consistent (each the derivative of the one before):

* q, v and a given: the quintic Hermite interpolant (each segment the degree-five polynomial
  that matches q, v, a at both ends; ``scipy.interpolate.BPoly.from_derivatives``);
* q and v given: the cubic Hermite interpolant (``scipy.interpolate.CubicHermiteSpline``),
  ẍd its derivative;
* q alone: the **natural cubic spline** through the samples (``scipy.interpolate.CubicSpline``,
  ``bc_type="natural"``): C² (the acceleration continuous, the jerk piecewise constant), exact at
  every sample, and of all C² interpolants the one of least ∫ q''² dt (the minimum-curvature
  property; de Boor, *A Practical Guide to Splines*, 2001, ch. IV–V; Biagiotti & Melchiorri,
  *Trajectory Planning for Automatic Machines and Robots*, 2008, §4.4). Its zero acceleration
  at both ends matches a recording that starts and ends at rest, and the hold after the end.
  Interpolation passes measurement noise into v and (amplified by 1/h²) a; for a noisy
  recording give ``smoothing = λ > 0``: the cubic smoothing spline of
  ``scipy.interpolate.make_smoothing_spline`` (Reinsch 1967; the minimiser of
  Σ (q_k − P(t_k))² + λ ∫ P''² dt, also a natural cubic spline), which no longer passes
  exactly through the samples.

Time: the run's t = 0 is the first sample (times are shifted by −t_0); beyond the last
sample the reference **holds the last position at rest** (ẋd = ẍd = 0, so the velocity jumps
there unless the recording ends at rest).

Binding by name: the columns are matched to the arm's controlled joints by name, never by
order. The :class:`~ftc_pin.control.reference.Reference` protocol's ``sample(t, nv)`` gets
no model, so a recorded reference is *bound* first: :meth:`RecordedReference.bound_to`
(``model`` or its joint names) gives the reference with its columns in the arm's velocity
order; the simulator, the step API and the scenario bind it with
:func:`~ftc_pin.control.reference.bound` before they sample, and an unbound one refuses to
sample (one line saying so) rather than guess. A joint the arm controls that the recording
lacks is refused by name; a recorded joint the arm does not control is refused by name too,
unless ``ignore_extra`` (its column is then dropped).

Centre: the configuration of the first sample, neutral ⊕ q_0 (for a continuous joint
— nq = 2, (cos θ, sin θ) — the angle θ_0 on its circle), so q_d(t) = centre ⊕ (q(t) − q_0) and
a continuous joint's recorded angle may wind past ±π.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ftc_pin._validation import given, numeric_array
from ftc_pin.control.reference import ReferenceSample, check_samples, position_ranges
from ftc_pin.exceptions import InvalidReference
from ftc_pin.model.units import units_of

#: |q| [rad] above which a revolute joint's recorded value "looks like degrees".
DEGREES_THRESHOLD = 2.0 * math.pi


def _names(value, source: str) -> tuple[str, ...]:
    if isinstance(value, str) or not hasattr(value, "__iter__"):
        raise InvalidReference(f"{source}: the joint names must be a list of strings, got "
                               f"{given(value)}.")
    out = tuple(str(n) for n in value)
    if not out or any(not n.strip() for n in out):
        raise InvalidReference(f"{source}: every column needs a joint name (got {list(out)}).")
    seen = [n for i, n in enumerate(out) if n in out[:i]]
    if seen:
        raise InvalidReference(f"{source}: joint '{seen[0]}' appears twice; give each joint "
                               "one column.")
    return out


def _samples(what: str, value, shape: tuple[int, int], names: tuple[str, ...], times,
             source: str) -> np.ndarray:
    """A (m, n) array of finite numbers, read-only; the first NaN/inf named by sample and joint."""
    arr = numeric_array(f"{source}: {what}", value, error=InvalidReference).copy()
    if arr.ndim == 1 and shape[1] == 1:
        arr = arr[:, None]
    if arr.shape != shape:
        raise InvalidReference(f"{source}: {what} must have one row per sample and one column "
                               f"per joint, shape {shape}, got {arr.shape}.")
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        k, j = (int(x) for x in bad[0])
        raise InvalidReference(f"{source}: {what} of joint '{names[j]}' at sample {k} "
                               f"(t = {times[k]:g} s) is {arr[k, j]}; give finite numbers "
                               "(no NaN or inf).")
    arr.flags.writeable = False
    return arr


def _times(value, source: str) -> np.ndarray:
    t = numeric_array(f"{source}: times", value, error=InvalidReference).copy()
    if t.ndim != 1:
        raise InvalidReference(f"{source}: times must be one column, got shape {t.shape}.")
    if t.size < 2:
        raise InvalidReference(f"{source}: {t.size} sample(s); a recorded trajectory needs at "
                               "least 2 (for one pose use kind = \"hold\").")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise InvalidReference(f"{source}: the time of sample {bad[0]} is {t[bad[0]]}; give "
                               "finite times [s].")
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        k = int(back[0]) + 1
        raise InvalidReference(f"{source}: time is not strictly increasing: sample {k} "
                               f"(t = {float(t[k])!r} s) is not after sample {k - 1} "
                               f"(t = {float(t[k - 1])!r} s); sort the samples and drop repeated "
                               "times.")
    t.flags.writeable = False
    return t


def _continuous(model) -> set[int]:
    """Velocity indices of the continuous joints (nq = 2, nv = 1) of a Pinocchio arm."""
    if getattr(model, "is_euclidean", True):
        return set()
    return {j.idx_v for j in model.model.joints[1:] if j.nq == 2 and j.nv == 1}


def _range_reach(model, nv: int) -> np.ndarray:
    """max(|lower|, |upper|) of each one-coordinate joint's finite range [rad], 0 where none.

    A joint whose URDF range itself reaches past 2π (±4π on some arms) may be recorded there,
    so the degrees test of :meth:`RecordedReference.check` starts beyond its range.
    """
    out = np.zeros(nv)
    for iv, _, _, lo, hi in position_ranges(model):
        out[iv] = max(abs(lo), abs(hi))
    return out


@dataclass(frozen=True, eq=False)
class RecordedReference:
    """A recorded joint trajectory, interpolated on the simulator's grid (module docstring).

    Attributes:
        times: t_k of each sample, shape (m,) [s], m >= 2, strictly increasing; the run's
            t = 0 is t_0.
        names: the recording's joint names, one per column, shape (n,).
        positions: q_k, shape (m, n) [rad or m].
        velocities: v_k, shape (m, n) [rad/s or m/s], or None (derived from the spline).
        accelerations: a_k, shape (m, n) [rad/s² or m/s²], or None (derived); needs
            ``velocities``.
        joints: the arm's joint names, in its velocity order, this reference is bound to
            (None: not yet bound; :meth:`bound_to`).
        ignore_extra: drop recorded joints the arm does not control (else refused by name).
        smoothing: λ >= 0 of the cubic smoothing spline when only positions are given
            (0: the natural cubic spline through every sample).
        path: the file it was read from (messages name it; the TOML form), or None.
        topic: the bag topic it was read from (the one chosen when the bag had one), or None.
    """

    times: np.ndarray
    names: tuple[str, ...]
    positions: np.ndarray
    velocities: np.ndarray | None = None
    accelerations: np.ndarray | None = None
    joints: tuple[str, ...] | None = None
    ignore_extra: bool = False
    smoothing: float = 0.0
    path: str | None = None
    topic: str | None = None
    _columns: np.ndarray = field(init=False, repr=False, compare=False)
    _curve: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        src = self.source
        if self.path is not None:
            object.__setattr__(self, "path", str(self.path))
        if self.topic is not None and not isinstance(self.topic, str):
            raise InvalidReference(f"topic must be a string, got {given(self.topic)}.")
        if self.joints is not None:
            object.__setattr__(self, "joints", _names(self.joints, "the arm's joints"))
        times = _times(self.times, src)
        names = _names(self.names, src)
        shape = (times.size, len(names))
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "names", names)
        if self.positions is None:
            raise InvalidReference(f"{src}: no positions; give q, one row per sample.")
        for what in ("positions", "velocities", "accelerations"):
            value = getattr(self, what)
            if value is not None:
                object.__setattr__(self, what, _samples(what, value, shape, names, times, src))
        if self.accelerations is not None and self.velocities is None:
            raise InvalidReference(f"{src}: accelerations without velocities; give both, or "
                                   "positions alone (both are then derived).")
        if not isinstance(self.ignore_extra, (bool, np.bool_)):
            raise InvalidReference(f"ignore_extra must be true or false, got "
                                   f"{given(self.ignore_extra)}.")
        lam = self.smoothing
        if isinstance(lam, (bool, np.bool_)) or not isinstance(lam, numbers.Real) \
                or not lam >= 0 or not math.isfinite(lam):
            raise InvalidReference(f"smoothing must be a finite number >= 0 (0: interpolate), "
                                   f"got {given(lam)}.")
        if lam > 0 and times.size < 5:
            raise InvalidReference(f"{src}: smoothing needs at least 5 samples, got "
                                   f"{times.size}; drop smoothing.")
        if lam > 0 and self.velocities is not None:
            raise InvalidReference(f"{src}: smoothing applies to positions alone; the recording "
                                   "gives velocities too: drop smoothing, or the velocities.")
        object.__setattr__(self, "_columns", self._bind_columns())
        object.__setattr__(self, "_curve", self._fit())

    def _bind_columns(self) -> np.ndarray:
        """Column of each of ``joints`` (missing and extra joints refused by name)."""
        if self.joints is None:
            return np.arange(len(self.names))
        joints = self.joints
        missing = [j for j in joints if j not in self.names]
        if missing:
            raise InvalidReference(
                f"{self.source} has no column for joint(s) {', '.join(missing)} that the arm "
                f"controls (it records {', '.join(self.names)}); record every controlled joint "
                f"({', '.join(joints)}), or lock the missing ones (--lock).")
        extra = [n for n in self.names if n not in joints]
        if extra and not self.ignore_extra:
            raise InvalidReference(
                f"{self.source} records joint(s) {', '.join(extra)} that the arm does not "
                f"control (its joints: {', '.join(joints)}); drop those columns, or ignore them "
                "(ignore_extra = true in [reference], --reference-ignore-extra, "
                "ignore_extra=True).")
        return np.array([self.names.index(j) for j in joints], dtype=int)

    def _fit(self):
        """The piecewise polynomial P(t) through the samples (module docstring)."""
        from scipy.interpolate import BPoly, CubicHermiteSpline, CubicSpline, make_smoothing_spline

        t = self.times - self.times[0]
        q = self.positions
        if self.accelerations is not None and self.velocities is not None:
            return BPoly.from_derivatives(t, np.stack([q, self.velocities,
                                                       self.accelerations], axis=1))
        if self.velocities is not None:
            return CubicHermiteSpline(t, q, self.velocities, axis=0)
        if self.smoothing > 0:
            splines = [make_smoothing_spline(t, q[:, j], lam=float(self.smoothing))
                       for j in range(q.shape[1])]
            return _Columns(tuple(splines))
        return CubicSpline(t, q, axis=0, bc_type="natural")

    # --------------------------------------------------------------- binding

    def bound_to(self, model_or_joints) -> "RecordedReference":
        """This reference with its columns in the arm's joint order (module docstring).

        Args:
            model_or_joints: an arm (its ``joint_names``: the controlled joints, in velocity
                order) or those names.

        Raises:
            InvalidReference: a controlled joint is not recorded, or a recorded one is not
                controlled (without ``ignore_extra``); each named.
        """
        joints = tuple(getattr(model_or_joints, "joint_names", model_or_joints))
        if joints == self.joints:
            return self
        return replace(self, joints=joints)

    @property
    def source(self) -> str:
        """What the messages call the recording: its file (and topic), or "the recorded reference"."""
        if self.path is None:
            return "the recorded reference"
        return f"'{self.path}'" + (f" topic {self.topic}" if self.topic else "")

    @property
    def final_time(self) -> float:
        """t_{m−1} − t_0 [s]: the last sample's time in the run; the reference holds it after."""
        return float(self.times[-1] - self.times[0])

    def _bound(self, nv: int) -> np.ndarray:
        if self.joints is None:
            raise InvalidReference(
                f"{self.source} is not bound to an arm's joints (its columns are named "
                f"{', '.join(self.names)}); bind it with reference.bound_to(model) (simulate, "
                "the step API and Scenario do) before sampling.")
        if len(self.joints) != nv:
            raise InvalidReference(f"{self.source} is bound to {len(self.joints)} joints "
                                   f"({', '.join(self.joints)}); the arm has {nv}.")
        return self._columns

    # ------------------------------------------------------------- protocol

    def centre_for(self, model) -> np.ndarray:
        """Neutral ⊕ q_0 of ``model`` (the first sample as a configuration), shape (nq,)."""
        ref = self.bound_to(model)
        q0 = ref.positions[0, ref._columns]
        return model.integrate(model.neutral(), q0)

    def sample(self, t: float, nv: int) -> ReferenceSample:
        """δ, ẋd, ẍd at time t [s], each shape (nv,), in the bound joints' order."""
        r = self.sample_many(np.array([float(t)]), nv)
        return ReferenceSample(r.offset[0], r.velocity[0], r.acceleration[0])

    def sample_many(self, t: np.ndarray, nv: int) -> ReferenceSample:
        """δ, ẋd, ẍd at the times t (n,) [s]: arrays of shape (n, nv), the bound joints' order.

        Raises:
            InvalidReference: the reference is not bound (:meth:`bound_to`) or is bound to
                another number of joints than nv.
        """
        cols = self._bound(nv)
        t = np.atleast_1d(np.asarray(t, dtype=float))
        end = self.final_time
        inside = np.clip(t, 0.0, end)
        curve = self._curve
        q0 = self.positions[0]
        offset = curve(inside)[:, cols] - q0[cols]
        moving = ((t >= 0.0) & (t < end))[:, None]
        velocity = np.where(moving, curve(inside, 1)[:, cols], 0.0)
        acceleration = np.where(moving, curve(inside, 2)[:, cols], 0.0)
        offset = np.where((t >= end)[:, None], self.positions[-1, cols] - q0[cols], offset)
        return ReferenceSample(offset, velocity, acceleration)

    def check(self, model) -> None:
        """Refuse a recording that does not fit ``model``, before any run.

        Joints matched by name (:meth:`bound_to`); a revolute (not continuous) joint whose
        recorded value exceeds 2π in magnitude, and its URDF range (degrees given for
        radians); and the samples
        — positions and velocities at every t_k — against the URDF's limits
        (:func:`~ftc_pin.control.reference.check_samples`).

        Raises:
            InvalidReference: a missing or extra joint, or values that look like degrees,
                naming the joint and the sample; ReferenceBeyondLimits: a sample beyond a
                limit, naming the joint and the sample.
        """
        ref = self.bound_to(model)
        cols = ref._columns
        names = list(ref.joints or ())
        q = ref.positions[:, cols]
        units = units_of(model, len(names))
        spinning = _continuous(model)
        reach = _range_reach(model, len(names))
        for j, name in enumerate(names):
            if units[j].kind != "revolute" or j in spinning:
                continue
            k = int(np.argmax(np.abs(q[:, j])))
            if abs(q[k, j]) > max(DEGREES_THRESHOLD, reach[j]):
                raise InvalidReference(
                    f"{ref.source}: joint '{name}' is {q[k, j]:.6g} at sample {k} "
                    f"(t = {ref.times[k]:g} s), beyond 2π for a revolute joint: it looks like "
                    "degrees; give radians (multiply by π/180).")
        t = ref.times - ref.times[0]
        q0 = ref.positions[0, cols]
        sample = ReferenceSample(ref._curve(t)[:, cols] - q0, ref._curve(t, 1)[:, cols],
                                 ref._curve(t, 2)[:, cols])
        check_samples(model, ref.centre_for(model), sample,
                      lambda k: f"t = {t[k]:g} s (sample {k} of {ref.source})")

    # --------------------------------------------------------------- loading

    @classmethod
    def from_file(cls, path, *, topic: str | None = None, joints=None,
                  ignore_extra: bool = False, smoothing: float = 0.0) -> "RecordedReference":
        """Read a recording: CSV, NPZ, or a ROS 2 bag (:mod:`ftc_pin.control.recording_files`).

        Args:
            path: a ``.csv`` or ``.npz`` file, or a rosbag2 folder (MCAP or sqlite3 storage;
                its ``.mcap``/``.db3`` file is taken as its folder).
            topic: the bag topic to read (needed when a bag has several trajectory topics).
            joints: an arm or its joint names to bind to now (:meth:`bound_to`), or None.
            ignore_extra: drop recorded joints the arm does not control.
            smoothing: λ of the smoothing spline (positions alone), 0 to interpolate.

        Raises:
            ReferenceFileError: the file is missing, unreadable, of an unknown kind, or a
                bag without the topic or message type; InvalidReference: the samples are
                ill-formed (fewer than 2, time not increasing, NaN), named by sample and joint.
        """
        from ftc_pin.control.recording_files import read_recording

        rec = read_recording(path, topic=topic)
        ref = cls(times=rec.times, names=rec.names, positions=rec.positions,
                  velocities=rec.velocities, accelerations=rec.accelerations,
                  ignore_extra=ignore_extra, smoothing=smoothing, path=str(path),
                  topic=rec.topic)
        return ref if joints is None else ref.bound_to(joints)


@dataclass(frozen=True)
class _Columns:
    """One smoothing spline per column, evaluated together: ``(t, nu) → (len(t), n)``."""

    splines: tuple

    def __call__(self, t, nu: int = 0) -> np.ndarray:
        return np.stack([s(t, nu) for s in self.splines], axis=-1)
