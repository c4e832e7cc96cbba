"""Hostile MAVLink traffic, memory: under fire, what the bridge, the controller, the logger and pymavlink
hold stays bounded (tracemalloc). The flood itself, its module docstring and its RSS bound:
test_fuzz_flood.py. Figures go to RELIABILITY.md "## Hostile traffic" (VFC_RELIABILITY_MD=1).
"""

from __future__ import annotations

import tracemalloc

import pytest
from hostile import FLOOD_TYPES, HOSTILE_PORTS, SEED, bench_corpus

from vfc.types import Mode

WARM_UP, MEASURED = 4_000, 6_400


@pytest.mark.slow
def test_memory_stays_bounded(bench, figures):
    """Under fire (every other 400 datagrams a flood of one type, 4 datagrams a tick), after a warm-up of
    4 000 datagrams and 1 600 more, what the bridge, the controller, the logger and pymavlink hold
    (tracemalloc: allocations in mavlink_bridge/, vfc/, logs/ and pymavlink) changes by less than 512 KiB
    over the next 6 400: under 82 bytes a datagram, so one leaked 100-byte object per datagram would fail it
    (the measured jitter, the log's open chunk and index coming and going, is about 200 KiB)."""
    b = bench(hostile_peers=HOSTILE_PORTS, log=True, seed=SEED + 1, keep=False)
    b.take_off(10.0)
    assert b.vehicle.set_mode(Mode.LOITER).ok
    corpus = bench_corpus(b, SEED + 1)
    ours = [tracemalloc.Filter(True, f"*/{d}/*") for d in ("mavlink_bridge", "vfc", "logs", "pymavlink")]

    def fire(n: int) -> None:
        for k in range(n):
            flood = (k // 400) % 2
            b.send_hostile(corpus.flood(FLOOD_TYPES[(k // 800) % len(FLOOD_TYPES)]).data if flood
                           else corpus.datagram().data, k)
            if k % 4 == 3:
                b.step()
        b.settle()

    fire(WARM_UP)
    tracemalloc.start()
    try:
        fire(1_600)
        before = tracemalloc.take_snapshot().filter_traces(ours)
        fire(MEASURED)
        after = tracemalloc.take_snapshot().filter_traces(ours)
    finally:
        tracemalloc.stop()
    growth = sum(s.size_diff for s in after.compare_to(before, "filename"))
    top = after.compare_to(before, "lineno")[:3]
    assert b.bridge.counters["errors"] == 0
    assert growth < 512 * 1024, f"grew {growth} B: {top}"
    sizes = {"peers": sum(len(link.peers) for link in b.bridge.links), "recent commands":
             len(b.bridge.commands._recent), "parameter downloads": len(b.bridge.params._downloads)}
    figures["hostile"]["memory (tracemalloc)"] = (
        f"{growth / 1024:+.1f} KiB held by the bridge, controller, logger and pymavlink over {MEASURED} "
        f"datagrams after the first {WARM_UP + 1600} (limit 512 KiB, jitter about 200 KiB); tables at the "
        f"end: {sizes}")


