"""The base of every mode (``ModeHandler``) and the stick shaping the pilot modes share."""

from __future__ import annotations

import math

from vfc.modes.context import Controller
from vfc.types import ACCEPTED, CommandResult, Mode, Result

STICK_DEADZONE = 0.1


def deadzone(v: float) -> float:
    """A stick value with the centre ``STICK_DEADZONE`` removed and the rest rescaled to [-1, 1]."""
    if abs(v) < STICK_DEADZONE:
        return 0.0
    return (v - math.copysign(STICK_DEADZONE, v)) / (1.0 - STICK_DEADZONE)


def climb_from_throttle(fc: Controller, throttle: float) -> float:
    """Climb rate [m/s] of a throttle stick in [0, 1]: centre holds, up to PILOT_SPEED_UP / _DN."""
    c = deadzone(2.0 * throttle - 1.0)
    return c * (fc.cfg.pilot_speed_up if c > 0 else fc.cfg.pilot_speed_down)


class ModeHandler:
    """Base of every mode: the hooks the flight controller calls."""

    mode: Mode
    needs_position = False

    def __init__(self, fc: Controller) -> None:
        self.fc = fc

    def can_enter(self) -> CommandResult:
        """Whether the mode may be entered now (a position mode needs a position estimate)."""
        if self.needs_position and not self.fc.est.position_ok:
            return CommandResult(Result.DENIED, "requires position (GPS)")
        return ACCEPTED

    def enter(self, previous: Mode) -> None:
        """Called once when the mode becomes active."""
        if not self.fc.landed:
            self.fc.hold_position_here()

    def exit(self) -> None:
        """Called once when another mode takes over."""

    def update(self, dt: float) -> None:
        """Fly (in the air, or leaving the ground)."""
        self.fc.fly_reference(dt)

    def update_on_ground(self, dt: float) -> None:
        """Armed, landed and idle."""

    def wants_thrust(self) -> bool:
        """True when the mode asks to leave the ground now (throttle up, a takeoff)."""
        return False

    def on_armed(self) -> None:
        """The motors were armed in this mode."""

    def on_disarmed(self) -> None:
        """The motors were disarmed in this mode."""

    def on_landed(self) -> None:
        """The land detector decided the vehicle has landed."""

    def pause(self) -> CommandResult:
        """Stop on the track and hold (DO_PAUSE_CONTINUE 0); most modes cannot, as in ArduCopter."""
        return CommandResult(Result.FAILED, f"mode {self.mode.value} cannot pause")

    def resume(self) -> CommandResult:
        """Carry on after ``pause`` (DO_PAUSE_CONTINUE 1)."""
        return CommandResult(Result.FAILED, f"mode {self.mode.value} cannot resume")
