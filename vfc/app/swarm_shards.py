"""``vfc swarm --workers K``: one swarm on one clock across K worker processes (the machine's cores).

Worker w owns a contiguous slice of the vehicles (``shard_slices``) with their simulations, bridges, sockets
and logs, and steps them on the swarm's clock as ``vfc swarm`` does in one process: the same per-vehicle
options, home, seed and links; the world's wind a ``SharedWind`` of the same model and seed in every worker
(advanced once per tick in each, so the same gusts at the same tick everywhere, nothing to exchange). Every
``--barrier-ticks`` controller ticks (default 8) the workers meet at a barrier in the coordinator (this
process): each sends its vehicles' true positions in the swarm frame (and, once a simulated second with
``--adsb``, their transponder reports); the coordinator checks collisions over the whole swarm
(``vfc.sitl.swarm.find_overlaps``) and answers each worker with the crashes of its vehicles, the whole swarm's
reports for its ADSB_VEHICLE lists, and whether to stop. No worker steps past a barrier before every worker
has reached it, so the clocks never drift apart, and what couples the vehicles happens at barrier ticks only:
the same configuration, seed and worker count give the same flight bit for bit, the same as one process with
collision checks at the barrier ticks (``Swarm(collision_period=barrier_ticks)``, which is how ``--resim``
re-simulates a sharded run, in one process).

Each worker paces itself to wall time (one anchor: the coordinator's start) and waits on its own sockets in
between, so a ground station's message is answered by the worker that owns the vehicle, as in one process. A
``--shared-port`` (one socket for every vehicle) is refused with ``--workers`` > 1: its datagrams would have
to be routed across processes.
"""

from __future__ import annotations

import multiprocessing
import signal
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from typing import TYPE_CHECKING

from sim.geodesy import Home
from vfc.app.options import build_simulation
from vfc.app.pacing import Pacer, run_paced
from vfc.app.swarm import (
    SWARM_WAKE_PERIOD,
    SwarmLoop,
    SwarmOptions,
    base_location,
    close_members,
    collision_line,
    header_line,
    instance_ports,
    log_lines,
    member_line,
    px4_instance_ports,
    start_members,
    stopped_line,
    traffic_lists,
    transponder_reports,
    vehicle_options,
    wind_of,
)
from vfc.app.swarm_poll import SwarmPoll
from vfc.sitl.swarm import Collision, Swarm, collision_of, crash, find_overlaps, sweep_axis

if TYPE_CHECKING:
    from vfc.app.swarm import Report



class ShardError(RuntimeError):
    """A worker could not start or failed while running (its error, from its process)."""


def check_workers(opts: SwarmOptions) -> None:
    """``--workers`` against the rest of the options: at most one worker per vehicle, no shared port."""
    if opts.workers < 1:
        raise ValueError(f"--workers {opts.workers}: must be >= 1")
    if opts.workers > opts.count:
        raise ValueError(f"--workers {opts.workers}: more workers than vehicles (--count {opts.count})")
    if opts.barrier_ticks < 1:
        raise ValueError(f"--barrier-ticks {opts.barrier_ticks}: must be >= 1")
    if opts.workers > 1 and opts.shared_port is not None:
        raise ValueError(f"--shared-port {opts.shared_port} cannot be used with --workers {opts.workers}: one "
                         "socket for every vehicle would need its datagrams routed across the worker processes; "
                         "use each vehicle's own port (14550 + 10 instance) or --workers 1")


def shard_slices(count: int, workers: int) -> list[range]:
    """Contiguous slices of ``range(count)``, one per worker, sizes differing by at most one (the first larger)."""
    size, extra = divmod(count, workers)
    out, start = [], 0
    for w in range(workers):
        stop = start + size + (w < extra)
        out.append(range(start, stop))
        start = stop
    return out


# --- the worker -----------------------------------------------------------------------------------------
@dataclass
class _Barrier:
    """What a worker sends at a barrier: its tick, its vehicles' world positions, the vehicles rebooted since
    the last barrier (local index, arm length, sysid), its transponder reports (ADSB ticks only)."""

    tick: int
    points: list[tuple[float, float, float]]
    rebooted: list[tuple[int, float, int]] = field(default_factory=list)
    reports: tuple[list[Report], list[tuple[float, float, float]]] | None = None


@dataclass
class _Answer:
    """The coordinator's answer at a barrier: crashes of the worker's vehicles (local index, the other's sysid,
    distance), the swarm's transponder reports (ADSB ticks only), whether to stop."""

    crashes: list[tuple[int, int, float]]
    reports: tuple[list[Report], list[tuple[float, float, float]]] | None
    stop: bool


class _ShardLoop(SwarmLoop):
    """A worker's slice of the swarm: ``SwarmLoop`` (one tick, reboots, a look at the sockets) with the
    barrier every ``barrier_ticks`` controller ticks, before the reboots as one process checks collisions inside its
    step."""

    def __init__(self, swarm: Swarm, members, out, adsb: bool, poll: SwarmPoll, conn: Connection,
                 first: int, barrier_ticks: int) -> None:
        super().__init__(swarm, members, out, False, poll)
        self.conn, self.first, self.with_adsb, self.stop = conn, first, adsb, False
        self._sync = barrier_ticks * swarm.ctrl_ticks
        self._adsb_period = self._adsb_ticks
        self._rebooted: list[tuple[int, float, int]] = []

    def after_step(self) -> None:
        swarm = self.swarm
        if swarm.tick % self._sync != 0:
            return
        reports = None
        if self.with_adsb and swarm.tick % self._adsb_period < self._sync:
            reports = transponder_reports(swarm.sims, swarm.origins)
        self.conn.send(_Barrier(swarm.tick, swarm.world_points(), self._rebooted, reports))
        self._rebooted = []
        answer: _Answer = self.conn.recv()
        for local, other_sysid, distance in answer.crashes:
            crash(swarm.sims[local], other_sysid, distance)
        if answer.reports is not None:
            from mavlink_bridge.adsb import send_traffic

            mine = range(self.first, self.first + len(self.members))
            for m, traffic in zip(self.members, traffic_lists(*answer.reports, mine)):
                send_traffic(m.bridge, traffic)
        self.stop = self.stop or answer.stop

    def _reboots(self) -> None:
        wanted = [i for i, m in enumerate(self.members) if m.bridge.reboot_requested]
        super()._reboots()
        self._rebooted += [(i, self.swarm.sims[i].airframe.arm_length, int(self.swarm.sims[i].params["SYSID_THISMAV"]))
                           for i in wanted]


def _worker(opts: SwarmOptions, first: int, stop: int, conn: Connection, ports_of, out,
            inherited: list[Connection]) -> None:
    """One worker process: build and start vehicles ``first``..``stop - 1``, tell the coordinator, wait for its
    start, run to the end (its duration or the coordinator's stop), then close and say so. ``inherited``: the
    coordinator's ends of the pipes (this one's and the earlier workers'), which the fork copied: closed here,
    so that the coordinator's closing its end is the end of the pipe (EOF) for the worker."""
    for copied in inherited:
        copied.close()
    signal.signal(signal.SIGINT, signal.SIG_IGN)    # the coordinator decides when the swarm stops
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    from mavlink_bridge.dialect import dialect_named

    try:
        dialect = dialect_named(opts.base.flavour)
        mine = vehicle_options(opts)[first:stop]
        swarm = Swarm([build_simulation(o) for o in mine], origin=Home(*base_location(opts)[:3]),
                      wind=wind_of(opts.base), wind_seed=opts.base.seed, collisions=False)
        members = start_members(swarm.sims, mine, dialect, ports_of)
    except Exception as err:   # to the coordinator, which says it and stops the others
        conn.send(("error", _portable(err)))
        return
    try:
        conn.send(("ready", [member_line(m) for m in members], swarm.world_points(),
                   [s.airframe.arm_length for s in swarm.sims], swarm.base_rate, swarm.ctrl_ticks))
        if conn.recv() != "start":
            return
        loop = _ShardLoop(swarm, members, out, opts.adsb, SwarmPoll([m.bridge for m in members]), conn, first,
                          opts.barrier_ticks)
        end = opts.base.duration
        try:
            run_paced(loop, Pacer(opts.base.speedup), lambda: loop.stop or (end is not None and swarm.time >= end),
                      loop.idle, wake_period=lambda: SWARM_WAKE_PERIOD)
        finally:
            loop.poll.close()
            close_members(members, None)
        conn.send(("done", swarm.tick, log_lines(members)))
    except (EOFError, BrokenPipeError):   # the coordinator is gone: close the logs and end
        close_members(members, None)
    except Exception as err:
        close_members(members, None)
        conn.send(("failed", f"{err.__class__.__name__}: {err}\n{traceback.format_exc()}"))


def _portable(err: Exception) -> Exception:
    """``err`` if it survives pickling (LinkError, ValueError, OSError), else a ShardError with its text."""
    import pickle

    try:
        pickle.loads(pickle.dumps(err))
        return err
    except Exception:
        return ShardError(f"{err.__class__.__name__}: {err}")


# --- the coordinator ------------------------------------------------------------------------------------
class _World:
    """The coordinator's view of the swarm: every vehicle's arm length and sysid, the pairs that collided."""

    def __init__(self, opts: SwarmOptions, slices: list[range], readies: list[tuple]) -> None:
        self.opts, self.slices = opts, slices
        self.sysids = [int(o.sysid or 0) for o in vehicle_options(opts)]
        self.radii = [r for ready in readies for r in ready[3]]
        self.base_rate, self.ctrl_ticks = readies[0][4], readies[0][5]
        self.owner = [w for w, sl in enumerate(slices) for _ in sl]
        self.collided: set[tuple[int, int]] = set()
        self.collisions: list[Collision] = []
        self.axis = 0
        self.axis_period = round(self.base_rate / self.ctrl_ticks) * self.ctrl_ticks

    def check_start(self, points: list[tuple[float, float, float]]) -> None:
        """Spheres overlapping at the start are a placement error (as ``Swarm``'s)."""
        hits = find_overlaps([p[0] for p in points], lambda: points, self.radii, 2.0 * max(self.radii))
        if hits:
            i, j, d = hits[0]
            raise ValueError(f"vehicles {i} and {j} (sysid {self.sysids[i]} and {self.sysids[j]}) start {d:.2f} m "
                             "apart: their airframe spheres overlap (place them apart)")

    def barrier(self, barriers: list[_Barrier], stop: bool, out) -> list[_Answer]:
        """Collisions over every vehicle's position at this barrier (as ``Swarm._check_collisions``) and the
        answers to the workers."""
        tick = barriers[0].tick
        for w, b in enumerate(barriers):
            for local, radius, sysid in b.rebooted:
                index = self.slices[w][local]
                self.radii[index], self.sysids[index] = radius, sysid
                self.collided = {pair for pair in self.collided if index not in pair}
        points = [p for b in barriers for p in b.points]
        crashes: list[list[tuple[int, int, float]]] = [[] for _ in barriers]
        if self.opts.collisions and len(points) > 1:
            if tick % self.axis_period == 0:
                self.axis = sweep_axis(points)
            along = [p[self.axis] for p in points]
            for i, j, distance in find_overlaps(along, lambda: points, self.radii, 2.0 * max(self.radii)):
                if (i, j) in self.collided:
                    continue
                self.collided.add((i, j))
                event = collision_of(tick / self.base_rate, i, j, self.sysids[i], self.sysids[j], distance,
                                     points[i], points[j])
                self.collisions.append(event)
                crashes[self.owner[i]].append((i - self.slices[self.owner[i]].start, event.sysid_b, distance))
                crashes[self.owner[j]].append((j - self.slices[self.owner[j]].start, event.sysid_a, distance))
                print(collision_line(event), file=out, flush=True)
        reports = None
        if any(b.reports is not None for b in barriers):
            reports = ([r for b in barriers if b.reports for r in b.reports[0]],
                       [x for b in barriers if b.reports for x in b.reports[1]])
        return [_Answer(c, reports, stop) for c in crashes]


def run_sharded(opts: SwarmOptions, out=sys.stdout, ports_of: Callable[[int], tuple[int, ...]] | None = None) -> int:
    """``vfc swarm --workers K``: start the workers, print what they started, run the barriers until the
    duration, SIGTERM or Ctrl-C; returns the exit status (module doc)."""
    from mavlink_bridge.dialect import dialect_named

    check_workers(opts)
    dialect = dialect_named(opts.base.flavour)
    if ports_of is None:
        ports_of = px4_instance_ports if dialect.name == "px4" else instance_ports
    slices = shard_slices(opts.count, opts.workers)
    context = multiprocessing.get_context("fork")   # the workers start from this process's imports
    out.flush()
    conns: list[Connection] = []
    procs: list[multiprocessing.process.BaseProcess] = []
    for sl in slices:
        mine, theirs = context.Pipe()
        worker = context.Process(target=_worker, args=(opts, sl.start, sl.stop, theirs, ports_of, out,
                                                       [*conns, mine]),
                               name=f"vfc-swarm-worker-{len(procs)}")
        worker.start()
        theirs.close()
        conns.append(mine)
        procs.append(worker)
    stop = {"now": False, "failed": ""}

    def on_signal(signum, frame) -> None:
        stop["now"] = True

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        readies = [_receive(c, w) for w, c in enumerate(conns)]
        errors = [r[1] if r[0] == "error" else ShardError(f"worker {w}: {r[1]}")
                  for w, r in enumerate(readies) if r[0] != "ready"]
        if errors:
            raise errors[0]
        world = _World(opts, slices, readies)
        if opts.collisions:
            world.check_start([p for r in readies for p in r[2]])
        print(header_line(opts, opts.count, dialect.name, opts.workers), file=out)
        for w, (sl, ready) in enumerate(zip(slices, readies)):
            print(f"vfc: worker {w}: sysid {world.sysids[sl.start]}..{world.sysids[sl.stop - 1]}", file=out)
            for line in ready[1]:
                print(line, file=out)
        out.flush()
        for c in conns:
            c.send("start")
        wall0 = time.monotonic()
        finals = _run_barriers(conns, world, stop, out)
        wall = time.monotonic() - wall0
    finally:
        for c in conns:   # a worker still waiting to start (another failed) ends here
            c.close()
        for proc in procs:
            proc.join(30)
            if proc.is_alive():
                proc.kill()
                proc.join()
        for s, handler in previous.items():
            signal.signal(s, handler)
    last_tick = max((f[1] for f in finals if f[0] == "done"), default=0)
    print(stopped_line(last_tick / world.base_rate, wall, len(world.collisions)), file=out, flush=True)
    for f in finals:
        for line in f[2] if f[0] == "done" else []:
            print(line, file=out, flush=True)
    if stop["failed"]:
        print(f"vfc: error: {stop['failed']}", file=sys.stderr, flush=True)
        return 1
    return 0


def _receive(conn: Connection, worker: int):
    """The next message of ``worker``; its end of the pipe closed (the process died) is a ``failed`` message."""
    try:
        return conn.recv()
    except (EOFError, OSError):
        return ("failed", f"worker {worker} ended without a word (killed?)")


def _run_barriers(conns: list[Connection], world: _World, stop: dict, out) -> list[tuple]:
    """Answer every barrier until every worker is done (or failed); the workers' last messages."""
    live = list(range(len(conns)))
    finals: list[tuple] = [("failed", "")] * len(conns)
    while live:
        msgs = {w: _receive(conns[w], w) for w in live}
        for w, msg in msgs.items():
            if not isinstance(msg, _Barrier):
                finals[w] = msg
                if msg[0] == "failed" and not stop["failed"]:
                    stop["failed"] = f"worker {w}: {msg[1]}"
        barriers = {w: m for w, m in msgs.items() if isinstance(m, _Barrier)}
        live = list(barriers)
        if not barriers:
            break
        if len(barriers) < len(conns):   # another worker is done or failed: these stop too, nothing to check
            for w in barriers:
                conns[w].send(_Answer([], None, True))
            continue
        answers = world.barrier([barriers[w] for w in range(len(conns))], stop["now"] or bool(stop["failed"]), out)
        for w, answer in enumerate(answers):
            conns[w].send(answer)
    return finals
