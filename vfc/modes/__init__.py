"""Flight modes, with ArduCopter's meaning: one module per mode as ArduCopter's ``mode_*.cpp``.

Each mode is a small class with ``can_enter`` / ``enter`` / ``update`` / ``exit`` over the flight
controller's shared primitives (``fly_reference``, ``fly_attitude``, the guidance behaviours), written
against ``vfc.modes.context.Controller``. Shared behaviours are objects both their own mode and a mission
item use: the landing (``lander.Lander``) and the return (``rtl.ReturnToLaunch``). The mission runner AUTO
flies lives beside the executor, in ``vfc.mission.runner``.
"""

from vfc.modes.althold import AltHold
from vfc.modes.auto import Auto
from vfc.modes.base import STICK_DEADZONE, ModeHandler
from vfc.modes.brake import Brake
from vfc.modes.guided import GUIDED_ATTITUDE_TIMEOUT, GUIDED_VELOCITY_TIMEOUT, SETPOINT_LIFTOFF_HEIGHT, Guided
from vfc.modes.land import Land
from vfc.modes.lander import Lander
from vfc.modes.loiter import Loiter
from vfc.modes.poshold import PosHold
from vfc.modes.rtl import ReturnToLaunch, Rtl, RtlPhase
from vfc.modes.stabilize import Stabilize
from vfc.types import Mode

MODE_TABLE: dict[Mode, type[ModeHandler]] = {
    Mode.STABILIZE: Stabilize, Mode.ALT_HOLD: AltHold, Mode.LOITER: Loiter, Mode.POSHOLD: PosHold,
    Mode.BRAKE: Brake, Mode.GUIDED: Guided, Mode.LAND: Land, Mode.RTL: Rtl, Mode.AUTO: Auto,
}
"""The handler class of each mode the controller flies."""

__all__ = [
    "GUIDED_ATTITUDE_TIMEOUT",
    "GUIDED_VELOCITY_TIMEOUT",
    "MODE_TABLE",
    "SETPOINT_LIFTOFF_HEIGHT",
    "STICK_DEADZONE",
    "AltHold",
    "Auto",
    "Brake",
    "Guided",
    "Land",
    "Lander",
    "Loiter",
    "ModeHandler",
    "PosHold",
    "ReturnToLaunch",
    "Rtl",
    "RtlPhase",
    "Stabilize",
]
