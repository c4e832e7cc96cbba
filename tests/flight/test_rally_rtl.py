"""RTL to rally points, as ArduCopter's: the return goes to the nearest rally point instead of home unless
that point is farther than RALLY_LIMIT_KM, or RALLY_INCL_HOME counts home and home is nearer
(libraries/AP_Rally/AP_Rally.cpp ``find_nearest_rally_point``, ``calc_best_rally_or_home_location``); the
return altitude is at least the rally point's (ArduCopter/mode_rtl.cpp ``compute_return_target``), and the
vehicle lands there.

The choice itself (``vfc.mission.rally``) is tested in tests/unit/test_rally.py; here flights of luukkonen2011
on noisy sensors and the estimator, judged on the true position: out 40 m east at 10 m, RTL (RTL_ALT 15 m,
RTL_LOIT_TIME 1 s, LAND_ALT_LOW 3 m).
"""

from __future__ import annotations

import math

import pytest

from vfc.mission import RallyPoints
from vfc.modes import RtlPhase
from vfc.types import Mode, Result

PARAMS = {"RTL_ALT": 1500, "RTL_LOIT_TIME": 1000, "LAND_ALT_LOW": 300}
OUT = (40.0, 0.0, 10.0)          # where the RTL starts (ENU, m)
LAND_TOL = 1.5                   # m, true touchdown point from its target (estimator error; measured 0.3 m)


# --- flights ------------------------------------------------------------------------------------------------
def _rally_at(f, east: float, north: float, alt: float) -> tuple[float, float, float]:
    lat, lon, _ = f.fc.global_from_local((east, north, 0.0))
    return (lat, lon, alt)


def fly_rtl(kit, rally: list[tuple[float, float, float]], params: dict[str, float] | None = None) -> dict:
    """Take off, fly to ``OUT``, install the rally points given as (east, north, alt above home) [m], RTL
    and record the true track (every 0.1 s) until the disarm."""
    f = kit.Flight("luukkonen2011", params={**PARAMS, **(params or {})})
    f.takeoff(OUT[2])
    assert f.vehicle.goto(OUT).ok
    f.run_until(lambda: math.dist(f.fc.est.pos, OUT) < 0.5, 30.0, "out 40 m")
    f.run(1.0)
    assert f.vehicle.set_rally_points(RallyPoints(tuple(_rally_at(f, *p) for p in rally))).ok
    assert f.vehicle.return_to_launch().ok
    rtl = f.fc.handler.rtl
    track = []   # (true position, phase)
    while f.fc.armed and f.time < 300.0:
        f.run(0.1)
        track.append((f.truth, rtl.phase))
    return {"track": track, "truth": f.truth, "armed": f.fc.armed, "mode": f.fc.mode, "texts": f.texts(),
            "crashed": f.sim.quad.crashed, "describe": f.describe()}


@pytest.fixture(scope="module")
def to_rally(kit) -> dict:
    """Rally points 14.1 m (at 20 m) and 50 m (at 5 m) from the start, home 40 m: the first is the nearest."""
    return fly_rtl(kit, [(30.0, 10.0, 20.0), (40.0, -50.0, 5.0)])


def test_rtl_lands_at_the_nearest_rally_point(to_rally):
    """Touchdown (true position) within 1.5 m of the nearest rally point (30, 10); disarmed, in RTL; the
    vehicle never came within 25 m of home."""
    r = to_rally
    x, y, _ = r["truth"]
    assert math.hypot(x - 30.0, y - 10.0) < LAND_TOL, r["describe"]
    assert not r["armed"] and r["mode"] is Mode.RTL and not r["crashed"], r["describe"]
    assert r["texts"][-2:] == ["Landed", "Disarming motors (landed)"], r["texts"]
    closest_home = min(math.hypot(p[0], p[1]) for p, _ in r["track"])
    assert closest_home > 25.0, f"came within {closest_home:.1f} m of home"


def test_rtl_returns_at_the_rally_points_altitude(to_rally):
    """The rally point is at 20 m, above RTL_ALT (15 m): the vehicle climbs to it and flies the return leg
    within 0.5 m of 20 m (true altitude)."""
    alts = [p[2] for p, phase in to_rally["track"] if phase is RtlPhase.RETURN]
    assert alts and min(alts) > 19.5 and max(alts) < 20.5, f"return altitudes {min(alts):.2f}-{max(alts):.2f} m"


def test_rtl_beyond_rally_limit_goes_home(kit):
    """The only rally point is 31.6 m from the start and nearer than home (40 m), RALLY_INCL_HOME 0, and
    RALLY_LIMIT_KM 0.02 (20 m): the vehicle returns home and lands within 1.5 m of it."""
    r = fly_rtl(kit, [(70.0, 10.0, 10.0)], {"RALLY_LIMIT_KM": 0.02, "RALLY_INCL_HOME": 0})
    x, y, _ = r["truth"]
    assert math.hypot(x, y) < LAND_TOL, r["describe"]
    assert not r["armed"] and not r["crashed"], r["describe"]
    farthest = max(p[0] for p, _ in r["track"])
    assert farthest < OUT[0] + 3.0, f"went {farthest:.1f} m east, toward the rally point"


# --- the command --------------------------------------------------------------------------------------------
def test_set_rally_points_refuses_bad_points_and_keeps_the_previous(kit):
    """A point with a NaN, a latitude over 90 deg, or farther than 100 km from home is DENIED naming the point;
    the points installed before stay; an empty set clears them."""
    f = kit.Flight("luukkonen2011")
    good = RallyPoints((_rally_at(f, 30.0, 0.0, 10.0),))
    assert f.vehicle.set_rally_points(good).ok
    lat, lon, _ = good.points[0]
    for bad, why in [((lat, lon, math.nan), "rally point 1: invalid location"),
                     ((91.0, lon, 10.0), "rally point 1: invalid location"),
                     ((lat + 1.0, lon, 10.0), "rally point 1 ")]:
        r = f.vehicle.set_rally_points(RallyPoints((good.points[0], bad)))
        assert r.result is Result.DENIED and r.reason.startswith(why), r
        assert f.fc.rally == good
    assert f.vehicle.set_rally_points(RallyPoints()).ok and f.fc.rally.points == ()
