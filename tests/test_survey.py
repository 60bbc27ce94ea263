"""``ftc-pin survey`` on a fast subset: one row per arm, broken files are rows, files written."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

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


def _row(arm, source, status="ok", flags="", **ise):
    row = {"arm": arm, "source": source, "flags": flags, "nq": 2, "nv": 2, "locked": 0,
           "effort_limits": "urdf", "ise_bc": "", "ise_bceso": "", "ise_ftbceso": "",
           "ise_pdg": "", "ise_stsmc": "", "best_baseline": "", "ftbceso_exits": 0,
           "us_per_step": 1.0, "mujoco_gap_rms": "", "mujoco_ise_bc": "", "mujoco_ise_ftbceso": "",
           "mujoco_ise_best": "", "mujoco_us_per_step": "", "mujoco_status": "", "status": status}
    row.update(ise)
    return row


def test_the_markdown_starts_with_a_per_source_summary():
    """Per source: descriptions that run, run only with the flag their refusal named, or are
    refused for a defect of the file; medians of FTBCESO's ISE over BC's and the best baseline's
    on each plant, and of the MuJoCo gap. Rows written by hand, so every number is known."""
    from ftc_pin.experiments.survey import markdown, outcome, source_summary

    rows = [
        _row("a", "pkg1", ise_bc=1.0, ise_ftbceso=0.1, ise_pdg=0.5, ise_stsmc=0.05,
             best_baseline="stsmc", mujoco_gap_rms=1e-5, mujoco_ise_bc=2.0, mujoco_ise_ftbceso=0.2,
             mujoco_ise_best=0.1, mujoco_status="ok"),
        _row("b", "pkg1", status="refused: 'b' is not one serial arm: ... Pass --ee FRAME ..."),
        _row("b", "pkg1", flags="--ee hand", ise_bc=1.0, ise_ftbceso=0.3, ise_pdg=0.6,
             ise_stsmc=float("inf"), best_baseline="pdg", mujoco_gap_rms=3e-5,
             mujoco_ise_bc=1.0, mujoco_ise_ftbceso=0.3, mujoco_ise_best=0.6,
             status="pdg degenerate: x", mujoco_status="ok"),
        _row("c", "pkg1", status="refused: 'c' has no mass on its moving links (...)"),
        _row("d", "pkg2", status="refused: 'd' is not one serial arm: ... Pass --ee FRAME"),
    ]
    assert [outcome([r for r in rows if r["arm"] == a]) for a in "abcd"] == [
        "runs", "runs with a flag", "refused: defect of the file", "refused: flag not tried"]
    one, two = source_summary(rows)
    assert (one["source"], one["descriptions"], one["rows"]) == ("pkg1", 3, 4)
    assert (one["runs"], one["runs with a flag"], one["refused: defect of the file"]) == (1, 1, 1)
    assert (one["rows_ran"], one["rows_ok"]) == (2, 1)
    assert one["ftbceso_over_bc"] == pytest.approx(0.2)          # median of 0.1 and 0.3
    assert one["ftbceso_over_best"] == pytest.approx(1.25)       # 0.1/0.05 = 2, 0.3/0.6 = 0.5
    assert one["mujoco_ftbceso_over_bc"] == pytest.approx(0.2)   # 0.2/2 = 0.1, 0.3/1 = 0.3
    assert one["mujoco_ftbceso_over_best"] == pytest.approx(1.25)
    assert one["mujoco_gap_rms"] == pytest.approx(2e-5)
    assert (two["descriptions"], two["refused: flag not tried"], two["ftbceso_over_bc"]) == (1, 1, "")
    table = markdown(rows)
    assert table.startswith("## Per source\n\n| source | descriptions | runs | runs with a flag |")
    assert "| pkg1 | 3 | 1 | 1 | 1 | 0 | 0 | 2 | 1 | 0.2 | 1.25 | 0.2 | 1.25 | 2e-05 |" in table
    assert "| **all** | 4 | 1 | 1 | 1 | 1 | 0 | 2 | 1 |" in table
    per_arm = table.split("## Per arm\n\n")[1].splitlines()
    assert len(per_arm) == 2 + len(rows)
    assert "| b | pkg1 | --ee hand | 2/2 |" in per_arm[4] and "| pdg | 0.3 | 0.5 |" in per_arm[4]


def test_a_refused_row_and_the_row_with_the_flag_it_names():
    """An entry with --ee: the plain row is refused naming --ee, the flagged one runs with it."""
    from ftc_pin.experiments.survey import SurveyEntry, outcome

    path = str(FIXTURES / "two_arms.urdf")
    entries = [SurveyEntry("two_arms", "fixtures", urdf=path),
               SurveyEntry("two_arms", "fixtures", urdf=path, ee="left_hand"),
               SurveyEntry("two_arms", "fixtures", urdf=path, lock=("none",))]
    plain, flagged, unlocked = survey(entries, duration=0.3)
    assert plain["status"].startswith("refused:") and "--ee left_hand" in plain["status"]
    assert flagged["flags"] == "--ee left_hand" and isinstance(flagged["ise_ftbceso"], float)
    assert flagged["nv"] < unlocked["nv"] and unlocked["flags"] == "--lock none"
    assert outcome([plain, flagged]) == "runs with a flag"


def test_bc_ftbceso_and_the_best_baseline_on_mujoco():
    """--mujoco-controllers best: BC, FTBCESO and the arm's best baseline on Pinocchio run on
    MuJoCo too, each with its ISE; "all" runs every controller there."""
    from ftc_pin.plant.mujoco_plant import MujocoOptions

    kinds = ("bc", "ftbceso", "pdg", "ladrc")
    (best,) = survey(parse_entries([str(ftc_pin.two_link_urdf())]), duration=0.5,
                     controllers=kinds, mujoco=MujocoOptions(), on_mujoco="best")
    assert best["best_baseline"] == min(("pdg", "ladrc"), key=lambda k: best[f"ise_{k}"])
    for column in ("bc", "ftbceso", "best"):
        assert isinstance(best[f"mujoco_ise_{column}"], float), column
    assert best["mujoco_status"] == "ok" and best["mujoco_us_per_step"] > 0
    assert best["mujoco_ise_best"] == pytest.approx(best[f"ise_{best['best_baseline']}"], rel=0.05)
    (every,) = survey(parse_entries([str(ftc_pin.two_link_urdf())]), duration=0.5,
                      controllers=kinds, mujoco=MujocoOptions(), on_mujoco="all")
    assert all(isinstance(every[f"mujoco_ise_{k}"], float) for k in kinds)


def test_mujoco_controllers_without_the_mujoco_plant_is_one_line(tmp_path, capsys):
    argv = ["survey", str(ftc_pin.two_link_urdf()), "--mujoco-controllers", "all",
            "--out", str(tmp_path / "x"), "-q"]
    assert main(argv) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and "needs --plant mujoco" in err[0], err
    assert not (tmp_path / "x").exists()


def test_the_corpus_has_50_descriptions_from_6_packages_each_pinned():
    """The default corpus as listed (no package needed: CI has no survey extra): >= 50 files from
    >= 6 packages besides ftc_pin's own, each package in the survey extra and pinned, and from
    >= 6 independent maintainers besides ftc_pin (robotology's two packages count once)."""
    import re

    from ftc_pin.experiments.survey import EXAMPLE_ARMS, EXAMPLE_FLAGS, MAINTAINERS, PACKAGE_ARMS

    root = Path(__file__).parents[1]
    files = {("example-robot-data", name) for name in EXAMPLE_ARMS} | {("ftc_pin", "2-link")}
    files |= {("example-robot-data", "ur3_robot.urdf")}
    files |= {(package, rel) for package, _, _, arms in PACKAGE_ARMS for rel, _ in arms}
    assert len(files) >= 50 and len({p for p, _ in files}) >= 7
    sources = {p for p, _ in files}
    assert sources <= set(MAINTAINERS), sources - set(MAINTAINERS)
    assert len({MAINTAINERS[p] for p in sources} - {MAINTAINERS["ftc_pin"]}) >= 6
    assert set(EXAMPLE_FLAGS) <= set(EXAMPLE_ARMS)
    pyproject = (root / "pyproject.toml").read_text()
    extra = re.search(r"^survey = \[(.*?)\]", pyproject, re.S | re.M).group(1)
    pins = (root / "constraints.txt").read_text()
    for package, _, _, _ in PACKAGE_ARMS:
        assert re.search(rf'"{package}>=[\d.]+,<[\d.]+"', extra), package
        assert re.search(rf"^{package}==[\d.]+$", pins, re.M), package


def test_every_listed_file_is_in_its_installed_package():
    """Each PACKAGE_ARMS path is a relative URDF path inside its package, and names a file of the
    package's wheel where the package is installed (CI has no survey extra: there only the
    paths' form is checked); a flagged row repeats a listed file."""
    from pathlib import PurePosixPath

    from ftc_pin.experiments.survey import PACKAGE_ARMS, _package_root

    for package, where, _, arms in PACKAGE_ARMS:
        plain = {rel for rel, flags in arms if flags is None}
        assert {rel for rel, _ in arms} == plain, package
        for rel in plain:
            path = PurePosixPath(rel)
            assert not path.is_absolute() and ".." not in path.parts, (package, rel)
            assert path.suffix == ".urdf", (package, rel)
        try:
            root = _package_root(package, where)
        except ImportError:
            continue
        missing = [rel for rel in plain if not (root / rel).is_file()]
        assert not missing, (package, missing)


def test_a_package_not_installed_is_skipped_with_one_warning(monkeypatch, caplog):
    from ftc_pin.experiments import survey as module

    monkeypatch.setattr(module, "PACKAGE_ARMS", (
        ("no-such-package", "dist:share", "stem", (("a.urdf", None),)),
        ("no-such-module", "no_such_module_xyz", "stem", (("b.urdf", None), ("b.urdf", {"ee": "x"})))))
    with caplog.at_level("WARNING"):
        entries = module.default_corpus()
    assert {e.source for e in entries} == {"ftc_pin", "example-robot-data"}
    said = [r.getMessage() for r in caplog.records if "not installed" in r.getMessage()]
    assert said == ["survey: no-such-package is not installed (pip install no-such-package): its 1 "
                    "rows are skipped", "survey: no-such-module is not installed (pip install "
                    "no-such-module): its 2 rows are skipped"]


def test_ftbcesos_own_failure_is_said_before_the_baselines_that_diverged():
    """iCubErzelli02 --ee l_hand_dh_frame: FTBCESO's ISE 9006 against BC's 14.6 while seven
    baselines diverged; its row said only "bceso diverged; pdg diverged; ...", hiding it."""
    from ftc_pin.experiments.survey import arm_status

    row = {"ftbceso_exits": 0, "ise_bc": 14.6, "ise_ftbceso": 9006.0}
    assert arm_status(row, ["pdg diverged"]) == "FTBCESO ISE not below BC; pdg diverged"
    assert arm_status({**row, "ise_ftbceso": 0.1}, []) == "ok"
    assert arm_status({**row, "ise_ftbceso": 0.1, "ftbceso_exits": 2}, ["pdg diverged"]) == \
        "FTBCESO leaves the funnel; pdg diverged"
    diverged = {**row, "ise_ftbceso": float("inf")}
    assert arm_status(diverged, ["ftbceso diverged"]) == "ftbceso diverged"


def test_an_unknown_set_of_mujoco_controllers_is_an_ftc_pin_error():
    from ftc_pin.exceptions import InvalidParameter
    from ftc_pin.experiments.survey import mujoco_kinds

    with pytest.raises(InvalidParameter, match="--mujoco-controllers must be one of ftbceso, best, all"):
        mujoco_kinds(("bc", "ftbceso"), "most")
