r"""PD + gravity compensation (Takegaki & Arimoto 1981).

S. Takegaki and S. Arimoto, "A new feedback method for dynamic control of manipulators",
ASME J. Dyn. Syst. Meas. Control 103(2), 119–125, 1981, the control law
for a set point; written here with the tracking error's rate:

.. math::

    \tau = G(q) - K_p e - K_d \dot e, \qquad e = q \ominus q_d, \quad \dot e = \dot q - \dot q_d.

For a constant q_d (ė = q̇) and no friction, V = ½ q̇ᵀ M q̇ + ½ eᵀ Kp e gives V̇ = −q̇ᵀ Kd q̇
(skew-symmetry of Ṁ − 2C) and LaSalle gives e → 0: a rest posture is held with zero steady
error. Gains (docs/baselines.md): kp,i = M_ii ωn², kd,i = 2ζ M_ii ωn. The law's record
coordinate (out[1]) is e.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ftc_pin._numba import njit
from ftc_pin.control.baselines._common import as_list, baseline_controller, joint_gain
from ftc_pin.control.baselines.tuning_rule import tune
from ftc_pin.control.port import register_kernel
from ftc_pin.control.registry import register_controller
from ftc_pin.control.tuning_space import RuleSpace, decade


@dataclass(frozen=True)
class PDGravityGains:
    """Attributes: kp: Kp > 0 [N·m/rad]; kd: Kd > 0 [N·m·s/rad] (scalars or per joint)."""

    kp: np.ndarray | float
    kd: np.ndarray | float

    def pack(self, nv: int) -> PDGravityParams:
        """The kernel's parameters for nv joints (InvalidGain on a bad gain)."""
        return PDGravityParams(kp=joint_gain("kp", self.kp, nv), kd=joint_gain("kd", self.kd, nv))


class PDGravityParams(NamedTuple):
    """Packed: kp, kd, shape (nv,)."""

    kp: np.ndarray
    kd: np.ndarray


@njit(cache=True)
def pd_gravity_law(x, p, memory, out):
    """τ = G − Kp e − Kd ė (module docstring); out[1] = e."""
    for i in range(x.e.shape[0]):
        out[0, i] = x.G[i] - p.kp[i] * x.e[i] - p.kd[i] * (x.v[i] - x.v_ref[i])


register_kernel(PDGravityParams, pd_gravity_law)


def build(model, gains, recovery):
    """PD + G with the rule's kp = M_ii ωn², kd = 2ζ M_ii ωn (the GainSet's rule for "pdg")."""
    rule = tune(model, gains.rule_for("pdg"))
    params = PDGravityGains(rule.kp, rule.kd).pack(model.nv)
    return baseline_controller(model, gains, recovery, name="pdg", params=params,
                               settings={"omega_n": rule.omega_n, **as_list(params)})


#: what ``ftc-pin tune`` moves: ωn's multiplier and ζ, a decade either way of the rule
TUNING_SPACE = RuleSpace("pdg", (decade("bandwidth_scale"), decade("zeta")))

register_controller("pdg", build, summary="PD + gravity compensation",
                    reference="Takegaki & Arimoto, ASME JDSMC 103(2), 1981",
                    tuning_space=TUNING_SPACE)
