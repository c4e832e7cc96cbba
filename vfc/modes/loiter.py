"""LOITER (ArduCopter/mode_loiter.cpp): hold position; the sticks fly a velocity and a climb rate."""

from __future__ import annotations

import math

from vfc.guidance import GuidanceKind
from vfc.modes.base import ModeHandler, climb_from_throttle, deadzone
from vfc.types import Mode, Sticks


class Loiter(ModeHandler):
    """Hold position; the sticks move the vehicle (velocity up to LOIT_SPEED) and climb or descend."""

    mode = Mode.LOITER
    needs_position = True

    def _sticks(self) -> Sticks:
        return self.fc.pilot or Sticks()

    def wants_thrust(self) -> bool:
        return climb_from_throttle(self.fc, self._sticks().throttle) > 0.0

    def update(self, dt: float) -> None:
        fc, s = self.fc, self._sticks()
        fwd, right = deadzone(s.pitch), deadzone(s.roll)
        climb = climb_from_throttle(fc, s.throttle)
        g = fc.guidance
        if fwd or right or climb:
            yaw = fc.est.euler[2]
            v = fc.cfg.loiter_speed
            vx = v * (fwd * math.cos(yaw) + right * math.sin(yaw))
            vy = v * (fwd * math.sin(yaw) - right * math.cos(yaw))
            g.velocity((vx, vy, climb))
        elif g.kind is not GuidanceKind.HOLD:
            g.hold()
        g.face(None, -deadzone(s.yaw) * fc.cfg.pilot_yaw_rate)
        fc.fly_reference(dt)
