"""Every protocol option of ``vfc run`` per swarm vehicle: ``vfc swarm --signing-key``, ``--flavour px4`` and
``--mavlink`` links (UDP and TCP, vehicle k's port + 10 k), against real pymavlink over 127.0.0.1.

GIVEN a 2-vehicle swarm, WHEN a pymavlink ground station talks to each vehicle on its own link, THEN:
with a signing key every vehicle drops an unsigned command and answers a signed one (MAVLink 2 signing as
ArduPilot's GCS_Signing.cpp: a frame with a bad or missing signature is not accepted once a key is set); with
``--flavour px4`` every vehicle's HEARTBEAT says autopilot PX4 and a mode set by PX4's custom mode (main mode
POSCTL = 3, px4_custom_mode.h) is accepted and reported; with ``--mavlink tcpin:...`` every vehicle listens on
its own TCP port (ArduPilot SITL's SERIAL0 of each instance: 5760 + 10 i); a port in use is an error naming it.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time

import pytest

from vfc.testing.ports import bindable, free_udp_port

pytestmark = [pytest.mark.protocol, pytest.mark.timeout(300)]

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402  (MAVLink 2 only when MAVLINK20 is set before the import)

KEY_HEX = "42" * 32
COUNT = 2


def _tcp_free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _base_port() -> int:
    """A port P with P + 10 free too (UDP and TCP): vehicle k's link is on P + 10 k."""
    for _ in range(100):
        port = free_udp_port()
        if all(bindable(port + 10 * k) and _tcp_free(port + 10 * k) for k in range(COUNT)):
            return port
    raise RuntimeError("no free port pair")


def _recv(conn, kind: str, timeout: float, cond=lambda m: True):
    """The next ``kind`` message satisfying ``cond`` within ``timeout`` s of wall time, else None."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=kind, blocking=True, timeout=max(0.05, deadline - time.monotonic()))
        if msg is not None and cond(msg):
            return msg
    return None


def _ground_stations(port: int, kind: str = "udpin") -> list:
    return [mavutil.mavlink_connection(f"{kind}:127.0.0.1:{port + 10 * k}", source_system=255,
                                       source_component=190) for k in range(COUNT)]


def _request_version(conn, sysid: int) -> None:
    conn.mav.command_long_send(sysid, 1, mavutil.mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                               mavutil.mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)


def test_signing_per_vehicle_unsigned_refused_signed_answered(launch_swarm):
    port = _base_port()
    gcs = _ground_stations(port)
    swarm = launch_swarm(["--count", str(COUNT), "--no-log", "--speedup", "2", "--signing-key", KEY_HEX,
                          "--mavlink", f"udpout:127.0.0.1:{port}"])
    try:
        for k, conn in enumerate(gcs):
            sysid = k + 1
            hb = _recv(conn, "HEARTBEAT", 60, lambda h, s=sysid: h.get_srcSystem() == s)
            assert hb is not None, swarm.describe()
            assert hb.get_msgbuf()[2] & mavutil.mavlink.MAVLINK_IFLAG_SIGNED, "the vehicle signs what it sends"
            _request_version(conn, sysid)   # unsigned: dropped, so three heartbeats pass without an answer
            beats = 0
            while beats < 3:
                msg = conn.recv_match(type=["HEARTBEAT", "AUTOPILOT_VERSION"], blocking=True, timeout=20)
                assert msg is not None, swarm.describe()
                assert msg.get_type() != "AUTOPILOT_VERSION", "an unsigned request was answered"
                beats += msg.get_srcSystem() == sysid
            conn.setup_signing(bytes.fromhex(KEY_HEX), sign_outgoing=True)
            _request_version(conn, sysid)
            assert _recv(conn, "AUTOPILOT_VERSION", 20, lambda m, s=sysid: m.get_srcSystem() == s), swarm.describe()
    finally:
        for conn in gcs:
            conn.close()


def test_px4_flavour_swarm_answers_as_px4_per_vehicle(launch_swarm):
    port = _base_port()
    gcs = _ground_stations(port)
    swarm = launch_swarm(["--count", str(COUNT), "--no-log", "--speedup", "2", "--flavour", "px4",
                          "--mavlink", f"udpout:127.0.0.1:{port}"])
    posctl = 3 << 16   # px4_custom_mode: main mode in bits 16..23
    try:
        for k, conn in enumerate(gcs):
            sysid = k + 1
            hb = _recv(conn, "HEARTBEAT", 60, lambda h, s=sysid: h.get_srcSystem() == s)
            assert hb is not None, swarm.describe()
            assert hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4, hb
            accepted = None
            deadline = time.monotonic() + 60
            while accepted is None and time.monotonic() < deadline:   # POSCTL once a position estimate exists
                conn.mav.command_long_send(sysid, 1, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 0,
                                           mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 3, 0, 0, 0, 0, 0)
                ack = _recv(conn, "COMMAND_ACK", 5, lambda a: a.command == mavutil.mavlink.MAV_CMD_DO_SET_MODE)
                if ack is not None and ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED:
                    accepted = ack
            assert accepted is not None, swarm.describe()
            hb = _recv(conn, "HEARTBEAT", 20, lambda h, s=sysid: h.get_srcSystem() == s and h.custom_mode == posctl)
            assert hb is not None, swarm.describe()
    finally:
        for conn in gcs:
            conn.close()


def test_tcp_server_per_vehicle_on_port_plus_ten_k(launch_swarm):
    port = _base_port()
    swarm = launch_swarm(["--count", str(COUNT), "--no-log", "--speedup", "2",
                          "--mavlink", f"tcpin:127.0.0.1:{port}"])
    deadline = time.monotonic() + 60
    while swarm.output().count("tcpin:127.0.0.1:") < COUNT:
        assert time.monotonic() < deadline and swarm.process.poll() is None, swarm.describe()
        time.sleep(0.05)
    conns = _ground_stations(port, "tcp")
    try:
        for k, conn in enumerate(conns):
            hb = _recv(conn, "HEARTBEAT", 60, lambda h, s=k + 1: h.get_srcSystem() == s)
            assert hb is not None, swarm.describe()
            _request_version(conn, k + 1)
            assert _recv(conn, "AUTOPILOT_VERSION", 20), swarm.describe()
    finally:
        for conn in conns:
            conn.close()


def test_a_swarm_tcp_port_in_use_is_an_error_naming_it(tmp_path):
    port = _base_port()
    with socket.socket() as other:
        other.bind(("127.0.0.1", port + 10))   # vehicle 1's port
        other.listen(1)
        run = subprocess.run([sys.executable, "-m", "vfc", "swarm", "--count", str(COUNT), "--no-log",
                              "--duration", "1", "--speedup", "max", "--mavlink", f"tcpin:127.0.0.1:{port}"],
                             capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert run.returncode == 2, (run.stdout, run.stderr)
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and f"TCP port {port + 10}" in lines[0] and "in use" in lines[0], run.stderr
