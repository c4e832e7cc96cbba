"""The failsafe hookup: the controller's state as the policy's ``Inputs``, and the policy's outcomes applied
to the controller (announced as events of kind "failsafe", listed in its failsafes, the actions taken).

Typed against ``Controller`` (what it needs of the flight controller), so the failsafe package does not
know ``vfc.flight_controller``."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from vfc.failsafe.policy import Action, Change, FailsafePolicy, Inputs, Outcome, Px4Action
from vfc.failsafe.settings import FailsafeSettings
from vfc.mission.items import Fence
from vfc.types import CommandResult, Mode, NavEstimate, Severity

# The vehicle mode each PX4 action flies (HOLD in GUIDED only stops there).
PX4_ACTION_MODES = {Px4Action.POSITION: Mode.LOITER, Px4Action.ALTITUDE: Mode.ALT_HOLD,
                    Px4Action.STABILIZED: Mode.STABILIZE, Px4Action.RETURN: Mode.RTL, Px4Action.LAND: Mode.LAND,
                    Px4Action.HOLD: Mode.GUIDED}
PX4_STOPS = frozenset({Px4Action.TERMINATE, Px4Action.DISARM, Px4Action.LOCKDOWN})


@dataclass
class LinkState:
    """What the MAVLink link tells the controller, on the link's wall clock [s]: the time of its latest round,
    of the latest setpoint and pilot input (None: none heard), and whether setpoints fly the vehicle
    (PX4's OFFBOARD)."""

    time: float = 0.0
    last_setpoint: float = -math.inf
    last_pilot: float | None = None
    offboard: bool = False


class Controller(Protocol):
    """What the hookup reads and drives of the flight controller."""

    time: float
    mode: Mode
    armed: bool
    landed: bool
    crashed: bool
    est: NavEstimate
    gps_fix: bool
    battery: tuple[float, float, float, float]
    home_local: tuple[float, float, float]
    fence: Fence | None
    failsafes: set[str]
    gcs_last_heartbeat: float | None
    gcs_link_external: bool
    gcs_link_lost: bool
    link: LinkState

    def set_mode(self, mode: Mode, reason: str = "") -> CommandResult: ...
    def disarm(self, force: bool = False, reason: str = "") -> CommandResult: ...
    def hold_position_here(self) -> None: ...
    def emit(self, severity: Severity, text: str, kind: str = "info", index: int = -1) -> None: ...
    def check_crash(self, dt: float) -> bool: ...
    def global_from_local(self, pos: tuple[float, float, float]) -> tuple[float, float, float]: ...


def inputs_of(fc: Controller, s: FailsafeSettings, dt: float) -> Inputs:
    """The controller's state for one failsafe tick (runs its crash check: it counts ``dt``)."""
    crash = fc.check_crash(dt)
    pos, home = fc.est.pos, fc.home_local
    flying = fc.armed and not fc.landed
    inside = True
    if s.fence.enabled and flying and s.fence.kinds & 4 and fc.fence is not None:
        lat, lon, _ = fc.global_from_local(pos)
        inside = fc.fence.contains(lat, lon)
    last = fc.gcs_last_heartbeat
    link = fc.link
    # Positional, in the fields' order (a named tuple is built several times faster so than by keyword).
    return Inputs(dt, fc.armed, fc.landed, fc.mode, crash, fc.est.position_ok, fc.gps_fix, fc.est.altitude_ok,
                  fc.battery[0], fc.battery[2], pos[2] - home[2], math.hypot(pos[0] - home[0], pos[1] - home[1]),
                  inside, None if last is None else fc.time - last,
                  fc.gcs_link_lost if fc.gcs_link_external else None,
                  link.offboard, link.time, link.last_setpoint, link.last_pilot)


def link_inputs_of(fc: Controller, dt: float) -> Inputs:
    """What the link rows read (``vfc.failsafe.px4.LINK_TABLE``): flight state, mode and the link's."""
    link = fc.link
    return Inputs(dt=dt, armed=fc.armed, landed=fc.landed, mode=fc.mode, offboard=link.offboard,
                  link_time=link.time, last_setpoint=link.last_setpoint, last_pilot=link.last_pilot)


def run(fc: Controller, policy: FailsafePolicy, s: FailsafeSettings, inputs: Inputs) -> None:
    """One tick of a policy: its update on ``inputs``, the outcomes applied."""
    for outcome in policy.update(fc.time, inputs, s):
        apply(fc, outcome)


def apply(fc: Controller, o: Outcome) -> None:
    """Announce an outcome, keep the failsafe list, take the action."""
    if o.change is Change.CLEARED:
        fc.failsafes.discard(o.failsafe)
        if o.text:
            fc.emit(Severity.INFO, o.text, "failsafe")
        return
    if o.reported:
        fc.failsafes.add(o.failsafe)
    if o.text:
        fc.emit(o.severity, o.text, "failsafe")
    if isinstance(o.action, Px4Action):
        _take_px4(fc, o.action, o.reason)
    elif o.action is not None:
        _take(fc, o.action, o.reason)


def _take(fc: Controller, action: Action, why: str) -> None:
    """ArduCopter's actions (``Action``)."""
    if action is Action.RTL:
        if fc.mode is not Mode.RTL and fc.mode is not Mode.LAND and not fc.set_mode(Mode.RTL, why).ok:
            fc.set_mode(Mode.LAND, why)
    elif action is Action.LAND or action is Action.BRAKE:
        mode = Mode.LAND if action is Action.LAND else Mode.BRAKE
        if fc.mode is not mode and not fc.set_mode(mode, why).ok:
            fc.set_mode(Mode.LAND, why)   # BRAKE needs a position: without one, LAND
    elif action is Action.ALT_HOLD:
        fc.set_mode(Mode.ALT_HOLD, why)
    elif action is Action.DISARM:
        fc.crashed = True
        fc.disarm(force=True, reason="crash")


def _take_px4(fc: Controller, action: Px4Action, why: str) -> None:
    """PX4's actions (``Px4Action``): each ends OFFBOARD; a mode that cannot be entered falls back to LAND."""
    if action is Px4Action.NONE:
        return
    fc.link.offboard = False
    if action in PX4_STOPS:
        fc.disarm(force=True, reason=why)
    elif action is Px4Action.HOLD and fc.mode is Mode.GUIDED:
        fc.hold_position_here()
    elif not fc.set_mode(PX4_ACTION_MODES[action], why).ok:
        fc.set_mode(Mode.LAND, why)   # no position for the mode asked for: land
