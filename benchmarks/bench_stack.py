"""Real-time factor of the whole vehicle (physics, sensors, estimator, controller) flying a mission headless,
and with the MAVLink bridge streaming to one connected ground station, at --speedup max.

    .venv/bin/python benchmarks/bench_stack.py [--repeats 5] [--no-write]

Reference in the same process (the machine is shared and noisy): the plain-Python RK4 of the seed
equations from ../shared/tools/limit/quad_rk4.py, timed between the runs; each figure is also given as
a ratio to it. Results go to BENCHMARKS.md, section "## Whole stack".
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import socket
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from report import machine_lines, write_section  # noqa: E402

from sim.geodesy import Home, LocalTangentPlane  # noqa: E402
from vfc.mission import Mission, MissionItem  # noqa: E402
from vfc.mission.items import Cmd, Frame  # noqa: E402
from vfc.sitl import SimConfig, Simulation  # noqa: E402
from vfc.types import Mode  # noqa: E402

HOME = Home(-35.363261, 149.165230, 584.0)


def square_mission(side: float = 50.0, alt: float = 10.0) -> Mission:
    """Takeoff, four legs of ``side`` metres at ``alt``, RTL: about 60-80 s of flight at 5 m/s."""
    ltp = LocalTangentPlane(HOME)
    corners = [(0.0, side), (side, side), (side, 0.0), (0.0, 0.0)]
    items = [MissionItem(Cmd.NAV_TAKEOFF, Frame.GLOBAL_RELATIVE_ALT, 0, 0, 0, math.nan, 0.0, 0.0, alt)]
    for e, n in corners:
        lat, lon, _ = ltp.geodetic_from_enu(e, n, 0.0)
        items.append(MissionItem(Cmd.NAV_WAYPOINT, Frame.GLOBAL_RELATIVE_ALT, 0, 0, 0, math.nan, lat, lon, alt))
    items.append(MissionItem(Cmd.NAV_RETURN_TO_LAUNCH, Frame.MISSION, 0, 0, 0, 0, 0.0, 0.0, 0.0))
    return Mission(tuple(items), home=(HOME.lat_deg, HOME.lon_deg, HOME.alt_m))


def fly(with_bridge: bool, log_path: Path | None = None,
        fast_estimator: bool = True) -> tuple[float, float, float]:
    """One mission flight; returns (simulated seconds flown, wall seconds, this process's CPU seconds: on a
    shared machine the CPU time is the steadier figure). ``fast_estimator`` False: the
    estimator runs its Python filters only (``Estimator.use_fastpath``), the same flight bit for bit."""
    sim = Simulation(SimConfig(home=HOME, seed=1))
    sim.estimator.use_fastpath = fast_estimator
    logger = None
    if log_path is not None:
        from logs.writer import FlightLogger

        logger = FlightLogger(log_path, sim.vehicle, {"benchmark": "bench_stack"})
    sink = bridge = None
    if with_bridge:
        from mavlink_bridge.bridge import MavlinkBridge
        from mavlink_bridge.links import LinkSpec

        sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sink.bind(("127.0.0.1", 0))
        bridge = MavlinkBridge(sim.vehicle, [LinkSpec("udpout", "127.0.0.1", sink.getsockname()[1])])
        sim.observers.append(lambda _s: bridge.pump())
    v = sim.vehicle
    assert v.upload_mission(square_mission()).ok
    sim.run(5.0, until=lambda s: not s.fc.prearm_failures())
    assert v.set_mode(Mode.AUTO).ok and v.arm().ok
    t0_sim, t0, c0 = sim.time, time.perf_counter(), time.process_time()
    sim.run(600.0, until=lambda s: not s.fc.armed)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    flown = sim.time - t0_sim
    if bridge is not None:
        bridge.close()
        sink.close()
    if logger is not None:
        logger.close()
    assert not sim.quad.crashed and not sim.fc.armed, "the benchmark mission did not complete"
    return flown, wall, cpu


def reference_rate(steps: int = 40_000) -> float:
    """Steps per second of the shared plain-Python RK4 reference (quad_rk4.py), in this process."""
    # ../shared beside the main checkout; a worktree under /work/wt has it two levels up
    candidates = [p / "shared" / "tools" / "limit" / "quad_rk4.py" for p in (ROOT.parent, ROOT.parent.parent)]
    found = [p for p in candidates if p.exists()]
    if not found:
        return math.nan
    path = found[0]
    ns: dict = {}
    exec(compile(path.read_text(), str(path), "exec"), ns)   # the reference's functions, not its __main__
    s = [0, 0, 10, 0, 0, 0, 0.01, 0.02, 0, 0, 0, 0]
    hover = ns["M"] * ns["G"] / (4 * ns["K"])
    w2 = [hover * 1.001, hover, hover, hover]
    t0 = time.perf_counter()
    for _ in range(steps):
        s = ns["rk4"](s, w2, 0.001)
    return steps / (time.perf_counter() - t0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--no-write", action="store_true", help="print only, do not update BENCHMARKS.md")
    args = parser.parse_args()
    rows = []
    refs = []
    tmp = Path(tempfile.mkdtemp(prefix="vfc-bench-"))
    log_path = tmp / "bench.mcap"
    cases = (("headless mission (sim + estimator + controller)", False, None),
             ("headless mission with MCAP logging", False, log_path),
             ("mission with the MAVLink bridge streaming to 1 GCS", True, None),
             ("the whole stack: bridge, 1 GCS and MCAP logging", True, log_path),
             ("headless mission, estimator in Python only (reference)", False, None),
             ("the whole stack, estimator in Python only (reference)", True, log_path))
    walls_by_case: dict[int, list[float]] = {i: [] for i in range(len(cases))}
    cpus_by_case: dict[int, list[float]] = {i: [] for i in range(len(cases))}
    flown = 0.0
    for _ in range(args.repeats):        # interleaved, so load changes hit every case alike
        refs.append(reference_rate())
        for i, (_label, bridge, path) in enumerate(cases):
            flown, wall, cpu = fly(bridge, path, fast_estimator=i < 4)
            walls_by_case[i].append(wall)
            cpus_by_case[i].append(cpu)
    for i, (label, _bridge, _path) in enumerate(cases):
        walls = walls_by_case[i]
        rtfs = [flown / w for w in walls]
        rows.append((label, flown, statistics.median(walls), statistics.median(rtfs), min(rtfs), max(rtfs),
                     statistics.median(flown / c for c in cpus_by_case[i])))
    ref = statistics.median(refs)
    gain = [statistics.median(by[ref_i][k] / by[i][k] for k in range(args.repeats))
            for by in (walls_by_case, cpus_by_case) for i, ref_i in ((0, 4), (3, 5))]
    size = log_path.stat().st_size
    import logs as vfc_logs

    t0 = time.perf_counter()
    flight = vfc_logs.read(log_path)
    read_s = time.perf_counter() - t0
    messages = sum(flight.topics.values())
    overhead = [(walls_by_case[1][k] - walls_by_case[0][k]) / walls_by_case[1][k] for k in range(args.repeats)]
    overhead_b = [(walls_by_case[3][k] - walls_by_case[2][k]) / walls_by_case[3][k] for k in range(args.repeats)]
    shutil.rmtree(tmp, ignore_errors=True)
    lines = [
        "Command: `.venv/bin/python benchmarks/bench_stack.py` (median of "
        f"{args.repeats} flights per row; `--speedup max`, i.e. no pacing; flying on the estimator with "
        "sensor noise). Mission: takeoff to 10 m, four 50 m legs at 5 m/s, RTL and land.",
        "",
        *machine_lines(),
        f"- reference in the same process: plain-Python RK4 of the seed equations (quad_rk4.py), median "
        f"{ref:,.0f} steps/s",
        "",
        "| what | simulated s | wall s (median) | real-time factor median (min-max) | sim s per reference step "
        "| real-time factor on CPU time (median) |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for label, flown, wall, rtf, lo, hi, cpu_rtf in rows:
        lines.append(f"| {label} | {flown:.1f} | {wall:.3f} | {rtf:.0f}x ({lo:.0f}-{hi:.0f}) | "
                     f"{rtf / ref * 1e3:.2f} ms | {cpu_rtf:.0f}x |")
    lines += [
        "",
        f"Logging: its share of the run's wall time, median of the paired runs: {statistics.median(overhead):.1%} "
        f"headless, {statistics.median(overhead_b):.1%} with the bridge (target at most 10%). Log size "
        f"{size / 1e6:.2f} MB for {flown:.0f} simulated s = {size / 1e6 / flown * 60:.2f} MB per simulated "
        f"minute (lz4 chunks); `logs.read` reads its {messages:,} messages in {read_s:.2f} s "
        f"({messages / read_s:,.0f} messages/s).",
        "",
        f"Estimator fast path (vfc._estimator): the paired runs' wall-time ratio Python-only / fast path, median: "
        f"{gain[0]:.2f} headless, {gain[1]:.2f} for the whole stack (on CPU time: {gain[2]:.2f} and "
        f"{gain[3]:.2f}).",
        "",
        "Targets: a 60 s mission at least 50x real time headless (issue 3); the whole stack with a ground station "
        "at least 100x (issue 4); issue 15: at least 250x headless and 200x for the whole stack: "
        f"{rows[0][3]:.0f}x headless ({'met' if rows[0][3] >= 250 else 'NOT met'}), {rows[3][3]:.0f}x for the "
        f"whole stack ({'met' if rows[3][3] >= 200 else 'NOT met'}) on this run's wall clock.",
    ]
    text = "\n".join(lines)
    print(text)
    if not args.no_write:
        write_section(ROOT / "BENCHMARKS.md", "## Whole stack", text)
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONHASHSEED", "0")
    sys.exit(main())
