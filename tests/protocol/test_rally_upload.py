"""Rally points uploaded with pymavlink over real UDP reach RTL (ArduCopter's: libraries/AP_Rally/AP_Rally.cpp,
ArduCopter/mode_rtl.cpp): a ground-station script uploads MAV_MISSION_TYPE_RALLY items
(MAV_CMD_NAV_RALLY_POINT), takes off, flies 40 m east, switches to RTL, and the vehicle lands at the nearest
rally point instead of home. Judged on the true position (HIL_STATE_QUATERNION, the simulator's state, asked
for with SET_MESSAGE_INTERVAL). An upload with a point out of reach is refused (MAV_MISSION_DENIED) and the
points before it stay in force.
"""

from __future__ import annotations

import math
import time

import pytest

pytestmark = [pytest.mark.protocol, pytest.mark.timeout(240)]

SPEEDUP = 10
HOME = (-35.363261, 149.165230, 584.0)    # vfc run's default home
M_PER_DEG_LAT = 111_320.0
LAND_TOL = 2.0     # m, true touchdown from the rally point (estimator and GPS error; measured 0.4 m)
PARAMS = {"RTL_LOIT_TIME": 1000, "LAND_ALT_LOW": 300}


def _latlon(east: float, north: float) -> tuple[float, float]:
    return (HOME[0] + north / M_PER_DEG_LAT,
            HOME[1] + east / (M_PER_DEG_LAT * math.cos(math.radians(HOME[0]))))


def _east_north(lat: float, lon: float) -> tuple[float, float]:
    return ((lon - HOME[1]) * M_PER_DEG_LAT * math.cos(math.radians(HOME[0])), (lat - HOME[0]) * M_PER_DEG_LAT)


def _upload_rally(c, sysid: int, points: list[tuple[float, float, float]]) -> int:
    """MISSION_COUNT of type RALLY, answer every MISSION_REQUEST_INT; the MISSION_ACK type."""
    mav = c.mavlink
    t0 = time.monotonic()
    c.send(lambda m: m.mission_count_send(sysid, 1, len(points), mav.MAV_MISSION_TYPE_RALLY))
    answered: set[int] = set()
    deadline = t0 + 20
    while time.monotonic() < deadline:
        acks = [a for a in c.messages("MISSION_ACK", sysid, t0) if a.mission_type == mav.MAV_MISSION_TYPE_RALLY]
        if acks:
            return acks[-1].type
        for req in c.messages("MISSION_REQUEST_INT", sysid, t0):
            if req.seq in answered or req.mission_type != mav.MAV_MISSION_TYPE_RALLY:
                continue
            answered.add(req.seq)
            lat, lon, alt = points[req.seq]
            c.send(lambda m, s=req.seq, lat=lat, lon=lon, alt=alt: m.mission_item_int_send(
                sysid, 1, s, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_NAV_RALLY_POINT, 0, 1,
                0.0, 0.0, 0.0, 0.0, round(lat * 1e7), round(lon * 1e7), alt, mav.MAV_MISSION_TYPE_RALLY))
        time.sleep(0.01)
    pytest.fail("rally upload got no MISSION_ACK")


def test_rtl_lands_at_the_nearest_uploaded_rally_point(launch_vehicle, mavlink_client, protocol_kit):
    """Rally points 14 m and 54 m from where RTL starts (home 40 m): touchdown within 2 m of the nearest
    (true position), disarmed; a later upload with a point 111 km away is DENIED and changes nothing."""
    kit = protocol_kit
    v = launch_vehicle.start(speedup=SPEEDUP, params=PARAMS)
    c = mavlink_client(v.port)
    kit.wait_until(lambda: c.last("HEARTBEAT", v.sysid), 10, "a HEARTBEAT", v.describe)
    c.conn.target_system, c.conn.target_component = v.sysid, 1
    mav = c.mavlink
    near, far = (*_latlon(30.0, 10.0), 12.0), (*_latlon(40.0, -54.0), 12.0)
    assert _upload_rally(c, v.sysid, [far, near]) == mav.MAV_MISSION_ACCEPTED
    assert _upload_rally(c, v.sysid, [near, (HOME[0] + 1.0, HOME[1], 12.0)]) == mav.MAV_MISSION_DENIED

    ack = c.command_long(v.sysid, mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, 100_000)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    kit.wait_until(lambda: (s := c.last("SYS_STATUS", v.sysid)) is not None
                   and s.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK,
                   30, "the pre-arm check to pass (SYS_STATUS)", v.describe)
    c.send(lambda m: c.conn.set_mode("GUIDED"))
    kit.wait_until(lambda: (hb := c.last("HEARTBEAT", v.sysid)) is not None and hb.custom_mode == 4, 5, "GUIDED",
                   v.describe)
    ack = c.command_long(v.sysid, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    ack = c.command_long(v.sysid, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    kit.wait_until(lambda: c.relative_alt(v.sysid) > 9.5, 60, "10 m", v.describe)
    lat, lon = _latlon(40.0, 0.0)
    mask = 0b0000_1111_1111_1000   # position only
    c.send(lambda m: m.set_position_target_global_int_send(0, v.sysid, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                                           mask, round(lat * 1e7), round(lon * 1e7), 10.0,
                                                           0, 0, 0, 0, 0, 0, 0, 0))

    def truth() -> tuple[float, float] | None:
        s = c.last("HIL_STATE_QUATERNION", v.sysid)
        return None if s is None else _east_north(s.lat * 1e-7, s.lon * 1e-7)

    kit.wait_until(lambda: (p := truth()) is not None and math.hypot(p[0] - 40.0, p[1]) < 1.0, 60,
                   "40 m east (truth)", v.describe)
    c.send(lambda m: c.conn.set_mode("RTL"))
    kit.wait_until(lambda: c.armed(v.sysid) is False, 120, "disarm after RTL", v.describe)
    t_end = time.monotonic()
    kit.wait_until(lambda: c.messages("HIL_STATE_QUATERNION", v.sysid, t_end), 5, "the truth after the disarm")
    east, north = truth()
    assert math.hypot(east - 30.0, north - 10.0) < LAND_TOL, f"landed at ({east:.1f}, {north:.1f}) m"
