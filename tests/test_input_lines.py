"""Inputs that ended in a misleading line (issue 32): a TOML byte-order mark, a non-finite --v, a mesh.

Each test writes its own fixture and states the one line a user sees (or that the
input is accepted).
"""

from __future__ import annotations

import pytest

import ftc_pin
from ftc_pin.cli.app import main

URDF = str(ftc_pin.two_link_urdf())


def _run(argv, capsys):
    rc = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return rc, captured.out, [ln for ln in captured.err.splitlines() if ln.strip()]


def test_a_scenario_file_with_a_utf8_byte_order_mark_is_read(tmp_path):
    """A TOML file saved with a BOM (Windows editors) reads as the same file without it."""
    from ftc_pin.presets.arms import default_scenario
    from ftc_pin.sim.scenario_file import load_scenario_file, read_scenario_file

    text = 'duration = 0.5\n[gains]\nk10 = 7.0\n'
    plain, bom = tmp_path / "plain.toml", tmp_path / "bom.toml"
    plain.write_text(text, encoding="utf-8")
    bom.write_bytes(b"\xef\xbb\xbf" + text.encode("utf-8"))
    assert read_scenario_file(bom) == read_scenario_file(plain) == {"duration": 0.5,
                                                                     "gains": {"k10": 7.0}}
    base = default_scenario(ftc_pin.RobotModel.from_urdf(URDF, load_visuals=False), duration=30.0)
    scenario, gains = load_scenario_file(bom, base)
    assert scenario.duration == 0.5 and gains is not None and gains.k10 == 7.0


def test_the_byte_order_mark_is_accepted_by_the_command_line(tmp_path, capsys):
    """`simulate --scenario bom.toml` runs (exit 0) where it said "Invalid statement (line 1, column 1)"."""
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbfduration = 0.05\n")
    rc, _, err = _run(["simulate", "--urdf", URDF, "--scenario", bom, "--controller", "bc",
                       "--engine", "python", "-q", "--out", tmp_path / "o"], capsys)
    assert rc == 0, err
    assert not any("Invalid statement" in line for line in err)


@pytest.mark.parametrize("v,shown", [(["0", "inf"], "value 2 of 2 (joint2) is inf"),
                                     (["nan", "1"], "value 1 of 2 (joint1) is nan"),
                                     (["inf", "nan"], "value 1 of 2 (joint1) is inf (and 1 more)")])
def test_a_non_finite_velocity_is_named(v, shown, capsys):
    """`dynamics --v 0 inf`: the line names the value that is not finite (it said "got 2")."""
    rc, out, err = _run(["dynamics", "--urdf", URDF, "--v", *v], capsys)
    assert rc == 2 and len(err) == 1 and out == "", err
    assert f"--v: {shown}" in err[0] and "got 2" not in err[0]


def test_a_velocity_of_the_wrong_length_still_says_the_count(capsys):
    """Three numbers for a two-joint arm: the count is the cause, not finiteness."""
    rc, _, err = _run(["dynamics", "--urdf", URDF, "--v", "0", "0", "0"], capsys)
    assert rc == 2 and len(err) == 1 and "needs 2 numbers" in err[0] and "got 3" in err[0]


_LINKS = "".join(
    f'<link name="l{i}"><visual><geometry><mesh filename="{mesh}"/></geometry></visual>'
    f'<inertial><mass value="1"/><origin xyz="0.5 0 0"/><inertia ixx="0.01" iyy="0.01" izz="0.01" '
    f'ixy="0" ixz="0" iyz="0"/></inertial></link>' for i, mesh in ((1, "bad.stl"), (2, "bad.stl")))


def test_a_mesh_that_fails_to_load_is_one_warning_line(tmp_path, caplog):
    """A corrupt STL: one warning line naming the file and the parser's reason (it was six lines)."""
    from ftc_pin.model.loading import load_robot

    (tmp_path / "bad.stl").write_text("this is not an STL file\n")
    urdf = tmp_path / "mesh.urdf"
    urdf.write_text('<robot name="m"><link name="base"/>' + _LINKS
                    + '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>'
                      '<axis xyz="0 0 1"/><limit effort="10" velocity="1" lower="-3" upper="3"/></joint>'
                      '<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>'
                      '<origin xyz="1 0 0"/><axis xyz="0 0 1"/>'
                      '<limit effort="10" velocity="1" lower="-3" upper="3"/></joint></robot>')
    with caplog.at_level("WARNING"):
        robot, _ = load_robot(str(urdf), load_visuals=True)
    assert robot.visual_model is None and robot.nv == 2
    lines = [r.getMessage() for r in caplog.records if "visual geometry" in r.getMessage()]
    assert len(lines) == 1 and "\n" not in lines[0], lines
    assert f"Could not load resource {tmp_path / 'bad.stl'}" in lines[0]
    assert "STL" in lines[0] and "assimp.cpp" not in lines[0] and "at line" not in lines[0]
