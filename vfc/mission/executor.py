"""Mission execution, after ArduPilot's AP_Mission: a navigation pointer and a do/condition pointer.

The executor knows no vehicle and no MAVLink. It walks the mission and calls back into whoever flies it:

* a NAV item (waypoint, takeoff, land, loiter, RTL, delay) is *started* with ``start_nav(index, item)`` and
  polled with ``verify_nav(index, item) -> bool`` until it is complete; then the next NAV item starts;
* the DO and CONDITION items passed on the way to a NAV item (the ones between the previous NAV item and
  it, following DO_JUMPs) are worked through, in order, while that NAV item runs: a DO item runs at once
  through ``do_command(index, item)``; a CONDITION item (delay, distance, yaw) holds back the DO items
  after it until ``verify_condition(index, item, started_at) -> bool``; items not reached when the NAV
  item completes are dropped. So, as in ArduPilot, the items after waypoint A run when A is reached (a
  CONDITION_DELAY after A counts from the arrival at A), and the ones before the first NAV item run when
  the mission starts. DO items after the last NAV item run when it completes, up to the first CONDITION;
* DO_JUMP is followed when the navigation pointer reaches it, with its repeat count (-1 = for ever).

``on_reached(index)`` is the one report of progress (MISSION_ITEM_REACHED and ``vfc fly``'s items_reached
both come from it), with ArduCopter's rule: a NAV item when it is verified; a CONDITION item when its
condition is met; a DO item when it has run, except the ones AP_Mission completes itself without asking the
vehicle (``SELF_VERIFIED_DO_COMMANDS``: servo, relay, camera trigger, gimbal), which ArduCopter never
reports. ArduCopter reports the others from ``ModeAuto::verify_command`` (ArduCopter/mode_auto.cpp: "do
commands (always return true)", then ``send_mission_item_reached_message``); AP_Mission's own
``verify_command`` (libraries/AP_Mission/AP_Mission.cpp) returns true for the self-verified ones before
the vehicle sees them. The DO items run after the last NAV item are not reported: ArduPilot's mission
is complete by then and verifies nothing more.

Indices are vfc mission indices (0 = first item; home is not an item).
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass

from vfc.mission.items import Cmd, MissionItem

NAV_COMMANDS = frozenset({
    Cmd.NAV_WAYPOINT, Cmd.NAV_SPLINE_WAYPOINT, Cmd.NAV_TAKEOFF, Cmd.NAV_LAND, Cmd.NAV_RETURN_TO_LAUNCH,
    Cmd.NAV_LOITER_UNLIM, Cmd.NAV_LOITER_TIME, Cmd.NAV_LOITER_TURNS, Cmd.NAV_DELAY,
})
CONDITION_COMMANDS = frozenset({Cmd.CONDITION_DELAY, Cmd.CONDITION_DISTANCE, Cmd.CONDITION_YAW})
SELF_VERIFIED_DO_COMMANDS = frozenset({
    Cmd.DO_SET_SERVO, Cmd.DO_SET_RELAY, Cmd.DO_REPEAT_SERVO, Cmd.DO_REPEAT_RELAY, Cmd.DO_DIGICAM_CONFIGURE,
    Cmd.DO_DIGICAM_CONTROL, Cmd.DO_SET_CAM_TRIGG_DIST, Cmd.DO_GIMBAL_MANAGER_PITCHYAW,
})
"""DO items AP_Mission::verify_command completes without the vehicle: never reported reached."""


def reported_when_done(command: int) -> bool:
    """Whether ArduCopter reports an item of this command reached once it is complete (see the module
    docstring; DO_JUMP is never an item that completes)."""
    return command != Cmd.DO_JUMP and command not in SELF_VERIFIED_DO_COMMANDS


class MissionState(enum.Enum):
    """Where the executor is."""

    STOPPED = "STOPPED"
    RUNNING = "RUNNING"
    COMPLETE = "COMPLETE"


@dataclass(frozen=True, slots=True)
class MissionCallbacks:
    """What the vehicle provides to fly a mission (see the module docstring)."""

    start_nav: Callable[[int, MissionItem], None]
    verify_nav: Callable[[int, MissionItem], bool]
    do_command: Callable[[int, MissionItem], None]
    verify_condition: Callable[[int, MissionItem, float], bool]
    on_reached: Callable[[int], None]
    on_current: Callable[[int], None]
    on_complete: Callable[[], None]


class MissionExecutor:
    """Runs a list of mission items through ``MissionCallbacks`` (ArduPilot AP_Mission semantics)."""

    def __init__(self, items: tuple[MissionItem, ...], callbacks: MissionCallbacks) -> None:
        self.items = items
        self.cb = callbacks
        self.state = MissionState.STOPPED
        self.current = 0 if items else -1     # the running (or next) NAV item
        self._do_items: list[int] = []        # DO/CONDITION items to work through while ``current`` runs
        self._do_pos = 0                      # the next of them
        self._do_owner: int | None = None     # the NAV item ``_do_items`` belong to
        self._condition_started: float | None = None
        self._jump_counts: dict[int, int] = {}
        self._started_nav = False

    def __len__(self) -> int:
        return len(self.items)

    def start(self, now: float) -> bool:
        """Start (or resume) at the current item; False if there is nothing to fly."""
        if not self.items:
            return False
        if self.state is MissionState.COMPLETE or self.current < 0:
            self.current = 0
            self._jump_counts.clear()
            self._do_owner = None
        self.state = MissionState.RUNNING
        self._started_nav = False
        return self._resume(now)

    def stop(self) -> None:
        """Pause: the current item and its unfinished DO/CONDITION items are kept, so a later ``start``
        restarts that NAV item and carries on with them (a mission resumes after a mode change, as
        ArduPilot's does; a CONDITION item being waited on restarts its wait)."""
        if self.state is MissionState.RUNNING:
            self.state = MissionState.STOPPED
            self._started_nav = False

    def set_current(self, index: int, now: float) -> bool:
        """Make ``index`` the current item (MISSION_SET_CURRENT); restarts it if running."""
        if not 0 <= index < len(self.items):
            return False
        self.current = index
        self._jump_counts.clear()
        self._do_owner = None
        if self.state is MissionState.COMPLETE:
            self.state = MissionState.STOPPED
        if self.state is MissionState.RUNNING:
            self._started_nav = False
            return self._advance_to_nav(index, now)
        self.cb.on_current(index)
        return True

    def next_nav_index(self) -> int:
        """The NAV item the mission flies next from where it stands (the current item or the first NAV item
        after it; from the start once complete), following DO_JUMPs without counting them; -1 if none."""
        index = 0 if self.state is MissionState.COMPLETE or self.current < 0 else self.current
        counts = dict(self._jump_counts)
        for _ in range(10 * len(self.items) + 100):
            if not 0 <= index < len(self.items):
                break
            item = self.items[index]
            if item.command == Cmd.DO_JUMP:
                index = self._follow_jump(index, item, counts)
            elif item.command in NAV_COMMANDS:
                return index
            else:
                index += 1
        return -1

    def update(self, now: float) -> None:
        """Work the DO/CONDITION items and poll the running NAV item; call at the navigation rate."""
        if self.state is not MissionState.RUNNING:
            return
        if not self._started_nav and not self._resume(now):
            return
        self._run_do_items(now)
        item = self.items[self.current]
        if self.cb.verify_nav(self.current, item):
            self.cb.on_reached(self.current)
            self._advance_to_nav(self.current + 1, now)

    # --- internals ----------------------------------------------------------------------------------
    def _resume(self, now: float) -> bool:
        """Restart the current NAV item keeping its pending DO/CONDITION items, or advance to a NAV item."""
        if self._do_owner is not None and self._do_owner == self.current:
            self._started_nav = True
            self._condition_started = None
            self.cb.on_current(self.current)
            self.cb.start_nav(self.current, self.items[self.current])
            return True
        return self._advance_to_nav(self.current, now)

    def _advance_to_nav(self, index: int, now: float) -> bool:
        """Find the next NAV item from ``index`` (following DO_JUMPs) and start it; the DO/CONDITION items
        passed on the way become its items to work through."""
        passed: list[int] = []
        guard = 0
        while 0 <= index < len(self.items):
            guard += 1
            if guard > 10 * len(self.items) + 100:
                break  # jump loop without a NAV item: treat as the end
            item = self.items[index]
            if item.command == Cmd.DO_JUMP:
                index = self._follow_jump(index, item, self._jump_counts)
                continue
            if item.command in NAV_COMMANDS:
                self.current = index
                self._do_items, self._do_pos, self._do_owner = passed, 0, index
                self._condition_started = None
                self._started_nav = True
                self.cb.on_current(index)
                self.cb.start_nav(index, item)
                return True
            passed.append(index)
            index += 1
        for i in passed:   # after the last NAV item: run its DO items up to the first CONDITION, then end
            if self.items[i].command in CONDITION_COMMANDS:
                break
            self.cb.do_command(i, self.items[i])
        self._do_items, self._do_pos, self._do_owner = [], 0, None
        self._finish()
        return False

    @staticmethod
    def _follow_jump(index: int, item: MissionItem, counts: dict[int, int]) -> int:
        """Where the DO_JUMP at ``index`` leads, counting the jump in ``counts``."""
        target = int(item.param1)
        repeat = int(item.param2)
        done = counts.get(index, 0)
        if repeat < 0 or done < repeat:
            counts[index] = done + 1
            return target
        return index + 1

    def _run_do_items(self, now: float) -> None:
        while self._do_pos < len(self._do_items):
            index = self._do_items[self._do_pos]
            item = self.items[index]
            if item.command in CONDITION_COMMANDS:
                if self._condition_started is None:
                    self._condition_started = now
                if not self.cb.verify_condition(index, item, self._condition_started):
                    return
                self._condition_started = None
            else:
                self.cb.do_command(index, item)
            self._do_pos += 1
            if reported_when_done(item.command):
                self.cb.on_reached(index)

    def _finish(self) -> None:
        self.state = MissionState.COMPLETE
        self._started_nav = False
        self.cb.on_complete()
