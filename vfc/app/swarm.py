"""``vfc swarm``: N vehicles in one process on one clock (``vfc.sitl.swarm.Swarm``), each a complete MAVLink
vehicle on ArduPilot's per-instance ports, paced together to wall time.

Conventions of ArduPilot's ``sim_vehicle.py --count N``: instances ``--instance I`` .. I + N - 1, sysid =
instance + 1 (``--auto-sysid``, always on here), instance i's links udpout to 127.0.0.1:14550 + 10 i and
:14551 + 10 i (the two outputs sim_vehicle.py gives each instance's MAVProxy), placement by
``--auto-offset-line`` or a ``--swarm`` file (``vfc.sitl.placement``). One MCAP log per vehicle, named by its
sysid as ``vfc run``'s.

Not ``vfc run --instance``'s second port, 14540 + 10 i: that is instance i - 1's ground-station port, so in a
swarm of consecutive instances every ground-station port would hear two vehicles (and pymavlink, which answers
the last address it heard, would send half its commands to the wrong one).

``build_swarm`` is the same swarm without sockets, for autonomy code in the same process.
"""

from __future__ import annotations

import logging
import math
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

from sim.environment import WindModel
from sim.geodesy import Home, LocalTangentPlane
from vfc.app.options import DEFAULT_HOME, RunOptions, build_simulation, registry_for
from vfc.app.pacing import Pacer, run_paced
from vfc.app.swarm_poll import SwarmPoll
from vfc.sitl.placement import Offset, PlacementError, offset_line, read_swarm_file, spawn_homes
from vfc.sitl.swarm import Collision, Swarm

if TYPE_CHECKING:
    from logs.writer import FlightLogger
    from mavlink_bridge.bridge import MavlinkBridge

log = logging.getLogger("vfc")

DEFAULT_OFFSET_LINE = (90.0, 5.0)   # bearing deg, spacing m: a line to the east, 5 m apart
SWARM_WAKE_PERIOD = 0.05   # s of wall time between the paced swarm's wakes that no datagram makes sooner: as a
                           # lone vehicle's (pacing.WAKE_PERIOD); 12 % less CPU per vehicle than 20 ms
RECEIVE_PERIOD = 0.001     # s of wall time between looks at the sockets while the swarm steps
BARRIER_TICKS = 8          # controller ticks between a sharded swarm's barriers: 50 Hz at a 400 Hz controller


@dataclass
class SwarmOptions:
    """A swarm: the options every vehicle shares (``base``), how many, where and what differs per vehicle.

    Attributes:
        base: the shared options (home = the base location; seed = vehicle 0's, vehicle k gets seed + k).
        count: number of vehicles.
        offset_line: (bearing deg, spacing m) of ``--auto-offset-line`` (ignored with ``swarm_file``).
        swarm_file: a swarminit.txt-format file of per-instance offsets and headings.
        overrides: instance -> {"airframe"|"params"|"seed": value} (``--vehicle``).
        collisions: False = vehicles pass through each other.
        adsb: each vehicle reports the others to its ground stations as ADSB_VEHICLE (``mavlink_bridge.adsb``).
        shared_port: a udpin port on 127.0.0.1 for all vehicles, routed by target sysid (``mavlink_bridge.router``).
        workers: processes the swarm is sharded across (``vfc.app.swarm_shards``; 1 = this process).
        barrier_ticks: controller ticks between the workers' lockstep barriers, where collisions are checked.
    """

    base: RunOptions = field(default_factory=RunOptions)
    count: int = 1
    offset_line: tuple[float, float] = DEFAULT_OFFSET_LINE
    swarm_file: str | None = None
    overrides: dict[int, dict[str, str]] = field(default_factory=dict)
    collisions: bool = True
    adsb: bool = False
    shared_port: int | None = None
    workers: int = 1
    barrier_ticks: int = BARRIER_TICKS


def offsets_of(opts: SwarmOptions) -> list[Offset]:
    """Each vehicle's start offset and heading from the base location."""
    if opts.swarm_file is not None:
        return read_swarm_file(opts.swarm_file, opts.count, opts.base.instance)
    return offset_line(opts.count, *opts.offset_line)


def base_location(opts: SwarmOptions) -> tuple[float, ...]:
    """Where the swarm is placed from: ``--home``, else the flavour's SITL home (ArduPilot's CMAC field, PX4's
    Zurich field)."""
    return opts.base.home or registry_for(opts.base.flavour, opts.base.airframe)[1]


def vehicle_options(opts: SwarmOptions) -> list[RunOptions]:
    """Vehicle k's own ``RunOptions``: instance I + k, sysid I + k + 1, its home, seed, airframe, params."""
    base = opts.base
    unknown = sorted(set(opts.overrides) - set(range(base.instance, base.instance + opts.count)))
    if unknown:
        raise PlacementError(f"--vehicle: instance {unknown[0]} is not one of this swarm's "
                             f"({base.instance}..{base.instance + opts.count - 1})")
    homes = spawn_homes(base_location(opts), offsets_of(opts))
    out = []
    for k, home in enumerate(homes):
        instance = base.instance + k
        own = opts.overrides.get(instance, {})
        sysid = instance + 1
        if not 1 <= sysid <= 255:
            raise PlacementError(f"--count/--instance: instance {instance} would be sysid {sysid} (1..255)")
        out.append(replace(base, instance=instance, sysid=sysid, home=home,
                           airframe=own.get("airframe", base.airframe),
                           params_file=own.get("params", base.params_file),
                           seed=int(own["seed"]) if "seed" in own else base.seed + k,
                           mavlink=[shifted_url(url, 10 * k) for url in base.mavlink],
                           extra_params={**base.extra_params, "SYSID_THISMAV": sysid},
                           faults=list(base.faults)))
    return out


def shifted_url(url: str, offset: int) -> str:
    """A ``--mavlink`` URL with its port + ``offset`` (vehicle k of a swarm: + 10 k); a port beyond 65535 is a
    ``LinkError`` naming the URL."""
    from mavlink_bridge.links import parse_link_url

    spec = parse_link_url(url)
    return parse_link_url(f"{spec.kind}:{spec.host}:{spec.port + offset}").url


def instance_ports(instance: int) -> tuple[int, int]:
    """The UDP ports instance ``instance`` sends to on 127.0.0.1: 14550 + 10 i and 14551 + 10 i (module doc)."""
    return 14550 + 10 * instance, 14551 + 10 * instance


def px4_instance_ports(instance: int) -> tuple[int, int]:
    """PX4 SITL's ports of instance ``instance`` (``mavlink_bridge.links.default_links``): 14550 for every
    instance (the ground station sees them all there) and 14540 + i (14549 from instance 10)."""
    from mavlink_bridge.links import default_links

    gcs, api = default_links(instance, "px4")
    return gcs.port, api.port


def wind_of(opts: RunOptions) -> WindModel:
    """The world's wind from ``--wind`` (calm without it)."""
    if not opts.wind:
        return WindModel()
    w = opts.wind
    return WindModel(speed=w[0], direction_deg=w[1], gust=w[2] if len(w) > 2 else 0.0)


def build_swarm(opts: SwarmOptions) -> tuple[Swarm, list[RunOptions]]:
    """The swarm (no sockets, no logs) and each vehicle's options: the in-process Python API."""
    per_vehicle = vehicle_options(opts)
    base_home = base_location(opts)
    swarm = Swarm([build_simulation(o) for o in per_vehicle], origin=Home(*base_home[:3]),
                  wind=wind_of(opts.base), wind_seed=opts.base.seed, collisions=opts.collisions,
                  collision_period=collision_period_of(opts))
    return swarm, per_vehicle


def collision_period_of(opts: SwarmOptions) -> int:
    """Controller ticks between the swarm's collision checks: every tick in one process; with ``--workers`` > 1
    every barrier (``barrier_ticks``), so one process re-simulates a sharded run exactly."""
    return opts.barrier_ticks if opts.workers > 1 else 1


# --- vfc swarm ------------------------------------------------------------------------------------------
@dataclass
class _Member:
    """One vehicle of a running ``vfc swarm``: its options, bridge and current log."""

    opts: RunOptions
    bridge: MavlinkBridge
    logger: FlightLogger | None = None
    holder: dict[str, Any] = field(default_factory=dict)   # {"now": logger}: what FTP must not serve


Report = tuple[int, float, float, float, tuple[float, float, float]]   # sysid, lat, lon, alt, ENU velocity


def transponder_reports(sims, origins) -> tuple[list[Report], list[tuple[float, float, float]]]:
    """What each vehicle's transponder reports (its own position estimate: sysid, lat, lon, alt, velocity) and
    where it truly is in the swarm frame (ENU m), for ``traffic_lists``."""
    reports, worlds = [], []
    for sim, origin in zip(sims, origins):
        status = sim.vehicle.status()
        e, n, u = status.position
        lat, lon, alt = LocalTangentPlane(sim.config.home).geodetic_from_enu(e, n, u)
        worlds.append((float(origin[0] + e), float(origin[1] + n), float(origin[2] + u)))
        vx, vy, vz = status.velocity
        reports.append((int(sim.params["SYSID_THISMAV"]), lat, lon, alt, (vx, vy, vz)))
    return reports, worlds


def traffic_lists(reports: list[Report], worlds: list[tuple[float, float, float]], receivers) -> list[list]:
    """For each receiver (an index into ``reports``), the others it keeps (``mavlink_bridge.adsb.heard``: within
    LIST_RADIUS, the LIST_MAX nearest). The distances are compared before any ``Traffic`` is made, so a pass
    costs N reports and N^2 distances, not N^2 reports."""
    from mavlink_bridge.adsb import LIST_MAX, LIST_RADIUS, Traffic

    out = []
    for i in receivers:
        mine = worlds[i]
        near = sorted((d, j) for j, w in enumerate(worlds) if j != i and (d := math.dist(mine, w)) <= LIST_RADIUS)
        out.append([Traffic(*reports[j], distance=d) for d, j in near[:LIST_MAX]])
    return out


def traffic_of(swarm: Swarm) -> list[list]:
    """For each vehicle, the others its receiver keeps, as their transponders report them (their own position
    estimates): ``transponder_reports`` then ``traffic_lists``."""
    reports, worlds = transponder_reports(swarm.sims, swarm.origins)
    return traffic_lists(reports, worlds, range(len(reports)))


def _sysid(opts: RunOptions) -> int:
    """A swarm vehicle's sysid (``vehicle_options`` always sets it)."""
    assert opts.sysid is not None
    return opts.sysid


def close_members(members: list[_Member], shared) -> None:
    """Close every vehicle's links and log, and the shared port (if any)."""
    for m in members:
        m.bridge.close()
        if m.logger is not None:
            m.logger.close()
    if shared is not None:
        shared.close()


def _attach(sim, bridge) -> None:
    sim.observers.append(lambda _s: bridge.pump())


class SwarmLoop:
    """What ``run_paced`` steps for ``vfc swarm``: one swarm tick, the ADSB pass once a simulated second, and a
    look at every socket (``SwarmPoll``) at most once per RECEIVE_PERIOD of wall time while stepping (a datagram
    waits at most that long, as a lone bridge's), then the reboots asked for; the paced loop's idle looks at the
    sockets too (``idle``)."""

    def __init__(self, swarm: Swarm, members: list[_Member], out, adsb: bool, poll: SwarmPoll) -> None:
        self.swarm, self.members, self.out, self.adsb, self.poll = swarm, members, out, adsb, poll
        self._adsb_ticks = round(swarm.base_rate) // swarm.ctrl_ticks * swarm.ctrl_ticks   # about 1 simulated s
        self._last_poll = float("-inf")

    @property
    def time(self) -> float:
        """The swarm's simulated time [s]."""
        return self.swarm.time

    def step(self) -> None:
        """One tick of every vehicle and what follows it (class doc)."""
        from mavlink_bridge.adsb import send_traffic

        swarm = self.swarm
        swarm.step()
        self.after_step()
        if self.adsb and swarm.tick % self._adsb_ticks == 0:
            for m, traffic in zip(self.members, traffic_of(swarm)):
                send_traffic(m.bridge, traffic)
        now = time.monotonic()
        if now - self._last_poll >= RECEIVE_PERIOD:
            self._last_poll = now
            self.poll.wait(0.0)
            self.check_reboots()

    def idle(self, seconds: float) -> None:
        """The paced loop's sleep: wait up to ``seconds`` of wall time on every socket, then the reboots."""
        self.poll.wait(seconds)
        self.check_reboots()

    def check_reboots(self) -> None:
        """Reboot the vehicles whose bridge was asked to (a MAVLink request: asked for in a receiving round, so
        looked for after the sockets, not after every tick)."""
        if any(m.bridge.reboot_requested for m in self.members):
            self._reboots()

    def after_step(self) -> None:
        """What follows the swarm's tick before the reboots: nothing in one process (a sharded swarm's
        worker meets the others here, ``vfc.app.swarm_shards``)."""

    def _reboots(self) -> None:
        from vfc.app.recording import start_log
        from vfc.app.run import reboot_vehicle

        for index, m in enumerate(self.members):
            if not m.bridge.reboot_requested:
                continue
            if m.logger is not None:
                m.logger.close()
            sim = reboot_vehicle(m.bridge, m.opts)
            self.swarm.replace(index, sim)
            m.logger = m.holder["now"] = start_log(sim, m.opts, _sysid(m.opts), m.bridge)
            print(f"\nvfc: sysid {m.opts.sysid} rebooted" + (f"; log {m.logger.path}" if m.logger else ""),
                  file=self.out, flush=True)


def run_swarm(opts: SwarmOptions, out=sys.stdout, ports_of: Callable[[int], tuple[int, ...]] | None = None) -> int:
    """``vfc swarm``: start every vehicle on its links (its ``--mavlink`` URLs, else udpout to 127.0.0.1 at
    ``ports_of(instance)``, by default the flavour's per-instance ports) and run the swarm until Ctrl-C,
    SIGTERM or ``--duration``; returns the exit status."""
    from mavlink_bridge.dialect import dialect_named
    from mavlink_bridge.links import LinkSpec
    from mavlink_bridge.router import SharedPort

    dialect = dialect_named(opts.base.flavour)
    if ports_of is None:
        ports_of = px4_instance_ports if dialect.name == "px4" else instance_ports
    swarm, per_vehicle = build_swarm(opts)
    shared = None if opts.shared_port is None else SharedPort(LinkSpec("udpin", "127.0.0.1", opts.shared_port))
    try:
        members = start_members(swarm.sims, per_vehicle, dialect, ports_of, shared)
    except BaseException:
        if shared is not None:
            shared.close()
        raise

    swarm.listeners.append(lambda c: print(collision_line(c), file=out, flush=True))

    print(header_line(opts, len(members), dialect.name), file=out)
    if shared is not None:
        print(f"vfc: shared port {shared.spec.url}: every vehicle, routed by target sysid", file=out)
    for m in members:
        print(member_line(m), file=out)
    out.flush()

    stop = {"now": False}

    def on_signal(signum, frame) -> None:
        stop["now"] = True

    previous = signal.signal(signal.SIGTERM, on_signal)
    loop = SwarmLoop(swarm, members, out, opts.adsb, SwarmPoll([m.bridge for m in members], shared))
    pacer = Pacer(opts.base.speedup)
    end = opts.base.duration
    wall0 = time.monotonic()
    try:
        run_paced(loop, pacer, lambda: stop["now"] or (end is not None and swarm.time >= end), loop.idle,
                  wake_period=lambda: SWARM_WAKE_PERIOD)
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        loop.poll.close()
        close_members(members, shared)
    print(stopped_line(swarm.time, time.monotonic() - wall0, len(swarm.collisions)), file=out, flush=True)
    for line in log_lines(members):
        print(line, file=out, flush=True)
    return 0


def start_members(sims, per_vehicle: list[RunOptions], dialect, ports_of: Callable[[int], tuple[int, ...]],
                  shared=None) -> list[_Member]:
    """Each vehicle's bridge on its links (its ``--mavlink`` URLs, else udpout to 127.0.0.1 at
    ``ports_of(instance)``; and ``shared``'s routed link) pumped after its every tick, and its log; on an error
    (a port in use) what was opened is closed again."""
    from mavlink_bridge.bridge import MavlinkBridge
    from mavlink_bridge.links import LinkSpec, parse_link_url
    from vfc.app.recording import served_logs, start_log

    members: list[_Member] = []
    try:
        for sim, vopts in zip(sims, per_vehicle):
            holder: dict[str, Any] = {"now": None}
            sysid = _sysid(vopts)
            links = [parse_link_url(url) for url in vopts.mavlink] or \
                [LinkSpec("udpout", "127.0.0.1", port) for port in ports_of(vopts.instance)]
            bridge = MavlinkBridge(sim.vehicle, links, dialect=dialect, signing_key=vopts.signing_key,
                                   sysid=sysid, instance=vopts.instance,
                                   log_files=served_logs(vopts, lambda h=holder: h["now"]))  # type: ignore[misc]  # default-bound holder
            if shared is not None:
                bridge.links.append(shared.link_for(sysid))
            _attach(sim, bridge)
            member = _Member(vopts, bridge, holder=holder)
            members.append(member)
            member.logger = holder["now"] = start_log(sim, vopts, sysid, bridge)
    except BaseException:
        close_members(members, None)
        raise
    return members


def header_line(opts: SwarmOptions, count: int, dialect_name: str, workers: int = 1) -> str:
    """The first line ``vfc swarm`` prints: how many vehicles, the clock, speedup, flavour, collisions."""
    speed = "max" if not math.isfinite(opts.base.speedup) else f"{opts.base.speedup:g}"
    return (f"vfc: swarm of {count} vehicles, one clock, speedup {speed}, flavour {dialect_name}, "
            f"collisions {'on' if opts.collisions else 'off'}"
            + (f", {workers} worker processes" if workers > 1 else "")
            + (", signing on (every vehicle)" if opts.base.signing_key is not None else ""))


def member_line(m: _Member) -> str:
    """The line ``vfc swarm`` prints for a vehicle at the start: sysid, instance, airframe, home, seed, links,
    log."""
    home = m.opts.home or DEFAULT_HOME
    urls = ", ".join(link.spec.url for link in m.bridge.links)
    return (f"vfc: sysid {m.opts.sysid} (instance {m.opts.instance}) {m.opts.airframe}, home {home[0]:.7f},"
            f"{home[1]:.7f},{home[2]:.1f} heading {home[3]:g}, seed {m.opts.seed}: {urls}"
            + (f"; log {m.logger.path}" if m.logger is not None else ""))


def collision_line(c: Collision) -> str:
    """What ``vfc swarm`` prints for a collision."""
    return (f"\nvfc: collision at t = {c.time:.2f} s: sysid {c.sysid_a} and {c.sysid_b}, {c.distance:.2f} m "
            f"apart at ({c.position[0]:.1f}, {c.position[1]:.1f}, {c.position[2]:.1f}) m ENU: both crashed")


def stopped_line(sim_time: float, wall: float, collisions: int) -> str:
    """What ``vfc swarm`` prints when it stops: where the clock stopped, the real-time factor over the run."""
    return (f"vfc: swarm stopped at t = {sim_time:.1f} s ({sim_time / max(wall, 1e-9):.2f}x real time), "
            f"{collisions} collision(s)")


def log_lines(members: list[_Member]) -> list[str]:
    """The lines ``vfc swarm`` prints at the end: each vehicle's log (and whether it is incomplete)."""
    return [f"vfc: sysid {m.opts.sysid} log {m.logger.path}"
            + (f" (incomplete: {m.logger.error})" if m.logger.error else "")
            for m in members if m.logger is not None]
