"""Running a campaign: the executors and the resumable CSV table; then its reporters."""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, NamedTuple, Sequence

from ftc_pin._outputs import write_text, writing_into
from ftc_pin.campaign.campaign import Campaign
from ftc_pin.campaign.executors import (
    ProgressBar,
    check_run_options,
    plan_chunks,
    prestart_pool,
    run_chunk,
    run_dask,
    run_pool,
)
from ftc_pin.campaign.reporters import Reporter, default_reporters, law_label
from ftc_pin.campaign.table import CampaignError, close_table, open_table, write_rows
from ftc_pin.provenance import PROVENANCE_FILE, write_provenance

logger = logging.getLogger(__name__)


@dataclass
class CampaignResult:
    """What :func:`run_campaign` did.

    Attributes:
        rows: every finished row (sorted by sample, then controller order).
        unfinished: ids of the samples with a missing run (killed tasks).
        table: path of the CSV; parquet: path of the Parquet file or None.
        wall_time: seconds spent; new_runs: runs computed in this call
            (resumed ones excluded).
        errors: task-level failures (message per chunk) of this call.
    """

    rows: list
    unfinished: list
    table: Path
    parquet: Path | None
    wall_time: float
    new_runs: int
    errors: list = field(default_factory=list)

    @property
    def complete(self) -> bool:
        """True when every sample of the campaign has all its runs."""
        return not self.unfinished

    def runs_per_second(self) -> float:
        """Throughput of this call [runs/s]: new runs over wall time (inf for zero wall time)."""
        return self.new_runs / self.wall_time if self.wall_time > 0 else math.inf


def run_campaign(campaign: Campaign, out_dir, *, workers: int = 1, scheduler: str | None = None,
                 client=None, progress: bool | Callable[[int, int], None] = False,
                 retries: int = 1, parquet: bool = False, plots: bool = True,
                 on_chunk: Callable[[list], None] | None = None,
                 league_command: str | None = None,
                 reporters: Reporter | None = None) -> CampaignResult:
    """Run (or resume) ``campaign`` into ``out_dir``.

    Executors: ``scheduler`` ("tcp://HOST:PORT") or ``client`` (a
    ``distributed.Client``, e.g. on a ``LocalCluster``): tasks on the Dask
    cluster, whose scheduler re-runs the tasks of a worker that dies; else
    ``workers`` > 1: a local process pool (workers forked from this process or from
    a warm fork server, :mod:`~ftc_pin.campaign.executors`); else this process.
    The samples to run go out as tasks of at most ``campaign.batch_size`` samples,
    smaller towards the end (:func:`~ftc_pin.campaign.executors.plan_chunks`).

    Writes ``DIR/campaign.json`` (the description and its fingerprint) and
    ``DIR/runs.csv`` (appended as tasks finish; rewritten sorted at the end). When the
    campaign is complete, ``DIR/runs.parquet`` (``parquet``; needs pyarrow), and its
    ``reporters`` turn the rows into ``DIR/summary.json`` and their files
    (:mod:`~ftc_pin.campaign.reporters`; by default the summary, the paired comparison with
    BC, ``ise_by_controller.png``, ``violation_rate_vs_magnitude.png``,
    ``diagnosis_confusion.png`` and ``envelope.png`` when ``plots``, and the league against
    FTBCESO), all recorded in ``DIR/provenance.json``.

    Args:
        campaign: the :class:`Campaign`.
        out_dir: DIR; if it holds rows of the same campaign they are kept and
            only the missing runs are computed (resume; a larger ``runs`` extends
            the campaign, since sample i does not depend on the number of samples).
        workers: local worker processes.
        scheduler: address of a Dask scheduler.
        client: a ``distributed.Client`` (instead of ``scheduler``).
        progress: True for a progress bar on stderr, or a callable(done, total).
        retries: how many times a task is re-run: on the local pool after its
            worker died (the pool is restarted), on Dask after it failed.
        parquet: also write the table as Parquet.
        plots: write the summary plots.
        on_chunk: called in this process with each finished task's rows.
        league_command: the command line the default league names (with ftbceso and another
            controller, DIR/league.md, league.json and league.png are written).
        reporters: what the complete campaign's rows become
            (:class:`~ftc_pin.campaign.reporters.Reporter`); default
            :func:`~ftc_pin.campaign.reporters.default_reporters` naming ``league_command``.

    Returns:
        :class:`CampaignResult` (check ``complete``; ``unfinished`` lists sample ids).

    Raises:
        CampaignError: DIR holds a different campaign, an option needs a missing
            package (checked before any run), or no scheduler answers.
        MujocoImportError: on the MuJoCo plant, MuJoCo cannot import the arm (checked
            before any file is written or any sample runs: :meth:`Campaign.check_plants`).
    """
    check_run_options(parquet=parquet, scheduler=scheduler if client is None else None)
    identity = _Identity.of(campaign)
    campaign.check_plants()     # an arm MuJoCo cannot import is refused before any file or run
    if workers > 1 and scheduler is None and client is None:
        prestart_pool()         # a fork server (if one is needed) warms up while this sets up
    start = time.perf_counter()
    out = Path(out_dir)
    if reporters is None:
        reporters = default_reporters(command=league_command)
    with writing_into(out, "campaign", names=CAMPAIGN_FILES, resume=True) as folder:
        result = _run(campaign, identity, out, folder, start, workers=workers,
                      scheduler=scheduler, client=client, progress=progress, retries=retries,
                      parquet=parquet, on_chunk=on_chunk)
        if result.complete:
            _report(result, campaign, identity, out, reporters, plots=plots)
        else:
            logger.warning("campaign incomplete: samples %s unfinished", result.unfinished)
        result.wall_time = time.perf_counter() - start
        return result


#: The files a campaign writes into its folder (declared before any run).
CAMPAIGN_FILES = ("campaign.json", "runs.csv", "summary.json", "runs.parquet",
                  "ise_by_controller.png", "violation_rate_vs_magnitude.png", "envelope.png",
                  "diagnosis_confusion.png",
                  "league.json", "league.md", "league.png", PROVENANCE_FILE)


class _Identity(NamedTuple):
    """What a campaign's files say about it, read from it once before any run."""

    columns: list            # the CSV columns
    controllers: tuple       # in the table's order
    fingerprint: str
    description: dict        # Campaign.describe()
    law: str                 # the provenance record's law label

    @classmethod
    def of(cls, campaign: Campaign) -> "_Identity":
        return cls(campaign.columns(), tuple(campaign.controllers), campaign.fingerprint(),
                   campaign.describe(), law_label(campaign.recovery()))


def _run(campaign: Campaign, identity: _Identity, out: Path, folder, start: float, *, workers,
         scheduler, client, progress, retries, parquet, on_chunk) -> CampaignResult:
    """Run the campaign's missing samples into DIR/runs.csv; the rows, sorted, and what is left."""
    out.mkdir(parents=True, exist_ok=True)
    columns, controllers, runs = identity.columns, identity.controllers, campaign.runs
    table = out / "runs.csv"
    _check_description(identity, out)
    done_rows = open_table(table, columns)
    folder.record(table, grows=True)        # appended to as tasks finish
    beyond = max((r["sample"] for r in done_rows), default=-1)
    if beyond >= runs:
        raise CampaignError(f"{table} already holds samples up to {beyond}: run with "
                            f"--runs {beyond + 1} or more, or use a new --out.")
    have = {(r["sample"], r["controller"]) for r in done_rows}
    pending = [i for i in range(runs) if any((i, k) not in have for k in controllers)]
    if done_rows:
        # keep one copy of every finished run (a resumed partial task may repeat a few)
        done_rows = _unique(done_rows)
        if pending:
            logger.info("resuming %s: %d samples done, %d to run", out, runs - len(pending),
                        len(pending))
    local_pool = workers > 1 and scheduler is None and client is None
    total_runs = len(pending) * len(controllers)
    bar = None
    new_rows: list = []
    errors: list = []

    def start_progress():   # after the pool's workers are forked: tqdm starts a thread
        nonlocal bar
        if progress is True:
            bar = ProgressBar(total_runs)

    def record(rows):
        fresh = [r for r in rows if (r["sample"], r["controller"]) not in have]
        write_rows(table, columns, fresh, header=False)
        for r in fresh:
            have.add((r["sample"], r["controller"]))
        new_rows.extend(fresh)
        if bar is not None:
            bar.update(len(rows))
        elif callable(progress):
            progress(len(new_rows), total_runs)
        if on_chunk is not None:
            on_chunk(rows)

    chunks = plan_chunks(pending, campaign.batch_size, workers if local_pool else 1)
    if chunks and local_pool:
        errors = run_pool(run_chunk, campaign, chunks, record, workers=workers,
                          retries=retries, started=start_progress)
    elif chunks and (scheduler is not None or client is not None):
        errors = run_dask(run_chunk, campaign, chunks, record, scheduler=scheduler,
                          client=client, retries=retries, started=start_progress,
                          label=identity.fingerprint)
    else:
        start_progress()
        for chunk in chunks:
            record(run_chunk(campaign, chunk))
    if bar is not None:
        bar.close()
    rows = sorted(_unique(done_rows + new_rows), key=_sort_key(controllers))
    unfinished = sorted({i for i in range(runs) if any((i, k) not in have for k in controllers)})
    parquet_path = close_table(table, columns, rows, parquet=(out / "runs.parquet"
                                                              if parquet and not unfinished
                                                              else None))
    folder.record(table, grows=True)
    return CampaignResult(rows=rows, unfinished=unfinished, table=table, parquet=parquet_path,
                          wall_time=time.perf_counter() - start, new_runs=len(new_rows),
                          errors=errors)


def _report(result: CampaignResult, campaign: Campaign, identity: _Identity, out: Path,
            reporters: Reporter, *, plots: bool) -> None:
    """Hand a complete campaign's rows to its reporters; summary.json and the provenance record."""
    reported = reporters(result.rows, campaign, out, plots=plots)
    write_text(out / "summary.json", json.dumps(reported.summary, indent=2, default=_json_float))
    written = [result.table, out / "campaign.json", out / "summary.json"]
    if result.parquet is not None:
        written.append(result.parquet)
    written += reported.files
    write_provenance(out, written, settings={"law": identity.law,
                                             "campaign": identity.description,
                                             "fingerprint": identity.fingerprint})


def _sort_key(controllers: Sequence[str]):
    order = {k: i for i, k in enumerate(controllers)}
    return lambda r: (r["sample"], order[r["controller"]])


def _unique(rows: list) -> list:
    seen, out = set(), []
    for r in rows:
        key = (r["sample"], r["controller"])
        if key not in seen:
            seen.add(key)
            out.append(r)
    return out


def _json_float(x):
    return str(x)


def _check_description(identity: _Identity, out: Path) -> None:
    path = out / "campaign.json"
    fp = identity.fingerprint
    if path.is_file():
        try:
            old = json.loads(path.read_text()).get("fingerprint")
        except json.JSONDecodeError:
            old = None
        if old != fp:
            raise CampaignError(
                f"{out} holds another campaign (fingerprint {str(old)[:12]}…, this one "
                f"{fp[:12]}…): use a new --out, or delete {path} and runs.csv to start over.")
    elif (out / "runs.csv").is_file():
        raise CampaignError(f"{out}/runs.csv exists without campaign.json: use a new --out.")
    write_text(path, json.dumps({"fingerprint": fp, "campaign": identity.description}, indent=2,
                                default=str))


__all__ = ["CAMPAIGN_FILES", "CampaignResult", "plan_chunks", "run_campaign", "run_chunk"]
