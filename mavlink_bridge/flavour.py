"""``Flavour``: the protocol behaviours a dialect may change, as hooks the bridge calls; this base is
ArduPilot's (``mavlink_bridge.px4.Px4Flavour`` is PX4's)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mav

from mavlink_bridge.commands import RESULTS
from vfc import __version__
from vfc.mission.executor import MissionState
from vfc.mission.items import Cmd
from vfc.snapshot import VehicleSnapshot
from vfc.types import CommandResult, Event, LandedState, Mode, Result

if TYPE_CHECKING:
    from mavlink_bridge.bridge import MavlinkBridge
    from vfc.vehicle import Vehicle

# The mission items whose verify function in ArduCopter/mode_auto.cpp says "Reached command #N".
_REACHED_TEXT_COMMANDS = {Cmd.NAV_WAYPOINT, Cmd.NAV_SPLINE_WAYPOINT, Cmd.NAV_LOITER_TIME}
# The modes that run ArduCopter's horizontal position controller (pos_control NE) in flight.
_POSITION_MODES = {Mode.AUTO, Mode.GUIDED, Mode.RTL, Mode.LAND, Mode.BRAKE, Mode.LOITER}


class Flavour:
    """The protocol behaviours a dialect may change, as hooks the bridge calls; this base is ArduPilot's.

    Args:
        bridge: the bridge it behaves for (its vehicle, its senders).
    """

    every_round = False   # ``pump`` has work in every bridge round (ArduPilot's has none: rounds may be skipped)

    def __init__(self, bridge: MavlinkBridge) -> None:
        self.bridge = bridge

    @property
    def vehicle(self) -> Vehicle:
        """The vehicle (it changes after a reboot)."""
        return self.bridge.vehicle

    def attach(self) -> None:
        """The bridge speaks for a (new) simulation: set what the flavour needs of it."""

    def command_handlers(self) -> dict[int, Callable]:
        """COMMAND_LONG/INT handlers that replace the common ones (command id -> handler(command, peer))."""
        return {}

    def custom_mode(self, status: VehicleSnapshot) -> int:
        """HEARTBEAT.custom_mode of the vehicle now."""
        return self.bridge.dialect.custom_mode(status.mode)

    def base_mode(self, status: VehicleSnapshot) -> int:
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

    def system_status(self, status: VehicleSnapshot) -> int:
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
        return self.vehicle.snapshot().mode is Mode.GUIDED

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
        items = self.vehicle.mission.items
        if ev.index < len(items) and items[ev.index].command in _REACHED_TEXT_COMMANDS:
            self.bridge.statustext(int(ev.severity), f"Reached command #{seq}")
        self.bridge.broadcast(mav.MAVLink_mission_item_reached_message(seq))
        return True

    def mission_current(self, status: VehicleSnapshot) -> tuple[int, int, int, int]:
        """MISSION_CURRENT (seq, total, mission_state, mission_mode) as ArduPilot's ``send_mission_current``
        (GCS_Common.cpp): total the items without home; state NO_MISSION, NOT_STARTED (stopped), ACTIVE,
        PAUSED (DO_PAUSE_CONTINUE, GCS_MAVLink_Copter.cpp) or COMPLETE; mode 1 in AUTO (the mode flies the
        mission), else 0."""
        off = self.bridge.mission_seq_offset
        seq = max(0, status.mission_current) + off if status.mission_count else 0
        if not status.mission_count:
            state = mav.MISSION_STATE_NO_MISSION
        elif status.mission_paused:
            state = mav.MISSION_STATE_PAUSED
        else:
            state = {MissionState.RUNNING: mav.MISSION_STATE_ACTIVE, MissionState.COMPLETE:
                     mav.MISSION_STATE_COMPLETE}.get(status.mission_state, mav.MISSION_STATE_NOT_STARTED)
        return seq, status.mission_count, state, int(status.mode is Mode.AUTO)

    def pump(self, now: float) -> None:
        """Once per bridge round (wall time ``now``), after the incoming messages; a flavour whose ``pump`` has
        work sets ``every_round`` (the bridge runs a round every tick for it)."""

    def send_banner(self, peer) -> None:
        """The firmware banner a PARAM_REQUEST_LIST gets first, to the asking peer (GCS_Param.cpp
        ``handle_param_request_list``: ``send_banner()``): the firmware string "ArduCopter V4.5.0 (vfc
        VERSION)" (ArduPilot's git hash in the parentheses) and the frame, "Frame: QUAD/X" (ArduCopter's
        ``GCS_MAVLINK_Copter::send_banner``)."""
        v = self.bridge.dialect.flight_sw_version
        version = f"V{v >> 24}.{(v >> 16) & 0xFF}.{(v >> 8) & 0xFF}"
        for text in (f"ArduCopter {version} (vfc {__version__})", "Frame: QUAD/X"):
            self.bridge.send(mav.MAVLink_statustext_message(mav.MAV_SEVERITY_INFO, text.encode("ascii"), 0, 0), peer)
