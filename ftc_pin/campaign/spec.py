"""The distributions a fault campaign samples, and one sample's parameters."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from ftc_pin.exceptions import InvalidParameter
from ftc_pin.plant.actuators import (
    FAULT_KINDS,
    BiasFault,
    FloatFault,
    HardOver,
    LockInPlace,
    LossOfEffectiveness,
)
from ftc_pin.sim.scenario import Scenario

#: Fault kinds a campaign can sample ("none": a fault-free control run).
CAMPAIGN_FAULT_KINDS = tuple(FAULT_KINDS) + ("none",)


FAULT_CLASSES = {"loss_of_effectiveness": LossOfEffectiveness, "bias": BiasFault,
                "lock_in_place": LockInPlace, "float": FloatFault, "hard_over": HardOver}


@dataclass(frozen=True)
class CampaignSpec:
    """The distributions a campaign samples (all uniform; choices are equiprobable).

    Attributes:
        fault_kinds: kinds to choose from (:data:`CAMPAIGN_FAULT_KINDS`).
        fault_joints: "one" (one joint chosen at random), "all", or "mixed" (all joints
            with probability ``all_joints_share``, else one).
        all_joints_share: for "mixed", the probability that a fault hits every joint.
        permanent_share: the probability that a float or lock-in-place fault never ends
            (the joint is lost for good; a hard-over always ends, at most
            ``transient_duration`` after its onset).
        fault_onset: (low, high) [s]; None = (0.2, 0.6) × duration.
        fault_magnitude: (low, high) in [0, 1] (module docstring, "Magnitude").
        bias_scale: ũ at magnitude 1 [N·m], scalar or per joint; None = twice the
            base scenario's bias fault if it has one, else 10 % of u_m.
        transient_duration: duration of a lock-in-place, float or hard-over
            fault at magnitude 1 [s] (a sampled one lasts at least the scenario's dt).
        payloads: payload masses to choose from [kg] (model mismatch: the plant
            carries it, the controller's model does not); None = (0, ½, 1) × the
            arm's rated payload. A short list keeps lockstep batches wide: runs
            with the same payload share one plant model.
        force_magnitude: (low, high) of the end-effector force [N] along the
            base scenario's force direction (world x if it has none); None =
            (0, 2 × the base magnitude).
        force_onset: (low, high) [s]; None = (0.1, 0.5) × duration.
        initial_error: half-width of a uniform per-joint perturbation of the
            base initial offset [rad] (runs whose e1(0) leaves the funnel are
            "error" rows: Remark 2).
        keep_base_faults: apply the base scenario's faults in every run, in addition to
            the sampled fault (False: they are dropped, and each run has only its sampled
            fault). ``ftc-pin campaign``/``tune --controllers`` set it when the
            ``--scenario`` file has ``[[faults]]``. The ``fault_*`` and ``diag_*`` columns
            describe and score the sampled fault only.
    """

    fault_kinds: tuple[str, ...] = tuple(FAULT_KINDS)
    fault_joints: str = "mixed"
    all_joints_share: float = 0.25
    permanent_share: float = 0.25
    fault_onset: tuple[float, float] | None = None
    fault_magnitude: tuple[float, float] = (0.0, 1.0)
    bias_scale: float | tuple[float, ...] | None = None
    transient_duration: float = 1.0
    payloads: tuple[float, ...] | None = None
    force_magnitude: tuple[float, float] | None = None
    force_onset: tuple[float, float] | None = None
    initial_error: float = 0.05
    keep_base_faults: bool = False

    def __post_init__(self):
        kinds = (self.fault_kinds,) if isinstance(self.fault_kinds, str) else self.fault_kinds
        kinds = tuple(kinds)
        bad = [k for k in kinds if k not in CAMPAIGN_FAULT_KINDS]
        if bad or not kinds:
            raise InvalidParameter(f"unknown fault kinds {bad}; choose from "
                                   + ", ".join(CAMPAIGN_FAULT_KINDS) + ".")
        object.__setattr__(self, "fault_kinds", kinds)
        if self.fault_joints not in ("one", "all", "mixed"):
            raise InvalidParameter(
                f"fault_joints must be 'one', 'all' or 'mixed', got {self.fault_joints!r}.")
        for name in ("all_joints_share", "permanent_share"):
            x = getattr(self, name)
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not 0.0 <= x <= 1.0:
                raise InvalidParameter(f"{name} must be a probability in [0, 1], got {x!r}.")
            object.__setattr__(self, name, float(x))
        for name in ("fault_onset", "fault_magnitude", "force_magnitude", "force_onset"):
            value = getattr(self, name)
            if value is None:
                continue
            lo, hi = (float(x) for x in value)
            if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo <= hi):
                raise InvalidParameter(f"{name} must be (low, high) with 0 <= low <= high, "
                                       f"got {value!r}.")
            if name == "fault_magnitude" and hi > 1:
                raise InvalidParameter(f"fault_magnitude must lie in [0, 1], got {value!r}.")
            object.__setattr__(self, name, (lo, hi))
        if self.payloads is not None:
            p = tuple(float(x) for x in self.payloads)
            if not p or any(not (np.isfinite(x) and x >= 0) for x in p):
                raise InvalidParameter(f"payloads must be masses >= 0 kg, got {self.payloads!r}.")
            object.__setattr__(self, "payloads", p)
        if self.bias_scale is not None:
            b = tuple(float(x) for x in np.atleast_1d(self.bias_scale))
            if any(not (np.isfinite(x) and x >= 0) for x in b):
                raise InvalidParameter(f"bias_scale must be >= 0 N·m, got {self.bias_scale!r}.")
            object.__setattr__(self, "bias_scale", b)
        for name in ("transient_duration", "initial_error"):
            x = float(getattr(self, name))
            if not (np.isfinite(x) and x >= 0):
                raise InvalidParameter(f"{name} must be >= 0, got {getattr(self, name)!r}.")
            object.__setattr__(self, name, x)

    def resolved(self, robot, scenario: Scenario) -> "CampaignSpec":
        """A copy with every None replaced by its default for ``robot`` and ``scenario``."""
        from ftc_pin.model.payload import rated_payload

        T = scenario.duration
        nv = robot.nv
        changes: dict[str, Any] = {}
        if self.fault_onset is None:
            changes["fault_onset"] = (0.2 * T, 0.6 * T)
        if self.force_onset is None:
            changes["force_onset"] = (0.1 * T, 0.5 * T)
        if self.payloads is None:
            r = float(rated_payload(robot))
            changes["payloads"] = (0.0, 0.5 * r, r)
        base_force = scenario.external_force
        if self.force_magnitude is None:
            mag = 0.0 if base_force is None else float(np.linalg.norm(base_force.force))
            changes["force_magnitude"] = (0.0, 2.0 * mag)
        if self.bias_scale is None:
            bias = [f for f in scenario.faults if isinstance(f, BiasFault)]
            if bias:
                changes["bias_scale"] = tuple(2.0 * np.abs(np.broadcast_to(bias[0].bias, (nv,))))
            else:
                limits = scenario.saturation.resolve(robot)
                changes["bias_scale"] = tuple(0.1 * limits)
        spec = dataclasses.replace(self, **changes)
        scales = cast(tuple[float, ...], spec.bias_scale)   # resolved: never None
        if len(scales) not in (1, nv):
            raise InvalidParameter(f"bias_scale has {len(scales)} entries; the arm "
                                   f"has {nv} joints.")
        return spec

    def as_dict(self) -> dict:
        """The fields as a JSON/TOML-ready dict (tuples as lists)."""
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in dataclasses.asdict(self).items()}


@dataclass(frozen=True)
class Sample:
    """The parameters of one campaign sample (see the module docstring).

    Attributes:
        id: sample id (0 … runs − 1).
        fault_kind: a :data:`CAMPAIGN_FAULT_KINDS` name.
        fault_joint: the joint hit, or "all".
        fault_onset, fault_end: [s] (end inf for LOE, bias and permanent faults).
        permanent: a float or lock-in-place fault that never ends.
        fault_magnitude: m in [0, 1].
        fault_value: α (LOE), ũ on the hit joint(s) [N·m] (bias; the first hit
            joint's for "all"), ±1 (hard-over direction); 0 otherwise.
        direction: ±1 sign drawn for bias and hard-over.
        payload_kg: plant payload [kg].
        force_n: end-effector force magnitude [N]; force_onset [s].
        initial_error: perturbation of e1(0), shape (nv,) [rad].
    """

    id: int
    fault_kind: str
    fault_joint: str
    fault_onset: float
    fault_end: float
    fault_magnitude: float
    fault_value: float
    direction: float
    payload_kg: float
    force_n: float
    force_onset: float
    initial_error: tuple[float, ...]
    permanent: bool = False

    @property
    def transient(self) -> bool:
        """A fault that ends during the run (recovery is measured after it)."""
        return self.fault_kind in ("lock_in_place", "float", "hard_over") and not self.permanent


def uniform_draw(u: float, bounds) -> float:
    """Map a unit sample u in [0, 1) linearly onto bounds = (lo, hi)."""
    lo, hi = bounds
    return float(lo + (hi - lo) * u)


def choice_draw(u: float, items):
    """Pick one of items with a unit sample u in [0, 1) (equal shares; u = 1 gives the last)."""
    return items[min(int(u * len(items)), len(items) - 1)]
