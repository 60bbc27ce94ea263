"""Gain tuning by an evolutionary optimiser over the compiled simulator.

:func:`tune` searches the gains of one registered controller on one
scenario with SciPy's differential evolution (an evolutionary optimiser, as
the paper's genetic algorithm), evaluating each generation's whole population
split across ``workers`` processes (one compiled
:func:`~ftc_pin.sim.simulator.simulate` per candidate).

:func:`tune_on_samples` searches one controller's gains on a *set* of sampled scenarios
(a campaign's samples) with the same optimiser, for a fixed budget of candidate evaluations;
:mod:`ftc_pin.studies.tuned_league` tunes every controller that way and compares them on
held-out samples (docs/baselines.md, "Tuned against tuned").

**Decision variables** (:func:`default_space`): each controller declares its own
(:mod:`ftc_pin.control.tuning_space`). A baseline's are log10 multipliers of its tuning rule's
constants, a decade either way (ωn, ζ, the observer ratio, the disturbance fraction, the
boundary layer), written to the GainSet as that controller's rule. The paper's three: log10
multipliers of the base gains' K10, K20 (every controller), K11, K21 (FTBCESO), the ESO bandwidth ω
(BCESO, FTBCESO) and the funnel's μ∞ and κf, in [−1, 1] (μ∞, κf: [−0.6, 0.6],
μ∞ < μ0 / 2), and β ∈ [0.2, 0.9] (FTBCESO). A per-joint gain keeps its shape
across joints (one multiplier scales it), so the inertia-normalised gains of
:func:`~ftc_pin.presets.arms.default_gains` stay normalised. μ0 and σ are fixed
(Remark 2: μ0 must contain e1(0)). The base gains are the search's first
candidate, and differential evolution never discards its best member, so the
result is never worse than the base.

**Objective** (minimised), with e1 in rad over the scenario's metrics window:

* J = ISE (56) for a run that stays inside the funnel (20) the whole time;
* J = B + (samples outside the funnel) for a run that leaves it, where
  B = Σ_k Σ_i max(σ1i, σ2i)² μ(t_k)² over the window bounds the ISE of any
  run that stays inside, so every funnel exit ranks behind every feasible run;
* J = 10 B + 10⁶ for a run that diverges or cannot start (a degenerate run, one that
  finished, is scored as it ran: its statuses count it apart).

Tuning FTBCESO retunes K10 and K20, which BC and BCESO inherit (Remark 7):
the result is one :class:`~ftc_pin.control.gains.GainSet`. It is written as a
TOML ``[gains]`` table (:func:`write_gains_toml`) that
:func:`~ftc_pin.sim.scenario_file.load_scenario_file` (``--scenario`` of
``ftc-pin simulate`` / ``campaign`` / ``tune``) loads back.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ftc_pin._outputs import write_text
from ftc_pin._validation import given, number
from ftc_pin.control.funnel import Funnel
from ftc_pin.control.gains import GainSet
from ftc_pin.control.registry import import_laws, law_modules, tuning_space
from ftc_pin.control.tuning_space import TunedGain, TuningVariable
from ftc_pin.exceptions import InvalidParameter, InvalidType, RunFailed
from ftc_pin.sim.outcome import FINISHED, run_outcome
from ftc_pin.sim.scenario import Scenario

logger = logging.getLogger(__name__)



def default_space(controller: str, base: GainSet) -> tuple[TuningVariable, ...]:
    """The decision variables ``controller`` declares around ``base`` (its registered space).

    The paper's three: the GainSet space of the module docstring; a baseline: multipliers of
    its tuning rule's constants (:mod:`ftc_pin.control.tuning_space`).

    Raises:
        InvalidParameter: unknown controller, or one that declares no tuning space.
    """
    return tuning_space(controller).variables(base)


def checked_space(space, controller: str, base: GainSet) -> tuple[TuningVariable, ...]:
    """``space`` as a tuple of TuningVariables, or the controller's own (None).

    Raises:
        InvalidParameter: an empty space (nothing to tune).
        InvalidType: an entry that is not a TuningVariable.
    """
    if space is None:
        return default_space(controller, base)
    if isinstance(space, (str, bytes, TuningVariable)) or not hasattr(space, "__iter__"):
        raise InvalidType(f"space must be a sequence of TuningVariable, got {given(space)}.")
    variables = tuple(space)
    if not variables:
        raise InvalidParameter(f"the tuning space is empty, so there is nothing to tune: give at "
                               f"least one TuningVariable, or space=None for {controller}'s own "
                               "(default_space(controller, base)).")
    for v in variables:
        if not isinstance(v, TuningVariable):
            raise InvalidType(f"space must hold TuningVariable entries, got {given(v)}.")
    return variables


def apply(base: GainSet, space: Sequence[TuningVariable], x, *,
          controller: str = "ftbceso") -> GainSet:
    """The GainSet at decision vector ``x`` of ``controller``'s space (the start vector: ``base``)."""
    return tuning_space(controller).apply(base, space, x)


def start_vector(base: GainSet, space: Sequence[TuningVariable], *,
                 controller: str = "ftbceso") -> np.ndarray:
    """The optimiser vector x of the base gains (0 for every log-scale variable)."""
    return tuning_space(controller).start(base, space)


def funnel_bound(funnel: Funnel, scenario: Scenario, nv: int) -> float:
    """B = Σ_k Σ_i max(σ1i, σ2i)² μ(t_k)² over the metrics window: bounds any in-funnel ISE."""
    t = scenario.times()
    t0, t1 = scenario.metrics_window
    t = t[(t >= t0 - 1e-9) & (t <= t1 + 1e-9)]
    s1, s2 = funnel.sigmas(nv)
    return float(np.sum(np.maximum(s1, s2) ** 2) * np.sum(funnel.mu(t) ** 2))


def objective(outcome, bound: float) -> float:
    """J of one run (module docstring)."""
    if outcome.status not in FINISHED:      # a degenerate run is scored on its metrics
        return 10.0 * bound + 1e6
    m = outcome.metrics
    if m.funnel_violation_samples > 0:
        return bound + float(m.funnel_violation_samples)
    return float(m.ise)


def _evaluate(task) -> list[tuple[float, dict | None, str]]:
    """Evaluate candidate gains, one compiled run each: [(J, metrics dict, status)]."""
    source, scenario, kind, payload, gains_list = task
    robot = source.load()
    plant = source.plant(payload) if payload else None
    out: list[tuple[float, dict | None, str]] = []
    for g in gains_list:
        try:
            controller = g.controller(kind, robot)
            bound = funnel_bound(g.funnel, scenario, robot.nv)
        except InvalidParameter:
            out.append((1e12, None, "error"))
            continue
        o = run_outcome(controller, scenario, plant)
        out.append((objective(o, bound), o.metrics.as_dict() if o.metrics else None, o.status))
    return out


@dataclass
class TuneResult:
    """The outcome of :func:`tune`.

    Attributes:
        gains: the best GainSet found.
        objective: its J; metrics: its RunMetrics (as a dict).
        base_objective, base_metrics: the same for the base gains.
        controller: the tuned controller; space: the decision variables; x: best vector.
        evaluations: simulated runs; generations: generations run.
        wall_time: seconds; history: best J after each generation.
    """

    gains: GainSet
    objective: float
    metrics: dict
    base_objective: float
    base_metrics: dict
    controller: str
    space: tuple
    x: np.ndarray
    evaluations: int
    generations: int
    wall_time: float
    history: list = field(default_factory=list)

    def summary(self) -> dict:
        """The result as a JSON-ready dict (objectives, ISE, counts, history, best x and gains)."""
        return {"controller": self.controller, "objective": self.objective,
                "ise": self.metrics.get("ise"), "base_objective": self.base_objective,
                "base_ise": self.base_metrics.get("ise"), "evaluations": self.evaluations,
                "generations": self.generations, "wall_time_s": self.wall_time,
                "history": self.history, "x": [float(v) for v in self.x],
                "space": [dataclasses.asdict(v) for v in self.space],
                "gains": self.gains.as_dict()}


def tune(source, scenario: Scenario, base: GainSet, *, controller: str = "ftbceso",
         generations: int = 8, popsize: int = 3, seed: int = 0, workers: int = 1,
         payload: float = 0.0, space: Sequence[TuningVariable] | None = None,
         progress: Callable[[int, float], None] | None = None) -> TuneResult:
    """Tune ``controller``'s gains on ``scenario`` (objective and variables: module docstring).

    Args:
        source: the arm (:class:`~ftc_pin.campaign.RobotSource`).
        scenario: the scenario every candidate runs.
        base: the gains to start from (the search's first candidate).
        controller: a registered controller with a tuning space (every shipped one).
        generations: differential-evolution generations after the initial population.
        popsize: population = popsize × number of variables (SciPy's convention).
        seed: optimiser seed.
        workers: processes sharing each generation's batch.
        payload: plant payload [kg] (tune against a mismatched plant).
        space: decision variables (default :func:`default_space`).
        progress: called with (generation, best J) after each generation.

    Raises:
        InvalidParameter: a bad payload, workers, generations (a whole number >= 0), popsize
            (a whole number >= 1), or an empty space.
        RunFailed: every evaluation diverged or could not start (no gains to return).
    """
    payload = number("payload", payload, low=0.0, unit="kg")
    workers = number("workers", workers, low=1, integer=True)
    generations = number("generations", generations, low=0, integer=True)
    popsize = number("popsize", popsize, low=1, integer=True)
    from scipy.optimize import differential_evolution

    kind = str(controller).lower()
    space = checked_space(space, kind, base)
    x0 = start_vector(base, space, controller=kind)
    bounds = [(v.low, v.high) for v in space]
    pool = None
    if workers > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        pool = ProcessPoolExecutor(max_workers=workers,
                                   mp_context=multiprocessing.get_context("spawn"))
    count = [0]
    statuses: dict[str, int] = {}

    def evaluate(xs: np.ndarray) -> list:
        gains = [apply(base, space, x, controller=kind) for x in xs]
        count[0] += len(gains)
        if pool is None:
            out = _evaluate((source, scenario, kind, payload, gains))
        else:
            parts = np.array_split(np.arange(len(gains)), workers)
            tasks = [(source, scenario, kind, payload, [gains[i] for i in p])
                     for p in parts if p.size]
            out = []
            for part in pool.map(_evaluate, tasks):
                out.extend(part)
        for r in out:
            statuses[r[2]] = statuses.get(r[2], 0) + 1
        return out

    best_seen = [math.inf]

    def batched(xt: np.ndarray) -> np.ndarray:   # SciPy's vectorized call: x of shape (N, S)
        xs = np.atleast_2d(xt.T) if xt.ndim == 2 else xt[None, :]
        values = np.array([r[0] for r in evaluate(xs)])
        best_seen[0] = min(best_seen[0], float(values.min()))
        return values

    history: list = []
    start = time.perf_counter()

    def callback(xk, convergence=None):   # after each generation; DE keeps its best member
        history.append(best_seen[0])
        if progress is not None:
            progress(len(history), history[-1])

    try:
        result = differential_evolution(batched, bounds, x0=x0, popsize=int(popsize),
                                        maxiter=int(generations), seed=seed, vectorized=True,
                                        updating="deferred", polish=False, tol=0.0, atol=0.0,
                                        init="latinhypercube", callback=callback)
    finally:
        if pool is not None:
            pool.shutdown()
    best_x = np.asarray(result.x, dtype=float)
    # The metrics of the best and of the start (two more runs); keep the start if the search
    # found nothing better.
    best, base_r = _evaluate((source, scenario, kind, payload,
                              [apply(base, space, best_x, controller=kind),
                               apply(base, space, x0, controller=kind)]))
    for r in (best, base_r):
        statuses[r[2]] = statuses.get(r[2], 0) + 1
    if base_r[0] <= best[0]:
        best_x, best = np.asarray(x0, dtype=float), base_r
    if best[2] != "ok":   # the best ranks first, so no evaluation at all finished
        seen = ", ".join(f"{n} {k}" for k, n in sorted(statuses.items()))
        raise RunFailed(f"tuning {kind} found no gains that run: all {sum(statuses.values())} evaluations "
                        f"failed ({seen}; the start gains: {base_r[2]}), so no gains are "
                        "written. Check the start gains with `ftc-pin simulate` on this arm and "
                        "scenario (effort limits, duration), then tune again.")
    wall = time.perf_counter() - start
    return TuneResult(gains=apply(base, space, best_x, controller=kind), objective=float(best[0]),
                      metrics=best[1] or {}, base_objective=float(base_r[0]),
                      base_metrics=base_r[1] or {}, controller=kind, space=space, x=best_x,
                      evaluations=count[0], generations=int(result.nit), wall_time=wall,
                      history=history)


# ------------------------------------------------------- tuning on a sample set


def set_objective(values: Sequence[float]) -> float:
    """J of a candidate on a sample set: the mean of its runs' J (:func:`objective`).

    Every sample counts alike; a divergence on one sample (10 B + 10⁶) outweighs any number of
    funnel exits elsewhere, and an exit any in-funnel ISE.
    """
    v = np.asarray(values, dtype=float)
    return float(v.mean()) if v.size else math.inf


def _sample_cases(campaign, robot) -> list:
    """[(scenario, plant or None) | None] of every sample of ``campaign`` (None: set-up failed)."""
    cases: list = []
    for i in range(campaign.runs):
        s = campaign.sample(i)
        try:
            scenario = campaign.scenario_for(s, robot)
            plant = campaign.robot.plant(s.payload_kg, campaign.mujoco)
        except Exception as exc:  # noqa: BLE001 - that sample counts as a failed run for all
            logger.warning("tuning sample %d cannot be set up: %s", s.id, exc)
            cases.append(None)
            continue
        cases.append((scenario, None if plant is robot else plant))
    return cases


def _evaluate_on_samples(task) -> list[tuple[float, dict]]:
    """Candidates on every sample of a campaign: [(J_set, {status: runs})] (module level: picklable)."""
    campaign, kind, gains_list = task
    import_laws(law_modules((kind,)))
    robot = campaign.robot.load()
    cases = _sample_cases(campaign, robot)
    out: list[tuple[float, dict]] = []
    for g in gains_list:
        statuses: dict[str, int] = {}
        try:
            controller = g.controller(kind, robot)
        except InvalidParameter:
            out.append((1e12, {"error": len(cases)}))
            continue
        values = []
        for case in cases:
            if case is None:
                bound = funnel_bound(g.funnel, campaign.scenario, robot.nv)
                values.append(10.0 * bound + 1e6)
                statuses["error"] = statuses.get("error", 0) + 1
                continue
            scenario, plant = case
            o = run_outcome(controller, scenario, plant)
            values.append(objective(o, funnel_bound(g.funnel, scenario, robot.nv)))
            statuses[o.status] = statuses.get(o.status, 0) + 1
        out.append((set_objective(values), statuses))
    return out


@dataclass
class SampleTuneResult:
    """The outcome of :func:`tune_on_samples`.

    Attributes:
        controller: the tuned controller.
        gains: the best GainSet found (the base when nothing beat it).
        objective: its J on the sample set (:func:`set_objective`).
        base_objective: the base gains' J on the same set (the first candidate).
        space: the decision variables; x: the best vector; x0: the base's.
        evaluations: candidates evaluated (the budget spent; each is ``samples`` runs).
        population, generations: the optimiser's population and generations after the first.
        samples: runs per candidate; sample_seed: the campaign seed of the set.
        seed: the optimiser's seed.
        statuses: run statuses over all evaluations ({"ok": n, "diverged": n, "error": n}).
        wall_time: seconds; history: best J so far after each generation.
    """

    controller: str
    gains: GainSet
    objective: float
    base_objective: float
    space: tuple
    x: np.ndarray
    x0: np.ndarray
    evaluations: int
    population: int
    generations: int
    samples: int
    sample_seed: int
    seed: int
    statuses: dict
    wall_time: float
    history: list = field(default_factory=list)

    def summary(self) -> dict:
        """A JSON-ready dict (objectives, budget, statuses, history, the best x and gains)."""
        return {"controller": self.controller, "objective": self.objective,
                "base_objective": self.base_objective, "evaluations": self.evaluations,
                "runs": self.evaluations * self.samples, "population": self.population,
                "generations": self.generations, "samples": self.samples,
                "sample_seed": self.sample_seed, "optimiser_seed": self.seed,
                "statuses": dict(self.statuses), "wall_time_s": self.wall_time,
                "history": self.history, "x": [float(v) for v in self.x],
                "space": [dataclasses.asdict(v) for v in self.space],
                "gains": self.gains.as_dict()}


#: the smallest population SciPy's differential evolution takes as an initial array
MIN_POPULATION = 5


def tune_on_samples(campaign, base: GainSet, *, controller: str, budget: int,
                    population: int = 8, seed: int = 0, space: Sequence[TuningVariable] | None = None,
                    executor=None, workers: int = 1,
                    progress: Callable[[int, float], None] | None = None) -> SampleTuneResult:
    """Tune ``controller`` on every sample of ``campaign`` for a budget of candidate evaluations.

    The optimiser is :func:`tune`'s (SciPy's differential evolution, deferred updating, no
    polish, no early stop by tolerance) with a population of ``population`` candidates whatever
    the number of variables, so that ``budget`` — candidates evaluated, each on every sample —
    is the same for every controller: the initial population (the base setting x0 first, the
    rest a Latin hypercube of the box drawn with ``seed``) and ⌊budget / population⌋ − 1
    generations. The result is the best candidate evaluated (ties: the earliest, so the base
    unless something beat it).

    Args:
        campaign: a :class:`~ftc_pin.campaign.campaign.Campaign` whose samples are the tuning
            set (its ``runs`` samples of its ``seed``; its gains are not used).
        base: the start gains (x0).
        controller: a registered controller with a tuning space.
        budget: candidate evaluations (≥ 2 × population: at least one generation).
        population: candidates per generation (≥ 5).
        seed: the optimiser's seed (its Latin hypercube and its mutations).
        space: decision variables (default: the controller's declared space).
        executor: a ``concurrent.futures`` executor to spread each generation over, or None.
        workers: without an executor, > 1 starts a process pool of that size for this call.
        progress: called with (generation, best J) after each generation.

    Raises:
        InvalidParameter: a bad budget or population.
        RunFailed: no candidate's runs all finished (nothing to return).
    """
    from scipy.optimize import differential_evolution
    from scipy.stats import qmc

    kind = str(controller).lower()
    population = number("population", population, low=MIN_POPULATION, integer=True)
    budget = number("budget", budget, low=2 * population, integer=True)
    seed = number("seed", seed, low=0, integer=True)
    workers = number("workers", workers, low=1, integer=True)
    space = checked_space(space, kind, base)
    generations = budget // population - 1
    lows = np.array([v.low for v in space])
    highs = np.array([v.high for v in space])
    x0 = start_vector(base, space, controller=kind)
    init = lows + qmc.LatinHypercube(d=len(space), seed=seed).random(population) * (highs - lows)
    init[0] = x0
    own_pool = None
    if executor is None and workers > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        own_pool = executor = ProcessPoolExecutor(
            max_workers=workers, mp_context=multiprocessing.get_context("spawn"))
    parts = workers if executor is not None else 1
    count = [0]
    statuses: dict[str, int] = {}
    best: list = [math.inf, x0, None]        # J, x, gains
    base_j = [math.nan]

    def evaluate(xs: np.ndarray) -> np.ndarray:
        gains = [apply(base, space, x, controller=kind) for x in xs]
        if executor is None:
            out = _evaluate_on_samples((campaign, kind, gains))
        else:
            split = [p for p in np.array_split(np.arange(len(gains)), parts) if p.size]
            out = []
            for part in executor.map(_evaluate_on_samples,
                                     [(campaign, kind, [gains[i] for i in p]) for p in split]):
                out.extend(part)
        for x, g, (j, st) in zip(xs, gains, out):
            if count[0] == 0:
                base_j[0] = j                # the first candidate of all is x0
            count[0] += 1
            for k, n in st.items():
                statuses[k] = statuses.get(k, 0) + n
            if j < best[0]:
                best[:] = [j, np.array(x, dtype=float), g]
        return np.array([r[0] for r in out])

    def batched(xt: np.ndarray) -> np.ndarray:   # SciPy's vectorized call: x of shape (N, S)
        xs = np.atleast_2d(xt.T) if xt.ndim == 2 else xt[None, :]
        return evaluate(xs)

    history: list = []
    start = time.perf_counter()

    def callback(xk, convergence=None):
        history.append(best[0])
        if progress is not None:
            progress(len(history), best[0])

    try:
        differential_evolution(batched, list(zip(lows, highs)), init=init, popsize=1,
                               maxiter=int(generations), seed=seed, vectorized=True,
                               updating="deferred", polish=False, tol=0.0, atol=0.0,
                               callback=callback)
    finally:
        if own_pool is not None:
            own_pool.shutdown()
    if best[2] is None or not math.isfinite(best[0]) or best[0] >= 1e12:
        seen = ", ".join(f"{n} {k}" for k, n in sorted(statuses.items()))
        raise RunFailed(f"tuning {kind} on {campaign.runs} samples found no gains that run "
                        f"({count[0]} candidates; runs: {seen}); check the start gains with "
                        "`ftc-pin campaign` on this arm, then tune again.")
    return SampleTuneResult(controller=kind, gains=best[2], objective=float(best[0]),
                            base_objective=float(base_j[0]), space=space, x=best[1], x0=x0,
                            evaluations=count[0], population=population,
                            generations=int(generations), samples=campaign.runs,
                            sample_seed=campaign.seed, seed=seed, statuses=statuses,
                            wall_time=time.perf_counter() - start, history=history)


# -------------------------------------------------------------------- TOML out


def _toml_value(v) -> str:
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return repr(float(v))
    if isinstance(v, (float, np.floating)):
        x = float(v)
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return repr(x)
    raise InvalidParameter(f"cannot write {v!r} to TOML.")


def gains_toml(gains: GainSet, comment: str = "") -> str:
    """``[gains]``, ``[gains.funnel]`` (and ``[gains.rules.NAME]``) tables scenario files load."""
    d = gains.as_dict()
    funnel = d.pop("funnel")
    rules = d.pop("rules", {})
    funnel["exit_margin"] = float(gains.funnel.exit_margin)
    lines = [f"# {line}" for line in comment.splitlines()] if comment else []
    lines.append("[gains]")
    lines += [f"{k} = {_toml_value(v)}" for k, v in d.items()]
    lines.append("")
    lines.append("[gains.funnel]")
    lines += [f"{k} = {_toml_value(v)}" for k, v in funnel.items()]
    for name, rule in rules.items():     # a baseline's tuned rule: [gains.rules.NAME]
        lines.append("")
        lines.append(f"[gains.rules.{name}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in rule.items()]
    return "\n".join(lines) + "\n"


def write_gains_toml(gains: GainSet, path, comment: str = "") -> Path:
    """Write :func:`gains_toml` to ``path`` atomically (never a 0-byte or half file)."""
    return write_text(path, gains_toml(gains, comment))


# ------------------------------------------------------------------------ CLI



__all__ = ["MIN_POPULATION", "SampleTuneResult", "TuneResult", "TunedGain", "TuningVariable",
           "set_objective", "tune_on_samples", "apply", "default_space", "funnel_bound", "gains_toml",
           "objective", "start_vector", "tune", "write_gains_toml"]
