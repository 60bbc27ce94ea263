"""Executors of a campaign's tasks: a local process pool or a Dask cluster; the options check.

A task is ``task(campaign, sample_ids) -> rows`` (module-level, so picklable);
``record(rows)`` is called in the calling process as each task finishes. No
job queue of our own: ``concurrent.futures.ProcessPoolExecutor`` locally,
``distributed`` on a cluster, whose scheduler re-runs the tasks of a worker that dies.
:func:`check_run_options` fails before any run when an option needs a package that is
missing or an address that is not one.

The local pool's workers are forked from the calling process when that is safe
(:func:`fork_is_safe`: Linux, and no thread but the calling main one), so they start with
everything it has loaded — ftc_pin, Pinocchio, numba, the arm's model; otherwise from a fork
server that preloaded the compiled loop (:mod:`ftc_pin.campaign.warm`).
"""

from __future__ import annotations

import functools
import logging
import sys
import threading
import time
from typing import Callable, Sequence

from ftc_pin._progress import progress_bar
from ftc_pin.campaign.campaign import Campaign
from ftc_pin.exceptions import CampaignError, SchedulerUnavailable

logger = logging.getLogger(__name__)

#: [s] how long to try reaching a Dask scheduler (distributed's default is 30 s)
SCHEDULER_CONNECT_TIMEOUT = 4.0

#: the campaign's progress bar: ``ProgressBar(total_runs)``, then ``update(n)``, ``close()``
ProgressBar = functools.partial(progress_bar, desc="campaign", unit="run")


def run_chunk(campaign: Campaign, sample_ids: Sequence[int]) -> list[dict]:
    """Task function of every executor (module level: picklable): ``campaign``'s rows of the samples."""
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


def check_run_options(*, parquet: bool = False, scheduler: str | None = None) -> None:
    """Fail now, before any run, if an option needs a package that is missing.

    Args:
        parquet: Parquet output asked (needs pyarrow).
        scheduler: Dask scheduler address asked (needs distributed; must parse
            as ``tcp://HOST:PORT``). It is not contacted here.

    Raises:
        CampaignError: naming the missing package and how to install it, or the
            malformed address.
    """
    if parquet:
        try:
            import pyarrow  # noqa: F401
            import pyarrow.parquet  # noqa: F401
        except ImportError as exc:
            raise CampaignError(f"Parquet output (--parquet) needs pyarrow, which cannot be "
                                f"imported ({exc}): pip install 'ftc-pin[parquet]', or drop "
                                "--parquet (runs.csv holds the same table).") from None
    if scheduler is not None:
        _parse_scheduler(scheduler)


def _parse_scheduler(address: str):
    """``distributed.comm`` parse of a scheduler address; CampaignError if not one."""
    try:
        from distributed.comm import parse_address
        from distributed.comm.addressing import parse_host_port
    except ImportError as exc:
        raise CampaignError(f"a Dask scheduler (--scheduler) needs distributed, which cannot "
                            f"be imported ({exc}): pip install 'ftc-pin[cluster]'.") from None
    try:
        scheme, location = parse_address(str(address))
        if scheme in ("tcp", "tls"):
            parse_host_port(location)
    except (ValueError, TypeError) as exc:
        raise CampaignError(f"--scheduler {address!r} is not a Dask scheduler address ({exc}): "
                            "give it as tcp://HOST:PORT (a `dask scheduler` prints its "
                            "address when it starts).") from None
    return scheme, location


def connect_scheduler(address: str, timeout: float = SCHEDULER_CONNECT_TIMEOUT):
    """A ``distributed.Client`` on ``address``, or one CampaignError within ``timeout`` + 2 s.

    ``Client(timeout=)`` bounds the TCP connection but not the handshake: where
    another server listens (an HTTP server) it waited forever, and a ``ws://``
    address answered by a non-websocket server raised tornado's error. The
    connection is made in a daemon thread given a wall-clock deadline; every
    failure is one line naming the address.

    Raises:
        SchedulerUnavailable: nothing listens there, something that is not a Dask
            scheduler answers, or no handshake completes in time.
    """
    from distributed import Client

    box: dict = {}

    def connect():
        try:
            box["client"] = Client(address, timeout=timeout)
        except BaseException as exc:  # noqa: BLE001 - reported below, in the caller's thread
            box["error"] = exc

    thread = threading.Thread(target=connect, name="ftc-pin-dask-connect", daemon=True)
    thread.start()
    thread.join(timeout + 2.0)
    if thread.is_alive():
        raise SchedulerUnavailable(f"something listens at {address}, but no Dask scheduler handshake "
                            f"completed within {timeout + 2.0:g} s (another kind of server?): give "
                            "the address a `dask scheduler` printed (tcp://HOST:8786).")
    exc = box.get("error")
    if isinstance(exc, (OSError, TimeoutError)):
        raise SchedulerUnavailable(
            f"no Dask scheduler answers at {address} ({_first_line(exc)}): start one there "
            "(`dask scheduler`, then `dask worker ADDRESS` on each machine), or check the "
            "host and port.") from None
    if exc is not None:
        raise SchedulerUnavailable(f"{address} did not answer as a Dask scheduler ({type(exc).__name__}: "
                            f"{_first_line(exc)}): give the address a `dask scheduler` printed "
                            "(tcp://HOST:8786).") from None
    return box["client"]


def _first_line(exc: BaseException) -> str:
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    return lines[0][:160] if lines else type(exc).__name__


def fork_is_safe() -> bool:
    """True when this process may fork the pool's workers itself.

    Forking copies one thread; a lock another thread held at that moment stays locked in the
    child. So: Linux (macOS's system libraries are not fork-safe), called from the main thread,
    and no other Python thread (a progress bar's monitor, a Dask client, a notebook kernel's
    channels). Threads of C libraries are not counted: OpenBLAS stops its own at a fork
    (``pthread_atfork``), and ftc_pin runs no numba parallel code.
    """
    import multiprocessing

    return (sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()
            and threading.current_thread() is threading.main_thread()
            and threading.active_count() == 1)


def _pool_context(multiprocessing):
    """Workers forked from this process when :func:`fork_is_safe`; else from a fork server.

    The fork server is a fresh single-threaded process (safe to fork, unlike this one) that
    preloaded the compiled loop (:mod:`ftc_pin.campaign.warm`), started once; a platform
    without it gets spawned workers.
    """
    if fork_is_safe():
        return multiprocessing.get_context("fork")
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["ftc_pin.campaign.warm"])
    return ctx


def prestart_pool() -> None:
    """Start the pool's fork server now, so its warm-up overlaps the caller's set-up.

    Nothing is started when the pool will fork its workers from this process (:func:`fork_is_safe`).
    """
    import multiprocessing

    ctx = _pool_context(multiprocessing)
    if ctx.get_start_method() == "forkserver":
        from multiprocessing import forkserver

        forkserver.ensure_running()


def _die_with_parent() -> None:
    """Worker initializer: on Linux, SIGTERM this worker when its parent process dies.

    A campaign whose process is killed (SIGTERM, not Ctrl-C) would otherwise leave its
    workers running and then waiting forever, holding the terminal's output open.
    """
    import ctypes
    import signal
    import sys

    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGTERM), 0, 0, 0)        # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):                       # not glibc/musl: keep the default
        return


def run_pool(task, campaign, chunks, record, *, workers: int, retries: int,
             started: Callable[[], None] | None = None) -> list:
    """Local process pool; a broken pool (killed worker) is restarted ``retries`` times.

    Tasks are queued in the order of ``chunks``; a free worker takes the next one.
    ``started`` is called once, after the first pool's workers exist: whatever starts a
    thread (a progress bar) belongs there, so that the workers can be forked from this
    process (:func:`fork_is_safe`).
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    ctx = _pool_context(multiprocessing)
    todo = list(chunks)
    errors: list = []
    attempt = 0
    while todo:
        failed = []
        broken = False
        pool = ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=ctx,
                                   initializer=_die_with_parent)
        try:
            futures = {pool.submit(task, campaign, chunk): chunk for chunk in todo}
            if started is not None:     # the first submit forked (or asked for) every worker
                started()
                started = None
            for fut in as_completed(futures):
                chunk = futures[fut]
                try:
                    rows = fut.result()
                except BrokenProcessPool as exc:
                    broken = True
                    failed.append(chunk)
                    errors.append(f"samples {chunk}: worker died ({exc})")
                    continue
                except Exception as exc:  # noqa: BLE001 - a task error: report its samples
                    errors.append(f"samples {chunk}: {type(exc).__name__}: {exc}")
                    logger.error("task for samples %s failed: %s", chunk, exc)
                    continue
                record(rows)
        except BaseException:   # Ctrl-C: the rows written so far stay; do not wait for tasks
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
        if not failed or not broken or attempt >= retries:
            break
        attempt += 1
        logger.warning("a worker died; restarting the pool for %d unfinished tasks (retry %d/%d)",
                       len(failed), attempt, retries)
        todo = failed
    return errors


def run_dask(task, campaign, chunks, record, *, scheduler=None, client=None,
             retries: int = 1, started: Callable[[], None] | None = None,
             label: str = "") -> list:
    """Tasks on a Dask cluster; a task that fails is re-run up to ``retries`` times.

    The tasks' keys carry ``label`` (run_campaign gives the campaign's fingerprint)
    beside the first sample and a clock, so they are unique on a shared scheduler.

    The scheduler also reschedules the tasks of a worker that dies (up to its
    ``distributed.scheduler.allowed-failures``). An unreachable ``scheduler``
    fails within :data:`SCHEDULER_CONNECT_TIMEOUT` seconds, before ``started`` (a progress
    bar) is called: the error is the only line.

    Raises:
        CampaignError: the address is malformed.
        SchedulerUnavailable: no scheduler answers there.
    """
    own = client is None
    if own:
        _parse_scheduler(scheduler)
        client = connect_scheduler(scheduler)
    from distributed import as_completed

    if started is not None:
        started()
    errors: list = []
    try:
        fp = label[:10]
        futures = {}
        for chunk in chunks:
            key = f"ftc-pin-campaign-{fp}-{chunk[0]}-{len(chunk)}-{time.time_ns()}"
            futures[client.submit(task, campaign, chunk, key=key, pure=False,
                                  retries=retries)] = chunk
        for fut in as_completed(list(futures)):
            chunk = futures[fut]
            try:
                rows = fut.result()
            except Exception as exc:  # noqa: BLE001 - KilledWorker etc.: report the samples
                errors.append(f"samples {chunk}: {type(exc).__name__}: {exc}")
                logger.error("task for samples %s failed: %s", chunk, exc)
                continue
            record(rows)
    finally:
        if own:
            client.close()
    return errors


__all__ = ["ProgressBar", "SCHEDULER_CONNECT_TIMEOUT", "check_run_options", "fork_is_safe",
           "plan_chunks", "run_chunk",
           "prestart_pool", "run_dask", "run_pool"]
