"""One UDP port for every vehicle of a swarm, routed by target system id, as MAVProxy's multi-vehicle mode and
QGroundControl expect of a link that carries several vehicles.

``SharedPort`` binds one ``udpin`` socket; each vehicle's bridge gets a ``RoutedLink`` on it (appended to its
links). A datagram from a ground station goes to the vehicle its messages name (``target_system``, or
``target`` as MANUAL_CONTROL says it), to every vehicle when a message names none or system 0 (a GCS
HEARTBEAT, a broadcast command), and to nobody when it names a system that is not in the swarm. Every vehicle
sends its own frames (its own sysid and sequence numbers) from the shared socket to every ground station heard
on it, so one client sees all of them.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mav

from mavlink_bridge.links import MAX_DATAGRAM, LinkSpec, Peer, UdpLink


class RoutedLink(UdpLink):
    """A vehicle's share of a ``SharedPort``: the datagrams routed to it, its peers, sends from the shared
    socket (learning, expiry and sending as ``UdpLink``'s)."""

    def __init__(self, port: SharedPort) -> None:   # no socket of its own: the port's
        self.spec = port.spec
        self.sock = port.sock
        self.peers: dict[tuple[str, int], Peer] = {}
        self.errors = 0
        self.inbox: list[tuple[tuple[str, int], bytes]] = []
        self._port = port

    def receive(self, now: float) -> list[tuple[Peer, bytes]]:
        """The datagrams routed to this vehicle since the last call (the port reads its socket first)."""
        self._port.poll()
        out = []
        for addr, data in self.inbox:
            peer = self.peers.get(addr)
            if peer is None:
                peer = self._learn(addr, now)
            peer.last_heard = now
            out.append((peer, data))
        self.inbox.clear()
        return out

    def close(self) -> None:
        """Nothing: the port owns the socket (``SharedPort.close``)."""


class SharedPort:
    """A ``udpin`` socket shared by a swarm's vehicles (module doc). A port in use is a ``LinkError``."""

    def __init__(self, spec: LinkSpec) -> None:
        if spec.kind != "udpin":
            raise ValueError(f"a shared port listens: udpin, not {spec.kind}")
        self._socket_owner = UdpLink(spec)   # binds (and names a port in use) as any udpin link
        self.spec = spec
        self.sock = self._socket_owner.sock
        self.links: dict[int, RoutedLink] = {}
        self._parsers: dict[tuple[str, int], mav.MAVLink] = {}
        self.unroutable = 0

    def link_for(self, sysid: int) -> RoutedLink:
        """The link of vehicle ``sysid`` (made on first call)."""
        if sysid not in self.links:
            self.links[sysid] = RoutedLink(self)
        return self.links[sysid]

    def poll(self) -> None:
        """Read every waiting datagram and put it in the inbox of each vehicle it is for."""
        while True:
            try:
                data, addr = self.sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:   # ICMP port unreachable from a ground station gone: nothing to read
                continue
            addr = (addr[0], addr[1])
            targets = self._targets(addr, data)
            if not targets:
                self.unroutable += 1
            for sysid in targets:
                self.links[sysid].inbox.append((addr, data))

    def _targets(self, addr: tuple[str, int], data: bytes) -> set[int]:
        parser = self._parsers.get(addr)
        if parser is None:
            parser = self._parsers[addr] = mav.MAVLink(None, 0, 0)
            parser.robust_parsing = True
        try:
            msgs = parser.parse_buffer(data) or []
        except Exception:   # pymavlink raises bare Exception subclasses on bad frames: every bridge counts it
            return set(self.links)
        targets: set[int] = set()
        for msg in msgs:
            system = getattr(msg, "target_system", getattr(msg, "target", None))
            if msg.get_type() == "BAD_DATA" or system in (None, 0):
                return set(self.links)
            if system in self.links:
                targets.add(system)
        return targets

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()
