"""Implausible inertias are said at intake (issue 37, item 5).

A forearm of 7.4 kg with 128 kg·m² (a radius of gyration of 4.2 m) saturated every controller
the whole run and exited 0 with status "ok". Here: the intake line naming the link.
"""

from __future__ import annotations

import logging
from pathlib import Path

import pytest

from ftc_pin.model.urdf_checks import GYRATION_ABSOLUTE, read_urdf

TWO_LINK = Path(__file__).resolve().parents[1] / "urdf" / "two_link_point_mass.urdf"


def _with_link2(inertial: str, geometry: str = "") -> str:
    """The paper's URDF with link2's <inertial> (and optional geometry) replaced."""
    text = TWO_LINK.read_text()
    start = text.index('<link name="link2">')
    end = text.index("</link>", start)
    return text[:start] + f'<link name="link2">\n{inertial}\n{geometry}\n  ' + text[end:]


FOREARM = """    <inertial>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <mass value="7.4"/>
      <inertia ixx="1" ixy="0" ixz="0" iyy="128" iyz="0" izz="128"/>
    </inertial>"""


@pytest.fixture(scope="module")
def forearm(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("forearm") / "forearm.urdf"
    path.write_text(_with_link2(FOREARM).replace('effort="100"', 'effort="7"'))
    return path


# ---------------------------------------------------------------- (a) the intake line

def test_the_issues_forearm_is_one_warning_naming_link_mass_inertia_gyration_and_fix(forearm):
    lines = read_urdf(forearm).inertia_warnings
    assert len(lines) == 1, lines
    line = lines[0]
    for said in ("link 'link2'", "7.4 kg", "128 kg·m²", "radius of gyration", "4.16 m",
                 "check the URDF's <inertial> of 'link2'"):
        assert said in line, (said, line)
    assert "\n" not in line


def test_the_paper_arm_and_a_plausible_solid_are_not_flagged(tmp_path):
    assert read_urdf(TWO_LINK).inertia_warnings == ()
    # a 0.8 m × 0.1 m × 0.1 m box of 2 kg: I_max = m (a² + b²) / 12 = 0.108 kg·m², k = 0.23 m
    box = """    <inertial>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.00333" ixy="0" ixz="0" iyy="0.108" iyz="0" izz="0.108"/>
    </inertial>"""
    shape = ('<visual><origin xyz="0.4 0 0"/><geometry><box size="0.8 0.1 0.1"/></geometry>'
             '</visual>')
    path = tmp_path / "box.urdf"
    path.write_text(_with_link2(box, shape))
    assert read_urdf(path).inertia_warnings == ()


def test_no_example_robot_data_urdf_is_flagged():
    """Placeholder inertias on sensor frames, fingers and fixed bases are not said (76 files)."""
    from example_robot_data.robots_loader import getModelPath

    root = Path(getModelPath("ur_description/urdf/ur5_robot.urdf"))      # .../robots
    said, read = [], 0
    for path in sorted(root.rglob("*.urdf")):
        try:
            lines = read_urdf(path).inertia_warnings
        except Exception:       # a file ftc_pin refuses for another reason (e.g. romeo_laas_small)
            continue
        read += 1
        said += [f"{path.name}: {line}" for line in lines]
    assert read >= 50 and said == [], said


def test_a_known_small_shape_bounds_the_gyration_below_the_absolute_bound(tmp_path):
    """k = 1.2 m < GYRATION_ABSOLUTE, but the link is a 0.1 m sphere at its own frame."""
    k = 1.2
    assert k < GYRATION_ABSOLUTE
    inertial = f"""    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="{k ** 2}" ixy="0" ixz="0" iyy="{k ** 2}" iyz="0" izz="{k ** 2}"/>
    </inertial>"""
    sphere = '<collision><geometry><sphere radius="0.1"/></geometry></collision>'
    path = tmp_path / "sphere.urdf"
    text = _with_link2(inertial, sphere).replace(
        '<joint name="ee_joint" type="fixed">\n    <parent link="link2"/>\n    '
        '<child link="end_effector"/>\n    <origin xyz="0.4 0 0"',
        '<joint name="ee_joint" type="fixed">\n    <parent link="link2"/>\n    '
        '<child link="end_effector"/>\n    <origin xyz="0.05 0 0"')
    path.write_text(text)
    (line,) = read_urdf(path).inertia_warnings
    assert "link 'link2'" in line and "the link's size 0.1 m" in line


def test_intake_logs_the_line_once(forearm, caplog):
    from ftc_pin.model.intake import load_arm

    with caplog.at_level(logging.WARNING, logger="ftc_pin"):
        load_arm(urdf=forearm)
    said = [r.getMessage() for r in caplog.records if "implausible inertia" in r.getMessage()]
    assert len(said) == 1 and said[0].startswith("forearm: link 'link2'"), said
