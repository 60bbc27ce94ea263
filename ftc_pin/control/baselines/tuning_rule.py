r"""The one default tuning rule of every baseline, from the arm's own dynamics (docs/baselines.md).

**Nominal bandwidth.** A PD loop kp e with kp = M_ii ωn² asks for the full effort τ_max,i
when the error is Δθ_sat; the rule picks the largest ωn for which no joint saturates below
Δθ_sat (the inertia-scaled rule of physics-simulator model zoos):

.. math::

    \omega_n = \min_i \sqrt{\frac{\tau_{\max,i}}{M_{ii}(q_{home})\,\Delta\theta_{sat}}},
    \qquad \Delta\theta_{sat} = 10°, \qquad
    k_{p,i} = M_{ii}\,\omega_n^2, \quad k_{d,i} = 2\zeta M_{ii}\,\omega_n, \quad \zeta = 1.

(the paper's arm: M(home) = [[1.185, 0.36], [0.36, 0.16]] kg·m², u_m = 100 N·m → ωn = 22.0 rad/s,
set by joint 1).

**Disturbance bound** (the sliding-mode laws' switching gains). The default scenario
(:mod:`ftc_pin.presets.arms`) applies about 10 % of the effort limit as torque
disturbance on every joint (bias 5 %, end-effector force 4.5 % of max u_m, friction ≈ 1.4 % at
1 rad/s). A torque δ·τ_max on every joint, with either sign, accelerates joint i by at most
D_i = Σ_j |M(home)⁻¹|_ij δ τ_max,j [rad/s²] (δ = 0.1): the bound on the matched disturbance
M⁻¹d of the decoupled loops. The reaching margin is η = ωn² Δθ_sat [rad/s²]: the acceleration
the rule gives the slowest joint at full effort, so that an initial s = ωn·Δθ_sat is absorbed
within 1/ωn (reaching time |s(0)|/η). The bound on the disturbance's rate (super-twisting)
is L_i = ωn D_i [rad/s³]: a disturbance that changes at the loop's bandwidth.

**Relation to FTBCESO's default gains** (:func:`ftc_pin.presets.arms.default_gains`,
the GainSet every builder receives): linearised at e = 0 and a steady funnel, FTBCESO's e
dynamics are ë + (K10 + κ20) ė + (K10 κ20 + Λ H²/M) e = 0 with κ20 = K20/M_ii, so its loop
without the funnel's cross term has the bandwidth :func:`ftbceso_bandwidth`
√(K10 κ20) (√(5 κ20) with the default rates, κ20 = 20–38 by arm: 12.8 rad/s on the UR5;
PAPER_GAINS: 2.5 rad/s on joint 1), stiffened by the cross term as the funnel narrows. The
baselines keep the rule's ωn (the actuators' own bandwidth, usually higher): they are tuned
from the arm, not from FTBCESO, and the funnel and the monitor ESO of the GainSet are only
what they are measured against.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ftc_pin._validation import number
from ftc_pin.exceptions import InvalidGain, InvalidParameter


@dataclass(frozen=True)
class TuningRule:
    """The constants of the default rule (module docstring).

    Attributes:
        delta_theta: Δθ_sat, the error that asks for the full effort [rad] (default 10°).
        zeta: ζ, the damping ratio of the PD-type loops.
        observer_ratio: k = ωo / ωc of the ADRC's ESO (the range in use is 3–10; see
            docs/baselines.md for why 10).
        disturbance_fraction: δ, the torque disturbance the sliding modes are sized for, as a
            fraction of each joint's effort limit.
        bandwidth_scale: a multiplier of the rule's ωn (1: the rule; ``ftc-pin tune`` moves
            it). Everything the rule derives from ωn follows it (kp ∝ ωn², kd ∝ ωn,
            η = ωn² Δθ_sat, L = ωn D).
        boundary_scale: a multiplier of the sliding modes' boundary layer Φ (1: Slotine–Li's
            balance condition of each law; < 1 a thinner layer, more switching).

    Every builder reads its own rule from the GainSet (:meth:`GainSet.rule_for`, the
    default rule unless ``ftc-pin tune`` tuned it), so a tuned controller is the same law with
    other constants of the same rule.
    """

    delta_theta: float = math.radians(10.0)
    zeta: float = 1.0
    observer_ratio: float = 10.0
    disturbance_fraction: float = 0.1
    bandwidth_scale: float = 1.0
    boundary_scale: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "delta_theta", number("delta_theta", self.delta_theta, low=0.0,
                                                       low_open=True, unit="rad",
                                                       error=InvalidGain))
        object.__setattr__(self, "zeta", number("zeta", self.zeta, low=0.0, low_open=True,
                                                error=InvalidGain))
        object.__setattr__(self, "observer_ratio", number("observer_ratio", self.observer_ratio,
                                                          low=1.0, error=InvalidGain))
        object.__setattr__(self, "disturbance_fraction",
                           number("disturbance_fraction", self.disturbance_fraction, low=0.0,
                                  error=InvalidGain))
        for name in ("bandwidth_scale", "boundary_scale"):
            object.__setattr__(self, name, number(name, getattr(self, name), low=0.0,
                                                  low_open=True, error=InvalidGain))

    def as_dict(self) -> dict:
        """{field: value} (JSON- and TOML-friendly floats)."""
        return {f.name: float(getattr(self, f.name)) for f in dataclasses.fields(self)}


DEFAULT_RULE = TuningRule()


class Tuning(NamedTuple):
    """What the rule gives for one arm (shapes (nv,) unless scalar).

    Attributes:
        omega_n: ωn [rad/s].
        zeta: ζ.
        inertia: M_ii(home) [kg·m²].
        tau_max: the known limits u_m [N·m].
        kp: M_ii ωn² [N·m/rad].
        kd: 2ζ M_ii ωn [N·m·s/rad].
        disturbance: D_i, bound on |M⁻¹ d|_i [rad/s²].
        eta: η, the reaching margin [rad/s²].
        rate: L_i = ωn D_i, bound on the disturbance's rate [rad/s³].
        delta_theta: Δθ_sat [rad].
        observer_ratio: ωo / ωc.
        boundary_scale: Φ / Φ_balance of the sliding modes.
    """

    omega_n: float
    zeta: float
    inertia: np.ndarray
    tau_max: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    disturbance: np.ndarray
    eta: float
    rate: np.ndarray
    delta_theta: float
    observer_ratio: float
    boundary_scale: float = 1.0


def known_limits(model) -> np.ndarray:
    """The model's effort limits u_m [N·m], shape (nv,) (what the laws clip their observers to).

    Raises:
        InvalidParameter: a limit is zero, negative or not finite.
    """
    limits = np.asarray(model.effort_limit, dtype=float).reshape(-1)
    if limits.size != model.nv or not np.all(np.isfinite(limits)) or np.any(limits <= 0):
        raise InvalidParameter(f"the baselines' tuning rule needs a finite effort limit on every "
                               f"joint, got {limits.tolist()}; load the arm with "
                               "effort_limit=... (--effort-limit N·m).")
    return limits


def tune(model, rule: TuningRule = DEFAULT_RULE) -> Tuning:
    """Apply the rule to ``model`` (the controller's nominal model) at its home pose.

    ωn = bandwidth_scale · minᵢ √(τmax,i / (Mii Δθsat)) [rad/s] (module docstring).
    """
    M = np.asarray(model.mass_matrix(np.asarray(model.home)), dtype=float)
    inertia = np.diag(M).copy()
    tau = known_limits(model)
    omega = float(np.sqrt(tau / (inertia * rule.delta_theta)).min()) * rule.bandwidth_scale
    disturbance = np.abs(np.linalg.inv(M)) @ (rule.disturbance_fraction * tau)
    return Tuning(omega_n=omega, zeta=rule.zeta, inertia=inertia, tau_max=tau,
                  kp=inertia * omega ** 2, kd=2.0 * rule.zeta * inertia * omega,
                  disturbance=disturbance, eta=omega ** 2 * rule.delta_theta,
                  rate=omega * disturbance, delta_theta=rule.delta_theta,
                  observer_ratio=rule.observer_ratio, boundary_scale=rule.boundary_scale)


def ftbceso_bandwidth(model, gains) -> float:
    """√(K10 · min_i K20,i / M_ii(home)) [rad/s]: FTBCESO's loop without the funnel term.

    The linearisation of the module docstring; for comparison with :attr:`Tuning.omega_n`.
    """
    inertia = np.diag(np.asarray(model.mass_matrix(np.asarray(model.home)), dtype=float))
    k10 = np.broadcast_to(np.asarray(gains.k10, dtype=float), inertia.shape)
    k20 = np.broadcast_to(np.asarray(gains.k20, dtype=float), inertia.shape)
    return float(np.sqrt(k10 * k20 / inertia).min())


__all__ = ["DEFAULT_RULE", "Tuning", "TuningRule", "ftbceso_bandwidth", "known_limits", "tune"]
