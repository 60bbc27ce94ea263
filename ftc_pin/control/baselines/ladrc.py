r"""Linear active disturbance rejection control (LADRC), one loop per joint.

Z. Gao, "Scaling and bandwidth-parameterization based controller tuning", Proc. American
Control Conference 2003, 4989–4996: each joint is ÿ = f + b0 u with f the *total disturbance*
(coupling, gravity, friction, faults, b − b0), estimated by a linear extended state observer
(ESO) and cancelled; with y = e = q ⊖ q_d the plant is ë = f + b0 u − q̈d and

.. math::

    u = \frac{\ddot q_d - k_p \hat z_1 - k_d \hat z_2 - \hat z_3}{b_0}, \qquad
    k_p = \omega_c^2,\; k_d = 2\omega_c,\qquad
    b_0 = 1/M_{ii}(q_{home}).

**The ESO in discrete time** (R. Miklosovic, A. Radke and Z. Gao, "Discrete implementation and
generalization of the extended state observer", Proc. ACC 2006, the *current* estimator):
with the step h, x = (e, ė, f) and the zero-order-held input a = b0 ū − q̈d,
Φ = [[1, h, h²/2], [0, 1, h], [0, 0, 1]], Γ = [h²/2, h, 0]ᵀ:

.. math::

    \bar z_k = \Phi \hat z_{k-1} + \Gamma\, a_{k-1}, \qquad
    \hat z_k = \bar z_k + L\,(e_k - \bar z_{1,k}),\qquad
    L = \left[1-\beta^3,\; \tfrac{3}{2h}(1-\beta)^2(1+\beta),\; \tfrac{1}{h^2}(1-\beta)^3\right],
    \quad \beta = e^{-\omega_o h},

which puts the three eigenvalues of (I − L Hᵀ)Φ at β (the continuous triple pole −ωo,
ωo = k·ωc). The order matters: predict with the *previous* estimate and the *previous applied*
command, then correct with the current measurement, then compute u from the corrected estimate
(pyadrc's issue 29 was this order; TheAlgorithms' adrc.py drops h in the z3 update).
ū is the port's u_prev: the command through the scenario's known saturation, whether or not
the command stage saturated it (``Recovery.strict()`` does not), so the ESO sees the torque the
joint can give, not the one asked for (anti-windup); it is clipped here once more to the
model's effort limits, which a stepper's scenario may not know better.

**State rows** (the law's memory, (5, nv)): ẑ1, ẑ2, ẑ3, the previous step's q̈d, and a flag
set once the observer has started (at the first step ẑ = (e, ė, 0): the ESO starts at the
measured state with no disturbance known). out[1] = e.

Default tuning (docs/baselines.md): ωc = ωn of the rule, ωo = 10 ωc (the decentralised ESO
must outrun the other joints' coupling, which it estimates as part of f).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ftc_pin._numba import njit
from ftc_pin.control.baselines._common import as_list, baseline_controller, joint_gain
from ftc_pin.control.baselines.tuning_rule import known_limits, tune
from ftc_pin.control.port import register_kernel
from ftc_pin.control.registry import register_controller
from ftc_pin.control.tuning_space import RuleSpace, decade


@dataclass(frozen=True)
class LADRCGains:
    """Attributes (scalars or per joint).

    Attributes:
        omega_c: ωc > 0, controller bandwidth [rad/s].
        omega_o: ωo > 0, observer bandwidth [rad/s].
        b0: b0 > 0, the input gain 1/M_ii [1/(kg·m²)].
        limits: u_m > 0, the known effort limits the ESO's input is clipped to [N·m].
    """

    omega_c: np.ndarray | float
    omega_o: np.ndarray | float
    b0: np.ndarray | float
    limits: np.ndarray | float

    def pack(self, nv: int) -> LADRCParams:
        """The kernel's parameters for nv joints (InvalidGain on a bad gain)."""
        wc = joint_gain("omega_c", self.omega_c, nv)
        return LADRCParams(kp=wc * wc, kd=2.0 * wc, omega_o=joint_gain("omega_o", self.omega_o, nv),
                           b0=joint_gain("b0", self.b0, nv),
                           limits=joint_gain("limits", self.limits, nv))


class LADRCParams(NamedTuple):
    """Packed: kp = ωc², kd = 2ωc, ωo, b0, u_m, shape (nv,)."""

    kp: np.ndarray
    kd: np.ndarray
    omega_o: np.ndarray
    b0: np.ndarray
    limits: np.ndarray


@njit(cache=True)
def ladrc_law(x, p, memory, out):
    """The discrete ESO (predict, correct) then u (module docstring); out[1] = e."""
    h = x.dt
    for i in range(x.e.shape[0]):
        if memory[4, i] == 0.0:                  # first step: start at the measured state
            memory[0, i] = x.e[i]
            memory[1, i] = x.v[i] - x.v_ref[i]
            memory[2, i] = 0.0
            memory[4, i] = 1.0
        else:
            ub = min(max(x.u_prev[i], -p.limits[i]), p.limits[i])      # the applied command
            a = p.b0[i] * ub - memory[3, i]                           # b0 ū − q̈d, held
            z1, z2, z3 = memory[0, i], memory[1, i], memory[2, i]
            p1 = z1 + h * z2 + 0.5 * h * h * (z3 + a)                # predict: Φ ẑ + Γ a
            p2 = z2 + h * (z3 + a)
            beta = math.exp(-p.omega_o[i] * h)
            one = 1.0 - beta
            err = x.e[i] - p1                                         # correct: + L (e − z̄1)
            memory[0, i] = p1 + (1.0 - beta * beta * beta) * err
            memory[1, i] = p2 + 1.5 / h * one * one * (1.0 + beta) * err
            memory[2, i] = z3 + one * one * one / (h * h) * err
        memory[3, i] = x.a_ref[i]
        out[0, i] = (x.a_ref[i] - p.kp[i] * memory[0, i] - p.kd[i] * memory[1, i]
                     - memory[2, i]) / p.b0[i]


register_kernel(LADRCParams, ladrc_law)


def build(model, gains, recovery):
    """LADRC with ωc = ωn, ωo = k ωc, b0 = 1/M_ii(home), u_m = the model's effort limits.

    ωn and k from the GainSet's rule for "ladrc" (the default rule unless tuned).
    """
    rule = tune(model, gains.rule_for("ladrc"))
    params = LADRCGains(rule.omega_n, rule.observer_ratio * rule.omega_n, 1.0 / rule.inertia,
                        known_limits(model)).pack(model.nv)
    return baseline_controller(model, gains, recovery, name="ladrc", params=params,
                               state_rows=5, settings={"omega_n": rule.omega_n,
                                                       **as_list(params)})


#: what ``ftc-pin tune`` moves: ωc's multiplier and the observer ratio k = ωo/ωc (1–100)
TUNING_SPACE = RuleSpace("ladrc", (decade("bandwidth_scale"), decade("observer_ratio")))

register_controller("ladrc", build, summary="linear ADRC per joint (discrete ESO, anti-windup)",
                    tuning_space=TUNING_SPACE,
                    reference="Gao, ACC 2003; Miklosovic, Radke & Gao, ACC 2006")
