"""Orbit: circle a centre at a radius and a tangential speed, facing as asked (PX4's Orbit mode).

PX4 1.15 (src/modules/flight_mode_manager/tasks/Orbit/FlightTaskOrbit.cpp, MAV_CMD_DO_ORBIT): the vehicle
first flies to the nearest point of the circle at the centre's altitude, then circles; a positive radius
circles clockwise seen from above, a negative one counter-clockwise; the radius is kept within
[RADIUS_MIN, MC_ORBIT_RAD_MAX] and the speed at most SPEED_MAX and at most what keeps the centripetal
acceleration within the guidance's acceleration limit (``Guidance.circle_around``). The heading follows
MAVLink's ORBIT_YAW_BEHAVIOUR.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from vfc.guidance import Guidance, GuidanceKind
from vfc.types import NavEstimate

RADIUS_MIN = 1.0         # m (FlightTaskOrbit's _radius_min)
SPEED_MAX = 10.0         # m/s (FlightTaskOrbit's _velocity_max)
DEFAULT_SPEED = 1.0      # m/s when none is given (FlightTaskOrbit's initial _velocity)
ARRIVE_DISTANCE = 0.5    # m from the circle at which the approach ends and circling begins


class OrbitYaw(enum.IntEnum):
    """MAVLink ORBIT_YAW_BEHAVIOUR."""

    FRONT_TO_CENTER = 0
    INITIAL_HEADING = 1
    UNCONTROLLED = 2
    FRONT_TANGENT = 3
    RC_CONTROLLED = 4


class OrbitPhase(enum.Enum):
    """Flying to the circle, or on it."""

    APPROACH = "approach"
    CIRCLING = "circling"


@dataclass(frozen=True, slots=True)
class OrbitRequest:
    """An orbit to fly: centre (ENU, m; its z is the altitude flown), radius [m] (> 0 clockwise), tangential
    speed [m/s] and yaw behaviour."""

    center: tuple[float, float, float]
    radius: float
    speed: float
    yaw: OrbitYaw


def clamp_request(req: OrbitRequest, max_radius: float) -> OrbitRequest:
    """The orbit as it is flown: |radius| in [RADIUS_MIN, max_radius], speed in (0, SPEED_MAX]."""
    radius = math.copysign(min(max(abs(req.radius), RADIUS_MIN), max(max_radius, RADIUS_MIN)), req.radius)
    speed = min(abs(req.speed), SPEED_MAX) or DEFAULT_SPEED
    return OrbitRequest(req.center, radius, speed, req.yaw)


class Orbit:
    """Flies one ``OrbitRequest`` through the controller's guidance (the GUIDED handler steps it), from the
    estimate ``est`` it starts at."""

    def __init__(self, guidance: Guidance, req: OrbitRequest, est: NavEstimate) -> None:
        self.guidance = guidance
        self.req = req
        self.phase = OrbitPhase.APPROACH
        self.initial_heading = est.euler[2]
        self._entry = self._nearest_point(est.pos)
        guidance.goto(self._entry)

    def _nearest_point(self, pos: tuple[float, float, float]) -> tuple[float, float, float]:
        cx, cy, cz = self.req.center
        x, y, _ = pos
        bearing = math.atan2(y - cy, x - cx) if math.hypot(x - cx, y - cy) > 1e-6 else 0.0
        r = abs(self.req.radius)
        return cx + r * math.cos(bearing), cy + r * math.sin(bearing), cz

    def update(self, pos: tuple[float, float, float]) -> bool:
        """Advance the phase and set the heading from the estimated position ``pos`` (ENU, m), before the
        controller flies the reference; False once something else has taken the guidance over (a hold, a
        new target): the orbit is over."""
        g, req = self.guidance, self.req
        if g.kind is not (GuidanceKind.GOTO if self.phase is OrbitPhase.APPROACH else GuidanceKind.CIRCLE):
            return False
        if self.phase is OrbitPhase.APPROACH and g.leg_done and math.dist(pos, self._entry) < ARRIVE_DISTANCE:
            self.phase = OrbitPhase.CIRCLING
            g.circle_around(req.center, abs(req.radius), req.speed, math.inf, req.radius > 0)
        x, y, _ = pos
        cx, cy, _ = req.center
        to_center = math.atan2(cy - y, cx - x)
        if req.yaw is OrbitYaw.FRONT_TO_CENTER:
            g.face(to_center)
        elif req.yaw is OrbitYaw.FRONT_TANGENT:
            g.face(to_center + (math.pi / 2 if req.radius > 0 else -math.pi / 2))
        else:   # initial heading (uncontrolled and RC-controlled have no yaw input here: hold it too)
            g.face(self.initial_heading)
        return True
