"""The arguments the sub-commands share, and the checks every one of them runs before any work.

Numbers are range-checked by argparse ``type=`` functions built on the library's
validators (:mod:`ftc_pin._validation`), so a bad number is a usage error (exit 2,
one line) before anything is loaded; output paths, optional dependencies and
the memory a run needs are checked before the first simulation starts.
"""

from __future__ import annotations

import argparse
import importlib.util
import logging
import os
from typing import Any, Sequence

import numpy as np

from ftc_pin._validation import check_memory, names, number
from ftc_pin.exceptions import FtcPinError, InvalidParameter, MissingDependency
from ftc_pin.model.loading import load_robot

logger = logging.getLogger("ftc_pin")

#: Largest seed numpy's generators take.
MAX_SEED = 2 ** 32 - 1


def max_workers() -> int:
    """The most local worker processes accepted: 4 per CPU of this machine."""
    return 4 * (os.cpu_count() or 1)


def _argtype(label: str, **checks):
    """An argparse ``type=`` that parses a number and checks it with :func:`number`."""
    integer = checks.get("integer", False)

    def parse(text: str):
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected {'a whole number' if integer else 'a number'}, got {text!r}") from None
        try:
            return number("value", value, **checks)
        except FtcPinError as exc:
            raise argparse.ArgumentTypeError(str(exc).replace("value must", "must", 1)
                                             .rstrip(".")) from None

    parse.__name__ = label   # argparse names the type in its messages
    return parse


positive_float = _argtype("positive number", low=0.0, low_open=True)
nonnegative_float = _argtype("number >= 0", low=0.0)
finite_float = _argtype("finite number")
positive_int = _argtype("whole number >= 1", low=1, integer=True)
nonnegative_int = _argtype("whole number >= 0", low=0, integer=True)
seed_int = _argtype("seed", low=0, high=MAX_SEED, integer=True)
above_one_float = _argtype("number > 1", low=1.0, low_open=True)


def bounded_int(label: str, low: int, high: int):
    """An argparse ``type=`` for a whole number in [low, high] (the limit is in the message)."""
    return _argtype(label, low=low, high=high, integer=True)


def controller_list(text: str) -> tuple[str, ...]:
    """--controller NAMES: 'all' or controllers separated by commas (names, FILE.py:NAME, pkg.mod:NAME)."""
    from ftc_pin.control.registry import parse_controllers

    try:
        return parse_controllers(text)
    except FtcPinError as exc:
        raise argparse.ArgumentTypeError(str(exc).rstrip(".")) from None


controller_list.__name__ = "controller names"


def controller_one(text: str) -> str:
    """--controller NAME: a registered name, path/to/file.py:NAME or package.module:NAME."""
    from ftc_pin.control.registry import parse_controller

    try:
        return parse_controller(text)
    except FtcPinError as exc:
        raise argparse.ArgumentTypeError(str(exc).rstrip(".")) from None


controller_one.__name__ = "controller"


def workers_int(text: str) -> int:
    """--workers K: 1 ≤ K ≤ 4 × the CPUs of this machine."""
    return _argtype("workers", low=1, high=max_workers(), integer=True)(text)


def add_common_options(parser, *, top: bool = False) -> None:
    """-v/-vv and -q, accepted before and after the sub-command (counted together)."""
    prefix = "" if top else "sub_"
    taken = set(parser._option_string_actions)   # a sub-command may define its own
    if not taken & {"-v", "--verbose"}:
        parser.add_argument("-v", "--verbose", action="count", default=0, dest=prefix + "verbose",
                            help="more log output: -v for INFO, -vv for DEBUG")
    if not taken & {"-q", "--quiet"}:
        parser.add_argument("-q", "--quiet", action="count", default=0, dest=prefix + "quiet",
                            help="no progress display, errors only")
    parser.set_defaults(**{prefix + "verbose": 0, prefix + "quiet": 0})


def add_fractional(parser) -> None:
    """--fractional explicit|implicit: how FTBCESO's K21 e2^β term is discretised."""
    parser.add_argument("--fractional", choices=["explicit", "implicit"], default=None,
                        help="FTBCESO's K21 e2^beta term of (45) as printed (explicit: it "
                             "chatters at the control rate) or as one implicit step (no "
                             "chattering; docs/recovery.md §8); default explicit, implicit "
                             "with --accommodate")


def fractional_choice(args) -> bool | None:
    """Recovery.implicit_fractional from --fractional (None: the mechanisms' own choice)."""
    return None if args.fractional is None else args.fractional == "implicit"


def add_force(parser, what: str = "outputs") -> None:
    """--force: replace what an earlier run wrote at --out."""
    parser.add_argument("--force", action="store_true",
                        help=f"replace the {what} this command wrote at --out before (files "
                             "ftc_pin did not write there are never replaced)")


def add_robot_arguments(parser) -> None:
    """--urdf | --robot, --lock, --ee: how every sub-command names its arm."""
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--urdf", metavar="PATH", help="URDF file of a fixed-base arm")
    group.add_argument("--robot", metavar="NAME", help="example-robot-data name (ur5, panda, ...)")
    add_lock_and_ee(parser)


def add_lock_and_ee(parser, note: str = "") -> None:
    """--lock and --ee, as every sub-command that loads an arm takes them (``note``: appended)."""
    parser.add_argument("--lock", nargs="*", metavar="JOINT", default=None,
                        help="joints held at home, replacing the default rules (gripper, mimic "
                             "and massless joints, found by structure); '--lock none' keeps all"
                             + note)
    parser.add_argument("--ee", metavar="FRAME",
                        help="end-effector frame: the chain from the base to it is controlled, every "
                             "other joint locked (default: the distal frame of the one chain)"
                             + note)


#: the MuJoCo plant's options of :func:`add_plant_arguments`: (dest, flag, default)
MUJOCO_OPTIONS = (("mujoco_integrator", "--mujoco-integrator", "implicitfast"),
                  ("armature", "--armature", 0.0), ("joint_damping", "--joint-damping", 0.0),
                  ("enforce_ranges", "--enforce-ranges", False))


def add_plant_arguments(parser) -> None:
    """--plant and the MuJoCo plant's options: which physics engine simulates the arm.

    The MuJoCo options default to None (not given), so that :func:`check_plant_arguments`
    can refuse them without ``--plant mujoco``; :func:`mujoco_options_from_args` fills in
    the defaults of :data:`MUJOCO_OPTIONS`.
    """
    parser.add_argument("--plant", choices=("pinocchio", "mujoco"), default="pinocchio",
                        help="the simulated plant: Pinocchio's ABA on the URDF (default; the "
                             "controller's own model) or MuJoCo compiled from the same URDF "
                             "(survey: FTBCESO on MuJoCo too, beside Pinocchio)")
    parser.add_argument("--mujoco-integrator", default=None,
                        choices=("implicitfast", "rk4", "euler", "scenario"),
                        help="MuJoCo plant: its own integrator (default implicitfast; rk4 the "
                             "reference) or 'scenario' (its accelerations in the scenario's "
                             "Runge-Kutta scheme, as the Pinocchio plant); with --plant mujoco")
    parser.add_argument("--armature", type=nonnegative_float, default=None, metavar="KGM2",
                        help="MuJoCo plant: rotor inertia on every joint [kg m^2] the controller "
                             "does not know (default 0); with --plant mujoco")
    parser.add_argument("--joint-damping", type=nonnegative_float, default=None, metavar="NMS",
                        help="MuJoCo plant: viscous joint damping [N m s/rad] (default 0); with "
                             "--plant mujoco")
    parser.add_argument("--enforce-ranges", action="store_const", const=True, default=None,
                        help="MuJoCo plant: enforce the URDF's joint ranges; with --plant mujoco")


def check_plant_arguments(args) -> None:
    """Refuse the MuJoCo plant's options without ``--plant mujoco`` (they would be ignored).

    Raises:
        UsageError: an option of :data:`MUJOCO_OPTIONS` given with the Pinocchio plant.
    """
    from ftc_pin.exceptions import UsageError

    if getattr(args, "plant", "pinocchio") == "mujoco":
        return
    given = [flag for dest, flag, _ in MUJOCO_OPTIONS if getattr(args, dest, None) is not None]
    if given:
        raise UsageError(f"{', '.join(given)} {'sets' if len(given) == 1 else 'set'} the MuJoCo "
                         "plant, which runs only with --plant mujoco: add --plant mujoco, or drop "
                         f"{'it' if len(given) == 1 else 'them'}.")


def plant_from_args(args, robot, payload: float | None = None):
    """The plant of :func:`add_plant_arguments` for ``robot``.

    None: the controller's own model or, with a payload, the payload plant the caller builds.
    """
    options = mujoco_options_from_args(args)
    if options is None:
        return None
    from ftc_pin.plant.mujoco_plant import MujocoPlant

    return MujocoPlant.from_robot(robot, options, payload=payload or None)


def mujoco_options_from_args(args):
    """The MuJoCo plant's options of :func:`add_plant_arguments`, or None for Pinocchio's plant.

    Raises:
        UsageError: a MuJoCo option without ``--plant mujoco`` (:func:`check_plant_arguments`).
    """
    check_plant_arguments(args)
    if getattr(args, "plant", "pinocchio") != "mujoco":
        return None
    from ftc_pin.plant.mujoco_plant import MujocoOptions

    value = {dest: (default if getattr(args, dest, None) is None else getattr(args, dest))
             for dest, _, default in MUJOCO_OPTIONS}
    return MujocoOptions(integrator=value["mujoco_integrator"], armature=value["armature"],
                         damping=value["joint_damping"], enforce_ranges=value["enforce_ranges"])


def robot_from_args(args, *, load_visuals: bool = False):
    """(RobotModel, joints locked by default) from the arguments of :func:`add_robot_arguments`."""
    if args.urdf is not None and not args.urdf.strip():
        raise InvalidParameter("--urdf is empty; give the path of a URDF file.")
    lock = None if args.lock is None else list(names("--lock", args.lock))
    return load_robot(args.urdf, args.robot, lock=lock, ee=args.ee,
                      load_visuals=load_visuals, effort_limit=getattr(args, "effort_limit", None))


def require_finite(option: str, values, labels: Sequence[str] = ()) -> None:
    """Refuse ``values`` (numbers of one option) unless each is finite, naming the first that is not.

    Args:
        option: the option, for the message ("--v").
        values: the numbers given (already the right count).
        labels: what each value is (joint names), shown beside its position when given.

    Raises:
        InvalidParameter: "--v: value 2 of 2 (joint2) is inf; ..." for the first non-finite one.
    """
    arr = np.asarray(values, dtype=float).reshape(-1)
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        i = int(bad[0])
        what = f" ({labels[i]})" if len(labels) == arr.size else ""
        more = f" (and {bad.size - 1} more)" if bad.size > 1 else ""
        raise InvalidParameter(f"{option}: value {i + 1} of {arr.size}{what} is {arr[i]}{more}; "
                               "every value must be a finite number.")


def configuration(robot, values, option: str = "--q") -> np.ndarray:
    """A configuration from the command line: nq numbers, continuous joints as (cos θ, sin θ).

    Raises:
        InvalidParameter: the wrong count, or a continuous joint's pair that is
            not a unit vector (the message gives the pair for the angle meant).
    """
    q = np.asarray(values, dtype=float)
    if q.shape != (robot.nq,):
        raise InvalidParameter(f"{option} needs {robot.nq} numbers for {robot.name} "
                               f"(nq = {robot.nq}), got {q.size}.")
    require_finite(option, q)
    model: Any = getattr(robot, "model", None)
    for joint in (model.joints[1:] if model is not None else ()):
        if joint.nq == 2 and joint.nv == 1:   # continuous (unbounded revolute): (cos θ, sin θ)
            c, s = q[joint.idx_q], q[joint.idx_q + 1]
            norm = float(np.hypot(c, s))
            if abs(norm - 1.0) > 1e-6:
                theta = float(np.arctan2(s, c)) if norm > 0 else 0.0
                raise InvalidParameter(
                    f"{option}: joint '{model.names[joint.id]}' is continuous, so its two "
                    f"entries are (cos θ, sin θ) and must have norm 1; got ({c:g}, {s:g}), "
                    f"norm {norm:.6g}. For θ = {theta:.4g} rad give "
                    f"{np.cos(theta):.9f} {np.sin(theta):.9f}.")
    return q


def check_run_memory(scenario, robot, runs_held: int = 1) -> None:
    """Refuse up front a run whose results would not fit in memory (estimate in the message)."""
    need = scenario.memory_estimate(robot.nq, robot.nv) * max(1, runs_held)
    check_memory(f"{runs_held} run(s) of {scenario.n_steps:.3g} steps ({scenario.duration:g} s "
                 f"at dt = {scenario.dt:g} s) of a {robot.nv}-joint arm", need,
                 "Use a larger --dt or a shorter --duration.")


def note_unreached(scenario) -> None:
    """Say (a warning) which stages, faults or forces start at or after the end of the run."""
    missed = scenario.unreached()
    if missed:
        listed = ", ".join(f"{what} at {t:g} s" for t, what in missed)
        logger.warning("the run ends at %g s, before %s: %s never happen in this run "
                       "(use a longer --duration to include them).", scenario.duration, listed,
                       "it does" if len(missed) == 1 else "they")


def require_module(module: str, option: str, extra: str) -> None:
    """Raise MissingDependency (exit 3) unless ``module`` can be imported."""
    if importlib.util.find_spec(module) is None:
        raise MissingDependency(f"{option} needs the Python package '{module}', which is not "
                                f"installed: pip install 'ftc-pin[{extra}]'.")


def require_browser(option: str) -> None:
    """Raise MissingDependency (exit 3) unless a headless browser can be found for rendering."""
    try:
        from ftc_pin.render.browser import find_browser
    except ImportError:   # the render layer changed its browser lookup: it reports itself
        return
    try:
        find_browser()
    except MissingDependency as exc:
        raise MissingDependency(f"{option} needs a headless Chromium: {exc}") from None


def add_reference_arguments(parser) -> None:
    """--reference FILE (a recorded trajectory), --reference-topic, --reference-ignore-extra."""
    parser.add_argument("--reference", metavar="FILE",
                        help="follow a recorded joint trajectory instead of the scenario's "
                             "reference: a .csv (t, then one column per joint name), an .npz "
                             "(t, q, names) or a ROS 2 bag folder (JointState or "
                             "JointTrajectory); joints matched by name; replaces a --scenario "
                             "file's [reference] (docs/design.md §10)")
    parser.add_argument("--reference-topic", metavar="TOPIC", default=None,
                        help="the bag topic to follow, when --reference's bag has several")
    parser.add_argument("--reference-ignore-extra", action="store_true",
                        help="drop --reference's recorded joints that the arm does not control "
                             "(else they are refused by name)")


def add_task_argument(parser) -> None:
    """--task sinusoid | pick-and-place (:mod:`ftc_pin.presets.tasks`)."""
    from ftc_pin.presets.tasks import TASKS

    parser.add_argument("--task", choices=TASKS, default=None,
                        help="what the arm does: 'sinusoid' (default: the paper's per-joint "
                             "sinusoids around home) or 'pick-and-place' (rest-to-rest "
                             "straight-line end-effector moves between poses above a table, "
                             "with pauses; end-effector error and settling in metrics.json; "
                             "not with --paper, --reference or a --scenario [reference])")


def checked_task(args) -> str:
    """The --task asked for ("sinusoid" by default), refused with the options it excludes.

    Called before any work: the reference must come from one place.

    Raises:
        UsageError: a task with --paper (the closed-form arm has no end-effector path), or
            --task with --reference or a --scenario file's [reference].
    """
    from ftc_pin.exceptions import UsageError

    task = getattr(args, "task", None)
    if task is None:
        return "sinusoid"
    if getattr(args, "reference", None) is not None:
        raise UsageError(f"--task {task} and --reference both give the reference; drop one.")
    scenario = getattr(args, "scenario", None)
    if scenario is not None:
        from ftc_pin.sim.scenario_file import read_scenario_file

        if "reference" in read_scenario_file(scenario):
            raise UsageError(f"--task {task} and {scenario}'s [reference] both give the "
                             "reference; drop --task or the file's [reference].")
    if task != "sinusoid" and getattr(args, "paper", False):
        raise UsageError(f"--task {task} needs an arm from --robot or --urdf; --paper is the "
                         "paper's own setting (its sinusoid).")
    return task


def note_task(scenario, robot, task: str) -> None:
    """Print the task's line (its cycles, sizes and CLIK residual) unless it is the sinusoid."""
    if task == "pick-and-place":
        from ftc_pin.presets.tasks import describe

        print(f"{robot.name}: {describe(scenario.reference, robot)}", flush=True)


def read_reference(args):
    """The --reference recording, read and its samples checked before any work (or None).

    Raises:
        UsageError: --reference-topic or --reference-ignore-extra without --reference.
        ReferenceFileError, InvalidReference: the file is missing, unreadable or ill-formed
            (one line naming the sample and joint).
    """
    from ftc_pin.control.recorded import RecordedReference
    from ftc_pin.exceptions import UsageError

    path = getattr(args, "reference", None)
    if path is None:
        extra = [flag for flag, on in (
            ("--reference-topic", getattr(args, "reference_topic", None) is not None),
            ("--reference-ignore-extra", getattr(args, "reference_ignore_extra", False))) if on]
        if extra:
            raise UsageError(f"{' and '.join(extra)} {'needs' if len(extra) == 1 else 'need'} "
                             "--reference FILE; add it, or drop "
                             f"{'it' if len(extra) == 1 else 'them'}.")
        return None
    return RecordedReference.from_file(path, topic=args.reference_topic,
                                       ignore_extra=args.reference_ignore_extra)


def with_reference(scenario, reference, robot):
    """``scenario`` following ``reference`` (None: unchanged), bound to ``robot`` and checked.

    The joints are matched by name, the values and limits checked (``check``) before any run;
    the initial tracking error is kept (:meth:`~ftc_pin.sim.scenario.Scenario.tracking`).

    Raises:
        InvalidReference: a missing or extra joint, degrees for radians; ReferenceBeyondLimits:
            a sample beyond the arm's limits (each named).
    """
    if reference is None:
        return scenario
    bound = reference.bound_to(robot)
    bound.check(robot)
    print(f"reference: {bound.source}, {len(bound.times)} samples over {bound.final_time:g} s "
          f"(joints matched by name: {', '.join(bound.joints or ())})", flush=True)
    return scenario.tracking(bound)
