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

from mavlink_bridge.commands import RESULTS
from vfc import __version__
from vfc.mission.executor import MissionState
from vfc.mission.items import Cmd
from vfc.param_names import NamedParam
from vfc.params import ParamSpec, ParamType
from vfc.px4_params import HIDDEN_ON_PX4, PX4_ACCEPTED_ONLY, PX4_DEFAULTS, PX4_NAMED
from vfc.rc_input import ARDUCOPTER_MODE_NUMBERS
from vfc.types import CommandResult, Event, LandedState, Mode, Result, VehicleStatus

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
# The mission items whose verify function in ArduCopter/mode_auto.cpp says "Reached command #N".
_REACHED_TEXT_COMMANDS = {Cmd.NAV_WAYPOINT, Cmd.NAV_SPLINE_WAYPOINT, Cmd.NAV_LOITER_TIME}
# The modes that run ArduCopter's horizontal position controller (pos_control NE) in flight.
_POSITION_MODES = {Mode.AUTO, Mode.GUIDED, Mode.RTL, Mode.LAND, Mode.BRAKE, Mode.LOITER}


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


class Flavour:
    """The protocol behaviours a dialect may change, as hooks the bridge calls; this base is ArduPilot's.

    Args:
        bridge: the bridge it behaves for (its vehicle, its senders).
    """

    def __init__(self, bridge: MavlinkBridge) -> None:
        self.bridge = bridge

    @property
    def vehicle(self):
        """The vehicle (it changes after a reboot)."""
        return self.bridge.vehicle

    def attach(self) -> None:
        """The bridge speaks for a (new) simulation: set what the flavour needs of it."""

    def command_handlers(self) -> dict[int, Callable]:
        """COMMAND_LONG/INT handlers that replace the common ones (command id -> handler(command, peer))."""
        return {}

    def custom_mode(self, status: VehicleStatus) -> int:
        """HEARTBEAT.custom_mode of the vehicle now."""
        return self.bridge.dialect.custom_mode(status.mode)

    def base_mode(self, status: VehicleStatus) -> int:
        """HEARTBEAT.base_mode as ArduCopter's (GCS_MAVLink_Copter.cpp ``base_mode``): STABILIZE, MANUAL_INPUT
        and CUSTOM_MODE always; GUIDED while the horizontal position controller runs (flying in a position
        mode); SAFETY_ARMED when armed; never AUTO_ENABLED."""
        flags = (mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
                 | mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED)
        if status.armed and status.landed_state is not LandedState.ON_GROUND and status.mode in _POSITION_MODES:
            flags |= mav.MAV_MODE_FLAG_GUIDED_ENABLED
        if status.armed:
            flags |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        return flags

    def system_status(self, status: VehicleStatus) -> int:
        """HEARTBEAT.system_status as ArduCopter's ``vehicle_system_status``: CRITICAL while any failsafe is
        on, STANDBY while landed (armed or not), else ACTIVE."""
        if status.failsafes:
            return mav.MAV_STATE_CRITICAL
        if status.landed_state is LandedState.ON_GROUND:
            return mav.MAV_STATE_STANDBY
        return mav.MAV_STATE_ACTIVE

    def battery_cells(self, voltage: float, cells: int) -> tuple[list[int], int, int]:
        """BATTERY_STATUS (voltages [mV], battery_function, type) as ArduPilot's ``send_battery_status`` for
        a monitor without per-cell sensing (BATT_MONITOR 4, voltage and current): the pack voltage in
        cell 0 (the rest in the next cells past 65.534 V), the other cells UINT16_MAX; function and type
        UNKNOWN."""
        volts: list[int] = []
        rest = voltage * 1000.0
        for _ in range(10):
            volts.append(0xFFFF if rest < 1.0 else int(min(rest, 65534.0)))
            rest -= 65534.0
        return volts, mav.MAV_BATTERY_FUNCTION_UNKNOWN, mav.MAV_BATTERY_TYPE_UNKNOWN

    def set_mode(self, custom: int) -> CommandResult:
        """Switch to the mode numbered ``custom`` in this dialect (SET_MODE, DO_SET_MODE). ArduCopter answers
        FAILED for every refusal, an unknown mode or one that cannot be entered now (GCS_Common.cpp
        ``_set_mode_common``: "often we should be returning DENIED rather than FAILED")."""
        dialect = self.bridge.dialect
        mode = dialect.mode_from_custom(custom)
        if mode is None:
            name = dialect.unsupported_modes.get(custom)
            why = f"mode {name} ({custom}) is not supported" if name else f"unknown mode {custom}"
            self.bridge.statustext(mav.MAV_SEVERITY_WARNING, f"Mode change failed: {why}")
            return CommandResult(Result.FAILED, why)
        r = self.vehicle.set_mode(mode)
        return r if r.ok else CommandResult(Result.FAILED, r.reason)

    def handle_set_mode(self, msg, peer) -> None:
        """The SET_MODE message: as ArduPilot's ``handle_set_mode``, the mode is set as DO_SET_MODE sets it
        (custom modes only: DENIED without MAV_MODE_FLAG_CUSTOM_MODE_ENABLED) and answered with a
        COMMAND_ACK whose command is the message id, 11 (GCS_Common.cpp)."""
        if msg.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            result = self.set_mode(msg.custom_mode)
        else:
            result = CommandResult(Result.DENIED, "only custom modes are supported")
        self.bridge.send(mav.MAVLink_command_ack_message(mav.MAVLINK_MSG_ID_SET_MODE, RESULTS[result.result], 0, 0,
                                                         msg.get_srcSystem(), msg.get_srcComponent()), peer)

    def is_my_gcs(self, msg) -> bool:
        """Whether a HEARTBEAT (or, ArduPilot, pilot input) is from this vehicle's ground station, the one
        whose silence the GCS failsafe counts: ArduPilot's ``handle_heartbeat`` counts system SYSID_MYGCS
        only (GCS_Common.cpp: ``msg.sysid == sysid_my_gcs()``)."""
        return msg.get_srcSystem() == int(self.vehicle.params["SYSID_MYGCS"])

    def obeys_pilot(self, msg) -> bool:
        """Whether MANUAL_CONTROL / RC_CHANNELS_OVERRIDE from this sender is obeyed: ArduPilot takes them only
        from SYSID_MYGCS ("Only accept control from our gcs", GCS_Common.cpp ``handle_rc_channels_override``,
        GCS_MAVLink_Copter.cpp MANUAL_CONTROL)."""
        return self.is_my_gcs(msg)

    def accept_setpoint(self, now: float) -> bool:
        """A position, velocity or attitude setpoint arrived at wall time ``now``: fly it? (ArduCopter: in
        GUIDED.)"""
        return self.vehicle.fc.mode is Mode.GUIDED

    def pilot_input(self, now: float) -> None:
        """MANUAL_CONTROL or RC_CHANNELS_OVERRIDE arrived at wall time ``now``."""

    def limit_velocity(self, velocity: tuple[float, float, float]) -> tuple[float, float, float]:
        """A velocity setpoint (ENU, m/s) as the vehicle will fly it."""
        return velocity

    def on_event(self, ev: Event) -> bool:
        """A controller event: True when the flavour has told the peers (else it becomes a STATUSTEXT).
        ArduPilot: a reached mission item is MISSION_ITEM_REACHED k (wire seq), and for a waypoint, spline
        waypoint or timed loiter also "Reached command #k" (the verify functions of ArduCopter/mode_auto.cpp
        that send it)."""
        if ev.kind == "param":   # ArduPilot announces a change by PARAM_VALUE only, no text
            return True
        if ev.kind != "mission_reached" or ev.index < 0:
            return False
        seq = ev.index + self.bridge.mission_seq_offset
        items = self.vehicle.fc.mission.items
        if ev.index < len(items) and items[ev.index].command in _REACHED_TEXT_COMMANDS:
            self.bridge.statustext(int(ev.severity), f"Reached command #{seq}")
        self.bridge.broadcast(mav.MAVLink_mission_item_reached_message(seq))
        return True

    def mission_current(self, status: VehicleStatus) -> tuple[int, int, int, int]:
        """MISSION_CURRENT (seq, total, mission_state, mission_mode) as ArduPilot's ``send_mission_current``
        (GCS_Common.cpp): total the items without home; state NO_MISSION, NOT_STARTED (stopped), ACTIVE,
        PAUSED (DO_PAUSE_CONTINUE, GCS_MAVLink_Copter.cpp) or COMPLETE; mode 1 in AUTO (the mode flies the
        mission), else 0."""
        off = self.bridge.mission_seq_offset
        seq = max(0, status.mission_current) + off if status.mission_count else 0
        runner = self.vehicle.fc.mission_runner
        if not status.mission_count:
            state = mav.MISSION_STATE_NO_MISSION
        elif runner.paused:
            state = mav.MISSION_STATE_PAUSED
        else:
            state = {MissionState.RUNNING: mav.MISSION_STATE_ACTIVE, MissionState.COMPLETE:
                     mav.MISSION_STATE_COMPLETE}.get(runner.executor.state, mav.MISSION_STATE_NOT_STARTED)
        return seq, status.mission_count, state, int(status.mode is Mode.AUTO)

    def pump(self, now: float) -> None:
        """Once per bridge round (wall time ``now``), after the incoming messages."""

    def send_banner(self, peer) -> None:
        """The firmware banner a PARAM_REQUEST_LIST gets first, to the asking peer (GCS_Param.cpp
        ``handle_param_request_list``: ``send_banner()``): the firmware string "ArduCopter V4.5.0 (vfc
        VERSION)" (ArduPilot's git hash in the parentheses) and the frame, "Frame: QUAD/X" (ArduCopter's
        ``GCS_MAVLINK_Copter::send_banner``)."""
        v = self.bridge.dialect.flight_sw_version
        version = f"V{v >> 24}.{(v >> 16) & 0xFF}.{(v >> 8) & 0xFF}"
        for text in (f"ArduCopter {version} (vfc {__version__})", "Frame: QUAD/X"):
            self.bridge.send(mav.MAVLink_statustext_message(mav.MAV_SEVERITY_INFO, text.encode("ascii"), 0, 0), peer)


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


def _px4_flavour(bridge: MavlinkBridge) -> Flavour:
    from mavlink_bridge.px4 import Px4Flavour  # the behaviours need the dialect tables above

    return Px4Flavour(bridge)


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
    flavour=_px4_flavour,
)

DIALECTS: dict[str, Dialect] = {d.name: d for d in (ARDUPILOT, PX4)}
"""The flavours by ``--flavour`` name."""


def dialect_named(name: str) -> Dialect:
    """The dialect of a ``--flavour`` name (ValueError naming the valid ones)."""
    try:
        return DIALECTS[name]
    except KeyError:
        raise ValueError(f"--flavour: unknown flavour {name!r}; valid: {', '.join(DIALECTS)}") from None
