"""What one paced vehicle costs: CPU of a ``vfc run --speedup 1`` process (from /proc/PID/stat, utime + stime)
over a window of wall time after a warm-up, with and without its MCAP log and with 0, 1 or 2 pymavlink ground
stations listening on its two links and sending a HEARTBEAT at 1 Hz, against what its ticks alone cost.

    .venv/bin/python benchmarks/bench_idle.py [--seconds 20] [--warmup 5] [--repeats 3] [--baseline TREE] [--no-write]

Reference in the same run: the same number of ticks of the same vehicle (disarmed on the ground, as the
paced one is) stepped at full speed in this process, headless ("ticks only") and with the MAVLink bridge
streaming to two sockets (and the log, for the logging rows): CPU seconds per simulated second is the % of
a core those ticks cost at real time. Results go to BENCHMARKS.md, section "## Idle cost of a paced vehicle".
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from report import machine_lines, write_section  # noqa: E402

CLK_TCK = os.sysconf("SC_CLK_TCK")

GROUND_STATION = r"""
import os, select, signal, sys, time
os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil
conns = [mavutil.mavlink_connection(f"udpin:127.0.0.1:{p}", source_system=255, source_component=190)
         for p in sys.argv[1:]]
signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
print("ready", flush=True)
next_beat = time.monotonic()
while True:
    now = time.monotonic()
    if now >= next_beat:
        next_beat += 1.0
        for c in conns:   # (a udpin connection sends nothing until it has heard the vehicle)
            c.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        conns[0].mav.timesync_send(0, time.monotonic_ns())   # its answer's round trip: the reply latency
    ready, _, _ = select.select([c.port for c in conns], [], [], max(0.0, next_beat - time.monotonic()))
    for c in conns:
        if c.port in ready:
            while (m := c.recv_msg()) is not None:
                if m.get_type() == "TIMESYNC" and m.tc1 != 0:
                    print(f"rtt {(time.monotonic_ns() - m.ts1) / 1e6:.3f}", flush=True)
"""


@dataclass
class Sample:
    """One measured window of one ``vfc run`` process."""

    cpu_percent: float    # % of one core over the window (utime + stime)
    rtf: float            # simulated s per wall s over the whole run (from its "stopped at" line)
    rtts: list[float]     # ms of wall time from a TIMESYNC request to its answer (with a ground station)


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 nobody is bound to now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cpu_seconds(pid: int) -> float:
    """utime + stime of process ``pid`` (all its threads) [s], from /proc/PID/stat."""
    text = Path(f"/proc/{pid}/stat").read_text()
    fields = text[text.rindex(")") + 2:].split()   # after "pid (comm) "; fields[0] is field 3, state
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def measure_run(tree: Path, gcs: int, logging: bool, seconds: float, warmup: float, tmp: Path) -> Sample:
    """Start ``vfc run --speedup 1`` of the source tree ``tree`` on two udpout links, ``gcs`` of them with a
    ground station listening, and measure its CPU over ``seconds`` of wall time after ``warmup``."""
    ports = [free_udp_port(), free_udp_port()]
    station = None
    if gcs:
        station = subprocess.Popen([sys.executable, "-c", GROUND_STATION, *map(str, ports[:gcs])],
                                   stdout=subprocess.PIPE, text=True)
        assert station.stdout.readline().strip() == "ready"
    cmd = [sys.executable, "-m", "vfc", "run", "--speedup", "1", "--seed", "1"]
    cmd += [f"--mavlink=udpout:127.0.0.1:{p}" for p in ports]
    cmd += ["--log-dir", str(tmp)] if logging else ["--no-log"]
    env = {**os.environ, "PYTHONPATH": str(tree)}
    vehicle = subprocess.Popen(cmd, cwd=tmp, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        banner = vehicle.stdout.readline()   # printed once the vehicle is built and its clock started
        started = time.monotonic()
        time.sleep(warmup)
        c0, w0 = cpu_seconds(vehicle.pid), time.monotonic()
        time.sleep(seconds)
        c1, w1 = cpu_seconds(vehicle.pid), time.monotonic()
        vehicle.send_signal(signal.SIGTERM)
        wall = time.monotonic() - started
        out, err = vehicle.communicate(timeout=30)
    finally:
        if vehicle.poll() is None:
            vehicle.kill()
            vehicle.wait()
        rtts = []
        if station is not None:
            station.terminate()
            lines, _ = station.communicate(timeout=30)
            rtts = [float(line.split()[1]) for line in lines.splitlines() if line.startswith("rtt ")]
    found = re.search(r"stopped at t = ([0-9.]+) s", out)
    if found is None:
        raise RuntimeError(f"vfc run did not stop cleanly:\n{banner}{out}\n{err}")
    return Sample(100.0 * (c1 - c0) / (w1 - w0), float(found.group(1)) / wall, rtts)


def reference_cost(seconds: float, warmup: float, bridge: bool, logging: bool, tmp: Path) -> float:
    """% of a core that ``seconds`` of simulated ticks cost at real time (CPU s per simulated s x 100),
    stepped at full speed in this process after ``warmup`` simulated seconds: the vehicle ``vfc run`` builds,
    headless or with the bridge streaming to two sockets (as its two udpout links) and the MCAP log."""
    from vfc.app.options import RunOptions, build_simulation
    from vfc.app.recording import start_log

    opts = RunOptions(seed=1, no_log=not logging, log_dir=str(tmp))
    sim = build_simulation(opts)
    sinks, the_bridge, logger = [], None, None
    if bridge:
        from mavlink_bridge.bridge import MavlinkBridge
        from mavlink_bridge.links import LinkSpec

        for _ in range(2):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            sinks.append(s)
        the_bridge = MavlinkBridge(sim, [LinkSpec("udpout", "127.0.0.1", s.getsockname()[1]) for s in sinks])
        sim.observers.append(lambda _s: the_bridge.pump())
    logger = start_log(sim, opts, 1, the_bridge)
    sim.run(warmup)
    c0 = time.process_time()
    sim.run(seconds)
    cost = 100.0 * (time.process_time() - c0) / seconds
    if the_bridge is not None:
        the_bridge.close()
    for s in sinks:
        s.close()
    if logger is not None:
        logger.close()
    return cost


def latency(samples: list[Sample]) -> str:
    """The round trips of every run of a case: median (90th percentile, max) in ms; "-" without any."""
    rtts = sorted(r for s in samples for r in s.rtts)
    if not rtts:
        return "-"
    return (f"{statistics.median(rtts):.1f} ({rtts[min(len(rtts) - 1, int(0.9 * len(rtts)))]:.1f}, "
            f"{rtts[-1]:.1f}), {len(rtts)} requests")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="measured wall-time window per run")
    parser.add_argument("--warmup", type=float, default=5.0, help="wall seconds before the window")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--baseline", type=Path, help="another source tree (with its built extensions) whose "
                        "'vfc run' is measured too, interleaved (e.g. the code before a change)")
    parser.add_argument("--no-write", action="store_true", help="print only, do not update BENCHMARKS.md")
    args = parser.parse_args()
    trees = [("this tree", ROOT)] + ([("baseline", args.baseline.resolve())] if args.baseline else [])
    cases = [(name, g, lg) for name, _ in trees for lg in (False, True) for g in (0, 1, 2)]
    runs: dict[tuple[str, int, bool], list[Sample]] = {c: [] for c in cases}
    refs: dict[str, list[float]] = {"ticks": [], "bridge": [], "bridge+log": []}
    with tempfile.TemporaryDirectory(prefix="vfc-bench-idle-") as tmp_name:
        tmp = Path(tmp_name)
        for _ in range(args.repeats):       # interleaved, so load changes hit every case alike
            refs["ticks"].append(reference_cost(args.seconds, args.warmup, False, False, tmp))
            refs["bridge"].append(reference_cost(args.seconds, args.warmup, True, False, tmp))
            refs["bridge+log"].append(reference_cost(args.seconds, args.warmup, True, True, tmp))
            for name, gcs, logging in cases:
                sample = measure_run(dict(trees)[name], gcs, logging, args.seconds, args.warmup, tmp)
                runs[(name, gcs, logging)].append(sample)
                print(f"{name}: gcs {gcs} log {logging}: {sample.cpu_percent:.2f} % of a core, "
                      f"x{sample.rtf:.3f}", file=sys.stderr, flush=True)
    ref = {k: statistics.median(v) for k, v in refs.items()}
    baseline = f" --baseline {args.baseline}" if args.baseline else ""
    lines = [
        f"Command: `.venv/bin/python benchmarks/bench_idle.py --seconds {args.seconds:g} --warmup "
        f"{args.warmup:g} --repeats {args.repeats}{baseline}`. Each row: a `vfc run --speedup 1 --seed 1` "
        "process on two udpout links (to free ports on 127.0.0.1), disarmed on the ground, with 0, 1 or 2 of "
        "the links answered by a pymavlink ground station (udpin, HEARTBEAT at 1 Hz, reading everything); its "
        f"CPU (utime + stime from /proc/PID/stat) over {args.seconds:g} s of wall time after {args.warmup:g} s "
        f"of warm-up; median of {args.repeats} runs (min-max), all cases interleaved. Reference in the same "
        f"run: the same vehicle's ticks for {args.seconds:g} simulated s stepped at full speed in the benchmark "
        "process (CPU s per simulated s = % of a core at 1x). Real-time factor: simulated s per wall s from "
        "the vehicle's start to the stop signal. Round trip: the first ground station sends a TIMESYNC request "
        "(tc1 = 0) with each heartbeat and times the answer.",
        "",
        *machine_lines(),
        "- the machine was shared with other jobs (2 cores, up to 7 sessions, load average "
        f"{os.getloadavg()[0]:.1f} at the end): a process's own CPU time from /proc is still its own, but "
        "cache and scheduling effects of the load are in every figure alike",
        "",
        f"Reference (median): ticks only {ref['ticks']:.2f} % of a core; ticks with the bridge streaming to 2 "
        f"sockets {ref['bridge']:.2f} %; with the bridge and the MCAP log {ref['bridge+log']:.2f} %.",
        "",
        "| code | log | ground stations | % of a core, median (min-max) | x ticks only "
        "| x ticks with bridge (and log) | real-time factor | TIMESYNC round trip, ms: median (90th pct, max) |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for name, gcs, logging in cases:
        samples = runs[(name, gcs, logging)]
        cpu = [s.cpu_percent for s in samples]
        med = statistics.median(cpu)
        stack = ref["bridge+log" if logging else "bridge"]
        lines.append(f"| {name} | {'yes' if logging else 'no'} | {gcs} | {med:.2f} ({min(cpu):.2f}-{max(cpu):.2f}) "
                     f"| {med / ref['ticks']:.1f} | {med / stack:.2f} | "
                     f"{statistics.median(s.rtf for s in samples):.3f} | {latency(samples)} |")
    text = "\n".join(lines)
    print(text)
    if not args.no_write:
        write_section(ROOT / "BENCHMARKS.md", "## Idle cost of a paced vehicle", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
