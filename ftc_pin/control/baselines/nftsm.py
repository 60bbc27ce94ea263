r"""Nonsingular fast terminal sliding mode control (NFTSM).

L. Yang and J. Yang, "Nonsingular fast terminal sliding-mode control for nonlinear dynamical
systems", Int. J. Robust and Nonlinear Control 21(16), 2011: the surface

.. math::

    s = e + k_1 |e|^{\gamma_1}\mathrm{sgn}(e) + k_2 |\dot e|^{\gamma_2}\mathrm{sgn}(\dot e),
    \qquad 1 < \gamma_2 < 2,\quad \gamma_1 > \gamma_2,\quad k_1, k_2 > 0,

on which e → 0 in finite time (the k2 term, terminal near 0) and fast far from 0 (the k1
term). The control keeps ṡ = k2γ2|ė|^{γ2−1}(−k sgn s + δ): with the equivalent model term of
:mod:`~ftc_pin.control.baselines.sliding_mode` (ë = a − q̈d + δ, δ = M⁻¹d),

.. math::

    \tau = \hat M\,(\ddot q_d + a) + \hat C \dot q + \hat G, \quad
    a = -\frac{1}{k_2\gamma_2}|\dot e|^{2-\gamma_2}\mathrm{sgn}(\dot e)
         \left(1 + k_1\gamma_1|e|^{\gamma_1-1}\right) - k\,\mathrm{sat}(s/\Phi),

every power non-negative (2 − γ2 > 0, γ1 − 1 > 0): no singularity at ė = 0, unlike the
terminal sliding mode's |e|^(q/p − 1). Chattering: sgn is replaced by the boundary layer
sat(s/Φ) (as in :mod:`~ftc_pin.control.baselines.sliding_mode`), so s reaches |s| ≤ Φ and
e stays O(Φ).

Default tuning (docs/baselines.md): γ1 = 2, γ2 = 1.5; k1 = Δθ^(1−γ1) (both e-terms equal at
Δθ_sat) and k2 = 2Δθ/(ωnΔθ)^γ2, so that on s = 0 an error Δθ_sat closes at the rate ωn·Δθ_sat
of the rule's linear loops; k = D + η and Φ = k/ωn² (the error bound Φ of the layer equals the
SMC's Φ/λ). out[1] = s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ftc_pin._numba import njit
from ftc_pin._validation import number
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
from ftc_pin.exceptions import InvalidGain


@dataclass(frozen=True)
class NFTSMGains:
    """Attributes (k1, k2, k, phi scalars or per joint).

    Attributes:
        k1: k1 > 0, weight of |e|^γ1 [rad^(1−γ1)].
        k2: k2 > 0, weight of |ė|^γ2 [rad^(1−γ2) s^γ2].
        k: k > 0, the reaching gain D + η [rad/s²].
        phi: Φ > 0, the boundary layer [rad].
        gamma1: γ1 > γ2.
        gamma2: γ2 in (1, 2).
    """

    k1: np.ndarray | float
    k2: np.ndarray | float
    k: np.ndarray | float
    phi: np.ndarray | float
    gamma1: float = 2.0
    gamma2: float = 1.5

    def __post_init__(self):
        g2 = number("gamma2", self.gamma2, low=1.0, low_open=True, error=InvalidGain)
        if not g2 < 2.0:
            raise InvalidGain(f"gamma2 must be in (1, 2) (Yang & Yang 2011), got {g2}.")
        g1 = number("gamma1", self.gamma1, error=InvalidGain)
        if not g1 > g2:
            raise InvalidGain(f"gamma1 must be > gamma2 ({g2}) (Yang & Yang 2011), got {g1}.")
        object.__setattr__(self, "gamma1", g1)
        object.__setattr__(self, "gamma2", g2)

    def pack(self, nv: int) -> NFTSMParams:
        """The kernel's parameters for nv joints (InvalidGain on a bad gain)."""
        return NFTSMParams(k1=joint_gain("k1", self.k1, nv), k2=joint_gain("k2", self.k2, nv),
                           k=joint_gain("k", self.k, nv), phi=joint_gain("phi", self.phi, nv),
                           gamma1=self.gamma1, gamma2=self.gamma2)


class NFTSMParams(NamedTuple):
    """Packed: k1, k2, k, Φ (nv,); γ1, γ2."""

    k1: np.ndarray
    k2: np.ndarray
    k: np.ndarray
    phi: np.ndarray
    gamma1: float
    gamma2: float


@njit(cache=True)
def nftsm_law(x, p, memory, out):
    """τ = M̂(q̈d + a) + Ĉ q̇ + Ĝ (module docstring); out[1] = s."""
    n = x.e.shape[0]
    a = np.empty(n)
    g1, g2 = p.gamma1, p.gamma2
    for i in range(n):
        e = x.e[i]
        ed = x.v[i] - x.v_ref[i]
        se = 1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0)
        sd = 1.0 if ed > 0.0 else (-1.0 if ed < 0.0 else 0.0)
        s = e + p.k1[i] * abs(e) ** g1 * se + p.k2[i] * abs(ed) ** g2 * sd
        a[i] = (x.a_ref[i]
                - abs(ed) ** (2.0 - g2) * sd * (1.0 + p.k1[i] * g1 * abs(e) ** (g1 - 1.0))
                / (p.k2[i] * g2)
                - p.k[i] * sat(s / p.phi[i]))
        out[1, i] = s
    inverse_dynamics(x.M, x.C, x.G, x.v, a, out[0])


register_kernel(NFTSMParams, nftsm_law)


def default_gains(model, rule: TuningRule = DEFAULT_RULE) -> NFTSMGains:
    """The NFTSM gains of ``rule`` (module docstring; Φ = boundary_scale · k/ωn²)."""
    r = tune(model, rule)
    g1, g2, dth, w = 2.0, 1.5, r.delta_theta, r.omega_n
    k = r.disturbance + r.eta
    return NFTSMGains(k1=dth ** (1.0 - g1), k2=2.0 * dth / (w * dth) ** g2, k=k,
                      phi=r.boundary_scale * (k / w ** 2), gamma1=g1, gamma2=g2)


def build(model, gains, recovery):
    """NFTSM with the default rule's gains (:func:`default_gains`)."""
    params = default_gains(model, gains.rule_for("nftsm")).pack(model.nv)
    return baseline_controller(model, gains, recovery, name="nftsm", params=params,
                               settings=as_list(params))


#: what ``ftc-pin tune`` moves: ωn's multiplier, the disturbance fraction δ (k = D + η) and
#: the boundary layer's multiplier, a decade either way of the rule each
TUNING_SPACE = RuleSpace("nftsm", (decade("bandwidth_scale"), decade("disturbance_fraction"),
                                   decade("boundary_scale")))

register_controller("nftsm", build, summary="nonsingular fast terminal sliding mode",
                    tuning_space=TUNING_SPACE,
                    reference="Yang & Yang, Int. J. Robust Nonlinear Control 21(16), 2011")
