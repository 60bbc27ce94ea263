"""The arm's gain setting (:class:`GainSet`): what every controller of the registry is built from.

For the paper's three laws it is the gain table of Remark 7 (BC's (k10, k20); BCESO inherits
them and adds the ESO; FTBCESO keeps BCESO's and adds k11, k21, β). The funnel in it is the
output constraint every controller is measured against, and the ESO bandwidth the observer that
runs beside every controller. Baselines derive their own parameters from the model and this
setting by their documented rules (:mod:`ftc_pin.control.registry`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ftc_pin._validation import broadcast, number, per_joint, positive_scalar
from ftc_pin.control.baselines.tuning_rule import DEFAULT_RULE, TuningRule
from ftc_pin.control.funnel import Funnel
from ftc_pin.control.observer import ObserverGains
from ftc_pin.control.recovery import Recovery
from ftc_pin.control.registry import build_controller
from ftc_pin.exceptions import InvalidGain, InvalidParameter, InvalidType


@dataclass(frozen=True)
class GainSet:
    """One set of gains for every controller, respecting Remark 7 for the paper's three.

    Attributes:
        k10, k20: BC gains (per joint or scalar): K10 [1/s], K20 [N·m·s/rad].
        k11, k21, beta: FTBCESO's fractional terms.
        eso_bandwidth: ω of the ESO [rad/s].
        funnel: the performance funnel.
        smoothing: ε of sig_ε.
        z_weight: Λ of the cross term (1 = the paper's law; see BacksteppingGains).
        rules: per-controller constants of the baselines' tuning rule, as sorted
            ``(name, TuningRule)`` pairs (a ``{name: TuningRule}`` mapping is accepted);
            a controller not named uses the default rule (:meth:`rule_for`). Empty unless
            ``ftc-pin tune`` tuned a baseline (docs/baselines.md, "Tuned against tuned").
    """

    k10: np.ndarray | float = 10.0
    k20: np.ndarray | float = 10.0
    k11: np.ndarray | float = 2.0
    k21: np.ndarray | float = 2.0
    beta: float = 0.5
    eso_bandwidth: np.ndarray | float = 50.0
    funnel: Funnel = field(default_factory=Funnel)
    smoothing: float = 1e-3
    z_weight: np.ndarray | float = 1.0
    rules: tuple = ()

    def __post_init__(self):
        # Validate eagerly so a bad gain fails where it is written.
        pairs = self.rules.items() if isinstance(self.rules, dict) else self.rules
        try:
            pairs = tuple((str(n), r) for n, r in pairs)
        except (TypeError, ValueError):
            raise InvalidType(f"rules must be (name, TuningRule) pairs or a mapping, got "
                              f"{self.rules!r}.") from None
        for n, r in pairs:
            if not isinstance(r, TuningRule):
                raise InvalidType(f"rules['{n}'] must be a TuningRule, got {type(r).__name__}.")
        if len({n for n, _ in pairs}) != len(pairs):
            raise InvalidParameter(f"rules names a controller twice: {[n for n, _ in pairs]}.")
        object.__setattr__(self, "rules", tuple(sorted(pairs, key=lambda p: p[0])))
        if not isinstance(self.funnel, Funnel):
            raise InvalidType(f"funnel must be a Funnel, got {type(self.funnel).__name__}.")
        for name in ("k10", "k20", "z_weight"):
            per_joint(name, getattr(self, name), positive=True)
        for name in ("k11", "k21"):
            per_joint(name, getattr(self, name), nonnegative=True)
        beta = number("beta", self.beta, error=InvalidGain)
        if not (0.0 < beta < 1.0):
            raise InvalidGain(f"beta must be in (0, 1) (32), got {self.beta!r}.")
        positive_scalar("smoothing", self.smoothing, error=InvalidGain)
        ObserverGains(self.eso_bandwidth)

    def check_joints(self, nv: int) -> None:
        """Raise unless every per-joint gain is a scalar or has nv entries."""
        for name in ("k10", "k20", "k11", "k21", "eso_bandwidth", "z_weight"):
            broadcast(name, np.asarray(getattr(self, name), dtype=float), nv)

    def rule_for(self, name: str) -> TuningRule:
        """The tuning rule of controller ``name`` (the default rule unless ``rules`` names it)."""
        for n, r in self.rules:
            if n == name:
                return r
        return DEFAULT_RULE

    def with_rule(self, name: str, rule: TuningRule) -> "GainSet":
        """A copy whose controller ``name`` uses ``rule`` (the others' rules unchanged)."""
        kept = tuple((n, r) for n, r in self.rules if n != name)
        return dataclasses.replace(self, rules=kept + ((str(name), rule),))

    def controller(self, kind: str, model, *, recovery: Recovery | None = None):
        """Build the registered controller ``kind`` (e.g. "ftbceso") for ``model``.

        ``recovery``: default all mechanisms on; ``Recovery.strict()`` is the paper's law.
        """
        return build_controller(kind, model, self, recovery=recovery)

    def as_dict(self) -> dict:
        """JSON-friendly view (lists for arrays; "rules" only when a controller has its own)."""
        def conv(x):
            return np.asarray(x).tolist()
        f = self.funnel
        return {"k10": conv(self.k10), "k20": conv(self.k20), "k11": conv(self.k11),
                "k21": conv(self.k21), "beta": self.beta,
                "eso_bandwidth": conv(self.eso_bandwidth), "smoothing": self.smoothing,
                "z_weight": conv(self.z_weight),
                "funnel": {"mu0": f.mu0, "mu_inf": f.mu_inf, "decay": f.decay,
                           "sigma_lower": conv(f.sigma_lower),
                           "sigma_upper": conv(f.sigma_upper)},
                **({"rules": {n: r.as_dict() for n, r in self.rules}} if self.rules else {})}
