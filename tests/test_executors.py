"""Campaign executors' failure modes (real Dask scheduler, real unreachable address) and the one
progress display (tqdm) off a terminal."""

from __future__ import annotations

import io
import logging
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ftc_pin._progress import progress_bar
from ftc_pin.campaign.executors import SCHEDULER_CONNECT_TIMEOUT, run_dask
from ftc_pin.cli.progress import Progress

CAMPAIGN = ["campaign", "--paper", "--runs", "1", "--duration", "0.2", "--quiet", "--no-plots"]


def run_cli(*args, pre: str = "pass"):
    """``ftc-pin ARGS`` in a fresh interpreter, after the Python statement ``pre``:
    (completed process, wall time [s])."""
    code = f"import sys; {pre}; from ftc_pin.cli import main; sys.exit(main(sys.argv[1:]))"
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                          timeout=120)
    return proc, time.monotonic() - t0


def one_error_line(proc) -> str:
    """The failed command's stderr, checked to be one line and no traceback."""
    assert proc.returncode not in (0, None), proc
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    return lines[0]


@pytest.mark.slow
def test_unreachable_scheduler_fails_on_the_connect_timeout_with_one_line(tmp_path):
    """--scheduler at a closed port (tcp://127.0.0.1:1): one error line naming the address and
    how to start a scheduler, after ftc_pin's connect timeout rather than distributed's 30 s
    default wait (which ended in an OSError traceback). The whole command takes ~5 s on an idle
    machine (benchmark figure in the issue note); the bound here leaves room for a loaded one."""
    proc, wall = run_cli(*CAMPAIGN, "--scheduler", "tcp://127.0.0.1:1", "--out",
                         str(tmp_path / "out"))
    line = one_error_line(proc)
    assert "tcp://127.0.0.1:1" in line and "dask scheduler" in line, line
    assert SCHEDULER_CONNECT_TIMEOUT <= wall < 25.0, wall


@pytest.mark.slow
@pytest.mark.parametrize("scheme", ["tcp", "ws"])
def test_a_scheduler_address_where_an_http_server_listens_fails_in_one_line(scheme, tmp_path):
    """An HTTP server at the address: tcp:// waited forever (no handshake), ws:// printed a
    44-line tornado traceback. Now: one line naming the address, exit 1 (the campaign ran
    nothing), within the connect timeout + 2 s (+ the interpreter's start)."""
    import http.server
    import threading

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        address = f"{scheme}://127.0.0.1:{server.server_address[1]}"
        proc, wall = run_cli(*CAMPAIGN, "--scheduler", address, "--out", str(tmp_path / "out"))
    finally:
        server.shutdown()
    line = one_error_line(proc)
    assert proc.returncode == 1 and address in line and "Dask scheduler" in line, line
    assert wall < SCHEDULER_CONNECT_TIMEOUT + 2.0 + 15.0, wall


def test_malformed_scheduler_address_fails_before_any_work(tmp_path):
    """--scheduler notaurl: one line saying the expected form, and no output folder made."""
    out = tmp_path / "out"
    proc, _ = run_cli(*CAMPAIGN, "--scheduler", "notaurl", "--out", str(out))
    line = one_error_line(proc)
    assert "Dask scheduler address" in line and "tcp://HOST" in line and "notaurl" in line, line
    assert not out.exists()


def test_parquet_without_pyarrow_fails_before_any_work(tmp_path):
    """--parquet in an interpreter where pyarrow cannot be imported: one line naming pyarrow and
    its install command, and no output folder made (it used to fail after the campaign)."""
    out = tmp_path / "out"
    proc, _ = run_cli(*CAMPAIGN, "--parquet", "--out", str(out),
                      pre="sys.modules['pyarrow'] = None")  # import pyarrow -> ImportError
    line = one_error_line(proc)
    assert "pyarrow" in line and "pip install 'ftc-pin[parquet]'" in line, line
    assert not out.exists()


def _flaky_chunk(campaign, chunk):
    """A task that fails the first time it runs for a chunk (a marker file records the first
    attempt), then returns one row per sample."""
    from pathlib import Path

    marker = Path(campaign.marker_dir) / f"tried_{chunk[0]}"
    if not marker.exists():
        marker.touch()
        raise RuntimeError(f"first attempt at {chunk}")
    return [{"sample": i} for i in chunk]


class _Marked:
    """A stand-in campaign carrying the marker folder (run_dask uses only fingerprint())."""

    def __init__(self, marker_dir):
        self.marker_dir = str(marker_dir)

    def fingerprint(self) -> str:
        return "0123456789abcdef"


@pytest.fixture(scope="module")
def dask_client():
    import distributed

    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=logging.ERROR)
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


@pytest.mark.parametrize("retries, failed", [(1, 0), (0, 2)])
def test_dask_tasks_get_the_retries(dask_client, tmp_path, retries, failed):
    """On a real LocalCluster, a task that fails once is re-run with retries=1 (every row
    recorded) and reported failed with retries=0."""
    rows = []
    errors = run_dask(_flaky_chunk, _Marked(tmp_path), [[0, 1], [2]], rows.extend,
                      client=dask_client, retries=retries)
    assert len(errors) == failed
    assert sorted(r["sample"] for r in rows) == ([0, 1, 2] if failed == 0 else [])


def test_progress_off_a_terminal_is_a_few_plain_lines():
    """Off a terminal, 1000 updates give one line per tenth (11 lines with 0 %; tqdm's close may
    repeat the 100 % line when its clock ticks in between), no carriage return, ending at 100 %."""
    stream = io.StringIO()
    bar = progress_bar(1000, "campaign", unit="run", stream=stream)
    for _ in range(1000):
        bar.update(1)
    bar.close()
    text = stream.getvalue()
    lines = text.splitlines()
    assert "\r" not in text
    assert len(lines) in (11, 12), text
    percents = [int(ln.split("%")[0].split()[-1]) for ln in lines]
    assert percents[:11] == list(range(0, 101, 10)), text
    assert "100%" in lines[-1] and "1000/1000" in lines[-1]


def test_cli_progress_gives_each_controller_its_bar():
    """Progress(label, fraction) as simulate calls it (about 100 times per controller): off a
    terminal, a block of 5 lines per label (0, 25, 50, 75, 100 %), none repeated."""
    stream = io.StringIO()
    progress = Progress(stream)
    for label in ("bc", "bceso", "ftbceso"):
        for k in range(101):
            progress(label, k / 100)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 3 * 5 and len(set(lines)) == len(lines), lines
    for i, label in enumerate(("bc", "bceso", "ftbceso")):
        block = lines[5 * i:5 * (i + 1)]
        assert [line.split(":")[0].strip() for line in block] == [label] * 5
        assert [line.split(":")[1].split("%")[0].strip() for line in block] == \
            ["0", "25", "50", "75", "100"]


POOL_PROBE = """
import json, multiprocessing, os, sys, threading

from ftc_pin.campaign.executors import fork_is_safe, run_pool
from ftc_pin.campaign.source import RobotSource, model_cache


def probe(campaign, chunk):
    warm = sys.modules.get("ftc_pin.campaign.warm")
    return [{"ppid": os.getppid(), "model": ("robot", RobotSource("paper")) in model_cache(),
             "warm": bool(warm is not None and warm.WARM), "chunk": list(chunk)}]


if __name__ == "__main__":
    if sys.argv[1] == "thread":       # another thread: forking this process is not safe
        threading.Thread(target=threading.Event().wait, daemon=True).start()
    safe = fork_is_safe()
    RobotSource("paper").load()
    rows, at_start = [], []
    errors = run_pool(probe, None, [[0], [1], [2]], rows.extend, workers=2, retries=0,
                      started=lambda: at_start.append(len(multiprocessing.active_children())))
    print(json.dumps({"safe": safe, "pid": os.getpid(), "errors": errors, "rows": rows,
                      "at_start": at_start}))
"""


def _pool_probe(tmp_path, mode: str) -> dict:
    """Run POOL_PROBE (a script: forkserver workers re-import it) in a fresh interpreter."""
    import json

    script = tmp_path / "pool_probe.py"
    script.write_text(POOL_PROBE)
    proc = subprocess.run([sys.executable, str(script), mode], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert not report["errors"] and sorted(r["chunk"] for r in report["rows"]) == [[0], [1], [2]]
    return report


def test_a_single_threaded_caller_forks_workers_that_have_its_model(tmp_path):
    """From a single-threaded process the pool's workers are its own forks (their parent is the
    caller) and start with the arm's model the caller loaded; ``started`` runs once, when both
    workers exist (the progress bar's thread comes after the fork)."""
    report = _pool_probe(tmp_path, "main")
    assert report["safe"] and report["at_start"] == [2]
    assert all(r["ppid"] == report["pid"] and r["model"] for r in report["rows"]), report


@pytest.mark.slow
def test_a_threaded_caller_gets_workers_from_the_warm_fork_server(tmp_path):
    """With another thread running (forking would copy its held locks), the workers come from the
    fork server, which imported ftc_pin.campaign.warm (it ran the compiled loop once): their
    parent is the server, not the caller, and the compiled loop is loaded before their first
    task."""
    report = _pool_probe(tmp_path, "thread")
    assert not report["safe"] and report["at_start"] == [2]
    assert all(r["ppid"] != report["pid"] and r["warm"] for r in report["rows"]), report


def _children(pid: int) -> set[int]:
    """Direct child processes of ``pid`` (Linux /proc)."""
    kids: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            kids |= {int(x) for x in (task / "children").read_text().split()}
        except OSError:
            pass
    return kids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_workers_end_when_the_campaign_process_is_killed(tmp_path):
    """SIGTERM to a running `ftc-pin campaign --workers 2`: its worker processes end too (they
    used to keep running and then wait forever, holding the terminal's output open)."""
    import signal

    proc = subprocess.Popen([sys.executable, "-m", "ftc_pin", "campaign", "--paper", "--runs", "40",
                             "--workers", "2", "--controllers", "ftbceso", "--no-plots", "-q",
                             "--out", str(tmp_path / "c")],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        workers: set[int] = set()
        while time.monotonic() < deadline and len(workers) < 2:
            workers = {k for k in _children(proc.pid) if _alive(k)}
            time.sleep(0.2)
        assert len(workers) >= 2, "the campaign never started its workers"
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and any(_alive(w) for w in workers):
            time.sleep(0.2)
        assert not any(_alive(w) for w in workers), "workers outlived the killed campaign"
    finally:
        if proc.poll() is None:
            proc.kill()
