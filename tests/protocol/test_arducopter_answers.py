"""pymavlink against ``vfc run`` over real UDP on 127.0.0.1: the answers and reports ArduCopter 4.5 gives.

GIVEN a vehicle (a real ``vfc run`` process, the ArduPilot flavour) and a pymavlink client,
WHEN the client does what scripts and ground stations do (SET_MODE, commands, parameters, a mission with DO
and CONDITION items, RC overrides),
THEN each answer and report is ArduCopter's; every test names the ArduPilot source it comes from.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest
from test_pymavlink import HOME, _connect, _mode, _upload, _wait_armable

pytestmark = [pytest.mark.protocol, pytest.mark.timeout(240)]

SPEEDUP = 10


def _acks(c, v, since: float, command: int) -> list:
    return [a for a in c.messages("COMMAND_ACK", v.sysid, since) if a.command == command]


def _set_mode_ack(c, v, kit, base: int, custom: int):
    """Send the SET_MODE message; the COMMAND_ACK for it (command 11)."""
    mav = c.mavlink
    t0 = time.monotonic()
    c.send(lambda m: m.set_mode_send(v.sysid, base, custom))
    return kit.wait_until(lambda: _acks(c, v, t0, mav.MAVLINK_MSG_ID_SET_MODE), 3, "COMMAND_ACK 11")[-1]


def _takeoff(c, v, kit, alt: float = 10.0) -> None:
    mav = c.mavlink
    _wait_armable(c, v, kit)
    assert _set_mode_ack(c, v, kit, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4).result == mav.MAV_RESULT_ACCEPTED
    assert c.command_long(v.sysid, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mav.MAV_RESULT_ACCEPTED
    assert c.command_long(v.sysid, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt).result == mav.MAV_RESULT_ACCEPTED
    kit.wait_until(lambda: c.relative_alt(v.sysid) > alt - 1.0, 60, f"{alt:g} m", v.describe)


def test_set_mode_is_acknowledged_with_command_11(launch_vehicle, mavlink_client, protocol_kit):
    """GCS_Common.cpp ``handle_set_mode``: the SET_MODE message is answered with COMMAND_ACK whose command is
    MAVLINK_MSG_ID_SET_MODE (11), result from ``_set_mode_common``: ACCEPTED, FAILED for a mode that cannot
    be entered (99, AUTO without a mission), DENIED without MAV_MODE_FLAG_CUSTOM_MODE_ENABLED. So the widely
    copied "wait for the SET_MODE ack" loop returns."""
    kit = protocol_kit
    v, c = _connect(launch_vehicle, mavlink_client, kit)
    mav = c.mavlink
    custom = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert _set_mode_ack(c, v, kit, custom, 4).result == mav.MAV_RESULT_ACCEPTED
    kit.wait_until(lambda: _mode(c, v.sysid) == "GUIDED", 5, "GUIDED", v.describe)
    assert _set_mode_ack(c, v, kit, custom, 99).result == mav.MAV_RESULT_FAILED
    assert _set_mode_ack(c, v, kit, custom, 3).result == mav.MAV_RESULT_FAILED      # AUTO, no mission
    assert _set_mode_ack(c, v, kit, 0, 5).result == mav.MAV_RESULT_DENIED
    assert _mode(c, v.sysid) == "GUIDED"


def test_command_results_are_arducopters(launch_vehicle, mavlink_client, protocol_kit):
    """ArduCopter/GCS_MAVLink_Copter.cpp: NAV_TAKEOFF as COMMAND_INT in a frame other than
    GLOBAL_RELATIVE_ALT DENIED; DO_CHANGE_SPEED with a speed not above 0 (-1, 0) DENIED
    (``handle_MAV_CMD_DO_CHANGE_SPEED``); MISSION_START with a first/last item DENIED; DO_PAUSE_CONTINUE
    (``handle_command_pause_continue``): pause and continue ACCEPTED in GUIDED, FAILED in LOITER, DENIED for
    param1 2; CONDITION_YAW with param4 not 0/1 FAILED."""
    kit = protocol_kit
    v, c = _connect(launch_vehicle, mavlink_client, kit, speedup=SPEEDUP)
    mav = c.mavlink
    t0 = time.monotonic()
    c.send(lambda m: m.command_int_send(v.sysid, 1, mav.MAV_FRAME_GLOBAL, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0,
                                        0, 0, 600.0))
    ack = kit.wait_until(lambda: _acks(c, v, t0, mav.MAV_CMD_NAV_TAKEOFF), 3, "the takeoff's ack")[-1]
    assert ack.result == mav.MAV_RESULT_DENIED
    for speed in (-1.0, 0.0):
        assert c.command_long(v.sysid, mav.MAV_CMD_DO_CHANGE_SPEED, 1, speed).result == mav.MAV_RESULT_DENIED
    assert c.command_long(v.sysid, mav.MAV_CMD_MISSION_START, 1, 0).result == mav.MAV_RESULT_DENIED
    assert c.command_long(v.sysid, mav.MAV_CMD_CONDITION_YAW, 90, 0, 1, 2).result == mav.MAV_RESULT_FAILED
    _takeoff(c, v, kit)
    north = HOME[0] + 60.0 / 111_000.0
    c.send(lambda m: m.set_position_target_global_int_send(0, v.sysid, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                                           0b0000_1111_1111_1000, round(north * 1e7),
                                                           round(HOME[1] * 1e7), 10.0, 0, 0, 0, 0, 0, 0, 0, 0))
    kit.wait_until(lambda: (p := c.last("GLOBAL_POSITION_INT", v.sysid)) and p.vx > 200, 20, "moving north (> 2 m/s)")
    pause = mav.MAV_CMD_DO_PAUSE_CONTINUE
    assert c.command_long(v.sysid, pause, 2).result == mav.MAV_RESULT_DENIED
    assert c.command_long(v.sysid, pause, 0).result == mav.MAV_RESULT_ACCEPTED
    kit.wait_until(lambda: (p := c.last("GLOBAL_POSITION_INT", v.sysid)) and math.hypot(p.vx, p.vy) < 20, 20,
                   "stopped (below 0.2 m/s) after the pause", v.describe)
    held = c.last("GLOBAL_POSITION_INT", v.sysid).lat * 1e-7
    assert held < north - 5.0 / 111_000.0
    assert c.command_long(v.sysid, pause, 1).result == mav.MAV_RESULT_ACCEPTED
    kit.wait_until(lambda: abs(c.last("GLOBAL_POSITION_INT", v.sysid).lat * 1e-7 - north) * 111_000 < 2.0, 30,
                   "at the target after continue", v.describe)
    assert _set_mode_ack(c, v, kit, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5).result == mav.MAV_RESULT_ACCEPTED
    assert c.command_long(v.sysid, pause, 0).result == mav.MAV_RESULT_FAILED


def test_heartbeat_and_battery_status_are_arducopters(launch_vehicle, mavlink_client, protocol_kit):
    """GCS_MAVLink_Copter.cpp ``vehicle_system_status``: STANDBY while landed (armed or not), ACTIVE flying,
    CRITICAL in a failsafe; ``base_mode``: STABILIZE | MANUAL_INPUT | CUSTOM_MODE, GUIDED only while the
    position controller flies, SAFETY_ARMED when armed, never AUTO_ENABLED. GCS_Common.cpp
    ``send_battery_status`` without cell sensing: the pack voltage in voltages[0], the rest UINT16_MAX,
    function and type UNKNOWN."""
    kit = protocol_kit
    v, c = _connect(launch_vehicle, mavlink_client, kit, speedup=SPEEDUP)
    mav = c.mavlink
    fixed = mav.MAV_MODE_FLAG_STABILIZE_ENABLED | mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | \
        mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED

    def beat_after(t):
        return kit.wait_until(lambda: c.messages("HEARTBEAT", v.sysid, t), 3, "a HEARTBEAT")[-1]

    hb = beat_after(time.monotonic())
    assert (hb.system_status, hb.base_mode) == (mav.MAV_STATE_STANDBY, fixed)
    bat = kit.wait_until(lambda: c.last("BATTERY_STATUS", v.sysid), 5, "BATTERY_STATUS")
    sys_status = c.last("SYS_STATUS", v.sysid)
    assert abs(bat.voltages[0] - sys_status.voltage_battery) < 50, (bat.voltages, sys_status.voltage_battery)
    assert bat.voltages[0] > 10_000 and list(bat.voltages[1:]) == [65535] * 9
    assert (bat.battery_function, bat.type) == (mav.MAV_BATTERY_FUNCTION_UNKNOWN, mav.MAV_BATTERY_TYPE_UNKNOWN)

    _wait_armable(c, v, kit)
    assert _set_mode_ack(c, v, kit, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4).result == mav.MAV_RESULT_ACCEPTED
    assert c.command_long(v.sysid, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mav.MAV_RESULT_ACCEPTED
    hb = beat_after(time.monotonic() + 0.3)
    assert (hb.system_status, hb.base_mode) == (mav.MAV_STATE_STANDBY, fixed | mav.MAV_MODE_FLAG_SAFETY_ARMED)
    assert c.command_long(v.sysid, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10).result == mav.MAV_RESULT_ACCEPTED
    kit.wait_until(lambda: c.relative_alt(v.sysid) > 9.0, 60, "10 m", v.describe)
    hb = beat_after(time.monotonic())
    assert hb.system_status == mav.MAV_STATE_ACTIVE
    assert hb.base_mode == fixed | mav.MAV_MODE_FLAG_SAFETY_ARMED | mav.MAV_MODE_FLAG_GUIDED_ENABLED
    assert _set_mode_ack(c, v, kit, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 2).result == mav.MAV_RESULT_ACCEPTED
    hb = beat_after(time.monotonic() + 0.3)   # ALT_HOLD: no position controller
    assert (hb.custom_mode, hb.base_mode) == (2, fixed | mav.MAV_MODE_FLAG_SAFETY_ARMED)
    assert _set_mode_ack(c, v, kit, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4).result == mav.MAV_RESULT_ACCEPTED
    c.send(lambda m: m.param_set_send(v.sysid, 1, b"SIM_GPS_DISABLE", 1, mav.MAV_PARAM_TYPE_INT8))
    kit.wait_until(lambda: (h := c.last("HEARTBEAT", v.sysid)) and h.system_status == mav.MAV_STATE_CRITICAL, 20,
                   "CRITICAL once the GPS failsafe is on (GUIDED: it lands)", v.describe)


def test_parameters_as_arducopter_serves_them(launch_vehicle, mavlink_client, protocol_kit):
    """GCS_Param.cpp: PARAM_REQUEST_LIST first sends the banner (``send_banner``: "ArduCopter V4.5.0 (...)",
    then ArduCopter's "Frame: QUAD/X"), then every parameter with its AP_Param type (FENCE_ENABLE INT8,
    ANGLE_MAX INT16, RTL_ALT INT32, WPNAV_SPEED REAL32); PARAM_REQUEST_READ by name answers param_index 65535
    (the request's -1); PARAM_SET stores a value outside the documented range (``handle_param_set``: no range
    check) and announces it with index 65535, no STATUSTEXT; a NaN is refused (vfc stricter on purpose)."""
    kit = protocol_kit
    v, c = _connect(launch_vehicle, mavlink_client, kit)
    mav = c.mavlink
    t0 = time.monotonic()
    c.send(lambda m: m.param_request_list_send(v.sysid, 1))
    values = kit.wait_until(lambda: (p := c.messages("PARAM_VALUE", v.sysid, t0)) and len({x.param_id for x in p})
                            == p[0].param_count and p, 20, "every PARAM_VALUE")
    texts = [m.text for m in c.messages("STATUSTEXT", v.sysid, t0)]
    assert texts[0].startswith("ArduCopter V4.5.0 (") and texts[1] == "Frame: QUAD/X", texts
    first_value = min(i for i, (_, m) in enumerate(c.received) if m.get_type() == "PARAM_VALUE" and _ >= t0)
    banner = [i for i, (_, m) in enumerate(c.received) if m.get_type() == "STATUSTEXT" and _ >= t0][:2]
    assert max(banner) < first_value
    types = {p.param_id: p.param_type for p in values}
    assert (types["FENCE_ENABLE"], types["ANGLE_MAX"], types["RTL_ALT"], types["WPNAV_SPEED"]) == (
        mav.MAV_PARAM_TYPE_INT8, mav.MAV_PARAM_TYPE_INT16, mav.MAV_PARAM_TYPE_INT32, mav.MAV_PARAM_TYPE_REAL32)
    assert types["FLTMODE1"] == mav.MAV_PARAM_TYPE_INT8 and types["COMPASS_DEV_ID"] == mav.MAV_PARAM_TYPE_INT32
    from mavlink_bridge.params import mav_param_type
    from vfc.params import ParamRegistry
    from vfc.sitl import parameter_specs

    reg = ParamRegistry(parameter_specs())
    assert types == {name: mav_param_type(reg.spec(name)) for name in reg}   # every one, from the one function

    t1 = time.monotonic()
    c.send(lambda m: m.param_request_read_send(v.sysid, 1, b"WPNAV_SPEED", -1))
    got = kit.wait_until(lambda: [p for p in c.messages("PARAM_VALUE", v.sysid, t1) if p.param_id == "WPNAV_SPEED"],
                         3, "WPNAV_SPEED by name")[-1]
    assert got.param_index == 65535 and got.param_value == 500.0
    t2 = time.monotonic()
    c.send(lambda m: m.param_set_send(v.sysid, 1, b"WPNAV_SPEED", 99999.0, mav.MAV_PARAM_TYPE_REAL32))
    got = kit.wait_until(lambda: [p for p in c.messages("PARAM_VALUE", v.sysid, t2) if p.param_id == "WPNAV_SPEED"],
                         3, "the echo of WPNAV_SPEED 99999")[-1]
    assert (got.param_value, got.param_index) == (99999.0, 65535)
    t3 = time.monotonic()
    c.send(lambda m: m.param_set_send(v.sysid, 1, b"WPNAV_SPEED", math.nan, mav.MAV_PARAM_TYPE_REAL32))
    got = kit.wait_until(lambda: [p for p in c.messages("PARAM_VALUE", v.sysid, t3) if p.param_id == "WPNAV_SPEED"],
                         3, "the echo of the refused NaN")[-1]
    assert got.param_value == 99999.0
    kit.wait_until(lambda: [m for m in c.messages("STATUSTEXT", v.sysid, t3) if "not finite" in m.text], 3,
                   "the refusal's STATUSTEXT")
    assert not [m for m in c.messages("STATUSTEXT", v.sysid, t2) if "set to" in m.text]


def _eleven_items(mav) -> list[tuple]:
    """Home and 11 items: takeoff, DO_CHANGE_SPEED, waypoint, CONDITION_DELAY, DO_SET_ROI_NONE, waypoint,
    CONDITION_YAW, waypoint, CONDITION_DISTANCE, waypoint over home, RTL (a 40 m square at 10 m)."""
    lat, lon = HOME[0], HOME[1]
    d_lat, d_lon = 40.0 / 111_000.0, 40.0 / (111_000.0 * math.cos(math.radians(lat)))
    rel = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    mission = mav.MAV_MISSION_TYPE_MISSION

    def item(seq, cmd, p1=0.0, p2=0.0, p3=0.0, p4=0.0, la=0.0, lo=0.0, alt=0.0):
        return (seq, rel, cmd, 0, 1, p1, p2, p3, p4, round(la * 1e7), round(lo * 1e7), alt, mission)

    wp = mav.MAV_CMD_NAV_WAYPOINT
    return [
        (0, mav.MAV_FRAME_GLOBAL_INT, wp, 0, 1, 0.0, 0.0, 0.0, 0.0, round(lat * 1e7), round(lon * 1e7), HOME[2],
         mission),
        item(1, mav.MAV_CMD_NAV_TAKEOFF, alt=10.0),
        item(2, mav.MAV_CMD_DO_CHANGE_SPEED, 1, 6.0, -1),
        item(3, wp, la=lat + d_lat, lo=lon, alt=10.0),
        item(4, mav.MAV_CMD_CONDITION_DELAY, 1.0),
        item(5, mav.MAV_CMD_DO_SET_ROI_NONE),
        item(6, wp, la=lat + d_lat, lo=lon + d_lon, alt=10.0),
        item(7, mav.MAV_CMD_CONDITION_YAW, 90.0, 30.0, 1.0, 0.0),
        item(8, wp, la=lat, lo=lon + d_lon, alt=10.0),
        item(9, mav.MAV_CMD_CONDITION_DISTANCE, 5.0),
        item(10, wp, la=lat, lo=lon, alt=10.0),
        item(11, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH),
    ]


def test_eleven_item_mission_reports_all_eleven(launch_vehicle, mavlink_client, protocol_kit):
    """ArduCopter/mode_auto.cpp ``verify_command`` sends MISSION_ITEM_REACHED for every item it completes:
    the NAV items, the CONDITION items (delay, yaw, distance) and DO_CHANGE_SPEED / DO_SET_ROI ("do commands
    (always return true)"): all 11 items of the mission, once each, in order. MISSION_CURRENT
    (GCS_Common.cpp ``send_mission_current``): total 11 (home excluded), mission_state ACTIVE while it flies
    and COMPLETE at the end, mission_mode 1 in AUTO."""
    kit = protocol_kit
    v, c = _connect(launch_vehicle, mavlink_client, kit, speedup=SPEEDUP)
    mav = c.mavlink
    items = _eleven_items(mav)
    assert _upload(c, v, kit, items) == mav.MAV_MISSION_ACCEPTED
    cur = kit.wait_until(lambda: c.last("MISSION_CURRENT", v.sysid), 5, "MISSION_CURRENT")
    _wait_armable(c, v, kit)
    cur = kit.wait_until(lambda: (m := c.last("MISSION_CURRENT", v.sysid)) and m.total == 11 and m, 5, "total 11")
    assert (cur.mission_state, cur.mission_mode) == (mav.MISSION_STATE_NOT_STARTED, 0)
    t0 = time.monotonic()
    assert _set_mode_ack(c, v, kit, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 3).result == mav.MAV_RESULT_ACCEPTED
    assert c.command_long(v.sysid, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mav.MAV_RESULT_ACCEPTED
    kit.wait_until(lambda: c.armed(v.sysid) is False and c.messages("MISSION_ITEM_REACHED", v.sysid, t0), 180,
                   "the mission flown and the vehicle disarmed", v.describe)
    kit.wait_until(lambda: (m := c.last("MISSION_CURRENT", v.sysid)) and m.mission_state ==
                   mav.MISSION_STATE_COMPLETE, 5, "mission_state COMPLETE")
    reached = [m.seq for m in c.messages("MISSION_ITEM_REACHED", v.sysid, t0)]
    assert reached == list(range(1, 12)), reached
    flying = [m for m in c.messages("MISSION_CURRENT", v.sysid, t0) if 1 < m.seq < 11]
    assert flying and all((m.total, m.mission_state, m.mission_mode) == (11, mav.MISSION_STATE_ACTIVE, 1)
                          for m in flying), {(m.total, m.mission_state, m.mission_mode) for m in flying}
    texts = [m.text for m in c.messages("STATUSTEXT", v.sysid, t0)]
    assert [t for t in texts if t.startswith("Reached command #")] == [f"Reached command #{k}" for k in (3, 6, 8, 10)]


def test_fltmode_switch_through_rc_override(launch_vehicle, mavlink_client, protocol_kit):
    """ArduCopter's mode switch (libraries/RC_Channel/RC_Channel.cpp ``read_mode_switch``,
    ArduCopter/RC_Channel_Copter.cpp ``mode_switch_changed``): RC_CHANNELS_OVERRIDE of channel FLTMODE_CH (5)
    in each PWM band flies FLTMODE1..6; RC overrides from another system than SYSID_MYGCS are ignored
    (GCS_Common.cpp ``handle_rc_channels_override``: "Only accept control from our gcs")."""
    kit = protocol_kit
    modes = {"FLTMODE1": 5, "FLTMODE2": 2, "FLTMODE3": 4, "FLTMODE4": 17, "FLTMODE5": 16, "FLTMODE6": 6}
    v, c = _connect(launch_vehicle, mavlink_client, kit, speedup=SPEEDUP, params=modes)
    _takeoff(c, v, kit)
    names = {5: "LOITER", 2: "ALT_HOLD", 4: "GUIDED", 17: "BRAKE", 16: "POSHOLD", 6: "RTL"}
    for pwm, number in ((1100, 5), (1300, 2), (1425, 4), (1555, 17), (1685, 16), (1900, 6)):
        end = time.monotonic() + 10.0
        while _mode(c, v.sysid) != names[number] and time.monotonic() < end:
            c.send(lambda m, pwm=pwm: m.rc_channels_override_send(v.sysid, 1, 1500, 1500, 1500, 1500, pwm, 0, 0, 0))
            time.sleep(0.05)
        assert _mode(c, v.sysid) == names[number], (pwm, _mode(c, v.sysid), v.describe())
    assert c.relative_alt(v.sysid) > 3.0


def test_rc_override_only_from_sysid_mygcs(launch_vehicle, mavlink_client, protocol_kit):
    """GCS_Common.cpp ``handle_rc_channels_override``: overrides from a system other than SYSID_MYGCS are
    ignored; set SYSID_MYGCS to that system and they act (the mode switch moves to LOITER)."""
    kit = protocol_kit
    v, c = _connect(launch_vehicle, mavlink_client, kit, speedup=SPEEDUP, params={"FLTMODE1": 5}, links=2)
    mav = c.mavlink
    other = mavlink_client(v.ports[1], source_system=200, heartbeat=False)
    kit.wait_until(lambda: other.last("HEARTBEAT", v.sysid), 10, "the vehicle heard on the second link")
    _takeoff(c, v, kit)

    def switch_from_200(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            other.send(lambda m: m.rc_channels_override_send(v.sysid, 1, 1500, 1500, 1500, 1500, 1100, 0, 0, 0))
            time.sleep(0.05)

    switch_from_200(1.0)       # 10 simulated seconds of a switch at position 1: ignored
    assert _mode(c, v.sysid) == "GUIDED"
    c.send(lambda m: m.param_set_send(v.sysid, 1, b"SYSID_MYGCS", 200, mav.MAV_PARAM_TYPE_INT16))
    kit.wait_until(lambda: [p for p in c.messages("PARAM_VALUE", v.sysid) if p.param_id == "SYSID_MYGCS"
                            and p.param_value == 200], 3, "SYSID_MYGCS 200")
    switch_from_200(1.0)
    kit.wait_until(lambda: _mode(c, v.sysid) == "LOITER", 3, "LOITER from system 200's switch", v.describe)


def test_vfc_fly_reports_the_same_eleven(tmp_path):
    """``vfc fly``'s items_reached comes from the rule MISSION_ITEM_REACHED follows (one list in the mission
    runner, ArduCopter/mode_auto.cpp ``verify_command``): the 11-item mission above, as a QGC WPL 110 file,
    reports all 11 items reached, in order (vfc indices 0-10 are wire seqs 1-11)."""
    import json
    import subprocess
    import sys

    from pymavlink.dialects.v20 import ardupilotmega as mav

    lines = ["QGC WPL 110"]
    for seq, frame, cmd, _cur, auto, p1, p2, p3, p4, x, y, z, _t in _eleven_items(mav):
        frame = 0 if seq == 0 else 3   # the _INT frames' float twins, as the file format has them
        lines.append("\t".join(str(f) for f in (seq, int(seq == 0), frame, cmd, p1, p2, p3, p4, x * 1e-7, y * 1e-7,
                                                z, auto)))
    path = tmp_path / "eleven.waypoints"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    vfc = [str(p) for p in (Path(sys.executable).with_name("vfc"),) if p.exists()] or [sys.executable, "-m", "vfc"]
    out = subprocess.run([*vfc, "fly", str(path), "--json", "--no-log", "--home", f"{HOME[0]},{HOME[1]},{HOME[2]}"],
                         capture_output=True, text=True, timeout=200, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    summary = json.loads(out.stdout)
    assert summary["items_total"] == 11 and summary["items_reached"] == list(range(11)), summary


def test_gcs_failsafe_counts_only_sysid_mygcs(launch_vehicle, mavlink_client, protocol_kit):
    """GCS_Common.cpp ``handle_heartbeat``: only heartbeats from system SYSID_MYGCS (255) keep the GCS
    failsafe quiet. With FS_GCS_ENABLE 1 and FS_GCS_TIMEOUT 2 s, once system 255 falls silent the failsafe
    switches to RTL 2 to 4.5 s of wall time after its last heartbeat (the rest is margin), though system 200
    goes on sending GCS heartbeats."""
    kit = protocol_kit
    v, c = _connect(launch_vehicle, mavlink_client, kit, speedup=SPEEDUP, links=2,
                    params={"FS_GCS_ENABLE": 1, "FS_GCS_TIMEOUT": 2})
    mav = c.mavlink
    other = mavlink_client(v.ports[1], source_system=200)   # a GCS heartbeat every wall second
    kit.wait_until(lambda: other.last("HEARTBEAT", v.sysid), 10, "the vehicle heard on the second link")
    _takeoff(c, v, kit)
    c._heartbeat = False   # the client's thread reads it before each heartbeat: system 255 falls silent...
    c.send(lambda m: m.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0))   # ...after this one
    silent = time.monotonic()
    kit.wait_until(lambda: _mode(c, v.sysid) == "RTL", 8, "RTL by the GCS failsafe",
                   lambda: f"{_mode(c, v.sysid)} {[m.text for m in c.messages('STATUSTEXT', v.sysid)][-8:]}")
    assert 2.0 <= time.monotonic() - silent <= 4.5
    texts = [m.text for m in c.messages("STATUSTEXT", v.sysid, silent)]
    assert any(t.startswith("GCS Failsafe") for t in texts), texts
