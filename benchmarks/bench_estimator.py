"""Estimator speed: microseconds per ``Estimator.update`` call, by what the tick carries.

    .venv/bin/python benchmarks/bench_estimator.py [--repeats 5] [--seconds 20] [--before TREE] [--no-write]

Readings: ``--seconds`` of ``sim.sensors`` samples (defaults, noise on) of a hovering ``luukkonen2011`` at
400 Hz, made once beforehand (and moved out of the garbage collector's sight with ``gc.freeze``), so only
the estimator is timed. Each repeat runs a fresh ``Estimator``
through all of them and times every call (``time.perf_counter_ns``); a row is the median over the calls of
its kind, and the table shows the median of the repeats. The timer's own cost (an empty timed call) is
measured and shown, not subtracted. "mean per tick" is the whole run's CPU time (``time.process_time``: on
a shared machine the wall clock also counts the time other processes held the core) over its ticks, without
the per-call timer: what the 400 Hz loop pays on average. Target: the IMU-only median <= 10 us.

Two columns, interleaved repeats: the Python filters alone (``Estimator.use_fastpath = False``, the
reference) and the compiled per-IMU-sample path (``vfc._estimator``, when built), and their ratio.

``--before TREE``: a reference in the same run, another checkout of the project (e.g. ``git worktree add
--detach /tmp/base main``, its extensions built with ``python setup.py build_ext --inplace``). Each repeat
then runs in fresh processes, one importing this tree's packages and one TREE's, in alternating order, and
the table adds TREE's C fast path and the ratio TREE / this tree per row.

Writes the table into the "## Estimator" section of BENCHMARKS.md (other sections are kept).
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from report import BENCHMARKS_MD, machine_facts, write_section

from sim import Quadcopter, airframes
from sim.geodesy import Home
from sim.sensors import SensorConfig, SensorReadings, SensorSuite
from vfc.estimator import Estimator, TruthEstimator, fastpath

SECTION = "## Estimator"
RATE = 400.0
DT = 1.0 / RATE
HOME = Home(47.397742, 8.545594, 488.0)
AF = airframes.get("luukkonen2011")
TARGET_US = 10.0
ROOT = Path(__file__).resolve().parents[1]


def kind(r: SensorReadings) -> str:
    """The row a tick belongs to: what it carries besides the IMU sample."""
    extra = [name for name in ("baro", "gps", "mag") if getattr(r, name) is not None]
    return "IMU only" if not extra else "IMU + " + " + ".join(extra)


def make_readings(seconds: float) -> tuple[Quadcopter, list[SensorReadings]]:
    """A hovering quad and ``seconds`` of its sensor readings at 400 Hz."""
    w = AF.hover_rotor_speed(9.80665)
    quad = Quadcopter(AF, position=(0.0, 0.0, 10.0), ground=False, rotor_speeds=(w,) * 4)
    suite = SensorSuite(SensorConfig(), HOME, np.random.default_rng(1))
    out = []
    for tick in range(round(seconds * RATE)):
        out.append(suite.sample(quad, tick, RATE))
        quad.step((w, w, w, w), DT)
    return quad, out


def fresh(readings: list[SensorReadings], use_fastpath: bool) -> Estimator:
    """A new estimator, reset on the first readings, on the chosen path."""
    est = Estimator(HOME)
    est.use_fastpath = use_fastpath
    est.reset(readings[0], height=10.0)
    return est


def timed_run(readings: list[SensorReadings], use_fastpath: bool) -> tuple[dict[str, float], float]:
    """One fresh estimator through ``readings``: median ns per call by kind, and mean CPU ns per tick."""
    est = fresh(readings, use_fastpath)
    update, clock = est.update, time.perf_counter_ns
    samples: dict[str, list[int]] = {}
    for r in readings[1:]:
        t0 = clock()
        update(r, DT)
        samples.setdefault(kind(r), []).append(clock() - t0)
    update, cpu = fresh(readings, use_fastpath).update, time.process_time_ns
    t0 = cpu()
    for r in readings[1:]:
        update(r, DT)
    mean = (cpu() - t0) / (len(readings) - 1)
    return {k: statistics.median(v) for k, v in samples.items()}, mean


def timer_cost(n: int = 100_000) -> float:
    """Median ns of an empty timed call (the per-call timer's own cost)."""
    clock, costs = time.perf_counter_ns, []

    def nothing(_r: object, _dt: float) -> None:
        return None

    for _ in range(n):
        t0 = clock()
        nothing(None, DT)
        costs.append(clock() - t0)
    return statistics.median(costs)


def truth_cost(quad: Quadcopter, readings: list[SensorReadings], repeats: int) -> float:
    """Median over repeats of the mean ns per ``TruthEstimator.update`` call."""
    means = []
    for _ in range(repeats):
        truth = TruthEstimator(quad)
        update, clock = truth.update, time.perf_counter_ns
        t0 = clock()
        for r in readings:
            update(r, DT)
        means.append((clock() - t0) / len(readings))
    return statistics.median(means)


def worker(seconds: float) -> int:
    """One repeat of both paths of the imported tree; prints {path: [medians by kind, mean]} as JSON (exit
    status 2, and nothing on stdout, when the tree's vfc._estimator is not built)."""
    _quad, readings = make_readings(seconds)
    gc.collect()
    gc.freeze()
    if not fastpath.available():
        print(f"vfc._estimator is not built in the tree imported ({fastpath.__file__})", file=sys.stderr)
        return 2
    print(json.dumps({str(p): timed_run(readings, p) for p in (False, True)}))
    return 0


def in_process_runs(readings: list[SensorReadings], repeats: int) -> dict[str, list]:
    """``repeats`` runs of each path in this process, interleaved: {"python" | "c": [(rows, mean), ...]}."""
    paths = (False, True) if fastpath.available() else (False,)
    runs: dict[str, list] = {"python" if not p else "c": [] for p in paths}
    for _ in range(repeats):   # interleaved, so load changes hit both paths alike
        for p in paths:
            runs["c" if p else "python"].append(timed_run(readings, p))
    return runs


def subprocess_runs(before: Path, seconds: float, repeats: int) -> dict[str, list]:
    """``repeats`` rounds of a fresh worker process of this tree and of ``before``, the order alternating:
    {"python" | "c" | "before": [(rows, mean), ...]} (the Python filters of this tree)."""
    runs: dict[str, list] = {"python": [], "c": [], "before": []}
    for r in range(repeats):
        for tree in ((ROOT, before) if r % 2 == 0 else (before, ROOT)):
            env = dict(os.environ, PYTHONPATH=str(tree))
            out = subprocess.run([sys.executable, __file__, "--worker", "--seconds", str(seconds)], env=env,
                                 capture_output=True, text=True, cwd="/tmp")
            if out.returncode != 0:
                raise SystemExit(f"bench_estimator: the worker for {tree} failed: {out.stderr.strip()[-400:]}")
            result = json.loads(out.stdout.splitlines()[-1])
            if tree == ROOT:
                runs["python"].append(result["False"])
                runs["c"].append(result["True"])
            else:
                runs["before"].append(result["True"])
    return runs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="fresh runs through the readings (median shown)")
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds of readings")
    ap.add_argument("--before", type=Path, help="another checkout (its extensions built): the reference")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--no-write", action="store_true", help="print only; leave BENCHMARKS.md alone")
    args = ap.parse_args(argv)
    if args.worker:
        return worker(args.seconds)
    quad, readings = make_readings(args.seconds)
    gc.collect()
    gc.freeze()   # the pre-made readings are long-lived: keep their traversal out of the estimator's bill
    counts: dict[str, int] = {}
    for r in readings[1:]:
        counts[kind(r)] = counts.get(kind(r), 0) + 1
    if args.before is not None:
        runs = subprocess_runs(args.before.resolve(), args.seconds, args.repeats)
    else:
        runs = in_process_runs(readings, args.repeats)
    rows = {p: {k: statistics.median(run[0][k] for run in runs[p]) for k in counts} for p in runs}
    mean = {p: statistics.median(run[1] for run in runs[p]) for p in runs}
    fast = "c" in runs
    before = "before" in runs
    head = ["| ticks carrying | share of ticks | median us per call, Python filters | median us per call, "
            f"{'C fast path' if fast else '(not built)'} | Python / C |"]
    if before:
        head = [head[0] + f" median us per call, C fast path of {args.before} (before) | before / C |"]
    table = [*head, "|---|---:|---:|---:|---:|" + ("---:|---:|" if before else "")]

    def cells(by_path: dict[str, float]) -> str:
        py, c, ref = by_path["python"], by_path.get("c"), by_path.get("before")
        out = f"{py / 1e3:.2f} | {c / 1e3:.2f} | {py / c:.2f}" if c is not None else f"{py / 1e3:.2f} | - | -"
        if ref is not None and c is not None:
            out += f" | {ref / 1e3:.2f} | {ref / c:.2f}"
        return out

    total = sum(counts.values())
    for k in sorted(counts, key=lambda k: -counts[k]):
        table.append(f"| {k} | {counts[k] / total:.1%} | {cells({p: rows[p][k] for p in runs})} |")
    table.append(f"| mean per tick (untimed loop, CPU time) | 100% | {cells(mean)} |")
    table.append(f"| TruthEstimator.update, mean | | {truth_cost(quad, readings, args.repeats) / 1e3:.2f} | | |")
    table.append(f"| (timer cost of one empty timed call) | | {timer_cost() / 1e3:.2f} | | |")
    imu = rows["c" if fast else "python"]["IMU only"] / 1e3
    verdict = f"Target (IMU-only median <= {TARGET_US:g} us): {imu:.2f} us, {'met' if imu <= TARGET_US else 'NOT met'}."
    how = ("each repeat a fresh process per tree, the trees' order alternating" if before
           else "the two paths' repeats interleaved")
    lines = [
        SECTION,
        "",
        f"Command: `.venv/bin/python benchmarks/bench_estimator.py{' --before ' + str(args.before) if before else ''}` "
        f"(median of {args.repeats} runs through {args.seconds:g} s of default-noise readings of a hovering "
        f"`luukkonen2011` at {RATE:.0f} Hz; {how}; the estimates of both paths are equal bit for bit, "
        "tests/unit/test_estimator_fastpath.py).",
        "",
        *[f"- {k}: {v}" for k, v in machine_facts().items()],
        "",
        *table,
        "",
        verdict,
        "",
    ]
    section = "\n".join(lines)
    print(section)
    if not args.no_write:
        write_section(BENCHMARKS_MD, SECTION, "\n".join(lines[2:]))
        print(f"wrote the {SECTION!r} section of {BENCHMARKS_MD}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
