"""PX4's names for the vehicle's parameters (``--flavour px4``): data, and the view that serves them.

A PX4-flavoured vehicle flies on the same registry as an ArduPilot-flavoured one; what differs is what it is
called and in which units. This module is that naming, as data:

* ``PX4_NAMED``: PX4 parameters with a counterpart in the registry (PX4 v1.15's name, type INT32 or FLOAT,
  default, range and unit, from PX4-Autopilot's parameter definitions: src/modules/mc_pos_control/*_params.yaml,
  src/modules/navigator/mission_params.yaml, navigator_params.yaml, rtl_params.yaml,
  src/modules/commander/commander_params.yaml, src/modules/mavlink/mavlink_params.c), each converted
  exactly to and from the ArduCopter-named registry parameter it stands for (m against cm, s against ms,
  enumerations value by value). On this flavour the registry's defaults are PX4's, converted
  (``PX4_DEFAULTS``: RTL_RETURN_ALT 60 m is RTL_ALT 6000 cm).
* ``PX4_ACCEPTED_ONLY``: PX4 parameters ground stations and MAVSDK read that have no counterpart here
  (estimator, sensor, battery-percentage, geofence-distance and attitude-gain settings): stored with PX4's
  type and default, listed, set and echoed, read by nothing that flies (``compat``).
* ``HIDDEN_ON_PX4``: the ArduCopter names, not served on this flavour (vfc's own VFC_* and the simulator's
  SIM_* are served in both).

The parameters only PX4's behaviours use (COM_OF_LOSS_T, NAV_RCL_ACT, ...) are registry parameters under
their PX4 names already (the flavour adds them) and are served as they are. ``px4_view`` builds the
:class:`~vfc.param_names.ParamNames` the PARAM protocol, ``--params`` files and ``vfc params --flavour px4``
use.
"""

from __future__ import annotations

from vfc import param_specs
from vfc.param_names import NamedParam, ParamNames
from vfc.params import ParamRegistry, ParamSpec, ParamType, Value

INT = ParamType.INT
_OPEN = 1.0e6   # a bound PX4 does not give (its PARAM_SET checks none)


def _float(name: str, default: float, lo: float, hi: float, units: str, doc: str, compat: bool = False) -> ParamSpec:
    return ParamSpec(name, default, lo, hi, units, doc, compat=compat)


def _int(name: str, default: int, lo: int, hi: int, units: str, doc: str, compat: bool = False) -> ParamSpec:
    return ParamSpec(name, default, lo, hi, units, doc, INT, compat=compat)


def _named(spec: ParamSpec, target: str, factor: float = 1.0, **kw) -> NamedParam:
    return NamedParam(spec, target, factor, **kw)


CM, MS = 100.0, 1000.0   # registry units (cm, cm/s, ms, cdeg) per PX4 unit (m, m/s, s, deg)

PX4_NAMED: tuple[NamedParam, ...] = (
    # mc_pos_control: multicopter_autonomous_params.yaml
    _named(_float("MPC_XY_CRUISE", 5.0, 3.0, 20.0, "m/s", "Horizontal speed in missions, Hold repositions "
                  "and Return (WPNAV_SPEED)"), "WPNAV_SPEED", CM),
    _named(_float("MPC_Z_V_AUTO_UP", 3.0, 0.5, 8.0, "m/s", "Climb speed in autonomous modes (WPNAV_SPEED_UP)"),
           "WPNAV_SPEED_UP", CM),
    _named(_float("MPC_Z_V_AUTO_DN", 1.5, 0.5, 4.0, "m/s", "Descent speed in autonomous modes "
                  "(WPNAV_SPEED_DN)"), "WPNAV_SPEED_DN", CM),
    _named(_float("MPC_ACC_HOR", 3.0, 2.0, 15.0, "m/s^2", "Horizontal acceleration in autonomous modes "
                  "(WPNAV_ACCEL)"), "WPNAV_ACCEL", CM),
    _named(_float("MPC_JERK_AUTO", 4.0, 1.0, 80.0, "m/s^3", "Jerk limit in autonomous modes (WPNAV_JERK)"),
           "WPNAV_JERK"),
    _named(_float("MPC_YAWRAUTO_MAX", 60.0, 5.0, 360.0, "deg/s", "Largest yaw rate in autonomous modes "
                  "(ATC_SLEW_YAW)"), "ATC_SLEW_YAW", CM),
    _named(_int("MPC_YAW_MODE", 0, 0, 5, "", "Heading in autonomous modes: 0 towards the waypoint, 3 along the "
                "trajectory, 5 fixed (WP_YAW_BEHAVIOR 1, 3, 0; 1, 2 and 4 have no equivalent)"),
           "WP_YAW_BEHAVIOR", values=((0, 1), (0, 2), (3, 3), (5, 0))),
    # multicopter_position_control_limits_params.yaml, multicopter_position_mode_params.yaml
    _named(_float("MPC_Z_VEL_MAX_UP", 3.0, 0.5, 8.0, "m/s", "Climb rate at full stick (PILOT_SPEED_UP)"),
           "PILOT_SPEED_UP", CM),
    _named(_float("MPC_Z_VEL_MAX_DN", 1.5, 0.5, 4.0, "m/s", "Descent rate at full stick (PILOT_SPEED_DN)"),
           "PILOT_SPEED_DN", CM),
    _named(_float("MPC_TILTMAX_AIR", 45.0, 20.0, 89.0, "deg", "Largest tilt in flight (ANGLE_MAX)"),
           "ANGLE_MAX", CM),
    _named(_float("MPC_VEL_MANUAL", 10.0, 3.0, 20.0, "m/s", "Largest horizontal speed from the sticks in "
                  "Position mode (LOIT_SPEED)"), "LOIT_SPEED", CM),
    _named(_float("MPC_MAN_Y_MAX", 150.0, 0.0, 400.0, "deg/s", "Yaw rate at full yaw stick (PILOT_Y_RATE)"),
           "PILOT_Y_RATE"),
    # multicopter_takeoff_land_params.yaml
    _named(_float("MPC_LAND_SPEED", 0.7, 0.6, _OPEN, "m/s", "Descent speed of a landing's last stage "
                  "(LAND_SPEED)"), "LAND_SPEED", CM),
    _named(_float("MPC_LAND_ALT2", 5.0, 0.0, 122.0, "m", "Altitude below which a landing descends at "
                  "MPC_LAND_SPEED (LAND_ALT_LOW)"), "LAND_ALT_LOW", CM),
    # navigator: mission_params.yaml, navigator_params.yaml, rtl_params.yaml
    _named(_float("MIS_TAKEOFF_ALT", 2.5, 0.0, _OPEN, "m", "Takeoff altitude above home when a takeoff gives "
                  "none (PILOT_TKOFF_ALT)"), "PILOT_TKOFF_ALT", CM, zero=2.5),
    _named(_float("NAV_ACC_RAD", 10.0, 0.05, 200.0, "m", "Acceptance radius of a waypoint that gives none "
                  "(WPNAV_RADIUS)"), "WPNAV_RADIUS", CM),
    _named(_float("RTL_RETURN_ALT", 60.0, 0.0, _OPEN, "m", "Altitude above home Return climbs to before it "
                  "returns (RTL_ALT)"), "RTL_ALT", CM),
    _named(_float("RTL_LAND_DELAY", 0.0, -1.0, _OPEN, "s", "Hover over home before Return lands (RTL_LOIT_TIME; "
                  "-1, never land, has no equivalent)"), "RTL_LOIT_TIME", MS),
    # commander: commander_params.yaml
    _named(_int("NAV_DLL_ACT", 0, 0, 6, "", "Data link (ground station) loss: 0 disabled, 1 Hold, 2 Return, "
                "3 Land (FS_GCS_ENABLE; 5 Terminate and 6 Disarm have no equivalent)"), "FS_GCS_ENABLE",
           values=((0, 0), (1, 7), (2, 1), (3, 5), (2, 2), (2, 3), (3, 4), (2, 6))),
    _named(_int("COM_DL_LOSS_T", 10, 5, 300, "s", "Data link silence that counts as lost (FS_GCS_TIMEOUT)"),
           "FS_GCS_TIMEOUT"),
    _named(_float("COM_DISARM_PRFLT", 10.0, -_OPEN, _OPEN, "s", "Disarm this long after arming without a "
                  "takeoff, and after landing (DISARM_DELAY, whole seconds; 0 never)"), "DISARM_DELAY"),
    # mavlink: mavlink_params.c
    _named(_int("MAV_SYS_ID", 1, 1, 255, "", "This vehicle's MAVLink system id, from the next start "
                "(SYSID_THISMAV)"), "SYSID_THISMAV"),
)

_NO_EFFECT = "; accepted for compatibility only (stored and echoed, no effect here)"


def _accepted(spec: ParamSpec) -> ParamSpec:
    return ParamSpec(spec.name, spec.default, spec.min, spec.max, spec.units, spec.description + _NO_EFFECT,
                     spec.type, compat=True)


# PX4's parameters that PX4 ground stations and MAVSDK read, with PX4's defaults, that nothing here acts on.
PX4_ACCEPTED_ONLY: tuple[ParamSpec, ...] = tuple(_accepted(s) for s in (
    _int("SYS_AUTOSTART", 4001, 0, 9999999, "", "Airframe (4001: PX4 SITL's gz_x500 quadrotor)"),
    _int("SYS_AUTOCONFIG", 0, 0, 2, "", "Reset parameters to the airframe's defaults at the next start"),
    _int("EKF2_EN", 1, 0, 1, "", "EKF2 estimator on"),
    _int("EKF2_HGT_REF", 1, 0, 3, "", "Height reference: 0 barometer, 1 GNSS, 2 range finder, 3 vision"),
    _int("EKF2_GPS_CTRL", 7, 0, 15, "", "GNSS aiding (bitmask): 1 position, 2 altitude, 4 velocity, 8 yaw"),
    _int("EKF2_BARO_CTRL", 1, 0, 1, "", "Barometer height aiding"),
    _int("EKF2_MAG_TYPE", 0, 0, 6, "", "Magnetometer fusion: 0 automatic"),
    _int("EKF2_EV_CTRL", 0, 0, 15, "", "External vision aiding (bitmask)"),
    _int("SENS_BOARD_ROT", 0, 0, 40, "", "Board rotation"),
    _float("SENS_BOARD_X_OFF", 0.0, -_OPEN, _OPEN, "deg", "Board roll offset"),
    _float("SENS_BOARD_Y_OFF", 0.0, -_OPEN, _OPEN, "deg", "Board pitch offset"),
    _float("SENS_BOARD_Z_OFF", 0.0, -_OPEN, _OPEN, "deg", "Board yaw offset"),
    _int("COM_RC_IN_MODE", 3, 0, 8, "", "Manual control source: 3 RC or MAVLink, the first valid one"),
    _int("COM_ARM_WO_GPS", 1, 0, 2, "", "Arming without GNSS: 1 allowed with a warning"),
    _float("COM_DISARM_LAND", 2.0, -_OPEN, _OPEN, "s", "Disarm this long after landing (here COM_DISARM_PRFLT "
           "covers both)"),
    _float("COM_FAIL_ACT_T", 5.0, 0.0, 25.0, "s", "Hold before a failsafe's action"),
    _int("COM_LOW_BAT_ACT", 0, 0, 3, "", "Battery failsafe action (the percentage thresholds below)"),
    _float("BAT_LOW_THR", 0.15, 0.12, 0.5, "", "Low battery, fraction of the charge"),
    _float("BAT_CRIT_THR", 0.07, 0.05, 0.25, "", "Critical battery, fraction of the charge"),
    _float("BAT_EMERGEN_THR", 0.05, 0.03, 0.1, "", "Emergency battery, fraction of the charge"),
    _int("GF_ACTION", 2, 0, 5, "", "Geofence breach action: 0 none, 1 warning, 2 Hold, 3 Return, 4 Terminate, "
         "5 Land"),
    _float("GF_MAX_HOR_DIST", 0.0, 0.0, 10000.0, "m", "Largest horizontal distance from home (0: none)"),
    _float("GF_MAX_VER_DIST", 0.0, 0.0, 10000.0, "m", "Largest vertical distance from home (0: none)"),
    _float("RTL_DESCEND_ALT", 30.0, 0.0, _OPEN, "m", "Altitude Return descends to over home before the delay"),
    _int("RTL_TYPE", 0, 0, 6, "", "Return destination and path: 0 straight to home"),
    _int("RTL_CONE_ANG", 45, 0, 90, "deg", "Half-angle of the return altitude cone"),
    _float("MPC_TKO_SPEED", 1.5, 1.0, 5.0, "m/s", "Takeoff climb rate (here MPC_Z_V_AUTO_UP)"),
    _float("MPC_LAND_ALT1", 10.0, 0.0, 122.0, "m", "Altitude below which a landing starts to slow"),
    _float("NAV_MC_ALT_RAD", 0.8, 0.05, 200.0, "m", "Altitude acceptance radius of a waypoint"),
    _float("MC_ROLL_P", 6.5, 0.0, 12.0, "1/s", "Roll angle P gain (vfc's attitude law: VFC_ATT_RP_P)"),
    _float("MC_PITCH_P", 6.5, 0.0, 12.0, "1/s", "Pitch angle P gain (vfc's attitude law: VFC_ATT_RP_P)"),
    _float("MC_YAW_P", 2.8, 0.0, 5.0, "1/s", "Yaw angle P gain (vfc's attitude law: VFC_ATT_Y_P)"),
))

HIDDEN_ON_PX4: frozenset[str] = frozenset(s.name for s in param_specs.ALL if not s.name.startswith("VFC_"))
"""The registry's ArduCopter names: not served on the PX4 flavour (PX4's names stand for them)."""


def _defaults() -> dict[str, Value]:
    """Registry parameter -> its default on this flavour: each named parameter's PX4 default, converted."""
    specs = {s.name: s for s in param_specs.ALL}
    return {n.target: n.to_target(n.spec.default, specs[n.target]) for n in PX4_NAMED}


PX4_DEFAULTS: dict[str, Value] = _defaults()
"""Registry parameter -> PX4's default for it (RTL_ALT 6000 cm: RTL_RETURN_ALT 60 m)."""


def px4_view(registry: ParamRegistry, ranged: bool = True) -> ParamNames:
    """``registry`` under PX4's names (``ranged`` False: a value outside a PX4 name's documented range is
    taken, as PX4's PARAM_SET takes it, when the registry parameter it sets can hold it)."""
    return ParamNames(registry, PX4_NAMED, HIDDEN_ON_PX4, ranged=ranged)
