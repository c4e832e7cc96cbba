"""COMMAND_LONG and COMMAND_INT: each answered by one COMMAND_ACK with the right MAV_RESULT.

Commands map onto the vehicle's command API (ENU/SI after conversion here); anything not listed answers
UNSUPPORTED. The results are ArduCopter 4.5's (ArduCopter/GCS_MAVLink_Copter.cpp, GCS_MAVLink/GCS_Common.cpp):
a command with bad parameters is DENIED, one the vehicle cannot carry out now (a refused mode change, arm,
disarm or takeoff) FAILED, whatever reason the vehicle gives; the reason goes out as a STATUSTEXT. A
command the link delivered twice (same frame sequence number and parameters) or repeated with a rising
``confirmation`` (a client retrying because it missed the ACK) is executed once: the repeat gets the first
answer again.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mav

from mavlink_bridge import convert as cv
from vfc.types import CommandResult, Mode, Result

if TYPE_CHECKING:
    from mavlink_bridge.bridge import MavlinkBridge
    from mavlink_bridge.links import Peer

FORCE_ARM_MAGIC = 21196   # ArduPilot and PX4: param2 of COMPONENT_ARM_DISARM that forces it

RESULTS = {
    Result.ACCEPTED: mav.MAV_RESULT_ACCEPTED, Result.TEMPORARILY_REJECTED: mav.MAV_RESULT_TEMPORARILY_REJECTED,
    Result.DENIED: mav.MAV_RESULT_DENIED, Result.UNSUPPORTED: mav.MAV_RESULT_UNSUPPORTED,
    Result.FAILED: mav.MAV_RESULT_FAILED, Result.IN_PROGRESS: mav.MAV_RESULT_IN_PROGRESS,
}
MAX_MESSAGE_ID = 65535   # MESSAGE_INTERVAL.message_id is a uint16
REPEAT_WINDOW = 3.0   # s of wall time within which a repeat with a higher confirmation is the same command


@dataclass(frozen=True, slots=True)
class Command:
    """A command in one shape for both COMMAND_LONG and COMMAND_INT (x, y as degrees when global)."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    confirmation: int
    frame: int | None          # None for COMMAND_LONG
    source: tuple[int, int]    # (system, component) of the sender
    seq: int = -1              # the frame's MAVLink sequence number (a link duplicate repeats it)


def from_long(msg) -> Command:
    """COMMAND_LONG -> Command."""
    return Command(msg.command, (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
                                 msg.param7), msg.confirmation, None, (msg.get_srcSystem(), msg.get_srcComponent()),
                   msg.get_seq())


def from_int(msg) -> Command:
    """COMMAND_INT -> Command (x, y from 1e7 degrees to degrees for global frames)."""
    global_frame = msg.frame in (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                 mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
    x = cv.deg_from_e7(msg.x) if global_frame else float(msg.x)
    y = cv.deg_from_e7(msg.y) if global_frame else float(msg.y)
    return Command(msg.command, (msg.param1, msg.param2, msg.param3, msg.param4, x, y, msg.z), 0, msg.frame,
                   (msg.get_srcSystem(), msg.get_srcComponent()), msg.get_seq())


def _deny(reason: str) -> CommandResult:
    return CommandResult(Result.DENIED, reason)


def _failed_unless_ok(result: CommandResult) -> CommandResult:
    """ArduCopter answers FAILED whenever the vehicle refuses (``copter.set_mode``, ``arming.arm``,
    ``do_user_takeoff`` false), whether vfc's reason is a DENIED or a TEMPORARILY_REJECTED one."""
    return result if result.ok else CommandResult(Result.FAILED, result.reason)


class CommandHandler:
    """Executes commands against the vehicle through the bridge (which sends replies)."""

    def __init__(self, bridge: MavlinkBridge) -> None:
        self.bridge = bridge
        # (command, source) -> (wall time, confirmation, first answer, frame seq, params) of the last one run
        self._recent: dict[tuple[int, tuple[int, int]], tuple[float, int, CommandResult, int, tuple]] = {}
        self.handlers: dict[int, Callable[[Command, Peer], CommandResult]] = {
            mav.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            mav.MAV_CMD_NAV_TAKEOFF: self._takeoff,
            mav.MAV_CMD_NAV_LAND: lambda c, p: _failed_unless_ok(self.vehicle.land()),
            mav.MAV_CMD_NAV_RETURN_TO_LAUNCH: lambda c, p: _failed_unless_ok(self.vehicle.return_to_launch()),
            mav.MAV_CMD_DO_SET_MODE: self._set_mode,
            mav.MAV_CMD_MISSION_START: self._mission_start,
            mav.MAV_CMD_DO_REPOSITION: self._reposition,
            mav.MAV_CMD_DO_CHANGE_SPEED: self._change_speed,
            mav.MAV_CMD_CONDITION_YAW: self._condition_yaw,
            mav.MAV_CMD_DO_SET_HOME: self._set_home,
            mav.MAV_CMD_NAV_LOITER_UNLIM: lambda c, p: _failed_unless_ok(self.vehicle.set_mode(Mode.LOITER)),
            mav.MAV_CMD_DO_PAUSE_CONTINUE: self._pause_continue,
            mav.MAV_CMD_DO_FENCE_ENABLE: self._fence_enable,
            mav.MAV_CMD_SET_MESSAGE_INTERVAL: self._set_message_interval,
            mav.MAV_CMD_GET_MESSAGE_INTERVAL: self._get_message_interval,
            mav.MAV_CMD_REQUEST_MESSAGE: self._request_message,
            mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._request_capabilities,
            mav.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: self._reboot,
            mav.MAV_CMD_DO_SET_MISSION_CURRENT: self._set_mission_current,
        }

    @property
    def vehicle(self):
        """The vehicle commands act on (it changes after a reboot)."""
        return self.bridge.vehicle

    def handle(self, cmd: Command, peer: Peer, now: float) -> None:
        """Execute (or recognise a repeat of) ``cmd`` and send its COMMAND_ACK to ``peer``."""
        key = (cmd.command, cmd.source)
        recent = self._recent.get(key)
        if recent is not None and now - recent[0] < REPEAT_WINDOW:
            retry = cmd.confirmation > recent[1]                          # the client missed our ACK
            duplicate = cmd.seq == recent[3] and cmd.params == recent[4]  # the link delivered it twice
            if retry or duplicate:
                self._recent[key] = (now, max(cmd.confirmation, recent[1]), recent[2], recent[3], recent[4])
                self._ack(cmd, peer, recent[2])                           # the first answer, again
                return
        handler = self.handlers.get(cmd.command)
        if handler is None:
            result = CommandResult(Result.UNSUPPORTED, f"command {cmd.command} not supported")
        else:
            try:
                result = handler(cmd, peer)
            except (ValueError, OverflowError) as err:   # bad numbers in a command: refuse, keep flying
                result = _deny(f"invalid parameters: {err}")
        self._recent[key] = (now, cmd.confirmation, result, cmd.seq, cmd.params)
        if len(self._recent) > 256:
            oldest = min(self._recent, key=lambda k: self._recent[k][0])
            del self._recent[oldest]
        self._ack(cmd, peer, result)

    def _ack(self, cmd: Command, peer: Peer, result: CommandResult) -> None:
        ack = mav.MAVLink_command_ack_message(cmd.command, RESULTS[result.result], 0, 0, cmd.source[0], cmd.source[1])
        self.bridge.send(ack, peer)
        if not result.ok and result.reason and result.result is not Result.UNSUPPORTED:
            # at most one a second per command: a flood of bad commands must not flood every peer with text
            self.bridge.statustext(mav.MAV_SEVERITY_WARNING, f"{_name(cmd.command)}: {result.reason}",
                                   throttle_key=f"command {cmd.command}")

    # --- the commands ----------------------------------------------------------------------------------
    def _arm_disarm(self, c: Command, peer: Peer) -> CommandResult:
        force = math.isfinite(c.params[1]) and round(c.params[1]) == FORCE_ARM_MAGIC   # NaN: not given (PX4)
        if c.params[0] == 1.0:
            return _failed_unless_ok(self.vehicle.arm(force))
        if c.params[0] == 0.0:
            return _failed_unless_ok(self.vehicle.disarm(force))
        return CommandResult(Result.UNSUPPORTED, f"param1 {c.params[0]} must be 0 (disarm) or 1 (arm)")

    def _takeoff(self, c: Command, peer: Peer) -> CommandResult:
        if c.frame is not None and c.frame not in (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                                   mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            return _deny(f"frame {c.frame}: the altitude must be relative to home (MAV_FRAME_GLOBAL_RELATIVE_ALT)")
        alt = c.params[6]
        if not math.isfinite(alt) or alt <= 0:
            alt = self.vehicle.takeoff_altitude_default
        return _failed_unless_ok(self.vehicle.takeoff(alt))

    def _set_mode(self, c: Command, peer: Peer) -> CommandResult:
        base, custom = int(c.params[0]), int(c.params[1])
        if not base & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return _deny("only custom modes are supported (set MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)")
        return self.bridge.set_custom_mode(custom)

    def _mission_start(self, c: Command, peer: Peer) -> CommandResult:
        if c.params[0] != 0 or c.params[1] != 0:   # ArduCopter: "first-item/last item not supported"
            return _deny("first and last item (param1, param2) must be 0")
        return _failed_unless_ok(self.vehicle.resume_mission())

    def _reposition(self, c: Command, peer: Peer) -> CommandResult:
        v = self.vehicle
        speed, flags, _, yaw_deg, lat, lon, alt = c.params
        if not (math.isfinite(lat) and math.isfinite(lon)):
            return _deny("latitude/longitude required")
        if not (-90 <= lat <= 90 and -180 <= lon <= 180):   # before anything changes (the mode, the speed)
            return _deny(f"latitude {lat:g} / longitude {lon:g} outside [-90, 90] / [-180, 180]")
        if flags and int(flags) & mav.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE and v.snapshot().mode is not Mode.GUIDED:
            r = v.set_mode(Mode.GUIDED)
            if not r.ok:
                return r
        s = v.snapshot()
        if s.mode is not Mode.GUIDED:
            return _deny("DO_REPOSITION needs GUIDED mode (or MAV_DO_REPOSITION_FLAGS_CHANGE_MODE)")
        if math.isfinite(speed) and speed > 0:
            v.set_speed(speed)
        if not math.isfinite(alt):
            alt_rel = s.position[2] - s.home_local[2]
        elif c.frame in (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT):
            alt_rel = alt - s.home[2]
        else:
            alt_rel = alt
        yaw = cv.yaw_enu_from_ned(math.radians(yaw_deg)) if math.isfinite(yaw_deg) else None
        return v.goto_global(lat, lon, alt_rel, yaw)

    def _change_speed(self, c: Command, peer: Peer) -> CommandResult:
        kind, speed = c.params[0], c.params[1]
        if not (math.isfinite(speed) and speed > 0):      # ArduCopter: the target speed must be positive
            return _deny(f"speed {speed:g} m/s must be > 0")
        if kind not in (0, 1, 2, 3):
            return _deny(f"speed type {kind:g} must be 0 to 3")
        return _failed_unless_ok(self.vehicle.set_speed(speed, int(kind)))

    def _condition_yaw(self, c: Command, peer: Peer) -> CommandResult:
        angle, _rate, direction, relative = c.params[:4]
        if not (math.isfinite(angle) and 0.0 <= angle <= 360.0) or relative not in (0, 1):
            return CommandResult(Result.FAILED, f"angle {angle:g} deg outside [0, 360] or param4 {relative:g} "
                                 "not 0 (absolute) or 1 (relative)")
        if relative:
            sign = -1.0 if direction < 0 else 1.0   # +1 = clockwise seen from above = -yaw in ENU
            heading = self.vehicle.snapshot().target_heading - sign * math.radians(angle)
        else:
            heading = cv.yaw_enu_from_ned(math.radians(angle))
        self.vehicle.set_yaw(cv.wrap_pi(heading))   # acts where the mode flies the yaw (flying, GUIDED/AUTO)
        return CommandResult(Result.ACCEPTED)       # ArduCopter accepts a valid CONDITION_YAW in any mode

    def _set_home(self, c: Command, peer: Peer) -> CommandResult:
        if c.params[0] == 1:
            r = self.vehicle.set_home()
        else:
            lat, lon, alt = c.params[4], c.params[5], c.params[6]
            r = self.vehicle.set_home(lat, lon, alt)
        if r.ok:
            self.bridge.send_now(mav.MAVLINK_MSG_ID_HOME_POSITION)
        return r

    def _fence_enable(self, c: Command, peer: Peer) -> CommandResult:
        v = int(c.params[0])
        if v not in (0, 1):
            return _deny(f"param1 {c.params[0]} must be 0 or 1")
        self.vehicle.params.set("FENCE_ENABLE", v)
        return CommandResult(Result.ACCEPTED)

    def _message_id(self, value: float) -> int:
        """A message id parameter: a whole number in [0, 65535] (the width of MESSAGE_INTERVAL's field; every
        message this vehicle streams or sends on request is below it)."""
        if not math.isfinite(value) or value != int(value) or not 0 <= value <= MAX_MESSAGE_ID:
            raise ValueError(f"message id {value:g} is not a whole number in [0, {MAX_MESSAGE_ID}]")
        return int(value)

    def _set_message_interval(self, c: Command, peer: Peer) -> CommandResult:
        msg_id = self._message_id(c.params[0])
        interval = c.params[1]
        if not math.isfinite(interval):
            return _deny("interval not finite")
        if not self.bridge.can_stream(msg_id):
            return CommandResult(Result.UNSUPPORTED, f"message {msg_id} is not streamed")
        self.bridge.streams.set_interval(msg_id, int(interval), self.bridge.now_us())
        return CommandResult(Result.ACCEPTED)

    def _get_message_interval(self, c: Command, peer: Peer) -> CommandResult:
        msg_id = self._message_id(c.params[0])
        interval = self.bridge.streams.interval_us.get(msg_id, -1) if self.bridge.can_stream(msg_id) else 0
        self.bridge.send(mav.MAVLink_message_interval_message(msg_id, interval), peer)
        return CommandResult(Result.ACCEPTED)

    def _request_message(self, c: Command, peer: Peer) -> CommandResult:
        msg_id = self._message_id(c.params[0])
        if not self.bridge.send_now(msg_id, peer):   # ArduPilot: FAILED for a message it cannot send
            return CommandResult(Result.FAILED, f"message {msg_id} cannot be requested")
        return CommandResult(Result.ACCEPTED)

    def _request_capabilities(self, c: Command, peer: Peer) -> CommandResult:
        self.bridge.send_now(mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, peer)
        return CommandResult(Result.ACCEPTED)

    def _reboot(self, c: Command, peer: Peer) -> CommandResult:
        if c.params[0] != 1:
            return CommandResult(Result.UNSUPPORTED, "only param1 = 1 (reboot the autopilot) is supported")
        if self.vehicle.snapshot().armed:
            return _deny("disarm before rebooting")
        self.bridge.request_reboot()
        return CommandResult(Result.ACCEPTED)

    def _pause_continue(self, c: Command, peer: Peer) -> CommandResult:
        """DO_PAUSE_CONTINUE as ArduCopter's ``handle_command_pause_continue``: param1 0 pauses (stops on
        the track and holds), 1 resumes, in AUTO and GUIDED; FAILED where the mode cannot, DENIED for any
        other param1."""
        if c.params[0] == 0:
            return _failed_unless_ok(self.vehicle.pause())
        if c.params[0] == 1:
            return _failed_unless_ok(self.vehicle.resume())
        return _deny(f"param1 {c.params[0]:g} must be 0 (pause) or 1 (continue)")

    def _set_mission_current(self, c: Command, peer: Peer) -> CommandResult:
        seq = int(c.params[0])
        r = self.vehicle.set_mission_current(seq - self.bridge.mission_seq_offset)
        if r.ok:
            self.bridge.send_now(mav.MAVLINK_MSG_ID_MISSION_CURRENT)
        return r


def _name(command: int) -> str:
    entry = mav.enums["MAV_CMD"].get(command)
    return entry.name.replace("MAV_CMD_", "") if entry is not None else f"command {command}"
