"""``vfc swarm --resim LOG...``: re-simulate a ``vfc swarm`` run from its per-vehicle logs, exactly.

The swarm's options come from the logged command line (metadata ``run.command_line``, the same in every
vehicle's log of one run); each vehicle is rebuilt from its own log as ``vfc replay --resim`` rebuilds one
(``vfc.app.resim``: options, start parameters, home and heading checked), the swarm around them as
``build_swarm`` made it (origin, the one wind and its seed, collisions). Then, in lockstep on the swarm's
clock, each vehicle's logged incoming MAVLink and link decisions are fed into its socketless bridge at their
ticks (``resim.Feeder``), and every vehicle's ``/vehicle/state`` is compared byte for byte at every logged
tick (``resim.StateCheck``). What couples the vehicles (the shared gusts, collisions) is re-simulated, not
replayed: a divergence in it shows as a divergence of a vehicle's state.

Every vehicle of the run must be given (one log each, the first log of the run: a vehicle that rebooted
wrote a second log, and the re-simulation stops at the reboot).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import TextIO

import logs
from logs.reader import FlightLog
from sim.geodesy import Home
from vfc.app import resim
from vfc.app.swarm import SwarmOptions, base_location, collision_period_of, vehicle_options, wind_of
from vfc.sitl.swarm import Swarm


def _swarm_argv(flight: FlightLog) -> list[str]:
    argv = flight.run.get("command_line")
    if not isinstance(argv, list) or "swarm" not in argv:
        raise resim.ResimError(f"cannot re-simulate {flight.path} as a swarm: it was not written by vfc swarm "
                               f"(command line {argv!r}); use vfc replay --resim")
    return argv[argv.index("swarm") + 1:]


def resimulate_swarm(paths: list[str], parse: Callable[[list[str]], SwarmOptions], out: TextIO | None = None) -> int:
    """Re-simulate the swarm run of ``paths``; 0 when every vehicle matches its log, 1 at the first divergence
    (``ResimError`` for logs that are not one whole swarm run). ``parse(argv)`` turns the logged ``vfc swarm``
    arguments into ``SwarmOptions``; ``out`` defaults to the sys.stdout of the call (not of the import)."""
    out = out or sys.stdout
    flights = [logs.read(p) for p in paths]
    argvs = {tuple(_swarm_argv(f)) for f in flights}
    if len(argvs) != 1:
        raise resim.ResimError("the logs are of different vfc swarm runs (their command lines differ)")
    opts = parse(list(next(iter(argvs))))
    by_sysid: dict[int, FlightLog] = {}
    for f in flights:
        sysid = int(f.run.get("sysid") or 0)
        if sysid in by_sysid:
            raise resim.ResimError(f"{f.path} and {by_sysid[sysid].path} are both of sysid {sysid}: give one log "
                                   "per vehicle (the first of the run)")
        by_sysid[sysid] = f
    wanted = [int(o.sysid or 0) for o in vehicle_options(opts)]
    if sorted(by_sysid) != wanted:
        missing = sorted(set(wanted) - set(by_sysid))
        raise resim.ResimError(f"the run had sysids {wanted}; missing the logs of {missing}" if missing else
                               f"logs of sysids {sorted(set(by_sysid) - set(wanted))} are not of this run")
    order = [by_sysid[s] for s in wanted]
    sims, checks, feeders = [], [], []
    for flight in order:
        run_opts = resim.run_options(flight)
        sim = resim.rebuild(flight, run_opts)
        sims.append(sim)
        checks.append(resim.StateCheck(flight, sim, stop_when_done=False))
        feeders.append(resim.Feeder(flight, sim, run_opts))
    base = base_location(opts)
    swarm = Swarm(sims, origin=Home(*base[:3]), wind=wind_of(opts.base), wind_seed=opts.base.seed,
                  collisions=opts.collisions, collision_period=collision_period_of(opts))
    notes: list[str] = []
    try:
        while not all(c.done and f.done for c, f in zip(checks, feeders)):
            for feeder in feeders:
                feeder.feed()
            rebooted = [(s, n) for s, f in zip(wanted, feeders) if (n := f.reboot_note()) is not None]
            if rebooted:
                notes += [f"sysid {s}: {n}" for s, n in rebooted]
                break
            swarm.step()
    except resim._StopResim:
        pass
    for note in notes:
        print(f"vfc: note: {note}", file=out)
    for sysid, flight, check in zip(wanted, order, checks):
        if check.divergence is not None:
            d = check.divergence
            print(f"vfc: DIVERGED: sysid {sysid} ({flight.path}) at t = {d.t:.6f} s: {resim.STATE.topic} field "
                  f"{d.field}: logged {d.logged}, re-simulated {d.resimulated} ({check.index} of "
                  f"{len(check.ticks)} samples identical before it)", file=out, flush=True)
            return 1
    compared = sum(c.index for c in checks)
    logged = sum(len(c.ticks) for c in checks)
    print(f"vfc: re-simulation of the swarm of {len(sims)} matches its logs bit for bit: {compared} of {logged} "
          f"{resim.STATE.topic} samples, {sum(f.fed for f in feeders)} MAVLink frames fed in, "
          f"{len(swarm.collisions)} collision(s)", file=out, flush=True)
    return 0
