"""The bridge skips the rounds in which nothing can be due (``MavlinkBridge.pump``: most ticks cost one
comparison) and still sends exactly what a bridge running a full round every tick sends, at the same ticks,
with the same sequence numbers: the default streams, a rate set from outside the bridge
(``StreamTable.set_rate``), a SET_MESSAGE_INTERVAL and a REQUEST_DATA_STREAM handled mid-flight, the
SYS_STATUS sent at once when the vehicle becomes armable, the STATUSTEXTs of the flight's events and a bulk
transfer started from outside a round (``PacedStreams.start``).

Both bridges run on the simulated clock (their wall clock is the simulation's time; a socket read every 20
ticks), so the two runs are the same run tick for tick; SYSTEM_TIME carries the host's time of day, so of it
only tick, id and sequence are compared.
"""

from __future__ import annotations

import socket

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from mavlink_bridge.bridge import MavlinkBridge
from mavlink_bridge.links import LinkSpec
from vfc.sitl import SimConfig, Simulation
from vfc.types import Mode


class EveryTickBridge(MavlinkBridge):
    """The reference: a full round at every tick (the bridge before rounds were skipped)."""

    def _next_due_tick(self, tick: int) -> int:
        return tick + 1


def _client_frame(msg) -> bytes:
    return msg.pack(mav.MAVLink(None, 255, 190))


def _fly(bridge_class: type[MavlinkBridge], sink: socket.socket) -> tuple[list[tuple], int, int]:
    """A scripted 20 s flight; returns the frames sent (tick, id, seq, payload or None for SYSTEM_TIME), the
    rounds run and the pumps."""
    sim = Simulation(SimConfig(seed=3))
    bridge = bridge_class(sim.vehicle, [LinkSpec("udpout", "127.0.0.1", sink.getsockname()[1])],
                          clock=lambda: sim.time)
    bridge.receive_period = 0.05   # s of its clock, the simulation's: a socket read every 20 ticks
    frames: list[tuple] = []
    parser = mav.MAVLink(None, 0, 0)

    def tap(direction, peer, msg, data, now) -> None:
        if direction == "out":
            m = parser.parse_char(data)
            payload = None if m.get_msgId() == mav.MAVLINK_MSG_ID_SYSTEM_TIME else bytes(m.get_payload())
            frames.append((sim.tick, m.get_msgId(), m.get_seq(), payload))
    bridge.taps.append(tap)
    rounds = {"rounds": 0, "pumps": 0}
    full_round = bridge._round

    def counted(now, tick, receive):
        rounds["rounds"] += 1
        full_round(now, tick, receive)
    bridge._round = counted  # type: ignore[method-assign]
    sim.observers.append(lambda _s: (rounds.__setitem__("pumps", rounds["pumps"] + 1), bridge.pump()))
    peer = next(iter(bridge.links[0].peers.values()))
    sim.run(3.0)
    bridge.streams.set_rate(mav.MAVLINK_MSG_ID_ATTITUDE, 30.0, bridge.now_us())   # from outside a round
    sim.run(1.3)
    bridge.inject(peer, _client_frame(mav.MAVLink_command_long_message(
        1, 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 70_000, 0, 0, 0, 0,
        0)), sim.time)
    sim.run(2.1)
    bridge.inject(peer, _client_frame(mav.MAVLink_request_data_stream_message(
        1, 1, mav.MAV_DATA_STREAM_EXTRA2, 7, 1)), sim.time)
    sim.run(15.0, until=lambda s: not s.fc.prearm_failures())
    sim.run(0.5)
    assert sim.vehicle.set_mode(Mode.GUIDED).ok and sim.vehicle.arm().ok and sim.vehicle.takeoff(5.0).ok
    sim.run(2.0)
    bridge.paced.start(("test",), peer, iter([mav.MAVLink_statustext_message(6, f"bulk {i}".encode(), 0, 0)
                                              for i in range(100)]))
    sim.run(6.0)
    bridge.close()
    return frames, rounds["rounds"], rounds["pumps"]


@pytest.fixture
def sink():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    yield s
    s.close()


def test_skipped_rounds_send_what_a_round_every_tick_sends(sink):
    frames, rounds, pumps = _fly(MavlinkBridge, sink)
    want, want_rounds, want_pumps = _fly(EveryTickBridge, sink)
    assert want_rounds == want_pumps
    kinds = {f[1] for f in want}
    assert {mav.MAVLINK_MSG_ID_ATTITUDE, mav.MAVLINK_MSG_ID_STATUSTEXT, mav.MAVLINK_MSG_ID_SYS_STATUS,
            mav.MAVLINK_MSG_ID_VFR_HUD, mav.MAVLINK_MSG_ID_COMMAND_ACK} <= kinds
    assert len(frames) == len(want) and frames == want
    # an armable check every 10 ticks, a socket read every 20, 30 Hz ATTITUDE (one tick in 13), the bulk
    # transfer's ticks: about one tick in five has a round
    assert rounds < pumps / 3, f"{rounds} rounds in {pumps} ticks: the quiet ticks were not skipped"
