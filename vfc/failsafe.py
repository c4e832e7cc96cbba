"""Failsafes, each configurable, each announced: ground-station loss, battery low and critical, geofence
breach, position (GPS) loss, barometer loss, crash. ArduCopter's parameters and actions.

Called at the failsafe rate (10 Hz). A failsafe acts once when it starts (a mode change) and clears when
its condition is gone; control returns to the ground station only by an explicit mode change.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from vfc.types import Mode, Severity

if TYPE_CHECKING:
    from vfc.flight_controller import FlightController

GCS_FAILSAFE_MODES = frozenset({Mode.GUIDED, Mode.AUTO})


def _act(fc: FlightController, action: str, why: str) -> None:
    """Take a failsafe action: 'rtl' (falls back to LAND without position), 'land', 'brake' or 'none'."""
    if action == "rtl" and fc.mode is not Mode.RTL and fc.mode is not Mode.LAND:
        if not fc.set_mode(Mode.RTL, why).ok:
            fc.set_mode(Mode.LAND, why)
    elif action in ("land", "brake"):
        mode = Mode.LAND if action == "land" else Mode.BRAKE
        if fc.mode is not mode and not fc.set_mode(mode, why).ok:
            fc.set_mode(Mode.LAND, why)   # BRAKE needs a position: without one, LAND


def _raise(fc: FlightController, name: str, text: str, action: str) -> None:
    if name in fc.failsafes:
        return
    fc.failsafes.add(name)
    fc.emit(Severity.CRITICAL, text, "failsafe")
    if fc.armed and not fc.landed:
        _act(fc, action, text)


def _clear(fc: FlightController, name: str, text: str) -> None:
    if name in fc.failsafes:
        fc.failsafes.discard(name)
        fc.emit(Severity.INFO, text, "failsafe")


def check_gcs(fc: FlightController) -> None:
    """Ground station silent for FS_GCS_TIMEOUT while flying in GUIDED or AUTO (once one was heard)."""
    p = fc.params
    enable = int(p["FS_GCS_ENABLE"])
    last = fc.gcs_last_heartbeat
    if last is None or enable == 0:
        _clear(fc, "gcs", "GCS Failsafe Cleared")
        return
    lost = fc.gcs_link_lost if fc.gcs_link_external else fc.time - last > p["FS_GCS_TIMEOUT"]
    if not lost:
        _clear(fc, "gcs", "GCS Failsafe Cleared")
        return
    if "gcs" in fc.failsafes or not fc.armed or fc.landed or fc.mode not in GCS_FAILSAFE_MODES:
        return
    if enable == 2 and fc.mode is Mode.AUTO:
        fc.failsafes.add("gcs")
        fc.emit(Severity.CRITICAL, "GCS Failsafe: continuing mission", "failsafe")
        return
    _raise(fc, "gcs", "GCS Failsafe", {5: "land", 7: "brake"}.get(enable, "rtl"))


_BATT_ACTIONS = {0: "none", 1: "land", 2: "rtl", 3: "rtl", 4: "land", 5: "land"}


class BatteryMonitor:
    """Low and critical battery: voltage or remaining capacity below a threshold for BATT_LOW_TIMER."""

    def __init__(self) -> None:
        self.low_timer = 0.0
        self.crit_timer = 0.0

    def check(self, fc: FlightController, dt: float) -> None:
        """One failsafe tick."""
        p = fc.params
        if not int(p["BATT_MONITOR"]):   # no battery monitor: nothing to watch
            self.low_timer = self.crit_timer = 0.0
            return
        volt, _, consumed, _ = fc.battery
        remaining = p["BATT_CAPACITY"] - consumed

        def below(v_lim: float, mah_lim: float) -> bool:
            return (v_lim > 0 and volt < v_lim) or (mah_lim > 0 and remaining < mah_lim)

        delay = float(p["BATT_LOW_TIMER"])
        self.crit_timer = self.crit_timer + dt if below(p["BATT_CRT_VOLT"], p["BATT_CRT_MAH"]) else 0.0
        self.low_timer = self.low_timer + dt if below(p["BATT_LOW_VOLT"], p["BATT_LOW_MAH"]) else 0.0
        if self.crit_timer >= delay and "battery_critical" not in fc.failsafes:
            act = _BATT_ACTIONS.get(int(p["BATT_FS_CRT_ACT"]), "land")
            _raise(fc, "battery_critical", f"Battery Failsafe: critical {volt:.2f} V", act)
        elif self.low_timer >= delay and "battery_low" not in fc.failsafes:
            act = _BATT_ACTIONS.get(int(p["BATT_FS_LOW_ACT"]), "rtl")
            _raise(fc, "battery_low", f"Battery Failsafe: low {volt:.2f} V", act)


def check_fence(fc: FlightController) -> None:
    """Geofence: max altitude, max radius from home, optional polygons (inclusion) -> FENCE_ACTION."""
    p = fc.params
    if not int(p["FENCE_ENABLE"]) or not fc.armed or fc.landed:
        _clear(fc, "fence", "Fence breach cleared")
        return
    kinds = int(p["FENCE_TYPE"])
    margin = p["FENCE_MARGIN"]
    pos, home = fc.est.pos, fc.home_local
    breach = ""
    if kinds & 1 and pos[2] - home[2] > p["FENCE_ALT_MAX"] - margin:
        breach = "altitude"
    if kinds & 2 and math.hypot(pos[0] - home[0], pos[1] - home[1]) > p["FENCE_RADIUS"] - margin:
        breach = "circle"
    if kinds & 4 and fc.fence is not None:
        lat, lon, _ = fc.global_from_local(pos)
        if not fc.fence.contains(lat, lon):
            breach = "polygon"
    if not breach:
        _clear(fc, "fence", "Fence breach cleared")
        return
    action = {0: "none", 1: "rtl", 2: "land", 3: "brake"}.get(int(p["FENCE_ACTION"]), "rtl")
    _raise(fc, "fence", f"Fence Breach: {breach}", action)


def check_position(fc: FlightController) -> None:
    """Position estimate lost (GPS) in the air -> FS_EKF_ACTION (LAND by default)."""
    if fc.est.position_ok and fc.gps_fix:
        _clear(fc, "gps", "GPS Failsafe Cleared")
        return
    if fc.mode in (Mode.STABILIZE, Mode.ALT_HOLD) and int(fc.params["FS_EKF_ACTION"]) != 3:
        return
    action = "none" if int(fc.params["FS_EKF_ACTION"]) == 0 else "land"
    if int(fc.params["FS_EKF_ACTION"]) == 2:
        if "gps" not in fc.failsafes:
            fc.failsafes.add("gps")
            fc.emit(Severity.CRITICAL, "GPS Failsafe: ALT_HOLD", "failsafe")
            if fc.armed and not fc.landed:
                fc.set_mode(Mode.ALT_HOLD, "GPS lost")
        return
    _raise(fc, "gps", "GPS Failsafe: position lost", action)


def check_altitude(fc: FlightController) -> None:
    """Barometer lost in the air (``altitude_ok`` false) -> LAND, by FS_EKF_ACTION's rules (0: announce only;
    STABILIZE and ALT_HOLD keep flying unless it is 3).

    Why land and not fly on: the estimator then holds the height on GPS altitude (``vfc.estimator``), which
    keeps it bounded but is a backup of metres, not decimetres; the text says which source is left. Without a
    fix as well, the height is dead-reckoned and the descent is the only safe way down."""
    if fc.est.altitude_ok:
        _clear(fc, "baro", "Baro Failsafe Cleared")
        return
    if "baro" in fc.failsafes or not fc.armed or fc.landed:
        return
    ekf = int(fc.params["FS_EKF_ACTION"])
    manual = fc.mode in (Mode.STABILIZE, Mode.ALT_HOLD) and ekf != 3
    source = "altitude from GPS" if fc.est.position_ok and fc.gps_fix else "no altitude source"
    _raise(fc, "baro", f"Baro Failsafe: {source}", "none" if ekf == 0 or manual else "land")


def check_crash(fc: FlightController, dt: float) -> None:
    """Crash (attitude far from target for 2 s) -> disarm, when FS_CRASH_CHECK is on."""
    if fc.check_crash(dt) and int(fc.params["FS_CRASH_CHECK"]):
        fc.crashed = True
        fc.emit(Severity.EMERGENCY, "Crash: Disarming", "failsafe")
        fc.failsafes.add("crash")
        fc.disarm(force=True, reason="crash")


def check_all(fc: FlightController, dt: float) -> None:
    """Run every failsafe check once."""
    check_crash(fc, dt)
    check_position(fc)
    check_altitude(fc)
    fc.battery_monitor.check(fc, dt)
    check_fence(fc)
    check_gcs(fc)
