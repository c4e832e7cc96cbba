"""UDP links and peers, non-blocking, polled from the fixed-rate loop (no threads).

* ``udpout:HOST:PORT`` sends to a listening ground station (QGroundControl and MAVProxy listen on 14550,
  MAVSDK and API scripts on 14540) from an ephemeral local port, and answers whoever replies to it.
* ``udpin:HOST:PORT`` binds HOST:PORT and serves whoever sends to it.
* ``tcpin:HOST:PORT`` and ``tcp:HOST:PORT``: TCP, as ArduPilot SITL's serial ports (``mavlink_bridge.tcp_links``).

Every address a datagram came from becomes a peer and receives every stream (so several ground stations
see the same vehicle). By default nothing listens beyond 127.0.0.1; binding another address is the user's
explicit choice and is warned about.
"""

from __future__ import annotations

import errno
import ipaddress
import logging
import socket
from dataclasses import dataclass, field
from typing import Any

log = logging.getLogger("vfc.mavlink")

MAX_DATAGRAM = 65535
PEER_LIMIT = 16             # peers remembered per link; beyond this one is dropped (``UdpLink._learn``)
PEER_TIMEOUT = 30.0         # s of wall time after which a silent (heard, not configured) peer is dropped


class LinkError(ValueError):
    """A link URL that cannot be used (the message names the URL and what is wrong)."""


@dataclass(frozen=True, slots=True)
class LinkSpec:
    """A parsed ``--mavlink`` URL."""

    kind: str   # "udpout", "udpin", "tcpin" or "tcp" (LINK_KINDS)
    host: str
    port: int

    @property
    def url(self) -> str:
        """The URL form."""
        return f"{self.kind}:{self.host}:{self.port}"


LINK_KINDS = ("udpout", "udpin", "tcpin", "tcp")


def parse_link_url(url: str) -> LinkSpec:
    """Parse ``KIND:HOST:PORT``, KIND one of LINK_KINDS (errors name the URL and the bad part)."""
    parts = url.split(":")
    if len(parts) != 3 or parts[0] not in LINK_KINDS:
        raise LinkError(f"--mavlink {url!r}: expected udpout:HOST:PORT, udpin:HOST:PORT, tcpin:HOST:PORT or "
                        "tcp:HOST:PORT")
    kind, host, port_text = parts
    try:
        port = int(port_text)
    except ValueError:
        raise LinkError(f"--mavlink {url!r}: port {port_text!r} is not an integer") from None
    if not 1 <= port <= 65535:
        raise LinkError(f"--mavlink {url!r}: port {port} outside 1..65535")
    if host in ("", "localhost"):
        host = "127.0.0.1"
    try:
        ipaddress.ip_address(host)
    except ValueError:
        raise LinkError(f"--mavlink {url!r}: host {host!r} is not an IP address") from None
    return LinkSpec(kind, host, port)


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8 and ::1."""
    return ipaddress.ip_address(host).is_loopback


@dataclass(slots=True)
class Peer:
    """One remote address on one link, with what we know about it."""

    link: UdpLink
    address: tuple[str, int]
    configured: bool = False           # a udpout target (never dropped)
    mavlink1: bool = False             # answer a MAVLink 1 peer in MAVLink 1
    last_heard: float = float("-inf")  # wall time
    learned: float = float("-inf")     # wall time it was first heard
    parser: Any = None                 # per-peer MAVLink parser state (the bridge's pymavlink MAVLink)
    gcs: bool = False                  # it has sent a ground station's HEARTBEAT (the bridge sets it)
    tx_seq: int = 0                    # MAVLink sequence number of the next frame sent to it (mod 256)
    stats: dict[str, int] = field(default_factory=lambda: {"rx": 0, "tx": 0, "bad": 0})

    def __hash__(self) -> int:
        return hash((id(self.link), self.address))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Peer) and other.link is self.link and other.address == self.address

    def __repr__(self) -> str:
        return f"Peer({self.link.spec.url} <-> {self.address[0]}:{self.address[1]})"


class UdpLink:
    """One UDP socket and its peers."""

    def __init__(self, spec: LinkSpec) -> None:
        self.spec = spec
        family = socket.AF_INET6 if ":" in spec.host else socket.AF_INET
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.peers: dict[tuple[str, int], Peer] = {}
        self.errors = 0
        if spec.kind == "udpin":
            if not is_loopback(spec.host):
                log.warning("listening on %s:%d: reachable from other machines", spec.host, spec.port)
            # No SO_REUSEADDR: on UDP it would let a second vehicle bind the same port and take half of the
            # ground station's datagrams. A port in use is an error naming it.
            try:
                self.sock.bind((spec.host, spec.port))
            except OSError as err:
                self.sock.close()
                if err.errno == errno.EADDRINUSE:
                    raise LinkError(f"--mavlink {spec.url}: UDP port {spec.port} on {spec.host} is in use "
                                    "(another vehicle or program listens there)") from None
                raise LinkError(f"--mavlink {spec.url}: cannot bind: {err.strerror}") from None
        else:
            local = "127.0.0.1" if is_loopback(spec.host) else ("::" if family == socket.AF_INET6 else "0.0.0.0")
            self.sock.bind((local, 0))
            if not is_loopback(spec.host):   # the replies come from another machine: so may anything else
                log.warning("sending to %s:%d from %s:%d: reachable from other machines", spec.host, spec.port,
                            *self.local_address)
            self.peers[(spec.host, spec.port)] = Peer(self, (spec.host, spec.port), configured=True)

    @property
    def local_address(self) -> tuple[str, int]:
        """The address this link's socket is bound to."""
        return self.sock.getsockname()[:2]

    def receive(self, now: float) -> list[tuple[Peer, bytes]]:
        """Every datagram waiting on the socket, with the peer it came from (new peers are learned)."""
        out = []
        while True:
            try:
                data, addr = self.sock.recvfrom(MAX_DATAGRAM)
            except BlockingIOError:
                break
            except OSError as err:
                # ICMP port unreachable from a udpout target that is not listening yet: harmless.
                if err.errno in (errno.ECONNREFUSED, errno.ECONNRESET):
                    continue
                self.errors += 1
                log.debug("receive on %s failed: %s", self.spec.url, err)
                break
            addr = (addr[0], addr[1])
            peer = self.peers.get(addr)
            if peer is None:
                peer = self._learn(addr, now)
            peer.last_heard = now
            out.append((peer, data))
        return out

    def _learn(self, addr: tuple[str, int], now: float) -> Peer:
        heard = [p for p in self.peers.values() if not p.configured]
        if len(heard) >= PEER_LIMIT:
            # Kept longest: a ground station that never sent a bad frame (UDP delivers a real one's datagrams
            # whole), then peers that sent something valid; among equals the newest goes. So traffic from many
            # ports churns one place and cannot push out a ground station (silent peers expire on their own).
            victim = min(heard, key=lambda p: (p.gcs and not p.stats["bad"], p.stats["rx"] > 0, -p.learned))
            del self.peers[victim.address]
        peer = Peer(self, addr, learned=now)
        self.peers[addr] = peer
        log.info("new peer %s:%d on %s", addr[0], addr[1], self.spec.url)
        return peer

    def expire(self, now: float) -> None:
        """Forget heard peers silent for PEER_TIMEOUT seconds (configured targets stay)."""
        for addr, peer in list(self.peers.items()):
            if not peer.configured and now - peer.last_heard > PEER_TIMEOUT:
                del self.peers[addr]

    def send(self, peer: Peer, data: bytes) -> None:
        """Send one datagram to a peer (errors are counted, never raised: the vehicle keeps flying)."""
        try:
            self.sock.sendto(data, peer.address)
            peer.stats["tx"] += 1
        except OSError as err:
            self.errors += 1
            log.debug("send to %s failed: %s", peer, err)

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()


def _ardupilot_ports(instance: int) -> tuple[int, int]:
    return 14550 + 10 * instance, 14540 + 10 * instance


def _px4_ports(instance: int) -> tuple[int, int]:
    # PX4 SITL's px4-rc.mavlink: every instance's ground-station link goes to 14550 (QGroundControl sees them
    # all there), the API ("offboard") link to 14540 + instance, and to 14549 from instance 10 on.
    return 14550, 14540 + instance if instance <= 9 else 14549


DEFAULT_PORTS = {"ardupilot": _ardupilot_ports, "px4": _px4_ports}
"""Flavour -> (ground-station port, API port) of an instance."""


def default_links(instance: int = 0, flavour: str = "ardupilot") -> list[LinkSpec]:
    """The default links: udpout to 127.0.0.1 at the ground-station port (QGroundControl, MAVProxy) and the
    API port (MAVSDK and scripts). ArduPilot flavour: 14550 and 14540, both shifted by 10 per instance;
    PX4 flavour, as PX4 SITL: 14550 for every instance and 14540 + instance (14549 above instance 9)."""
    gcs, api = DEFAULT_PORTS[flavour](instance)
    return [LinkSpec("udpout", "127.0.0.1", gcs), LinkSpec("udpout", "127.0.0.1", api)]
