r"""Prescribed-performance control, low-complexity form, without an observer (Bechlioulis & Rovithakis).

C. P. Bechlioulis and G. A. Rovithakis, "A low-complexity global approximation-free control
scheme with prescribed performance for unknown pure feedback systems", *Automatica* 50(4),
2014, 1217–1226 (§3, the design for a chain of integrators of any order; here order 2 per
joint); the funnel transformation of Bechlioulis & Rovithakis, "Robust adaptive control of
feedback linearizable MIMO nonlinear systems with prescribed performance", *IEEE TAC* 53(9),
2008. It is FTBCESO's funnel **alone**: no model, no ESO, no finite-time terms — what the
prescribed-performance transformation buys by itself (issue 24's seventh baseline).

**Step 1, position.** The error is normalised by the same run-time funnel every controller is
measured against, −σ1 μ(t) < e1 < σ2 μ(t) (the GainSet's :class:`~ftc_pin.control.funnel.Funnel`,
its recovery re-initialisations included), mapped onto (−1, 1) and transformed:

.. math::

    \xi_1 = \frac{2 e_1/\mu - (\sigma_2 - \sigma_1)}{\sigma_1 + \sigma_2}, \qquad
    \varepsilon_1 = \ln\frac{1 + \xi_1}{1 - \xi_1}, \qquad
    \alpha = \dot x_{1d} - k_1\,\varepsilon_1 .

**Step 2, velocity.** e2 = q̇ − α is held inside its own performance function
ρ2(t) = (ρ2,0 − ρ2,∞) e^{−l t} + ρ2,∞, with ρ2,0 = 2|e2(0)| + ρ2,∞ set at the first step (so
that |e2(0)| < ρ2(0), the scheme's only initial condition), and

.. math::

    \xi_2 = e_2/\rho_2, \qquad \varepsilon_2 = \ln\frac{1 + \xi_2}{1 - \xi_2}, \qquad
    \tau = -k_2\,\varepsilon_2 .

No M, C, G is used: the scheme is approximation-free, the transformation's blow-up at the
boundary is what keeps each error inside its funnel (as long as the actuators can supply the
torque: with saturation the guarantee is lost once the needed torque exceeds u_m, which the
fault scenarios provoke on purpose).

**Departures, stated.** (1) α carries the reference velocity ẋ1d as a feed-forward (the 2014
paper's α1 = −k1 ε1 is written for regulation of x1 − yd; with the feed-forward the transformed
error is zero on the reference instead of a standing ε1 ≈ ẋd/k1); (2) |ξ| is clipped at
1 − 1e-9 (an error outside its funnel would make ln undefined: the command then stays at its
largest value, in the direction that brings the error back) — the discrete-time guard every
implementation needs.

**Default tuning** (docs/baselines.md, the rule's ωn): near the funnel's centre
ε1 ≈ 4 e1/((σ1 + σ2) μ) and ε2 ≈ 2 e2/ρ2, so k1 = ωn (σ1 + σ2) μ∞ / 4 gives the outer loop the
bandwidth ωn on the steady funnel (less while μ is wide), and k2 = M_ii ωn ρ2,∞ gives the inner
loop 2ωn (the usual two-to-one separation of backstepping loops); ρ2,∞ = ωn μ∞ [rad/s], the
velocity scale of a steady-funnel error at bandwidth ωn; l = the funnel's decay. ``ftc-pin
tune`` moves ωn's multiplier and ρ2,∞'s (:data:`TUNING_SPACE`). out[1] = ε1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ftc_pin._numba import njit
from ftc_pin.control.baselines._common import as_list, baseline_controller, joint_gain
from ftc_pin.control.baselines.tuning_rule import DEFAULT_RULE, TuningRule, tune
from ftc_pin.control.funnel import MU
from ftc_pin.control.port import register_kernel
from ftc_pin.control.registry import register_controller
from ftc_pin.control.tuning_space import RuleSpace, decade

#: |ξ| is clipped here (module docstring, departure 2)
XI_MAX = 1.0 - 1e-9


@dataclass(frozen=True)
class PrescribedPerformanceGains:
    """Attributes (scalars or per joint).

    Attributes:
        k1: k1 > 0, the position step's gain [rad/s].
        k2: k2 > 0, the velocity step's gain [N·m].
        rho_inf: ρ2,∞ > 0, the velocity error's final bound [rad/s].
        decay: l > 0, ρ2's decay rate [1/s].
        sigma_lower, sigma_upper: σ1, σ2 of the position funnel (the GainSet's) [-].
    """

    k1: np.ndarray | float
    k2: np.ndarray | float
    rho_inf: np.ndarray | float
    decay: float
    sigma_lower: np.ndarray | float
    sigma_upper: np.ndarray | float

    def pack(self, nv: int) -> PrescribedPerformanceParams:
        """The kernel's parameters for nv joints (InvalidGain on a bad gain)."""
        return PrescribedPerformanceParams(
            k1=joint_gain("k1", self.k1, nv), k2=joint_gain("k2", self.k2, nv),
            rho_inf=joint_gain("rho_inf", self.rho_inf, nv),
            decay=joint_gain("decay", self.decay, nv),
            sigma_lower=joint_gain("sigma_lower", self.sigma_lower, nv),
            sigma_upper=joint_gain("sigma_upper", self.sigma_upper, nv))


class PrescribedPerformanceParams(NamedTuple):
    """Packed: k1, k2, ρ2,∞, l, σ1, σ2, shape (nv,)."""

    k1: np.ndarray
    k2: np.ndarray
    rho_inf: np.ndarray
    decay: np.ndarray
    sigma_lower: np.ndarray
    sigma_upper: np.ndarray


@njit(cache=True)
def transformed(xi):
    """ε = ln((1 + ξ)/(1 − ξ)) with |ξ| clipped at :data:`XI_MAX`."""
    x = min(max(xi, -XI_MAX), XI_MAX)
    return math.log((1.0 + x) / (1.0 - x))


@njit(cache=True)
def ppc_law(x, p, memory, out):
    """The two steps of the module docstring; state rows: ρ2,0 and its 'set' flag."""
    for i in range(x.e.shape[0]):
        s1, s2 = p.sigma_lower[i], p.sigma_upper[i]
        xi1 = (2.0 * x.e[i] / x.mu[MU, i] - (s2 - s1)) / (s1 + s2)
        eps1 = transformed(xi1)
        e2 = x.v[i] - (x.v_ref[i] - p.k1[i] * eps1)
        if memory[1, i] == 0.0:                   # first step: ρ2(0) > |e2(0)|
            memory[0, i] = 2.0 * abs(e2) + p.rho_inf[i]
            memory[1, i] = 1.0
        rho2 = (memory[0, i] - p.rho_inf[i]) * math.exp(-p.decay[i] * x.t) + p.rho_inf[i]
        out[0, i] = -p.k2[i] * transformed(e2 / rho2)
        out[1, i] = eps1


register_kernel(PrescribedPerformanceParams, ppc_law)


def default_gains(model, funnel, rule: TuningRule = DEFAULT_RULE) -> PrescribedPerformanceGains:
    """k1, k2, ρ2,∞, l from ``rule``'s ωn and the funnel (module docstring).

    ``rule.boundary_scale`` multiplies ρ2,∞ (the velocity funnel's final width: PPC's
    counterpart of a sliding mode's boundary layer; 1 by default).
    """
    r = tune(model, rule)
    s1, s2 = funnel.sigmas(model.nv)
    rho_inf = r.omega_n * funnel.mu_inf * r.boundary_scale
    return PrescribedPerformanceGains(
        k1=r.omega_n * (s1 + s2) * funnel.mu_inf / 4.0,
        k2=r.inertia * r.omega_n * rho_inf, rho_inf=rho_inf, decay=funnel.decay,
        sigma_lower=s1, sigma_upper=s2)


def build(model, gains, recovery):
    """PPC with the rule's gains (the GainSet's rule for "ppc") on its funnel."""
    params = default_gains(model, gains.funnel, gains.rule_for("ppc")).pack(model.nv)
    return baseline_controller(model, gains, recovery, name="ppc", params=params, state_rows=2,
                               settings=as_list(params))


#: what ``ftc-pin tune`` moves: ωn's multiplier and ρ2,∞'s, a decade either way of the rule
TUNING_SPACE = RuleSpace("ppc", (decade("bandwidth_scale"), decade("boundary_scale")))

register_controller("ppc", build, summary="prescribed performance, low-complexity, no observer",
                    tuning_space=TUNING_SPACE,
                    reference="Bechlioulis & Rovithakis, Automatica 50(4), 2014; "
                              "IEEE TAC 53(9), 2008")
