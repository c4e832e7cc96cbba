"""A child process and its own children (a sharded swarm's workers): their summed resident memory, sampled
while the child runs, and its CPU from ``wait4`` (which counts the children it waited for); the load average."""

from __future__ import annotations

import os
import time
from pathlib import Path


def load_average() -> str:
    """The 1-minute load average (/proc/loadavg), or '?'."""
    try:
        return Path("/proc/loadavg").read_text().split()[0]
    except OSError:
        return "?"


def _tree(pid: int) -> list[int]:
    try:
        return [pid, *map(int, Path(f"/proc/{pid}/task/{pid}/children").read_text().split())]
    except OSError:
        return [pid]


def _field_kib(path: str, name: str) -> int:
    try:
        for line in Path(path).read_text().splitlines():
            if line.startswith(name):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def tree_rss_kib(pid: int) -> int:
    """Resident memory of ``pid`` and its direct children summed [KiB] (pages they share, as forked workers
    share their parent's, counted once per process: an upper bound), from /proc."""
    return sum(_field_kib(f"/proc/{p}/status", "VmRSS:") for p in _tree(pid))


def tree_pss_kib(pid: int) -> int:
    """Proportional set size of ``pid`` and its direct children summed [KiB]: a shared page counted once over
    the processes sharing it (/proc/PID/smaps_rollup)."""
    return sum(_field_kib(f"/proc/{p}/smaps_rollup", "Pss:") for p in _tree(pid))


def wait_sampling(pid: int, period: float = 0.5) -> tuple[int, os.struct_rusage, int, int]:
    """Wait for child ``pid``, sampling its tree's memory every ``period`` s: (exit status, its rusage, the peak
    summed RSS in KiB (at least its own ru_maxrss), the peak summed PSS in KiB)."""
    rss = pss = 0
    while True:
        done, status, usage = os.wait4(pid, os.WNOHANG)
        if done:
            return status, usage, max(rss, usage.ru_maxrss), pss
        rss, pss = max(rss, tree_rss_kib(pid)), max(pss, tree_pss_kib(pid))
        time.sleep(period)
