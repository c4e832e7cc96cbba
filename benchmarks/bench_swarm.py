"""A swarm in one process (``vfc swarm``'s loop, ``vfc.app.swarm.run_swarm``) against N separate ``vfc run``
processes: real-time factor, CPU per vehicle, memory per added vehicle.

    .venv/bin/python benchmarks/bench_swarm.py [--sizes 1,10,30,100,100:2] [--processes 1,10,30,100]
                                               [--seconds 30] [--paced-seconds 20] [--paced-counts 10,100,100:2]
                                               [--no-write]

A size ``N:K`` is a swarm of N sharded across K worker processes (``vfc swarm --workers K``; ``N:K:T`` with
``--barrier-ticks T``, default 8); its CPU is the
child's and its workers', its peak RSS the largest sum over the child and its workers (sampled from /proc).
Every configuration runs in a fresh child process (so its peak RSS, ``ru_maxrss`` from ``wait4``, is its own),
headless and unlogged: each vehicle has its full MAVLink bridge streaming its default telemetry to one sink
socket nobody reads (no ground station answers, so nothing is requested), at ``--speedup max``. Rows:

* swarm of N at max speed: simulated seconds per wall second of the whole swarm (x N = vehicle-seconds per
  wall second), CPU seconds per simulated vehicle-second (= the share of one core a vehicle costs at real
  time, without pacing), peak RSS and RSS per added vehicle against the swarm of 1 of the same run; the
  swarm's start (a swarm of the same N run for 0.01 simulated s in the same child first) is subtracted;
* N separate ``vfc run --speedup max`` processes at once, the same figures (their CPU includes each
  process's start: imports and building the vehicle; the figure without it, N processes run for 0.01
  simulated s subtracted, is given too);
* paced swarms (``--speedup 1`` for ``--paced-seconds`` of wall time, one per ``--paced-counts``): the
  real-time factor reached and the CPU share per vehicle, what pacing, socket polls and idle work add at real
  time.

Results go to BENCHMARKS.md, section "## Swarm".
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from proctree import wait_sampling  # noqa: E402
from report import machine_lines, write_section  # noqa: E402


def _cpu() -> float:
    """CPU seconds of this process and of the children it waited for (a sharded swarm's workers)."""
    import resource

    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _child_swarm(count: int, seconds: float, speedup: float, sink: int, workers: int = 1,
                 barrier_ticks: int = 8) -> None:
    """Run a swarm of ``count`` for 0.01 simulated s twice (a warm-up, then the start: building the vehicles and
    their bridges), then a fresh one for ``seconds``; print the last's figures less the start's (one JSON line)."""
    import io

    from vfc.app.options import RunOptions
    from vfc.app.swarm import SwarmOptions, run_swarm
    from vfc.app.swarm_shards import run_sharded

    figures = []
    for duration in (0.01, 0.01, seconds):   # the first only warms up (lazy imports, dialect tables)
        opts = SwarmOptions(base=RunOptions(no_log=True, speedup=speedup, duration=duration), count=count,
                            workers=workers, barrier_ticks=barrier_ticks)
        c0, t0 = _cpu(), time.perf_counter()
        (run_sharded if workers > 1 else run_swarm)(opts, out=io.StringIO(), ports_of=lambda _i: (sink,))
        figures.append((_cpu() - c0, time.perf_counter() - t0))
    _, (cpu0, wall0), (cpu, wall) = figures
    print(json.dumps({"cpu": cpu - cpu0, "wall": wall - wall0, "sim": seconds - 0.01, "start_cpu": cpu0}))


def _sink() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    return s


def _wait_all(procs: list[subprocess.Popen]) -> list[tuple[float, int]]:
    """(CPU seconds, peak RSS KiB) of each child, from wait4."""
    out = []
    for p in procs:
        _, status, usage = os.wait4(p.pid, 0)
        p.returncode = os.waitstatus_to_exitcode(status)
        if p.returncode != 0:
            raise RuntimeError(f"child {p.args} exited {p.returncode}: {p.stderr.read() if p.stderr else ''}")
        out.append((usage.ru_utime + usage.ru_stime, usage.ru_maxrss))
    return out


def _load() -> str:
    try:
        return Path("/proc/loadavg").read_text().split()[0]
    except OSError:
        return "unknown"


def _config(text: str) -> tuple[int, int, int]:
    """``N``, ``N:K`` or ``N:K:T`` -> (vehicles, worker processes, barrier ticks, default 8)."""
    parts = [int(x) for x in text.split(":")]
    n, k, t = [*parts, *(1, 8)[len(parts) - 1:]]
    return n, k, t


def swarm_run(count: int, seconds: float, speedup: float = math.inf, workers: int = 1,
              barrier_ticks: int = 8) -> dict[str, float]:
    """One swarm in a child process: its wall, CPU (in-loop and whole child, with its workers), peak RSS (summed
    over its workers)."""
    sink = _sink()
    t0 = time.perf_counter()
    p = subprocess.Popen([sys.executable, __file__, "--child", str(count), str(seconds),
                          "max" if math.isinf(speedup) else str(speedup), str(sink.getsockname()[1]), str(workers),
                          str(barrier_ticks)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    status, usage, rss, pss = wait_sampling(p.pid)
    p.returncode = os.waitstatus_to_exitcode(status)
    if p.returncode != 0:
        raise RuntimeError(f"child {p.args} exited {p.returncode}: {p.stderr.read() if p.stderr else ''}")
    wall_all = time.perf_counter() - t0
    sink.close()
    inner = json.loads(p.stdout.read().strip().splitlines()[-1])
    return {"n": count, "workers": workers, "barrier": barrier_ticks, "sim": inner["sim"], "wall": inner["wall"],
            "cpu": inner["cpu"],
            "cpu_all": usage.ru_utime + usage.ru_stime, "start_cpu": inner["start_cpu"], "wall_all": wall_all,
            "rss_kib": rss, "pss_kib": pss}


def processes_run(count: int, seconds: float) -> dict[str, float]:
    """``count`` ``vfc run --speedup max`` processes at once (``seconds`` = 0: start-up only)."""
    sink = _sink()
    vfc = [str(Path(sys.executable).with_name("vfc"))]
    t0 = time.perf_counter()
    procs = [subprocess.Popen([*vfc, "run", "--speedup", "max", "--no-log", "--duration", f"{max(seconds, 0.01)}",
                               "--instance", str(i), "--mavlink", f"udpout:127.0.0.1:{sink.getsockname()[1]}"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True) for i in range(count)]
    usage = _wait_all(procs)
    wall = time.perf_counter() - t0
    sink.close()
    return {"n": count, "sim": seconds, "wall": wall, "cpu": sum(u[0] for u in usage),
            "rss_kib": sum(u[1] for u in usage) / count}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="1,10,30,100,100:2",
                        help="swarm sizes, N, N:K (K worker processes) or N:K:T (a barrier every T ticks)")
    parser.add_argument("--processes", default="1,10,30,100")
    parser.add_argument("--seconds", type=float, default=30.0, help="simulated seconds per run")
    parser.add_argument("--paced-seconds", type=float, default=20.0, help="wall seconds of the paced swarm")
    parser.add_argument("--paced-counts", default="10,100,100:2", help="sizes of the paced swarms (N or N:K)")
    parser.add_argument("--no-write", action="store_true")
    parser.add_argument("--child", nargs=6, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        n, seconds, speed, sink, workers, barrier = args.child
        _child_swarm(int(n), float(seconds), math.inf if speed == "max" else float(speed), int(sink), int(workers),
                     int(barrier))
        return 0
    sizes = [_config(s) for s in args.sizes.split(",")]
    load_before = _load()
    swarms = [swarm_run(n, args.seconds, workers=k, barrier_ticks=t) for n, k, t in sizes]
    counts = [int(s) for s in args.processes.split(",")]
    starts = {n: processes_run(n, 0.0) for n in counts}
    separate = [processes_run(n, args.seconds) for n in counts]
    paced_runs = [swarm_run(n, args.paced_seconds, speedup=1.0, workers=k, barrier_ticks=t)
                  for n, k, t in map(_config, args.paced_counts.split(","))]
    one = swarms[0]
    load_after = _load()
    lines = [
        "Command: `.venv/bin/python benchmarks/bench_swarm.py "
        f"--sizes {args.sizes} --processes {args.processes} --seconds {args.seconds:g} "
        f"--paced-seconds {args.paced_seconds:g} --paced-counts {args.paced_counts}` (one run per row; each in a "
        "fresh child process; "
        "headless, no log; every vehicle with its MAVLink bridge streaming its default telemetry to a sink "
        "nobody reads; vehicles on the ground after boot, the estimator aligning, then idle on the ground).",
        "",
        *machine_lines(),
        "- load: shared with the other helpers' sessions (tests and benchmarks of their own), so absolute "
        f"figures are pessimistic; the ratios are within one run; 1-minute load average {load_before} at the "
        f"start, {load_after} at the end",
        "",
        "| what | N | simulated s | wall s | swarm real-time factor | vehicle-s per wall s | CPU per vehicle "
        "at real time | peak RSS | RSS per added vehicle |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    def what(r: dict, how: str) -> str:
        procs = "one process" if r["workers"] == 1 else f"{r['workers']} worker processes, barrier every " \
            f"{r['barrier']} ticks"
        return f"swarm, {procs}, {how}"

    def memory(r: dict) -> str:
        if r["workers"] == 1:
            return f"{r['rss_kib'] / 1024:.0f} MB"
        return f"{r['rss_kib'] / 1024:.0f} MB summed ({r['pss_kib'] / 1024:.0f} MB PSS)"

    for r in swarms:
        added = "-" if r is one else f"{(r['rss_kib'] - one['rss_kib']) / (r['n'] - one['n']) / 1024:.2f} MB"
        lines.append(f"| {what(r, 'max speed')} | {r['n']} | {r['sim']:g} | {r['wall']:.2f} | "
                     f"{r['sim'] / r['wall']:.1f}x | {r['n'] * r['sim'] / r['wall']:.1f} | "
                     f"{r['cpu'] / (r['n'] * r['sim']):.2%} | {memory(r)} | {added} |")
    for r in separate:
        net = (r["cpu"] - starts[r["n"]]["cpu"]) / (r["n"] * r["sim"])
        lines.append(f"| {r['n']} separate `vfc run` processes, max speed | {r['n']} | {r['sim']:g} | "
                     f"{r['wall']:.2f} | {r['sim'] / r['wall']:.1f}x | {r['n'] * r['sim'] / r['wall']:.1f} | "
                     f"{r['cpu'] / (r['n'] * r['sim']):.2%} ({net:.2%} without start-up) | "
                     f"{r['rss_kib'] / 1024:.0f} MB each | {r['rss_kib'] / 1024:.0f} MB |")
    for paced in paced_runs:
        lines.append(f"| {what(paced, '`--speedup 1`')} | {paced['n']} | {paced['sim']:g} | {paced['wall']:.2f} | "
                     f"{paced['sim'] / paced['wall']:.2f}x | {paced['n'] * paced['sim'] / paced['wall']:.1f} | "
                     f"{paced['cpu'] / (paced['n'] * paced['sim']):.2%} | {memory(paced)} | - |")
    by_n = {r["n"]: r for r in swarms if r["workers"] == 1}
    ratios = []
    for r in separate:
        s = by_n.get(r["n"])
        if s is not None:
            ratios.append(f"N = {r['n']}: CPU per vehicle-second, processes / swarm = "
                          f"{(r['cpu'] / r['sim']) / (s['cpu'] / s['sim']):.2f} (processes' CPU with start-up; "
                          f"the swarm's in its loop), memory per vehicle {r['rss_kib'] / 1024:.0f} MB vs "
                          f"{s['rss_kib'] / 1024 / s['n']:.1f} MB (the swarm's peak RSS / N)")
    lines += ["", "Start-up, not in the figures above except where said: one `vfc run` (imports, building the "
                  f"vehicle, 0.01 simulated s) {starts[counts[0]]['cpu'] / counts[0]:.2f} s CPU; a swarm's vehicles "
                  "and bridges (and workers), after the imports: "
                  + ", ".join(f"N = {r['n']}{'' if r['workers'] == 1 else ':' + str(r['workers'])} "
                              f"{r['start_cpu']:.2f} s CPU" for r in swarms) + ".",
              "", *[f"- {t}" for t in ratios], ""]
    targets = [r for r in paced_runs if r["n"] == 100]
    lines.append("Targets of issue 15 at N = 100, here headless and unlogged (with logs and a ground station per "
                 "vehicle: bench_swarm_gcs.py) (a real-time factor >= 1.0 paced; <= 1% of a core and <= 4 MB per "
                 "vehicle): " + ("; ".join(
                     f"{r['workers']} process(es): {r['sim'] / r['wall']:.2f}x "
                     f"({'met' if r['sim'] / r['wall'] >= 0.995 else 'not met'}), "
                     f"{r['cpu'] / (100 * r['sim']):.2%} of a core per vehicle "
                     f"({'met' if r['cpu'] / (100 * r['sim']) <= 0.01 else 'not met'}), "
                     f"{(r['rss_kib'] - one['rss_kib']) / 99 / 1024:.2f} MB per added vehicle "
                     f"({'met' if (r['rss_kib'] - one['rss_kib']) / 99 / 1024 <= 4 else 'not met'})"
                     for r in targets) if targets else "no paced swarm of 100 run") + ".")
    lines += ["", "How to read it: the wall-clock columns measure the other sessions' load as much as the swarm; "
              "the CPU columns are the swarm's own (a sharded swarm's: its workers' and coordinator's). One "
              "process uses at most one core, so a one-process swarm's real-time factor at N is at most "
              "1 / (N x its CPU per vehicle at real time); `--workers K` spreads the vehicles over K cores. "
              "A sharded swarm's memory is summed over its processes, and includes one interpreter per worker: "
              "its RSS counts the pages the forked workers share with the coordinator once per process (an "
              "upper bound), its PSS (proportional set size) once; the RSS per added vehicle of a sharded row "
              "is from the summed RSS."]
    text = "\n".join(lines)
    print(text)
    if not args.no_write:
        write_section(ROOT / "BENCHMARKS.md", "## Swarm", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
