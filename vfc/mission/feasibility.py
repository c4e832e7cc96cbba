"""PX4's mission feasibility check of the first waypoint's distance (MIS_DIST_1WP).

PX4 1.15 (src/modules/navigator/MissionFeasibility/FeasibilityChecker.cpp,
``checkHorizontalDistanceToFirstWaypoint``): the first item with a position must lie closer than MIS_DIST_1WP
to the vehicle's current position (home when there is none yet); 0 or less disables the check. A failed
check makes the mission infeasible: it is stored, but Mission mode cannot be entered.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from .items import MissionItem

EARTH_RADIUS = 6371000.0   # m: PX4's CONSTANTS_RADIUS_OF_EARTH (lib/geo)


def great_circle_m(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    """Distance [m] on PX4's spherical Earth (lib/geo ``get_distance_to_next_waypoint``, haversine); the
    tangent-plane distance of sim.geodesy is meant for short legs, not for another continent."""
    p1, p2 = math.radians(lat1), math.radians(lat2)
    dp, dl = p2 - p1, math.radians(lon2 - lon1)
    a = math.sin(dp / 2) ** 2 + math.sin(dl / 2) ** 2 * math.cos(p1) * math.cos(p2)
    return 2 * EARTH_RADIUS * math.atan2(math.sqrt(a), math.sqrt(1 - a))


def first_waypoint_distance(items: Sequence[MissionItem], lat: float, lon: float) -> float | None:
    """Horizontal distance [m] from (lat, lon) to the first item with a global position (None: no such item)."""
    for item in items:
        if item.has_position and item.is_global and not item.uses_current_position:
            return great_circle_m(lat, lon, item.x, item.y)
    return None


def first_waypoint_too_far(items: Sequence[MissionItem], lat: float, lon: float, max_distance: float) -> str | None:
    """PX4's complaint when the first waypoint is ``max_distance`` m or farther from (lat, lon), else None."""
    if max_distance <= 0:
        return None
    dist = first_waypoint_distance(items, lat, lon)
    if dist is None or dist < max_distance:
        return None
    return f"First waypoint too far away: {int(dist)}m, {int(max_distance)} max"
