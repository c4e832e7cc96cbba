"""ArduCopter 4.5's failsafes as a table (``vfc.failsafe.policy``), in the order they are checked.

Sources (ArduPilot/ardupilot): ArduCopter/events.cpp (``failsafe_gcs_check``/``failsafe_gcs_on_event``:
FS_GCS_ENABLE 1 RTL, 2 continue a mission in AUTO, 5 LAND, 7 BRAKE, only in GUIDED or AUTO here),
ArduCopter/ekf_check.cpp (FS_EKF_ACTION: position lost -> LAND, 2 ALT_HOLD, 3 even in the manual modes),
ArduCopter/crash_check.cpp (2 s of attitude error -> disarm), libraries/AP_BattMonitor (BATT_LOW_TIMER,
BATT_FS_LOW_ACT / BATT_FS_CRT_ACT; a battery failsafe is latched until reboot) and libraries/AC_Fence with
ArduCopter/fence.cpp (FENCE_TYPE bits, FENCE_ACTION 1 RTL, 2 LAND, 3 BRAKE).

| row              | condition                                  | delay          | action          | clear         |
|------------------|--------------------------------------------|----------------|-----------------|---------------|
| crash            | crash check fired (2 s), FS_CRASH_CHECK    | 0              | disarm, crashed | never         |
| gps              | no position estimate or 3D fix             | 0              | FS_EKF_ACTION   | "GPS ..."     |
| baro             | no altitude estimate, in flight            | 0              | LAND (1)        | "Baro ..."    |
| battery_critical | below BATT_CRT_VOLT or BATT_CRT_MAH left   | BATT_LOW_TIMER | BATT_FS_CRT_ACT | never         |
| battery_low      | below BATT_LOW_VOLT or BATT_LOW_MAH left   | BATT_LOW_TIMER | BATT_FS_LOW_ACT | never         |
| fence            | FENCE_TYPE's fences breached, in flight    | 0              | FENCE_ACTION    | "Fence ..."   |
| gcs              | heard once, silent FS_GCS_TIMEOUT (2)      | 0              | FS_GCS_ENABLE   | "GCS ..."     |

(1) none with FS_EKF_ACTION 0, or in STABILIZE / ALT_HOLD unless it is 3 (gps: those modes are not left
either). (2) in GUIDED or AUTO; the bridge's verdict on its link when one watches it.
"""

from __future__ import annotations

from vfc.failsafe.policy import Action, Failsafe, Inputs, Row
from vfc.failsafe.settings import FailsafeSettings
from vfc.types import Mode, Severity

MANUAL_MODES = frozenset({Mode.STABILIZE, Mode.ALT_HOLD})   # FS_EKF_ACTION below 3 leaves these flying
GCS_FAILSAFE_MODES = frozenset({Mode.GUIDED, Mode.AUTO})
BATTERY_ACTIONS = {0: Action.NONE, 1: Action.LAND, 2: Action.RTL, 3: Action.RTL, 4: Action.LAND, 5: Action.LAND}
FENCE_ACTIONS = {0: Action.NONE, 1: Action.RTL, 2: Action.LAND, 3: Action.BRAKE}
GCS_ACTIONS = {5: Action.LAND, 7: Action.BRAKE}   # any other enabled value: RTL


def _flying(inp: Inputs, s: FailsafeSettings) -> bool:
    return inp.armed and not inp.landed


# --- crash ---------------------------------------------------------------------------------------------------
CRASH = Row(Failsafe.CRASH, condition=lambda i, s: i.crash and s.crash_check,
            action=lambda i, s: Action.DISARM, text=lambda i, s: "Crash: Disarming", clears=False,
            severity=Severity.EMERGENCY, acts_on_ground=True, repeats=True)


# --- position and altitude -----------------------------------------------------------------------------------
def _gps_action(i: Inputs, s: FailsafeSettings) -> Action:
    return {0: Action.NONE, 2: Action.ALT_HOLD}.get(s.ekf_action, Action.LAND)


GPS = Row(Failsafe.GPS, condition=lambda i, s: not (i.position_ok and i.gps_fix),
          may_raise=lambda i, s: i.mode not in MANUAL_MODES or s.ekf_action == 3,
          action=_gps_action,
          text=lambda i, s: "GPS Failsafe: ALT_HOLD" if s.ekf_action == 2 else "GPS Failsafe: position lost",
          reason=lambda i, s: "GPS lost" if s.ekf_action == 2 else "GPS Failsafe: position lost",
          cleared="GPS Failsafe Cleared")


def _baro_action(i: Inputs, s: FailsafeSettings) -> Action:
    manual = i.mode in MANUAL_MODES and s.ekf_action != 3
    return Action.NONE if s.ekf_action == 0 or manual else Action.LAND


BARO = Row(Failsafe.BARO, condition=lambda i, s: not i.altitude_ok, may_raise=_flying, action=_baro_action,
           text=lambda i, s: "Baro Failsafe: " + ("altitude from GPS" if i.position_ok and i.gps_fix
                                                  else "no altitude source"),
           cleared="Baro Failsafe Cleared")


# --- battery -------------------------------------------------------------------------------------------------
def _below(i: Inputs, s: FailsafeSettings, volt: float, mah: float) -> bool:
    b = s.battery
    return b.monitor and ((volt > 0 and i.voltage < volt) or (mah > 0 and b.capacity_mah - i.consumed_mah < mah))


BATTERY_CRITICAL = Row(
    Failsafe.BATTERY_CRITICAL, condition=lambda i, s: _below(i, s, s.battery.crit_volt, s.battery.crit_mah),
    delay=lambda s: s.battery.timer, action=lambda i, s: BATTERY_ACTIONS.get(s.battery.crit_action, Action.LAND),
    text=lambda i, s: f"Battery Failsafe: critical {i.voltage:.2f} V", clears=False, group="battery")
BATTERY_LOW = Row(
    Failsafe.BATTERY_LOW, condition=lambda i, s: _below(i, s, s.battery.low_volt, s.battery.low_mah),
    delay=lambda s: s.battery.timer, action=lambda i, s: BATTERY_ACTIONS.get(s.battery.low_action, Action.RTL),
    text=lambda i, s: f"Battery Failsafe: low {i.voltage:.2f} V", clears=False, group="battery")


# --- fence ---------------------------------------------------------------------------------------------------
def fence_breach(i: Inputs, s: FailsafeSettings) -> str:
    """Which fence is breached ("" none; the last of altitude, circle, polygon)."""
    f = s.fence
    if not f.enabled or not i.armed or i.landed:
        return ""
    breach = ""
    if f.kinds & 1 and i.height > f.alt_max - f.margin:
        breach = "altitude"
    if f.kinds & 2 and i.distance > f.radius - f.margin:
        breach = "circle"
    if f.kinds & 4 and not i.inside_polygon:
        breach = "polygon"
    return breach


FENCE = Row(Failsafe.FENCE, condition=lambda i, s: bool(fence_breach(i, s)),
            action=lambda i, s: FENCE_ACTIONS.get(s.fence.action, Action.RTL),
            text=lambda i, s: f"Fence Breach: {fence_breach(i, s)}", cleared="Fence breach cleared")


# --- ground station ------------------------------------------------------------------------------------------
def gcs_lost(i: Inputs, s: FailsafeSettings) -> bool:
    """Heard once and now lost: the bridge's verdict on its link, else FS_GCS_TIMEOUT of silence."""
    if i.gcs_silence is None or s.gcs_enable == 0:
        return False
    return i.gcs_link_lost if i.gcs_link_lost is not None else i.gcs_silence > s.gcs_timeout


def _gcs_continues(i: Inputs, s: FailsafeSettings) -> bool:
    return s.gcs_enable == 2 and i.mode is Mode.AUTO


GCS = Row(Failsafe.GCS, condition=gcs_lost,
          may_raise=lambda i, s: _flying(i, s) and i.mode in GCS_FAILSAFE_MODES,
          action=lambda i, s: Action.NONE if _gcs_continues(i, s) else GCS_ACTIONS.get(s.gcs_enable, Action.RTL),
          text=lambda i, s: "GCS Failsafe: continuing mission" if _gcs_continues(i, s) else "GCS Failsafe",
          cleared="GCS Failsafe Cleared")

TABLE: tuple[Row, ...] = (CRASH, GPS, BARO, BATTERY_CRITICAL, BATTERY_LOW, FENCE, GCS)
