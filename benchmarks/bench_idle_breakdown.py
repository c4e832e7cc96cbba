"""Where a paced vehicle's CPU goes: ``vfc run``'s loop (``run_paced`` with its socket idle and wake period)
in this process at ``--speedup 1`` for a few wake periods, the CPU of each sleep call and of each tick timed
with ``time.thread_time_ns`` (this thread's own CPU), split into the first tick after a wake and the others.

    .venv/bin/python benchmarks/bench_idle_breakdown.py [--seconds 15] [--periods 0,0.01,0.05]

Wake period 0 wakes at every tick (what ``vfc run`` did before it stepped in batches). Reference in the same
run: the same ticks stepped at full speed (CPU per tick). Prints only (BENCHMARKS.md quotes it by hand).
"""

from __future__ import annotations

import argparse
import selectors
import socket
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mavlink_bridge.bridge import MavlinkBridge  # noqa: E402
from mavlink_bridge.links import LinkSpec  # noqa: E402
from vfc.app.options import RunOptions, build_simulation  # noqa: E402
from vfc.app.pacing import Pacer, run_paced  # noqa: E402
from vfc.app.run import _idle_on  # noqa: E402


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 nobody is bound to now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def breakdown(period: float, seconds: float) -> str:
    """One paced run of ``seconds`` with wake period ``period`` [s]; a line of figures."""
    sim = build_simulation(RunOptions(seed=1, no_log=True))
    bridge = MavlinkBridge(sim, [LinkSpec("udpout", "127.0.0.1", free_udp_port()) for _ in range(2)])
    sim.observers.append(lambda _s: bridge.pump())
    sim.run(5.0)
    c0 = time.thread_time_ns()
    sim.run(5.0)
    hot_us = (time.thread_time_ns() - c0) / 1e3 / round(5.0 / sim.ctrl_dt)
    selector = selectors.DefaultSelector()
    socket_idle = _idle_on(bridge, selector)
    sleeps: list[int] = []
    ticks: list[tuple[bool, int]] = []
    first = [True]

    def idle(s: float) -> None:
        t = time.thread_time_ns()
        socket_idle(s)
        sleeps.append(time.thread_time_ns() - t)
        first[0] = True

    step = sim.step

    def timed_step() -> None:
        t = time.thread_time_ns()
        step()
        ticks.append((first[0], time.thread_time_ns() - t))
        first[0] = False
    sim.step = timed_step
    pacer = Pacer(1.0)
    pacer.restart(sim.time)
    end = sim.time + seconds
    c0, w0 = time.process_time(), time.monotonic()
    run_paced(sim, pacer, lambda: sim.time >= end, idle, wake_period=lambda: period)
    cpu, wall = time.process_time() - c0, time.monotonic() - w0
    selector.close()
    bridge.close()
    after_wake = [t / 1e3 for f, t in ticks if f]
    others = [t / 1e3 for f, t in ticks if not f] or [0.0]
    return (f"| {period * 1e3:g} | {len(sleeps) / wall:.0f} | {statistics.mean(sleeps) / 1e3:.0f} | "
            f"{statistics.mean(after_wake):.0f} | {statistics.median(others):.0f} / {statistics.mean(others):.0f} | "
            f"{100 * cpu / wall:.2f} | {hot_us:.0f} ({hot_us * 400 / 1e4:.2f} %) |")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=15.0)
    parser.add_argument("--periods", default="0,0.01,0.05", help="wake periods [s], comma-separated")
    args = parser.parse_args()
    print("| wake period, ms | wakes per s | CPU per sleep call, us | first tick after a wake, us (mean) "
          "| other ticks, us (median / mean) | whole loop, % of a core | tick at full speed, us (% at 1x) |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for period in (float(p) for p in args.periods.split(",")):
        print(breakdown(period, args.seconds), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
