r"""Computed torque (inverse dynamics) with a PD outer loop.

M. W. Spong, S. Hutchinson and M. Vidyasagar, *Robot Modeling and Control*, Wiley 2006,
ch. 8 "Multivariable control" (inverse dynamics, §8.3); B. Siciliano, L. Sciavicco, L. Villani
and G. Oriolo, *Robotics: Modelling, Planning and Control*, Springer 2009, §8.5.2 (inverse dynamics control):

.. math::

    \tau = M(q)\,(\ddot q_d - K_d \dot e - K_p e) + C(q, \dot q)\,\dot q + G(q).

With model = plant and no disturbance, M q̈ = M(q̈d − Kd ė − Kp e), i.e. every joint obeys
ë + Kd ė + Kp e = 0 (decoupled, linear). Gains in accelerations: Kp = ωn², Kd = 2ζωn, the
default rule's ωn (docs/baselines.md) as the outer loop's bandwidth. out[1] = e.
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
)
from ftc_pin.control.baselines.tuning_rule import tune
from ftc_pin.control.port import register_kernel
from ftc_pin.control.registry import register_controller
from ftc_pin.control.tuning_space import RuleSpace, decade


@dataclass(frozen=True)
class ComputedTorqueGains:
    """Attributes: kp: Kp > 0 [1/s²]; kd: Kd > 0 [1/s] (outer loop, scalars or per joint)."""

    kp: np.ndarray | float
    kd: np.ndarray | float

    def pack(self, nv: int) -> ComputedTorqueParams:
        """The kernel's parameters for nv joints (InvalidGain on a bad gain)."""
        return ComputedTorqueParams(kp=joint_gain("kp", self.kp, nv),
                                    kd=joint_gain("kd", self.kd, nv))


class ComputedTorqueParams(NamedTuple):
    """Packed: kp [1/s²], kd [1/s], shape (nv,)."""

    kp: np.ndarray
    kd: np.ndarray


@njit(cache=True)
def computed_torque_law(x, p, memory, out):
    """τ = M(q̈d − Kd ė − Kp e) + C q̇ + G (module docstring); out[1] = e."""
    n = x.e.shape[0]
    a = np.empty(n)
    for i in range(n):
        a[i] = x.a_ref[i] - p.kd[i] * (x.v[i] - x.v_ref[i]) - p.kp[i] * x.e[i]
    inverse_dynamics(x.M, x.C, x.G, x.v, a, out[0])


register_kernel(ComputedTorqueParams, computed_torque_law)


def build(model, gains, recovery):
    """CTC with Kp = ωn², Kd = 2ζωn (the GainSet's rule for "ctc", the default unless tuned)."""
    rule = tune(model, gains.rule_for("ctc"))
    params = ComputedTorqueGains(rule.omega_n ** 2, 2.0 * rule.zeta * rule.omega_n).pack(model.nv)
    return baseline_controller(model, gains, recovery, name="ctc", params=params,
                               settings={"omega_n": rule.omega_n, **as_list(params)})


#: what ``ftc-pin tune`` moves: ωn's multiplier and ζ, a decade either way of the rule
TUNING_SPACE = RuleSpace("ctc", (decade("bandwidth_scale"), decade("zeta")))

register_controller("ctc", build, summary="computed torque with a PD outer loop",
                    tuning_space=TUNING_SPACE,
                    reference="Siciliano et al., Robotics, Springer 2009, §8.5.2; "
                              "Spong, Hutchinson & Vidyasagar 2006, ch. 8")
