"""The pytest plugin's start-up: fixture start to armable, in-process (what ``vfc_vehicle`` does) against a
``vfc run`` subprocess (the reference, measured in the same run).

    .venv/bin/python benchmarks/bench_testing.py [--repeats 20] [--process-repeats 10] [--no-write]

"Armable" is measured twice: when the vehicle's own pre-arm checks pass (``start()`` returns) and when a
pymavlink ground station on the vehicle's ``pymavlink`` connection string receives a SYS_STATUS with the
pre-arm bit healthy (what a test's GCS waits for). Each in-process row builds a fresh ``TestVehicle``
(simulation, bridge, proxy, MCAP log) in this process; the subprocess row starts ``vfc run`` through
``vfc.testing.process.Launcher`` and waits for the same SYS_STATUS. Results go to BENCHMARKS.md,
"## Test fixtures (vfc.testing)".
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil
from report import machine_lines, write_section

from vfc.testing.process import Launcher
from vfc.testing.vehicle import TestVehicle, VehicleConfig

ROOT = Path(__file__).resolve().parents[1]
mav = mavutil.mavlink
SECTION = "## Test fixtures (vfc.testing)"


def wait_armable_sys_status(url: str, timeout: float = 60.0) -> float:
    """Listen on ``url`` until a SYS_STATUS says armable; the wall time it arrived (time.monotonic)."""
    conn = mavutil.mavlink_connection(url, source_system=255, source_component=190)
    try:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            msg = conn.recv_match(type="SYS_STATUS", blocking=True, timeout=0.5)
            if msg is not None and msg.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK:
                return time.monotonic()
        raise TimeoutError(f"no armable SYS_STATUS on {url} within {timeout:g} s")
    finally:
        conn.close()


def in_process(config: VehicleConfig, directory: Path) -> tuple[float, float, float]:
    """(s to armable by the vehicle's checks, s to the GCS's armable SYS_STATUS, simulated s at armable)."""
    t0 = time.monotonic()
    vehicle = TestVehicle(config, directory)
    try:
        vehicle.start()
        if not config.warmup:
            vehicle.wait_until(lambda: not vehicle.call(lambda sim: sim.fc.prearm_failures()), 60)
        ready = time.monotonic()
        seen = wait_armable_sys_status(vehicle.pymavlink)
        return ready - t0, seen - t0, vehicle.time
    finally:
        vehicle.stop()


def subprocess_start(directory: Path, speedup: float) -> float:
    """Seconds from starting ``vfc run`` to the GCS's armable SYS_STATUS."""
    launcher = Launcher(directory)
    t0 = time.monotonic()
    try:
        vehicle = launcher.start(speedup=speedup)
        seen = wait_armable_sys_status(f"udpin:127.0.0.1:{vehicle.port}")
        return seen - t0
    finally:
        launcher.stop_all()


FIRST_START = """
import sys, tempfile, time
t0 = time.monotonic()
from vfc.testing.vehicle import TestVehicle, VehicleConfig
vehicle = TestVehicle(VehicleConfig(), tempfile.mkdtemp())
vehicle.start()
print(time.monotonic() - t0)
vehicle.stop()
"""


def first_start_with_imports() -> float:
    """Seconds a fresh interpreter takes to import the plugin's vehicle and start one (the first fixture of
    a pytest session pays this once)."""
    out = subprocess.run([sys.executable, "-c", FIRST_START], capture_output=True, text=True, check=True,
                         timeout=120)
    return float(out.stdout.split()[-1])


def median_ms(values: list[float]) -> str:
    return f"{statistics.median(values) * 1000:.0f}"


def spread_ms(values: list[float]) -> str:
    return f"{min(values) * 1000:.0f}-{max(values) * 1000:.0f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20, help="in-process starts per row")
    parser.add_argument("--process-repeats", type=int, default=10, help="vfc run starts")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    rows = []
    base = Path(tempfile.mkdtemp(prefix="bench_testing_"))
    cases = [("in-process, warm-up unpaced, then speedup 10 (the default)", VehicleConfig(speedup=10.0)),
             ("in-process, paced from t = 0 at speedup 10", VehicleConfig(speedup=10.0, warmup=False)),
             ("in-process, paced from t = 0 at speedup 1", VehicleConfig(speedup=1.0, warmup=False))]
    reference: list[float] = []
    for k in range(args.process_repeats):
        directory = base / f"process{k}"
        directory.mkdir()
        reference.append(subprocess_start(directory, 10.0))
    for name, config in cases:
        ready, seen, sim_t = [], [], []
        for k in range(args.repeats):
            directory = base / f"{len(rows)}_{k}"
            directory.mkdir()
            r, s, t = in_process(config, directory)
            ready.append(r)
            seen.append(s)
            sim_t.append(t)
        rows.append((name, ready, seen, sim_t))
        print(f"{name}: armable {median_ms(ready)} ms, GCS sees it {median_ms(seen)} ms", flush=True)
    first = [first_start_with_imports() for _ in range(args.process_repeats)]
    ref = statistics.median(reference)
    print(f"vfc run subprocess at speedup 10: GCS sees armable {median_ms(reference)} ms", flush=True)
    lines = ["Command: `.venv/bin/python benchmarks/bench_testing.py` (median of "
             f"{args.repeats} starts per in-process row, {args.process_repeats} for the subprocess reference; "
             "each start builds a fresh vehicle with its proxy, bridge and MCAP log; the machine is shared, "
             "other jobs were running).", "", *machine_lines(), "",
             "| start | armable (vehicle's checks) ms, median (min-max) | GCS sees armable SYS_STATUS ms, "
             "median (min-max) | simulated s at armable | subprocess median / this median |",
             "|---|---:|---:|---:|---:|"]
    for name, ready, seen, sim_t in rows:
        lines.append(f"| {name} | {median_ms(ready)} ({spread_ms(ready)}) | {median_ms(seen)} ({spread_ms(seen)}) "
                     f"| {statistics.median(sim_t):.2f} | {ref / statistics.median(seen):.1f} |")
    lines.append(f"| in-process, the first of a session: imports included (fresh interpreter, "
                 f"{args.process_repeats} runs) | {median_ms(first)} ({spread_ms(first)}) | - | - | "
                 f"{ref / statistics.median(first):.2f} |")
    lines.append(f"| `vfc run` subprocess at speedup 10 (reference) | - | {median_ms(reference)} "
                 f"({spread_ms(reference)}) | - | 1.0 |")
    lines += ["", "Target: the fixture armable in under 0.5 s (issue 13). The fixtures start in-process (a thread "
              "stepping the simulation and the bridge): a subprocess spends most of its start importing numpy, "
              "scipy and pymavlink before it binds a socket, a thread only builds the vehicle. The estimator's "
              "at-rest alignment (pre-arm checks pass after the simulated time in the table) is run unpaced "
              "by default; at speedup 10 it costs little even paced, at speedup 1 it is the whole difference. "
              "The first vehicle of a pytest session (of each xdist worker) also pays the imports once, about what "
              "the subprocess pays at every start; the ratio column compares the GCS-side armable times."]
    text = "\n".join(lines)
    print(text)
    if not args.no_write:
        write_section(ROOT / "BENCHMARKS.md", SECTION, text)
    return 0 if math.isfinite(ref) else 1


if __name__ == "__main__":
    sys.exit(main())
