r"""Computed torque and PD + gravity with integral action and anti-windup (issue 35, item 3).

What a practitioner adds to ``ctc`` and ``pdg`` against a gravity or friction mismatch and a
bias fault: an integral of the tracking error, with anti-windup.

**ctc_pid** (Siciliano et al., *Robotics*, Springer 2009, §8.5.2, inverse dynamics control with
a PID outer loop; Spong, Hutchinson & Vidyasagar 2006, ch. 8):

.. math::

    \tau = M(q)\,\big(\ddot q_d - K_d \dot e - K_p e - K_i z\big) + C(q, \dot q)\,\dot q + G(q),
    \qquad z = \int e\,dt,

so that with model = plant each joint obeys the third-order loop
e⃛ + Kd ë + Kp ė + Ki e = 0, and a constant matched disturbance δ leaves no steady error
(the PD form leaves e = δ/Kp).

**pdg_pid** (PID regulation of a robot: R. Kelly, "A tuning procedure for stable PID control
of robot manipulators", Robotica 13(2), 1995 — locally, not globally, stable, unlike PD + G):

.. math::

    \tau = G(q) - K_p e - K_d \dot e - K_i z.

**Gains** (docs/baselines.md, "ctc_pid, pdg_pid"): from the one bandwidth ωn of the rule,
each joint's characteristic polynomial (per unit inertia for ``pdg_pid``, whose loop linearised
at the diagonal inertia is M_ii ë + kd ė + kp e + ki z = δ) is placed at

.. math::

    (s + \omega_n)(s^2 + 2\zeta\omega_n s + \omega_n^2)
    = s^3 + (1+2\zeta)\,\omega_n s^2 + (1+2\zeta)\,\omega_n^2 s + \omega_n^3,
    \qquad K_d = (1+2\zeta)\,\omega_n, \quad K_p = (1+2\zeta)\,\omega_n^2, \quad
    K_i = \omega_n^3,

with the rule's ζ = 1: the **triple real pole at −ωn** (critically damped, no overshoot of the
linear loop), Kp = 3ωn² [1/s²], Kd = 3ωn [1/s], Ki = ωn³ [1/s³] — the pole placement of the
PID outer loop of inverse dynamics control (Siciliano et al. 2009, §8.5.2; Spong, Hutchinson &
Vidyasagar 2006, §8.3, the outer loop's gains from the desired closed-loop poles). ζ is what
``ftc-pin tune`` moves besides ωn (the complex pair's damping; the real pole stays at −ωn).
``pdg_pid``: kp = 3 M_ii ωn² [N·m/rad], kd = 3 M_ii ωn [N·m·s/rad], ki = M_ii ωn³
[N·m/(rad·s)]. (The Kp is three times the PD rule's ωn²: the full effort at Δθ_sat/3. The
issue's ki = ωn³/3 on the PD rule's Kp = ωn², Kd = 2ωn is Hurwitz too, with a complex pair
of damping ≈ 0.55.)

**Anti-windup: conditional integration** (K. J. Åström and T. Hägglund, *Advanced PID
Control*, ISA 2006, §3.5 "Integrator windup"; also Åström & Murray, *Feedback Systems*, 2008,
§10.4): the integral of joint i is frozen at a step whose command u_i (the law's own output,
before the command stage) is beyond the known limit u_m,i *and* whose error would drive it
further: z_i adds −Ki,i z_i·(M_ii or 1) to u_i, so integrating e_i deepens the saturation when
u_i e_i < 0. An integral that would take the command out of saturation keeps running.
The limits are the model's effort limits u_m (its URDF's: what the default scenarios'
command stage clips to, ``Saturation()``; a scenario with other limits leaves the
anti-windup at the model's, as LADRC's ESO clip).

**Discretisation**: the law's state row 0 is z_k = h Σ_{j<k} e_j over the unfrozen steps
(forward Euler, h = dt): u_k uses z_k, then z_{k+1} = z_k + h e_k unless frozen. out[1] = e.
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
from ftc_pin.control.baselines.tuning_rule import known_limits, tune
from ftc_pin.control.port import register_kernel
from ftc_pin.control.registry import register_controller
from ftc_pin.control.tuning_space import RuleSpace, decade


def pid_rule(omega_n: float, zeta: float) -> tuple[float, float, float]:
    """(Kp [1/s²], Kd [1/s], Ki [1/s³]) per unit inertia: poles at (s + ωn)(s² + 2ζωn s + ωn²).

    Kp = (1+2ζ)ωn², Kd = (1+2ζ)ωn, Ki = ωn³ (module docstring); ζ = 1: a triple pole at −ωn.
    """
    c = 1.0 + 2.0 * zeta
    return c * omega_n ** 2, c * omega_n, omega_n ** 3


@dataclass(frozen=True)
class PIDGains:
    """Attributes (scalars or per joint).

    Attributes:
        kp: Kp > 0 (ctc_pid [1/s²]; pdg_pid [N·m/rad]).
        kd: Kd > 0 (ctc_pid [1/s]; pdg_pid [N·m·s/rad]).
        ki: Ki ≥ 0 (ctc_pid [1/s³]; pdg_pid [N·m/(rad·s)]).
        limits: u_m > 0, the known effort limits the anti-windup compares the command with [N·m].
        anti_windup: freeze the integral while saturated (conditional integration); False
            only to show what windup does.
    """

    kp: np.ndarray | float
    kd: np.ndarray | float
    ki: np.ndarray | float
    limits: np.ndarray | float
    anti_windup: bool = True

    def pack(self, nv: int, computed_torque: bool = True):
        """The kernel's parameters for nv joints (InvalidGain on a bad gain)."""
        cls = CTCPIDParams if computed_torque else PDGPIDParams
        return cls(kp=joint_gain("kp", self.kp, nv), kd=joint_gain("kd", self.kd, nv),
                   ki=joint_gain("ki", self.ki, nv, positive=False),
                   limits=joint_gain("limits", self.limits, nv),
                   anti_windup=bool(self.anti_windup))


class CTCPIDParams(NamedTuple):
    """Packed (ctc_pid): kp [1/s²], kd [1/s], ki [1/s³], u_m [N·m] (nv,); anti_windup."""

    kp: np.ndarray
    kd: np.ndarray
    ki: np.ndarray
    limits: np.ndarray
    anti_windup: bool


class PDGPIDParams(NamedTuple):
    """Packed (pdg_pid): kp, kd, ki, u_m (nv,); anti_windup."""

    kp: np.ndarray
    kd: np.ndarray
    ki: np.ndarray
    limits: np.ndarray
    anti_windup: bool


@njit(cache=True)
def integrate(state, i, e, u, limit, dt, anti_windup):
    """z_i += dt·e unless the command u is beyond ±limit and e drives it further (u·e < 0)."""
    if anti_windup and (u > limit or u < -limit) and u * e < 0.0:
        return
    state[0, i] += dt * e


@njit(cache=True)
def ctc_pid_law(x, p, memory, out):
    """τ = M(q̈d − Kd ė − Kp e − Ki z) + C q̇ + G, then z's update (module docstring)."""
    n = x.e.shape[0]
    a = np.empty(n)
    for i in range(n):
        a[i] = (x.a_ref[i] - p.kd[i] * (x.v[i] - x.v_ref[i]) - p.kp[i] * x.e[i]
                - p.ki[i] * memory[0, i])
    inverse_dynamics(x.M, x.C, x.G, x.v, a, out[0])
    for i in range(n):
        integrate(memory, i, x.e[i], out[0, i], p.limits[i], x.dt, p.anti_windup)


@njit(cache=True)
def pdg_pid_law(x, p, memory, out):
    """τ = G − Kp e − Kd ė − Ki z, then z's update (module docstring)."""
    for i in range(x.e.shape[0]):
        out[0, i] = (x.G[i] - p.kp[i] * x.e[i] - p.kd[i] * (x.v[i] - x.v_ref[i])
                     - p.ki[i] * memory[0, i])
        integrate(memory, i, x.e[i], out[0, i], p.limits[i], x.dt, p.anti_windup)


register_kernel(CTCPIDParams, ctc_pid_law)
register_kernel(PDGPIDParams, pdg_pid_law)


def ctc_pid_gains(model, rule) -> PIDGains:
    """Kp = (1+2ζ)ωn², Kd = (1+2ζ)ωn, Ki = ωn³ of ``rule``; limits u_m (module docstring)."""
    return _ctc_pid(model, tune(model, rule))


def pdg_pid_gains(model, rule) -> PIDGains:
    """kp, kd, ki = M_ii × (the ctc_pid rule's gains) (module docstring)."""
    return _pdg_pid(model, tune(model, rule))


def _ctc_pid(model, r) -> PIDGains:
    """The ctc_pid gains of a tuned rule ``r`` (:func:`~ftc_pin.control.baselines.tuning_rule.tune`)."""
    kp, kd, ki = pid_rule(r.omega_n, r.zeta)
    return PIDGains(kp, kd, ki, known_limits(model))


def _pdg_pid(model, r) -> PIDGains:
    """The pdg_pid gains of a tuned rule ``r``: the ctc_pid ones scaled by M_ii."""
    kp, kd, ki = pid_rule(r.omega_n, r.zeta)
    return PIDGains(r.inertia * kp, r.inertia * kd, r.inertia * ki, known_limits(model))


def build_ctc_pid(model, gains, recovery):
    """CTC with a PID outer loop and conditional integration (the GainSet's rule for "ctc_pid")."""
    rule = tune(model, gains.rule_for("ctc_pid"))
    params = _ctc_pid(model, rule).pack(model.nv)
    return baseline_controller(model, gains, recovery, name="ctc_pid", params=params,
                               settings={"omega_n": rule.omega_n, **as_list(params)})


def build_pdg_pid(model, gains, recovery):
    """PD + G with integral action and conditional integration (the rule for "pdg_pid")."""
    rule = tune(model, gains.rule_for("pdg_pid"))
    params = _pdg_pid(model, rule).pack(model.nv, computed_torque=False)
    return baseline_controller(model, gains, recovery, name="pdg_pid", params=params,
                               settings={"omega_n": rule.omega_n, **as_list(params)})


#: what ``ftc-pin tune`` moves: ωn's multiplier and ζ (the complex pair's damping), a decade
#: either way of the rule, as for ctc and pdg
CTC_PID_SPACE = RuleSpace("ctc_pid", (decade("bandwidth_scale"), decade("zeta")))
PDG_PID_SPACE = RuleSpace("pdg_pid", (decade("bandwidth_scale"), decade("zeta")))

register_controller("ctc_pid", build_ctc_pid,
                    summary="computed torque with a PID outer loop and anti-windup",
                    tuning_space=CTC_PID_SPACE,
                    reference="Siciliano et al., Robotics, Springer 2009, §8.5.2; Åström & "
                              "Hägglund, Advanced PID Control, ISA 2006, §3.5 (anti-windup)")
register_controller("pdg_pid", build_pdg_pid,
                    summary="PD + gravity with integral action and anti-windup",
                    tuning_space=PDG_PID_SPACE,
                    reference="Kelly, Robotica 13(2), 1995 (PID regulation of robots); Åström "
                              "& Hägglund, Advanced PID Control, ISA 2006, §3.5 (anti-windup)")
