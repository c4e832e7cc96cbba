"""Where the vehicles of a swarm start: ArduPilot's ``sim_vehicle.py`` placements.

* ``--auto-offset-line BEARING,DIST``: the k-th vehicle (from 0) starts k * DIST metres from the base location along the
  compass BEARING (the first at the base), keeping the base heading.
* ``--swarm FILE`` (the format of ArduPilot's Tools/autotest/swarminit.txt): one line per instance,
  ``INSTANCE=EAST,NORTH,UP,HEADING`` (metres from the base location, absolute compass heading in degrees),
  ``#`` starts a comment. An instance the file does not name gets ArduPilot's fallback (``find_offsets``):
  90 m east and 20 * instance metres north, the base heading.

Each offset moves the vehicle's home (its boot location, the origin of its own ENU frame), as ArduPilot's
``find_spawns`` does; the up offset adds to the home altitude. Sources: ArduPilot Tools/autotest/
sim_vehicle.py (``find_offsets``, ``find_spawns``, the ``--auto-offset-line`` option) and swarminit.txt.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from sim.geodesy import Home, LocalTangentPlane

_COMMENT = re.compile(r"\s*#.*")


class PlacementError(ValueError):
    """A placement that cannot be used: the message names the flag or the file, line and field."""


@dataclass(frozen=True)
class Offset:
    """One vehicle's start relative to the base location: ENU metres and a compass heading (None = the base
    location's heading)."""

    east: float = 0.0
    north: float = 0.0
    up: float = 0.0
    heading_deg: float | None = None


def parse_offset_line(text: str) -> tuple[float, float]:
    """``BEARING,DIST`` (compass degrees, metres) of ``--auto-offset-line``."""
    parts = text.split(",")
    if len(parts) != 2:
        raise PlacementError(f"--auto-offset-line {text!r}: expected BEARING,DIST (degrees, metres)")
    try:
        bearing, dist = float(parts[0]), float(parts[1])
    except ValueError:
        raise PlacementError(f"--auto-offset-line {text!r}: BEARING and DIST must be numbers") from None
    if not (math.isfinite(bearing) and math.isfinite(dist)):
        raise PlacementError(f"--auto-offset-line {text!r}: BEARING and DIST must be finite")
    return bearing, dist


def offset_line(count: int, bearing_deg: float, spacing: float) -> list[Offset]:
    """``count`` vehicles on a line: the k-th (from 0) at k * ``spacing`` metres along the compass bearing."""
    b = math.radians(bearing_deg)
    return [Offset(k * spacing * math.sin(b), k * spacing * math.cos(b), 0.0, None) for k in range(count)]


def read_swarm_file(path: str | Path, count: int, first_instance: int = 0) -> list[Offset]:
    """The offsets of instances ``first_instance`` .. ``first_instance + count - 1`` from a swarminit.txt file
    (the module doc); errors name the file, line and field."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise PlacementError(f"--swarm {path}: cannot read it: {err.strerror or err}") from None
    found: dict[int, Offset] = {}
    for number, raw in enumerate(text.splitlines(), start=1):
        line = _COMMENT.sub("", raw).strip()
        if not line:
            continue
        where = f"--swarm {path} line {number}"
        if line.count("=") != 1:
            raise PlacementError(f"{where}: {raw.strip()!r} is not INSTANCE=EAST,NORTH,UP,HEADING")
        key, values = line.split("=")
        try:
            instance = int(key)
        except ValueError:
            raise PlacementError(f"{where}: instance {key.strip()!r} is not an integer") from None
        fields = values.split(",")
        if len(fields) != 4:
            raise PlacementError(f"{where}: {len(fields)} values after '=', expected EAST,NORTH,UP,HEADING")
        numbers = []
        for name, value in zip(("EAST", "NORTH", "UP", "HEADING"), fields):
            try:
                numbers.append(float(value))
            except ValueError:
                raise PlacementError(f"{where}: {name} {value.strip()!r} is not a number") from None
            if not math.isfinite(numbers[-1]):
                raise PlacementError(f"{where}: {name} {value.strip()!r} is not finite")
        if instance in found:
            raise PlacementError(f"{where}: instance {instance} given twice")
        found[instance] = Offset(*numbers)
    wanted = range(first_instance, first_instance + count)
    return [found.get(i, Offset(90.0, 20.0 * i, 0.0, None)) for i in wanted]


def spawn_homes(base: tuple[float, ...], offsets: list[Offset]) -> list[tuple[float, float, float, float]]:
    """Each vehicle's home (lat, lon, alt, compass heading) from the base location (lat, lon, alt[, heading])
    and its offset: east/north on the base's tangent plane, up added to the altitude."""
    lat, lon, alt = base[0], base[1], base[2]
    heading = base[3] if len(base) > 3 else 0.0
    plane = LocalTangentPlane(Home(lat, lon, alt))
    homes = []
    for off in offsets:
        h_lat, h_lon, _ = plane.geodetic_from_enu(off.east, off.north, 0.0)
        homes.append((h_lat, h_lon, alt + off.up, heading if off.heading_deg is None else off.heading_deg))
    return homes
