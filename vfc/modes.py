"""Flight modes, with ArduCopter's meaning, and the mission runner that flies AUTO.

Each mode is a small class with ``can_enter`` / ``enter`` / ``update`` / ``exit`` over the flight
controller's shared primitives (``fly_reference``, ``fly_attitude``, the guidance behaviours). Shared
behaviours (return-to-launch, landing) are objects that both their own mode and a mission item use.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from vfc.control.position import attitude_from_acceleration
from vfc.control.trajectory import SpeedLimits
from vfc.mission.executor import MissionCallbacks, MissionExecutor, MissionState
from vfc.mission.geo import heading_from_compass_deg
from vfc.mission.items import Cmd, Frame, Mission, MissionItem
from vfc.orbit import Orbit, OrbitRequest
from vfc.types import ACCEPTED, CommandResult, LandedState, Mode, Result, Severity, Sticks

if TYPE_CHECKING:
    from vfc.flight_controller import FlightController

STICK_DEADZONE = 0.1
GUIDED_VELOCITY_TIMEOUT = 3.0    # s a velocity setpoint lasts without a refresh (ArduCopter's 3 s)
GUIDED_ATTITUDE_TIMEOUT = 1.0    # s an attitude setpoint lasts without a refresh
# m a position target must lie above the landed vehicle to take it off (``takeoff_on_setpoint``; PX4's
# MulticopterPositionControl takes off on any setpoint above: this margin keeps estimator noise on the
# ground from doing it).
SETPOINT_LIFTOFF_HEIGHT = 0.1


def _deadzone(v: float) -> float:
    if abs(v) < STICK_DEADZONE:
        return 0.0
    return (v - math.copysign(STICK_DEADZONE, v)) / (1.0 - STICK_DEADZONE)


def _climb_from_throttle(fc: FlightController, throttle: float) -> float:
    c = _deadzone(2.0 * throttle - 1.0)
    return c * (fc.cfg.pilot_speed_up if c > 0 else fc.cfg.pilot_speed_down)


class ModeHandler:
    """Base of every mode: the hooks the flight controller calls."""

    mode: Mode
    needs_position = False

    def __init__(self, fc: FlightController) -> None:
        self.fc = fc

    def can_enter(self) -> CommandResult:
        """Whether the mode may be entered now (a position mode needs a position estimate)."""
        if self.needs_position and not self.fc.est.position_ok:
            return CommandResult(Result.DENIED, "requires position (GPS)")
        return ACCEPTED

    def enter(self, previous: Mode) -> None:
        """Called once when the mode becomes active."""
        if not self.fc.landed:
            self.fc.hold_position_here()

    def exit(self) -> None:
        """Called once when another mode takes over."""

    def update(self, dt: float) -> None:
        """Fly (in the air, or leaving the ground)."""
        self.fc.fly_reference(dt)

    def update_on_ground(self, dt: float) -> None:
        """Armed, landed and idle."""

    def wants_thrust(self) -> bool:
        """True when the mode asks to leave the ground now (throttle up, a takeoff)."""
        return False

    def on_armed(self) -> None:
        """The motors were armed in this mode."""

    def on_disarmed(self) -> None:
        """The motors were disarmed in this mode."""

    def on_landed(self) -> None:
        """The land detector decided the vehicle has landed."""

    def pause(self) -> CommandResult:
        """Stop on the track and hold (DO_PAUSE_CONTINUE 0); most modes cannot, as in ArduCopter."""
        return CommandResult(Result.FAILED, f"mode {self.mode.value} cannot pause")

    def resume(self) -> CommandResult:
        """Carry on after ``pause`` (DO_PAUSE_CONTINUE 1)."""
        return CommandResult(Result.FAILED, f"mode {self.mode.value} cannot resume")


# --- pilot modes -----------------------------------------------------------------------------------------
class Stabilize(ModeHandler):
    """Pilot roll/pitch angles, yaw rate and throttle (thrust) directly."""

    mode = Mode.STABILIZE

    def _sticks(self) -> Sticks:
        return self.fc.pilot or Sticks(throttle=0.0)

    def wants_thrust(self) -> bool:
        return self._sticks().throttle > 0.05

    def update(self, dt: float) -> None:
        fc, s = self.fc, self._sticks()
        tilt = fc.cfg.limits.max_tilt
        hover, t_max = fc.model.hover_thrust, fc.cfg.limits.thrust_max
        thr = s.throttle
        thrust = hover * thr / 0.5 if thr <= 0.5 else hover + (t_max - hover) * (thr - 0.5) / 0.5
        fc.fly_attitude(s.roll * tilt, s.pitch * tilt, -s.yaw * fc.cfg.pilot_yaw_rate, thrust, None, dt)


class AltHold(ModeHandler):
    """Pilot roll/pitch angles and yaw rate; altitude held, climb rate from the throttle stick."""

    mode = Mode.ALT_HOLD

    def _sticks(self) -> Sticks:
        return self.fc.pilot or Sticks()

    def enter(self, previous: Mode) -> None:
        fc = self.fc
        fc.guidance.reset_to(fc.est.pos, (0.0, 0.0, fc.est.vel[2]), fc.est.euler[2])

    def wants_thrust(self) -> bool:
        return _climb_from_throttle(self.fc, self._sticks().throttle) > 0.0

    def update(self, dt: float) -> None:
        fc, s = self.fc, self._sticks()
        tilt = fc.cfg.limits.max_tilt
        fc.fly_attitude(s.roll * tilt, s.pitch * tilt, -s.yaw * fc.cfg.pilot_yaw_rate, None,
                        _climb_from_throttle(fc, s.throttle), dt)


class Loiter(ModeHandler):
    """Hold position; the sticks move the vehicle (velocity up to LOIT_SPEED) and climb or descend."""

    mode = Mode.LOITER
    needs_position = True

    def _sticks(self) -> Sticks:
        return self.fc.pilot or Sticks()

    def wants_thrust(self) -> bool:
        return _climb_from_throttle(self.fc, self._sticks().throttle) > 0.0

    def update(self, dt: float) -> None:
        fc, s = self.fc, self._sticks()
        fwd, right = _deadzone(s.pitch), _deadzone(s.roll)
        climb = _climb_from_throttle(fc, s.throttle)
        g = fc.guidance
        if fwd or right or climb:
            yaw = fc.est.euler[2]
            v = fc.cfg.loiter_speed
            vx = v * (fwd * math.cos(yaw) + right * math.sin(yaw))
            vy = v * (fwd * math.sin(yaw) - right * math.cos(yaw))
            g.velocity((vx, vy, climb))
        elif g.kind != "hold":
            g.hold()
        g.face(None, -_deadzone(s.yaw) * fc.cfg.pilot_yaw_rate)
        fc.fly_reference(dt)


class PosHold(Loiter):
    """Hold position like LOITER when the sticks are centred; sticks lean the vehicle directly."""

    mode = Mode.POSHOLD

    def update(self, dt: float) -> None:
        fc, s = self.fc, self._sticks()
        if _deadzone(s.pitch) or _deadzone(s.roll):
            tilt = fc.cfg.limits.max_tilt
            fc.fly_attitude(_deadzone(s.roll) * tilt, _deadzone(s.pitch) * tilt,
                            -_deadzone(s.yaw) * fc.cfg.pilot_yaw_rate, None,
                            _climb_from_throttle(fc, s.throttle), dt)
            fc.hold_position_here()   # on release, brake from where the vehicle is
            return
        super().update(dt)


class Brake(ModeHandler):
    """Stop as fast as the acceleration limit allows and hold there."""

    mode = Mode.BRAKE
    needs_position = True

    def enter(self, previous: Mode) -> None:
        fc = self.fc
        fc.hold_position_here()
        fc.guidance.shaper.accel = 2.0 * fc.cfg.wp_limits.accel
        fc.guidance.shaper.jerk = 2.0 * fc.cfg.wp_limits.jerk

    def exit(self) -> None:
        lim = self.fc.cfg.wp_limits
        self.fc.guidance.shaper.accel, self.fc.guidance.shaper.jerk = lim.accel, lim.jerk


# --- autonomous modes ----------------------------------------------------------------------------------
class Guided(ModeHandler):
    """Position, velocity or attitude targets from outside (GUIDED), and takeoff."""

    mode = Mode.GUIDED
    needs_position = True

    def __init__(self, fc: FlightController) -> None:
        super().__init__(fc)
        self.attitude_target: tuple[float, float, float, float] | None = None
        self.attitude_deadline = 0.0
        self.paused_target: tuple[float, float, float] | None = None   # the leg's end while paused
        self.paused = False
        self.orbit: Orbit | None = None

    def start_orbit(self, req: OrbitRequest) -> CommandResult:
        """Fly PX4's Orbit (vfc.orbit); any other target or a hold ends it."""
        fc = self.fc
        if not fc.armed or fc.landed:
            return CommandResult(Result.TEMPORARILY_REJECTED, "not flying (take off first)")
        self.attitude_target = None
        self.orbit = Orbit(fc, req)
        return ACCEPTED

    @property
    def orbiting(self) -> bool:
        """An orbit is being flown (or approached)."""
        return self.orbit is not None

    def goto(self, target: tuple[float, float, float], yaw: float | None = None) -> CommandResult:
        """Fly to ``target`` (ENU, m) and hold there; optionally turn to ``yaw`` [rad ENU]."""
        fc = self.fc
        if fc.armed and fc.landed and fc.takeoff_on_setpoint and \
                target[2] - fc.est.pos[2] > SETPOINT_LIFTOFF_HEIGHT:
            r = fc.start_takeoff(target[2] - fc.home_local[2])   # PX4: OFFBOARD takes off to its setpoint
            if not r.ok:
                return r
        if not fc.armed or fc.landed:
            return CommandResult(Result.TEMPORARILY_REJECTED, "not flying (take off first)")
        self.attitude_target = None
        self.orbit = None
        if self.paused:   # ArduCopter keeps a new target while paused and flies it on resume
            self.paused_target = target
        else:
            fc.guidance.goto(target)
        if yaw is not None:
            fc.guidance.face(yaw)
        return ACCEPTED

    def pause(self) -> CommandResult:
        """Stop and hold; the target flown to is kept for ``resume`` (ArduCopter's ModeGuided::pause)."""
        g = self.fc.guidance
        if not self.paused:
            self.paused = True
            self.paused_target = g.leg.end if g.kind == "goto" and g.leg is not None else None
            g.hold()
        return ACCEPTED

    def resume(self) -> CommandResult:
        """Fly on to the target kept by ``pause`` (or just hold if there was none)."""
        if self.paused:
            self.paused = False
            if self.paused_target is not None:
                self.fc.guidance.goto(self.paused_target)
            self.paused_target = None
        return ACCEPTED

    def velocity(self, vel: tuple[float, float, float], yaw: float | None = None,
                 yaw_rate: float | None = None) -> CommandResult:
        """Fly at ``vel`` (ENU, m/s) for up to 3 s unless refreshed."""
        fc = self.fc
        if not fc.armed or fc.landed:
            return CommandResult(Result.TEMPORARILY_REJECTED, "not flying (take off first)")
        self.attitude_target = None
        self.orbit = None
        fc.guidance.velocity(vel, GUIDED_VELOCITY_TIMEOUT)
        if yaw is not None or yaw_rate is not None:
            fc.guidance.face(yaw, yaw_rate or 0.0)
        return ACCEPTED

    def attitude(self, roll: float, pitch: float, yaw: float, thrust_fraction: float) -> CommandResult:
        """Fly given angles [rad] and a thrust fraction of maximum for up to 1 s unless refreshed."""
        fc = self.fc
        if not fc.armed:
            return CommandResult(Result.TEMPORARILY_REJECTED, "not armed")
        self.attitude_target = (roll, pitch, yaw, thrust_fraction)
        self.orbit = None
        self.attitude_deadline = fc.time + GUIDED_ATTITUDE_TIMEOUT
        return ACCEPTED

    def wants_thrust(self) -> bool:
        return self.attitude_target is not None and self.attitude_target[3] > 0.05

    def update(self, dt: float) -> None:
        fc = self.fc
        if self.attitude_target is not None:
            if fc.time > self.attitude_deadline:
                self.attitude_target = None
                fc.hold_position_here()
            else:
                roll, pitch, yaw, frac = self.attitude_target
                fc._yaw_manual = yaw
                fc.fly_attitude(roll, pitch, 0.0, frac * fc.model.max_thrust, None, dt)
                return
        if fc.taking_off:
            fc.takeoff_complete()
        if self.orbit is not None and not self.orbit.update():
            self.orbit = None
        fc.fly_reference(dt)


class Land(ModeHandler):
    """Descend at the land speed holding position (or level, without GPS); disarm on touchdown."""

    mode = Mode.LAND

    def __init__(self, fc: FlightController) -> None:
        super().__init__(fc)
        self.lander = Lander(fc)

    def enter(self, previous: Mode) -> None:
        super().enter(previous)
        self.lander.start()

    def update(self, dt: float) -> None:
        self.lander.update(dt)

    def on_landed(self) -> None:
        self.fc.disarm(reason="landed")


class Lander:
    """The descent of a landing: LAND_SPEED_HIGH above LAND_ALT_LOW, LAND_SPEED below (ArduCopter).

    Without a position estimate it holds the lean the position loop last needed to stay put (its integral
    term through eq. (26): the trim of the estimated attitude, the wind) rather than the estimate's level.
    Without GPS nothing onboard sees a tilt error (the accelerometer of a drag-free airframe reads thrust
    alone), so levelling the estimate turned a trim of about 1 deg into a drift: GPS lost in a hover at 10 m
    (LAND_ALT_LOW 3 m), the isogai2016 frame touched down at 3.8-5.3 m/s in 4 of 6 seeds; holding the trim,
    at most 2.7 m/s. Drift from the gyro-bias error remains (tests/reliability/test_faults.py).
    """

    def __init__(self, fc: FlightController) -> None:
        self.fc = fc

    def start(self) -> None:
        """Begin descending from here."""
        fc = self.fc
        if not fc.landed:
            fc.landed_state = LandedState.LANDING
            fc.emit(Severity.INFO, "Landing", "land")

    def speed(self) -> float:
        """Descent speed now [m/s]."""
        cfg = self.fc.cfg
        return cfg.land_speed_high if self.fc.alt_above_home() > cfg.land_alt_low else cfg.land_speed

    def update(self, dt: float) -> None:
        """Descend one navigation tick."""
        fc = self.fc
        if fc.landed:
            return
        fc.landed_state = LandedState.LANDING
        if fc.est.position_ok:
            fc.guidance.descend(self.speed())
            fc.fly_reference(dt)
        else:
            ix, iy, _ = fc.position_control.integral
            roll, pitch, _ = attitude_from_acceleration((ix, iy, 0.0), fc.est.euler[2], fc.model.mass,
                                                        fc.model.gravity)
            fc.fly_attitude(roll, pitch, 0.0, None, -self.speed(), dt)


class ReturnToLaunch:
    """RTL: climb to RTL_ALT (or stay higher; never above an enabled altitude fence), fly home, hover
    RTL_LOIT_TIME, then land or descend to RTL_ALT_FINAL (ArduCopter's RTL)."""

    def __init__(self, fc: FlightController) -> None:
        self.fc = fc
        self.phase = "idle"
        self.lander = Lander(fc)
        self._timer = 0.0
        self._alt = 0.0

    def start(self) -> None:
        """Begin the return from where the vehicle is."""
        fc = self.fc
        cfg = fc.cfg
        if fc.landed:
            self.phase = "done"
            return
        fc.hold_position_here()
        cur = fc.alt_above_home()
        alt = max(cur, cfg.rtl_alt) if cfg.rtl_alt > 0 else cur
        p = fc.params
        if int(p["FENCE_ENABLE"]) and int(p["FENCE_TYPE"]) & 1:
            # As ArduCopter: never climb above the altitude fence (less its margin) to return; never descend.
            alt = min(alt, p["FENCE_ALT_MAX"] - p["FENCE_MARGIN"])
        self._alt = max(alt, cur)
        x, y, _ = fc.est.pos
        fc.guidance.goto((x, y, fc.home_local[2] + self._alt))
        self.phase = "climb"

    def update(self, dt: float) -> None:
        """One navigation tick of the return."""
        fc, cfg = self.fc, self.fc.cfg
        g = fc.guidance
        hx, hy, hz = fc.home_local
        if self.phase == "climb" and g.leg_done:
            leg = g.goto((hx, hy, hz + self._alt), cfg.speed_limits(cfg.rtl_speed))
            if cfg.wp_yaw_behavior == 1 and leg.length > 2.0:
                g.face(math.atan2(leg.direction[1], leg.direction[0]))
            self.phase = "return"
        elif self.phase == "return" and g.leg_done:
            self.phase, self._timer = "loiter", 0.0
        elif self.phase == "loiter":
            self._timer += dt
            if self._timer >= cfg.rtl_loiter_time:
                if cfg.rtl_alt_final > 0:
                    g.goto((hx, hy, hz + cfg.rtl_alt_final))
                    self.phase = "final"
                else:
                    self.phase = "land"
                    self.lander.start()
        if self.phase == "land":
            self.lander.update(dt)
        else:
            fc.fly_reference(dt)

    @property
    def done(self) -> bool:
        """True once landed (or holding at RTL_ALT_FINAL)."""
        fc = self.fc
        return self.phase == "done" or (self.phase == "land" and fc.landed) or (
            self.phase == "final" and fc.guidance.leg_done)


class Rtl(ModeHandler):
    """Return to launch (see ``ReturnToLaunch``); disarm on touchdown."""

    mode = Mode.RTL
    needs_position = True

    def __init__(self, fc: FlightController) -> None:
        super().__init__(fc)
        self.rtl = ReturnToLaunch(fc)

    def enter(self, previous: Mode) -> None:
        self.rtl.start()

    def update(self, dt: float) -> None:
        self.rtl.update(dt)

    def on_landed(self) -> None:
        self.fc.disarm(reason="landed")


class Auto(ModeHandler):
    """Fly the mission (see ``MissionRunner``)."""

    mode = Mode.AUTO
    needs_position = True

    def can_enter(self) -> CommandResult:
        base = super().can_enter()
        if not base.ok:
            return base
        if not self.fc.mission.items:
            return CommandResult(Result.DENIED, "no mission")
        if self.fc.armed and self.fc.landed and not self.fc.mission_runner.can_start_from_ground():
            return CommandResult(Result.DENIED, "Auto: Missing Takeoff Cmd")   # ArduCopter's refusal
        return ACCEPTED

    def enter(self, previous: Mode) -> None:
        if not self.fc.landed:
            self.fc.hold_position_here()
        self.fc.mission_runner.start()

    def exit(self) -> None:
        self.fc.mission_runner.pause()

    def pause(self) -> CommandResult:
        return self.fc.mission_runner.pause_on_track()

    def resume(self) -> CommandResult:
        return self.fc.mission_runner.resume_on_track()

    def wants_thrust(self) -> bool:
        return self.fc.mission_runner.wants_takeoff()

    def update(self, dt: float) -> None:
        self.fc.mission_runner.update(dt)

    def update_on_ground(self, dt: float) -> None:
        self.fc.mission_runner.update_on_ground()

    def on_armed(self) -> None:
        self.fc.mission_runner.start()

    def on_landed(self) -> None:
        runner = self.fc.mission_runner
        if runner.landing:
            # The landing item is verified at touchdown, before the disarm: ArduCopter's verify_RTL completes
            # on landing at ground idle (ArduCopter/mode_auto.cpp), and then the mission ends and disarms.
            if runner.running:
                runner.executor.update(self.fc.time)
            self.fc.disarm(reason="landed")


MODE_TABLE: dict[Mode, type[ModeHandler]] = {
    Mode.STABILIZE: Stabilize, Mode.ALT_HOLD: AltHold, Mode.LOITER: Loiter, Mode.POSHOLD: PosHold,
    Mode.BRAKE: Brake, Mode.GUIDED: Guided, Mode.LAND: Land, Mode.RTL: Rtl, Mode.AUTO: Auto,
}


# --- AUTO: the mission runner --------------------------------------------------------------------------
class MissionRunner:
    """Flies the mission items through ``MissionExecutor``: starts and verifies each NAV item, runs DO
    items, holds CONDITION items, and reports progress as events."""

    def __init__(self, fc: FlightController) -> None:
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
        self._phase = ""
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
        if self._phase == "takeoff":
            self._phase = ""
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
        if self._phase == "takeoff":   # the takeoff before the mission: the new mode takes it over
            self._phase = ""

    @property
    def running(self) -> bool:
        """Whether the mission is being flown (started, not paused by a mode change, not complete)."""
        return self.executor.state is MissionState.RUNNING

    def pause_on_track(self) -> CommandResult:
        """DO_PAUSE_CONTINUE 0 in AUTO, as ArduCopter's ModeAuto::pause: only on the way to a waypoint
        (FAILED in a takeoff, landing, RTL, loiter, or once the waypoint is reached); stops and holds, the
        mission does not advance."""
        item = self.executor.items[self.current] if 0 <= self.current < len(self.executor.items) else None
        on_leg = (self.executor.state is MissionState.RUNNING and self._phase == "nav" and item is not None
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
                self._phase = "takeoff"   # climb first; the mission starts at the top (update)
            return
        ex.update(self.fc.time)

    def update(self, dt: float) -> None:
        """One navigation tick of AUTO."""
        fc = self.fc
        ex = self.executor
        if self._phase == "takeoff":
            if not fc.takeoff_complete():
                fc.fly_reference(dt)
                return
            self._phase = ""
            ex.start(fc.time)
        if ex.state is MissionState.RUNNING and not self.paused:
            ex.update(fc.time)
        if self._phase == "rtl":
            self._rtl.update(dt)
        elif self._phase == "land":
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
        self._phase = "nav"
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
            self._phase = "rtl"
            self.landing = True
            self._rtl.start()
        elif cmd == Cmd.NAV_LAND:
            target = self.item_position(item)
            if item.x == 0.0 and item.y == 0.0:
                self._begin_landing()
            else:
                self._fly_to((target[0], target[1], fc.est.pos[2]))
                self._phase = "land_approach"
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
            self._phase = "loiter_turns_approach"
        else:  # waypoints and loiters
            self._fly_to(self.item_position(item), item.param4)

    def _begin_landing(self) -> None:
        self._phase = "land"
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
            if self._phase == "land_approach" and self._arrived(item):
                self._begin_landing()
            return self._phase == "land" and fc.landed
        if cmd == Cmd.NAV_LOITER_UNLIM:
            return False
        if cmd == Cmd.NAV_DELAY:
            return self._hold_until is not None and fc.time >= self._hold_until
        if cmd == Cmd.NAV_LOITER_TURNS:
            if self._phase == "loiter_turns_approach" and self._arrived(item):
                center, radius, turns, clockwise = self._circle
                speed = min(self.limits().horizontal, 5.0)
                fc.guidance.circle_around(center, radius, speed, turns, clockwise)
                self._phase = "loiter_turns"
            return self._phase == "loiter_turns" and fc.guidance.circle_done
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
        if not fc.landed and self._phase not in ("rtl", "land"):
            fc.guidance.hold()
