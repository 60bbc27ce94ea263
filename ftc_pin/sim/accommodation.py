"""Accommodation: what the law does with the fault diagnoser's findings (docs/recovery.md §7).

Switched by ``Recovery.accommodate_effectiveness`` and ``Recovery.accommodate_lost_joint``
(carried in the diagnoser's parameters, :mod:`ftc_pin.sim.diagnosis`, whose per-joint state
rows ``ROW_KIND``, ``ROW_ALPHA``, ``ROW_BIAS`` it reads): :func:`accommodate` inverts a loss of
effectiveness or bias and says what drives the ESO; :func:`decouple` takes a dead joint's
coupling out of the law's model. Both run inside the step skeleton (``ftc_pin.sim.steps``).
"""

from __future__ import annotations

from ftc_pin._numba import njit
from ftc_pin.sim.diagnosis import (
    BIAS,
    FLOAT,
    LOCK,
    LOE,
    ROW_ALPHA,
    ROW_BIAS,
    ROW_KIND,
    effectiveness,
)


@njit(cache=True)
def accommodate(p, st, u, limits, u_obs):
    """The accommodated command (in place) and the torque the ESO is driven with (u_obs).

    A joint classified loss of effectiveness or bias (``accommodate_effectiveness``):
    u ← clip((u − ũ̂)/α̂, ±u_m) with α̂ clipped to [α_min, 1] (never above 1: a command is never
    scaled down), u_obs = α̂ u + ũ̂ (the torque expected to arrive). A joint classified
    lock-in-place or float (``accommodate_lost``): u unchanged (it still probes the actuator),
    u_obs = α̂ sat(u) + ũ̂ with α̂ clipped to [0, 1] — what the joint
    does deliver (the held torque, or nothing), so that the ESO's nominal model predicts the
    dead joint's real motion and books no phantom disturbance on its neighbours through M⁻¹.
    Otherwise u_obs = u.
    """
    for i in range(u.shape[0]):
        kind = st[ROW_KIND, i]
        a = effectiveness(st[ROW_ALPHA, i])          # α̂ within [0, 1]
        b = st[ROW_BIAS, i]
        if p.accommodate_effectiveness and (kind == LOE or kind == BIAS):
            a = a if a > p.min_alpha else p.min_alpha
            x = (u[i] - b) / a
            x = min(max(x, -limits[i]), limits[i])
            u[i] = x
            u_obs[i] = a * x + b
        elif p.accommodate_lost and (kind == LOCK or kind == FLOAT):
            u_obs[i] = a * min(max(u[i], -limits[i]), limits[i]) + b
        else:
            u_obs[i] = u[i]


@njit(cache=True)
def decouple(dead, M, C, Ml, Cl):
    """Ml, Cl = M, C with the dead joints' coupling rows and columns zeroed (the reduced model).

    For a joint locked at q_d (q̇_d = q̈_d = 0) the healthy joints' dynamics are
    M_hh(q) q̈_h + C_hh(q, q̇) q̇_h + G_h(q) = τ_h: Pinocchio's ``buildReducedModel`` at the lock
    angle gives exactly these sub-blocks (tests/test_diagnosis.py checks it). The law's rows of a
    healthy joint then hold no M_hd α̇1_d, C_hd α1_d or λd M_hd e2_d — no compensation of a
    joint that cannot move. The dead joint keeps its own diagonal entry (its command still
    probes the actuator, so the diagnoser sees it recover).
    """
    n = M.shape[0]
    for i in range(n):
        for j in range(n):
            if i != j and (dead[i] or dead[j]):
                Ml[i, j] = 0.0
                Cl[i, j] = 0.0
            else:
                Ml[i, j] = M[i, j]
                Cl[i, j] = C[i, j]


__all__ = ["accommodate", "decouple"]
