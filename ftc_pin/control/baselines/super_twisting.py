r"""Super-twisting sliding mode control (a second-order sliding mode on s = ė + λe).

A. Levant, "Sliding order and sliding accuracy in sliding mode control", Int. J. Control
58(6), 1247–1263, 1993 (the super-twisting algorithm); J. A. Moreno and M. Osorio, "Strict
Lyapunov functions for the super-twisting algorithm", IEEE Trans. Automatic Control 57(4),
1035–1040, 2012 (its Lyapunov proof). With the equivalent model term of
:mod:`~ftc_pin.control.baselines.sliding_mode` (q̈r = q̈d − λė):

.. math::

    \tau = \hat M(q)\,(\ddot q_r + w) + \hat C \dot q + \hat G, \qquad
    w = -k_1 |s|^{1/2}\,\mathrm{sgn}(s) + \nu, \qquad \dot\nu = -k_2\,\mathrm{sgn}(s),

so that ṡ = w + δ with δ = M⁻¹d: exactly the perturbed super-twisting system. If
|δ̇| ≤ L, the gains k1 = 1.5√L, k2 = 1.1L (Levant, "Robust exact differentiation via sliding
mode technique", Automatica 34(3), 1998, the practical choice repeated in Shtessel, Edwards,
Fridman & Levant, *Sliding Mode Control and Observation*, Birkhäuser 2014) drive s and ṡ
to 0 in finite time; sampled with period h, |s| stays O(h²) (Levant 1993, the 2-sliding
accuracy). The control is continuous (chattering moves into ν̇).

ν is the law's memory (state row 0), advanced after u is computed: ν_{k+1} = ν_k − h k2 sgn(s_k)
(explicit Euler, ν(0) = 0). Default tuning (docs/baselines.md): λ = ωn, L = ωn D of the rule.
out[1] = s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ftc_pin._numba import njit
from ftc_pin.control.baselines._common import (
    as_list,
    baseline_controller,
    inverse_dynamics,
    joint_gain,
)
from ftc_pin.control.baselines.tuning_rule import tune
from ftc_pin.control.port import register_kernel
from ftc_pin.control.registry import register_controller
from ftc_pin.control.tuning_space import RuleSpace, decade


@dataclass(frozen=True)
class SuperTwistingGains:
    """Attributes (scalars or per joint).

    Attributes:
        lam: λ > 0 [1/s].
        k1: k1 > 0 [rad^½/s^(3/2)], gain of |s|^½ sgn s.
        k2: k2 > 0 [rad/s³], gain of the integral's sgn s.
    """

    lam: np.ndarray | float
    k1: np.ndarray | float
    k2: np.ndarray | float

    @classmethod
    def levant(cls, lam, rate) -> SuperTwistingGains:
        """k1 = 1.5√L, k2 = 1.1L for |δ̇| ≤ L = ``rate`` [rad/s³] (module docstring)."""
        L = np.asarray(rate, dtype=float)
        return cls(lam, 1.5 * np.sqrt(L), 1.1 * L)

    def pack(self, nv: int) -> SuperTwistingParams:
        """The kernel's parameters for nv joints (InvalidGain on a bad gain)."""
        return SuperTwistingParams(lam=joint_gain("lam", self.lam, nv),
                                   k1=joint_gain("k1", self.k1, nv),
                                   k2=joint_gain("k2", self.k2, nv))


class SuperTwistingParams(NamedTuple):
    """Packed: λ, k1, k2, shape (nv,)."""

    lam: np.ndarray
    k1: np.ndarray
    k2: np.ndarray


@njit(cache=True)
def super_twisting_law(x, p, memory, out):
    """τ = M̂(q̈r + w) + Ĉ q̇ + Ĝ, then ν ← ν − h k2 sgn s (module docstring); out[1] = s."""
    n = x.e.shape[0]
    a = np.empty(n)
    for i in range(n):
        ed = x.v[i] - x.v_ref[i]
        s = ed + p.lam[i] * x.e[i]
        sg = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
        a[i] = x.a_ref[i] - p.lam[i] * ed - p.k1[i] * math.sqrt(abs(s)) * sg + memory[0, i]
        memory[0, i] -= x.dt * p.k2[i] * sg
        out[1, i] = s
    inverse_dynamics(x.M, x.C, x.G, x.v, a, out[0])


register_kernel(SuperTwistingParams, super_twisting_law)


def build(model, gains, recovery):
    """Super-twisting SMC with λ = ωn and Levant's gains for L = ωn D (the GainSet's rule)."""
    rule = tune(model, gains.rule_for("stsmc"))
    params = SuperTwistingGains.levant(rule.omega_n, rule.rate).pack(model.nv)
    return baseline_controller(model, gains, recovery, name="stsmc", params=params,
                               settings=as_list(params))


#: what ``ftc-pin tune`` moves: λ = ωn's multiplier and the disturbance fraction δ (L = ωn D)
TUNING_SPACE = RuleSpace("stsmc", (decade("bandwidth_scale"), decade("disturbance_fraction")))

register_controller("stsmc", build, summary="super-twisting sliding mode",
                    tuning_space=TUNING_SPACE,
                    reference="Levant, IJC 58(6), 1993; Moreno & Osorio, IEEE TAC 57(4), 2012")
