"""How sure a league is: bootstrap intervals of a median, and paired tests on the same samples.

A league's median ISE comes from a few hundred sampled faults; two controllers run on the
*same* samples, so their comparison is paired. This module gives each median a percentile
bootstrap interval and each controller a paired test against the reference, with the league's
own rule for a lost run: a diverged or failed run scores ISE = ∞ (:func:`run_score`), and a
median with more than half of its resample lost is ∞.

* **Interval of the median** (Efron & Tibshirani, *An Introduction to the Bootstrap*, 1993,
  ch. 13, the percentile interval): resample the runs with replacement ``resamples`` times, take
  each resample's median by the league's quantile rule, and report the (1 − level)/2 and
  (1 + level)/2 quantiles of those medians. Seeded: the same rows give the same interval.
* **Paired tests** against the reference controller, per sample: wins (strictly lower score),
  losses, ties. The *sign test* (an exact binomial test of wins against losses, p = ½; ties
  dropped) needs no finite scores, so a divergence counts as the loss it is. The *Wilcoxon
  signed-rank test* on log(ISE / ISE_ref) uses the samples where both runs finished with a
  positive ISE (Wilcoxon, Biometrics Bulletin 1(6), 1945; scipy's exact or normal form).
  Both are two-sided. Each p-value answers one question on one league; comparing many
  controllers, a reader divides the level by their number (Bonferroni) — the page says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ftc_pin.exceptions import InvalidParameter
from ftc_pin.sim.degenerate import FINISHED

#: the level of every interval unless asked otherwise
LEVEL = 0.95
#: bootstrap resamples: the 2.5 % and 97.5 % quantiles of 4000 medians move by < 1 % of the
#: interval's width from one seed to the next on a 200-run league
RESAMPLES = 4000
#: the fewest finished pairs the Wilcoxon test is given (fewer: None)
MIN_PAIRS = 6


@dataclass(frozen=True)
class Interval:
    """A median and its percentile bootstrap interval [low, high] at ``level`` (∞ = lost)."""

    median: float
    low: float
    high: float
    level: float
    runs: int


@dataclass(frozen=True)
class PairedTest:
    """``controller`` against ``reference`` on the samples both ran.

    Attributes:
        samples: paired samples.
        wins, losses, ties: samples where the controller scored lower, higher, the same.
        sign_p: two-sided exact sign test of wins against losses (1.0 with none of either).
        wilcoxon_p: two-sided Wilcoxon signed-rank test on log(ISE/ISE_ref) over the samples
            where both finished with ISE > 0 (None with fewer than MIN_PAIRS of them).
        median_ratio: the median of ISE/ISE_ref over those samples (None without any).
    """

    controller: str
    reference: str
    samples: int
    wins: int
    losses: int
    ties: int
    sign_p: float
    wilcoxon_p: float | None
    median_ratio: float | None


def run_score(row, column) -> float:
    """A run's ``column`` as the league scores it: ∞ for a run that did not finish (a loss)."""
    if row["status"] not in FINISHED:      # a degenerate run is scored as it ran
        return math.inf
    value = row.get(column)
    return math.inf if value is None else float(value)


def quantile_with_losses(values: np.ndarray, q: float) -> float:
    """Numpy's linear quantile, but ∞ whenever an infinite value takes part (a lost run)."""
    v = np.sort(values)
    if not v.size:
        return math.inf
    pos = q * (v.size - 1)
    lo, hi = int(math.floor(pos)), int(math.ceil(pos))
    if not math.isfinite(v[hi]):
        return math.inf
    return float(v[lo] + (v[hi] - v[lo]) * (pos - lo))


def medians_with_losses(values: np.ndarray) -> np.ndarray:
    """The median of each row of ``values`` (shape (k, n)), ∞ when an ∞ takes part."""
    v = np.sort(values, axis=1)
    n = v.shape[1]
    lo, hi = v[:, (n - 1) // 2], v[:, n // 2]
    with np.errstate(invalid="ignore"):
        mid = lo + (hi - lo) * 0.5
    return np.where(np.isfinite(hi), mid, math.inf)


def median_interval(values: Sequence[float] | np.ndarray, *, level: float = LEVEL,
                    resamples: int = RESAMPLES, seed: int = 0) -> Interval:
    """The median of ``values`` (∞ = a lost run) and its percentile bootstrap interval."""
    if not 0.0 < level < 1.0:
        raise InvalidParameter(f"level = {level!r}: an interval's level is in (0, 1), e.g. 0.95.")
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return Interval(math.inf, math.inf, math.inf, level, 0)
    median = float(medians_with_losses(x[None, :])[0])
    rng = np.random.default_rng(seed)
    boots = medians_with_losses(x[rng.integers(0, x.size, size=(resamples, x.size))])
    low, high = np.quantile(boots, [(1.0 - level) / 2.0, (1.0 + level) / 2.0], method="lower")
    return Interval(median, float(low), float(high), level, int(x.size))


def paired_test(rows: Sequence[dict], controller: str, reference: str,
                column: str = "ise") -> PairedTest:
    """The paired comparison of ``controller`` with ``reference`` on campaign ``rows``."""
    from scipy import stats

    mine = {r["sample"]: run_score(r, column) for r in rows if r["controller"] == controller}
    ref = {r["sample"]: run_score(r, column) for r in rows if r["controller"] == reference}
    common = sorted(set(mine) & set(ref))
    a = np.array([mine[s] for s in common])
    b = np.array([ref[s] for s in common])
    wins, losses = int(np.sum(a < b)), int(np.sum(a > b))
    ties = len(common) - wins - losses
    sign_p = float(stats.binomtest(wins, wins + losses, 0.5).pvalue) if wins + losses else 1.0
    both = np.isfinite(a) & np.isfinite(b) & (a > 0.0) & (b > 0.0)
    ratios = a[both] / b[both]
    wilcoxon_p = None
    if np.count_nonzero(ratios != 1.0) >= MIN_PAIRS:
        wilcoxon_p = float(stats.wilcoxon(np.log(ratios), zero_method="wilcox").pvalue)
    return PairedTest(controller, reference, len(common), wins, losses, ties, sign_p, wilcoxon_p,
                      float(np.median(ratios)) if ratios.size else None)


def league_uncertainty(rows: Sequence[dict], controllers: Sequence[str], reference: str, *,
                       column: str = "ise", level: float = LEVEL,
                       seed: int = 0) -> dict[str, tuple[Interval, PairedTest | None]]:
    """Each controller's interval of the median ``column``, and its paired test.

    The test is None for the reference itself, and when the reference did not run.
    """
    ran = {r["controller"] for r in rows}
    out: dict[str, tuple[Interval, PairedTest | None]] = {}
    for c in controllers:
        values = [run_score(r, column) for r in rows if r["controller"] == c]
        test = paired_test(rows, c, reference, column) if c != reference and reference in ran \
            else None
        out[c] = (median_interval(values, level=level, seed=seed), test)
    return out
