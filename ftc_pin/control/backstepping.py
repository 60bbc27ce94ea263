r"""BC (54), BCESO (55) and FTBCESO (45): one backstepping core on the transformed model.

The core (31)–(33), with e_z = z (24) and e2 = x2 − α1:

.. math::

    \alpha_1 &= H^{-1}\left(-K_{10} e_z - K_{11} e_z^{\beta} - \Psi\right) \qquad (32) \\
    u &= -H e_z - K_{20} e_2 - K_{21} e_2^{\beta} + C(x_1, x_2)\alpha_1 + G(x_1)
         + M\dot\alpha_1 - M \hat x_3 \qquad (45)

with ξ^β = |ξ|^β sign(ξ) (4). Switches give the paper's three laws:

============  ====================  =====================
law           fractional terms      −M x̂3 (ESO)
============  ====================  =====================
BC (54)       no (K11 = K21 = 0)    no
BCESO (55)    no                    yes
FTBCESO (45)  yes                   yes
============  ====================  =====================

**α̇1.** Since Ψ = −H(ẋd + (μ̇/μ)e1), α1 = ẋd + (μ̇/μ) e1 − H⁻¹ φ(z) with
φ(z) = K10 z + K11 z^β: a function of (e1, t) only, so α̇1 is computed
analytically along the measured velocity (ė1 = x2 − ẋd). The analytic
derivative of z^β contains |z|^(β−1), unbounded at z = 0 (docs/design.md §2). In
α1 the fractional power of z is therefore replaced by the smooth
:math:`\mathrm{sig}_\epsilon(z) = z (z^2 + \epsilon^2)^{(\beta-1)/2}`, equal
to |z|^β sign z up to a relative error O(ε²/z²) and with a bounded derivative
(≤ ε^(β−1)); α̇1 is the *exact* derivative of the α1 used, so the closed-loop
identity (35) holds (up to the smoothing band) and the tests check α̇1
against finite differences everywhere, including through z = 0. The e2^β term
of (45) needs no derivative and uses the exact power.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ftc_pin._numba import njit
from ftc_pin._validation import broadcast, number, per_joint, positive_scalar
from ftc_pin.control.funnel import Funnel
from ftc_pin.control.gains import GainSet
from ftc_pin.control.implicit_fractional import implicit_fractional_terms
from ftc_pin.control.observer import ObserverGains
from ftc_pin.control.port import LAW_U, LAW_Z, ControlInput, Controller, register_kernel
from ftc_pin.control.recovery import DEFAULT_RECOVERY, Recovery
from ftc_pin.control.reference import ReferenceSample
from ftc_pin.control.registry import register_controller
from ftc_pin.control.tuning_space import GainSetSpace
from ftc_pin.exceptions import InvalidGain, InvalidParameter, InvalidType

logger = logging.getLogger(__name__)

#: the paper's three laws, its own ablations (Table 3): BC (54), BCESO (55), FTBCESO (45)
PAPER_CONTROLLERS = ("bc", "bceso", "ftbceso")


@dataclass(frozen=True)
class BacksteppingGains:
    """Gains of the backstepping core (31)–(33); per-joint arrays or scalars.

    Attributes:
        k10: K10 > 0, virtual-control gain on e_z [1/s].
        k20: K20 > 0, gain on e2 [N·m·s/rad].
        k11: K11 >= 0, fractional gain on e_z (0 for BC/BCESO).
        k21: K21 >= 0, fractional gain on e2 (0 for BC/BCESO).
        beta: β2 in (0, 1), the fractional power.
        smoothing: ε > 0 of sig_ε in α1 (see module docstring).
        z_weight: Λ > 0 of the cross term −Λ H e_z in u; 1 is the paper's law.
            It weights V1 = ½ e_zᵀ Λ e_z in the Lyapunov function (40), so the
            cross terms of (42) still cancel; :mod:`ftc_pin.presets.arms` sets
            Λ_i = M_ii(home) / (1 kg·m²) so that light wrist joints are not
            driven by the unscaled H e_z.
    """

    k10: np.ndarray | float = 10.0
    k20: np.ndarray | float = 10.0
    k11: np.ndarray | float = 0.0
    k21: np.ndarray | float = 0.0
    beta: float = 0.5
    smoothing: float = 1e-3
    z_weight: np.ndarray | float = 1.0

    def __post_init__(self):
        for name in ("k10", "k20", "z_weight"):
            object.__setattr__(self, name, per_joint(name, getattr(self, name), positive=True))
        for name in ("k11", "k21"):
            object.__setattr__(self, name, per_joint(name, getattr(self, name),
                                                     nonnegative=True))
        beta = number("beta", self.beta, error=InvalidGain)
        if not (0.0 < beta < 1.0):
            raise InvalidGain(f"beta must be in (0, 1) (32), got {self.beta!r}.")
        object.__setattr__(self, "beta", beta)
        object.__setattr__(self, "smoothing", positive_scalar("smoothing", self.smoothing,
                                                              error=InvalidGain))

    @property
    def fractional(self) -> bool:
        """True when any fractional gain is non-zero."""
        return bool(np.any(self.k11 > 0) or np.any(self.k21 > 0))


class ControlSample(NamedTuple):
    """What the control law computed at one step (all shape (nv,)).

    Attributes:
        u: commanded torque [N·m].
        e1: tracking error q ⊖ q_d [rad].
        z: transformed error e_z (24).
        H: diagonal of H (29).
        alpha1: virtual control α1 (32) [rad/s].
        alpha1_dot: α̇1 [rad/s²].
        e2: x2 − α1 (31) [rad/s].
        inside: bool per joint, e1 inside the funnel (20).
    """

    u: np.ndarray
    e1: np.ndarray
    z: np.ndarray
    H: np.ndarray
    alpha1: np.ndarray
    alpha1_dot: np.ndarray
    e2: np.ndarray
    inside: np.ndarray


class BacksteppingParams(NamedTuple):
    """The backstepping law's packed parameters, read by name by :func:`backstepping_terms`.

    Attributes:
        s1, s2: σ1, σ2 of the funnel (20), shape (nv,).
        k10, k20, k11, k21: the gains of (32), (45), shape (nv,).
        z_weight: Λ of the cross term −Λ H e_z, shape (nv,).
        exit_margin: the funnel exit rule's margin (fraction of the width).
        beta: β of ξ^β (4).
        eps: ε of sig_ε.
        fractional: the finite-time terms are on (FTBCESO).
        eso_compensation: −M x̂3 is in u (BCESO, FTBCESO).
        consistent_exit: α̇1 along the clipped error's rate outside the funnel
            (:class:`~ftc_pin.control.recovery.Recovery`).
        damping: λd of the damping injection −λd M e2 [rad/s] (0: off).
        implicit_fractional: K21 e2^β discretised implicitly over the control period
            (:func:`~ftc_pin.control.implicit_fractional.implicit_fractional_terms`;
            :class:`~ftc_pin.control.recovery.Recovery`).
    """

    s1: np.ndarray
    s2: np.ndarray
    k10: np.ndarray
    k20: np.ndarray
    k11: np.ndarray
    k21: np.ndarray
    z_weight: np.ndarray
    exit_margin: float
    beta: float
    eps: float
    fractional: bool
    eso_compensation: bool
    consistent_exit: bool
    damping: float
    implicit_fractional: bool


class BacksteppingController(Controller):
    """The backstepping core shared by BC, BCESO and FTBCESO.

    Args:
        model: the controller's nominal model (RobotModel or TwoLinkPointMass).
        gains: :class:`BacksteppingGains`.
        funnel: :class:`~ftc_pin.control.funnel.Funnel`.
        observer_gains: ESO gains. The ESO always runs (for BC as a monitor,
            so every run records x̂); its estimate enters u only when
            ``eso_compensation`` is True.
        eso_compensation: include −M x̂3 (BCESO, FTBCESO).
        name: label, e.g. "ftbceso".
        recovery: the fault-recovery mechanisms (:class:`~ftc_pin.control.recovery.Recovery`;
            default all on; ``Recovery.strict()`` is the paper's literal law).
    """

    def __init__(self, model, gains: BacksteppingGains, funnel: Funnel, *,
                 observer_gains: ObserverGains | None = None, eso_compensation: bool = True,
                 name: str = "backstepping", recovery: Recovery | None = None):
        nv = model.nv
        s1, s2 = funnel.sigmas(nv)
        self.gains = gains
        self.eso_compensation = bool(eso_compensation)
        self._fractional = gains.fractional
        recovery = DEFAULT_RECOVERY if recovery is None else recovery
        if not isinstance(recovery, Recovery):
            raise InvalidType(f"recovery must be a Recovery, got {type(recovery).__name__}.")
        params = BacksteppingParams(
            s1=s1, s2=s2, k10=broadcast("k10", gains.k10, nv), k20=broadcast("k20", gains.k20, nv),
            k11=broadcast("k11", gains.k11, nv), k21=broadcast("k21", gains.k21, nv),
            z_weight=broadcast("z_weight", gains.z_weight, nv),
            exit_margin=float(funnel.exit_margin), beta=float(gains.beta),
            eps=float(gains.smoothing), fractional=bool(self._fractional),
            eso_compensation=self.eso_compensation,
            consistent_exit=bool(recovery.consistent_exit), damping=float(recovery.damping),
            implicit_fractional=bool(recovery.implicit_fractional))
        super().__init__(model, name=name, params=params, funnel=funnel,
                         observer_gains=observer_gains or ObserverGains(), recovery=recovery)

    @property
    def fractional(self) -> bool:
        """True for the finite-time law (non-zero K11 or K21)."""
        return self._fractional

    def control(self, t: float, q: np.ndarray, v: np.ndarray, reference_position: np.ndarray,
                reference: ReferenceSample, x3_hat: np.ndarray, terms=None,
                mu_terms: np.ndarray | None = None, dt: float = 0.0) -> ControlSample:
        """Evaluate (31)–(33)/(45) at one time, with every intermediate term.

        Args:
            t: time [s].
            q: measured configuration, shape (nq,).
            v: measured velocity x2, shape (nv,) [rad/s].
            reference_position: q_d(t), shape (nq,).
            reference: ẋd, ẍd (and δ) at t.
            x3_hat: ESO estimate x̂3, shape (nv,) [rad/s²].
            terms: precomputed DynamicsTerms of the controller model at (q, v), or None.
            mu_terms: μ, μ̇, μ̈ per joint of the run-time funnel, shape (3, nv)
                (:func:`~ftc_pin.control.funnel.funnel_mu`); None: the nominal funnel (21) at t.
            dt: the control period [s] the command is held over, for the implicit fractional
                term (``Recovery.implicit_fractional``); 0: the explicit term of (45).
        """
        m = self.model
        if terms is None:
            terms = m.fast_dynamics_terms(q, v)
        e1 = self.tracking_error(q, reference_position)
        if mu_terms is None:
            mu_terms = np.repeat(np.array(self.funnel.mu_derivatives(t))[:, None], m.nv, axis=1)
        s1, s2 = self.law_params.s1, self.law_params.s2
        x = ControlInput(float(t), float(dt), 0, q, v, e1, reference_position, reference.velocity,
                         reference.acceleration, terms.mass_matrix, terms.coriolis_matrix,
                         terms.gravity, x3_hat, mu_terms, s1, s2, np.zeros(m.nv))
        u, z, H, alpha1, alpha1_dot, e2, inside = backstepping_terms(x, self.law_params)
        return ControlSample(u, e1, z, H, alpha1, alpha1_dot, e2, inside)


@njit(cache=True)
def backstepping_terms(x, p):
    """The backstepping core, joint by joint (all joint-wise terms are diagonal).

    Implements (24), (29), (32) with Ψ expanded, the analytic α̇1 (module
    docstring), (31) and (33)/(45)/(54)/(55). Outside the funnel the error is
    clipped to its interior first (the exit rule of :mod:`ftc_pin.control.funnel`);
    with the consistent exit rule (:class:`~ftc_pin.control.recovery.Recovery`)
    α̇1 is then the derivative of the α1 of the clipped error, whose rate is
    ė_c = (μ̇/μ) e_c (the clip point is a fixed fraction of the moving width).

    Args:
        x: the step's :class:`~ftc_pin.control.port.ControlInput` (its e, v, v_ref, a_ref,
            x3_hat, M, C, G, the run-time funnel's μ, μ̇, μ̈ (:func:`~ftc_pin.control.funnel.
            funnel_mu`) and dt, the implicit fractional term's step).
        p: :class:`BacksteppingParams`.

    Returns:
        (u, z, H, α1, α̇1, e2, inside).
    """
    e1, v, xd_dot, xd_ddot, x3_hat = x.e, x.v, x.v_ref, x.a_ref, x.x3_hat
    M, C, G, mu_terms, dt = x.M, x.C, x.G, x.mu, x.dt
    s1, s2 = p.s1, p.s2
    k10, k20, k11, k21, z_weight = p.k10, p.k20, p.k11, p.k21, p.z_weight
    exit_margin, beta, eps = p.exit_margin, p.beta, p.eps
    fractional = p.fractional
    eso_compensation = p.eso_compensation
    consistent_exit = p.consistent_exit
    damping = p.damping
    n = e1.shape[0]
    implicit = fractional and p.implicit_fractional and dt > 0.0
    z = np.empty(n)
    H = np.empty(n)
    alpha1 = np.empty(n)
    accel = np.empty(n)
    e2 = np.empty(n)
    feedback = np.empty(n)
    alpha1_dot = np.empty(n)
    inside = np.empty(n, dtype=np.bool_)
    for i in range(n):
        mu, mu_dot, mu_ddot = mu_terms[0, i], mu_terms[1, i], mu_terms[2, i]
        r = mu_dot / mu
        r_dot = (mu_ddot * mu - mu_dot * mu_dot) / (mu * mu)
        lo = -s1[i] * mu
        hi = s2[i] * mu
        inside[i] = lo < e1[i] < hi
        e = e1[i]
        if not inside[i]:  # exit rule
            width = (s1[i] + s2[i]) * mu
            e = min(max(e, lo + exit_margin * width), hi - exit_margin * width)
        a = e + s1[i] * mu
        b = s2[i] * mu - e
        ssum = s1[i] + s2[i]
        z[i] = 0.5 * np.log(a / b)                                   # (24)
        H[i] = 0.5 * ssum * mu / (a * b)                             # (29)
        h_inv = 2.0 * a * b / (ssum * mu)
        e_dot = v[i] - xd_dot[i]
        if consistent_exit and not inside[i]:
            e_dot = r * e        # the clipped error moves with the bound: z is constant
        z_dot = H[i] * (e_dot - r * e)                               # = H x2 + Ψ (28)
        phi = k10[i] * z[i]                                          # φ = K10 z + K11 sig_ε(z)
        phi_dot = k10[i] * z_dot
        if fractional:
            s = z[i] * z[i] + eps * eps
            p = s ** (0.5 * (beta - 1.0))
            phi += k11[i] * z[i] * p
            phi_dot += k11[i] * p * (beta * z[i] * z[i] + eps * eps) / s * z_dot
        alpha1[i] = xd_dot[i] + r * e - h_inv * phi                  # (32)
        a_dot = e_dot + s1[i] * mu_dot
        b_dot = s2[i] * mu_dot - e_dot
        h_inv_dot = (2.0 / ssum) * ((a_dot * b + a * b_dot) / mu - a * b * mu_dot / (mu * mu))
        alpha1_dot[i] = (xd_ddot[i] + r_dot * e + r * e_dot - h_inv_dot * phi
                         - h_inv * phi_dot)
        e2[i] = v[i] - alpha1[i]                                     # (31)
        feedback[i] = -z_weight[i] * H[i] * z[i] - k20[i] * e2[i]
        if fractional and not implicit:
            feedback[i] -= k21[i] * abs(e2[i]) ** beta * np.sign(e2[i])
        accel[i] = alpha1_dot[i] - x3_hat[i] if eso_compensation else alpha1_dot[i]
    if implicit:                # the coupled implicit step needs every joint's e2
        frac = implicit_fractional_terms(e2, M, k21, beta, dt)
        for i in range(n):
            feedback[i] -= k21[i] * frac[i]
    u = np.empty(n)                                                  # (33)/(45)/(54)/(55)
    for i in range(n):
        c_alpha = 0.0
        m_accel = 0.0
        for j in range(n):      # plain loops: BLAS calls cost more than nv² flops here
            c_alpha += C[i, j] * alpha1[j]
            m_accel += M[i, j] * accel[j]
        if damping > 0.0:
            for j in range(n):      # damping injection − λd M e2 (Recovery.damping)
                m_accel -= damping * M[i, j] * e2[j]
        u[i] = feedback[i] + G[i] + c_alpha + m_accel
    return u, z, H, alpha1, alpha1_dot, e2, inside


@njit(cache=True)
def backstepping_law(x, p, memory, out):
    """BC / BCESO / FTBCESO, a law of :mod:`ftc_pin.control.port` (``law(x, p, memory, out)``).

    Writes u (33)/(45)/(54)/(55) to out[0] and e_z (24) to out[1]; no memory of its own (the
    ESO is integrated with the plant by the simulator).
    """
    u, z, _, _, _, _, _ = backstepping_terms(x, p)
    out[LAW_U] = u
    out[LAW_Z] = z


register_kernel(BacksteppingParams, backstepping_law)


def backstepping_gains(gains: GainSet, kind: str) -> BacksteppingGains:
    """The :class:`BacksteppingGains` of "bc", "bceso" or "ftbceso" in a GainSet (Remark 7)."""
    if kind not in PAPER_CONTROLLERS:
        raise InvalidParameter(f"'{kind}' is not one of the paper's laws "
                               f"({', '.join(PAPER_CONTROLLERS)}).")
    fractional = kind == "ftbceso"
    return BacksteppingGains(gains.k10, gains.k20, gains.k11 if fractional else 0.0,
                             gains.k21 if fractional else 0.0, gains.beta, gains.smoothing,
                             gains.z_weight)


def _builder(kind: str):
    def build(model, gains: GainSet, recovery: Recovery | None):
        """Build the paper's law from the GainSet (Remark 7)."""
        gains.check_joints(model.nv)
        bg = backstepping_gains(gains, kind)
        return BacksteppingController(model, bg, gains.funnel,
                                      observer_gains=ObserverGains(gains.eso_bandwidth),
                                      eso_compensation=(kind != "bc"), name=kind,
                                      recovery=recovery)
    return build


_PAPER = "Finite-Time Fault-Tolerant Control for a Robotic Manipulator With Output Constraint " \
         "and Uncertainties, IEEE Access 9 (2021)"
register_controller("bc", _builder("bc"), family="paper", reference=_PAPER + ", (54)",
                    summary="backstepping on the funnel-transformed model, no ESO (54)",
                    tuning_space=GainSetSpace("bc"))
register_controller("bceso", _builder("bceso"), family="paper", reference=_PAPER + ", (55)",
                    summary="BC plus ESO compensation -M x3 (55)",
                    tuning_space=GainSetSpace("bceso"))
register_controller("ftbceso", _builder("ftbceso"), family="paper", reference=_PAPER + ", (45)",
                    summary="BCESO plus the finite-time fractional terms (45)",
                    tuning_space=GainSetSpace("ftbceso"))
