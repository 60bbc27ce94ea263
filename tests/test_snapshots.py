"""Tests of ftc_pin.render.snapshots: off-screen rendering with headless Chromium (Selenium).

The rendering tests (marked ``render``) need Debian's chromium and
chromium-driver (``.ci/run`` installs them); without them they fail with the
apt command to run, they never skip. The renders are shared through
module-scoped fixtures to keep the run short: one browser launch per robot and
geometry.
"""

from __future__ import annotations

import os
import re
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
from PIL import Image

import ftc_pin
import ftc_pin.render.snapshots as snapshots
from ftc_pin.exceptions import BrowserNotFound, InvalidParameter, RenderError
from ftc_pin.render import collada, scene
from ftc_pin.sim.scenario import Stage

SIZE = (360, 270)  # not the default, so that the size check means something
PANDA_FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]


# ----------------------------------------------------------------------------- helpers


@pytest.fixture(scope="module")
def browser() -> str:
    """A headless Chromium and its chromedriver (BrowserNotFound, with the fix, without)."""
    snapshots.find_driver()
    return snapshots.find_browser()


def background_of(img: np.ndarray) -> np.ndarray:
    """The background colour: the most common colour of the image border, shape (3,)."""
    border = np.concatenate([img[0], img[-1], img[:, 0], img[:, -1]])
    colours, counts = np.unique(border, axis=0, return_counts=True)
    return colours[np.argmax(counts)].astype(int)


def foreground(img: np.ndarray, tol: int = 12) -> np.ndarray:
    """Mask of the pixels that differ from the background, shape (h, w)."""
    return np.abs(img.astype(int) - background_of(img)).max(axis=2) > tol


def ur5_poses() -> np.ndarray:
    """Ten clearly different UR5 configurations, shape (10, 6) [rad]."""
    k = np.arange(10)[:, None]
    return np.hstack([0.35 * k - 1.5, -0.4 - 0.08 * k, 0.3 + 0.15 * k, -0.5 + 0 * k,
                      0.3 * k, 0 * k])


def leaked_browsers() -> list[int]:
    """PIDs of Chromium processes whose ftc_pin profile directory is gone (not cleaned up)."""
    leaked = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            args = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        for arg in args:
            m = re.match(rb"--user-data-dir=(.*ftc_pin_chromium_[^/]*)$", arg)
            if m and not Path(m.group(1).decode()).exists():
                leaked.append(int(entry.name))
    return leaked


@pytest.fixture(scope="module")
def ur5():
    return ftc_pin.RobotModel.from_example("ur5")


@pytest.fixture(scope="module")
def ur5_render(browser, ur5, tmp_path_factory):
    """Ten UR5 poses rendered in one call, as PNG files and arrays, with their camera."""
    out = tmp_path_factory.mktemp("ur5")
    qs = ur5_poses()
    camera = snapshots.auto_camera(ur5, qs, size=SIZE)
    paths = [out / f"pose_{i}.png" for i in range(len(qs))]
    images = snapshots.render_poses(ur5, qs, size=SIZE, camera=camera, out_paths=paths)
    return {"qs": qs, "camera": camera, "paths": paths, "images": images}


# ----------------------------------------------------------------------------- no browser


APT_FIX = "apt-get install -y chromium chromium-driver"


def test_find_browser_names_the_fix_when_env_var_is_wrong(monkeypatch):
    """A FTC_PIN_BROWSER that is not an executable raises BrowserNotFound saying how to fix it."""
    monkeypatch.setenv("FTC_PIN_BROWSER", "/nonexistent/chrome")
    with pytest.raises(BrowserNotFound, match=APT_FIX):
        snapshots.find_browser()


def test_find_browser_without_any_browser_says_how_to_install(monkeypatch, tmp_path):
    """With no browser on PATH, the error gives the apt command and the env variable."""
    monkeypatch.delenv("FTC_PIN_BROWSER", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(BrowserNotFound) as info:
        snapshots.find_browser()
    assert APT_FIX in str(info.value)
    assert "FTC_PIN_BROWSER" in str(info.value)


def test_missing_chromedriver_names_the_package(browser, monkeypatch, tmp_path):
    """With a browser but no chromedriver on PATH, rendering raises BrowserNotFound naming
    chromium-driver, before any browser starts."""
    monkeypatch.delenv("FTC_PIN_CHROMEDRIVER", raising=False)
    monkeypatch.setenv("FTC_PIN_BROWSER", browser)
    monkeypatch.setenv("PATH", str(tmp_path))
    arm = ftc_pin.RobotModel.from_urdf(ftc_pin.two_link_urdf())
    with pytest.raises(BrowserNotFound) as info:
        snapshots.render_poses(arm, np.zeros(2), size=SIZE)
    assert APT_FIX in str(info.value) and "chromedriver" in str(info.value)


def test_camera_projects_its_target_to_the_image_centre():
    """Camera.project puts the target at the centre and +z above it (z is up)."""
    cam = snapshots.Camera(position=(2.0, -3.0, 1.0), target=(0.1, 0.2, 0.3))
    px = cam.project([[0.1, 0.2, 0.3], [0.1, 0.2, 0.8]], (640, 480))
    np.testing.assert_allclose(px[0], [320, 240], atol=1e-9)
    assert px[1, 1] < px[0, 1]


def test_bad_arguments_are_rejected_before_any_browser_starts(ur5):
    """Wrong pose shapes, sizes and cameras raise InvalidParameter with the expected shape."""
    with pytest.raises(InvalidParameter, match=r"\(n, 6\)"):
        snapshots.render_poses(ur5, np.zeros((2, 5)))
    with pytest.raises(InvalidParameter, match="size"):
        snapshots.render_poses(ur5, ur5.home, size=(0, 10))
    with pytest.raises(InvalidParameter, match="Camera"):
        snapshots.render_poses(ur5, ur5.home, camera=((1, 1, 1), (0, 0, 0)))
    with pytest.raises(InvalidParameter, match="coincide"):
        snapshots.Camera(position=(1, 1, 1), target=(1, 1, 1))


def test_contact_sheet_is_a_labelled_grid(tmp_path):
    """contact_sheet lays out images in `columns` columns with a label strip under each row."""
    tiles = [np.full((60, 80, 3), 40 * k, dtype=np.uint8) for k in range(5)]
    labels = [f"t = {k * 5.0:.1f} s\nstage {k}" for k in range(5)]
    path = snapshots.contact_sheet(tiles, labels, tmp_path / "sheet.png", columns=3)
    sheet = np.asarray(Image.open(path).convert("RGB"))
    assert sheet.shape[1] == 3 * (80 + 6) + 6  # 3 columns
    assert sheet.shape[0] > 2 * 60  # 2 rows plus label strips
    # the label strip under the first tile holds dark text on white
    strip = sheet[6 + 60:6 + 60 + 20, 6:6 + 80]
    assert (strip.min(axis=2) < 100).sum() > 20
    with pytest.raises(InvalidParameter, match="one label per image"):
        snapshots.contact_sheet(tiles, labels[:2], tmp_path / "bad.png")


def example_mesh(subpath: str) -> str:
    """Absolute path of a mesh file shipped by example-robot-data."""
    import example_robot_data

    return os.path.join(example_robot_data.getModelPath(subpath), subpath)


def one_link_arm(tmp_path, mesh: str):
    """A one-joint arm whose moving link's visual is the mesh file ``mesh``."""
    path = tmp_path / "one_link.urdf"
    path.write_text(f"""<robot name="one_link">
  <link name="base"/>
  <link name="link1"><visual><geometry><mesh filename="{mesh}"/></geometry></visual>
    <inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0"
      iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="link1"/>
    <axis xyz="0 0 1"/><limit effort="10" velocity="1" lower="-1" upper="1"/></joint>
</robot>""")
    return ftc_pin.RobotModel.from_urdf(path)


def test_trimesh_parts_match_pinocchio_mesh(tmp_path):
    """The UR5 shoulder DAE loaded by trimesh: one part per material (dark housing, black,
    blue cap), with the triangle count (to 0.1 %) and the bounds of what Pinocchio (assimp)
    loaded."""
    arm = one_link_arm(tmp_path, example_mesh("ur_description/meshes/ur5/visual/shoulder.dae"))
    geom = arm.visual_model.geometryObjects[0]
    parts = collada.collada_parts(geom)
    assert parts is not None and len(parts) == 3
    vertices = np.concatenate([v for v, _, _, _ in parts])
    ref = np.asarray(geom.geometry.vertices())
    np.testing.assert_allclose(vertices.min(axis=0), ref.min(axis=0), atol=1e-5)
    np.testing.assert_allclose(vertices.max(axis=0), ref.max(axis=0), atol=1e-5)
    # assimp drops a few degenerate triangles (4 of 13492 here); trimesh keeps them
    assert abs(sum(len(f) for _, _, f, _ in parts) - geom.geometry.num_tris) <= 0.001 * \
        geom.geometry.num_tris
    blue = [rgb for _, _, _, rgb in parts if rgb[2] - rgb[0] > 0.1]
    assert len(blue) == 1
    for v, n, f, _ in parts:  # unit normals, faces index the part's own vertices
        np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-5)
        assert f.max() < len(v)


def test_dae_trimesh_returns_empty_falls_back_to_pinocchio_loader(tmp_path):
    """The ANYmal foot DAE (a broken texture reference: trimesh loads no triangle) is drawn by
    Pinocchio's meshcat loader instead: the scene still has an object for it."""
    arm = one_link_arm(tmp_path, example_mesh(
        "anymal_b_simple_description/meshes/foot/anymal_foot.dae"))
    assert collada.collada_parts(arm.visual_model.geometryObjects[0]) is None
    built = scene.build_scene(arm, "visual")
    objects = [c for c in built.commands if c["type"] == "set_object"]
    assert len(objects) == 1 and "/part" not in objects[0]["path"]


# ----------------------------------------------------------------------------- rendering


@pytest.mark.slow
@pytest.mark.render
def test_png_has_requested_size_and_shows_the_arm(ur5_render):
    """The PNG written has the requested size, and the arm covers part of the image."""
    img = np.asarray(Image.open(ur5_render["paths"][0]).convert("RGB"))
    assert img.shape == (SIZE[1], SIZE[0], 3)
    np.testing.assert_array_equal(img, ur5_render["images"][0])
    mask = foreground(img)
    assert 0.03 < mask.mean() < 0.8
    # the pixels around the projected shoulder (the arm's base) belong to the arm
    col, row = ur5_render["camera"].project([0.0, 0.0, 0.09], SIZE)[0].astype(int)
    assert mask[row - 4:row + 5, col - 4:col + 5].mean() > 0.5


@pytest.mark.render
def test_two_poses_differ_where_the_arm_moved(ur5, ur5_render):
    """Two poses give images that differ around both end-effector positions, and not at the
    image border (same camera, same background)."""
    a, b = ur5_render["images"][0], ur5_render["images"][5]
    diff = np.abs(a.astype(int) - b.astype(int)).max(axis=2) > 12
    cam = ur5_render["camera"]
    for q in (ur5_render["qs"][0], ur5_render["qs"][5]):
        col, row = cam.project(ur5.ee_position(q), SIZE)[0].astype(int)
        window = diff[max(row - 12, 0):row + 13, max(col - 12, 0):col + 13]
        assert window.mean() > 0.2, (q, col, row)
    border = np.concatenate([diff[0], diff[-1], diff[:, 0], diff[:, -1]])
    assert border.mean() < 0.02


@pytest.mark.render
def test_ten_poses_come_back_distinct_from_one_call(ur5_render):
    """render_poses returns one image per pose, all pairwise different."""
    images = ur5_render["images"]
    assert len(images) == 10
    for i in range(10):
        for j in range(i + 1, 10):
            changed = (np.abs(images[i].astype(int) - images[j].astype(int)).max(axis=2) > 12)
            assert changed.mean() > 0.003, (i, j)


def shading_levels(img: np.ndarray) -> int:
    """Number of distinct grey levels among the arm's pixels (a flat silhouette has a few)."""
    return len(np.unique(img[foreground(img)].astype(int).sum(axis=1) // 3))


def mesh_points(robot, q, per_mesh: int = 400) -> np.ndarray:
    """World points sampled on the visual meshes Pinocchio loaded, at q, shape (k, 3)."""
    rng = np.random.default_rng(0)
    data, geom_data = robot.model.createData(), robot.visual_model.createData()
    pin.forwardKinematics(robot.model, data, q)
    pin.updateGeometryPlacements(robot.model, data, robot.visual_model, geom_data)
    points = []
    for k, geom in enumerate(robot.visual_model.geometryObjects):
        vertices = np.asarray(geom.geometry.vertices())
        vertices = vertices[rng.choice(len(vertices), min(per_mesh, len(vertices)),
                                       replace=False)]
        placement = geom_data.oMg[k]
        points.append(vertices @ placement.rotation.T + placement.translation)
    return np.concatenate(points)


def mesh_coverage(img, robot, q, camera) -> float:
    """Fraction of the mesh points that land on the drawn arm (mask grown by one pixel)."""
    mask = foreground(img)
    grown = mask.copy()
    grown[1:] |= mask[:-1]
    grown[:-1] |= mask[1:]
    grown[:, 1:] |= mask[:, :-1]
    grown[:, :-1] |= mask[:, 1:]
    px = np.round(camera.project(mesh_points(robot, q), SIZE)).astype(int)
    inside = (px[:, 0] >= 0) & (px[:, 0] < SIZE[0]) & (px[:, 1] >= 0) & (px[:, 1] < SIZE[1])
    assert inside.mean() > 0.99  # the automatic camera frames the whole arm
    px = px[inside]
    return float(grown[px[:, 1], px[:, 0]].mean())


@pytest.mark.slow
@pytest.mark.render
def test_ur5_shows_its_meshes(ur5, ur5_render):
    """The UR5 image covers the silhouette of its meshes (a stick figure at the same camera
    does not), with dark joint housings and blue caps (meshcat's own DAE loader drops the
    housings) and shaded surfaces."""
    q, camera, img = ur5_render["qs"][3], ur5_render["camera"], ur5_render["images"][3]
    assert mesh_coverage(img, ur5, q, camera) > 0.97
    sticks = snapshots.render_poses(ur5, q, size=SIZE, camera=camera, geometry="simple")[0]
    assert mesh_coverage(sticks, ur5, q, camera) < 0.9  # the check can fail
    px = img[foreground(img)].astype(int)  # the arm's pixels
    assert (px.max(axis=1) < 70).mean() > 0.15  # dark housings
    assert ((px[:, 2] - px[:, 0] > 25) & (px[:, 2] < 200)).mean() > 0.05  # blue caps
    assert shading_levels(img) > 60


@pytest.mark.slow
@pytest.mark.render
def test_panda_shows_its_meshes(browser):
    """The Panda image covers the silhouette of its meshes, mostly white shaded shells with
    some black parts."""
    panda = ftc_pin.RobotModel.from_example("panda", locked_joints=PANDA_FINGERS)
    camera = snapshots.auto_camera(panda, panda.home, size=SIZE)
    img = snapshots.render_poses(panda, panda.home, size=SIZE, camera=camera)[0]
    assert mesh_coverage(img, panda, panda.home, camera) > 0.97
    px = img[foreground(img)].astype(int)
    assert (px.min(axis=1) > 225).mean() > 0.2  # white shells
    assert (px.max(axis=1) < 70).mean() > 0.005  # black parts
    assert shading_levels(img) > 60


@pytest.mark.slow
@pytest.mark.render
def test_two_link_arm_draws_links_and_point_masses(browser, tmp_path):
    """The point-mass 2-link URDF (no visual geometry) is drawn with cylinders and spheres:
    red masses at the elbow and at the end effector, orange links between them."""
    arm = ftc_pin.RobotModel.from_urdf(ftc_pin.two_link_urdf())
    assert arm.visual_model is None or arm.visual_model.ngeoms == 0
    q = np.array([0.5, 0.6])
    camera = snapshots.auto_camera(arm, q, size=SIZE)
    path = snapshots.snapshot(arm, q, tmp_path / "two_link.png", size=SIZE, camera=camera)
    img = np.asarray(Image.open(path).convert("RGB"))
    assert foreground(img).mean() > 0.01
    elbow = arm.frame_position(q, "link2")
    tip = arm.ee_position(q)
    for point in (elbow, tip):  # red spheres (the masses) where Pinocchio puts them
        col, row = camera.project(point, SIZE)[0].astype(int)
        r, g, b = img[row - 2:row + 3, col - 2:col + 3].reshape(-1, 3).mean(axis=0)
        assert r > 120 and g < 90 and b < 90, (point, r, g, b)
    col, row = camera.project(0.5 * (elbow + tip), SIZE)[0].astype(int)  # mid link 2
    r, g, b = img[row - 1:row + 2, col - 1:col + 2].reshape(-1, 3).mean(axis=0)
    assert r > 150 and 60 < g < 190 and b < 90, (r, g, b)


def test_closed_form_two_link_is_drawn_with_its_own_lengths():
    """TwoLinkPointMass (no Pinocchio model) is drawn as the URDF arm with its l1, l2."""
    closed = ftc_pin.TwoLinkPointMass(l1=0.7, l2=0.3)
    q = np.array([0.3, -0.5])
    drawn = snapshots.as_robot_model(closed)
    np.testing.assert_allclose(drawn.ee_position(q), closed.ee_position(q), atol=1e-12)
    assert drawn.visual_model is None or drawn.visual_model.ngeoms == 0


@pytest.mark.slow
@pytest.mark.render
def test_replay_html_is_self_contained(browser, ur5, tmp_path):
    """replay.html references nothing remote and, loaded with the network blocked, shows the
    arm (render_html fails if the page requests anything over the network)."""
    t = np.arange(0.0, 2.0 + 1e-9, 0.001)  # a 2 s run at 1 ms
    qs = np.tile(ur5.home, (len(t), 1))
    qs[:, 0] = 0.8 * np.sin(np.pi * t)
    qs[:, 2] = 1.2
    path = snapshots.write_replay_html(ur5, t, qs, tmp_path / "replay.html", fps=20)
    html = path.read_text(encoding="utf-8")
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html, re.IGNORECASE)
    assert not re.search(r"""<(script|link|img|iframe)[^>]+(src|href)=""", html, re.IGNORECASE)
    assert path.stat().st_size < 20e6
    img = snapshots.render_html(path, size=SIZE, at_time=0.5, offline=True)
    assert img.shape == (SIZE[1], SIZE[0], 3)
    assert foreground(img).mean() > 0.02


@pytest.mark.slow
@pytest.mark.render
def test_a_page_that_reaches_the_network_is_refused(browser, tmp_path):
    """render_html(offline=True) raises RenderError naming the remote URL when the page asks
    for one (the check of the test above can fail)."""
    arm = ftc_pin.RobotModel.from_urdf(ftc_pin.two_link_urdf())
    t = np.array([0.0, 0.1])
    path = snapshots.write_replay_html(arm, t, np.zeros((2, 2)), tmp_path / "replay.html")
    html = path.read_text(encoding="utf-8")
    path.write_text(html.replace("<body>", '<body><img src="http://example.invalid/x.png">', 1),
                    encoding="utf-8")
    with pytest.raises(RenderError, match=r"not self-contained.*example\.invalid"):
        snapshots.render_html(path, size=SIZE, offline=True)


def short_two_link_run(duration: float = 3.0):
    """A stand-in for a SimResult of the 2-link arm: t at 1 ms and q, with labels."""
    t = np.arange(0.0, duration + 1e-9, 0.001)
    q = np.stack([np.pi / 6 * np.sin(2 * np.pi * 0.1 * t),
                  np.pi / 6 * np.sin(2 * np.pi * 0.1 * t + np.pi / 3)], axis=1)
    return SimpleNamespace(arrays={"t": t, "q": q}, robot="two_link", controller="ftbceso")


STAGES = (Stage(0.0, "stage 1"), Stage(1.0, "stage 2"), Stage(2.0, "stage 3"))


@pytest.mark.slow
@pytest.mark.render
def test_run_snapshots_write_key_moments_sheet_and_replay(browser, tmp_path):
    """write_run_snapshots renders start, stage starts and end, a contact sheet and
    replay.html, and its note links them."""
    arm = ftc_pin.RobotModel.from_urdf(ftc_pin.two_link_urdf())
    note = snapshots.write_run_snapshots(arm, short_two_link_run(), STAGES, tmp_path,
                                         size=(160, 120))
    pngs = sorted((tmp_path / "snapshots").glob("*.png"))
    assert [p.name for p in pngs] == ["t_000.000s.png", "t_001.000s.png", "t_002.000s.png",
                                      "t_003.000s.png"]
    assert (tmp_path / "snapshots.png").is_file() and (tmp_path / "replay.html").is_file()
    assert "snapshots.png" in note and "replay.html" in note


def test_run_snapshots_without_browser_still_write_the_replay(monkeypatch, tmp_path):
    """With no browser, write_run_snapshots writes replay.html and says why PNGs were skipped."""
    monkeypatch.setenv("FTC_PIN_BROWSER", "/nonexistent/chrome")
    arm = ftc_pin.RobotModel.from_urdf(ftc_pin.two_link_urdf())
    note = snapshots.write_run_snapshots(arm, short_two_link_run(), STAGES, tmp_path)
    assert (tmp_path / "replay.html").is_file()
    assert not (tmp_path / "snapshots.png").exists()
    assert "skipped" in note and APT_FIX in note


@pytest.mark.render
def test_no_browser_process_survives_a_failed_render(browser, ur5):
    """A render that times out raises RenderError and leaves no Chromium process behind."""
    with pytest.raises(RenderError, match="timeout"):
        snapshots.render_poses(ur5, ur5.home, size=SIZE, timeout=0.05)
    deadline = time.monotonic() + 3.0  # processes killed a moment ago may still be exiting
    while leaked_browsers() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert leaked_browsers() == []
