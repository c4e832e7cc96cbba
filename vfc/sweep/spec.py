"""A sweep's axes from command-line texts and a sweep file (TOML, or YAML when PyYAML is installed).

A sweep file holds the same axes as the flags, each a text in the flags' grammar or a list::

    mission = "survey.plan"          # optional: the MISSION_FILE argument wins
    runs = 200                       # optional: sample 200 runs instead of the Cartesian product
    sample_seed = 1
    seed = "0:2"                     # or [0, 1, 2]
    wind = ["0:12:3,0:360:45"]       # one text per --wind
    airframe = ["luukkonen2011"]
    fault = "none,gps@30"
    [param]
    SIM_ENGINE_MUL = "0.6:1:0.1"     # or [0.6, 0.8, 1.0]

An axis given on the command line replaces the file's.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

from vfc.sweep.axes import Axes, AxisError, parse_faults, parse_param_axis, parse_values, parse_wind

FILE_KEYS = {"mission", "runs", "sample_seed", "seed", "wind", "airframe", "fault", "param"}


class SweepFileError(ValueError):
    """A sweep file that cannot be used; the message names the file and the key."""


@dataclass
class AxisTexts:
    """The axes as texts in the flags' grammar (None = not given)."""

    seed: str | None = None
    wind: list[str] = field(default_factory=list)
    airframe: list[str] = field(default_factory=list)
    fault: list[str] = field(default_factory=list)
    param: list[str] = field(default_factory=list)
    runs: int | None = None
    sample_seed: int | None = None


def _joined(value) -> str:
    return ",".join(str(v) for v in value) if isinstance(value, list) else str(value)


def _load(path: str) -> dict:
    text = Path(path).read_text(encoding="utf-8")
    if path.endswith((".yaml", ".yml")):
        try:
            import yaml
        except ImportError:
            raise SweepFileError(f"{path}: a YAML sweep file needs PyYAML (pip install pyyaml), or use TOML") \
                from None
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as err:
            raise SweepFileError(f"{path}: {err}") from None
    else:
        if sys.version_info < (3, 11):   # no tomllib
            raise SweepFileError(f"{path}: a TOML sweep file needs Python 3.11 (tomllib), or use YAML")
        else:
            import tomllib
            try:
                data = tomllib.loads(text)
            except tomllib.TOMLDecodeError as err:
                raise SweepFileError(f"{path}: {err}") from None
    if not isinstance(data, dict):
        raise SweepFileError(f"{path}: expected a table of axes at the top level")
    unknown = sorted(set(data) - FILE_KEYS)
    if unknown:
        raise SweepFileError(f"{path}: unknown key(s) {', '.join(unknown)}; valid: {', '.join(sorted(FILE_KEYS))}")
    return data


def file_texts(path: str) -> tuple[AxisTexts, str | None]:
    """The axes of a sweep file, and its mission (None when it names none)."""
    data = _load(path)
    t = AxisTexts()
    try:
        if "seed" in data:
            t.seed = _joined(data["seed"])
        if "wind" in data:
            t.wind = data["wind"] if isinstance(data["wind"], list) else [data["wind"]]
            t.wind = [str(w) for w in t.wind]
        if "airframe" in data:
            t.airframe = [_joined(data["airframe"])]
        if "fault" in data:
            t.fault = [_joined(data["fault"])]
        params = data.get("param", {})
        if not isinstance(params, dict):
            raise SweepFileError(f"{path}: param: expected a table NAME = VALUES")
        t.param = [f"{name}={_joined(values)}" for name, values in params.items()]
        for key in ("runs", "sample_seed"):
            if key in data:
                if not isinstance(data[key], int) or isinstance(data[key], bool):
                    raise SweepFileError(f"{path}: {key}: {data[key]!r} is not an integer")
                setattr(t, key, data[key])
    except AxisError as err:
        raise SweepFileError(f"{path}: {err}") from None
    mission = data.get("mission")
    if mission is not None:
        mission = os.path.normpath(Path(path).parent / mission)
    return t, mission


def merged(base: AxisTexts, over: AxisTexts) -> AxisTexts:
    """``over``'s axes where given, ``base``'s elsewhere."""
    return AxisTexts(*(getattr(over, f) if getattr(over, f) not in (None, []) else getattr(base, f)
                       for f in AxisTexts.__dataclass_fields__))


def build_axes(t: AxisTexts, airframe_names: list[str] | None = None, param_names: set[str] | None = None
               ) -> Axes:
    """Parse the texts into ``Axes`` (a bad one raises ``AxisError`` naming its flag and text)."""
    axes = Axes()
    if t.seed is not None:
        axes.seeds = parse_values("--seed", t.seed)
    axes.winds = [parse_wind(w) for w in t.wind]
    if t.airframe:
        names = [n.strip() for text in t.airframe for n in text.split(",") if n.strip()]
        bad = [n for n in names if n not in airframe_names] if airframe_names is not None else []
        if bad:
            valid = ", ".join(airframe_names or ())
            raise AxisError(f"--airframe: unknown airframe(s) {', '.join(bad)}; valid: {valid}")
        axes.airframes = list(dict.fromkeys(names))
    if t.fault:
        axes.faults = list(dict.fromkeys(v for text in t.fault for v in parse_faults(text)))
    for text in t.param:
        name, values = parse_param_axis(text)
        if param_names is not None and name not in param_names:
            raise AxisError(f"--param: unknown parameter {name} (vfc params lists them)")
        if name in axes.params:
            raise AxisError(f"--param: {name} given twice")
        axes.params[name] = values
    axes.runs = t.runs
    if t.sample_seed is not None:
        axes.sample_seed = t.sample_seed
    return axes
