"""What one telemetry frame and one quiet tick cost the MAVLink bridge (issue 15: the bridge's share of a tick).

    .venv/bin/python benchmarks/bench_bridge_frames.py [--repeats 7] [--no-write]

Per default telemetry message (``mavlink_bridge.telemetry.STREAMS``, built from a flying vehicle's snapshot):
pymavlink's ``msg.pack`` (the reference, in the same run) against ``mavlink_bridge.framing.frame_v2`` (the
bridge's path for an unsigned MAVLink 2 peer), the bytes checked equal; and ``MavlinkBridge.pump`` on a tick
where nothing is due (the cost most of the 400 ticks of a simulated second pay), against the same bridge
running its full round at every tick. CPU time, median of
``--repeats`` runs of a few thousand calls each. Results go to BENCHMARKS.md, section "## MAVLink frames".
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from report import machine_lines, write_section  # noqa: E402

from mavlink_bridge import framing  # noqa: E402
from mavlink_bridge import telemetry as tm  # noqa: E402
from mavlink_bridge.bridge import MavlinkBridge  # noqa: E402
from mavlink_bridge.links import LinkSpec  # noqa: E402
from vfc.sitl import SimConfig, Simulation  # noqa: E402


def per_call(fn, calls: int) -> float:
    """CPU seconds per call of ``fn`` over ``calls`` calls."""
    t0 = time.process_time()
    for _ in range(calls):
        fn()
    return (time.process_time() - t0) / calls


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--no-write", action="store_true", help="print only, do not update BENCHMARKS.md")
    args = parser.parse_args()
    sim = Simulation(SimConfig(seed=1))
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    bridge = MavlinkBridge(sim.vehicle, [LinkSpec("udpout", "127.0.0.1", sink.getsockname()[1])])
    sim.observers.append(lambda _s: bridge.pump())
    sim.run(3.0)
    ctx = bridge._context()
    packer = bridge.packer
    rows = []
    total_ref = total_new = 0.0
    for build, rate in tm.STREAMS.values():
        if rate <= 0:
            continue
        msg = build(ctx)
        packer.seq = 17
        if framing.frame_v2(msg, 17, packer.srcSystem, packer.srcComponent) != msg.pack(packer):
            raise SystemExit(f"{msg.get_type()}: frame_v2 differs from pymavlink's frame")
        ref = statistics.median(per_call(lambda m=msg: m.pack(packer), 3000) for _ in range(args.repeats))
        new = statistics.median(per_call(lambda m=msg: framing.frame_v2(m, 17, 1, 1), 3000)
                                for _ in range(args.repeats))
        rows.append((msg.get_type(), rate, ref, new))
        total_ref += ref * rate
        total_new += new * rate
    while bridge.vehicle.tick % 30 == 0 or bridge._quiet_until <= bridge.vehicle.tick:
        sim.step()   # to a tick with nothing due (no armable check, no message)
    idle = statistics.median(per_call(bridge.pump, 20000) for _ in range(args.repeats))
    clock, vehicle = bridge.clock, bridge.vehicle   # the reference: the full round, as every tick ran it before
    every = statistics.median(per_call(lambda: bridge._round(clock(), vehicle.tick, False), 20000)
                              for _ in range(args.repeats))
    bridge.close()
    sink.close()
    lines = [
        "Command: `.venv/bin/python benchmarks/bench_bridge_frames.py` (CPU time per call, median of "
        f"{args.repeats} runs of 3000 calls; messages built from the snapshot of a vehicle 3 s after start; "
        "reference in the same run: pymavlink's `msg.pack`).",
        "",
        *machine_lines(),
        "",
        "| message | default rate [Hz] | pymavlink `pack` [us] | `framing.frame_v2` [us] | ratio |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, rate, ref, new in rows:
        lines.append(f"| {name} | {rate:g} | {ref * 1e6:.2f} | {new * 1e6:.2f} | {ref / new:.1f}x |")
    lines += [
        "",
        f"Packing the default telemetry (all streams at their default rates): {total_ref * 1e6:.0f} us per "
        f"simulated second with pymavlink, {total_new * 1e6:.0f} us with `frame_v2` "
        f"({total_ref / 400 * 1e6:.2f} and {total_new / 400 * 1e6:.2f} us per 400 Hz tick); the frames are "
        "byte-identical (checked here for each, and for every message of the dialect by tests/unit/test_framing.py).",
        "",
        f"`MavlinkBridge.pump` on a tick with nothing due: {idle * 1e6:.2f} us; the full round it skips there "
        f"(`_round`, which every tick ran before; the sockets still read once a millisecond): "
        f"{every * 1e6:.2f} us ({every / idle:.1f}x). The flight as a whole: '## Whole stack'.",
    ]
    text = "\n".join(lines)
    print(text)
    if not args.no_write:
        write_section(ROOT / "BENCHMARKS.md", "## MAVLink frames", text)
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONHASHSEED", "0")
    sys.exit(main())
