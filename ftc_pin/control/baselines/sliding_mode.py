r"""Sliding mode control with a boundary layer (Slotine & Li).

J.-J. E. Slotine and W. Li, *Applied Nonlinear Control*, Prentice Hall 1991, ch. 7 "Sliding
control": the sliding variable (7.3) for a second-order system and the reference velocity of
Slotine & Li, "On the adaptive control of robot manipulators", Int. J. Robotics Research 6(3),
1987,

.. math::

    s = \dot e + \lambda e, \qquad \dot q_r = \dot q_d - \lambda e, \qquad
    \ddot q_r = \ddot q_d - \lambda \dot e,

the sliding condition (7.5) ½ d(s_i²)/dt ≤ −η|s_i| per joint, which bounds the reaching time by
t_r ≤ |s_i(0)|/η, and the boundary layer (§7.2) sgn(s) → sat(s/Φ). The arm is decoupled
by its model first (the equivalent control), so that each joint's s obeys exactly the scalar
system of ANC ch. 7:

.. math::

    \tau = \hat M(q)\,\big(\ddot q_r - k\,\mathrm{sat}(s/\Phi)\big) + \hat C(q,\dot q)\,\dot q
           + \hat G(q)
    \;\Rightarrow\; \dot s = -k\,\mathrm{sat}(s/\Phi) + \delta, \quad \delta = M^{-1} d,

with k_i = D_i + η ≥ |δ_i| + η (D the disturbance bound [rad/s²]) the sliding condition holds
outside the layer, |s_i| ≤ Φ_i is reached within |s_i(0)|/η and is invariant. (Slotine and
Li's MIMO form M̂ q̈r + Ĉ q̇r + Ĝ − K sgn s (Slotine & Li 1987, with V = ½ sᵀMs) gives only
V̇ ≤ −Σ η_i|s_i|: neither the per-joint reaching bound nor the layer's invariance.)

Default tuning (docs/baselines.md): λ = ωn; k = D + η of the rule; Φ = k/λ, Slotine–Li's
balance condition (§7.2: inside the layer ṡ = −(k/Φ)s, whose bandwidth k/Φ = λ makes e a
critically damped double pole at −λ, the PD rule's). out[1] = s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ftc_pin._numba import njit
from ftc_pin.control.baselines._common import (
    as_list,
    baseline_controller,
    inverse_dynamics,
    joint_gain,
    sat,
)
from ftc_pin.control.baselines.tuning_rule import DEFAULT_RULE, TuningRule, tune
from ftc_pin.control.port import register_kernel
from ftc_pin.control.registry import register_controller
from ftc_pin.control.tuning_space import RuleSpace, decade


@dataclass(frozen=True)
class SlidingModeGains:
    """Attributes (scalars or per joint).

    Attributes:
        lam: λ > 0, the sliding surface's slope [1/s].
        k: k > 0, the switching gain D + η [rad/s²].
        phi: Φ > 0, the boundary layer's thickness [rad/s].
    """

    lam: np.ndarray | float
    k: np.ndarray | float
    phi: np.ndarray | float

    def pack(self, nv: int) -> SlidingModeParams:
        """The kernel's parameters for nv joints (InvalidGain on a bad gain)."""
        return SlidingModeParams(lam=joint_gain("lam", self.lam, nv), k=joint_gain("k", self.k, nv),
                                 phi=joint_gain("phi", self.phi, nv))


class SlidingModeParams(NamedTuple):
    """Packed: λ, k, Φ, shape (nv,)."""

    lam: np.ndarray
    k: np.ndarray
    phi: np.ndarray


@njit(cache=True)
def sliding_mode_law(p, state, t, dt, e1, v, xd_dot, xd_ddot, x3_hat, M, C, G, mu, u_prev, out):
    """τ = M̂(q̈r − k sat(s/Φ)) + Ĉ q̇ + Ĝ (module docstring); out[1] = s."""
    n = e1.shape[0]
    a = np.empty(n)
    for i in range(n):
        ed = v[i] - xd_dot[i]
        s = ed + p.lam[i] * e1[i]
        a[i] = xd_ddot[i] - p.lam[i] * ed - p.k[i] * sat(s / p.phi[i])
        out[1, i] = s
    inverse_dynamics(M, C, G, v, a, out[0])


register_kernel(SlidingModeParams, sliding_mode_law)


def default_gains(model, rule: TuningRule = DEFAULT_RULE) -> SlidingModeGains:
    """λ = ωn, k = D + η, Φ = boundary_scale · k/λ of ``rule`` (module docstring)."""
    r = tune(model, rule)
    k = r.disturbance + r.eta
    return SlidingModeGains(r.omega_n, k, r.boundary_scale * (k / r.omega_n))


def build(model, gains, recovery):
    """Boundary-layer SMC with the default rule's gains (:func:`default_gains`)."""
    params = default_gains(model, gains.rule_for("smc")).pack(model.nv)
    return baseline_controller(model, gains, recovery, name="smc", params=params,
                               settings=as_list(params))


#: what ``ftc-pin tune`` moves: λ = ωn's multiplier, the disturbance fraction δ (k = D + η)
#: and the boundary layer's multiplier, a decade either way of the rule each
TUNING_SPACE = RuleSpace("smc", (decade("bandwidth_scale"), decade("disturbance_fraction"),
                                 decade("boundary_scale")))

register_controller("smc", build, summary="sliding mode with a boundary layer",
                    tuning_space=TUNING_SPACE,
                    reference="Slotine & Li, Applied Nonlinear Control, 1991, ch. 7 "
                              "(7.3), (7.5), §7.2; Slotine & Li, IJRR 6(3), 1987")
