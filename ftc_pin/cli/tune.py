"""``ftc-pin tune``: evolutionary gain search, one controller or every one alike (tuned vs tuned)."""

from __future__ import annotations

import json
import logging
import math

from ftc_pin._outputs import OutputFolder, write_text
from ftc_pin._validation import output_file
from ftc_pin.control.registry import controller_entry, controller_names, tuning_space
from ftc_pin.exceptions import UsageError
from ftc_pin.studies.tune import MIN_POPULATION, default_space, tune, write_gains_toml

logger = logging.getLogger("ftc_pin")

#: the single-controller mode's options (defaults when not given)
SINGLE_DEFAULTS = {"generations": 8, "popsize": 3}
#: the comparison mode's options (defaults when not given)
COMPARE_DEFAULTS = {"budget": 48, "population": 8, "tune_samples": 6, "tune_seed": 1,
                    "holdout_samples": 50, "holdout_seed": 2}


def _given(args, names) -> list[str]:
    return ["--" + n.replace("_", "-") for n in names if getattr(args, n) is not None]


def cmd_tune(args) -> int:
    """``ftc-pin tune``: options and output files checked before the first evaluation."""
    if args.controllers is not None:
        return _cmd_compare(args)
    wrong = _given(args, COMPARE_DEFAULTS)
    if wrong:
        raise UsageError(f"{', '.join(wrong)} belong to the comparison (--controllers NAMES); "
                         "with one --controller give --generations and --popsize.")
    for k, v in SINGLE_DEFAULTS.items():
        if getattr(args, k) is None:
            setattr(args, k, v)
    return _cmd_single(args)


def _cmd_single(args) -> int:
    """One controller on the arm's scenario (the gains file and its summary)."""
    from ftc_pin.cli.args import check_run_memory
    from ftc_pin.cli.campaign import arm_from_args

    controller = args.controller or "ftbceso"
    # the gains and their summary beside them: one declared pair, checked before any run
    toml_path = output_file("out/tuned_gains.toml" if args.out is None else args.out, "--out",
                            suffixes=(".toml",), force=True)
    json_path = output_file(toml_path.with_suffix(".json"), "the summary beside --out",
                            suffixes=(".json",), force=True)
    folder = OutputFolder(toml_path.parent, command="tune", names=(toml_path.name, json_path.name),
                          force=args.force)
    source, model, scenario, gains = arm_from_args(args)
    check_run_memory(scenario, model, runs_held=args.workers)
    space = default_space(controller, gains)
    print(f"tune {controller} on {model.name}: {scenario.duration:g} s scenario, "
          f"{len(space)} variables ({', '.join(v.name for v in space)}), population "
          f"{args.popsize * len(space)} × {args.generations + 1} generations, "
          f"{args.workers} process(es)", flush=True)
    print("objective: J = ISE [rad²] over the metrics window if the run stays in the funnel; "
          "funnel exit: J = B + samples outside (B bounds any in-funnel ISE); "
          "divergence: 10 B + 1e6", flush=True)

    def report(gen, best):
        if not args.quiet:
            print(f"  generation {gen:3d}: best J = {best:.6g}", flush=True)

    result = tune(source, scenario, gains, controller=controller,
                  generations=args.generations, popsize=args.popsize, seed=args.seed,
                  workers=args.workers, payload=args.payload, space=space, progress=report)
    base_ise = result.base_metrics.get("ise", math.inf)
    ise = result.metrics.get("ise", math.inf)
    comment = (f"ftc-pin tune: {result.controller} on {model.name}, {scenario.duration:g} s, "
               f"seed {args.seed}\nobjective J = {result.objective!r} (ISE {ise!r} rad²); "
               f"start gains: J = {result.base_objective!r} (ISE {base_ise!r} rad²)\n"
               f"{result.evaluations} runs in {result.wall_time:.1f} s. Load with "
               f"--scenario {toml_path.name}{_followed(args)}")
    with folder:
        path = write_gains_toml(result.gains, toml_path, comment)
        write_text(json_path, json.dumps(result.summary(), indent=2, default=str))
    print(f"start: J = {result.base_objective:.6g} (ISE {base_ise:.6g} rad²)")
    print(f"best:  J = {result.objective:.6g} (ISE {ise:.6g} rad²) after {result.evaluations} "
          f"runs in {result.wall_time:.1f} s")
    print(f"wrote {path} (and {json_path.name})")
    return 0


def _followed(args) -> str:
    """The options naming the reference the gains were tuned on, for the TOML's comment."""
    if getattr(args, "reference", None):
        return f" and the reference they were tuned on: --reference {args.reference}"
    if getattr(args, "task", None):
        return f" and the task they were tuned on: --task {args.task}"
    return ""


def _cmd_compare(args) -> int:
    """Every controller of --controllers tuned alike, then the held-out league (DIR)."""
    import sys

    from ftc_pin.campaign.league import league_markdown
    from ftc_pin.campaign.spec import CampaignSpec
    from ftc_pin.cli.args import check_run_memory
    from ftc_pin.cli.campaign import arm_from_args, file_faults, fixed_faults_note
    from ftc_pin.studies.tuned_league import (
        TunedLeagueSettings,
        output_names,
        tune_against_tuned,
        write_tuned_league,
    )

    wrong = _given(args, SINGLE_DEFAULTS) + (["--controller"] if args.controller else [])
    if args.payload:
        wrong.append("--payload")
    if wrong:
        raise UsageError(f"{', '.join(wrong)} belong to tuning one controller (--controller); "
                         "the comparison (--controllers) takes --budget, --population, "
                         "--tune-samples, --tune-seed, --holdout-samples, --holdout-seed (its "
                         "samples draw payloads themselves).")
    values = {k: (v if getattr(args, k) is None else getattr(args, k))
              for k, v in COMPARE_DEFAULTS.items()}
    names = tuple(dict.fromkeys(n for group in args.controllers for n in group))
    for n in names:                       # every one must declare a tuning space
        tuning_space(n)
    settings = TunedLeagueSettings(controllers=names, optimiser_seed=args.seed, **values)
    folder = OutputFolder("out/tuned" if args.out is None else args.out, command="tune",
                          names=output_names(settings.controllers), force=args.force)
    source, model, scenario, gains = arm_from_args(args)
    check_run_memory(scenario, model, runs_held=args.workers)
    per = settings.evaluations
    print(f"tune {', '.join(names)} on {model.name}: {per} candidates each (population "
          f"{settings.population}, optimiser seed {settings.optimiser_seed}), each candidate on "
          f"{settings.tune_samples} samples of seed {settings.tune_seed} "
          f"({per * settings.tune_samples} runs per controller); held out: "
          f"{settings.holdout_samples} samples of seed {settings.holdout_seed}, tuned and "
          f"untuned; {scenario.duration:g} s runs, {args.workers} process(es)", flush=True)
    if per != settings.budget:
        logger.warning("--budget %d is not a multiple of --population %d: every controller "
                       "evaluates %d candidates", settings.budget, settings.population, per)

    def report(c, gen, best):
        if not args.quiet:
            print(f"  {c}: generation {gen:3d}: best J = {best:.6g}", flush=True)

    fixed_faults_note(scenario, args)
    # the file's [[faults]] act in every tuning and held-out run besides the sampled fault
    spec = CampaignSpec(keep_base_faults=True) if file_faults(args) else None
    result = tune_against_tuned(source, scenario, gains, settings, campaign_spec=spec,
                                workers=args.workers, progress=report)
    command = "ftc-pin " + " ".join(sys.argv[1:]) if sys.argv[1:] else "ftc-pin tune"
    with folder:
        write_tuned_league(result, folder.path, command=command, arm=model.name)
    for c, r in result.tuned.items():
        print(f"{c}: J on the tuning set {r.base_objective:.6g} -> {r.objective:.6g} "
              f"({r.evaluations} candidates)")
    print(league_markdown(result.table, result.names, title=f"held out on {model.name}",
                          command=command))
    print(f"wrote {folder.path}/league.md, tuning.json, holdout.csv, tuned/*.toml "
          f"in {result.wall_time:.0f} s")
    return 0


def register(sub) -> None:
    """The ``ftc-pin tune`` sub-command."""
    from ftc_pin.cli.args import (
        add_force,
        bounded_int,
        controller_list,
        controller_one,
        max_workers,
        nonnegative_float,
        nonnegative_int,
        positive_int,
        seed_int,
        workers_int,
    )
    from ftc_pin.cli.campaign import add_arm_arguments

    p = sub.add_parser("tune", help="tune a controller's gains by differential evolution "
                                    "over the compiled simulator, or every controller alike "
                                    "and compare them on held-out samples (--controllers)")
    add_arm_arguments(p)
    p.add_argument("--controller", type=controller_one, default=None, metavar="NAME",
                   help="tune this controller on the arm's scenario (default ftbceso; a "
                        "registered name, path/to/file.py:NAME or package.module:NAME; tunable: "
                        + ", ".join(n for n in controller_names()
                                    if controller_entry(n).tuning_space is not None) + ")")
    p.add_argument("--controllers", nargs="+", type=controller_list, default=None,
                   metavar="NAMES",
                   help="tuned vs tuned: tune these ('all' or names) with the same optimiser, "
                        "budget and tuning samples, then compare them and their untuned "
                        "selves on held-out samples (a league table in --out DIR)")
    g = p.add_argument_group("one controller (--controller)")
    g.add_argument("--generations", type=nonnegative_int, default=None, metavar="G",
                   help="generations after the initial population (default 8)")
    g.add_argument("--popsize", type=positive_int, default=None, metavar="P",
                   help="population per variable (default 3)")
    g.add_argument("--payload", type=nonnegative_float, default=0.0, metavar="KG",
                   help="tune against a plant carrying this payload [kg] (default 0)")
    c = p.add_argument_group("tuned vs tuned (--controllers)")
    c.add_argument("--budget", type=bounded_int("budget", 2 * MIN_POPULATION, 10 ** 6),
                   default=None, metavar="N",
                   help="candidates each controller evaluates, each on every tuning sample "
                        f"(default {COMPARE_DEFAULTS['budget']}; at least 2 × --population)")
    c.add_argument("--population", type=bounded_int("population", MIN_POPULATION, 10 ** 4),
                   default=None, metavar="S",
                   help="candidates per generation, the same for every controller "
                        f"(default {COMPARE_DEFAULTS['population']})")
    c.add_argument("--tune-samples", type=bounded_int("tune-samples", 1, 10 ** 5), default=None,
                   metavar="K", help="sampled scenarios of the tuning set "
                                     f"(default {COMPARE_DEFAULTS['tune_samples']})")
    c.add_argument("--tune-seed", type=seed_int, default=None, metavar="A",
                   help=f"the tuning set's sampling seed (default {COMPARE_DEFAULTS['tune_seed']})")
    c.add_argument("--holdout-samples", type=bounded_int("holdout-samples", 1, 10 ** 6),
                   default=None, metavar="K",
                   help="held-out scenarios the league is measured on "
                        f"(default {COMPARE_DEFAULTS['holdout_samples']})")
    c.add_argument("--holdout-seed", type=seed_int, default=None, metavar="B",
                   help="the held-out set's sampling seed, ≠ --tune-seed "
                        f"(default {COMPARE_DEFAULTS['holdout_seed']})")
    p.add_argument("--seed", type=seed_int, default=0, metavar="S",
                   help="optimiser seed (0 .. 2^32-1, default 0; the same for every controller)")
    p.add_argument("--workers", type=workers_int, default=1, metavar="K",
                   help=f"processes sharing each generation (1 .. {max_workers()}, default 1)")
    p.add_argument("--out", default=None, metavar="FILE.toml | DIR",
                   help="--controller: the tuned gains (a --scenario file; the JSON summary "
                        "beside it as FILE.json; default out/tuned_gains.toml); --controllers: "
                        "the output folder (default out/tuned)")
    add_force(p, "gains file and summary (or the comparison's files)")
    p.set_defaults(func=cmd_tune)
