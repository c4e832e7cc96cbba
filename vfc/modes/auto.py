"""AUTO (ArduCopter/mode_auto.cpp): fly the mission; the mission runner (``vfc.mission.runner``) does the
items."""

from __future__ import annotations

from vfc.modes.base import ModeHandler
from vfc.types import ACCEPTED, CommandResult, Mode, Result


class Auto(ModeHandler):
    """Fly the mission (see ``MissionRunner``)."""

    mode = Mode.AUTO
    needs_position = True

    def can_enter(self) -> CommandResult:
        base = super().can_enter()
        if not base.ok:
            return base
        if not self.fc.mission.items:
            return CommandResult(Result.DENIED, "no mission")
        if self.fc.armed and self.fc.landed and not self.fc.mission_runner.can_start_from_ground():
            return CommandResult(Result.DENIED, "Auto: Missing Takeoff Cmd")   # ArduCopter's refusal
        return ACCEPTED

    def enter(self, previous: Mode) -> None:
        if not self.fc.landed:
            self.fc.hold_position_here()
        self.fc.mission_runner.start()

    def exit(self) -> None:
        self.fc.mission_runner.pause()

    def pause(self) -> CommandResult:
        return self.fc.mission_runner.pause_on_track()

    def resume(self) -> CommandResult:
        return self.fc.mission_runner.resume_on_track()

    def wants_thrust(self) -> bool:
        return self.fc.mission_runner.wants_takeoff()

    def update(self, dt: float) -> None:
        self.fc.mission_runner.update(dt)

    def update_on_ground(self, dt: float) -> None:
        self.fc.mission_runner.update_on_ground()

    def on_armed(self) -> None:
        self.fc.mission_runner.start()

    def on_landed(self) -> None:
        runner = self.fc.mission_runner
        if runner.landing:
            # The landing item is verified at touchdown, before the disarm: ArduCopter's verify_RTL completes
            # on landing at ground idle (ArduCopter/mode_auto.cpp), and then the mission ends and disarms.
            runner.verify_touchdown()
            self.fc.disarm(reason="landed")
