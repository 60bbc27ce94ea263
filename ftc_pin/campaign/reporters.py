"""What a finished campaign's rows are turned into: the summary, the figures, the league.

:func:`~ftc_pin.campaign.run.run_campaign` runs the samples and keeps the table
(``runs.csv``); when every sample has its runs it hands the rows to each of its reporters in
turn. A reporter is any callable ``reporter(rows, campaign, out, plots=...)`` returning a
:class:`Reported`: the keys it adds to ``summary.json`` and the files it wrote into ``out``
(recorded in ``provenance.json``). The reporters here are the published ones, each with the
controller it measures against as a parameter:

- :class:`Summary`: per-controller statistics and the per-fault-kind breakdown;
- :class:`PairedComparison`: every controller against a baseline on the same samples;
- :class:`SummaryPlots` and :class:`Envelope`: the figures (only when ``plots``);
- :class:`League`: the league table against a reference controller, with intervals.

:func:`default_reporters` is the set the ``campaign`` command writes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple, Protocol

from ftc_pin.campaign.campaign import Campaign
from ftc_pin.campaign.envelope import fault_summary, paired_comparison, write_envelope
from ftc_pin.campaign.league import write_league
from ftc_pin.campaign.table import summarize, write_plots
from ftc_pin.control.recovery import Recovery


class Reported(NamedTuple):
    """What one reporter gave: ``summary.json`` keys and the files it wrote."""

    summary: dict
    files: list


class Reporter(Protocol):
    """Turns a complete campaign's rows into summary keys and files in ``out``."""

    def __call__(self, rows: list, campaign: Campaign, out: Path, *, plots: bool) -> Reported:
        """Report on ``rows`` (every run of ``campaign``) into the folder ``out``."""
        ...


@dataclass(frozen=True)
class Summary:
    """Per-controller statistics, the fingerprint, the row count and the per-fault-kind breakdown.

    :func:`~ftc_pin.campaign.table.summarize` and :func:`~ftc_pin.campaign.envelope.fault_summary`.
    """

    def __call__(self, rows: list, campaign: Campaign, out: Path, *, plots: bool) -> Reported:
        """The summary keys; no file of its own (``summary.json`` is the campaign's)."""
        summary = summarize(rows, campaign.controllers)
        summary.update({"campaign_fingerprint": campaign.fingerprint(), "rows": len(rows),
                        "by_fault_kind": fault_summary(rows, campaign.controllers)})
        return Reported(summary, [])


@dataclass(frozen=True)
class PairedComparison:
    """Every controller against ``baseline`` on the same samples, as ``paired_vs_<baseline>``.

    Empty when the campaign did not run the baseline.
    """

    baseline: str = "bc"

    def __call__(self, rows: list, campaign: Campaign, out: Path, *, plots: bool) -> Reported:
        """The paired comparison (:func:`~ftc_pin.campaign.envelope.paired_comparison`)."""
        paired = (paired_comparison(rows, campaign.controllers, baseline=self.baseline)
                  if self.baseline in campaign.controllers else {})
        return Reported({f"paired_vs_{self.baseline}": paired}, [])


@dataclass(frozen=True)
class SummaryPlots:
    """The summary figures (:func:`~ftc_pin.campaign.table.write_plots`).

    ``ise_by_controller.png``, ``violation_rate_vs_magnitude.png`` and ``diagnosis_confusion.png``.
    """

    def __call__(self, rows: list, campaign: Campaign, out: Path, *, plots: bool) -> Reported:
        """The summary figures, when ``plots``."""
        return Reported({}, write_plots(rows, campaign, out) if plots else [])


@dataclass(frozen=True)
class Envelope:
    """``envelope.png``: success rate against fault magnitude and duration.

    :func:`~ftc_pin.campaign.envelope.write_envelope`.
    """

    def __call__(self, rows: list, campaign: Campaign, out: Path, *, plots: bool) -> Reported:
        """The envelope figure, when ``plots``."""
        return Reported({}, [write_envelope(rows, campaign, out)] if plots else [])


@dataclass(frozen=True)
class League:
    """``league.md``, ``league.json`` and ``league.png`` against ``reference``, under ``league``.

    Written (whatever ``plots`` says) when the campaign ran ``reference`` and another
    controller and at least one run simulated. The figure and the table name ``command``
    (default: the campaign's runs and seed) as :func:`~ftc_pin.campaign.league.write_league`
    publishes it: no folder of the machine that made it.
    """

    reference: str = "ftbceso"
    command: str | None = None

    def __call__(self, rows: list, campaign: Campaign, out: Path, *, plots: bool) -> Reported:
        """The league, or nothing when there is nothing to rank against ``reference``."""
        ran = any(r["status"] != "error" for r in rows)   # an all-error campaign has no league
        if not (ran and self.reference in campaign.controllers and len(campaign.controllers) > 1):
            return Reported({}, [])
        command = (self.command if self.command is not None
                   else f"ftc-pin campaign … --runs {campaign.runs} --seed {campaign.seed}")
        table = write_league(
            rows, campaign.controllers, out, reference=self.reference,
            duration=campaign.scenario.duration,
            title=f"{campaign.robot.label()}: {campaign.runs} sampled fault scenarios, "
                  f"seed {campaign.seed}",
            command=command)
        files = [out / n for n in ("league.json", "league.md", "league.png") if (out / n).is_file()]
        return Reported({"league": table}, files)


@dataclass(frozen=True)
class Reporters:
    """An ordered set of reporters; the summary keys merge in this order."""

    reporters: tuple = field(default_factory=tuple)

    def __call__(self, rows: list, campaign: Campaign, out: Path, *, plots: bool) -> Reported:
        """Each reporter in turn; their keys merged, their files listed."""
        summary: dict = {}
        files: list = []
        for reporter in self.reporters:
            got = reporter(rows, campaign, out, plots=plots)
            summary.update(got.summary)
            files += got.files
        return Reported(summary, files)


def default_reporters(*, command: str | None = None, reference: str = "ftbceso",
                      baseline: str = "bc") -> Reporters:
    """What ``ftc-pin campaign`` writes.

    The summary, the comparison with ``baseline``, the figures, the envelope and the league
    against ``reference`` (naming ``command``).
    """
    return Reporters((Summary(), PairedComparison(baseline), SummaryPlots(), Envelope(),
                      League(reference, command)))


#: The law label of a campaign's provenance record, for the default mechanisms.
DEFAULT_LAW = "default (Recovery(): every recovery mechanism on)"


def law_label(recovery: Recovery) -> str:
    """The law a campaign ran, as its provenance record names it.

    The default mechanisms are :data:`DEFAULT_LAW`; any other set is named by the fields
    that differ from the default (``Recovery(accommodate_effectiveness=True, ...)``).
    """
    default = Recovery().as_dict()
    changed = {k: v for k, v in recovery.as_dict().items() if default.get(k) != v}
    if not changed:
        return DEFAULT_LAW
    return "Recovery(" + ", ".join(f"{k}={v!r}" for k, v in changed.items()) + ")"


__all__ = ["DEFAULT_LAW", "Envelope", "League", "PairedComparison", "Reported", "Reporter",
           "Reporters", "Summary", "SummaryPlots", "default_reporters", "law_label"]

