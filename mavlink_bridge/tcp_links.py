"""TCP links, as ArduPilot SITL's serial ports: MAVLink framed over a byte stream, non-blocking, polled from the
fixed-rate loop like the UDP links (``mavlink_bridge.links``).

* ``tcpin:HOST:PORT`` listens on HOST:PORT and serves every ground station that connects (ArduPilot SITL's
  SERIAL0 is a TCP server on 5760 + 10 x instance; ``sim_vehicle.py`` and MAVProxy connect to
  ``tcp:127.0.0.1:5760``). Each connection is a peer; a client that closes is forgotten, and the next one is
  accepted as the first was.
* ``tcp:HOST:PORT`` connects out to a ground station listening there (MAVProxy ``--master tcpin:...``,
  QGroundControl's TCP server), and connects again, once a second, while it is not connected.

A stream carries frames, not datagrams: the bytes of each connection are kept until a whole MAVLink frame (v1 or
v2, signed or not) has arrived, and the bridge is handed whole frames, one at a time, so a frame split across
reads is never parsed in halves. Bytes that cannot start a frame are dropped and counted. What a connection's
socket does not take at once waits, up to SEND_BACKLOG bytes; beyond it frames are dropped (counted), as a full
UDP socket would drop them: the vehicle never blocks on a slow client (and the next round sends what waits).
``sock`` is what to wait on for incoming data (an epoll of the listening socket and the connections), so
``selectors`` and ``select`` see new connections and data as for a UDP socket.
"""

from __future__ import annotations

import errno
import logging
import select
import selectors
import socket
from dataclasses import dataclass, field

from mavlink_bridge.links import PEER_LIMIT, LinkError, LinkSpec, Peer, UdpLink, is_loopback

log = logging.getLogger("vfc.mavlink")

READ_SIZE = 65536
SEND_BACKLOG = 1 << 20   # bytes waiting to be sent on one connection beyond which new frames are dropped
RECONNECT_PERIOD = 1.0   # s of wall time between a tcp: link's connection attempts
V1_MAGIC, V2_MAGIC = 0xFE, 0xFD
SIGNED = 0x01            # MAVLink 2 incompat flag: a 13-byte signature follows the checksum


def frame_length(buf: bytes | bytearray) -> int | None:
    """The length of the MAVLink frame that starts ``buf`` (its first byte a magic), None until its header
    has arrived."""
    if buf[0] == V1_MAGIC:
        return buf[1] + 8 if len(buf) >= 2 else None
    if len(buf) < 3:
        return None
    return buf[1] + 12 + (13 if buf[2] & SIGNED else 0)


class FrameBuffer:
    """The bytes of one connection, cut into whole frames (module doc)."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.dropped = 0   # bytes that could not start a frame

    def feed(self, data: bytes) -> list[bytes]:
        """Add ``data``; the frames now complete, in order (a partial one stays for the next call)."""
        buf, out = self._buf, []
        buf += data
        while buf:
            if buf[0] not in (V1_MAGIC, V2_MAGIC):
                starts = [i for i in (buf.find(V1_MAGIC), buf.find(V2_MAGIC)) if i >= 0]
                skip = min(starts) if starts else len(buf)
                self.dropped += skip
                del buf[:skip]
                continue
            length = frame_length(buf)
            if length is None or len(buf) < length:
                break
            out.append(bytes(buf[:length]))
            del buf[:length]
        return out


class _Waitable:
    """What ``selectors``/``select`` wait on for a TCP link: its epoll (readable when any of its sockets is)."""

    def __init__(self, selector: selectors.BaseSelector) -> None:
        self._selector = selector

    def fileno(self) -> int:
        """The link's epoll (kqueue) descriptor."""
        return self._selector.fileno()   # type: ignore[attr-defined]  # checked in _StreamLink


@dataclass(eq=False)
class _Connection:
    """One TCP connection: its socket, its peer, the frames coming in, the bytes not yet sent."""

    sock: socket.socket
    peer: Peer
    frames: FrameBuffer = field(default_factory=FrameBuffer)
    unsent: bytearray = field(default_factory=bytearray)


class _StreamLink(UdpLink):
    """What the two TCP links share: connections by peer, reading, sending."""

    def __init__(self, spec: LinkSpec) -> None:   # no UDP socket: connections (UdpLink's interface)
        self.spec = spec
        self.peers: dict[tuple[str, int], Peer] = {}
        self.errors = 0
        self.dropped_bytes = 0
        self._selector = selectors.DefaultSelector()
        if not hasattr(self._selector, "fileno"):
            self._selector.close()
            raise LinkError(f"--mavlink {spec.url}: TCP links need epoll or kqueue (not on this system)")
        self.sock = _Waitable(self._selector)   # type: ignore[assignment]  # what to wait on (module doc)
        self._conns: dict[Peer, _Connection] = {}

    def _add_connection(self, sock: socket.socket, address: tuple[str, int], now: float,
                        configured: bool = False) -> Peer:
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        peer = Peer(self, address, configured=configured, learned=now, last_heard=now)
        self.peers[address] = peer
        self._conns[peer] = _Connection(sock, peer)
        self._selector.register(sock, selectors.EVENT_READ)
        return peer

    def _drop_connection(self, conn: _Connection, why: str) -> None:
        self._conns.pop(conn.peer, None)
        self.dropped_bytes += conn.frames.dropped
        self._selector.unregister(conn.sock)
        conn.sock.close()
        if self.peers.get(conn.peer.address) is conn.peer:
            del self.peers[conn.peer.address]
        log.info("%s: %s:%d %s", self.spec.url, *conn.peer.address, why)

    def _read_connections(self, now: float) -> list[tuple[Peer, bytes]]:
        out: list[tuple[Peer, bytes]] = []
        for conn in list(self._conns.values()):
            if conn.unsent:
                self._flush(conn)
            if conn.peer not in self._conns:
                continue
            while True:
                try:
                    data = conn.sock.recv(READ_SIZE)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError as err:
                    self._drop_connection(conn, f"lost: {err.strerror or err}")
                    break
                if not data:
                    self._drop_connection(conn, "closed the connection")
                    break
                conn.peer.last_heard = now
                out.extend((conn.peer, frame) for frame in conn.frames.feed(data))
        return out

    def expire(self, now: float) -> None:
        """Nothing: a connection is a peer until it closes."""

    def send(self, peer: Peer, data: bytes) -> None:
        """Send one frame on the peer's connection. What the socket does not take now waits (whole frames,
        sent first next time); beyond SEND_BACKLOG waiting, new frames are dropped (counted): the vehicle
        never blocks on a slow client. A broken connection is closed and its peer forgotten."""
        conn = self._conns.get(peer)
        if conn is None:
            return
        if len(conn.unsent) + len(data) > SEND_BACKLOG:
            self.errors += 1
            return
        conn.unsent += data
        peer.stats["tx"] += 1
        self._flush(conn)

    def _flush(self, conn: _Connection) -> None:
        try:
            sent = conn.sock.send(conn.unsent)
        except (BlockingIOError, InterruptedError):
            return
        except OSError as err:
            self.errors += 1
            self._drop_connection(conn, f"lost: {err.strerror or err}")
            return
        del conn.unsent[:sent]

    def close(self) -> None:
        """Close every connection."""
        for conn in self._conns.values():
            conn.sock.close()
        self._conns.clear()
        self.peers.clear()
        self._selector.close()


class TcpServerLink(_StreamLink):
    """``tcpin:HOST:PORT``: a listening socket and the ground stations connected to it (module doc). A port
    in use is a ``LinkError`` naming it."""

    def __init__(self, spec: LinkSpec) -> None:
        super().__init__(spec)
        family = socket.AF_INET6 if ":" in spec.host else socket.AF_INET
        self._listener = socket.socket(family, socket.SOCK_STREAM)
        # SO_REUSEADDR on TCP only lets a restarted vehicle bind over its old connections' TIME_WAIT; a port
        # another program listens on is still refused.
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if not is_loopback(spec.host):
            log.warning("listening on %s:%d (TCP): reachable from other machines", spec.host, spec.port)
        try:
            self._listener.bind((spec.host, spec.port))
            self._listener.listen(PEER_LIMIT)
        except OSError as err:
            self._listener.close()
            self._selector.close()
            if err.errno == errno.EADDRINUSE:
                raise LinkError(f"--mavlink {spec.url}: TCP port {spec.port} on {spec.host} is in use "
                                "(another vehicle or program listens there)") from None
            raise LinkError(f"--mavlink {spec.url}: cannot listen: {err.strerror}") from None
        self._listener.setblocking(False)
        self._selector.register(self._listener, selectors.EVENT_READ)

    @property
    def local_address(self) -> tuple[str, int]:
        """The address it listens on."""
        return self._listener.getsockname()[:2]

    def receive(self, now: float) -> list[tuple[Peer, bytes]]:
        """Accept waiting connections (beyond PEER_LIMIT refused), then every whole frame that arrived."""
        while True:
            try:
                conn, addr = self._listener.accept()
            except (BlockingIOError, InterruptedError):
                break
            except OSError as err:
                self.errors += 1
                log.debug("accept on %s failed: %s", self.spec.url, err)
                break
            if len(self._conns) >= PEER_LIMIT:
                conn.close()
                self.errors += 1
                log.warning("%s: %s:%d refused: %d clients connected already", self.spec.url, addr[0], addr[1],
                            PEER_LIMIT)
                continue
            self._add_connection(conn, (addr[0], addr[1]), now)
            log.info("%s: %s:%d connected", self.spec.url, addr[0], addr[1])
        return self._read_connections(now)

    def close(self) -> None:
        """Close the connections and stop listening."""
        super().close()
        self._listener.close()


class TcpClientLink(_StreamLink):
    """``tcp:HOST:PORT``: one connection out to a listening ground station, made again every
    RECONNECT_PERIOD while there is none (module doc)."""

    def __init__(self, spec: LinkSpec) -> None:
        super().__init__(spec)
        if not is_loopback(spec.host):
            log.warning("connecting to %s:%d (TCP): another machine", spec.host, spec.port)
        self._pending: socket.socket | None = None   # a connect in progress
        self._next_attempt = float("-inf")

    @property
    def local_address(self) -> tuple[str, int]:
        """The local end of the connection (("", 0) while not connected)."""
        for conn in self._conns.values():
            return conn.sock.getsockname()[:2]
        return ("", 0)

    def _connect(self, now: float) -> None:
        if self._pending is None:
            if self._conns or now < self._next_attempt:
                return
            self._next_attempt = now + RECONNECT_PERIOD
            family = socket.AF_INET6 if ":" in self.spec.host else socket.AF_INET
            sock = socket.socket(family, socket.SOCK_STREAM)
            sock.setblocking(False)
            code = sock.connect_ex((self.spec.host, self.spec.port))
            if code not in (0, errno.EINPROGRESS, errno.EWOULDBLOCK):
                sock.close()
                return
            self._pending = sock
        sock = self._pending
        if not select.select([], [sock], [], 0)[1]:
            return   # still connecting
        self._pending = None
        code = sock.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
        if code != 0:
            sock.close()
            return
        self._add_connection(sock, (self.spec.host, self.spec.port), now, configured=True)
        log.info("%s: connected", self.spec.url)

    def receive(self, now: float) -> list[tuple[Peer, bytes]]:
        """Connect (again) if not connected, then every whole frame that arrived."""
        self._connect(now)
        return self._read_connections(now)

    def close(self) -> None:
        """Close the connection (and one being made)."""
        super().close()
        if self._pending is not None:
            self._pending.close()


def open_link(spec: LinkSpec) -> UdpLink:
    """The link of a parsed ``--mavlink`` URL, of any kind: UDP (``links.UdpLink``) or TCP (this module)."""
    if spec.kind == "tcpin":
        return TcpServerLink(spec)
    if spec.kind == "tcp":
        return TcpClientLink(spec)
    return UdpLink(spec)
