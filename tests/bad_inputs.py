"""Generated bad inputs for the command line and the API, and the runner that judges each one.

A case is judged by what a user sees, never by what the code intends:

* ``clear``: the documented exit code (CLI) or an FtcPinError (API), with one
  stderr line that starts with ``ftc-pin`` and contains the expected words;
* ``traceback``: a Python exception escaped (CLI) or a non-FtcPinError was raised (API);
* ``silent``: the input was accepted (exit 0, or no exception);
* ``unclear``: refused, but with the wrong exit code, several lines or a message
  without the expected words;
* ``data loss``: a file of the user's (``tags["user"]``: {path: bytes}) is changed or
  gone afterwards, or a file that must not be written (``tags["absent"]``) exists.

A case with ``code=0`` must succeed, and its ``tags["check"]`` (root, stdout, stderr)
→ problem or None judges what it wrote (a problem is ``silent``: a wrong result
without a word). ``tags["twice"]`` runs the command twice. The classes past the
parser (data safety, silent results, API arguments) are in tests/bad_inputs_safety.py.

``python tests/bad_inputs.py`` prints the tally; the pytest suite
(tests/test_bad_input.py) asserts every case is ``clear`` and prints the same tally.
"""

from __future__ import annotations

import contextlib
import io
import sys
from dataclasses import dataclass, field
from pathlib import Path

URDF_TEXT = (Path(__file__).resolve().parent.parent / "urdf" / "two_link_point_mass.urdf").read_text()


@dataclass(frozen=True)
class File:
    """A file the case needs, written into the case's folder before it runs."""

    name: str
    content: str | bytes = ""


@dataclass(frozen=True)
class Dir:
    """A folder the case needs (with optional files in it)."""

    name: str
    files: tuple[str, ...] = ()


@dataclass(frozen=True)
class Tmp:
    """A path inside the case's folder that is not created."""

    name: str


@dataclass
class Case:
    """One bad input: a CLI argv (``argv``) or an API call (``call``)."""

    id: str
    group: str
    argv: tuple = ()
    call: object = None
    code: int = 2
    needle: tuple[str, ...] = ()
    exc: type | None = None
    tags: dict = field(default_factory=dict)


def _materialise(arg, folder: Path):
    if isinstance(arg, File):
        path = folder / arg.name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(arg.content, bytes):
            path.write_bytes(arg.content)
        else:
            path.write_text(arg.content)
        return str(path)
    if isinstance(arg, Dir):
        path = folder / arg.name
        path.mkdir(parents=True, exist_ok=True)
        for name in arg.files:
            (path / name).write_text("x")
        return str(path)
    if isinstance(arg, Tmp):
        return str(folder / arg.name)
    return str(arg)


def run_case(case: Case, folder: Path) -> tuple[str, str]:
    """(verdict, what was seen) for one case, run in-process inside ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    user = case.tags.get("user", {})
    for name, data in user.items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_bytes(data)
    verdict, seen = (_run_api(case, folder) if case.call is not None else _run_cli(case, folder))
    lost = [name for name, data in user.items()
            if not (folder / name).is_file() or (folder / name).read_bytes() != data]
    lost += [name for name in case.tags.get("absent", ()) if (folder / name).exists()]
    if lost:
        return "data loss", f"{lost} changed, gone or written; {seen}"
    return verdict, seen


def _run_cli(case: Case, folder: Path) -> tuple[str, str]:
    from ftc_pin.cli.app import main

    argv = [_materialise(a, folder) for a in case.argv]
    for _ in range(2 if case.tags.get("twice") else 1):
        out, err = io.StringIO(), io.StringIO()
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                try:
                    rc = main(argv)
                except SystemExit as exc:   # argparse's own exit (what a shell would see)
                    rc = exc.code if isinstance(exc.code, int) else 2
        except BaseException as exc:  # noqa: BLE001 - anything escaping main is a traceback
            return "traceback", f"{type(exc).__name__}: {exc}"
    lines = [ln for ln in err.getvalue().splitlines() if ln.strip()]
    seen = f"rc={rc} stderr={lines}"
    if case.code == 0:
        if rc != 0:
            return "unclear", seen
        problem = case.tags.get("check", lambda *a: None)(folder, out.getvalue(), err.getvalue())
        return ("silent", f"{problem}; {seen}") if problem else ("clear", seen)
    if rc == 0:
        return "silent", seen
    if rc != case.code or len(lines) != 1 or not lines[0].startswith("ftc-pin") \
            or "Traceback" in err.getvalue():
        return "unclear", seen
    if not all(n.lower() in lines[0].lower() for n in case.needle):
        return "unclear", seen
    return "clear", seen


def _run_api(case: Case, folder: Path) -> tuple[str, str]:
    from ftc_pin.exceptions import FtcPinError

    try:
        case.call(folder)
    except FtcPinError as exc:
        text = str(exc)
        seen = f"{type(exc).__name__}: {text}"
        if case.exc is not None and not isinstance(exc, case.exc):
            return "unclear", seen
        if "\n" in text.strip() or not all(n.lower() in text.lower() for n in case.needle):
            return "unclear", seen
        return "clear", seen
    except Exception as exc:  # noqa: BLE001
        return "traceback", f"{type(exc).__name__}: {exc}"
    return "silent", "no exception"


# ---------------------------------------------------------------- the cases

def _two_link():
    from ftc_pin.resources import two_link_urdf

    return str(two_link_urdf())


def _urdf_mutations():
    """(id, urdf text, needle): URDFs a user might hand in by mistake."""
    s = URDF_TEXT
    return [
        ("empty", "", "parse"),
        ("not-xml", "this is not xml", "parse"),
        ("truncated", s[: len(s) // 2], "parse"),
        ("html-root", "<html><body/></html>", "<robot>"),
        ("floating-joint", s.replace('name="joint1" type="revolute"', 'name="joint1" type="floating"'),
         "floating"),
        ("planar-joint", s.replace('name="joint1" type="revolute"', 'name="joint1" type="planar"'),
         "planar joint"),
        ("all-fixed", s.replace('type="revolute"', 'type="fixed"'), "no movable joint"),
        ("unknown-parent", s.replace('<parent link="link1"/>', '<parent link="nolink"/>'), "nolink"),
        ("binary", "\x00\x01\x02garbage", "parse"),
        ("no-robot-name", s.replace('<robot name="two_link_point_mass">', "<robot>"), "no name"),
        ("negative-mass", s.replace('<mass value="1.5"/>', '<mass value="-1.5"/>'), "negative"),
        ("nan-mass", s.replace('<mass value="1.5"/>', '<mass value="nan"/>'), "finite number"),
        ("word-mass", s.replace('<mass value="1.5"/>', '<mass value="heavy"/>'), "finite number"),
        ("zero-axis", s.replace('<axis xyz="0 -1 0"/>', '<axis xyz="0 0 0"/>', 1), "zero vector"),
        ("nan-origin", s.replace('<origin xyz="0.5 0 0" rpy="0 0 0"/>\n    <axis',
                                 '<origin xyz="nan 0 0" rpy="0 0 0"/>\n    <axis', 1), "finite"),
        ("word-limit", s.replace('effort="100"', 'effort="lots"', 1), "finite number"),
        ("lower-above-upper", s.replace('lower="-3.14159265" upper="3.14159265"',
                                        'lower="3" upper="-3"', 1), "lower limit"),
        ("negative-inertia", s.replace('ixx="0"', 'ixx="-5"', 1), "semi-definite"),
        ("duplicate-link", s.replace('<link name="link2">', '<link name="link1">'), "not unique"),
        ("unknown-joint-type", s.replace('name="joint1" type="revolute"',
                                         'name="joint1" type="hinge"'), "hinge"),
    ]


def _toml_mutations():
    """(id, TOML text, needle): every TOML value type in every kind of field."""
    bad_scalar = [("string", '"ten"'), ("bool", "true"), ("array", "[1.0, 2.0]"),
                  ("table", "{ a = 1 }"), ("date", "1979-05-27")]
    cases = []
    for key in ("duration", "dt", "max_velocity"):
        for tag, value in bad_scalar:
            cases.append((f"{key}-{tag}", f"{key} = {value}\n", key))
    for tag, value in [("string", '"ode3"x'), ("int", "3"), ("bool", "false"), ("array", '["ode3"]')]:
        if tag == "string":
            continue
        cases.append((f"integrator-{tag}", f"integrator = {value}\n", "integrator"))
    cases.append(("integrator-unknown", 'integrator = "rk9"\n', "rk9"))
    for tag, value in [("string", '"abc"'), ("bool", "true"), ("table", "{ a = 1 }"),
                       ("strings", '["a", "b"]'), ("nested", "[[1.0], [2.0, 3.0]]")]:
        cases.append((f"initial_offset-{tag}", f"initial_offset = {value}\n", "initial_offset"))
    for tag, value in [("scalar", "5"), ("string", '"2, 30"'), ("triple", "[1, 2, 3]"),
                       ("strings", '["a", "b"]'), ("reversed", "[3.0, 1.0]")]:
        cases.append((f"metrics_window-{tag}", f"metrics_window = {value}\n", "metrics_window"))
    tables = [("reference", "amplitude"), ("reference", "frequency"), ("saturation", "limits"),
              ("friction", "viscous"), ("friction", "coulomb"), ("external_force", "onset")]
    for table, key in tables:
        for tag, value in [("string", '"x"'), ("bool", "true"), ("strings", '["a"]')]:
            cases.append((f"{table}.{key}-{tag}", f"[{table}]\n{key} = {value}\n", key))
    for tag, value in [("string", '"x"'), ("short", "[1.0, 2.0]"), ("bool", "true")]:
        cases.append((f"external_force.force-{tag}", f"[external_force]\nforce = {value}\n", "force"))
    for table in ("reference", "saturation", "gains"):
        cases.append((f"{table}-scalar", f"{table} = 5\n", table))
    cases.append(("friction-string", 'friction = "none"\n', "friction"))
    fault = '[[faults]]\nkind = "loss_of_effectiveness"\n'
    for key, tag, value in [("onset", "string", '"soon"'), ("onset", "negative", "-1.0"),
                            ("effectiveness", "string", '"high"'), ("effectiveness", "big", "2.0"),
                            ("inclusive", "int", "1"), ("inclusive", "string", '"yes"'),
                            ("joints", "int", "3"), ("joints", "ints", "[1, 2]"),
                            ("joints", "unknownkey", None), ("end", "string", '"never"')]:
        text = fault + (f"{key} = {value}\n" if value is not None else "stiffness = 3\n")
        cases.append((f"faults.{key}-{tag}", text, key if value is not None else "stiffness"))
    cases += [("faults-scalar", "faults = 5\n", "faults"),
              ("faults-ints", "faults = [1, 2]\n", "faults"),
              ("faults-kind-missing", "[[faults]]\nonset = 1.0\n", "kind"),
              ("faults-kind-int", "[[faults]]\nkind = 3\n", "kind"),
              ("bias-string", '[[faults]]\nkind = "bias"\nbias = "five"\n', "bias"),
              ("hard_over-direction", '[[faults]]\nkind = "hard_over"\ndirection = "up"\n',
               "direction")]
    for key, tag, value in [("k10", "string", '"x"'), ("k10", "bool", "true"),
                            ("k10", "negative", "-1.0"), ("beta", "string", '"half"'),
                            ("beta", "big", "1.5"), ("eso_bandwidth", "strings", '["a"]'),
                            ("k20", "empty", "[]"), ("z_weight", "table", "{ a = 1 }")]:
        cases.append((f"gains.{key}-{tag}", f"[gains]\n{key} = {value}\n", key))
    for key, tag, value in [("mu0", "string", '"x"'), ("mu_inf", "negative", "-0.1"),
                            ("decay", "bool", "true")]:
        cases.append((f"gains.funnel.{key}-{tag}", f"[gains.funnel]\n{key} = {value}\n", key))
    cases += [("gains.funnel-scalar", "[gains]\nfunnel = 3\n", "funnel"),
              ("unknown-top", "durration = 5.0\n", "durration"),
              ("unknown-in-table", "[reference]\namplitdue = 0.1\n", "amplitdue"),
              ("not-toml", "duration = = 5\n", "toml"),
              ("nan", "duration = nan\n", "duration"),
              ("inf", "dt = inf\n", "dt")]
    return cases


#: Appended to every campaign / tune case: a case wrongly accepted still ends in seconds.
QUICK = {"campaign": ("--duration", "0.05", "--no-plots", "-q"),
         "tune": ("--duration", "0.05", "--generations", "0", "--popsize", "1", "-q"),
         "reproduce": ("--no-snapshots", "-q"), "bench": ("--duration", "0.05", "--arms",
                                                         "twolink_closed_form")}


def cases() -> list[Case]:
    """Every generated case (deterministic)."""
    import bad_inputs_safety

    out = _cases() + bad_inputs_safety.cases()
    for case in out:
        if case.argv and case.argv[0] in QUICK:
            # right after the command: an option the case itself sets later wins (argparse)
            case.argv = (case.argv[0], *QUICK[case.argv[0]], *case.argv[1:])
    return out


def _cases() -> list[Case]:
    out: list[Case] = []
    urdf = _two_link()
    sim = ("simulate", "--urdf", urdf, "--duration", "0.05", "--controller", "bc",
           "--engine", "python")

    # --- URDFs
    for name, text, needle in _urdf_mutations():
        out.append(Case(f"urdf:{name}", "urdf", ("dynamics", "--urdf", File(f"{name}.urdf", text)),
                        needle=(needle,)))
    out += [
        Case("urdf:missing", "urdf", ("dynamics", "--urdf", Tmp("none.urdf")), needle=("not found",)),
        Case("urdf:folder", "urdf", ("dynamics", "--urdf", Dir("a_folder")), needle=("not found",)),
        Case("urdf:empty-name", "urdf", ("dynamics", "--urdf", ""), needle=("empty",)),
    ]

    # --- scenario files
    for name, text, needle in _toml_mutations():
        out.append(Case(f"toml:{name}", "toml",
                        (*sim, "--scenario", File(f"{name}.toml", text), "--out", Tmp("o")),
                        needle=(needle,)))
    out += [
        Case("toml:missing", "toml", (*sim, "--scenario", Tmp("none.toml"), "--out", Tmp("o")),
             needle=("not found",)),
        Case("toml:folder", "toml", (*sim, "--scenario", Dir("tomldir"), "--out", Tmp("o")),
             needle=("folder",)),
        Case("toml:binary", "toml", (*sim, "--scenario", File("bin.toml", b"\xff\xfe\x00"),
                                     "--out", Tmp("o")), needle=("toml",)),
    ]

    # --- recorded references (--reference FILE): refused before any run, no output written
    def rec(name, text):
        return File(name, "t,joint1,joint2\n" + text)

    for name, ref, needle in (
            ("missing", Tmp("none.csv"), "not found"),
            ("folder", Dir("refdir"), "not a ROS 2 bag"),
            ("unknown-kind", File("r.txt", "t,joint1\n0,0\n1,0\n"), "unknown kind"),
            ("one-sample", rec("one.csv", "0,0,0\n"), "at least 2"),
            ("time-back", rec("back.csv", "0,0,0\n1,0,0\n0.5,0,0\n"),
             "not strictly increasing"),
            ("nan", rec("nan.csv", "0,0,0\n1,nan,0\n"), "joint 'joint1' at sample 1"),
            ("not-a-number", rec("text.csv", "0,0,0\n1,x,0\n"), "not a number"),
            ("degrees", rec("deg.csv", "0,0,0\n1,0,45\n"), "looks like degrees"),
            ("beyond-limit", rec("far.csv", "0,0,0\n1,0,3.3\n"), "upper position limit"),
            ("missing-joint", File("j1.csv", "t,joint1\n0,0\n1,0.1\n"), "no column for joint"),
            ("extra-joint", File("j3.csv", "t,joint1,joint2,finger\n0,0,0,0\n1,0,0,0\n"),
             "does not control")):
        out.append(Case(f"reference:{name}", "reference",
                        (*sim, "--reference", ref, "--out", Tmp("o")), needle=(needle,),
                        tags={"absent": ("o",)}))
    out.append(Case("reference:topic-alone", "reference",
                    (*sim, "--reference-topic", "/js", "--out", Tmp("o")),
                    needle=("needs --reference FILE",)))
    out.append(Case("reference:toml-no-path", "reference",
                    (*sim, "--scenario", File("file.toml", '[reference]\nkind = "file"\n'),
                     "--out", Tmp("o")), needle=("needs path",)))

    # --- task presets (--task): one source of the reference, an arm that can do the task
    for name, argv, needle in (
            ("with-paper", ("simulate", "--paper", "--task", "pick-and-place"),
             "needs an arm from --robot or --urdf"),
            ("with-reference", (*sim, "--task", "pick-and-place", "--reference",
                                rec("t.csv", "0,0,0\n1,0,0.1\n")), "both give the reference"),
            ("with-toml-reference", (*sim, "--task", "sinusoid", "--scenario",
                                     File("ref.toml", "[reference]\namplitude = 0.1\n")),
             "both give the reference"),
            ("unknown", (*sim, "--task", "welding"), "invalid choice"),
            ("one-direction", ("simulate", "--robot", "double_pendulum", "--duration", "0.05",
                               "--task", "pick-and-place"), "at least two directions"),
            ("campaign-with-paper", ("campaign", "--paper", "--runs", "1", "--task",
                                     "pick-and-place"), "needs an arm from --robot or --urdf")):
        out.append(Case(f"task:{name}", "task", (*argv, "--out", Tmp("o")), needle=(needle,),
                        tags={"absent": ("o",)}))

    # --- output paths (all refused before any simulation runs)
    out += [
        Case("path:simulate-out-file", "path", (*sim, "--out", File("taken.txt", "x")),
             needle=("existing file",)),
        Case("path:simulate-under-file", "path", (*sim, "--out", Tmp("taken2.txt/sub")),
             needle=("is a file",), tags={"pre": File("taken2.txt", "x")}),
        Case("path:simulate-unwritable", "path", (*sim, "--out", "/sys/ftc_pin_out"),
             needle=("cannot write",)),
        Case("path:simulate-empty", "path", (*sim, "--out", ""), needle=("empty",)),
        Case("path:simulate-blank", "path", (*sim, "--out", "   "), needle=("empty",)),
        Case("path:simulate-nonempty", "path", (*sim, "--out", Dir("full", ("notes.txt",))),
             needle=("--force",)),
        Case("path:reproduce-out-file", "path", ("reproduce", "--out", File("r.txt", "x")),
             needle=("existing file",)),
        Case("path:reproduce-nonempty", "path", ("reproduce", "--out", Dir("rfull", ("a",))),
             needle=("--force",)),
        Case("path:campaign-out-file", "path",
             ("campaign", "--paper", "--runs", "1", "--out", File("c.txt", "x")),
             needle=("existing file",)),
        Case("path:campaign-unwritable", "path",
             ("campaign", "--paper", "--runs", "1", "--out", "/sys/ftc_pin_campaign"),
             needle=("cannot write",)),
        Case("path:tune-json", "path", ("tune", "--paper", "--out", Tmp("gains.json")),
             needle=(".toml",)),
        Case("path:tune-existing", "path", ("tune", "--paper", "--out", File("g.toml", "x")),
             needle=("not written by ftc-pin",)),
        Case("path:tune-json-beside-exists", "path",
             ("tune", "--paper", "--out", Tmp("h.toml")), needle=("h.json", "not written by ftc-pin"),
             tags={"pre": File("h.json", "{}")}),
        Case("path:tune-folder", "path", ("tune", "--paper", "--out", Dir("g_dir.toml")),
             needle=("folder",)),
        Case("path:tune-under-file", "path", ("tune", "--paper", "--out", Tmp("t.txt/g.toml")),
             needle=("is a file",), tags={"pre": File("t.txt", "x")}),
        Case("path:tune-empty", "path", ("tune", "--paper", "--out", ""), needle=("empty",)),
        Case("path:snapshot-txt", "path", ("snapshot", "--urdf", urdf, "--out", Tmp("pose.txt")),
             needle=(".png",)),
        Case("path:snapshot-folder", "path", ("snapshot", "--urdf", urdf, "--out", Dir("shots")),
             needle=("folder",)),
        Case("path:snapshot-existing", "path",
             ("snapshot", "--urdf", urdf, "--out", File("old.png", "x")),
             needle=("not written by ftc-pin",)),
        Case("path:snapshot-unwritable", "path",
             ("snapshot", "--urdf", urdf, "--out", "/sys/ftc_pin.png"), needle=("cannot write",)),
    ]

    # --- numbers
    numbers = [
        ("verify", ("--states", "0")), ("verify", ("--states", "-5")), ("verify", ("--states", "x")),
        ("verify", ("--states", "2.5")), ("verify", ("--seed", "-1")),
        ("verify", ("--seed", str(2 ** 32))), ("verify", ("--seed", "1.5")),
        ("simulate", ("--duration", "0")), ("simulate", ("--duration", "-1")),
        ("simulate", ("--duration", "nan")), ("simulate", ("--duration", "inf")),
        ("simulate", ("--duration", "ten")), ("simulate", ("--dt", "0")),
        ("simulate", ("--dt", "-0.001")), ("simulate", ("--dt", "nan")),
        ("simulate", ("--payload", "-1")), ("simulate", ("--payload", "nan")),
        ("simulate", ("--effort-limit", "0")), ("simulate", ("--effort-limit", "-5")),
        ("campaign", ("--workers", "0")), ("campaign", ("--workers", "-2")),
        ("campaign", ("--workers", "100000")), ("campaign", ("--runs", "0")),
        ("campaign", ("--batch-size", "0")), ("campaign", ("--seed", "-1")),
        ("campaign", ("--payloads", "-1")), ("campaign", ("--initial-error", "-0.1")),
        ("campaign", ("--fault-magnitude", "nan", "1")),
        ("tune", ("--generations", "-1")), ("tune", ("--popsize", "0")),
        ("tune", ("--payload", "-1")), ("tune", ("--workers", "0")), ("tune", ("--seed", "-3")),
        ("bench", ("--repeats", "0")), ("bench", ("--duration", "-1")),
    ]
    base = {"verify": ("verify",), "simulate": (*sim, "--out", Tmp("o")),
            "campaign": ("campaign", "--paper", "--runs", "1", "--out", Tmp("c")),
            "tune": ("tune", "--paper", "--out", Tmp("t.toml")), "bench": ("bench",)}
    for cmd, extra in numbers:
        argv = list(base[cmd])
        if cmd == "campaign" and extra[0] == "--runs":
            argv[3] = extra[1]
            extra = ()
        out.append(Case(f"number:{cmd}{' '.join(('',) + extra)}", "number", (*argv, *extra),
                        needle=(extra[0] if extra else "--runs",)))
    out += [
        Case("number:memory", "number", ("simulate", "--urdf", urdf, "--duration", "1e6", "--dt",
                                         "1e-6", "--out", Tmp("o")), needle=("memory", "TB")),
        Case("number:dt-above-duration", "number",
             ("simulate", "--urdf", urdf, "--duration", "0.01", "--dt", "0.1", "--out", Tmp("o")),
             needle=("dt",)),
        Case("number:not-whole-steps", "number",
             ("simulate", "--urdf", urdf, "--duration", "0.0105", "--dt", "0.001", "--out", Tmp("o")),
             needle=("whole number",)),
        Case("number:fault-magnitude-order", "number",
             ("campaign", "--paper", "--runs", "1", "--fault-magnitude", "2", "1", "--out", Tmp("c")),
             needle=("LO <= HI",)),
        Case("number:snapshot-size-zero", "number", ("snapshot", "--urdf", urdf, "--size", "0x0",
                                                     "--out", Tmp("a.png")), needle=("--size",)),
        Case("number:snapshot-size-huge", "number",
             ("snapshot", "--urdf", urdf, "--size", "100000x100000", "--out", Tmp("a.png")),
             needle=("--size",)),
        Case("number:snapshot-size-word", "number", ("snapshot", "--urdf", urdf, "--size", "big",
                                                     "--out", Tmp("a.png")), needle=("--size",)),
        Case("number:snapshot-camera-nan", "number",
             ("snapshot", "--urdf", urdf, "--camera", "nan", "0", "0", "0", "0", "0",
              "--out", Tmp("a.png")), needle=("--camera",)),
    ]

    # --- usage: options that do not apply, names, states
    cont = URDF_TEXT.replace('name="joint2" type="revolute"', 'name="joint2" type="continuous"')
    out += [
        Case("usage:paper-lock", "usage", ("tune", "--paper", "--lock", "joint1", "--out", Tmp("t.toml")),
             needle=("--lock", "--paper")),
        Case("usage:paper-ee", "usage",
             ("campaign", "--paper", "--ee", "link2", "--runs", "1", "--out", Tmp("c")),
             needle=("--ee",)),
        Case("usage:paper-effort", "usage",
             ("campaign", "--paper", "--effort-limit", "50", "--runs", "1", "--out", Tmp("c")),
             needle=("--effort-limit",)),
        Case("usage:lock-twice", "usage", ("dynamics", "--urdf", urdf, "--lock", "joint1", "joint1"),
             needle=("more than once",)),
        Case("usage:lock-twice-campaign", "usage",
             ("campaign", "--urdf", urdf, "--lock", "joint1", "joint1", "--runs", "1", "--out", Tmp("c")),
             needle=("more than once",)),
        Case("usage:lock-unknown", "usage", ("dynamics", "--urdf", urdf, "--lock", "elbow"),
             needle=("unknown joint",)),
        Case("usage:ee-unknown", "usage", ("dynamics", "--urdf", urdf, "--ee", "hand"),
             needle=("not found",)),
        Case("usage:robot-unknown", "usage", ("dynamics", "--robot", "not_a_robot"),
             needle=("unknown robot",)),
        Case("usage:q-count", "usage", ("dynamics", "--urdf", urdf, "--q", "1", "2", "3"),
             needle=("--q",)),
        Case("usage:v-count", "usage", ("dynamics", "--urdf", urdf, "--v", "1"), needle=("--v",)),
        Case("usage:q-nan", "usage", ("dynamics", "--urdf", urdf, "--q", "nan", "0"),
             needle=("--q",)),
        Case("usage:q-continuous-not-unit", "usage",
             ("dynamics", "--urdf", File("cont.urdf", cont), "--q", "0.1", "0.5", "0.5"),
             needle=("continuous", "norm")),
        Case("usage:q-continuous-zero", "usage",
             ("dynamics", "--urdf", File("cont2.urdf", cont), "--q", "0.1", "0", "0"),
             needle=("continuous",)),
        Case("usage:scheduler-notaurl", "usage",
             ("campaign", "--paper", "--runs", "1", "--scheduler", "notaurl", "--out", Tmp("c")),
             needle=("--scheduler",)),
        Case("usage:unknown-command", "usage", ("simulat",), needle=("invalid choice",)),
        Case("usage:ordering-no-variant-samples", "usage",
             ("study", "ordering", "--samples", "2", "--variant-samples", "0", "--out", Tmp("o")),
             needle=("--variant-samples",)),
        Case("usage:ordering-no-samples", "usage",
             ("study", "ordering", "--samples", "0", "--out", Tmp("o")), needle=("--samples",)),
        Case("usage:missing-arm", "usage", ("simulate",), needle=("required",)),
        Case("usage:unknown-option", "usage", ("verify", "--stats", "3"), needle=("unrecognized",)),
        Case("usage:controller-unknown", "usage", (*sim[:-4], "--controller", "pid"),
             needle=("--controller",)),
    ]

    out += _api_cases()
    return out


def _api_cases() -> list[Case]:
    import numpy as np

    import ftc_pin
    from ftc_pin import Funnel, GainSet, RobotModel, Scenario, exceptions
    from ftc_pin.control.reference import SinusoidReference

    InvalidType = getattr(exceptions, "InvalidType", TypeError)   # noqa: N806 - a class
    from ftc_pin.plant.actuators import BiasFault, HardOver, LossOfEffectiveness, Saturation
    from ftc_pin.plant.disturbances import ExternalForce, Friction
    from ftc_pin.sim.result import SimResult

    models = {}

    def robot():
        if "r" not in models:
            models["r"] = RobotModel.from_urdf(ftc_pin.two_link_urdf(), load_visuals=False)
        return models["r"]

    def payload(mass):
        from ftc_pin.model.payload import with_payload

        return lambda d: with_payload(robot(), mass)

    calls = [
        ("from_urdf(None)", lambda d: RobotModel.from_urdf(None), InvalidType),
        ("from_urdf(5)", lambda d: RobotModel.from_urdf(5), InvalidType),
        ("from_urdf('')", lambda d: RobotModel.from_urdf(""), None),
        ("locked_joints='joint1'", lambda d: RobotModel.from_urdf(ftc_pin.two_link_urdf(),
                                                                  locked_joints="joint1"), InvalidType),
        ("locked_joints=[1]", lambda d: RobotModel.from_urdf(ftc_pin.two_link_urdf(),
                                                             locked_joints=[1]), InvalidType),
        ("locked_joints=5", lambda d: RobotModel.from_urdf(ftc_pin.two_link_urdf(),
                                                           locked_joints=5), InvalidType),
        ("mass_matrix('ab')", lambda d: robot().mass_matrix("ab"), InvalidType),
        ("mass_matrix(None)", lambda d: robot().mass_matrix(None), InvalidType),
        ("mass_matrix([1])", lambda d: robot().mass_matrix([1.0]), ValueError),
        ("mass_matrix(nan)", lambda d: robot().mass_matrix([np.nan, 0.0]), ValueError),
        ("mass_matrix([[0,0]])", lambda d: robot().mass_matrix([[0.0, 0.0]]), ValueError),
        ("coriolis(v='x')", lambda d: robot().coriolis_matrix([0, 0], "x"), InvalidType),
        ("gravity({})", lambda d: robot().gravity({}), InvalidType),
        ("inverse_dynamics(a=True)", lambda d: robot().inverse_dynamics([0, 0], [0, 0], True),
         InvalidType),
        ("Scenario(duration='ten')", lambda d: Scenario(duration="ten"), InvalidType),
        ("Scenario(duration=True)", lambda d: Scenario(duration=True), InvalidType),
        ("Scenario(duration=None)", lambda d: Scenario(duration=None), InvalidType),
        ("Scenario(duration=-1)", lambda d: Scenario(duration=-1.0), ValueError),
        ("Scenario(duration=[1])", lambda d: Scenario(duration=[1.0]), InvalidType),
        ("Scenario(dt='x')", lambda d: Scenario(dt="x"), InvalidType),
        ("Scenario(dt=1e-9)", lambda d: Scenario(duration=1e6, dt=1e-6), ValueError),
        ("Scenario(metrics_window=5)", lambda d: Scenario(metrics_window=5), InvalidType),
        ("Scenario(metrics_window='ab')", lambda d: Scenario(metrics_window="ab"), InvalidType),
        ("Scenario(metrics_window=(3,1))", lambda d: Scenario(metrics_window=(3.0, 1.0)), ValueError),
        ("Scenario(integrator=5)", lambda d: Scenario(integrator=5), InvalidType),
        ("Scenario(integrator='rk9')", lambda d: Scenario(integrator="rk9"), ValueError),
        ("Scenario(initial_offset='abc')", lambda d: Scenario(initial_offset="abc"), InvalidType),
        ("Scenario(faults=5)", lambda d: Scenario(faults=5), InvalidType),
        ("Scenario(max_velocity='fast')", lambda d: Scenario(max_velocity="fast"), InvalidType),
        ("GainSet(k10='x')", lambda d: GainSet(k10="x"), InvalidType),
        ("GainSet(k10=True)", lambda d: GainSet(k10=True), InvalidType),
        ("GainSet(k10=None)", lambda d: GainSet(k10=None), InvalidType),
        ("GainSet(k10=[])", lambda d: GainSet(k10=[]), ValueError),
        ("GainSet(k10=[[1]])", lambda d: GainSet(k10=[[1.0]]), ValueError),
        ("GainSet(k10=-1)", lambda d: GainSet(k10=-1.0), ValueError),
        ("GainSet(beta='x')", lambda d: GainSet(beta="x"), InvalidType),
        ("GainSet(beta=2)", lambda d: GainSet(beta=2.0), ValueError),
        ("GainSet(funnel=5)", lambda d: GainSet(funnel=5), InvalidType),
        ("GainSet(eso_bandwidth='x')", lambda d: GainSet(eso_bandwidth="x"), InvalidType),
        ("Funnel(mu0='x')", lambda d: Funnel(mu0="x"), InvalidType),
        ("Funnel(exit_margin='x')", lambda d: Funnel(exit_margin="x"), InvalidType),
        ("LossOfEffectiveness(onset='x')", lambda d: LossOfEffectiveness(onset="x"), InvalidType),
        ("LossOfEffectiveness(effectiveness='a')",
         lambda d: LossOfEffectiveness(effectiveness="a"), InvalidType),
        ("LossOfEffectiveness(inclusive='yes')",
         lambda d: LossOfEffectiveness(inclusive="yes"), InvalidType),
        ("LossOfEffectiveness(joints=[1])", lambda d: LossOfEffectiveness(joints=[1]), InvalidType),
        ("BiasFault(bias='x')", lambda d: BiasFault(bias="x"), InvalidType),
        ("HardOver(direction='up')", lambda d: HardOver(direction="up"), InvalidType),
        ("ExternalForce(force='x')", lambda d: ExternalForce(force="x"), InvalidType),
        ("ExternalForce(force=[1,2])", lambda d: ExternalForce(force=[1.0, 2.0]), ValueError),
        ("ExternalForce(onset=None)", lambda d: ExternalForce(onset=None), InvalidType),
        ("SinusoidReference(amplitude='x')", lambda d: SinusoidReference(amplitude="x"), InvalidType),
        ("Saturation(limits='x')", lambda d: Saturation(limits="x"), InvalidType),
        ("Friction(viscous=True)", lambda d: Friction(viscous=True), InvalidType),
        ("with_payload(-1)", payload(-1.0), ValueError),
        ("with_payload('x')", payload("x"), None),
        ("from_npz(missing)", lambda d: SimResult.from_npz(d / "none.npz"), None),
        ("from_npz(garbage)", lambda d: (d / "bad.npz").write_bytes(b"garbage" * 20)
         and SimResult.from_npz(d / "bad.npz"), None),
        ("from_npz(npy)", lambda d: (np.save(d / "arr.npy", np.zeros(3)), SimResult.from_npz(d / "arr.npy")),
         None),
        ("from_npz(no meta)", lambda d: (np.savez(d / "nometa.npz", x=np.zeros(3)),
                                         SimResult.from_npz(d / "nometa.npz")), None),
    ]
    return [Case(f"api:{name}", "api", call=fn, exc=exc) for name, fn, exc in calls]


def tally(results: list[tuple[Case, str, str]]) -> str:
    """The counts tried / clear / traceback / silent / unclear, overall and per group."""
    groups = sorted({c.group for c, _, _ in results})
    verdicts = ("clear", "traceback", "silent", "unclear", "data loss")
    lines = [f"bad-input suite: {len(results)} tried, "
             + ", ".join(f"{sum(v == w for _, v, _ in results)} {w}" for w in verdicts)]
    for g in groups:
        rows = [v for c, v, _ in results if c.group == g]
        lines.append(f"  {g:7s} {len(rows):4d} tried: "
                     + ", ".join(f"{rows.count(w)} {w}" for w in verdicts))
    for c, v, seen in results:
        if v != "clear":
            lines.append(f"  {v}: {c.id}: {seen[:200]}")
    return "\n".join(lines)


def run_all(folder: Path) -> list[tuple[Case, str, str]]:
    """Run every case, each in its own sub-folder of ``folder``."""
    results = []
    for i, case in enumerate(cases()):
        sub = folder / f"case{i:03d}"
        sub.mkdir(parents=True, exist_ok=True)
        pre = case.tags.get("pre")
        if pre is not None:
            _materialise(pre, sub)
        verdict, seen = run_case(case, sub)
        results.append((case, verdict, seen))
    return results


if __name__ == "__main__":  # pragma: no cover
    import os
    import tempfile
    import time

    os.environ.setdefault("MPLBACKEND", "Agg")
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        res = run_all(Path(tmp))
    print(tally(res))
    print(f"({time.perf_counter() - start:.1f} s)")
    sys.exit(0 if all(v == "clear" for _, v, _ in res) else 1)
