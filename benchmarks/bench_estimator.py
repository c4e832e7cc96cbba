"""Estimator speed: microseconds per ``Estimator.update`` call, by what the tick carries.

    .venv/bin/python benchmarks/bench_estimator.py [--repeats 5] [--seconds 20] [--no-write]

Readings: ``--seconds`` of ``sim.sensors`` samples (defaults, noise on) of a hovering ``luukkonen2011`` at
400 Hz, made once beforehand (and moved out of the garbage collector's sight with ``gc.freeze``), so only
the estimator is timed. Each repeat runs a fresh ``Estimator``
through all of them and times every call (``time.perf_counter_ns``); a row is the median over the calls of
its kind, and the table shows the median of the repeats. The timer's own cost (an empty timed call) is
measured and shown, not subtracted. "mean per tick" is the whole run's wall time over its ticks (no
per-call timer): what the 400 Hz loop pays on average. Target: the IMU-only median <= 10 us.

Two columns, interleaved repeats: the Python filters alone (``Estimator.use_fastpath = False``, the
reference) and the compiled per-IMU-sample path (``vfc._estimator``, when built), and their ratio.

Writes the table into the "## Estimator" section of BENCHMARKS.md (other sections are kept).
"""

from __future__ import annotations

import argparse
import gc
import statistics
import sys
import time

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
    """One fresh estimator through ``readings``: median ns per call by kind, and mean ns per tick."""
    est = fresh(readings, use_fastpath)
    update, clock = est.update, time.perf_counter_ns
    samples: dict[str, list[int]] = {}
    for r in readings[1:]:
        t0 = clock()
        update(r, DT)
        samples.setdefault(kind(r), []).append(clock() - t0)
    update = fresh(readings, use_fastpath).update
    t0 = clock()
    for r in readings[1:]:
        update(r, DT)
    mean = (clock() - t0) / (len(readings) - 1)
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="fresh runs through the readings (median shown)")
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds of readings")
    ap.add_argument("--no-write", action="store_true", help="print only; leave BENCHMARKS.md alone")
    args = ap.parse_args(argv)
    quad, readings = make_readings(args.seconds)
    gc.collect()
    gc.freeze()   # the pre-made readings are long-lived: keep their traversal out of the estimator's bill
    counts: dict[str, int] = {}
    for r in readings[1:]:
        counts[kind(r)] = counts.get(kind(r), 0) + 1
    paths = (False, True) if fastpath.available() else (False,)
    runs: dict[bool, list] = {p: [] for p in paths}
    for _ in range(args.repeats):   # interleaved, so load changes hit both paths alike
        for p in paths:
            runs[p].append(timed_run(readings, p))
    rows = {p: {k: statistics.median(run[0][k] for run in runs[p]) for k in counts} for p in paths}
    mean = {p: statistics.median(run[1] for run in runs[p]) for p in paths}
    fast = paths[-1]
    table = ["| ticks carrying | share of ticks | median us per call, Python filters | median us per call, "
             f"{'C fast path' if fast else '(not built)'} | Python / C |", "|---|---:|---:|---:|---:|"]

    def cells(py: float, c: float) -> str:
        return f"{py / 1e3:.2f} | {c / 1e3:.2f} | {py / c:.2f}" if fast else f"{py / 1e3:.2f} | - | -"

    total = sum(counts.values())
    for k in sorted(counts, key=lambda k: -counts[k]):
        table.append(f"| {k} | {counts[k] / total:.1%} | {cells(rows[False][k], rows[fast][k])} |")
    table.append(f"| mean per tick (untimed loop) | 100% | {cells(mean[False], mean[fast])} |")
    table.append(f"| TruthEstimator.update, mean | | {truth_cost(quad, readings, args.repeats) / 1e3:.2f} | | |")
    table.append(f"| (timer cost of one empty timed call) | | {timer_cost() / 1e3:.2f} | | |")
    imu = rows[fast]["IMU only"] / 1e3
    verdict = f"Target (IMU-only median <= {TARGET_US:g} us): {imu:.2f} us, {'met' if imu <= TARGET_US else 'NOT met'}."
    lines = [
        SECTION,
        "",
        f"Command: `.venv/bin/python benchmarks/bench_estimator.py` (median of {args.repeats} runs through "
        f"{args.seconds:g} s of default-noise readings of a hovering `luukkonen2011` at {RATE:.0f} Hz; "
        "the two paths' repeats interleaved; the estimates of both are equal bit for bit, "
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
