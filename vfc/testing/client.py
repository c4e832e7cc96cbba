"""A pymavlink ground station for tests: a background thread receives and timestamps every message and sends
GCS heartbeats; tests ask what came after a moment."""

from __future__ import annotations

import math
import os
import select
import socket
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pymavlink.dialects.v20.ardupilotmega import MAVLink, MAVLink_message


RECEIVE_BUFFER = 4 << 20
"""Bytes of socket receive buffer asked for (the kernel gives at most net.core.rmem_max): at the default
(212 992 here, about 300 small datagrams) a vehicle streaming at --speedup 10 overflows it within half a second
while this client's thread waits for the CPU on a busy machine, and the datagrams lost are a test's evidence
(a failsafe's STATUSTEXT was, beside two CPU-bound processes)."""


class MavlinkClient:
    """A pymavlink ground station on ``udpin:127.0.0.1:PORT``, the port a vehicle's udpout link sends to.

    A background thread receives every message (kept with its wall time of arrival, so a test asks what
    came after a moment) and, with ``heartbeat``, sends a GCS HEARTBEAT once a second as ground stations
    do (a passive observer sends nothing, so the vehicle never takes it for a GCS). MAVLink 2 framing:
    ``MAVLINK20`` is set before pymavlink's ``mavutil`` is imported.

    Args:
        port: the UDP port to listen on.
        source_system, source_component: this client's ids (255/190: a ground station's usual ones).
        heartbeat: send GCS heartbeats.
    """

    def __init__(self, port: int, *, source_system: int = 255, source_component: int = 190,
                 heartbeat: bool = True) -> None:
        os.environ["MAVLINK20"] = "1"
        import pymavlink.mavutil as mavutil  # spelt so: mypy then takes the untyped mavutil as Any

        self.port = port
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=source_system,
                                               source_component=source_component, dialect="ardupilotmega")
        self.conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)
        self.mavlink = mavutil.mavlink
        self.received: list[tuple[float, MAVLink_message]] = []
        self._heartbeat = heartbeat
        self._lock = threading.Lock()
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"mavlink-client-{port}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        next_heartbeat = time.monotonic()
        while not self._stop.is_set():
            if self._heartbeat and time.monotonic() >= next_heartbeat:
                next_heartbeat += 1.0
                self.send(lambda mav: mav.heartbeat_send(self.mavlink.MAV_TYPE_GCS,
                                                         self.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0))
            ready, _, _ = select.select([self.conn.port], [], [], 0.05)
            while ready:
                try:
                    msg = self.conn.recv_msg()
                except OSError:   # ICMP "port unreachable" from a vehicle that went away
                    msg = None
                if msg is None:
                    break
                if msg.get_type() != "BAD_DATA":
                    with self._lock:
                        self.received.append((time.monotonic(), msg))

    def send(self, build: Callable[[MAVLink], None]) -> None:
        """Send with ``build(mav)`` (e.g. ``lambda mav: mav.command_long_send(...)``), one sender at a time.
        Nothing goes out before the vehicle has been heard (a udpin socket knows no address until then)."""
        with self._send_lock:
            build(self.conn.mav)

    def messages(self, kind: str | None = None, sysid: int | None = None, since: float = 0.0) -> list[Any]:
        """Messages received at or after wall time ``since``, of type ``kind`` from system ``sysid``
        (``None``: any). Each is pymavlink's class for its type (Any: which one ``kind`` names, and so its
        fields, is known only at run time)."""
        with self._lock:
            return [m for t, m in self.received if t >= since and (kind is None or m.get_type() == kind)
                    and (sysid is None or m.get_srcSystem() == sysid)]

    def last(self, kind: str, sysid: int | None = None) -> Any:
        """The latest message of type ``kind`` (from ``sysid``), or None."""
        with self._lock:
            for _, m in reversed(self.received):
                if m.get_type() == kind and (sysid is None or m.get_srcSystem() == sysid):
                    return m
        return None

    def sysids(self, since: float = 0.0) -> set[int]:
        """The system ids heard from since wall time ``since``."""
        return {m.get_srcSystem() for m in self.messages(since=since)}

    def relative_alt(self, sysid: int | None = None) -> float:
        """Altitude above home [m] from the latest GLOBAL_POSITION_INT (NaN before the first)."""
        m = self.last("GLOBAL_POSITION_INT", sysid)
        return m.relative_alt / 1000.0 if m is not None else math.nan

    def positions(self, sysid: int | None = None, since: float = 0.0) -> list[tuple[float, float, float]]:
        """(lat deg, lon deg, altitude above home m) of every GLOBAL_POSITION_INT since ``since``."""
        return [(m.lat * 1e-7, m.lon * 1e-7, m.relative_alt / 1000.0)
                for m in self.messages("GLOBAL_POSITION_INT", sysid, since)]

    def armed(self, sysid: int | None = None) -> bool | None:
        """Whether the latest HEARTBEAT (from ``sysid``) says armed (None before the first)."""
        m = self.last("HEARTBEAT", sysid)
        return None if m is None else bool(m.base_mode & self.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    def command_long(self, target_system: int, command: int, *params: float, timeout: float = 3.0,
                     target_component: int = 1) -> Any:
        """Send COMMAND_LONG (params padded to seven with zeros) and return the COMMAND_ACK for it from
        ``target_system``, or None when none comes within ``timeout`` s of wall time."""
        p = (list(params) + [0.0] * 7)[:7]
        sent = time.monotonic()
        self.send(lambda mav: mav.command_long_send(target_system, target_component, command, 0,
                                                    p[0], p[1], p[2], p[3], p[4], p[5], p[6]))
        deadline = sent + timeout
        while time.monotonic() < deadline:
            for ack in self.messages("COMMAND_ACK", target_system, sent):
                if ack.command == command:
                    return ack
            time.sleep(0.01)
        return None

    def close(self) -> None:
        """Stop the thread and close the socket."""
        self._stop.set()
        self._thread.join(2.0)
        self.conn.close()
