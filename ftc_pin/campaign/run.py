"""Running a campaign: executors, the resumable CSV table, the summary and plots."""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

from ftc_pin._outputs import atomic_write, write_text, writing_into
from ftc_pin.campaign.campaign import Campaign
from ftc_pin.campaign.envelope import fault_summary, paired_comparison, write_envelope
from ftc_pin.campaign.executors import ProgressBar, check_run_options, prestart_pool, run_dask, run_pool
from ftc_pin.campaign.league import write_league
from ftc_pin.campaign.table import (
    CampaignError,
    read_table,
    repair_tail,
    summarize,
    write_parquet,
    write_plots,
    write_rows,
)
from ftc_pin.provenance import PROVENANCE_FILE, write_provenance

logger = logging.getLogger(__name__)


def run_chunk(campaign: Campaign, sample_ids: Sequence[int]) -> list[dict]:
    """Task function of every executor (module level: picklable)."""
    return campaign.run_samples(list(sample_ids))


def plan_chunks(sample_ids: Sequence[int], batch_size: int, workers: int) -> list[list[int]]:
    """Split ``sample_ids`` into tasks of at most ``batch_size`` samples that shrink at the end.

    Each task takes ``ceil(remaining / (2 * workers))`` samples, capped at ``batch_size``
    (guided scheduling): full tasks while much remains, then smaller ones, the last of a
    single sample, so that when the samples run out no worker waits for another's long task
    (with equal tasks of 5 paper-arm samples, one worker idled up to a second at the end).
    Every id appears once, in order.

    Args:
        sample_ids: the samples to run, in order.
        batch_size: the most samples in one task (>= 1).
        workers: how many workers take tasks (>= 1).
    """
    ids = list(sample_ids)
    per = 2 * max(1, int(workers))
    chunks: list[list[int]] = []
    i = 0
    while i < len(ids):
        size = min(int(batch_size), -(-(len(ids) - i) // per))
        chunks.append(ids[i:i + size])
        i += size
    return chunks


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
                 league_command: str | None = None) -> CampaignResult:
    """Run (or resume) ``campaign`` into ``out_dir``.

    Executors: ``scheduler`` ("tcp://HOST:PORT") or ``client`` (a
    ``distributed.Client``, e.g. on a ``LocalCluster``): tasks on the Dask
    cluster, whose scheduler re-runs the tasks of a worker that dies; else
    ``workers`` > 1: a local process pool (workers forked from this process or from
    a warm fork server, :mod:`~ftc_pin.campaign.executors`); else this process.
    The samples to run go out as tasks of at most ``campaign.batch_size`` samples,
    smaller towards the end (:func:`plan_chunks`).

    Writes ``DIR/campaign.json`` (the description and its fingerprint),
    ``DIR/runs.csv`` (appended as tasks finish; rewritten sorted at the end),
    and when the campaign is complete ``DIR/summary.json``, the plots
    ``DIR/ise_by_controller.png``, ``DIR/violation_rate_vs_magnitude.png`` and
    ``DIR/diagnosis_confusion.png``
    (``plots``), and ``DIR/runs.parquet`` (``parquet``; needs pyarrow).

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
        league_command: the command line the league table names (with ftbceso and another
            controller, DIR/league.md, league.json and league.png are written).

    Returns:
        :class:`CampaignResult` (check ``complete``; ``unfinished`` lists sample ids).

    Raises:
        CampaignError: DIR holds a different campaign, an option needs a missing
            package (checked before any run), or no scheduler answers.
        MujocoImportError: on the MuJoCo plant, MuJoCo cannot import the arm (checked
            before any file is written or any sample runs: :meth:`Campaign.check_plants`).
    """
    check_run_options(parquet=parquet, scheduler=scheduler if client is None else None)
    campaign.check_plants()     # an arm MuJoCo cannot import is refused before any file or run
    if workers > 1 and scheduler is None and client is None:
        prestart_pool()         # a fork server (if one is needed) warms up while this sets up
    start = time.perf_counter()
    out = Path(out_dir)
    with writing_into(out, "campaign", names=CAMPAIGN_FILES, resume=True) as folder:
        return _run(campaign, out, folder, start, workers=workers, scheduler=scheduler,
                    client=client, progress=progress, retries=retries, parquet=parquet,
                    plots=plots, on_chunk=on_chunk, league_command=league_command)


#: The files a campaign writes into its folder (declared before any run).
CAMPAIGN_FILES = ("campaign.json", "runs.csv", "summary.json", "runs.parquet",
                  "ise_by_controller.png", "violation_rate_vs_magnitude.png", "envelope.png",
                  "diagnosis_confusion.png",
                  "league.json", "league.md", "league.png", PROVENANCE_FILE)


def _run(campaign: Campaign, out: Path, folder, start: float, *, workers, scheduler, client,
         progress, retries, parquet, plots, on_chunk, league_command) -> CampaignResult:
    out.mkdir(parents=True, exist_ok=True)
    columns = campaign.columns()
    table = out / "runs.csv"
    _check_description(campaign, out)
    repair_tail(table)
    if table.is_file():
        folder.record(table, grows=True)
    done_rows = read_table(table, columns) if table.is_file() else []
    beyond = max((r["sample"] for r in done_rows), default=-1)
    if beyond >= campaign.runs:
        raise CampaignError(f"{table} already holds samples up to {beyond}: run with "
                            f"--runs {beyond + 1} or more, or use a new --out.")
    have = {(r["sample"], r["controller"]) for r in done_rows}
    pending = [i for i in range(campaign.runs)
               if any((i, k) not in have for k in campaign.controllers)]
    if done_rows:
        # keep one copy of every finished run (a resumed partial task may repeat a few)
        done_rows = _unique(done_rows)
        if pending:
            logger.info("resuming %s: %d samples done, %d to run", out,
                        campaign.runs - len(pending), len(pending))
    if not table.is_file() or table.stat().st_size == 0:
        write_rows(table, columns, [], header=True)
        folder.record(table, grows=True)     # appended to as tasks finish
    local_pool = workers > 1 and scheduler is None and client is None
    chunks = plan_chunks(pending, campaign.batch_size, workers if local_pool else 1)
    total_runs = len(pending) * len(campaign.controllers)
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

    if chunks and local_pool:
        errors = run_pool(run_chunk, campaign, chunks, record, workers=workers,
                          retries=retries, started=start_progress)
    elif chunks and (scheduler is not None or client is not None):
        errors = run_dask(run_chunk, campaign, chunks, record, scheduler=scheduler,
                          client=client, retries=retries, started=start_progress)
    else:
        start_progress()
        for chunk in chunks:
            record(run_chunk(campaign, chunk))
    if bar is not None:
        bar.close()
    rows = sorted(_unique(done_rows + new_rows), key=_sort_key(campaign))
    unfinished = sorted({i for i in range(campaign.runs)
                         if any((i, k) not in have for k in campaign.controllers)})
    # rewrite the table sorted (atomically), so it is the same whatever ran it
    atomic_write(table, lambda tmp: write_rows(tmp, columns, rows, header=True))
    folder.record(table, grows=True)
    parquet_path = None
    if not unfinished:
        summary = summarize(rows, campaign.controllers)
        summary.update({"campaign_fingerprint": campaign.fingerprint(), "rows": len(rows),
                        "by_fault_kind": fault_summary(rows, campaign.controllers),
                        "paired_vs_bc": (paired_comparison(rows, campaign.controllers)
                                         if "bc" in campaign.controllers else {})})
        write_text(out / "summary.json", json.dumps(summary, indent=2, default=_json_float))
        if parquet:
            parquet_path = write_parquet(rows, columns, out / "runs.parquet")
        written = [table, out / "campaign.json", out / "summary.json"]
        if parquet_path is not None:
            written.append(parquet_path)
        if plots:
            written += write_plots(rows, campaign, out)
            written.append(write_envelope(rows, campaign, out))
        ran = any(r["status"] != "error" for r in rows)   # an all-error campaign has no league
        if ran and "ftbceso" in campaign.controllers and len(campaign.controllers) > 1:
            summary["league"] = write_league(
                rows, campaign.controllers, out, reference="ftbceso",
                duration=campaign.scenario.duration,
                title=f"{campaign.robot.label()}: {campaign.runs} sampled fault scenarios, "
                      f"seed {campaign.seed}",
                command=league_command or f"ftc-pin campaign … --runs {campaign.runs} "
                                          f"--seed {campaign.seed}")
            write_text(out / "summary.json", json.dumps(summary, indent=2, default=_json_float))
            written += [out / n for n in ("league.json", "league.md", "league.png")
                        if (out / n).is_file()]
        write_provenance(out, written, settings={"law": "default (Recovery(): every recovery "
                                                        "mechanism on)",
                                                 "campaign": campaign.describe(),
                                                 "fingerprint": campaign.fingerprint()})
    else:
        logger.warning("campaign incomplete: samples %s unfinished", unfinished)
    return CampaignResult(rows=rows, unfinished=unfinished, table=table, parquet=parquet_path,
                          wall_time=time.perf_counter() - start, new_runs=len(new_rows),
                          errors=errors)


def _sort_key(campaign: Campaign):
    order = {k: i for i, k in enumerate(campaign.controllers)}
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


def _check_description(campaign: Campaign, out: Path) -> None:
    path = out / "campaign.json"
    fp = campaign.fingerprint()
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
    write_text(path, json.dumps({"fingerprint": fp, "campaign": campaign.describe()}, indent=2,
                                default=str))
