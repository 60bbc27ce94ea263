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
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ftc_pin._numba import njit
from ftc_pin._validation import broadcast, number, per_joint, positive_scalar
from ftc_pin.control.funnel import Funnel
from ftc_pin.control.observer import ExtendedStateObserver, ObserverGains
from ftc_pin.control.recovery import DEFAULT_RECOVERY, Recovery
from ftc_pin.control.reference import ReferenceSample
from ftc_pin.exceptions import InvalidGain, InvalidParameter, InvalidType

logger = logging.getLogger(__name__)

CONTROLLER_KINDS = ("bc", "bceso", "ftbceso")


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
            cross terms of (42) still cancel; :mod:`ftc_pin.arms` sets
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


class BacksteppingController:
    """The backstepping core shared by BC, BCESO and FTBCESO.

    Args:
        model: the controller's nominal model (RobotModel or TwoLinkPointMass).
        gains: :class:`BacksteppingGains`.
        funnel: :class:`~ftc_pin.funnel.Funnel`.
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
        recovery = DEFAULT_RECOVERY if recovery is None else recovery
        if not isinstance(recovery, Recovery):
            raise InvalidParameter(f"recovery must be a Recovery, got {type(recovery).__name__}.")
        self.recovery = recovery
        self.model = model
        self.gains = gains
        self.funnel = funnel
        self.name = name
        self.eso_compensation = bool(eso_compensation)
        self.observer = ExtendedStateObserver(model, observer_gains or ObserverGains())
        nv = model.nv
        self._k10 = broadcast("k10", gains.k10, nv)
        self._k20 = broadcast("k20", gains.k20, nv)
        self._k11 = broadcast("k11", gains.k11, nv)
        self._k21 = broadcast("k21", gains.k21, nv)
        self._z_weight = broadcast("z_weight", gains.z_weight, nv)
        self._s1, self._s2 = funnel.sigmas(nv)
        self._fractional = gains.fractional
        # Per-joint constants of the law, one row each (one argument for the compiled law).
        self._joint_params = np.array([self._s1, self._s2, self._k10, self._k20, self._k11,
                                       self._k21, self._z_weight])
        self._constants = np.array([funnel.exit_margin, gains.beta, gains.smoothing,
                                    float(self._fractional), float(self.eso_compensation),
                                    float(recovery.consistent_exit),
                                    recovery.damping])
        self.funnel_params = funnel.kernel_params(recovery.funnel_reset, recovery.reset_margin)

    @property
    def fractional(self) -> bool:
        """True for the finite-time law (non-zero K11 or K21)."""
        return self._fractional

    def tracking_error(self, q: np.ndarray, reference_position: np.ndarray) -> np.ndarray:
        """e1 = x1 ⊖ x1d (20), shape (nv,) [rad] (``difference`` for continuous joints)."""
        m = self.model
        return q - reference_position if m.is_euclidean else m.difference(reference_position, q)

    @property
    def law_params(self) -> tuple[np.ndarray, np.ndarray]:
        """(joint_params (7, nv), constants (7,)): the law's packed parameters (:func:`backstepping_law`)."""
        return self._joint_params, self._constants

    def control(self, t: float, q: np.ndarray, v: np.ndarray, reference_position: np.ndarray,
                reference: ReferenceSample, x3_hat: np.ndarray, terms=None,
                mu_terms: np.ndarray | None = None) -> ControlSample:
        """Evaluate (31)–(33)/(45) at one time.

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
        """
        m = self.model
        if terms is None:
            terms = m._dynamics_terms(q, v)
        e1 = self.tracking_error(q, reference_position)
        if mu_terms is None:
            mu_terms = np.repeat(np.array(self.funnel.mu_derivatives(t))[:, None], m.nv, axis=1)
        u, z, H, alpha1, alpha1_dot, e2, inside = backstepping_law(
            e1, v, reference.velocity, reference.acceleration, x3_hat,
            terms.mass_matrix, terms.coriolis_matrix, terms.gravity,
            mu_terms, self._joint_params, self._constants)
        return ControlSample(u, e1, z, H, alpha1, alpha1_dot, e2, inside)


@njit(cache=True)
def backstepping_law(e1, v, xd_dot, xd_ddot, x3_hat, M, C, G, mu_terms, joint_params,
                     constants):
    """The backstepping core, joint by joint (all joint-wise terms are diagonal).

    Implements (24), (29), (32) with Ψ expanded, the analytic α̇1 (module
    docstring), (31) and (33)/(45)/(54)/(55). Outside the funnel the error is
    clipped to its interior first (the exit rule of :mod:`ftc_pin.control.funnel`);
    with the consistent exit rule (:class:`~ftc_pin.control.recovery.Recovery`)
    α̇1 is then the derivative of the α1 of the clipped error, whose rate is
    ė_c = (μ̇/μ) e_c (the clip point is a fixed fraction of the moving width).

    Args:
        e1: tracking error x1 ⊖ xd, shape (nv,) [rad].
        v: joint velocity x2, shape (nv,) [rad/s].
        xd_dot: reference velocity ẋd, shape (nv,) [rad/s].
        xd_ddot: reference acceleration ẍd, shape (nv,) [rad/s²].
        x3_hat: the ESO's x̂3, shape (nv,) [rad/s²].
        M: mass matrix, shape (nv, nv).
        C: Coriolis matrix, shape (nv, nv).
        G: gravity torque, shape (nv,) [N·m].
        mu_terms: rows μ, μ̇, μ̈ per joint at t, shape (3, nv) (the run-time funnel,
            :func:`~ftc_pin.control.funnel.funnel_mu`).
        joint_params: rows σ1, σ2, K10, K20, K11, K21, Λ, shape (7, nv).
        constants: [exit margin, β, ε, fractional (0/1), ESO compensation (0/1),
            consistent exit rule (0/1), damping λd [rad/s] (0: off;
            :class:`~ftc_pin.control.recovery.Recovery`)].

    Returns:
        (u, z, H, α1, α̇1, e2, inside).
    """
    s1, s2 = joint_params[0], joint_params[1]
    k10, k20, k11, k21, z_weight = (joint_params[2], joint_params[3], joint_params[4],
                                    joint_params[5], joint_params[6])
    exit_margin, beta, eps = constants[0], constants[1], constants[2]
    fractional = constants[3] > 0.5
    eso_compensation = constants[4] > 0.5
    consistent_exit = constants[5] > 0.5
    damping = constants[6]
    n = e1.shape[0]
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
        if fractional:
            feedback[i] -= k21[i] * abs(e2[i]) ** beta * np.sign(e2[i])
        accel[i] = alpha1_dot[i] - x3_hat[i] if eso_compensation else alpha1_dot[i]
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
def command(u_law, limits, saturate, u, over):
    """The torque the controller sends: sat(u_law) with the known limits (13), or u_law.

    Args:
        u_law: the law's output (33)/(45), shape (nv,) [N·m].
        limits: the actuators' known limits u_m, shape (nv,) [N·m].
        saturate: True with :attr:`Recovery.saturate_command` (anti-windup), else u = u_law.
        u: output, shape (nv,): the command, which also drives the ESO (19).
        over: output, shape (nv,) bool: |u_law| > u_m (the law asked for more than the joint
            can give).
    """
    for i in range(u_law.shape[0]):
        x = u_law[i]
        over[i] = x > limits[i] or x < -limits[i]
        if saturate and over[i]:
            x = min(max(x, -limits[i]), limits[i])
        u[i] = x


@dataclass(frozen=True)
class GainSet:
    """One set of gains for all three controllers, respecting Remark 7.

    BC (54) uses (k10, k20); BCESO (55) inherits them and adds the ESO;
    FTBCESO (45) keeps BCESO's and adds (k11, k21, beta). The funnel is
    shared. Build the controllers with :meth:`controller`.

    Attributes:
        k10, k20: BC gains (per joint or scalar).
        k11, k21, beta: FTBCESO's fractional terms.
        eso_bandwidth: ω of the ESO [rad/s].
        funnel: the performance funnel.
        smoothing: ε of sig_ε.
        z_weight: Λ of the cross term (1 = the paper's law; see BacksteppingGains).
    """

    k10: np.ndarray | float = 10.0
    k20: np.ndarray | float = 10.0
    k11: np.ndarray | float = 2.0
    k21: np.ndarray | float = 2.0
    beta: float = 0.5
    eso_bandwidth: np.ndarray | float = 50.0
    funnel: Funnel = field(default_factory=Funnel)
    smoothing: float = 1e-3
    z_weight: np.ndarray | float = 1.0

    def __post_init__(self):
        # Validate eagerly so a bad gain fails where it is written.
        if not isinstance(self.funnel, Funnel):
            raise InvalidType(f"funnel must be a Funnel, got {type(self.funnel).__name__}.")
        self.gains("ftbceso")
        ObserverGains(self.eso_bandwidth)
        if not isinstance(self.funnel, Funnel):
            raise InvalidParameter(f"funnel must be a Funnel, got {type(self.funnel).__name__}.")

    def gains(self, kind: str) -> BacksteppingGains:
        """The BacksteppingGains of "bc", "bceso" or "ftbceso"."""
        kind = _check_kind(kind)
        if kind == "ftbceso":
            return BacksteppingGains(self.k10, self.k20, self.k11, self.k21, self.beta,
                                     self.smoothing, self.z_weight)
        return BacksteppingGains(self.k10, self.k20, 0.0, 0.0, self.beta, self.smoothing,
                                 self.z_weight)

    def controller(self, kind: str, model, *, recovery: Recovery | None = None
                   ) -> BacksteppingController:
        """Build BC, BCESO or FTBCESO for ``model`` (``recovery``: default all mechanisms on)."""
        kind = _check_kind(kind)
        for name in ("k10", "k20", "k11", "k21", "eso_bandwidth", "z_weight"):
            broadcast(name, np.asarray(getattr(self, name), dtype=float), model.nv)
        return BacksteppingController(
            model, self.gains(kind), self.funnel,
            observer_gains=ObserverGains(self.eso_bandwidth),
            eso_compensation=(kind != "bc"), name=kind, recovery=recovery)

    def as_dict(self) -> dict:
        """JSON-friendly view (lists for arrays)."""
        def conv(x):
            return np.asarray(x).tolist()
        f = self.funnel
        return {"k10": conv(self.k10), "k20": conv(self.k20), "k11": conv(self.k11),
                "k21": conv(self.k21), "beta": self.beta,
                "eso_bandwidth": conv(self.eso_bandwidth), "smoothing": self.smoothing,
                "z_weight": conv(self.z_weight),
                "funnel": {"mu0": f.mu0, "mu_inf": f.mu_inf, "decay": f.decay,
                           "sigma_lower": conv(f.sigma_lower),
                           "sigma_upper": conv(f.sigma_upper)}}


def _check_kind(kind: str) -> str:
    k = str(kind).lower()
    if k not in CONTROLLER_KINDS:
        raise InvalidParameter(f"unknown controller '{kind}'; choose one of "
                               + ", ".join(CONTROLLER_KINDS) + ".")
    return k
