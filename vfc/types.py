"""Typed values passed between the flight controller and the outside: modes, results, events, estimates,
pilot input (the per-tick snapshot is ``vfc.snapshot.VehicleSnapshot``). ENU world, FLU body, SI units."""

from __future__ import annotations

import enum
from dataclasses import dataclass


class Mode(enum.Enum):
    """Flight modes, with ArduCopter's meaning (the MAVLink bridge owns their numbers on the wire)."""

    STABILIZE = "STABILIZE"   # pilot attitude and throttle
    ALT_HOLD = "ALT_HOLD"     # pilot attitude, held altitude, climb rate from the throttle stick
    AUTO = "AUTO"             # the mission
    GUIDED = "GUIDED"         # position / velocity / attitude targets from outside, takeoff
    LOITER = "LOITER"         # hold position; sticks move it
    RTL = "RTL"               # climb to RTL_ALT, return home, land
    LAND = "LAND"             # descend at the land speed, disarm on touchdown
    POSHOLD = "POSHOLD"       # hold position; sticks lean the vehicle
    BRAKE = "BRAKE"           # stop as fast as possible and hold


class StrValueEnum(str, enum.Enum):
    """An enum of strings that reads as its value in ``str()`` and f-strings (``enum.StrEnum`` of Python 3.11,
    which 3.10, the oldest Python vfc runs on, lacks)."""

    def __str__(self) -> str:
        return str(self.value)

    def __format__(self, spec: str) -> str:
        return format(str(self.value), spec)


class Flavour(StrValueEnum):
    """Whose flight policy the vehicle follows (``--flavour``): ArduCopter's or PX4's failsafes and habits."""

    ARDUPILOT = "ardupilot"
    PX4 = "px4"


# Modes that need a position estimate (GPS).
POSITION_MODES = frozenset({Mode.AUTO, Mode.GUIDED, Mode.LOITER, Mode.RTL, Mode.POSHOLD, Mode.BRAKE})
# Modes the vehicle may be armed in (ArduCopter refuses RTL, LAND and AUTO without its options).
ARMABLE_MODES = frozenset({Mode.STABILIZE, Mode.ALT_HOLD, Mode.GUIDED, Mode.LOITER, Mode.POSHOLD,
                           Mode.BRAKE, Mode.AUTO})


class Result(enum.Enum):
    """Outcome of a command, as MAV_RESULT names them."""

    ACCEPTED = "ACCEPTED"
    TEMPORARILY_REJECTED = "TEMPORARILY_REJECTED"
    DENIED = "DENIED"
    UNSUPPORTED = "UNSUPPORTED"
    FAILED = "FAILED"
    IN_PROGRESS = "IN_PROGRESS"


@dataclass(frozen=True, slots=True)
class CommandResult:
    """A command's result and, when not accepted, why."""

    result: Result
    reason: str = ""

    @property
    def ok(self) -> bool:
        """True when the command was accepted (or is in progress)."""
        return self.result in (Result.ACCEPTED, Result.IN_PROGRESS)


ACCEPTED = CommandResult(Result.ACCEPTED)


class Severity(enum.IntEnum):
    """Event severity, RFC 5424 numbering (the same as MAV_SEVERITY)."""

    EMERGENCY = 0
    ALERT = 1
    CRITICAL = 2
    ERROR = 3
    WARNING = 4
    NOTICE = 5
    INFO = 6
    DEBUG = 7


@dataclass(frozen=True, slots=True)
class Event:
    """Something that happened: a mode change, arming, a failsafe, mission progress...

    Attributes:
        time: simulated time [s].
        severity: how bad it is.
        text: human-readable text (what a STATUSTEXT carries).
        kind: machine-readable kind, e.g. "mode", "arm", "prearm", "failsafe", "mission", "payload".
        index: the mission item it concerns (vfc numbering), or -1.
    """

    time: float
    severity: Severity
    text: str
    kind: str = "info"
    index: int = -1


class LandedState(enum.Enum):
    """Landed state, as MAV_LANDED_STATE names them."""

    UNDEFINED = "UNDEFINED"
    ON_GROUND = "ON_GROUND"
    IN_AIR = "IN_AIR"
    TAKEOFF = "TAKEOFF"
    LANDING = "LANDING"


@dataclass(slots=True)
class NavEstimate:
    """What the controller believes: ENU position relative to home [m], velocity [m/s], acceleration [m/s^2],
    ZYX Euler angles [rad], FLU body rates [rad/s], and health flags."""

    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    vel: tuple[float, float, float] = (0.0, 0.0, 0.0)
    acc: tuple[float, float, float] = (0.0, 0.0, 0.0)
    euler: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rates: tuple[float, float, float] = (0.0, 0.0, 0.0)
    attitude_ok: bool = True
    altitude_ok: bool = True
    position_ok: bool = True


@dataclass(frozen=True, slots=True)
class Sticks:
    """Pilot input, normalised: roll, pitch, yaw in [-1, 1], throttle in [0, 1].

    Conventions as an RC transmitter in mode 2: roll +1 = right, pitch +1 = forward (nose down), yaw +1 =
    turn right (clockwise seen from above), throttle 0 = low, 0.5 = centre, 1 = high.
    """

    roll: float = 0.0
    pitch: float = 0.0
    throttle: float = 0.5
    yaw: float = 0.0


@dataclass(frozen=True, slots=True)
class AttitudeTarget:
    """What the position / pilot layer asks of the attitude loop: ZYX angles [rad], yaw rate [rad/s] and
    total thrust [N]."""

    roll: float
    pitch: float
    yaw: float
    yaw_rate: float
    thrust: float
