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
def sliding_mode_law(x, p, memory, out):
    """τ = M̂(q̈r − k sat(s/Φ)) + Ĉ q̇ + Ĝ (module docstring); out[1] = s."""
    n = x.e.shape[0]
    a = np.empty(n)
    for i in range(n):
        ed = x.v[i] - x.v_ref[i]
        s = ed + p.lam[i] * x.e[i]
        a[i] = x.a_ref[i] - p.lam[i] * ed - p.k[i] * sat(s / p.phi[i])
        out[1, i] = s
    inverse_dynamics(x.M, x.C, x.G, x.v, a, out[0])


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


# --- smc_thin: the layer sized by the sampling, not by the balance condition (issue 35) -------
#
# With Φ = k/λ (smc) the disturbance never pushes s out of the layer on the paper's scenario,
# where the law is ë + 2λė + λ²e = 0: ctc's PD. smc_thin keeps λ and k and takes the thinnest
# layer the sampled loop resolves: inside it ṡ = −(k/Φ)s, whose forward-Euler step is stable
# for (k/Φ)h < 2 and smooth (no sign flip per step) for (k/Φ)h < 1; Φ = c k h with c = 5 puts
# the layer's bandwidth k/Φ at a fifth of the sampling rate, (k/Φ)h = 0.2 (200 rad/s at 1 kHz
# against λ = 22 rad/s on the paper's arm: 9× thinner than smc's), capped at k/λ for a loop
# sampled so slowly that the balance layer is the thinner one. Outside |s| ≤ Φ the switching
# term −k sgn(s) acts (Slotine & Li 1991, §7.2; the sampling bound on the layer: Young, Utkin
# & Özgüner, IEEE TCST 7(3), 1999).

#: the layer's bandwidth k/Φ is at most 1/(LAYER_PERIODS·h): a fifth of the sampling rate
LAYER_PERIODS = 5.0


class ThinSlidingModeParams(NamedTuple):
    """Packed (smc_thin): λ, k, Φ_balance = k/λ (the cap), shape (nv,); the layer's periods c.

    Φ_i = min(phi_cap_i, c·k_i·h) at the control period h (:func:`thin_layer`).
    """

    lam: np.ndarray
    k: np.ndarray
    phi_cap: np.ndarray
    periods: float


@njit(cache=True)
def thin_layer(p, i, dt):
    """Φ_i = min(Φ_balance,i, c·k_i·dt) [rad/s] (docs/baselines.md, "smc_thin")."""
    return min(p.phi_cap[i], p.periods * p.k[i] * dt)


@njit(cache=True)
def thin_sliding_mode_law(x, p, memory, out):
    """The law of ``smc`` with Φ = min(k/λ, c k h) (:func:`thin_layer`); out[1] = s."""
    n = x.e.shape[0]
    a = np.empty(n)
    for i in range(n):
        ed = x.v[i] - x.v_ref[i]
        s = ed + p.lam[i] * x.e[i]
        a[i] = x.a_ref[i] - p.lam[i] * ed - p.k[i] * sat(s / thin_layer(p, i, x.dt))
        out[1, i] = s
    inverse_dynamics(x.M, x.C, x.G, x.v, a, out[0])


register_kernel(ThinSlidingModeParams, thin_sliding_mode_law)


def thin_params(model, rule: TuningRule = DEFAULT_RULE) -> ThinSlidingModeParams:
    """λ = ωn, k = D + η; Φ = boundary_scale · min(k/λ, 5 k h) at the run's period h."""
    r = tune(model, rule)
    k = r.disturbance + r.eta
    g = SlidingModeGains(r.omega_n, k, r.boundary_scale * (k / r.omega_n)).pack(model.nv)
    return ThinSlidingModeParams(lam=g.lam, k=g.k, phi_cap=g.phi,
                                 periods=float(LAYER_PERIODS * r.boundary_scale))


def build_thin(model, gains, recovery):
    """SMC whose layer's bandwidth is set by the sampling period (:func:`thin_params`)."""
    params = thin_params(model, gains.rule_for("smc_thin"))
    return baseline_controller(model, gains, recovery, name="smc_thin", params=params,
                               settings=as_list(params))


#: the same constants as smc's (λ = ωn, δ, the layer's multiplier)
THIN_TUNING_SPACE = RuleSpace("smc_thin", (decade("bandwidth_scale"),
                                           decade("disturbance_fraction"),
                                           decade("boundary_scale")))

register_controller("smc_thin", build_thin,
                    summary="sliding mode, boundary layer sized by the sampling period",
                    tuning_space=THIN_TUNING_SPACE,
                    reference="Slotine & Li, Applied Nonlinear Control, 1991, §7.2 (layer, "
                              "bandwidth bounds); Young, Utkin & Özgüner, IEEE TCST 7(3), 1999")
