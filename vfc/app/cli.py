"""The ``vfc`` command line (composition root): argument parsing, validation and dispatch.

Every bad value names its flag and the value (``--home: latitude 123 outside [-90, 90]``) and exits with
status 2; a bad file names the file and line. See README.md for the commands.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import re
import sys

from mavlink_bridge.links import LinkError
from sim import airframes
from vfc.mission import MissionFileError
from vfc.params import ParamError, ParamFileError, format_value


def _finite(what: str, text: str) -> float:
    """``text`` as a finite number, else an argparse error starting with ``what`` (the flag and field)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} {text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{what} {text!r} is not finite")
    return v


def _numbers(flag: str, text: str, names: tuple[str, ...], required: int) -> tuple[float, ...]:
    parts = [p.strip() for p in text.split(",")]
    if not required <= len(parts) <= len(names):
        want = ",".join(names[:required]) + "".join(f"[,{n}]" for n in names[required:])
        raise argparse.ArgumentTypeError(f"{flag}: expected {want}, got {text!r}")
    return tuple(_finite(f"{flag}: {name}", part) for name, part in zip(names, parts))


def parse_home(text: str) -> tuple[float, ...]:
    """``LAT,LON,ALT[,HDG]``: degrees, metres AMSL, compass degrees."""
    v = _numbers("--home", text, ("LAT", "LON", "ALT", "HDG"), 3)
    if not -90 <= v[0] <= 90:
        raise argparse.ArgumentTypeError(f"--home: latitude {v[0]:g} outside [-90, 90]")
    if not -180 <= v[1] <= 180:
        raise argparse.ArgumentTypeError(f"--home: longitude {v[1]:g} outside [-180, 180]")
    if len(v) > 3 and not 0 <= v[3] <= 360:
        raise argparse.ArgumentTypeError(f"--home: heading {v[3]:g} outside [0, 360]")
    return v


def parse_wind(text: str) -> tuple[float, ...]:
    """``SPD,DIR[,GUST]``: m/s, compass degrees the wind comes from, m/s."""
    v = _numbers("--wind", text, ("SPD", "DIR", "GUST"), 2)
    if v[0] < 0 or (len(v) > 2 and v[2] < 0):
        raise argparse.ArgumentTypeError(f"--wind: speeds must be >= 0, got {text!r}")
    return v


def parse_speedup(text: str) -> float:
    """A positive number, or ``max``."""
    if text.strip().lower() == "max":
        return math.inf
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--speedup: {text!r} is not a number or 'max'") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"--speedup: {text!r} must be > 0 (or 'max')")
    return v


def _positive(flag: str):
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag}: {text!r} is not a number") from None
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"{flag}: {text!r} must be > 0")
        return v
    return parse


def _int_range(flag: str, lo: int, hi: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag}: {text!r} is not an integer") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{flag}: {v} outside [{lo}, {hi}]")
        return v
    return parse


def _airframe(text: str) -> str:
    if text not in airframes.names():
        raise argparse.ArgumentTypeError(f"--airframe: unknown airframe {text!r}; valid: "
                                         f"{', '.join(airframes.names())}")
    return text


def parse_param_value(text: str) -> tuple[str, float]:
    """``NAME=VALUE``: a parameter name and a number."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"--param: expected NAME=VALUE, got {text!r}")
    return name.strip(), _finite(f"--param: {name.strip()}: value", value)


def _fault(text: str) -> str:
    """``--fault``: checked here, kept as its text (RunOptions.faults; the log's metadata holds it as given)."""
    from vfc.sitl.faults import FaultSpecError, parse_fault

    try:
        return str(parse_fault(text))
    except FaultSpecError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _signing_key(text: str) -> bytes:
    """``--signing-key HEX64``: 32 bytes as 64 hex digits."""
    from mavlink_bridge.signing import SigningKeyError, parse_key

    try:
        return parse_key(text)
    except SigningKeyError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _signing_key_file(path: str) -> bytes:
    """``--signing-key-file PATH``: a file whose one line is the key as 64 hex digits."""
    from mavlink_bridge.signing import SigningKeyError, load_key_file

    try:
        return load_key_file(path)
    except SigningKeyError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _add_signing_options(p: argparse.ArgumentParser) -> None:
    keys = p.add_mutually_exclusive_group()
    keys.add_argument("--signing-key", dest="signing_key", type=_signing_key, default=None, metavar="HEX64",
                      help="MAVLink 2 signing key, 32 bytes as 64 hex digits: every frame sent is signed; "
                           "unsigned, wrongly signed and replayed frames are dropped (visible to other users "
                           "of this machine in the process list: prefer --signing-key-file)")
    keys.add_argument("--signing-key-file", dest="signing_key", type=_signing_key_file, default=None,
                      metavar="PATH", help="read the signing key (64 hex digits on one line) from PATH")


def _add_vehicle_options(p: argparse.ArgumentParser, links_help: str) -> None:
    """What every MAVLink vehicle of ``vfc run`` and ``vfc swarm`` takes: its links (``links_help`` says how
    they combine with the defaults), flavour, signing key and whether logs may be erased."""
    p.add_argument("--mavlink", action="append", default=[], metavar="URL",
                   help="udpout:HOST:PORT, udpin:HOST:PORT, tcpin:HOST:PORT (a TCP server, as ArduPilot "
                        "SITL's SERIAL0 on 5760) or tcp:HOST:PORT (connect out) " + links_help)
    p.add_argument("--flavour", choices=("ardupilot", "px4"), default="ardupilot",
                   help="MAVLink dialect: ardupilot (ArduCopter's modes, mission item 0 = home, C-cast "
                        "parameters) or px4 (PX4's modes, commands, OFFBOARD, missions from item 0, "
                        "parameter names and byte-wise values, PX4 SITL's ports); the same vehicle")
    _add_signing_options(p)
    p.add_argument("--allow-log-erase", action="store_true",
                   help="let ground stations delete logs of the log directory (LOG_ERASE, MAVLink FTP remove); "
                        "without it the logs are served read-only and nothing is ever deleted")


def _add_sim_options(p: argparse.ArgumentParser, default_speedup: float) -> None:
    p.add_argument("--airframe", type=_airframe, default="luukkonen2011", help="airframe preset")
    p.add_argument("--speedup", type=parse_speedup, default=default_speedup,
                   help="simulated seconds per wall second, or 'max'")
    p.add_argument("--duration", type=_positive("--duration"), default=None, help="simulated seconds to run")
    p.add_argument("--home", type=parse_home, default=None, help="LAT,LON,ALT[,HDG]")
    p.add_argument("--seed", type=_int_range("--seed", 0, 2**31 - 1), default=0, help="random seed")
    p.add_argument("--wind", type=parse_wind, default=None, help="SPD,DIR[,GUST] (m/s, deg from, m/s)")
    p.add_argument("--params", dest="params_file", default=None, help="parameter file (NAME VALUE lines)")
    p.add_argument("--param", dest="param_values", type=parse_param_value, action="append", default=[],
                   metavar="NAME=VALUE", help="set a parameter before start, after --params (repeatable)")
    p.add_argument("--fault", dest="faults", type=_fault, action="append", default=[],
                   metavar="gps@T|baro@T|motorN@T[:THRUST]",
                   help="a fault at simulated second T: GPS or barometer loss, motor N (0-3) keeps THRUST of "
                        "its thrust (default 0); a SIM_* parameter change made by the simulation (repeatable)")
    p.add_argument("--log-dir", default=None, help="where the MCAP log goes (default vfc-logs/)")
    p.add_argument("--no-log", action="store_true", help="do not write a log")


def _options(args: argparse.Namespace):
    from vfc.app.options import RunOptions

    return RunOptions(airframe=args.airframe, speedup=args.speedup, duration=args.duration, home=args.home,
                      seed=args.seed, wind=args.wind, params_file=args.params_file,
                      sysid=getattr(args, "sysid", None), instance=getattr(args, "instance", 0),
                      mavlink=list(getattr(args, "mavlink", [])), log_dir=args.log_dir, no_log=args.no_log,
                      signing_key=getattr(args, "signing_key", None),
                      flavour=getattr(args, "flavour", "ardupilot"),
                      allow_log_erase=getattr(args, "allow_log_erase", False),
                      extra_params=dict(args.param_values), faults=list(args.faults))


def _cmd_run(args: argparse.Namespace) -> int:
    from vfc.app.run import run_vehicle

    return run_vehicle(_options(args))


def reached_text(reached: list[int], total: int) -> str:
    """"N of M items reached", and how many MISSION_ITEM_REACHED reports that took when items were reached
    more than once (a DO_JUMP repeats its items, and each pass is reported, as ArduCopter does)."""
    text = f"{len(set(reached))} of {total} items reached"
    return text if len(reached) == len(set(reached)) else f"{text} ({len(reached)} reports: repeats by DO_JUMP)"


def _cmd_fly(args: argparse.Namespace) -> int:
    from vfc.app.fly import fly_mission

    tty = sys.stderr.isatty() and not args.json

    def progress(text: str) -> None:
        if tty:
            sys.stderr.write("\r" + text + "\033[K")
            sys.stderr.flush()

    summary = fly_mission(args.mission, _options(args), progress=progress)
    if tty:
        sys.stderr.write("\n")
    if args.json:
        print(json.dumps(summary.as_dict()))
    else:
        print(f"mission {args.mission}: {reached_text(summary.items_reached, summary.items_total)}, "
              f"flight {summary.flight_time_s:.1f} s, {summary.distance_m:.1f} m flown, "
              f"max tracking error {summary.max_tracking_error_m:.2f} m ({summary.max_tracking_error_of}), "
              f"landing error {'-' if summary.landing_error_m is None else f'{summary.landing_error_m:.2f} m'}, "
              f"{'CRASHED' if summary.crashed else 'no crash'}, "
              f"energy used {summary.energy_used_wh:.1f} Wh, {summary.energy_remaining_wh:.1f} Wh left, "
              f"{summary.sim_time_s / max(summary.wall_time_s, 1e-9):.0f}x real time")
        print(f"ended by {summary.ended_by}: {summary.ended_detail}")
    if not summary.completed:
        print(f"vfc: mission not completed ({summary.ended_by}): {summary.ended_detail}", file=sys.stderr)
    return 0 if summary.completed else 1


def _cmd_replay(args: argparse.Namespace) -> int:
    from mavlink_bridge.links import parse_link_url
    from vfc.app.resim import replay_command, resim_command

    if args.resim:
        given = [flag for flag, value in (("--speed", args.speed), ("--mavlink", args.mavlink),
                                          ("--start", args.start), ("--end", args.end))
                 if value is not None and value != []]
        if given:
            raise ValueError(f"--resim re-simulates the whole log; {', '.join(given)}: for re-streaming "
                             "only")
        return resim_command(args.log)
    links = [parse_link_url(url) for url in args.mavlink]
    for link in links:
        if link.kind not in ("udpout", "udpin"):
            raise LinkError(f"--mavlink {link.url}: vfc replay re-streams over UDP only (udpout or udpin)")
    return replay_command(args.log, args.speed or 1.0, links, args.start, args.end)


def _add_replay_command(sub) -> None:
    p = sub.add_parser(
        "replay", help="re-stream a logged flight to ground stations, or re-simulate it (--resim)",
        description="Re-stream the MAVLink a logged vehicle sent (heartbeats, telemetry, replies: the "
                    "recorded bytes) with its original timing, so QGroundControl, MAVProxy or pymavlink see "
                    "the flight again. It is a recording: it answers nothing. With --resim: rebuild the "
                    "vehicle from the log, feed it the logged incoming MAVLink at the logged ticks, compare "
                    "every logged /vehicle/state sample bit for bit; exit 0 when it matches, 1 at the first "
                    "divergence (printed), 2 when the log cannot be re-simulated (the reason is printed).")
    p.add_argument("log", help="MCAP flight log of vfc run or vfc fly")
    p.add_argument("--speed", type=_positive("--speed"), default=None,
                   help="replay speed: simulated seconds per wall second (default 1)")
    p.add_argument("--mavlink", action="append", default=[], metavar="URL",
                   help="udpout:HOST:PORT sends to a listening ground station, udpin:HOST:PORT to whoever "
                        "sends to it (repeatable; default udpout:127.0.0.1:14550)")
    p.add_argument("--start", type=float, default=None, metavar="S", help="from simulated second S")
    p.add_argument("--end", type=float, default=None, metavar="S", help="up to simulated second S")
    p.add_argument("--resim", action="store_true",
                   help="re-simulate the flight from the log and report the first divergence (exit 1) or an "
                        "exact match (exit 0)")
    p.set_defaults(func=_cmd_replay)


def _cmd_airframes(_args: argparse.Namespace) -> int:
    from vfc.sitl import BATTERIES, HOVER_ENDURANCE_MIN_S, hover_endurance

    for name in airframes.names():
        af = airframes.get(name)
        pack, e = BATTERIES[name], hover_endurance(name)
        print(f"{name:16s} mass {af.mass:.3f} kg, arm {af.arm_length:.3f} m, "
              f"hover {af.hover_rotor_speed():.1f} rad/s, T/W {af.thrust_to_weight():.2f}  ({af.source})")
        print(f"{'':16s} pack {pack.cells}S {pack.capacity_mah:.0f} mAh, {e.energy_wh:.1f} Wh: hover takes "
              f"{e.rotor_power_w:.0f} W at the rotors (sum k_M w^3, the paper's torque coefficient), "
              f"{e.pack_power_w:.0f} W ({e.current_a:.1f} A) from the pack at {pack.efficiency:.0%} motor and "
              f"ESC efficiency; hover endurance {e.seconds / 60:.1f} min to BATT_LOW_VOLT under load (the pack "
              f"is sized for at least {HOVER_ENDURANCE_MIN_S / 60:.0f} min; its mass is not added to the "
              "paper's)")
    return 0


def _cmd_params(args: argparse.Namespace) -> int:
    from mavlink_bridge.dialect import dialect_named
    from mavlink_bridge.params import param_type_name
    from vfc.app.options import named_params, registry_for

    int_widths = dialect_named(args.flavour).param_int_widths
    reg = named_params(registry_for(args.flavour, args.airframe)[0], args.flavour)
    for name in reg.names():
        spec = reg.spec(name)
        units = f" [{spec.units}]" if spec.units else ""
        role = "compat" if spec.compat else "acts"   # compatibility only, or what it changes (the description)
        ptype = param_type_name(spec, int_widths)
        print(f"{name:16s} {format_value(reg.get(name)):>12s}{units:10s} {ptype:6s} {role:6s} "
              f"{spec.description} (range {format_value(spec.min)} .. {format_value(spec.max)})")
    return 0


def _cmd_log(args: argparse.Namespace) -> int:
    """``vfc log info|export|plot|recover``: the work is in ``logs``; its errors are ``logs.LogError``."""
    import logs

    if args.log_command == "recover":
        from logs.recover import recover

        r = recover(args.log, args.output)
        torn = "" if r.source_complete else f"; {r.dropped_bytes} torn bytes at the end dropped"
        print(f"{r.output}: {r.messages} messages of {r.chunks} complete chunks, {r.metadata} metadata "
              f"records, {r.attachments} attachments{torn}")
        return 0
    flight = logs.read(args.log)
    if args.log_command == "info":
        from logs.info import format_info, summarize

        info = summarize(flight)
        print(json.dumps(info.as_dict()) if args.json else format_info(info))
    elif args.log_command == "export":
        from logs.export import export_csv, export_npz

        if args.format == "csv":
            paths = export_csv(flight, args.output)
            print(f"{args.output}: {len(paths)} files ({', '.join(p.name for p in paths)})")
        else:
            print(export_npz(flight, args.output))
    else:
        from logs.plot import plot_report

        print(plot_report(flight, args.output or flight.path.with_suffix(".png")))
    return 0


def _add_log_commands(sub) -> None:
    p = sub.add_parser("log", help="read a flight log: info, export, plot, recover")
    cmds = p.add_subparsers(dest="log_command", required=True)
    q = cmds.add_parser("info", help="duration, modes, mission progress, distance, crashes, message counts")
    q.add_argument("log", help="MCAP flight log")
    q.add_argument("--json", action="store_true", help="print one JSON object")
    q = cmds.add_parser("export", help="numeric channels, events, MAVLink and parameters as CSV or .npz")
    q.add_argument("log", help="MCAP flight log")
    q.add_argument("--format", choices=("csv", "npz"), default="csv", help="csv (a file per channel) or npz")
    q.add_argument("-o", "--output", required=True, metavar="DIR", help="output directory (or FILE.npz)")
    q = cmds.add_parser("plot", help="one PNG: track, altitude, attitude, rotors, modes")
    q.add_argument("log", help="MCAP flight log")
    q.add_argument("-o", "--output", default=None, metavar="PNG", help="output file (default: LOG with .png)")
    q = cmds.add_parser("recover", help="rewrite a log cut short by a crash as a complete, indexed MCAP file")
    q.add_argument("log", help="MCAP flight log")
    q.add_argument("-o", "--output", default=None, metavar="OUT", help="default: <name>.recovered.mcap")
    p.set_defaults(func=_cmd_log)


class _Parser(argparse.ArgumentParser):
    """argparse with bad input reported on one line: ``vfc run: error: --home: latitude 91 outside [-90, 90]
    (see vfc run --help)``, exit status 2 (argparse prints the whole usage first, and its "argument --home: "
    prefix repeats the flag our messages already start with)."""

    def error(self, message: str):
        found = re.match(r"argument (\S+?)(?:/\S+)?: (.*)", message, re.S)
        if found and found.group(2).startswith(found.group(1)):
            message = found.group(2)
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = _Parser(prog="vfc", description="virtual flight controller")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run", help="start a simulated vehicle on MAVLink")
    _add_sim_options(p, 1.0)
    _add_vehicle_options(p, "(repeatable; replaces the default links udpout:127.0.0.1:14550 and "
                            "udpout:127.0.0.1:14540)")
    p.add_argument("--instance", type=_int_range("--instance", 0, 200), default=0,
                   help="vehicle instance: sets sysid N+1 and shifts the default ports, by 10*N (ardupilot) "
                        "or, as PX4 SITL, the API port only, by N up to 14549 (px4)")
    p.add_argument("--sysid", type=_int_range("--sysid", 1, 255), default=None, help="MAVLink system id")
    p.set_defaults(func=_cmd_run)
    p = sub.add_parser("fly", help="fly a mission file headless: arm, fly, land")
    p.add_argument("mission", help="QGroundControl .plan or QGC WPL 110 file")
    _add_sim_options(p, math.inf)
    p.add_argument("--json", action="store_true", help="print one JSON object with the summary")
    p.set_defaults(func=_cmd_fly)
    _add_replay_command(sub)
    p = sub.add_parser("airframes", help="list the airframe presets")
    p.set_defaults(func=_cmd_airframes)
    p = sub.add_parser("params", help="list every parameter with its default")
    p.add_argument("--airframe", type=_airframe, default="luukkonen2011")
    p.add_argument("--flavour", choices=("ardupilot", "px4"), default="ardupilot",
                   help="list the parameters as this flavour serves them: ardupilot (ArduCopter's names) or "
                        "px4 (PX4's names, types and defaults; vfc's VFC_* and the simulator's SIM_* in both)")
    p.set_defaults(func=_cmd_params)
    _add_log_commands(sub)
    from vfc.sweep.cli import add_sweep_commands

    add_sweep_commands(sub)
    from vfc.app.swarm_cli import add_swarm_command

    add_swarm_command(sub, _add_sim_options, _add_vehicle_options, _options, _int_range, _join_list_values)
    return parser


# Options whose value is a comma list that may start with a minus sign (a southern latitude, a western
# longitude first): argparse takes "-35.36,149.16,584" for an option, not a value (it only recognises plain
# negative numbers), so ``--home -35.36,149.16,584`` would fail with "expected one argument".
_LIST_OPTIONS = ("--home", "--wind")


def _join_list_values(argv: list[str]) -> list[str]:
    """``--home -35.3,149.1,584`` -> ``--home=-35.3,149.1,584`` (see ``_LIST_OPTIONS``)."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        if argv[i] in _LIST_OPTIONS and i + 1 < len(argv) and argv[i + 1][:1] == "-" and "," in argv[i + 1]:
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
            continue
        out.append(argv[i])
        i += 1
    return out


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``vfc`` console script."""
    from vfc.sweep.cli import sweep_argv

    argv = sweep_argv(sys.argv[1:] if argv is None else list(argv))
    args = build_parser().parse_args(_join_list_values(argv))
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="vfc: %(levelname)s: %(message)s")
    try:
        return args.func(args)
    except (ParamFileError, MissionFileError, LinkError) as err:
        print(f"vfc: error: {err}", file=sys.stderr)
        return 2
    except OSError as err:   # a file that cannot be read or written: its name and why, not "[Errno 2] ..."
        where = f"{err.filename}: " if err.filename else ""
        print(f"vfc: error: {where}{err.strerror or err}", file=sys.stderr)
        return 2
    except (ParamError, ValueError, RuntimeError) as err:
        print(f"vfc: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
