"""The options of a run (``vfc run``, ``vfc fly``) and the Simulation they build."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace

from sim.environment import WindModel
from sim.geodesy import Home
from vfc.mission.geo import heading_from_compass_deg
from vfc.param_names import ParamNames
from vfc.params import ParamRegistry, apply_parm
from vfc.sitl import SimConfig, Simulation, parameter_specs
from vfc.sitl.faults import FaultSchedule, parse_fault
from vfc.types import Flavour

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
    faults: list[str] = field(default_factory=list)   # "gps@30", "motor2@40:0.6" (vfc.sitl.faults)


def registry_for(flavour: str, airframe: str) -> tuple[ParamRegistry, tuple[float, ...]]:
    """A vehicle's parameters on ``flavour`` (that flavour's own settings and defaults added,
    mavlink_bridge.dialect) and that flavour's SITL home."""
    specs = list(parameter_specs())
    default_home: tuple[float, ...] = DEFAULT_HOME
    if flavour != "ardupilot":
        from mavlink_bridge.dialect import dialect_named

        dialect = dialect_named(flavour)
        specs = [replace(spec, default=dialect.param_defaults[spec.name]) if spec.name in dialect.param_defaults
                 else spec for spec in specs] + list(dialect.extra_params)
        default_home = dialect.default_home
    return ParamRegistry(specs, airframe=airframe), default_home


def named_params(registry: ParamRegistry, flavour: str) -> ParamNames:
    """``registry`` under the names a user of ``flavour`` knows (PX4's on px4; the registry's own on
    ardupilot): what ``--params`` files and ``vfc params --flavour`` use."""
    if flavour == "ardupilot":
        return ParamNames(registry)
    from mavlink_bridge.dialect import dialect_named

    dialect = dialect_named(flavour)
    return ParamNames(registry, dialect.param_aliases, dialect.param_hidden)


def build_simulation(opts: RunOptions, home_override: tuple[float, float, float] | None = None) -> Simulation:
    """A Simulation configured from the options: the parameter file applied (all or nothing) under the
    flavour's names, then ``extra_params`` (a flavour's name, or the registry's own, as a log stores it)."""
    params, default_home = registry_for(opts.flavour, opts.airframe)
    home = opts.home or home_override or default_home
    lat, lon, alt = home[0], home[1], home[2]
    heading = home[3] if len(home) > 3 else 0.0
    wind = WindModel()
    if opts.wind:
        w = opts.wind
        wind = WindModel(speed=w[0], direction_deg=w[1], gust=w[2] if len(w) > 2 else 0.0)
    named = named_params(params, opts.flavour)
    if opts.params_file:
        apply_parm(named, opts.params_file)
    for name, value in opts.extra_params.items():
        (named if name in named else params).set(name, value)
    config = SimConfig(airframe=opts.airframe, home=Home(lat, lon, alt), seed=opts.seed, wind=wind,
                       start_yaw=heading_from_compass_deg(heading), flavour=Flavour(opts.flavour))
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


