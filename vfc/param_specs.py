"""The flight controller's parameters: name, default, range, units and meaning.

ArduCopter's names, units and meaning where ArduCopter has the parameter (so ground stations and scripts
written for ArduPilot find them), ``VFC_`` for this controller's own. Distances and speeds keep
ArduPilot's units (cm, cm/s) on the parameter; the controller converts to SI once, when it rebuilds its
configuration after a change.
"""

from __future__ import annotations

from vfc.params import ParamSpec, ParamType

INT = ParamType.INT


def _spec(name, default, lo, hi, units, doc, type_=ParamType.FLOAT, per_airframe=None) -> ParamSpec:
    return ParamSpec(name=name, default=default, min=lo, max=hi, units=units, description=doc, type=type_,
                     per_airframe=per_airframe)


# Gains of the attitude PD (Luukkonen eq. (23)) and the integrated position PD (eq. (29)).
CONTROL = (
    _spec("VFC_GAINS", 0, 0, 2, "", "Gain set: 0 = vfc defaults (the VFC_ATT_/VFC_POS_ parameters), "
          "1 = Luukkonen Table 2, 2 = Luukkonen Table 3", INT),
    _spec("VFC_ATT_RP_P", 144.0, 0.0, 2000.0, "1/s/s", "Roll and pitch angle P gain (eq. (23))"),
    _spec("VFC_ATT_RP_D", 19.0, 0.0, 200.0, "1/s", "Roll and pitch angle D gain (eq. (23))"),
    _spec("VFC_ATT_Y_P", 16.0, 0.0, 500.0, "1/s/s", "Yaw angle P gain (eq. (23))"),
    _spec("VFC_ATT_Y_D", 6.4, 0.0, 100.0, "1/s", "Yaw angle D gain (eq. (23))"),
    _spec("VFC_POS_XY_P", 1.6, 0.0, 50.0, "1/s/s", "Horizontal position P gain (eq. (29))"),
    _spec("VFC_POS_XY_D", 2.2, 0.0, 50.0, "1/s", "Horizontal velocity gain (eq. (29))"),
    _spec("VFC_POS_XY_DD", 0.0, 0.0, 5.0, "", "Horizontal acceleration-error gain (eq. (29))"),
    _spec("VFC_POS_XY_I", 0.4, 0.0, 10.0, "1/s/s/s", "Horizontal position integral gain"),
    _spec("VFC_POS_Z_P", 4.0, 0.0, 50.0, "1/s/s", "Vertical position P gain (eq. (23), (29))"),
    _spec("VFC_POS_Z_D", 4.0, 0.0, 50.0, "1/s", "Vertical velocity gain (eq. (23), (29))"),
    _spec("VFC_POS_Z_I", 1.0, 0.0, 20.0, "1/s/s/s", "Vertical position integral gain"),
    _spec("VFC_EST_TRUTH", 0, 0, 1, "", "1 = fly on the true state instead of the estimate (control tests)",
          INT),
    _spec("ANGLE_MAX", 3000, 1000, 8000, "cdeg", "Largest lean angle the controller asks for"),
    _spec("MOT_SPIN_ARM", 0.10, 0.0, 0.3, "", "Rotor speed while armed on the ground, fraction of maximum"),
    _spec("MOT_SPIN_MIN", 0.15, 0.0, 0.4, "", "Lowest rotor speed in flight, fraction of maximum"),
    _spec("MOT_THST_MAX", 0.90, 0.5, 1.0, "", "Highest total thrust the controllers ask for, fraction "
          "of maximum (the rest is attitude headroom)"),
)

NAVIGATION = (
    _spec("WPNAV_SPEED", 500.0, 20.0, 2000.0, "cm/s", "Horizontal speed between waypoints"),
    _spec("WPNAV_SPEED_UP", 250.0, 10.0, 1000.0, "cm/s", "Climb speed between waypoints"),
    _spec("WPNAV_SPEED_DN", 150.0, 10.0, 500.0, "cm/s", "Descent speed between waypoints"),
    _spec("WPNAV_ACCEL", 250.0, 50.0, 500.0, "cm/s/s", "Horizontal acceleration between waypoints"),
    _spec("WPNAV_JERK", 5.0, 1.0, 20.0, "m/s/s/s", "Jerk limit of the waypoint trajectory"),
    _spec("WPNAV_RADIUS", 200.0, 5.0, 1000.0, "cm", "Default acceptance radius of a waypoint"),
    _spec("WP_YAW_BEHAVIOR", 2, 0, 3, "", "Yaw in missions: 0 never change, 1 face next waypoint, 2 face "
          "next waypoint except RTL, 3 face along GPS course", INT),
    _spec("LOIT_SPEED", 1250.0, 20.0, 3500.0, "cm/s", "Largest horizontal speed from the sticks in LOITER"),
    _spec("PILOT_SPEED_UP", 250.0, 50.0, 500.0, "cm/s", "Largest climb rate from the throttle stick"),
    _spec("PILOT_SPEED_DN", 0.0, 0.0, 500.0, "cm/s", "Largest descent rate from the stick (0 = PILOT_SPEED_UP)"),
    _spec("PILOT_TKOFF_ALT", 0.0, 0.0, 1000.0, "cm", "Takeoff altitude when a takeoff gives none (0 = 2.5 m)"),
    _spec("PILOT_Y_RATE", 202.5, 1.0, 500.0, "deg/s", "Yaw rate at full yaw stick"),
    _spec("ATC_SLEW_YAW", 6000.0, 500.0, 18000.0, "cdeg/s", "Largest yaw rate of automatic yaw changes"),
    _spec("RTL_ALT", 1500.0, 200.0, 300000.0, "cm", "Altitude RTL climbs to before it returns (0 = current)"),
    _spec("RTL_ALT_FINAL", 0.0, 0.0, 1000.0, "cm", "Altitude RTL ends at over home (0 = land)"),
    _spec("RTL_SPEED", 0.0, 0.0, 2000.0, "cm/s", "Horizontal speed of the return (0 = WPNAV_SPEED)"),
    _spec("RTL_LOIT_TIME", 5000.0, 0.0, 60000.0, "ms", "Time RTL hovers over home before descending"),
    _spec("LAND_SPEED", 50.0, 30.0, 200.0, "cm/s", "Descent speed of the final stage of a landing"),
    _spec("LAND_SPEED_HIGH", 0.0, 0.0, 500.0, "cm/s", "Descent speed above LAND_ALT_LOW (0 = WPNAV_SPEED_DN)"),
    _spec("LAND_ALT_LOW", 1000.0, 100.0, 10000.0, "cm", "Altitude below which a landing slows to LAND_SPEED"),
)

ARMING = (
    _spec("ARMING_CHECK", 1, 0, 1, "", "Pre-arm checks: 1 = all, 0 = none", INT),
    _spec("DISARM_DELAY", 10, 0, 127, "s", "Disarm this long after landing or arming without takeoff (0 = "
          "never)", INT),
)

FAILSAFE = (
    _spec("FS_GCS_ENABLE", 1, 0, 7, "", "Ground-station loss: 0 off, 1 RTL, 2 continue the mission in AUTO "
          "else RTL, 5 LAND, 7 BRAKE (LAND without position)", INT),
    _spec("FS_GCS_TIMEOUT", 5.0, 2.0, 120.0, "s", "Ground-station silence that triggers the failsafe"),
    _spec("FS_EKF_ACTION", 1, 0, 3, "", "Position (GPS) or barometer lost: 0 announce only, 1 LAND, 2 ALT_HOLD "
          "(barometer lost: LAND), 3 LAND even in STABILIZE and ALT_HOLD", INT),
    _spec("FS_CRASH_CHECK", 1, 0, 1, "", "Disarm when a crash is detected", INT),
    # Per airframe: the packs of vfc.sitl.BATTERIES (3S 4000 mAh, 4S 6000 mAh); low at 3.5 V a cell under
    # load, critical at 3.3 V a cell (ArduPilot's usual LiPo settings).
    _spec("BATT_CAPACITY", 4000.0, 0.0, 100000.0, "mAh", "Battery capacity",
          per_airframe={"isogai2016": 6000.0}),
    _spec("BATT_LOW_VOLT", 10.5, 0.0, 100.0, "V", "Low-battery voltage (0 = off)",
          per_airframe={"isogai2016": 14.0}),
    _spec("BATT_CRT_VOLT", 9.9, 0.0, 100.0, "V", "Critical-battery voltage (0 = off)",
          per_airframe={"isogai2016": 13.2}),
    _spec("BATT_LOW_MAH", 0.0, 0.0, 100000.0, "mAh", "Low-battery remaining capacity (0 = off)"),
    _spec("BATT_CRT_MAH", 0.0, 0.0, 100000.0, "mAh", "Critical-battery remaining capacity (0 = off)"),
    _spec("BATT_LOW_TIMER", 10, 0, 120, "s", "Time below a threshold before the battery failsafe", INT),
    _spec("BATT_FS_LOW_ACT", 2, 0, 5, "", "Low-battery action: 0 none, 1 LAND, 2 RTL", INT),
    _spec("BATT_FS_CRT_ACT", 1, 0, 5, "", "Critical-battery action: 0 none, 1 LAND, 2 RTL", INT),
    _spec("BATT_ARM_VOLT", 0.0, 0.0, 100.0, "V", "Lowest voltage to arm (0 = BATT_LOW_VOLT)"),
    _spec("FENCE_ENABLE", 0, 0, 1, "", "Geofence on", INT),
    _spec("FENCE_TYPE", 7, 0, 15, "", "Fence kinds (bitmask): 1 max altitude, 2 circle, 4 polygon", INT),
    _spec("FENCE_ACTION", 1, 0, 3, "", "Breach action: 0 report only, 1 RTL (or LAND), 2 LAND, 3 BRAKE", INT),
    _spec("FENCE_ALT_MAX", 100.0, 10.0, 1000.0, "m", "Fence ceiling above home"),
    _spec("FENCE_RADIUS", 300.0, 30.0, 10000.0, "m", "Fence circle radius around home"),
    _spec("FENCE_MARGIN", 2.0, 1.0, 10.0, "m", "Distance inside the fence at which it counts as breached"),
)

IDENTITY = (
    _spec("SYSID_THISMAV", 1, 1, 255, "", "This vehicle's MAVLink system id", INT),
    _spec("SYSID_MYGCS", 255, 1, 255, "", "System id of the ground station whose heartbeats count for "
          "FS_GCS_ENABLE", INT),
)

ALL = CONTROL + NAVIGATION + ARMING + FAILSAFE + IDENTITY
