"""The MAVLink bridge against a hand-made vehicle (no ``Simulation``): what it sends is its encoding of the
vehicle's snapshot, and every command reaches one vehicle method whose ``CommandResult`` is what the
COMMAND_ACK carries.

The bridge sees a vehicle only through ``vfc.vehicle.Vehicle``'s surface, so ``FakeVehicle`` below has that
surface and nothing else: a fixed ``VehicleSnapshot`` built by hand, the geodesy of a real local tangent
plane, a real parameter registry, and command methods that record their calls and answer what the test
sets. Telemetry is taken sans-IO from the bridge's own send path (``sent_listeners``, a bridge without
links); commands travel from pymavlink over real UDP on 127.0.0.1.

Expected values follow the MAVLink common message set (ATTITUDE: NED/FRD radians; GLOBAL_POSITION_INT: 1e7
degrees, mm, cm/s, cdeg; SYS_STATUS: mV, cA, percent, MAV_SYS_STATUS_SENSOR bits; BATTERY_STATUS as
ArduPilot's GCS_Common.cpp ``send_battery_status`` for a pack without cell monitoring) and ArduCopter 4.5's
answers (GCS_Common.cpp ``_set_mode_common`` and ``handle_command_component_arm_disarm``: a refusal is
MAV_RESULT_FAILED).
"""

from __future__ import annotations

import math
import os
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav

from mavlink_bridge.bridge import MavlinkBridge
from mavlink_bridge.links import LinkSpec
from sim.geodesy import Home, LocalTangentPlane
from vfc import param_specs
from vfc.mission.executor import MissionState
from vfc.mission.items import Mission
from vfc.params import ParamRegistry
from vfc.snapshot import SensorReport, VehicleFigures, VehicleSnapshot
from vfc.types import ACCEPTED, CommandResult, Event, LandedState, Mode, Result

HOME = Home(-35.363261, 149.165230, 584.0)
TIME_US = 12_345_678


def hand_made_snapshot(**changes) -> VehicleSnapshot:
    """A vehicle flying GUIDED 30 m up, nose 0.3 rad left of east, rolled and pitched."""
    snap = VehicleSnapshot(
        time=TIME_US / 1e6, time_us=TIME_US, tick=TIME_US * 12 // 10_000, mode=Mode.GUIDED, armed=True, landed=False,
        landed_state=LandedState.IN_AIR, taking_off=False, orbiting=False,
        position=(10.0, 20.0, 30.0), velocity=(1.5, -2.0, 0.5), acceleration=(0.0, 0.0, 0.0),
        euler=(0.1, 0.2, 0.3), rates=(0.01, 0.02, 0.03), attitude_ok=True, altitude_ok=True, position_ok=True,
        home=(HOME.lat_deg, HOME.lon_deg, HOME.alt_m + 5.0), home_local=(0.0, 0.0, 5.0),
        battery_voltage=11.1, battery_current=12.34, battery_remaining=0.73, battery_consumed_mah=987.6,
        battery_cells=3, mission_current=-1, mission_count=0, mission_state=MissionState.STOPPED,
        mission_paused=False, mission_target=None,
        wp_distance=0.0, xtrack_error=0.0, target_position=(10.0, 20.0, 30.0), target_velocity=(0.0, 0.0, 0.0),
        target_acceleration=(0.0, 0.0, 0.0), target_heading=0.3, target_euler=(0.1, 0.2, 0.3),
        target_yaw_rate=0.0, target_thrust=5.0, rotor_commands=(500.0, 500.0, 500.0, 500.0), failsafes=(),
        gps_fix=True, prearm_ok=True, crashed=False, fence_enabled=False, pilot=None, sensors=SensorReport(),
        truth=None, figures=VehicleFigures(max_thrust=20.0, max_rotor_speed=1000.0, mass=0.468))
    return snap._replace(**changes)


class FakeVehicle:
    """``Vehicle``'s surface over a fixed snapshot; commands recorded, answered with ``answer``."""

    def __init__(self, snap: VehicleSnapshot) -> None:
        self.snap = snap
        self.params = ParamRegistry(param_specs.ALL)
        self.ltp = LocalTangentPlane(HOME)
        self.calls: list[tuple[str, tuple]] = []
        self.answer: CommandResult = ACCEPTED
        self.listeners: list = []
        self.gcs_link_lost = False
        self.mission = Mission(items=())
        self.takeoff_altitude_default = 2.5

    # state
    def snapshot(self) -> VehicleSnapshot:
        return self.snap

    @property
    def tick(self) -> int:
        return self.snap.tick

    @property
    def tick_rate(self) -> float:
        return 1200.0

    @property
    def time_us(self) -> int:
        return self.snap.time_us

    def prearm_failures(self) -> list[str]:
        return [] if self.snap.prearm_ok else ["need 3D GPS fix"]

    def global_from_local(self, pos):
        lat, lon, _ = self.ltp.geodetic_from_enu(pos[0], pos[1], 0.0)
        return (lat, lon, HOME.alt_m + pos[2])

    def local_from_global(self, lat, lon, alt_rel_home):
        e, n, _ = self.ltp.enu_from_geodetic(lat, lon, HOME.alt_m)
        return (e, n, self.snap.home_local[2] + alt_rel_home)

    # wiring
    def add_listener(self, fn) -> None:
        self.listeners.append(fn)

    def set_gcs_link_watched(self) -> None:
        self.calls.append(("set_gcs_link_watched", ()))

    def set_gcs_link_lost(self, lost: bool) -> None:
        self.gcs_link_lost = lost

    def gcs_heartbeat(self) -> None:
        self.calls.append(("gcs_heartbeat", ()))

    def report(self, severity, text: str, kind: str = "info") -> None:
        for fn in self.listeners:
            fn(Event(self.snap.time, severity, text, kind))

    # commands
    def _command(self, name: str, *args) -> CommandResult:
        self.calls.append((name, args))
        return self.answer

    def arm(self, force: bool = False) -> CommandResult:
        return self._command("arm", force)

    def disarm(self, force: bool = False) -> CommandResult:
        return self._command("disarm", force)

    def set_mode(self, mode: Mode) -> CommandResult:
        return self._command("set_mode", mode)

    def takeoff(self, altitude: float) -> CommandResult:
        return self._command("takeoff", altitude)

    def commands(self, name: str) -> list[tuple]:
        return [args for n, args in self.calls if n == name]


def _sent(bridge: MavlinkBridge, msg_id: int):
    out = []
    bridge.sent_listeners.append(out.append)
    try:
        assert bridge.send_now(msg_id)
    finally:
        bridge.sent_listeners.remove(out.append)
    assert len(out) == 1
    return out[0]


@pytest.fixture
def bridge():
    b = MavlinkBridge(FakeVehicle(hand_made_snapshot()), [])
    yield b
    b.close()


# --- telemetry: the snapshot encoded --------------------------------------------------------------------------
def test_the_bridge_tells_the_vehicle_it_watches_the_link(bridge):
    assert ("set_gcs_link_watched", ()) in bridge.vehicle.calls


def test_attitude_is_ned_frd_radians(bridge):
    m = _sent(bridge, mav.MAVLINK_MSG_ID_ATTITUDE)
    assert m.time_boot_ms == TIME_US // 1000
    assert (m.roll, m.pitch, m.yaw) == pytest.approx((0.1, -0.2, math.pi / 2 - 0.3), abs=1e-6)
    assert (m.rollspeed, m.pitchspeed, m.yawspeed) == pytest.approx((0.01, -0.02, -0.03), abs=1e-6)


def test_global_position_int_units_and_frames(bridge):
    m = _sent(bridge, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT)
    lat, lon, _ = LocalTangentPlane(HOME).geodetic_from_enu(10.0, 20.0, 0.0)
    assert m.lat == pytest.approx(lat * 1e7, abs=1) and m.lon == pytest.approx(lon * 1e7, abs=1)
    assert m.alt == pytest.approx((HOME.alt_m + 30.0) * 1000, abs=1)   # AMSL, mm
    assert m.relative_alt == pytest.approx(25_000, abs=1)              # above home (5 m up), mm
    assert (m.vx, m.vy, m.vz) == (-200, 150, -50)                       # north, east, down: cm/s
    assert m.hdg == pytest.approx(round(math.degrees(math.pi / 2 - 0.3) * 100), abs=1)   # cdeg from north


def test_sys_status_battery_and_sensor_health(bridge):
    v = bridge.vehicle
    v.snap = hand_made_snapshot(gps_fix=False, sensors=SensorReport(baro_enabled=False), fence_enabled=True,
                                failsafes=("battery_low",))
    m = _sent(bridge, mav.MAVLINK_MSG_ID_SYS_STATUS)
    assert (m.voltage_battery, m.current_battery, m.battery_remaining) == (11100, 1234, 73)
    for bit in (mav.MAV_SYS_STATUS_SENSOR_GPS, mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE,
                mav.MAV_SYS_STATUS_SENSOR_BATTERY):
        assert m.onboard_control_sensors_present & bit
        assert not m.onboard_control_sensors_health & bit
    assert m.onboard_control_sensors_health & mav.MAV_SYS_STATUS_SENSOR_3D_GYRO
    assert m.onboard_control_sensors_present & mav.MAV_SYS_STATUS_GEOFENCE
    assert m.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK
    v.snap = hand_made_snapshot()
    m = _sent(bridge, mav.MAVLINK_MSG_ID_SYS_STATUS)
    assert m.onboard_control_sensors_health & mav.MAV_SYS_STATUS_SENSOR_GPS
    assert m.onboard_control_sensors_health & mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    assert not m.onboard_control_sensors_present & mav.MAV_SYS_STATUS_GEOFENCE


def test_battery_status_as_arducopter(bridge):
    m = _sent(bridge, mav.MAVLINK_MSG_ID_BATTERY_STATUS)
    assert m.voltages[0] == 11100 and all(v == 0xFFFF for v in m.voltages[1:])   # the pack in cell 0, mV
    assert (m.current_battery, m.current_consumed, m.battery_remaining) == (1234, 987, 73)


def test_heartbeat_mode_armed_and_state(bridge):
    m = _sent(bridge, mav.MAVLINK_MSG_ID_HEARTBEAT)
    assert (m.type, m.autopilot) == (mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_ARDUPILOTMEGA)
    assert m.custom_mode == 4                                  # ArduCopter GUIDED (ArduCopter/mode.h)
    assert m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED and m.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert m.system_status == mav.MAV_STATE_ACTIVE
    bridge.vehicle.snap = hand_made_snapshot(armed=False, landed=True, landed_state=LandedState.ON_GROUND,
                                             mode=Mode.LOITER)
    m = _sent(bridge, mav.MAVLINK_MSG_ID_HEARTBEAT)
    assert m.custom_mode == 5 and not m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    assert m.system_status == mav.MAV_STATE_STANDBY


def test_every_stream_encodes_the_hand_made_snapshot(bridge):
    """Every default stream builds and packs from the snapshot alone; HIL_STATE_QUATERNION (the truth) is
    refused without a true state rather than invented."""
    from mavlink_bridge import telemetry as tm

    for msg_id in tm.STREAMS:
        if msg_id == mav.MAVLINK_MSG_ID_HIL_STATE_QUATERNION:
            with pytest.raises(ValueError, match="no true state"):
                bridge.send_now(msg_id)
            continue
        _sent(bridge, msg_id).pack(mav.MAVLink(None, 1, 1))


# --- commands: routed to the vehicle's methods, answered with their result ------------------------------------
class Client:
    """pymavlink over real UDP to a bridge listening on 127.0.0.1, the bridge pumped while waiting."""

    def __init__(self, bridge: MavlinkBridge, port: int) -> None:
        self.bridge = bridge
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255,
                                               source_component=190)

    def command(self, command: int, *params: float, timeout: float = 10.0):
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(1, 1, command, 0, *p)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.bridge.pump()
            msg = self.conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.01)
            if msg is not None and msg.command == command:
                return msg
        raise AssertionError(f"no COMMAND_ACK for command {command} within {timeout} s")

    def close(self) -> None:
        self.conn.close()


@pytest.fixture
def client():
    b = MavlinkBridge(FakeVehicle(hand_made_snapshot()), [LinkSpec("udpin", "127.0.0.1", 0)])
    c = Client(b, b.links[0].local_address[1])
    yield c
    c.close()
    b.close()


def test_arm_goes_to_vehicle_arm_and_its_refusal_is_failed(client):
    v = client.bridge.vehicle
    assert client.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mav.MAV_RESULT_ACCEPTED
    assert v.commands("arm") == [(False,)]
    v.answer = CommandResult(Result.DENIED, "need 3D GPS fix")
    assert client.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196).result == mav.MAV_RESULT_FAILED
    assert v.commands("arm") == [(False,), (True,)]          # param2 21196: forced
    v.answer = ACCEPTED
    assert client.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == mav.MAV_RESULT_ACCEPTED
    assert v.commands("disarm") == [(False,)]


def test_takeoff_goes_to_vehicle_takeoff_with_param7(client):
    v = client.bridge.vehicle
    assert client.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 12.0).result == mav.MAV_RESULT_ACCEPTED
    assert v.commands("takeoff") == [(12.0,)]
    v.answer = CommandResult(Result.TEMPORARILY_REJECTED, "not armed")
    assert client.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0.0).result == mav.MAV_RESULT_FAILED
    assert v.commands("takeoff")[-1] == (2.5,)              # no altitude: the vehicle's default


def test_do_set_mode_goes_to_vehicle_set_mode(client):
    v = client.bridge.vehicle
    ack = client.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5)
    assert ack.result == mav.MAV_RESULT_ACCEPTED and v.commands("set_mode") == [(Mode.LOITER,)]
    v.answer = CommandResult(Result.DENIED, "mode LOITER requires position")
    ack = client.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6)
    assert ack.result == mav.MAV_RESULT_FAILED and v.commands("set_mode")[-1] == (Mode.RTL,)
    ack = client.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 7)   # CIRCLE: not flown
    assert ack.result == mav.MAV_RESULT_FAILED and len(v.commands("set_mode")) == 2


def test_an_unknown_command_is_unsupported_and_reaches_nothing(client):
    ack = client.command(31999)
    assert ack.result == mav.MAV_RESULT_UNSUPPORTED
    assert not [n for n, _ in client.bridge.vehicle.calls if n not in ("set_gcs_link_watched", "gcs_heartbeat")]
