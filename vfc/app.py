"""Composition root: builds a simulated vehicle from command-line options and runs it.

The only module (with ``vfc.cli``) that wires ``sim``, ``vfc``, ``mavlink_bridge`` and ``logs`` together.
``run_vehicle`` paces the simulation to wall time (``--speedup X``: simulated time = X * wall time) or
runs it as fast as it can (``max``); ``fly_mission`` flies a mission file headless and summarises it.
"""

from __future__ import annotations

import json
import logging
import math
import select
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

from sim.environment import WindModel
from sim.geodesy import Home
from vfc.faults import FaultSchedule, parse_fault
from vfc.mission import Mission, MissionFileError, MissionRejected, load_mission, validate_mission
from vfc.mission.geo import heading_from_compass_deg
from vfc.mission.items import Cmd
from vfc.params import ParamRegistry, apply_parm
from vfc.sitl import SimConfig, Simulation, parameter_specs
from vfc.tracking import TRACKING_ERROR_OF, TRACKING_RATE_HZ, cross_track_error, max_tracking_error
from vfc.types import Mode

log = logging.getLogger("vfc")

DEFAULT_HOME = (-35.363261, 149.165230, 584.0, 353.0)   # ArduPilot SITL's CMAC field


@dataclass
class RunOptions:
    """The simulation options shared by ``vfc run`` and ``vfc fly``."""

    airframe: str = "luukkonen2011"
    speedup: float = 1.0                       # math.inf = as fast as possible
    duration: float | None = None              # simulated seconds; None = until stopped
    home: tuple[float, ...] | None = None      # lat, lon, alt[, heading deg]
    seed: int = 0
    wind: tuple[float, ...] | None = None      # speed m/s, from-direction deg[, gust m/s]
    params_file: str | None = None
    sysid: int | None = None                   # None = instance + 1
    instance: int = 0
    mavlink: list[str] = field(default_factory=list)
    extra_params: dict[str, float] = field(default_factory=dict)
    log_dir: str | None = None                 # None = the default, vfc-logs/
    no_log: bool = False
    signing_key: bytes | None = None           # MAVLink 2 signing key (vfc run); never written to the log
    flavour: str = "ardupilot"                 # MAVLink dialect (vfc run): "ardupilot" or "px4"
    allow_log_erase: bool = False              # LOG_ERASE and FTP RemoveFile may delete logs (vfc run)
    faults: list[str] = field(default_factory=list)   # "gps@30", "motor2@40:0.6" (vfc.faults)


def build_simulation(opts: RunOptions, home_override: tuple[float, float, float] | None = None) -> Simulation:
    """A Simulation configured from the options (parameter file applied, all or nothing)."""
    specs = parameter_specs()
    default_home: tuple[float, ...] = DEFAULT_HOME
    if opts.flavour != "ardupilot":   # that flavour's settings and its SITL's home (mavlink_bridge.dialect)
        from mavlink_bridge.dialect import dialect_named

        dialect = dialect_named(opts.flavour)
        specs = [replace(spec, default=dialect.param_defaults[spec.name]) if spec.name in dialect.param_defaults
                 else spec for spec in specs] + list(dialect.extra_params)
        default_home = dialect.default_home
    home = opts.home or home_override or default_home
    lat, lon, alt = home[0], home[1], home[2]
    heading = home[3] if len(home) > 3 else 0.0
    wind = WindModel()
    if opts.wind:
        w = opts.wind
        wind = WindModel(speed=w[0], direction_deg=w[1], gust=w[2] if len(w) > 2 else 0.0)
    params = ParamRegistry(specs, airframe=opts.airframe)
    if opts.params_file:
        apply_parm(params, opts.params_file)
    for name, value in opts.extra_params.items():
        params.set(name, value)
    config = SimConfig(airframe=opts.airframe, home=Home(lat, lon, alt), seed=opts.seed, wind=wind,
                       start_yaw=heading_from_compass_deg(heading))
    sim = Simulation(config, params)
    if opts.faults:   # parsed before the flight, so a bad one fails at once
        sim.observers.append(FaultSchedule([parse_fault(text) for text in opts.faults]))
    return sim


def run_record(opts: RunOptions, sim: Simulation) -> dict[str, object]:
    """What rebuilds this run: the options and the resolved home (stored in the log's metadata)."""
    record = {k: v for k, v in opts.__dict__.items() if k not in ("extra_params", "signing_key")}
    record["signing"] = opts.signing_key is not None   # whether, never the key
    record["speedup"] = opts.speedup if math.isfinite(opts.speedup) else "max"
    record["home_resolved"] = list(sim.fc.home_geo)
    record["start_yaw"] = sim.config.start_yaw
    return record


def start_log(sim: Simulation, opts: RunOptions, sysid: int, bridge=None):
    """Open the run's MCAP log (None with --no-log); it records the bridge's traffic too."""
    if opts.no_log:
        return None
    from logs.writer import DEFAULT_LOG_DIR, FlightLogger, log_file_name

    path = Path(opts.log_dir or DEFAULT_LOG_DIR) / log_file_name(opts.airframe, sysid)
    try:
        logger = FlightLogger(path, sim, run_record(opts, sim))
    except OSError as err:
        log.error("cannot write the log %s: %s (flying without a log)", path, err.strerror or err)
        print(f"vfc: warning: cannot write the log {path}: {err.strerror or err}; flying without a log",
              file=sys.stderr)
        return None
    if bridge is not None:
        links = bridge.links

        def tap(direction, peer, msg, data, now) -> None:   # every datagram, as sent (its own sequence number)
            logger.mavlink(direction, links.index(peer.link), "{}:{}".format(*peer.address), msg, data, now)
        bridge.taps.append(tap)
        bridge.link_listeners.append(logger.link_state)
    return logger


def served_logs(opts: RunOptions, current: Callable[[], object]):
    """The log directory MAVLink FTP and the log protocol serve (``mavlink_bridge.logfiles``): the run's
    --log-dir (default vfc-logs/), read-only unless --allow-log-erase, never the log ``current()`` writes;
    each finished log's attachments (its missions) read by ``logs.attachments``."""
    from logs.attachments import read_attachments
    from logs.writer import DEFAULT_LOG_DIR
    from mavlink_bridge.logfiles import LogDirectory

    def writing() -> Path | None:
        logger = current()
        return None if logger is None else logger.path
    return LogDirectory(Path(opts.log_dir or DEFAULT_LOG_DIR), allow_erase=opts.allow_log_erase, writing=writing,
                        attachments=read_attachments)


class Pacer:
    """Keeps simulated time = speedup x wall time (absolute deadlines, so nothing drifts)."""

    def __init__(self, speedup: float) -> None:
        self.speedup = speedup
        self._t0_wall = time.monotonic()
        self._t0_sim = 0.0

    def restart(self, sim_time: float) -> None:
        """Re-anchor at ``sim_time`` now (after a pause)."""
        self._t0_wall = time.monotonic()
        self._t0_sim = sim_time

    def wait(self, sim_time: float) -> float:
        """Seconds of wall time still to wait before ``sim_time`` is due (0 when late or unpaced)."""
        if not math.isfinite(self.speedup):
            return 0.0
        due = self._t0_wall + (sim_time - self._t0_sim) / self.speedup
        return max(0.0, due - time.monotonic())

    def real_time_factor(self, sim_time: float) -> float:
        """Simulated seconds per wall second since the anchor."""
        wall = time.monotonic() - self._t0_wall
        return (sim_time - self._t0_sim) / wall if wall > 0 else 0.0


def run_paced(sim: Simulation, pacer: Pacer, stop: Callable[[], bool],
              idle: Callable[[float], None] = time.sleep, on_second: Callable[[], None] | None = None) -> None:
    """Step ``sim`` paced by ``pacer`` until ``stop()``; ``idle(seconds)`` waits (a socket poll later)."""
    next_second = math.floor(sim.time) + 1.0
    while not stop():
        delay = pacer.wait(sim.time)
        if delay > 0.0005:
            idle(min(delay, 0.05))
            continue
        sim.step()
        if on_second is not None and sim.time >= next_second:
            next_second += 1.0
            on_second()


def status_line(sim: Simulation, rtf: float) -> str:
    """One line of live status: mode, armed, altitude, speed, mission item, real-time factor."""
    s = sim.vehicle.status()
    speed = math.hypot(s.velocity[0], s.velocity[1])
    item = f"{s.mission_current + 1}/{s.mission_count}" if s.mission_count else "-"
    armed = "ARMED" if s.armed else "disarmed"
    return (f"t {s.time:7.1f} s  {s.mode.value:9s} {armed:8s} alt {s.position[2] - sim.fc.home_local[2]:6.1f} m  "
            f"speed {speed:4.1f} m/s  item {item:7s} x{rtf:6.1f}")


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
        return _fly(sim, mission, opts, progress, timeout, logger)
    finally:
        if logger is not None:
            logger.close()


def _fly(sim: Simulation, mission: Mission, opts: RunOptions, progress, timeout: float, logger) -> FlightSummary:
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
    tracking: list[tuple[Mode, object, float]] = []   # vfc.tracking's samples, at its rate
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
        fc = sim.fc
        tracking.append((fc.mode, fc.landed_state, cross_track_error(fc)))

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


def _idle_on(links) -> Callable[[float], None]:
    """An idle function that waits on the links' sockets (so a message is answered at once)."""
    socks = [link.sock for link in links]

    def idle(seconds: float) -> None:
        if socks:
            select.select(socks, [], [], seconds)
        else:
            time.sleep(seconds)
    return idle


def run_vehicle(opts: RunOptions, out=sys.stdout) -> int:
    """``vfc run``: start a vehicle on its MAVLink links and run it until Ctrl-C, SIGTERM or ``--duration``."""
    from mavlink_bridge.bridge import MavlinkBridge
    from mavlink_bridge.dialect import dialect_named
    from mavlink_bridge.links import default_links, parse_link_url

    dialect = dialect_named(opts.flavour)
    specs = [parse_link_url(u) for u in opts.mavlink] if opts.mavlink else default_links(opts.instance,
                                                                                         dialect.name)
    sysid = opts.sysid if opts.sysid is not None else opts.instance + 1
    opts.extra_params.setdefault("SYSID_THISMAV", sysid)
    sim = build_simulation(opts)
    logger = {"now": None}
    bridge = MavlinkBridge(sim, specs, dialect=dialect, sysid=sysid, instance=opts.instance,
                           signing_key=opts.signing_key, log_files=served_logs(opts, lambda: logger["now"]))
    sim.observers.append(lambda _s: bridge.pump())
    logger["now"] = start_log(sim, opts, sysid, bridge)
    pacer = Pacer(opts.speedup)
    end = opts.duration
    tty = out.isatty()
    speed = "max" if not math.isfinite(opts.speedup) else f"{opts.speedup:g}"
    print(f"vfc: vehicle sysid {sysid}, airframe {opts.airframe}, home {sim.fc.home_geo[0]:.6f},"
          f"{sim.fc.home_geo[1]:.6f},{sim.fc.home_geo[2]:.1f}, speedup {speed}, flavour {dialect.name}", file=out)
    for link in bridge.links:
        local = "{}:{}".format(*link.local_address)
        where = f"sending to {link.spec.host}:{link.spec.port}" if link.spec.kind == "udpout" else "listening"
        print(f"vfc: MAVLink {link.spec.url}: {where} (local {local})", file=out)
    if bridge.signing.active:
        print("vfc: signing on: every frame sent is signed; unsigned, wrongly signed and replayed ones are "
              "dropped", file=out)
    if logger["now"] is not None:
        print(f"vfc: log {logger['now'].path}", file=out)
    out.flush()
    stop = {"now": False}

    def on_signal(signum, frame) -> None:
        stop["now"] = True

    previous = signal.signal(signal.SIGTERM, on_signal)
    idle = _idle_on(bridge.links)

    def wait(seconds: float) -> None:
        idle(seconds)
        bridge.pump()

    def show() -> None:
        if tty:
            out.write("\r" + status_line(sim, pacer.real_time_factor(sim.time)) + "\033[K")
            out.flush()

    def done() -> bool:
        if bridge.reboot_requested:
            if logger["now"] is not None:
                logger["now"].close()
            reboot_vehicle(bridge, opts)
            logger["now"] = start_log(bridge.sim, opts, sysid, bridge)
            if logger["now"] is not None:
                print(f"\nvfc: rebooted; log {logger['now'].path}", file=out, flush=True)
            pacer.restart(0.0)
        return stop["now"] or (end is not None and bridge.sim.time >= end)

    try:
        while not done():
            delay = pacer.wait(bridge.sim.time)
            if delay > 0.0005:
                wait(min(delay, 0.05))
                continue
            before = bridge.sim.time
            bridge.sim.step()
            if math.floor(bridge.sim.time) != math.floor(before):
                show()
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        bridge.close()
        if logger["now"] is not None:
            logger["now"].close()
    if tty:
        out.write("\n")
    print(f"vfc: stopped at t = {bridge.sim.time:.1f} s", file=out, flush=True)
    if bridge.signing.active or any(bridge.signing.counters.values()):
        print(f"vfc: signing: {bridge.signing.summary()}", file=out, flush=True)
    if logger["now"] is not None:
        state = f" (incomplete: {logger['now'].error})" if logger["now"].error else ""
        print(f"vfc: log {logger['now'].path}{state}", file=out, flush=True)
    return 0


def reboot_vehicle(bridge, opts: RunOptions) -> None:
    """PREFLIGHT_REBOOT_SHUTDOWN: a fresh vehicle with the same options and the current parameter values."""
    values = bridge.sim.params.snapshot()
    new_opts = RunOptions(**{**opts.__dict__, "extra_params": {**opts.extra_params, **values}})
    new_opts.params_file = None
    sim = build_simulation(new_opts)
    sim.observers.append(lambda _s: bridge.pump())
    bridge.rebind(sim)
