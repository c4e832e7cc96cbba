"""Bulk transfers (FTP burst reads, log data, log listings) sent a few frames per bridge round.

A transfer is an iterator of messages for one peer. ``PacedStreams.pump`` sends from every running
transfer while the peer's token bucket allows: at most ``rate`` frames per second of wall time per peer, at
most ``burst`` at once, so a receiver's socket buffer (about 200 datagrams by default on Linux) is never
flooded and the telemetry between them keeps flowing, and the loop never spends long on one round. A new
transfer under the same key replaces the old one (a client that asks again wants the new answer).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Hashable, Iterator
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

log = logging.getLogger("vfc.mavlink")

DEFAULT_RATE = 1500.0    # frames per second of wall time per peer (benchmarks/bench_ftp.py measures it)
DEFAULT_BURST = 48       # frames at most in one round per peer


@dataclass
class _Bucket:
    tokens: float
    stamp: float


PeerT = TypeVar("PeerT", bound=Hashable)
Key = tuple[Any, ...]   # ("ftp", client, session), ("log", peer, ...): the kind first


class PacedStreams(Generic[PeerT]):
    """Running bulk transfers, paced per peer (see the module docstring), of the bridge's peer type."""

    def __init__(self, rate: float = DEFAULT_RATE, burst: int = DEFAULT_BURST) -> None:
        self.rate, self.burst = rate, burst
        self._streams: dict[Key, tuple[PeerT, Iterator]] = {}
        self._buckets: dict[PeerT, _Bucket] = {}
        self.on_start: Callable[[], None] = lambda: None   # called when a transfer starts (the bridge's rounds)

    @property
    def round_gap(self) -> float:
        """The longest wall time [s] between two rounds that keeps every transfer at ``rate``: half the time an
        empty bucket takes to fill (a paced loop that sleeps longer would cap them at ``burst`` per round)."""
        return 0.5 * self.burst / self.rate

    def __len__(self) -> int:
        return len(self._streams)

    def running(self) -> list[Key]:
        """The keys of the running transfers."""
        return list(self._streams)

    def start(self, key: Key, peer: PeerT, frames: Iterator) -> None:
        """Send ``frames`` to ``peer`` from the next round on (replacing the transfer under ``key``)."""
        self.cancel(key)
        self._streams[key] = (peer, frames)
        self.on_start()

    def cancel(self, key: Key) -> None:
        """Stop the transfer under ``key`` (its iterator is closed)."""
        old = self._streams.pop(key, None)
        if old is not None and hasattr(old[1], "close"):
            old[1].close()

    def pump(self, now: float, send: Callable[[PeerT, Any], None],
             alive: Callable[[PeerT], bool] = lambda peer: True) -> None:
        """Send what the buckets allow now; ``alive(peer)`` False drops a peer's transfers."""
        for key, (peer, frames) in list(self._streams.items()):
            if not alive(peer):
                self.cancel(key)
                continue
            bucket = self._buckets.get(peer)
            if bucket is None:
                bucket = self._buckets[peer] = _Bucket(float(self.burst), now)
            bucket.tokens = min(float(self.burst), bucket.tokens + (now - bucket.stamp) * self.rate)
            bucket.stamp = now
            while bucket.tokens >= 1.0:
                try:
                    msg = next(frames, None)
                except (OSError, ValueError) as err:   # a file that went bad mid-transfer: drop it, fly on
                    log.error("transfer %s stopped: %s", key, err)
                    msg = None
                if msg is None:
                    self._streams.pop(key, None)
                    break
                send(msg, peer)
                bucket.tokens -= 1.0
        if not self._streams:
            self._buckets.clear()
