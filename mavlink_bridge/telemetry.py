"""What the vehicle sends: one builder per telemetry message, and the stream table that says how often.

Builders read the vehicle's snapshot (``vfc.snapshot.VehicleSnapshot``: the estimate, setpoints, the
sensors' latest samples for the raw sensor messages, the true state for HIL_STATE_QUATERNION) and the
vehicle's geodesy, and convert frames and units through ``mavlink_bridge.convert`` only. Rates are in simulated
time, as ArduPilot SITL's are (time_boot_ms counts simulated time); every rate can be changed by
SET_MESSAGE_INTERVAL or REQUEST_DATA_STREAM.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mav

from mavlink_bridge import convert as cv
from mavlink_bridge.dialect import Dialect
from mavlink_bridge.flavour import Flavour
from vfc.snapshot import VehicleSnapshot
from vfc.types import LandedState
from vfc.vehicle import Vehicle

UINT16_MAX = 65535
INT16_MAX = 32767

LANDED = {
    LandedState.UNDEFINED: mav.MAV_LANDED_STATE_UNDEFINED, LandedState.ON_GROUND: mav.MAV_LANDED_STATE_ON_GROUND,
    LandedState.IN_AIR: mav.MAV_LANDED_STATE_IN_AIR, LandedState.TAKEOFF: mav.MAV_LANDED_STATE_TAKEOFF,
    LandedState.LANDING: mav.MAV_LANDED_STATE_LANDING,
}

# Sensors the vehicle has and controls it runs (SYS_STATUS bits).
SENSORS_PRESENT = (mav.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                   | mav.MAV_SYS_STATUS_SENSOR_3D_MAG | mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                   | mav.MAV_SYS_STATUS_SENSOR_GPS | mav.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
                   | mav.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION | mav.MAV_SYS_STATUS_SENSOR_YAW_POSITION
                   | mav.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
                   | mav.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
                   | mav.MAV_SYS_STATUS_SENSOR_BATTERY | mav.MAV_SYS_STATUS_AHRS
                   | mav.MAV_SYS_STATUS_PREARM_CHECK)


@dataclass
class Context:
    """What one round of builders reads: the vehicle's snapshot, the vehicle (for its geodesy) and the dialect
    with its behaviours (how modes and mission progress are reported)."""

    status: VehicleSnapshot
    vehicle: Vehicle
    dialect: Dialect
    time_boot_ms: int
    mission_seq_offset: int
    flavour: Flavour
    _here: tuple[float, float, float] | None = None

    @property
    def here(self) -> tuple[float, float, float]:
        """Latitude, longitude [deg] and altitude AMSL [m] of the estimated position (worked out once a round:
        GLOBAL_POSITION_INT and VFR_HUD both read it)."""
        if self._here is None:
            self._here = self.vehicle.global_from_local(self.status.position)
        return self._here


def _sys_status(c: Context) -> mav.MAVLink_message:
    s = c.status
    health = SENSORS_PRESENT
    if not s.gps_fix:
        health &= ~mav.MAV_SYS_STATUS_SENSOR_GPS
    if not s.sensors.baro_enabled:
        health &= ~mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    if not s.prearm_ok:
        health &= ~mav.MAV_SYS_STATUS_PREARM_CHECK
    if not s.attitude_ok:   # as ArduPilot: AHRS unhealthy while the attitude estimate is not
        health &= ~mav.MAV_SYS_STATUS_AHRS
    if s.crashed:
        health &= ~mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    present = SENSORS_PRESENT
    enabled = SENSORS_PRESENT
    if s.fence_enabled:
        present |= mav.MAV_SYS_STATUS_GEOFENCE
        enabled |= mav.MAV_SYS_STATUS_GEOFENCE
    if "fence" not in s.failsafes:   # ArduPilot: healthy unless breached, even with no fence
        health |= mav.MAV_SYS_STATUS_GEOFENCE
    if "battery_low" in s.failsafes or "battery_critical" in s.failsafes:
        health &= ~mav.MAV_SYS_STATUS_SENSOR_BATTERY
    return mav.MAVLink_sys_status_message(
        present, enabled, health, 0, cv.clamp_int(int(s.battery_voltage * 1000), 0, UINT16_MAX - 1),
        cv.clamp_int(int(s.battery_current * 100), -1, INT16_MAX), round(s.battery_remaining * 100),
        0, 0, 0, 0, 0, 0)


def _heartbeat(c: Context) -> mav.MAVLink_message:
    s, d, f = c.status, c.dialect, c.flavour
    return mav.MAVLink_heartbeat_message(d.vehicle_type, d.autopilot, f.base_mode(s), f.custom_mode(s),
                                         f.system_status(s), 3)


def _system_time(c: Context) -> mav.MAVLink_message:
    return mav.MAVLink_system_time_message(int(time.time() * 1e6), c.time_boot_ms)


def _attitude(c: Context) -> mav.MAVLink_message:
    s = c.status
    r, p, y = cv.euler_ned_from_enu(s.euler)
    pr, qr, rr = cv.frd_from_flu(s.rates)
    return mav.MAVLink_attitude_message(c.time_boot_ms, r, p, y, pr, qr, rr)


def _attitude_quaternion(c: Context) -> mav.MAVLink_message:
    s = c.status
    q = cv.quat_ned_from_euler_enu(s.euler)
    pr, qr, rr = cv.frd_from_flu(s.rates)
    return mav.MAVLink_attitude_quaternion_message(c.time_boot_ms, q[0], q[1], q[2], q[3], pr, qr, rr,
                                                   [0.0, 0.0, 0.0, 0.0])


def _global(c: Context) -> tuple[int, int, int]:
    lat, lon, alt = c.here
    return cv.e7(lat), cv.e7(lon), cv.mm(alt)


def _global_position_int(c: Context) -> mav.MAVLink_message:
    s = c.status
    lat, lon, alt = _global(c)
    rel = cv.mm(s.position[2] - s.home_local[2])
    vn, ve, vd = cv.ned_from_enu(s.velocity)
    return mav.MAVLink_global_position_int_message(
        c.time_boot_ms, lat, lon, alt, rel, cv.clamp_int(cv.cm(vn), -INT16_MAX, INT16_MAX),
        cv.clamp_int(cv.cm(ve), -INT16_MAX, INT16_MAX), cv.clamp_int(cv.cm(vd), -INT16_MAX, INT16_MAX),
        cv.cdeg_heading(s.euler[2]))


def _local_position_ned(c: Context) -> mav.MAVLink_message:
    s = c.status
    n, e, d = cv.ned_from_enu(s.position)
    vn, ve, vd = cv.ned_from_enu(s.velocity)
    return mav.MAVLink_local_position_ned_message(c.time_boot_ms, n, e, d, vn, ve, vd)


def _gps_raw_int(c: Context) -> mav.MAVLink_message:
    sample = c.status.sensors.gps
    t_us = c.time_boot_ms * 1000
    if sample is None or not math.isfinite(sample.lat_deg):
        fix = int(sample.fix_type) if sample is not None else mav.GPS_FIX_TYPE_NO_GPS
        return mav.MAVLink_gps_raw_int_message(t_us, fix, 0, 0, 0, UINT16_MAX, UINT16_MAX, UINT16_MAX,
                                               UINT16_MAX, 0)
    eph = cv.clamp_int(int(sample.eph * 100), 0, UINT16_MAX - 1)
    epv = cv.clamp_int(int(sample.epv * 100), 0, UINT16_MAX - 1)
    cog = round(math.degrees(sample.course) * 100) % 36000
    return mav.MAVLink_gps_raw_int_message(
        t_us, int(sample.fix_type), cv.e7(sample.lat_deg), cv.e7(sample.lon_deg), cv.mm(sample.alt_m), eph, epv,
        cv.clamp_int(cv.cm(sample.ground_speed), 0, UINT16_MAX - 1), cog, sample.satellites,
        cv.mm(sample.alt_m), cv.mm(sample.eph), cv.mm(sample.epv), 0, 0, 0)


def _vfr_hud(c: Context) -> mav.MAVLink_message:
    s = c.status
    gs = math.hypot(s.velocity[0], s.velocity[1])
    alt = c.here[2]
    throttle = round(100 * s.target_thrust / s.figures.max_thrust) if s.armed else 0
    return mav.MAVLink_vfr_hud_message(gs, gs, round(cv.compass_deg(s.euler[2])) % 360, throttle, alt,
                                       s.velocity[2])


def _battery_status(c: Context) -> mav.MAVLink_message:
    s = c.status
    volts, function, kind = c.flavour.battery_cells(s.battery_voltage, s.battery_cells)
    return mav.MAVLink_battery_status_message(
        0, function, kind, INT16_MAX, volts,
        cv.clamp_int(int(s.battery_current * 100), -1, INT16_MAX), int(s.battery_consumed_mah), -1,
        round(s.battery_remaining * 100), 0, mav.MAV_BATTERY_CHARGE_STATE_OK, [0, 0, 0, 0], 0, 0)


def _home_position(c: Context) -> mav.MAVLink_message:
    s = c.status
    lat, lon, alt = s.home
    n, e, d = cv.ned_from_enu(s.home_local)
    return mav.MAVLink_home_position_message(cv.e7(lat), cv.e7(lon), cv.mm(alt), n, e, d, [1.0, 0.0, 0.0, 0.0],
                                             0.0, 0.0, 0.0, c.time_boot_ms * 1000)


def _extended_sys_state(c: Context) -> mav.MAVLink_message:
    return mav.MAVLink_extended_sys_state_message(mav.MAV_VTOL_STATE_UNDEFINED, LANDED[c.status.landed_state])


def _servo_output_raw(c: Context) -> mav.MAVLink_message:
    s = c.status
    wmax = s.figures.max_rotor_speed
    pwm = [int(1000 + 1000 * min(1.0, w / wmax)) if s.armed else 1000 for w in s.rotor_commands]
    p1, p2, p3, p4 = pwm
    return mav.MAVLink_servo_output_raw_message(c.time_boot_ms * 1000, 0, p1, p2, p3, p4, 0, 0, 0, 0)


def _rc_channels(c: Context) -> mav.MAVLink_message:
    sticks = c.status.pilot
    if sticks is None:
        chans = [0] * 18
        count = 0
    else:
        chans = [int(1500 + 500 * sticks.roll), int(1500 - 500 * sticks.pitch), int(1000 + 1000 * sticks.throttle),
                 int(1500 + 500 * sticks.yaw)] + [0] * 14
        count = 4
    return mav.MAVLink_rc_channels_message(c.time_boot_ms, count, *chans, 255)  # type: ignore[call-arg]  # 18 channels unpacked


def _nav_controller_output(c: Context) -> mav.MAVLink_message:
    s = c.status
    r, p, y = cv.euler_ned_from_enu(s.target_euler)
    tx, ty, tz = s.target_position
    bearing = round(math.degrees(math.atan2(tx - s.position[0], ty - s.position[1]))) % 360
    return mav.MAVLink_nav_controller_output_message(
        math.degrees(r), math.degrees(p), round(math.degrees(y)) % 360, bearing,
        cv.clamp_int(int(s.wp_distance), 0, UINT16_MAX), tz - s.position[2], 0.0, s.xtrack_error)


_TARGET_MASK = (mav.POSITION_TARGET_TYPEMASK_AX_IGNORE | mav.POSITION_TARGET_TYPEMASK_AY_IGNORE
                | mav.POSITION_TARGET_TYPEMASK_AZ_IGNORE | mav.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)


def _position_target_local_ned(c: Context) -> mav.MAVLink_message:
    s = c.status
    n, e, d = cv.ned_from_enu(s.target_position)
    vn, ve, vd = cv.ned_from_enu(s.target_velocity)
    return mav.MAVLink_position_target_local_ned_message(c.time_boot_ms, mav.MAV_FRAME_LOCAL_NED, _TARGET_MASK,
                                                         n, e, d, vn, ve, vd, 0, 0, 0,
                                                         cv.yaw_ned_from_enu(s.target_euler[2]), 0)


def _position_target_global_int(c: Context) -> mav.MAVLink_message:
    s = c.status
    lat, lon, _ = c.vehicle.global_from_local(s.target_position)
    vn, ve, vd = cv.ned_from_enu(s.target_velocity)
    return mav.MAVLink_position_target_global_int_message(
        c.time_boot_ms, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, _TARGET_MASK, cv.e7(lat), cv.e7(lon),
        s.target_position[2] - s.home_local[2], vn, ve, vd, 0, 0, 0, cv.yaw_ned_from_enu(s.target_euler[2]), 0)


def _mission_current(c: Context) -> mav.MAVLink_message:
    return mav.MAVLink_mission_current_message(*c.flavour.mission_current(c.status))


def _raw_imu(c: Context) -> mav.MAVLink_message:
    imu, mag_sample = c.status.sensors.imu, c.status.sensors.mag
    t_us = c.time_boot_ms * 1000
    if imu is None:
        return mav.MAVLink_raw_imu_message(t_us, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    ax, ay, az = cv.frd_from_flu(imu.accel)
    gx, gy, gz = cv.frd_from_flu(imu.gyro)
    mag = mag_sample.field_gauss if mag_sample is not None else (0.0, 0.0, 0.0)
    mx, my, mz = cv.frd_from_flu(mag)

    def i16(v: float) -> int:
        return cv.clamp_int(round(v), -32768, 32767)

    # RAW_IMU carries milli-g of specific force (about -1000 on z at rest, FRD), milli-rad/s and milli-gauss.
    return mav.MAVLink_raw_imu_message(t_us, i16(cv.milli_g(ax)), i16(cv.milli_g(ay)), i16(cv.milli_g(az)),
                                       i16(gx * 1000), i16(gy * 1000), i16(gz * 1000), i16(mx * 1000),
                                       i16(my * 1000), i16(mz * 1000), 0, 0)


def _scaled_pressure(c: Context) -> mav.MAVLink_message:
    sensors = c.status.sensors
    baro = sensors.baro if sensors.baro_enabled else None
    if baro is None:
        return mav.MAVLink_scaled_pressure_message(c.time_boot_ms, 0.0, 0.0, 0, 0)
    return mav.MAVLink_scaled_pressure_message(c.time_boot_ms, baro.pressure / 100.0, 0.0,
                                               round((baro.temperature - 273.15) * 100), 0)


def _hil_state_quaternion(c: Context) -> mav.MAVLink_message:
    """The simulator's true state (not the estimate): what MAVSDK's ``telemetry.ground_truth()`` reads.

    Sent only on request (SET_MESSAGE_INTERVAL / REQUEST_MESSAGE), so a client can hold the telemetry it is
    given against the truth of the flight.
    """
    q = c.status.truth
    if q is None:
        raise ValueError("no true state: this vehicle's harness gives none")
    lat, lon, alt = c.vehicle.global_from_local(q.position)
    w, x, y, z = cv.quat_ned_from_euler_enu(q.euler)
    p, qr, r = cv.frd_from_flu(q.body_rates)
    vn, ve, vd = cv.ned_from_enu(q.velocity)
    ax, ay, az = cv.frd_from_flu(q.specific_force)
    speed = cv.clamp_int(cv.cm(math.sqrt(vn * vn + ve * ve + vd * vd)), 0, UINT16_MAX)

    def cms(v: float) -> int:
        return cv.clamp_int(cv.cm(v), -INT16_MAX, INT16_MAX)

    def milli_g(v: float) -> int:
        return cv.clamp_int(round(cv.milli_g(v)), -INT16_MAX, INT16_MAX)

    return mav.MAVLink_hil_state_quaternion_message(
        c.time_boot_ms * 1000, [w, x, y, z], p, qr, r, cv.e7(lat), cv.e7(lon), cv.mm(alt), cms(vn), cms(ve),
        cms(vd), speed, speed, milli_g(ax), milli_g(ay), milli_g(az))


Builder = Callable[[Context], mav.MAVLink_message]

# message id -> (builder, default rate in Hz of simulated time; 0 = only on request). The defaults are what
# a ground station needs to show the vehicle (ArduPilot's usual 1-4 Hz); clients raise what they need.
STREAMS: dict[int, tuple[Builder, float]] = {
    mav.MAVLINK_MSG_ID_HEARTBEAT: (_heartbeat, 1.0),
    mav.MAVLINK_MSG_ID_SYS_STATUS: (_sys_status, 2.0),
    mav.MAVLINK_MSG_ID_SYSTEM_TIME: (_system_time, 1.0),
    mav.MAVLINK_MSG_ID_ATTITUDE: (_attitude, 4.0),
    mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: (_attitude_quaternion, 4.0),
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: (_global_position_int, 4.0),
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: (_local_position_ned, 4.0),
    mav.MAVLINK_MSG_ID_GPS_RAW_INT: (_gps_raw_int, 2.0),
    mav.MAVLINK_MSG_ID_VFR_HUD: (_vfr_hud, 2.0),
    mav.MAVLINK_MSG_ID_BATTERY_STATUS: (_battery_status, 1.0),
    mav.MAVLINK_MSG_ID_HOME_POSITION: (_home_position, 0.5),
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: (_extended_sys_state, 1.0),
    mav.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: (_servo_output_raw, 1.0),
    mav.MAVLINK_MSG_ID_RC_CHANNELS: (_rc_channels, 1.0),
    mav.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT: (_nav_controller_output, 1.0),
    mav.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: (_position_target_local_ned, 1.0),
    mav.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT: (_position_target_global_int, 1.0),
    mav.MAVLINK_MSG_ID_MISSION_CURRENT: (_mission_current, 1.0),
    mav.MAVLINK_MSG_ID_RAW_IMU: (_raw_imu, 1.0),
    mav.MAVLINK_MSG_ID_SCALED_PRESSURE: (_scaled_pressure, 1.0),
    mav.MAVLINK_MSG_ID_HIL_STATE_QUATERNION: (_hil_state_quaternion, 0.0),
}

# REQUEST_DATA_STREAM groups (ArduPilot's GCS_MAVLink stream lists, restricted to what is sent here).
DATA_STREAMS: dict[int, tuple[int, ...]] = {
    mav.MAV_DATA_STREAM_RAW_SENSORS: (mav.MAVLINK_MSG_ID_RAW_IMU, mav.MAVLINK_MSG_ID_SCALED_PRESSURE),
    mav.MAV_DATA_STREAM_EXTENDED_STATUS: (mav.MAVLINK_MSG_ID_SYS_STATUS, mav.MAVLINK_MSG_ID_MISSION_CURRENT,
                                          mav.MAVLINK_MSG_ID_GPS_RAW_INT, mav.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT,
                                          mav.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT),
    mav.MAV_DATA_STREAM_RC_CHANNELS: (mav.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, mav.MAVLINK_MSG_ID_RC_CHANNELS),
    mav.MAV_DATA_STREAM_POSITION: (mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED),
    mav.MAV_DATA_STREAM_EXTRA1: (mav.MAVLINK_MSG_ID_ATTITUDE,),
    mav.MAV_DATA_STREAM_EXTRA2: (mav.MAVLINK_MSG_ID_VFR_HUD,),
    mav.MAV_DATA_STREAM_EXTRA3: (mav.MAVLINK_MSG_ID_BATTERY_STATUS, mav.MAVLINK_MSG_ID_SYSTEM_TIME,
                                 mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, mav.MAVLINK_MSG_ID_HOME_POSITION),
}
_ALL_STREAM_MSGS = tuple(sorted({m for msgs in DATA_STREAMS.values() for m in msgs}))
DATA_STREAMS[mav.MAV_DATA_STREAM_ALL] = _ALL_STREAM_MSGS


class StreamTable:
    """Per-message send intervals in simulated time and when each is next due (integer microseconds)."""

    def __init__(self) -> None:
        self.interval_us: dict[int, int] = {}
        self.next_us: dict[int, int] = {}
        self.earliest_us = 0   # no stream is due before it (the bridge skips ``due`` until then: every tick)
        self.on_change: Callable[[], None] = lambda: None   # called when a rate is set (the bridge's rounds)
        for msg_id, (_, rate) in STREAMS.items():
            self.set_rate(msg_id, rate, now_us=0)

    def default_interval_us(self, msg_id: int) -> int:
        """The default interval of a stream (0 = not streamed by default)."""
        rate = STREAMS[msg_id][1]
        return round(1e6 / rate) if rate > 0 else 0

    def set_rate(self, msg_id: int, rate_hz: float, now_us: int) -> None:
        """Stream ``msg_id`` at ``rate_hz`` (0 stops it)."""
        if rate_hz <= 0:
            self.interval_us.pop(msg_id, None)
            self.next_us.pop(msg_id, None)
            return
        iv = max(1, round(1e6 / rate_hz))
        self.interval_us[msg_id] = iv
        self.next_us[msg_id] = now_us
        self.earliest_us = min(self.earliest_us, now_us)
        self.on_change()

    def set_interval(self, msg_id: int, interval_us: int, now_us: int) -> None:
        """SET_MESSAGE_INTERVAL semantics: -1 disables, 0 restores the default, >0 sets the interval."""
        if interval_us == 0:
            iv = self.default_interval_us(msg_id)
            self.set_rate(msg_id, 1e6 / iv if iv else 0.0, now_us)
        elif interval_us < 0:
            self.set_rate(msg_id, 0.0, now_us)
        else:
            self.interval_us[msg_id] = interval_us
            self.next_us[msg_id] = now_us
            self.earliest_us = min(self.earliest_us, now_us)
            self.on_change()

    def due(self, now_us: int) -> list[int]:
        """Message ids due at ``now_us``; each is rescheduled one interval later (no catch-up bursts)."""
        if now_us < self.earliest_us:
            return []
        out = []
        for msg_id, nxt in self.next_us.items():
            if now_us >= nxt:
                out.append(msg_id)
                iv = self.interval_us[msg_id]
                self.next_us[msg_id] = nxt + iv if now_us - nxt < iv else now_us + iv
        self.earliest_us = min(self.next_us.values(), default=1 << 62)
        return out
