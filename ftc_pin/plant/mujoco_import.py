r"""The MuJoCo model of a :class:`~ftc_pin.model.robot_model.RobotModel`, compiled from its own URDF.

MuJoCo's URDF compiler reads the same file Pinocchio read, edited as text first (``xml.etree``):

* ``<visual>`` and ``<collision>`` are removed (dynamics needs no mesh; ``package://`` URIs,
  which MuJoCo does not resolve, never reach it), a ``<mujoco><compiler>`` element turns off
  ``fusestatic`` (every URDF link stays a body, so the end-effector frame survives) and
  ``inertiafromgeom`` (the URDF's ``<inertial>`` is the only source of mass);
* MuJoCo refuses an inertia tensor with a zero principal moment (an all-zero one it
  accepts), and a moving body whose mass or any principal inertia is below ``mjMINVAL``
  unless a body welded to it has both (``CheckBodyMassInertia``). Pinocchio accepts them
  (the paper's arm is two point masses): such a link gets :data:`INERTIA_FLOOR` added to the
  diagonal of its inertia tensor (every principal moment rises by it), and a moving link
  whose group carries no mass at all gets a mass of :data:`INERTIA_FLOOR` too. That changes
  M by at most ``INERTIA_FLOOR · (1 + r²)`` per link, r the distance to the joint axes [m];
  each one is listed in :attr:`MujocoImport.floored`. A clearly negative principal moment
  (an unphysical file) is left for MuJoCo to refuse;
* MuJoCo refuses principal moments with A + B < C by any amount, and it finds the moments of a
  rotated or full tensor by its own eigen-decomposition, whose round-off breaks the equality
  A + B = C of a thin plate. An inertia whose principal moments (numpy's, whatever the frame's
  rotation) satisfy A + B >= C to :data:`_TRIANGLE_RTOL` of the largest but not exactly is
  given as its principal frame (``<origin rpy>``) and moments, with C lowered to
  (A + B)(1 - :data:`_TRIANGLE_MARGIN`) (a margin MuJoCo's round-off cannot cross): a change of
  at most that tolerance plus margin. A clear violation is left for MuJoCo to refuse;
* locked joints (Pinocchio's reduced model holds them at their neutral value, angle 0) are
  deleted from the body tree, which welds the child body at its URDF pose, i.e. at angle 0:
  the same lock; equality constraints naming them (a ``<mimic>``) go with them;
* a ``<mimic>`` between joints that are kept (e.g. ``--lock none``) is not enforced: Pinocchio's
  model moves each such joint on its own, so MuJoCo's equality constraint for it is deleted
  too and both engines simulate the same arm (the intake says so; :attr:`MujocoImport.unenforced`);
* no actuator exists (torques go through ``qfrc_applied``); URDF ``friction`` (MuJoCo's
  ``frictionloss``, a dry-friction constraint, not ftc_pin's (51)) is set to zero, URDF
  ``damping`` is replaced by the plant's option, ``effort`` limits (``actfrcrange``) are
  dropped, and joint ranges are kept only when the plant enforces them.

After compiling, :func:`check_inertias` compares each joint's body group (mass, centre of mass,
rotational inertia, in the world at the neutral configuration) and the end-effector position
with Pinocchio's and raises :class:`~ftc_pin.exceptions.MujocoImportError` on a disagreement
(known importer bugs: an inertial's rotation, mujoco #3559; fused-inertia errors with
``fusestatic``, #2982, #3027, #3250).
"""

from __future__ import annotations

import contextlib
import logging
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ftc_pin.exceptions import MujocoImportError
from ftc_pin.model.robot_model import RobotModel, frame_id
from ftc_pin.model.units import PRISMATIC_KINDS
from ftc_pin.model.urdf_checks import fill_point_masses, parse_urdf_xml

logger = logging.getLogger(__name__)

#: mass [kg] and principal inertia [kg·m²] given to the links MuJoCo would refuse (see above)
INERTIA_FLOOR = 1e-12
#: the link :func:`mujoco_urdf_text` adds for a payload
PAYLOAD_LINK = "ftc_pin_payload"
#: MuJoCo's mjMINVAL: its smallest accepted mass and inertia of a moving body
_MJ_MINVAL = 1e-15
#: how far below C, relative to the largest principal moment, A + B counts as equal to it
_TRIANGLE_RTOL = 1e-9
#: C is lowered to (A + B)(1 - this) there: far above MuJoCo's round-off, far below the check's
_TRIANGLE_MARGIN = 1e-12
#: relative and absolute tolerances of the import check (the floor stays far below them)
_CHECK_RTOL, _CHECK_ATOL = 1e-9, 1e-9


@dataclass(frozen=True)
class JointMap:
    """Where each of the RobotModel's coordinates lives in MuJoCo's vectors.

    Attributes:
        q_index: start of each Pinocchio joint in Pinocchio's q, shape (njoints,).
        qpos_index: MuJoCo ``qpos`` address of the same joint, shape (njoints,).
        continuous: True where the joint is continuous (Pinocchio q = (cos θ, sin θ), MuJoCo θ).
        dof_index: MuJoCo dof of each Pinocchio velocity coordinate, shape (nv,).
    """

    q_index: np.ndarray
    qpos_index: np.ndarray
    continuous: np.ndarray
    dof_index: np.ndarray

    @property
    def identity(self) -> bool:
        """True when q, v and MuJoCo's qpos, qvel are the same vectors (no reordering)."""
        n = self.dof_index.size
        return (not self.continuous.any() and np.array_equal(self.dof_index, np.arange(n))
                and np.array_equal(self.qpos_index, self.q_index))


@dataclass(frozen=True)
class MujocoImport:
    """What :func:`compile_model` built.

    Attributes:
        model: the compiled ``mujoco.MjModel``.
        joints: the coordinate map.
        ee_body: MuJoCo body id of the end-effector frame (its origin is the frame's).
        locked: the joints welded at angle 0 (Pinocchio's locked joints).
        floored: the links given :data:`INERTIA_FLOOR` (see the module docstring).
        unenforced: the kept joints whose ``<mimic>`` MuJoCo would have enforced and does not
            (Pinocchio's model moves them on their own).
    """

    model: Any   # mujoco.MjModel (mujoco is imported lazily)
    joints: JointMap
    ee_body: int
    locked: tuple[str, ...]
    floored: tuple[str, ...]
    unenforced: tuple[str, ...] = ()


def mujoco_urdf_text(urdf_path: str | Path, ee_frame: str, *, payload: float | None = None
                     ) -> tuple[str, str | None, tuple[str, ...]]:
    """The URDF as MuJoCo compiles it: geometry stripped, compiler options set, floors applied.

    Args:
        urdf_path: the URDF the RobotModel was read from.
        ee_frame: the end-effector frame's name (a link, or a joint: its child link).
        payload: mass [kg] of a point mass fixed at the end-effector link's origin, or None.

    Returns:
        (text, the end-effector link or None when ``ee_frame`` names neither, links given the
        inertia floor).
    """
    text = Path(urdf_path).read_text(encoding="utf-8", errors="replace")
    root = parse_urdf_xml(text, urdf_path)[0]
    _strip_foreign(root)
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    for element in root.findall("mujoco"):
        root.remove(element)
    child_of = {j.get("name", ""): j.find("child").get("link", "")     # type: ignore[union-attr]
                for j in root.findall("joint") if j.find("child") is not None}
    links = {link.get("name", "") for link in root.findall("link")}
    ee_link = ee_frame if ee_frame in links else child_of.get(ee_frame)
    if payload is not None and ee_link is not None:
        _add_payload(root, ee_link, payload)
    fill_point_masses(root)      # as the intake reads them (MuJoCo refuses the file otherwise)
    _principal_edge_inertias(root)
    floored = _apply_floors(root)
    options = ET.SubElement(root, "mujoco")
    ET.SubElement(options, "compiler", fusestatic="false", discardvisual="true",
                  strippath="true", inertiafromgeom="false", balanceinertia="false",
                  autolimits="true")
    return ET.tostring(root, encoding="unicode"), ee_link, floored


def _strip_foreign(root: ET.Element) -> None:
    """Remove the elements and attributes in any XML namespace: other tools' extensions.

    MuJoCo's URDF reader has no use for them, and ElementTree would write them as ``ns0:…``.
    """
    for parent in root.iter():
        for child in list(parent):
            if isinstance(child.tag, str) and child.tag.startswith("{"):
                parent.remove(child)
        for key in [k for k in parent.attrib if k.startswith("{")]:
            del parent.attrib[key]


def _add_payload(root: ET.Element, link: str, mass: float) -> None:
    """A link with ``mass`` at ``link``'s origin, as :func:`ftc_pin.model.payload.with_payload`."""
    inertia = 1e-6 * max(mass, 1e-3)
    body = ET.SubElement(root, "link", name=PAYLOAD_LINK)
    inertial = ET.SubElement(body, "inertial")
    ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=repr(mass))
    ET.SubElement(inertial, "inertia", ixx=repr(inertia), iyy=repr(inertia), izz=repr(inertia),
                  ixy="0", ixz="0", iyz="0")
    joint = ET.SubElement(root, "joint", name="ftc_pin_payload_joint", type="fixed")
    ET.SubElement(joint, "parent", link=link)
    ET.SubElement(joint, "child", link=PAYLOAD_LINK)


def _inertial(link: ET.Element) -> tuple[float, np.ndarray]:
    """(mass [kg], inertia tensor about the COM [kg·m²]) of a URDF link (zeros when absent)."""
    inertial = link.find("inertial")
    if inertial is None:
        return 0.0, np.zeros((3, 3))
    mass_el, tensor_el = inertial.find("mass"), inertial.find("inertia")
    mass = float(mass_el.get("value", 0.0)) if mass_el is not None else 0.0
    get = (lambda k: float(tensor_el.get(k, 0.0))) if tensor_el is not None else (lambda k: 0.0)
    tensor = np.array([[get("ixx"), get("ixy"), get("ixz")],
                       [get("ixy"), get("iyy"), get("iyz")],
                       [get("ixz"), get("iyz"), get("izz")]])
    return mass, tensor


def _principal_edge_inertias(root: ET.Element) -> None:
    """Give the inertias at the edge of A + B >= C in their principal frame (module docstring)."""
    for link in root.findall("link"):
        inertial = link.find("inertial")
        tensor_el = None if inertial is None else inertial.find("inertia")
        if inertial is None or tensor_el is None:
            continue
        try:
            tensor = _inertial(link)[1]
            moments, axes = np.linalg.eigh(tensor)
        except (ValueError, np.linalg.LinAlgError):
            continue          # not numbers: Pinocchio's checks refused the file before
        a, b, c = (float(x) for x in moments)
        if not (a > 0 and abs(a + b - c) <= _TRIANGLE_RTOL * c):
            continue          # inside, or clearly outside (MuJoCo's to refuse)
        if np.linalg.det(axes) < 0:
            axes[:, 0] = -axes[:, 0]
        origin = inertial.find("origin")
        if origin is None:
            origin = ET.SubElement(inertial, "origin")
        rpy = [float(x) for x in (origin.get("rpy") or "0 0 0").split()]
        frame = pin.rpy.rpyToMatrix(*rpy) @ axes
        origin.set("rpy", " ".join(repr(float(x)) for x in pin.rpy.matrixToRpy(frame)))
        for key, value in (("ixx", a), ("iyy", b), ("izz", min(c, (a + b) * (1.0 - _TRIANGLE_MARGIN))),
                           ("ixy", 0.0), ("ixz", 0.0),
                           ("iyz", 0.0)):
            tensor_el.set(key, repr(value))


def _apply_floors(root: ET.Element) -> tuple[str, ...]:
    """Give :data:`INERTIA_FLOOR` to the moving links MuJoCo's compiler would refuse."""
    links = {link.get("name", ""): link for link in root.findall("link")}
    fixed_children: dict[str, list[str]] = {}
    moving_children: list[str] = []
    for joint in root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            continue
        if joint.get("type") == "fixed":
            fixed_children.setdefault(parent.get("link", ""), []).append(child.get("link", ""))
        else:
            moving_children.append(child.get("link", ""))

    def accepted(name: str) -> bool:      # CheckBodyMassInertia, through the welded children
        mass, tensor = _inertial(links[name]) if name in links else (0.0, np.zeros((3, 3)))
        if mass >= _MJ_MINVAL and np.linalg.eigvalsh(tensor).min() >= _MJ_MINVAL:
            return True
        return any(accepted(c) for c in fixed_children.get(name, ()))

    floored: list[str] = []

    def floor(link: ET.Element, with_mass: bool) -> None:
        inertial = link.find("inertial")
        if inertial is None:
            inertial = ET.SubElement(link, "inertial")
        for tag, default in (("mass", {"value": "0"}),
                             ("inertia", {k: "0" for k in ("ixx", "ixy", "ixz", "iyy", "iyz",
                                                           "izz")})):
            if inertial.find(tag) is None:
                ET.SubElement(inertial, tag, default)
        mass_el, tensor_el = inertial.find("mass"), inertial.find("inertia")
        assert mass_el is not None and tensor_el is not None
        if with_mass and float(mass_el.get("value", 0.0)) < _MJ_MINVAL:
            mass_el.set("value", repr(INERTIA_FLOOR))
        for key in ("ixx", "iyy", "izz"):
            tensor_el.set(key, repr(float(tensor_el.get(key, 0.0)) + INERTIA_FLOOR))
        floored.append(link.get("name", ""))

    for link in links.values():       # a singular tensor (a point mass, a flat disc)
        if link.find("inertial") is None:
            continue
        tensor = _inertial(link)[1]
        smallest = np.linalg.eigvalsh(tensor).min()        # an all-zero tensor MuJoCo accepts
        if tensor.any() and -INERTIA_FLOOR <= smallest < INERTIA_FLOOR:   # negative: refused
            floor(link, with_mass=False)
    for name in moving_children:            # a moving group without mass
        if name in links and not accepted(name):
            if name in floored:
                floored.remove(name)
            floor(links[name], with_mass=True)
    return tuple(floored)


def compile_model(robot: RobotModel, *, armature: np.ndarray, damping: np.ndarray | None,
                  enforce_ranges: bool, payload: float | None = None) -> MujocoImport:
    """Compile the MjModel of ``robot`` from its URDF (see the module docstring).

    Args:
        robot: a RobotModel loaded from a URDF file (``robot.urdf_path``).
        armature: rotor inertia added to M's diagonal on top of the RobotModel's own
            (``robot.model.armature``, e.g. rotor inertias from an SRDF), shape (nv,) [kg·m²].
        damping: viscous joint damping, shape (nv,) [N·m·s/rad]; None keeps the URDF's.
        enforce_ranges: keep the URDF's joint ranges (a constraint MuJoCo enforces).
        payload: mass [kg] of a point mass at the end-effector link's origin (the plant of a
            payload-mismatch run), or None.

    Raises:
        MujocoImportError: the model has no URDF file, MuJoCo refuses the file, a joint is
            missing or of another kind, or the import disagrees with Pinocchio.
    """
    if robot.urdf_path is None:
        raise MujocoImportError(
            robot.name, "it was not loaded from a URDF file (a payload plant keeps none): build "
            "the MuJoCo plant from the nominal arm with payload=MASS instead")
    ee_frame = robot.model.frames[frame_id(robot.model, robot.end_effector)].name
    text, ee_link, floored = mujoco_urdf_text(robot.urdf_path, ee_frame, payload=payload)
    if ee_link is None:
        raise MujocoImportError(robot.name, f"its end-effector frame '{ee_frame}' is neither a URDF "
                                "link nor a joint (give a link as end effector)")
    with _warnings_to_log(robot.name):
        return _compile(robot, text, ee_link, floored, armature, damping, enforce_ranges)


@contextlib.contextmanager
def _warnings_to_log(label: str):
    """Send MuJoCo's warnings to this module's logger while compiling.

    By default MuJoCo prints them and writes MUJOCO_LOG.TXT into the working directory.
    """
    import mujoco

    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda message: logger.warning("MuJoCo on %s: %s", label,
                                                               message.strip()))
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)


def _compile(robot: RobotModel, text: str, ee_link: str, floored: tuple[str, ...],
             armature: np.ndarray, damping: np.ndarray | None, enforce_ranges: bool
             ) -> MujocoImport:
    import mujoco

    try:
        spec = mujoco.MjSpec.from_string(text)
    except ValueError as exc:
        raise MujocoImportError(robot.name, f"MuJoCo cannot parse its URDF ({_first(exc)})") from exc
    for name in robot.locked_joints:
        _weld(spec, name, robot.name)
    unenforced = _drop_joint_equalities(spec)
    for k, name in enumerate(robot.joint_names):
        joint = spec.joint(name)
        if joint is None:
            raise MujocoImportError(robot.name, f"joint '{name}' is missing in MuJoCo's import")
        joint.armature = float(robot.model.armature[k] + armature[k])
        if damping is not None:
            # mujoco 4 has polynomial damping (3 coefficients, the linear one first); 3.x a number
            joint.damping = (float(damping[k]) if np.ndim(joint.damping) == 0
                             else [float(damping[k]), 0.0, 0.0])
        joint.frictionloss = 0.0
        joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
        if not enforce_ranges:
            joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    spec.option.gravity = robot.model.gravity.linear.copy()
    try:
        model = spec.compile()
    except ValueError as exc:
        raise MujocoImportError(robot.name, _compile_error(_first(exc))) from exc
    joints = joint_map(robot, model)
    ee_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, ee_link)
    if ee_body < 0:
        raise MujocoImportError(robot.name, f"its end-effector link '{ee_link}' is not a MuJoCo body")
    result = MujocoImport(model, joints, ee_body, tuple(robot.locked_joints), floored,
                          unenforced)
    check_inertias(robot, result)
    if unenforced:
        logger.info("%s: <mimic> of %s not enforced in MuJoCo (independent joints, as in "
                    "Pinocchio's model)", robot.name, ", ".join(unenforced))
    if floored:
        logger.info("%s: MuJoCo inertia floor %.0e on %s", robot.name, INERTIA_FLOOR,
                    ", ".join(floored))
    return result


#: MuJoCo's refusals of an inertia Pinocchio accepts, said in words
_UNPHYSICAL = {
    "A + B >= C": "principal moments of inertia that violate the triangle inequality A + B >= C "
                  "(no rigid body has them; Pinocchio accepts them, MuJoCo refuses them)",
    "positive eigenvalues": "an inertia tensor with a negative principal moment (Pinocchio "
                            "accepts it, MuJoCo refuses it)",
}


def _compile_error(message: str) -> str:
    """MuJoCo's compile error as one line naming the link and the fix."""
    link = re.search(r"Element name '([^']*)'", message)
    for key, words in _UNPHYSICAL.items():
        if key in message and link:
            return (f"its link '{link.group(1)}' has {words}; correct that <inertia> in the URDF, "
                    "or use the Pinocchio plant")
    return f"MuJoCo cannot compile it ({message})"


def _first(exc: Exception) -> str:
    return " ".join(str(exc).split()).rstrip(".")


#: the joints MuJoCo's URDF importer makes of a planar one named J: J_TX, J_TY, J_RZ (two
#: slides and a hinge about the plane's normal)
PLANAR_PARTS = ("_TX", "_TY", "_TZ", "_RX", "_RY", "_RZ")


def _weld(spec, joint_name: str, robot_name: str) -> None:
    """Delete a locked joint (its body is welded at angle 0) and the equalities naming it.

    A planar joint is three joints in MuJoCo (:data:`PLANAR_PARTS`): all three are deleted,
    as Pinocchio's lock welds the link at the joint's neutral pose.
    """
    import mujoco

    joint = spec.joint(joint_name)
    parts = [joint] if joint is not None else [
        j for j in spec.joints if j.name.startswith(joint_name)
        and j.name[len(joint_name):] in PLANAR_PARTS]
    if not parts:
        raise MujocoImportError(robot_name, f"its locked joint '{joint_name}' is not in MuJoCo's model")
    names = {joint_name, *(j.name for j in parts)}
    for equality in list(spec.equalities):
        if equality.type == mujoco.mjtEq.mjEQ_JOINT and ({equality.name1, equality.name2} & names):
            spec.delete(equality)
    for part in parts:
        spec.delete(part)


def _drop_joint_equalities(spec) -> tuple[str, ...]:
    """Delete the joint equalities (a ``<mimic>`` of kept joints); return the joints that had one.

    Pinocchio's URDF model has no mimic constraint: each joint moves on its own. Kept, the
    equality would make MuJoCo simulate another arm than the one the controller models.
    """
    import mujoco

    followers = []
    for equality in list(spec.equalities):
        if equality.type == mujoco.mjtEq.mjEQ_JOINT:
            followers.append(equality.name1)
            spec.delete(equality)
    return tuple(followers)


def joint_map(robot: RobotModel, model) -> JointMap:
    """Map the RobotModel's joints (by name) onto MuJoCo's qpos and dofs.

    Raises:
        MujocoImportError: a joint is missing in MuJoCo, of another kind, or MuJoCo has more.
    """
    import mujoco

    q_index, qpos_index, continuous, dofs = [], [], [], []
    for joint in robot.model.joints[1:]:
        name = robot.model.names[joint.id]
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0 or joint.nv != 1 or joint.nq not in (1, 2):
            what = "missing" if jid < 0 else f"of kind {joint.shortname()} (nq {joint.nq}, nv {joint.nv})"
            raise MujocoImportError(robot.name, f"joint '{name}' is {what} in MuJoCo's import "
                                    "(lock it, or use the Pinocchio plant)")
        kind = model.jnt_type[jid]
        prismatic = joint.shortname() in PRISMATIC_KINDS
        expected = mujoco.mjtJoint.mjJNT_SLIDE if prismatic else mujoco.mjtJoint.mjJNT_HINGE
        if kind != expected:
            raise MujocoImportError(robot.name, f"joint '{name}' is a {joint.shortname()} in "
                                    f"Pinocchio but MuJoCo made it type {int(kind)}")
        q_index.append(joint.idx_q)
        qpos_index.append(model.jnt_qposadr[jid])
        continuous.append(joint.nq == 2)
        dofs.append(model.jnt_dofadr[jid])
    if model.nv != robot.nv:
        raise MujocoImportError(robot.name, f"MuJoCo's import has {model.nv} degrees of freedom "
                                f"where Pinocchio's model has {robot.nv}")
    return JointMap(np.array(q_index), np.array(qpos_index), np.array(continuous, dtype=bool),
                    np.array(dofs))


def _groups_mujoco(model, data, joints: JointMap) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """(mass, COM, inertia about the COM, world axes) of each joint's welded body group.

    Group 0 is the fixed base; group k + 1 moves with the k-th velocity coordinate. A payload
    body (:data:`PAYLOAD_LINK`) is left out: the RobotModel does not carry it.
    """
    by_dof = {int(d): k + 1 for k, d in enumerate(joints.dof_index)}
    n = joints.dof_index.size + 1
    group = np.zeros(model.nbody, dtype=int)
    for body in range(1, model.nbody):
        weld = model.body_weldid[body]
        group[body] = 0 if weld == 0 else by_dof[int(model.jnt_dofadr[model.body_jntadr[weld]])]
    mass, com, inertia = np.zeros(n), np.zeros((n, 3)), np.zeros((n, 3, 3))
    import mujoco

    payload = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, PAYLOAD_LINK)
    bodies = [b for b in range(1, model.nbody) if b != payload]      # the arm only
    for body in bodies:
        mass[group[body]] += model.body_mass[body]
        com[group[body]] += model.body_mass[body] * data.xipos[body]
    com /= np.where(mass > 0, mass, 1.0)[:, None]
    for body in bodies:
        R = data.ximat[body].reshape(3, 3)
        r = data.xipos[body] - com[group[body]]
        inertia[group[body]] += R @ np.diag(model.body_inertia[body]) @ R.T \
            + model.body_mass[body] * (r @ r * np.eye(3) - np.outer(r, r))
    return [(float(mass[k]), com[k], inertia[k]) for k in range(n)]


def _groups_pinocchio(robot: RobotModel, q: np.ndarray) -> list[tuple[float, np.ndarray, np.ndarray]]:
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    out = []
    for jid, inertia in enumerate(robot.model.inertias):
        placement = data.oMi[jid]
        R = placement.rotation
        out.append((inertia.mass, placement.act(inertia.lever),
                    R @ inertia.inertia @ R.T))
    return out


def check_inertias(robot: RobotModel, imported: MujocoImport) -> None:
    """Compare MuJoCo's import with Pinocchio's model at the neutral configuration.

    Per joint (and for the fixed base): the mass [kg], centre of mass [m] and rotational
    inertia about it [kg·m²] of the bodies it carries, in world axes; and the end-effector
    position [m]; a payload body is left out. Tolerance: 1e-9 relative plus 1e-9 absolute (the
    inertia floor included).

    Raises:
        MujocoImportError: the first quantity that disagrees, with both values.
    """
    import mujoco

    model, joints = imported.model, imported.joints
    data = mujoco.MjData(model)
    q = robot.neutral()
    _set_qpos(data.qpos, q, joints)
    mujoco.mj_kinematics(model, data)
    theirs = _groups_mujoco(model, data, joints)
    ours = _groups_pinocchio(robot, q)
    labels = ["the fixed base"] + [f"joint '{n}'" for n in robot.joint_names]
    for label, (m0, c0, I0), (m1, c1, I1) in zip(labels, ours, theirs):
        for what, a, b, needed in (("mass [kg]", m0, m1, True),
                                   ("centre of mass [m]", c0, c1, m0 > _CHECK_ATOL),
                                   ("inertia [kg·m²]", I0, I1, True)):
            a, b = np.asarray(a, float), np.asarray(b, float)
            if needed and np.max(np.abs(a - b)) > _CHECK_ATOL + _CHECK_RTOL * np.max(np.abs(a)):
                raise MujocoImportError(
                    robot.name, f"MuJoCo's import disagrees with Pinocchio on the {what} carried by "
                    f"{label}: {np.round(b, 9).tolist()} vs {np.round(a, 9).tolist()} "
                    "(a MuJoCo URDF-import bug, e.g. mujoco #3559; update mujoco)")
    ee_pin, ee_mj = robot.ee_position(q), data.xpos[imported.ee_body]
    if np.max(np.abs(ee_pin - ee_mj)) > _CHECK_ATOL:
        raise MujocoImportError(robot.name, f"the end-effector is at {np.round(ee_mj, 9).tolist()} "
                                f"in MuJoCo, {np.round(ee_pin, 9).tolist()} in Pinocchio")


def _set_qpos(qpos: np.ndarray, q: np.ndarray, joints: JointMap) -> None:
    """Write Pinocchio's q into MuJoCo's qpos (continuous joints: θ = atan2(sin, cos))."""
    for start, address, continuous in zip(joints.q_index, joints.qpos_index, joints.continuous):
        qpos[address] = math.atan2(q[start + 1], q[start]) if continuous else q[start]
