"""RC input as ArduCopter reads it: the channels a ground station overrides (RC_CHANNELS_OVERRIDE), the
sticks they make through RCMAP_* and RCn_MIN/MAX/TRIM/REVERSED, and the flight-mode switch.

The mode switch is ArduCopter's ``read_mode_switch`` (libraries/RC_Channel/RC_Channel.cpp
``read_6pos_switch`` and ``debounce_completed``; ArduCopter/RC_Channel_Copter.cpp ``mode_switch_changed``):
the PWM of channel FLTMODE_CH falls in one of six bands (below 1231, 1361, 1491, 1621, 1750, and above),
a band held for 200 ms is a new switch position, and a new position sets the mode FLTMODE1..6 names (an
ArduCopter mode number). A position only acts when it changes, so a mode set otherwise (a command, a
failsafe) stays until the switch moves. An overridden channel counts for RC_OVERRIDE_TIME (3 s, ArduPilot's
default) after the last override that set it.
"""

from __future__ import annotations

from collections.abc import Sequence

from vfc.params import ParamRegistry
from vfc.types import Mode, Sticks

# ArduCopter's custom_mode numbers (ArduCopter/mode.h) of the modes vfc flies.
ARDUCOPTER_MODE_NUMBERS: dict[Mode, int] = {
    Mode.STABILIZE: 0, Mode.ALT_HOLD: 2, Mode.AUTO: 3, Mode.GUIDED: 4, Mode.LOITER: 5, Mode.RTL: 6,
    Mode.LAND: 9, Mode.POSHOLD: 16, Mode.BRAKE: 17,
}
MODE_FROM_NUMBER = {number: mode for mode, number in ARDUCOPTER_MODE_NUMBERS.items()}

CHANNELS = 18                       # RC_CHANNELS_OVERRIDE carries 18
MAPPED_CHANNELS = 16                # RCMAP_* and RCn_MIN/MAX/TRIM/REVERSED exist for channels 1-16
PWM_MIN, PWM_MAX = 800, 2200        # RC_MIN_LIMIT_PWM, RC_MAX_LIMIT_PWM: outside is no input
SWITCH_BANDS = (1231, 1361, 1491, 1621, 1750)   # upper bounds (exclusive) of positions 0..4
SWITCH_DEBOUNCE = 0.2               # s a position must hold (SWITCH_DEBOUNCE_TIME_MS)
RC_OVERRIDE_TIME = 3.0              # s an override stays valid


def switch_position(pwm: int) -> int | None:
    """The 6-position switch position (0..5) of ``pwm``, None outside the valid PWM range."""
    if not PWM_MIN < pwm < PWM_MAX:
        return None
    return next((k for k, top in enumerate(SWITCH_BANDS) if pwm < top), 5)


class RcInput:
    """The overridden RC channels (1-based), their times, and the mode switch (see the module docstring)."""

    def __init__(self) -> None:
        self.pwm: list[int | None] = [None] * CHANNELS
        self.time: list[float] = [float("-inf")] * CHANNELS
        self._switch_current = -1
        self._switch_pending = -1
        self._switch_edge = 0.0

    def override(self, pwms: Sequence[int], now: float) -> None:
        """Take an override: a PWM in (800, 2200) sets its channel; anything else leaves it as it is."""
        for k, pwm in enumerate(pwms[:CHANNELS]):
            if PWM_MIN <= pwm <= PWM_MAX:
                self.pwm[k], self.time[k] = int(pwm), now

    def channel(self, number: int, now: float) -> int | None:
        """PWM of channel ``number`` (1-based) if overridden within RC_OVERRIDE_TIME, else None."""
        if not 1 <= number <= CHANNELS or now - self.time[number - 1] > RC_OVERRIDE_TIME:
            return None
        return self.pwm[number - 1]

    def sticks(self, p: ParamRegistry, previous: Sticks, now: float) -> Sticks | None:
        """The sticks of the channels RCMAP_ROLL/PITCH/THROTTLE/YAW name, scaled by their RCn_MIN, MAX, TRIM
        and REVERSED (ArduPilot's RC_Channel ranges); a channel not overridden keeps ``previous``; None
        when none of the four is. ``p``: the parameters (RCMAP_*, RCn_*)."""

        def axis(name: str, default: float, centred: bool) -> tuple[float, bool]:
            ch = int(p[f"RCMAP_{name}"])
            pwm = self.channel(ch, now) if 1 <= ch <= MAPPED_CHANNELS else None   # RCn_* exist for 1-16
            if pwm is None:
                return default, False
            lo, hi, trim = p[f"RC{ch}_MIN"], p[f"RC{ch}_MAX"], p[f"RC{ch}_TRIM"]
            if centred:
                span = (hi - trim) if pwm >= trim else (trim - lo)
                value = (pwm - trim) / span if span > 0 else 0.0
            else:
                value = (pwm - lo) / (hi - lo) if hi > lo else 0.0
            if int(p[f"RC{ch}_REVERSED"]):
                value = -value if centred else 1.0 - value
            return max(-1.0 if centred else 0.0, min(1.0, value)), True

        roll, r = axis("ROLL", previous.roll, True)
        pitch, q = axis("PITCH", -previous.pitch, True)
        throttle, t = axis("THROTTLE", previous.throttle, False)
        yaw, y = axis("YAW", previous.yaw, True)
        if not (r or q or t or y):
            return None
        return Sticks(roll=roll, pitch=-pitch, throttle=throttle, yaw=yaw)   # pitch stick low = nose down

    def update_mode_switch(self, p: ParamRegistry, now: float) -> tuple[int, int] | None:
        """Read the FLTMODE_CH switch once (navigation rate): when its position changed, the FLTMODEn slot
        (1..6) it selects and the ArduCopter mode number that slot holds (the controller sets the mode);
        None otherwise."""
        ch = int(p["FLTMODE_CH"])
        pwm = self.channel(ch, now) if ch > 0 else None
        position = switch_position(pwm) if pwm is not None else None
        if position is None:
            return None
        if position == self._switch_current:
            self._switch_pending = position
            return None
        if position != self._switch_pending:
            self._switch_pending, self._switch_edge = position, now
            return None
        if now - self._switch_edge < SWITCH_DEBOUNCE:
            return None
        self._switch_current = position
        return position + 1, int(p[f"FLTMODE{position + 1}"])
