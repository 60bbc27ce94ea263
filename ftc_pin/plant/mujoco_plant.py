r"""A second physics engine: the arm simulated by MuJoCo, compiled from the RobotModel's own URDF.

:class:`MujocoPlant` offers the plant side of the manipulator equation (11),
:math:`M(q)\ddot q + C(q, \dot q)\dot q + G(q) = \tau`, computed by MuJoCo
(``mj_forward``, ``mj_fullM``, ``qfrc_bias``, ``mj_jac``, ``mj_step``) instead of Pinocchio.
The model is compiled by :mod:`ftc_pin.plant.mujoco_import`, which also checks it against
Pinocchio's. Its public state is Pinocchio's: ``q`` of size ``nq`` (a continuous joint is
(cos θ, sin θ)), ``v``, ``tau`` and accelerations of size ``nv``, in the RobotModel's joint
order; the conversion to MuJoCo's ``qpos`` (one angle θ per hinge) happens at the boundary,
so the rest of ftc_pin is unchanged.

With the default :class:`MujocoOptions` (no armature, no damping, no joint ranges) the
dynamics are Pinocchio's to round-off (``tests/test_mujoco_plant.py``); the options add
what only a second engine has, on purpose, for mismatch studies.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Union

import numpy as np

from ftc_pin._validation import boolean, broadcast, number, per_joint, text
from ftc_pin.exceptions import InvalidParameter, InvalidType, MissingDependency
from ftc_pin.model.building import check_vector
from ftc_pin.model.robot_model import RobotModel
from ftc_pin.plant.mujoco_import import JointMap, MujocoImport, compile_model

logger = logging.getLogger(__name__)

#: MuJoCo's integrators by option name
INTEGRATORS = ("implicitfast", "rk4", "euler", "scenario")

PerJoint = Union[float, tuple[float, ...]]


@dataclass(frozen=True)
class MujocoOptions:
    """How the MuJoCo plant differs from Pinocchio's (defaults: not at all, for parity).

    Attributes:
        integrator: how a simulation steps the plant. MuJoCo's own integrator
            (:meth:`MujocoPlant.advance`, ``mj_step`` with the torque held over the step):
            "implicitfast" (default; joint damping implicit), "rk4" (4th-order Runge–Kutta, the
            reference) or "euler" (semi-implicit Euler); or "scenario": MuJoCo's accelerations
            inside the scenario's Runge–Kutta scheme, stage by stage, exactly as the Pinocchio
            plant is stepped (isolates the dynamics from the integrator).
        enforce_ranges: enforce the URDF's joint ranges (MuJoCo's soft limit constraint).
            Default False: Pinocchio's plant has no joint limits.
        armature: rotor inertia added to M's diagonal [kg·m²], one value or one per joint
            (>= 0). Default 0: Pinocchio's model has none.
        damping: viscous joint damping [N·m·s/rad], one value or one per joint (>= 0), or
            "urdf" to keep the URDF's ``<dynamics damping>``. Default 0. URDF ``friction``
            (MuJoCo's ``frictionloss``) is always off: ftc_pin's friction (51) is applied by
            the simulator to both plants alike.
        contacts: MuJoCo's contact detection. Only False (free space) is available: the
            import strips the collision geometry.
    """

    integrator: str = "implicitfast"
    enforce_ranges: bool = False
    armature: PerJoint = 0.0
    damping: Union[PerJoint, str] = 0.0
    contacts: bool = False

    def __post_init__(self):
        text("MujocoOptions.integrator", self.integrator, INTEGRATORS)
        boolean("MujocoOptions.enforce_ranges", self.enforce_ranges)
        if boolean("MujocoOptions.contacts", self.contacts):
            raise InvalidParameter(
                "MujocoOptions.contacts=True is not available: the MuJoCo import strips the "
                "collision geometry (free-space runs only); use contacts=False.")
        self._values("armature")
        self._values("damping")

    def _values(self, name: str) -> np.ndarray | None:
        value = getattr(self, name)
        if name == "damping" and isinstance(value, str):
            text("MujocoOptions.damping", value, ("urdf",))
            return None
        return per_joint(f"MujocoOptions.{name}", value, nonnegative=True, error=InvalidParameter)

    def per_joint(self, name: str, nv: int) -> np.ndarray | None:
        """``armature`` or ``damping`` broadcast to ``nv`` joints (None: damping from the URDF).

        Raises:
            InvalidParameter: neither one value nor ``nv``.
        """
        values = self._values(name)
        return None if values is None else broadcast(f"MujocoOptions.{name}", values, nv,
                                                     error=InvalidParameter)

    def as_dict(self) -> dict:
        """The options as plain values (JSON-ready)."""
        def plain(x):
            return x if isinstance(x, (str, bool)) else np.asarray(x, float).tolist()
        return {"integrator": self.integrator, "enforce_ranges": self.enforce_ranges,
                "armature": plain(self.armature), "damping": plain(self.damping),
                "contacts": self.contacts}


class MujocoPlant:
    """The arm as MuJoCo simulates it, with Pinocchio's coordinates at its interface.

    Build one with :meth:`from_robot`. Not thread-safe (one ``MjData`` workspace).

    Attributes:
        name: the RobotModel's name.
        robot: the RobotModel it was compiled from (state algebra is delegated to it).
        options: the :class:`MujocoOptions`.
        payload: mass [kg] at the end-effector the RobotModel lacks, or None.
        model: the ``mujoco.MjModel``; ``data``: its ``mujoco.MjData``.
        imported: what the import built (:class:`~ftc_pin.plant.mujoco_import.MujocoImport`).
    """

    def __init__(self, robot: RobotModel, imported: MujocoImport, options: MujocoOptions,
                 payload: float | None = None):
        import mujoco

        self._mj = mujoco
        self.robot = robot
        self.name = robot.name if payload is None else f"{robot.name}+payload"
        self.options = options
        self.payload = payload
        self.imported = imported
        self.model = imported.model
        self.model.opt.integrator = {
            "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
            "rk4": mujoco.mjtIntegrator.mjINT_RK4,
            "euler": mujoco.mjtIntegrator.mjINT_EULER,
            "scenario": mujoco.mjtIntegrator.mjINT_RK4}[options.integrator]    # advance() only
        self.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        self.data = mujoco.MjData(self.model)
        self._joints: JointMap = imported.joints
        self._identity = self._joints.identity
        self._dofs = self._joints.dof_index
        self._ee_body = imported.ee_body
        self._jacp = np.zeros((3, self.model.nv))
        self._jacr = np.zeros((3, self.model.nv))
        self._M = np.zeros((self.model.nv, self.model.nv))

    @classmethod
    def from_robot(cls, robot: RobotModel, options: MujocoOptions | None = None, *,
                   payload: float | None = None) -> "MujocoPlant":
        """Compile the MuJoCo plant of ``robot`` from the URDF it was loaded from.

        Locked joints (Pinocchio's reduced model) are welded at their lock angle (neutral, 0).

        Args:
            robot: a RobotModel from :meth:`~RobotModel.from_urdf`, :meth:`~RobotModel.from_example`
                or :func:`~ftc_pin.model.intake.load_arm`.
            options: the engine's settings; default :class:`MujocoOptions` () (parity).
            payload: a point mass [kg] at the end-effector link's origin that the RobotModel lacks
                (the MuJoCo twin of :func:`~ftc_pin.model.payload.with_payload`), or None.

        Raises:
            MissingDependency: mujoco is not installed.
            MujocoImportError: no URDF file, MuJoCo refuses it, or its import disagrees
                with Pinocchio's model (mass, inertia, kinematics).
            InvalidParameter: a per-joint option of the wrong length, a bad payload.
        """
        try:
            import mujoco  # noqa: F401
        except ImportError as exc:
            raise MissingDependency("the MuJoCo plant needs the mujoco package: "
                                    "pip install 'mujoco>=3.3'.") from exc
        if not isinstance(robot, RobotModel):
            raise InvalidType("MujocoPlant.from_robot needs a RobotModel (a URDF arm), got "
                              f"{type(robot).__name__}.")
        options = MujocoOptions() if options is None else options
        if not isinstance(options, MujocoOptions):
            raise InvalidType(f"options must be MujocoOptions, got {type(options).__name__}.")
        if payload is not None:
            payload = number("payload", payload, low=0.0, low_open=True, unit="kg")
        armature = options.per_joint("armature", robot.nv)
        assert armature is not None
        imported = compile_model(robot, armature=armature,
                                 damping=options.per_joint("damping", robot.nv),
                                 enforce_ranges=options.enforce_ranges, payload=payload)
        return cls(robot, imported, options, payload)

    # ----------------------------------------------------------- what the port reads

    @property
    def nq(self) -> int:
        """Size of the configuration vector (Pinocchio's)."""
        return self.robot.nq

    @property
    def nv(self) -> int:
        """Number of degrees of freedom."""
        return self.robot.nv

    @property
    def joint_names(self) -> list[str]:
        """The RobotModel's joint names, in velocity order."""
        return self.robot.joint_names

    @property
    def is_euclidean(self) -> bool:
        """True when nq == nv (no continuous joints)."""
        return self.robot.is_euclidean

    @property
    def effort_limit(self) -> np.ndarray:
        """The RobotModel's effort limits u_m, shape (nv,) [N·m] (MuJoCo clamps nothing)."""
        return self.robot.effort_limit

    @property
    def home(self) -> np.ndarray:
        """The RobotModel's home configuration, shape (nq,)."""
        return self.robot.home

    @property
    def total_mass(self) -> float:
        """Sum of MuJoCo's body masses [kg] (the inertia floor's 1e-12 kg included)."""
        return float(np.sum(self.model.body_mass))

    def neutral(self) -> np.ndarray:
        """Neutral configuration, shape (nq,)."""
        return self.robot.neutral()

    def integrate(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The configuration q ⊕ v (Pinocchio's), shape (nq,)."""
        return self.robot.integrate(q, v)

    def difference(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        """The tangent vector q1 ⊖ q0 (Pinocchio's), shape (nv,)."""
        return self.robot.difference(q0, q1)

    def settings(self) -> dict:
        """The plant's settings for a result's metadata (engine, version, options, import)."""
        return {"engine": "mujoco", "mujoco_version": self._mj.__version__,
                **self.options.as_dict(), "payload": self.payload,
                "locked_joints": list(self.imported.locked),
                "inertia_floor_links": list(self.imported.floored),
                "unenforced_mimic": list(self.imported.unenforced),
                "timestep": float(self.model.opt.timestep)}

    def compiled_view(self, dt: float) -> dict:
        """What a compiled engine needs to drive this plant's MjData (its own arrays, not copies).

        Sets MuJoCo's timestep to ``dt`` [s]. Keys: ``model``, ``data`` (the C addresses of
        mjModel and mjData), ``qpos``, ``qvel``, ``qfrc_applied``, ``qacc``, ``xpos`` (views of
        MjData), ``jacp``, ``jacr`` (scratch (3, nv)), the coordinate map ``q_index``,
        ``qpos_index``, ``continuous``, ``dof_index``, ``ee_body`` and ``library`` (the path of
        libmujoco, whose symbols the compiled code calls).
        """
        import glob
        import os

        self.model.opt.timestep = float(dt)
        j, d = self._joints, self.data
        libs = sorted(glob.glob(os.path.join(os.path.dirname(self._mj.__file__), "libmujoco.so*")))
        return {"model": int(self.model._address), "data": int(d._address),
                "qpos": d.qpos, "qvel": d.qvel, "qfrc_applied": d.qfrc_applied, "qacc": d.qacc,
                "xpos": d.xpos, "jacp": self._jacp, "jacr": self._jacr,
                "q_index": np.asarray(j.q_index, dtype=np.int64),
                "qpos_index": np.asarray(j.qpos_index, dtype=np.int64),
                "continuous": np.asarray(j.continuous, dtype=np.bool_),
                "dof_index": np.asarray(j.dof_index, dtype=np.int64),
                "ee_body": int(self._ee_body), "library": libs[0] if libs else ""}

    def __getstate__(self) -> dict:
        """Pickled without the mujoco module (MjModel and MjData pickle themselves)."""
        state = self.__dict__.copy()
        del state["_mj"]
        return state

    def __setstate__(self, state: dict) -> None:
        import mujoco

        self.__dict__.update(state)
        self._mj = mujoco

    def __repr__(self) -> str:
        return (f"MujocoPlant(name={self.name!r}, nq={self.nq}, nv={self.nv}, "
                f"integrator={self.options.integrator!r})")

    # ------------------------------------------------------------------ boundary

    def _load(self, q: np.ndarray, v: np.ndarray | None) -> None:
        """Write Pinocchio's (q, v) into MuJoCo's qpos, qvel."""
        d, j = self.data, self._joints
        if self._identity:
            d.qpos[:] = q
            d.qvel[:] = 0.0 if v is None else v
            return
        for start, address, continuous in zip(j.q_index, j.qpos_index, j.continuous):
            d.qpos[address] = math.atan2(q[start + 1], q[start]) if continuous else q[start]
        d.qvel[self._dofs] = 0.0 if v is None else v

    def _q_out(self) -> np.ndarray:
        """MuJoCo's qpos as Pinocchio's q, shape (nq,)."""
        d, j = self.data, self._joints
        if self._identity:
            return d.qpos.copy()
        q = np.empty(self.nq)
        for start, address, continuous in zip(j.q_index, j.qpos_index, j.continuous):
            angle = d.qpos[address]
            if continuous:
                q[start], q[start + 1] = math.cos(angle), math.sin(angle)
            else:
                q[start] = angle
        return q

    def _tau(self, tau: np.ndarray | None) -> None:
        applied = self.data.qfrc_applied
        if tau is None:
            applied[:] = 0.0
        elif self._identity:
            applied[:] = tau
        else:
            applied[:] = 0.0
            applied[self._dofs] = tau

    def _out(self, values: np.ndarray) -> np.ndarray:
        """A MuJoCo dof vector in the RobotModel's velocity order (a copy), shape (nv,)."""
        return values.copy() if self._identity else values[self._dofs]

    def _check(self, q, v=None, tau=None):
        q = check_vector("q", q, self.nq)
        v = None if v is None else check_vector("v", v, self.nv)
        tau = None if tau is None else check_vector("tau", tau, self.nv)
        return q, v, tau

    # ------------------------------------------------------------------ dynamics

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        """MuJoCo's joint accelerations under ``tau``, shape (nv,) [rad/s²].

        ``mj_forward`` with ``qfrc_applied = tau``: M⁻¹(τ − C v − G) plus what the options add
        (armature in M, −damping·v, the range constraints when enforced).

        Args:
            q: configuration, shape (nq,).
            v: velocity, shape (nv,) [rad/s].
            tau: joint torques, shape (nv,) [N·m].
        """
        q, v, tau = self._check(q, v, tau)
        return self.fast_forward_dynamics(q, v, tau)

    def fast_forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """:meth:`forward_dynamics` without input checks (an engine's stage call)."""
        self._load(q, v)
        self._tau(tau)
        self._mj.mj_forward(self.model, self.data)
        return self._out(self.data.qacc)

    def _position_stage(self, q: np.ndarray, v: np.ndarray | None) -> None:
        self._load(q, v)
        self._tau(None)
        self._mj.mj_forward(self.model, self.data)

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) (armature included) by ``mj_fullM``, shape (nv, nv) [kg·m²]."""
        q, _, _ = self._check(q)
        self._position_stage(q, None)
        self._mj.mj_fullM(self.model, self.data, self._M)
        return self._M[np.ix_(self._dofs, self._dofs)].copy()

    def bias(self, q, v) -> np.ndarray:
        """C(q, v) v + G(q), MuJoCo's ``qfrc_bias``, shape (nv,) [N·m]."""
        q, v, _ = self._check(q, v)
        self._position_stage(q, v)
        return self._out(self.data.qfrc_bias)

    def gravity(self, q) -> np.ndarray:
        """G(q), ``qfrc_bias`` at rest, shape (nv,) [N·m]."""
        q, _, _ = self._check(q)
        self._position_stage(q, None)
        return self._out(self.data.qfrc_bias)

    def ee_position(self, q) -> np.ndarray:
        """World position of the end-effector frame, shape (3,) [m]."""
        q, _, _ = self._check(q)
        self._load(q, None)
        self._mj.mj_kinematics(self.model, self.data)
        return self.data.xpos[self._ee_body].copy()

    def ee_jacobian(self, q) -> np.ndarray:
        """End-effector Jacobian at the frame's origin, world-aligned, linear rows first, (6, nv)."""
        return self.fast_ee_jacobian(self._check(q)[0])

    def fast_ee_jacobian(self, q: np.ndarray) -> np.ndarray:
        """:meth:`ee_jacobian` without input checks."""
        m, d = self.model, self.data
        self._load(q, None)
        self._mj.mj_kinematics(m, d)
        self._mj.mj_comPos(m, d)
        self._mj.mj_jac(m, d, self._jacp, self._jacr, d.xpos[self._ee_body], self._ee_body)
        return np.vstack([self._jacp[:, self._dofs], self._jacr[:, self._dofs]])

    # ---------------------------------------------------------------------- step

    def advance(self, q, v, tau, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """One MuJoCo step of ``dt`` from (q, v) with ``tau`` held over it.

        ``mj_step`` with the options' integrator and ``qfrc_applied = tau``.

        Args:
            q: configuration, shape (nq,).
            v: velocity, shape (nv,) [rad/s].
            tau: joint torques held over the step, shape (nv,) [N·m].
            dt: the step [s].

        Returns:
            (q_next, v_next), shapes (nq,) and (nv,).
        """
        q, v, tau = self._check(q, v, tau)
        dt = number("dt", dt, low=0.0, low_open=True, unit="s")
        return self.fast_advance(q, v, tau, dt)

    @property
    def integrates_itself(self) -> bool:
        """True when a simulation steps the plant with MuJoCo's integrator (:meth:`fast_advance`)."""
        return self.options.integrator != "scenario"

    def fast_advance(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt: float
                     ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`advance` without input checks (an engine's step call)."""
        self.model.opt.timestep = dt
        self._load(q, v)
        self._tau(tau)
        self._mj.mj_step(self.model, self.data)
        return self._q_out(), self._out(self.data.qvel)
