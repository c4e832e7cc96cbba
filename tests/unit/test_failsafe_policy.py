"""The failsafe tables on their own (no Simulation): each row's condition, delay, action and clear, through
the one pure ``FailsafePolicy.update``. ArduCopter's rows as ArduCopter 4.5 (ArduCopter/events.cpp,
ekf_check.cpp, crash_check.cpp, fence.cpp; libraries/AP_BattMonitor/AP_BattMonitor.cpp), PX4's link rows as
PX4 1.15 (src/modules/commander/failsafe/failsafe.cpp, HealthAndArmingChecks/checks/offboardCheck.cpp and
rcAndDataLinkCheck.cpp)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from vfc import param_specs
from vfc.failsafe import (
    LINK_TABLES,
    TABLES,
    Action,
    Failsafe,
    FailsafePolicy,
    FailsafeSettings,
    Inputs,
    Px4Action,
    arducopter,
    px4,
)
from vfc.failsafe.policy import Change
from vfc.failsafe.settings import BatterySettings, FenceSettings
from vfc.params import ParamRegistry
from vfc.types import Flavour, Mode, Severity

S = FailsafeSettings()
FLYING = Inputs(armed=True, landed=False, mode=Mode.GUIDED)


def tick(policy: FailsafePolicy, inputs: Inputs, settings: FailsafeSettings = S, time: float = 0.0):
    """The outcomes of one tick as (failsafe, change, text, action)."""
    return [(o.failsafe, o.change, o.text, o.action) for o in policy.update(time, inputs, settings)]


def one(row) -> FailsafePolicy:
    return FailsafePolicy((row,))


# --- the framework ----------------------------------------------------------------------------------------------
def test_tables_by_flavour():
    """ArduPilot flies ArduCopter's table; PX4 the same rows, and its two link rows at the navigation rate."""
    assert TABLES[Flavour.ARDUPILOT] == arducopter.TABLE == TABLES[Flavour.PX4]
    assert LINK_TABLES[Flavour.ARDUPILOT] == () and LINK_TABLES[Flavour.PX4] == (px4.OFFBOARD_LOSS, px4.PILOT_LOSS)
    assert [r.failsafe for r in arducopter.TABLE] == [
        Failsafe.CRASH, Failsafe.GPS, Failsafe.BARO, Failsafe.BATTERY_CRITICAL, Failsafe.BATTERY_LOW,
        Failsafe.FENCE, Failsafe.GCS]


def test_nothing_happens_when_all_is_well():
    p = FailsafePolicy(TABLES[Flavour.PX4] + LINK_TABLES[Flavour.PX4])
    assert tick(p, FLYING) == [] and p.active == set()


def test_delay_counts_dt_while_the_condition_holds_and_restarts():
    """Battery critical (BATT_LOW_TIMER 1 s, ticks of 0.125 s, exact in binary): raised on the 8th tick below
    the voltage, not before; a tick above restarts the count. (The timer sums ``dt``: at 10 Hz ten ticks sum
    to 0.99999..., so the 11th raises it, as the controller always did.)"""
    s = replace(S, battery=BatterySettings(timer=1.0))
    p = one(arducopter.BATTERY_CRITICAL)
    low = FLYING._replace(voltage=9.0, dt=0.125)
    for _ in range(5):
        assert tick(p, low, s) == []
    assert tick(p, FLYING._replace(voltage=12.0), s) == []
    for _ in range(7):
        assert tick(p, low, s) == []
    assert tick(p, low, s) == [(Failsafe.BATTERY_CRITICAL, Change.RAISED, "Battery Failsafe: critical 9.00 V",
                                Action.LAND)]


def test_latched_rows_stay_on_and_are_raised_once():
    """A battery failsafe is not cleared when the voltage recovers (ArduPilot latches it until reboot), and is
    not raised again."""
    s = replace(S, battery=BatterySettings(timer=0.0))
    p = one(arducopter.BATTERY_LOW)
    assert tick(p, FLYING._replace(voltage=10.0), s)[0][1] is Change.RAISED
    assert tick(p, FLYING._replace(voltage=12.0), s) == []
    assert tick(p, FLYING._replace(voltage=10.0), s) == []
    assert p.active == {Failsafe.BATTERY_LOW}


def test_one_battery_failsafe_per_tick():
    """Both thresholds passed at once: critical first; low at the next tick (its own action, RTL)."""
    s = replace(S, battery=BatterySettings(timer=0.0))
    p = FailsafePolicy(arducopter.TABLE)
    flat = FLYING._replace(voltage=9.0)
    assert tick(p, flat, s) == [(Failsafe.BATTERY_CRITICAL, Change.RAISED, "Battery Failsafe: critical 9.00 V",
                                 Action.LAND)]
    assert tick(p, flat, s) == [(Failsafe.BATTERY_LOW, Change.RAISED, "Battery Failsafe: low 9.00 V", Action.RTL)]


def test_no_action_on_the_ground():
    """Raised and announced disarmed, but the action only in flight (ArduCopter's failsafes act when flying)."""
    p = one(arducopter.GPS)
    out = tick(p, Inputs(position_ok=False, mode=Mode.GUIDED))
    assert out == [(Failsafe.GPS, Change.RAISED, "GPS Failsafe: position lost", None)]


# --- ArduCopter's rows ------------------------------------------------------------------------------------------
def test_crash_disarms_when_the_check_is_on():
    """FS_CRASH_CHECK 1: "Crash: Disarming" (EMERGENCY), DISARM, never cleared; 0: nothing."""
    p = one(arducopter.CRASH)
    assert tick(p, FLYING._replace(crash=True), replace(S, crash_check=False)) == []
    out = p.update(0.0, FLYING._replace(crash=True), S)
    assert [(o.text, o.action, o.severity) for o in out] == [("Crash: Disarming", Action.DISARM, Severity.EMERGENCY)]
    assert tick(p, FLYING) == [] and p.active == {Failsafe.CRASH}


@pytest.mark.parametrize(("ekf", "action", "text", "reason"), [
    (0, Action.NONE, "GPS Failsafe: position lost", "GPS Failsafe: position lost"),
    (1, Action.LAND, "GPS Failsafe: position lost", "GPS Failsafe: position lost"),
    (2, Action.ALT_HOLD, "GPS Failsafe: ALT_HOLD", "GPS lost"),
    (3, Action.LAND, "GPS Failsafe: position lost", "GPS Failsafe: position lost")])
def test_gps_loss_by_fs_ekf_action(ekf, action, text, reason):
    """Position estimate or 3D fix lost in flight: FS_EKF_ACTION's action; cleared with "GPS Failsafe Cleared"."""
    s = replace(S, ekf_action=ekf)
    p = one(arducopter.GPS)
    out = p.update(0.0, FLYING._replace(gps_fix=False), s)
    assert [(o.text, o.action, o.reason) for o in out] == [(text, action, reason)]
    assert tick(p, FLYING, s) == [(Failsafe.GPS, Change.CLEARED, "GPS Failsafe Cleared", None)]


@pytest.mark.parametrize("mode", [Mode.STABILIZE, Mode.ALT_HOLD])
def test_gps_loss_leaves_the_manual_modes_flying_unless_ekf_action_3(mode):
    p = one(arducopter.GPS)
    lost = FLYING._replace(mode=mode, position_ok=False)
    assert tick(p, lost) == []
    assert tick(p, lost, replace(S, ekf_action=3))[0][3] is Action.LAND


def test_baro_loss_lands_in_flight_only():
    """Altitude estimate lost: nothing on the ground; LAND in flight (the text names the source left); none in
    a manual mode (FS_EKF_ACTION below 3) or with FS_EKF_ACTION 0; cleared when it is back."""
    p = one(arducopter.BARO)
    assert tick(p, Inputs(altitude_ok=False)) == []
    assert tick(p, FLYING._replace(altitude_ok=False)) == [
        (Failsafe.BARO, Change.RAISED, "Baro Failsafe: altitude from GPS", Action.LAND)]
    assert tick(p, FLYING) == [(Failsafe.BARO, Change.CLEARED, "Baro Failsafe Cleared", None)]
    assert tick(p, FLYING._replace(altitude_ok=False, gps_fix=False, mode=Mode.ALT_HOLD))[0][2:] == (
        "Baro Failsafe: no altitude source", Action.NONE)


@pytest.mark.parametrize(("inputs", "breach"), [
    (FLYING._replace(height=98.5), "altitude"), (FLYING._replace(distance=298.5), "circle"),
    (FLYING._replace(inside_polygon=False), "polygon"), (FLYING._replace(height=99.0, distance=299.0), "circle")])
def test_fence_breaches(inputs, breach):
    """FENCE_ALT_MAX / FENCE_RADIUS less FENCE_MARGIN, and the polygons (the last breach found is named)."""
    s = replace(S, fence=FenceSettings(enabled=True))
    p = one(arducopter.FENCE)
    assert tick(p, FLYING._replace(height=97.9, distance=297.9), s) == []
    assert tick(p, inputs, s) == [(Failsafe.FENCE, Change.RAISED, f"Fence Breach: {breach}", Action.RTL)]
    assert tick(p, inputs._replace(landed=True), s) == [
        (Failsafe.FENCE, Change.CLEARED, "Fence breach cleared", None)]


@pytest.mark.parametrize(("value", "action"), [(0, Action.NONE), (1, Action.RTL), (2, Action.LAND),
                                               (3, Action.BRAKE)])
def test_fence_action(value, action):
    s = replace(S, fence=FenceSettings(enabled=True, action=value))
    assert tick(one(arducopter.FENCE), FLYING._replace(height=200.0), s)[0][3] is action


def test_fence_off_or_kind_not_chosen():
    p = one(arducopter.FENCE)
    assert tick(p, FLYING._replace(height=200.0)) == []
    assert tick(p, FLYING._replace(height=200.0), replace(S, fence=FenceSettings(enabled=True, kinds=6))) == []


@pytest.mark.parametrize(("enable", "mode", "action", "text"), [
    (1, Mode.GUIDED, Action.RTL, "GCS Failsafe"), (5, Mode.AUTO, Action.LAND, "GCS Failsafe"),
    (7, Mode.GUIDED, Action.BRAKE, "GCS Failsafe"), (2, Mode.GUIDED, Action.RTL, "GCS Failsafe"),
    (2, Mode.AUTO, Action.NONE, "GCS Failsafe: continuing mission")])
def test_gcs_loss(enable, mode, action, text):
    """Heard once, then silent longer than FS_GCS_TIMEOUT in GUIDED or AUTO: FS_GCS_ENABLE's action."""
    s = replace(S, gcs_enable=enable, gcs_timeout=5.0)
    p = one(arducopter.GCS)
    assert tick(p, FLYING._replace(mode=mode, gcs_silence=5.0), s) == []
    assert tick(p, FLYING._replace(mode=mode, gcs_silence=5.1), s) == [(Failsafe.GCS, Change.RAISED, text, action)]
    assert tick(p, FLYING._replace(mode=mode, gcs_silence=0.0), s) == [
        (Failsafe.GCS, Change.CLEARED, "GCS Failsafe Cleared", None)]


def test_gcs_loss_needs_a_ground_station_heard_a_guided_mode_and_the_failsafe_on():
    s = replace(S, gcs_enable=1)
    p = one(arducopter.GCS)
    assert tick(p, FLYING, s) == []                                            # never heard
    assert tick(p, FLYING._replace(gcs_silence=60.0)) == []                    # FS_GCS_ENABLE 0
    assert tick(p, FLYING._replace(gcs_silence=60.0, mode=Mode.LOITER), s) == []
    assert tick(p, FLYING._replace(gcs_silence=60.0, gcs_link_lost=False), s) == []   # the bridge's verdict
    assert tick(p, FLYING._replace(gcs_silence=0.0, gcs_link_lost=True), s)[0][3] is Action.RTL


def test_settings_from_the_registry():
    """The frozen settings carry the registry's values (ArduCopter's defaults) and PX4's defaults when the
    registry has no PX4 parameters; a change shows in settings built after it, with the new version."""
    reg = ParamRegistry(param_specs.ALL)
    s = FailsafeSettings.from_params(reg)
    assert (s.gcs_enable, s.gcs_timeout, s.ekf_action, s.crash_check) == (0, 5.0, 1, True)
    assert s.battery.timer == 10.0 and s.battery.low_action == 2 and s.battery.crit_action == 1
    assert s.fence == FenceSettings()
    assert (s.offboard_loss_time, s.offboard_loss_action, s.pilot_loss_time, s.pilot_loss_action) == (1.0, 0, 0.5, 2)
    reg.set("FENCE_ENABLE", 1)
    again = FailsafeSettings.from_params(reg)
    assert again.fence.enabled and again.version == reg.version != s.version


# --- PX4's link rows --------------------------------------------------------------------------------------------
OFFBOARD = FLYING._replace(offboard=True, last_setpoint=10.0)


def test_offboard_loss_after_the_stream_stops_and_com_of_loss_t():
    """Below 2 Hz (no setpoint for 0.5 s), then COM_OF_LOSS_T (1 s): "Failsafe: offboard setpoints lost:
    position" (COM_OBL_RC_ACT 0), not listed among the vehicle's failsafes; cleared silently."""
    p = one(px4.OFFBOARD_LOSS)
    assert tick(p, OFFBOARD._replace(link_time=11.49)) == []
    out = p.update(0.0, OFFBOARD._replace(link_time=11.5), S)
    assert [(o.text, o.action, o.reason, o.reported) for o in out] == [
        ("Failsafe: offboard setpoints lost: position", Px4Action.POSITION, "offboard setpoints lost", False)]
    assert tick(p, OFFBOARD._replace(link_time=11.5, offboard=False)) == [
        (Failsafe.OFFBOARD_LOSS, Change.CLEARED, "", None)]


def test_offboard_loss_acts_on_the_ground_too_and_only_in_offboard():
    p = one(px4.OFFBOARD_LOSS)
    assert tick(p, OFFBOARD._replace(link_time=20.0, offboard=False)) == []
    assert tick(p, OFFBOARD._replace(link_time=20.0, armed=False, landed=True))[0][3] is Px4Action.POSITION


@pytest.mark.parametrize(("value", "action"), list(px4.OFFBOARD_LOSS_ACTIONS.items()))
def test_offboard_loss_action(value, action):
    s = replace(S, offboard_loss_action=value)
    assert tick(one(px4.OFFBOARD_LOSS), OFFBOARD._replace(link_time=20.0), s)[0][2:] == (
        f"Failsafe: offboard setpoints lost: {action.value}", action)


def test_pilot_loss_in_a_manual_mode():
    """Pilot input heard, then silent longer than COM_RC_LOSS_T (0.5 s) flying in POSCTL: NAV_RCL_ACT 2,
    Return; not in Hold (GUIDED) nor on the ground; NAV_RCL_ACT 0 raises it silently, without action."""
    p = one(px4.PILOT_LOSS)
    heard = FLYING._replace(mode=Mode.LOITER, last_pilot=3.0)
    assert tick(p, heard._replace(link_time=3.5)) == []
    assert tick(p, heard._replace(link_time=3.6, mode=Mode.GUIDED)) == []
    assert tick(p, heard._replace(link_time=3.6, landed=True)) == []
    assert tick(p, heard._replace(link_time=3.6)) == [
        (Failsafe.PILOT_LOSS, Change.RAISED, "Failsafe: manual control lost: return", Px4Action.RETURN)]
    assert tick(p, heard._replace(link_time=3.6)) == []
    assert tick(p, heard._replace(link_time=3.7, last_pilot=3.6)) == [(Failsafe.PILOT_LOSS, Change.CLEARED, "", None)]
    silent = one(px4.PILOT_LOSS)
    assert tick(silent, heard._replace(link_time=9.0), replace(S, pilot_loss_action=0)) == [
        (Failsafe.PILOT_LOSS, Change.RAISED, "", Px4Action.NONE)]


def test_pilot_loss_needs_pilot_input_heard_once():
    assert tick(one(px4.PILOT_LOSS), FLYING._replace(mode=Mode.STABILIZE, link_time=100.0)) == []
