"""The axes of a sweep and the runs they make.

A value spec (``--seed``, each component of ``--wind``, ``--param NAME=VALUES``) is a comma list of items;
an item is a number ``v``, a range ``lo:hi[:step]`` (step 1 by default; ``hi`` included when it falls on
the grid), or a uniform draw ``lo~hi#N`` (N values drawn uniformly from [lo, hi] with the plan's seed).
``--wind SPD,DIR[,GUST]`` takes one item per component (so the comma keeps its meaning there) and may be
given more than once: the wind axis is the union of each option's product. Wind directions are angles:
360 is 0, and a direction repeated that way counts once. ``--fault`` values are ``none`` or faults
(``gps@T``, ``baro@T``, ``motorN@T[:THRUST]``; T may be a range), several in one run joined with ``+``.

``Axes.plan()``: without ``runs``, the Cartesian product of every axis; with ``runs = N``, N runs each
drawn independently (a uniform choice among an axis's values, a fresh uniform draw for ``lo~hi``), from
``sample_seed``. Both are deterministic, so every run has a stable key (a hash of its values).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass, field

import numpy as np

from vfc.sitl.faults import FaultSpecError, parse_fault

AXIS_COLUMNS = ("seed", "airframe", "wind_speed", "wind_dir", "wind_gust", "fault")


class AxisError(ValueError):
    """A value spec that does not parse; the message names the flag and the text."""


@dataclass(frozen=True)
class Uniform:
    """A uniform distribution on [lo, hi]; ``count`` draws of it in a product, one per run when sampling."""

    lo: float
    hi: float
    count: int | None = None


Item = float | Uniform


def _number(flag: str, text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise AxisError(f"{flag}: {text!r} is not a number") from None
    if not math.isfinite(v):
        raise AxisError(f"{flag}: {text!r} is not finite")
    return v


def parse_item(flag: str, text: str) -> list[Item]:
    """One item of a value spec: ``v``, ``lo:hi[:step]`` or ``lo~hi[#N]``."""
    text = text.strip()
    if "~" in text:
        span, _, count = text.partition("#")
        lo_text, _, hi_text = span.partition("~")
        lo, hi = _number(flag, lo_text), _number(flag, hi_text)
        if hi < lo:
            raise AxisError(f"{flag}: {text!r}: upper bound below lower bound")
        n = None
        if count:
            if not count.isdigit() or int(count) < 1:
                raise AxisError(f"{flag}: {text!r}: the count after # must be a positive integer")
            n = int(count)
        return [Uniform(lo, hi, n)]
    if ":" in text:
        parts = text.split(":")
        if len(parts) not in (2, 3):
            raise AxisError(f"{flag}: {text!r} is not lo:hi or lo:hi:step")
        lo, hi = _number(flag, parts[0]), _number(flag, parts[1])
        step = _number(flag, parts[2]) if len(parts) == 3 else 1.0
        if step <= 0:
            raise AxisError(f"{flag}: {text!r}: step must be > 0")
        if hi < lo:
            raise AxisError(f"{flag}: {text!r}: upper bound below lower bound")
        n = math.floor((hi - lo) / step + 1e-9) + 1
        if n > 100_000:
            raise AxisError(f"{flag}: {text!r} makes {n} values (at most 100000)")
        return [round(lo + k * step, 12) for k in range(n)]
    return [_number(flag, text)]


def parse_values(flag: str, text: str) -> list[Item]:
    """A comma list of items (module doc)."""
    if not text.strip():
        raise AxisError(f"{flag}: no values")
    return [item for part in text.split(",") for item in parse_item(flag, part)]


@dataclass
class WindSpec:
    """One ``--wind SPD,DIR[,GUST]``: an item list per component."""

    speed: list[Item]
    direction: list[Item]
    gust: list[Item]


def parse_wind(text: str) -> WindSpec:
    """``SPD,DIR[,GUST]``, each component one item (``v``, ``lo:hi[:step]``, ``lo~hi[#N]``), m/s and deg."""
    parts = text.split(",")
    if len(parts) not in (2, 3):
        raise AxisError(f"--wind: expected SPD,DIR[,GUST] (each a value, lo:hi:step or lo~hi#N), got {text!r}")
    items = [parse_item("--wind", p) for p in parts] + ([[0.0]] if len(parts) == 2 else [])
    for name, values in (("speed", items[0]), ("gust", items[2])):
        for v in values:
            if (v.lo if isinstance(v, Uniform) else v) < 0:
                raise AxisError(f"--wind: {name} must be >= 0, got {text!r}")
    return WindSpec(*items)


def parse_faults(text: str) -> list[str]:
    """``none`` or faults (``gps@T``, T may be ``lo:hi:step``), comma separated, ``+`` joining faults of one
    run; each value normalised (``gps@30.0`` -> ``gps@30``), ``""`` for none."""
    values: list[str] = []
    for part in text.split(","):
        part = part.strip()
        if part == "none":
            values.append("")
            continue
        options = [_fault_values(one) for one in part.split("+")]
        values += ["+".join(combo) for combo in itertools.product(*options)]
    return values


def _fault_values(text: str) -> list[str]:
    """``KIND@T[:THRUST]`` or ``KIND@LO:HI:STEP[:THRUST]`` -> the normalised faults, one per time."""
    head, at, rest = text.strip().partition("@")
    bits = rest.split(":")
    times, thrust = (bits[:3], bits[3:]) if len(bits) >= 3 else (bits[:1], bits[1:])
    try:
        if not at or len(thrust) > 1:
            return [str(parse_fault(text))]   # its error names what is wrong
        whens = parse_item("--fault", ":".join(times))
        if any(isinstance(t, Uniform) for t in whens):
            raise AxisError(f"--fault: {text!r}: a fault time is a value or lo:hi:step, not a draw")
        tail = f":{thrust[0]}" if thrust else ""
        return [str(parse_fault(f"{head}@{t!r}{tail}")) for t in whens]
    except FaultSpecError as err:
        raise AxisError(str(err)) from None


@dataclass
class Axes:
    """Every axis of a sweep (lists of items) and how to make runs of them (module doc)."""

    seeds: list[Item] = field(default_factory=lambda: [0.0])
    winds: list[WindSpec] = field(default_factory=list)
    airframes: list[str] = field(default_factory=lambda: ["luukkonen2011"])
    faults: list[str] = field(default_factory=lambda: [""])
    params: dict[str, list[Item]] = field(default_factory=dict)
    runs: int | None = None
    sample_seed: int = 0

    def columns(self) -> list[str]:
        """The axis columns of this sweep's rows: the fixed ones, then ``param.NAME`` per parameter."""
        return [*AXIS_COLUMNS, *(f"param.{name}" for name in self.params)]

    def plan(self) -> list[Run]:
        """Every run of the sweep, in a deterministic order, each with its stable key."""
        rng = np.random.default_rng(self.sample_seed)
        if self.runs is None:
            return self._product(rng)
        return self._sample(rng)

    # --- Cartesian product ------------------------------------------------------------------------------
    def _expand(self, items: list[Item], rng, flag: str) -> list[float]:
        out: list[float] = []
        for item in items:
            if isinstance(item, Uniform):
                if item.count is None:
                    raise AxisError(f"{flag}: {item.lo:g}~{item.hi:g} needs a count (#N) in a product sweep, "
                                    "or --runs N to sample")
                out += [float(v) for v in rng.uniform(item.lo, item.hi, item.count)]
            else:
                out.append(item)
        return out

    def _wind_values(self, rng) -> list[tuple[float | None, float | None, float | None]]:
        if not self.winds:
            return [(None, None, None)]
        seen: dict[tuple, None] = {}
        for w in self.winds:
            speeds = self._expand(w.speed, rng, "--wind")
            dirs = [d % 360.0 for d in self._expand(w.direction, rng, "--wind")]
            gusts = self._expand(w.gust, rng, "--wind")
            for combo in itertools.product(speeds, dirs, gusts):
                seen.setdefault(combo, None)
        return list(seen)

    def _product(self, rng) -> list[Run]:
        seeds = [_seed(s) for s in self._expand(self.seeds, rng, "--seed")]
        winds = self._wind_values(rng)
        params = {name: self._expand(items, rng, f"--param {name}") for name, items in self.params.items()}
        runs: dict[str, Run] = {}
        for airframe, fault, wind, seed in itertools.product(self.airframes, self.faults, winds, seeds):
            for values in itertools.product(*params.values()):   # the same order as one product of all
                run = Run.make(seed, airframe, wind, fault, dict(zip(params, values)))
                runs.setdefault(run.key, run)
        return list(runs.values())

    # --- sampling ----------------------------------------------------------------------------------------
    def _draw(self, items: list[Item], rng, flag: str) -> float:
        item = items[int(rng.integers(len(items)))]
        if isinstance(item, Uniform):
            if item.count is not None:
                raise AxisError(f"{flag}: {item.lo:g}~{item.hi:g}#{item.count}: no count (#N) with --runs")
            return float(rng.uniform(item.lo, item.hi))
        return item

    def _sample(self, rng) -> list[Run]:
        if self.runs is None or self.runs < 1:
            raise AxisError(f"--runs: {self.runs} must be >= 1")
        runs: dict[str, Run] = {}
        for _ in range(self.runs):
            seed = _seed(self._draw(self.seeds, rng, "--seed"))
            airframe = self.airframes[int(rng.integers(len(self.airframes)))]
            fault = self.faults[int(rng.integers(len(self.faults)))]
            wind: tuple[float | None, float | None, float | None] = (None, None, None)
            if self.winds:
                w = self.winds[int(rng.integers(len(self.winds)))]
                wind = (self._draw(w.speed, rng, "--wind"), self._draw(w.direction, rng, "--wind") % 360.0,
                        self._draw(w.gust, rng, "--wind"))
            values = {name: self._draw(items, rng, f"--param {name}") for name, items in self.params.items()}
            run = Run.make(seed, airframe, wind, fault, values)
            runs.setdefault(run.key, run)   # two identical draws are one run
        return list(runs.values())


def _seed(value: float) -> int:
    if value != int(value) or not 0 <= value <= 2**31 - 1:
        raise AxisError(f"--seed: {value:g} is not an integer in [0, 2^31-1]")
    return int(value)


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its axis values (column -> value) and its stable key."""

    key: str
    values: dict

    @classmethod
    def make(cls, seed: int, airframe: str, wind, fault: str, params: dict[str, float]) -> Run:
        values = {"seed": seed, "airframe": airframe, "wind_speed": wind[0], "wind_dir": wind[1],
                  "wind_gust": wind[2], "fault": fault, **{f"param.{k}": float(v) for k, v in params.items()}}
        return cls(run_key(values), values)


def run_key(values: dict) -> str:
    """The stable key of a run: a hash of its axis values (floats by their exact repr)."""
    text = json.dumps({k: (repr(v) if isinstance(v, float) else v) for k, v in sorted(values.items())})
    return hashlib.sha256(text.encode()).hexdigest()[:16]


_NAME = re.compile(r"^[A-Z][A-Z0-9_]*$")


def parse_param_axis(text: str) -> tuple[str, list[Item]]:
    """``NAME=VALUES`` (``SIM_ENGINE_MUL=0.6:1:0.1``)."""
    name, sep, values = text.partition("=")
    name = name.strip()
    if not sep or not _NAME.match(name):
        raise AxisError(f"--param: expected NAME=VALUES with an upper-case parameter name, got {text!r}")
    return name, parse_values(f"--param {name}", values)
