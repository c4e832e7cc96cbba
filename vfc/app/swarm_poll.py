"""One poll over every socket of a swarm: the bridges read their links only when a datagram waits.

A lone ``vfc run`` bridge reads its sockets on its own (``MavlinkBridge.receive_period``: at most every
millisecond of wall time, a ``recvfrom`` per link that finds nothing nearly every time). In a swarm of N that
is 2 N system calls and N protocol-timer passes per tick for no datagram; instead ``SwarmPoll`` waits on all
the sockets at once (one ``epoll``/``poll`` call) and runs a receiving round (``pump(receive=True)``) of just
the bridges with a datagram waiting: a udpout/udpin link's own socket, or a shared port's (read once, its
datagrams routed by target sysid, ``mavlink_bridge.router``). The bridges' own reads are slowed to
``OWN_RECEIVE_PERIOD``, which is then how often their wall-clock protocol timers run (mission retries, the
ground-station-loss watch, peer expiry): ample for timers of a second and more.
"""

from __future__ import annotations

import selectors
from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from mavlink_bridge.bridge import MavlinkBridge
    from mavlink_bridge.router import SharedPort

OWN_RECEIVE_PERIOD = 0.1    # s of wall time between a swarm bridge's own socket reads and protocol timers


class SwarmPoll:
    """Every link socket of ``bridges`` (and ``shared``) in one selector (module doc)."""

    def __init__(self, bridges: Sequence[MavlinkBridge], shared: SharedPort | None = None) -> None:
        from mavlink_bridge.router import RoutedLink

        self._selector = selectors.DefaultSelector()
        self._shared = shared
        self._by_sysid = {b.sysid: b for b in bridges}
        owners: dict[int, list[MavlinkBridge]] = {}
        for bridge in bridges:
            bridge.receive_period = OWN_RECEIVE_PERIOD
            for link in bridge.links:
                if not isinstance(link, RoutedLink):
                    owners.setdefault(link.sock.fileno(), []).append(bridge)
        for fd, owned in owners.items():
            self._selector.register(fd, selectors.EVENT_READ, owned)
        if shared is not None:
            self._selector.register(shared.sock.fileno(), selectors.EVENT_READ, None)

    def wait(self, seconds: float) -> None:
        """Wait up to ``seconds`` of wall time for a datagram (0: just look); every bridge with one waiting
        runs a receiving round."""
        ready: dict[int, MavlinkBridge] = {}
        for key, _ in self._selector.select(seconds):
            if key.data is None:   # the shared port: read it once, route, then the vehicles it was for
                assert self._shared is not None
                self._shared.poll()
                for sysid, link in self._shared.links.items():
                    if link.inbox:
                        bridge = self._by_sysid[sysid]
                        ready[id(bridge)] = bridge
            else:
                for bridge in key.data:
                    ready[id(bridge)] = bridge
        for bridge in ready.values():
            bridge.pump(receive=True)

    def close(self) -> None:
        """Forget the sockets (the bridges close them)."""
        self._selector.close()
