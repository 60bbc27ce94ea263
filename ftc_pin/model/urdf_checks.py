"""What a URDF file says before Pinocchio builds it: well-formedness and physical validity.

Pinocchio's parser accepts descriptions that no physical arm has: a NaN mass
is silently dropped, a negative mass gives a mass matrix of -1e94, a zero
joint axis gives M = 0. :func:`read_urdf` parses the file once (the text is
handed on to ``pin.buildModelFromXML``) and :func:`check_physical` refuses,
naming the link or joint,

* a link whose ``<mass>`` is not finite or is negative;
* a link whose inertia tensor has a non-finite entry or is not positive
  semi-definite (an eigenvalue below -1e-9 of its largest and below
  -1e-7 kg·m²); a point mass (zero tensor, positive mass) is valid: the
  paper's arm is one;
* a revolute, continuous or prismatic joint whose ``<axis>`` is zero or not finite.

The checks read the XML, so messages use the URDF's own names. They also
collect what :mod:`ftc_pin.model.intake` needs from the text alone: mimic
joints, links without ``<inertial>`` and warnings for what real files often
carry and Pinocchio runs with: negligible negative eigenvalues (above
-1e-7 kg·m²) and principal moments violating the triangle inequality
(I1 + I2 >= I3) of a rigid body.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

import numpy as np

from ftc_pin._validation import urdf_value_problems
from ftc_pin.exceptions import (  # noqa: F401  (NoInertia, NotSerialArm, PhysicallyInvalid: re-exported)
    FloatingBase,
    MalformedUrdf,
    NoInertia,
    NotSerialArm,
    PhysicallyInvalid,
    UrdfNotFound,
)

_MOVING = ("revolute", "continuous", "prismatic")


@dataclass(frozen=True)
class UrdfText:
    """A URDF read once: its text, its XML tree and what the checks collected.

    Attributes:
        path: the file.
        text: its contents (handed to ``pin.buildModelFromXML``).
        robot_name: the ``<robot name>``.
        mimic: {mimic joint: the joint it follows}.
        no_inertial: links without an ``<inertial>`` element, in file order.
        link_mass: {link: mass [kg]} of the links that have one.
        warnings: sentences about values that are accepted but not quite physical.
    """

    path: Path
    text: str
    robot_name: str
    mimic: dict
    no_inertial: tuple
    link_mass: dict
    warnings: tuple = ()


def read_urdf(path) -> UrdfText:
    """Read and parse ``path`` once; refuse non-URDFs, floating bases and unphysical values.

    Raises:
        UrdfNotFound, MalformedUrdf, FloatingBase, PhysicallyInvalid.
    """
    shown = str(path)   # as given: Path() would turn 'http://x' into 'http:/x'
    if "://" in shown and not Path(shown).is_file():
        raise UrdfNotFound(shown, "URLs are not fetched: download the file and pass its local "
                                  "path, or use --robot NAME for an example-robot-data arm.")
    path = Path(path)
    if not path.is_file():
        raise UrdfNotFound(shown)
    text = path.read_text(encoding="utf-8", errors="replace")
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as exc:
        if "xacro" in text:
            raise MalformedUrdf(str(path), f"it is an unexpanded xacro file ({exc})",
                                _XACRO_FIX) from exc
        raise MalformedUrdf(str(path), f"not well-formed XML ({exc})") from exc
    if root.tag != "robot":
        raise MalformedUrdf(str(path), f"root element is <{root.tag}>, expected <robot>")
    xacro = _xacro_marks(root)
    if xacro:
        raise MalformedUrdf(str(path), f"it is an unexpanded xacro file ({xacro})", _XACRO_FIX)
    for joint in root.iter("joint"):   # a planar joint is refused after the locks (it may be locked)
        if joint.get("type") == "floating":
            raise FloatingBase(path.stem, joint.get("name", "?"))
        if joint.get("type") in ("revolute", "prismatic") and joint.find("limit") is None:
            raise MalformedUrdf(str(path), f"joint '{joint.get('name', '?')}' is "
                                f"{joint.get('type')} but has no <limit>",
                                _limit_fix(joint.get("name", "?"), joint.get("type")))
    warnings: list[str] = []
    link_mass = check_physical(root, path.stem, warnings)
    problems = urdf_value_problems(root)   # limits, words: what urdfdom would read as 0 or accept
    if problems:
        raise MalformedUrdf(str(path), "; ".join(problems[:3])
                            + (" ..." if len(problems) > 3 else ""),
                            "Fix these values in the URDF.")
    if _fill_limits(root, warnings):   # urdfdom refuses a <limit> without effort or velocity
        text = ElementTree.tostring(root, encoding="unicode")
    mimic = {j.get("name", "?"): m.get("joint", "?")
             for j in root.findall("joint") if (m := j.find("mimic")) is not None}
    no_inertial = tuple(link.get("name", "?") for link in root.findall("link")
                        if link.find("inertial") is None)
    return UrdfText(path=path, text=text, robot_name=root.get("name", ""), mimic=mimic,
                    no_inertial=no_inertial, link_mass=link_mass,
                    warnings=tuple(warnings))


def _limit_fix(name: str, kind: str | None) -> str:
    """How to give joint ``name`` (revolute or prismatic) the <limit> urdfdom requires."""
    if kind == "prismatic":
        return (f"Add <limit effort=\"…\" velocity=\"…\" lower=\"…\" upper=\"…\"/> to joint "
                f"'{name}' (N, m/s, m), or make it fixed if it does not move.")
    return (f"Add <limit effort=\"…\" velocity=\"…\" lower=\"…\" upper=\"…\"/> to joint '{name}' "
            "(N·m, rad/s, rad), or make it type=\"continuous\" if it turns without end.")


_XACRO_FIX = ("Expand it to a URDF first (`xacro robot.urdf.xacro > robot.urdf`, from ROS's xacro "
              "package) and pass that file.")


def _xacro_marks(root) -> str:
    """What in ``root`` shows an unexpanded xacro file ("" when nothing): xacro elements or ${...}."""
    for element in root.iter():
        if isinstance(element.tag, str) and "xacro" in element.tag:
            return f"element <{element.tag.split('}')[-1]}> of the xacro namespace"
        for key, value in element.attrib.items():
            if "${" in value or "$(" in value:
                return f"{key}=\"{value}\" on <{element.tag}>"
    return ""


def _fill_limits(root, warnings: list) -> bool:
    """Give a ``<limit>`` without effort (or velocity) a 0, "missing", with a warning; True if any.

    urdfdom refuses such a joint outright; the intake treats a zero effort limit
    as missing (estimated, or ``--effort-limit``), which is what the file means.
    """
    changed = False
    for joint in root.findall("joint"):
        limit = joint.find("limit")
        if limit is None or joint.get("type") not in _MOVING:
            continue
        absent = [key for key in ("effort", "velocity") if limit.get(key) is None]
        for key in absent:
            limit.set(key, "0")
        if absent:
            changed = True
            warnings.append(f"joint '{joint.get('name', '?')}': <limit> has no "
                            f"{' and no '.join(absent)}; read as missing"
                            + (" (the effort limit is estimated, or give --effort-limit)"
                               if "effort" in absent else ""))
    return changed


def _floats(text: str | None, default: str, count: int, source: str, what: str, name: str):
    try:
        values = np.array([float(x) for x in (text if text is not None else default).split()])
    except ValueError as exc:
        raise PhysicallyInvalid(source, what, name,
                                f"has a value that is not a finite number ({exc})") from exc
    if values.size != count:
        raise PhysicallyInvalid(source, what, name, f"needs {count} numbers, has {values.size}")
    return values


def check_physical(root, source: str, warnings: list | None = None) -> dict:
    """Refuse unphysical masses, inertias and axes (module docstring); return {link: mass}.

    Args:
        root: the ``<robot>`` element.
        source: a label for messages (the file's stem).
        warnings: a list that receives the accepted oddities (module docstring).

    Raises:
        PhysicallyInvalid: naming the first offending link or joint.
    """
    masses = {}
    for link in root.findall("link"):
        name = link.get("name", "?")
        inertial = link.find("inertial")
        if inertial is None:
            continue
        mass_el = inertial.find("mass")
        mass = _floats(None if mass_el is None else mass_el.get("value"), "0", 1, source, "link",
                       name)[0]
        if not np.isfinite(mass):
            raise PhysicallyInvalid(source, "link", name, f"has a mass of {mass}, not a finite number")
        if mass < 0:
            raise PhysicallyInvalid(source, "link", name, f"has a negative mass ({mass:g} kg)")
        masses[name] = float(mass)
        el = inertial.find("inertia")
        keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        vals = {}
        for k in keys:
            vals[k] = _floats(None if el is None else el.get(k), "0", 1, source, "link", name)[0]
        if not all(np.isfinite(v) for v in vals.values()):
            raise PhysicallyInvalid(source, "link", name,
                                    f"has an inertia entry that is not a finite number ({vals})")
        inertia = np.array([[vals["ixx"], vals["ixy"], vals["ixz"]],
                            [vals["ixy"], vals["iyy"], vals["iyz"]],
                            [vals["ixz"], vals["iyz"], vals["izz"]]])
        eig = np.linalg.eigvalsh(inertia)
        scale = max(float(np.abs(eig).max()), 1e-300)
        if eig[0] < -1e-9 * scale and eig[0] < -1e-7:
            raise PhysicallyInvalid(source, "link", name,
                                    f"has an inertia tensor that is not positive semi-definite "
                                    f"(eigenvalues {np.array2string(eig, precision=3)} kg·m²)")
        if warnings is not None and eig[0] < -1e-9 * scale:
            warnings.append(f"link '{name}': inertia slightly indefinite (eigenvalue {eig[0]:.2g} "
                            "kg·m², accepted)")
        elif warnings is not None and eig[0] + eig[1] < eig[2] - 1e-6 * scale:
            warnings.append(f"link '{name}': principal moments violate the triangle inequality "
                            f"({np.array2string(eig, precision=3)} kg·m², accepted)")
    for joint in root.findall("joint"):
        if joint.get("type") not in _MOVING:
            continue
        name = joint.get("name", "?")
        axis_el = joint.find("axis")
        axis = _floats(None if axis_el is None else axis_el.get("xyz"), "1 0 0", 3, source, "joint",
                       name)
        if not np.all(np.isfinite(axis)) or np.linalg.norm(axis) < 1e-12:
            raise PhysicallyInvalid(source, "joint", name,
                                    f"has the axis {axis.tolist()}, a zero vector (no direction)")
    return masses


__all__ = ["NoInertia", "NotSerialArm", "PhysicallyInvalid", "UrdfText", "check_physical",
           "read_urdf"]
