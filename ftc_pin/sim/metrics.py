"""Performance indices of a run (56)–(57) and Theorem 1's finite-time bound (38)–(39).

ISE (56) and IAE (57) are *sums over samples* (the paper's 1 ms samples), not
integrals: ISE = Σ_k e1(k)ᵀ e1(k), IAE = Σ_k Σ_i |e1i(k)|, over the samples
with t0 ≤ t_k ≤ t1 (paper: 2–30 s). Table 3 does not state units (docs/design.md
§3.10): ftc_pin reports e1 in rad and in degrees.

**ESO fidelity** (how well the ESO does what Figs. 7–8 show), per joint i, over
the metrics window minus the first :data:`FIDELITY_SETTLE` seconds after each
stage switch (:func:`fidelity_mask`):

* disturbance: RMS(Δd̂_i − Δd_i) / RMS(Δd_i), with Δd̂ = −M x̂3 (Fig. 8);
  0 is a perfect estimate, 1 is as bad as estimating Δd̂ = 0;
* position: RMS(x̂1_i − x1_i) / RMS(x1_i − mean x1_i) (Fig. 7), the estimate's
  error against the joint's own swing (what a plot of x1 and x̂1 shows).

For a sinusoid and its copy delayed by τ both are 2|sin(ωτ/2)| (the test's
closed form): a delay of 0.3 s on the paper's 0.1 Hz reference gives 0.19.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass

import numpy as np

from ftc_pin._validation import broadcast, given, number
from ftc_pin.exceptions import InvalidParameter, InvalidType
from ftc_pin.sim.result import SimResult

#: Seconds skipped after each stage switch in the ESO-fidelity index [s]: the transient
#: of a step in Δd through an ESO of bandwidth ≳ 30 rad/s (triple pole, ~8/ω to settle).
FIDELITY_SETTLE = 0.3

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class RunMetrics:
    """Summary of one run over a window.

    Attributes:
        window: (t0, t1) [s].
        ise, iae: (56), (57) with e1 in rad (sums over samples).
        ise_deg, iae_deg: the same with e1 in degrees.
        max_abs_error: max_k,i |e1i| in the window [rad].
        funnel_violations: number of exit episodes (whole run).
        funnel_violation_samples: samples outside the funnel (whole run).
        saturation_time: time any joint's |u| exceeded u_m [s].
        control_effort: Σ_k ‖u_k‖² dt in the window [N²·m²·s].
        max_abs_torque: max |τ| applied in the window [N·m].
        eso_rms_error: RMS of (ESO estimate − true Δd) in the window [N·m].
        torque_variation: Σ_k Σ_i |u_{k+1,i} − u_{k,i}| of the command in the window [N·m]
            (its total variation: chattering shows here first).
        eso_fidelity: per joint, RMS(Δd̂ − Δd) / RMS(Δd) (module docstring), shape (nv,).
        eso_position_fidelity: per joint, RMS(x̂1 − x1) / RMS(x1 − mean x1), shape (nv,).
        fidelity_settle: seconds skipped after each stage switch for the two above [s].
    """

    window: tuple
    ise: float
    iae: float
    ise_deg: float
    iae_deg: float
    max_abs_error: float
    funnel_violations: int
    funnel_violation_samples: int
    saturation_time: float
    control_effort: float
    max_abs_torque: float
    eso_rms_error: float
    torque_variation: float
    eso_fidelity: tuple = ()
    eso_position_fidelity: tuple = ()
    fidelity_settle: float = FIDELITY_SETTLE

    def as_dict(self) -> dict:
        """JSON-friendly dict (tuples as lists)."""
        d = asdict(self)
        d["window"] = list(self.window)
        d["eso_fidelity"] = list(self.eso_fidelity)
        d["eso_position_fidelity"] = list(self.eso_position_fidelity)
        return d


def ise(e: np.ndarray) -> float:
    """Σ_k e(k)ᵀ e(k) (56); e shape (T, nv)."""
    return float(np.sum(np.square(e)))


def iae(e: np.ndarray) -> float:
    """Σ_k Σ_i |e_i(k)| (57); e shape (T, nv)."""
    return float(np.sum(np.abs(e)))


def normalised_rms_error(estimate: np.ndarray, truth: np.ndarray, *,
                         centred: bool = False) -> np.ndarray:
    """RMS(estimate − truth) / RMS(truth) per column (shape (T, n) → (n,)).

    With ``centred`` the denominator is RMS(truth − mean truth) (the signal's swing).
    A column whose denominator is 0 gives inf (or nan for a perfect estimate of it).
    """
    estimate = np.asarray(estimate, dtype=float)
    truth = np.asarray(truth, dtype=float)
    if estimate.shape != truth.shape or estimate.ndim != 2 or estimate.shape[0] == 0:
        raise InvalidParameter(f"estimate and truth must be non-empty (T, n) arrays of one shape, "
                               f"got {estimate.shape} and {truth.shape}.")
    ref = truth - truth.mean(axis=0) if centred else truth
    num = np.sqrt(np.mean(np.square(estimate - truth), axis=0))
    den = np.sqrt(np.mean(np.square(ref), axis=0))
    with np.errstate(divide="ignore", invalid="ignore"):
        return num / den


def fidelity_mask(t: np.ndarray, window, stage_starts=(), settle: float = FIDELITY_SETTLE) -> np.ndarray:
    """Samples with t0 ≤ t ≤ t1 and not within ``settle`` s after a stage start (t_s ≤ t < t_s + settle)."""
    t = np.asarray(t, dtype=float)
    tol = 1e-9
    mask = (t >= window[0] - tol) & (t <= window[1] + tol)
    for ts in stage_starts:
        mask &= ~((t >= float(ts) - tol) & (t < float(ts) + settle - tol))
    return mask


def eso_fidelity(result: SimResult, window=(2.0, 30.0), stage_starts=(),
                 settle: float = FIDELITY_SETTLE) -> tuple[np.ndarray, np.ndarray]:
    """(disturbance fidelity, position fidelity) per joint, each shape (nv,) (module docstring).

    Args:
        result: a finished run.
        window: (t0, t1) [s].
        stage_starts: stage switch times [s] (``[s.start for s in scenario.stages]``).
        settle: seconds skipped after each switch [s].

    Returns:
        nan per joint when no sample is left (a window shorter than the settle time): the
        index is undefined there, never a plausible 0.
    """
    a = result.arrays
    mask = fidelity_mask(a["t"], window, stage_starts, settle)
    if not mask.any():   # a window shorter than the settle time: the index is undefined, not 0
        logger.info("no samples left for the ESO fidelity in %s after skipping %g s after each "
                    "stage start %s: reported as nan", tuple(window), settle, tuple(stage_starts))
        nan = np.full(result.nv, np.nan)
        return nan, nan.copy()
    dist = normalised_rms_error(a["disturbance_estimate"][mask], a["disturbance"][mask])
    pos = normalised_rms_error(a["x_hat"][mask, 0, :], a["position"][mask], centred=True)
    return dist, pos


def run_metrics(result: SimResult, window=(2.0, 30.0), *, stage_starts=(),
                settle: float = FIDELITY_SETTLE, cut_to_run: bool = False) -> RunMetrics:
    """Compute :class:`RunMetrics` of ``result`` over ``window`` = (t0, t1) [s].

    ``stage_starts`` and ``settle`` [s] are those of :func:`eso_fidelity`. The window must
    lie inside the run (0 <= t0 < t1 <= its end, to half a step) and hold at least two
    samples. With ``cut_to_run`` (a scenario's own window on a run shorter than it) a window
    that ends after the run is cut to the run's end instead, with a warning; the metrics
    always report the window they were computed on (never the one asked).

    Raises:
        InvalidType: ``result`` is not a SimResult, or ``window`` is not a pair of numbers.
        InvalidParameter: a negative, non-finite, reversed or empty window, or one that
            is not inside the run (the message gives the run's span).
    """
    if not isinstance(result, SimResult):
        raise InvalidType(f"run_metrics needs a SimResult (from simulate), got {given(result)}.")
    t = result.arrays["t"]
    end = float(result.metadata.get("duration", t[-1]))
    span = f"the run spans 0 to {end:g} s"
    try:
        t0, t1 = metrics_window(window)
    except InvalidParameter as exc:
        raise type(exc)(f"{str(exc).rstrip('.')}; {span}.") from None
    diverged = result.divergence is not None
    slack = 0.5 * float(result.dt)
    inside = f"choose a window (t0, t1) with 0 <= t0 < t1 <= {end:g}"
    if t0 >= end - slack:
        raise InvalidParameter(f"metrics window ({t0:g}, {t1:g}) s starts at or after the run's "
                               f"end: {span}; {inside}.")
    if t1 > end + slack:
        if not cut_to_run:
            raise InvalidParameter(f"metrics window ({t0:g}, {t1:g}) s ends after the run: "
                                   f"{span}; {inside}.")
        if not diverged:
            logger.warning("metrics window (%g, %g) s ends after the run (%g s): the metrics "
                           "cover (%g, %g) s", t0, t1, end, t0, end)
            t1 = end
    if not diverged and int(result.window_mask(t0, t1).sum()) < 2:
        raise InvalidParameter(f"metrics window ({t0:g}, {t1:g}) s holds fewer than 2 samples "
                               f"of the run (dt = {result.dt:g} s): {span}; choose a window at "
                               "least one step long.")
    if diverged:
        return _diverged_metrics(result, (t0, t1), settle)
    mask = result.window_mask(t0, t1)
    e = result.arrays["e"][mask]
    e_deg = np.degrees(e)
    u = result.arrays["u"][mask]
    est_err = (result.arrays["disturbance_estimate"][mask] - result.arrays["disturbance"][mask])
    fid_d, fid_x = eso_fidelity(result, (t0, t1), stage_starts, settle)
    return RunMetrics(
        window=(t0, t1),
        ise=ise(e), iae=iae(e), ise_deg=ise(e_deg), iae_deg=iae(e_deg),
        max_abs_error=float(np.abs(e).max()),
        funnel_violations=len(result.funnel_violations()),
        funnel_violation_samples=int(result.arrays["outside"].sum()),
        saturation_time=float(result.arrays["saturated"].any(axis=1).sum() * result.dt),
        control_effort=float(np.sum(np.square(u)) * result.dt),
        max_abs_torque=float(np.abs(result.arrays["tau"][mask]).max()),
        eso_rms_error=float(np.sqrt(np.mean(np.square(est_err)))),
        torque_variation=float(np.abs(np.diff(u, axis=0)).sum()),
        eso_fidelity=tuple(float(x) for x in fid_d),
        eso_position_fidelity=tuple(float(x) for x in fid_x),
        fidelity_settle=float(settle),
    )


def metrics_window(window) -> tuple[float, float]:
    """``window`` as (t0, t1) [s] with 0 <= t0 < t1, both finite.

    Raises:
        InvalidType: not a pair of numbers (a scalar, a string, three entries).
        InvalidParameter: negative, not finite, or t0 >= t1.
    """
    if isinstance(window, (str, bytes, dict)) or np.ndim(window) != 1 or len(window) != 2:
        raise InvalidType(f"the metrics window must be a pair (t0, t1) of times [s], got "
                          f"{given(window)}.")
    t0, t1 = (number(f"metrics window[{i}]", x, low=0.0, unit="s") for i, x in enumerate(window))
    if not t0 < t1:
        raise InvalidParameter(f"the metrics window must have t0 < t1, got ({t0:g}, {t1:g}) s.")
    return t0, t1


#: A run saturated longer than this share of its simulated time gets a warning.
SATURATION_WARN_FRACTION = 0.5


def result_warnings(result: SimResult, metrics: "RunMetrics") -> list[str]:
    """Sentences about what makes ``result``'s metrics mean little (empty when nothing does).

    * saturated (some joint at its effort limit) for more than
      :data:`SATURATION_WARN_FRACTION` of the simulated time: the scenario asks more
      torque than the actuators give, so the tracking indices measure the limits,
      not the controller.
    """
    out = []
    t = result.arrays["t"]
    simulated = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    if simulated > 0 and metrics.saturation_time > SATURATION_WARN_FRACTION * simulated:
        out.append(f"{result.controller} saturated {metrics.saturation_time:.3g} s of "
                   f"{simulated:.3g} s ({100 * metrics.saturation_time / simulated:.0f} %): the "
                   "scenario asks more torque than the actuators give, so its error indices "
                   "measure the limits (check the effort limits, the end-effector and the "
                   "disturbances)")
    return out


def _diverged_metrics(result: SimResult, window: tuple[float, float], settle: float) -> RunMetrics:
    """A diverged run: every error index is inf (no plausible number for a lost run).

    The counts (funnel exits, saturation time) cover the part that was simulated.
    """
    inf = float("inf")
    return RunMetrics(
        window=window, ise=inf, iae=inf, ise_deg=inf, iae_deg=inf, max_abs_error=inf,
        funnel_violations=len(result.funnel_violations()),
        funnel_violation_samples=int(result.arrays["outside"].sum()),
        saturation_time=float(result.arrays["saturated"].any(axis=1).sum() * result.dt),
        control_effort=inf, max_abs_torque=inf, eso_rms_error=inf, torque_variation=inf,
        eso_fidelity=(inf,) * result.nv, eso_position_fidelity=(inf,) * result.nv,
        fidelity_settle=float(settle))


@dataclass(frozen=True)
class FiniteTimeBound:
    """Theorem 1 evaluated for given gains and a model.

    Attributes:
        kappa1: min{λmin(K10), λmin((K20 − ½I) M⁻¹)} (min over the sampled M).
        kappa2: min{λmin(K11), λmin(K21 M^(−(1+β)/2))}.
        phi: φ = ½ sup ‖Δd‖² [N²·m²] (or ½ ε² with the ESO, (49)).
        residual: (38): V ≤ min{φ/((1−θ0)κ1), (φ/((1−θ0)κ2))^(2/(1+β))}.
        settling_time: T_r − t0 from Lemma 1 (3) with a1 = κ1, a2 = κ2,
            b = (1+β)/2 [s]; inf when κ1 or κ2 ≤ 0.
        theta0: θ0 used.
    """

    kappa1: float
    kappa2: float
    phi: float
    residual: float
    settling_time: float
    theta0: float


def finite_time_bound(gains, model, *, configurations, disturbance_bound: float,
                      initial_lyapunov: float, theta0: float = 0.5) -> FiniteTimeBound:
    """Theorem 1's κ1, κ2, residual set (38) and finite time (39).

    The printed (39) has typos (a missing κ1 in the first term; exponents
    (1+β)/2 and 1−β where Lemma 1 with b = (1+β)/2 gives (1−β)/2). This uses
    Lemma 1 (3) directly with a1 = κ1, a2 = κ2, b = (1+β)/2, from which (39)
    is derived:

    T ≤ max{ 2/(θ0 κ1 (1−β)) ln((θ0 κ1 V0^((1−β)/2) + κ2)/κ2),
             2/(κ1 (1−β)) ln((κ1 V0^((1−β)/2) + θ0 κ2)/(θ0 κ2)) }.

    Args:
        gains: BacksteppingGains (FTBCESO's; κ2 = 0 for BC/BCESO).
        model: the controller's model (for M).
        configurations: configurations where M is sampled, shape (K, nq).
        disturbance_bound: sup ‖Δd‖ [N·m] (φ = ½ bound²).
        initial_lyapunov: V2(e(t0)) (40).
        theta0: θ0 in (0, 1).
    """
    if not (0 < theta0 < 1):
        raise InvalidParameter(f"theta0 must be in (0, 1), got {theta0}.")
    nv = model.nv
    K10 = broadcast("k10", gains.k10, nv)
    K20 = broadcast("k20", gains.k20, nv)
    K11 = broadcast("k11", gains.k11, nv)
    K21 = broadcast("k21", gains.k21, nv)
    beta = gains.beta
    k1 = float(K10.min())
    k2 = float(K11.min())
    for q in np.atleast_2d(configurations):
        M = model.mass_matrix(q)
        Minv = np.linalg.inv(M)
        k1 = min(k1, float(np.min(np.linalg.eigvals(np.diag(K20 - 0.5) @ Minv).real)))
        w, V = np.linalg.eigh(M)
        M_pow = V @ np.diag(w ** (-(1 + beta) / 2)) @ V.T
        k2 = min(k2, float(np.min(np.linalg.eigvals(np.diag(K21) @ M_pow).real)))
    phi = 0.5 * float(disturbance_bound) ** 2
    if k1 <= 0 or k2 <= 0:
        return FiniteTimeBound(k1, k2, phi, np.inf, np.inf, theta0)
    residual = min(phi / ((1 - theta0) * k1), (phi / ((1 - theta0) * k2)) ** (2 / (1 + beta)))
    V0 = max(float(initial_lyapunov), 0.0)
    p = V0 ** ((1 - beta) / 2)
    c = 2.0 / (1 - beta)
    t_a = c / (theta0 * k1) * np.log((theta0 * k1 * p + k2) / k2)
    t_b = c / k1 * np.log((k1 * p + theta0 * k2) / (theta0 * k2))
    return FiniteTimeBound(k1, k2, phi, residual, float(max(t_a, t_b)), theta0)
