"""PX4's behaviours on the wire (``--flavour px4``), over the same vehicle core as ArduPilot's.

``Px4Flavour`` replaces the hooks of ``flavour.Flavour`` where PX4 behaves differently from ArduCopter
(PX4 v1.14-1.15: Commander, Navigator and the MAVLink mission manager):

* Modes. Each PX4 mode is flown by one vehicle mode (``px4_modes.PX4_ACCEPTED``); GUIDED is reported as
  AUTO.TAKEOFF while it takes off, OFFBOARD while setpoints fly it, AUTO.LOITER (Hold) otherwise. (The
  vehicle boots into Hold by itself: ``vfc.px4_policy``.) DO_SET_MODE carries
  the main mode in param2 and the sub mode in param3; DO_SET_STANDARD_MODE and AVAILABLE_MODES /
  CURRENT_MODE speak MAVLink's standard modes. A disarm returns to the mode last chosen that allows arming
  (not Takeoff, Land or Return), as PX4's user mode intention: the vehicle does it (``vfc.px4_policy``),
  told each choice (``Vehicle.intend_mode``); the bridge reports the PX4 mode chosen.
* Commands. NAV_TAKEOFF switches to AUTO.TAKEOFF and climbs to param7 (AMSL, from COMMAND_LONG or a global
  frame; above home in a relative frame), never lower than MIS_TAKEOFF_ALT, which is also the altitude
  when none is given. DO_REPOSITION flies there in Hold: MAV_DO_REPOSITION_FLAGS_CHANGE_MODE switches to
  Hold first (without it, it acts only in Hold), NaN latitude, longitude or altitude keep the current one,
  param4 is the yaw in radians (NaN: unchanged), param1 the ground speed. MISSION_START switches to
  AUTO.MISSION and arms. Speeds asked for (DO_CHANGE_SPEED ground speed, DO_REPOSITION, velocity
  setpoints) are capped at MPC_XY_VEL_MAX.
* OFFBOARD. Setpoints fly the vehicle only in OFFBOARD, and OFFBOARD is entered only while they already
  stream (one within the last 0.5 s: above 2 Hz). The bridge tells the vehicle when setpoints and pilot
  input arrive and its wall clock (``Vehicle.setpoint_heard``, ``pilot_heard``, ``link_round``): clients
  stream on wall time, at any ``--speedup``. What happens when they stop (COM_OF_LOSS_T / COM_OBL_RC_ACT,
  COM_RC_LOSS_T / NAV_RCL_ACT) is the vehicle's PX4 failsafe table, ``vfc.failsafe.px4``.
* Missions are numbered from their first real item (no home item). MISSION_ITEM_REACHED reports every item
  as it is passed (the DO items after a waypoint with it; the last item when the mission ends), repeated
  once a second up to ten times, as PX4's mission manager does; a mission the vehicle ended at its
  RETURN_TO_LAUNCH item (event ``mission_end``) is finished, that item never reported reached (MAVSDK
  counts on that). MISSION_CURRENT carries PX4's total (UINT16_MAX without a mission), mission state and
  mission mode. The vehicle's PX4 texts (first waypoint too far, Mission refused) end in a tab, as PX4's.
  (Taking off first without a takeoff item, flying a mission uploaded in AUTO.MISSION, the feasibility
  check and the RTL item are the vehicle's: ``vfc.px4_policy``.)

Decisions are applied at a tick boundary (``pump``) and recorded as events with their reason.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mav
from pymavlink.dialects.v20 import development as mav_dev

from mavlink_bridge import convert as cv
from mavlink_bridge.flavour import Flavour
from mavlink_bridge.px4_modes import (
    PX4_ACCEPTED,
    PX4_AUTO_LAND,
    PX4_AUTO_LOITER,
    PX4_AUTO_MISSION,
    PX4_AUTO_RTL,
    PX4_AUTO_TAKEOFF,
    PX4_MODES,
    PX4_OFFBOARD,
    PX4_POSCTL_ORBIT,
    px4_custom_mode,
)
from vfc.mission.executor import CONDITION_COMMANDS, NAV_COMMANDS, MissionState
from vfc.mission.items import Cmd, Mission
from vfc.orbit import OrbitRequest, OrbitYaw
from vfc.snapshot import VehicleSnapshot
from vfc.types import CommandResult, Event, Mode, Result

if TYPE_CHECKING:
    from mavlink_bridge.bridge import MavlinkBridge
    from mavlink_bridge.commands import Command
    from mavlink_bridge.links import Peer

REACHED_REPEATS = 10         # MISSION_ITEM_REACHED is sent this many more times, once a second (PX4)
SLOW_PERIOD_US = 1_000_000   # us of simulated time between the repeats and the CURRENT_MODE report
WATCH_RATE = 50.0            # Hz of simulated time the watches run at (the navigation rate)
NO_MISSION_TOTAL = 65535     # MISSION_CURRENT.total without a mission (PX4: UINT16_MAX)
RELATIVE_FRAMES = frozenset({mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
PREVENTS_ARMING = frozenset({PX4_AUTO_TAKEOFF, PX4_AUTO_LAND, PX4_AUTO_RTL})   # PX4's modePreventsArming
PX4_TEXTS = frozenset({"feasibility", "mode_rejected"})   # event kinds said as PX4 says them

# MAV_CMD_INJECT_FAILURE (FAILURE_UNIT, FAILURE_TYPE) -> the simulator's SIM_* settings (vfc.sitl) that are
# that failure; instance (param3) is the motor, 1-based, for SYSTEM_MOTOR.
_FAILURES: dict[tuple[int, int], Callable[[int], dict[str, float]]] = {
    (mav.FAILURE_UNIT_SENSOR_GPS, mav.FAILURE_TYPE_OFF): lambda i: {"SIM_GPS_DISABLE": 1},
    (mav.FAILURE_UNIT_SENSOR_GPS, mav.FAILURE_TYPE_OK): lambda i: {"SIM_GPS_DISABLE": 0},
    (mav.FAILURE_UNIT_SENSOR_BARO, mav.FAILURE_TYPE_OFF): lambda i: {"SIM_BARO_DISABLE": 1},
    (mav.FAILURE_UNIT_SENSOR_BARO, mav.FAILURE_TYPE_OK): lambda i: {"SIM_BARO_DISABLE": 0},
    (mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_OFF): lambda i: {"SIM_ENGINE_FAIL": i - 1, "SIM_ENGINE_MUL": 0.0},
    (mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_OK): lambda i: {"SIM_ENGINE_FAIL": -1, "SIM_ENGINE_MUL": 1.0},
}
MOTORS = 4


def _result(result: Result, reason: str = "") -> CommandResult:
    return CommandResult(result, reason)


def _passed_with(item) -> bool:
    """A DO item, worked through on the way from the NAV item before it (reached with that one)."""
    return item.command not in NAV_COMMANDS and item.command not in CONDITION_COMMANDS and \
        item.command != Cmd.DO_JUMP


class Px4Flavour(Flavour):
    """PX4's behaviours (see the module docstring)."""

    every_round = True   # ``pump`` tells the vehicle the link's wall clock every round

    def __init__(self, bridge: MavlinkBridge) -> None:
        super().__init__(bridge)
        self.requested: tuple[int, Mode] | None = None   # the PX4 mode last entered and the mode flying it
        self.reached = -1                            # the wire seq last reported reached
        self._reached_repeats = REACHED_REPEATS
        self.finished = False                        # the mission has ended (PX4's mission_result.finished)
        self._mission: Mission | None = None         # the mission the reports above are of
        self._next_slow_us = 0
        self._reported_mode: int | None = None
        self._current_seq: int | None = None
        self._after_disarm = PX4_AUTO_LOITER         # the mode a disarm returns to (PX4's user intention)
        self._restores = 0                           # the vehicle's returns to it reported
        self._watch_ticks = 1

    @property
    def offboard(self) -> bool:
        """OFFBOARD: setpoints fly the vehicle (in GUIDED); the vehicle keeps it (its failsafes end it)."""
        return self.vehicle.offboard

    @offboard.setter
    def offboard(self, on: bool) -> None:
        self.vehicle.set_offboard(on)

    # --- wiring ------------------------------------------------------------------------------------------
    def attach(self) -> None:
        """A (new) vehicle: nothing reported yet. (The vehicle knows its flavour: it boots into Hold, a
        mission without a takeoff item and OFFBOARD on a setpoint above the vehicle take off by themselves.)"""
        self._watch_ticks = max(1, round(self.vehicle.tick_rate / WATCH_RATE))
        self.offboard = False
        self.requested = None
        self._mission = None
        self._restores = 0
        self.vehicle.intend_mode(PX4_ACCEPTED[self._after_disarm], self._after_disarm == PX4_OFFBOARD)

    def _param(self, name: str) -> float:
        return self.vehicle.params[name]

    def command_handlers(self) -> dict[int, Callable[[Command, Peer], CommandResult]]:
        """PX4's semantics for the commands that differ from ArduPilot's."""
        base_request = self.bridge.commands.handlers[mav.MAV_CMD_REQUEST_MESSAGE]
        base_speed = self.bridge.commands.handlers[mav.MAV_CMD_DO_CHANGE_SPEED]

        def request_message(c: Command, peer: Peer) -> CommandResult:
            if c.params[0] == mav_dev.MAVLINK_MSG_ID_AVAILABLE_MODES:
                return self._send_available_modes(c.params[1], peer)
            if c.params[0] == mav_dev.MAVLINK_MSG_ID_CURRENT_MODE:
                self.bridge.send(self._current_mode_message(), peer)
                return _result(Result.ACCEPTED)
            return base_request(c, peer)

        def change_speed(c: Command, peer: Peer) -> CommandResult:
            kind, speed = c.params[0], c.params[1]
            if kind in (0, 1) and math.isfinite(speed) and speed > 0:
                return self.vehicle.set_speed(min(speed, self._param("MPC_XY_VEL_MAX")))
            return base_speed(c, peer)

        return {
            mav.MAV_CMD_DO_SET_MODE: lambda c, p: self._cmd_set_mode(c),
            mav.MAV_CMD_DO_SET_STANDARD_MODE: lambda c, p: self._cmd_standard_mode(c),
            mav.MAV_CMD_NAV_TAKEOFF: lambda c, p: self._cmd_takeoff(c),
            mav.MAV_CMD_DO_REPOSITION: lambda c, p: self._cmd_reposition(c),
            mav.MAV_CMD_MISSION_START: lambda c, p: self._cmd_mission_start(c),
            mav.MAV_CMD_DO_ORBIT: lambda c, p: self._cmd_orbit(c),
            mav.MAV_CMD_INJECT_FAILURE: lambda c, p: self._cmd_inject_failure(c),
            mav.MAV_CMD_NAV_LAND: lambda c, p: self.set_mode(PX4_AUTO_LAND),
            mav.MAV_CMD_NAV_RETURN_TO_LAUNCH: lambda c, p: self.set_mode(PX4_AUTO_RTL),
            mav.MAV_CMD_NAV_LOITER_UNLIM: lambda c, p: self.set_mode(PX4_AUTO_LOITER),
            mav.MAV_CMD_DO_CHANGE_SPEED: change_speed,
            mav.MAV_CMD_REQUEST_MESSAGE: request_message,
        }

    # --- modes ---------------------------------------------------------------------------------------------
    def custom_mode(self, status: VehicleSnapshot) -> int:
        """PX4's custom_mode of the vehicle now: GUIDED is Takeoff, Offboard or Hold by what it does."""
        return self._custom(status.mode)

    def _custom(self, mode: Mode) -> int:
        if mode is Mode.GUIDED:
            if self.offboard:
                return PX4_OFFBOARD
            s = self.vehicle.snapshot()
            if s.orbiting:
                return PX4_POSCTL_ORBIT
            return PX4_AUTO_TAKEOFF if s.taking_off else PX4_AUTO_LOITER
        if self.requested is not None and self.requested[1] is mode:
            return self.requested[0]    # e.g. STABILIZED asked for, MANUAL would be the same mode
        return PX4_MODES[mode]

    def base_mode(self, status: VehicleSnapshot) -> int:
        """HEARTBEAT.base_mode from the mode table (GUIDED in the automatic modes, AUTO in a mission)."""
        return self.bridge.dialect.base_mode(status.mode, status.armed)

    def system_status(self, status: VehicleSnapshot) -> int:
        """HEARTBEAT.system_status: EMERGENCY after a crash, CRITICAL in a failsafe while armed, ACTIVE
        armed, STANDBY disarmed."""
        if status.crashed:
            return mav.MAV_STATE_EMERGENCY
        if status.failsafes and status.armed:
            return mav.MAV_STATE_CRITICAL
        return mav.MAV_STATE_ACTIVE if status.armed else mav.MAV_STATE_STANDBY

    def battery_cells(self, voltage: float, cells: int) -> tuple[list[int], int, int]:
        """BATTERY_STATUS cells as PX4 SITL's: the pack voltage shared out over its cells; a LiPo for all."""
        per_cell = int(voltage * 1000 / cells)
        n = min(cells, 10)
        return [per_cell] * n + [0xFFFF] * (10 - n), mav.MAV_BATTERY_FUNCTION_ALL, mav.MAV_BATTERY_TYPE_LIPO

    def is_my_gcs(self, msg) -> bool:
        """A ground station's heartbeat: of type GCS, or from SYSID_MYGCS; pilot input is none."""
        return msg.get_type() == "HEARTBEAT" and (msg.type == mav.MAV_TYPE_GCS or
                                                  msg.get_srcSystem() == int(self.vehicle.params["SYSID_MYGCS"]))

    def obeys_pilot(self, msg) -> bool:
        """PX4 takes pilot input from any sender."""
        return True

    def send_banner(self, peer) -> None:
        """No banner on PARAM_REQUEST_LIST (that is ArduPilot's)."""

    def handle_set_mode(self, msg, peer) -> None:
        """The SET_MODE message: the mode is set; no COMMAND_ACK (that is ArduPilot's)."""
        self.set_mode(msg.custom_mode)

    def set_mode(self, custom: int) -> CommandResult:
        """Enter a PX4 mode: OFFBOARD only while setpoints stream; AUTO.TAKEOFF takes off; Hold from OFFBOARD
        stops where the vehicle is."""
        mode = self.bridge.dialect.mode_from_custom(custom)
        if mode is None:
            return super().set_mode(custom)
        if custom == PX4_OFFBOARD and not self.vehicle.setpoints_streaming(self.bridge._now):
            why = "no setpoint stream: OFFBOARD is entered only while setpoints arrive above 2 Hz"
            self.bridge.statustext(mav.MAV_SEVERITY_WARNING, f"Mode change to OFFBOARD refused: {why}")
            return _result(Result.TEMPORARILY_REJECTED, why)
        if custom == PX4_AUTO_TAKEOFF:
            return self._takeoff(self._takeoff_default())
        if custom == PX4_AUTO_MISSION:
            self._note_mission()              # one uploaded since the last round: nothing reported reached
        was_offboard = self.offboard or self._custom(self.vehicle.snapshot().mode) == PX4_POSCTL_ORBIT
        r = self.vehicle.set_mode(mode)
        if not r.ok:
            return r
        if was_offboard and mode is Mode.GUIDED and not self.vehicle.snapshot().landed:
            self.vehicle.hold_position_here()   # Hold after OFFBOARD or Orbit: stop here, not at the last setpoint
        self.offboard = custom == PX4_OFFBOARD
        self.requested = (custom, mode)
        if custom not in PREVENTS_ARMING:
            self._after_disarm = custom
            self.vehicle.intend_mode(mode, custom == PX4_OFFBOARD)
        return r

    def _standard_mode(self, custom: int) -> int:
        return self.bridge.dialect.standard_modes.get(custom, mav.MAV_STANDARD_MODE_NON_STANDARD)

    def _send_available_modes(self, index: float, peer: Peer) -> CommandResult:
        """AVAILABLE_MODES: every PX4 mode the vehicle flies (param2 index 0) or the one at index 1..n."""
        customs = list(PX4_ACCEPTED)
        wanted = int(index) if math.isfinite(index) else 0
        if not 0 <= wanted <= len(customs):
            return _result(Result.DENIED, f"mode index {index:g} outside 0..{len(customs)}")
        names = self.bridge.dialect.mode_names
        for i, custom in enumerate(customs, start=1):
            if wanted in (0, i):
                self.bridge.send(mav_dev.MAVLink_available_modes_message(
                    len(customs), i, self._standard_mode(custom), custom, 0, names[custom].encode()), peer)
        return _result(Result.ACCEPTED)

    def _current_mode_message(self):
        custom = self._custom(self.vehicle.snapshot().mode)
        return mav_dev.MAVLink_current_mode_message(self._standard_mode(custom), custom, custom)

    # --- commands ------------------------------------------------------------------------------------------
    def _cmd_set_mode(self, c: Command) -> CommandResult:
        """DO_SET_MODE: param1 base mode (custom mode enabled), param2 main mode, param3 sub mode."""
        base, main, sub = c.params[0], c.params[1], c.params[2]
        if not (math.isfinite(base) and math.isfinite(main)) or not int(base) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return _result(Result.DENIED, "only custom modes are supported (set MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)")
        return self.bridge.set_custom_mode(px4_custom_mode(int(main), int(sub) if math.isfinite(sub) else 0))

    def _cmd_standard_mode(self, c: Command) -> CommandResult:
        """DO_SET_STANDARD_MODE: the PX4 mode that is that standard mode."""
        wanted = c.params[0]
        for custom, standard in self.bridge.dialect.standard_modes.items():
            if standard == wanted:
                return self.set_mode(custom)
        return _result(Result.UNSUPPORTED, f"standard mode {wanted:g} is not flown")

    def _takeoff(self, alt_rel: float) -> CommandResult:
        """AUTO.TAKEOFF to ``alt_rel`` metres above home (climbing there when already flying)."""
        v = self.vehicle
        s = v.snapshot()
        if not s.armed:
            return _result(Result.DENIED, "takeoff needs the vehicle armed")
        if s.mode is not Mode.GUIDED or self.offboard:
            r = v.set_mode(Mode.GUIDED)
            if not r.ok:
                return r
        self.offboard = False
        self.requested = (PX4_AUTO_TAKEOFF, Mode.GUIDED)
        s = v.snapshot()
        if s.landed:
            return v.takeoff(alt_rel)
        x, y, _ = s.position
        return v.goto((x, y, s.home_local[2] + alt_rel))

    def _takeoff_default(self) -> float:
        """MIS_TAKEOFF_ALT as set now (the controller's configuration takes it at its next tick)."""
        return float(self.bridge.params.value("MIS_TAKEOFF_ALT"))

    def _cmd_takeoff(self, c: Command) -> CommandResult:
        """NAV_TAKEOFF: param7 altitude (AMSL; above home in a relative frame), at least MIS_TAKEOFF_ALT."""
        default = self._takeoff_default()
        alt = c.params[6]
        if not math.isfinite(alt):
            return self._takeoff(default)
        rel = alt if c.frame in RELATIVE_FRAMES else alt - self.vehicle.snapshot().home[2]
        return self._takeoff(max(rel, default))

    def _cmd_reposition(self, c: Command) -> CommandResult:
        """DO_REPOSITION in Hold (see the module docstring)."""
        v = self.vehicle
        speed, flags, _, yaw, lat, lon, alt = c.params
        in_hold = v.snapshot().mode is Mode.GUIDED and not self.offboard
        if not in_hold and math.isfinite(flags) and int(flags) & mav.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE:
            r = self.set_mode(PX4_AUTO_LOITER)
            if not r.ok:
                return r
            in_hold = True
        if not in_hold:
            return _result(Result.DENIED, "DO_REPOSITION acts in Hold (AUTO.LOITER); set "
                                          "MAV_DO_REPOSITION_FLAGS_CHANGE_MODE to switch to it")
        s = v.snapshot()
        here_lat, here_lon, _ = v.global_from_local(s.position)
        lat = lat if math.isfinite(lat) else here_lat
        lon = lon if math.isfinite(lon) else here_lon
        if not math.isfinite(alt):
            alt_rel = s.position[2] - s.home_local[2]
        else:
            alt_rel = alt if c.frame in RELATIVE_FRAMES else alt - s.home[2]
        heading = cv.yaw_enu_from_ned(yaw) if math.isfinite(yaw) else None   # PX4: radians
        if math.isfinite(speed) and speed > 0:
            v.set_speed(min(speed, self._param("MPC_XY_VEL_MAX")))
        return v.goto_global(lat, lon, alt_rel, heading)

    def _cmd_mission_start(self, c: Command) -> CommandResult:
        """MISSION_START: AUTO.MISSION from item param1 (NaN or -1: the current one), and arm."""
        v = self.vehicle
        if not v.mission.items:
            return _result(Result.DENIED, "no mission")
        first = c.params[0]
        if math.isfinite(first) and first >= 0:
            r = v.set_mission_current(int(first))
            if not r.ok:
                return r
        r = self.set_mode(PX4_AUTO_MISSION)
        if r.ok and not v.snapshot().armed:
            r = v.arm()
        return r

    def _cmd_orbit(self, c: Command) -> CommandResult:
        """DO_ORBIT: param1 radius (> 0 clockwise), param2 tangential speed, param3 ORBIT_YAW_BEHAVIOUR (NaN:
        MC_ORBIT_YAW_MOD), param5/6 centre (NaN: here), param7 altitude (AMSL whatever the frame, as PX4;
        NaN: the current one). Flown from Hold (vfc.orbit); reported as POSCTL.ORBIT."""
        v = self.vehicle
        radius, speed, yaw_mode, _, lat, lon, alt = c.params
        s = v.snapshot()
        if not s.armed or s.landed:
            return _result(Result.TEMPORARILY_REJECTED, "Orbit needs the vehicle flying")
        here_lat, here_lon, _ = v.global_from_local(s.position)
        lat = lat if math.isfinite(lat) else here_lat
        lon = lon if math.isfinite(lon) else here_lon
        # PX4 (FlightTaskOrbit::applyCommandParameters) takes param7 as AMSL in every frame: MAVSDK's
        # do_orbit sends its absolute altitude in GLOBAL_RELATIVE_ALT.
        alt_rel = alt - s.home[2] if math.isfinite(alt) else s.position[2] - s.home_local[2]
        if not math.isfinite(yaw_mode):
            yaw_mode = self._param("MC_ORBIT_YAW_MOD")
        if int(yaw_mode) not in OrbitYaw.__members__.values():
            return _result(Result.DENIED, f"yaw behaviour {yaw_mode:g} is not an ORBIT_YAW_BEHAVIOUR")
        if not math.isfinite(radius) or radius == 0:
            return _result(Result.DENIED, f"orbit radius {radius:g}")
        if not -90 <= lat <= 90 or not -180 <= lon <= 180:
            return _result(Result.DENIED, f"orbit centre {lat:g}, {lon:g}")
        if s.mode is not Mode.GUIDED or self.offboard:
            r = v.set_mode(Mode.GUIDED)
            if not r.ok:
                return r
        self.offboard = False
        req = OrbitRequest(v.local_from_global(lat, lon, alt_rel), radius,
                           speed if math.isfinite(speed) else 0.0, OrbitYaw(int(yaw_mode)))
        r = v.orbit(req, self._param("MC_ORBIT_RAD_MAX"))
        if r.ok:
            self.requested = None
        return r

    def _cmd_inject_failure(self, c: Command) -> CommandResult:
        """INJECT_FAILURE: param1 FAILURE_UNIT, param2 FAILURE_TYPE, param3 instance (motor 1..4). Refused
        (DENIED) while SYS_FAILURE_EN is 0, as PX4; the failures the simulator has (GPS and barometer off,
        a motor off, each undone by FAILURE_TYPE_OK) set its SIM_* settings; others are UNSUPPORTED."""
        if not self._param("SYS_FAILURE_EN"):
            return _result(Result.DENIED, "failure injection is disabled (SYS_FAILURE_EN 0)")
        unit, kind, instance = (int(x) if math.isfinite(x) else -1 for x in c.params[:3])
        make = _FAILURES.get((unit, kind))
        if make is None:
            return _result(Result.UNSUPPORTED, f"failure unit {unit} type {kind} is not simulated")
        if unit == mav.FAILURE_UNIT_SYSTEM_MOTOR and kind == mav.FAILURE_TYPE_OFF and not 1 <= instance <= MOTORS:
            return _result(Result.UNSUPPORTED, f"motor {instance}: one motor 1..{MOTORS} can fail")
        params = self.vehicle.params
        for name, value in make(instance).items():
            params.set(name, value)
        return _result(Result.ACCEPTED)

    # --- setpoints and pilot input ----------------------------------------------------------------------
    def accept_setpoint(self, now: float) -> bool:
        """Every setpoint counts for the stream; it is flown only in OFFBOARD."""
        self.vehicle.setpoint_heard(now)
        return self.offboard and self.vehicle.snapshot().mode is Mode.GUIDED

    def pilot_input(self, now: float) -> None:
        """Pilot input heard (for NAV_RCL_ACT, ``vfc.failsafe.px4``)."""
        self.vehicle.pilot_heard(now)

    def limit_velocity(self, velocity: tuple[float, float, float]) -> tuple[float, float, float]:
        """The horizontal part capped at MPC_XY_VEL_MAX."""
        cap = self._param("MPC_XY_VEL_MAX")
        speed = math.hypot(velocity[0], velocity[1])
        if speed <= cap:
            return velocity
        k = cap / speed
        return (velocity[0] * k, velocity[1] * k, velocity[2])

    # --- missions ------------------------------------------------------------------------------------------
    def _report_reached(self, seq: int) -> None:
        self.reached = seq
        self._reached_repeats = 0
        self.bridge.broadcast(mav.MAVLink_mission_item_reached_message(seq))

    def on_event(self, ev: Event) -> bool:
        """MISSION_ITEM_REACHED the PX4 way: with the DO items passed after the item; the last item when the
        mission ends. No STATUSTEXT for a reached item (PX4 sends none). The vehicle's PX4 texts (an infeasible
        mission, Mission refused: ``vfc.px4_policy``) in PX4's form, ending in a tab; a mission ended at its
        RTL item is finished (and that item never reported reached)."""
        if ev.kind in PX4_TEXTS:
            self.bridge.statustext(int(ev.severity), ev.text + "\t")
            return True
        if ev.kind == "mission_end":   # told at once, before the switch to Return shows in a HEARTBEAT
            self.finished = True
            self.bridge.send_now(mav.MAVLINK_MSG_ID_MISSION_CURRENT)
            return True
        items = self.vehicle.mission.items
        if ev.kind == "mission_reached" and 0 <= ev.index < len(items):
            if items[ev.index].command not in NAV_COMMANDS:
                return True   # PX4 reports DO items with the NAV item before them (below), not on their own
            self._report_reached(ev.index)
            last = ev.index
            while last + 1 < len(items) and _passed_with(items[last + 1]):
                last += 1
            if last > ev.index:
                self._report_reached(last)
            return True
        if ev.kind == "mission_complete":
            if not self.finished and len(items) - 1 > self.reached:
                self._report_reached(len(items) - 1)
            self.finished = True
        return ev.kind == "mission_reached"

    def _note_mission(self) -> None:
        """A new mission (upload, clear): nothing reached or finished yet; flown again from the start: the
        same."""
        mission = self.vehicle.mission
        if mission is not self._mission:
            self._mission = mission
            self.reached, self._reached_repeats, self.finished = -1, REACHED_REPEATS, False
        s = self.vehicle.snapshot()
        if self.finished and s.mode is Mode.AUTO and s.mission_state is MissionState.RUNNING:
            self.finished, self.reached = False, -1

    def mission_current(self, status: VehicleSnapshot) -> tuple[int, int, int, int]:
        """MISSION_CURRENT as PX4: seq from 0, total = the item count, the mission state and mode."""
        mission_mode = 1 if status.mode is Mode.AUTO else 2   # 1: in mission mode, 2: suspended
        if not status.mission_count:
            return 0, NO_MISSION_TOTAL, mav.MISSION_STATE_NO_MISSION, mission_mode
        seq = max(0, status.mission_current)
        if self.finished:
            state = mav.MISSION_STATE_COMPLETE
        elif status.mode is Mode.AUTO and (status.mission_state is MissionState.RUNNING or status.taking_off):
            state = mav.MISSION_STATE_ACTIVE
        elif self.reached < 0 and seq == 0:
            state = mav.MISSION_STATE_NOT_STARTED
        else:
            state = mav.MISSION_STATE_PAUSED
        return seq, status.mission_count, state, mission_mode

    # --- every round -----------------------------------------------------------------------------------
    def pump(self, now: float) -> None:
        """Tell the vehicle the link's wall clock; keep the reported mode true (also after the vehicle
        returned to the user's mode after a disarm: ``vfc.px4_policy``) and send the slow repeats (reached
        item, mission current, current mode). At WATCH_RATE (on the tick count, so a re-run reports at the
        same ticks)."""
        self.vehicle.link_round(now)   # the link's wall clock for the vehicle's PX4 link failsafes
        if self.vehicle.tick % self._watch_ticks:
            return
        s = self.vehicle.snapshot()
        if s.mode is not Mode.GUIDED:
            self.offboard = False
        if self.requested is not None and self.requested[1] is not s.mode:
            self.requested = None
        if self.vehicle.intention_restores != self._restores:   # back in the user's mode after a disarm
            self._restores = self.vehicle.intention_restores
            self.requested = (self._after_disarm, PX4_ACCEPTED[self._after_disarm])
        self._note_mission()
        custom = self._custom(self.vehicle.snapshot().mode)
        if custom != self._reported_mode:
            self._reported_mode = custom
            self.bridge.broadcast(self._current_mode_message())
        s = self.vehicle.snapshot()
        seq = max(0, s.mission_current) if s.mission_count else 0
        if seq != self._current_seq:          # PX4 tells a new current item at once
            self._current_seq = seq
            self.bridge.send_now(mav.MAVLINK_MSG_ID_MISSION_CURRENT)
        now_us = self.bridge.now_us()
        if now_us >= self._next_slow_us:
            self._next_slow_us = now_us + SLOW_PERIOD_US
            if self.reached >= 0 and self._reached_repeats < REACHED_REPEATS:
                self._reached_repeats += 1
                self.bridge.broadcast(mav.MAVLink_mission_item_reached_message(self.reached))
            self.bridge.broadcast(self._current_mode_message())
