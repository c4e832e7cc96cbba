"""Trajectories between waypoints: smooth and limited in speed, acceleration and jerk.

Two generators:

* ``StraightLeg``: a straight 3-D leg from one point to another, flown with a jerk-limited speed profile
  along the path. Speed is limited horizontally and vertically (``WPNAV_SPEED``, ``WPNAV_SPEED_UP``,
  ``WPNAV_SPEED_DN``), acceleration by ``WPNAV_ACCEL`` and jerk by ``WPNAV_JERK``, and the vehicle comes to
  rest at the end. It is advanced online, once per navigation tick, so a speed change applies at once.
* ``jounce_profile``: Luukkonen's heuristic of eq. (28): the jounce (fourth derivative of position) as
  three sine arcs that raise the acceleration to a value and lower it back, a coast of ``c`` seconds, and
  the mirror image to stop; integrated four times to position (Luukkonen Fig. 9-10).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import ModuleType

import numpy as np

from vfc.control.position import Reference

_c: ModuleType | None
try:  # the compiled leg step is optional (vfc._fastpath, built by setup.py when a C compiler is present)
    from vfc import _fastpath as _c
except ImportError:  # pragma: no cover - exercised on machines without a compiler
    _c = None


@dataclass(frozen=True, slots=True)
class SpeedLimits:
    """Limits of a leg: horizontal speed, climb and descent speed [m/s], acceleration [m/s^2], jerk [m/s^3]."""

    horizontal: float
    up: float
    down: float
    accel: float
    jerk: float

    def __post_init__(self) -> None:
        for name in ("horizontal", "up", "down", "accel", "jerk"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"speed limit {name} must be a finite number > 0, got {v}")


Phases = tuple[tuple[float, float], ...]


def _const_jerk(s: float, v: float, a: float, jerk: float, t: float) -> tuple[float, float, float]:
    """Path position, speed and acceleration after ``t`` seconds of constant ``jerk``."""
    return (s + t * (v + t * (0.5 * a + t * jerk / 6.0)), v + t * (a + 0.5 * jerk * t), a + jerk * t)


def _brake_plan(v: float, a: float, accel: float, jerk: float) -> Phases:
    """The hardest stop from speed ``v`` and acceleration ``a`` as (jerk, duration) phases: jerk -J down to
    the peak deceleration, hold it (at most ``accel``), jerk +J back to 0 just as the speed reaches 0.

    A negative ``v`` counts as 0 (the path never reverses). From a state that brakes harder than that (the
    speed would reach 0 before the deceleration is released) the plan releases at +J until the speed is 0.
    """
    v = max(v, 0.0)
    if v <= 0.0 and a <= 0.0:
        return ()
    if a < -accel:   # the acceleration limit was just lowered below the current braking: release to it
        t = (-accel - a) / jerk
        _, v1, a1 = _const_jerk(0.0, v, a, jerk, t)
        return ((jerk, t), *_brake_plan(v1, a1, accel, jerk)) if v1 > 0.0 else ((jerk, t),)
    if a < 0.0 and v < a * a / (2.0 * jerk):
        return ((jerk, (-a - math.sqrt(max(0.0, a * a - 2.0 * jerk * v))) / jerk),)
    peak = math.sqrt(0.5 * a * a + jerk * v)
    hold = 0.0
    if peak > accel:
        peak = accel
        hold = (v + 0.5 * a * a / jerk - accel * accel / jerk) / accel
    return ((-jerk, (a + peak) / jerk), (0.0, hold), (jerk, peak / jerk))


def _follow(s: float, v: float, a: float, phases: Phases, t: float) -> tuple[float, float, float, bool]:
    """(s, v, a) after ``t`` seconds along ``phases``, and whether they are over (then at rest)."""
    for jerk, duration in phases:
        step = min(duration, t)
        s, v, a = _const_jerk(s, v, a, jerk, step)
        t -= step
        if t <= 0.0 and step < duration:
            return s, v, a, False
    return s, 0.0, 0.0, True


def _stop_distance(v: float, a: float, accel: float, jerk: float) -> float:
    """Distance of the hardest stop from speed ``v`` and acceleration ``a`` (``_brake_plan``)."""
    return _follow(0.0, v, a, _brake_plan(v, a, accel, jerk), math.inf)[0]


class StraightLeg:
    """A straight leg flown with a jerk-limited speed profile (position, velocity, acceleration reference).

    The path parameter s runs from 0 to the leg length L. Each ``advance(dt)`` moves (s, v, a) with the
    largest constant jerk (|jerk| <= the jerk limit, |a| <= accel) after which v can still be held to v_max
    (the path speed that keeps both the horizontal and vertical limits) and a full jerk-limited stop still
    fits before L, so the reference brakes in time and arrives at rest; a long leg takes the time-optimal
    L / v_max + v_max / accel + accel / jerk to within a step.
    """

    use_fastpath = True   # False (on a leg, or its Guidance's): ``advance`` runs the Python only (the reference)

    def __init__(self, start: tuple[float, float, float], end: tuple[float, float, float],
                 limits: SpeedLimits, initial_speed: float = 0.0) -> None:
        self.start = start
        self.end = end
        diff = (end[0] - start[0], end[1] - start[1], end[2] - start[2])
        self.length = math.sqrt(diff[0] ** 2 + diff[1] ** 2 + diff[2] ** 2)
        self.direction = tuple(c / self.length for c in diff) if self.length > 1e-9 else (0.0, 0.0, 0.0)
        self.s = 0.0
        self.v = max(0.0, initial_speed)
        self.a = 0.0
        self.set_limits(limits)

    def set_limits(self, limits: SpeedLimits) -> None:
        """Change the limits mid-leg (DO_CHANGE_SPEED, a WPNAV_SPEED parameter change)."""
        self.limits = limits
        dx, dy, dz = self.direction
        h = math.hypot(dx, dy)
        v = math.inf
        if h > 1e-9:
            v = limits.horizontal / h
        if dz > 1e-9:
            v = min(v, limits.up / dz)
        elif dz < -1e-9:
            v = min(v, limits.down / -dz)
        self.v_max = v if math.isfinite(v) else limits.horizontal

    @property
    def done(self) -> bool:
        """True once the reference has arrived at the end and stopped."""
        return self.s >= self.length and self.v == 0.0

    def remaining(self) -> float:
        """Path length still to go [m]."""
        return max(0.0, self.length - self.s)

    def _speed_jerk(self, v: float, a: float, dt: float) -> float:
        """Jerk for one step of ``dt`` that keeps the speed at or below v_max, or (over it, after a limit was
        lowered) brings it down without dipping below.

        After the step the acceleration a' must be releasable to 0 in whole steps at most the jerk limit
        without passing v_max: v' + a'^2 / (2 J) + |a'| dt / 2 <= v_max, with v' = v + (a + a') dt / 2 (the
        |a'| dt / 2 covers the last, partial step; without it the release overshoots v_max or rings).
        Under the limit this is the largest such a' (>= 0); over it, the most negative a' whose release
        still ends at or above v_max.
        """
        jm = self.limits.jerk
        h = 0.5 * dt
        c = v + a * h - self.v_max          # > 0: even a' = 0 ends the step above v_max
        root = math.sqrt(4.0 * h * h + 2.0 * abs(c) / jm)
        a_next = jm * (root - 2.0 * h) if c <= 0.0 else jm * (2.0 * h - root)
        return (a_next - a) / dt

    def _fits(self, v: float, a: float, jerk: float, dt: float) -> bool:
        """True if after one step of ``jerk`` the leg can still stop at its end (``_stop_distance``)."""
        s1, v1, a1 = _const_jerk(self.s, v, a, jerk, dt)
        return s1 + _stop_distance(v1, a1, self.limits.accel, self.limits.jerk) <= self.length

    def advance(self, dt: float) -> None:
        """Move the reference by ``dt`` seconds.

        While a stop still fits: the largest constant jerk (within the jerk and acceleration limits) that
        keeps the speed limit (``_speed_jerk``) and after which the hardest stop still fits before the end
        (found by bisection on the step that starts braking). Once on that boundary: follow the stop plan
        itself, which switches phase mid-step where it must, and so arrives at rest exactly at the end.

        With ``vfc._fastpath`` built and ``use_fastpath``, the same step in C in the same operation order
        (``leg_advance``: the same numbers, tests/unit/test_trajectory.py); it declines (the Python below
        runs) for a number that is not finite.
        """
        if not dt > 0.0:
            raise ValueError(f"leg time step dt must be > 0 s, got {dt}")
        if self.done:
            return
        am, jm = self.limits.accel, self.limits.jerk
        if _c is not None and self.use_fastpath:
            out = _c.leg_advance(self.s, self.v, self.a, self.length, self.v_max, am, jm, dt)
            if out is not None:
                self.s, self.v, self.a = out
                return
        s, v, a = self.s, self.v, self.a
        j_lo, j_hi = max(-jm, (-am - a) / dt), min(jm, (am - a) / dt)
        if j_hi < j_lo:                  # |a| above a limit just lowered: bring it back at full jerk
            j_lo = j_hi = -jm if a > 0.0 else jm
        j_top = max(j_lo, min(j_hi, self._speed_jerk(v, a, dt)))
        arrived = False
        if self._fits(v, a, j_top, dt):
            s, v, a = _const_jerk(s, v, a, j_top, dt)
        elif self._fits(v, a, j_lo, dt) and self.length - s - _stop_distance(v, a, am, jm) > 1e-9:
            lo, hi = j_lo, j_top         # the step that starts braking: land on the boundary
            while hi - lo > 1e-9 * jm:
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if self._fits(v, a, mid, dt) else (lo, mid)
            s, v, a = _const_jerk(s, v, a, lo, dt)
        else:                            # on the boundary (or past it: entered too fast): brake by the plan
            s, v, a, arrived = _follow(s, v, a, _brake_plan(v, a, am, jm), dt)
        if arrived or s >= self.length or v <= 0.0:
            s, v, a = self.length, 0.0, 0.0
        self.s, self.v, self.a = s, v, a

    def reference(self, ref: Reference) -> None:
        """Write the current position, velocity and acceleration along the leg into ``ref``."""
        ux, uy, uz = self.direction
        sx, sy, sz = self.start
        s, v, a = self.s, self.v, self.a
        ref.pos[0], ref.pos[1], ref.pos[2] = sx + ux * s, sy + uy * s, sz + uz * s
        ref.vel[0], ref.vel[1], ref.vel[2] = ux * v, uy * v, uz * v
        ref.acc[0], ref.acc[1], ref.acc[2] = ux * a, uy * a, uz * a

    def cross_track_error(self, pos: tuple[float, float, float]) -> float:
        """Distance [m] from ``pos`` to the leg's line segment."""
        sx, sy, sz = self.start
        px, py, pz = pos[0] - sx, pos[1] - sy, pos[2] - sz
        ux, uy, uz = self.direction
        t = max(0.0, min(self.length, px * ux + py * uy + pz * uz))
        return math.sqrt((px - ux * t) ** 2 + (py - uy * t) ** 2 + (pz - uz * t) ** 2)


@dataclass(frozen=True)
class JounceProfile:
    """Samples of a trajectory planned by the jounce heuristic: t [s] and position and its derivatives."""

    t: np.ndarray
    jounce: np.ndarray
    jerk: np.ndarray
    acc: np.ndarray
    vel: np.ndarray
    pos: np.ndarray

    def at(self, t: float) -> tuple[float, float, float]:
        """Position, velocity and acceleration at time ``t`` (held at the end values after the profile)."""
        return (float(np.interp(t, self.t, self.pos)), float(np.interp(t, self.t, self.vel)),
                float(np.interp(t, self.t, self.acc)))


def jounce_pulse(t: np.ndarray | float, a: float, b: float) -> np.ndarray:
    """The accelerating jounce pulse of Luukkonen eq. (28) over [0, 4b].

    a sin(pi t / b) on [0, b], then one negative arc of double width, -a sin(pi (t - b) / (2b)) on [b, 3b],
    then a sin(pi t / b - 3 pi) on [3b, 4b]. The paper prints the middle arc as -a sin(pi t / b - pi), a full
    sine period that would not return the jerk to zero; the double-width arc is the one that does what the
    text says ("the first half increases acceleration to a certain value and then the second half decreases
    it back to zero"), so the pulse ends at zero jerk and zero acceleration, at constant velocity.
    """
    t = np.asarray(t, dtype=float)
    out = np.zeros_like(t)
    m1 = (t >= 0) & (t <= b)
    m2 = (t > b) & (t <= 3 * b)
    m3 = (t > 3 * b) & (t <= 4 * b)
    out[m1] = a * np.sin(np.pi * t[m1] / b)
    out[m2] = -a * np.sin(np.pi * (t[m2] - b) / (2 * b))
    out[m3] = a * np.sin(np.pi * t[m3] / b - 3 * np.pi)
    return out


def jounce_profile(a: float, b: float, c: float, dt: float = 1e-4, t_end: float | None = None) -> JounceProfile:
    """The heuristic trajectory of Luukkonen section 5.1: accelerate (eq. (28)), coast ``c`` s, decelerate.

    The decelerating half is the mirror image (the negated pulse) starting at 4b + c. The jounce is
    integrated four times with the trapezoid rule on a ``dt`` grid; after 8b + c the vehicle is at rest.
    With a = 1, b = 0.5, c = 2 this is the paper's example of Fig. 10.

    Raises:
        ValueError: a not finite, b not > 0, c not >= 0, dt not in (0, b / 10], t_end not >= 0.
    """
    checks = (("a", a, "a finite number", True), ("b", b, "a finite number > 0", b > 0),
              ("c", c, "a finite number >= 0", c >= 0),
              ("dt", dt, "a step > 0 and <= b / 10", 0 < dt <= b / 10),
              ("t_end", t_end, "a finite time >= 0", t_end is None or t_end >= 0))
    for name, value, want, ok in checks:
        if value is not None and not (math.isfinite(value) and ok):
            raise ValueError(f"jounce_profile: {name} must be {want}, got {value}")
    t_stop = 8 * b + c
    t_end = t_stop + 1.0 if t_end is None else t_end
    t = np.arange(0.0, t_end + dt / 2, dt)
    jounce = jounce_pulse(t, a, b) - jounce_pulse(t - (4 * b + c), a, b)

    def integrate(y: np.ndarray) -> np.ndarray:
        out = np.zeros_like(y)
        out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * dt)
        return out

    jerk = integrate(jounce)
    acc = integrate(jerk)
    vel = integrate(acc)
    pos = integrate(vel)
    return JounceProfile(t=t, jounce=jounce, jerk=jerk, acc=acc, vel=vel, pos=pos)
