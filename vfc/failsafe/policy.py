"""The failsafe framework: one pure ``update(time, inputs, settings)`` over a table of rows.

Modelled on PX4's commander failsafe framework (src/modules/commander/failsafe/framework.cpp): every tick the
controller hands over what it knows (``Inputs``), each row of the flavour's table (``Row``: condition, delay,
action, clear) is checked, and the policy answers what to announce and what to do (``Outcome``). The policy
owns only its own state (which failsafes are on, how long each condition has held); it never touches the
controller, which applies the outcomes (``vfc.failsafe.react``). So each row can be tested on its own.

A row's life: its condition holds -> its timer counts ``Inputs.dt`` (reset to 0 when the condition ends or
the row may not raise now) -> once the timer reaches the row's delay, the failsafe is raised: announced (its
text, unless empty) and, if the vehicle is flying (or the row acts on the ground too), its action taken.
While it is on it is not raised again (unless the row repeats). When the condition ends, a row that clears
announces its clear text (empty: silently) and is off; a latched row stays on.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

from vfc.types import Mode, Severity, StrValueEnum

if TYPE_CHECKING:
    from vfc.failsafe.settings import FailsafeSettings


class Failsafe(StrValueEnum):
    """The failsafes, by the name the vehicle reports (``VehicleStatus.failsafes``, the log's bits)."""

    CRASH = "crash"
    GPS = "gps"
    BARO = "baro"
    BATTERY_CRITICAL = "battery_critical"
    BATTERY_LOW = "battery_low"
    FENCE = "fence"
    GCS = "gcs"
    OFFBOARD_LOSS = "offboard_loss"
    PILOT_LOSS = "pilot_loss"


class Action(enum.Enum):
    """ArduCopter's failsafe actions."""

    NONE = "none"            # announce only
    RTL = "rtl"              # RTL (not from RTL or LAND); LAND when RTL cannot be entered (no position)
    LAND = "land"
    BRAKE = "brake"          # BRAKE; LAND without a position
    ALT_HOLD = "alt_hold"    # ALT_HOLD (FS_EKF_ACTION 2), no fallback
    DISARM = "disarm"        # the crash check: the vehicle is marked crashed and disarmed


class Px4Action(enum.Enum):
    """PX4's failsafe actions (COM_OBL_RC_ACT, NAV_RCL_ACT), valued by the name PX4 announces. Each ends
    OFFBOARD."""

    NONE = "none"
    POSITION = "position"        # POSCTL (LOITER)
    ALTITUDE = "altitude"        # ALTCTL (ALT_HOLD)
    STABILIZED = "stabilized"    # STABILIZED (STABILIZE)
    RETURN = "return"            # Return (RTL)
    LAND = "land"
    HOLD = "hold"                # Hold (GUIDED, stopping where the vehicle is)
    TERMINATE = "terminate"      # these three stop the motors at once
    DISARM = "disarm"
    LOCKDOWN = "lockdown"


class Inputs(NamedTuple):
    """What the controller knows at a failsafe tick (immutable; a named tuple: built at every tick, it must
    be cheap).

    Times: ``dt`` and ``gcs_silence`` are simulated seconds; ``link_time``, ``last_setpoint`` and
    ``last_pilot`` are the MAVLink link's wall clock (clients stream on wall time), as the bridge reports it.
    """

    dt: float = 0.1
    armed: bool = False
    landed: bool = True
    mode: Mode = Mode.STABILIZE
    crash: bool = False                       # the crash check fired (attitude or thrust, 2 s)
    position_ok: bool = True
    gps_fix: bool = True
    altitude_ok: bool = True
    voltage: float = 12.6                     # V
    consumed_mah: float = 0.0
    height: float = 0.0                       # m above home
    distance: float = 0.0                     # m from home, horizontally
    inside_polygon: bool = True               # inside the fence polygons (True when none is checked)
    gcs_silence: float | None = None          # s since the last ground-station heartbeat (None: never heard)
    gcs_link_lost: bool | None = None         # the bridge's verdict (None: no bridge watches the link)
    offboard: bool = False                    # setpoints fly the vehicle (PX4's OFFBOARD)
    link_time: float = 0.0
    last_setpoint: float = float("-inf")
    last_pilot: float | None = None           # None: no pilot input heard yet


def always(inp: Inputs, s: FailsafeSettings) -> bool:
    return True


def no_delay(s: FailsafeSettings) -> float:
    return 0.0


@dataclass(frozen=True)
class Row:
    """One failsafe of a table.

    Attributes:
        failsafe: which one.
        condition: it holds now.
        action: what to do when it is raised.
        text: its announcement ("" for none).
        delay: seconds the condition must hold first.
        may_raise: whether it may be raised now (False: the timer waits at 0; on or off, it stays so).
        clears: it goes off when the condition ends (False: latched).
        cleared: the announcement when it goes off ("" for none).
        reason: the reason given for the mode change (None: the text).
        severity: of the announcement.
        reported: listed among the vehicle's failsafes (HEARTBEAT, SYS_STATUS, the log).
        acts_on_ground: the action is taken disarmed or landed too (else only in flight).
        repeats: raised at every tick its condition holds, even while on.
        group: at most one row of a group is raised per tick (the first in the table).
    """

    failsafe: Failsafe
    condition: Callable[[Inputs, FailsafeSettings], bool]
    action: Callable[[Inputs, FailsafeSettings], Action | Px4Action]
    text: Callable[[Inputs, FailsafeSettings], str]
    delay: Callable[[FailsafeSettings], float] = no_delay
    may_raise: Callable[[Inputs, FailsafeSettings], bool] = always
    clears: bool = True
    cleared: str = ""
    reason: Callable[[Inputs, FailsafeSettings], str] | None = None
    severity: Severity = Severity.CRITICAL
    reported: bool = True
    acts_on_ground: bool = False
    repeats: bool = False
    group: str = ""


class Change(enum.Enum):
    RAISED = "raised"
    CLEARED = "cleared"


@dataclass(frozen=True, slots=True)
class Outcome:
    """What a tick decided for one failsafe: announce ``text`` (if any) and take ``action`` (None: none)."""

    failsafe: Failsafe
    change: Change
    text: str
    severity: Severity
    action: Action | Px4Action | None = None
    reason: str = ""
    reported: bool = True


@dataclass
class FailsafePolicy:
    """A table of rows and its state (see the module docstring)."""

    table: tuple[Row, ...]
    active: set[Failsafe] = field(default_factory=set)
    timers: dict[Failsafe, float] = field(default_factory=dict)

    def update(self, time: float, inputs: Inputs, settings: FailsafeSettings) -> list[Outcome]:
        """One failsafe tick at simulated ``time``: the outcomes, in table order."""
        out: list[Outcome] = []
        raised_groups: set[str] = set()
        flying = inputs.armed and not inputs.landed
        for row in self.table:
            fs = row.failsafe
            if not row.condition(inputs, settings):
                self.timers[fs] = 0.0
                if fs in self.active and row.clears:
                    self.active.discard(fs)
                    out.append(Outcome(fs, Change.CLEARED, row.cleared, Severity.INFO, reported=row.reported))
                continue
            if not row.may_raise(inputs, settings):
                self.timers[fs] = 0.0
                continue
            held = self.timers[fs] = self.timers.get(fs, 0.0) + inputs.dt
            if held < row.delay(settings) or (fs in self.active and not row.repeats):
                continue
            if row.group:
                if row.group in raised_groups:
                    continue
                raised_groups.add(row.group)
            self.active.add(fs)
            text = row.text(inputs, settings)
            act = row.action(inputs, settings) if flying or row.acts_on_ground else None
            out.append(Outcome(fs, Change.RAISED, text, row.severity, act,
                               row.reason(inputs, settings) if row.reason is not None else text, row.reported))
        return out
