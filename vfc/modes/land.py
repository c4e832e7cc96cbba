"""LAND (ArduCopter/mode_land.cpp): descend where the vehicle is and disarm on touchdown."""

from __future__ import annotations

from vfc.modes.base import ModeHandler
from vfc.modes.context import Controller
from vfc.modes.lander import Lander
from vfc.types import Mode


class Land(ModeHandler):
    """Descend at the land speed holding position (or level, without GPS); disarm on touchdown."""

    mode = Mode.LAND

    def __init__(self, fc: Controller) -> None:
        super().__init__(fc)
        self.lander = Lander(fc)

    def enter(self, previous: Mode) -> None:
        super().enter(previous)
        self.lander.start()

    def update(self, dt: float) -> None:
        self.lander.update(dt)

    def on_landed(self) -> None:
        self.fc.disarm(reason="landed")
