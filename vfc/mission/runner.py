"""The mission runner AUTO flies: starts and verifies each NAV item through ``MissionExecutor`` (beside it,
``vfc.mission.executor``), runs the DO items, holds the CONDITION items, and reports progress as events.
It flies through the controller's primitives (``vfc.modes.context.Controller``) and the shared landing and
return behaviours of the modes (``vfc.modes.lander``, ``vfc.modes.rtl``)."""

from __future__ import annotations

import enum
import math

from vfc.control.trajectory import SpeedLimits
from vfc.mission.executor import MissionCallbacks, MissionExecutor, MissionState
from vfc.mission.geo import heading_from_compass_deg
from vfc.mission.items import Cmd, Frame, Mission, MissionItem
from vfc.modes.context import Controller
from vfc.modes.lander import Lander
from vfc.modes.rtl import ReturnToLaunch
from vfc.types import ACCEPTED, CommandResult, Mode, Result, Severity


class MissionPhase(enum.Enum):
    """What the runner is flying of the current item."""

    NONE = ""                                         # nothing of its own (a DO item, a hold, the end)
    TAKEOFF = "takeoff"                               # the climb before a mission without a takeoff item
    NAV = "nav"                                       # a NAV item's leg (waypoint, takeoff, delay, loiter)
    RTL = "rtl"                                       # NAV_RETURN_TO_LAUNCH (``ReturnToLaunch``)
    LAND_APPROACH = "land_approach"                   # NAV_LAND at a location: flying there first
    LAND = "land"                                     # NAV_LAND's descent (``Lander``)
    LOITER_TURNS_APPROACH = "loiter_turns_approach"   # NAV_LOITER_TURNS: flying to the circle
    LOITER_TURNS = "loiter_turns"                     # NAV_LOITER_TURNS: circling


class MissionRunner:
    """Flies the mission items through ``MissionExecutor``: starts and verifies each NAV item, runs DO
    items, holds CONDITION items, and reports progress as events."""

    def __init__(self, fc: Controller) -> None:
        self.fc = fc
        self.executor = MissionExecutor((), self._callbacks())
        self.speed_override: float | None = None     # horizontal speed [m/s] (DO_CHANGE_SPEED, set_speed)
        self.climb_override: float | None = None     # climb and descent speeds [m/s] (DO_CHANGE_SPEED 2, 3)
        self.descent_override: float | None = None
        self.reached: list[int] = []
        self.current = -1
        self.landing = False
        self.takeoff_if_missing = False
        """Start a mission from the ground even when its next NAV item is not a takeoff, by climbing to the
        default takeoff altitude first (PILOT_TKOFF_ALT), as PX4 missions do (to MIS_TAKEOFF_ALT). Off:
        ArduCopter's refusal, "Auto: Missing Takeoff Cmd"."""
        self._target: tuple[float, float, float] | None = None
        self._hold_until: float | None = None
        self._phase = MissionPhase.NONE
        self._rtl = ReturnToLaunch(fc)
        self._lander = Lander(fc)
        self._yaw_condition: float | None = None
        self.paused = False   # DO_PAUSE_CONTINUE: holding on the track of the current waypoint

    def _callbacks(self) -> MissionCallbacks:
        return MissionCallbacks(start_nav=self._start_nav, verify_nav=self._verify_nav,
                                do_command=self._do_command, verify_condition=self._verify_condition,
                                on_reached=self._on_reached, on_current=self._on_current,
                                on_complete=self._on_complete)

    # --- control from the flight controller ------------------------------------------------------------
    def load(self, mission: Mission) -> CommandResult:
        """Take a new mission; a running one restarts at item 0."""
        running = self.executor.state is MissionState.RUNNING
        self.executor = MissionExecutor(mission.items, self._callbacks())
        self.speed_override = self.climb_override = self.descent_override = None
        self.current = 0 if mission.items else -1
        if self._phase is MissionPhase.TAKEOFF:
            self._phase = MissionPhase.NONE
        if running and self.fc.mode is Mode.AUTO:
            self.start()
        return ACCEPTED

    def start(self) -> None:
        """Start or resume the mission at the current item."""
        if self.fc.armed and (not self.fc.landed or self.next_is_takeoff()):
            self.executor.start(self.fc.time)

    def pause(self) -> None:
        """Stop flying the mission (a mode change); it resumes at the same item."""
        self.paused = False
        self.executor.stop()
        if self._phase is MissionPhase.TAKEOFF:   # the takeoff before the mission: the new mode takes it over
            self._phase = MissionPhase.NONE

    @property
    def running(self) -> bool:
        """Whether the mission is being flown (started, not paused by a mode change, not complete)."""
        return self.executor.state is MissionState.RUNNING

    def pause_on_track(self) -> CommandResult:
        """DO_PAUSE_CONTINUE 0 in AUTO, as ArduCopter's ModeAuto::pause: only on the way to a waypoint
        (FAILED in a takeoff, landing, RTL, loiter, or once the waypoint is reached); stops and holds, the
        mission does not advance."""
        item = self.executor.items[self.current] if 0 <= self.current < len(self.executor.items) else None
        on_leg = (self.executor.state is MissionState.RUNNING and self._phase is MissionPhase.NAV and item is not None
                  and item.command in (Cmd.NAV_WAYPOINT, Cmd.NAV_SPLINE_WAYPOINT) and self._target is not None
                  and not self.fc.guidance.leg_done)
        if not on_leg:
            return CommandResult(Result.FAILED, "not on the way to a waypoint")
        self.paused = True
        self.fc.guidance.hold()
        return ACCEPTED

    def resume_on_track(self) -> CommandResult:
        """DO_PAUSE_CONTINUE 1 in AUTO: fly on to the waypoint the pause stopped short of."""
        if self.paused:
            self.paused = False
            if self._target is not None:
                self._fly_to(self._target)
        return ACCEPTED

    def verify_touchdown(self) -> None:
        """Landed on a landing item (NAV_LAND, NAV_RETURN_TO_LAUNCH): verify it now, before the disarm, so the
        mission advances (and completes) at touchdown."""
        if self.running:
            self.executor.update(self.fc.time)

    def set_current(self, index: int) -> bool:
        """MISSION_SET_CURRENT: make ``index`` the current item."""
        return self.executor.set_current(index, self.fc.time)

    def wants_takeoff(self) -> bool:
        """In AUTO on the ground: whether the mission wants to take off (its next NAV item is a takeoff)."""
        return self.fc.armed and self.fc.taking_off and self.next_is_takeoff()

    def can_start_from_ground(self) -> bool:
        """Whether the mission can start on the ground now: its next NAV item is a takeoff, or
        ``takeoff_if_missing`` adds one."""
        return self.next_is_takeoff() or (self.takeoff_if_missing and self.executor.next_nav_index() >= 0)

    def next_is_takeoff(self) -> bool:
        """Whether the next NAV item (past any DO items before it) is a takeoff: a mission can start from
        the ground only then (ArduCopter's starts_with_takeoff_cmd)."""
        i = self.executor.next_nav_index()
        return i >= 0 and self.executor.items[i].command == Cmd.NAV_TAKEOFF

    def update_on_ground(self) -> None:
        """Armed on the ground in AUTO: start the mission when it begins with a takeoff."""
        ex = self.executor
        if ex.state is not MissionState.RUNNING:
            if self.next_is_takeoff():
                ex.start(self.fc.time)
            elif self.can_start_from_ground() and self.fc.start_takeoff(self.fc.cfg.takeoff_alt_default).ok:
                self._phase = MissionPhase.TAKEOFF   # climb first; the mission starts at the top (update)
            return
        ex.update(self.fc.time)

    def update(self, dt: float) -> None:
        """One navigation tick of AUTO."""
        fc = self.fc
        ex = self.executor
        if self._phase is MissionPhase.TAKEOFF:
            if not fc.takeoff_complete():
                fc.fly_reference(dt)
                return
            self._phase = MissionPhase.NONE
            ex.start(fc.time)
        if ex.state is MissionState.RUNNING and not self.paused:
            ex.update(fc.time)
        if self._phase is MissionPhase.RTL:
            self._rtl.update(dt)
        elif self._phase is MissionPhase.LAND:
            self._lander.update(dt)
        else:
            if fc.taking_off:
                fc.takeoff_complete()
            fc.fly_reference(dt)

    # --- geometry ---------------------------------------------------------------------------------------
    def item_position(self, item: MissionItem) -> tuple[float, float, float]:
        """ENU position [m] of a mission item (lat = lon = 0 means 'here', as in ArduPilot)."""
        fc = self.fc
        ref = fc.guidance.ref
        frame = item.frame
        if frame == Frame.LOCAL_ENU:
            return (item.x, item.y, item.z)
        alt = item.z - fc.home_geo[2] if frame in (Frame.GLOBAL, Frame.GLOBAL_INT) else item.z
        if item.x == 0.0 and item.y == 0.0:
            return (ref.pos[0], ref.pos[1], fc.home_local[2] + alt)
        return fc.local_from_global(item.x, item.y, alt)

    def limits(self) -> SpeedLimits:
        """The waypoint limits (WPNAV_*) with the speeds a DO_CHANGE_SPEED or ``set_speed`` replaced."""
        w = self.fc.cfg.wp_limits
        return SpeedLimits(horizontal=self.speed_override or w.horizontal, up=self.climb_override or w.up,
                           down=self.descent_override or w.down, accel=w.accel, jerk=w.jerk)

    def _fly_to(self, target: tuple[float, float, float], yaw_deg: float = math.nan) -> None:
        fc = self.fc
        leg = fc.guidance.goto(target, self.limits())
        self._target = target
        if math.isfinite(yaw_deg) and yaw_deg != 0.0:
            fc.guidance.face(heading_from_compass_deg(yaw_deg))
        elif fc.cfg.wp_yaw_behavior in (1, 2) and math.hypot(leg.direction[0], leg.direction[1]) > 0.5 \
                and leg.length > 2.0:
            fc.guidance.face(math.atan2(leg.direction[1], leg.direction[0]))

    # --- executor callbacks -----------------------------------------------------------------------------
    def _start_nav(self, index: int, item: MissionItem) -> None:
        fc = self.fc
        self.paused = False
        self._phase = MissionPhase.NAV
        self._hold_until = None
        self._yaw_condition = None   # a CONDITION_YAW dropped by the last NAV item must not carry over
        self.landing = False
        cmd = item.command
        if cmd == Cmd.NAV_TAKEOFF:
            alt = item.z if item.frame not in (Frame.GLOBAL, Frame.GLOBAL_INT) else item.z - fc.home_geo[2]
            if fc.landed:
                fc.start_takeoff(alt)
                self._target = None
            else:
                x, y, _ = fc.est.pos
                self._fly_to((x, y, fc.home_local[2] + alt))
        elif cmd == Cmd.NAV_RETURN_TO_LAUNCH:
            self._phase = MissionPhase.RTL
            self.landing = True
            self._rtl.start()
        elif cmd == Cmd.NAV_LAND:
            target = self.item_position(item)
            if item.x == 0.0 and item.y == 0.0:
                self._begin_landing()
            else:
                self._fly_to((target[0], target[1], fc.est.pos[2]))
                self._phase = MissionPhase.LAND_APPROACH
        elif cmd == Cmd.NAV_DELAY:
            fc.guidance.hold()
            self._hold_until = fc.time + max(0.0, item.param1)
        elif cmd == Cmd.NAV_LOITER_TURNS:
            center = self.item_position(item)
            r = fc.guidance.ref
            radius = abs(item.param3) if math.isfinite(item.param3) and item.param3 != 0 else 10.0
            dx, dy = r.pos[0] - center[0], r.pos[1] - center[1]
            d = math.hypot(dx, dy)
            ux, uy = (dx / d, dy / d) if d > 1e-3 else (1.0, 0.0)
            self._fly_to((center[0] + radius * ux, center[1] + radius * uy, center[2]))
            self._circle = (center, radius, item.param1, item.param3 >= 0)
            self._phase = MissionPhase.LOITER_TURNS_APPROACH
        else:  # waypoints and loiters
            self._fly_to(self.item_position(item), item.param4)

    def _begin_landing(self) -> None:
        self._phase = MissionPhase.LAND
        self.landing = True
        self._lander.start()

    def _radius(self, item: MissionItem) -> float:
        r = item.param2 if item.command in (Cmd.NAV_WAYPOINT, Cmd.NAV_SPLINE_WAYPOINT) else 0.0
        return r if math.isfinite(r) and r > 0 else self.fc.cfg.wp_radius

    def _arrived(self, item: MissionItem) -> bool:
        fc = self.fc
        if not fc.guidance.leg_done or self._target is None:
            return False
        p, t = fc.est.pos, self._target
        return math.dist(p, t) <= max(self._radius(item), 0.5)

    def _verify_nav(self, index: int, item: MissionItem) -> bool:
        fc = self.fc
        cmd = item.command
        if cmd == Cmd.NAV_TAKEOFF:
            if self._target is None:
                return fc.takeoff_complete()
            return self._arrived(item)
        if cmd == Cmd.NAV_RETURN_TO_LAUNCH:
            return self._rtl.done
        if cmd == Cmd.NAV_LAND:
            if self._phase is MissionPhase.LAND_APPROACH and self._arrived(item):
                self._begin_landing()
            return self._phase is MissionPhase.LAND and fc.landed
        if cmd == Cmd.NAV_LOITER_UNLIM:
            return False
        if cmd == Cmd.NAV_DELAY:
            return self._hold_until is not None and fc.time >= self._hold_until
        if cmd == Cmd.NAV_LOITER_TURNS:
            if self._phase is MissionPhase.LOITER_TURNS_APPROACH and self._arrived(item):
                center, radius, turns, clockwise = self._circle
                speed = min(self.limits().horizontal, 5.0)
                fc.guidance.circle_around(center, radius, speed, turns, clockwise)
                self._phase = MissionPhase.LOITER_TURNS
            return self._phase is MissionPhase.LOITER_TURNS and fc.guidance.circle_done
        if self._hold_until is None:
            if not self._arrived(item):
                return False
            hold = item.param1 if cmd in (Cmd.NAV_WAYPOINT, Cmd.NAV_SPLINE_WAYPOINT, Cmd.NAV_LOITER_TIME) \
                else 0.0
            self._hold_until = fc.time + (hold if math.isfinite(hold) and hold > 0 else 0.0)
        return fc.time >= self._hold_until

    def change_speed(self, kind: int, speed: float) -> bool:
        """DO_CHANGE_SPEED, as ArduCopter's: speed type ``kind`` (0 air, 1 ground: horizontal; 2 climb;
        3 descent), ``speed`` [m/s] or -2 for the parameter's speed again. False when nothing changed."""
        name = {2: "climb_override", 3: "descent_override"}.get(kind, "speed_override")
        if speed == -2.0:
            setattr(self, name, None)
        elif math.isfinite(speed) and speed > 0:
            setattr(self, name, speed)
        else:
            return False
        self.fc.guidance.set_limits(self.limits(), self.fc.cfg.yaw_slew)
        return True

    def _do_command(self, index: int, item: MissionItem) -> None:
        fc = self.fc
        cmd = item.command
        if cmd == Cmd.DO_CHANGE_SPEED:
            # param1 speed type (0 air, 1 ground: horizontal; 2 climb; 3 descent), param2 speed [m/s]
            # (-2: back to the parameter's speed), as ArduCopter's do_change_speed.
            speed, kind = item.param2, int(item.param1) if math.isfinite(item.param1) else 1
            if not self.change_speed(kind, speed):
                return
            what = {2: "climb speed", 3: "descent speed"}.get(kind, "speed")
            value = "default" if speed == -2.0 else f"{speed:.1f} m/s"
            fc.emit(Severity.INFO, f"Mission: {what} {value}", "mission", index)
        elif cmd == Cmd.DO_SET_HOME:
            if item.param1 == 1 or (item.x == 0.0 and item.y == 0.0):
                fc.home_local = fc.est.pos
            else:
                alt = item.z - fc.home_geo[2] if item.frame in (Frame.GLOBAL, Frame.GLOBAL_INT) else item.z
                fc.home_local = fc.local_from_global(item.x, item.y, alt)
            fc.home_geo = fc.global_from_local(fc.home_local)
            fc.emit(Severity.INFO, "Mission: home set", "home", index)
        else:
            fc.emit(Severity.INFO, f"Mission: {item.name} ({item.param1:g}, {item.param2:g}, "
                    f"{item.param3:g}, {item.param4:g})", "payload", index)

    def _verify_condition(self, index: int, item: MissionItem, started: float) -> bool:
        fc = self.fc
        cmd = item.command
        if cmd == Cmd.CONDITION_DELAY:
            return fc.time - started >= max(0.0, item.param1)
        if cmd == Cmd.CONDITION_DISTANCE:
            if self._target is None:
                return True
            return math.dist(fc.est.pos, self._target) <= max(0.0, item.param1)
        if cmd == Cmd.CONDITION_YAW:
            if self._yaw_condition is None:
                if item.param4:   # relative: param3 direction (-1 ccw, 1 cw) in compass terms
                    direction = -1.0 if item.param3 < 0 else 1.0
                    target = fc.guidance.ref.yaw - direction * math.radians(item.param1)
                else:
                    target = heading_from_compass_deg(item.param1)
                self._yaw_condition = target
                fc.guidance.face(target)
            err = abs((self._yaw_condition - fc.est.euler[2] + math.pi) % (2 * math.pi) - math.pi)
            if err < math.radians(2.0):
                self._yaw_condition = None
                return True
            return False
        return True

    def _on_reached(self, index: int) -> None:
        self.reached.append(index)
        self.fc.emit(Severity.INFO, f"Reached command #{index}", "mission_reached", index)

    def _on_current(self, index: int) -> None:
        self.current = index

    def _on_complete(self) -> None:
        fc = self.fc
        fc.emit(Severity.INFO, "Mission complete", "mission_complete")
        if not fc.landed and self._phase not in (MissionPhase.RTL, MissionPhase.LAND):
            fc.guidance.hold()
