"""What a ``vfc sweep`` run costs over an in-process ``vfc fly`` of the same mission, and how runs per second
scale with Dask workers on this machine.

    .venv/bin/python benchmarks/bench_sweep.py [--runs 20] [--big 1000] [--no-write]

Mission: benchmarks/data/triangle_60s.waypoints (takeoff to 10 m, a 50 m triangle, land: about 65 s of
flight; the figure measured is printed). Every configuration flies the same runs (seeds 0..N-1, no wind, no logs):

* reference: ``vfc.app.fly.fly_mission`` in this process, one after another (what ``vfc fly`` does);
* LocalCluster, 1 worker process, then 2 (``vfc sweep``'s default cluster; started before the clock);
* a separately started ``dask scheduler`` + two ``dask worker --nthreads 1`` processes on 127.0.0.1,
  reached through its address (``vfc sweep --scheduler``), the real distributed path;
* ``--big N`` runs on the 2-worker LocalCluster, for the "1000 runs in under 10 minutes" figure (a smaller
  N is extrapolated linearly to 1000, and labelled so).

Overhead per run = sweep wall time / runs with 1 worker - median in-process flight. Results go to
BENCHMARKS.md, section "## Sweep".
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from report import machine_lines, write_section  # noqa: E402

from vfc.app.fly import fly_mission  # noqa: E402
from vfc.app.options import RunOptions  # noqa: E402
from vfc.sweep.axes import Axes  # noqa: E402
from vfc.sweep.engine import close_local, local_client, run_plan  # noqa: E402
from vfc.sweep.worker import MissionText, RunSettings  # noqa: E402

MISSION = ROOT / "benchmarks" / "data" / "triangle_60s.waypoints"
SETTINGS = RunSettings(keep_logs="none")


def in_process(n: int) -> list[float]:
    """Wall seconds of each of ``n`` in-process flights (seeds 0..n-1)."""
    walls = []
    for seed in range(n):
        t0 = time.perf_counter()
        summary = fly_mission(str(MISSION), RunOptions(seed=seed, no_log=True, speedup=float("inf")))
        walls.append(time.perf_counter() - t0)
        assert summary.completed, summary
    return walls


def timed_sweep(client, n: int, tmp: Path, name: str) -> tuple[float, list[dict]]:
    """Wall seconds of a sweep of seeds 0..n-1 on ``client`` (already started), and its rows."""
    axes = Axes(seeds=list(range(n)))
    t0 = time.perf_counter()
    rows = run_plan(MissionText.read(str(MISSION)), axes, tmp / f"{name}.csv", client=client, settings=SETTINGS)
    wall = time.perf_counter() - t0
    bad = [r for r in rows if r["error"] or not r["completed"]]
    assert not bad, bad[:1]
    return wall, rows


def external_cluster(tmp: Path):
    """``dask scheduler`` + 2 ``dask worker`` processes; returns (address, processes)."""
    sched_file = tmp / "scheduler.json"

    def start(args):
        return subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True)
    procs = [start(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                    "--scheduler-file", str(sched_file)])]
    deadline = time.monotonic() + 120
    while not (sched_file.exists() and sched_file.stat().st_size) and time.monotonic() < deadline:
        time.sleep(0.1)
    address = json.loads(sched_file.read_text())["address"]
    procs += [start(["worker", address, "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1"])
              for _ in range(2)]
    return address, procs


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20, help="runs per configuration (default 20)")
    ap.add_argument("--big", type=int, default=1000, help="runs of the big sweep (default 1000)")
    ap.add_argument("--no-write", action="store_true", help="print only; leave BENCHMARKS.md alone")
    args = ap.parse_args()
    from distributed import Client

    n = args.runs
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp_name:
        tmp = Path(tmp_name)
        ref = in_process(min(n, 10))
        ref_median = statistics.median(ref)
        print(f"in-process: median {ref_median:.3f} s per flight over {len(ref)}", flush=True)
        results = {}
        for workers in (1, 2):
            t0 = time.perf_counter()
            client = local_client(workers)
            startup = time.perf_counter() - t0
            try:
                wall, rows = timed_sweep(client, n, tmp, f"local{workers}")
            finally:
                close_local(client)
            results[f"local{workers}"] = (wall, rows, startup)
            print(f"LocalCluster {workers} worker(s): {n} runs in {wall:.1f} s ({n / wall:.2f} runs/s), "
                  f"cluster start {startup:.1f} s", flush=True)
        address, procs = external_cluster(tmp)
        try:
            with Client(address, timeout="60s") as client:
                client.wait_for_workers(2, timeout=180)
                wall, rows = timed_sweep(client, n, tmp, "external")
                results["external"] = (wall, rows, 0.0)
                print(f"dask scheduler + 2 dask workers: {n} runs in {wall:.1f} s ({n / wall:.2f} runs/s)",
                      flush=True)
        finally:
            for p in procs:
                os.killpg(p.pid, signal.SIGTERM)
            for p in procs:
                p.wait(timeout=60)
        big_wall = None
        if args.big:
            client = local_client(2)
            try:
                big_wall, _ = timed_sweep(client, args.big, tmp, "big")
            finally:
                close_local(client)
            print(f"big: {args.big} runs in {big_wall:.1f} s", flush=True)
    load1 = os.getloadavg()

    one = results["local1"][0] / n
    rate = {k: n / v[0] for k, v in results.items()}
    worker_flight = statistics.median(r["wall_time_s"] for r in results["local1"][1])
    flight = statistics.median(r["flight_time_s"] for r in results["local1"][1])
    simulated = statistics.median(r["sim_time_s"] for r in results["local1"][1])
    lines = [
        f"Command: `.venv/bin/python benchmarks/bench_sweep.py --runs {n} --big {args.big}` (mission "
        f"benchmarks/data/triangle_60s.waypoints: {flight:.1f} s of flight, {simulated:.1f} s simulated with "
        "the pre-arm wait; seeds 0..N-1, no wind, `--keep-logs none`; cluster start-up not in the sweep "
        "times).",
        "",
        *machine_lines(),
        f"- load average (1 min) at start / end: {load0[0]:.2f} / {load1[0]:.2f} (the machine is shared with "
        "other sessions: absolute times are noisy, ratios less so)",
        "",
        "| what | runs | wall s | runs/s | per run s | ratio |",
        "|---|---:|---:|---:|---:|---:|",
        f"| reference: in-process `fly_mission`, median | {len(ref)} | {sum(ref):.1f} | {1 / ref_median:.2f} | "
        f"{ref_median:.3f} | 1.00 |",
    ]
    labels = {"local1": "LocalCluster, 1 worker", "local2": "LocalCluster, 2 workers",
              "external": "`dask scheduler` + 2 `dask worker` (--scheduler)"}
    for key, label in labels.items():
        wall = results[key][0]
        lines.append(f"| {label} | {n} | {wall:.1f} | {rate[key]:.2f} | {wall / n:.3f} | "
                     f"{rate[key] / rate['local1']:.2f} x 1 worker |")
    lines += [
        "",
        f"- overhead per run over an in-process flight (1 worker: wall / runs - in-process median): "
        f"{one - ref_median:+.3f} s ({100 * (one - ref_median) / ref_median:+.0f} %); the flight itself inside "
        f"the worker (row wall_time_s, median): {worker_flight:.3f} s; so the cost of Dask itself per run "
        f"(1 worker: wall / runs - that median) is {one - worker_flight:+.3f} s",
        f"- scaling 1 -> 2 workers (LocalCluster): {rate['local2'] / rate['local1']:.2f}x; separately started "
        f"scheduler + 2 workers: {rate['external'] / rate['local1']:.2f}x",
        f"- LocalCluster start-up: {results['local1'][2]:.1f} s (1 worker), {results['local2'][2]:.1f} s (2)",
    ]
    if big_wall is not None:
        if args.big >= 1000:
            lines.append(f"- {args.big} runs on 2 workers: {big_wall:.0f} s ({big_wall / 60:.1f} min), measured")
        else:
            est = big_wall * 1000 / args.big
            lines.append(f"- {args.big} runs on 2 workers: {big_wall:.0f} s measured; EXTRAPOLATED linearly to "
                         f"1000 runs: {est:.0f} s ({est / 60:.1f} min), not measured")
    body = "\n".join(lines)
    print(body)
    if not args.no_write:
        write_section(ROOT / "BENCHMARKS.md", "## Sweep", body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
