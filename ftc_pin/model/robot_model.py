r"""Rigid-body dynamics of a fixed-base arm from a URDF, computed by Pinocchio.

:class:`RobotModel` exposes the terms of the manipulator equation (11) of the
paper,

.. math:: M(q)\ddot q + C(q, \dot q)\dot q + G(q) + d(t) = \tau,

for any URDF: ``M`` from the composite rigid-body algorithm (``pin.crba``),
``C`` from ``pin.computeCoriolisMatrix`` (the Christoffel form, for which
:math:`\dot M - 2C` is skew-symmetric), ``G`` from
``pin.computeGeneralizedGravity``, inverse dynamics from RNEA and forward
dynamics from ABA. The end-effector Jacobian is the 6 x nv frame Jacobian in
the world-aligned frame (``pin.LOCAL_WORLD_ALIGNED``), linear rows first.

Configurations live in Pinocchio's configuration space (size ``nq``) and
velocities in its tangent space (size ``nv``); for continuous joints
``nq != nv``, so state arithmetic goes through :meth:`RobotModel.integrate` and
:meth:`RobotModel.difference`, never ``q + v * dt``.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Iterable, NamedTuple, Sequence

import numpy as np
import pinocchio as pin

from ftc_pin._validation import given, names, numeric_array
from ftc_pin.exceptions import (
    FloatingBase,
    FrameNotFound,
    InvalidParameter,
    InvalidType,
    MalformedUrdf,
    NoMovableJoint,
    PlanarJoint,
    UnknownJoint,
    UnknownRobot,
)
from ftc_pin.model.building import (
    FLOATING_JOINTS,
    GEOMETRY_WORDS,
    build_from_text,
    check_vector,
    lock_joints,
    urdf_package_dirs,
)
from ftc_pin.model.intake_report import IntakeReport
from ftc_pin.model.urdf_checks import arm_label, read_urdf

logger = logging.getLogger(__name__)

_TOOL_FRAME_PATTERNS = ("tcp", "tool0", "end_effector", "eef", "ee_link")


class DynamicsTerms(NamedTuple):
    """The model terms a backstepping controller needs at one state.

    Attributes:
        mass_matrix: M(q), shape (nv, nv) [kg·m²].
        coriolis_matrix: C(q, v), shape (nv, nv) [kg·m²/s].
        gravity: G(q), shape (nv,) [N·m].
    """

    mass_matrix: np.ndarray
    coriolis_matrix: np.ndarray
    gravity: np.ndarray




def example_robot_names() -> list[str]:
    """Names of the fixed-base example-robot-data models that load from a URDF."""
    import example_robot_data

    return sorted(
        name
        for name, cls in example_robot_data.ROBOTS.items()
        if cls.urdf_filename and not cls.free_flyer
    )


class RobotModel:
    """A fixed-base arm: Pinocchio model, limits and an end-effector frame.

    Build one with :meth:`from_urdf` or :meth:`from_example`; the constructor
    takes an already-built ``pin.Model`` (for tests and advanced use).

    Attributes:
        name: a label (robot name or URDF stem).
        model: the Pinocchio model (after locking joints).
        data: its Pinocchio data (internal workspace; not thread-safe).
        visual_model: the Pinocchio visual GeometryModel, or None.
        urdf_path: the URDF the model was read from, or None.
        package_dirs: directories used to resolve ``package://`` meshes.
        locked_joints: names of the joints removed (held at neutral) when loading.
        home: a reference configuration, shape (nq,) (SRDF posture when the
            example-robot-data model has one, else neutral).
        intake: the decisions of :func:`ftc_pin.model.intake.load_arm` (None when
            the model was built otherwise).

    Every decision (locks, home, effort limits, intake) is a constructor argument:
    a RobotModel is not changed after it is built, and :meth:`with_model` carries
    all of them to a plant built from an edited URDF.
    """

    def __init__(
        self,
        model: pin.Model,
        *,
        name: str = "robot",
        end_effector: str | None = None,
        visual_model: pin.GeometryModel | None = None,
        urdf_path: str | os.PathLike | None = None,
        package_dirs: Sequence[str] = (),
        home: np.ndarray | None = None,
        default_end_effector_candidates: Sequence[str] | None = None,
        locked_joints: Iterable[str] = (),
        effort_limits: np.ndarray | None = None,
        intake: IntakeReport | None = None,
    ):
        """Build the arm from a Pinocchio model and every decision about it.

        Args:
            model: the Pinocchio model (after locking joints); not modified.
            name: a label.
            end_effector: frame name; default a tool-like body frame (see :meth:`from_urdf`).
            visual_model: the visual GeometryModel, or None.
            urdf_path: the URDF ``model`` was read from, or None.
            package_dirs: where ``package://`` URIs resolve.
            home: reference configuration of ``model``, shape (nq,); default neutral.
            default_end_effector_candidates: body frames the default end-effector is
                chosen from (in URDF order).
            locked_joints: names of the joints removed when ``model`` was built.
            effort_limits: u_m per velocity index, shape (nv,) [N·m or N]; default the
                model's ``effortLimit`` (the URDF's).
            intake: what :func:`~ftc_pin.model.intake.load_arm` decided, or None.
        """
        self.name = name
        self.model = model
        self.data = model.createData()
        self.visual_model = visual_model
        self.urdf_path = None if urdf_path is None else str(urdf_path)
        self.package_dirs = tuple(str(p) for p in package_dirs)
        self.locked_joints: tuple[str, ...] = tuple(names("locked_joints", locked_joints))
        self.intake = intake
        #: True when nq == nv, so integrate(q, v) == q + v (no continuous joints).
        self.is_euclidean = model.nq == model.nv
        for joint in model.joints[1:]:
            if joint.shortname() == "JointModelPlanar":
                raise PlanarJoint(name, model.names[joint.id])
            if joint.shortname() in FLOATING_JOINTS:
                raise FloatingBase(name, model.names[joint.id])
        if model.nv == 0:
            raise NoMovableJoint(name)
        frame_names = [f.name for f in model.frames]
        if end_effector is None:
            end_effector = self._default_end_effector(default_end_effector_candidates)
        elif not model.existFrame(end_effector):
            raise FrameNotFound(end_effector, frame_names)
        self.end_effector = end_effector
        self._ee_id = frame_id(model, end_effector)
        self.home = (
            pin.neutral(model) if home is None else check_vector("q", home, model.nq)
        ).copy()
        self.home.flags.writeable = False
        limits = numeric_array("effort_limits",
                               model.effortLimit if effort_limits is None else effort_limits)
        if limits.shape != (model.nv,):   # inf or 0 allowed: "no limit" (Saturation refuses it)
            raise InvalidParameter(f"effort_limits must have {model.nv} entries (nv), got shape "
                                   f"{limits.shape}.")
        self._effort_limit = limits.copy()
        self._effort_limit.flags.writeable = False
        logger.debug("RobotModel %s: nq=%d nv=%d ee=%s", name, model.nq, model.nv,
                     end_effector)

    # ------------------------------------------------------------------ loading

    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike,
        *,
        package_dirs: Sequence[str | os.PathLike] | None = None,
        locked_joints: Iterable[str] = (),
        end_effector: str | None = None,
        name: str | None = None,
        home: np.ndarray | None = None,
        load_visuals: bool = True,
    ) -> "RobotModel":
        """Load a fixed-base arm from a URDF file.

        Args:
            path: URDF file.
            package_dirs: where ``package://`` mesh URIs are resolved (default:
                the URDF's folder and its parents).
            locked_joints: joint names held at their neutral value (removed from
                the model; e.g. gripper fingers).
            end_effector: frame name; default: a body frame whose name looks like
                a tool frame (tcp, tool0, end_effector, eef, ee_link) on the last
                controlled joint, else that joint's last body frame (:func:`choose_end_effector`).
            name: label; default: the file's stem, or its ``<robot name>`` when the stem is
                generic (``model.urdf``: :func:`~ftc_pin.model.urdf_checks.arm_label`).
            home: reference configuration of the *full* model, shape (nq_full,).
            load_visuals: also build the visual geometry (needed for snapshots).

        Raises:
            UrdfNotFound, MalformedUrdf, FloatingBase, PhysicallyInvalid, NoMovableJoint,
            UnknownJoint, FrameNotFound.
        """
        if not isinstance(path, (str, os.PathLike)) or not str(path).strip():
            raise InvalidType(f"the URDF path must be a file name (str or Path), got {given(path)}.")
        text = read_urdf(path)   # the file, read and checked once (physical validity too)
        path = text.path
        label = name or arm_label(path, text.robot_name)
        if package_dirs is None:
            package_dirs = urdf_package_dirs(path)
        dirs = [str(p) for p in package_dirs]
        full, visual = build_from_text(text, label, dirs, load_visuals)
        locked_joints = list(names("locked_joints", locked_joints))
        model, visual, home, candidates = lock_joints(full, visual, locked_joints, home, label)
        return cls(model, name=label, end_effector=end_effector, visual_model=visual,
                   urdf_path=path, package_dirs=dirs, home=home,
                   default_end_effector_candidates=candidates, locked_joints=locked_joints)

    @classmethod
    def from_example(
        cls,
        name: str,
        *,
        locked_joints: Iterable[str] = (),
        end_effector: str | None = None,
        load_visuals: bool = True,
    ) -> "RobotModel":
        """Load a fixed-base arm shipped by example-robot-data ("ur5", "panda", "z1", ...).

        Through the package's public loader (``example_robot_data.load_full``): the
        URDF is parsed once, and the home configuration is the SRDF reference
        posture when there is one.

        Raises:
            UnknownRobot: the name is unknown, or not a fixed-base URDF model
                (the message lists the valid names).
        """
        wrapper, home, urdf = load_example(name)
        visual = wrapper.visual_model if load_visuals else None
        locked_joints = list(locked_joints)
        model, visual, home, candidates = lock_joints(wrapper.model, visual, locked_joints, home,
                                                       name)
        return cls(model, name=name, end_effector=end_effector, visual_model=visual,
                   urdf_path=urdf, package_dirs=example_package_dirs(urdf), home=home,
                   default_end_effector_candidates=candidates, locked_joints=locked_joints)

    def with_model(self, model: pin.Model, *, name: str, urdf_path=None) -> "RobotModel":
        """The same arm on another Pinocchio model (a plant): every decision of this one kept.

        The locked joints, end-effector, home posture, effort limits (the intake's
        estimates included) and ``intake`` are carried over, so a plant built from
        an edited URDF (:func:`~ftc_pin.model.payload.with_payload`) saturates,
        starts and locks exactly as the controller's model does.

        Args:
            model: a Pinocchio model with the same controlled joints, in the same order.
            name: the new model's label.
            urdf_path: the URDF it was read from, or None (in memory).

        Raises:
            InvalidState: ``model``'s controlled joints differ from this arm's.
        """
        other = [model.names[j.id] for j in model.joints[1:]]
        mine = [self.model.names[j.id] for j in self.model.joints[1:]]
        if other != mine or model.nq != self.nq or model.nv != self.nv:
            raise InvalidParameter(f"the plant's joints {other} differ from the model's {mine}; "
                               "the edited URDF must keep every joint of the arm.")
        return RobotModel(model, name=name, end_effector=self.end_effector, urdf_path=urdf_path,
                          package_dirs=self.package_dirs, home=self.home,
                          locked_joints=self.locked_joints, effort_limits=self._effort_limit,
                          intake=self.intake)

    def _default_end_effector(self, candidates: Sequence[str] | None) -> str:
        """The default end-effector frame: :func:`choose_end_effector` of ``candidates``."""
        return choose_end_effector(self.model, candidates)[0]

    # --------------------------------------------------------------- properties

    @property
    def ee_frame_id(self) -> int:
        """Pinocchio's index of the end-effector frame."""
        return self._ee_id

    @property
    def nq(self) -> int:
        """Size of the configuration vector."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Number of degrees of freedom (size of v, tau)."""
        return self.model.nv

    @property
    def joint_names(self) -> list[str]:
        """Names of the movable joints, in velocity order (one per DoF here)."""
        names = []
        for joint in self.model.joints[1:]:
            for k in range(joint.nv):
                base = self.model.names[joint.id]
                names.append(base if joint.nv == 1 else f"{base}[{k}]")
        return names

    @property
    def joint_units(self):
        """Units per velocity index, for labels: rad and N·m, or m and N for a prismatic joint.

        A tuple of :class:`~ftc_pin.model.units.JointUnits`, shape (nv,).
        """
        from ftc_pin.model.units import joint_units

        return joint_units(self.model)

    @property
    def lower_position_limit(self) -> np.ndarray:
        """Lower position limits, shape (nq,) [rad or m]."""
        return self.model.lowerPositionLimit.copy()

    @property
    def upper_position_limit(self) -> np.ndarray:
        """Upper position limits, shape (nq,) [rad or m]."""
        return self.model.upperPositionLimit.copy()

    @property
    def velocity_limit(self) -> np.ndarray:
        """Velocity limits, shape (nv,) [rad/s]."""
        return self.model.velocityLimit.copy()

    @property
    def effort_limit(self) -> np.ndarray:
        """Effort limits u_m, shape (nv,) [N·m or N]: the intake's (URDF or estimate), else the URDF's.

        Zero where the URDF has none and nothing estimated them.
        """
        return self._effort_limit.copy()

    @property
    def total_mass(self) -> float:
        """Sum of the link masses [kg]."""
        return float(sum(inertia.mass for inertia in self.model.inertias))


    def frame_names(self) -> list[str]:
        """All frame names of the model."""
        return [f.name for f in self.model.frames]

    def velocity_index(self, joint: str) -> int:
        """Index in v (and tau) of a one-DoF joint given by name.

        Raises:
            UnknownJoint: no such joint.
        """
        names = self.joint_names
        if joint not in names:
            raise UnknownJoint(joint, names)
        return names.index(joint)

    # ------------------------------------------------------------ state algebra

    def neutral(self) -> np.ndarray:
        """Neutral configuration, shape (nq,)."""
        return pin.neutral(self.model)

    def integrate(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The configuration q ⊕ v: move from q along the tangent vector v, shape (nq,)."""
        return pin.integrate(self.model, q, v)

    def difference(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        """q1 ⊖ q0: tangent vector from q0 to q1, shape (nv,)."""
        return pin.difference(self.model, q0, q1)

    # ----------------------------------------------------------------- dynamics

    def _q(self, q) -> np.ndarray:
        return check_vector("q", q, self.model.nq)

    def _v(self, v, name: str = "v") -> np.ndarray:
        return check_vector(name, v, self.model.nv)

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) by CRBA, full symmetric, shape (nv, nv) [kg·m²]."""
        M = pin.crba(self.model, self.data, self._q(q))
        return np.array(M)

    def coriolis_matrix(self, q, v) -> np.ndarray:
        """C(q, v) (Christoffel form) by computeCoriolisMatrix, shape (nv, nv)."""
        return np.array(pin.computeCoriolisMatrix(self.model, self.data, self._q(q),
                                                  self._v(v)))

    def gravity(self, q) -> np.ndarray:
        """G(q), generalized gravity, shape (nv,) [N·m]."""
        return np.array(pin.computeGeneralizedGravity(self.model, self.data, self._q(q)))

    def nonlinear_effects(self, q, v) -> np.ndarray:
        """C(q, v) v + G(q), shape (nv,) [N·m]."""
        return np.array(pin.nonLinearEffects(self.model, self.data, self._q(q), self._v(v)))

    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        """RNEA: tau = M a + C v + G, shape (nv,) [N·m]."""
        return np.array(pin.rnea(self.model, self.data, self._q(q), self._v(v),
                                 self._v(a, "a")))

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        """ABA: a = M⁻¹ (tau − C v − G), shape (nv,) [rad/s²].

        Pinocchio's ABA in its WORLD convention (``pin.aba`` defaults to LOCAL;
        the two agree to round-off, and WORLD runs the simulations about 30 %
        faster on 6–7 joint arms here: ``benchmarks/run.py``).
        """
        return self.fast_forward_dynamics(self._q(q), self._v(v), self._v(tau, "tau"))

    def dynamics_terms(self, q, v) -> DynamicsTerms:
        """M, C and G at one state in one call (what the controller needs)."""
        q = self._q(q)
        v = self._v(v)
        return self.fast_dynamics_terms(q, v)

    def fast_dynamics_terms(self, q: np.ndarray, v: np.ndarray) -> DynamicsTerms:
        """(M, C, G) at (q, v) without input checks (the engines' fast path)."""
        # Unchecked: used on the simulator's hot path with arrays it owns.
        M = pin.crba(self.model, self.data, q).copy()
        C = pin.computeCoriolisMatrix(self.model, self.data, q, v).copy()
        G = pin.computeGeneralizedGravity(self.model, self.data, q).copy()
        return DynamicsTerms(M, C, G)

    def fast_forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """M⁻¹(τ − C v − G) without input checks, shape (nv,) [rad/s²]."""
        return pin.aba(self.model, self.data, q, v, tau, pin.Convention.WORLD).copy()

    def fast_inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """M a + C v + G without input checks, shape (nv,) [N·m]."""
        return pin.rnea(self.model, self.data, q, v, a).copy()

    # --------------------------------------------------------------- kinematics

    def ee_position(self, q) -> np.ndarray:
        """World position of the end-effector frame, shape (3,) [m]."""
        q = self._q(q)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self._ee_id].translation.copy()

    def ee_jacobian(self, q) -> np.ndarray:
        """End-effector Jacobian, world-aligned, linear rows first, shape (6, nv)."""
        return self.fast_ee_jacobian(self._q(q))

    def fast_ee_jacobian(self, q: np.ndarray) -> np.ndarray:
        """The end-effector Jacobian without input checks, shape (6, nv)."""
        return pin.computeFrameJacobian(self.model, self.data, q, self._ee_id,
                                        pin.LOCAL_WORLD_ALIGNED).copy()

    def frame_position(self, q, frame: str) -> np.ndarray:
        """World position of any frame, shape (3,) [m]."""
        if not self.model.existFrame(frame):
            raise FrameNotFound(frame, self.frame_names())
        q = self._q(q)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[frame_id(self.model, frame)].translation.copy()

    def __repr__(self) -> str:
        return (f"RobotModel(name={self.name!r}, nq={self.nq}, nv={self.nv}, "
                f"end_effector={self.end_effector!r})")


def choose_end_effector(model: pin.Model, candidates: Sequence[str] | None) -> tuple[str, str]:
    """(frame, why) of the default end-effector among ``candidates``.

    ``candidates`` are the distal frames of the controlled chain, ordered worst to
    best (:func:`~ftc_pin.model.building.distal_frames`): a frame named like a tool
    (tcp, tool0, end_effector, eef, ee_link, in that order of preference) wins, else
    the last one (the farthest link; a frame named for geometry only when there is no
    other). Without candidates, the last body frame of ``model``.

    Raises:
        FrameNotFound: ``model`` has no body frame.
    """
    names = [f.name for f in model.frames]
    present = [c for c in candidates or () if c in names]
    clean = [c for c in present if not any(w in c.lower() for w in GEOMETRY_WORDS)]
    for pattern in _TOOL_FRAME_PATTERNS:
        hits = [c for c in clean if pattern in c.lower()]
        if hits:
            return hits[-1], "distal frame of the chain, named like a tool"
    if present:
        return present[-1], "distal frame of the chain"
    bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
    if not bodies:
        raise FrameNotFound("<default end-effector>", names)
    return bodies[-1], "the last body frame"


def load_example(name: str):
    """(RobotWrapper, SRDF home or None, URDF path) of an example-robot-data arm, parsed once.

    Uses the package's public loader ``example_robot_data.load_full``.

    Raises:
        UnknownRobot: not a fixed-base URDF model of example-robot-data.
        FloatingBase: a free-flyer model.
        MalformedUrdf: the package could not load it.
    """
    import example_robot_data

    if name not in example_robot_data.ROBOTS or not example_robot_data.ROBOTS[name].urdf_filename:
        raise UnknownRobot(name, example_robot_names())
    if example_robot_data.ROBOTS[name].free_flyer:
        raise FloatingBase(name, "root_joint (free flyer in example-robot-data)")
    try:
        wrapper, q0, urdf, srdf = example_robot_data.load_full(name)
    except (ValueError, RuntimeError, OSError, AttributeError, ImportError) as exc:
        raise MalformedUrdf(name, f"example-robot-data could not load it ({exc})") from exc
    home = np.asarray(q0, dtype=float) if srdf else None
    return wrapper, home, Path(urdf)


def example_package_dirs(urdf: Path) -> list[str]:
    """Where ``package://`` URIs of an example-robot-data URDF resolve (its robots/ folder)."""
    urdf = Path(urdf)
    return [str(urdf.parent.parent.parent), str(urdf.parent.parent)]


def frame_id(model: pin.Model, name: str) -> int:
    """Index of frame ``name``; a BODY frame wins when a joint frame has the same name."""
    for frame_type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME, pin.FrameType.FIXED_JOINT,
                       pin.FrameType.JOINT, pin.FrameType.SENSOR):
        if model.existFrame(name, frame_type):
            return model.getFrameId(name, frame_type)
    raise FrameNotFound(name, [f.name for f in model.frames])



