"""PX4's flight habits besides its failsafes (``vfc.failsafe.px4``), for a vehicle of the PX4 flavour.

PX4 v1.14-1.15 (PX4/PX4-Autopilot):

* Boot into Hold. Without a pilot's radio PX4 starts in Hold (AUTO.LOITER) once it has a position
  (commander's user mode intention defaults to it); here: GUIDED holding, unless a mode was chosen first,
  the vehicle was armed, or its mode changed otherwise.
* Mission feasibility. A new mission (upload, clear) is checked as navigator's FeasibilityChecker does:
  refused when its first waypoint is MIS_DIST_1WP or farther (``vfc.mission.feasibility``), said as PX4
  says it (an event of kind ``feasibility``); Mission mode is then not entered ("Switching to Mission is
  currently not available", kind ``mode_rejected``, Commander::printRejectMode). A feasible mission uploaded
  while in Mission is flown at once.
* Back after a disarm. A disarmed vehicle returns to the mode last chosen that allows arming (not Takeoff,
  Land or Return: PX4's UserModeIntention::onDisarm), so one that landed in Land or Return can be armed
  again; a mode that cannot be entered now (Hold without a position) is entered once it can.
* A RETURN_TO_LAUNCH item ends the mission (navigator's mission ends there and RTL takes over): the vehicle
  switches to RTL when the item becomes current, after an event of kind ``mission_end``.

Checked at the navigation rate (``update_mode`` before the link failsafes, ``update_mission`` after them);
mode requests ask ``refuses`` first.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from vfc.failsafe.react import LinkState
from vfc.failsafe.settings import FailsafeSettings
from vfc.mission.executor import MissionExecutor, MissionState
from vfc.mission.feasibility import first_waypoint_too_far
from vfc.mission.items import Cmd, Mission
from vfc.types import POSITION_MODES, CommandResult, Mode, NavEstimate, Result, Severity

MISSION_UNAVAILABLE = "Switching to Mission is currently not available"


class Runner(Protocol):
    """What the policy needs of the mission runner."""

    @property
    def executor(self) -> MissionExecutor: ...

    @property
    def current(self) -> int: ...

    def start(self) -> None: ...


class Controller(Protocol):
    """What the policy reads and drives of the flight controller."""

    mode: Mode
    armed: bool
    est: NavEstimate
    mission: Mission

    home_geo: tuple[float, float, float]
    link: LinkState

    @property
    def mission_runner(self) -> Runner: ...

    def set_mode(self, mode: Mode, reason: str = "") -> CommandResult: ...
    def emit(self, severity: Severity, text: str, kind: str = "info", index: int = -1) -> None: ...
    def global_from_local(self, pos: tuple[float, float, float]) -> tuple[float, float, float]: ...
    def failsafe_settings(self) -> FailsafeSettings: ...


@dataclass(frozen=True, slots=True)
class Intention:
    """The mode the user chose last that allows arming, and whether setpoints flew it (OFFBOARD)."""

    mode: Mode = Mode.GUIDED   # Hold
    offboard: bool = False


class Px4Policy:
    """The habits' state (see the module docstring)."""

    def __init__(self) -> None:
        self.booted = False                     # the boot switch to Hold is done (or not wanted)
        self.infeasible: str | None = None      # why the mission cannot be flown (None: it can)
        self._mission: Mission | None = None    # the mission last checked
        self._ended: Mission | None = None      # the mission last ended at its RTL item
        self.intention = Intention()            # the mode a disarm returns to
        self.restores = 0                       # times the intention was put back after a disarm
        self._was_armed = False
        self._back_pending = False              # the return after a disarm waits for its mode to allow it

    def mode_chosen(self) -> None:
        """A mode was asked for and entered: no boot switch to Hold any more."""
        self.booted = True

    def intend(self, intention: Intention) -> None:
        """The user chose a mode that allows arming (a disarm returns to it)."""
        self.intention = intention

    def update_mode(self, fc: Controller) -> None:
        """One navigation tick, first: boot into Hold, back after a disarm."""
        if not self.booted:   # boot into Hold once there is a position (unless told otherwise first)
            self.booted = fc.armed or fc.mode is not Mode.STABILIZE or (
                fc.est.position_ok and fc.set_mode(Mode.GUIDED, "boot: Hold").ok)
        if not fc.armed and (self._was_armed or (self._back_pending and (
                fc.est.position_ok or self.intention.mode not in POSITION_MODES))):
            self._back_after_disarm(fc)
        self._was_armed = fc.armed

    def update_mission(self, fc: Controller) -> None:
        """One navigation tick, after the link failsafes: check a new mission, end a mission at its RTL item."""
        self.check_new_mission(fc)
        runner = fc.mission_runner
        items = fc.mission.items
        if fc.mode is Mode.AUTO and runner.executor.state is MissionState.RUNNING and \
                0 <= runner.current < len(items) and items[runner.current].command == Cmd.NAV_RETURN_TO_LAUNCH:
            if self._ended is not fc.mission:
                self._ended = fc.mission
                fc.emit(Severity.INFO, "Mission: return to launch", "mission_end", runner.current)
            fc.set_mode(Mode.RTL, "mission: return to launch")

    def _back_after_disarm(self, fc: Controller) -> None:
        target = self.intention
        self._back_pending = False
        if fc.mode is target.mode and fc.link.offboard == target.offboard:
            self.restores += 1
        elif fc.set_mode(target.mode, "disarmed").ok:
            fc.link.offboard = target.offboard
            self.restores += 1
        else:
            self._back_pending = True   # e.g. Hold without a position: again once it can be entered

    def check_new_mission(self, fc: Controller) -> None:
        """Once for each new mission: its feasibility (MIS_DIST_1WP); flown at once when uploaded in AUTO."""
        if fc.mission is self._mission:
            return
        self._mission = fc.mission
        lat, lon, _ = fc.global_from_local(fc.est.pos) if fc.est.position_ok else fc.home_geo
        self.infeasible = first_waypoint_too_far(fc.mission.items, lat, lon,
                                                 fc.failsafe_settings().first_waypoint_max)
        if self.infeasible:
            fc.emit(Severity.CRITICAL, self.infeasible, "feasibility")
        if fc.mode is Mode.AUTO and fc.mission.items and not self.infeasible:
            fc.mission_runner.start()         # PX4 flies a mission uploaded in AUTO.MISSION at once

    def refuses(self, fc: Controller, mode: Mode) -> CommandResult | None:
        """The refusal of a mode request (None: it may be tried): Mission with an infeasible mission."""
        if mode is not Mode.AUTO:
            return None
        self.check_new_mission(fc)            # one uploaded since the last tick is checked first
        if not self.infeasible:
            return None
        fc.emit(Severity.CRITICAL, MISSION_UNAVAILABLE, "mode_rejected")
        return CommandResult(Result.TEMPORARILY_REJECTED)   # no reason: the two texts have said it
