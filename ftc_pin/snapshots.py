"""Off-screen rendering of arm poses: PNG snapshots, a self-contained replay page, contact sheets.

The scene is a meshcat scene built without a meshcat server: the commands that
``meshcat.Visualizer`` would send are built (or recorded) in Python and
embedded, with meshcat's JavaScript, into one static HTML page. One headless
Chromium is launched per call and driven over the DevTools protocol on a pipe
(``--remote-debugging-pipe``: no TCP port, no server process); the page steps
through the poses and returns each frame from the WebGL canvas, so rendering
N poses costs one browser start plus N renders. WebGL runs on the CPU through
SwiftShader (DESIGN.md §4). The browser's whole process group is killed and
its temporary profile removed when a call ends, whether it succeeded or not.

Geometry:

* arms with visual geometry (example-robot-data arms, URDFs with meshes) are
  drawn with their meshes: Collada (.dae) files are read here into binary
  triangle meshes, one per material (meshcat 0.3.2's own DAE path is slow
  and drops multi-material parts, e.g. most of the UR5), checked against the
  vertices Pinocchio loaded; other meshes and primitives go through
  Pinocchio's ``MeshcatVisualizer`` loader;
* arms without (the paper's point-mass 2-link URDF) are drawn with simple
  geometry computed from Pinocchio kinematics: a cylinder per link between
  consecutive joint origins (and to the end-effector frame), a short cylinder
  along each joint axis, and a sphere at the centre of mass of every body
  that has mass.

The camera frames the arm automatically from the drawn geometry (hull points
of the meshes, boxes of the simple shapes) over all the given poses
(:func:`auto_camera`); a :class:`Camera` overrides it. Nothing reaches the
network: the page has no external reference, and Chromium runs with
background networking disabled and every host name resolving to nothing.
"""

from __future__ import annotations

import base64
import fcntl
import functools
import io
import json
import logging
import os
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import uuid
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .exceptions import BrowserNotFound, InvalidParameter, RenderError

logger = logging.getLogger(__name__)

__all__ = [
    "Camera",
    "auto_camera",
    "contact_sheet",
    "find_browser",
    "render_html",
    "render_poses",
    "snapshot",
    "write_replay_html",
    "write_run_snapshots",
]

BROWSER_ENV = "FTC_PIN_BROWSER"
_BROWSER_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable",
                  "chrome")
_INSTALL_HINT = (
    "install Debian's chromium (apt-get install -y chromium), or set "
    f"{BROWSER_ENV}=/path/to/chrome"
)
_GEOMETRIES = ("auto", "visual", "simple")
DEFAULT_BACKGROUND = (0.74, 0.78, 0.83)  # blue-grey: white (Panda, Z1) and dark arms show
_ROOT = "robot"  # meshcat node under which the arm lives: /meshcat/robot/...
_LINK_RGBA = (0.93, 0.55, 0.18, 1.0)
_JOINT_RGBA = (0.25, 0.27, 0.32, 1.0)
_MASS_RGBA = (0.75, 0.12, 0.12, 1.0)


# ----------------------------------------------------------------------------- camera


@dataclass(frozen=True)
class Camera:
    """A perspective camera looking from ``position`` at ``target``, z up.

    Attributes:
        position: camera position in the world frame [m], shape (3,).
        target: point looked at, world frame [m], shape (3,).
        fov: vertical field of view [deg], in (1, 170).
    """

    position: tuple[float, float, float]
    target: tuple[float, float, float]
    fov: float = 35.0

    def __post_init__(self):
        for name in ("position", "target"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (3,) or not np.all(np.isfinite(value)):
                raise InvalidParameter(
                    f"Camera.{name} must be 3 finite numbers [m], got {getattr(self, name)!r}."
                )
            object.__setattr__(self, name, tuple(float(x) for x in value))
        if not (np.isfinite(self.fov) and 1.0 < self.fov < 170.0):
            raise InvalidParameter(f"Camera.fov must be in (1, 170) degrees, got {self.fov!r}.")
        if np.linalg.norm(np.subtract(self.position, self.target)) < 1e-9:
            raise InvalidParameter("Camera.position and Camera.target coincide: move the camera.")

    def project(self, points, size: tuple[int, int]) -> np.ndarray:
        """Pixel coordinates of world points in an image of ``size``.

        Args:
            points: world points [m], shape (k, 3) or (3,).
            size: image (width, height) [px].

        Returns:
            (column, row) of each point, x to the right and y down from the
            top-left corner [px], shape (k, 2); NaN for points behind the camera.
        """
        p = np.atleast_2d(np.asarray(points, dtype=float))
        eye, target = np.asarray(self.position), np.asarray(self.target)
        forward = (target - eye) / np.linalg.norm(target - eye)
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right = right / np.linalg.norm(right) if np.linalg.norm(right) > 1e-9 else \
            np.array([1.0, 0.0, 0.0])
        up = np.cross(right, forward)
        rel = p - eye
        depth = rel @ forward
        tan_v = np.tan(np.deg2rad(self.fov) / 2)
        w, h = size
        with np.errstate(divide="ignore", invalid="ignore"):
            col = w / 2 * (1 + (rel @ right) / depth / (tan_v * w / h))
            row = h / 2 * (1 - (rel @ up) / depth / tan_v)
        out = np.stack([col, row], axis=1)
        out[depth <= 0] = np.nan
        return out

    def _to_js(self, scale: float) -> dict:
        return {"position": list(self.position), "target": list(self.target),
                "fov": float(self.fov), "near": 0.01 * scale, "far": 100.0 * scale}


def _view_direction(points: np.ndarray) -> np.ndarray:
    """Unit vector from the target towards the camera, from the spread of ``points`` (k, 3)."""
    centred = points - points.mean(axis=0)
    eigval, eigvec = np.linalg.eigh(centred.T @ centred / max(len(points), 1))
    if eigval[2] > 0 and eigval[0] < 0.02 * eigval[2]:
        # planar motion: look along the normal of the plane, from the -y (or +x) side
        d = eigvec[:, 0]
        if abs(d[1]) > 1e-6:
            d = d if d[1] < 0 else -d
        elif d[0] < 0:
            d = -d
        if abs(d[2]) > 0.95:  # seen from above: tilt (z is always up in the image)
            d = d + np.array([0.0, -0.4, 0.0])
        return d / np.linalg.norm(d)
    # 3-D spread: oblique view, broadside to the main horizontal spread, 25° above
    horiz = centred[:, :2]
    cov = horiz.T @ horiz
    _, vec = np.linalg.eigh(cov)
    main = vec[:, 1]
    normal = np.array([-main[1], main[0]])
    if normal[1] > 0 or (abs(normal[1]) < 1e-9 and normal[0] < 0):
        normal = -normal
    az = np.arctan2(normal[1], normal[0]) + np.deg2rad(35.0)
    el = np.deg2rad(25.0)
    return np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


def _fit_camera(points: np.ndarray, size: tuple[int, int], fov: float,
                direction: np.ndarray | None, margin: float) -> Camera:
    """Camera along ``direction`` that fits every point of ``points`` (k, 3) in the image."""
    points = np.asarray(points, dtype=float)
    d = _view_direction(points) if direction is None else np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    up = np.array([0.0, 0.0, 1.0])
    right = np.cross(-d, up)
    if np.linalg.norm(right) < 1e-6:
        right = np.array([1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    cam_up = np.cross(right, -d)
    tan_v = np.tan(np.deg2rad(fov) / 2) * (1 - 2 * margin)
    tan_h = tan_v * size[0] / size[1]
    target = 0.5 * (points.min(axis=0) + points.max(axis=0))
    for it in range(4):  # fit the distance, centre the projected extents, repeat
        rel = points - target
        x, y, z = rel @ right, rel @ cam_up, rel @ d
        # every point inside the frustum: |x| <= tan_h (dist - z), same for y
        dist = max(float(np.max(z + np.abs(x) / tan_h)), float(np.max(z + np.abs(y) / tan_v)),
                   1e-3)
        if it == 3:
            break
        depth = dist - z
        u, v = x / depth, y / depth
        shift = right * 0.5 * (u.max() + u.min()) + cam_up * 0.5 * (v.max() + v.min())
        target = target + shift * float(np.median(depth))
    return Camera(position=tuple(target + dist * d), target=tuple(target), fov=fov)


def auto_camera(robot, qs, *, size: tuple[int, int] = (640, 480), fov: float = 35.0,
                direction: Sequence[float] | None = None, geometry: str = "auto",
                margin: float = 0.05) -> Camera:
    """The camera that frames the arm over all poses ``qs``.

    The drawn geometry's bounding boxes are swept over the poses; the view
    direction is broadside to the motion (along the plane normal for a planar
    arm, seen from −y), and the distance makes every point fit.

    Args:
        robot: a :class:`~ftc_pin.RobotModel` (or ``TwoLinkPointMass``).
        qs: configurations, shape (n, nq) or (nq,).
        size: image (width, height) [px].
        fov: vertical field of view [deg].
        direction: from the target towards the camera, shape (3,); default automatic.
        geometry: "auto", "visual" or "simple" (see :func:`render_poses`).
        margin: free border on each side, as a fraction of the image.
    """
    robot = _as_robot_model(robot)
    qs = _check_poses(robot, qs)
    scene = _build_scene(robot, geometry)
    return _fit_camera(scene.sample_points(qs), _check_size(size), fov, direction, margin)


# ----------------------------------------------------------------------------- scene


class _RecordingWindow:
    """Stands in for meshcat's ViewerWindow: keeps the lowered commands instead of sending them."""

    def __init__(self):
        self.commands: list[dict] = []

    def send(self, command) -> None:
        self.commands.append(command.lower())


@dataclass
class _Node:
    """One rigid object of the scene: its meshcat path and how to place it at q."""

    path: str  # meshcat node whose transform is set per pose
    kind: str  # "geom" (a visual geometry object) or "link"/"joint"/"mass" (simple geometry)
    index: int  # geometry id ("geom") or parent joint id (simple geometry)
    local: pin.SE3  # placement in the parent joint's frame (simple geometry)
    scale: np.ndarray  # mesh scale, shape (3,)
    corners: np.ndarray  # points of the object in its own frame, for framing, shape (k, 3)


class _Scene:
    """Static meshcat commands plus the per-pose placement of each object."""

    def __init__(self, robot, commands: list[dict], nodes: list[_Node], kind: str,
                 size_scale: float):
        self.robot = robot
        self.commands = commands
        self.nodes = nodes
        self.kind = kind
        self.size_scale = size_scale
        self._data = robot.model.createData()
        vm = robot.visual_model
        self._geom_data = vm.createData() if (kind == "visual" and vm is not None) else None

    def placements(self, q: np.ndarray) -> list[np.ndarray]:
        """Rigid world placements (4x4) of every node at q."""
        model, data = self.robot.model, self._data
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        if self._geom_data is not None:
            pin.updateGeometryPlacements(model, data, self.robot.visual_model, self._geom_data)
        out = []
        for node in self.nodes:
            if node.kind == "geom":
                out.append(self._geom_data.oMg[node.index].homogeneous)
            else:
                out.append((data.oMi[node.index] * node.local).homogeneous)
        return out

    def matrices(self, qs: np.ndarray) -> np.ndarray:
        """Column-major 4x4 transforms with scale, shape (n, n_nodes * 16), for three.js."""
        frames = np.empty((len(qs), len(self.nodes) * 16))
        for i, q in enumerate(qs):
            mats = []
            for node, T in zip(self.nodes, self.placements(q)):
                T = T.copy()
                T[:3, :3] = T[:3, :3] * node.scale
                mats.append(T.T.reshape(-1))
            frames[i] = np.concatenate(mats) if mats else []
        return frames

    def sample_points(self, qs: np.ndarray) -> np.ndarray:
        """World points of the bounding boxes of every node over the poses, shape (k, 3)."""
        pts = []
        for q in qs:
            for node, T in zip(self.nodes, self.placements(q)):
                pts.append(node.corners @ T[:3, :3].T + T[:3, 3])
        return np.concatenate(pts)


def _box_corners(lo, hi) -> np.ndarray:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                     for z in (lo[2], hi[2])])


def _directions(n: int = 64) -> np.ndarray:
    """n unit vectors spread evenly over the sphere (Fibonacci lattice), shape (n, 3)."""
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = np.pi * (1 + 5**0.5) * k
    r = np.sqrt(1 - z**2)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def _extreme_points(geometry) -> np.ndarray:
    """A few points of a coal geometry's hull (its extremes along 64 directions), shape (k, 3).

    They frame the camera far more tightly than the bounding-box corners.
    """
    try:
        vertices = np.asarray(geometry.vertices(), dtype=float).reshape(-1, 3)
    except (AttributeError, TypeError, RuntimeError):
        vertices = np.zeros((0, 3))
    if len(vertices) == 0:
        geometry.computeLocalAABB()
        return _box_corners(geometry.aabb_local.min_, geometry.aabb_local.max_)
    return vertices[np.unique(np.argmax(vertices @ _directions().T, axis=0))]


def _build_scene(robot, geometry: str) -> _Scene:
    if geometry not in _GEOMETRIES:
        raise InvalidParameter(f"geometry must be one of {_GEOMETRIES}, got {geometry!r}.")
    vm = robot.visual_model
    has_visual = vm is not None and vm.ngeoms > 0
    if geometry == "visual" and not has_visual:
        raise RenderError(
            f"'{robot.name}' has no visual geometry: load it with load_visuals=True from a "
            "URDF whose <visual> meshes exist, or pass geometry='simple' (or 'auto')."
        )
    if has_visual and geometry != "simple":
        return _visual_scene(robot)
    return _simple_scene(robot)


def _pinocchio_loader(robot):
    """Pinocchio's meshcat loader, recording into a window (imported only when needed: slow)."""
    import meshcat
    from pinocchio.visualize import MeshcatVisualizer

    window = _RecordingWindow()
    viz = MeshcatVisualizer(robot.model, None, robot.visual_model)
    viz.initViewer(viewer=meshcat.Visualizer(window=window))
    viz.viewerRootNodeName = _ROOT
    viz.viewerVisualGroupName = f"{_ROOT}/visuals"
    return viz, window


def _visual_scene(robot) -> _Scene:
    nodes, objects = [], []
    viz = window = None
    for gid, geom in enumerate(robot.visual_model.geometryObjects):
        path = f"/meshcat/{_ROOT}/visuals/{geom.name}"
        parts = _collada_parts(geom) if geom.meshPath.lower().endswith(".dae") else None
        if parts is not None:
            for k, (vertices, normals, faces, color) in enumerate(parts):
                objects.append({"type": "set_object", "path": f"{path}/part{k}",
                                "object": _mesh_object(vertices, normals, faces, color)})
        else:  # STL, OBJ, primitives, or a DAE this reader does not handle: Pinocchio's loader
            if viz is None:
                viz, window = _pinocchio_loader(robot)
            before = len(window.commands)
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                viz.loadViewerGeometryObject(geom, pin.GeometryType.VISUAL)
            for w in caught:
                logger.warning("%s, %s: %s", robot.name, geom.name, w.message)
            added = [c for c in window.commands[before:] if c["type"] == "set_object"]
            if parts is None and geom.meshPath.lower().endswith(".dae"):
                logger.warning("%s: %s is drawn by meshcat's DAE loader, which drops the parts "
                               "of multi-material meshes", robot.name, geom.meshPath)
            if not added:
                continue
            objects.extend(added)
        nodes.append(_Node(path, "geom", gid, pin.SE3.Identity(),
                           np.asarray(geom.meshScale, float).copy(),
                           _extreme_points(geom.geometry)))
    if not nodes:
        raise RenderError(f"none of the visual meshes of '{robot.name}' could be loaded "
                          "(see the warnings above): check the mesh files, or pass "
                          "geometry='simple'.")
    scale = float(np.ptp(_Scene(robot, [], nodes, "visual", 1.0)
                         .sample_points(robot.home[None, :]), axis=0).max())
    logger.debug("%s: %d visual meshes", robot.name, len(nodes))
    return _Scene(robot, objects, nodes, "visual", max(scale, 1e-3))


# --- Collada (.dae) meshes -----------------------------------------------------------
#
# meshcat 0.3.2 parses a DAE in the browser (slow for big meshes: ~2 s for the UR5 on
# software WebGL) and, merging it, drops every geometry that has several materials (most
# of the UR5). So DAE files are read here into binary triangle meshes, one per material,
# and checked against the vertices Pinocchio (coal/assimp) loaded from the same file.

_COLLADA_NS = "http://www.collada.org/2005/11/COLLADASchema"
_DEFAULT_RGB = (0.7, 0.7, 0.7)


def _collada_parts(geom) -> list | None:
    """Meshes of a DAE visual, one per colour, in the file's frame; None if unsupported.

    Returns a list of (vertices (n, 3) float32, normals (n, 3) float32 or None,
    faces (m, 3) uint32, rgb (3,)); None when the file uses features this reader
    does not handle or its geometry does not match what Pinocchio loaded.
    """
    path = Path(geom.meshPath)
    try:
        stat = path.stat()
        parts = _read_collada(str(path), stat.st_mtime_ns, stat.st_size)
    except (OSError, SyntaxError, ValueError, KeyError, IndexError, AttributeError,
            TypeError) as exc:  # SyntaxError: ElementTree.ParseError
        logger.info("%s: DAE reader fell back to meshcat's (%s)", path.name, exc)
        return None
    if not parts:
        return None
    try:  # same geometry as coal loaded (scaled by meshScale)?
        ref = np.asarray(geom.geometry.vertices(), dtype=float).reshape(-1, 3)
    except (AttributeError, TypeError, RuntimeError):
        ref = np.zeros((0, 3))
    if len(ref):
        mine = np.concatenate([v for v, _, _, _ in parts]) * np.asarray(geom.meshScale)
        lo, hi = ref.min(axis=0), ref.max(axis=0)
        tol = 0.02 * float(np.linalg.norm(hi - lo)) + 1e-5
        if (np.abs(mine.min(axis=0) - lo).max() > tol
                or np.abs(mine.max(axis=0) - hi).max() > tol):
            logger.info("%s: DAE geometry differs from Pinocchio's; using meshcat's reader",
                        path.name)
            return None
    if geom.overrideMaterial:  # the URDF's <material> wins, as in Pinocchio's viewer
        rgb = tuple(float(c) for c in geom.meshColor[:3])
        parts = [(v, n, f, rgb) for v, n, f, _ in parts]
    return parts


@functools.lru_cache(maxsize=64)
def _read_collada(path: str, mtime_ns: int, size: int) -> list:
    """Parse a DAE into per-colour triangle meshes (cached on path, mtime and size)."""
    from xml.etree import ElementTree as ET

    ns = "{" + _COLLADA_NS + "}"
    root = ET.parse(path).getroot()
    if root.tag != ns + "COLLADA":
        raise ValueError("not a COLLADA 1.4 document")

    def floats(el) -> np.ndarray:
        return np.array((el.text or "").split(), dtype=float)

    # materials -> diffuse colour
    colours = {}
    for effect in root.iter(ns + "effect"):
        rgb = _DEFAULT_RGB
        for shading in effect.iter():
            if shading.tag[len(ns):] in ("phong", "lambert", "blinn", "constant"):
                colour = shading.find(f"{ns}diffuse/{ns}color")
                if colour is None:
                    colour = shading.find(f"{ns}emission/{ns}color")
                if colour is not None:
                    rgb = tuple(np.clip(floats(colour)[:3], 0.0, 1.0))
        colours[effect.get("id")] = rgb
    materials = {}
    for material in root.iter(ns + "material"):
        inst = material.find(ns + "instance_effect")
        url = "" if inst is None else inst.get("url", "").lstrip("#")
        materials[material.get("id")] = colours.get(url, _DEFAULT_RGB)

    # geometries -> list of (material symbol, positions (k, 3), normals (k, 3) | None)
    geometries = {}
    for geometry in root.iter(ns + "geometry"):
        mesh = geometry.find(ns + "mesh")
        if mesh is None:
            continue
        sources = {}
        for src in mesh.findall(ns + "source"):
            accessor = src.find(f"{ns}technique_common/{ns}accessor")
            stride = int(accessor.get("stride", "1")) if accessor is not None else 3
            sources[src.get("id")] = floats(src.find(ns + "float_array")).reshape(-1, stride)
        vertex_inputs = {}
        for vertices in mesh.findall(ns + "vertices"):
            for inp in vertices.findall(ns + "input"):
                vertex_inputs[(vertices.get("id"), inp.get("semantic"))] = \
                    inp.get("source").lstrip("#")
        prims = []
        for prim in mesh:
            kind = prim.tag[len(ns):]
            if kind in ("lines", "linestrips"):
                continue
            if kind in ("trifans", "tristrips"):
                raise ValueError(f"unsupported primitive <{kind}>")
            if kind not in ("triangles", "polylist", "polygons"):
                continue
            inputs = prim.findall(ns + "input")
            stride = max(int(i.get("offset", "0")) for i in inputs) + 1
            chunks = [np.array((p.text or "").split(), dtype=np.int64)
                      for p in prim.findall(ns + "p")]
            if kind == "triangles":
                counts = None
            elif kind == "polylist":
                counts = np.array(prim.find(ns + "vcount").text.split(), dtype=np.int64)
            else:
                counts = np.array([len(c) // stride for c in chunks], dtype=np.int64)
            idx = np.concatenate(chunks).reshape(-1, stride) if chunks else \
                np.zeros((0, stride), np.int64)
            corners = _triangulate(len(idx), counts)  # (m, 3) rows of idx
            pos = nrm = None
            for inp in inputs:
                semantic, source = inp.get("semantic"), inp.get("source").lstrip("#")
                column = idx[:, int(inp.get("offset", "0"))]
                if semantic == "VERTEX":
                    pos = sources[vertex_inputs[(source, "POSITION")]][column][:, :3]
                    if (source, "NORMAL") in vertex_inputs:
                        nrm = sources[vertex_inputs[(source, "NORMAL")]][column][:, :3]
                elif semantic == "NORMAL":
                    nrm = sources[source][column][:, :3]
            if pos is None:
                raise ValueError("a primitive has no VERTEX input")
            tri = corners.reshape(-1)
            prims.append((prim.get("material"), pos[tri], None if nrm is None else nrm[tri]))
        geometries[geometry.get("id")] = prims

    # scene graph -> instances with their world transform and material binding
    library_nodes = {n.get("id"): n for lib in root.iter(ns + "library_nodes") for n in lib}
    scene = root.find(f"{ns}scene/{ns}instance_visual_scene")
    visual_scenes = {v.get("id"): v for v in root.iter(ns + "visual_scene")}
    top = visual_scenes[scene.get("url").lstrip("#")] if scene is not None else \
        next(iter(visual_scenes.values()))
    out: dict[tuple, list] = {}

    def visit(node, parent: np.ndarray, depth: int) -> None:
        if depth > 32:
            raise ValueError("node hierarchy too deep")
        T = parent.copy()
        for el in node:
            tag = el.tag[len(ns):]
            if tag == "matrix":
                T = T @ floats(el).reshape(4, 4)
            elif tag == "translate":
                M = np.eye(4)
                M[:3, 3] = floats(el)[:3]
                T = T @ M
            elif tag == "rotate":
                a = floats(el)
                M = np.eye(4)
                M[:3, :3] = pin.AngleAxis(np.deg2rad(a[3]), a[:3] / np.linalg.norm(a[:3])
                                          ).matrix()
                T = T @ M
            elif tag == "scale":
                T = T @ np.diag(np.append(floats(el)[:3], 1.0))
        for el in node:
            tag = el.tag[len(ns):]
            if tag == "instance_geometry":
                binding = {m.get("symbol"): m.get("target", "").lstrip("#")
                           for m in el.iter(ns + "instance_material")}
                normal_matrix = np.linalg.inv(T[:3, :3]).T
                for symbol, pos, nrm in geometries.get(el.get("url", "").lstrip("#"), []):
                    rgb = materials.get(binding.get(symbol, symbol), _DEFAULT_RGB)
                    p = pos @ T[:3, :3].T + T[:3, 3]
                    n = None if nrm is None else nrm @ normal_matrix.T
                    out.setdefault((tuple(rgb), n is None), []).append((p, n))
            elif tag == "instance_node":
                visit(library_nodes[el.get("url", "").lstrip("#")], T, depth + 1)
            elif tag == "node":
                visit(el, T, depth + 1)

    for node in top.findall(ns + "node"):
        visit(node, np.eye(4), 0)
    parts = []
    for (rgb, no_normals), chunks in out.items():
        p = np.concatenate([c[0] for c in chunks])
        n = None if no_normals else np.concatenate([c[1] for c in chunks])
        parts.append(_index_corners(p, n) + (rgb,))
    return parts


def _triangulate(n_corners: int, counts: np.ndarray | None) -> np.ndarray:
    """Corner indices of the triangles of polygons with ``counts`` corners, shape (m, 3)."""
    if counts is None:
        return np.arange(n_corners - n_corners % 3).reshape(-1, 3)
    if counts.sum() != n_corners:
        raise ValueError("polygon corner counts do not match the index list")
    if np.all(counts == 3):
        return np.arange(n_corners).reshape(-1, 3)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    tris = [(s, s + k, s + k + 1) for s, c in zip(starts, counts) for k in range(1, c - 1)]
    return np.array(tris, dtype=np.int64).reshape(-1, 3)


def _index_corners(p: np.ndarray, n: np.ndarray | None):
    """Merge equal (position, normal) corners: (vertices, normals, faces)."""
    key = p if n is None else np.concatenate([p, n], axis=1)
    unique, inverse = np.unique(np.round(key, 6).astype(np.float32), axis=0,
                                return_inverse=True)
    vertices = np.ascontiguousarray(unique[:, :3])
    normals = None
    if n is not None:
        normals = unique[:, 3:]
        norm = np.linalg.norm(normals, axis=1, keepdims=True)
        normals = np.ascontiguousarray(normals / np.where(norm > 0, norm, 1.0))
    return vertices, normals, inverse.reshape(-1, 3).astype(np.uint32)


_IDENTITY16 = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]


def _typed(array: np.ndarray, dtype: str, item_size: int) -> dict:
    """A three.js typed-array attribute, packed as meshcat's msgpack extension."""
    import umsgpack

    code = {"float32": 0x17, "uint32": 0x16}[dtype]
    name = {"float32": "Float32Array", "uint32": "Uint32Array"}[dtype]
    data = np.ascontiguousarray(array, dtype=np.dtype(dtype).newbyteorder("<")).tobytes()
    return {"itemSize": item_size, "type": name, "array": umsgpack.Ext(code, data),
            "normalized": False}


def _mesh_json(geometry: dict, rgb, shininess: float = 30.0) -> dict:
    """A three.js Object JSON (what meshcat's set_object takes): one mesh, one Phong colour."""
    gid, mid = str(uuid.uuid4()), str(uuid.uuid4())
    material = {"uuid": mid, "type": "MeshPhongMaterial", "color": _rgb_int(rgb),
                "reflectivity": 0.5, "side": 2, "transparent": False, "opacity": 1.0,
                "shininess": shininess, "vertexColors": 0}
    return {"metadata": {"version": 4.5, "type": "Object"},
            "geometries": [dict(geometry, uuid=gid)], "materials": [material],
            "object": {"uuid": str(uuid.uuid4()), "type": "Mesh", "geometry": gid,
                       "material": mid, "matrix": _IDENTITY16}}


def _mesh_object(vertices, normals, faces, rgb) -> dict:
    """A binary triangle mesh: vertices (n, 3), normals (n, 3) or None, faces (m, 3)."""
    attributes = {"position": _typed(vertices, "float32", 3)}
    if normals is not None:
        attributes["normal"] = _typed(normals, "float32", 3)
    geometry = {"type": "BufferGeometry",
                "data": {"attributes": attributes, "index": _typed(faces, "uint32", 1)}}
    return _mesh_json(geometry, rgb)


def _align_y(direction: np.ndarray) -> np.ndarray:
    """Rotation taking +y (three.js cylinder axis) onto ``direction`` (unit)."""
    return pin.Quaternion.FromTwoVectors(np.array([0.0, 1.0, 0.0]), direction).matrix()


def _simple_scene(robot) -> _Scene:
    """Cylinders for links and joint axes, spheres for masses, from kinematics at neutral."""
    model = robot.model
    data = model.createData()
    q0 = robot.neutral()
    pin.forwardKinematics(model, data, q0)
    pin.updateFramePlacements(model, data)
    pin.computeJointJacobians(model, data, q0)
    # segments in the parent joint's frame: parent-joint origin -> child joint origin,
    # and the end effector's joint -> the end-effector frame
    segments = []  # (parent joint id, start (3,), end (3,))
    for jid in range(1, model.njoints):
        segments.append((model.parents[jid], np.zeros(3),
                         model.jointPlacements[jid].translation.copy()))
    ee = model.frames[model.getFrameId(robot.end_effector)]
    segments.append((ee.parentJoint, np.zeros(3), ee.placement.translation.copy()))
    lengths = [np.linalg.norm(e - s) for _, s, e in segments]
    reach = max(sum(lengths), 1e-3)
    r_link = 0.022 * reach
    nodes, objects = [], []

    def add(kind, parent, local, geom, rgba, corners):
        path = f"/meshcat/{_ROOT}/simple/{kind}_{len(nodes)}"
        objects.append({"type": "set_object", "path": path,
                        "object": _mesh_json(geom, rgba, shininess=40.0)})
        nodes.append(_Node(path, kind, parent, local, np.ones(3), corners))

    for (parent, start, end), length in zip(segments, lengths):
        if length < 1e-6:
            continue
        axis = (end - start) / length
        local = pin.SE3(_align_y(axis), 0.5 * (start + end))
        h = 0.5 * length
        add("link", parent, local, _cylinder(length, r_link), _LINK_RGBA,
            _box_corners([-r_link, -h, -r_link], [r_link, h, r_link]))
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        if joint.nv != 1:
            continue
        # the joint's own column of its LOCAL Jacobian is its motion subspace S
        S = pin.getJointJacobian(model, data, jid, pin.LOCAL)[:, joint.idx_v]
        axis = S[3:] if np.linalg.norm(S[3:]) > 1e-9 else S[:3]
        axis = axis / np.linalg.norm(axis)
        r, h = 1.6 * r_link, 1.4 * r_link
        add("joint", jid, pin.SE3(_align_y(axis), np.zeros(3)), _cylinder(2 * h, r),
            _JOINT_RGBA, _box_corners([-r, -h, -r], [r, h, r]))
    masses = [model.inertias[j].mass for j in range(1, model.njoints)]
    m_max = max(masses) if masses else 0.0
    for jid in range(1, model.njoints):
        inertia = model.inertias[jid]
        if inertia.mass <= 0 or m_max <= 0:
            continue
        r = 2.6 * r_link * (inertia.mass / m_max) ** (1 / 3)
        sphere = {"type": "SphereGeometry", "radius": r, "widthSegments": 32,
                  "heightSegments": 20}
        add("mass", jid, pin.SE3(np.eye(3), inertia.lever.copy()), sphere, _MASS_RGBA,
            _box_corners([-r] * 3, [r] * 3))
    if not nodes:
        raise RenderError(f"'{robot.name}' has nothing to draw: no visual geometry, no link "
                          "length and no mass. Check the URDF.")
    logger.debug("%s: simple geometry, %d objects", robot.name, len(nodes))
    return _Scene(robot, objects, nodes, "simple", reach)


def _cylinder(height: float, radius: float) -> dict:
    """three.js cylinder along its local y axis."""
    return {"type": "CylinderGeometry", "radiusTop": radius, "radiusBottom": radius,
            "height": height, "radialSegments": 40}


def _rgb_int(rgba) -> int:
    return int(rgba[0] * 255) * 65536 + int(rgba[1] * 255) * 256 + int(rgba[2] * 255)


# ----------------------------------------------------------------------------- page


def _meshcat_js() -> str:
    import importlib.util

    spec = importlib.util.find_spec("meshcat")  # no import: meshcat's __init__ is slow
    if spec is None or not spec.submodule_search_locations:
        raise RenderError("meshcat is not installed: pip install meshcat.")
    package = Path(next(iter(spec.submodule_search_locations)))
    path = package / "viewer" / "dist" / "main.min.js"
    if not path.is_file():
        raise RenderError(f"meshcat's viewer JavaScript is missing ({path}): reinstall "
                          "meshcat (pip install --force-reinstall meshcat).")
    return path.read_text(encoding="utf-8")


def _pack(command: dict) -> str:
    import umsgpack

    return base64.b64encode(umsgpack.packb(command)).decode("ascii")


def _style_commands(background, grid: bool) -> list[dict]:
    bg = np.asarray(background, dtype=float)
    if bg.shape != (3,) or not np.all((bg >= 0) & (bg <= 1)):
        raise InvalidParameter(f"background must be 3 numbers (R, G, B) in [0, 1], got "
                               f"{background!r}.")
    bg = bg.tolist()
    return [
        {"type": "set_property", "path": "/Background", "property": "top_color", "value": bg},
        {"type": "set_property", "path": "/Background", "property": "bottom_color",
         "value": bg},
        {"type": "set_property", "path": "/Grid", "property": "visible", "value": bool(grid)},
        {"type": "set_property", "path": "/Axes", "property": "visible", "value": bool(grid)},
    ]


_DRIVER_JS = """
window.ftcPin = (function () {
  const cfg = %(config)s;
  const split = (p) => p.split("/").filter((s) => s.length > 0);
  const paths = cfg.paths.map(split);
  const objects = cfg.objects.map(split);
  function setCamera(c) {
    const cam = viewer.camera;  // three.js world is y-up: world (x, y, z) -> (x, z, -y)
    cam.fov = c.fov; cam.near = c.near; cam.far = c.far;
    cam.position.set(c.position[0], c.position[2], -c.position[1]);
    viewer.controls.target.set(c.target[0], c.target[2], -c.target[1]);
    cam.updateProjectionMatrix();
    for (let k = 0; k < 2; k++) {  // lookAt reads matrixWorld: refresh it first
      viewer.scene.updateMatrixWorld(true);
      viewer.controls.update();
    }
    viewer.set_dirty();
  }
  function setSize(w, h) {
    viewer.renderer.setPixelRatio(1);
    viewer.set_3d_pane_size(w, h);
  }
  function setFrame(i) {
    const f = cfg.frames[i];
    for (let k = 0; k < paths.length; k++) {
      viewer.set_transform(paths[k], f.slice(16 * k, 16 * k + 16));
    }
    viewer.set_dirty();
  }
  function loaded() {
    return objects.every((p) => {
      const o = viewer.scene_tree.find(p.concat(["<object>"])).object;
      return o && o.type !== "Group";
    });
  }
  function capture(i) {
    setFrame(i);
    return viewer.capture_image();
  }
  if (cfg.camera) { setCamera(cfg.camera); }
  if (cfg.size) { setSize(cfg.size[0], cfg.size[1]); }
  if (cfg.frames.length > 0) { setFrame(0); }
  if (cfg.title) {
    const t = document.createElement("div");
    t.textContent = cfg.title;
    t.style.cssText = "position:absolute;left:10px;top:8px;font:14px sans-serif;" +
                      "color:#333;pointer-events:none";
    document.body.appendChild(t);
  }
  return {setCamera, setFrame, setSize, loaded, capture, nFrames: cfg.frames.length};
})();
"""


def _page(title: str, commands: list[dict], config: dict, antialias: bool = True) -> str:
    packed = json.dumps([_pack(c) for c in commands])  # base64: nothing to escape
    # "</" would end the <script> element early (a title with "</script>")
    driver = _DRIVER_JS % {"config": json.dumps(config).replace("</", "<\\/")}
    antialias = "true" if antialias else "false"
    return f"""<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{_html_escape(title)}</title>
<style>body {{ margin: 0; overflow: hidden; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}</style></head>
<body>
<div id="meshcat-pane"></div>
<script>
window.ftcPinErrors = [];
window.addEventListener("error", (e) => window.ftcPinErrors.push(String(e.message)));
</script>
<script>
{_meshcat_js()}
</script>
<script>
var viewer = (function () {{
  const pane = document.getElementById("meshcat-pane");
  const renderer = new MeshCat.THREE.WebGLRenderer({{antialias: {antialias}, alpha: true}});
  pane.appendChild(renderer.domElement);
  return new MeshCat.Viewer(pane, true, renderer);
}})();
(function () {{
  const commands = {packed};
  for (const c of commands) {{
    const bin = atob(c);
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) {{ bytes[i] = bin.charCodeAt(i); }}
    viewer.handle_command_bytearray(bytes);
  }}
}})();
</script>
<script>{driver}</script>
</body>
</html>
"""


def _html_escape(text: str) -> str:
    return (text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
            .replace('"', "&quot;"))


# ----------------------------------------------------------------------------- browser


def find_browser() -> str:
    """Path of a Chromium/Chrome executable for headless rendering.

    The ``FTC_PIN_BROWSER`` environment variable wins; otherwise the first of
    chromium, chromium-browser, google-chrome found on PATH.

    Raises:
        BrowserNotFound: none found, or ``FTC_PIN_BROWSER`` is not an executable.
    """
    env = os.environ.get(BROWSER_ENV)
    if env:
        found = shutil.which(env)
        if found is None:
            raise BrowserNotFound(
                f"{BROWSER_ENV}={env!r} is not an executable file: point it at a Chromium "
                f"or Chrome binary, or unset it and {_INSTALL_HINT}."
            )
        return found
    for name in _BROWSER_NAMES:
        found = shutil.which(name)
        if found:
            return found
    raise BrowserNotFound(
        "No headless browser found for rendering snapshots (looked for "
        + ", ".join(_BROWSER_NAMES) + f" on PATH): {_INSTALL_HINT}."
    )


def _browser_args(browser: str, profile: str, size: tuple[int, int]) -> list[str]:
    return [
        browser, "--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--disable-extensions",
        "--disable-default-apps", "--disable-domain-reliability",
        "--disable-client-side-phishing-detection", "--disable-breakpad",
        "--disable-features=Translate,MediaRouter,OptimizationHints,AutofillServerCommunication",
        "--no-first-run", "--no-default-browser-check", "--no-pings", "--mute-audio",
        "--hide-scrollbars", "--disable-dev-shm-usage", "--password-store=basic",
        "--use-mock-keychain", "--host-resolver-rules=MAP * ~NOTFOUND",
        f"--user-data-dir={profile}", f"--window-size={size[0]},{size[1]}",
        "--remote-debugging-pipe", "about:blank",
    ]


_FD_WRAPPER = ("import os, sys; r, w = int(sys.argv[1]), int(sys.argv[2]); "
               "os.dup2(r, 3); os.dup2(w, 4); os.close(r); os.close(w); "
               "os.execv(sys.argv[3], sys.argv[3:])")


class _Chromium:
    """A headless Chromium driven over the DevTools protocol on a pipe.

    Messages are JSON objects terminated by a NUL byte; Chromium reads commands
    on its fd 3 and writes replies and events on its fd 4. Use as a context
    manager: the browser and its process group are always ended, and its
    temporary profile removed.
    """

    def __init__(self, size: tuple[int, int], timeout: float, browser: str | None = None):
        self.timeout = timeout  # [s], per protocol call
        self.events: list[dict] = []
        self._browser = browser or find_browser()
        self._size = size
        self._id = 0
        self._buf = bytearray()
        self._session: str | None = None
        self.proc: subprocess.Popen | None = None

    def __enter__(self) -> _Chromium:
        self._profile = tempfile.mkdtemp(prefix="ftc_pin_chromium_")
        self._log = open(os.path.join(self._profile, "stderr.log"), "wb")
        cmd_r, cmd_w = os.pipe()
        out_r, out_w = os.pipe()
        # the child's ends, above 10 so that moving them onto 3 and 4 cannot clobber them
        child_r = fcntl.fcntl(cmd_r, fcntl.F_DUPFD_CLOEXEC, 10)
        child_w = fcntl.fcntl(out_w, fcntl.F_DUPFD_CLOEXEC, 10)
        os.close(cmd_r)
        os.close(out_w)
        # a tiny fresh Python moves them to fds 3 and 4, then becomes Chromium (same pid):
        # no preexec_fn, which is unsafe in a threaded parent
        command = [sys.executable, "-I", "-S", "-c", _FD_WRAPPER, str(child_r), str(child_w),
                   *_browser_args(self._browser, self._profile, self._size)]
        t0 = time.monotonic()
        try:
            self.proc = subprocess.Popen(
                command, stdin=subprocess.DEVNULL, stdout=self._log, stderr=self._log,
                pass_fds=(child_r, child_w), start_new_session=True)
        except OSError as exc:
            for fd in (child_r, child_w, cmd_w, out_r):
                os.close(fd)
            self._cleanup_files()
            raise BrowserNotFound(f"cannot start {self._browser!r} ({exc}): "
                                  f"{_INSTALL_HINT}.") from exc
        os.close(child_r)
        os.close(child_w)
        self._wfd, self._rfd = cmd_w, out_r
        try:
            target = self.call("Target.createTarget", {"url": "about:blank"})["targetId"]
            self._session = self.call("Target.attachToTarget",
                                      {"targetId": target, "flatten": True})["sessionId"]
            for domain in ("Page", "Runtime", "Network"):
                self.call(f"{domain}.enable", session=True)
            self.call("Emulation.setDeviceMetricsOverride",
                      {"width": self._size[0], "height": self._size[1],
                       "deviceScaleFactor": 1, "mobile": False}, session=True)
        except BaseException:
            self.close()
            raise
        logger.debug("chromium %s ready in %.2f s (pid %d)", self._browser,
                     time.monotonic() - t0, self.proc.pid)
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- protocol
    def _send(self, message: dict) -> None:
        data = json.dumps(message).encode() + b"\0"
        try:
            while data:
                data = data[os.write(self._wfd, data):]
        except BrokenPipeError as exc:
            raise RenderError("headless Chromium exited unexpectedly (it crashed or was "
                              "killed); its log: " + self.log_tail()) from exc

    def _read(self, deadline: float) -> dict:
        while True:
            end = self._buf.find(b"\0")
            if end >= 0:
                raw = bytes(self._buf[:end])
                del self._buf[:end + 1]
                return json.loads(raw)
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise RenderError(
                    f"headless Chromium did not answer within {self.timeout:g} s: the scene may "
                    "be too heavy for software WebGL; pass a larger timeout=, a smaller size=, "
                    "or check the browser log: " + self.log_tail())
            ready, _, _ = select.select([self._rfd], [], [], remaining)
            if ready:
                chunk = os.read(self._rfd, 1 << 20)
                if not chunk:
                    raise RenderError("headless Chromium exited unexpectedly (it crashed or "
                                      "was killed); its log: " + self.log_tail())
                self._buf += chunk

    def call(self, method: str, params: dict | None = None, *, session: bool = False,
             timeout: float | None = None) -> dict:
        """Send one DevTools command and wait for its result (events are kept in ``events``)."""
        self._id += 1
        message = {"id": self._id, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = self._session
        self._send(message)
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        while True:
            reply = self._read(deadline)
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RenderError(f"Chromium DevTools call {method} failed: "
                                      f"{reply['error'].get('message', reply['error'])}.")
                return reply.get("result", {})
            if "method" in reply:
                self._on_event(reply)

    def _on_event(self, event: dict) -> None:
        method = event["method"]
        if method in ("Runtime.exceptionThrown",):
            details = event["params"].get("exceptionDetails", {})
            logger.warning("page exception: %s",
                           details.get("exception", {}).get("description", details))
        elif method == "Runtime.consoleAPICalled" and event["params"].get("type") == "error":
            args = event["params"].get("args", [])
            logger.warning("page console error: %s",
                           " ".join(str(a.get("value", a.get("description", ""))) for a in args))
        if method.startswith(("Network.requestWillBeSent", "Page.load", "Runtime.exception")):
            self.events.append(event)

    def evaluate(self, expression: str, timeout: float | None = None):
        """Value of a JavaScript expression in the page (promises awaited)."""
        result = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True,
                                                "awaitPromise": True}, session=True,
                           timeout=timeout)
        if "exceptionDetails" in result:
            details = result["exceptionDetails"]
            text = details.get("exception", {}).get("description", details.get("text"))
            raise RenderError(f"the rendering page raised: {text}")
        return result.get("result", {}).get("value")

    def open(self, url: str, ready: str, timeout: float | None = None) -> None:
        """Navigate to ``url`` and wait until the JavaScript ``ready`` is true."""
        self.call("Page.navigate", {"url": url}, session=True)
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        probe = (f"(window.ftcPinErrors && window.ftcPinErrors.length) ? "
                 f"'error: ' + window.ftcPinErrors.join('; ') : "
                 f"(document.readyState === 'complete' && ({ready}))")
        while True:
            try:
                state = self.evaluate(probe)
            except RenderError:
                state = None  # the page may not have its scripts yet
            if isinstance(state, str) and state.startswith("error: "):
                raise RenderError(f"the page {url} failed to build its scene: {state[7:]}")
            if state is True:
                return
            if time.monotonic() > deadline:
                raise RenderError(
                    f"the scene did not load within {self.timeout:g} s ({url}); pass a larger "
                    "timeout=, or check the browser log: " + self.log_tail())
            time.sleep(0.05)

    def log_tail(self, n: int = 1500) -> str:
        try:
            self._log.flush()
            with open(self._log.name, "rb") as f:
                text = f.read().decode(errors="replace")
        except (OSError, ValueError):
            return "<no log>"
        return text[-n:].strip() or "<empty>"

    # -- shutdown
    def close(self) -> None:
        """End the browser (politely, then by killing its process group) and remove its files."""
        proc, self.proc = self.proc, None
        if proc is not None:
            if proc.poll() is None:
                try:
                    self.call("Browser.close", timeout=5.0)
                except (RenderError, OSError, ValueError):
                    pass
                try:
                    proc.wait(timeout=5.0)
                except subprocess.TimeoutExpired:
                    logger.warning("chromium (pid %d) did not exit: killing it", proc.pid)
            try:  # the whole group it started (renderer, GPU, zygote)
                os.killpg(proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            try:
                proc.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                logger.error("chromium (pid %d) survived SIGKILL", proc.pid)
        for name in ("_wfd", "_rfd"):
            fd = getattr(self, name, None)
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
                setattr(self, name, None)
        self._cleanup_files()

    def _cleanup_files(self) -> None:
        log = getattr(self, "_log", None)
        if log is not None and not log.closed:
            log.close()
        profile = getattr(self, "_profile", None)
        if profile:
            shutil.rmtree(profile, ignore_errors=True)


# ----------------------------------------------------------------------------- public


def _as_robot_model(robot):
    """A RobotModel for ``robot``; TwoLinkPointMass becomes the URDF arm with its parameters."""
    from .two_link import TwoLinkPointMass

    if isinstance(getattr(robot, "model", None), pin.Model):
        return robot
    if isinstance(robot, TwoLinkPointMass):
        from .resources import two_link_urdf
        from .robot_model import RobotModel

        params = robot.params
        arm = RobotModel.from_urdf(two_link_urdf(), name=robot.name)
        model = arm.model
        model.jointPlacements[2] = pin.SE3(np.eye(3), np.array([params.l1, 0.0, 0.0]))
        frame = model.frames[model.getFrameId(arm.end_effector)]
        frame.placement = pin.SE3(np.eye(3), np.array([params.l2, 0.0, 0.0]))
        model.frames[model.getFrameId(arm.end_effector)] = frame
        model.inertias[1] = pin.Inertia(params.m1, np.array([params.l1, 0, 0]), np.zeros((3, 3)))
        model.inertias[2] = pin.Inertia(params.m2, np.array([params.l2, 0, 0]), np.zeros((3, 3)))
        return arm
    raise RenderError(f"cannot render {robot!r}: it has no Pinocchio model. Pass a "
                      "RobotModel (RobotModel.from_urdf(...) or RobotModel.from_example(...)).")


def _check_poses(robot, qs) -> np.ndarray:
    qs = np.asarray(qs, dtype=float)
    if qs.ndim == 1:
        qs = qs[None, :]
    if qs.ndim != 2 or qs.shape[1] != robot.nq or len(qs) == 0:
        raise InvalidParameter(f"poses must have shape (n, {robot.nq}) with n >= 1 (one row "
                               f"per pose, nq = {robot.nq}), got {np.shape(qs)}.")
    if not np.all(np.isfinite(qs)):
        raise InvalidParameter("poses contain non-finite values (NaN/inf).")
    return qs


def _check_size(size) -> tuple[int, int]:
    try:
        w, h = (int(s) for s in size)
    except (TypeError, ValueError):
        raise InvalidParameter(f"size must be (width, height) in pixels, got {size!r}.") from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096):
        raise InvalidParameter(f"size must be between 16 and 4096 px per side, got {size!r}.")
    return w, h


def _check_camera(camera) -> Camera | None:
    if camera is None or isinstance(camera, Camera):
        return camera
    raise InvalidParameter(f"camera must be a Camera(position=..., target=...) or None, "
                           f"got {type(camera).__name__}.")


def _decode_png(data_url: str) -> np.ndarray:
    from PIL import Image

    if not isinstance(data_url, str) or not data_url.startswith("data:image/png;base64,"):
        raise RenderError("the WebGL canvas returned no PNG image (WebGL may be unavailable in "
                          "this Chromium: it needs --use-angle=swiftshader support).")
    raw = base64.b64decode(data_url.split(",", 1)[1])
    with Image.open(io.BytesIO(raw)) as img:
        return np.asarray(img.convert("RGB")).copy()


def render_poses(robot, qs, *, size: tuple[int, int] = (640, 480), camera: Camera | None = None,
                 out_paths: Sequence[str | os.PathLike] | None = None, geometry: str = "auto",
                 background: Sequence[float] = DEFAULT_BACKGROUND, grid: bool = False,
                 antialias: bool = True, timeout: float = 60.0) -> list[np.ndarray]:
    """Render many poses of an arm with one headless browser.

    Args:
        robot: a :class:`~ftc_pin.RobotModel` (a ``TwoLinkPointMass`` is drawn as
            the paper's URDF arm with its lengths and masses).
        qs: configurations, shape (n, nq) (or (nq,) for one pose) [rad or m].
        size: image (width, height) [px].
        camera: fixed camera; default :func:`auto_camera` over all of ``qs``.
        out_paths: if given, one PNG path per pose, written as well.
        geometry: "auto" (meshes if the model has visual geometry, else simple),
            "visual" (meshes, error if there are none) or "simple" (cylinders
            and spheres from the kinematics).
        background: RGB colour of the (uniform) background, each in [0, 1].
        grid: draw a 4 m floor grid with 10 cm cells, and the world axes.
        antialias: multisample anti-aliasing (about twice the render time on
            software WebGL).
        timeout: limit on each browser step (start, scene load, one frame) [s].

    Returns:
        One RGB image per pose, each of shape (height, width, 3), dtype uint8.

    Raises:
        BrowserNotFound: no Chromium (see :func:`find_browser`).
        RenderError: the browser failed, timed out, or there is nothing to draw.
        InvalidParameter: bad shapes or sizes.
    """
    robot = _as_robot_model(robot)
    qs = _check_poses(robot, qs)
    size = _check_size(size)
    camera = _check_camera(camera)
    if out_paths is not None and len(out_paths) != len(qs):
        raise InvalidParameter(f"out_paths has {len(out_paths)} entries for {len(qs)} poses: "
                               "give one path per pose.")
    t0 = time.monotonic()
    scene = _build_scene(robot, geometry)
    if camera is None:
        camera = _fit_camera(scene.sample_points(qs), size, 35.0, None, 0.05)
    config = {
        "paths": [n.path for n in scene.nodes],
        "objects": [c["path"] for c in scene.commands if c["type"] == "set_object"],
        "frames": np.round(scene.matrices(qs), 7).tolist(),
        "camera": camera._to_js(scene.size_scale),
        "size": list(size),
        "title": "",
    }
    style = _style_commands(background, grid)
    if grid and scene.size_scale < 2.5:
        # a 4 m grid (software WebGL drops lines that pass behind the camera: keep it small)
        style.append({"type": "set_property", "path": "/Grid", "property": "scale",
                      "value": [0.2, 0.2, 0.2]})
    html = _page(robot.name, scene.commands + style, config, antialias=antialias)
    images = []
    workdir = tempfile.mkdtemp(prefix="ftc_pin_render_")
    try:
        page = Path(workdir) / "scene.html"
        page.write_text(html, encoding="utf-8")
        t1 = time.monotonic()
        with _Chromium(size, timeout) as browser:
            browser.open(page.as_uri(), "window.ftcPin !== undefined && window.ftcPin.loaded()")
            t2 = time.monotonic()
            for i in range(len(qs)):
                images.append(_decode_png(browser.evaluate(f"window.ftcPin.capture({i})")))
        t3 = time.monotonic()
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    for img in images:
        if img.shape[:2] != (size[1], size[0]):
            raise RenderError(f"the browser returned a {img.shape[1]}x{img.shape[0]} image for "
                              f"a {size[0]}x{size[1]} request.")
    logger.info("rendered %d poses of %s in %.2f s (scene %.2f s, browser+load %.2f s, "
                "frames %.2f s)", len(qs), robot.name, t3 - t0, t1 - t0, t2 - t1, t3 - t2)
    if out_paths is not None:
        from PIL import Image

        for img, path in zip(images, out_paths):
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            Image.fromarray(img).save(path)
    return images


def snapshot(robot, q, path: str | os.PathLike, size: tuple[int, int] = (640, 480),
             camera: Camera | None = None, **options) -> Path:
    """Render one pose to a PNG file.

    Args:
        robot: a :class:`~ftc_pin.RobotModel`.
        q: configuration, shape (nq,).
        path: PNG file to write.
        size: image (width, height) [px].
        camera: fixed camera; default framed on this pose.
        **options: ``geometry``, ``background``, ``grid``, ``timeout`` of :func:`render_poses`.

    Returns:
        The path written.
    """
    q = np.asarray(q, dtype=float)
    if q.ndim != 1:
        raise InvalidParameter(f"q must be one configuration, shape (nq,), got {q.shape}; "
                               "use render_poses for many.")
    render_poses(robot, q[None, :], size=size, camera=camera, out_paths=[path], **options)
    return Path(path)


def write_replay_html(robot, t, qs, path: str | os.PathLike, fps: float = 25.0, *,
                      camera: Camera | None = None, geometry: str = "auto",
                      background: Sequence[float] = DEFAULT_BACKGROUND, grid: bool = True,
                      loop: bool = True, title: str | None = None,
                      max_frames: int = 3000) -> Path:
    """Write a self-contained ``replay.html``: a meshcat animation of a whole run.

    The file embeds meshcat's JavaScript, the meshes and the animation; it opens
    in any browser from disk with no server and no network request. Frames are
    subsampled to ``fps`` (and at most ``max_frames``) and play in real time;
    meshcat's control panel (top right) has play/pause, a time scrubber and the
    playback speed.

    Args:
        robot: a :class:`~ftc_pin.RobotModel`.
        t: sample times [s], shape (n,), non-decreasing.
        qs: configurations, shape (n, nq).
        path: HTML file to write.
        fps: animation frames per second of simulated time [1/s].
        camera: initial camera; default framed on the whole run.
        geometry, background, grid: as in :func:`render_poses`.
        loop: repeat the animation (else play once).
        title: text shown in the top left corner; default the robot name.
        max_frames: upper bound on the number of frames kept.

    Returns:
        The path written.
    """
    robot = _as_robot_model(robot)
    qs = _check_poses(robot, qs)
    t = np.asarray(t, dtype=float)
    if t.shape != (len(qs),) or not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise InvalidParameter(f"t must be finite, non-decreasing, shape ({len(qs)},) like "
                               f"qs; got shape {t.shape}.")
    if not (np.isfinite(fps) and fps > 0):
        raise InvalidParameter(f"fps must be > 0, got {fps!r}.")
    if int(max_frames) < 1:
        raise InvalidParameter(f"max_frames must be >= 1, got {max_frames!r}.")
    camera = _check_camera(camera)
    duration = float(t[-1] - t[0])
    n = int(min(max_frames, np.floor(duration * fps) + 1)) if duration > 0 else 1
    wanted = t[0] + np.linspace(0.0, duration, n) if n > 1 else t[:1]
    idx = np.unique(np.clip(np.searchsorted(t, wanted - 1e-12), 0, len(t) - 1))
    times, poses = t[idx] - t[0], qs[idx]
    scene = _build_scene(robot, geometry)
    if camera is None:
        camera = _fit_camera(scene.sample_points(poses), (16, 9), 35.0, None, 0.08)
    commands = list(scene.commands) + _style_commands(background, grid)
    first = scene.matrices(poses[:1])[0]
    for k, node in enumerate(scene.nodes):  # initial pose, with the mesh scale
        commands.append({"type": "set_transform", "path": node.path,
                         "matrix": first[16 * k:16 * k + 16].tolist()})
    rate = 1000.0  # keyframe times are "frames" at this rate: time = key / rate [s]
    tracks = {node.path: ([], []) for node in scene.nodes}
    keys = (times * rate).tolist()
    for q in poses:
        for node, T in zip(scene.nodes, scene.placements(q)):
            quat = pin.Quaternion(T[:3, :3]).coeffs()  # x, y, z, w
            tracks[node.path][0].extend(np.round(T[:3, 3], 6).tolist())
            tracks[node.path][1].extend(np.round(quat, 6).tolist())
    animations = []
    for node in scene.nodes:
        pos, quat = tracks[node.path]
        animations.append({"path": node.path, "clip": {"fps": rate, "name": "default", "tracks": [
            {"name": ".position", "type": "vector3",
             "keys": [{"time": k, "value": pos[3 * i:3 * i + 3]} for i, k in enumerate(keys)]},
            {"name": ".quaternion", "type": "quaternion",
             "keys": [{"time": k, "value": quat[4 * i:4 * i + 4]} for i, k in enumerate(keys)]},
        ]}})
    if len(times) > 1:
        commands.append({"type": "set_animation", "path": "", "animations": animations,
                         "options": {"play": True, "repetitions": 10**9 if loop else 1}})
    config = {"paths": [], "objects": [c["path"] for c in scene.commands
                                       if c["type"] == "set_object"],
              "frames": [], "camera": camera._to_js(scene.size_scale), "size": None,
              "title": robot.name if title is None else title}
    html = _page(f"{robot.name} replay", commands, config)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(html, encoding="utf-8")
    logger.info("wrote %s: %d frames over %.3g s, %.1f MB", path, len(times), duration,
                path.stat().st_size / 1e6)
    return path


def render_html(path: str | os.PathLike, *, size: tuple[int, int] = (640, 480),
                at_time: float | None = None, offline: bool = True,
                timeout: float = 60.0) -> np.ndarray:
    """Render a meshcat page (e.g. a ``replay.html``) in headless Chromium.

    Args:
        path: the HTML file.
        size: viewport (width, height) [px].
        at_time: if given, pause the page's animation at this time [s].
        offline: block the network (Chromium's offline emulation) and fail if
            the page tries to load anything from it.
        timeout: limit on each browser step [s].

    Returns:
        The WebGL canvas, shape (height, width, 3), dtype uint8.

    Raises:
        RenderError: the page is not a meshcat page, failed, or (offline) tried
            to reach the network.
    """
    path = Path(path).resolve()
    if not path.is_file():
        raise RenderError(f"no such page: {path}. Write it first (write_replay_html).")
    size = _check_size(size)
    with _Chromium(size, timeout) as browser:
        if offline:
            browser.call("Network.emulateNetworkConditions",
                         {"offline": True, "latency": 0, "downloadThroughput": -1,
                          "uploadThroughput": -1}, session=True)
        browser.open(path.as_uri(), "window.viewer !== undefined")
        seek = "" if at_time is None else \
            f"viewer.animator.pause(); viewer.animator.seek({float(at_time)!r});"
        image = _decode_png(browser.evaluate(
            f"(() => {{ {seek} return viewer.capture_image(); }})()"))
        requested = [e["params"]["request"]["url"] for e in browser.events
                     if e["method"] == "Network.requestWillBeSent"]
    remote = [u for u in requested if not u.startswith(("file:", "data:", "blob:", "about:"))]
    if offline and remote:
        raise RenderError(f"{path.name} is not self-contained: it requested "
                          + ", ".join(remote[:5]) + ". Inline those resources.")
    return image


def write_run_snapshots(robot, result, stages, out_dir: str | os.PathLike, *,
                        size: tuple[int, int] = (480, 360), columns: int = 3,
                        fps: float = 25.0) -> str:
    """Key-moment PNGs, their contact sheet and ``replay.html`` of one simulation run.

    The key moments are the start, every stage start (the scenario's
    ``Stage(start, label)``) and the end; all are rendered with one browser
    and one camera framing the whole run. ``replay.html`` needs no browser to
    be written, so it is written even when the PNGs cannot be rendered.

    Args:
        robot: the arm the run was simulated on (RobotModel or TwoLinkPointMass).
        result: a :class:`~ftc_pin.result.SimResult` (uses its ``t`` and ``q``).
        stages: the scenario's stages, each with ``start`` [s] and ``label``.
        out_dir: folder written: ``snapshots/t_*.png``, ``snapshots.png``, ``replay.html``.
        size: size of each snapshot (width, height) [px].
        columns: images per row of the contact sheet.
        fps: frame rate of the replay [1/s].

    Returns:
        A Markdown note for a report, listing what was written (or why the PNGs
        were skipped).
    """
    out = Path(out_dir)
    t, qs = np.asarray(result.arrays["t"]), np.asarray(result.arrays["q"])
    stages = sorted(stages, key=lambda st: st.start)
    replay = write_replay_html(robot, t, qs, out / "replay.html", fps=fps,
                               title=f"{result.robot} · {result.controller}")
    moments = sorted({float(t[0]), float(t[-1])}
                     | {float(st.start) for st in stages if t[0] <= st.start <= t[-1]})
    idx = [int(np.clip(np.searchsorted(t, m - 1e-12), 0, len(t) - 1)) for m in moments]
    labels = []
    for i in idx:
        active = [st.label for st in stages if st.start <= t[i] + 1e-9]
        labels.append(f"t = {t[i]:.1f} s" + (f"\n{active[-1]}" if active else ""))
    replay_note = (f"Interactive replay: [{replay.name}]({replay.name}) (self-contained: "
                   "opens from disk in any browser, no network).")
    paths = [out / "snapshots" / f"t_{t[i]:07.3f}s.png" for i in idx]
    try:
        camera = auto_camera(robot, qs[:: max(1, len(qs) // 400)], size=size)
        images = render_poses(robot, qs[idx], size=size, camera=camera, out_paths=paths)
    except RenderError as exc:  # BrowserNotFound included: the replay is still there
        logger.warning("pose snapshots skipped: %s", exc)
        return f"Pose snapshots skipped: {exc}\n\n{replay_note}"
    sheet = contact_sheet(images, labels, out / "snapshots.png", columns=columns,
                          title=f"{result.robot} · {result.controller}")
    listing = ", ".join(f"[{p.name}](snapshots/{p.name})" for p in paths)
    return (f"![key moments]({sheet.name})\n\nKey moments (start, stage starts, end): "
            f"{listing}.\n\n{replay_note}")


def _label_font(px: int):
    """DejaVu Sans (shipped by matplotlib: has Greek and combining marks), else Pillow's."""
    from PIL import ImageFont

    try:
        from matplotlib import font_manager

        return ImageFont.truetype(font_manager.findfont("DejaVu Sans", fallback_to_default=True),
                                  px)
    except (ImportError, OSError, ValueError):
        try:
            return ImageFont.load_default(size=px)
        except TypeError:  # Pillow < 10.1
            return ImageFont.load_default()


def contact_sheet(images: Sequence[np.ndarray], labels: Sequence[str],
                  path: str | os.PathLike, columns: int = 4, *,
                  title: str | None = None) -> Path:
    """Write a grid PNG of images, each with a text label under it.

    Args:
        images: RGB images, each (height, width, 3) uint8 (different sizes are
            scaled to the first image's size).
        labels: one label per image (e.g. "t = 15.0 s · fault"); may hold newlines.
        path: PNG file to write.
        columns: images per row.
        title: optional heading over the grid.

    Returns:
        The path written.
    """
    from PIL import Image, ImageDraw

    if len(images) == 0:
        raise InvalidParameter("contact_sheet needs at least one image.")
    if len(labels) != len(images):
        raise InvalidParameter(f"{len(labels)} labels for {len(images)} images: give one "
                               "label per image.")
    if int(columns) < 1:
        raise InvalidParameter(f"columns must be >= 1, got {columns!r}.")
    tiles = [Image.fromarray(np.asarray(img, dtype=np.uint8)).convert("RGB") for img in images]
    w, h = tiles[0].size
    tiles = [tile if tile.size == (w, h) else tile.resize((w, h)) for tile in tiles]
    font_px = max(12, h // 22)
    font = _label_font(font_px)
    lines = max(str(label).count("\n") + 1 for label in labels)
    label_h = int(lines * font_px * 1.3) + 10
    title_h = int(font_px * 1.8) if title else 0
    cols = min(int(columns), len(tiles))
    rows = -(-len(tiles) // cols)
    pad = 6
    sheet = Image.new("RGB", (cols * (w + pad) + pad, title_h + rows * (h + label_h + pad) + pad),
                      "white")
    draw = ImageDraw.Draw(sheet)
    if title:
        draw.text((pad, pad), title, fill=(0, 0, 0), font=font)
    for k, (tile, label) in enumerate(zip(tiles, labels)):
        r, c = divmod(k, cols)
        x, y = pad + c * (w + pad), title_h + pad + r * (h + label_h + pad)
        sheet.paste(tile, (x, y))
        draw.rectangle([x, y, x + w - 1, y + h - 1], outline=(190, 190, 190))
        draw.multiline_text((x + 4, y + h + 4), str(label), fill=(20, 20, 20), font=font)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(path)
    return path
