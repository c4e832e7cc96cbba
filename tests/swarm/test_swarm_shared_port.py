"""``vfc swarm --shared-port P``: one UDP port for every vehicle, routed by target sysid, as a ground station
with several vehicles on one link expects (MAVProxy's multi-vehicle mode selects one with ``vehicle N`` and
addresses it by its sysid; QGroundControl lists every sysid heard on a link).

GIVEN ``vfc swarm --count 3 --instance N --shared-port P`` (sysid N+1..N+3),
WHEN one pymavlink ground station sends its heartbeats to 127.0.0.1:P and then COMMAND_LONG DO_SET_MODE GUIDED
addressed to sysid N+2 only,
THEN on that one socket it hears HEARTBEATs from all three sysids, each with its own sequence numbers (none repeated);
the command is ACKed ACCEPTED by sysid N+2 alone, whose heartbeat shows GUIDED (custom mode 4) while the
other two stay in STABILIZE (0); a command for a sysid outside the swarm gets no answer within SILENCE.
"""

from __future__ import annotations

import os
import time

import pytest

from vfc.testing.ports import free_instance, free_udp_port

pytestmark = pytest.mark.protocol

WAIT = 60.0      # wall s
SILENCE = 2.0    # wall s a command for a stranger must stay unanswered


class _Station:
    """A pymavlink ground station sending to the shared port (``udpout``), heartbeats on every receive poll."""

    def __init__(self, port: int) -> None:
        os.environ["MAVLINK20"] = "1"
        from pymavlink import mavutil

        self.mavlink = mavutil.mavlink
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255,
                                               source_component=190)
        self.received: list[tuple[float, object]] = []
        self._next_beat = 0.0

    def pump(self, seconds: float = 0.05) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if time.monotonic() >= self._next_beat:
                self._next_beat = time.monotonic() + 0.5
                self.conn.mav.heartbeat_send(self.mavlink.MAV_TYPE_GCS, self.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            msg = self.conn.recv_match(blocking=True, timeout=0.01)
            if msg is not None and msg.get_type() != "BAD_DATA":
                self.received.append((time.monotonic(), msg))

    def wait(self, predicate, what: str, detail, timeout: float = WAIT):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.pump()
            value = predicate()
            if value:
                return value
        pytest.fail(f"timed out waiting for {what}\n{detail()}")

    def messages(self, kind: str, sysid: int | None = None, since: float = 0.0) -> list:
        return [m for t, m in self.received if t >= since and m.get_type() == kind
                and (sysid is None or m.get_srcSystem() == sysid)]


@pytest.mark.timeout(180)
def test_one_port_carries_three_vehicles_routed_by_sysid(launch_swarm):
    n = free_instance(3)
    port = free_udp_port()
    sysids = (n + 1, n + 2, n + 3)
    swarm = launch_swarm(["--count", "3", "--instance", str(n), "--shared-port", str(port), "--no-log",
                          "--speedup", "2"])
    station = _Station(port)
    mav = station.mavlink
    try:
        station.wait(lambda: all(len(station.messages("HEARTBEAT", s)) >= 3 for s in sysids),
                     "3 HEARTBEATs from each sysid on the shared port", swarm.describe)
        for s in sysids:
            seqs = [m.get_seq() for m in station.messages("HEARTBEAT", s)]
            assert len(set(seqs)) == len(seqs), f"sysid {s}: repeated sequence numbers {seqs}"
        target = sysids[1]
        sent = time.monotonic()
        station.conn.mav.command_long_send(target, 1, mav.MAV_CMD_DO_SET_MODE, 0,
                                           mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 0, 0, 0, 0, 0)
        ack = station.wait(lambda: next((a for a in station.messages("COMMAND_ACK", since=sent)
                                         if a.command == mav.MAV_CMD_DO_SET_MODE), None), "the ACK",
                           swarm.describe)
        assert ack.get_srcSystem() == target and ack.result == mav.MAV_RESULT_ACCEPTED, ack
        station.wait(lambda: all(station.messages("HEARTBEAT", s, time.monotonic() - 0.1) for s in sysids)
                     and all((station.messages("HEARTBEAT", s)[-1].custom_mode == 4) == (s == target)
                             for s in sysids), "GUIDED on the target only", swarm.describe)
        acks = [a for a in station.messages("COMMAND_ACK", since=sent) if a.command == mav.MAV_CMD_DO_SET_MODE]
        assert [a.get_srcSystem() for a in acks] == [target], acks
        stranger = time.monotonic()
        station.conn.mav.command_long_send(250, 1, mav.MAV_CMD_DO_SET_MODE, 0,
                                           mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 0, 0, 0, 0, 0)
        station.pump(SILENCE)
        assert not station.messages("COMMAND_ACK", since=stranger), "a vehicle answered for sysid 250"
        assert [station.messages("HEARTBEAT", s)[-1].custom_mode for s in sysids] == [0, 4, 0]
    finally:
        station.conn.close()
    assert swarm.stop() == 0, swarm.describe()
    assert f"shared port udpin:127.0.0.1:{port}" in swarm.output()
