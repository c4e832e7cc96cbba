"""Guidance: what the position reference does next. One active behaviour at a time:

* ``hold``: stop smoothly (jerk-limited) and hold the point where the reference came to rest;
* ``goto``: fly a straight jerk-limited leg to a point (waypoints, GUIDED position targets, RTL legs);
* ``velocity``: follow a target velocity (GUIDED velocity setpoints, LOITER sticks), held for a timeout;
* ``descend``: come down at a given speed, holding the horizontal position (landing);
* ``circle``: fly around a centre at a radius (NAV_LOITER_TURNS).

Yaw is slewed toward a target heading at ``ATC_SLEW_YAW``. All of it writes one ``Reference`` that the
position controller follows (Luukkonen eq. (29) takes its position, velocity and acceleration).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from sim.rotation import wrap_pi
from vfc.control.position import Reference
from vfc.control.trajectory import SpeedLimits, StraightLeg
from vfc.control.velocity import VelocityShaper


class GuidanceKind(enum.Enum):
    """The active behaviour (see the module docstring)."""

    HOLD = "hold"
    GOTO = "goto"
    VELOCITY = "velocity"
    DESCEND = "descend"
    CIRCLE = "circle"


@dataclass(slots=True)
class Circle:
    """A circle to fly: centre (ENU) [m], radius [m], target angular rate [rad/s] (+ counter-clockwise),
    angular acceleration [rad/s^2] of the ramp up to it, the bearing from the centre [rad], the angle to
    fly [rad], and the angular rate and angle flown so far."""

    center: tuple[float, float, float]
    radius: float
    rate: float
    angular_accel: float
    angle: float
    total_angle: float
    omega: float = 0.0
    flown: float = 0.0


class Guidance:
    """Produces the position reference for the active behaviour (see the module docstring)."""

    def __init__(self, limits: SpeedLimits, yaw_slew: float) -> None:
        self.ref = Reference()
        self.use_fastpath = True   # False: the legs advance in Python only (the reference)
        self.kind = GuidanceKind.HOLD
        self.leg: StraightLeg | None = None
        self.circle: Circle | None = None
        self.target_vel = (0.0, 0.0, 0.0)
        self.velocity_timeout = math.inf
        self.yaw_target: float | None = None
        self.yaw_rate_target = 0.0
        self.yaw_slew = yaw_slew
        self.shaper = VelocityShaper(limits.accel, limits.jerk)
        self.limits = limits

    # --- configuration ------------------------------------------------------------------------------
    def set_limits(self, limits: SpeedLimits, yaw_slew: float) -> None:
        """New speed limits (parameter change or DO_CHANGE_SPEED); a leg in flight adopts them."""
        self.limits = limits
        self.yaw_slew = yaw_slew
        self.set_shaping(limits.accel, limits.jerk)
        if self.leg is not None:
            self.leg.set_limits(limits)

    def set_shaping(self, accel: float, jerk: float) -> None:
        """Acceleration [m/s^2] and jerk [m/s^3] limits of the velocity shaper (hold, velocity, descend) until
        the next ``set_limits`` (BRAKE stops at twice the waypoint limits)."""
        self.shaper.accel, self.shaper.jerk = accel, jerk

    def reset_to(self, pos: tuple[float, float, float], vel: tuple[float, float, float], yaw: float) -> None:
        """Put the reference on the vehicle (bumpless start of a mode, or on the ground)."""
        r = self.ref
        r.pos[:] = list(pos)
        r.vel[:] = list(vel)
        r.acc[:] = [0.0, 0.0, 0.0]
        r.yaw = yaw
        r.yaw_rate = 0.0

    # --- behaviours ---------------------------------------------------------------------------------
    def hold(self) -> None:
        """Stop smoothly and hold where the reference stops."""
        self.kind = GuidanceKind.HOLD
        self.leg = None
        self.target_vel = (0.0, 0.0, 0.0)

    def goto(self, target: tuple[float, float, float], limits: SpeedLimits | None = None) -> StraightLeg:
        """Fly a straight leg from the reference's position to ``target``."""
        r = self.ref
        speed = math.sqrt(r.vel[0] ** 2 + r.vel[1] ** 2 + r.vel[2] ** 2)
        self.leg = StraightLeg((r.pos[0], r.pos[1], r.pos[2]), target, limits or self.limits)
        # Carry on at the current speed if it points along the new leg (no stop-and-go at a retarget).
        along = sum(r.vel[i] * self.leg.direction[i] for i in range(3))
        self.leg.v = max(0.0, min(along, speed, self.leg.v_max))
        self.kind = GuidanceKind.GOTO
        return self.leg

    def velocity(self, vel: tuple[float, float, float], timeout: float = math.inf) -> None:
        """Follow ``vel`` (ENU, m/s) for ``timeout`` seconds of simulated time, then stop."""
        self.kind = GuidanceKind.VELOCITY
        self.leg = None
        self.target_vel = vel
        self.velocity_timeout = timeout

    def descend(self, speed: float) -> None:
        """Descend at ``speed`` [m/s] holding the horizontal position."""
        self.kind = GuidanceKind.DESCEND
        self.leg = None
        self.target_vel = (0.0, 0.0, -abs(speed))

    def circle_around(self, center: tuple[float, float, float], radius: float, speed: float,
                      turns: float, clockwise: bool) -> None:
        """Circle ``center`` at ``radius`` [m] for ``turns`` turns, starting from the reference's bearing
        from the centre, at ``speed`` [m/s] or slower: as ArduCopter's AC_Circle, the speed is capped so the
        centripetal acceleration stays within the acceleration limit, sqrt(accel * radius), and is reached
        with that acceleration from rest."""
        r = self.ref
        radius = max(radius, 0.5)
        accel = self.limits.accel
        angle = math.atan2(r.pos[1] - center[1], r.pos[0] - center[0])
        speed = min(speed, math.sqrt(accel * radius))
        rate = speed / radius * (-1.0 if clockwise else 1.0)
        self.circle = Circle(center, radius, rate, accel / radius, angle, abs(turns) * 2.0 * math.pi)
        self.kind = GuidanceKind.CIRCLE
        self.leg = None

    def face(self, yaw: float | None, rate: float = 0.0) -> None:
        """Turn to heading ``yaw`` [rad, ENU: 0 = east, counter-clockwise] or, if None, hold yaw and turn at
        ``rate`` [rad/s]."""
        self.yaw_target = yaw
        self.yaw_rate_target = rate

    # --- stepping -----------------------------------------------------------------------------------
    def update(self, dt: float, vehicle_pos: tuple[float, float, float]) -> None:
        """Advance the reference by ``dt`` seconds."""
        r = self.ref
        if self.kind is GuidanceKind.GOTO and self.leg is not None:
            self.leg.use_fastpath = self.use_fastpath
            self.leg.advance(dt)
            self.leg.reference(r)
        elif self.kind is GuidanceKind.CIRCLE and self.circle is not None:
            self._update_circle(dt)
        else:
            target = self.target_vel
            if self.kind is GuidanceKind.VELOCITY:
                self.velocity_timeout -= dt
                if self.velocity_timeout <= 0.0:
                    self.hold()
                    target = self.target_vel
            elif self.kind is GuidanceKind.HOLD:
                target = (0.0, 0.0, 0.0)
            self.shaper.update(r, target, dt, vehicle_pos)
        self._update_yaw(dt)

    def _update_circle(self, dt: float) -> None:
        c, r = self.circle, self.ref
        assert c is not None, "a circle is flown only after start_circle"
        d_omega = max(-c.angular_accel * dt, min(c.angular_accel * dt, c.rate - c.omega))
        c.omega += d_omega
        step = c.omega * dt
        c.angle += step
        c.flown += abs(step)
        cos_a, sin_a = math.cos(c.angle), math.sin(c.angle)
        r.pos[0], r.pos[1], r.pos[2] = c.center[0] + c.radius * cos_a, c.center[1] + c.radius * sin_a, c.center[2]
        v = c.omega * c.radius
        r.vel[0], r.vel[1], r.vel[2] = -v * sin_a, v * cos_a, 0.0
        a_n = c.omega * c.omega * c.radius          # centripetal
        a_t = d_omega / dt * c.radius if dt > 0 else 0.0   # tangential, while the rate ramps up
        r.acc[0], r.acc[1], r.acc[2] = -a_n * cos_a - a_t * sin_a, -a_n * sin_a + a_t * cos_a, 0.0

    def _update_yaw(self, dt: float) -> None:
        r = self.ref
        if self.yaw_target is None:
            rate = max(-self.yaw_slew, min(self.yaw_slew, self.yaw_rate_target))
            r.yaw = wrap_pi(r.yaw + rate * dt)
            r.yaw_rate = rate
            return
        err = wrap_pi(self.yaw_target - r.yaw)
        step = max(-self.yaw_slew * dt, min(self.yaw_slew * dt, err))
        r.yaw = wrap_pi(r.yaw + step)
        r.yaw_rate = step / dt if dt > 0 else 0.0

    @property
    def leg_done(self) -> bool:
        """True when the current leg's reference has arrived (or there is no leg)."""
        return self.leg is None or self.leg.done

    @property
    def circle_done(self) -> bool:
        """True when the circle has been flown for its number of turns."""
        return self.circle is None or self.circle.flown >= self.circle.total_angle
