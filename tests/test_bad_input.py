"""Bad input (issue 13): generated cases across the CLI and the API, and one named test per class.

The generated cases live in ``tests/bad_inputs.py`` (also a script printing the
tally); here each must be ``clear``: the documented exit code or an FtcPinError,
one stderr line naming the cause, no traceback, nothing accepted silently.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import bad_inputs
import numpy as np
import pytest

import ftc_pin
from ftc_pin.cli.app import main
from ftc_pin.exceptions import FtcPinError, InvalidType

CASES = bad_inputs.cases()
RESULTS: list = []   # (case, verdict, seen): tests/conftest.py prints the tally
URDF = str(ftc_pin.two_link_urdf())
TINY = ["--duration", "0.05", "--engine", "python"]


def test_at_least_150_generated_cases():
    """The generated suite covers ≥ 150 bad inputs across URDFs, TOML, paths, numbers, API."""
    groups = {c.group for c in CASES}
    assert len(CASES) >= 150 and {"urdf", "toml", "path", "number", "usage", "api"} <= groups


def test_the_classes_past_the_parser_are_generated():
    """Data safety covers every declared file of every writing command, with and without --force."""
    count = {g: sum(c.group == g for c in CASES) for g in ("data", "silent", "apiarg")}
    assert count["data"] >= 80 and count["silent"] >= 15 and count["apiarg"] >= 20, count
    forced = {c.id.removesuffix(":force") for c in CASES if c.id.endswith(":force")}
    assert {"data:simulate:metrics.json", "data:reproduce:REPORT.md", "data:tune:gains.json",
            "data:survey:survey.md", "data:study-pareto:summary.json"} <= forced


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_generated_bad_input_is_one_clear_line(case, tmp_path):
    """The case ends with the documented exit code / an FtcPinError and one line naming the cause."""
    pre = case.tags.get("pre")
    if pre is not None:
        bad_inputs._materialise(pre, tmp_path)
    verdict, seen = bad_inputs.run_case(case, tmp_path)
    RESULTS.append((case, verdict, seen))
    assert verdict == "clear", seen


def _run(argv, capsys):
    rc = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return rc, captured.out, [ln for ln in captured.err.splitlines() if ln.strip()]


# ------------------------------------------------------------ one named test per class


def test_class_wrong_type_in_scenario_file_names_key_type_and_value(tmp_path, capsys):
    """`duration = "ten"`: the message names the key, the expected type and the value given."""
    toml = tmp_path / "s.toml"
    toml.write_text('duration = "ten"\n')
    rc, _, err = _run(["simulate", "--urdf", URDF, "--scenario", toml, "--out", tmp_path / "o"],
                      capsys)
    assert rc == 2 and len(err) == 1
    assert "duration" in err[0] and "must be a number" in err[0] and "'ten' (str)" in err[0]


def test_class_output_paths_checked_before_any_work(tmp_path, capsys):
    """`simulate --out` under a file fails at once: no simulation, no file written, one line."""
    (tmp_path / "file").write_text("x")
    rc, out, err = _run(["simulate", "--urdf", URDF, *TINY, "--out", tmp_path / "file" / "run"],
                        capsys)
    assert rc == 2 and len(err) == 1 and "is a file" in err[0]
    assert out == "" and sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_class_tune_summary_never_overwrites_the_gains(tmp_path, capsys):
    """`tune --out g.json` is refused; with g.toml the gains and the JSON summary are two files."""
    rc, _, err = _run(["tune", "--paper", "--out", tmp_path / "g.json"], capsys)
    assert rc == 2 and ".toml" in err[0] and not (tmp_path / "g.json").exists()
    rc, _, _ = _run(["tune", "--paper", "--duration", "0.05", "--controller", "bc",
                     "--generations", "0", "--popsize", "1", "--out", tmp_path / "g.toml", "-q"],
                    capsys)
    assert rc == 0
    assert "[gains]" in (tmp_path / "g.toml").read_text()
    assert json.loads((tmp_path / "g.json").read_text())["controller"] == "bc"


def test_class_silent_duration_in_file_moves_the_metrics_window(tmp_path):
    """A file's `duration = 4` gives the window (2, 4), not the CLI default's end."""
    from ftc_pin.presets.arms import default_scenario
    from ftc_pin.sim.scenario_file import load_scenario_file

    robot = ftc_pin.RobotModel.from_urdf(URDF, load_visuals=False)
    base = default_scenario(robot, duration=30.0)
    toml = tmp_path / "s.toml"
    toml.write_text("duration = 4.0\n")
    scenario, _ = load_scenario_file(toml, base)
    assert scenario.metrics_window == (2.0, 4.0)
    toml.write_text("duration = 3.0\nmetrics_window = [0.5, 1.0]\n")
    assert load_scenario_file(toml, base)[0].metrics_window == (0.5, 1.0)


@pytest.mark.parametrize("extra", [["--lock", "joint1"], ["--ee", "link2"], ["--effort-limit", "5"]])
def test_class_silent_paper_refuses_options_it_would_ignore(extra, tmp_path, capsys):
    """`--paper` with --lock / --ee / --effort-limit is a usage error naming the option."""
    rc, _, err = _run(["campaign", "--paper", *extra, "--runs", "1", "--out", tmp_path / "c"],
                      capsys)
    assert rc == 2 and len(err) == 1 and extra[0] in err[0] and "--paper" in err[0]


_MUJOCO_OPTIONS = (["--armature", "0.1"], ["--joint-damping", "0.2"], ["--enforce-ranges"],
                   ["--mujoco-integrator", "rk4"])
_PLANT_COMMANDS = (["simulate", "--urdf", URDF, *TINY], ["campaign", "--paper", "--runs", "1"],
                   ["survey", URDF, "--duration", "0.05"])


@pytest.mark.parametrize("command", _PLANT_COMMANDS, ids=lambda c: c[0])
@pytest.mark.parametrize("option", _MUJOCO_OPTIONS, ids=lambda o: o[0])
def test_class_silent_mujoco_options_need_the_mujoco_plant(command, option, tmp_path, capsys):
    """A MuJoCo option without `--plant mujoco` is refused before any work, naming both."""
    rc, out, err = _run([*command, *option, "--out", tmp_path / "o"], capsys)
    assert rc == 2 and len(err) == 1, err
    assert option[0] in err[0] and "--plant mujoco" in err[0]
    assert out == "" and not (tmp_path / "o").exists()


def test_class_silent_verify_states_zero_is_refused(capsys):
    """`verify --states 0` compares nothing, so it is refused rather than printing OK."""
    rc, out, err = _run(["verify", "--states", "0"], capsys)
    assert rc == 2 and "OK" not in out and "--states" in err[0]


def test_class_silent_continuous_joint_pair_must_be_unit(tmp_path, capsys):
    """A continuous joint's (cos, sin) in `dynamics --q` must have norm 1; a unit pair is accepted."""
    urdf = tmp_path / "cont.urdf"
    urdf.write_text(Path(URDF).read_text().replace('name="joint2" type="revolute"',
                                                   'name="joint2" type="continuous"'))
    rc, _, err = _run(["dynamics", "--urdf", urdf, "--q", "0.1", "0.5", "0.5"], capsys)
    assert rc == 2 and "continuous" in err[0] and "norm" in err[0]
    c, s = np.cos(0.3), np.sin(0.3)
    rc, out, _ = _run(["dynamics", "--urdf", urdf, "--q", "0.1", c, s], capsys)
    assert rc == 0 and "M(q)" in out


def test_class_silent_bool_duration_and_empty_out_are_refused(tmp_path, capsys):
    """`duration = true` is not 1 s, and `--out ''` is not the current folder."""
    toml = tmp_path / "s.toml"
    toml.write_text("duration = true\n")
    rc, _, err = _run(["simulate", "--urdf", URDF, "--scenario", toml, "--out", tmp_path / "o"],
                      capsys)
    assert rc == 2 and "True (bool)" in err[0]
    rc, _, err = _run(["simulate", "--urdf", URDF, *TINY, "--out", ""], capsys)
    assert rc == 2 and "empty" in err[0]


@pytest.mark.slow
def test_class_silent_rerun_leaves_no_stale_npz(tmp_path, capsys):
    """A rerun needs --force, then clears the old run's .npz it did not rewrite; other files stay."""
    out = tmp_path / "run"
    assert _run(["simulate", "--urdf", URDF, *TINY, "--controller", "all", "--out", out, "-q"],
                capsys)[0] == 0
    assert {"bc.npz", "bceso.npz", "ftbceso.npz"} <= {p.name for p in out.iterdir()}
    (out / "notes.txt").write_text("mine")
    rc, _, err = _run(["simulate", "--urdf", URDF, *TINY, "--controller", "bc", "--out", out],
                      capsys)
    assert rc == 2 and "--force" in err[0]
    assert _run(["simulate", "--urdf", URDF, *TINY, "--controller", "bc", "--out", out, "--force",
                 "-q"], capsys)[0] == 0
    names = {p.name for p in out.iterdir()}
    assert "bc.npz" in names and "bceso.npz" not in names and "ftbceso.npz" not in names
    assert (out / "notes.txt").read_text() == "mine"
    assert list(json.loads((out / "metrics.json").read_text())["controllers"]) == ["bc"]


@pytest.mark.parametrize("argv,needle", [
    (["verify", "--seed", "-1"], "--seed"),
    (["campaign", "--paper", "--runs", "1", "--workers", "0"], "--workers"),
    (["campaign", "--paper", "--runs", "1", "--workers", "-2"], "--workers"),
    (["campaign", "--paper", "--runs", "1", "--workers", "100000"], "--workers"),
    (["campaign", "--paper", "--runs", "1", "--accommodate", "--no-diagnosis"],
     "--no-diagnosis"),
    (["simulate", "--urdf", URDF, "--duration", "1e6", "--dt", "1e-6"], "TB"),
    (["simulate", "--paper", "--strict", "--fractional", "implicit"], "--fractional implicit"),
])
def test_class_numbers_range_checked(argv, needle, tmp_path, capsys):
    """Seeds, worker counts and absurd step counts (with the memory estimate) are refused up front."""
    rc, _, err = _run([*argv, "--out", tmp_path / "o"], capsys)
    assert rc == 2 and len(err) == 1 and needle in err[0]


def test_class_publish_without_a_record_is_one_line(tmp_path, capsys):
    """``ftc-pin publish`` of a file no ftc_pin command wrote: one line, exit 2, nothing copied."""
    loose = tmp_path / "loose.png"
    loose.write_bytes(b"x")
    rc, _, err = _run(["publish", loose, tmp_path / "results" / "loose.png"], capsys)
    assert rc == 2 and len(err) == 1 and "provenance record" in err[0]
    assert not (tmp_path / "results").exists()


def test_class_api_errors_are_ftcpin_and_builtin_compatible():
    """from_urdf(None), mass_matrix("ab"), Scenario(duration="ten"), GainSet(k10="x") raise
    InvalidType: an FtcPinError that is also a TypeError and a ValueError."""
    robot = ftc_pin.RobotModel.from_urdf(URDF, load_visuals=False)
    for call in (lambda: ftc_pin.RobotModel.from_urdf(None), lambda: robot.mass_matrix("ab"),
                 lambda: ftc_pin.Scenario(duration="ten"), lambda: ftc_pin.GainSet(k10="x")):
        with pytest.raises(InvalidType) as info:
            call()
        assert isinstance(info.value, (FtcPinError, TypeError, ValueError))
        assert isinstance(info.value, TypeError) and isinstance(info.value, ValueError)


def test_class_api_locked_joints_string_not_split():
    """`locked_joints="joint1"` is refused (it was split into letters), naming the fix."""
    with pytest.raises(InvalidType, match=r"\['joint1'\]"):
        ftc_pin.RobotModel.from_urdf(URDF, locked_joints="joint1")


def test_class_api_corrupt_npz_is_named(tmp_path):
    """A corrupt .npz gives ResultFileError naming the file, not numpy's 'pickled data' hint."""
    from ftc_pin.exceptions import ResultFileError
    from ftc_pin.sim.result import SimResult

    bad = tmp_path / "bc.npz"
    bad.write_bytes(b"not an archive" * 10)
    with pytest.raises(ResultFileError, match="bc.npz") as info:
        SimResult.from_npz(bad)
    assert "pickled" not in str(info.value)


def test_class_other_duplicate_lock(capsys):
    """`--lock joint1 joint1` is one line naming the repeated joint."""
    rc, _, err = _run(["dynamics", "--urdf", URDF, "--lock", "joint1", "joint1"], capsys)
    assert rc == 2 and len(err) == 1 and "joint1" in err[0] and "more than once" in err[0]


@pytest.mark.slow
@pytest.mark.render
def test_class_other_one_joint_arm_renders(tmp_path, capsys):
    """A 1-joint arm (joint2 fixed) renders to a PNG instead of an IndexError."""
    urdf = tmp_path / "one.urdf"
    urdf.write_text(Path(URDF).read_text().replace('name="joint2" type="revolute"',
                                                   'name="joint2" type="fixed"'))
    rc, _, err = _run(["snapshot", "--urdf", urdf, "--out", tmp_path / "one.png", "--size",
                       "160x120"], capsys)
    assert rc == 0, err
    assert (tmp_path / "one.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_class_other_tune_negative_payload(capsys, tmp_path):
    """`tune --payload -1` is a usage error (was SciPy's RuntimeError); the API refuses it too."""
    from ftc_pin.campaign.campaign import RobotSource
    from ftc_pin.exceptions import InvalidParameter
    from ftc_pin.presets.paper import PAPER_GAINS
    from ftc_pin.sim.scenario import paper_scenario
    from ftc_pin.studies.tune import tune

    rc, _, err = _run(["tune", "--paper", "--payload", "-1", "--out", tmp_path / "g.toml"], capsys)
    assert rc == 2 and "--payload" in err[0]
    with pytest.raises(InvalidParameter, match="payload"):
        tune(RobotSource("paper"), paper_scenario(duration=0.05), PAPER_GAINS, payload=-1.0)


def test_class_other_unwritable_kernel_cache_falls_back(monkeypatch, caplog):
    """An unwritable FTC_PIN_CACHE_DIR falls back to a temporary folder with a warning."""
    from ftc_pin.model.native_kernel import cache_dir

    monkeypatch.setenv("FTC_PIN_CACHE_DIR", "/sys/ftc_pin_cache")   # not writable, even for root
    with caplog.at_level("WARNING"):
        path = cache_dir()
    assert path != Path("/sys/ftc_pin_cache") and os.access(path, os.W_OK)
    assert "not writable" in caplog.text


def test_class_other_payload_leaves_no_temp_folder(tmp_path, monkeypatch):
    """with_payload writes no file (no temporary, no cached URDF); the plant has the extra mass."""
    import tempfile

    from ftc_pin.model.payload import with_payload

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.setenv("FTC_PIN_CACHE_DIR", str(tmp_path))
    robot = ftc_pin.RobotModel.from_urdf(URDF, load_visuals=False)
    plant = with_payload(robot, 0.5)
    assert list(tmp_path.iterdir()) == []
    assert plant.total_mass == pytest.approx(robot.total_mass + 0.5)


def test_class_other_short_run_names_unreached_stages(tmp_path, capsys, caplog):
    """A 0.05 s run warns that the force (10 s) and the faults (15 s, 20 s) never happen."""
    with caplog.at_level("WARNING", logger="ftc_pin"):
        rc, _, _ = _run(["simulate", "--urdf", URDF, *TINY, "--controller", "bc",
                         "--out", tmp_path / "o"], capsys)
    assert rc == 0
    text = caplog.text
    assert "never happen" in text and "10 s" in text and "15 s" in text and "20 s" in text


def test_class_silent_fault_between_two_samples_is_refused(tmp_path, capsys):
    """A float fault on [0.1003, 0.1006] s holds no 1 ms sample: refused in one line, no run."""
    toml = tmp_path / "s.toml"
    toml.write_text('duration = 0.2\n[[faults]]\nkind = "float"\nonset = 0.1003\n'
                    'end = 0.1006\n')
    rc, out, err = _run(["simulate", "--paper", "--scenario", toml, "--engine", "python",
                         "--controller", "bc", "--out", tmp_path / "o"], capsys)
    assert rc == 2 and len(err) == 1, err
    assert "[0.1003, 0.1006] s holds no control sample" in err[0]
    assert "dt = 0.001 s" in err[0] and "lengthen it" in err[0]
    assert not (tmp_path / "o").exists()


def test_class_silent_fault_shorter_than_a_step_in_the_api():
    """Scenario refuses a window with no sample k·dt; one that holds a sample is accepted."""
    from ftc_pin.exceptions import InvalidParameter
    from ftc_pin.plant.actuators import FloatFault, LossOfEffectiveness
    from ftc_pin.sim.scenario import Scenario

    def scenario(*faults):
        return Scenario(duration=0.2, dt=1e-3, faults=faults, metrics_window=(0.0, 0.2))

    with pytest.raises(InvalidParameter, match="holds no control sample"):
        scenario(FloatFault(onset=0.1003, end=0.1006))
    with pytest.raises(InvalidParameter, match="holds no control sample"):   # (0.1, 0.101)
        scenario(LossOfEffectiveness(onset=0.1, end=0.101, inclusive=False))
    ok = scenario(FloatFault(onset=0.1, end=0.101), FloatFault(onset=0.0995, end=0.1005))
    assert all(f.active(ok.times()).sum() == 1 for f in ok.faults)
    scenario(FloatFault(onset=0.5, end=0.5003))     # after the run: left to unreached()


def test_class_silent_campaign_on_an_arm_mujoco_refuses_is_refused_up_front(tmp_path, capsys):
    """`campaign --plant mujoco` on an arm MuJoCo cannot import: one line naming MuJoCo's reason,
    exit 2, before any sample runs and before the output folder is made."""
    pytest.importorskip("mujoco")
    urdf = Path(__file__).parent / "fixtures" / "urdf" / "mujoco_refused_inertia.urdf"
    rc, out, err = _run(["campaign", "--urdf", urdf, "--plant", "mujoco", "--runs", "2",
                         "--duration", "0.1", "--controllers", "bc", "--no-plots",
                         "--out", tmp_path / "c", "-q"], capsys)
    assert rc == 2 and len(err) == 1, err
    assert "No MuJoCo plant for 'mujoco_refused_inertia'" in err[0] and "A + B >= C" in err[0]
    assert "campaign:" not in out and not (tmp_path / "c").exists()
    from ftc_pin.campaign import Campaign, RobotSource
    from ftc_pin.campaign.run import run_campaign
    from ftc_pin.exceptions import MujocoImportError
    from ftc_pin.plant.mujoco_plant import MujocoOptions

    camp = Campaign.create(RobotSource("urdf", str(urdf)), runs=2, mujoco=MujocoOptions())
    with pytest.raises(MujocoImportError, match="A \\+ B >= C"):       # the API alike
        run_campaign(camp, tmp_path / "api")
    assert not (tmp_path / "api").exists()


# ------------------------------------------------------------ CLI conventions (issue 17)


def _subparsers():
    from ftc_pin.cli.app import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return parser, sub.choices


def test_version_names_the_versions(capsys):
    """`ftc-pin --version` prints ftc-pin's, Pinocchio's and numba's versions and exits 0."""
    assert main(["--version"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"ftc-pin {ftc_pin.__version__}") and "pin " in out and "numba" in out


def test_python_m_ftc_pin_help_lists_exit_codes():
    """`python -m ftc_pin --help` works and documents the exit codes 0, 1, 2, 3, 130."""
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parent.parent))
    proc = subprocess.run([sys.executable, "-m", "ftc_pin", "--help"], capture_output=True,
                          text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    for code in ("0 ", "1 ", "2 ", "3 ", "130"):
        assert f"\n  {code}" in proc.stdout


def test_every_option_has_help_and_no_rest_markup():
    """Every option of every sub-command has a help text; no --help shows reST markup."""
    parser, subs = _subparsers()
    missing = [f"{name} {a.option_strings}" for name, p in subs.items() for a in p._actions
               if a.option_strings and not a.help]
    assert missing == []
    for text in [parser.format_help()] + [p.format_help() for p in subs.values()]:
        assert "``" not in text and ":class:" not in text and ":func:" not in text


@pytest.mark.parametrize("argv,level", [
    (["-v", "verify", "--states", "1"], "INFO"),
    (["verify", "--states", "1", "-v"], "INFO"),
    (["verify", "--states", "1", "-vv"], "DEBUG"),
    (["-v", "verify", "--states", "1", "-v"], "DEBUG"),
    (["verify", "--states", "1", "-q"], "ERROR"),
])
def test_verbosity_anywhere(argv, level, capsys):
    """-v/-vv/-q work before and after the sub-command; two -v anywhere give DEBUG."""
    import logging

    assert main(argv) == 0
    assert logging.getLevelName(logging.getLogger().level) == level


def test_exit_codes_tell_failures_apart():
    """Bad input 2, a failed run 1, a missing dependency 3: one code per FtcPinError kind."""
    from ftc_pin import exceptions as e

    assert e.InvalidParameter("x").exit_code == 2 and e.OutputPathError("p", "r").exit_code == 2
    assert e.SimulationDiverged(1.0, "j", "q", {}).exit_code == 1 and e.RunFailed().exit_code == 1
    assert e.NativeKernelUnavailable().exit_code == 3 and e.BrowserNotFound().exit_code == 3
    assert e.MissingDependency().exit_code == 3


def test_missing_optional_dependency_exits_3_before_work(monkeypatch, tmp_path, capsys):
    """`campaign --parquet` without pyarrow exits 3 before any run (nothing written)."""
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "pyarrow" else real(name, *a))
    rc, out, err = _run(["campaign", "--paper", "--runs", "1", "--parquet", "--out",
                         tmp_path / "c"], capsys)
    assert rc == 3 and "pyarrow" in err[0] and out == "" and not (tmp_path / "c").exists()


def test_missing_effort_limits_are_estimated_and_said(tmp_path, capsys):
    """A URDF without effort limits runs (issue 16: limits estimated from its dynamics) and the
    output says the limits were estimated — it is neither refused nor silent."""
    from bad_inputs import URDF_TEXT

    from ftc_pin.cli.app import main

    urdf = tmp_path / "noeffort.urdf"
    urdf.write_text(URDF_TEXT.replace('effort="100"', 'effort="0"'))
    rc = main(["simulate", "--urdf", str(urdf), "--duration", "0.05", "--out",
               str(tmp_path / "o"), "-q"])
    out = capsys.readouterr().out
    assert rc == 0 and "estimated" in out
    import json

    intake = json.loads((tmp_path / "o" / "metrics.json").read_text())["intake"]
    assert "estimated" in json.dumps(intake)


@pytest.mark.parametrize("raised,code", [
    (KeyboardInterrupt(), 130),
    (OSError(28, "No space left on device"), 1),
    ("diverged", 1),
    ("missing", 3),
])
def test_main_maps_each_failure_kind_to_its_exit_code(raised, code, monkeypatch, capsys):
    """Through main(): Ctrl-C 130, a write failing mid-run 1, a divergence 1, a missing dependency 3;
    always one stderr line."""
    from ftc_pin import exceptions as e
    from ftc_pin.model import verification

    if raised == "diverged":
        raised = e.SimulationDiverged(1.5, "joint1", "q", {"q": 0.0})
    elif raised == "missing":
        raised = e.NativeKernelUnavailable("no C++ compiler was found;\ninstall g++.")

    def fail(*args, **kwargs):
        raise raised

    monkeypatch.setattr(verification, "compare_two_link", fail)
    rc, _, err = _run(["verify", "--states", "1"], capsys)
    assert rc == code and len(err) == 1 and err[0].startswith("ftc-pin")


def test_snapshot_without_a_browser_exits_3_before_loading(monkeypatch, tmp_path, capsys):
    """`snapshot` with no usable Chromium is a missing dependency (exit 3), nothing written."""
    from ftc_pin.render import browser

    monkeypatch.setenv(browser.BROWSER_ENV, str(tmp_path / "no-such-chromium"))
    rc, _, err = _run(["snapshot", "--urdf", URDF, "--out", tmp_path / "a.png"], capsys)
    assert rc == 3 and len(err) == 1 and "Chromium" in err[0]
    assert not (tmp_path / "a.png").exists()


@pytest.mark.parametrize("name", ["duplicate-link", "unknown-parent"])
def test_urdf_parser_cause_is_in_the_one_line(name, tmp_path):
    """urdfdom's own diagnostics (on the process's stderr) become the cause of the one line:
    a real terminal sees exactly one line (checked in a subprocess, at the file-descriptor level)."""
    text = next(t for n, t, _ in bad_inputs._urdf_mutations() if n == name)
    urdf = tmp_path / "bad.urdf"
    urdf.write_text(text)
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parent.parent))
    proc = subprocess.run([sys.executable, "-m", "ftc_pin", "dynamics", "--urdf", str(urdf)],
                          capture_output=True, text=True, env=env, timeout=120)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert ("not unique" if name == "duplicate-link" else "nolink") in lines[0]
