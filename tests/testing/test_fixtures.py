"""The plugin's fixtures do what docs/testing.md says: connection strings that real pymavlink clients use,
the true state in ENU and geodetic, waits and scheduled faults in simulated time, link faults through the
seeded proxy, the marker and the options, xdist-safe ports."""

from __future__ import annotations

import itertools
import math
import os

import pytest

from sim.geodesy import Home, LocalTangentPlane
from vfc.testing import ports
from vfc.testing.client import MavlinkClient
from vfc.testing.faults import CLEARED, FaultError
from vfc.types import Mode

os.environ.setdefault("MAVLINK20", "1")


@pytest.fixture
def client(vfc_vehicle):
    """A pymavlink ground station on the vehicle's ``pymavlink`` (udpin) connection string, heard from."""
    port = int(vfc_vehicle.pymavlink.rsplit(":", 1)[1])
    c = MavlinkClient(port)
    vfc_vehicle.wait_until(lambda: c.last("HEARTBEAT", vfc_vehicle.sysid), sim_seconds=10, what="a HEARTBEAT")
    yield c
    c.close()


def test_the_vehicle_is_armable_when_the_fixture_returns(vfc_vehicle, client):
    assert vfc_vehicle.call(lambda sim: sim.fc.prearm_failures()) == []
    status = vfc_vehicle.wait_until(lambda: client.last("SYS_STATUS"), sim_seconds=5)
    assert status.onboard_control_sensors_health & client.mavlink.MAV_SYS_STATUS_PREARM_CHECK


def test_the_connection_strings_name_the_same_ports(vfc_vehicle):
    port = vfc_vehicle.gcs_port
    assert vfc_vehicle.pymavlink == f"udpin:127.0.0.1:{port}"
    assert vfc_vehicle.mavsdk == f"udpin://127.0.0.1:{port}"
    assert vfc_vehicle.mavproxy_master == f"udpin:127.0.0.1:{port}"
    assert vfc_vehicle.pymavlink_udpout == f"udpout:127.0.0.1:{vfc_vehicle.port}"
    assert vfc_vehicle.mavsdk_udpout == f"udpout://127.0.0.1:{vfc_vehicle.port}"


def test_a_client_that_sends_first_reaches_the_udpin_link(vfc_vehicle):
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(vfc_vehicle.pymavlink_udpout, source_system=255, source_component=190)
    try:
        def heard():
            conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            return conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.05)
        heartbeat = vfc_vehicle.wait_until(heard, sim_seconds=10)
        assert heartbeat.get_srcSystem() == vfc_vehicle.sysid
    finally:
        conn.close()


def test_truth_is_enu_and_the_same_position_geodetic(vfc_vehicle):
    def take_off(sim):
        assert sim.vehicle.set_mode(Mode.GUIDED).ok and sim.vehicle.arm().ok
        assert sim.vehicle.takeoff(10.0).ok
        return sim.vehicle.goto((20.0, -10.0, 10.0)).ok
    vfc_vehicle.call(take_off)
    truth = vfc_vehicle.wait_until(lambda: (t := vfc_vehicle.truth()).position[0] > 15.0 and t, sim_seconds=60)
    home = vfc_vehicle.call(lambda sim: sim.config.home)
    lat, lon, _ = LocalTangentPlane(Home(home.lat_deg, home.lon_deg, home.alt_m)).geodetic_from_enu(
        truth.position[0], truth.position[1], 0.0)
    assert truth.lat == pytest.approx(lat, abs=1e-9) and truth.lon == pytest.approx(lon, abs=1e-9)
    assert truth.alt == pytest.approx(home.alt_m + truth.position[2], abs=1e-6)
    assert truth.armed and truth.mode == "GUIDED" and not truth.on_ground
    assert truth.position[1] < 0.0                      # ENU: y is north, the goto was 10 m south


def test_wait_until_gives_up_after_simulated_time(vfc_vehicle):
    start = vfc_vehicle.time
    with pytest.raises(AssertionError, match=r"never not true after 2 simulated s"):
        vfc_vehicle.wait_until(lambda: False, sim_seconds=2, what="never")
    assert vfc_vehicle.time >= start + 2.0


def test_a_fault_is_injected_at_its_simulated_time(vfc_vehicle):
    due = vfc_vehicle.time + 3.0
    vfc_vehicle.inject("motor", at=due, motor=2, thrust=0.5)
    assert vfc_vehicle.param("SIM_ENGINE_FAIL") == -1     # not yet
    changed = vfc_vehicle.wait_until(
        lambda: (s := vfc_vehicle.call(lambda sim: (sim.params["SIM_ENGINE_FAIL"], sim.time)))[0] == 2 and s,
        sim_seconds=10)
    assert due <= changed[1] <= due + 1.0                 # observed within 1 simulated s of its time
    assert vfc_vehicle.param("SIM_ENGINE_MUL") == 0.5


@pytest.mark.parametrize(("fault", "settings", "expected"), [
    ("gps", {}, {"SIM_GPS_DISABLE": 1}),
    ("baro", {}, {"SIM_BARO_DISABLE": 1}),
    ("motor", {"motor": 1, "thrust": 0.2}, {"SIM_ENGINE_FAIL": 1, "SIM_ENGINE_MUL": 0.2}),
    ("wind", {"speed": 6.0, "direction": 270.0, "gust": 1.5},
     {"SIM_WIND_SPD": 6.0, "SIM_WIND_DIR": 270.0, "SIM_WIND_TURB": 1.5}),
    ("battery", {"resistance": 0.4}, {"SIM_BATT_RES": 0.4}),
])
def test_every_vehicle_fault_sets_its_sim_parameters_and_clears(vfc_vehicle, fault, settings, expected):
    vfc_vehicle.inject(fault, **settings)
    assert {name: vfc_vehicle.param(name) for name in expected} == pytest.approx(expected)
    vfc_vehicle.clear(fault)
    assert {name: vfc_vehicle.param(name) for name in expected} == pytest.approx(CLEARED[fault])


def test_the_gps_fault_is_what_the_gcs_sees_in_sys_status(vfc_vehicle, client):
    gps = client.mavlink.MAV_SYS_STATUS_SENSOR_GPS

    def gps_healthy():
        s = client.last("SYS_STATUS")
        return None if s is None else bool(s.onboard_control_sensors_health & gps)
    assert vfc_vehicle.wait_until(lambda: gps_healthy() is not None, sim_seconds=5) and gps_healthy()
    vfc_vehicle.inject("gps")
    vfc_vehicle.wait_until(lambda: gps_healthy() is False, sim_seconds=5, what="SYS_STATUS: GPS unhealthy")


def test_an_unknown_fault_or_setting_is_a_clear_error(vfc_vehicle):
    with pytest.raises(FaultError, match=r"unknown fault 'lightning'; known: gps, baro, motor"):
        vfc_vehicle.inject("lightning")
    with pytest.raises(FaultError, match=r"fault 'motor': bad settings \['speed'\]"):
        vfc_vehicle.inject("motor", speed=3)


def test_a_cut_link_is_silent_and_a_restored_one_talks_again(vfc_vehicle, client):
    import time

    vfc_vehicle.link.cut()
    settle = vfc_vehicle.time + 0.5
    vfc_vehicle.wait_until(lambda: vfc_vehicle.time > settle, sim_seconds=2)
    mark, t0 = time.monotonic(), vfc_vehicle.time
    vfc_vehicle.wait_until(lambda: vfc_vehicle.time > t0 + 3.0, sim_seconds=5)
    assert client.messages(since=mark) == []              # 3 simulated s (streams at several Hz): nothing
    assert vfc_vehicle.link.stats["down"]["dropped"] > 10
    vfc_vehicle.link.restore()
    mark = time.monotonic()
    vfc_vehicle.wait_until(lambda: client.messages("HEARTBEAT", since=mark), sim_seconds=3)


def test_link_loss_is_seeded(vfc_vehicles):
    """Same link_seed, same datagrams dropped: the n-th datagram of a direction meets the same fate."""
    from vfc.testing.proxy import Impairment, ImpairmentProxy

    fates = []
    for _ in range(2):
        proxy = ImpairmentProxy(ports.free_udp_port(), seed=7, downlink=Impairment(loss=0.2))
        rng = proxy._rng["down"]
        fates.append([rng.random() < 0.2 for _ in range(50)])
        proxy.close()
    assert fates[0] == fates[1] and 3 < sum(fates[0]) < 20


@pytest.mark.vfc(speedup=20, sysid=3, params={"WPNAV_SPEED": 700.0}, home=(47.397742, 8.545594, 488.0, 90.0))
def test_the_marker_configures_the_vehicle(vfc_vehicle, vfc_config, client):
    assert vfc_config.speedup == 20 and vfc_vehicle.sysid == 3
    assert client.last("HEARTBEAT").get_srcSystem() == 3
    assert vfc_vehicle.param("WPNAV_SPEED") == 700.0
    truth = vfc_vehicle.truth()
    assert (truth.lat, truth.lon, truth.alt) == pytest.approx((47.397742, 8.545594, 488.0), abs=1e-7)
    assert math.degrees(truth.attitude[2]) == pytest.approx(0.0, abs=1.0)   # compass 90 deg = ENU yaw 0 (east)


def test_the_factory_gives_independent_vehicles(vfc_vehicles):
    a, b = vfc_vehicles(2)
    assert (a.sysid, b.sysid) == (1, 2)
    assert len({a.gcs_port, b.gcs_port, a.port, b.port}) == 4
    assert a.log_path.parent != b.log_path.parent
    c = vfc_vehicles.start(speedup=5)
    assert c.sysid == 3 and c.config.speedup == 5 and all(v.alive for v in (a, b, c))


def test_xdist_workers_get_disjoint_port_slices(monkeypatch):
    slices = []
    for n in range(4):
        monkeypatch.setenv("PYTEST_XDIST_WORKER", f"gw{n}")
        monkeypatch.setenv("PYTEST_XDIST_WORKER_COUNT", "4")
        slices.append(ports.worker_slice(20000, 32768))
    for (lo1, hi1), (lo2, _) in itertools.pairwise(slices):
        assert lo1 < hi1 <= lo2
    monkeypatch.delenv("PYTEST_XDIST_WORKER")
    assert ports.worker_slice(20000, 32768) == (20000, 32768)


def test_options_and_marker_errors(run_user_tests):
    source = ("import pytest, math\n"
              "def test_speedup(vfc_config):\n    assert math.isinf(vfc_config.speedup)\n"
              "    assert vfc_config.airframe == 'isogai2016' and vfc_config.flavour == 'px4'\n"
              "@pytest.mark.vfc(sped=3)\ndef test_typo(vfc_vehicle):\n    pass\n")
    result = run_user_tests(source, "--vfc-speedup", "max", "--vfc-airframe", "isogai2016",
                            "--vfc-flavour", "px4")
    assert "1 passed" in result.stdout and "1 error" in result.stdout, result.stdout
    assert "@pytest.mark.vfc: unknown settings ['sped']" in result.stdout


def test_a_reboot_request_restarts_the_vehicle_with_a_new_log(vfc_vehicle, client):
    """PREFLIGHT_REBOOT_SHUTDOWN (param1 = 1) as ``vfc run`` serves it: a fresh vehicle on the same links,
    parameters kept, a new log."""
    vfc_vehicle.set_param("WPNAV_SPEED", 650.0)
    vfc_vehicle.wait_until(lambda: vfc_vehicle.time > 2.0, sim_seconds=5)
    ack = client.command_long(vfc_vehicle.sysid, client.mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1, timeout=10)
    assert ack is not None and ack.result == client.mavlink.MAV_RESULT_ACCEPTED
    vfc_vehicle.wait_until(lambda: len(vfc_vehicle.log_paths) == 2, sim_seconds=5, what="a second log")
    assert vfc_vehicle.time < 2.0                          # the new vehicle's clock started again
    assert vfc_vehicle.param("WPNAV_SPEED") == 650.0
    armable = client.mavlink.MAV_SYS_STATUS_PREARM_CHECK
    vfc_vehicle.wait_until(lambda: vfc_vehicle.call(lambda sim: not sim.fc.prearm_failures())
                           and client.last("SYS_STATUS").onboard_control_sensors_health & armable, sim_seconds=10)


@pytest.mark.vfc(signing_key=bytes(range(32)))
def test_the_marker_starts_a_signing_vehicle(vfc_vehicle, client):
    """With a key from the start, every frame the vehicle sends is signed: MAVLink 2 incompat flag 1 and the
    13-byte signature after header (10), payload and CRC (2). (This client holds no key: it does not check.)"""
    for heartbeat in client.messages("HEARTBEAT", vfc_vehicle.sysid):
        frame = heartbeat.get_msgbuf()
        assert frame[2] & 0x01 and len(frame) == 10 + frame[1] + 2 + 13


def test_logs_and_reports_work_in_a_directory_with_spaces_and_non_ascii_names(tmp_path):
    from vfc.testing.report import log_report
    from vfc.testing.vehicle import TestVehicle, VehicleConfig

    directory = tmp_path / "My Documents" / "vfc tëst"
    vehicle = TestVehicle(VehicleConfig(), directory).start()
    vehicle.wait_until(lambda: vehicle.time > 1.0, sim_seconds=3)
    vehicle.stop()
    assert vehicle.log_path.parent == directory and vehicle.log_path.is_file()
    text = log_report(vehicle.describe(), vehicle.log_path, plot=False)
    assert f"MCAP log: {vehicle.log_path}" in text and "complete   yes" in text
