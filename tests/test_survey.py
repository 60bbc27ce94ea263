"""``ftc-pin survey`` on a fast subset: one row per arm, broken files are rows, files written."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import ftc_pin
from ftc_pin.cli.app import main
from ftc_pin.experiments.survey import COLUMNS, parse_entries, survey, write_table

FIXTURES = Path(__file__).parent / "fixtures" / "urdf"


def test_survey_rows_for_an_arm_and_a_broken_file(tmp_path):
    """The paper's URDF runs (three ISEs, µs/step); a NaN-mass file is a 'refused' row naming the link."""
    entries = parse_entries([str(ftc_pin.two_link_urdf()), str(FIXTURES / "nan_mass.urdf")])
    rows = survey(entries, duration=3.0)
    arm, broken = rows
    assert arm["nv"] == 2 and arm["effort_limits"] == "urdf"
    assert all(isinstance(arm[f"ise_{k}"], float) for k in ("bc", "bceso", "ftbceso"))
    assert arm["us_per_step"] > 0
    assert broken["status"].startswith("refused:") and "'l2'" in broken["status"]
    paths = write_table(rows, tmp_path)
    with open(paths["csv"]) as fh:
        table = list(csv.DictReader(fh))
    assert [r["arm"] for r in table] == ["two_link_point_mass", "nan_mass"]
    assert list(table[0]) == list(COLUMNS)
    assert paths["png"].stat().st_size > 0
    per_arm = paths["md"].read_text().split("## Per arm\n\n")[1]
    assert per_arm.count("\n") == 4


def test_simulate_states_the_intake_in_metrics_json(tmp_path, capsys):
    """simulate on a URDF without effort limits: printed and written as estimated, with the value."""
    out = tmp_path / "run"
    code = main(["simulate", "--urdf", str(FIXTURES / "no_effort.urdf"), "--duration", "1",
                 "--controller", "ftbceso", "--out", str(out), "--quiet"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "effort limits estimated" in printed
    intake = json.loads((out / "metrics.json").read_text())["intake"]
    assert intake["effort_source"] == "estimated" and intake["effort_limits"] == [45.0]
    assert intake["effort_estimated"] == ["hinge"]


def test_default_gains_carry_to_a_real_arm_through_the_force_stage():
    """z1 (example-robot-data, gripper locked by structure), 12 s: FTBCESO no exit after 2 s, ISE < BC."""
    (row,) = survey(parse_entries(["z1"]), duration=12.0)
    assert row["locked"] == 1
    assert row["ftbceso_exits"] == 0
    assert row["ise_ftbceso"] < row["ise_bceso"] < row["ise_bc"]
    assert row["status"] == "ok"


def test_every_controller_and_the_mujoco_plant_in_one_row():
    """--controllers all and --plant mujoco: an ISE per registered controller and the MuJoCo gap."""
    from ftc_pin.control.registry import controller_names
    from ftc_pin.experiments.survey import markdown
    from ftc_pin.plant.mujoco_plant import MujocoOptions

    kinds = controller_names()
    (row,) = survey(parse_entries(["ur5"]), duration=1.0, controllers=kinds,
                    mujoco=MujocoOptions())
    for kind in kinds:
        assert isinstance(row[f"ise_{kind}"], float), (kind, row[f"ise_{kind}"])
    assert row["mujoco_status"] == "ok"
    assert 0.0 < row["mujoco_gap_rms"] < 1e-3
    table = markdown([row])
    assert "MuJoCo gap [rad]" in table and f"ISE {kinds[-1].upper()}" in table


def test_a_survey_on_mujoco_that_mujoco_did_not_import_is_not_ok(tmp_path, capsys):
    """`survey --plant mujoco` on an arm MuJoCo refuses: the row is not "ok", the summary counts
    it as not imported, and the survey exits 1 saying none ran on MuJoCo."""
    refused = str(FIXTURES / "mujoco_refused_inertia.urdf")
    argv = ["survey", refused, "--plant", "mujoco", "--duration", "0.3", "--engine", "python",
            "--out", str(tmp_path / "one"), "-q"]
    assert main(argv) == 1
    captured = capsys.readouterr()
    assert "0/1 arms ok (on Pinocchio and MuJoCo), 0 refused at load, 1 not imported by MuJoCo" \
        in captured.out
    err = [ln for ln in captured.err.splitlines() if ln.strip()]
    assert len(err) == 1 and "none of the 1 arms ran on the MuJoCo plant" in err[0]
    assert "A + B >= C" in err[0]
    with open(tmp_path / "one" / "survey.csv") as fh:
        (row,) = list(csv.DictReader(fh))
    assert row["status"].startswith("not run on MuJoCo (not imported: No MuJoCo plant")


def test_a_survey_on_mujoco_counts_the_arms_mujoco_did_not_import(tmp_path, capsys):
    """One arm MuJoCo refuses beside the paper's, which it imports: 1/2 ok, exit 1 naming it."""
    refused = str(FIXTURES / "mujoco_refused_inertia.urdf")
    argv = ["survey", refused, str(ftc_pin.two_link_urdf()), "--plant", "mujoco", "--duration",
            "0.3", "--engine", "python", "--out", str(tmp_path / "two"), "-q"]
    assert main(argv) == 1
    captured = capsys.readouterr()
    assert "1/2 arms ok (on Pinocchio and MuJoCo), 0 refused at load, 1 not imported" in captured.out
    assert "1 of 2 did not run on the MuJoCo plant asked for (not imported: " \
           "mujoco_refused_inertia)" in captured.err
