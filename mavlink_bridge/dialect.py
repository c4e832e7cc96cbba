"""The dialect in one place: identity, mode numbering, mission sequence numbering, parameter encoding and
names, capability bits, default links, and the few protocol behaviours that differ (a ``Flavour``).

``ARDUPILOT`` makes the vehicle look like ArduCopter on the wire, so pymavlink's mode mapping, MAVProxy,
QGroundControl's and MAVSDK's ArduPilot support work unchanged. ``PX4`` makes the same vehicle look like PX4
(``--flavour px4``): px4_custom_mode.h mode numbers, missions numbered from the first real item, byte-wise
parameter values, PX4's parameter names for the settings PX4 clients read, PX4 SITL's default ports; its
behaviours (command semantics, OFFBOARD, mission reporting) are ``mavlink_bridge.px4.Px4Flavour``. One
vehicle core under both: every PX4 mode is one of the vehicle's modes, every PX4 parameter one of its
settings (an alias with PX4's units) or one only the PX4 behaviours use.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mav

from mavlink_bridge.flavour import Flavour
from mavlink_bridge.px4 import Px4Flavour
from mavlink_bridge.px4_modes import PX4_ACCEPTED, PX4_MODE_NAMES, PX4_MODES, PX4_STANDARD_MODES, PX4_UNSUPPORTED
from vfc.param_names import NamedParam
from vfc.params import ParamSpec, ParamType
from vfc.px4_params import HIDDEN_ON_PX4, PX4_ACCEPTED_ONLY, PX4_DEFAULTS, PX4_NAMED
from vfc.rc_input import ARDUCOPTER_MODE_NUMBERS
from vfc.types import Mode

if TYPE_CHECKING:
    from mavlink_bridge.bridge import MavlinkBridge

# ArduCopter's custom_mode numbers (ArduCopter/mode.h), the ones FLTMODE1..6 hold too.
ARDUCOPTER_MODES: dict[Mode, int] = ARDUCOPTER_MODE_NUMBERS
# Modes ArduCopter has that this vehicle does not fly (asking for them is refused with a reason).
ARDUCOPTER_UNSUPPORTED = {1: "ACRO", 7: "CIRCLE", 11: "DRIFT", 13: "SPORT", 14: "FLIP", 15: "AUTOTUNE",
                          18: "THROW", 19: "AVOID_ADSB", 20: "GUIDED_NOGPS", 21: "SMART_RTL",
                          22: "FLOWHOLD", 23: "FOLLOW", 24: "ZIGZAG", 25: "SYSTEMID", 26: "AUTOROTATE",
                          27: "AUTO_RTL", 28: "TURTLE"}

_AUTO_MODES = {Mode.AUTO, Mode.GUIDED, Mode.RTL, Mode.LAND, Mode.BRAKE}
INT = ParamType.INT

# Settings only the PX4 behaviours use (mavlink_bridge.px4); the composition root adds them to the registry
# of a PX4-flavoured vehicle, so they are logged and re-simulated like every other parameter. The CAL_*
# device ids and SYS_HITL are what PX4 clients read to decide the sensors are calibrated (the simulated
# ones need no calibration): fixed values, as PX4 SITL's.
PX4_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("COM_OF_LOSS_T", 1.0, 0.0, 60.0, "s", "Time without an OFFBOARD setpoint stream (below 2 Hz) "
              "before the COM_OBL_RC_ACT action"),
    ParamSpec("COM_OBL_RC_ACT", 0, 0, 7, "", "OFFBOARD setpoints lost: 0 Position, 1 Altitude, 2 Stabilized, "
              "3 Return, 4 Land, 5 Hold, 6 Terminate, 7 Disarm", INT),
    ParamSpec("MPC_XY_VEL_MAX", 12.0, 0.5, 20.0, "m/s", "Largest horizontal speed a setpoint, reposition or "
              "speed change may ask for"),
    ParamSpec("NAV_RCL_ACT", 2, 0, 6, "", "Pilot input (MANUAL_CONTROL, RC override) lost in a manual mode: "
              "0 disabled, 1 Hold, 2 Return, 3 Land, 5 Terminate, 6 Lockdown", INT),
    ParamSpec("COM_RC_LOSS_T", 0.5, 0.0, 35.0, "s", "Pilot input silence that counts as lost"),
    ParamSpec("MC_ORBIT_RAD_MAX", 1000.0, 1.0, 10000.0, "m", "Largest radius of an orbit (DO_ORBIT)"),
    ParamSpec("MC_ORBIT_YAW_MOD", 0, 0, 4, "", "Orbit heading when DO_ORBIT gives none: 0 front to centre, "
              "1 initial heading, 2 uncontrolled, 3 front tangent to the circle, 4 RC controlled", INT),
    ParamSpec("SYS_FAILURE_EN", 0, 0, 1, "", "1: MAV_CMD_INJECT_FAILURE is obeyed (SITL failure injection)", INT),
    ParamSpec("MIS_DIST_1WP", 900.0, 0.0, 10000.0, "m", "A mission whose first waypoint is this far from the "
              "vehicle or farther cannot be flown (0: no check)"),
    ParamSpec("CAL_GYRO0_ID", 1310988, 1310988, 1310988, "", "Gyro 0 device id (simulated, calibrated)", INT),
    ParamSpec("CAL_ACC0_ID", 1310988, 1310988, 1310988, "", "Accelerometer 0 device id (simulated, "
              "calibrated)", INT),
    ParamSpec("CAL_MAG0_ID", 197388, 197388, 197388, "", "Magnetometer 0 device id (simulated, calibrated)", INT),
    ParamSpec("SYS_HITL", 0, 0, 0, "", "Hardware in the loop: 0 (this is software in the loop)", INT),
)


def _version(major: int, minor: int, patch: int, kind: int = mav.FIRMWARE_VERSION_TYPE_OFFICIAL) -> int:
    return (major << 24) | (minor << 16) | (patch << 8) | kind


@dataclass(frozen=True)
class Dialect:
    """How this vehicle presents itself on the wire.

    Attributes:
        name: flavour name (``--flavour``).
        autopilot: HEARTBEAT.autopilot (MAV_AUTOPILOT).
        vehicle_type: HEARTBEAT.type (MAV_TYPE).
        modes: vfc mode -> custom_mode it is reported as.
        unsupported_modes: custom_mode -> name of the autopilot's modes this vehicle does not fly.
        home_is_item_zero: mission item 0 is home (ArduPilot) or the first real item (PX4).
        param_encoding_bit: the one parameter-encoding capability bit advertised (C cast or byte-wise), and
            the encoding PARAM_VALUE and PARAM_SET use.
        flight_sw_version: AUTOPILOT_VERSION.flight_sw_version (the version whose behaviour this copies).
        accepted_modes: custom_mode -> vfc mode for requests (None: the inverse of ``modes``).
        mode_names: custom_mode -> name (AVAILABLE_MODES).
        standard_modes: custom_mode -> MAV_STANDARD_MODE.
        param_aliases: this autopilot's names for registry parameters (``vfc.param_names``), served instead
            of the ``param_hidden`` registry names.
        extra_params: parameters only this flavour's behaviours use (the composition root adds them).
        default_home: lat, lon, alt AMSL, heading deg this autopilot's SITL boots at without ``--home``.
        param_defaults: registry parameter -> this autopilot's default, where it differs from ArduCopter's.
        flavour: builds the behaviours (``Flavour`` subclass or factory taking the bridge).
        param_set_unranged: PARAM_SET stores a value outside the documented range (ArduPilot's
            ``handle_param_set`` checks none), not only inside it.
        param_echo_no_index: a PARAM_VALUE answering a read by name or announcing a change carries
            param_index 65535 (ArduPilot's -1, GCS_Param.cpp), not the parameter's index.
        param_int_widths: integer parameters travel as INT8/INT16/INT32 by their storage width (ArduPilot's
            AP_Int8/16/32), not all as INT32 (PX4's).
        param_hidden: registry parameters not served under their own names (``param_aliases`` stand for them).
        param_file: MAVLink FTP serves ``@PARAM/param.pck`` (ArduPilot's packed parameter file; PX4 has none).
    """

    name: str
    autopilot: int
    vehicle_type: int
    modes: dict[Mode, int]
    unsupported_modes: dict[int, str]
    home_is_item_zero: bool
    param_encoding_bit: int
    flight_sw_version: int
    accepted_modes: dict[int, Mode] | None = None
    mode_names: dict[int, str] = field(default_factory=dict)
    standard_modes: dict[int, int] = field(default_factory=dict)
    param_aliases: tuple[NamedParam, ...] = ()
    extra_params: tuple[ParamSpec, ...] = ()
    default_home: tuple[float, float, float, float] = (-35.363261, 149.165230, 584.0, 353.0)   # SITL's CMAC
    param_defaults: dict[str, float] = field(default_factory=dict)
    flavour: Callable[[MavlinkBridge], Flavour] = Flavour
    param_set_unranged: bool = False
    param_echo_no_index: bool = False
    param_int_widths: bool = False
    param_hidden: frozenset[str] = frozenset()
    param_file: bool = True

    def custom_mode(self, mode: Mode) -> int:
        """custom_mode number of a vfc mode."""
        return self.modes[mode]

    def mode_from_custom(self, custom_mode: int) -> Mode | None:
        """vfc mode of a requested custom_mode number (None if this dialect has no such mode)."""
        if self.accepted_modes is not None:
            return self.accepted_modes.get(custom_mode)
        for mode, number in self.modes.items():
            if number == custom_mode:
                return mode
        return None

    @property
    def bytewise_params(self) -> bool:
        """PARAM_VALUE/PARAM_SET carry an integer parameter's bytes in the float field (PX4), not its value."""
        return self.param_encoding_bit == mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE

    def base_mode(self, mode: Mode, armed: bool) -> int:
        """HEARTBEAT.base_mode flags of a mode table (PX4's: GUIDED in the automatic modes, AUTO in a
        mission; ArduCopter's depend on more than the mode: ``Flavour.base_mode``)."""
        flags = (mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
                 | mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED)
        if mode in _AUTO_MODES:
            flags |= mav.MAV_MODE_FLAG_GUIDED_ENABLED
        if mode is Mode.AUTO:
            flags |= mav.MAV_MODE_FLAG_AUTO_ENABLED
        if armed:
            flags |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        return flags

    @property
    def capabilities(self) -> int:
        """AUTOPILOT_VERSION.capabilities: only what the vehicle really does."""
        return (mav.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                | mav.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY | mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | mav.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET | mav.MAV_PROTOCOL_CAPABILITY_FTP
                | self.param_encoding_bit)


ARDUPILOT = Dialect(
    name="ardupilot",
    autopilot=mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
    vehicle_type=mav.MAV_TYPE_QUADROTOR,
    modes=ARDUCOPTER_MODES,
    unsupported_modes=ARDUCOPTER_UNSUPPORTED,
    home_is_item_zero=True,
    param_encoding_bit=mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST,
    # ArduCopter 4.5.0: the behaviour copied (ground stations pick features by this version).
    flight_sw_version=_version(4, 5, 0),
    param_set_unranged=True,
    param_echo_no_index=True,
    param_int_widths=True,
)


PX4 = Dialect(
    name="px4",
    autopilot=mav.MAV_AUTOPILOT_PX4,
    vehicle_type=mav.MAV_TYPE_QUADROTOR,
    modes=PX4_MODES,
    unsupported_modes=PX4_UNSUPPORTED,
    home_is_item_zero=False,
    param_encoding_bit=mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
    # PX4 1.15.0: the behaviour copied (QGroundControl warns below 1.4.1 and picks features by it).
    flight_sw_version=_version(1, 15, 0),
    accepted_modes=PX4_ACCEPTED,
    mode_names=PX4_MODE_NAMES,
    standard_modes=PX4_STANDARD_MODES,
    param_aliases=PX4_NAMED,
    param_hidden=HIDDEN_ON_PX4,
    param_file=False,
    extra_params=PX4_PARAMS + PX4_ACCEPTED_ONLY,
    # PX4 SITL's PX4_HOME_LAT/LON/ALT (Tools/simulation: Zurich, 488 m), facing north.
    default_home=(47.397742, 8.545594, 488.0, 0.0),
    param_defaults=PX4_DEFAULTS,   # PX4's defaults of the PX4 names, converted (RTL_RETURN_ALT 60 m: RTL_ALT 6000)
    flavour=Px4Flavour,
)

DIALECTS: dict[str, Dialect] = {d.name: d for d in (ARDUPILOT, PX4)}
"""The flavours by ``--flavour`` name."""


def dialect_named(name: str) -> Dialect:
    """The dialect of a ``--flavour`` name (ValueError naming the valid ones)."""
    try:
        return DIALECTS[name]
    except KeyError:
        raise ValueError(f"--flavour: unknown flavour {name!r}; valid: {', '.join(DIALECTS)}") from None
