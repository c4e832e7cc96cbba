"""A paced ``vfc swarm`` with a ground station on every vehicle and every vehicle logging: does it keep real
time, every default telemetry stream its rate, every request an answer?

    .venv/bin/python benchmarks/bench_swarm_gcs.py [--counts 10,30,100:2] [--seconds 60] [--profile FILE]
                                                   [--no-write]

For each N (``N:K``: with ``--workers K``): ``vfc swarm --count N --speedup 1 --duration S --log-dir TMP
--mavlink udpout:127.0.0.1:P [--workers K]`` in a child process (vehicle k sends to P + 10 k); this process is
the ground station of every vehicle: it sends each
a GCS HEARTBEAT once a second and a REQUEST_MESSAGE(AUTOPILOT_VERSION) every 5 s of wall time (none in the last
2 simulated seconds of the run, whose answers the end would cut off), reads everything, and counts
per vehicle and message. A stream's rate is its count over the vehicle's simulated time seen on the wire (the
first to the last ATTITUDE.time_boot_ms), compared with its default rate (``mavlink_bridge.telemetry.STREAMS``).
The child's real-time factor is the one it prints; its CPU (with its workers') comes from ``wait4``; its peak
RSS is the largest sum over the child and its workers of their resident memory, sampled every second from
/proc (forked workers' shared pages counted once per process; the PSS beside it counts them once). The ground
station's own CPU (this process, on the same cores) and the 1-minute load average at the
start and end of each run are reported beside them. ``--profile FILE`` runs the (first) child under cProfile.

Results go to BENCHMARKS.md, section "## Swarm with ground stations".
"""

from __future__ import annotations

import argparse
import os
import re
import selectors
import socket
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ["MAVLINK20"] = "1"

from proctree import load_average, tree_pss_kib, tree_rss_kib  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402
from report import machine_lines, write_section  # noqa: E402

from mavlink_bridge.telemetry import STREAMS  # noqa: E402

TOLERANCE = 0.10
REQUEST_PERIOD = 5.0
LAST_REQUEST = 2.0   # simulated s before the end after which no request is sent (its answer would be cut off)


def _base_port(count: int) -> int:
    for base in range(41000, 60000, 10 * count + 10):
        socks = []
        try:
            for k in range(count):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", base + 10 * k))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError("no free port range")


def run(count: int, seconds: float, workers: int = 1, profile: str | None = None) -> dict:
    """One swarm of ``count`` for ``seconds`` simulated seconds with a ground station per vehicle, sharded
    across ``workers`` processes (``profile``: run the child under cProfile, its stats to that file)."""
    base = _base_port(count)
    selector = selectors.DefaultSelector()
    socks = []
    for k in range(count):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        s.bind(("127.0.0.1", base + 10 * k))
        s.setblocking(False)
        selector.register(s, selectors.EVENT_READ, k)
        socks.append(s)
    parsers = [mav.MAVLink(None, 255, 190) for _ in range(count)]
    for p in parsers:
        p.robust_parsing = True
    counts = [Counter() for _ in range(count)]
    times: list[list[int]] = [[] for _ in range(count)]
    peers: list[tuple[str, int] | None] = [None] * count
    requests, answers = [0] * count, [0] * count
    with tempfile.TemporaryDirectory() as logs:
        python = [sys.executable] + (["-m", "cProfile", "-o", os.path.abspath(profile)] if profile else [])
        child = subprocess.Popen([*python, "-m", "vfc", "swarm", "--count", str(count), "--speedup", "1",
                                  "--duration", str(seconds), "--log-dir", logs,
                                  "--mavlink", f"udpout:127.0.0.1:{base}",
                                  *(["--workers", str(workers)] if workers > 1 else [])],
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=logs)
        packer = mav.MAVLink(None, 255, 190)
        gcs_cpu0, wall0, load0 = time.process_time(), time.monotonic(), load_average()
        peak_rss, peak_pss, next_rss = 0, 0, time.monotonic()
        next_beat = next_request = time.monotonic() + 1.0
        while True:
            pid, status, usage = os.wait4(child.pid, os.WNOHANG)   # not child.poll(): it would reap the usage
            if pid:
                break
            for key, _ in selector.select(0.05):
                k, s = key.data, key.fileobj
                while True:
                    try:
                        data, addr = s.recvfrom(65535)   # type: ignore[union-attr]
                    except BlockingIOError:
                        break
                    peers[k] = addr
                    for msg in parsers[k].parse_buffer(data) or []:
                        kind = msg.get_type()
                        counts[k][kind] += 1
                        if kind == "ATTITUDE":
                            times[k].append(msg.time_boot_ms)
                        elif kind == "AUTOPILOT_VERSION":
                            answers[k] += 1
            now = time.monotonic()
            if now >= next_rss:
                next_rss = now + 1.0
                peak_rss = max(peak_rss, tree_rss_kib(child.pid))
                peak_pss = max(peak_pss, tree_pss_kib(child.pid))
            if now >= next_beat:
                next_beat = now + 1.0
                beat = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
                for k, s in enumerate(socks):
                    if peers[k] is not None:
                        s.sendto(beat.pack(packer), peers[k])
            if now >= next_request:
                next_request = now + REQUEST_PERIOD
                for k, s in enumerate(socks):   # none in the last LAST_REQUEST s: the answer would come after the end
                    if peers[k] is not None and times[k] and times[k][-1] < (seconds - LAST_REQUEST) * 1000:
                        msg = mav.MAVLink_command_long_message(k + 1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0,
                                                               mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0,
                                                               0, 0)
                        s.sendto(msg.pack(packer), peers[k])
                        requests[k] += 1
        gcs_cpu, wall, load1 = time.process_time() - gcs_cpu0, time.monotonic() - wall0, load_average()
        out = child.stdout.read() if child.stdout else ""
    for s in socks:
        s.close()
    found = re.search(r"stopped at t = ([\d.]+) s \(([\d.]+)x real time\)", out)
    rtf = float(found.group(2)) if found else float("nan")
    names = {mid: mav.mavlink_map[mid].msgname for mid, (_, rate) in STREAMS.items() if rate > 0}
    within = total = 0
    worst = (0.0, "")
    for k in range(count):
        span = (times[k][-1] - times[k][0]) / 1000.0 if len(times[k]) > 1 else 0.0
        for mid, name in names.items():
            rate = STREAMS[mid][1]
            measured = counts[k][name] / span if span > 0 else 0.0
            err = abs(measured - rate) / rate
            total += 1
            within += err <= TOLERANCE
            if err > worst[0]:
                worst = (err, f"sysid {k + 1} {name} {measured:.2f}/s of {rate:g}/s")
    return {"n": count, "sim": seconds, "rtf": rtf, "cpu": usage.ru_utime + usage.ru_stime,
            "rss": max(peak_rss, usage.ru_maxrss) / 1024, "pss": peak_pss / 1024, "workers": workers,
            "load": (load0, load1),
            "within": within, "total": total, "worst": worst,
            "requests": sum(requests), "answers": sum(answers), "status": status,
            "gcs_cpu": gcs_cpu, "wall": wall}


def verdicts(results: list[dict]) -> list[str]:
    """Issue 15's targets for each swarm of 100 run, each said met or not."""
    def said(ok: bool) -> str:
        return "met" if ok else "NOT met"

    out = []
    for r in (r for r in results if r["n"] == 100):
        cpu = r["cpu"] / (r["n"] * r["sim"])
        out.append(f"Targets of issue 15, N = 100 on {r['workers']} worker process(es) for {r['sim']:g} simulated s: "
                   f"real-time factor >= 1.0: {r['rtf']:.2f}x, {said(r['rtf'] >= 0.995)}; every stream within 10% "
                   f"of its rate: {r['within']} of {r['total']}, {said(r['within'] == r['total'])}; no request "
                   f"unanswered: {r['answers']} of {r['requests']}, {said(r['answers'] == r['requests'])}; <= 1% of "
                   f"a core per vehicle: {cpu:.2%}, {said(cpu <= 0.01)} (1-minute load average {r['load'][0]} at "
                   f"the start, {r['load'][1]} at the end: the other sessions' share of the 2 cores).")
    return out or ["No swarm of 100 in this run: issue 15's targets not measured."]


def _configs(text: str) -> list[tuple[int, int]]:
    """``10,30,100:2`` -> [(10, 1), (30, 1), (100, 2)]: vehicle counts, each with its worker count."""
    out = []
    for item in text.split(","):
        n, _, k = item.partition(":")
        out.append((int(n), int(k or 1)))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", default="10,30", help="vehicle counts, N or N:K (K worker processes)")
    parser.add_argument("--seconds", type=float, default=60.0, help="simulated seconds per swarm")
    parser.add_argument("--profile", default=None, metavar="FILE", help="cProfile the first swarm into FILE")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    results = [run(n, args.seconds, k, args.profile if i == 0 else None)
               for i, (n, k) in enumerate(_configs(args.counts))]
    lines = [f"Command: `.venv/bin/python benchmarks/bench_swarm_gcs.py --counts {args.counts} --seconds "
             f"{args.seconds:g}` (each swarm paced at `--speedup 1`, logging, its telemetry read by one ground "
             "station per vehicle that sends a GCS HEARTBEAT once a second and a REQUEST_MESSAGE every 5 s; "
             "vehicles on the ground; CPU of the whole child and its workers, start-up included; the ground "
             "station is this benchmark's process, on the same 2 cores).", "", *machine_lines(), "",
             "| N | workers | simulated s | wall s | real-time factor | CPU per vehicle | ground station CPU | "
             "peak RSS | streams within 10% | requests answered | worst stream | load (1 min) start, end |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---|"]
    for r in results:
        lines.append(f"| {r['n']} | {r['workers']} | {r['sim']:g} | {r['wall']:.1f} | {r['rtf']:.2f}x | "
                     f"{r['cpu'] / (r['n'] * r['sim']):.2%} | {r['gcs_cpu'] / r['wall']:.1%} of a core | "
                     f"{r['rss']:.0f} MB ({r['pss']:.0f} MB PSS) | {r['within']} of {r['total']} | "
                     f"{r['answers']} of {r['requests']} | "
                     f"{r['worst'][1]} ({r['worst'][0]:.1%} off) | {r['load'][0]}, {r['load'][1]} |")
    lines += ["", *verdicts(results)]
    text = "\n".join(lines)
    print(text)
    if not args.no_write:
        write_section(ROOT / "BENCHMARKS.md", "## Swarm with ground stations", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
