"""One run as a result whatever happened: finished, diverged, or not started.

Campaigns, tuning and the CLI run many controllers and must keep every result:
a run that diverges is a *result* (status, time and cause, its metrics marked
infinite so that no plausible number stands for it), never an exception that
throws the other runs away.
"""

from __future__ import annotations

from dataclasses import dataclass

from ftc_pin.exceptions import FtcPinError, one_line  # noqa: F401  (re-exported)
from ftc_pin.sim.degenerate import FINISHED  # noqa: F401  (re-exported)
from ftc_pin.sim.metrics import RunMetrics, run_metrics
from ftc_pin.sim.result import SimResult

STATUSES = ("ok", "degenerate", "diverged", "error")


@dataclass
class RunOutcome:
    """What one run gave.

    Attributes:
        status: "ok", "degenerate" (finished, but saturated, out of range or diagnosing
            faults never injected: :mod:`ftc_pin.sim.degenerate`), "diverged" or "error"
            (the set-up failed, e.g. Remark 2).
        metrics: :class:`~ftc_pin.sim.metrics.RunMetrics`; for a diverged run the error
            indices are inf (see :func:`~ftc_pin.sim.metrics.run_metrics`); None for "error".
        message: one line: why the run is degenerate, diverged or could not start ("" for
            "ok").
        diverged_at: time of divergence [s], or None.
        result: the time series (up to the divergence for a diverged run) when kept.
    """

    status: str
    metrics: RunMetrics | None = None
    message: str = ""
    diverged_at: float | None = None
    result: SimResult | None = None

    @property
    def diverged(self) -> bool:
        """True for a run that diverged."""
        return self.status == "diverged"


def run_outcome(controller, scenario, plant=None, *, keep_result: bool = False,
                engine: str = "auto", check_initial_funnel: bool = True,
                diagnosis=None) -> RunOutcome:
    """Simulate one run and wrap it as a :class:`RunOutcome` (never raises FtcPinError).

    Args:
        controller: as :func:`~ftc_pin.sim.simulator.simulate`.
        scenario: as :func:`~ftc_pin.sim.simulator.simulate`.
        plant: as :func:`~ftc_pin.sim.simulator.simulate`.
        engine: as :func:`~ftc_pin.sim.simulator.simulate`.
        check_initial_funnel: as :func:`~ftc_pin.sim.simulator.simulate`.
        keep_result: keep the SimResult in the outcome (memory: T × ~20 nv floats).
        diagnosis: as :func:`~ftc_pin.sim.simulator.simulate` (None: its default).
    """
    from ftc_pin.sim.simulator import simulate

    try:
        extra = {} if diagnosis is None else {"diagnosis": diagnosis}
        result = simulate(controller, scenario, plant, engine=engine,
                          check_initial_funnel=check_initial_funnel, on_divergence="record",
                          **extra)
    except FtcPinError as exc:
        return failed_outcome(exc)
    metrics = run_metrics(result, scenario.metrics_window, cut_to_run=True,
                          stage_starts=[s.start for s in scenario.stages])
    kept = result if keep_result else None
    divergence = result.divergence
    if divergence is not None:
        return RunOutcome("diverged", metrics=metrics, message=divergence.message,
                          diverged_at=divergence.t, result=kept)
    if result.degenerate:
        return RunOutcome("degenerate", metrics=metrics, message=result.degenerate, result=kept)
    return RunOutcome("ok", metrics=metrics, result=kept)


def failed_outcome(exc: BaseException) -> RunOutcome:
    """An "error" outcome for an exception that kept a run from starting or finishing."""
    return RunOutcome("error", message=one_line(exc))


