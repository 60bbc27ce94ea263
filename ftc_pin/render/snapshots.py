"""Off-screen rendering of arm poses: PNG snapshots, a self-contained replay page, contact sheets.

The arm is drawn as a meshcat scene built without a meshcat server: the
commands that ``meshcat.Visualizer`` would send are built (or recorded) in
Python and embedded, with meshcat's JavaScript, into one static HTML page
(:mod:`ftc_pin.render.scene`). One headless Chromium is started per call,
driven by Selenium through Debian's chromedriver (:mod:`ftc_pin.render.browser`);
the page steps through the poses and returns each frame from the WebGL
canvas, so rendering N poses costs one browser start plus N renders. WebGL
runs on the CPU through SwiftShader (DESIGN.md §4). The browser is quit and
its temporary profile removed when a call ends, whether it succeeded or not.

Arms with visual geometry are drawn with their meshes (Collada files loaded by
trimesh in :mod:`ftc_pin.render.collada`, other meshes through Pinocchio's
``MeshcatVisualizer`` loader); arms without (the paper's point-mass 2-link
URDF) with cylinders for links and joint axes and spheres for masses.

The camera frames the arm automatically from the drawn geometry (hull points
of the meshes, boxes of the simple shapes) over all the given poses
(:func:`auto_camera`); a :class:`Camera` overrides it. Nothing reaches the
network: the page has no external reference, and Chromium runs with
background networking disabled and every host name resolving to nothing.
"""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from ftc_pin._outputs import atomic_write, write_text
from ftc_pin.exceptions import InvalidParameter, RenderError
from ftc_pin.render.browser import (
    BROWSER_ENV,  # noqa: F401  (public here)
    DRIVER_ENV,  # noqa: F401  (public here)
    Chromium,
    decode_png,
    find_browser,
    find_driver,
)
from ftc_pin.render.camera import (
    Camera,
    as_robot_model,
    auto_camera,
    check_camera,
    check_poses,
    check_size,
    fit_camera,
)
from ftc_pin.render.contact_sheet import contact_sheet
from ftc_pin.render.scene import build_scene, page_html, style_commands

logger = logging.getLogger(__name__)

__all__ = [
    "Camera",
    "auto_camera",
    "contact_sheet",
    "find_browser",
    "find_driver",
    "render_html",
    "render_poses",
    "snapshot",
    "write_replay_html",
    "write_run_snapshots",
]

DEFAULT_BACKGROUND = (0.74, 0.78, 0.83)  # blue-grey: white (Panda, Z1) and dark arms show


# ----------------------------------------------------------------------------- camera



# ----------------------------------------------------------------------------- public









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
        BrowserNotFound: no Chromium or chromedriver (see :func:`find_browser`,
            :func:`find_driver`).
        RenderError: the browser failed, timed out, or there is nothing to draw.
        InvalidParameter: bad shapes or sizes.
    """
    robot = as_robot_model(robot)
    qs = check_poses(robot, qs)
    size = check_size(size)
    camera = check_camera(camera)
    if out_paths is not None and len(out_paths) != len(qs):
        raise InvalidParameter(f"out_paths has {len(out_paths)} entries for {len(qs)} poses: "
                               "give one path per pose.")
    t0 = time.monotonic()
    scene = build_scene(robot, geometry)
    if camera is None:
        camera = fit_camera(scene.sample_points(qs), size, 35.0, None, 0.05)
    config = {
        "paths": [n.path for n in scene.nodes],
        "objects": [c["path"] for c in scene.commands if c["type"] == "set_object"],
        "frames": np.round(scene.matrices(qs), 7).tolist(),
        "camera": camera.to_js(scene.size_scale),
        "size": list(size),
        "title": "",
    }
    style = style_commands(background, grid)
    if grid and scene.size_scale < 2.5:
        # a 4 m grid (software WebGL drops lines that pass behind the camera: keep it small)
        style.append({"type": "set_property", "path": "/Grid", "property": "scale",
                      "value": [0.2, 0.2, 0.2]})
    html = page_html(robot.name, scene.commands + style, config, antialias=antialias)
    images = []
    workdir = tempfile.mkdtemp(prefix="ftc_pin_render_")
    try:
        page = Path(workdir) / "scene.html"
        page.write_text(html, encoding="utf-8")
        t1 = time.monotonic()
        with Chromium(size, timeout) as browser:
            browser.open(page.as_uri(), "window.ftcPin !== undefined && window.ftcPin.loaded()")
            t2 = time.monotonic()
            for i in range(len(qs)):
                images.append(decode_png(browser.evaluate(f"window.ftcPin.capture({i})")))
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

        def png_writer(img: np.ndarray):
            return lambda tmp: Image.fromarray(img).save(tmp, format="PNG")

        for img, path in zip(images, out_paths):
            atomic_write(path, png_writer(img))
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
        geometry: as in :func:`render_poses`.
        background: as in :func:`render_poses`.
        grid: draw the floor grid and world axes (default on, unlike :func:`render_poses`).
        loop: repeat the animation (else play once).
        title: text shown in the top left corner; default the robot name.
        max_frames: upper bound on the number of frames kept.

    Returns:
        The path written.
    """
    robot = as_robot_model(robot)
    qs = check_poses(robot, qs)
    t = np.asarray(t, dtype=float)
    if t.shape != (len(qs),) or not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise InvalidParameter(f"t must be finite, non-decreasing, shape ({len(qs)},) like "
                               f"qs; got shape {t.shape}.")
    if not (np.isfinite(fps) and fps > 0):
        raise InvalidParameter(f"fps must be > 0, got {fps!r}.")
    if int(max_frames) < 1:
        raise InvalidParameter(f"max_frames must be >= 1, got {max_frames!r}.")
    camera = check_camera(camera)
    duration = float(t[-1] - t[0])
    n = int(min(max_frames, np.floor(duration * fps) + 1)) if duration > 0 else 1
    wanted = t[0] + np.linspace(0.0, duration, n) if n > 1 else t[:1]
    idx = np.unique(np.clip(np.searchsorted(t, wanted - 1e-12), 0, len(t) - 1))
    times, poses = t[idx] - t[0], qs[idx]
    scene = build_scene(robot, geometry)
    if camera is None:
        camera = fit_camera(scene.sample_points(poses), (16, 9), 35.0, None, 0.08)
    commands = list(scene.commands) + style_commands(background, grid)
    first = scene.matrices(poses[:1])[0]
    for k, node in enumerate(scene.nodes):  # initial pose, with the mesh scale
        commands.append({"type": "set_transform", "path": node.path,
                         "matrix": first[16 * k:16 * k + 16].tolist()})
    rate = 1000.0  # keyframe times are "frames" at this rate: time = key / rate [s]
    # per node: flat positions (x, y, z ...) and quaternions (x, y, z, w ...)
    tracks: dict[str, tuple[list[float], list[float]]] = {node.path: ([], []) for node in scene.nodes}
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
              "frames": [], "camera": camera.to_js(scene.size_scale), "size": None,
              "title": robot.name if title is None else title}
    html = page_html(f"{robot.name} replay", commands, config)
    path = write_text(path, html)
    logger.info("wrote %s: %d frames over %.3g s, %.1f MB", path, len(times), duration,
                path.stat().st_size / 1e6)
    return path


#: URL schemes that never leave the machine: the page's own files and inline data, and the
#: browser's internal pages (Chromium ≥ 150 fetches chrome:// resources for its own UI)
_LOCAL_SCHEMES = ("file:", "data:", "blob:", "about:", "chrome:", "chrome-untrusted:",
                  "chrome-extension:", "devtools:")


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
    size = check_size(size)
    with Chromium(size, timeout, network_log=offline) as browser:
        if offline:
            browser.set_offline()
        browser.open(path.as_uri(), "window.viewer !== undefined")
        seek = "" if at_time is None else \
            f"viewer.animator.pause(); viewer.animator.seek({float(at_time)!r});"
        image = decode_png(browser.evaluate(
            f"(() => {{ {seek} return viewer.capture_image(); }})()"))
        requested = browser.requested_urls() if offline else []
    remote = [u for u in requested if not u.startswith(_LOCAL_SCHEMES)]
    if remote:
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
        result: a :class:`~ftc_pin.sim.result.SimResult` (uses its ``t`` and ``q``).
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



