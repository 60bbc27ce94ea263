"""Generated cases past the argument parser (issue 22): data safety, silent results, API arguments.

* ``data``: a folder of the user's own files, and a command (with and without
  ``--force``) that would write one of them, or writes beside them: the user's
  files must be byte-identical afterwards (else the verdict is ``data loss``),
  and a refusal is one line before any work.
* ``silent``: runs that did nothing or mean little: refused, exit 1 with a line,
  or a result that carries the warning (a ``check`` of what was written).
* ``apiarg``: public functions given bad arguments: an FtcPinError, never a raw
  OSError / KeyError / TypeError.

Most cases fail before any simulation; the few that run simulate 0.05 s on the
Python engine without figures where the property allows.
"""

from __future__ import annotations

import json
from pathlib import Path

from bad_inputs import URDF_TEXT, Case, Dir, File, Tmp

USER = b"the user's own file\n"
NOT_OURS = ("not written by ftc-pin",)


def _user_files(names) -> dict:
    return {name: USER + name.encode() for name in names}


def _declared():
    """(command, base argv without --out, the --out value, declared names, takes --force) per command."""
    from ftc_pin.campaign.run import CAMPAIGN_FILES
    from ftc_pin.experiments.arm_runs import run_files
    from ftc_pin.experiments.reproduce import REPRODUCE_FILES
    from ftc_pin.experiments.survey import survey_files
    from ftc_pin.resources import two_link_urdf
    from ftc_pin.studies.study_report import ORDERING_FILES, PARETO_FILES

    urdf = str(two_link_urdf())
    sim = ("simulate", "--urdf", urdf, "--duration", "0.05", "--controller", "bc", "--engine", "python")
    sim_names, _ = run_files(("bc",))
    snap_names, _ = run_files(("bc",), snapshots=True)
    return [
        ("simulate", sim, "run", sim_names, True),
        ("simulate-snapshots", (*sim, "--snapshots"), "run",
         (*[n for n in snap_names if n not in sim_names], "snapshots/t_000.000s.png"), True),
        ("reproduce", ("reproduce",), "run", (*REPRODUCE_FILES, "snapshots/t_000.000s.png"), True),
        ("campaign", ("campaign", "--paper", "--runs", "1"), "run", CAMPAIGN_FILES, False),
        ("study-pareto", ("study", "pareto", "--budget", "1"), "run", PARETO_FILES, True),
        ("study-ordering", ("study", "ordering", "--samples", "1"), "run", ORDERING_FILES, True),
        ("survey", ("survey", urdf, "--duration", "0.05"), "run", survey_files(), True),
        ("tune", ("tune", "--paper"), "run/gains.toml", ("gains.toml", "gains.json"), True),
        ("snapshot", ("snapshot", "--urdf", urdf), "run/pose.png", ("pose.png",), True),
    ]


def data_cases() -> list[Case]:
    """A user's file at every path a command declares, with and without --force: refused, untouched."""
    out = []
    for label, argv, target, names, has_force in _declared():
        folder = "run" if target == "run" else str(Path(target).parent)
        for name in names:
            for force in ((False, True) if has_force else (False,)):
                out.append(Case(
                    f"data:{label}:{name}{':force' if force else ''}", "data",
                    (*argv, "--out", Tmp(target), *(("--force",) if force else ())),
                    needle=(Path(name).name, *NOT_OURS),
                    tags={"user": _user_files([f"{folder}/{name}"])}))
    # beside the user's files (none at a declared path): without --force a run folder is
    # refused as not empty; with --force the run is written and the user's files stay.
    urdf = _declared()[0][1]
    beside = _user_files(["run/notes.txt", "run/bceso.npz", "run/fig_mine.png", "run/REPORT.md",
                          "run/snapshots/mine.png", "run/old.npz"])
    out += [
        Case("data:simulate:beside", "data", (*urdf, "--out", Tmp("run")), needle=("--force",),
             tags={"user": beside}),
        Case("data:simulate:beside:force-twice", "data", (*urdf, "--out", Tmp("run"), "--force", "-q"),
             code=0, tags={"user": beside, "twice": True,
                           "check": _wrote("run", "metrics.json", "bc.npz")}),
        Case("data:campaign:beside", "data",
             ("campaign", "--paper", "--runs", "1", "--duration", "0.05", "--no-plots", "--out",
              Tmp("run")), code=0, tags={"user": beside, "check": _wrote("run", "runs.csv")}),
        Case("data:tune:beside", "data",
             ("tune", "--paper", "--out", Tmp("run/gains.toml")), needle=("gains.json", *NOT_OURS),
             tags={"user": {**beside, "run/gains.json": USER}}),
    ]
    return out


def _wrote(folder: str, *names: str):
    """A check: the run wrote ``names`` into ``folder`` and listed them in the manifest."""
    def check(root: Path, out: str, err: str) -> str | None:
        from ftc_pin._outputs import MANIFEST

        manifest = json.loads((root / folder / MANIFEST).read_text())["files"]
        missing = [n for n in names if not (root / folder / n).is_file() or n not in manifest]
        return f"did not write {missing}" if missing else None
    return check


def silent_cases() -> list[Case]:
    """Runs that did nothing (exit 1 and why) or mean little (a warning in what is written)."""
    from ftc_pin.resources import two_link_urdf

    urdf = str(two_link_urdf())
    weak = URDF_TEXT.replace('effort="100"', 'effort="1"', 1)
    no_effort = URDF_TEXT.replace(' effort="100"', "", 1)
    fixed = URDF_TEXT.replace('lower="-3.14159265" upper="3.14159265"', 'lower="0.5" upper="0.5"', 1)
    quick = ("--duration", "0.05", "--controller", "bc", "--engine", "python", "-q")
    far = '[[faults]]\nkind = "loss_of_effectiveness"\njoints = ["joint9"]\n'
    offset = "initial_offset = [3.0, 3.0]\n"
    return [
        Case("silent:payload-weak-limit", "silent", call=lambda d: _payload_run(d, weak)),
        Case("silent:payload-no-effort", "silent", call=lambda d: _payload_run(d, no_effort)),
        Case("silent:saturated-most-of-the-run", "silent", call=_saturated_run),
        Case("silent:campaign-all-errors", "silent",
             ("campaign", "--paper", "--runs", "2", "--initial-error", "5", "--out", Tmp("c")),
             code=1, needle=("all 6 runs failed",)),
        Case("silent:tune-all-failed", "silent",
             ("tune", "--paper", "--scenario", File("off.toml", offset), "--out", Tmp("t.toml")),
             code=1, needle=("no gains",), tags={"absent": ["t.toml", "t.json"]}),
        Case("silent:scenario-0-bytes", "silent",
             ("simulate", "--urdf", urdf, "--scenario", File("empty.toml", ""), "--out", Tmp("o")),
             needle=("empty",)),
        Case("silent:runs-absurd", "silent",
             ("campaign", "--paper", "--runs", "1000000000", "--out", Tmp("c")), needle=("1000000",)),
        Case("silent:dt-subnormal", "silent",
             ("simulate", "--urdf", urdf, "--dt", "1e-320", "--out", Tmp("o")), needle=("dt",)),
        Case("silent:fault-on-locked-joint", "silent",
             ("simulate", "--urdf", str(Path(__file__).parent / "fixtures" / "urdf" / "arm_gripper.urdf"),
              "--scenario", File("f.toml", far.replace("joint9", "slide_l")), *quick, "--out", Tmp("o")),
             needle=("slide_l", "locked")),
        Case("silent:joint-without-range", "silent",
             call=lambda d: _refuse_unless(_intake(d, fixed).intake.warnings, "lower = upper")),
        Case("silent:window-beyond-run", "silent", call=_window_beyond_run),
        Case("silent:study-seed", "silent", ("study", "pareto", "--seed", "-1", "--out", Tmp("s")),
             needle=("--seed",)),
        Case("silent:study-factor", "silent", ("study", "ordering", "--factor", "0.5", "--out", Tmp("s")),
             needle=("--factor",)),
        Case("silent:survey-duration", "silent", ("survey", "--duration", "-1", "--out", Tmp("s")),
             needle=("--duration",)),
        Case("silent:survey-q", "silent",
             ("survey", "-q", "--duration", "-1", "--out", Tmp("s")), needle=("--duration",)),
        Case("silent:xacro", "silent", ("dynamics", "--urdf", File(
            "a.urdf", URDF_TEXT.replace("<robot ", '<robot xmlns:xacro="http://www.ros.org/wiki/xacro" ')
            .replace('<mass value="1.0"/>', '<mass value="${m}"/>'))), needle=("xacro",)),
        Case("silent:url", "silent", ("dynamics", "--urdf", "http://example.com/arm.urdf"),
             needle=("http://example.com/arm.urdf", "download")),
        Case("silent:negative-effort", "silent", ("dynamics", "--urdf", File(
            "n.urdf", URDF_TEXT.replace('effort="100"', 'effort="-5"', 1))), needle=("joint1", "negative")),
    ]


def _short_run(robot, plant=None, effort_limit=None) -> dict:
    """metrics.json's entry of a 0.05 s BC run (Python engine, no files)."""
    from ftc_pin.experiments.arm_runs import controller_summary, run_arm
    from ftc_pin.presets.arms import default_scenario

    scenario = default_scenario(robot, duration=0.05, effort_limit=effort_limit)
    run = run_arm(robot, controllers=("bc",), scenario=scenario, plant=plant, engine="python")
    return controller_summary(run["results"]["bc"], scenario)


def _payload_run(folder: Path, text: str):
    """--payload 1.0 on an arm whose URDF limit the intake replaced: the plant saturates at the estimate."""
    from ftc_pin.exceptions import FtcPinError
    from ftc_pin.model.payload import with_payload

    robot = _intake(folder, text)
    entry = _short_run(robot, with_payload(robot, 1.0))
    if entry["saturation_time"] < 0.02 and robot.effort_limit[0] > 1.0:
        raise FtcPinError(f"the plant keeps the intake's limits {robot.intake.effort_limits}")


def _saturated_run(folder: Path):
    """--effort-limit 1: saturated all the time, and metrics.json says so."""
    from ftc_pin import two_link_urdf
    from ftc_pin.model.intake import load_arm

    entry = _short_run(load_arm(two_link_urdf()), effort_limit=1.0)
    return _refuse_unless(entry["warnings"] if entry["saturated_fraction"] > 0.5 else [],
                          "saturated")


def _refuse_unless(found, needle: str):
    """Turn "the expected warning is there" into the suite's clear verdict (an FtcPinError)."""
    from ftc_pin.exceptions import FtcPinError

    text = " ".join(found)
    if needle.lower() in text.lower():
        raise FtcPinError(f"warned: {text[:150]}")
    return None   # silent


def _intake(folder: Path, text: str):
    from ftc_pin.model.intake import load_arm

    path = folder / "arm.urdf"
    path.write_text(text)
    return load_arm(path)


_SHARED: dict = {}


def _result():
    """One 0.05 s run of the paper's arm (Python engine), shared by the API cases."""
    if "r" not in _SHARED:
        import dataclasses

        from ftc_pin.presets.paper import PAPER_GAINS, paper_robot
        from ftc_pin.sim.scenario import paper_scenario
        from ftc_pin.sim.simulator import simulate

        robot = paper_robot()
        scenario = paper_scenario(duration=0.05, metrics_window=(0.0, 0.05))
        gains = dataclasses.replace(PAPER_GAINS)
        _SHARED["r"] = simulate(gains.controller("bc", robot), scenario, engine="python")
    return _SHARED["r"]


def _window_beyond_run(folder: Path):
    """A window past the run's end: refused naming the run's span (the FtcPinError is the verdict)."""
    from ftc_pin.sim.metrics import run_metrics

    run_metrics(_result(), (0.0, 100.0))


def api_cases() -> list[Case]:
    """Public functions with bad arguments: an FtcPinError naming the argument."""
    import numpy as np

    from ftc_pin._outputs import OutputFolder
    from ftc_pin.campaign.campaign import Campaign
    from ftc_pin.campaign.source import RobotSource
    from ftc_pin.exceptions import InvalidType, OutputPathError, ResourceLimit, ResultFileError
    from ftc_pin.sim.metrics import run_metrics
    from ftc_pin.sim.result import SimResult

    def window(w):
        return lambda d: run_metrics(_result(), w)

    def save_foreign(d, **entries):
        np.savez(d / "f.npz", **entries)
        return SimResult.from_npz(d / "f.npz")

    def robot(**kw):
        from ftc_pin import RobotModel, two_link_urdf

        base = RobotModel.from_urdf(two_link_urdf(), load_visuals=False)
        return RobotModel(base.model, **kw)

    calls = [
        ("run_metrics(window=-1..1)", window((-1.0, 1.0)), ValueError, "window"),
        ("run_metrics(window=nan)", window((float("nan"), 1.0)), ValueError, "window"),
        ("run_metrics(window='ab')", window("ab"), InvalidType, "window"),
        ("run_metrics(window=5)", window(5.0), InvalidType, "window"),
        ("run_metrics(window=3 entries)", window((0.0, 0.02, 0.04)), InvalidType, "window"),
        ("run_metrics(window=reversed)", window((0.04, 0.01)), ValueError, "t0 < t1"),
        ("run_metrics(window after run)", window((10.0, 20.0)), ValueError, "after the run"),
        ("run_metrics(None)", lambda d: run_metrics(None, (0, 1)), InvalidType, "SimResult"),
        ("to_npz(folder)", lambda d: _result().to_npz(d), OutputPathError, "folder"),
        ("to_npz(unwritable)", lambda d: _result().to_npz("/proc/ftc_pin.npz"), None, "cannot write"),
        ("to_npz(None)", lambda d: _result().to_npz(None), InvalidType, "file name"),
        ("to_csv(folder)", lambda d: _result().to_csv(d), OutputPathError, "folder"),
        ("to_csv(unwritable)", lambda d: _result().to_csv("/proc/ftc_pin.csv"), None, "cannot write"),
        ("from_npz(meta not an object)", lambda d: save_foreign(d, meta=np.array("5")),
         ResultFileError, "meta"),
        ("from_npz(meta without keys)", lambda d: save_foreign(d, meta=np.array('{"robot": "x"}')),
         ResultFileError, "lacks"),
        ("from_npz(no arrays)", lambda d: save_foreign(d, meta=np.array(json.dumps(
            {"robot": "x", "controller": "bc", "joint_names": ["a"], "dt": 0.1,
             "integrator": "ode3"}))), ResultFileError, "lacks"),
        ("RobotModel(effort_limits='x')", lambda d: robot(effort_limits="x"), InvalidType, "effort_limits"),
        ("RobotModel(effort_limits=[1])", lambda d: robot(effort_limits=[1.0]), ValueError, "effort_limits"),
        ("RobotModel(locked_joints=5)", lambda d: robot(locked_joints=5), InvalidType, "locked_joints"),
        ("Campaign(runs=1e9)", lambda d: Campaign.create(RobotSource("paper"), runs=10 ** 9),
         ResourceLimit, "at most"),
        ("Scenario(dt=1e-320)", lambda d: __import__("ftc_pin").Scenario(dt=1e-320), ResourceLimit, "dt"),
        ("OutputFolder(file)", lambda d: (d / "f").write_text("x") and OutputFolder(d / "f", command="x"),
         OutputPathError, "file"),
        ("load_arm(url)", lambda d: __import__("ftc_pin.model.intake", fromlist=["x"]).load_arm(
            "https://x.org/a.urdf"), None, "https://x.org/a.urdf"),
    ]
    return [Case(f"apiarg:{name}", "apiarg", call=fn, exc=exc, needle=(needle,))
            for name, fn, exc, needle in calls]


def cases() -> list[Case]:
    """Every case of the three classes (deterministic)."""
    return data_cases() + silent_cases() + api_cases()


__all__ = ["Dir", "cases"]
