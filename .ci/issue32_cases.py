#!/usr/bin/env python3
"""Re-run every case of issue 32 ("Found failing, tried as a new user would"), one table row each.

Usage: ``python .ci/issue32_cases.py [WORD ...]`` (from anywhere; it tests the ftc_pin of this
checkout, whose root it puts first on ``sys.path`` and ``PYTHONPATH``); with words, only the
cases whose name contains one of them run.

Each case builds its own fixture in a fresh temporary folder and is run as a user would run it:
a command through ``python -m ftc_pin ...`` in a subprocess (the table shows it as ``ftc-pin``,
paths relative to the case's folder), or a call of the Python API whose ``FtcPinError`` is caught
and shown as ``str(exc)``. One Markdown row per case: the case, the command, the exit code (the
exception's class for an API call), the one line the user sees (a refused command's last
non-empty stderr line; for a case that now works, the printed line that shows it) and whether
the promise holds (the temporary folder is shown as ``$TMP``):

* a command refused: its documented exit code (2 bad input, 1 a run that achieved nothing),
  exactly one non-empty line on stderr, never a traceback, and the files that must survive
  still there (nothing made at ``--out``);
* a call refused: an ``FtcPinError`` whose message is one line naming the cause;
* a case that now works (a BOM, a thin rotated plate, ...): exit 0 (or a return) and the
  result that shows it (the file's faults acting, ``metrics.json`` naming the plant, ...).

The script exits 1 if any case breaks its promise. It needs nothing from ``tests/``; the
fixtures are written here, after the tests' own (tests/test_outputs.py, test_bad_input.py,
test_input_lines.py, test_campaign.py, test_intake.py, test_mujoco_plant.py, test_diagnosis.py,
test_stepper.py, test_controller_port.py, test_survey.py, test_tune.py, test_metrics.py).
"""

from __future__ import annotations

import hashlib
import json
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable, NamedTuple

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
ENV = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH"))
                                                  if p),
           MPLBACKEND="Agg")
TIMEOUT = 600

import numpy as np  # noqa: E402

import ftc_pin  # noqa: E402
from ftc_pin.exceptions import FtcPinError  # noqa: E402

PAPER_URDF = ftc_pin.two_link_urdf().read_text()
TINY = ("--duration", "0.05", "--engine", "python")


class Row(NamedTuple):
    """One case's line of the table."""

    case: str
    command: str
    code: str
    line: str
    problems: list


class Ran(NamedTuple):
    """A command's run: what it printed and how it ended."""

    command: str
    code: int
    out: list
    err: list
    stderr: str


CASES: list[tuple[str, Callable[[Path], Row]]] = []


def _case(name: str):
    def register(fn):
        CASES.append((name, fn))
        return fn
    return register


# --------------------------------------------------------------------------- helpers


def _lines(text: str) -> list:
    return [ln.strip() for ln in text.splitlines() if ln.strip()]


def _ftc(d: Path, *args, env: dict | None = None) -> Ran:
    argv = [str(a) for a in args]
    proc = subprocess.run([sys.executable, "-m", "ftc_pin", *argv], cwd=d, env=env or ENV,
                          capture_output=True, text=True, timeout=TIMEOUT)
    return Ran("ftc-pin " + shlex.join(argv), proc.returncode, _lines(proc.stdout),
               _lines(proc.stderr), proc.stderr)


def _python(d: Path, code: str, shown: str) -> Ran:
    proc = subprocess.run([sys.executable, "-c", code], cwd=d, env=ENV, capture_output=True,
                          text=True, timeout=TIMEOUT)
    return Ran(shown, proc.returncode, _lines(proc.stdout), _lines(proc.stderr), proc.stderr)


def _refused(name: str, ran: Ran, needles=(), codes=(2,), survive=(), absent=(),
             one_line: bool = True) -> Row:
    """A command that must stop: the documented code, one stderr line naming the cause."""
    problems = []
    if "Traceback" in ran.stderr:
        problems.append("a traceback on stderr")
    if ran.code not in codes:
        problems.append(f"exit {ran.code}, not {'/'.join(map(str, codes))}")
    if one_line and len(ran.err) != 1:
        problems.append(f"{len(ran.err)} lines on stderr")
    line = ran.err[-1] if ran.err else "(nothing on stderr)"
    problems += [f"the line lacks {n!r}" for n in needles if n not in line]
    problems += [f"{p} is gone or changed" for p, ok in survive if not ok()]
    problems += [f"{p} was made" for p in absent if os.path.lexists(p)]
    return Row(name, ran.command, str(ran.code), line, problems)


def _worked(name: str, ran: Ran, line: str | None, checks=(), codes=(0,)) -> Row:
    """A command that must now run: exit 0, no traceback, and each (what, ok) check true."""
    problems = []
    if "Traceback" in ran.stderr:
        problems.append("a traceback on stderr")
    if ran.code not in codes:
        problems.append(f"exit {ran.code}, not {'/'.join(map(str, codes))}"
                        + (f" ({ran.err[-1]})" if ran.err else ""))
    for what, ok in checks:
        try:
            good = ok()
        except Exception as exc:   # a check that cannot even be made is a failed check
            good = False
            what = f"{what} ({type(exc).__name__}: {exc})"
        if not good:
            problems.append(f"not {what}")
    if line is None:
        said = [ln for ln in ran.out if not ln.startswith("report: ")]   # the page's path says little
        line = ran.err[-1] if ran.err else (said[-1] if said else "(nothing printed)")
    return Row(name, ran.command, str(ran.code), line, problems)


def _first(lines, needle: str) -> str | None:
    return next((ln for ln in lines if needle in ln), None)


def _api(name: str, shown: str, call: Callable[[], object], needles=(),
         kind: type | None = None) -> Row:
    """A Python call that must be refused: an FtcPinError (of ``kind``), one line, the needles."""
    try:
        value = call()
    except FtcPinError as exc:
        message = str(exc)
        problems = [] if "\n" not in message else ["the message has several lines"]
        if kind is not None and not isinstance(exc, kind):
            problems.append(f"a {type(exc).__name__}, not a {kind.__name__}")
        problems += [f"the message lacks {n!r}" for n in needles if n not in message]
        return Row(name, shown, type(exc).__name__, message, problems)
    except Exception as exc:   # anything else is what the issue was about
        return Row(name, shown, type(exc).__name__, f"{exc}".splitlines()[0] if f"{exc}" else "",
                   [f"{type(exc).__name__} is no FtcPinError"])
    return Row(name, shown, "returned", repr(value)[:120], ["accepted, not refused"])


def _same(path: Path, data: bytes):
    return str(path.name), lambda: path.is_file() and not path.is_symlink() and path.read_bytes() == data


def _link_kept(link: Path, target: Path):
    return f"{link.name} -> {target.name}", lambda: link.is_symlink() and os.readlink(link) == str(target)


def _listing(d: Path) -> list:
    return sorted(p.name for p in d.iterdir())


# ------------------------------------------------------------------------ fixtures

_LINK = ('<link name="{n}"><inertial><mass value="1"/><origin xyz="0.5 0 0"/><inertia ixx="0.01" '
         'iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>')
_LIMIT = '<limit effort="10" velocity="1" lower="-3" upper="3"/>'
_PAPER_LIMIT = '<limit lower="-3.14159265" upper="3.14159265" effort="100" velocity="10"/>'
_LINK2_INERTIA = ('<origin xyz="0.4 0 0" rpy="0 0 0"/>\n      <mass value="1.0"/>\n'
                  '      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>')
_GRIPPER_INERTIA = '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.001"/>'
_FINGER_INERTIA = '<inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>'


def _arm(d: Path) -> str:
    (d / "arm.urdf").write_text(PAPER_URDF)
    return "arm.urdf"


def _chain(d: Path, middle_type: str, middle_limit: str = _LIMIT, first_limit: str = _LIMIT) -> str:
    """A chain: base -j1 (revolute)- l1 -jm (``middle_type``)- l2 -j2 (revolute)- l3."""
    text = ('<robot name="chain"><link name="base"/>' + "".join(_LINK.format(n=n) for n in ("l1", "l2", "l3"))
            + f'<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>'
              f'<axis xyz="0 0 1"/>{first_limit}</joint>'
            + f'<joint name="jm" type="{middle_type}"><parent link="l1"/><child link="l2"/>'
              f'<origin xyz="1 0 0"/><axis xyz="0 0 1"/>{middle_limit}</joint>'
            + '<joint name="j2" type="revolute"><parent link="l2"/><child link="l3"/>'
              f'<origin xyz="1 0 0"/><axis xyz="0 0 1"/>{_LIMIT}</joint></robot>')
    (d / "chain.urdf").write_text(text)
    return "chain.urdf"


def _refused_by_mujoco(d: Path) -> str:
    """The paper's arm with link2's principal moments (0.01, 0.01, 0.03): A + B >= C broken."""
    text = PAPER_URDF.replace('name="two_link_point_mass"', 'name="mujoco_refused_inertia"')
    text = text.replace(_LINK2_INERTIA, _LINK2_INERTIA.replace(
        'ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"',
        'ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.03"'))
    assert text != PAPER_URDF
    (d / "mujoco_refused_inertia.urdf").write_text(text)     # the arm is named after its file
    return "mujoco_refused_inertia.urdf"


def _gripper(d: Path) -> str:
    """A 3-joint arm with two prismatic fingers, the second a <mimic> of the first."""
    def link(name, z, mass, inertia):
        return (f'<link name="{name}"><inertial><origin xyz="0 0 {z}"/><mass value="{mass}"/>'
                f'{inertia}</inertial></link>')

    def joint(name, kind, parent, child, z, axis, limit, extra=""):
        return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
                f'<origin xyz="0 0 {z}"/><axis xyz="{axis}"/>{limit}{extra}</joint>')

    arm_limit = '<limit lower="-2.5" upper="2.5" effort="50" velocity="3"/>'
    finger_limit = '<limit lower="0" upper="0.04" effort="50" velocity="0.2"/>'
    text = ('<?xml version="1.0"?><robot name="arm_gripper">'
            + link("base", 0.2, 1.0, _GRIPPER_INERTIA) + link("l1", 0.2, 2.0, _GRIPPER_INERTIA)
            + joint("j1", "revolute", "base", "l1", 0.1, "0 0 1", arm_limit)
            + link("l2", 0.2, 1.5, _GRIPPER_INERTIA)
            + joint("j2", "revolute", "l1", "l2", 0.4, "0 1 0", arm_limit)
            + link("l3", 0.2, 1.0, _GRIPPER_INERTIA)
            + joint("j3", "revolute", "l2", "l3", 0.4, "0 1 0", arm_limit)
            + link("finger_l", 0.02, 0.02, _FINGER_INERTIA) + link("finger_r", 0.02, 0.02, _FINGER_INERTIA)
            + joint("slide_l", "prismatic", "l3", "finger_l", 0.4, "1 0 0", finger_limit)
            + joint("slide_r", "prismatic", "l3", "finger_r", 0.4, "-1 0 0", finger_limit,
                    '<mimic joint="slide_l" multiplier="1" offset="0"/>')
            + "</robot>")
    (d / "gripper.urdf").write_text(text)
    return "gripper.urdf"


_BASES: dict = {}
_WORK: list = [None]     # the run's temporary folder, shown as $TMP in the table


def _earlier(d: Path, kind: str) -> Path:
    """A copy in ``d`` of an earlier run (made once): ``run`` (simulate) or ``sv`` (survey)."""
    if kind not in _BASES:
        base = Path(tempfile.mkdtemp(prefix=f"base-{kind}-", dir=_WORK[0]))
        _arm(base)
        if kind == "run":
            ran = _ftc(base, "simulate", "--urdf", "arm.urdf", *TINY, "--controller", "bc", "-q",
                       "--out", "run")
        else:
            ran = _ftc(base, "survey", "arm.urdf", *TINY, "-q", "--out", "sv")
        if ran.code != 0:
            raise RuntimeError(f"the earlier run failed: {ran.command}: exit {ran.code}: {ran.err[-1:]}")
        _BASES[kind] = base
    _arm(d)
    shutil.copytree(_BASES[kind] / kind, d / kind)      # copy2: sizes and mtimes kept, as written
    return d / kind


def _edit_manifest(run: Path, **entries) -> None:
    path = run / ".ftc_pin_manifest.json"
    data = json.loads(path.read_text())
    data["files"].update(entries)
    path.write_text(json.dumps(data))


def _stat_entry(path: Path, **extra) -> dict:
    st = path.stat()
    return {"command": "simulate", "size": st.st_size, "mtime_ns": st.st_mtime_ns, **extra}


# ------------------------------------------------------------ data loss through the manifest


@_case("manifest names the user's files")
def _manifest_users_files(d):
    run = _earlier(d, "run")
    mine = {n: b"mine " + n.encode() for n in ("a.txt", "b.txt", "c.txt", "d.txt")}
    for name, data in mine.items():
        (run / name).write_bytes(data)
    _edit_manifest(run, **{"a.txt": _stat_entry(run / "a.txt"),
                           "b.txt": _stat_entry(run / "b.txt", sha256="0" * 64),
                           "c.txt": _stat_entry(run / "c.txt", grows=True),
                           "d.txt": {"command": "simulate", "grows": True}})
    ran = _ftc(d, "simulate", "--urdf", "arm.urdf", *TINY, "--controller", "bc", "--force",
               "--out", "run")
    return _worked("manifest names the user's files (--force)", ran, _first(ran.err, "kept"),
                   [(f"{n} kept", _same(run / n, data)[1]) for n, data in mine.items()]
                   + [("said in a 'kept ...' line",
                       lambda: _first(ran.err, "kept a.txt, b.txt") is not None)])


@_case("manifest names paths outside --out")
def _manifest_outside(d):
    run = _earlier(d, "run")
    away = d / "away"
    away.mkdir()
    (away / "x.txt").write_bytes(b"mine")
    (d / "y.txt").write_bytes(b"mine too")
    entry = _stat_entry(away / "x.txt", grows=True, sha256=hashlib.sha256(b"mine").hexdigest())
    _edit_manifest(run, **{"../away/x.txt": entry, str(away / "x.txt"): entry,
                           "sub/../../y.txt": _stat_entry(d / "y.txt", grows=True)})
    ran = _ftc(d, "simulate", "--urdf", "arm.urdf", *TINY, "--controller", "bc", "--force",
               "--out", "run")
    return _worked("manifest names ../, absolute paths (--force)", ran, _first(ran.err, "kept"),
                   [("away/x.txt kept", _same(away / "x.txt", b"mine")[1]),
                    ("y.txt kept", _same(d / "y.txt", b"mine too")[1]),
                    ("away/ kept", lambda: _listing(away) == ["x.txt"])])


# ------------------------------------------------------------------------------ symlinks


@_case("--out a dangling symlink")
def _out_dangling(d):
    _arm(d)
    (d / "out").symlink_to(d / "nowhere")
    ran = _ftc(d, "simulate", "--urdf", "arm.urdf", *TINY, "--controller", "bc", "--out", "out")
    return _refused("--out a dangling symlink", ran, ["symbolic link to", "nowhere", "does not exist"],
                    survive=[_link_kept(d / "out", d / "nowhere")],
                    absent=[d / "nowhere"])


@_case("--out a dangling symlink, --force")
def _out_dangling_force(d):
    _arm(d)
    (d / "out").symlink_to(d / "nowhere")
    ran = _ftc(d, "simulate", "--urdf", "arm.urdf", *TINY, "--controller", "bc", "--force",
               "--out", "out")
    return _refused("--out a dangling symlink, --force", ran, ["symbolic link to", "nowhere"],
                    survive=[_link_kept(d / "out", d / "nowhere")], absent=[d / "nowhere"])


@_case("--out under a dangling symlink")
def _out_under_dangling(d):
    _arm(d)
    (d / "out").symlink_to(d / "nowhere")
    ran = _ftc(d, "simulate", "--urdf", "arm.urdf", *TINY, "--controller", "bc", "--out", "out/run")
    return _refused("--out LINK/run, LINK dangling", ran, ["symbolic link to", "nowhere"],
                    survive=[_link_kept(d / "out", d / "nowhere")], absent=[d / "nowhere"])


@_case("a declared output a dangling symlink")
def _declared_link(d):
    _arm(d)
    (d / "run").mkdir()
    (d / "run" / "metrics.json").symlink_to(d / "gone.json")
    ran = _ftc(d, "simulate", "--urdf", "arm.urdf", *TINY, "--controller", "bc", "--force",
               "--out", "run")
    return _refused("run/metrics.json a dangling symlink, --force", ran,
                    ["metrics.json", "symbolic link to", "gone.json"],
                    survive=[_link_kept(d / "run" / "metrics.json", d / "gone.json"),
                             ("run/ untouched", lambda: _listing(d / "run") == ["metrics.json"])])


@_case("tune --out FILE a dangling symlink")
def _tune_out_link(d):
    (d / "g.toml").symlink_to(d / "nowhere.toml")
    ran = _ftc(d, "tune", "--paper", "--duration", "0.05", "--controller", "bc", "--generations", "0",
               "--popsize", "1", "--force", "--out", "g.toml")
    return _refused("tune --out g.toml, a dangling symlink", ran, ["symbolic link to", "g.toml"],
                    survive=[_link_kept(d / "g.toml", d / "nowhere.toml"),
                             ("nothing else written", lambda: _listing(d) == ["g.toml"])])


# --------------------------------------------------------------------------------- publish


@_case("publish: a file without a record")
def _publish_loose(d):
    (d / "loose.png").write_bytes(b"x")
    ran = _ftc(d, "publish", "loose.png", "results/loose.png")
    return _refused("publish a file without a record", ran, ["provenance record"],
                    absent=[d / "results"])


@_case("publish: DST's record is the user's")
def _publish_record_beside(d):
    _earlier(d, "sv")
    (d / "results").mkdir()
    (d / "results" / "provenance.json").write_bytes(b"my notes\n")
    ran = _ftc(d, "publish", "sv/survey.md", "results/survey.md")
    return _refused("publish beside a provenance.json not ftc_pin's (copied, then refused)", ran,
                    ["provenance.json", "not written by ftc-pin"],
                    survive=[_same(d / "results" / "provenance.json", b"my notes\n"),
                             ("nothing copied", lambda: _listing(d / "results") == ["provenance.json"])])


@_case("publish: a result edited by hand")
def _publish_edited(d):
    sv = _earlier(d, "sv")
    (sv / "survey.md").write_text("| edited | by hand |\n")
    ran = _ftc(d, "publish", "sv/survey.md", "results/survey.md")
    return _refused("publish a result edited by hand", ran,
                    ["changed after ftc-pin survey wrote it", "SHA-256"], absent=[d / "results"])


@_case("publish SRC DIR/")
def _publish_into_folder(d):
    _earlier(d, "sv")
    ran = _ftc(d, "publish", "sv/survey.md", "results/")
    shown = ran.out[-1] if ran.out else None
    return _worked("publish SRC DIR/", ran, shown,
                   [("DIR/survey.md published", lambda: (d / "results" / "survey.md").read_bytes()
                     == (d / "sv" / "survey.md").read_bytes()),
                    ("the line names DIR/survey.md",
                     lambda: shown.startswith("published results/survey.md (from sv/survey.md")),
                    ("nothing on stderr", lambda: ran.err == [])])


@_case("publish prints the destination")
def _publish_prints_destination(d):
    _earlier(d, "sv")
    ran = _ftc(d, "publish", "sv/survey.md", "pub/table.md")
    shown = ran.out[-1] if ran.out else None
    return _worked("publish prints the destination, not the record", ran, shown,
                   [("pub/table.md published", lambda: (d / "pub" / "table.md").is_file()),
                    ("the line starts with the destination",
                     lambda: shown.startswith("published pub/table.md "))])


# -------------------------------------------------------------- a scenario file's [[faults]]

_FILE_FAULT = '[[faults]]\nkind = "bias"\nonset = 0.05\nbias = 30.0\n'


@_case("campaign --scenario with [[faults]]")
def _campaign_file_faults(d):
    (d / "f.toml").write_text(_FILE_FAULT)
    (d / "nf.toml").write_text("duration = 0.3\n")
    common = ("campaign", "--paper", "--runs", "2", "--duration", "0.3", "--seed", "3",
              "--fault-kinds", "none", "--controllers", "bc", "--no-plots", "--no-diagnosis", "-q")
    ran = _ftc(d, *common, "--scenario", "f.toml", "--out", "with")
    plain = _ftc(d, *common, "--scenario", "nf.toml", "--out", "without")

    def ise(folder):
        import csv

        with open(d / folder / "runs.csv") as fh:
            return [float(r["ise"]) for r in csv.DictReader(fh)]

    def described():
        return json.loads((d / "with" / "campaign.json").read_text())["campaign"]["fixed_faults"]

    return _worked("campaign --scenario FILE with [[faults]] (ISE vs. a file without)", ran,
                   _first(ran.out, "every run also carries"),
                   [("the file's fault acts (ISE > 1.5 x without it)",
                     lambda: plain.code == 0
                     and all(a > 1.5 * b for a, b in zip(ise("with"), ise("without")))),
                    ("campaign.json lists the fault", lambda: len(described()) == 1
                     and "BiasFault" in described()[0])])


@_case("tune --controllers --scenario with [[faults]]")
def _tune_file_faults(d):
    (d / "f.toml").write_text(_FILE_FAULT)
    ran = _ftc(d, "tune", "--paper", "--duration", "0.3", "--controllers", "bc", "--scenario", "f.toml",
               "--budget", "10", "--population", "5", "--tune-samples", "1", "--holdout-samples", "1",
               "-q", "--out", "t")
    return _worked("tune --controllers ... --scenario FILE with [[faults]]", ran,
                   _first(ran.out, "every run also carries"),
                   [("said: every run carries the file's fault",
                     lambda: _first(ran.out, "every run also carries the 1 fault(s) of f.toml") is not None)])


@_case("a fault shorter than a step")
def _fault_between_samples(d):
    (d / "s.toml").write_text('duration = 0.2\n[[faults]]\nkind = "float"\nonset = 0.1003\nend = 0.1006\n')
    ran = _ftc(d, "simulate", "--paper", "--scenario", "s.toml", "--engine", "python", "--controller", "bc",
               "--out", "o")
    return _refused("a fault shorter than a step", ran,
                    ["[0.1003, 0.1006] s holds no control sample", "dt = 0.001 s"], absent=[d / "o"])


# ----------------------------------------------------------------------------------- MuJoCo


def _mujoco_option(command: str, option: tuple):
    def run(d):
        _arm(d)
        argv = {"simulate": ("simulate", "--urdf", "arm.urdf", *TINY),
                "campaign": ("campaign", "--paper", "--runs", "1"),
                "survey": ("survey", "arm.urdf", "--duration", "0.05")}[command]
        ran = _ftc(d, *argv, *option, "--out", "o")
        return _refused(f"{command} {option[0]} without --plant mujoco", ran,
                        [option[0], "--plant mujoco"], absent=[d / "o"])
    return run


for _command, _option in (("simulate", ("--armature", "0.1")), ("simulate", ("--joint-damping", "0.2")),
                          ("simulate", ("--enforce-ranges",)), ("simulate", ("--mujoco-integrator", "rk4")),
                          ("campaign", ("--armature", "0.1")), ("survey", ("--enforce-ranges",))):
    _case(f"{_command} {_option[0]} without --plant mujoco")(_mujoco_option(_command, _option))


@_case("an unlocked <mimic> joint on MuJoCo")
def _mimic(d):
    _gripper(d)
    ran = _ftc(d, "simulate", "--urdf", "gripper.urdf", "--lock", "none", "--plant", "mujoco", *TINY,
               "--controller", "bc", "--out", "o")
    said = _first(ran.out + ran.err, "<mimic>")
    return _worked("--lock none keeps a <mimic> finger, --plant mujoco", ran, said,
                   [("said: slide_r is independent", lambda: "slide_r" in said and "independent" in said),
                    ("metrics.json: plant mujoco",
                     lambda: json.loads((d / "o" / "metrics.json").read_text())["plant"] == "mujoco")])


def _plate(d: Path) -> str:
    text = PAPER_URDF.replace(_LINK2_INERTIA, '<origin xyz="0.4 0 0" rpy="0.3 0.2 0.1"/>\n      '
                              '<mass value="1.0"/>\n      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" '
                              'iyz="0" izz="0.03"/>')
    assert text != PAPER_URDF
    (d / "plate.urdf").write_text(text)
    return "plate.urdf"


@_case("a thin plate, its inertia frame rotated, on MuJoCo")
def _thin_plate(d):
    _plate(d)
    ran = _ftc(d, "simulate", "--urdf", "plate.urdf", "--plant", "mujoco", *TINY, "--controller", "bc",
               "-q", "--out", "o")
    return _worked("a thin plate in a rotated inertia frame, --plant mujoco", ran, None,
                   [("run on MuJoCo",
                     lambda: json.loads((d / "o" / "metrics.json").read_text())["plant"] == "mujoco")])


@_case("survey --plant mujoco, nothing imported")
def _survey_mujoco_none(d):
    _refused_by_mujoco(d)
    ran = _ftc(d, "survey", "mujoco_refused_inertia.urdf", "--plant", "mujoco", *TINY, "-q", "--out", "one")
    row = _refused("survey --plant mujoco where MuJoCo imported nothing", ran,
                   ["none of the 1 arms ran on the MuJoCo plant", "A + B >= C"], codes=(1,))
    if _first(ran.out, "0/1 arms ok") is None:
        row.problems.append("the summary does not say 0/1 arms ok")
    return row


@_case("campaign on an arm MuJoCo cannot import")
def _campaign_mujoco_refused(d):
    _refused_by_mujoco(d)
    ran = _ftc(d, "campaign", "--urdf", "mujoco_refused_inertia.urdf", "--plant", "mujoco", "--runs", "2",
               "--duration", "0.1", "--controllers", "bc", "--no-plots", "-q", "--out", "c")
    return _refused("campaign --plant mujoco on an arm MuJoCo refuses", ran,
                    ["No MuJoCo plant for 'mujoco_refused_inertia'", "A + B >= C"], absent=[d / "c"])


@_case("metrics.json of a MuJoCo run")
def _metrics_plant(d):
    _arm(d)
    ran = _ftc(d, "simulate", "--urdf", "arm.urdf", *TINY, "--controller", "bc", "-q", "--plant", "mujoco",
               "--mujoco-integrator", "rk4", "--armature", "0.1", "--joint-damping", "0.2",
               "--enforce-ranges", "--out", "mj")
    try:
        m = json.loads((d / "mj" / "metrics.json").read_text())
        s = m["plant_settings"]
        line = (f"metrics.json: plant = {m['plant']}, integrator {s['integrator']}, armature "
                f"{s['armature']}, damping {s['damping']}, enforce_ranges {s['enforce_ranges']}")
        named = (m["plant"], s["integrator"], s["armature"], s["damping"], s["enforce_ranges"]) == \
            ("mujoco", "rk4", 0.1, 0.2, True)
    except (OSError, KeyError, ValueError) as exc:
        line, named = f"metrics.json unreadable: {exc}", False
    return _worked("metrics.json names the plant and its options", ran, line,
                   [("metrics.json naming them", lambda: named)])


# -------------------------------------------------------------------------------- diagnosis


def _float_accommodated(joint: str, onset: float, end: float, payload: bool):
    def run(d):
        (d / "f.toml").write_text(f'duration = {onset + 1.5:g}\n[[faults]]\nkind = "float"\n'
                                  f'onset = {onset}\nend = {end}\njoints = ["{joint}"]\n')
        ran = _ftc(d, "simulate", "--paper", "--accommodate", "--controller", "ftbceso", "--scenario",
                   "f.toml", "--engine", "python", "-q", *(("--payload", "1") if payload else ()),
                   "--out", "o")

        def diagnoses():
            return json.loads((d / "o" / "metrics.json").read_text())["controllers"]["ftbceso"]["diagnosis"]

        return _worked(f"a {(end - onset) * 1000:.0f} ms float of {joint} under --accommodate"
                       + (", 1 kg payload" if payload else ""), ran, _first(ran.out, "diagnosed"),
                       [("diagnosed a float first", lambda: diagnoses()[0]["kind"] == "float"
                         and diagnoses()[0]["joint"] == joint),
                        ("no other kind",
                         lambda: all(e["kind"] in ("float", "pending") for e in diagnoses())),
                        ("every alpha-hat in [0, 1]",
                         lambda: all(0.0 <= e["effectiveness"] <= 1.0 for e in diagnoses()))])
    return run


_case("a float under --accommodate (elbow)")(_float_accommodated("joint2", 12.2, 12.25, False))
_case("a float under --accommodate (shoulder, payload)")(_float_accommodated("joint1", 7.4, 7.7, True))


def _paper_arm():
    return ftc_pin.RobotModel.from_urdf(ftc_pin.two_link_urdf())


def _accommodating(arm):
    from ftc_pin.control.recovery import Recovery

    return ftc_pin.PAPER_GAINS.controller("ftbceso", arm, recovery=Recovery.accommodating())


@_case("simulate(): accommodation without diagnosis")
def _simulate_accommodate_no_diagnosis(d):
    from ftc_pin.exceptions import InvalidParameter
    from ftc_pin.sim.diagnosis import DiagnosisSettings

    controller = _accommodating(_paper_arm())
    return _api("simulate(): accommodating controller, diagnosis off",
                "simulate(ftbceso accommodating, paper_scenario(duration=0.05), "
                "diagnosis=DiagnosisSettings(enabled=False))",
                lambda: ftc_pin.simulate(controller, ftc_pin.paper_scenario(duration=0.05),
                                         diagnosis=DiagnosisSettings(enabled=False), engine="python"),
                ["not both", "DiagnosisSettings(enabled=False)"], InvalidParameter)


@_case("step API: accommodation without diagnosis")
def _stepper_accommodate_no_diagnosis(d):
    from ftc_pin.exceptions import InvalidParameter
    from ftc_pin.sim.diagnosis import DiagnosisSettings

    controller = _accommodating(_paper_arm())
    return _api("ControllerStepper: accommodating controller, diagnosis off",
                "ControllerStepper(ftbceso accommodating, scenario, engine='python', "
                "diagnosis=DiagnosisSettings(enabled=False))",
                lambda: ftc_pin.ControllerStepper(controller, ftc_pin.paper_scenario(duration=0.05),
                                                  engine="python",
                                                  diagnosis=DiagnosisSettings(enabled=False)),
                ["not both", "DiagnosisSettings(enabled=False)"], InvalidParameter)


# --------------------------------------------------------------------------------- step API


def _stepper_after(times):
    arm = _paper_arm()
    controller = ftc_pin.PAPER_GAINS.controller("ftbceso", arm)
    scenario = ftc_pin.paper_scenario(duration=0.05)
    q, v = scenario.initial_state(arm)
    stepper = ftc_pin.ControllerStepper(controller, scenario, engine="python")
    for t in times:
        stepper.step(t, q, v)
    return stepper, q, v


def _step_case(name: str, t: float, needles, kind_name: str):
    def run(d):
        from ftc_pin import exceptions

        stepper, q, v = _stepper_after((0.0, 0.001))
        return _api(name, f"stepper.step({t!r}, q, v) after step(0.0), step(0.001)",
                    lambda: stepper.step(t, q, v), needles, getattr(exceptions, kind_name))
    return run


_case("step API: a repeated time")(_step_case("step API: a repeated time", 0.001,
                                              ["not after the last call"], "InvalidParameter"))
_case("step API: a time going back")(_step_case("step API: a time going back", 0.0,
                                                ["not after the last call"], "InvalidParameter"))
_case("step API: every 10 ms on a 1 ms scenario")(_step_case(
    "step API: 10 ms later on a 1 ms scenario (a 100 Hz loop)", 0.01,
    ["9 periods after", "dt = 0.001 s", "paper_scenario(dt="], "InvalidParameter"))
_case("step API: step(nan)")(_step_case("step API: step(nan)", float("nan"), ["finite"], "InvalidState"))
_case("step API: step(inf)")(_step_case("step API: step(inf)", float("inf"), ["finite"], "InvalidState"))


@_case("step API: (cos, sin) = (0, 0)")
def _unit_circle(d):
    from ftc_pin.exceptions import InvalidState

    (d / "cont.urdf").write_text(PAPER_URDF.replace('name="joint2" type="revolute"',
                                                    'name="joint2" type="continuous"'))
    arm = ftc_pin.RobotModel.from_urdf(d / "cont.urdf")
    scenario = ftc_pin.paper_scenario(duration=0.05)
    q, v = scenario.initial_state(arm)
    stepper = ftc_pin.ControllerStepper(ftc_pin.PAPER_GAINS.controller("ftbceso", arm), scenario,
                                        engine="python")
    return _api("step API: a continuous joint at (cos, sin) = (0, 0)",
                "stepper.step(0.0, [q1, 0.0, 0.0], v) (joint2 continuous)",
                lambda: stepper.step(0.0, [q[0], 0.0, 0.0], v), ["joint2", "unit circle"], InvalidState)


# ----------------------------------------------------------------------- registry and kernels


class PlainParams(NamedTuple):
    """Parameters of a PD + gravity law written as plain Python (no njit)."""

    kp: np.ndarray


def plain_law(x, p, memory, out):
    """PD + gravity as plain Python: only the Python engine can call it."""
    for i in range(x.e.shape[0]):
        out[0, i] = x.G[i] - p.kp[i] * x.e[i] - 40.0 * (x.v[i] - x.v_ref[i])


class HalfParams(NamedTuple):
    """Parameters of a law that writes the first joint's command only."""

    kp: np.ndarray


def half_law(x, p, memory, out):
    """Writes joint1's command only: joint2's entry is left as the buffer held it."""
    out[0, 0] = x.G[0] - p.kp[0] * x.e[0]


ftc_pin.register_kernel(PlainParams, plain_law)
ftc_pin.register_kernel(HalfParams, half_law)


def _law(name: str, params):
    return ftc_pin.Controller(_paper_arm(), name=name, params=params, funnel=ftc_pin.PAPER_GAINS.funnel,
                              observer_gains=ftc_pin.ObserverGains(ftc_pin.PAPER_GAINS.eso_bandwidth))


@_case("a plain-Python kernel, the default engine")
def _plain_default(d):
    controller = _law("plain_pd", PlainParams(np.full(2, 400.0)))
    scenario = ftc_pin.paper_scenario(duration=0.05)
    shown = "simulate(plain-Python law, paper_scenario(duration=0.05))  # engine 'auto'"
    try:
        result = ftc_pin.simulate(controller, scenario)
    except Exception as exc:
        return Row("a plain-Python kernel, the default engine", shown, type(exc).__name__,
                   str(exc).splitlines()[0] if str(exc) else "", ["refused or failed, not run"])
    same = np.array_equal(result.u, ftc_pin.simulate(controller, scenario, engine="python").u)
    finite = bool(np.all(np.isfinite(result.u)) and np.abs(result.u).max() > 0)
    return Row("a plain-Python kernel, the default engine", shown, "returned",
               f"ran in the Python engine: {result.u.shape[0]} commands, all finite: {finite}, "
               f"identical to engine='python': {same}",
               [] if same and finite else ["not the Python engine's run"])


@_case("a plain-Python kernel, the compiled engine")
def _plain_compiled(d):
    from ftc_pin.exceptions import InvalidParameter

    controller = _law("plain_pd", PlainParams(np.full(2, 400.0)))
    return _api("a plain-Python kernel, engine='compiled'",
                "simulate(plain-Python law, paper_scenario(duration=0.05), engine='compiled')",
                lambda: ftc_pin.simulate(controller, ftc_pin.paper_scenario(duration=0.05),
                                         engine="compiled"),
                ["plain Python function", "njit", "engine='python'"], InvalidParameter)


@_case("a kernel leaving an output entry unwritten")
def _half_written(d):
    from ftc_pin.exceptions import SimulationDiverged

    controller = _law("half_pd", HalfParams(np.full(2, 400.0)))
    return _api("a kernel leaving joint2's command unwritten",
                "simulate(half-written law, paper_scenario(duration=0.05), engine='python')",
                lambda: ftc_pin.simulate(controller, ftc_pin.paper_scenario(duration=0.05), engine="python"),
                ["half_pd law's commanded torque u of joint 'joint2' is not finite"], SimulationDiverged)


@_case("a controller name with a space")
def _name_with_space(d):
    from ftc_pin.exceptions import InvalidParameter

    return _api("register_controller('my law', ...)", "register_controller('my law', build, summary=..., "
                "reference=...)",
                lambda: ftc_pin.register_controller("my law", lambda m, g, r: None, summary="x",
                                                    reference="y"),
                ["lower-case identifier"], InvalidParameter)


@_case("a built-in name registered before the shipped laws")
def _builtin_first(d):
    code = ("from ftc_pin.control import registry\n"
            "from ftc_pin.exceptions import FtcPinError\n"
            "try:\n"
            "    registry.register_controller('ctc', lambda m, g, r: None, summary='mine', reference='me')\n"
            "    print('accepted')\n"
            "except FtcPinError as exc:\n"
            "    print(type(exc).__name__ + ': ' + str(exc))\n"
            "print(','.join(registry.controller_names()))\n"
            "print(registry.controller_entry('ctc').module)\n")
    ran = _python(d, code, "register_controller('ctc', ...) first thing in a fresh interpreter")
    problems = []
    if ran.code != 0 or len(ran.out) != 3:
        problems.append(f"exit {ran.code}: {ran.err[-1:]}")
        return Row("a built-in name registered first", ran.command, str(ran.code), "", problems)
    refused, names, module = ran.out
    kind, _, message = refused.partition(": ")
    if not message.startswith("controller 'ctc' is registered already"):
        problems.append("not refused")
    missing = {"bc", "bceso", "ftbceso", "pdg", "ctc", "ladrc", "smc", "stsmc", "nftsm", "ppc"} - set(
        names.split(","))
    if missing:
        problems.append(f"registry lacks {sorted(missing)}")
    if module != "ftc_pin.control.baselines.computed_torque":
        problems.append(f"ctc is {module}")
    return Row("a built-in name registered before the shipped laws load", ran.command, kind, message,
               problems)


# --------------------------------------------------------------------------- intake messages


@_case("a planar joint mid-chain")
def _planar(d):
    _chain(d, "planar", middle_limit="")
    ran = _ftc(d, "dynamics", "--urdf", "chain.urdf")
    row = _refused("a planar joint mid-chain", ran, ["joint 'jm' is a planar joint", "--lock jm"])
    if "floating" in row.line:
        row.problems.append("still called floating")
    return row


@_case("a revolute joint without <limit>")
def _no_limit(d):
    _chain(d, "revolute", first_limit="")
    ran = _ftc(d, "dynamics", "--urdf", "chain.urdf")
    row = _refused("a revolute joint without <limit>", ran,
                   ["joint 'j1' is revolute but has no <limit>", 'type="continuous"'])
    if "well-formed XML" in row.line:
        row.problems.append("still says well-formed XML")
    return row


@_case("survey --name ../x")
def _survey_name(d):
    _chain(d, "revolute")
    ran = _ftc(d, "survey", "chain.urdf", "--duration", "0.05", "--out", "a/out", "--name", "../x")
    return _refused("survey --name ../x", ran, ["--name must be a plain file name"],
                    survive=[("nothing written", lambda: _listing(d) == ["chain.urdf"])])


# ------------------------------------------------------------------------------- tune() API


def _tune_case(name: str, kwargs: dict, needle: str):
    def run(d):
        from ftc_pin.campaign import RobotSource
        from ftc_pin.studies.tune import tune

        tiny = ftc_pin.paper_scenario(duration=0.05, metrics_window=(0.0, 0.05))
        arguments = {"controller": "bc", "generations": 1, "popsize": 1, **kwargs}
        shown = "tune(RobotSource('paper'), scenario, PAPER_GAINS, controller='bc', " + ", ".join(
            f"{k}={v!r}" for k, v in arguments.items() if k != "controller") + ")"
        return _api(name, shown, lambda: tune(RobotSource("paper"), tiny, ftc_pin.PAPER_GAINS, **arguments),
                    [needle])
    return run


_case("tune(): an empty space")(_tune_case("tune(): an empty space", {"space": []}, "space is empty"))
_case("tune(): fractional generations")(_tune_case("tune(): generations=2.5", {"generations": 2.5},
                                                   "generations"))


# ------------------------------------------------------------------------ left from the last pass


@_case("a joint with lower == upper")
def _no_range(d):
    text = PAPER_URDF
    head, tail = text.rsplit(_PAPER_LIMIT, 1)
    (d / "no_range.urdf").write_text(head + '<limit lower="0.5" upper="0.5" effort="100" velocity="10"/>'
                                     + tail)
    ran = _ftc(d, "dynamics", "--urdf", "no_range.urdf")
    return _refused("joint2 with lower = upper = 0.5", ran, ["joint 'joint2' has lower = upper = 0.5",
                                                            "fixed joint"])


@_case("--v 0 inf")
def _v_inf(d):
    _arm(d)
    ran = _ftc(d, "dynamics", "--urdf", "arm.urdf", "--v", "0", "inf")
    row = _refused("dynamics --v 0 inf", ran, ["--v: value 2 of 2 (joint2) is inf"])
    if "got 2" in row.line:
        row.problems.append("still says got 2")
    return row


@_case("a TOML file with a byte-order mark")
def _bom(d):
    _arm(d)
    (d / "bom.toml").write_bytes(b"\xef\xbb\xbfduration = 0.05\n")
    ran = _ftc(d, "simulate", "--urdf", "arm.urdf", "--scenario", "bom.toml", "--controller", "bc",
               "--engine", "python", "-q", "--out", "o")
    return _worked("a scenario TOML with a UTF-8 byte-order mark", ran, None,
                   [("no 'Invalid statement'", lambda: not any("Invalid statement" in ln for ln in ran.err)),
                    ("the file's duration used",
                     lambda: json.loads((d / "o" / "metrics.json").read_text())["duration"] == 0.05)])


@_case("a mesh that fails to load")
def _bad_mesh(d):
    (d / "bad.stl").write_text("this is not an STL file\n")
    links = "".join(
        f'<link name="l{i}"><visual><geometry><mesh filename="bad.stl"/></geometry></visual>'
        f'<inertial><mass value="1"/><origin xyz="0.5 0 0"/><inertia ixx="0.01" iyy="0.01" izz="0.01" '
        f'ixy="0" ixz="0" iyz="0"/></inertial></link>' for i in (1, 2))
    (d / "mesh.urdf").write_text(
        '<robot name="m"><link name="base"/>' + links
        + '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>'
          f'<axis xyz="0 0 1"/>{_LIMIT}</joint>'
          '<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>'
          f'<origin xyz="1 0 0"/><axis xyz="0 0 1"/>{_LIMIT}</joint></robot>')
    code = "import ftc_pin; r = ftc_pin.RobotModel.from_urdf('mesh.urdf'); print(r.nv, r.visual_model)"
    ran = _python(d, code, "RobotModel.from_urdf('mesh.urdf')  # bad.stl not an STL")
    row = _refused("a mesh that fails to load", ran, ["visual geometry", "Could not load resource", "STL"],
                   codes=(0,))
    if ran.out != ["2 None"]:
        row.problems.append(f"printed {ran.out}, not the 2-joint arm without visuals")
    if "assimp" in ran.stderr:
        row.problems.append("assimp's own lines on stderr")
    return row._replace(code="0 (a warning)")


@_case("simulate(plant='mujoco')")
def _simulate_plant_name(d):
    controller = ftc_pin.PAPER_GAINS.controller("bc", _paper_arm())
    scenario = ftc_pin.paper_scenario(duration=0.05, metrics_window=(0.0, 0.05))
    shown = "simulate(bc, paper_scenario(duration=0.05), plant='mujoco', engine='python')"
    try:
        result = ftc_pin.simulate(controller, scenario, plant="mujoco", engine="python")
    except Exception as exc:
        return Row("simulate(plant='mujoco')", shown, type(exc).__name__, str(exc), ["not run"])
    engine = result.metadata["plant"]["engine"]
    return Row("simulate(plant='mujoco')", shown, "returned",
               f"ran; metadata['plant']['engine'] = {engine!r}",
               [] if engine == "mujoco" else ["not on MuJoCo"])


@_case("simulate(plant='bullet')")
def _simulate_plant_bad(d):
    controller = ftc_pin.PAPER_GAINS.controller("bc", _paper_arm())
    return _api("simulate(plant='bullet')", "simulate(bc, paper_scenario(duration=0.05), plant='bullet')",
                lambda: ftc_pin.simulate(controller, ftc_pin.paper_scenario(duration=0.05), plant="bullet",
                                         engine="python"), ["MujocoPlant.from_robot"])


@_case("run_metrics with a window beyond the run")
def _window_beyond(d):
    controller = ftc_pin.PAPER_GAINS.controller("bc", _paper_arm())
    result = ftc_pin.simulate(controller, ftc_pin.paper_scenario(duration=0.05, metrics_window=(0.0, 0.05)),
                              engine="python")
    return _api("run_metrics, window beyond the run's end", "run_metrics(result of 0.05 s, (0.0, 100.0))",
                lambda: ftc_pin.run_metrics(result, (0.0, 100.0)), ["the run spans 0 to 0.05 s"])


# ------------------------------------------------------------------------------------ table


def _cell(text: str, code: bool = False) -> str:
    text = " ".join(str(text).split())
    if not code:
        return text.replace("|", "\\|").replace("<", "&lt;").replace(">", "&gt;")
    ticks = "`"
    while ticks in text:
        ticks += "`"
    pad = " " if text.startswith("`") or text.endswith("`") else ""
    return f"{ticks}{pad}{text.replace('|', chr(92) + '|')}{pad}{ticks}"


def main(words: list) -> int:
    """Run every case (or those whose name has one of ``words``), print the table.

    Returns 1 if any case breaks its promise, else 0.
    """
    import logging

    logging.getLogger("ftc_pin").setLevel(logging.ERROR)   # the API cases' own warnings: not ours
    start = time.monotonic()
    rows = []
    with tempfile.TemporaryDirectory(prefix="issue32-") as tmp:
        _WORK[0] = tmp
        chosen = [(n, f) for n, f in CASES if not words or any(w in n for w in words)]
        for i, (name, fn) in enumerate(chosen, 1):
            d = Path(tmp) / f"case{i:02d}"
            d.mkdir()
            t0 = time.monotonic()
            try:
                row = fn(d)
            except Exception as exc:     # the case could not even be run: it does not hold
                row = Row(name, "", "-", f"{type(exc).__name__}: {exc}", ["the case itself failed"])
            for prefix in {os.path.realpath(tmp), tmp}:
                row = row._replace(command=row.command.replace(prefix, "$TMP"),
                                   line=row.line.replace(prefix, "$TMP"))
            rows.append(row)
            print(f"[{i}/{len(chosen)}] {name}: {'holds' if not row.problems else 'BROKEN'} "
                  f"({time.monotonic() - t0:.1f} s)", file=sys.stderr, flush=True)
    print("| # | case | command | exit | the one line | holds |")
    print("|---|---|---|---|---|---|")
    for i, r in enumerate(rows, 1):
        holds = "yes" if not r.problems else "**NO**: " + "; ".join(r.problems)
        print(f"| {i} | {_cell(r.case)} | {_cell(r.command, True)} | {_cell(r.code)} | "
              f"{_cell(r.line, True)} | {_cell(holds)} |")
    broken = [r for r in rows if r.problems]
    print(f"\n{len(rows)} cases, {len(rows) - len(broken)} holding, {len(broken)} not; "
          f"{time.monotonic() - start:.0f} s.")
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
