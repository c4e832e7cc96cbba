"""A ground station that retries as MAVSDK and QGroundControl do, for the reliability tests; the impairment
proxy it is tested through is ``vfc.testing.proxy`` (one proxy, shared with the pytest plugin).

``RetryingGcs`` drives the mission and parameter protocols and commands through a ``MavlinkClient`` the way
MAVSDK's transfer engine does: every step has a timeout and a retry budget (the count, the current item, a
request, a PARAM_SET, a command with a rising confirmation), and an operation ends with the vehicle's answer
or, once the budget is spent, None.
"""

from __future__ import annotations

import time

import numpy as np

from vfc.testing.proxy import CLEAN, CUT, DIRECTIONS, Impairment, ImpairmentProxy

__all__ = ["CLEAN", "CUT", "DIRECTIONS", "Impairment", "ImpairmentProxy", "RetryingGcs"]


# --- a ground station that retries -------------------------------------------------------------------------
class RetryingGcs:
    """Mission, parameter and command transfers with timeouts and re-sends (see the module docstring).

    Args:
        client: a ``MavlinkClient`` (tests/protocol/conftest.py) whose vehicle has been heard.
        sysid: the vehicle's system id.
        timeout: seconds a step waits for its answer before it is sent again (MAVSDK: 1.5 s on radio links;
            here loopback plus the proxy's delays).
        retries: re-sends of one step without progress before the operation gives up.
    """

    def __init__(self, client, sysid: int, *, timeout: float = 0.4, retries: int = 10) -> None:
        self.client = client
        self.sysid = sysid
        self.timeout = timeout
        self.retries = retries
        self.mav = client.mavlink
        self.resends = 0   # every re-send so far (evidence that the retries were needed)

    def _inbox(self, since: float):
        """A function returning the vehicle's messages that arrived since ``since``, each once."""
        seen = 0

        def new() -> list:
            nonlocal seen
            got = self.client.messages(sysid=self.sysid, since=since)
            fresh, seen = got[seen:], len(got)
            return fresh
        return new

    def _exchange(self, send, answer, *, retries: int | None = None, deadline: float = 60.0):
        """``send()``, then wait for a message for which ``answer(msg)`` is not None and return that value;
        re-send after each ``timeout`` of silence; None once the retries are spent."""
        budget = self.retries if retries is None else retries
        start = time.monotonic()
        inbox = self._inbox(start)
        send()
        sent_at = time.monotonic()
        while time.monotonic() - start < deadline:
            for msg in inbox():
                value = answer(msg)
                if value is not None:
                    return value
            if time.monotonic() - sent_at > self.timeout:
                if budget == 0:
                    return None
                budget -= 1
                self.resends += 1
                send()
                sent_at = time.monotonic()
            time.sleep(0.003)
        return None

    # --- missions ----------------------------------------------------------------------------------------
    def upload(self, items: list[tuple], mission_type: int = 0, *, retries: int | None = None,
               on_request=None, deadline: float = 60.0) -> int | None:
        """Upload ``items`` (MISSION_ITEM_INT field tuples, target ids left out); the MISSION_ACK type, or
        None when the vehicle stopped answering. The count, then whichever item was last asked for, is
        re-sent after each timeout; every request is answered (a repeat too), with MISSION_ITEM_INT even to
        the legacy MISSION_REQUEST the vehicle falls back to when its first request goes unanswered (float32
        degrees would move a waypoint by up to a metre). ``on_request(seq)`` is called for every request
        heard (a test cuts the link there)."""
        c, sysid = self.client, self.sysid
        budget = self.retries if retries is None else retries
        last = [lambda: c.send(lambda m: m.mission_count_send(sysid, 1, len(items), mission_type))]
        start = time.monotonic()
        inbox = self._inbox(start)
        last[0]()
        heard_at = time.monotonic()
        while time.monotonic() - start < deadline:
            for msg in inbox():
                kind = msg.get_type()
                if kind == "MISSION_ACK" and msg.mission_type == mission_type:
                    return msg.type
                if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and msg.mission_type == mission_type \
                        and 0 <= msg.seq < len(items):
                    if on_request is not None:
                        on_request(msg.seq)
                    item = items[msg.seq]   # MISSION_ITEM_INT to either request, as the spec and QGC do
                    last[0] = lambda item=item: c.send(lambda m: m.mission_item_int_send(sysid, 1, *item))
                    last[0]()
                    heard_at, budget = time.monotonic(), self.retries if retries is None else retries
            if time.monotonic() - heard_at > self.timeout:
                if budget == 0:
                    return None
                budget -= 1
                self.resends += 1
                last[0]()
                heard_at = time.monotonic()
            time.sleep(0.003)
        return None

    def download(self, mission_type: int = 0, *, retries: int | None = None) -> list | None:
        """The vehicle's list of ``mission_type`` (MISSION_ITEM_INT messages in seq order), or None when it
        stopped answering or refused (a MISSION_ACK other than ACCEPTED instead of the count or an item)."""
        c, mav, sysid = self.client, self.mav, self.sysid
        refused = object()

        def refusal(msg) -> bool:   # an ACCEPTED one is a late repeat of the last upload's ACK: not for us
            return msg.get_type() == "MISSION_ACK" and msg.mission_type == mission_type \
                and msg.type != mav.MAV_MISSION_ACCEPTED

        def count(msg):
            if msg.get_type() == "MISSION_COUNT" and msg.mission_type == mission_type:
                return msg.count
            return refused if refusal(msg) else None
        n = self._exchange(lambda: c.send(lambda m: m.mission_request_list_send(sysid, 1, mission_type)),
                           count, retries=retries)
        if n is None or n is refused:
            return None
        items = []
        for seq in range(n):
            def item(msg, seq=seq):
                if msg.get_type() == "MISSION_ITEM_INT" and msg.seq == seq \
                        and msg.mission_type == mission_type:
                    return msg
                return refused if refusal(msg) else None
            got = self._exchange(lambda seq=seq: c.send(lambda m: m.mission_request_int_send(sysid, 1, seq,
                                                                                              mission_type)),
                                 item, retries=retries)
            if got is None or got is refused:
                return None
            items.append(got)
        c.send(lambda m: m.mission_ack_send(sysid, 1, mav.MAV_MISSION_ACCEPTED, mission_type))
        return items

    # --- parameters and commands ---------------------------------------------------------------------------
    def set_param(self, name: str, value: float, *, retries: int | None = None) -> float | None:
        """PARAM_SET until a PARAM_VALUE of ``name`` echoes ``value`` (float32 equality); the echoed value,
        or None."""
        c, sysid = self.client, self.sysid
        wanted = float(np.float32(value))

        def echo(msg):
            if msg.get_type() == "PARAM_VALUE" and msg.param_id == name and msg.param_value == wanted:
                return msg.param_value
            return None
        return self._exchange(lambda: c.send(lambda m: m.param_set_send(sysid, 1, name.encode(), value,
                                                                        self.mav.MAV_PARAM_TYPE_REAL32)),
                              echo, retries=retries)

    def read_param(self, name: str, *, retries: int | None = None) -> float | None:
        """PARAM_REQUEST_READ by name; the value, or None."""
        c, sysid = self.client, self.sysid

        def value(msg):
            if msg.get_type() == "PARAM_VALUE" and msg.param_id == name:
                return msg.param_value
            return None
        return self._exchange(
            lambda: c.send(lambda m: m.param_request_read_send(sysid, 1, name.encode(), -1)), value,
            retries=retries)

    def command(self, command: int, *params: float, retries: int | None = None):
        """COMMAND_LONG until its COMMAND_ACK arrives, the confirmation rising by one on each re-send (as
        MAVSDK and QGroundControl do); the ACK, or None. ``self.last_confirmation`` is the last one sent."""
        c, sysid = self.client, self.sysid
        p = (list(params) + [0.0] * 7)[:7]
        self.last_confirmation = -1

        def send():
            self.last_confirmation += 1
            conf = self.last_confirmation
            c.send(lambda m: m.command_long_send(sysid, 1, command, conf, *p))

        def ack(msg):
            return msg if msg.get_type() == "COMMAND_ACK" and msg.command == command else None
        return self._exchange(send, ack, retries=retries)
