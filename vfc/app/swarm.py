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
SWARM_WAKE_PERIOD = 0.02   # s of wall time between the paced swarm's wakes that no datagram makes sooner
RECEIVE_PERIOD = 0.001     # s of wall time between looks at the sockets while the swarm steps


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
    """

    base: RunOptions = field(default_factory=RunOptions)
    count: int = 1
    offset_line: tuple[float, float] = DEFAULT_OFFSET_LINE
    swarm_file: str | None = None
    overrides: dict[int, dict[str, str]] = field(default_factory=dict)
    collisions: bool = True
    adsb: bool = False
    shared_port: int | None = None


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
                  wind=wind_of(opts.base), wind_seed=opts.base.seed, collisions=opts.collisions)
    return swarm, per_vehicle


# --- vfc swarm ------------------------------------------------------------------------------------------
@dataclass
class _Member:
    """One vehicle of a running ``vfc swarm``: its options, bridge and current log."""

    opts: RunOptions
    bridge: MavlinkBridge
    logger: FlightLogger | None = None
    holder: dict[str, Any] = field(default_factory=dict)   # {"now": logger}: what FTP must not serve


def traffic_of(swarm: Swarm) -> list[list]:
    """For each vehicle, the others its receiver keeps (``mavlink_bridge.adsb.heard``: within LIST_RADIUS, the
    LIST_MAX nearest) as their transponders report them (their own position estimates). Each vehicle's
    report is made once a pass and the distances are compared before any report is made for a receiver, so a
    pass costs N reports and N^2 distances, not N^2 reports."""
    from mavlink_bridge.adsb import LIST_MAX, LIST_RADIUS, Traffic

    reports, worlds = [], []
    for sim, origin in zip(swarm.sims, swarm.origins):
        status = sim.vehicle.status()
        e, n, u = status.position
        lat, lon, alt = LocalTangentPlane(sim.config.home).geodetic_from_enu(e, n, u)
        worlds.append((float(origin[0] + e), float(origin[1] + n), float(origin[2] + u)))
        vx, vy, vz = status.velocity
        reports.append((int(sim.params["SYSID_THISMAV"]), lat, lon, alt, (vx, vy, vz)))
    out = []
    for i, mine in enumerate(worlds):
        near = sorted((d, j) for j, w in enumerate(worlds) if j != i and (d := math.dist(mine, w)) <= LIST_RADIUS)
        out.append([Traffic(*reports[j], distance=d) for d, j in near[:LIST_MAX]])
    return out


def _sysid(opts: RunOptions) -> int:
    """A swarm vehicle's sysid (``vehicle_options`` always sets it)."""
    assert opts.sysid is not None
    return opts.sysid


def _close(members: list[_Member], shared) -> None:
    """Close every vehicle's links and log, and the shared port (if any)."""
    for m in members:
        m.bridge.close()
        if m.logger is not None:
            m.logger.close()
    if shared is not None:
        shared.close()


def _attach(sim, bridge) -> None:
    sim.observers.append(lambda _s: bridge.pump())


class _SwarmLoop:
    """What ``run_paced`` steps for ``vfc swarm``: one swarm tick, then the reboots it asked for, the ADSB pass
    once a simulated second, and a look at every socket (``SwarmPoll``) at most once per RECEIVE_PERIOD of
    wall time while stepping (a datagram waits at most that long, as a lone bridge's)."""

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
        if any(m.bridge.reboot_requested for m in self.members):
            self._reboots()
        if self.adsb and swarm.tick % self._adsb_ticks == 0:
            for m, traffic in zip(self.members, traffic_of(swarm)):
                send_traffic(m.bridge, traffic)
        now = time.monotonic()
        if now - self._last_poll >= RECEIVE_PERIOD:
            self._last_poll = now
            self.poll.wait(0.0)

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
    from mavlink_bridge.bridge import MavlinkBridge
    from mavlink_bridge.dialect import dialect_named
    from mavlink_bridge.links import LinkSpec, parse_link_url
    from mavlink_bridge.router import SharedPort
    from vfc.app.recording import served_logs, start_log

    dialect = dialect_named(opts.base.flavour)
    if ports_of is None:
        ports_of = px4_instance_ports if dialect.name == "px4" else instance_ports
    swarm, per_vehicle = build_swarm(opts)
    members: list[_Member] = []
    shared = None if opts.shared_port is None else SharedPort(LinkSpec("udpin", "127.0.0.1", opts.shared_port))
    try:
        for sim, vopts in zip(swarm.sims, per_vehicle):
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
        _close(members, shared)
        raise

    def on_collision(c: Collision) -> None:
        print(f"\nvfc: collision at t = {c.time:.2f} s: sysid {c.sysid_a} and {c.sysid_b}, {c.distance:.2f} m "
              f"apart at ({c.position[0]:.1f}, {c.position[1]:.1f}, {c.position[2]:.1f}) m ENU: both crashed",
              file=out, flush=True)
    swarm.listeners.append(on_collision)

    speed = "max" if not math.isfinite(opts.base.speedup) else f"{opts.base.speedup:g}"
    print(f"vfc: swarm of {len(members)} vehicles, one clock, speedup {speed}, flavour {dialect.name}, "
          f"collisions {'on' if opts.collisions else 'off'}"
          + (", signing on (every vehicle)" if opts.base.signing_key is not None else ""), file=out)
    if shared is not None:
        print(f"vfc: shared port {shared.spec.url}: every vehicle, routed by target sysid", file=out)
    for m in members:
        home = m.opts.home or DEFAULT_HOME
        urls = ", ".join(link.spec.url for link in m.bridge.links)
        print(f"vfc: sysid {m.opts.sysid} (instance {m.opts.instance}) {m.opts.airframe}, home {home[0]:.7f},"
              f"{home[1]:.7f},{home[2]:.1f} heading {home[3]:g}, seed {m.opts.seed}: {urls}"
              + (f"; log {m.logger.path}" if m.logger is not None else ""), file=out)
    out.flush()

    stop = {"now": False}

    def on_signal(signum, frame) -> None:
        stop["now"] = True

    previous = signal.signal(signal.SIGTERM, on_signal)
    loop = _SwarmLoop(swarm, members, out, opts.adsb, SwarmPoll([m.bridge for m in members], shared))
    pacer = Pacer(opts.base.speedup)
    end = opts.base.duration
    wall0 = time.monotonic()
    try:
        run_paced(loop, pacer, lambda: stop["now"] or (end is not None and swarm.time >= end), loop.poll.wait,
                  wake_period=lambda: SWARM_WAKE_PERIOD)
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        loop.poll.close()
        _close(members, shared)
    wall = time.monotonic() - wall0
    print(f"vfc: swarm stopped at t = {swarm.time:.1f} s ({swarm.time / max(wall, 1e-9):.1f}x real time), "
          f"{len(swarm.collisions)} collision(s)", file=out, flush=True)
    for m in members:
        if m.logger is not None:
            state = f" (incomplete: {m.logger.error})" if m.logger.error else ""
            print(f"vfc: sysid {m.opts.sysid} log {m.logger.path}{state}", file=out, flush=True)
    return 0
