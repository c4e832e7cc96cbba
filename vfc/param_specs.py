"""The flight controller's parameters: name, default, range, units and meaning.

ArduCopter's names, units, storage types and meaning where ArduCopter has the parameter (so ground stations
and scripts written for ArduPilot find them), ``VFC_`` for this controller's own. Distances and speeds keep
ArduPilot's units (cm, cm/s) on the parameter; the controller converts to SI once, when it rebuilds its
configuration after a change.

Types are ArduCopter 4.5's: ``I8``/``I16``/``I32`` for an AP_Int8/AP_Int16/AP_Int32 (ArduCopter/Parameters.h
and the libraries' tables: AP_Arming, AP_BattMonitor, AC_Fence, AP_Compass, AP_InertialSensor, RC_Channel,
RCMapper), floats for AP_Float. ``SETUP`` holds the parameters QGroundControl's ArduPilot setup pages read
without checking they exist (src/AutoPilotPlugins/APM/APMSensorsComponent.cc, APMRadioComponent.cc,
APMAirframeComponent.cc, APMFlightModesComponentController.cc, APMPowerComponent's page): they describe a
calibrated simulated vehicle and are accepted for compatibility only (``compat``), with SITL's values where
ArduCopter's firmware default would mean "not set up".
"""

from __future__ import annotations

from vfc.control.attitude import DEFAULT_GAINS
from vfc.params import ParamSpec, ParamType

INT = ParamType.INT
I8, I16, I32 = 8, 16, 32


def _spec(name, default, lo, hi, units, doc, type_=ParamType.FLOAT, per_airframe=None, compat=False) -> ParamSpec:
    """A spec; ``type_`` is FLOAT, INT (int32) or an ArduPilot integer width (I8, I16, I32)."""
    bits = 32
    if isinstance(type_, int) and not isinstance(type_, ParamType):
        type_, bits = ParamType.INT, type_
    return ParamSpec(name=name, default=default, min=lo, max=hi, units=units, description=doc, type=type_,
                     per_airframe=per_airframe, bits=bits, compat=compat)


# Gains of the attitude PD (Luukkonen eq. (23)) and the integrated position PD (eq. (29)).
CONTROL = (
    _spec("VFC_GAINS", 0, 0, 2, "", "Gain set: 0 = vfc defaults (the VFC_ATT_/VFC_POS_ parameters), "
          "1 = Luukkonen Table 2, 2 = Luukkonen Table 3", INT),
    _spec("VFC_ATT_RP_P", DEFAULT_GAINS.kp[0], 0.0, 2000.0, "1/s/s", "Roll and pitch angle P gain (eq. (23))"),
    _spec("VFC_ATT_RP_D", DEFAULT_GAINS.kd[0], 0.0, 200.0, "1/s", "Roll and pitch angle D gain (eq. (23))"),
    _spec("VFC_ATT_Y_P", DEFAULT_GAINS.kp[2], 0.0, 500.0, "1/s/s", "Yaw angle P gain (eq. (23))"),
    _spec("VFC_ATT_Y_D", DEFAULT_GAINS.kd[2], 0.0, 100.0, "1/s", "Yaw angle D gain (eq. (23))"),
    _spec("VFC_POS_XY_P", 1.6, 0.0, 50.0, "1/s/s", "Horizontal position P gain (eq. (29))"),
    _spec("VFC_POS_XY_D", 2.2, 0.0, 50.0, "1/s", "Horizontal velocity gain (eq. (29))"),
    _spec("VFC_POS_XY_DD", 0.0, 0.0, 5.0, "", "Horizontal acceleration-error gain (eq. (29))"),
    _spec("VFC_POS_XY_I", 0.4, 0.0, 10.0, "1/s/s/s", "Horizontal position integral gain"),
    _spec("VFC_POS_Z_P", 4.0, 0.0, 50.0, "1/s/s", "Vertical position P gain (eq. (23), (29))"),
    _spec("VFC_POS_Z_D", 4.0, 0.0, 50.0, "1/s", "Vertical velocity gain (eq. (23), (29))"),
    _spec("VFC_POS_Z_I", 1.0, 0.0, 20.0, "1/s/s/s", "Vertical position integral gain"),
    _spec("VFC_EST_TRUTH", 0, 0, 1, "", "1 = fly on the true state instead of the estimate (control tests)",
          INT),
    _spec("ANGLE_MAX", 3000, 1000, 8000, "cdeg", "Largest lean angle the controller asks for", I16),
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
          "next waypoint except RTL, 3 face along GPS course", I8),
    _spec("LOIT_SPEED", 1250.0, 20.0, 3500.0, "cm/s", "Largest horizontal speed from the sticks in LOITER"),
    _spec("PILOT_SPEED_UP", 250, 50, 500, "cm/s", "Largest climb rate from the throttle stick", I16),
    _spec("PILOT_SPEED_DN", 0, 0, 500, "cm/s", "Largest descent rate from the stick (0 = PILOT_SPEED_UP)", I16),
    _spec("PILOT_TKOFF_ALT", 0.0, 0.0, 1000.0, "cm", "Takeoff altitude when a takeoff gives none (0 = 2.5 m)"),
    _spec("PILOT_Y_RATE", 202.5, 1.0, 500.0, "deg/s", "Yaw rate at full yaw stick"),
    _spec("ATC_SLEW_YAW", 6000.0, 500.0, 18000.0, "cdeg/s", "Largest yaw rate of automatic yaw changes"),
    _spec("RTL_ALT", 1500, 200, 300000, "cm", "Altitude RTL climbs to before it returns (0 = current)", I32),
    _spec("RTL_ALT_FINAL", 0, 0, 1000, "cm", "Altitude RTL ends at over home (0 = land)", I16),
    _spec("RTL_SPEED", 0, 0, 2000, "cm/s", "Horizontal speed of the return (0 = WPNAV_SPEED)", I16),
    _spec("RTL_LOIT_TIME", 5000, 0, 60000, "ms", "Time RTL hovers over home before descending", I32),
    # libraries/AP_Rally/AP_Rally.cpp, ArduCopter's defaults (RTL's choice: vfc.mission.rally).
    _spec("RALLY_LIMIT_KM", 0.3, 0.0, 1000.0, "km", "Farthest rally point RTL uses: beyond it, home (0 = any)"),
    _spec("RALLY_INCL_HOME", 1, 0, 1, "", "Home counts as a rally point (RTL goes to the nearer)", I8),
    _spec("LAND_SPEED", 50, 30, 200, "cm/s", "Descent speed of the final stage of a landing", I16),
    _spec("LAND_SPEED_HIGH", 0, 0, 500, "cm/s", "Descent speed above LAND_ALT_LOW (0 = WPNAV_SPEED_DN)", I16),
    _spec("LAND_ALT_LOW", 1000, 100, 10000, "cm", "Altitude below which a landing slows to LAND_SPEED", I16),
)

ARMING = (
    _spec("ARMING_CHECK", 1, 0, 0x7FFFFFFF, "", "Pre-arm checks (bitmask, ArduPilot's): 1 all; else 2 "
          "barometer, 8 GPS, 16 attitude estimate (INS), 256 battery; 0 none but the mandatory ones (landed, "
          "no crash, a position estimate in a position mode)", I32),
    _spec("DISARM_DELAY", 10, 0, 127, "s", "Disarm this long after landing or arming without takeoff (0 = "
          "never)", I8),
)

FAILSAFE = (
    # ArduCopter's default is 0, off (ArduCopter/Parameters.cpp: FS_GCS_ENABLE, FS_GCS_DISABLED).
    _spec("FS_GCS_ENABLE", 0, 0, 7, "", "Ground-station loss: 0 off, 1 RTL, 2 continue the mission in AUTO "
          "else RTL, 5 LAND, 7 BRAKE (LAND without position)", I8),
    _spec("FS_GCS_TIMEOUT", 5.0, 2.0, 120.0, "s", "Ground-station silence that triggers the failsafe"),
    _spec("FS_EKF_ACTION", 1, 0, 3, "", "Position (GPS) or barometer lost: 0 announce only, 1 LAND, 2 ALT_HOLD "
          "(barometer lost: LAND), 3 LAND even in STABILIZE and ALT_HOLD", I8),
    _spec("FS_CRASH_CHECK", 1, 0, 1, "", "Disarm when a crash is detected", I8),
    # Per airframe: the packs of vfc.sitl.BATTERIES (3S 4000 mAh, 4S 6000 mAh); low at 3.5 V a cell under
    # load, critical at 3.3 V a cell (ArduPilot's usual LiPo settings).
    _spec("BATT_MONITOR", 4, 0, 4, "", "Battery monitor: 4 = voltage and current (the simulated pack's; ArduCopter "
          "SITL's), 0 = none: no battery failsafe, no battery pre-arm check", I8),
    _spec("BATT_CAPACITY", 4000, 0, 100000, "mAh", "Battery capacity", I32,
          per_airframe={"isogai2016": 6000}),
    _spec("BATT_LOW_VOLT", 10.5, 0.0, 100.0, "V", "Low-battery voltage (0 = off)",
          per_airframe={"isogai2016": 14.0}),
    _spec("BATT_CRT_VOLT", 9.9, 0.0, 100.0, "V", "Critical-battery voltage (0 = off)",
          per_airframe={"isogai2016": 13.2}),
    _spec("BATT_LOW_MAH", 0.0, 0.0, 100000.0, "mAh", "Low-battery remaining capacity (0 = off)"),
    _spec("BATT_CRT_MAH", 0.0, 0.0, 100000.0, "mAh", "Critical-battery remaining capacity (0 = off)"),
    _spec("BATT_LOW_TIMER", 10, 0, 120, "s", "Time below a threshold before the battery failsafe", I8),
    _spec("BATT_FS_LOW_ACT", 2, 0, 5, "", "Low-battery action: 0 none, 1 LAND, 2 RTL", I8),
    _spec("BATT_FS_CRT_ACT", 1, 0, 5, "", "Critical-battery action: 0 none, 1 LAND, 2 RTL", I8),
    _spec("BATT_ARM_VOLT", 0.0, 0.0, 100.0, "V", "Lowest voltage to arm (0 = BATT_LOW_VOLT)"),
    _spec("FENCE_ENABLE", 0, 0, 1, "", "Geofence on", I8),
    _spec("FENCE_TYPE", 7, 0, 15, "", "Fence kinds (bitmask): 1 max altitude, 2 circle, 4 polygon", I8),
    _spec("FENCE_ACTION", 1, 0, 3, "", "Breach action: 0 report only, 1 RTL (or LAND), 2 LAND, 3 BRAKE", I8),
    _spec("FENCE_ALT_MAX", 100.0, 10.0, 1000.0, "m", "Fence ceiling above home"),
    _spec("FENCE_RADIUS", 300.0, 30.0, 10000.0, "m", "Fence circle radius around home"),
    _spec("FENCE_MARGIN", 2.0, 1.0, 10.0, "m", "Distance inside the fence at which it counts as breached"),
)

IDENTITY = (
    _spec("SYSID_THISMAV", 1, 1, 255, "", "This vehicle's MAVLink system id", I16),
    _spec("SYSID_MYGCS", 255, 1, 255, "", "System id of the ground station whose heartbeats count for "
          "FS_GCS_ENABLE and whose RC_CHANNELS_OVERRIDE and MANUAL_CONTROL are obeyed (ArduPilot's)", I16),
)

# RC input (RC_CHANNELS_OVERRIDE) and the flight-mode switch (ArduCopter's read_mode_switch).
RADIO = (
    _spec("FLTMODE_CH", 5, 0, 16, "", "RC channel of the flight-mode switch (0 = none): its PWM picks FLTMODE1 "
          "(below 1231) .. FLTMODE6 (1750 and above), held 200 ms", I8),
    *(_spec(f"FLTMODE{k}", 0, 0, 28, "", f"Flight mode (ArduCopter number) of mode-switch position {k}", I8)
      for k in range(1, 7)),
    _spec("RCMAP_ROLL", 1, 1, 16, "", "RC channel of roll (RC_CHANNELS_OVERRIDE)", I8),
    _spec("RCMAP_PITCH", 2, 1, 16, "", "RC channel of pitch", I8),
    _spec("RCMAP_THROTTLE", 3, 1, 16, "", "RC channel of throttle", I8),
    _spec("RCMAP_YAW", 4, 1, 16, "", "RC channel of yaw", I8),
    *(spec for ch in range(1, 17) for spec in (
        _spec(f"RC{ch}_MIN", 1000, 800, 2200, "PWM", f"RC channel {ch} PWM of the stick low, for the sticks of "
              "an override (1000, SITL's: ArduCopter's 1100 would read as not calibrated)", I16),
        _spec(f"RC{ch}_MAX", 2000, 800, 2200, "PWM", f"RC channel {ch} PWM of the stick high (2000, SITL's)", I16),
        _spec(f"RC{ch}_TRIM", 1500, 800, 2200, "PWM", f"RC channel {ch} PWM of the stick centred", I16),
        _spec(f"RC{ch}_REVERSED", 0, 0, 1, "", f"RC channel {ch} reversed (its stick reads the other way)", I8),
        _spec(f"RC{ch}_DZ", 0, 0, 200, "PWM", f"RC channel {ch} dead zone around the centre (compatibility "
              "only)", I16, compat=True),
        _spec(f"RC{ch}_OPTION", 0, 0, 0, "", f"RC channel {ch} auxiliary function (compatibility only; 0 = none)",
              I16, compat=True))),
)

_COMPAT = "; compatibility only (the simulated sensor needs no calibration)"
SETUP = (
    _spec("FRAME_CLASS", 1, 1, 1, "", "Frame class: 1 = quad (the one vfc flies); compatibility only", I8,
          compat=True),
    _spec("FRAME_TYPE", 1, 1, 1, "", "Frame type: 1 = X; compatibility only", I8, compat=True),
    _spec("SIMPLE", 0, 0, 0, "", "Simple-mode bitmask of the mode-switch positions (0: vfc has no simple "
          "mode); compatibility only", I8, compat=True),
    _spec("SUPER_SIMPLE", 0, 0, 0, "", "Super-simple bitmask (0); compatibility only", I8, compat=True),
    *(_spec(f"COMPASS_DEV_ID{n}", dev, dev, dev, "", f"Compass {n or 1} device id (SITL's{'' if dev else ': none'})"
            + _COMPAT, I32, compat=True) for n, dev in (("", 97539), ("2", 0), ("3", 0))),
    *(_spec(f"COMPASS_USE{n}", 1, 0, 1, "", f"Use compass {n or 1}" + _COMPAT, I8, compat=True)
      for n in ("", "2", "3")),
    *(_spec(f"COMPASS_OFS{n}_{axis}", ofs if not n else 0.0, -2000.0, 2000.0, "mGauss",
            f"Compass {n or 1} {axis} offset (SITL's)" + _COMPAT, compat=True)
      for n in ("", "2", "3") for axis, ofs in (("X", 5.0), ("Y", 13.0), ("Z", -18.0))),
    *(_spec(f"INS_ACCOFFS_{axis}", 0.001, -3.5, 3.5, "m/s/s", f"Accelerometer {axis} offset (SITL's calibrated "
            "value)" + _COMPAT, compat=True) for axis in "XYZ"),
    *(_spec(f"INS_ACCSCAL_{axis}", 1.001, 0.8, 1.2, "", f"Accelerometer {axis} scale (SITL's)" + _COMPAT,
            compat=True) for axis in "XYZ"),
)

ALL = CONTROL + NAVIGATION + ARMING + FAILSAFE + IDENTITY + RADIO + SETUP
