"""Re-streaming a logged flight to ground stations (``vfc replay LOG``).

The log's ``/mavlink/out`` channel holds every MAVLink frame the vehicle sent, with its wire bytes and the
simulated time it was sent at (heartbeats, telemetry, STATUSTEXT, the replies to the ground station).
``restream`` sends those bytes again over UDP with their original spacing in simulated time divided by
``speed``, so QGroundControl, MAVProxy or a pymavlink script see the flight again: same messages, same
order, same sequence numbers. It is a recording: nothing that arrives is answered. A ``udpin`` target only
learns from the datagrams it receives where to send; a ``udpout`` target is sent to from the start.

    >>> flight = logs.read("vfc-logs/20261213T120000Z_luukkonen2011_sys1.mcap")      # doctest: +SKIP
    >>> frames = outgoing_frames(flight, start=10.0, end=30.0)                        # doctest: +SKIP
    >>> with UdpSender([target]) as sender:                                           # doctest: +SKIP
    ...     restream(frames, sender, speed=4.0)
"""

from __future__ import annotations

import errno
import logging
import math
import socket
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

from logs.reader import FlightLog

log = logging.getLogger("vfc.logs")

MAX_DATAGRAM = 65535
PROGRESS_PERIOD = 0.1   # s of wall time between progress reports


class ReplayError(ValueError):
    """A replay that cannot be done as asked (the message names the option or the log and why)."""


class Target(Protocol):
    """Where to send: ``kind`` "udpout" (send to host:port) or "udpin" (bind host:port, send to whoever is
    heard there); ``mavlink_bridge.links.LinkSpec`` is one."""

    @property
    def kind(self) -> str: ...
    @property
    def host(self) -> str: ...
    @property
    def port(self) -> int: ...


@dataclass(frozen=True, slots=True)
class Frame:
    """One recorded outgoing MAVLink frame: simulated time [s] and its wire bytes."""

    t: float
    data: bytes


def outgoing_frames(flight: FlightLog, start: float | None = None, end: float | None = None) -> list[Frame]:
    """The frames the vehicle sent between simulated times ``start`` and ``end`` [s] (inclusive; None = the
    log's first / last frame), in the order they were sent, to one peer: the one sent the most (each peer has
    its own MAVLink sequence numbers, so one peer's frames are one gap-free stream; a log written before
    frames were recorded per peer holds each broadcast once, on link 255, and is re-streamed whole)."""
    sent = flight.mavlink("out")
    streams = Counter((f["link"], f["peer"]) for f in sent)
    if streams and (255, "*") not in streams:
        chosen = max(sorted(streams), key=streams.__getitem__)
        sent = [f for f in sent if (f["link"], f["peer"]) == chosen]
    frames = [Frame(float(f["t"]), bytes(f["data"])) for f in sent]
    if not frames:
        raise ReplayError(f"{flight.path}: no MAVLink frames were sent in this flight (a 'vfc fly' log has "
                          "none): nothing to re-stream; 'vfc replay LOG --resim' re-simulates it")
    first, last = frames[0].t, frames[-1].t
    for flag, value in (("--start", start), ("--end", end)):
        if value is not None and not (math.isfinite(value) and value >= 0.0):
            raise ReplayError(f"{flag}: {value!r} must be a number of seconds >= 0")
    if start is not None and start > last:
        raise ReplayError(f"--start: {start:g} s is after the log's last frame at {last:.3f} s")
    if end is not None and end < first:
        raise ReplayError(f"--end: {end:g} s is before the log's first frame at {first:.3f} s")
    if start is not None and end is not None and end <= start:
        raise ReplayError(f"--end: {end:g} s must be after --start {start:g} s")
    lo = first if start is None else start
    hi = last if end is None else end
    return [f for f in frames if lo <= f.t <= hi]


class UdpSender:
    """The UDP sockets of the targets: each frame goes to every ``udpout`` address and to every address a
    ``udpin`` socket has heard from. Whatever arrives is read only to learn who is there, never answered.
    Send errors (nobody listening yet) are counted, never raised."""

    def __init__(self, targets: Sequence[Target]) -> None:
        if not targets:
            raise ReplayError("no target to re-stream to (--mavlink udpout:HOST:PORT or udpin:HOST:PORT)")
        self.errors = 0
        self.sent = 0
        self._socks: list[tuple[socket.socket, set[tuple[str, int]]]] = []
        try:
            for target in targets:
                self._socks.append(self._open(target))
        except OSError:
            self.close()
            raise

    @staticmethod
    def _open(target: Target) -> tuple[socket.socket, set[tuple[str, int]]]:
        family = socket.AF_INET6 if ":" in target.host else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_DGRAM)
        sock.setblocking(False)
        if target.kind == "udpin":
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                sock.bind((target.host, target.port))
            except OSError as err:
                sock.close()
                url = f"udpin:{target.host}:{target.port}"
                raise ReplayError(f"--mavlink {url}: cannot bind: {err.strerror}") from None
            return sock, set()
        if target.kind != "udpout":
            sock.close()
            url = f"{target.kind}:{target.host}:{target.port}"
            raise ReplayError(f"--mavlink {url}: expected udpout or udpin")
        return sock, {(target.host, target.port)}

    @property
    def peers(self) -> list[tuple[str, int]]:
        """Every address frames go to now."""
        return [addr for _, addrs in self._socks for addr in sorted(addrs)]

    def _listen(self, sock: socket.socket, addrs: set[tuple[str, int]]) -> None:
        while True:
            try:
                _data, addr = sock.recvfrom(MAX_DATAGRAM)
            except BlockingIOError:
                return
            except OSError as err:
                if err.errno in (errno.ECONNREFUSED, errno.ECONNRESET):   # ICMP from a target not listening
                    continue
                self.errors += 1
                return
            if addr[:2] not in addrs:
                log.info("replay: new peer %s:%d", addr[0], addr[1])
            addrs.add(addr[:2])

    def send(self, data: bytes) -> None:
        """Send one frame to every peer."""
        for sock, addrs in self._socks:
            self._listen(sock, addrs)
            for addr in addrs:
                try:
                    sock.sendto(data, addr)
                    self.sent += 1
                except OSError as err:
                    self.errors += 1
                    log.debug("replay: send to %s:%d failed: %s", addr[0], addr[1], err)

    def close(self) -> None:
        """Close every socket."""
        for sock, _ in self._socks:
            sock.close()

    def __enter__(self) -> UdpSender:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True, slots=True)
class RestreamResult:
    """What a re-stream did: frames sent, the simulated times of the first and the last [s], the wall time it
    took [s], the datagrams sent (frames x peers) and the send errors."""

    frames: int
    t_first: float
    t_last: float
    wall_time: float
    datagrams: int
    errors: int


def restream(frames: Sequence[Frame], sender: UdpSender, speed: float = 1.0,
             progress: Callable[[float, float], None] | None = None,
             clock: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep
             ) -> RestreamResult:
    """Send ``frames`` through ``sender``, frame k at wall time (t_k - t_0) / ``speed`` after the first
    (absolute deadlines: no drift); ``progress(done_s, total_s)`` in simulated seconds every
    PROGRESS_PERIOD of wall time and at the end. Ctrl-C (KeyboardInterrupt) goes to the caller."""
    if not (math.isfinite(speed) and speed > 0):
        raise ReplayError(f"--speed: {speed!r} must be a number > 0")
    if not frames:
        raise ReplayError("no frame between --start and --end")
    t0, t_end = frames[0].t, frames[-1].t
    total = t_end - t0
    wall0 = clock()
    next_report = wall0
    sent_before = sender.sent
    for frame in frames:
        due = wall0 + (frame.t - t0) / speed
        now = clock()
        if due > now:
            sleep(due - now)
            now = clock()
        sender.send(frame.data)
        if progress is not None and now >= next_report:
            next_report = now + PROGRESS_PERIOD
            progress(frame.t - t0, total)
    if progress is not None:
        progress(total, total)
    return RestreamResult(len(frames), t0, t_end, clock() - wall0, sender.sent - sent_before, sender.errors)
