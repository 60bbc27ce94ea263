"""The simulator's flat state vector and the rules both engines apply to it after a step.

One vector y = [q (nq), x̂1 (nq), v (nv), x̂2 (nv), x̂3 (nv)] holds the plant and the
ESO (19), so that one Runge–Kutta scheme integrates both; its derivative lives in the
tangent space, [q̇, x̂1', v̇, x̂2', x̂3'] (nv each). :class:`StateLayout` names the
slices; :func:`step_status` and :func:`reset_observer` are the post-step rules, compiled
once and called by the readable loop and the compiled loop alike.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ftc_pin._numba import njit
from ftc_pin._small_linalg import cholesky_solve_in_place

#: Status codes of a step (:func:`step_status` and the compiled loop).
OK, BAD_TORQUE, BAD_STATE, TOO_FAST, BAD_OBSERVER = 0, 1, 2, 3, 4


class StateLayout(NamedTuple):
    """Slices of the flat state y (module docstring).

    Attributes:
        nq: configuration size; nv: velocity size.
    """

    nq: int
    nv: int

    @property
    def size(self) -> int:
        """len(y) = 2 nq + 3 nv."""
        return 2 * self.nq + 3 * self.nv

    @property
    def q(self) -> slice:
        """Joint configuration q (nq,)."""
        return slice(0, self.nq)

    @property
    def x1(self) -> slice:
        """ESO estimate x̂1 of q (nq,)."""
        return slice(self.nq, 2 * self.nq)

    @property
    def v(self) -> slice:
        """Joint velocity v = x2 (nv,) [rad/s]."""
        return slice(2 * self.nq, 2 * self.nq + self.nv)

    @property
    def x2(self) -> slice:
        """ESO estimate x̂2 of v (nv,)."""
        return slice(2 * self.nq + self.nv, 2 * self.nq + 2 * self.nv)

    @property
    def x3(self) -> slice:
        """ESO estimate x̂3 of −M⁻¹Δd (nv,) [rad/s²]."""
        return slice(2 * self.nq + 2 * self.nv, 2 * self.nq + 3 * self.nv)

    def split(self, y: np.ndarray) -> tuple[np.ndarray, ...]:
        """(q, x̂1, v, x̂2, x̂3): views into y (or into the rows of a (T, size) array)."""
        return (y[..., self.q], y[..., self.x1], y[..., self.v], y[..., self.x2],
                y[..., self.x3])

    def pack(self, q, x1, v, x2, x3) -> np.ndarray:
        """The flat state of its parts."""
        return np.concatenate([q, x1, v, x2, x3])

    def parts(self) -> tuple[tuple[str, slice], ...]:
        """(label, slice) of every part, in order (for divergence reports)."""
        return (("joint position q", self.q), ("ESO estimate x̂1", self.x1),
                ("joint velocity v", self.v), ("ESO estimate x̂2", self.x2),
                ("ESO estimate x̂3", self.x3))


@njit(cache=True)
def step_status(y, nq, nv, max_velocity):
    """Status of the state after a step: OK, BAD_STATE, BAD_OBSERVER or TOO_FAST.

    BAD_STATE: the plant's q or v is not finite; BAD_OBSERVER: the plant is finite
    but the ESO's state is not; TOO_FAST: |v| above ``max_velocity`` [rad/s].
    """
    iv = 2 * nq
    plant_ok = True
    for j in range(nq):
        if not np.isfinite(y[j]):
            plant_ok = False
    for j in range(iv, iv + nv):
        if not np.isfinite(y[j]):
            plant_ok = False
    if not plant_ok:
        return BAD_STATE
    if not np.isfinite(y.sum()):
        return BAD_OBSERVER
    for j in range(iv, iv + nv):
        if abs(y[j]) > max_velocity:
            return TOO_FAST
    return OK


@njit(cache=True)
def reset_observer(y, nq, nv):
    """Re-initialise the ESO in y at the measured state: x̂1 = q, x̂2 = v, x̂3 = 0."""
    for j in range(nq):
        y[nq + j] = y[j]
    iv = 2 * nq
    for j in range(nv):
        y[iv + nv + j] = y[iv + j]
        y[iv + 2 * nv + j] = 0.0


@njit(cache=True)
def reset_observer_joints(y, nq, nv, inside, dead, M):
    """Take the joints outside the funnel (and not dead) out of the ESO's estimate, in torque space.

    The ESO's x̂3 = −M⁻¹ Δd̂ (18) is an acceleration: a fault torque on joint i shows in every
    joint's x̂3 through column i of M⁻¹. The reset therefore works on the torque estimate
    Δd̂ = −M x̂3: the exiting joints' entries are zeroed, the others' kept (a wrist's steady
    payload compensation, say), and x̂3 ← −M⁻¹ Δd̂' (Cholesky of M); x̂2_i ← v_i for the
    exiting joints. Resetting the whole ESO at a healthy joint's exit zeroed a Panda wrist's
    payload compensation after a 0.18 s float of joint 3: the wrist sagged, left its funnel and
    reset the ESO again, four resets in 0.22 s. Used only while a joint is out of the model (a
    lock or float isolated): after a hard-over or a loss of effectiveness the transient of the
    faulted joint's estimate spreads to its neighbours' entries too, and the whole reset was
    better on the paper's strongly coupled arm (per-joint resets there: 93.5 % of the campaign's
    samples within 1.1 × BC's ISE against 95.5 %). x̂1 is kept: it tracks q at 3ω throughout.
    """
    iv = 2 * nq
    ix3 = iv + 2 * nv
    any_out = False
    for i in range(nv):
        any_out = any_out or not (inside[i] or dead[i])
    if not any_out:
        return
    d = np.empty(nv)               # Δd̂' = −M x̂3 with the exiting joints' entries zeroed
    for i in range(nv):
        acc = 0.0
        if inside[i] or dead[i]:
            for j in range(nv):
                acc -= M[i, j] * y[ix3 + j]
        d[i] = acc
    cholesky_solve_in_place(M, d)  # x = M⁻¹ Δd̂', x̂3 = −x
    for i in range(nv):
        y[ix3 + i] = -d[i]
        if not (inside[i] or dead[i]):
            y[iv + nv + i] = y[iv + i]
