r"""The paper's 2-link point-mass arm in closed form (Appendix A).

:class:`TwoLinkPointMass` has the same methods as
:class:`~ftc_pin.model.robot_model.RobotModel`, so controllers and the simulator run
on either; it is the independent reference the Pinocchio model of
``urdf/two_link_point_mass.urdf`` is verified against.

Appendix A, with :math:`c_i = \cos q_i`, :math:`s_2 = \sin q_2`,
:math:`c_{12} = \cos(q_1 + q_2)`:

.. math::

    M = \begin{bmatrix} m_1 L_1^2 + m_2 (L_1^2 + 2 L_1 L_2 c_2 + L_2^2) &
        m_2 (L_1 L_2 c_2 + L_2^2) \\ m_2 (L_1 L_2 c_2 + L_2^2) & m_2 L_2^2
        \end{bmatrix}, \quad
    C = m_2 L_1 L_2 s_2 \begin{bmatrix} -\dot q_2 & -(\dot q_1 + \dot q_2)
        \\ \dot q_1 & 0 \end{bmatrix},

    G = \begin{bmatrix} (m_1 + m_2) L_1 g c_1 + m_2 g L_2 c_{12} \\
        m_2 g L_2 c_{12} \end{bmatrix}.

The printed C has a stray third row (a typesetting artefact, docs/design.md §3.6):
C is 2 x 2. q1 is measured from the horizontal and gravity acts in the arm's
plane (§3.7). The arm moves in the world x-z plane: the paper's planar
(x, y) is world (x, z), and rotations are about −y (see the URDF).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ftc_pin._numba import njit
from ftc_pin.exceptions import FrameNotFound, InvalidParameter, UnknownJoint
from ftc_pin.model.robot_model import DynamicsTerms, check_vector


@dataclass(frozen=True)
class TwoLinkParameters:
    """Table 1 of the paper.

    Attributes:
        l1: length of link 1 [m].
        l2: length of link 2 [m].
        m1: point mass at the end of link 1 [kg].
        m2: point mass at the end of link 2 [kg].
        g: gravitational acceleration [m/s²].
        effort_limit: u_m, per-joint torque limit [N·m].
    """

    l1: float = 0.5
    l2: float = 0.4
    m1: float = 1.5
    m2: float = 1.0
    g: float = 9.81
    effort_limit: float = 100.0

    def __post_init__(self):
        for field in ("l1", "l2", "m1", "m2", "effort_limit"):
            value = getattr(self, field)
            if not (np.isfinite(value) and value > 0):
                raise InvalidParameter(f"{field} must be a positive number, got {value!r}.")
        if not (np.isfinite(self.g) and self.g >= 0):
            raise InvalidParameter(f"g must be >= 0, got {self.g!r}.")


class TwoLinkPointMass:
    """Closed-form dynamics of the paper's 2-DOF arm (Appendix A).

    Args:
        l1, l2: link lengths [m]; m1, m2: point masses [kg]; g [m/s²];
        effort_limit: per-joint torque limit u_m [N·m].
    """

    end_effector = "end_effector"
    nq = 2
    nv = 2
    is_euclidean = True
    visual_model = None
    urdf_path = None

    def __init__(self, l1: float = 0.5, l2: float = 0.4, m1: float = 1.5, m2: float = 1.0,
                 g: float = 9.81, effort_limit: float = 100.0, name: str = "two_link_closed_form"):
        self.params = TwoLinkParameters(l1, l2, m1, m2, g, effort_limit)
        self._p = np.array([l1, l2, m1, m2, g], dtype=float)   # for the compiled formulas
        self.name = name
        self.home = np.zeros(2)
        self.home.flags.writeable = False

    # ------------------------------------------------------------- properties
    @property
    def appendix_a_params(self) -> np.ndarray:
        """[l1, l2, m1, m2, g] as the compiled Appendix A formulas take them (a copy)."""
        return self._p.copy()

    @property
    def joint_names(self) -> list[str]:
        """["joint1", "joint2"], as in the URDF."""
        return ["joint1", "joint2"]

    @property
    def lower_position_limit(self) -> np.ndarray:
        """Lower joint limits, −π each [rad], shape (2,)."""
        return np.full(2, -np.pi)

    @property
    def upper_position_limit(self) -> np.ndarray:
        """Upper joint limits, π each [rad], shape (2,)."""
        return np.full(2, np.pi)

    @property
    def velocity_limit(self) -> np.ndarray:
        """Joint velocity limits, 10 each [rad/s], shape (2,)."""
        return np.full(2, 10.0)

    @property
    def effort_limit(self) -> np.ndarray:
        """Joint torque limits from the parameters [N·m], shape (2,)."""
        return np.full(2, self.params.effort_limit)

    @property
    def total_mass(self) -> float:
        """m1 + m2 [kg]."""
        return self.params.m1 + self.params.m2

    def frame_names(self) -> list[str]:
        """The one frame of the closed form: the end-effector."""
        return [self.end_effector]

    def velocity_index(self, joint: str) -> int:
        """Index of joint in v (and q); UnknownJoint for any other name."""
        if joint not in self.joint_names:
            raise UnknownJoint(joint, self.joint_names)
        return self.joint_names.index(joint)

    # ---------------------------------------------------------- state algebra
    def neutral(self) -> np.ndarray:
        """The zero configuration, shape (2,)."""
        return np.zeros(2)

    def integrate(self, q, v) -> np.ndarray:
        """Configuration q + v (the joint space is Euclidean), shape (2,)."""
        return np.asarray(q, dtype=float) + np.asarray(v, dtype=float)

    def difference(self, q0, q1) -> np.ndarray:
        """Tangent vector q1 − q0 (Euclidean), shape (2,)."""
        return np.asarray(q1, dtype=float) - np.asarray(q0, dtype=float)

    # --------------------------------------------------------------- dynamics
    def mass_matrix(self, q) -> np.ndarray:
        """M(q) of Appendix A, shape (2, 2) [kg·m²]."""
        q = check_vector("q", q, 2)
        return self._mass_matrix(q)

    def _mass_matrix(self, q):
        return appendix_a_mass(q, self._p)

    def coriolis_matrix(self, q, v) -> np.ndarray:
        """C(q, v) of Appendix A (2 x 2, docs/design.md §3.6)."""
        q = check_vector("q", q, 2)
        v = check_vector("v", v, 2)
        return self._coriolis_matrix(q, v)

    def _coriolis_matrix(self, q, v):
        return appendix_a_coriolis(q, v, self._p)

    def gravity(self, q) -> np.ndarray:
        """G(q) of Appendix A, shape (2,) [N·m]."""
        q = check_vector("q", q, 2)
        return self._gravity(q)

    def _gravity(self, q):
        return appendix_a_gravity(q, self._p)

    def nonlinear_effects(self, q, v) -> np.ndarray:
        """C(q, v) v + G(q)."""
        q = check_vector("q", q, 2)
        v = check_vector("v", v, 2)
        return self._coriolis_matrix(q, v) @ v + self._gravity(q)

    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        """M a + C v + G."""
        q = check_vector("q", q, 2)
        v = check_vector("v", v, 2)
        a = check_vector("a", a, 2)
        return self.fast_inverse_dynamics(q, v, a)

    def fast_inverse_dynamics(self, q, v, a):
        """M a + C v + G without input checks, shape (nv,) [N·m]."""
        return self._mass_matrix(q) @ a + self._coriolis_matrix(q, v) @ v + self._gravity(q)

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        """M⁻¹ (tau − C v − G)."""
        q = check_vector("q", q, 2)
        v = check_vector("v", v, 2)
        tau = check_vector("tau", tau, 2)
        return self.fast_forward_dynamics(q, v, tau)

    def fast_forward_dynamics(self, q, v, tau):
        """M⁻¹(τ − C v − G) without input checks, shape (nv,) [rad/s²]."""
        return appendix_a_forward(q, v, tau, self._p)

    def dynamics_terms(self, q, v) -> DynamicsTerms:
        """M(q), C(q, v) and G(q) of Appendix A at one state (checked shapes (2,))."""
        q = check_vector("q", q, 2)
        v = check_vector("v", v, 2)
        return self.fast_dynamics_terms(q, v)

    def fast_dynamics_terms(self, q, v) -> DynamicsTerms:
        """(M, C, G) at (q, v) without input checks (the engines' fast path)."""
        return DynamicsTerms(self._mass_matrix(q), self._coriolis_matrix(q, v),
                             self._gravity(q))

    # ------------------------------------------------------------- kinematics
    def planar_jacobian(self, q) -> np.ndarray:
        """Appendix A's J(q): d(x, y)/dq of the end-effector, shape (2, 2)."""
        q = check_vector("q", q, 2)
        return appendix_a_linear_jacobian(q, self._p)[[0, 2]]

    def ee_position(self, q) -> np.ndarray:
        """End-effector in world coordinates (x, 0, z) [m] (paper's (x, y) = world (x, z))."""
        q = check_vector("q", q, 2)
        p = self.params
        x = p.l1 * math.cos(q[0]) + p.l2 * math.cos(q[0] + q[1])
        y = p.l1 * math.sin(q[0]) + p.l2 * math.sin(q[0] + q[1])
        return np.array([x, 0.0, y])

    def ee_jacobian(self, q) -> np.ndarray:
        """6 x 2 world-aligned Jacobian, linear rows first (x, y, z, ωx, ωy, ωz)."""
        q = check_vector("q", q, 2)
        return self.fast_ee_jacobian(q)

    def fast_ee_jacobian(self, q):
        """The end-effector Jacobian without input checks, shape (6, nv)."""
        J = np.zeros((6, 2))
        J[:3] = appendix_a_linear_jacobian(q, self._p)
        J[4] = -1.0  # rotation about −y
        return J

    def frame_position(self, q, frame: str) -> np.ndarray:
        """World position of frame (only the end-effector) [m], shape (3,); FrameNotFound otherwise."""
        if frame != self.end_effector:
            raise FrameNotFound(frame, self.frame_names())
        return self.ee_position(q)

    def __repr__(self) -> str:
        p = self.params
        return (f"TwoLinkPointMass(l1={p.l1}, l2={p.l2}, m1={p.m1}, m2={p.m2}, g={p.g})")


# Appendix A's formulas, compiled (they run at every step of a closed-form simulation).
# p = [l1, l2, m1, m2, g].

@njit(cache=True)
def appendix_a_mass(q, p):
    """M(q), shape (2, 2) [kg·m²]."""
    l1, l2, m1, m2 = p[0], p[1], p[2], p[3]
    c2 = math.cos(q[1])
    m12 = m2 * (l1 * l2 * c2 + l2 ** 2)
    m11 = m1 * l1 ** 2 + m2 * (l1 ** 2 + 2 * l1 * l2 * c2 + l2 ** 2)
    out = np.empty((2, 2))
    out[0, 0], out[0, 1], out[1, 0], out[1, 1] = m11, m12, m12, m2 * l2 ** 2
    return out


@njit(cache=True)
def appendix_a_coriolis(q, v, p):
    """C(q, v), shape (2, 2) [N·m·s/rad]."""
    h = p[3] * p[0] * p[1] * math.sin(q[1])
    out = np.empty((2, 2))
    out[0, 0], out[0, 1], out[1, 0], out[1, 1] = -h * v[1], -h * (v[0] + v[1]), h * v[0], 0.0
    return out


@njit(cache=True)
def appendix_a_gravity(q, p):
    """G(q), shape (2,) [N·m]."""
    l1, l2, m1, m2, g = p[0], p[1], p[2], p[3], p[4]
    c1 = math.cos(q[0])
    c12 = math.cos(q[0] + q[1])
    out = np.empty(2)
    out[0] = (m1 + m2) * l1 * g * c1 + m2 * g * l2 * c12
    out[1] = m2 * g * l2 * c12
    return out


@njit(cache=True)
def appendix_a_forward(q, v, tau, p):
    """M⁻¹(τ − C v − G) by the 2×2 inverse (M is symmetric positive definite), shape (2,)."""
    M = appendix_a_mass(q, p)
    C = appendix_a_coriolis(q, v, p)
    G = appendix_a_gravity(q, p)
    r0 = tau[0] - (C[0, 0] * v[0] + C[0, 1] * v[1]) - G[0]
    r1 = tau[1] - (C[1, 0] * v[0] + C[1, 1] * v[1]) - G[1]
    det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    out = np.empty(2)
    out[0] = (M[1, 1] * r0 - M[0, 1] * r1) / det
    out[1] = (M[0, 0] * r1 - M[1, 0] * r0) / det
    return out


@njit(cache=True)
def appendix_a_linear_jacobian(q, p):
    """World-frame linear Jacobian of the end-effector, rows (x, y, z), shape (3, 2) [m].

    The paper's planar J(q) of Appendix A is rows x and z (the arm moves in x–z).
    """
    l1, l2 = p[0], p[1]
    s1, c1 = math.sin(q[0]), math.cos(q[0])
    s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
    out = np.zeros((3, 2))
    out[0, 0], out[0, 1] = -l1 * s1 - l2 * s12, -l2 * s12
    out[2, 0], out[2, 1] = l1 * c1 + l2 * c12, l2 * c12
    return out
