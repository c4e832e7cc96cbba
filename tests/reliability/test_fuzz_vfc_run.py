"""Hostile MAVLink traffic against a real ``vfc run`` process: 10 000 datagrams from 6 ports at 10x a ground
station's rate while a pymavlink ground station keeps asking questions (the in-process bulk, 30 000 more:
test_fuzz_flood.py). Figures go to RELIABILITY.md "## Hostile traffic" (VFC_RELIABILITY_MD=1).
"""

from __future__ import annotations

import math
import re
import socket
import time
from collections import Counter

import numpy as np
import pytest
from hostile import (
    FLOOD_TYPES,
    HOLD_TOLERANCE,
    PROCESS_DATAGRAMS,
    RATE_TOLERANCE,
    SEED,
    HostileCorpus,
    rss_kib,
)
from pymavlink.dialects.v20 import ardupilotmega as mav

import logs

PROCESS_RATE = 1000.0               # datagrams per wall second: 10x a ground station's per simulated second


def _local_port(output: str) -> int:
    found = re.search(r"vfc: MAVLink udpout:\S+: sending to \S+ \(local 127\.0\.0\.1:(\d+)\)", output)
    assert found, output
    return int(found.group(1))


def _vehicle_vocabulary() -> tuple[tuple[int, ...], tuple[str, ...]]:
    """The commands and parameter names a default vehicle knows (a bridge without links, nothing bound)."""
    from mavlink_bridge.bridge import MavlinkBridge
    from vfc.app.options import RunOptions, build_simulation

    sim = build_simulation(RunOptions(no_log=True))
    bridge = MavlinkBridge(sim.vehicle, [])
    return tuple(sorted(bridge.commands.handlers)), tuple(sim.params.names())


def _fly_to_loiter(c, v, kit) -> None:
    m = c.mavlink
    kit.wait_until(lambda: c.last("HEARTBEAT", v.sysid), 10, "the first HEARTBEAT", v.describe)
    kit.wait_until(lambda: (s := c.last("SYS_STATUS", v.sysid))
                   and s.onboard_control_sensors_health & m.MAV_SYS_STATUS_PREARM_CHECK, 20, "armable",
                   v.describe)
    for command, params in ((m.MAV_CMD_DO_SET_MODE, (m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)),
                            (m.MAV_CMD_COMPONENT_ARM_DISARM, (1,)),
                            (m.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, 10)),
                            (m.MAV_CMD_SET_MESSAGE_INTERVAL, (m.MAVLINK_MSG_ID_ATTITUDE, 50_000))):
        ack = c.command_long(v.sysid, command, *params)
        assert ack is not None and ack.result == m.MAV_RESULT_ACCEPTED, (command, ack)
    kit.wait_until(lambda: c.relative_alt(v.sysid) > 9.8, 30, "10 m", v.describe)
    ack = c.command_long(v.sysid, m.MAV_CMD_DO_SET_MODE, m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5)
    assert ack is not None and ack.result == m.MAV_RESULT_ACCEPTED
    time.sleep(2.0)


@pytest.mark.slow
@pytest.mark.protocol
@pytest.mark.timeout(120)
def test_hostile_traffic_against_vfc_run(launch_vehicle, mavlink_client, protocol_kit, tmp_path, figures):
    """A real ``vfc run --speedup 2`` flying on the truth (VFC_EST_TRUTH 1) in LOITER at 10 m, a pymavlink
    ground station on its udpout link, and 6 hostile ports sending 10 000 datagrams to the vehicle's own
    socket at 1000 a wall second (500 a simulated second: 10x a ground station's rate), in blocks of 1000:
    random kinds, extreme-field messages, a flood of one type. Tolerances: the process keeps running, prints
    no error and exits 0 on SIGTERM; ATTITUDE keeps 20 Hz within 10 % (time_boot_ms); the reported position
    stays within 0.5 m of the hold point; every PARAM_REQUEST_READ and GET_MESSAGE_INTERVAL sent meanwhile
    is answered right; the RSS grows less than 16 MiB; the log reads back complete with the ground
    station's messages in /mavlink/in."""
    kit, m = protocol_kit, mav
    log_dir = tmp_path / "logs"
    v = launch_vehicle.start(speedup=2, params={"VFC_EST_TRUTH": 1}, args=["--log-dir", str(log_dir)])
    c = mavlink_client(v.port)
    _fly_to_loiter(c, v, kit)
    hold = c.last("LOCAL_POSITION_NED", v.sysid)
    target = ("127.0.0.1", _local_port(v.output()))
    rss0 = rss_kib(v.process.pid)
    commands, names = _vehicle_vocabulary()
    corpus = HostileCorpus(np.random.default_rng(SEED + 6), v.sysid, 1, commands, names)
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(6)]
    questions, sent = 0, 0
    t_start = time.monotonic()
    try:
        while sent < PROCESS_DATAGRAMS:
            due = min(PROCESS_DATAGRAMS, int((time.monotonic() - t_start) * PROCESS_RATE))
            while sent < due:
                block = sent // 1000
                hostile = (corpus.datagram(), corpus.datagram("extreme_fields"),
                           corpus.flood(FLOOD_TYPES[block % len(FLOOD_TYPES)]))[block % 3]
                socks[sent % 6].sendto(hostile.data, target)
                sent += 1
            if sent // 500 > questions:
                questions += 1
                c.send(lambda link: link.param_request_read_send(v.sysid, 1, b"WPNAV_SPEED", -1))
                c.send(lambda link: link.command_long_send(v.sysid, 1, m.MAV_CMD_GET_MESSAGE_INTERVAL, 0,
                                                           m.MAVLINK_MSG_ID_ATTITUDE, 0, 0, 0, 0, 0, 0))
            time.sleep(0.002)
    finally:
        for s in socks:
            s.close()
    wall = time.monotonic() - t_start
    time.sleep(1.0)
    assert v.running(), v.describe()
    rss1 = rss_kib(v.process.pid)
    worst = max(math.dist((p.x, p.y, p.z), (hold.x, hold.y, hold.z))
                for p in c.messages("LOCAL_POSITION_NED", v.sysid, t_start))
    att = np.array([a.time_boot_ms for a in c.messages("ATTITUDE", v.sysid, t_start)]) / 1000.0
    rate = (len(att) - 1) / (att[-1] - att[0])
    values = [p for p in c.messages("PARAM_VALUE", v.sysid, t_start) if p.param_id == "WPNAV_SPEED"]
    answers = [a for a in c.messages("MESSAGE_INTERVAL", v.sysid, t_start)
               if a.message_id == m.MAVLINK_MSG_ID_ATTITUDE]
    assert c.last("HEARTBEAT", v.sysid).custom_mode == 5, "no longer in LOITER"
    assert worst < HOLD_TOLERANCE, f"moved {worst:.3f} m"
    assert abs(rate / 20.0 - 1.0) < RATE_TOLERANCE, f"ATTITUDE at {rate:.2f} Hz"
    assert len(values) == questions and all(p.param_value == 500.0 for p in values), values
    assert len(answers) == questions and all(a.interval_us == 50_000 for a in answers), answers
    assert rss1 - rss0 < 16 * 1024, f"RSS grew {rss1 - rss0} KiB"
    assert v.stop() == 0
    out = v.output()
    assert "Traceback" not in out and "ERROR" not in out, out
    flight = logs.read(next(log_dir.glob("*.mcap")))
    assert flight.complete
    from_gcs = Counter(f["name"] for f in flight.mavlink("in") if (f["sysid"], f["compid"]) == (255, 190))
    assert from_gcs["PARAM_REQUEST_READ"] >= questions and from_gcs["HEARTBEAT"] > 0, from_gcs
    figures["hostile"]["vfc run process"] = (
        f"{sent} datagrams from 6 ports in {wall:.1f} s wall (blocks of random kinds, extreme-field "
        f"messages, floods) to a `vfc run --speedup 2` in LOITER flying on the truth: position within "
        f"{worst:.3f} m of the hold point (limit {HOLD_TOLERANCE}), ATTITUDE {rate:.2f} Hz (want 20), "
        f"{len(values)}/{questions} PARAM_REQUEST_READ and {len(answers)}/{questions} GET_MESSAGE_INTERVAL "
        f"answered, RSS "
        f"{rss0 / 1024:.1f} -> {rss1 / 1024:.1f} MiB, exit 0, log complete, no error in its output")

