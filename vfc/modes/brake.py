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
        fc.guidance.shaper.accel = 2.0 * fc.cfg.wp_limits.accel
        fc.guidance.shaper.jerk = 2.0 * fc.cfg.wp_limits.jerk

    def exit(self) -> None:
        lim = self.fc.cfg.wp_limits
        self.fc.guidance.shaper.accel, self.fc.guidance.shaper.jerk = lim.accel, lim.jerk
