"""``vfc replay``: re-stream a logged flight to ground stations, or re-simulate it exactly (``--resim``).

A composition root (listed in ``tests/unit/test_architecture.py``): re-simulating a ``vfc run`` needs the
MAVLink bridge, the simulation and the log at once. Re-streaming itself lives in ``logs.replay``.

Re-simulation rebuilds the vehicle from the log's metadata (``run``: the options, seed, resolved home and
start heading; ``params``: every parameter's value at the start), then

* for a ``vfc run`` log: feeds every logged incoming MAVLink frame (``/mavlink/in``, in file order) through
  a ``MavlinkBridge`` with no sockets (replay links: its replies go nowhere) just before the controller
  tick that starts at the frame's log time, as the live loop dispatched it; applies the bridge's logged
  ground-station-link decisions (``/mavlink/link``) at their ticks instead of recomputing them, because
  the live bridge decided on wall time; the bridge's other wall-time uses (mission-protocol retries, the
  repeat window of commands) see the recorded wall time of each frame;
* for a ``vfc fly`` log (no MAVLink traffic): uploads the mission as logged (``/mission``) and runs the
  same headless procedure as ``vfc fly`` (``vfc.app.fly.fly_loaded``: align, AUTO, arm, fly until disarmed);

and compares the ``/vehicle/state`` message of every logged tick, byte for byte, with the one the
re-simulation produces at that tick (``logs.writer.state_message``, what the writer wrote).

What cannot be re-simulated, and is said so instead of being reported as a divergence:

* a reboot (PREFLIGHT_REBOOT_SHUTDOWN) mid-run: the log ends at the reboot and the rebooted vehicle writes
  a new log; the re-simulation stops at the reboot and says so. A log that starts after a reboot is
  re-simulated from a fresh bridge: what the old bridge carried across the reboot (a command repeated
  within its repeat window, a mission transfer in progress) is not reproduced;
* a log written with another physics backend (``run.physics_backend``: the C kernel or plain Python agree
  to about 1e-12, not bit for bit) or whose parameters this vfc does not know (another version): refused
  with the reason. The compiled attitude fast path is not recorded in the log: a machine without it
  re-simulates a log written with it to about 1e-12, which shows as a divergence;
* a file cut short (killed run): re-simulated up to its last complete chunk, and said so.
"""

from __future__ import annotations

import bisect
import math
import struct
import sys
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import TextIO

import logs
from logs import channels as ch
from logs.reader import FlightLog
from logs.replay import UdpSender, outgoing_frames, restream
from logs.writer import state_message
from mavlink_bridge.bridge import MavlinkBridge
from mavlink_bridge.dialect import dialect_named
from mavlink_bridge.links import LinkSpec, Peer
from vfc import __version__
from vfc.app.fly import fly_loaded
from vfc.app.options import RunOptions, build_simulation
from vfc.control import fastpath
from vfc.mission import Mission, MissionItem
from vfc.params import ParamError
from vfc.sitl import Simulation

STATE = ch.STATE
_LINK = struct.Struct("<dd")   # logs.channels.LINK_SCHEMA: t, gcs_lost
FLY_TIMEOUT = 3600.0           # s of simulated time: vfc fly's own limit (vfc.app.fly.fly_mission)


class ResimError(ValueError):
    """A log that cannot be re-simulated exactly (the message names the file and why)."""


@dataclass(frozen=True, slots=True)
class Divergence:
    """The first difference between the log and its re-simulation: simulated time [s], the field (of
    ``/vehicle/state``, or what else differed), the logged and the re-simulated value."""

    t: float
    field: str
    logged: str
    resimulated: str


@dataclass(frozen=True, slots=True)
class ResimResult:
    """The outcome of a re-simulation.

    Attributes:
        procedure: "vfc run" (MAVLink replayed) or "vfc fly" (the headless procedure re-run).
        compared: ``/vehicle/state`` samples found identical before the divergence (or all of them).
        logged: ``/vehicle/state`` samples in the log.
        t_first, t_last: simulated times of the first and last sample compared [s].
        frames_in: incoming MAVLink frames fed in; link_decisions: ``/mavlink/link`` decisions applied.
        divergence: the first difference, None when everything matched.
        notes: what the reader should know (a reboot, a file cut short).
    """

    procedure: str
    compared: int
    logged: int
    t_first: float
    t_last: float
    frames_in: int
    link_decisions: int
    divergence: Divergence | None
    notes: tuple[str, ...] = ()

    @property
    def matched(self) -> bool:
        """Every compared sample was identical and the re-simulation reached the log's end (or a reboot)."""
        return self.divergence is None


class _StopResim(Exception):  # noqa: N818 - control flow, not an error
    """Raised from inside a simulation step to end the re-simulation (compared all, or diverged)."""


# --- rebuilding the vehicle ---------------------------------------------------------------------------------
def run_options(flight: FlightLog) -> RunOptions:
    """The ``RunOptions`` of the logged run (metadata ``run``), with every parameter's logged start value as
    an extra parameter (the parameter file may be gone or changed; the log holds what was applied)."""
    run = flight.run
    if not run or "seed" not in run:
        raise ResimError(f"cannot re-simulate {flight.path}: no metadata 'run' (not written by "
                         "vfc run or vfc fly)")
    if not flight.params:
        raise ResimError(f"cannot re-simulate {flight.path}: no metadata 'params'")
    values = {f.name: run[f.name] for f in fields(RunOptions) if f.name in run}
    if values.get("speedup") == "max":
        values["speedup"] = math.inf
    for name in ("home", "wind"):
        if values.get(name) is not None:
            values[name] = tuple(values[name])
    values.update(params_file=None, extra_params=dict(flight.params), no_log=True)
    return RunOptions(**values)


def rebuild(flight: FlightLog, opts: RunOptions, home_override: tuple[float, float, float] | None = None
            ) -> Simulation:
    """The vehicle at the start of the logged run, checked against the metadata (home, heading, backend)."""
    try:
        sim = build_simulation(opts, home_override=home_override)
    except ParamError as err:
        raise ResimError(f"cannot re-simulate {flight.path}: its parameters do not fit this vfc "
                         f"(version {flight.run.get('vfc_version', '?')} wrote it): {err}") from None
    run = flight.run
    want_home = tuple(run.get("home_resolved") or ())
    if want_home and tuple(sim.fc.home_geo) != want_home:
        raise ResimError(f"cannot re-simulate {flight.path}: the rebuilt vehicle starts at home "
                         f"{tuple(sim.fc.home_geo)}, the log's at {want_home}")
    if "start_yaw" in run and sim.config.start_yaw != run["start_yaw"]:
        raise ResimError(f"cannot re-simulate {flight.path}: the rebuilt vehicle starts heading "
                         f"{sim.config.start_yaw!r} rad, the log's {run['start_yaw']!r} rad")
    backend = run.get("physics_backend")
    if backend is not None and backend != sim.quad.backend:
        raise ResimError(f"cannot re-simulate {flight.path} exactly: it was written with the {backend} "
                         f"physics backend and this machine runs the {sim.quad.backend} one")
    attitude = run.get("attitude_backend")
    here = "c" if fastpath.available() and sim.fc.use_fastpath else "python"
    if attitude is not None and attitude != here:
        raise ResimError(f"cannot re-simulate {flight.path} exactly: it was written with the {attitude} "
                         f"attitude loop and this machine runs the {here} one")
    return sim


def logged_mission(flight: FlightLog) -> Mission:
    """The mission as first recorded (``/mission``: the one ``vfc fly`` uploaded before the flight)."""
    missions = flight.missions()
    if not missions or not missions[0].get("items"):
        raise ResimError(f"cannot re-simulate {flight.path}: no MAVLink traffic and no mission "
                         "recorded (neither a vfc run nor a vfc fly log)")
    first = missions[0]
    items = tuple(MissionItem(int(c), int(f), p1, p2, p3, p4, x, y, z, bool(auto))
                  for c, f, p1, p2, p3, p4, x, y, z, auto in first["items"])
    home = tuple(first["home"]) if first.get("home") else None
    return Mission(items, home=home)


# --- comparing ----------------------------------------------------------------------------------------------
class StateCheck:
    """A controller-rate task on the re-simulation's scheduler (added after the controller's, where the
    logger's numeric task ran) that compares ``/vehicle/state`` at every logged tick, byte for byte.

    Raises ``_StopResim`` from inside the step at the first divergence and, with ``stop_when_done``, after
    the last logged sample."""

    def __init__(self, flight: FlightLog, sim: Simulation,
                 progress: Callable[[float, float], None] | None = None, stop_when_done: bool = True) -> None:
        base = flight.time_base_ns
        self.payloads = flight.raw(STATE.topic)
        if not self.payloads:
            raise ResimError(f"cannot re-simulate {flight.path}: it has no {STATE.topic} samples")
        self.ticks = [_tick(ns, base, sim.base_rate) for ns in flight.log_times(STATE.topic).tolist()]
        self.sim = sim
        self.index = 0
        self.divergence: Divergence | None = None
        self.progress = progress
        self.stop_when_done = stop_when_done
        self._t_end = self.ticks[-1] / sim.base_rate
        self.task = sim.scheduler.add("resim.check", sim.base_rate / sim.ctrl_ticks, self._check)

    @property
    def done(self) -> bool:
        """Every logged sample was compared."""
        return self.index >= len(self.ticks)

    def _check(self, tick: int) -> None:
        if self.done:
            return
        want = self.ticks[self.index]
        if tick < want:
            return
        if tick > want:
            raise ResimError(f"the log's {STATE.topic} sample at t = {want / self.sim.base_rate:.6f} s "
                             "is not on a controller tick")
        got = state_message(self.sim.vehicle.snapshot())
        logged = self.payloads[self.index]
        if got != logged:
            self.divergence = first_difference(logged, got)
            raise _StopResim
        self.index += 1
        if self.progress is not None and self.index % 25 == 0:
            self.progress(self.sim.time, self._t_end)
        if self.done and self.stop_when_done:
            raise _StopResim


def first_difference(logged: bytes, resimulated: bytes) -> Divergence:
    """The first field of two ``/vehicle/state`` messages whose bytes differ."""
    size = STATE.packer.size
    if len(logged) != size:
        return Divergence(math.nan, "message size", f"{len(logged)} bytes", f"{size} bytes")
    a, b = STATE.packer.unpack(logged), STATE.packer.unpack(resimulated)
    for name, x, y in zip(STATE.fields, a, b):
        if struct.pack("<d", x) != struct.pack("<d", y):
            return Divergence(a[0], name, repr(x), repr(y))
    return Divergence(a[0], "?", "", "")   # unreachable: the bytes differ in some field


# --- the bridge side of a vfc run log -----------------------------------------------------------------------
class ReplayLink:
    """A link with no socket: the bridge's replies on it go nowhere, nothing is received from it (the
    logged frames are injected instead)."""

    def __init__(self, index: int) -> None:
        self.spec = LinkSpec("replay", "log", index)
        self.peers: dict[tuple[str, int], Peer] = {}
        self.errors = 0

    def peer(self, text: str) -> Peer:
        """The peer of the logged "ip:port" on this link (made on first use, as a live link learns it)."""
        host, _, port = text.rpartition(":")
        addr = (host, int(port)) if port.isdigit() else (text, 0)
        peer = self.peers.get(addr)
        if peer is None:
            # ReplayLink is a link by duck typing; mavlink_bridge.links types Peer.link as UdpLink (a Link
            # protocol there would type both)
            peer = self.peers[addr] = Peer(self, addr)  # type: ignore[arg-type]
        return peer

    def receive(self, now: float) -> list[tuple[Peer, bytes]]:
        """Nothing arrives on a replay link."""
        return []

    def send(self, peer: Peer, data: bytes) -> None:
        """Counted, sent nowhere."""
        peer.stats["tx"] += 1

    def expire(self, now: float) -> None:
        """Replayed peers are never forgotten (the live link forgets silent ones; a replay has no silence)."""

    def close(self) -> None:
        """Nothing to close."""


class ReplayClock:
    """The bridge's wall clock in a re-simulation: the recorded wall time of the latest bridge round logged
    at or before the current tick (``wall_time`` of the ``/mavlink/in`` and ``/mavlink/out`` frames), held at
    a frame's own wall time while it is injected."""

    def __init__(self, sim: Simulation, rounds: list[tuple[int, float]]) -> None:
        rounds.sort()
        self.sim = sim
        self.ticks = [t for t, _ in rounds]
        walls, latest = [], -math.inf
        for _, w in rounds:
            latest = max(latest, w)
            walls.append(latest)
        self.walls = walls
        self.held: float | None = None

    def __call__(self) -> float:
        if self.held is not None:
            return self.held
        i = bisect.bisect_right(self.ticks, self.sim.tick) - 1
        if i >= 0:
            return self.walls[i]
        return self.walls[0] if self.walls else 0.0


def _tick(ns: int, base: int, rate: float) -> int:
    return round((ns - base) * rate / 1e9)


class Feeder:
    """A ``vfc run`` log's incoming MAVLink and link decisions, fed into a socketless bridge of the rebuilt
    vehicle at their ticks (``feed`` before each step): the live bridge's rounds, replayed."""

    def __init__(self, flight: FlightLog, sim: Simulation, opts: RunOptions) -> None:
        base, rate = flight.time_base_ns, sim.base_rate
        self.sim = sim
        self.frames = flight.mavlink("in")
        self.ticks = [_tick(ns, base, rate) for ns in flight.log_times("/mavlink/in").tolist()]
        out_ticks = [_tick(ns, base, rate) for ns in flight.log_times("/mavlink/out").tolist()]
        rounds = [(t, f["wall_time"]) for t, f in zip(self.ticks, self.frames)]
        rounds += [(t, f["wall_time"]) for t, f in zip(out_ticks, flight.mavlink("out"))]
        self.clock = ReplayClock(sim, rounds)
        self.decisions = [(_tick(ns, base, rate), bool(_LINK.unpack(raw)[1]))
                          for ns, raw in zip(flight.log_times(ch.LINK_TOPIC).tolist(), flight.raw(ch.LINK_TOPIC))]
        sysid = opts.sysid if opts.sysid is not None else opts.instance + 1
        self.bridge = MavlinkBridge(sim.vehicle, [], dialect=dialect_named(getattr(opts, "flavour", "ardupilot")),
                                    sysid=sysid, instance=opts.instance, clock=self.clock, watch_gcs_link=False)
        self.links: dict[int, ReplayLink] = {}
        sim.observers.append(lambda _s: self.bridge.pump())
        self.fed = self.applied = 0

    @property
    def done(self) -> bool:
        """Every logged frame was fed in."""
        return self.fed == len(self.frames)

    def feed(self) -> None:
        """Feed the frames and decisions logged up to the vehicle's current tick."""
        sim, bridge, clock = self.sim, self.bridge, self.clock
        while self.fed < len(self.frames) and self.ticks[self.fed] <= sim.tick:
            f = self.frames[self.fed]
            link = self.links.get(f["link"])
            if link is None:
                link = self.links[f["link"]] = ReplayLink(f["link"])
                bridge.links.append(link)  # type: ignore[arg-type]  # a UdpLink by duck typing (see peer)
            clock.held = f["wall_time"]
            bridge.inject(link.peer(f["peer"]), f["data"], f["wall_time"])
            clock.held = None
            self.fed += 1
        while self.applied < len(self.decisions) and self.decisions[self.applied][0] <= sim.tick:
            bridge.set_gcs_link_lost(self.decisions[self.applied][1])
            self.applied += 1

    def reboot_note(self) -> str | None:
        """What to say when the logged vehicle rebooted here (the re-simulation stops), else None."""
        if not self.bridge.reboot_requested:
            return None
        return (f"the vehicle was rebooted (PREFLIGHT_REBOOT_SHUTDOWN) at t = {self.sim.time:.3f} s: the log ends "
                "there and the rebooted vehicle wrote a new one; re-simulated up to the reboot")


def _resim_run(flight: FlightLog, sim: Simulation, opts: RunOptions, check: StateCheck
               ) -> tuple[int, int, list[str]]:
    """Replay the incoming MAVLink and the link decisions of a ``vfc run`` log; (frames, decisions, notes)."""
    feeder = Feeder(flight, sim, opts)
    notes: list[str] = []
    try:
        while not (check.done and feeder.done):   # the frames logged after the last sample too
            feeder.feed()
            note = feeder.reboot_note()
            if note is not None:
                notes.append(note)
                break
            sim.step()
    except _StopResim:
        pass
    return feeder.fed, feeder.applied, notes


def _resim_fly(sim: Simulation, opts: RunOptions, mission: Mission, check: StateCheck) -> None:
    """Re-run ``vfc fly``'s headless procedure on the rebuilt vehicle."""
    result = sim.vehicle.upload_mission(mission)
    if not result.ok:
        check.divergence = Divergence(sim.time, "mission upload", "accepted", f"refused: {result.reason}")
        return
    try:
        fly_loaded(sim, mission, opts, None, FLY_TIMEOUT, None)
    except _StopResim:
        return
    except RuntimeError as err:   # the procedure could not start the mission: the logged flight did
        check.divergence = Divergence(sim.time, "mission start", "started", str(err))
        return
    if not check.done:
        logged_end = check.ticks[-1] / sim.base_rate
        check.divergence = Divergence(sim.time, "end of flight", f"the log goes on to t = {logged_end:.3f} s",
                                      f"the re-run landed and disarmed at t = {sim.time:.3f} s")


def _version_notes(flight: FlightLog, sim: Simulation) -> list[str]:
    notes = []
    version = flight.run.get("vfc_version")
    if version is not None and str(version) != __version__:
        notes.append(f"written by vfc {version}, re-simulated by vfc {__version__}: a divergence may come "
                     "from a change in vfc")
    new = [name for name in sim.params.snapshot() if name not in flight.params]
    if new:
        notes.append(f"parameters the log does not have (their defaults were used): {', '.join(new)}")
    return notes


def resimulate(flight: FlightLog, progress: Callable[[float, float], None] | None = None) -> ResimResult:
    """Re-simulate a logged ``vfc run`` or ``vfc fly`` and compare it with the log (module docstring)."""
    opts = run_options(flight)
    headless = flight.topics.get("/mavlink/out", 0) == 0
    mission = logged_mission(flight) if headless else None
    home = mission.home if mission is not None and mission.home and not opts.home else None
    sim = rebuild(flight, opts, home)
    check = StateCheck(flight, sim, progress, stop_when_done=headless)
    notes = _version_notes(flight, sim)
    frames = decisions = 0
    if mission is not None:   # headless
        _resim_fly(sim, opts, mission, check)
    else:
        frames, decisions, run_notes = _resim_run(flight, sim, opts, check)
        notes += run_notes
    if not flight.complete:
        notes.append("the log was cut short (no summary: the run was killed?): compared up to its last "
                     "complete chunk")
    ticks = check.ticks
    last = max(check.index - 1, 0)
    rate = sim.base_rate
    return ResimResult("vfc fly" if headless else "vfc run", check.index, len(ticks), ticks[0] / rate,
                       ticks[last] / rate, frames, decisions, check.divergence, tuple(notes))


# --- the commands -------------------------------------------------------------------------------------------
def _bar(done: float, total: float, width: int = 30) -> str:
    frac = 1.0 if total <= 0 else min(max(done / total, 0.0), 1.0)
    n = round(frac * width)
    return f"[{'#' * n}{'.' * (width - n)}] {done:7.1f} / {total:.1f} s"


def _progress_on(stream: TextIO, what: str) -> Callable[[float, float], None] | None:
    if not stream.isatty():
        return None

    def show(done: float, total: float) -> None:
        stream.write(f"\r{what} {_bar(done, total)}\033[K")
        stream.flush()
    return show


def replay_command(path: str, speed: float = 1.0, links: list[LinkSpec] | None = None,
                   start: float | None = None, end: float | None = None, out: TextIO | None = None,
                   err: TextIO | None = None) -> int:
    """``vfc replay LOG``: re-stream the flight's MAVLink to ``links`` (default udpout:127.0.0.1:14550);
    ``out``/``err`` default to the sys.stdout/sys.stderr of the call (not of the import)."""
    out, err = out or sys.stdout, err or sys.stderr
    flight = logs.read(path)
    frames = outgoing_frames(flight, start, end)
    targets = links or [LinkSpec("udpout", "127.0.0.1", 14550)]
    span = frames[-1].t - frames[0].t
    print(f"vfc: replaying {path}: {len(frames)} MAVLink frames, t {frames[0].t:.1f} .. {frames[-1].t:.1f} "
          f"s, speed x{speed:g} ({span / speed:.1f} s), to {', '.join(t.url for t in targets)}; "
          "a recording: nothing is answered", file=out, flush=True)
    progress = _progress_on(err, "replay")
    with UdpSender(targets) as sender:
        try:
            result = restream(frames, sender, speed, progress)
        except KeyboardInterrupt:
            if progress is not None:
                err.write("\n")
            print("vfc: replay interrupted", file=out, flush=True)
            return 130
    if progress is not None:
        err.write("\n")
    print(f"vfc: replayed {result.frames} frames ({result.datagrams} datagrams, {result.errors} send errors) "
          f"in {result.wall_time:.1f} s", file=out, flush=True)
    return 0


def resim_command(path: str, out: TextIO | None = None, err: TextIO | None = None) -> int:
    """``vfc replay LOG --resim``: 0 when the re-simulation matches the log exactly, 1 on divergence
    (``ResimError``, a ValueError, for a log that cannot be re-simulated); ``out``/``err`` as
    ``replay_command``'s."""
    out, err = out or sys.stdout, err or sys.stderr
    flight = logs.read(path)
    progress = _progress_on(err, "re-simulating")
    result = resimulate(flight, progress)
    if progress is not None:
        err.write("\n")
    for note in result.notes:
        print(f"vfc: note: {note}", file=out)
    if result.divergence is not None:
        d = result.divergence
        what = f"{STATE.topic} field {d.field}" if d.field in STATE.fields else d.field
        print(f"vfc: DIVERGED at t = {d.t:.6f} s: {what}: logged {d.logged}, re-simulated "
              f"{d.resimulated} ({result.compared} of {result.logged} samples identical before it; "
              f"{result.procedure}, {result.frames_in} MAVLink frames fed in)", file=out, flush=True)
        return 1
    print(f"vfc: re-simulation of {path} matches the log bit for bit: {result.compared} of {result.logged} "
          f"{STATE.topic} samples, t {result.t_first:.3f} .. {result.t_last:.3f} s ({result.procedure}, "
          f"{result.frames_in} MAVLink frames and {result.link_decisions} link decisions fed in)",
          file=out, flush=True)
    return 0
