"""A small UDP impairment proxy: seeded, bounded, loopback only.

``ImpairmentProxy`` sits between a vehicle's ``udpout`` link and a ground station's ``udpin`` port, on
127.0.0.1 only: the vehicle sends to ``proxy.port``; the proxy passes each datagram on to the client port
(downlink) and the client's answers back to the vehicle (uplink), each direction with its own
``Impairment`` (loss, duplication, reordering, delay), changeable while it runs (``proxy.set(...)``). Every
random draw comes from a numpy Generator per direction spawned from one seed, so a direction's n-th datagram
meets the same fate in every run (what it drops is deterministic; when a datagram arrives is not). Bounded:
at most ``max_queue`` datagrams held, one background thread that ends by itself after ``lifetime`` seconds
of wall time (or at ``close()``). The vehicle-side socket is bound to port 0 and kept, so its port can never
collide with anything.
"""

from __future__ import annotations

import heapq
import ipaddress
import math
import select
import socket
import threading
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

MAX_DATAGRAM = 65535


@dataclass(frozen=True, slots=True)
class Impairment:
    """What one direction of the link does to each datagram.

    Attributes:
        loss: probability that it is dropped.
        duplicate: probability that it is sent twice (each copy then meets delay and reordering alone).
        reorder: probability that a copy is held back ``reorder_delay`` seconds, so later ones overtake it.
        delay: seconds every copy waits; ``jitter``: seconds of extra uniform random wait.
    """

    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    delay: float = 0.0
    jitter: float = 0.0
    reorder_delay: float = 0.03

    def __post_init__(self) -> None:
        for name in ("loss", "duplicate", "reorder"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"Impairment.{name} = {value!r}, need a probability in [0, 1]")
        for name in ("delay", "jitter", "reorder_delay"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value <= 5.0):
                raise ValueError(f"Impairment.{name} = {value!r}, need seconds in [0, 5]")


CLEAN = Impairment()
CUT = Impairment(loss=1.0)
DIRECTIONS = ("up", "down")   # up: client -> vehicle, down: vehicle -> client


def _loopback(host: str) -> None:
    if not ipaddress.ip_address(host).is_loopback:
        raise ValueError(f"ImpairmentProxy: {host} is not a loopback address (127.0.0.1 only)")


class ImpairmentProxy:
    """A seeded, bounded UDP impairment proxy on 127.0.0.1 (see the module docstring).

    Args:
        client_port: the port the client listens on (where the proxy sends the downlink).
        seed: seeds both directions' generators.
        uplink, downlink: the starting impairments.
        port: the port the vehicle is to send to (0: any free one; read ``proxy.port``).
        lifetime: seconds of wall time after which the proxy stops by itself.
        max_queue: datagrams held at most (more are dropped and counted as ``overflow``).
        record: how many forwarded datagrams ``forwarded()`` remembers per direction.
    """

    def __init__(self, client_port: int, *, seed: int, uplink: Impairment = CLEAN,
                 downlink: Impairment = CLEAN, port: int = 0, lifetime: float = 300.0,
                 max_queue: int = 10_000, record: int = 5_000) -> None:
        self.client_address = ("127.0.0.1", client_port)
        self._rng = dict(zip(DIRECTIONS, np.random.default_rng(seed).spawn(2)))
        self._impairment = {"up": uplink, "down": downlink}
        self._vehicle_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._vehicle_sock.bind(("127.0.0.1", port))
        self._client_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._client_sock.bind(("127.0.0.1", 0))
        for sock in (self._vehicle_sock, self._client_sock):
            sock.setblocking(False)
        self._vehicle_address: tuple[str, int] | None = None
        self._queue: list[tuple[float, int, str, bytes]] = []
        self._count = 0
        self._max_queue = max_queue
        self._deadline = time.monotonic() + lifetime
        self._lock = threading.Lock()
        self._stop = threading.Event()
        counters = ("received", "dropped", "duplicated", "reordered", "sent", "overflow")
        self.stats = {d: dict.fromkeys(counters, 0) for d in DIRECTIONS}
        self._record: dict[str, deque[tuple[float, bytes]]] = {d: deque(maxlen=record) for d in DIRECTIONS}
        self._thread = threading.Thread(target=self._run, name=f"impairment-proxy-{self.port}", daemon=True)
        self._thread.start()

    @property
    def port(self) -> int:
        """Where the vehicle sends (its ``udpout:127.0.0.1:PORT`` link)."""
        return self._vehicle_sock.getsockname()[1]

    def set(self, *, uplink: Impairment | None = None, downlink: Impairment | None = None) -> None:
        """Change what a direction does, from the next datagram it receives on."""
        with self._lock:
            if uplink is not None:
                self._impairment["up"] = uplink
            if downlink is not None:
                self._impairment["down"] = downlink

    def forwarded(self, direction: str) -> list[tuple[float, bytes]]:
        """(wall time sent, datagram) of the last datagrams passed on in ``direction`` ("up" or "down")."""
        with self._lock:
            return list(self._record[direction])

    def close(self) -> None:
        """Stop the thread and close both sockets."""
        self._stop.set()
        self._thread.join(2.0)
        self._vehicle_sock.close()
        self._client_sock.close()

    def _run(self) -> None:
        socks = [self._vehicle_sock, self._client_sock]
        while not self._stop.is_set() and time.monotonic() < self._deadline:
            now = time.monotonic()
            wait = 0.05 if not self._queue else min(0.05, max(0.0, self._queue[0][0] - now))
            ready, _, _ = select.select(socks, [], [], wait)
            for sock in ready:
                self._drain(sock)
            self._release(time.monotonic())

    def _drain(self, sock: socket.socket) -> None:
        while True:
            try:
                data, addr = sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:   # ICMP port unreachable from a side that is not listening (yet): harmless
                return
            if sock is self._vehicle_sock:
                _loopback(addr[0])
                self._vehicle_address = (addr[0], addr[1])
                self._schedule("down", data)
            elif (addr[0], addr[1]) == self.client_address:
                self._schedule("up", data)

    def _schedule(self, direction: str, data: bytes) -> None:
        stats, rng = self.stats[direction], self._rng[direction]
        with self._lock:
            imp = self._impairment[direction]
        stats["received"] += 1
        if rng.random() < imp.loss:
            stats["dropped"] += 1
            return
        copies = 1
        if rng.random() < imp.duplicate:
            copies = 2
            stats["duplicated"] += 1
        now = time.monotonic()
        for _ in range(copies):
            due = now + imp.delay + imp.jitter * rng.random()
            if rng.random() < imp.reorder:
                due += imp.reorder_delay
                stats["reordered"] += 1
            if len(self._queue) >= self._max_queue:
                stats["overflow"] += 1
                continue
            self._count += 1
            heapq.heappush(self._queue, (due, self._count, direction, data))

    def _release(self, now: float) -> None:
        while self._queue and self._queue[0][0] <= now:
            _, _, direction, data = heapq.heappop(self._queue)
            target: tuple[str, int] | None
            if direction == "down":
                target, sock = self.client_address, self._client_sock
            else:
                target, sock = self._vehicle_address, self._vehicle_sock
            if target is None:
                continue
            try:
                sock.sendto(data, target)
            except OSError:
                continue
            self.stats[direction]["sent"] += 1
            with self._lock:
                self._record[direction].append((now, data))
