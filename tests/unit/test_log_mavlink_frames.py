"""The log's ``/mavlink/out`` frames (``FlightLogger.mavlink``, the tap ``vfc run`` attaches) name the message,
its id and the vehicle's system and component as the frame on the wire says, for the frames the bridge packs
itself (``mavlink_bridge.framing``: the message object is left unpacked) as for pymavlink's."""

from __future__ import annotations

import socket

from pymavlink.dialects.v20 import ardupilotmega as mav

import logs
from logs.writer import FlightLogger
from mavlink_bridge.bridge import MavlinkBridge
from mavlink_bridge.links import LinkSpec
from vfc.sitl import SimConfig, Simulation


def test_logged_frames_carry_the_wire_ids(tmp_path):
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    sim = Simulation(SimConfig(seed=2))
    bridge = MavlinkBridge(sim.vehicle, [LinkSpec("udpout", "127.0.0.1", sink.getsockname()[1])], sysid=7,
                           compid=1)
    logger = FlightLogger(tmp_path / "f.mcap", sim.vehicle, {"test": "frames"})
    bridge.taps.append(lambda d, peer, msg, data, now: logger.mavlink(d, 0, "{}:{}".format(*peer.address), msg,
                                                                       data, now))
    sim.observers.append(lambda _s: bridge.pump())
    sim.run(3.0)
    bridge.close()
    logger.close()
    sink.close()
    frames = logs.read(tmp_path / "f.mcap").mavlink("out")
    parser = mav.MAVLink(None, 0, 0)
    assert len(frames) > 50
    for f in frames:
        m = parser.parse_char(bytes(f["data"]))
        assert (f["sysid"], f["compid"]) == (7, 1)
        assert (f["msgid"], f["name"]) == (m.get_msgId(), m.get_type())
    assert {"HEARTBEAT", "ATTITUDE", "GLOBAL_POSITION_INT"} <= {f["name"] for f in frames}
