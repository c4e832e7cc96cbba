"""GUIDED (ArduCopter/mode_guided.cpp): position, velocity and attitude targets from outside, the takeoff,
and PX4's Orbit (``vfc.orbit``)."""

from __future__ import annotations

from vfc.guidance import GuidanceKind
from vfc.modes.base import ModeHandler
from vfc.modes.context import Controller
from vfc.orbit import Orbit, OrbitRequest
from vfc.types import ACCEPTED, CommandResult, Mode, Result

GUIDED_VELOCITY_TIMEOUT = 3.0    # s a velocity setpoint lasts without a refresh (ArduCopter's 3 s)
GUIDED_ATTITUDE_TIMEOUT = 1.0    # s an attitude setpoint lasts without a refresh
# m a position target must lie above the landed vehicle to take it off (``takeoff_on_setpoint``; PX4's
# MulticopterPositionControl takes off on any setpoint above: this margin keeps estimator noise on the
# ground from doing it).
SETPOINT_LIFTOFF_HEIGHT = 0.1


class Guided(ModeHandler):
    """Position, velocity or attitude targets from outside (GUIDED), and takeoff."""

    mode = Mode.GUIDED
    needs_position = True

    def __init__(self, fc: Controller) -> None:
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
        self.orbit = Orbit(fc.guidance, req, fc.est)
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
            self.paused_target = g.leg.end if g.kind is GuidanceKind.GOTO and g.leg is not None else None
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
                fc.hold_yaw(yaw)
                fc.fly_attitude(roll, pitch, 0.0, frac * fc.model.max_thrust, None, dt)
                return
        if fc.taking_off:
            fc.takeoff_complete()
        if self.orbit is not None and not self.orbit.update(fc.est.pos):
            self.orbit = None
        fc.fly_reference(dt)
