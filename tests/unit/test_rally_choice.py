"""Which rally point an RTL returns to, as ArduCopter's (libraries/AP_Rally/AP_Rally.cpp
``find_nearest_rally_point`` and ``calc_best_rally_or_home_location``): the nearest by horizontal distance,
unless it is farther than RALLY_LIMIT_KM (then home), or RALLY_INCL_HOME counts home and home is at least as
near (then home). Positions ENU [m]; the vehicle 40 m east of home at 10 m."""

from __future__ import annotations

from vfc.mission.rally import nearest_rally_point

HOME = (0.0, 0.0, 0.0)
OUT = (40.0, 0.0, 10.0)


def test_no_rally_point_is_home():
    assert nearest_rally_point(OUT, HOME, [], 300.0, True) is None


def test_the_nearest_rally_point_of_several():
    points = [(60.0, 0.0, 20.0), (30.0, 5.0, 12.0), (-10.0, 0.0, 5.0)]
    assert nearest_rally_point(OUT, HOME, points, 300.0, True) == (30.0, 5.0, 12.0)


def test_a_tie_takes_the_first_point():
    """Two points 10 m away: the first uploaded, as AP_Rally's strict ``dis < min_dis``."""
    points = [(40.0, 10.0, 5.0), (40.0, -10.0, 5.0)]
    assert nearest_rally_point(OUT, HOME, points, 300.0, True) == (40.0, 10.0, 5.0)


def test_beyond_rally_limit_is_home_even_when_nearer_than_home():
    """Nearest point 31.6 m away: with RALLY_LIMIT_KM 0.02 (20 m) home, with 0.3 km or 0 (no limit) the point,
    RALLY_INCL_HOME off so that only the limit decides."""
    point = [(70.0, 10.0, 10.0)]
    assert nearest_rally_point(OUT, HOME, point, 20.0, False) is None
    assert nearest_rally_point(OUT, HOME, point, 300.0, False) == point[0]
    assert nearest_rally_point(OUT, HOME, point, 0.0, False) == point[0]


def test_rally_incl_home_takes_home_when_home_is_nearer():
    """A point 60 m away, home 40 m away: RALLY_INCL_HOME 1 returns home, 0 the point."""
    point = [(100.0, 0.0, 10.0)]
    assert nearest_rally_point(OUT, HOME, point, 300.0, True) is None
    assert nearest_rally_point(OUT, HOME, point, 300.0, False) == point[0]


def test_rally_incl_home_with_home_exactly_as_near_is_home():
    """Point and home both 40 m away: home (the rally point must be strictly nearer)."""
    assert nearest_rally_point(OUT, HOME, [(80.0, 0.0, 10.0)], 300.0, True) is None
