"""``vfc fly``: a mission file flown headless, and its summary (how the flight ended)."""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from vfc.app.options import RunOptions, build_simulation
from vfc.app.pacing import Pacer, run_paced
from vfc.app.recording import start_log
from vfc.mission import Mission, MissionFileError, MissionRejected, load_mission, validate_mission
from vfc.mission.items import Cmd
from vfc.sitl import Simulation
from vfc.tracking import TRACKING_ERROR_OF, TRACKING_RATE_HZ, max_tracking_error
from vfc.types import LandedState, Mode

log = logging.getLogger("vfc")



NAV_COMMANDS_END = 100   # MAV_CMD ids below this are NAV commands (MAV_CMD_NAV_LAST = 95)
ENDINGS = ("mission_complete", "failsafe", "crash", "timeout", "pilot")   # FlightSummary.ended_by


@dataclass
class FlightSummary:
    """What ``vfc fly`` reports.

    ``flight_time_s`` runs from leaving the ground to the last touchdown (to the end when still in the
    air); ``max_tracking_error_m`` is ``vfc.tracking``'s definition (``max_tracking_error_of`` names it),
    the one ``vfc log info`` reports from the log.

    ``completed`` is true only when the mission was flown to its end and the vehicle landed where the
    mission ends: the last item verified ("Mission complete"), the vehicle disarmed on the ground, no crash
    and no failsafe that took over. ``ended_by`` (one of ``ENDINGS``) and ``ended_detail`` say what ended the
    flight; ``failsafes`` lists every failsafe raised, as "name@t" (simulated seconds). Energy is the pack's
    stored energy (resting voltage integrated over the charge): ``energy_used_wh`` is what the cells gave
    from arming to the end (the motors got that less the internal-resistance loss), ``energy_remaining_wh``
    what is left in them.
    """

    items_total: int
    items_reached: list[int]
    flight_time_s: float
    distance_m: float
    landing_error_m: float | None
    max_tracking_error_m: float
    crashed: bool
    log: str | None
    completed: bool
    sim_time_s: float
    wall_time_s: float
    ended_by: str = "timeout"
    ended_detail: str = ""
    failsafes: list[str] = field(default_factory=list)
    energy_used_wh: float = 0.0
    energy_remaining_wh: float = 0.0
    max_tracking_error_of: str = TRACKING_ERROR_OF

    def as_dict(self) -> dict[str, object]:
        """JSON-ready form."""
        return dict(self.__dict__)


@dataclass
class _FailsafeTaken:
    name: str
    time: float
    item: int          # 1-based, as the progress line counts
    mode: str | None   # the mode it switched to; None = it only announced


@dataclass
class FlightOutcome:
    """Watches a ``vfc fly`` flight tick by tick: which failsafes were raised (and whether they took over
    the vehicle), whether the mission completed, and any mode change nobody in the mission asked for."""

    failsafes: list[_FailsafeTaken] = field(default_factory=list)
    mission_complete_at: float | None = None
    pilot_change: tuple[float, str, int] | None = None   # time, mode, item
    _seen: set[str] = field(default_factory=set)
    _mode: Mode | None = None

    def on_event(self, ev) -> None:
        """A flight-controller listener: notes "Mission complete"."""
        if ev.kind == "mission_complete" and self.mission_complete_at is None:
            self.mission_complete_at = ev.time

    def observe(self, sim: Simulation) -> None:
        """After each step: new failsafes and mode changes."""
        fc = sim.fc
        item = fc.mission_runner.current + 1
        new = [name for name in sorted(fc.failsafes) if name not in self._seen]
        changed = self._mode is not None and fc.mode is not self._mode
        for name in new:
            self._seen.add(name)
            self.failsafes.append(_FailsafeTaken(name, sim.time, item, fc.mode.value if changed else None))
        if changed and not new and self.pilot_change is None and not any(
                f.mode is not None for f in self.failsafes) and fc.mode is not Mode.AUTO:
            self.pilot_change = (sim.time, fc.mode.value, item)
        self._seen &= set(fc.failsafes) | {"crash"}   # a failsafe raised again counts again
        self._mode = fc.mode

    def took_over(self) -> list[_FailsafeTaken]:
        """The failsafes that changed the flight mode."""
        return [f for f in self.failsafes if f.mode is not None and f.name != "crash"]


def _failsafe_words(f: _FailsafeTaken) -> str:
    what = f"{f.name.replace('_', ' ')} failsafe"
    how = f" ({f.mode})" if f.mode else " (announced only)"
    return f"{what}{how} at item {f.item}, t {f.time:.1f} s"


def _ending(sim: Simulation, mission: Mission, outcome: FlightOutcome, timed_out: bool,
            landing_error: float | None) -> tuple[bool, str, str]:
    """(completed, ended_by, ended_detail) of a finished ``vfc fly``."""
    fc = sim.fc
    items = len(mission.items)
    item = fc.mission_runner.current + 1
    taken = outcome.took_over()
    on_ground = sim.quad.on_ground and not fc.armed
    if sim.quad.crashed or fc.crashed:
        why = "; ".join(_failsafe_words(f) for f in taken)
        return False, "crash", (f"crashed at item {item} of {items}, t {sim.time:.1f} s"
                                + (f", after {why}" if why else ""))
    if taken:
        detail = "; ".join(_failsafe_words(f) for f in taken)
        where = "landed and disarmed" if on_ground else "still in the air"
        return False, "failsafe", f"{detail}; {where} at t {sim.time:.1f} s"
    if outcome.pilot_change is not None:
        t, mode, at = outcome.pilot_change
        return False, "pilot", f"mode changed to {mode} at item {at} of {items}, t {t:.1f} s"
    if timed_out and fc.armed:
        return False, "timeout", (f"time limit reached at item {item} of {items}, t {sim.time:.1f} s, "
                                  "still armed")
    runner = fc.mission_runner
    last_nav = max((k for k, it in enumerate(mission.items) if it.command < NAV_COMMANDS_END), default=-1)
    # The final LAND or RTL item disarms on touchdown before it can verify, so "flown to its end" is: the
    # executor said "Mission complete", or the mission's own landing at its last NAV item ended it in AUTO.
    at_end = outcome.mission_complete_at is not None or (
        fc.mode is Mode.AUTO and runner.landing and runner.current >= last_nav)
    if at_end and on_ground:
        where = "" if landing_error is None else f", {landing_error:.2f} m from where the mission ends"
        return True, "mission_complete", (f"mission flown to its end (item {item} of {items}); landed and "
                                          f"disarmed at t {sim.time:.1f} s{where}")
    return False, "mission_complete", (f"landed and disarmed at item {item} of {items}, t {sim.time:.1f} s, "
                                       "before the mission's end")


def _landing_target(sim: Simulation, mission: Mission) -> tuple[float, float, float] | None:
    for item in reversed(mission.items):
        if item.command == Cmd.NAV_LAND:
            if item.x == 0.0 and item.y == 0.0:
                return None
            return sim.fc.local_from_global(item.x, item.y, 0.0)
        if item.command == Cmd.NAV_RETURN_TO_LAUNCH:
            return sim.fc.home_local
    return None


def item_where(path: str, index: int) -> str:
    """Where mission item ``index`` (0 = the first after home) of a file ``load_mission`` read is: its line in
    a QGC WPL 110 file, its JSON path in a .plan (a survey's generated items inside their complex item)."""
    text = Path(path).read_text(encoding="utf-8-sig")
    if text.lstrip().startswith("{"):
        wheres = []
        for k, entry in enumerate(json.loads(text)["mission"]["items"]):
            base = f"mission.items[{k}]"
            if entry.get("type") == "ComplexItem":
                inner = entry["TransectStyleComplexItem"]["Items"]
                wheres += [f"{base}.TransectStyleComplexItem.Items[{m}]" for m in range(len(inner))]
            else:
                wheres.append(base)
        return wheres[index] if index < len(wheres) else f"item {index}"
    rows = [n for n, line in enumerate(text.splitlines(), start=1)
            if line.strip() and not line.strip().startswith("#")]
    return str(rows[index + 2]) if index + 2 < len(rows) else f"item {index}"   # after the header and home


def fly_mission(path: str, opts: RunOptions, progress: Callable[[str], None] | None = None,
                timeout: float = 3600.0) -> FlightSummary:
    """Headless flight of a mission file: arm, AUTO, fly, land; return the summary."""
    mission = load_mission(path)
    try:
        validate_mission(mission)
    except MissionRejected as err:   # name the item's place in the file, as the loader's errors do
        where = item_where(path, err.index) if err.index is not None else "mission"
        raise MissionFileError(path, where, str(err)) from None
    home = mission.home
    sim = build_simulation(opts, home_override=home if home and not opts.home else None)
    v = sim.vehicle
    result = v.upload_mission(mission)
    if not result.ok:
        raise ValueError(f"{path}: mission refused: {result.reason}")
    logger = start_log(sim, opts, 1)
    if logger is not None and progress is not None:
        progress(f"log: {logger.path}")
    try:
        return fly_loaded(sim, mission, opts, progress, timeout, logger)
    finally:
        if logger is not None:
            logger.close()


def fly_loaded(sim: Simulation, mission: Mission, opts: RunOptions, progress, timeout: float, logger) -> FlightSummary:
    """Fly ``mission`` on the built ``sim`` as ``vfc fly`` does (align, AUTO, arm, fly until disarmed or
    ``timeout`` simulated seconds) and summarise the flight; ``vfc replay --resim`` repeats it exactly."""
    v = sim.vehicle
    pacer = Pacer(opts.speedup)
    # Let the estimator align (it assumes rest for its first seconds) until the pre-arm checks pass.
    sim.run(30.0, until=lambda s: not s.fc.prearm_failures())
    for step in (lambda: v.set_mode(Mode.AUTO), lambda: v.arm()):
        r = step()
        if not r.ok:
            raise RuntimeError(f"cannot start the mission: {r.reason}")
    pacer.restart(sim.time)
    distance = 0.0
    tracking: list[tuple[Mode, LandedState, float]] = []   # vfc.tracking's samples, at its rate
    takeoff_time: float | None = None
    touchdown_time: float | None = None
    last = sim.quad.position
    limit = opts.duration if opts.duration is not None else timeout
    t_start = sim.time
    wall0 = time.monotonic()

    def done() -> bool:
        return (not sim.fc.armed) or sim.time - t_start > limit

    def every_second() -> None:
        if progress is not None:
            s = v.status()
            progress(f"item {s.mission_current + 1} of {s.mission_count}  t {s.time:6.1f} s  "
                     f"{s.mode.value}  x{pacer.real_time_factor(sim.time):.0f}")

    # Track distance, takeoff and touchdown on every tick through an observer.
    def observe(s: Simulation) -> None:
        nonlocal last, distance, takeoff_time, touchdown_time
        p = s.quad.position
        distance += math.dist(p, last)
        last = p
        if not s.quad.on_ground:
            touchdown_time = None
            if takeoff_time is None:
                takeoff_time = s.time
        elif takeoff_time is not None and touchdown_time is None:
            touchdown_time = s.time

    def sample_tracking(_tick: int) -> None:
        s = sim.vehicle.snapshot()
        tracking.append((s.mode, s.landed_state, s.xtrack_error))

    outcome = FlightOutcome()
    energy_at_start = sim.battery.stored_energy_wh
    sim.observers += [observe, outcome.observe]
    sim.fc.listeners.append(outcome.on_event)
    tracking_task = sim.scheduler.add("fly.tracking", TRACKING_RATE_HZ, sample_tracking)
    run_paced(sim, pacer, done, on_second=every_second)
    sim.scheduler.remove(tracking_task)
    sim.observers.remove(observe)
    sim.observers.remove(outcome.observe)
    sim.fc.listeners.remove(outcome.on_event)
    target = _landing_target(sim, mission)
    landing_error = None
    if target is not None and sim.quad.on_ground:
        p = sim.quad.position
        landing_error = math.hypot(p[0] - target[0], p[1] - target[1])
    completed, ended_by, detail = _ending(sim, mission, outcome, sim.time - t_start > limit, landing_error)
    return FlightSummary(
        items_total=len(mission.items),
        items_reached=list(sim.fc.mission_runner.reached),
        flight_time_s=((touchdown_time if touchdown_time is not None else sim.time) - takeoff_time)
        if takeoff_time is not None else 0.0,
        distance_m=distance,
        landing_error_m=landing_error,
        max_tracking_error_m=max_tracking_error(tracking),
        crashed=sim.quad.crashed,
        log=str(logger.path) if logger is not None and logger.error is None else None,
        completed=completed,
        sim_time_s=sim.time,
        wall_time_s=time.monotonic() - wall0,
        ended_by=ended_by,
        ended_detail=detail,
        failsafes=[f"{f.name}@{f.time:.1f}" for f in outcome.failsafes],
        energy_used_wh=energy_at_start - sim.battery.stored_energy_wh,
        energy_remaining_wh=sim.battery.stored_energy_wh,
    )


