"""Where a return goes: the nearest rally point or home, as ArduCopter's RALLY_* parameters decide
(libraries/AP_Rally/AP_Rally.cpp, ``find_nearest_rally_point`` and ``calc_best_rally_or_home_location``).

The nearest rally point (horizontal distance from the vehicle) is used unless RALLY_LIMIT_KM is positive
and that point lies farther than the limit (a leftover point from another field), or RALLY_INCL_HOME
counts home as a safe place too and home is at least as near. Otherwise the return goes home.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

Point = tuple[float, float, float]


def nearest_rally_point(position: Point, home: Point, rally: Sequence[Point], limit_m: float,
                        include_home: bool) -> Point | None:
    """The rally point a return from ``position`` flies to, or None for home.

    Args:
        position: where the vehicle is (ENU, m).
        home: home (ENU, m).
        rally: the rally points (ENU, m; z is their altitude).
        limit_m: RALLY_LIMIT_KM in metres (0: no limit).
        include_home: RALLY_INCL_HOME.
    """
    if not rally:
        return None
    x, y, _ = position
    best = min(rally, key=lambda p: math.hypot(p[0] - x, p[1] - y))
    distance = math.hypot(best[0] - x, best[1] - y)
    if limit_m > 0 and distance > limit_m:
        return None
    if include_home and not distance < math.hypot(home[0] - x, home[1] - y):
        return None
    return best
