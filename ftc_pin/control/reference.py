r"""Reference trajectories x1d(t) with their first two derivatives.

The paper's reference (Section IV) is
:math:`x_{1d} = [\tfrac{\pi}{6}\sin(2\pi f t),\ \tfrac{\pi}{6}\sin(2\pi f t + \tfrac{\pi}{3})]`,
f = 0.1 Hz. For any arm, :func:`SinusoidReference.around` builds per-joint
sinusoids around a home pose that stay inside the position limits.

References are expressed as a tangent offset δ(t) from a centre
configuration: q_d(t) = centre ⊕ δ(t), so continuous joints (nq ≠ nv) work.
Every kind (this module's sinusoid; the set-point and the waypoints of
:mod:`ftc_pin.control.waypoints`; the recorded trajectory of :mod:`ftc_pin.control.recorded`,
bound to an arm's joints by name with :func:`bound`) satisfies the :class:`Reference` protocol, and
:func:`check_samples` is the one check of a reference's samples against an arm's
limits (docs/design.md §10).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, NamedTuple, Protocol, runtime_checkable

import numpy as np

from ftc_pin._numba import njit
from ftc_pin._validation import broadcast, numeric_array, per_joint
from ftc_pin.exceptions import InvalidParameter, ReferenceBeyondLimits


class ReferenceSample(NamedTuple):
    """The reference at one time: offset δ from the centre, and its derivatives.

    Attributes:
        offset: δ(t), shape (nv,) [rad]; q_d = centre ⊕ δ.
        velocity: ẋd(t), shape (nv,) [rad/s].
        acceleration: ẍd(t), shape (nv,) [rad/s²].
    """

    offset: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


@runtime_checkable
class Reference(Protocol):
    """What every reference kind offers the scenario, the simulator and the step API.

    q_d(t) = centre ⊕ δ(t); the simulator tabulates δ, ẋd, ẍd once on its time grid with
    :meth:`sample_many`, so a kind needs nothing else to run in either engine.
    """

    def centre_for(self, model) -> np.ndarray:
        """The centre configuration for ``model``, shape (nq,)."""

    def sample(self, t: float, nv: int) -> ReferenceSample:
        """δ, ẋd, ẍd at time t [s], each shape (nv,)."""

    def sample_many(self, t: np.ndarray, nv: int) -> ReferenceSample:
        """δ, ẋd, ẍd at the times t, shape (len(t),) [s]: arrays of shape (len(t), nv)."""

    def check(self, model) -> None:
        """Refuse a reference that is not finite or leaves the arm's limits.

        Position limits, and velocity limits where known; the error is a
        :class:`~ftc_pin.exceptions.ReferenceBeyondLimits` naming the joint and the sample.
        """


def bound(reference, model):
    """``reference`` ready to sample for ``model``: named columns put in its joint order.

    A recorded trajectory names its columns by joint
    (:meth:`~ftc_pin.control.recorded.RecordedReference.bound_to` matches them to
    ``model.joint_names``); every other kind has one value per joint already and is returned
    unchanged. The simulator, the step API and the scenario call this before they sample.

    Raises:
        InvalidReference: a recorded reference whose joints do not match the arm's (named).
    """
    bind = getattr(reference, "bound_to", None)
    return reference if bind is None else bind(model)


def position_ranges(model) -> list[tuple[int, int, str, float, float]]:
    """(v index, q index, joint name, lower, upper) of each one-coordinate joint with a range."""
    lower = getattr(model, "lower_position_limit", None)
    upper = getattr(model, "upper_position_limit", None)
    if lower is None or upper is None:
        return []
    names = model.joint_names
    if model.is_euclidean:
        index = [(i, i) for i in range(model.nv)]
    else:   # Pinocchio: only joints with one q and one v (continuous joints have no range)
        index = [(j.idx_v, j.idx_q) for j in model.model.joints[1:] if j.nq == 1 and j.nv == 1]
    out = []
    for iv, iq in index:
        lo, hi = float(lower[iq]), float(upper[iq])
        if np.isfinite(lo) and np.isfinite(hi) and hi > lo:
            out.append((iv, iq, names[iv], lo, hi))
    return out


def check_samples(model, centre: np.ndarray, sample: ReferenceSample,
                  where: Callable[[int], str]) -> None:
    """Refuse reference samples that are not finite or leave the arm's limits.

    Args:
        model: the arm (``joint_names``, ``is_euclidean``, ``integrate``; position and
            velocity limits where it has them: ``lower_position_limit`` /
            ``upper_position_limit`` (nq,), ``velocity_limit`` (nv,), 0 or inf = unknown).
        centre: the reference's centre configuration, shape (nq,).
        sample: δ, ẋd, ẍd of shape (m, nv).
        where: sample index → what the message calls it ("t = 2.5 s (sample 2500)").

    A joint whose centre is itself outside its limits is left to the intake's warning
    (:func:`~ftc_pin.model.intake.limit_warnings`: "the run starts and swings where the arm
    cannot be"), as before this check.

    Raises:
        ReferenceBeyondLimits: the first offending sample, naming the joint and the fix.
    """
    names = model.joint_names
    for arr in sample:
        bad = ~np.isfinite(arr)
        if bad.any():
            k, j = np.argwhere(bad)[0]
            raise ReferenceBeyondLimits(names[j], where(int(k)), "value", float(arr[k, j]),
                                        math.nan, "Give finite numbers (no NaN or inf).")
    offset = sample.offset
    for iv, iq, name, lo, hi in position_ranges(model):
        c = float(centre[iq])
        if not lo - 1e-9 <= c <= hi + 1e-9:
            continue
        q = c + offset[:, iv]
        tol = 1e-9 * max(1.0, abs(lo), abs(hi))
        out = (q > hi + tol) | (q < lo - tol)
        if out.any():
            k = int(np.argmax(out))
            raise ReferenceBeyondLimits(
                name, where(k), "position", float(q[k]), hi if q[k] > hi else lo,
                f"Keep q_d of '{name}' inside [{lo:.6g}, {hi:.6g}]: move the waypoint or the "
                "centre, or shrink the amplitude.")
    vmax = getattr(model, "velocity_limit", None)
    if vmax is None:
        return
    vmax = np.asarray(vmax, dtype=float)
    for j in np.flatnonzero(np.isfinite(vmax) & (vmax > 0)):
        speed = np.abs(sample.velocity[:, j])
        over = speed - vmax[j] > 1e-9 * vmax[j]      # no overflow for vmax near 1e308
        if over.any():
            k = int(np.argmax(over))
            raise ReferenceBeyondLimits(
                names[j], where(k), "velocity", float(speed[k]), float(vmax[j]),
                f"Slow the reference of '{names[j]}' below {vmax[j]:.6g} rad/s: longer "
                "segment times, a lower frequency or amplitude.")


@dataclass(frozen=True)
class SinusoidReference:
    """δ_i(t) = A_i sin(2π f_i t + φ_i) + b_i around a centre configuration.

    Attributes:
        amplitude: A [rad], scalar or per joint (>= 0).
        frequency: f [Hz], scalar or per joint (>= 0).
        phase: φ [rad], scalar or per joint.
        bias: b [rad], constant offset, scalar or per joint.
        centre: centre configuration, shape (nq,); None means the model's
            neutral configuration (all zeros for revolute joints).
    """

    amplitude: np.ndarray | float = np.pi / 6
    frequency: np.ndarray | float = 0.1
    phase: np.ndarray | float = 0.0
    bias: np.ndarray | float = 0.0
    centre: np.ndarray | None = None

    def __post_init__(self):
        object.__setattr__(self, "amplitude", per_joint("amplitude", self.amplitude,
                                                        nonnegative=True,
                                                        error=InvalidParameter))
        object.__setattr__(self, "frequency", per_joint("frequency", self.frequency,
                                                        nonnegative=True,
                                                        error=InvalidParameter))
        object.__setattr__(self, "phase", per_joint("phase", self.phase,
                                                    error=InvalidParameter))
        object.__setattr__(self, "bias", per_joint("bias", self.bias, error=InvalidParameter))
        if self.centre is not None:
            c = numeric_array("centre", self.centre).copy()
            if c.ndim != 1 or not np.all(np.isfinite(c)):
                raise InvalidParameter(f"centre must be a finite 1-D configuration, got {c}.")
            c.flags.writeable = False
            object.__setattr__(self, "centre", c)

    @classmethod
    def paper(cls) -> "SinusoidReference":
        """Section IV: π/6 sin(2π 0.1 t), π/6 sin(2π 0.1 t + π/3)."""
        return cls(amplitude=np.pi / 6, frequency=0.1, phase=np.array([0.0, np.pi / 3]))

    @classmethod
    def around(cls, model, *, home=None, amplitude: float = 0.3, frequency: float = 0.1,
               limit_fraction: float = 0.8) -> "SinusoidReference":
        """Per-joint sinusoids around ``home`` (default: model.home) within the limits.

        The amplitude of joint i is min(amplitude, limit_fraction × distance from
        home to the nearer position limit); phases are spread by π/3 per joint
        so the joints do not move in unison.
        """
        home = np.asarray(model.home if home is None else home, dtype=float)
        nv = model.nv
        amp = np.full(nv, float(amplitude))
        if model.is_euclidean:
            lo = np.asarray(model.lower_position_limit, dtype=float)
            hi = np.asarray(model.upper_position_limit, dtype=float)
            room = np.minimum(home - lo, hi - home)
            room = np.where(np.isfinite(room), room, amplitude)
            amp = np.clip(np.minimum(amp, limit_fraction * room), 0.0, None)
        phase = (np.pi / 3) * np.arange(nv)
        return cls(amplitude=amp, frequency=frequency, phase=phase, centre=home)

    def centre_for(self, model) -> np.ndarray:
        """The centre configuration for ``model``, shape (nq,)."""
        if self.centre is None:
            return model.neutral()
        if self.centre.size != model.nq:
            raise InvalidParameter(f"reference centre has {self.centre.size} entries; the "
                                   f"model has nq = {model.nq}.")
        return np.array(self.centre)

    def arrays(self, nv: int):
        """(A, ω, φ, b) broadcast to nv, with ω = 2π f."""
        return (broadcast("amplitude", self.amplitude, nv, InvalidParameter),
                2 * np.pi * broadcast("frequency", self.frequency, nv, InvalidParameter),
                broadcast("phase", self.phase, nv, InvalidParameter),
                broadcast("bias", self.bias, nv, InvalidParameter))

    def sample(self, t: float, nv: int) -> ReferenceSample:
        """δ, ẋd, ẍd at time t, each shape (nv,)."""
        A, w, phi, b = self.arrays(nv)
        s, c = libm_sin_cos(np.asarray(w * t + phi, dtype=float))
        return ReferenceSample(A * s + b, A * w * c, -A * w * w * s)

    def sample_many(self, t: np.ndarray, nv: int) -> ReferenceSample:
        """Vectorised :meth:`sample`: arrays of shape (len(t), nv)."""
        A, w, phi, b = self.arrays(nv)
        s, c = libm_sin_cos(np.asarray(t, dtype=float)[:, None] * w + phi)
        return ReferenceSample(A * s + b, A * w * c, -A * w * w * s)


    def check(self, model) -> None:
        """Refuse a sinusoid beyond the arm's limits (:func:`check_samples`), at its extremes.

        Over all time joint i reaches b_i ± A_i (b_i + A_i sin φ_i when f_i = 0) and the
        speed A_i ω_i; the check tests those values, not a time grid.

        Raises:
            ReferenceBeyondLimits: the joint and the extreme (maximum or minimum) named.
        """
        nv = model.nv
        A, w, phi, b = self.arrays(nv)
        still = A * libm_sin_cos(phi)[0] + b
        top = np.where(w > 0, b + A, still)
        bottom = np.where(w > 0, b - A, still)
        speed = A * w
        extremes = ReferenceSample(np.stack([top, bottom]), np.stack([speed, -speed]),
                                   np.stack([speed * w, -speed * w]))
        check_samples(model, self.centre_for(model), extremes,
                      lambda k: ("its maximum b + A (peak speed A·2πf)" if k == 0
                                 else "its minimum b - A"))


@njit(cache=True)
def libm_sin_cos(arg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sin, cos) of every entry of ``arg``, each the C library's, shape of ``arg``.

    numpy's float64 ``sin``/``cos`` dispatch on the CPU (an AVX-512 kernel may differ from libm
    in the last ulp); the C library's are the same on every x86-64 with FMA, so a tabulated
    reference, and every trajectory that tracks it, is bit-identical across such CPUs
    (docs/design.md, "One floating-point path").
    """
    flat = arg.ravel()
    s = np.empty(flat.size)
    c = np.empty(flat.size)
    for i in range(flat.size):
        s[i] = math.sin(flat[i])
        c[i] = math.cos(flat[i])
    return s.reshape(arg.shape), c.reshape(arg.shape)
