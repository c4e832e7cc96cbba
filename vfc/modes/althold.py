"""ALT_HOLD (ArduCopter/mode_althold.cpp): the pilot flies lean angles and yaw rate; the altitude is held."""

from __future__ import annotations

from vfc.modes.base import ModeHandler, climb_from_throttle
from vfc.types import Mode, Sticks


class AltHold(ModeHandler):
    """Pilot roll/pitch angles and yaw rate; altitude held, climb rate from the throttle stick."""

    mode = Mode.ALT_HOLD

    def _sticks(self) -> Sticks:
        return self.fc.pilot or Sticks()

    def enter(self, previous: Mode) -> None:
        fc = self.fc
        fc.guidance.reset_to(fc.est.pos, (0.0, 0.0, fc.est.vel[2]), fc.est.euler[2])

    def wants_thrust(self) -> bool:
        return climb_from_throttle(self.fc, self._sticks().throttle) > 0.0

    def update(self, dt: float) -> None:
        fc, s = self.fc, self._sticks()
        tilt = fc.cfg.limits.max_tilt
        fc.fly_attitude(s.roll * tilt, s.pitch * tilt, -s.yaw * fc.cfg.pilot_yaw_rate, None,
                        climb_from_throttle(fc, s.throttle), dt)
