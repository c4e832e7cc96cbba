"""The PX4 behaviours of issue 14 that live in ``vfc`` on their own: the first-waypoint feasibility check
(PX4 1.15 navigator/MissionFeasibility/FeasibilityChecker.cpp, checkHorizontalDistanceToFirstWaypoint;
distances as lib/geo's get_distance_to_next_waypoint) and the orbit request limits
(flight_mode_manager/tasks/Orbit/FlightTaskOrbit.cpp)."""

from __future__ import annotations

import math

import pytest

from vfc.mission.feasibility import EARTH_RADIUS, first_waypoint_distance, first_waypoint_too_far, great_circle_m
from vfc.mission.items import Cmd, Frame, MissionItem
from vfc.orbit import DEFAULT_SPEED, RADIUS_MIN, SPEED_MAX, OrbitRequest, OrbitYaw, clamp_request

HOME = (47.397742, 8.545594)


def _wp(lat: float, lon: float, command: int = Cmd.NAV_WAYPOINT) -> MissionItem:
    return MissionItem(command=command, frame=Frame.GLOBAL_RELATIVE_ALT, x=lat, y=lon, z=10.0)


def test_great_circle_is_the_spherical_distance():
    """One degree of latitude is R * pi / 180 (1 mm); a quarter of the equator R * pi / 2."""
    assert great_circle_m(0.0, 0.0, 1.0, 0.0) == pytest.approx(EARTH_RADIUS * math.pi / 180, abs=1e-3)
    assert great_circle_m(0.0, 0.0, 0.0, 90.0) == pytest.approx(EARTH_RADIUS * math.pi / 2, abs=1e-3)


def test_first_waypoint_check():
    """Refused at MIS_DIST_1WP or farther with PX4's text (whole metres), accepted below, never with the check
    off (0 or less) or without an item with a global position; the first such item counts, not the nearest."""
    near = _wp(HOME[0] + 0.001, HOME[1])                    # 111 m north
    far = _wp(-35.363261, 149.165230)                        # ArduPilot's CMAC
    d = great_circle_m(*HOME, -35.363261, 149.165230)
    assert first_waypoint_distance([far, near], *HOME) == pytest.approx(d)
    assert first_waypoint_too_far([near, far], *HOME, 900.0) is None
    assert first_waypoint_too_far([far, near], *HOME, 900.0) == f"First waypoint too far away: {int(d)}m, 900 max"
    assert first_waypoint_too_far([far], *HOME, 0.0) is None
    assert first_waypoint_too_far([near], *HOME, 111.0) is not None   # "farther than or equal" refuses
    assert first_waypoint_too_far([MissionItem(command=Cmd.DO_CHANGE_SPEED, param2=3.0)], *HOME, 900.0) is None


def test_orbit_request_limits():
    """|radius| kept in [RADIUS_MIN, max] with its sign (the direction); speed at most SPEED_MAX, its sign
    dropped, DEFAULT_SPEED when none (0) is given."""
    req = OrbitRequest((0.0, 0.0, 5.0), -0.2, 0.0, OrbitYaw.FRONT_TO_CENTER)
    got = clamp_request(req, 1000.0)
    assert got.radius == -RADIUS_MIN and got.speed == DEFAULT_SPEED
    got = clamp_request(OrbitRequest((0.0, 0.0, 5.0), 5000.0, -30.0, OrbitYaw.INITIAL_HEADING), 1000.0)
    assert got.radius == 1000.0 and got.speed == SPEED_MAX and got.yaw is OrbitYaw.INITIAL_HEADING
