"""Fault campaigns: a base scenario plus sampled faults, payloads, forces and initial errors.

A :class:`Campaign` is a base :class:`~ftc_pin.sim.scenario.Scenario`, the gains of
one or more controllers, and a :class:`CampaignSpec` of distributions. Sample
``i`` of a campaign with seed ``s`` is a pure function of ``(s, i)``
(:meth:`Campaign.sample`: NumPy's generator seeded with ``[s, i]``, one uniform
draw per variable in a fixed order), so a sample's parameters never depend on
which process runs it, in which batch, or in which order. Each sample is run
with every controller of the campaign (paired comparison); one *row* per run:

* the sample's parameters: ``fault_kind``, ``fault_joint``, ``fault_onset``,
  ``fault_end``, ``fault_magnitude``, ``fault_value``, ``payload_kg``,
  ``force_n``, ``force_onset``, ``e0_<joint>`` (initial error, rad);
* the run's indices (:class:`~ftc_pin.sim.metrics.RunMetrics`): ``ise``, ``iae``
  (56)–(57) in rad and ``ise_deg``, ``iae_deg``, ``max_abs_error``,
  ``funnel_violations`` (exit episodes), ``funnel_violation_samples``,
  ``saturation_time``, ``control_effort``, ``max_abs_torque``, ``eso_rms_error``;
* ``status`` ("ok", "degenerate": :mod:`ftc_pin.sim.degenerate`, "diverged" or
  "error"), ``diverged``, ``diverged_at`` and ``error`` (the message; a degenerate
  run's cause). A diverged or failed run is never a plausible
  number: its error indices are ``inf`` (counts cover the time before the
  divergence; an "error" run's counts are 0).

**Magnitude.** ``fault_magnitude`` m ∈ [0, 1] is one severity scale for every
fault kind: loss of effectiveness α = 1 − m; bias ũ = ±m · ``bias_scale``
(per joint); lock-in-place, float and hard-over (±u_m) last m ·
``transient_duration`` seconds from their onset, and at least one control period dt
(a shorter fault could fall between two control samples and never act).

Each run is one compiled :func:`~ftc_pin.sim.simulator.simulate`; ``batch_size``
samples × the controllers make one task of an executor: in this process, on a
local process pool (``workers``), or on a Dask cluster (``scheduler`` address,
or a ``distributed.Client``) — see :func:`run_campaign`. Rows are appended to
``DIR/runs.csv`` as tasks finish, so nothing finished is lost when a worker or
the whole campaign is killed; running the same campaign into the same ``DIR``
again resumes (finished runs are skipped), and the samples that could not be
finished are reported by id (a larger ``runs`` extends a campaign the same
way: sample i does not depend on the number of samples). When every run is
done the table is rewritten sorted by (sample, controller), with floats
written as their shortest exact repr, so it is byte-identical for the same
campaign whatever executed it (every run is ``simulate``'s, bit for bit).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
from dataclasses import dataclass, field
from typing import Any, Sequence, cast

import numpy as np

from ftc_pin.campaign.source import RobotSource
from ftc_pin.campaign.spec import FAULT_CLASSES, CampaignSpec, Sample, choice_draw, uniform_draw
from ftc_pin.campaign.table import (
    DIAGNOSIS_COLUMNS,
    FAILED_DIAGNOSIS,
    FAULT_COLUMNS,
    METRIC_COLUMNS,
    RECOVERY_LIMIT,
)
from ftc_pin.campaign.task import TASK_COLUMNS, onset_draw, task_columns, task_path
from ftc_pin.control.backstepping import PAPER_CONTROLLERS
from ftc_pin.control.gains import GainSet
from ftc_pin.control.recovery import Recovery, check_accommodation
from ftc_pin.control.reference import bound
from ftc_pin.control.registry import controller_names, import_laws, law_modules
from ftc_pin.exceptions import InvalidParameter, InvalidType, ResourceLimit
from ftc_pin.plant.disturbances import ExternalForce
from ftc_pin.sim.diagnosis import DiagnosisSettings
from ftc_pin.sim.diagnosis_events import diagnosis_score
from ftc_pin.sim.fault_metrics import funnel_resets, lost_joints, position_range_exits, recovery_time
from ftc_pin.sim.outcome import RunOutcome, failed_outcome, run_outcome
from ftc_pin.sim.scenario import Scenario

logger = logging.getLogger(__name__)


# ---------------------------------------------------------------- the arm



# ---------------------------------------------------------- distributions



# --------------------------------------------------------------- campaign


#: The most samples one campaign takes (its rows are held in memory: ~2 KB per row).
MAX_RUNS = 1_000_000


#: what a campaign without the fault diagnoser runs with (``Campaign.diagnose=False``)
NO_DIAGNOSIS = DiagnosisSettings(enabled=False)


@dataclass(frozen=True)
class Campaign:
    """A fault campaign (picklable: workers receive it whole).

    Build one with :meth:`create`, which resolves the spec's defaults for the arm.

    Attributes:
        robot: the :class:`RobotSource`.
        scenario: the base scenario (its duration, dt, integrator, friction,
            saturation, reference and metrics window are every run's).
        gains: the :class:`~ftc_pin.control.gains.GainSet` (one set for all
            controllers, Remark 7).
        controllers: the registered controllers run on each sample
            (:func:`~ftc_pin.control.registry.controller_names`; default the paper's three).
        spec: the resolved :class:`CampaignSpec`.
        runs: number of samples (rows = runs × len(controllers)).
        seed: the campaign's seed.
        batch_size: samples per task (batch_size × len(controllers) runs).
        joint_names: the arm's controlled joints (set by :meth:`create`).
        law_modules: the modules registering the controllers (set from ``controllers``).
        mujoco: :class:`~ftc_pin.plant.mujoco_plant.MujocoOptions` to simulate every run on
            the MuJoCo plant (with the sample's payload), or None for Pinocchio's.
        accommodate: every controller acts on the fault diagnoser's findings
            (:meth:`~ftc_pin.control.recovery.Recovery.accommodating`; docs/recovery.md §7).
        diagnose: run the fault diagnoser (False: its per-step cost saved, the ``diag_*``
            columns empty; not with ``accommodate``).
        implicit_fractional: FTBCESO's e2^β term implicit (True) or explicit (False); None:
            as the mechanisms chosen have it (implicit when accommodating, explicit otherwise;
            :attr:`~ftc_pin.control.recovery.Recovery.implicit_fractional`).
    """

    robot: RobotSource
    scenario: Scenario
    gains: GainSet
    spec: CampaignSpec
    controllers: tuple[str, ...] = PAPER_CONTROLLERS
    runs: int = 10
    seed: int = 0
    batch_size: int = 8
    joint_names: tuple[str, ...] = field(default=(), compare=False)
    law_modules: tuple[str, ...] = field(default=(), compare=False)
    mujoco: Any = None
    accommodate: bool = False
    diagnose: bool = True
    implicit_fractional: bool | None = None

    def __post_init__(self):
        kinds = tuple(str(k).lower() for k in self.controllers)
        known = controller_names()
        bad = [k for k in kinds if k not in known]
        if bad or not kinds or len(set(kinds)) != len(kinds):
            raise InvalidParameter(f"controllers must be distinct names among "
                                   f"{', '.join(known)}, got {self.controllers!r}.")
        object.__setattr__(self, "controllers", kinds)
        object.__setattr__(self, "law_modules", law_modules(kinds))
        if int(self.runs) < 1 or int(self.runs) != self.runs:
            raise InvalidParameter(f"runs must be a positive integer, got {self.runs!r}.")
        if int(self.runs) > MAX_RUNS:
            raise ResourceLimit(f"runs = {int(self.runs)} is more than a campaign holds: at most "
                                f"{MAX_RUNS} samples (every row is kept in memory and in one "
                                "CSV); split it into campaigns of different --seed.")
        if int(self.batch_size) < 1:
            raise InvalidParameter(f"batch_size must be >= 1, got {self.batch_size!r}.")
        if int(self.seed) < 0:
            raise InvalidParameter(f"seed must be >= 0, got {self.seed!r}.")
        if self.implicit_fractional is not None and not isinstance(self.implicit_fractional, bool):
            raise InvalidType(f"implicit_fractional must be True, False or None, got "
                              f"{self.implicit_fractional!r}.")
        check_accommodation(self.accommodate, self.diagnose, ("accommodate", "diagnose=False"))
        object.__setattr__(self, "runs", int(self.runs))
        object.__setattr__(self, "seed", int(self.seed))
        object.__setattr__(self, "batch_size", int(self.batch_size))

    @classmethod
    def create(cls, robot: RobotSource, *, scenario: Scenario | None = None,
               gains: GainSet | None = None, spec: CampaignSpec | None = None,
               controllers: Sequence[str] = PAPER_CONTROLLERS, runs: int = 10, seed: int = 0,
               batch_size: int = 8, mujoco=None, accommodate: bool = False,
               diagnose: bool = True, implicit_fractional: bool | None = None) -> "Campaign":
        """A campaign on ``robot``; the default scenario and gains are the arm's.

        Defaults: for the paper's arm, :func:`~ftc_pin.sim.scenario.paper_scenario`
        and :data:`~ftc_pin.presets.paper.PAPER_GAINS`; otherwise
        :func:`~ftc_pin.presets.arms.default_scenario` and :func:`~ftc_pin.presets.arms.default_gains`.
        Each run carries its sampled fault; the base scenario's own faults are dropped, or
        applied in every run besides the sampled one with ``spec.keep_base_faults``
        (:attr:`fixed_faults`, listed in :meth:`describe`).
        """
        model = robot.load()
        if scenario is None:
            if robot.kind == "paper":
                from ftc_pin.sim.scenario import paper_scenario

                scenario = paper_scenario()
            else:
                from ftc_pin.presets.arms import default_scenario

                scenario = default_scenario(model)
        if gains is None:
            if robot.kind == "paper":
                from ftc_pin.presets.paper import PAPER_GAINS

                gains = PAPER_GAINS
            else:
                from ftc_pin.presets.arms import default_gains

                gains = default_gains(model, scenario)
        spec = (spec or CampaignSpec()).resolved(model, scenario)
        return cls(robot=robot, scenario=scenario, gains=gains, spec=spec,
                   controllers=tuple(controllers), runs=runs, seed=seed, batch_size=batch_size,
                   joint_names=tuple(model.joint_names), mujoco=mujoco,
                   accommodate=bool(accommodate), diagnose=bool(diagnose),
                   implicit_fractional=implicit_fractional)

    # ------------------------------------------------------------ samples
    def sample(self, sample_id: int) -> Sample:
        """Sample ``sample_id``: a pure function of (seed, sample_id)."""
        if not 0 <= int(sample_id) < self.runs:
            raise InvalidParameter(f"sample id {sample_id} outside 0..{self.runs - 1}.")
        sp = self.spec
        names = self.joint_names
        nv = len(names)
        rng = np.random.default_rng([self.seed, int(sample_id)])
        u = rng.random(10 + nv)    # fixed order: one uniform per variable (new ones appended)
        kind = choice_draw(u[0], sp.fault_kinds)
        every = sp.fault_joints == "all" or (sp.fault_joints == "mixed"
                                              and u[8 + nv] < sp.all_joints_share)
        joint = "all" if every else choice_draw(u[1], names)
        permanent = kind in ("lock_in_place", "float") and u[9 + nv] < sp.permanent_share
        onset = onset_draw(u[2], sp.fault_onset, self.scenario)   # uniform for a sinusoid
        m = uniform_draw(u[3], sp.fault_magnitude)
        direction = 1.0 if u[4] < 0.5 else -1.0
        payload = float(choice_draw(u[5], sp.payloads))
        force = uniform_draw(u[6], sp.force_magnitude)
        force_onset = uniform_draw(u[7], sp.force_onset)
        e0 = tuple(float(sp.initial_error * (2.0 * x - 1.0)) for x in u[8:8 + nv])
        end = math.inf
        value = 0.0
        if kind == "loss_of_effectiveness":
            value = 1.0 - m
        elif kind == "bias":
            j = 0 if joint == "all" else names.index(joint)
            scales = cast(tuple[float, ...], sp.bias_scale)     # resolved: one per joint, or one
            scale = scales[j] if len(scales) > 1 else scales[0]
            value = direction * m * scale
        elif kind in ("lock_in_place", "float", "hard_over"):
            # at least one control period: a shorter window could fall between two samples
            end = (math.inf if permanent
                   else onset + max(m * sp.transient_duration, self.scenario.dt))
            value = direction if kind == "hard_over" else 0.0
        if kind == "none":
            onset, m = 0.0, 0.0
        return Sample(int(sample_id), kind, joint, onset, end, m, value, direction, payload,
                      force, force_onset, e0, permanent)

    @property
    def fixed_faults(self) -> tuple:
        """The faults every run carries besides its sampled one.

        The base scenario's faults when ``spec.keep_base_faults``, else none (they are dropped).
        """
        return tuple(self.scenario.faults) if self.spec.keep_base_faults else ()

    def scenario_for(self, sample: Sample, robot) -> Scenario:
        """The base scenario with the sample's fault (after :attr:`fixed_faults`), force, error."""
        base = self.scenario
        names = list(robot.joint_names)
        joints = None if sample.fault_joint == "all" else (sample.fault_joint,)
        faults = self.fixed_faults
        kind = sample.fault_kind
        end = sample.fault_end
        if kind != "none" and end > sample.fault_onset:
            cls = FAULT_CLASSES[kind]
            if kind == "loss_of_effectiveness":
                fault = cls(onset=sample.fault_onset, joints=joints,
                            effectiveness=sample.fault_value)
            elif kind == "bias":
                scale = np.broadcast_to(np.asarray(self.spec.bias_scale), (len(names),))
                idx = list(range(len(names))) if joints is None else [names.index(joints[0])]
                fault = cls(onset=sample.fault_onset, joints=joints,
                            bias=sample.direction * sample.fault_magnitude * scale[idx])
            elif kind == "hard_over":
                fault = cls(onset=sample.fault_onset, end=end, joints=joints,
                            direction=sample.direction)
            else:
                fault = cls(onset=sample.fault_onset, end=end, joints=joints)
            faults = faults + (fault,)
        force = None
        if sample.force_n > 0:
            f0 = base.external_force
            direction = (np.array([1.0, 0.0, 0.0]) if f0 is None or not np.any(f0.force)
                         else np.asarray(f0.force) / np.linalg.norm(f0.force))
            force = ExternalForce(force=sample.force_n * direction, onset=sample.force_onset)
        if base.initial_offset is None:
            offset0 = bound(base.reference, robot).sample(0.0, robot.nv).offset
        else:
            offset0 = np.asarray(base.initial_offset)
        return dataclasses.replace(base, faults=faults, external_force=force,
                                   initial_offset=offset0 + np.asarray(sample.initial_error))

    def check_plants(self) -> None:
        """Build the plant of every payload the campaign samples once, before any sample runs.

        On the MuJoCo plant (``mujoco``) an arm MuJoCo cannot import would otherwise make
        every sample an "error" row; the plants built here are cached for the runs of this
        process. Pinocchio's payload plants are left to the runs (they cannot be refused).

        Raises:
            MujocoImportError: MuJoCo cannot import the arm (or its import with a sampled
                payload); the message names the arm and MuJoCo's reason.
            MissingDependency: mujoco is not installed.
        """
        if self.mujoco is None:
            return
        for payload in dict.fromkeys(cast(tuple[float, ...], self.spec.payloads)):
            self.robot.plant(float(payload), self.mujoco)

    # ---------------------------------------------------------------- rows
    def columns(self) -> list[str]:
        """The table's columns, in order."""
        return (["sample", "controller", "seed", "fault_kind", "fault_joint", "fault_onset",
                 "fault_end", "fault_magnitude", "fault_value", "permanent", "payload_kg",
                 "force_n", "force_onset"]
                + [f"e0_{n}" for n in self.joint_names]
                + ["status", "diverged", "diverged_at"] + list(METRIC_COLUMNS)
                + list(FAULT_COLUMNS) + list(DIAGNOSIS_COLUMNS)
                + (list(TASK_COLUMNS) if task_path(self.scenario) is not None else [])
                + ["error"])

    def run_samples(self, sample_ids: Sequence[int]) -> list[dict]:
        """Run samples, each with every controller; their rows.

        Pure: the rows depend only on the campaign and the ids. A run that
        diverges or cannot start is a row saying so
        (:func:`~ftc_pin.sim.outcome.run_outcome`); an unexpected error in one
        run is that run's "error" row, never the others' loss.
        """
        import_laws(self.law_modules)      # a worker process learns the campaign's laws
        robot = self.robot.load()
        recovery = self.recovery()
        rows: list[dict[str, Any]] = []
        for i in sample_ids:
            s = self.sample(i)
            try:
                scenario = self.scenario_for(s, robot)
                plant = self.robot.plant(s.payload_kg, self.mujoco)
                limits = dict(zip(self.joint_names,
                                  scenario.saturation.resolve(robot).tolist()))
            except Exception as exc:  # noqa: BLE001 - this sample's set-up: "error" rows
                rows.extend(self._row(s, kind, failed_outcome(exc)) for kind in self.controllers)
                continue
            for kind in self.controllers:
                try:
                    outcome = self._outcome(kind, robot, recovery, scenario, plant)
                except Exception as exc:  # noqa: BLE001 - an unexpected error: this run's row
                    logger.warning("sample %d, %s failed: %s", s.id, kind, exc)
                    outcome = failed_outcome(exc)
                rows.append(self._row(s, kind, outcome, limits))
        return rows

    def _outcome(self, kind: str, robot, recovery: Recovery, scenario: Scenario, plant) -> RunOutcome:
        """One controller's run of one sample (its result kept)."""
        return run_outcome(self.gains.controller(kind, robot, recovery=recovery), scenario,
                           None if plant is robot else plant, keep_result=True,
                           diagnosis=None if self.diagnose else NO_DIAGNOSIS)

    def sample_results(self, sample_id: int) -> dict:
        """{controller: SimResult} of one sample, simulated again: the runs behind its rows.

        Pure, as :meth:`run_samples` is: the same sample, scenario, plant and law give the same
        result (``campaign --bag-runs`` writes them as ROS 2 bags). A controller whose run could
        not start (no result) is left out; a diverged run is kept.
        """
        import_laws(self.law_modules)
        robot = self.robot.load()
        s = self.sample(sample_id)
        scenario = self.scenario_for(s, robot)
        plant = self.robot.plant(s.payload_kg, self.mujoco)
        recovery = self.recovery()
        out = {}
        for kind in self.controllers:
            result = self._outcome(kind, robot, recovery, scenario, plant).result
            if result is not None:
                out[kind] = result
        return out

    def _row(self, s: Sample, kind: str, outcome: RunOutcome,
             limits: dict[str, float] | None = None) -> dict:
        row = {"sample": s.id, "controller": kind, "seed": self.seed,
               "fault_kind": s.fault_kind, "fault_joint": s.fault_joint,
               "fault_onset": s.fault_onset, "fault_end": s.fault_end,
               "fault_magnitude": s.fault_magnitude, "fault_value": s.fault_value,
               "permanent": s.permanent, "payload_kg": s.payload_kg, "force_n": s.force_n,
               "force_onset": s.force_onset}
        for name, e in zip(self.joint_names, s.initial_error):
            row[f"e0_{name}"] = e
        if outcome.metrics is None:
            row.update(status="error", diverged=False, diverged_at=None, error=outcome.message)
            row.update(_failed_metrics())
            row.update(funnel_resets=0, recovery_time=None, recovered=False,
                       lost_joints="", left_position_range="")
            row.update(FAILED_DIAGNOSIS)
            row.update(self._task_columns(s, None))
            return row
        m = outcome.metrics.as_dict()
        row.update({k: m[k] for k in METRIC_COLUMNS})
        row.update(self._task_columns(s, outcome.result))
        row.update(self._fault_columns(s, outcome.result))
        joints = list(self.joint_names) if s.fault_joint == "all" else [s.fault_joint]
        result = outcome.result
        if not self.diagnose:
            row.update(FAILED_DIAGNOSIS)          # nothing diagnosed: the empty columns
        else:
            events = result.diagnoses if result is not None else []
            held = None
            if result is not None and s.fault_kind != "none":     # what a lock holds
                k = min(int(np.searchsorted(result.t, s.fault_onset)), len(result.t) - 1)
                held = {name: float(result.tau[k, j]) for j, name in enumerate(self.joint_names)}
            row.update(diagnosis_score(events, s.fault_kind, joints, s.fault_onset,
                                       s.fault_end, s.fault_value, held=held, limits=limits))
        row.update(status=outcome.status, diverged=outcome.diverged,
                   diverged_at=outcome.diverged_at, error=outcome.message)
        return row

    def _task_columns(self, s: Sample, result) -> dict:
        """The end-effector columns and the fault's phase of a task campaign (else none)."""
        if task_path(self.scenario) is None:
            return {}
        onset = None if s.fault_kind == "none" else s.fault_onset
        return task_columns(result, self.robot.load(), self.scenario, onset)

    def _fault_columns(self, s: Sample, result) -> dict:
        """Funnel resets, recovery after a transient fault, lost joints, position-range exits."""
        robot = self.robot.load()
        lower = np.asarray(robot.lower_position_limit, dtype=float)
        upper = np.asarray(robot.upper_position_limit, dtype=float)
        if robot.is_euclidean:
            neutral = np.asarray(robot.neutral())
            lower, upper = lower - neutral, upper - neutral
        else:                           # continuous joints: no position range
            lower, upper = np.full(robot.nv, -np.inf), np.full(robot.nv, np.inf)
        rec_time = recovery_time(result, s.fault_end) if s.transient else None
        diverged = result.divergence is not None
        return {"funnel_resets": funnel_resets(result), "recovery_time": rec_time,
                "recovered": (not diverged) and (rec_time is None      # None: not transient
                                                 or rec_time <= RECOVERY_LIMIT),
                "lost_joints": " ".join(lost_joints(result)) if not diverged else "",
                "left_position_range": " ".join(position_range_exits(result, lower, upper))}

    def recovery(self) -> Recovery:
        """The mechanisms every controller of the campaign runs with (part of its identity)."""
        return Recovery.chosen(accommodate=self.accommodate,
                               implicit_fractional=self.implicit_fractional)

    # ------------------------------------------------------------ identity
    def describe(self) -> dict:
        """A JSON-friendly description; its hash identifies the campaign's table.

        ``fixed_faults`` lists the faults every run carries besides its sampled one, and the
        scenario's ``repr`` is the base scenario with exactly those faults: a base fault the
        campaign drops is not described as if it acted.
        """
        sc = dataclasses.replace(self.scenario, faults=self.fixed_faults)
        return {
            "robot": dataclasses.asdict(self.robot),
            "controllers": list(self.controllers), "runs": self.runs, "seed": self.seed,
            "joint_names": list(self.joint_names),
            "spec": self.spec.as_dict(), "gains": self.gains.as_dict(),
            "fixed_faults": [_fault_repr(f) for f in self.fixed_faults],
            **({"accommodate": True} if self.accommodate else {}),
            "recovery": self.recovery().as_dict(),
            **({"diagnose": False} if not self.diagnose else {}),
            **({"plant": {"engine": "mujoco", **self.mujoco.as_dict()}}
               if self.mujoco is not None else {}),
            "scenario": {"duration": sc.duration, "dt": sc.dt, "integrator": sc.integrator,
                         "metrics_window": list(sc.metrics_window),
                         "repr": _scenario_repr(sc)},
        }

    def fingerprint(self) -> str:
        """SHA-256 of :meth:`describe` without ``runs`` (and batch_size, which is not in it).

        Sample i does not depend on the number of samples, so a campaign may be
        extended with more samples into the same DIR.
        """
        d = self.describe()
        d.pop("runs")
        text = json.dumps(d, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()


#: The metric columns of an "error" run that count something (0: nothing happened); every
#: other metric column is inf (no plausible value). Built from METRIC_COLUMNS, so a new
#: column (torque_variation) cannot be forgotten: a missing key made every error row crash
#: the table writer.
_FAILED_COUNTS = {"funnel_violations": 0, "funnel_violation_samples": 0, "saturation_time": 0.0}


def _failed_metrics() -> dict:
    return {c: _FAILED_COUNTS.get(c, math.inf) for c in METRIC_COLUMNS}


def _fault_repr(fault) -> str:
    with np.printoptions(precision=17, threshold=1000000):
        return repr(fault)


def _scenario_repr(sc: Scenario) -> str:
    with np.printoptions(precision=17, threshold=1000000):
        return repr(sc)



# ------------------------------------------------------------------- running



# ---------------------------------------------------------------------- CLI



__all__ = ["Campaign"]
