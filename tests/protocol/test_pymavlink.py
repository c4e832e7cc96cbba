"""pymavlink against ``vfc run`` over real UDP on 127.0.0.1, as a ground-station script drives ArduCopter.

GIVEN a vehicle (a real ``vfc run`` process) and a pymavlink client listening where it sends,
WHEN the client flies it (mode by name, arm, takeoff, goto, mission upload and download, AUTO, RTL),
THEN every answer is the one an ArduCopter gives, and the flight does what was asked (stated tolerances).
"""

from __future__ import annotations

import math
import time

import pytest

pytestmark = [pytest.mark.protocol, pytest.mark.timeout(240)]

SPEEDUP = 10
HOME = (-35.363261, 149.165230, 584.0)


def _mav(client):
    return client.mavlink


def _mode(client, sysid: int) -> str | None:
    from pymavlink import mavutil

    hb = client.last("HEARTBEAT", sysid)
    return None if hb is None else mavutil.mode_string_v10(hb)


def _connect(launch, mavlink_client, protocol_kit, **kw):
    v = launch.start(speedup=kw.pop("speedup", SPEEDUP), **kw)
    c = mavlink_client(v.port)
    protocol_kit.wait_until(lambda: c.last("HEARTBEAT", v.sysid), 10, "a HEARTBEAT", v.describe)
    c.conn.target_system, c.conn.target_component = v.sysid, 1
    return v, c


def _wait_armable(c, v, kit) -> None:
    mav = _mav(c)
    kit.wait_until(lambda: (s := c.last("SYS_STATUS", v.sysid)) is not None
                   and s.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK,
                   30, "the pre-arm check to pass (SYS_STATUS)", v.describe)


def _upload(c, v, kit, items: list) -> int:
    """MISSION_COUNT, answer every MISSION_REQUEST_INT; return the MISSION_ACK type."""
    mav = _mav(c)
    t0 = time.monotonic()
    c.send(lambda m: m.mission_count_send(v.sysid, 1, len(items), mav.MAV_MISSION_TYPE_MISSION))
    answered: set[tuple[int, float]] = set()
    deadline = t0 + 20
    while time.monotonic() < deadline:
        acks = [a for a in c.messages("MISSION_ACK", v.sysid, t0)]
        if acks:
            return acks[-1].type
        for req in c.messages("MISSION_REQUEST_INT", v.sysid, t0) + c.messages("MISSION_REQUEST", v.sysid, t0):
            key = (req.seq, id(req))
            if key in answered:
                continue
            answered.add(key)
            it = items[req.seq]
            c.send(lambda m, it=it: m.mission_item_int_send(v.sysid, 1, *it))
        time.sleep(0.01)
    pytest.fail("mission upload got no MISSION_ACK")


def _download(c, v, kit) -> list:
    mav = _mav(c)
    t0 = time.monotonic()
    c.send(lambda m: m.mission_request_list_send(v.sysid, 1, mav.MAV_MISSION_TYPE_MISSION))
    count = kit.wait_until(lambda: c.messages("MISSION_COUNT", v.sysid, t0), 5, "MISSION_COUNT")[-1].count
    got: dict[int, object] = {}
    for seq in range(count):
        ts = time.monotonic()
        c.send(lambda m, seq=seq: m.mission_request_int_send(v.sysid, 1, seq, mav.MAV_MISSION_TYPE_MISSION))
        item = kit.wait_until(lambda ts=ts, seq=seq: [i for i in c.messages("MISSION_ITEM_INT", v.sysid, ts)
                                                       if i.seq == seq], 5, f"item {seq}")[-1]
        got[seq] = item
    c.send(lambda m: m.mission_ack_send(v.sysid, 1, mav.MAV_MISSION_ACCEPTED, mav.MAV_MISSION_TYPE_MISSION))
    return [got[s] for s in range(count)]


def _square(mav, size_deg: float = 0.00027, alt: float = 10.0) -> list[tuple]:
    """Home, takeoff, four corners of a ~30 m square, back over home (MISSION_ITEM_INT field tuples)."""
    lat, lon = HOME[0], HOME[1]
    rel = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT

    def wp(seq, la, lo):
        return (seq, rel, mav.MAV_CMD_NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0, math.nan, round(la * 1e7),
                round(lo * 1e7), alt, mav.MAV_MISSION_TYPE_MISSION)

    return [
        (0, mav.MAV_FRAME_GLOBAL_INT, mav.MAV_CMD_NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0, 0.0, round(lat * 1e7),
         round(lon * 1e7), HOME[2], mav.MAV_MISSION_TYPE_MISSION),
        (1, rel, mav.MAV_CMD_NAV_TAKEOFF, 0, 1, 0.0, 0.0, 0.0, math.nan, 0, 0, alt, mav.MAV_MISSION_TYPE_MISSION),
        wp(2, lat + size_deg, lon), wp(3, lat + size_deg, lon + size_deg), wp(4, lat, lon + size_deg), wp(5, lat, lon),
    ]


def test_fly_like_an_arducopter_script(launch_vehicle, mavlink_client, protocol_kit):
    """Must-show 1: wait_heartbeat, set_mode('GUIDED') by name, arm, takeoff to 10 m (within 1 m), goto by
    SET_POSITION_TARGET_GLOBAL_INT (within 2 m), mission upload with MISSION_ITEM_INT, download identical,
    AUTO with every MISSION_ITEM_REACHED, RTL, landed (EXTENDED_SYS_STATE) and disarmed."""
    kit = protocol_kit
    v, c = _connect(launch_vehicle, mavlink_client, kit)
    mav = _mav(c)
    assert _mode(c, v.sysid) == "STABILIZE"
    _wait_armable(c, v, kit)

    c.send(lambda m: c.conn.set_mode("GUIDED"))
    kit.wait_until(lambda: _mode(c, v.sysid) == "GUIDED", 5, "GUIDED in HEARTBEAT", v.describe)
    ack = c.command_long(v.sysid, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    ack = c.command_long(v.sysid, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    kit.wait_until(lambda: c.relative_alt(v.sysid) > 9.5, 60, "10 m", v.describe)
    time.sleep(3.0 / SPEEDUP * 3)
    assert abs(c.relative_alt(v.sysid) - 10.0) < 1.0

    # Goto 20 m north, 15 m up, by SET_POSITION_TARGET_GLOBAL_INT (position only).
    target_lat = HOME[0] + 20.0 / 111_000.0
    mask = 0b0000_1111_1111_1000   # ignore velocity, acceleration, yaw, yaw rate
    c.send(lambda m: m.set_position_target_global_int_send(0, v.sysid, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                                           mask, round(target_lat * 1e7), round(HOME[1] * 1e7),
                                                           15.0, 0, 0, 0, 0, 0, 0, 0, 0))

    def at_target():
        p = c.last("GLOBAL_POSITION_INT", v.sysid)
        if p is None:
            return False
        north = (p.lat * 1e-7 - target_lat) * 111_000.0
        east = (p.lon * 1e-7 - HOME[1]) * 111_000.0 * math.cos(math.radians(HOME[0]))
        return math.hypot(north, east) < 2.0 and abs(p.relative_alt / 1000.0 - 15.0) < 1.0
    kit.wait_until(at_target, 60, "the goto target within 2 m", v.describe)

    items = _square(mav)
    assert _upload(c, v, kit, items) == mav.MAV_MISSION_ACCEPTED
    back = _download(c, v, kit)
    assert len(back) == len(items)
    for sent, got in zip(items[1:], back[1:]):   # item 0 is the vehicle's home, as ArduPilot sends it
        fields = (got.seq, got.frame, got.command, got.autocontinue, got.param1, got.param2, got.param3,
                  got.param4, got.x, got.y, got.z)
        want = (sent[0], sent[1], sent[2], sent[4], *sent[5:9], sent[9], sent[10], sent[11])
        assert all((a == b) or (isinstance(a, float) and math.isnan(a) and math.isnan(b))
                   for a, b in zip(fields, want)), (fields, want)
    # Item 0 is home: where the vehicle armed, as its (GPS-based) estimate saw it: within 3 m of --home.
    assert back[0].command == mav.MAV_CMD_NAV_WAYPOINT and abs(back[0].x * 1e-7 - HOME[0]) * 111_000 < 3.0

    t_auto = time.monotonic()
    c.send(lambda m: c.conn.set_mode("AUTO"))
    kit.wait_until(lambda: {r.seq for r in c.messages("MISSION_ITEM_REACHED", v.sysid, t_auto)} >= {1, 2, 3, 4, 5},
                   120, "MISSION_ITEM_REACHED for items 1-5", v.describe)
    c.send(lambda m: c.conn.set_mode("RTL"))
    kit.wait_until(lambda: c.armed(v.sysid) is False, 120, "disarm after RTL", v.describe)
    ext = c.last("EXTENDED_SYS_STATE", v.sysid)
    kit.wait_until(lambda: (e := c.last("EXTENDED_SYS_STATE", v.sysid)) is not None
                   and e.landed_state == mav.MAV_LANDED_STATE_ON_GROUND, 10, "ON_GROUND", v.describe)
    assert ext is not None
    p = c.last("GLOBAL_POSITION_INT", v.sysid)
    assert abs(p.relative_alt) < 300   # on the ground at home (mm)


def test_parameters(launch_vehicle, mavlink_client, protocol_kit):
    """Must-show 4: the full download has the registry's count; a bad (infinite) set is refused with the old
    value echoed and a STATUSTEXT; a good set changes the flight: WPNAV_SPEED 2 -> 6 m/s changes the measured
    cruise ground speed (median of the faster half of a 60 m leg) to within 15% of the set speed."""
    kit = protocol_kit
    v, c = _connect(launch_vehicle, mavlink_client, kit, params={"VFC_EST_TRUTH": 1})
    mav = _mav(c)
    from vfc.sitl import parameter_specs

    t0 = time.monotonic()
    c.send(lambda m: m.param_request_list_send(v.sysid, 1))
    names = kit.wait_until(lambda: (n := {p.param_id for p in c.messages("PARAM_VALUE", v.sysid, t0)})
                           and len(n) == len(parameter_specs()) and n, 10, "every PARAM_VALUE")
    counts = {p.param_count for p in c.messages("PARAM_VALUE", v.sysid, t0)}
    assert counts == {len(parameter_specs())} and "WPNAV_SPEED" in names

    t1 = time.monotonic()
    c.send(lambda m: m.param_set_send(v.sysid, 1, b"WPNAV_SPEED", math.inf, mav.MAV_PARAM_TYPE_REAL32))
    echo = kit.wait_until(lambda: [p for p in c.messages("PARAM_VALUE", v.sysid, t1) if p.param_id == "WPNAV_SPEED"],
                          5, "the echoed WPNAV_SPEED")[-1]
    assert echo.param_value == 500.0   # not finite: refused (ArduPilot would store it; vfc is stricter)
    kit.wait_until(lambda: [s for s in c.messages("STATUSTEXT", v.sysid, t1) if "WPNAV_SPEED" in s.text],
                   5, "a STATUSTEXT saying why")

    def leg_speed(speed_cms: float, north_m: float) -> float:
        ts = time.monotonic()
        c.send(lambda m: m.param_set_send(v.sysid, 1, b"WPNAV_SPEED", speed_cms, mav.MAV_PARAM_TYPE_REAL32))
        kit.wait_until(lambda: [p for p in c.messages("PARAM_VALUE", v.sysid, ts)
                                if p.param_id == "WPNAV_SPEED" and p.param_value == speed_cms], 5, "set echo")
        lat = HOME[0] + north_m / 111_000.0
        tstart = time.monotonic()
        c.send(lambda m: m.set_position_target_global_int_send(
            0, v.sysid, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0b0000_1111_1111_1000, round(lat * 1e7),
            round(HOME[1] * 1e7), 10.0, 0, 0, 0, 0, 0, 0, 0, 0))
        time.sleep(8.0 / SPEEDUP * 3)
        speeds = sorted(math.hypot(p.vx, p.vy) / 100.0 for p in c.messages("GLOBAL_POSITION_INT", v.sysid, tstart))
        cruise = speeds[len(speeds) // 2:]           # the faster half: the cruise part of the leg
        return cruise[len(cruise) // 2]              # its median

    _wait_armable(c, v, kit)
    c.send(lambda m: c.conn.set_mode("GUIDED"))
    kit.wait_until(lambda: _mode(c, v.sysid) == "GUIDED", 5, "GUIDED")
    assert c.command_long(v.sysid, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mav.MAV_RESULT_ACCEPTED
    assert c.command_long(v.sysid, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10).result == mav.MAV_RESULT_ACCEPTED
    kit.wait_until(lambda: c.relative_alt(v.sysid) > 9.0, 60, "10 m")
    slow = leg_speed(200.0, 60.0)
    kit.wait_until(lambda: abs(c.relative_alt(v.sysid) - 10) < 1, 30, "level")
    fast = leg_speed(600.0, -60.0)
    assert slow == pytest.approx(2.0, rel=0.15)
    assert fast == pytest.approx(6.0, rel=0.15)


def test_message_interval_changes_the_rate(launch_vehicle, mavlink_client, protocol_kit):
    """Must-show 5: SET_MESSAGE_INTERVAL sets ATTITUDE to 20 Hz and GPS_RAW_INT off; the measured rate (on
    time_boot_ms, simulated time) is within 10%; GET_MESSAGE_INTERVAL reports it."""
    kit = protocol_kit
    v, c = _connect(launch_vehicle, mavlink_client, kit, speedup=2)
    mav = _mav(c)
    ack = c.command_long(v.sysid, mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, 50_000)
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    ack = c.command_long(v.sysid, mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_GPS_RAW_INT, -1)
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    t0 = time.monotonic()
    time.sleep(2.5)
    att = c.messages("ATTITUDE", v.sysid, t0 + 0.2)
    stamps = [m.time_boot_ms for m in att]
    rate = (len(stamps) - 1) / ((stamps[-1] - stamps[0]) / 1000.0)
    assert rate == pytest.approx(20.0, rel=0.10)
    assert not c.messages("GPS_RAW_INT", v.sysid, t0 + 0.5)
    t1 = time.monotonic()
    ack = c.command_long(v.sysid, mav.MAV_CMD_GET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE)
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    reply = kit.wait_until(lambda: c.messages("MESSAGE_INTERVAL", v.sysid, t1), 3, "MESSAGE_INTERVAL")[-1]
    assert (reply.message_id, reply.interval_us) == (mav.MAVLINK_MSG_ID_ATTITUDE, 50_000)
    ack = c.command_long(v.sysid, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 60_000, 100_000)   # no such stream
    assert ack.result == mav.MAV_RESULT_UNSUPPORTED


def test_every_command_gets_the_right_ack(launch_vehicle, mavlink_client, protocol_kit):
    """Must-show 6: each command of the issue, and an unknown one, answered by exactly one COMMAND_ACK
    with the result an ArduCopter gives in that state (ArduCopter/GCS_MAVLink_Copter.cpp: a refused mode
    change, takeoff, arm or disarm is FAILED, bad parameters DENIED; GCS_Common.cpp ``_set_mode_common``,
    ``handle_command_request_message``: an unknown message FAILED; arm/disarm with param1 not 0/1
    UNSUPPORTED)."""
    kit = protocol_kit
    v, c = _connect(launch_vehicle, mavlink_client, kit, speedup=5)
    mav = _mav(c)
    _wait_armable(c, v, kit)
    R = mav

    def ack(cmd, *p):
        a = c.command_long(v.sysid, cmd, *p)
        assert a is not None, f"no COMMAND_ACK for {cmd}"
        return a.result

    # On the ground, disarmed, in STABILIZE.
    assert ack(R.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10) == R.MAV_RESULT_FAILED       # not GUIDED
    assert ack(R.MAV_CMD_MISSION_START) == R.MAV_RESULT_FAILED                          # no mission
    assert ack(R.MAV_CMD_DO_SET_MODE, 1, 99) == R.MAV_RESULT_FAILED                       # no mode 99
    assert ack(R.MAV_CMD_DO_SET_MODE, 0, 4) == R.MAV_RESULT_DENIED                        # no custom flag
    assert ack(R.MAV_CMD_COMPONENT_ARM_DISARM, 7) == R.MAV_RESULT_UNSUPPORTED             # param1 not 0/1
    assert ack(R.MAV_CMD_REQUEST_MESSAGE, R.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == R.MAV_RESULT_ACCEPTED
    assert ack(R.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1) == R.MAV_RESULT_ACCEPTED
    ver = kit.wait_until(lambda: c.last("AUTOPILOT_VERSION", v.sysid), 3, "AUTOPILOT_VERSION")
    assert ver.capabilities & R.MAV_PROTOCOL_CAPABILITY_MISSION_INT and ver.flight_sw_version > 0
    assert ack(R.MAV_CMD_REQUEST_MESSAGE, 9999) == R.MAV_RESULT_FAILED
    assert ack(R.MAV_CMD_DO_FENCE_ENABLE, 1) == R.MAV_RESULT_ACCEPTED
    assert ack(R.MAV_CMD_DO_FENCE_ENABLE, 0) == R.MAV_RESULT_ACCEPTED
    assert ack(R.MAV_CMD_DO_SET_HOME, 1) == R.MAV_RESULT_ACCEPTED
    assert ack(R.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, 91.0, 0, 0) == R.MAV_RESULT_DENIED     # latitude 91
    assert ack(R.MAV_CMD_DO_CHANGE_SPEED, 1, 4.0) == R.MAV_RESULT_ACCEPTED
    assert ack(R.MAV_CMD_DO_CHANGE_SPEED, 1, -5.0) == R.MAV_RESULT_DENIED
    assert ack(R.MAV_CMD_CONDITION_YAW, 90, 0, 1, 0) == R.MAV_RESULT_ACCEPTED     # valid: accepted in any mode
    assert ack(R.MAV_CMD_CONDITION_YAW, 400, 0, 1, 0) == R.MAV_RESULT_FAILED      # angle outside [0, 360]
    assert ack(R.MAV_CMD_DO_SET_MISSION_CURRENT, 3) == R.MAV_RESULT_DENIED                # no mission
    assert ack(31999) == R.MAV_RESULT_UNSUPPORTED                                          # unknown command
    assert ack(R.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 2) == R.MAV_RESULT_UNSUPPORTED        # shutdown

    # GUIDED, armed, flying.
    assert ack(R.MAV_CMD_DO_SET_MODE, R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4) == R.MAV_RESULT_ACCEPTED
    assert ack(R.MAV_CMD_COMPONENT_ARM_DISARM, 1) == R.MAV_RESULT_ACCEPTED
    assert ack(R.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 8) == R.MAV_RESULT_ACCEPTED
    kit.wait_until(lambda: c.relative_alt(v.sysid) > 7.0, 60, "8 m")
    assert ack(R.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 8) == R.MAV_RESULT_FAILED          # already flying
    assert ack(R.MAV_CMD_COMPONENT_ARM_DISARM, 0) == R.MAV_RESULT_FAILED                   # in the air
    assert ack(R.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1) == R.MAV_RESULT_DENIED              # armed
    assert ack(R.MAV_CMD_CONDITION_YAW, 90, 30, 1, 0) == R.MAV_RESULT_ACCEPTED
    lat = HOME[0] + 10 / 111_000
    assert ack(R.MAV_CMD_DO_REPOSITION, -1, 1, 0, math.nan, lat, HOME[1], 8) == R.MAV_RESULT_ACCEPTED
    assert ack(R.MAV_CMD_NAV_LOITER_UNLIM) == R.MAV_RESULT_ACCEPTED
    kit.wait_until(lambda: _mode(c, v.sysid) == "LOITER", 5, "LOITER")
    assert ack(R.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, lat, HOME[1], 8) == R.MAV_RESULT_DENIED  # not GUIDED
    assert ack(R.MAV_CMD_NAV_RETURN_TO_LAUNCH) == R.MAV_RESULT_ACCEPTED
    kit.wait_until(lambda: _mode(c, v.sysid) == "RTL", 5, "RTL")
    assert ack(R.MAV_CMD_NAV_LAND) == R.MAV_RESULT_ACCEPTED
    kit.wait_until(lambda: _mode(c, v.sysid) == "LAND", 5, "LAND")
    kit.wait_until(lambda: c.armed(v.sysid) is False, 90, "disarm on touchdown", v.describe)
    assert ack(R.MAV_CMD_COMPONENT_ARM_DISARM, 1) == R.MAV_RESULT_FAILED                   # LAND: not armable
    assert ack(R.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196) == R.MAV_RESULT_ACCEPTED          # (already) disarmed
    # A reboot: the vehicle restarts (time_boot_ms back near 0, STABILIZE again).
    t_before = c.last("SYSTEM_TIME", v.sysid).time_boot_ms
    t_reboot = time.monotonic()
    assert ack(R.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1) == R.MAV_RESULT_ACCEPTED
    kit.wait_until(lambda: [s for s in c.messages("SYSTEM_TIME", v.sysid, t_reboot)
                            if s.time_boot_ms < t_before], 10, "time_boot_ms to restart", v.describe)
    kit.wait_until(lambda: _mode(c, v.sysid) == "STABILIZE", 5, "STABILIZE after the reboot", v.describe)


def test_repeated_command_is_executed_once(launch_vehicle, mavlink_client, protocol_kit):
    """A command retried with a rising confirmation (its ACK lost) gets the same answer and runs once: a
    repeated takeoff is not refused as 'already flying' and produces one 'Takeoff' STATUSTEXT."""
    kit = protocol_kit
    v, c = _connect(launch_vehicle, mavlink_client, kit, speedup=5)
    mav = _mav(c)
    _wait_armable(c, v, kit)
    c.send(lambda m: c.conn.set_mode("GUIDED"))
    kit.wait_until(lambda: _mode(c, v.sysid) == "GUIDED", 5, "GUIDED")
    assert c.command_long(v.sysid, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mav.MAV_RESULT_ACCEPTED
    t0 = time.monotonic()
    for confirmation in range(3):
        c.send(lambda m, k=confirmation: m.command_long_send(v.sysid, 1, mav.MAV_CMD_NAV_TAKEOFF, k,
                                                             0, 0, 0, 0, 0, 0, 6))
        time.sleep(0.1)
    acks = kit.wait_until(lambda: (a := [x for x in c.messages("COMMAND_ACK", v.sysid, t0)
                                         if x.command == mav.MAV_CMD_NAV_TAKEOFF]) and len(a) == 3 and a, 3,
                          "three COMMAND_ACKs")
    assert {a.result for a in acks} == {mav.MAV_RESULT_ACCEPTED}
    time.sleep(0.3)
    takeoffs = [s for s in c.messages("STATUSTEXT", v.sysid, t0) if s.text.startswith("Takeoff")]
    assert len(takeoffs) == 1
