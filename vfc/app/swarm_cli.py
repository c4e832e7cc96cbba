"""The ``vfc swarm`` command line: its options, their checks, and the dispatch to ``run_swarm`` or, with
``--resim``, to ``vfc.app.swarm_resim``."""

from __future__ import annotations

import argparse

from vfc.app.swarm import BARRIER_TICKS, DEFAULT_OFFSET_LINE, SwarmOptions, run_swarm
from vfc.sitl.placement import PlacementError, parse_offset_line

OVERRIDE_KEYS = ("airframe", "params", "seed")


def _offset_line(text: str) -> tuple[float, float]:
    try:
        return parse_offset_line(text)
    except PlacementError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def parse_vehicle_override(text: str) -> tuple[int, dict[str, str]]:
    """``--vehicle INSTANCE:KEY=VALUE[,KEY=VALUE]`` with KEY airframe, params or seed."""
    from sim import airframes

    head, sep, rest = text.partition(":")
    try:
        instance = int(head)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--vehicle {text!r}: instance {head!r} is not an integer") from None
    if not sep or not rest.strip():
        raise argparse.ArgumentTypeError(f"--vehicle {text!r}: expected INSTANCE:KEY=VALUE[,KEY=VALUE]")
    values: dict[str, str] = {}
    for item in rest.split(","):
        key, eq, value = (part.strip() for part in item.partition("="))
        if not eq or key not in OVERRIDE_KEYS:
            raise argparse.ArgumentTypeError(f"--vehicle {text!r}: {item!r} is not KEY=VALUE with KEY one of "
                                             f"{', '.join(OVERRIDE_KEYS)}")
        if key == "airframe" and value not in airframes.names():
            raise argparse.ArgumentTypeError(f"--vehicle {text!r}: unknown airframe {value!r}; valid: "
                                             f"{', '.join(airframes.names())}")
        if key == "seed" and not (value.isdigit() and int(value) < 2**31):
            raise argparse.ArgumentTypeError(f"--vehicle {text!r}: seed {value!r} is not an integer 0..2^31-1")
        values[key] = value
    return instance, values


def add_swarm_command(sub, add_sim_options, add_vehicle_options, options_of, int_range,
                      normalize_argv=list) -> None:
    """Add ``vfc swarm`` to the subcommands ``sub`` with the command line's own helpers (``vfc.app.cli``, which
    imports this module): ``add_sim_options(parser, default_speedup)`` and ``add_vehicle_options(parser,
    links_help)`` add the options shared with ``vfc run`` (the simulation's; each vehicle's links, flavour,
    signing key), ``options_of(args)`` turns them into ``RunOptions``, ``int_range(flag, lo, hi)`` parses an integer,
    ``normalize_argv(argv)`` prepares arguments as the command line does before parsing (for ``--resim``,
    which parses the logged command line again)."""
    p = sub.add_parser("swarm", help="run N vehicles in one process on one clock, each on MAVLink",
                       description="N vehicles in one process on one clock, each a complete MAVLink vehicle on "
                                   "ArduPilot's per-instance ports (README: Swarms)")
    add_sim_options(p, 1.0)
    add_vehicle_options(p, "for every vehicle, its port + 10 k for the swarm's vehicle k (repeatable; replaces "
                           "the default links; tcpin:127.0.0.1:5760 = ArduPilot SITL's SERIAL0 of each "
                           "instance from 0); one signing key for all")
    p.add_argument("--count", type=int_range("--count", 1, 255), default=1, help="number of vehicles")
    p.add_argument("--instance", "-I", type=int_range("--instance", 0, 254), default=0,
                   help="first vehicle's instance (sysid instance + 1; by default sends to ports 14550 + 10 "
                        "instance and 14551 + 10 instance, px4: to 14550 and 14540 + instance as PX4 SITL); the "
                        "others follow")
    place = p.add_mutually_exclusive_group()
    place.add_argument("--auto-offset-line", dest="offset_line", type=_offset_line, default=DEFAULT_OFFSET_LINE,
                       metavar="BEARING,DIST", help="vehicles on a line along compass BEARING, DIST metres apart "
                                                    "(default 90,5)")
    place.add_argument("--swarm", dest="swarm_file", default=None, metavar="FILE",
                       help="per-instance INSTANCE=EAST,NORTH,UP,HEADING lines (ArduPilot's swarminit.txt)")
    p.add_argument("--auto-sysid", action="store_true",
                   help="sysid = instance + 1 (ArduPilot's flag; always so here)")
    p.add_argument("--vehicle", dest="overrides", type=parse_vehicle_override, action="append", default=[],
                   metavar="INSTANCE:KEY=VALUE[,KEY=VALUE]",
                   help="what differs for one vehicle: airframe, params (file), seed (repeatable)")
    p.add_argument("--no-collisions", action="store_true", help="vehicles pass through each other")
    p.add_argument("--shared-port", type=int_range("--shared-port", 1, 65535), default=None, metavar="PORT",
                   help="also listen on udpin:127.0.0.1:PORT for every vehicle, routed by target sysid (one "
                        "link for MAVProxy's multi-vehicle mode or QGroundControl)")
    p.add_argument("--adsb", action="store_true",
                   help="each vehicle reports the others within 2 km (the 25 nearest) as ADSB_VEHICLE once a "
                        "simulated second, as ArduPilot's AP_ADSB does with ADSB_TYPE set")

    p.add_argument("--workers", type=int_range("--workers", 1, 64), default=1, metavar="K",
                   help="shard the swarm across K worker processes (contiguous slices of the vehicles, one clock, "
                        "a lockstep barrier every --barrier-ticks controller ticks where collisions are checked; "
                        "not with --shared-port; README: Swarms)")
    p.add_argument("--barrier-ticks", type=int_range("--barrier-ticks", 1, 400), default=BARRIER_TICKS, metavar="T",
                   help=f"with --workers: controller ticks between the workers' barriers and collision checks "
                        f"(default {BARRIER_TICKS}: 20 ms at 400 Hz; 1 = every tick, as one process, at a "
                        "barrier's cost each tick)")
    p.add_argument("--resim", nargs="+", default=None, metavar="LOG",
                   help="re-simulate a vfc swarm run from its logs (one per vehicle) and compare every vehicle's "
                        "logged state bit for bit: exit 0 on a match, 1 at the first divergence")

    def swarm_options(args: argparse.Namespace) -> SwarmOptions:
        overrides: dict[int, dict[str, str]] = {}
        for instance, values in args.overrides:
            overrides.setdefault(instance, {}).update(values)
        return SwarmOptions(base=options_of(args), count=args.count, offset_line=args.offset_line,
                            swarm_file=args.swarm_file, overrides=overrides, collisions=not args.no_collisions,
                            adsb=args.adsb, shared_port=args.shared_port, workers=args.workers,
                            barrier_ticks=args.barrier_ticks)

    def run(args: argparse.Namespace) -> int:
        if args.resim:
            from vfc.app.swarm_resim import resimulate_swarm

            return resimulate_swarm(args.resim, lambda argv: swarm_options(p.parse_args(normalize_argv(argv))))
        opts = swarm_options(args)
        if opts.workers > 1:
            from vfc.app.swarm_shards import run_sharded

            return run_sharded(opts)
        return run_swarm(opts)
    p.set_defaults(func=run)
