"""Free UDP ports on 127.0.0.1 for test vehicles and their clients, safe under pytest-xdist.

Sockets the machinery binds itself (the vehicle's ``udpin`` link, the impairment proxy's vehicle side) are
bound to port 0 and kept, so the kernel's choice cannot collide with anything. A port a *client* must bind
later (the ``udpin:`` port a ground station listens on, where the vehicle sends) cannot be handed over as a
socket, so ``free_udp_port`` picks one that is free now and cannot be taken by someone else's port-0 bind
in between:

- below the kernel's ephemeral range (no socket bound to port 0 is ever given one of these);
- from this xdist worker's own slice of 20000..ephemeral start (``PYTEST_XDIST_WORKER`` gwN of
  ``PYTEST_XDIST_WORKER_COUNT``), so two workers never pick the same port;
- never twice in one process, so a client slow to go away cannot be heard by the next test;
- starting at a place drawn from the process id, so separate pytest sessions on one machine rarely meet.
"""

from __future__ import annotations

import os
import random
import socket
from pathlib import Path

FIRST_PORT = 20000

_handed_out: set[int] = set()   # every port given out in this process (never given again)
_rng = random.Random(os.getpid())


def ephemeral_range() -> tuple[int, int]:
    """The kernel's ephemeral port range (Linux's file; 32768..60999 elsewhere)."""
    try:
        lo, hi = Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()
        return int(lo), int(hi)
    except (OSError, ValueError):
        return 32768, 60999


def bindable(port: int) -> bool:
    """True if UDP ``port`` can be bound on 127.0.0.1 now (nobody listens there)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def worker_slice(first: int, last: int) -> tuple[int, int]:
    """This xdist worker's share [lo, hi) of the ports first..last (all of them outside xdist)."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    count = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1") or 1)
    if not worker.startswith("gw") or count <= 1:
        return first, last
    index = int(worker[2:]) % count
    width = (last - first) // count
    return first + index * width, first + (index + 1) * width


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that is free now, below the ephemeral range, in this worker's slice and new to
    this process (see the module docstring)."""
    lo, _ = ephemeral_range()
    first, last = worker_slice(FIRST_PORT, min(lo, 32768))
    start = _rng.randrange(first, last)
    for offset in range(last - first):
        port = first + (start - first + offset) % (last - first)
        if port not in _handed_out and bindable(port):
            _handed_out.add(port)
            return port
    raise RuntimeError(f"no free UDP port in {first}..{last - 1}")


def free_instance(count: int = 1) -> int:
    """An ``vfc run --instance N`` (100..200) whose default ports 14540 + 10 N and 14550 + 10 N are both free
    and new (from this xdist worker's slice of 100..200); with ``count``, the first of that many consecutive
    instances whose default ports all are."""
    candidates = range(*worker_slice(100, 202 - count))
    for n in _rng.sample(candidates, len(candidates)):
        ports = {14540 + 10 * k for k in range(n, n + count)} | {14550 + 10 * k for k in range(n, n + count)}
        if not _handed_out.intersection(ports) and all(bindable(p) for p in ports):
            _handed_out.update(ports)
            return n
    raise RuntimeError(f"no {count} consecutive --instance numbers with their default ports free")
