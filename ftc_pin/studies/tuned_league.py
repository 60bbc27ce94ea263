"""Tuned against tuned: every controller tuned alike, compared on held-out samples (issue 24).

A controller that wins a comparison because it alone was tuned for the test proves nothing.
:func:`tune_against_tuned` gives every controller the same chance and grades it on scenarios
none of them saw:

1. **The same tuning set**: ``tune_samples`` sampled fault scenarios of a campaign with seed
   A (:class:`~ftc_pin.campaign.campaign.Campaign`: faults, payloads, forces, initial errors).
2. **The same optimiser and budget**: :func:`~ftc_pin.studies.tune.tune_on_samples` — SciPy's
   differential evolution with the same population, the same optimiser seed and the same
   number of candidate evaluations ``budget`` for every controller, each candidate run on every
   tuning sample and scored by the same objective (the mean over the set of the run objective
   of :mod:`ftc_pin.studies.tune`: ISE inside the funnel, funnel exits behind, divergence last).
3. **Each controller's own declared space** (:mod:`ftc_pin.control.tuning_space`), starting at
   its default setting (x = 0), *without* the variables that move the funnel: the funnel is the
   output constraint every controller is measured against, so no controller may relax it.
4. **Held-out samples**: ``holdout_samples`` scenarios of the same sampler with seed B ≠ A, run
   by every tuned controller and, for reference, by every untuned one (the arm's default
   GainSet and the baselines' default rule), reported by the league table of
   :mod:`ftc_pin.campaign.league` (paired win rate against tuned FTBCESO). A diverged run is a
   row saying so, counted in the table.

The untuned rows are named ``<name> (untuned)``.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

from ftc_pin._outputs import write_text
from ftc_pin._validation import number
from ftc_pin.campaign.campaign import Campaign
from ftc_pin.campaign.executors import run_chunk
from ftc_pin.campaign.league import league, write_league
from ftc_pin.campaign.table import format_value
from ftc_pin.control.gains import GainSet
from ftc_pin.control.registry import controller_entry
from ftc_pin.exceptions import InvalidParameter
from ftc_pin.provenance import PROVENANCE_FILE, write_provenance
from ftc_pin.studies.tune import (
    MIN_POPULATION,
    SampleTuneResult,
    default_space,
    tune_on_samples,
    write_gains_toml,
)

logger = logging.getLogger(__name__)

#: the suffix of the untuned rows' names
UNTUNED = " (untuned)"


def comparison_space(controller: str, base: GainSet) -> tuple:
    """``controller``'s declared variables without those that move the funnel (module docstring)."""
    return tuple(v for v in default_space(controller, base) if not v.funnel)


@dataclass(frozen=True)
class TunedLeagueSettings:
    """What a tuned-against-tuned comparison is (validated).

    Attributes:
        controllers: the registered controllers tuned and compared (distinct).
        budget: candidate evaluations per controller (each on every tuning sample).
        population: candidates per generation (≥ 5; budget ≥ 2 × population).
        tune_samples: samples of the tuning set; tune_seed: its campaign seed (A).
        holdout_samples: samples of the held-out set; holdout_seed: its seed (B ≠ A).
        optimiser_seed: the differential evolution's seed (the same for every controller).
    """

    controllers: tuple[str, ...]
    budget: int = 48
    population: int = 8
    tune_samples: int = 6
    tune_seed: int = 1
    holdout_samples: int = 50
    holdout_seed: int = 2
    optimiser_seed: int = 0

    def __post_init__(self):
        names = tuple(controller_entry(c).name for c in self.controllers)
        if not names or len(set(names)) != len(names):
            raise InvalidParameter(f"controllers must be distinct registered names, got "
                                   f"{self.controllers!r}.")
        object.__setattr__(self, "controllers", names)
        pop = number("population", self.population, low=MIN_POPULATION, integer=True)
        object.__setattr__(self, "population", pop)
        object.__setattr__(self, "budget", number("budget", self.budget, low=2 * pop,
                                                  integer=True))
        for name in ("tune_samples", "holdout_samples"):
            object.__setattr__(self, name, number(name, getattr(self, name), low=1,
                                                  integer=True))
        for name in ("tune_seed", "holdout_seed", "optimiser_seed"):
            object.__setattr__(self, name, number(name, getattr(self, name), low=0,
                                                  integer=True))
        if self.tune_seed == self.holdout_seed:
            raise InvalidParameter(f"the held-out seed must differ from the tuning seed (both "
                                   f"{self.tune_seed}): the comparison is on samples no "
                                   "controller was tuned on.")

    @property
    def evaluations(self) -> int:
        """Candidates each controller evaluates: population × ⌊budget / population⌋."""
        return self.population * (self.budget // self.population)

    @property
    def reference(self) -> str:
        """The league's reference: tuned FTBCESO when compared, else the first controller."""
        return "ftbceso" if "ftbceso" in self.controllers else self.controllers[0]


@dataclass
class TunedLeague:
    """The outcome of :func:`tune_against_tuned`.

    Attributes:
        settings: the :class:`TunedLeagueSettings`.
        tuned: {controller: its :class:`~ftc_pin.studies.tune.SampleTuneResult`}.
        rows: the held-out campaign rows, tuned (named as the controller) and untuned
            (``<name> (untuned)``), every one on the same samples.
        names: the league's row order (each tuned controller, then its untuned row).
        table: :func:`~ftc_pin.campaign.league.league` of the rows (reference: tuned FTBCESO).
        duration: the runs' duration [s].
        wall_time: seconds (tuning and held-out runs).
    """

    settings: TunedLeagueSettings
    tuned: dict
    rows: list
    names: list
    table: dict
    duration: float
    wall_time: float = 0.0
    columns: list = field(default_factory=list)


def _run_campaigns(campaigns: Sequence[Campaign], executor, workers: int) -> list[list[dict]]:
    """Every campaign's rows (all its samples), in order; spread over ``executor`` if given."""
    if executor is None:
        return [run_chunk(c, range(c.runs)) for c in campaigns]
    tasks = []
    for k, c in enumerate(campaigns):
        per = max(1, -(-c.runs // (2 * workers)))
        tasks += [(k, list(range(i, min(i + per, c.runs)))) for i in range(0, c.runs, per)]
    out: list[list[dict]] = [[] for _ in campaigns]
    parts = executor.map(run_chunk, [campaigns[k] for k, _ in tasks], [ids for _, ids in tasks])
    for (k, _), rows in zip(tasks, parts):
        out[k].extend(rows)
    return out


def tune_against_tuned(source, scenario, base: GainSet, settings: TunedLeagueSettings, *,
                       campaign_spec=None, workers: int = 1,
                       progress: Callable[[str, int, float], None] | None = None) -> TunedLeague:
    """Tune every controller of ``settings`` alike and compare them on held-out samples.

    Args:
        source: the arm (:class:`~ftc_pin.campaign.source.RobotSource`).
        scenario: the base scenario of both sample sets (duration, dt, reference, friction).
        base: the arm's default GainSet (every controller's start; the untuned rows).
        settings: budget, population, sample counts and seeds.
        campaign_spec: the sampler (:class:`~ftc_pin.campaign.spec.CampaignSpec`; default the
            campaigns' default).
        workers: processes sharing each generation and the held-out runs.
        progress: called with (controller, generation, best J).

    Returns:
        :class:`TunedLeague`.

    Raises:
        RunFailed: a controller found no gains that run on the tuning set.
    """
    workers = number("workers", workers, low=1, integer=True)
    start = time.perf_counter()
    names = settings.controllers

    def campaign(seed: int, runs: int, gains: GainSet, controllers) -> Campaign:
        return Campaign.create(source, scenario=scenario, gains=gains, spec=campaign_spec,
                               controllers=tuple(controllers), runs=runs, seed=seed)

    tuning_set = campaign(settings.tune_seed, settings.tune_samples, base, names)
    executor = None
    if workers > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        executor = ProcessPoolExecutor(max_workers=workers,
                                       mp_context=multiprocessing.get_context("spawn"))
    try:
        tuned: dict[str, SampleTuneResult] = {}
        for c in names:
            def report(gen, best, c=c):
                if progress is not None:
                    progress(c, gen, best)
            tuned[c] = tune_on_samples(tuning_set, base, controller=c,
                                       budget=settings.budget, population=settings.population,
                                       seed=settings.optimiser_seed,
                                       space=comparison_space(c, base), executor=executor,
                                       workers=workers, progress=report)
            logger.info("tuned %s: J %.6g (start %.6g) after %d candidates", c,
                        tuned[c].objective, tuned[c].base_objective, tuned[c].evaluations)
        held = [campaign(settings.holdout_seed, settings.holdout_samples, base, names)]
        held += [campaign(settings.holdout_seed, settings.holdout_samples, tuned[c].gains, (c,))
                 for c in names]
        results = _run_campaigns(held, executor, workers)
    finally:
        if executor is not None:
            executor.shutdown()
    rows = [dict(r, controller=r["controller"] + UNTUNED) for r in results[0]]
    for part in results[1:]:
        rows.extend(part)
    order = [n for c in names for n in (c, c + UNTUNED)]
    table = league(rows, order, reference=settings.reference, duration=scenario.duration)
    return TunedLeague(settings=settings, tuned=tuned, rows=rows, names=order, table=table,
                       duration=float(scenario.duration), wall_time=time.perf_counter() - start,
                       columns=held[0].columns())


def output_names(controllers: Sequence[str]) -> tuple[str, ...]:
    """The files :func:`write_tuned_league` writes into its folder (declared before any run)."""
    return (("tuning.json", "holdout.csv", "league.json", "league.md", "league.png",
             PROVENANCE_FILE) + tuple(f"tuned/{c}.toml" for c in controllers))


def write_tuned_league(result: TunedLeague, out_dir, *, command: str, arm: str) -> list[Path]:
    """Write the comparison into ``out_dir``; the paths written (provenance.json last).

    ``tuned/<name>.toml``: each tuned GainSet as a ``--scenario`` file (``[gains]``, and a
    baseline's ``[gains.rules.<name>]``); ``tuning.json``: the settings and every controller's
    tuning summary (objective on the tuning set, candidates evaluated, history, best x);
    ``holdout.csv``: the held-out rows; ``league.md|json|png``: the league table; and a
    provenance record for all of them.
    """
    st = result.settings
    out = Path(out_dir)
    written: list[Path] = []
    for c, r in result.tuned.items():
        comment = (f"ftc-pin tune: {c} on {arm}, tuned on {st.tune_samples} samples of seed "
                   f"{st.tune_seed}, {r.evaluations} candidates (population {r.population}, "
                   f"optimiser seed {r.seed})\nJ on the tuning set = {r.objective!r}; the start: "
                   f"{r.base_objective!r}. Load with --scenario tuned/{c}.toml")
        written.append(write_gains_toml(r.gains, out / "tuned" / f"{c}.toml", comment))
    summary = {"command": command, "arm": arm, "settings": dataclasses.asdict(st),
               "evaluations_per_controller": st.evaluations,
               "tuned": {c: r.summary() for c, r in result.tuned.items()},
               "wall_time_s": result.wall_time}
    written.append(write_text(out / "tuning.json", json.dumps(summary, indent=1, default=str)
                              + "\n"))
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(result.columns)
    for row in result.rows:
        writer.writerow([format_value(row.get(k)) for k in result.columns])
    written.append(write_text(out / "holdout.csv", buf.getvalue()))
    title = (f"tuned vs tuned on {arm}: {st.holdout_samples} held-out samples (seed "
             f"{st.holdout_seed}); tuned on {st.tune_samples} (seed {st.tune_seed}), "
             f"{st.evaluations} candidates each")
    write_league(result.rows, result.names, out, title=title, command=command,
                 reference=st.reference, duration=result.duration)
    written += [out / "league.json", out / "league.md", out / "league.png"]
    write_provenance(out, written, command=command,
                     settings={"law": "default (Recovery(): every recovery mechanism on)",
                               "arm": arm, **dataclasses.asdict(st)})
    return written + [out / PROVENANCE_FILE]


__all__ = ["UNTUNED", "TunedLeague", "TunedLeagueSettings", "comparison_space", "output_names",
           "tune_against_tuned", "write_tuned_league"]
