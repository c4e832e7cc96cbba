"""Shared pieces of the sweep tests (imported by name: pytest puts this folder on sys.path): the short
mission, a real ``dask scheduler`` with two ``dask worker`` processes on 127.0.0.1, ``vfc`` as a subprocess.

Every cluster listens on ports the OS picks (``--port 0``; addresses read from a scheduler file in the
test's tmp_path), so the tests are pytest-xdist safe. Waits are on events (a file appears, a worker
registers) with generous deadlines, never fixed sleeps.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

HOP = Path(__file__).parent / "data" / "hop.waypoints"   # takeoff to 5 m, 12 m east, land: ~21 s simulated
VFC = [sys.executable, "-c", "import sys; from vfc.app.cli import main; sys.exit(main())"]


def vfc(*args: str, timeout: float = 600.0, **kw) -> subprocess.CompletedProcess:
    """Run ``vfc ARGS`` in a new process; its output captured as text."""
    return subprocess.run([*VFC, *args], capture_output=True, text=True, timeout=timeout, **kw)


def wait_for(predicate, timeout: float, what: str, poll: float = 0.05):
    """Poll ``predicate`` until it returns something true; fail naming ``what`` after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(poll)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")


@dataclass
class DaskCluster:
    """A ``dask scheduler`` and its ``dask worker`` processes, started as a user would."""

    address: str
    scheduler: subprocess.Popen
    workers: dict[str, subprocess.Popen] = field(default_factory=dict)   # worker address -> process

    def stop(self) -> None:
        """SIGTERM the workers and wait for them, then the scheduler (SIGKILL after 30 s). Workers first: a
        worker told to stop says goodbye to its scheduler, and with the scheduler stopped beside it that
        goodbye waited out dask's 30 s connect timeout (two workers, one after the other: 60 s)."""
        for group in ([*self.workers.values()], [self.scheduler]):
            for proc in group:
                if proc.poll() is None:
                    os.killpg(proc.pid, signal.SIGTERM)
            for proc in group:
                try:
                    proc.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait()


def _start(args: list[str], log: Path) -> subprocess.Popen:
    out = open(log, "w")   # noqa: SIM115 (the process writes it until it ends)
    return subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=out, stderr=subprocess.STDOUT,
                            start_new_session=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})


def start_cluster(tmp: Path, n_workers: int = 2) -> DaskCluster:
    """``dask scheduler`` + ``n_workers`` x ``dask worker --nthreads 1 --no-nanny`` on 127.0.0.1, free ports."""
    from distributed import Client

    sched_file = tmp / "scheduler.json"
    scheduler = _start(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                        "--scheduler-file", str(sched_file)], tmp / "scheduler.log")
    cluster = DaskCluster("", scheduler)
    try:
        wait_for(lambda: sched_file.exists() and sched_file.stat().st_size > 0, 120, "the scheduler file")
        cluster.address = json.loads(sched_file.read_text())["address"]
        procs = [_start(["worker", cluster.address, "--nthreads", "1", "--no-nanny", "--no-dashboard", "--host",
                         "127.0.0.1", "--name", f"w{i}"], tmp / f"worker{i}.log") for i in range(n_workers)]
        with Client(cluster.address, timeout="60s") as client:
            client.wait_for_workers(n_workers, timeout=180)
            info = client.scheduler_info(n_workers=-1)["workers"]
            by_name = {w["name"]: addr for addr, w in info.items()}
        cluster.workers = {by_name[f"w{i}"]: proc for i, proc in enumerate(procs)}
    except BaseException:
        cluster.workers = {f"w{i}": p for i, p in enumerate(locals().get("procs", []))}
        cluster.stop()
        raise
    return cluster
