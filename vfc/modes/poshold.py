"""POSHOLD (ArduCopter/mode_poshold.cpp): LOITER's hold with the sticks centred; sticks lean the vehicle."""

from __future__ import annotations

from vfc.modes.base import climb_from_throttle, deadzone
from vfc.modes.loiter import Loiter
from vfc.types import Mode


class PosHold(Loiter):
    """Hold position like LOITER when the sticks are centred; sticks lean the vehicle directly."""

    mode = Mode.POSHOLD

    def update(self, dt: float) -> None:
        fc, s = self.fc, self._sticks()
        if deadzone(s.pitch) or deadzone(s.roll):
            tilt = fc.cfg.limits.max_tilt
            fc.fly_attitude(deadzone(s.roll) * tilt, deadzone(s.pitch) * tilt,
                            -deadzone(s.yaw) * fc.cfg.pilot_yaw_rate, None,
                            climb_from_throttle(fc, s.throttle), dt)
            fc.hold_position_here()   # on release, brake from where the vehicle is
            return
        super().update(dt)
