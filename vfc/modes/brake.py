"""BRAKE (ArduCopter/mode_brake.cpp): stop as fast as the acceleration limit allows and hold there."""

from __future__ import annotations

from vfc.modes.base import ModeHandler
from vfc.types import Mode


class Brake(ModeHandler):
    """Stop at twice the waypoint acceleration and jerk and hold there."""

    mode = Mode.BRAKE
    needs_position = True

    def enter(self, previous: Mode) -> None:
        fc = self.fc
        fc.hold_position_here()
        lim = fc.cfg.wp_limits
        fc.guidance.set_shaping(2.0 * lim.accel, 2.0 * lim.jerk)

    def exit(self) -> None:
        lim = self.fc.cfg.wp_limits
        self.fc.guidance.set_shaping(lim.accel, lim.jerk)
