"""The meshcat scene of an arm, built without a meshcat server, and the page that shows it.

The commands that ``meshcat.Visualizer`` would send are built (or recorded)
in Python and embedded, with meshcat's JavaScript, into one static HTML page
(:func:`page_html`) with no external reference; its driver script steps through
the poses and returns each frame from the WebGL canvas.

Geometry:

* arms with visual geometry (example-robot-data arms, URDFs with meshes) are
  drawn with their meshes: Collada (.dae) files are loaded by trimesh
  (:mod:`ftc_pin.render.collada`) into binary triangle meshes, one per material
  (meshcat 0.3.2's own DAE path is slow and drops multi-material parts, e.g.
  most of the UR5), checked against the vertices Pinocchio loaded; other
  meshes and primitives go through Pinocchio's ``MeshcatVisualizer`` loader;
* arms without (the paper's point-mass 2-link URDF) are drawn with simple
  geometry computed from Pinocchio kinematics: a cylinder per link between
  consecutive joint origins (and to the end-effector frame), a short cylinder
  along each joint axis, and a sphere at the centre of mass of every body
  that has mass.

A :class:`Scene` holds the static commands and the placement of each object
at a configuration; its sample points (hull points of the meshes, boxes of
the simple shapes) are what the camera is framed on.
"""

from __future__ import annotations

import base64
import json
import logging
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ftc_pin.exceptions import InvalidParameter, RenderError
from ftc_pin.model.building import mesh_error_line
from ftc_pin.render.collada import collada_parts, mesh_json, mesh_object

logger = logging.getLogger(__name__)

_GEOMETRIES = ("auto", "visual", "simple")
_ROOT = "robot"  # meshcat node under which the arm lives: /meshcat/robot/...
_LINK_RGBA = (0.93, 0.55, 0.18, 1.0)
_JOINT_RGBA = (0.25, 0.27, 0.32, 1.0)
_MASS_RGBA = (0.75, 0.12, 0.12, 1.0)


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


class Scene:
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
        # pin.GeometryData (placements of the 'geom' nodes) for a visual scene, else None
        self._geom_data: Any = vm.createData() if (kind == "visual" and vm is not None) else None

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
    """Unit vectors spread evenly over the sphere (Fibonacci lattice), shape (n, 3)."""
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


def build_scene(robot, geometry: str) -> Scene:
    """The arm's meshcat scene: its links as visual or collision geometry (``geometry``)."""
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


def _visual_scene(robot) -> Scene:
    nodes, objects = [], []
    viz: Any = None      # Pinocchio's loader and its window, built on first need
    window: Any = None
    for gid, geom in enumerate(robot.visual_model.geometryObjects):
        path = f"/meshcat/{_ROOT}/visuals/{geom.name}"
        parts = collada_parts(geom) if geom.meshPath.lower().endswith(".dae") else None
        if parts is not None:
            for k, (vertices, normals, faces, color) in enumerate(parts):
                objects.append({"type": "set_object", "path": f"{path}/part{k}",
                                "object": mesh_object(vertices, normals, faces, color)})
        else:  # STL, OBJ, primitives, or a DAE trimesh cannot load: Pinocchio's loader
            if viz is None:
                viz, window = _pinocchio_loader(robot)
            before = len(window.commands)
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                viz.loadViewerGeometryObject(geom, pin.GeometryType.VISUAL)
            for w in caught:
                logger.warning("%s, %s: %s", robot.name, geom.name, mesh_error_line(str(w.message)))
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
    scale = float(np.ptp(Scene(robot, [], nodes, "visual", 1.0)
                         .sample_points(robot.home[None, :]), axis=0).max())
    logger.debug("%s: %d visual meshes", robot.name, len(nodes))
    return Scene(robot, objects, nodes, "visual", max(scale, 1e-3))


def _align_y(direction: np.ndarray) -> np.ndarray:
    """Rotation taking +y (three.js cylinder axis) onto ``direction`` (unit)."""
    return pin.Quaternion.FromTwoVectors(np.array([0.0, 1.0, 0.0]), direction).matrix()


def _simple_scene(robot) -> Scene:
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
    lengths = [float(np.linalg.norm(e - s)) for _, s, e in segments]
    reach = max(sum(lengths, 0.0), 1e-3)
    r_link = 0.022 * reach
    nodes: list[_Node] = []
    objects: list[dict] = []

    def add(kind, parent, local, geom, rgba, corners):
        path = f"/meshcat/{_ROOT}/simple/{kind}_{len(nodes)}"
        objects.append({"type": "set_object", "path": path,
                        "object": mesh_json(geom, rgba, shininess=40.0)})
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
        # (6, nv); a 1-DoF model's comes back as shape (6,), hence the reshape
        S = np.reshape(pin.getJointJacobian(model, data, jid, pin.LOCAL), (6, -1))[:, joint.idx_v]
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
    return Scene(robot, objects, nodes, "simple", reach)


def _cylinder(height: float, radius: float) -> dict:
    """three.js cylinder along its local y axis."""
    return {"type": "CylinderGeometry", "radiusTop": radius, "radiusBottom": radius,
            "height": height, "radialSegments": 40}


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


def style_commands(background, grid: bool) -> list[dict]:
    """The page's background colour (RGB in [0, 1]) and grid, as meshcat commands."""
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


def page_html(title: str, commands: list[dict], config: dict, antialias: bool = True) -> str:
    """A self-contained HTML page that replays the meshcat ``commands`` (offline, no server)."""
    packed = json.dumps([_pack(c) for c in commands])  # base64: nothing to escape
    # "</" would end the <script> element early (a title with "</script>")
    driver = _DRIVER_JS % {"config": json.dumps(config).replace("</", "<\\/")}
    antialias_js = "true" if antialias else "false"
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
  const renderer = new MeshCat.THREE.WebGLRenderer({{antialias: {antialias_js}, alpha: true}});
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
