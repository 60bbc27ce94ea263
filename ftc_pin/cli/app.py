"""The ``ftc-pin`` command line: the parser, the global options and the exit codes.

Every ftc_pin error becomes one line on stderr (no traceback) and the exit
code of its kind (:data:`EXIT_CODES_HELP`): bad input and a failed run and a
missing dependency are told apart by the code alone.
"""

from __future__ import annotations

import argparse
import logging
import sys
import textwrap

import numpy as np

from ftc_pin.exceptions import (
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    EXIT_RUN_FAILED,
    FtcPinError,
    InvalidParameter,
)

logger = logging.getLogger("ftc_pin")

DESCRIPTION = ("Finite-time fault-tolerant backstepping control (FTBCESO) of any URDF arm, "
               "on Pinocchio dynamics: simulate, reproduce the paper, run fault campaigns, "
               "tune gains, render poses.")

EXIT_CODES_HELP = """\
exit codes:
  0    success
  1    a run failed or did nothing: it diverged, its law failed, or it was degenerate
       (saturated most of the fault-free run, out of its joint range, or diagnosing faults
       never injected: one stderr line names the controller and cause), a campaign is
       incomplete or all its runs failed, tune found no gains that run, no Dask scheduler
       answers, a verification mismatched, or a file could not be written while running
  2    bad input or usage: an option, a number, a URDF, a scenario file, an output path,
       a file at an output path that ftc_pin did not write (refused with --force too)
  3    a missing dependency: a C++ compiler, a headless Chromium, an optional package
  130  interrupted (Ctrl-C)

-q/--quiet and -v/--verbose (-vv for debug output) may be given before or after the
sub-command. Every error is one line on stderr naming the cause and the fix."""


class Parser(argparse.ArgumentParser):
    """argparse, with a usage error printed as one line (and exit code 2)."""

    def error(self, message: str):  # noqa: D102 - argparse's hook
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} "
                                  f"(see '{self.prog} --help')\n")


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    import ftc_pin

    parts = [f"ftc-pin {ftc_pin.__version__}"]
    for dist in ("pin", "numba", "numpy"):
        try:
            parts.append(f"{dist} {version(dist)}")
        except PackageNotFoundError:
            parts.append(f"{dist} not installed")
    return parts[0] + " (" + ", ".join(parts[1:]) + f", python {sys.version.split()[0]})"


def cmd_dynamics(args) -> int:
    """``ftc-pin dynamics``: M(q), C(q, v), G(q) of an arm at one state."""
    from ftc_pin.cli.args import configuration, require_finite, robot_from_args
    from ftc_pin.model.units import units_of

    robot, _ = robot_from_args(args)
    q = configuration(robot, args.q) if args.q is not None else np.asarray(robot.home)
    v = np.asarray(args.v if args.v is not None else [0.0] * robot.nv, dtype=float)
    if v.shape != (robot.nv,):
        raise InvalidParameter(f"--v needs {robot.nv} numbers for {robot.name} "
                               f"(nv = {robot.nv}), got {v.size}.")
    require_finite("--v", v, tuple(robot.joint_names))
    np.set_printoptions(precision=6, suppress=True, linewidth=120)
    print(f"robot: {robot.name}  nq={robot.nq} nv={robot.nv}  end-effector: {robot.end_effector}")
    print("joints:", ", ".join(robot.joint_names))
    prismatic = [n for n, u in zip(robot.joint_names, units_of(robot)) if u.kind == "prismatic"]
    if prismatic:   # the labels below are those of the revolute joints
        print("prismatic joints (q in m, v in m/s, G in N; M in kg or kg m with another joint):",
              ", ".join(prismatic))
    print("q =", q)
    print("v =", v)
    print("M(q) [kg m^2] =\n", robot.mass_matrix(q))
    print("C(q, v) =\n", robot.coriolis_matrix(q, v))
    print("G(q) [N m] =", robot.gravity(q))
    return 0


def cmd_verify(args) -> int:
    """``ftc-pin verify``: Appendix A's closed form against Pinocchio on random states."""
    from ftc_pin.model.verification import compare_two_link

    errors = compare_two_link(args.states, args.seed)
    print(f"Appendix A closed form vs Pinocchio on two_link_point_mass.urdf ({args.states} random "
          f"states, seed {args.seed})")
    print(f"{'term':<6}{'max |error|':>14}")
    for key, value in errors.items():
        print(f"{key:<6}{value:>14.3e}")
    worst = max(errors.values())
    ok = bool(np.isfinite(worst) and worst < 1e-12)
    print("OK" if ok else "MISMATCH", f"(tolerance 1e-12, worst {worst:.3e})")
    return 0 if ok else EXIT_RUN_FAILED


def build_parser() -> argparse.ArgumentParser:
    """The ``ftc-pin`` parser with every sub-command."""
    from ftc_pin.cli.args import add_common_options, add_robot_arguments, positive_int, seed_int

    formatter = argparse.RawDescriptionHelpFormatter
    # allow_abbrev=False: a sub-command's --v must not be taken for the top level's --version
    parser = Parser(prog="ftc-pin", description=textwrap.fill(DESCRIPTION, 88), epilog=EXIT_CODES_HELP,
                    formatter_class=formatter, allow_abbrev=False)
    parser.add_argument("--version", action="version", version=_version(),
                        help="print the versions of ftc-pin, Pinocchio, numba, numpy and exit")
    add_common_options(parser, top=True)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND",
                                parser_class=Parser)

    p = sub.add_parser("dynamics", help="print M, C, G of an arm at a state")
    add_robot_arguments(p)
    p.add_argument("--q", nargs="+", type=float, metavar="X",
                   help="configuration, nq numbers (a continuous joint takes cos θ, sin θ; "
                        "default: home)")
    p.add_argument("--v", nargs="+", type=float, metavar="X",
                   help="velocity, nv numbers [rad/s] (default 0)")
    p.set_defaults(func=cmd_dynamics)

    p = sub.add_parser("verify", help="closed form vs Pinocchio error table for the paper's arm",
                       description="Compare Appendix A's closed-form M, C, G and J of the "
                                   "paper's 2-link arm with Pinocchio's on random states; "
                                   "exit 1 on a mismatch above 1e-12.")
    p.add_argument("--states", type=positive_int, default=1000, metavar="N",
                   help="number of random states compared (>= 1, default 1000)")
    p.add_argument("--seed", type=seed_int, default=0, metavar="S",
                   help="random seed of the states (0 .. 2^32-1, default 0)")
    p.set_defaults(func=cmd_verify)

    for register in _extra_commands():
        register(sub)
    # What every sub-command shares, added once here: -q/-v after the sub-command, the
    # exit codes, a description (its help line unless it has its own).
    _share_common_options(sub, formatter)
    return parser


def _share_common_options(sub, formatter) -> None:
    """-q/-v, the exit codes and a description on every sub-command, nested ones too."""
    from ftc_pin.cli.args import add_common_options

    helps = {a.dest: a.help for a in sub._choices_actions}
    for name, p in sub.choices.items():
        add_common_options(p)
        p.epilog = EXIT_CODES_HELP
        p.formatter_class = formatter
        p.description = textwrap.fill(p.description or helps.get(name) or "", 88)
        for action in p._actions:       # e.g. ``study pareto`` / ``study ordering``
            if isinstance(action, argparse._SubParsersAction):
                _share_common_options(action, formatter)


def _extra_commands():
    """The other sub-commands, one module of this package each."""
    from ftc_pin.cli import (
        bench,
        campaign,
        controllers,
        kernel,
        publish,
        report,
        reproduce,
        simulate,
        snapshot,
        study,
        survey,
        tune,
    )

    return [reproduce.register, simulate.register, snapshot.register, bench.register,
            campaign.register, tune.register, kernel.register, controllers.register,
            survey.register, study.register,
            publish.register, report.register]


def _one_line(exc: BaseException) -> str:
    return " ".join(line.strip() for line in str(exc).splitlines() if line.strip())


def main(argv=None) -> int:
    """Run ``ftc-pin`` with ``argv`` (default ``sys.argv[1:]``); returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:   # --help, --version, or a usage error (already printed)
        return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_BAD_INPUT
    verbosity = args.verbose + args.sub_verbose - args.quiet - args.sub_quiet
    args.quiet = args.quiet + args.sub_quiet > 0
    level = (logging.DEBUG if verbosity >= 2 else logging.INFO if verbosity == 1
             else logging.WARNING if verbosity == 0 else logging.ERROR)
    logging.basicConfig(format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger().setLevel(level)   # also when main() runs again in one process
    from ftc_pin.provenance import remember_start

    remember_start()                      # the commit this command's records will name
    try:
        return int(args.func(args) or 0)
    except FtcPinError as exc:
        print(f"ftc-pin: error: {_one_line(exc)}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("ftc-pin: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # output piped into `head` and closed: not an error
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:   # a write failing mid-run (disk full...): paths were checked first
        where = f" '{exc.filename}'" if exc.filename else ""
        print(f"ftc-pin: error: cannot write{where}: {exc.strerror or exc}; free space or "
              "permissions, then run again.", file=sys.stderr)
        return EXIT_RUN_FAILED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
