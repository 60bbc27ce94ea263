"""What ``ftc-pin tune`` may move for each controller: the tuning space it declares.

Every registered controller declares its space once, in its own module, with its registration
(``register_controller(..., tuning_space=...)``, :func:`ftc_pin.control.registry.tuning_space`),
so the optimiser (:mod:`ftc_pin.studies.tune`) treats every controller alike.

A space is a list of named **decision variables** (:class:`TuningVariable`) with bounds and a
scale, and the map from a decision vector x (one entry per variable) to a
:class:`~ftc_pin.control.gains.GainSet`:

* a **log-scale** variable is log10 of a multiplier of the base value: value = base · 10^x, so
  x = 0 is the base setting exactly (a multiplication by 1.0), and a per-joint gain keeps its
  shape across joints;
* a **linear** variable is the value itself (its start is the base value).

Two kinds of spaces ship:

* :class:`GainSetSpace`, the paper's three laws: multipliers of the GainSet's K10, K20 (all),
  K11, K21 (FTBCESO, when positive), the ESO bandwidth ω (BCESO, FTBCESO), the funnel's μ∞ and
  κf, and β ∈ [0.2, 0.9] (FTBCESO, linear) — the space ``ftc-pin tune`` has always searched;
* :class:`RuleSpace`, a baseline: multipliers of the constants of the controller's own
  :class:`~ftc_pin.control.baselines.tuning_rule.TuningRule` (ωn's multiplier, ζ, the ADRC's
  observer ratio, the sliding modes' disturbance fraction and boundary layer), stored in the
  GainSet under the controller's name (:meth:`GainSet.with_rule`), which the builder reads
  (:meth:`GainSet.rule_for`). The rule stays the one definition of every baseline's
  parameters; tuning only changes its constants.

Variables flagged ``funnel`` change the funnel — the output constraint every controller is
measured against, not a property of one law. A comparison of tuned controllers
(:func:`ftc_pin.studies.tuned_league.tune_against_tuned`) leaves them out, so that no controller wins
by relaxing its own specification.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ftc_pin.control.baselines.tuning_rule import TuningRule
from ftc_pin.control.gains import GainSet
from ftc_pin.exceptions import InvalidParameter

#: GainSet fields a :class:`GainSetSpace` variable may name (per joint or scalar)
GAIN_FIELDS = ("k10", "k20", "k11", "k21", "eso_bandwidth")
#: Funnel fields a :class:`GainSetSpace` variable may name
FUNNEL_FIELDS = ("mu_inf", "decay")
#: TuningRule fields a :class:`RuleSpace` variable may name
RULE_FIELDS = tuple(f.name for f in dataclasses.fields(TuningRule))


@dataclass(frozen=True)
class TuningVariable:
    """One decision variable.

    Attributes:
        name: the quantity it moves (a GainSet or Funnel field, or a TuningRule field).
        low, high: bounds of x (finite, low < high; a log-scale variable's box holds x = 0,
            the base setting).
        log_scale: x is log10 of a multiplier of the base value (else x is the value itself).
        funnel: it changes the funnel every controller is measured against (module docstring).
    """

    name: str
    low: float
    high: float
    log_scale: bool = True
    funnel: bool = False

    def __post_init__(self):
        if not (np.isfinite(self.low) and np.isfinite(self.high) and self.low < self.high):
            raise InvalidParameter(f"bounds of {self.name} must be finite with low < high, "
                                   f"got ({self.low}, {self.high}).")


@dataclass(frozen=True)
class TunedGain(TuningVariable):
    """A variable of :class:`GainSetSpace`: a GainSet field, a Funnel field, or ``beta``."""

    def __post_init__(self):
        allowed = GAIN_FIELDS + FUNNEL_FIELDS + ("beta",)
        if self.name not in allowed:
            raise InvalidParameter(f"cannot tune '{self.name}'; choose from "
                                   + ", ".join(allowed) + ".")
        super().__post_init__()
        if self.name in FUNNEL_FIELDS and not self.funnel:
            object.__setattr__(self, "funnel", True)


class TuningSpace:
    """A controller's tuning space (module docstring); subclasses give the three methods."""

    def variables(self, base: GainSet) -> tuple[TuningVariable, ...]:
        """The decision variables around the base setting ``base``."""
        raise NotImplementedError

    def apply(self, base: GainSet, variables: Sequence[TuningVariable], x) -> GainSet:
        """The GainSet at decision vector ``x`` (x = :meth:`start` gives ``base``)."""
        raise NotImplementedError

    def start(self, base: GainSet, variables: Sequence[TuningVariable]) -> np.ndarray:
        """The decision vector of the base setting (0 for every log-scale variable)."""
        return np.zeros(len(variables))


class GainSetSpace(TuningSpace):
    """The paper's gain space for ``kind`` ("bc", "bceso", "ftbceso"; module docstring)."""

    def __init__(self, kind: str):
        self.kind = str(kind)

    def variables(self, base: GainSet) -> tuple[TuningVariable, ...]:
        """K10, K20, (K11, K21, β), (ω), μ∞, κf for this law (module docstring)."""
        f = base.funnel
        mu_hi = min(0.6, math.log10(0.5 * f.mu0 / f.mu_inf))
        space = [TunedGain("k10", -1.0, 1.0), TunedGain("k20", -1.0, 1.0)]
        if self.kind == "ftbceso":
            for name in ("k11", "k21"):
                if np.all(np.asarray(getattr(base, name)) > 0):
                    space.append(TunedGain(name, -1.0, 1.0))
            space.append(TunedGain("beta", 0.2, 0.9, log_scale=False))
        if self.kind != "bc":
            space.append(TunedGain("eso_bandwidth", -1.0, 1.0))
        if mu_hi > -0.6:
            space.append(TunedGain("mu_inf", -0.6, mu_hi))
        space.append(TunedGain("decay", -0.6, 0.6))
        return tuple(space)

    def apply(self, base: GainSet, variables: Sequence[TuningVariable], x) -> GainSet:
        """``base`` with each named GainSet or Funnel field moved by its entry of ``x``."""
        gains: dict[str, Any] = {}      # GainSet fields
        funnel: dict[str, float] = {}   # Funnel fields
        for var, xi in zip(variables, np.asarray(x, dtype=float)):
            if var.name in FUNNEL_FIELDS:
                funnel[var.name] = float(getattr(base.funnel, var.name)) * 10.0 ** float(xi)
            elif var.name == "beta":
                gains["beta"] = float(xi) if not var.log_scale else base.beta * 10.0 ** float(xi)
            elif var.name in GAIN_FIELDS:
                value = np.asarray(getattr(base, var.name), dtype=float)
                gains[var.name] = value * 10.0 ** float(xi) if var.log_scale else np.full_like(
                    value, float(xi))
            else:
                raise InvalidParameter(f"the paper's gain space has no variable '{var.name}'.")
        if funnel:
            gains["funnel"] = dataclasses.replace(base.funnel, **funnel)
        return dataclasses.replace(base, **gains)

    def start(self, base: GainSet, variables: Sequence[TuningVariable]) -> np.ndarray:
        """0 for every log-scale variable, the base β for a linear β."""
        return np.array([float(base.beta) if (v.name == "beta" and not v.log_scale) else 0.0
                         for v in variables])


class RuleSpace(TuningSpace):
    """A baseline's space: multipliers of the constants of its TuningRule (module docstring).

    Args:
        controller: the registry name whose rule the GainSet carries (``GainSet.rules``).
        variables: :class:`TuningVariable` s naming TuningRule fields (log scale: x = 0 is the
            base GainSet's rule for ``controller``, the default rule unless tuned before).
    """

    def __init__(self, controller: str, variables: Sequence[TuningVariable]):
        self.controller = str(controller)
        self._variables = tuple(variables)
        for v in self._variables:
            if v.name not in RULE_FIELDS:
                raise InvalidParameter(f"'{v.name}' is not a constant of the tuning rule; "
                                       "choose from " + ", ".join(RULE_FIELDS) + ".")
            if v.log_scale and not v.low <= 0.0 <= v.high:
                raise InvalidParameter(f"the box of {v.name} ({v.low}, {v.high}) must hold "
                                       "x = 0, the default rule.")

    def variables(self, base: GainSet) -> tuple[TuningVariable, ...]:
        """The declared variables (the same whatever ``base``)."""
        return self._variables

    def apply(self, base: GainSet, variables: Sequence[TuningVariable], x) -> GainSet:
        """``base`` whose rule for the controller has each named constant moved by ``x``."""
        rule = base.rule_for(self.controller)
        values: dict[str, float] = {}
        for var, xi in zip(variables, np.asarray(x, dtype=float)):
            if var.name not in RULE_FIELDS:
                raise InvalidParameter(f"'{var.name}' is not a constant of the tuning rule.")
            values[var.name] = (float(getattr(rule, var.name)) * 10.0 ** float(xi)
                                if var.log_scale else float(xi))
        return base.with_rule(self.controller, dataclasses.replace(rule, **values))

    def start(self, base: GainSet, variables: Sequence[TuningVariable]) -> np.ndarray:
        """0 for every log-scale variable, the rule's value for a linear one."""
        rule = base.rule_for(self.controller)
        return np.array([0.0 if v.log_scale else float(getattr(rule, v.name))
                         for v in variables])


def decade(name: str) -> TuningVariable:
    """A log-scale variable spanning a decade either way of the base value (x ∈ [−1, 1])."""
    return TuningVariable(name, -1.0, 1.0)


__all__ = ["FUNNEL_FIELDS", "GAIN_FIELDS", "RULE_FIELDS", "GainSetSpace", "RuleSpace",
           "TunedGain", "TuningSpace", "TuningVariable", "decade"]
