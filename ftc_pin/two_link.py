"""The paper's 2-link point-mass arm in closed form (Appendix A).

:class:`TwoLinkPointMass` has the same methods as
:class:`~ftc_pin.robot_model.RobotModel`, so controllers and the simulator run
on either; it is the independent reference the Pinocchio model of
``urdf/two_link_point_mass.urdf`` is verified against.

Appendix A, with :math:`c_i = \\cos q_i`, :math:`s_2 = \\sin q_2`,
:math:`c_{12} = \\cos(q_1 + q_2)`:

.. math::

    M = \\begin{bmatrix} m_1 L_1^2 + m_2 (L_1^2 + 2 L_1 L_2 c_2 + L_2^2) &
        m_2 (L_1 L_2 c_2 + L_2^2) \\\\ m_2 (L_1 L_2 c_2 + L_2^2) & m_2 L_2^2
        \\end{bmatrix}, \\quad
    C = m_2 L_1 L_2 s_2 \\begin{bmatrix} -\\dot q_2 & -(\\dot q_1 + \\dot q_2)
        \\\\ \\dot q_1 & 0 \\end{bmatrix},

    G = \\begin{bmatrix} (m_1 + m_2) L_1 g c_1 + m_2 g L_2 c_{12} \\\\
        m_2 g L_2 c_{12} \\end{bmatrix}.

The printed C has a stray third row (a typesetting artefact, DESIGN.md §3.6):
C is 2 x 2. q1 is measured from the horizontal and gravity acts in the arm's
plane (§3.7). The arm moves in the world x-z plane: the paper's planar
(x, y) is world (x, z), and rotations are about −y (see the URDF).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .exceptions import FrameNotFound, InvalidParameter, UnknownJoint
from .robot_model import DynamicsTerms, check_vector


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
        self.name = name
        self.home = np.zeros(2)
        self.home.flags.writeable = False

    # ------------------------------------------------------------- properties
    @property
    def joint_names(self) -> list[str]:
        """["joint1", "joint2"], as in the URDF."""
        return ["joint1", "joint2"]

    @property
    def lower_position_limit(self) -> np.ndarray:
        return np.full(2, -np.pi)

    @property
    def upper_position_limit(self) -> np.ndarray:
        return np.full(2, np.pi)

    @property
    def velocity_limit(self) -> np.ndarray:
        return np.full(2, 10.0)

    @property
    def effort_limit(self) -> np.ndarray:
        return np.full(2, self.params.effort_limit)

    @property
    def total_mass(self) -> float:
        return self.params.m1 + self.params.m2

    def frame_names(self) -> list[str]:
        return [self.end_effector]

    def velocity_index(self, joint: str) -> int:
        if joint not in self.joint_names:
            raise UnknownJoint(joint, self.joint_names)
        return self.joint_names.index(joint)

    # ---------------------------------------------------------- state algebra
    def neutral(self) -> np.ndarray:
        return np.zeros(2)

    def integrate(self, q, v) -> np.ndarray:
        return np.asarray(q, dtype=float) + np.asarray(v, dtype=float)

    def difference(self, q0, q1) -> np.ndarray:
        return np.asarray(q1, dtype=float) - np.asarray(q0, dtype=float)

    # --------------------------------------------------------------- dynamics
    def mass_matrix(self, q) -> np.ndarray:
        """M(q) of Appendix A, shape (2, 2) [kg·m²]."""
        q = check_vector("q", q, 2)
        return self._mass_matrix(q)

    def _mass_matrix(self, q):
        p = self.params
        c2 = np.cos(q[1])
        m12 = p.m2 * (p.l1 * p.l2 * c2 + p.l2 ** 2)
        m11 = p.m1 * p.l1 ** 2 + p.m2 * (p.l1 ** 2 + 2 * p.l1 * p.l2 * c2 + p.l2 ** 2)
        return np.array([[m11, m12], [m12, p.m2 * p.l2 ** 2]])

    def coriolis_matrix(self, q, v) -> np.ndarray:
        """C(q, v) of Appendix A (2 x 2, DESIGN.md §3.6)."""
        q = check_vector("q", q, 2)
        v = check_vector("v", v, 2)
        return self._coriolis_matrix(q, v)

    def _coriolis_matrix(self, q, v):
        p = self.params
        h = p.m2 * p.l1 * p.l2 * np.sin(q[1])
        return np.array([[-h * v[1], -h * (v[0] + v[1])], [h * v[0], 0.0]])

    def gravity(self, q) -> np.ndarray:
        """G(q) of Appendix A, shape (2,) [N·m]."""
        q = check_vector("q", q, 2)
        return self._gravity(q)

    def _gravity(self, q):
        p = self.params
        c1 = np.cos(q[0])
        c12 = np.cos(q[0] + q[1])
        return np.array([(p.m1 + p.m2) * p.l1 * p.g * c1 + p.m2 * p.g * p.l2 * c12,
                         p.m2 * p.g * p.l2 * c12])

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
        return self._inverse_dynamics(q, v, a)

    def _inverse_dynamics(self, q, v, a):
        return self._mass_matrix(q) @ a + self._coriolis_matrix(q, v) @ v + self._gravity(q)

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        """M⁻¹ (tau − C v − G)."""
        q = check_vector("q", q, 2)
        v = check_vector("v", v, 2)
        tau = check_vector("tau", tau, 2)
        return self._forward_dynamics(q, v, tau)

    def _forward_dynamics(self, q, v, tau):
        rhs = tau - self._coriolis_matrix(q, v) @ v - self._gravity(q)
        return np.linalg.solve(self._mass_matrix(q), rhs)

    def dynamics_terms(self, q, v) -> DynamicsTerms:
        q = check_vector("q", q, 2)
        v = check_vector("v", v, 2)
        return self._dynamics_terms(q, v)

    def _dynamics_terms(self, q, v) -> DynamicsTerms:
        return DynamicsTerms(self._mass_matrix(q), self._coriolis_matrix(q, v),
                             self._gravity(q))

    # ------------------------------------------------------------- kinematics
    def planar_jacobian(self, q) -> np.ndarray:
        """Appendix A's J(q): d(x, y)/dq of the end-effector, shape (2, 2)."""
        q = check_vector("q", q, 2)
        p = self.params
        s1, c1 = np.sin(q[0]), np.cos(q[0])
        s12, c12 = np.sin(q[0] + q[1]), np.cos(q[0] + q[1])
        return np.array([[-p.l1 * s1 - p.l2 * s12, -p.l2 * s12],
                         [p.l1 * c1 + p.l2 * c12, p.l2 * c12]])

    def ee_position(self, q) -> np.ndarray:
        """End-effector in world coordinates (x, 0, z) [m] (paper's (x, y) = world (x, z))."""
        q = check_vector("q", q, 2)
        p = self.params
        x = p.l1 * np.cos(q[0]) + p.l2 * np.cos(q[0] + q[1])
        y = p.l1 * np.sin(q[0]) + p.l2 * np.sin(q[0] + q[1])
        return np.array([x, 0.0, y])

    def ee_jacobian(self, q) -> np.ndarray:
        """6 x 2 world-aligned Jacobian, linear rows first (x, y, z, ωx, ωy, ωz)."""
        q = check_vector("q", q, 2)
        return self._ee_jacobian(q)

    def _ee_jacobian(self, q):
        J2 = self.planar_jacobian(q)
        J = np.zeros((6, 2))
        J[0] = J2[0]
        J[2] = J2[1]
        J[4] = -1.0  # rotation about −y
        return J

    def frame_position(self, q, frame: str) -> np.ndarray:
        if frame != self.end_effector:
            raise FrameNotFound(frame, self.frame_names())
        return self.ee_position(q)

    def __repr__(self) -> str:
        p = self.params
        return (f"TwoLinkPointMass(l1={p.l1}, l2={p.l2}, m1={p.m1}, m2={p.m2}, g={p.g})")
