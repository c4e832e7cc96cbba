"""STABILIZE (ArduCopter/mode_stabilize.cpp): the pilot flies lean angles, yaw rate and thrust directly."""

from __future__ import annotations

from vfc.modes.base import ModeHandler
from vfc.types import Mode, Sticks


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
