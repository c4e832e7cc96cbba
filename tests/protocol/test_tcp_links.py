"""TCP links as ArduPilot SITL's serial ports, against real pymavlink over 127.0.0.1.

ArduPilot SITL's SERIAL0 is a TCP server on 5760 + 10 x instance (libraries/AP_HAL_SITL/UARTDriver.cpp:
``_tcp_start_connection``, path "tcp:0:wait"/"tcp:0:nowait" on the instance's base port; it serves one client
at a time, vfc each that connects; Tools/autotest/sim_vehicle.py starts MAVProxy with ``--master
tcp:127.0.0.1:5760``). ``vfc run --mavlink tcpin:HOST:PORT`` is that server, ``tcp:HOST:PORT``
connects out. GIVEN a vehicle on a TCP link, WHEN pymavlink connects with ``mavlink_connection("tcp:...")``,
THEN it gets heartbeats, the whole parameter list, an arm and a mission upload answered as over UDP; a client
that closes is replaced by the next; a frame split across writes is answered once whole; a TCP port in use is
an error naming it (exit 2).
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mavlink_bridge.tcp_links import FrameBuffer

pytestmark = [pytest.mark.protocol, pytest.mark.timeout(240)]

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402  (MAVLink 2 only when MAVLINK20 is set before the import)

HOME = (-35.363261, 149.165230, 584.0)


def _free_tcp_port(kit) -> int:
    """A port free for UDP (the kit's, never handed out twice) and for TCP."""
    for _ in range(50):
        port = kit.free_udp_port()
        with socket.socket() as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
            return port
    raise RuntimeError("no free TCP port")


def _connect(url: str):
    """pymavlink connected to ``url`` as a ground station (sysid 255, component 190, as MAVProxy)."""
    return mavutil.mavlink_connection(url, source_system=255, source_component=190)


def _recv(conn, kind: str, timeout: float, cond=lambda m: True):
    """The next ``kind`` message that satisfies ``cond`` within ``timeout`` s of wall time, else None."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=kind, blocking=True, timeout=max(0.05, deadline - time.monotonic()))
        if msg is not None and cond(msg):
            return msg
    return None


@pytest.fixture
def tcp_vehicle(launch_vehicle, protocol_kit):
    port = _free_tcp_port(protocol_kit)
    vehicle = launch_vehicle.start(mavlink=[f"tcpin:127.0.0.1:{port}"], speedup=5)
    return vehicle, port


def test_pymavlink_over_tcp_heartbeat_params_arm_and_mission(tcp_vehicle):
    vehicle, port = tcp_vehicle
    conn = _connect(f"tcp:127.0.0.1:{port}")
    try:
        hb = conn.wait_heartbeat(timeout=30)
        assert hb is not None, vehicle.describe()
        assert hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        assert hb.type == mavutil.mavlink.MAV_TYPE_QUADROTOR
        assert conn.WIRE_PROTOCOL_VERSION == "2.0"

        # every parameter of the list, each index once (what MAVProxy's "parameters ready" counts)
        conn.mav.param_request_list_send(vehicle.sysid, 1)
        seen: dict[int, str] = {}
        total = None
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and (total is None or len(seen) < total):
            pv = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=5)
            if pv is None:
                break
            total = pv.param_count
            seen[pv.param_index] = pv.param_id
        assert total is not None and len(seen) == total and total > 100, (total, len(seen))
        assert "SYSID_THISMAV" in seen.values()

        # arm in GUIDED once the pre-arm checks pass (SYS_STATUS), as ArduCopter
        conn.mav.command_long_send(vehicle.sysid, 1, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 0,
                                   mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 0, 0, 0, 0, 0)
        prearm = mavutil.mavlink.MAV_SYS_STATUS_PREARM_CHECK
        assert _recv(conn, "SYS_STATUS", 60, lambda s: s.onboard_control_sensors_health & prearm), vehicle.describe()
        conn.mav.command_long_send(vehicle.sysid, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                   1, 0, 0, 0, 0, 0, 0)
        ack = _recv(conn, "COMMAND_ACK", 10, lambda a: a.command == mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM)
        assert ack is not None and ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED, ack
        armed = _recv(conn, "HEARTBEAT", 10, lambda h: h.get_srcSystem() == vehicle.sysid
                      and h.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        assert armed is not None
        conn.mav.command_long_send(vehicle.sysid, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                   0, 0, 0, 0, 0, 0, 0)

        # a mission upload: home + 2 waypoints, every MISSION_REQUEST_INT answered, MISSION_ACK accepted
        lat, lon = int(HOME[0] * 1e7), int(HOME[1] * 1e7)
        items = [(0, mavutil.mavlink.MAV_FRAME_GLOBAL, mavutil.mavlink.MAV_CMD_NAV_WAYPOINT, lat, lon, 0),
                 (1, mavutil.mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF,
                  lat, lon, 10),
                 (2, mavutil.mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavutil.mavlink.MAV_CMD_NAV_WAYPOINT,
                  lat + 2000, lon, 10)]
        conn.mav.mission_count_send(vehicle.sysid, 1, len(items), mavutil.mavlink.MAV_MISSION_TYPE_MISSION)
        result = None
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and result is None:
            msg = conn.recv_match(type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], blocking=True,
                                  timeout=5)
            if msg is None:
                continue
            if msg.get_type() == "MISSION_ACK":
                result = msg.type
                continue
            seq, frame, cmd, x, y, z = items[msg.seq]
            conn.mav.mission_item_int_send(vehicle.sysid, 1, seq, frame, cmd, 0, 1, 0, 0, 0, 0, x, y, z,
                                           mavutil.mavlink.MAV_MISSION_TYPE_MISSION)
        assert result == mavutil.mavlink.MAV_MISSION_ACCEPTED, result
        conn.mav.mission_request_list_send(vehicle.sysid, 1, mavutil.mavlink.MAV_MISSION_TYPE_MISSION)
        count = _recv(conn, "MISSION_COUNT", 10)
        assert count is not None and count.count == len(items)
    finally:
        conn.close()


def test_a_client_that_closes_is_replaced_by_the_next_and_two_at_once_both_hear(tcp_vehicle):
    vehicle, port = tcp_vehicle
    first = _connect(f"tcp:127.0.0.1:{port}")
    assert first.wait_heartbeat(timeout=30) is not None, vehicle.describe()
    first.close()
    second, third = _connect(f"tcp:127.0.0.1:{port}"), _connect(f"tcp:127.0.0.1:{port}")
    try:
        for conn in (second, third):
            assert conn.wait_heartbeat(timeout=30) is not None, vehicle.describe()
        # each connection is its own channel: a request on one is answered on that one
        second.mav.command_long_send(vehicle.sysid, 1, mavutil.mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                     mavutil.mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
        assert _recv(second, "AUTOPILOT_VERSION", 10) is not None
    finally:
        second.close()
        third.close()
    assert vehicle.running(), vehicle.describe()


def test_a_frame_split_across_writes_is_answered_once_whole(tcp_vehicle):
    vehicle, port = tcp_vehicle
    packer = mavutil.mavlink.MAVLink(None, 255, 190)
    request = packer.command_long_encode(vehicle.sysid, 1, mavutil.mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                         mavutil.mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
    frame = request.pack(packer)
    parser = mavutil.mavlink.MAVLink(None, 0, 0)
    with socket.create_connection(("127.0.0.1", port), timeout=30) as s:
        def until(kind: str, timeout: float = 30.0) -> bool:
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                for msg in parser.parse_buffer(s.recv(4096)) or []:
                    if msg.get_type() == kind:
                        return True
            return False
        assert until("HEARTBEAT"), vehicle.describe()
        s.sendall(b"\x00\x01garbage" + frame[:7])   # bytes that start no frame, then half a frame
        assert until("HEARTBEAT")   # the vehicle ran rounds with the half frame waiting
        s.sendall(frame[7:])
        assert until("AUTOPILOT_VERSION"), vehicle.describe()


def test_tcp_connect_out_reaches_a_listening_ground_station(launch_vehicle, protocol_kit):
    port = _free_tcp_port(protocol_kit)
    gcs = mavutil.mavlink_connection(f"tcpin:127.0.0.1:{port}", source_system=255, source_component=190)
    try:
        vehicle = launch_vehicle.start(mavlink=[f"tcp:127.0.0.1:{port}"], speedup=5)
        hb = gcs.wait_heartbeat(timeout=30)
        assert hb is not None and hb.get_srcSystem() == vehicle.sysid, vehicle.describe()
        gcs.mav.command_long_send(vehicle.sysid, 1, mavutil.mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                  mavutil.mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
        assert _recv(gcs, "AUTOPILOT_VERSION", 10) is not None, vehicle.describe()
    finally:
        gcs.close()


def test_a_tcp_port_in_use_is_an_error_naming_it(protocol_kit, tmp_path: Path):
    port = _free_tcp_port(protocol_kit)
    with socket.socket() as other:
        other.bind(("127.0.0.1", port))
        other.listen(1)
        run = subprocess.run([sys.executable, "-m", "vfc", "run", "--mavlink", f"tcpin:127.0.0.1:{port}",
                              "--duration", "1", "--no-log", "--speedup", "max"],
                             capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert run.returncode == 2, (run.stdout, run.stderr)
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and f"TCP port {port}" in lines[0] and "in use" in lines[0], run.stderr


def test_frames_are_cut_whole_from_any_split_and_garbage_is_skipped():
    packer = mavutil.mavlink.MAVLink(None, 1, 1)
    v2 = packer.heartbeat_encode(2, 3, 0, 0, 3).pack(packer)
    v1 = packer.heartbeat_encode(2, 3, 0, 0, 3).pack(packer, force_mavlink1=True)
    signed = bytearray(v2)
    signed[2] |= 0x01
    signed = bytes(signed) + bytes(13)   # the frame-length rule only: 13 signature bytes follow the checksum
    stream = b"\x00junk" + v2 + v1 + signed + v2
    for cut in range(len(stream)):
        buf = FrameBuffer()
        frames = buf.feed(stream[:cut]) + buf.feed(stream[cut:])
        assert frames == [v2, v1, signed, v2], cut
        assert buf.dropped == 5


def test_mavproxy_over_tcp_as_sim_vehicle_connects(tcp_vehicle, tmp_path: Path):
    """MAVProxy ``--master tcp:127.0.0.1:PORT``, as sim_vehicle.py starts it: it detects the vehicle, loads
    every parameter (by MAVLink FTP, @PARAM/param.pck, over the stream), switches to GUIDED and arms."""
    from test_mavproxy import MAVPROXY, MavproxyConsole

    if not MAVPROXY.exists():
        pytest.skip(f"MAVProxy is not installed ({MAVPROXY} missing)")
    vehicle, port = tcp_vehicle
    mp = MavproxyConsole(f"tcp:127.0.0.1:{port}", tmp_path)
    try:
        timeout = 30.0
        mp.expect(r"Detected vehicle 1:1", timeout)
        params = int(mp.expect(r"Received (\d+) parameters \(ftp\)", timeout).group(1))
        assert params > 100
        mark = mp.send("mode guided")
        mp.expect(r"GUIDED> ", timeout, mark)
        deadline = time.monotonic() + 60
        armed = False
        while not armed and time.monotonic() < deadline:   # until the pre-arm checks pass (the estimator)
            mark = mp.send("arm throttle")
            try:
                mp.expect(r"(^|> )ARMED\b", 5, mark)
                armed = True
            except pytest.fail.Exception:
                continue
        assert armed, "\n".join(mp.lines[-40:])
    finally:
        mp.close()
    assert vehicle.running(), vehicle.describe()
