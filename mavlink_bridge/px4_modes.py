"""PX4's mode numbers (px4_custom_mode.h) and what the vehicle flies for each: the tables the PX4 dialect
(``mavlink_bridge.dialect.PX4``) and its behaviours (``mavlink_bridge.px4``) share."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mav

from vfc.types import Mode


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """PX4's HEARTBEAT.custom_mode (px4_custom_mode.h ``union px4_custom_mode``): main mode in bits 16-23,
    sub mode in bits 24-31."""
    return ((main & 0xFF) << 16) | ((sub & 0xFF) << 24)


def px4_mode_parts(custom_mode: int) -> tuple[int, int]:
    """(main mode, sub mode) of a PX4 custom_mode."""
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


# px4_custom_mode.h: PX4_CUSTOM_MAIN_MODE_* and PX4_CUSTOM_SUB_MODE_AUTO_*.
PX4_MAIN_AUTO = 4
PX4_MANUAL = px4_custom_mode(1)
PX4_ALTCTL = px4_custom_mode(2)
PX4_POSCTL = px4_custom_mode(3)
PX4_AUTO_TAKEOFF = px4_custom_mode(PX4_MAIN_AUTO, 2)
PX4_AUTO_LOITER = px4_custom_mode(PX4_MAIN_AUTO, 3)
PX4_AUTO_MISSION = px4_custom_mode(PX4_MAIN_AUTO, 4)
PX4_AUTO_RTL = px4_custom_mode(PX4_MAIN_AUTO, 5)
PX4_AUTO_LAND = px4_custom_mode(PX4_MAIN_AUTO, 6)
PX4_OFFBOARD = px4_custom_mode(6)
PX4_STABILIZED = px4_custom_mode(7)
PX4_POSCTL_ORBIT = px4_custom_mode(3, 1)   # reported while a DO_ORBIT is flown (entered by that command only)

# What the vehicle reports for each of its modes (GUIDED is refined by Px4Flavour: AUTO.TAKEOFF while
# taking off, OFFBOARD while setpoints fly it). POSHOLD has no PX4 twin: it is a position mode, POSCTL.
PX4_MODES: dict[Mode, int] = {
    Mode.STABILIZE: PX4_MANUAL, Mode.ALT_HOLD: PX4_ALTCTL, Mode.LOITER: PX4_POSCTL, Mode.POSHOLD: PX4_POSCTL,
    Mode.GUIDED: PX4_AUTO_LOITER, Mode.BRAKE: PX4_AUTO_LOITER, Mode.AUTO: PX4_AUTO_MISSION, Mode.RTL: PX4_AUTO_RTL,
    Mode.LAND: PX4_AUTO_LAND,
}
# The PX4 modes a client may ask for, and the vehicle mode that flies each (MANUAL and STABILIZED are the
# same for a multicopter: angles from the sticks; POSCTL holds position with centred sticks, as LOITER).
PX4_ACCEPTED: dict[int, Mode] = {
    PX4_MANUAL: Mode.STABILIZE, PX4_STABILIZED: Mode.STABILIZE, PX4_ALTCTL: Mode.ALT_HOLD,
    PX4_POSCTL: Mode.LOITER, PX4_AUTO_LOITER: Mode.GUIDED, PX4_AUTO_TAKEOFF: Mode.GUIDED,
    PX4_OFFBOARD: Mode.GUIDED, PX4_AUTO_MISSION: Mode.AUTO, PX4_AUTO_RTL: Mode.RTL, PX4_AUTO_LAND: Mode.LAND,
}
PX4_MODE_NAMES: dict[int, str] = {
    PX4_MANUAL: "Manual", PX4_STABILIZED: "Stabilized", PX4_ALTCTL: "Altitude", PX4_POSCTL: "Position",
    PX4_AUTO_LOITER: "Hold", PX4_AUTO_TAKEOFF: "Takeoff", PX4_OFFBOARD: "Offboard", PX4_AUTO_MISSION: "Mission",
    PX4_AUTO_RTL: "Return", PX4_AUTO_LAND: "Land",
}
# MAV_STANDARD_MODE of the PX4 modes that have one (AVAILABLE_MODES, CURRENT_MODE, DO_SET_STANDARD_MODE).
PX4_STANDARD_MODES: dict[int, int] = {
    PX4_POSCTL: mav.MAV_STANDARD_MODE_POSITION_HOLD, PX4_ALTCTL: mav.MAV_STANDARD_MODE_ALTITUDE_HOLD,
    PX4_AUTO_RTL: mav.MAV_STANDARD_MODE_SAFE_RECOVERY, PX4_AUTO_MISSION: mav.MAV_STANDARD_MODE_MISSION,
    PX4_AUTO_LAND: mav.MAV_STANDARD_MODE_LAND, PX4_AUTO_TAKEOFF: mav.MAV_STANDARD_MODE_TAKEOFF,
}
PX4_UNSUPPORTED = {px4_custom_mode(5): "ACRO", px4_custom_mode(8): "RATTITUDE", px4_custom_mode(9): "SIMPLE",
                   px4_custom_mode(10): "TERMINATION", px4_custom_mode(PX4_MAIN_AUTO, 1): "AUTO.READY",
                   px4_custom_mode(PX4_MAIN_AUTO, 8): "AUTO.FOLLOW_TARGET",
                   px4_custom_mode(PX4_MAIN_AUTO, 9): "AUTO.PRECLAND",
                   px4_custom_mode(PX4_MAIN_AUTO, 10): "AUTO.VTOL_TAKEOFF", PX4_POSCTL_ORBIT: "POSCTL.ORBIT",
                   px4_custom_mode(3, 2): "POSCTL.SLOW"}
