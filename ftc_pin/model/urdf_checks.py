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
(I1 + I2 >= I3) of a rigid body. An ``<inertial>`` without ``<inertia>`` (the
URDF requires it; urdfdom complains and Pinocchio keeps the mass) is written
out as the point mass Pinocchio reads, with a warning
(:func:`fill_point_masses`; the MuJoCo plant reads the same).
"""

from __future__ import annotations

import math
import re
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


class MasslessJointsKept(NoInertia):
    """``--lock`` (the user's whole choice of locks) leaves joints that move no mass."""

    def __init__(self, source: str, joints, links, lock):
        from ftc_pin.exceptions import RobotDescriptionError

        self.source, self.joints, self.links = source, list(joints), list(links)
        many = len(self.joints) > 1
        shown = ", ".join(self.links[:6]) + (" ..." if len(self.links) > 6 else "")
        fix = ",".join([x for x in lock if x.lower() != "none"] + self.joints)
        RobotDescriptionError.__init__(
            self,
            f"'{source}': joint{'s' if many else ''} {', '.join(self.joints)} "
            f"move{'' if many else 's'} no mass ({'links' if len(self.links) > 1 else 'link'} "
            f"without <inertial>: {shown or 'none: no inertia about the axis'}), so "
            f"{'they' if many else 'it'} cannot be controlled, and --lock replaces the rule that "
            f"locks such joints: add {'them' if many else 'it'} to --lock (--lock {fix}), or give "
            "those links an <inertial>.")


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
        inertia_warnings: links whose inertia is out of proportion with their size
            (:func:`implausible_inertias`): logged as intake warnings.
    """

    path: Path
    text: str
    robot_name: str
    mimic: dict
    no_inertial: tuple
    link_mass: dict
    warnings: tuple = ()
    inertia_warnings: tuple = ()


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
    root, text, foreign = parse_urdf_xml(text, path)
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
    warnings: list[str] = [foreign] if foreign else []
    link_mass = check_physical(root, path.stem, warnings)
    problems = urdf_value_problems(root)   # limits, words: what urdfdom would read as 0 or accept
    if problems:
        raise MalformedUrdf(str(path), "; ".join(problems[:3])
                            + (" ..." if len(problems) > 3 else ""),
                            "Fix these values in the URDF.")
    filled = _fill_limits(root, warnings)   # urdfdom refuses a <limit> without effort or velocity
    point = fill_point_masses(root)       # urdfdom prints "Could not parse inertial element"
    if point:
        warnings.append(f"link{'s' if len(point) > 1 else ''} {', '.join(point[:6])}"
                        f"{' ...' if len(point) > 6 else ''}: <inertial> without <inertia>, read "
                        f"as {'point masses' if len(point) > 1 else 'a point mass'} (no rotational "
                        "inertia, as Pinocchio reads it); give each an <inertia ixx=… iyy=… izz=…/>")
    if filled or point:
        text = ElementTree.tostring(root, encoding="unicode")
    mimic = {j.get("name", "?"): m.get("joint", "?")
             for j in root.findall("joint") if (m := j.find("mimic")) is not None}
    no_inertial = tuple(link.get("name", "?") for link in root.findall("link")
                        if link.find("inertial") is None)
    return UrdfText(path=path, text=text, robot_name=root.get("name", ""), mimic=mimic,
                    no_inertial=no_inertial, link_mass=link_mass,
                    warnings=tuple(warnings), inertia_warnings=tuple(implausible_inertias(root)))


#: File stems that say nothing about the arm (``model.urdf``): it is shown by its <robot name>.
GENERIC_STEMS = frozenset({"model", "robot", "urdf", "description", "robot_description",
                           "urdf_model", "robot_model", "default", "main", "output", "out",
                           "untitled", "generated", "export", "exported"})


def arm_label(path, robot_name: str | None = None) -> str:
    """The name an arm read from ``path`` is shown and recorded by.

    The file's stem, unless it is generic (:data:`GENERIC_STEMS`: ``model.urdf``,
    ``robot.urdf``): then the ``<robot name>`` (``robot_name``, or read from the file when
    None), when it has one that is not generic too.
    """
    stem = Path(path).stem
    if stem.lower() not in GENERIC_STEMS:
        return stem
    if robot_name is None:
        robot_name = _robot_name_in(Path(path))
    name = " ".join(robot_name.split())
    return name if name and name.lower() not in GENERIC_STEMS else stem


def _robot_name_in(path: Path) -> str:
    """The ``<robot name>`` of a file, read without parsing it ("" when there is none)."""
    try:
        head = path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return ""
    match = re.search(r"<robot\b[^>]*?\sname\s*=\s*[\"']([^\"']*)[\"']", _COMMENT.sub("", head))
    return match.group(1) if match else ""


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
    """What in ``root`` shows an unexpanded xacro file ("" when nothing).

    An element or attribute in the xacro namespace, or a ``${…}`` / ``$(…)`` substitution in
    an attribute value: the document, not the word "xacro" in a comment or an error.
    """
    for element in root.iter():
        if not isinstance(element.tag, str):
            continue
        if _in_xacro_namespace(element.tag):
            return f"element <xacro:{element.tag.split('}')[-1]}>"
        for key, value in element.attrib.items():
            if _in_xacro_namespace(key):
                return f"attribute xacro:{key.split('}')[-1]} on <{element.tag}>"
            if "${" in value or "$(" in value:
                return f"{key}=\"{value}\" on <{element.tag}>"
    return ""


def _in_xacro_namespace(name: str) -> bool:
    """True for an ElementTree name ``{uri}local`` whose namespace is xacro's (…/wiki/xacro)."""
    return name.startswith("{") and "xacro" in name[1:name.find("}")].lower()


#: Namespace URIs ftc_pin gives prefixes a file uses without declaring (a number each).
FOREIGN_NAMESPACE = "urn:ftc-pin:undeclared-prefix:"

_COMMENT = re.compile(r"<!--.*?-->|<!\[CDATA\[.*?\]\]>", re.S)
_XACRO_TEXT = (
    (re.compile(r"<\s*xacro:([A-Za-z_][\w.-]*)"), "element <xacro:{}>"),
    (re.compile(r"\sxacro:([A-Za-z_][\w.-]*)\s*="), "attribute xacro:{}"),
    (re.compile(r"=\s*[\"']([^\"']*\$[({][^\"']*)[\"']"), "the substitution \"{}\""),
)


def _xacro_in_text(text: str) -> str:
    """What in the text of a file XML cannot parse shows an unexpanded xacro file ("" if nothing).

    xacro elements, attributes or substitutions; comments and CDATA left out, and the
    ``xmlns:xacro`` declaration xacro's own output keeps: a file "autogenerated by xacro"
    (its comment says so) that is broken otherwise is not called a xacro file.
    """
    body = _COMMENT.sub("", text)
    for pattern, what in _XACRO_TEXT:
        match = pattern.search(body)
        if match:
            return what.format(match.group(1)[:60])
    return ""


@dataclass
class _Prefixes:
    """What a namespace-blind pass over a file found: prefixes used and declared, where the root is."""

    used: dict          # {prefix: [elements, attributes]}
    declared: set       # prefixes declared by some xmlns:prefix
    root_end: int = -1  # byte offset just after the root element's name


def _scan_prefixes(data: bytes) -> _Prefixes:
    """The prefixes ``data`` uses on elements and attributes (expat without namespaces).

    Stops quietly at the first error of another kind: what was seen before it is returned.
    """
    from xml.parsers import expat

    found = _Prefixes({}, set())
    parser = expat.ParserCreate()   # no namespace_separator: an unbound prefix is no error

    def start(name, attrs):
        if found.root_end < 0:
            found.root_end = parser.CurrentByteIndex + 1 + len(name.encode("utf-8"))
        if ":" in name:
            found.used.setdefault(name.split(":", 1)[0], [0, 0])[0] += 1
        for key in attrs:
            if key.startswith("xmlns:"):
                found.declared.add(key[len("xmlns:"):])
            elif ":" in key:
                found.used.setdefault(key.split(":", 1)[0], [0, 0])[1] += 1

    parser.StartElementHandler = start
    try:
        parser.Parse(data, True)
    except expat.ExpatError:
        pass
    return found


def parse_urdf_xml(text: str, path) -> tuple:
    """(root element, the text to hand on, a warning or "") of a URDF's ``text``.

    Prefixes the file uses and never declares (``drake:acceleration="…"``, ``<gz:plugin>``:
    extensions of other tools) are declared on the root element with a namespace of their
    own (:data:`FOREIGN_NAMESPACE`), so the file parses, the text handed on (Pinocchio,
    MuJoCo) is that declared text, and ROS tools' practice holds: foreign extensions are
    ignored, said in one warning. A file that is not well-formed otherwise, or that is an
    unexpanded xacro file (its markup says so), is refused.

    Raises:
        MalformedUrdf: naming the XML error, or saying the file is xacro.
    """
    try:
        return ElementTree.fromstring(text), text, ""
    except ElementTree.ParseError as exc:
        error = exc
    xacro = _xacro_in_text(text)
    if xacro:
        raise MalformedUrdf(str(path), f"it is an unexpanded xacro file ({xacro}; {error})",
                            _XACRO_FIX) from error
    data = text.encode("utf-8", errors="replace")
    found = _scan_prefixes(data)
    missing = sorted(set(found.used) - found.declared - {"xml", "xmlns"})
    if "unbound prefix" not in str(error) or not missing or found.root_end < 0:
        raise MalformedUrdf(str(path), f"not well-formed XML ({error})") from error
    declare = "".join(f' xmlns:{p}="{FOREIGN_NAMESPACE}{i}"' for i, p in enumerate(missing, 1))
    declared = (data[:found.root_end] + declare.encode("utf-8")
                + data[found.root_end:]).decode("utf-8")
    try:
        root = ElementTree.fromstring(declared)
    except ElementTree.ParseError as exc:    # the same line numbers: only the root tag grew
        raise MalformedUrdf(str(path), f"not well-formed XML ({exc})") from exc
    elements = sum(found.used[p][0] for p in missing)
    attributes = sum(found.used[p][1] for p in missing)
    counts = ", ".join(f"{n} {word}{'s' if n != 1 else ''}" for n, word in
                       ((elements, "element"), (attributes, "attribute")) if n)
    return root, declared, (
        f"XML namespace prefix{'es' if len(missing) > 1 else ''} {', '.join(missing)} used but "
        f"never declared ({counts}): another tool's extensions, ignored (declare "
        f"xmlns:{missing[0]}=\"…\" in <robot> to silence this)")


def fill_point_masses(root) -> list[str]:
    """Give each ``<inertial>`` without ``<inertia>`` a zero one; return those links' names.

    The URDF requires the element; urdfdom prints "Inertial element must have inertia element"
    and Pinocchio keeps the mass with no rotational inertia (a point mass at the origin), which
    is what this writes out, so every reader (Pinocchio, the MuJoCo plant) sees the same link.
    """
    out = []
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is not None and inertial.find("inertia") is None:
            ElementTree.SubElement(inertial, "inertia", {k: "0" for k in (
                "ixx", "ixy", "ixz", "iyy", "iyz", "izz")})
            out.append(link.get("name", "?"))
    return out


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


#: A link's radius of gyration above this multiple of its size R is implausible. A rigid body
#: has k ≤ R exactly (:func:`implausible_inertias`); the factor 2 leaves room for a size the
#: file understates (a collision shape smaller than the part, mass in a motor off the axis).
GYRATION_FACTOR = 2.0
#: The bound on a radius of gyration [m] when the link's size is not known from the file
#: (meshes, or no geometry: the child joints give a lower bound only). An industrial arm's
#: links are at most about 1 m long, so their k is well under 1 m; 2 m no manipulator link
#: reaches, and issue 37's forearm (k = 4.2 m) is far past it.
GYRATION_ABSOLUTE = 2.0
#: An inertia beyond the bound by less than this [kg·m²] is not said. URDFs put placeholder
#: inertias (1e-3, 1e-2 kg·m²) on sensor frames, finger phalanges and virtual links of a few
#: grams: out of proportion, but too small to move an arm's torques (a forearm's is 0.01–1
#: kg·m²; issue 37's 128 kg·m² is 98 kg·m² beyond its bound).
INERTIA_NEGLIGIBLE = 0.01


def implausible_inertias(root) -> list[str]:
    """One warning per link whose inertia is out of proportion with its size (issue 37, class 5).

    A body's radius of gyration about its centre of mass, k = sqrt(I_max / m) with I_max its
    largest principal moment, is at most the distance R from the centre of mass to the
    body's farthest point (I = Σ m_i r_i² ≤ m R²). R is estimated from what the file says
    of the link's extent, each measured from the ``<inertial>`` origin: the link's frame
    (its parent joint's axis), its child joints' origins and its primitive
    ``<visual>``/``<collision>`` shapes (box, cylinder, sphere, capsule: their origin plus
    their bounding radius). The rule, generous for a mass the
    geometry does not show (a simplified collision shape, a motor):

        k > GYRATION_FACTOR · R                           (primitive shapes only: the
                                                           link's extent is known),
        k > max(GYRATION_FACTOR · R, GYRATION_ABSOLUTE)   (meshes, or no geometry: R from
                                                           child joints is a lower bound).

    A link is said only when its inertia matters: some joint moves it (not the base, nor a
    link fixed to it), and I_max exceeds m·bound² by more than :data:`INERTIA_NEGLIGIBLE`.
    A forearm of 7.4 kg with 128 kg·m² (k = 4.2 m) 0.3 m long is flagged either way; the
    paper's arm (point masses) and the 76 example-robot-data URDFs are not.
    """
    links = {link.get("name", "?"): link for link in root.findall("link")}
    children: dict[str, list] = {}
    parent_of: dict[str, tuple] = {}
    for joint in root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is not None:
            origin = joint.find("origin")
            xyz = _xyz(None if origin is None else origin.get("xyz"))
            children.setdefault(parent.get("link", "?"), []).append((xyz, 0.0))
            if child is not None:
                parent_of[child.get("link", "?")] = (parent.get("link", "?"), joint.get("type"))
    out = []
    for name, link in links.items():
        inertial = link.find("inertial")
        if inertial is None or not _moved(name, parent_of):
            continue
        try:
            mass = float(inertial.find("mass").get("value"))  # type: ignore[union-attr]
            el = inertial.find("inertia")
            vals = {k: float(el.get(k, "0")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        except (AttributeError, TypeError, ValueError):
            continue
        if not mass > 0:
            continue
        inertia = np.array([[vals["ixx"], vals["ixy"], vals["ixz"]],
                            [vals["ixy"], vals["iyy"], vals["iyz"]],
                            [vals["ixz"], vals["iyz"], vals["izz"]]])
        if not np.all(np.isfinite(inertia)):
            continue
        i_max = float(np.linalg.eigvalsh(inertia)[-1])
        if i_max <= 0:
            continue
        gyration = math.sqrt(i_max / mass)
        origin = inertial.find("origin")
        com = _xyz(None if origin is None else origin.get("xyz"))
        shapes, meshes = _shapes(link)
        points = [(np.zeros(3), 0.0)] + children.get(name, []) + shapes   # its joint's frame
        size = max((float(np.linalg.norm(p - com)) + r for p, r in points), default=0.0)
        known = bool(shapes) and not meshes
        bound = GYRATION_FACTOR * size if known else max(GYRATION_FACTOR * size,
                                                         GYRATION_ABSOLUTE)
        if gyration > bound and i_max - mass * bound ** 2 > INERTIA_NEGLIGIBLE:
            out.append(_inertia_warning(name, mass, i_max, size, bound, known))
    return out


def _moved(link: str, parent_of: dict) -> bool:
    """Whether a joint that is not fixed lies between ``link`` and the root (a cycle: False)."""
    seen = set()
    while link in parent_of and link not in seen:
        seen.add(link)
        link, kind = parent_of[link]
        if kind != "fixed":
            return True
    return False


def _inertia_warning(name: str, mass: float, i_max: float, size: float, bound: float,
                     known: bool) -> str:
    """The intake line of one implausible inertia: the numbers, the bound and the fix."""
    gyration = math.sqrt(i_max / mass)
    extent = (f"{GYRATION_FACTOR:g} × the link's size {size:.3g} m (its frame, child joints "
              "and shapes from its centre of mass)" if known else
              f"{bound:.3g} m (the link's size is not known from the file: meshes or no "
              "geometry)")
    return (f"link '{name}' has an implausible inertia: {mass:.4g} kg with a largest "
            f"principal moment of {i_max:.4g} kg·m² is a radius of gyration sqrt(I/m) = "
            f"{gyration:.3g} m, more than {extent}; check the URDF's <inertial> of '{name}' "
            f"(<inertia> in kg·m² about the centre of mass: at most m·R² = "
            f"{mass * bound ** 2:.3g} kg·m² here; a value "
            "meant in kg·mm² or g·mm² is a common slip), or the run's torques will be out of proportion")


def _xyz(text: str | None) -> np.ndarray:
    try:
        values = np.array([float(x) for x in (text or "0 0 0").split()])
    except ValueError:
        return np.zeros(3)
    return values if values.shape == (3,) and np.all(np.isfinite(values)) else np.zeros(3)


def _shapes(link) -> tuple[list, bool]:
    """([(centre, bounding radius)] of the link's primitive shapes, whether it has meshes)."""
    shapes, meshes = [], False
    for tag in ("visual", "collision"):
        for element in link.findall(tag):
            geometry = element.find("geometry")
            if geometry is None:
                continue
            origin = element.find("origin")
            centre = _xyz(None if origin is None else origin.get("xyz"))
            radius = _bounding_radius(geometry)
            if radius is None:
                meshes = meshes or geometry.find("mesh") is not None
            else:
                shapes.append((centre, radius))
    return shapes, meshes


def _bounding_radius(geometry) -> float | None:
    """The radius of the sphere about its origin that holds a primitive shape (None: a mesh)."""
    try:
        if (box := geometry.find("box")) is not None:
            return 0.5 * float(np.linalg.norm(_xyz(box.get("size"))))
        if (sphere := geometry.find("sphere")) is not None:
            return float(sphere.get("radius"))
        for kind in ("cylinder", "capsule"):
            if (shape := geometry.find(kind)) is not None:
                r, half = float(shape.get("radius")), 0.5 * float(shape.get("length"))
                return math.hypot(r, half) if kind == "cylinder" else r + half
    except (TypeError, ValueError):
        return 0.0
    return None


__all__ = ["FOREIGN_NAMESPACE", "GENERIC_STEMS", "GYRATION_ABSOLUTE", "GYRATION_FACTOR",
           "INERTIA_NEGLIGIBLE", "MasslessJointsKept", "NoInertia", "NotSerialArm",
           "PhysicallyInvalid", "UrdfText",
           "arm_label", "check_physical", "implausible_inertias", "parse_urdf_xml", "read_urdf"]
