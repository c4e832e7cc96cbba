"""Trajectories: the jerk-limited ``StraightLeg`` and Luukkonen's jounce heuristic, eq. (28).

Closed forms used for the jounce profile (u = t - 2b; the accelerating pulse f is even in u, with zero mean):
the jerk peaks at 2ab/pi at t = b; the acceleration at a b^2 (pi + 4) / pi^2 at t = 2b; the coast speed is
V = int f(t) (4b - t)^2 / 2 dt = 3 a b^3 (4 + pi^2) / pi^3; and since the stop mirrors the start, the
distance is V (4b + c): the start covers D, the coast V c, the stop 4b V - D.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vfc.control.position import Reference
from vfc.control.trajectory import SpeedLimits, StraightLeg, jounce_profile, jounce_pulse

LIMITS = SpeedLimits(horizontal=10.0, up=2.5, down=1.5, accel=2.5, jerk=5.0)
BOUND = 1 + 1e-9     # limits hold to rounding


def _fly(leg: StraightLeg, dt: float, max_time: float = 600.0) -> np.ndarray:
    """Advance until done; rows of (s, v, a, ref.pos, ref.vel, ref.acc) from the start state on."""
    ref = Reference()
    leg.reference(ref)
    rows = [(leg.s, leg.v, leg.a, *ref.pos, *ref.vel, *ref.acc)]
    while not leg.done:
        assert len(rows) * dt < max_time, "leg never finished"
        leg.advance(dt)
        leg.reference(ref)
        rows.append((leg.s, leg.v, leg.a, *ref.pos, *ref.vel, *ref.acc))
    return np.array(rows)


def _check_limits(r: np.ndarray, lim: SpeedLimits, dt: float) -> None:
    """Speed (horizontal, up, down), acceleration and jerk limits on every step (1e-9 relative), and the
    arrival smooth: the last step changes the acceleration by at most jerk dt and the speed by jerk dt^2."""
    vel, acc = r[:, 6:9], r[:, 9:12]
    assert (np.hypot(vel[:, 0], vel[:, 1]) <= lim.horizontal * BOUND).all(), "horizontal speed"
    assert (vel[:, 2] <= lim.up * BOUND).all() and (-vel[:, 2] <= lim.down * BOUND).all(), "vertical speed"
    assert (np.abs(r[:, 2]) <= lim.accel * BOUND).all(), "acceleration"
    assert (np.linalg.norm(acc, axis=1) <= lim.accel * BOUND).all()
    da = np.abs(np.diff(r[:, 2]))
    assert (da <= lim.jerk * dt * BOUND).all(), f"jerk {da.max(initial=0) / dt} > {lim.jerk}"
    if len(r) > 1:
        assert r[-2, 1] <= lim.jerk * dt * dt * BOUND, f"arrived at {r[-2, 1]} m/s"


def _check_arrival(r: np.ndarray, leg: StraightLeg) -> None:
    """At rest exactly (==) at the end point (1e-9 m), and done."""
    assert leg.done and leg.s == leg.length
    np.testing.assert_allclose(r[-1, 3:6], leg.end, rtol=0, atol=1e-9)
    assert (r[-1, 6:12] == 0.0).all()


@pytest.mark.parametrize("dt", [0.02, 0.0025])
@pytest.mark.parametrize("end", [(100, 0, 0), (3, 4, 0), (0, 0, 30), (0, 0, -30), (40, -30, 20), (0.5, 0, 0),
                                 (0.01, 0, 0)])
def test_leg_keeps_its_limits_and_arrives_at_rest(end: tuple[float, float, float], dt: float):
    """Long, short, level, climbing, descending and diagonal legs at the 50 Hz navigation rate and at
    400 Hz: limits as in ``_check_limits``, arrival as in ``_check_arrival``."""
    leg = StraightLeg((0.0, 0.0, 0.0), end, LIMITS)
    r = _fly(leg, dt)
    _check_limits(r, LIMITS, dt)
    _check_arrival(r, leg)


@pytest.mark.parametrize("dt", [0.02, 0.0025])
@pytest.mark.parametrize(("end", "speed"), [((100, 0, 0), 10.0), ((0, 0, 30), 2.5), ((0, 0, -30), 1.5)])
def test_long_leg_is_time_optimal_and_climbs_at_its_vertical_limit(end, speed: float, dt: float):
    """A leg long enough to reach its speed takes the time-optimal L / v + v / A + A / J (within 2 steps) and
    cruises at v: the horizontal limit level, WPNAV_SPEED_UP climbing, WPNAV_SPEED_DN descending (1e-9)."""
    leg = StraightLeg((0.0, 0.0, 0.0), end, LIMITS)
    r = _fly(leg, dt)
    assert leg.v_max == speed
    optimal = leg.length / speed + speed / LIMITS.accel + LIMITS.accel / LIMITS.jerk
    assert abs((len(r) - 1) * dt - optimal) <= 2 * dt, f"took {(len(r) - 1) * dt} s, optimal {optimal} s"
    assert np.linalg.norm(r[:, 6:9], axis=1).max() == pytest.approx(speed, rel=1e-9)


def test_reference_is_consistent_along_the_path():
    """pos, vel, acc are the path's s, v, a along the unit direction (1e-12), and each step integrates them:
    within a step the acceleration is piecewise linear with slopes within +-J and the speed has slope
    within +-A, so dv = (a0 + a1) dt / 2 within J dt^2 / 4 and ds = (v0 + v1) dt / 2 within A dt^2 / 4."""
    end = (40.0, -30.0, 20.0)
    leg = StraightLeg((1.0, 2.0, 3.0), end, LIMITS)
    dt = 0.02
    r = _fly(leg, dt)
    u = np.array(leg.direction)
    np.testing.assert_allclose(r[:, 3:6], np.array([1.0, 2.0, 3.0]) + np.outer(r[:, 0], u), atol=1e-12)
    np.testing.assert_allclose(r[:, 6:9], np.outer(r[:, 1], u), atol=1e-12)
    np.testing.assert_allclose(r[:, 9:12], np.outer(r[:, 2], u), atol=1e-12)
    s, v, a = r[:, 0], r[:, 1], r[:, 2]
    assert np.abs(np.diff(v) - (a[1:] + a[:-1]) * dt / 2).max() <= LIMITS.jerk * dt**2 / 4 * BOUND
    assert np.abs(np.diff(s) - (v[1:] + v[:-1]) * dt / 2).max() <= LIMITS.accel * dt**2 / 4 * BOUND


@settings(max_examples=40, deadline=None)
@given(end=st.tuples(*(st.floats(-25, 25, allow_nan=False),) * 3),
       lim=st.builds(SpeedLimits, st.floats(1, 15), st.floats(0.5, 5), st.floats(0.5, 3), st.floats(0.5, 5),
                     st.floats(1, 20)),
       dt=st.sampled_from([0.02, 0.01]), start_fraction=st.floats(0, 1))
def test_random_legs_keep_their_limits(end, lim: SpeedLimits, dt: float, start_fraction: float):
    """Random end points, limits and entry speed (a fraction of the speed from which a stop at full
    deceleration fits: the guidance hands over the reference's speed at a retarget): limits and arrival as
    above."""
    length = math.sqrt(sum(c * c for c in end))
    leg = StraightLeg((0.0, 0.0, 0.0), end, lim)
    fits = math.sqrt(lim.accel * length) - lim.accel**2 / lim.jerk
    leg.v = max(0.0, start_fraction * min(leg.v_max, fits))
    r = _fly(leg, dt)
    _check_limits(r, lim, dt)
    _check_arrival(r, leg)


def test_lowering_the_speed_mid_leg_slows_down_smoothly():
    """DO_CHANGE_SPEED from 10 to 4 m/s at cruise: the speed comes down to 4 m/s (1e-6) within 5 steps of
    the time-optimal (10 - 4) / A + A / J, never dips below it (1e-9) before the final stop, and the
    acceleration and jerk limits hold throughout."""
    dt = 0.02
    leg = StraightLeg((0.0, 0.0, 0.0), (200.0, 0.0, 0.0), LIMITS)
    for _ in range(round(10.0 / dt)):   # 10 s: well into the cruise
        leg.advance(dt)
    assert leg.v == pytest.approx(10.0, rel=1e-9)
    s_change = leg.s
    leg.set_limits(SpeedLimits(horizontal=4.0, up=2.5, down=1.5, accel=2.5, jerk=5.0))
    r = _fly(leg, dt)
    _check_limits(r, LIMITS, dt)
    slow = np.flatnonzero(r[:, 1] <= 4.0 + 1e-6)[0]
    assert slow * dt <= 6.0 / 2.5 + 2.5 / 5.0 + 5 * dt
    braking = np.flatnonzero(r[:, 2] < -1e-9)
    final_stop = braking[braking > slow][0]
    assert (r[slow:final_stop, 1] >= 4.0 - 1e-9).all(), "dipped below the new speed"
    assert (r[slow:final_stop, 1] <= 4.0 + 1e-6).all()
    assert r[final_stop, 0] > s_change + 100.0
    _check_arrival(r, leg)


def test_zero_length_leg_is_done_at_once():
    """A leg to its own start is done before any step, the reference at rest at the start."""
    leg = StraightLeg((1.0, 2.0, 3.0), (1.0, 2.0, 3.0), LIMITS)
    assert leg.done and leg.remaining() == 0.0
    r = _fly(leg, 0.02)
    assert len(r) == 1 and tuple(r[0, 3:6]) == (1.0, 2.0, 3.0) and (r[0, 6:] == 0.0).all()


def test_cross_track_error_is_the_distance_to_the_segment():
    """3-4-5 geometry: a point 2 m off the middle of a 10 m leg is 2 m away; beyond the end it is the
    distance to the end point (1e-12)."""
    leg = StraightLeg((0.0, 0.0, 0.0), (10.0, 0.0, 0.0), LIMITS)
    assert leg.cross_track_error((5.0, 2.0, 0.0)) == pytest.approx(2.0, abs=1e-12)
    assert leg.cross_track_error((13.0, 4.0, 0.0)) == pytest.approx(5.0, abs=1e-12)


@pytest.mark.parametrize("field", ["horizontal", "up", "down", "accel", "jerk"])
@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf])
def test_bad_speed_limits_are_rejected(field: str, value: float):
    """A limit that is not a finite number > 0 raises ValueError naming the field and the value."""
    kw = {"horizontal": 10.0, "up": 2.5, "down": 1.5, "accel": 2.5, "jerk": 5.0, field: value}
    with pytest.raises(ValueError, match=rf"{field} must be .* got {value}"):
        SpeedLimits(**kw)


def test_advance_rejects_a_bad_time_step():
    """advance(0) and advance(-0.02) raise ValueError naming dt."""
    leg = StraightLeg((0.0, 0.0, 0.0), (10.0, 0.0, 0.0), LIMITS)
    for dt in (0.0, -0.02, math.nan):
        with pytest.raises(ValueError, match="dt must be > 0"):
            leg.advance(dt)


# --- the jounce heuristic, eq. (28) -----------------------------------------------------------------------
PAPER = (1.0, 0.5, 2.0)     # Luukkonen section 5.1: a = 1, b = 0.5, c = 2


def _closed_form(a: float, b: float, c: float) -> dict[str, float]:
    v = 3 * a * b**3 * (4 + math.pi**2) / math.pi**3
    return {"jerk": 2 * a * b / math.pi, "acc": a * b**2 * (math.pi + 4) / math.pi**2, "vel": v,
            "pos": v * (4 * b + c)}


@pytest.mark.parametrize(("a", "b", "c"), [PAPER, (2.0, 1.0, 0.0), (-0.5, 0.25, 3.0)])
def test_jounce_profile_moves_the_distance_of_its_closed_form(a: float, b: float, c: float):
    """Starts at rest (== 0); jerk peaks 2ab/pi at t = b, acceleration a b^2 (pi + 4)/pi^2 at 2b, coast
    speed V = 3ab^3 (4 + pi^2)/pi^3, distance V (4b + c), and at 8b + c (and after) it is at rest with zero
    acceleration and jerk; the trapezoid rule's error is O(dt^2): within 200 (dt/b)^2 of each value (the
    paper's case: 8e-6)."""
    p = jounce_profile(a, b, c)
    cf = _closed_form(a, b, c)
    tol = 200 * (1e-4 / b) ** 2
    assert p.pos[0] == p.vel[0] == p.acc[0] == p.jerk[0] == 0.0
    times = {"b": b, "2b": 2 * b, "coast": 4 * b + c / 2, "stop": 8 * b + c}
    at = {name: np.searchsorted(p.t, t - 1e-9) for name, t in times.items()}
    assert p.jerk[at["b"]] == pytest.approx(cf["jerk"], rel=tol)
    assert np.abs(p.jerk).max() == pytest.approx(abs(cf["jerk"]), rel=tol)
    assert p.acc[at["2b"]] == pytest.approx(cf["acc"], rel=tol)
    assert np.abs(p.acc).max() == pytest.approx(abs(cf["acc"]), rel=tol)
    assert p.vel[at["coast"]] == pytest.approx(cf["vel"], rel=tol)
    after = slice(at["stop"], None)
    assert np.abs(p.pos[after] - cf["pos"]).max() <= tol * abs(cf["pos"])
    assert np.abs(p.vel[after]).max() <= tol * abs(cf["vel"])
    assert np.abs(p.acc[after]).max() <= tol * abs(cf["acc"])
    assert np.abs(p.jerk[after]).max() <= tol * abs(cf["jerk"])


def test_jounce_profile_converges_at_second_order():
    """Halving dt divides the paper case's error in distance by 4 (3.5 to 4.5): the trapezoid rule."""
    cf = _closed_form(*PAPER)
    errors = [abs(jounce_profile(*PAPER, dt=dt).pos[-1] - cf["pos"]) for dt in (4e-4, 2e-4)]
    assert 3.5 < errors[0] / errors[1] < 4.5


def test_paper_example_moves_0_67_m_in_6_s():
    """The paper's example (a = 1, b = 0.5, c = 2, Fig. 10): 0.6710 m in 8b + c = 6 s at a coast speed of
    0.1677 m/s (the closed forms: 1e-4 m, 1e-4 m/s); ``at`` holds the end after the profile (1e-5)."""
    p = jounce_profile(*PAPER)
    assert p.at(6.0)[0] == pytest.approx(0.6710, abs=1e-4)
    assert p.at(3.0)[1] == pytest.approx(0.1677, abs=1e-4)
    x, v, acc = p.at(100.0)
    assert x == pytest.approx(0.6710, abs=1e-4) and abs(v) < 1e-5 and abs(acc) < 1e-5


def test_pulse_is_continuous_and_its_printed_middle_arc_would_not_stop_the_jerk():
    """The pulse is 0 at t = 0, b, 3b, 4b (1e-12, so the jerk has no kinks of value) and its integral over
    [0, 4b] is 0 (the jerk returns to zero: 1e-9 of 2ab/pi). With the middle arc as printed,
    -a sin(pi t / b - pi), the integral would be 4ab/pi (1e-6): the jerk would not come back to zero,
    which is why the module uses the double-width arc."""
    a, b = 1.0, 0.5
    for t in (0.0, b, 3 * b, 4 * b):
        assert abs(jounce_pulse(np.array([t - 1e-12, t, t + 1e-12]), a, b)).max() < 1e-9
    t = np.linspace(0.0, 4 * b, 400_001)
    assert abs(np.trapezoid(jounce_pulse(t, a, b), t)) < 1e-9 * 2 * a * b / math.pi
    printed = np.where((t > b) & (t <= 3 * b), -a * np.sin(np.pi * t / b - np.pi), jounce_pulse(t, a, b))
    assert np.trapezoid(printed, t) == pytest.approx(4 * a * b / math.pi, rel=1e-6)


@pytest.mark.parametrize(("kw", "field"), [({"a": math.nan}, "a"), ({"b": 0.0}, "b"), ({"b": -1.0}, "b"),
                                           ({"c": -1.0}, "c"), ({"dt": 0.0}, "dt"), ({"dt": 0.2}, "dt"),
                                           ({"t_end": math.inf}, "t_end")])
def test_jounce_profile_rejects_bad_parameters(kw: dict, field: str):
    """A bad a, b, c, dt or t_end raises ValueError naming the parameter and the value."""
    args = {"a": 1.0, "b": 0.5, "c": 2.0, **kw}
    with pytest.raises(ValueError, match=rf"jounce_profile: {field} must be .* got {kw[field]}"):
        jounce_profile(**args)


# --- the compiled leg step (vfc._fastpath.leg_advance) ------------------------------------------------------
def test_compiled_leg_step_is_the_python_step_exactly():
    """300 random legs (length, direction, limits, entry speed, step) flown to the end, each step by the C
    and by the Python on two equal legs, the limits lowered mid-leg on some (the over-limit branches): every
    step's (s, v, a) is equal (==, no tolerance), and the legs arrive."""
    from vfc.control import trajectory

    if trajectory._c is None:
        pytest.skip("vfc._fastpath is not built")
    rng = np.random.default_rng(15)
    steps = braked = 0
    for n in range(300):
        end = tuple(float(v) for v in rng.normal(0, 40, 3))
        limits = SpeedLimits(horizontal=float(rng.uniform(1, 15)), up=float(rng.uniform(0.5, 5)),
                             down=float(rng.uniform(0.5, 3)), accel=float(rng.uniform(0.5, 6)),
                             jerk=float(rng.uniform(0.5, 20)))
        speed = float(rng.uniform(0, 8)) if n % 2 else 0.0
        fast, slow = (StraightLeg((0.0, 0.0, 0.0), end, limits, speed) for _ in range(2))
        slow.use_fastpath = False
        dt = float(rng.choice([0.02, 0.0025, rng.uniform(0.001, 0.1)]))
        lower_at = int(rng.integers(5, 200)) if n % 3 == 0 else -1
        k = 0
        while not slow.done and k < 100_000:
            if k == lower_at:
                lower = SpeedLimits(limits.horizontal / 3, limits.up / 3, limits.down / 3, limits.accel / 4,
                                    limits.jerk / 2)
                fast.set_limits(lower)
                slow.set_limits(lower)
            fast.advance(dt)
            slow.advance(dt)
            assert (fast.s, fast.v, fast.a) == (slow.s, slow.v, slow.a), (n, k)
            braked += slow.a < 0.0
            k += 1
        assert slow.done and fast.done, n
        steps += k
    assert steps > 10_000 and braked > 1000


def test_compiled_leg_step_declines_what_it_cannot_take():
    """A non-finite state: the C returns None (the Python then steps as it always did)."""
    from vfc.control import trajectory

    if trajectory._c is None:
        pytest.skip("vfc._fastpath is not built")
    assert trajectory._c.leg_advance(0.0, math.nan, 0.0, 10.0, 5.0, 2.5, 5.0, 0.02) is None
    assert trajectory._c.leg_advance(0.0, 1.0, 0.0, math.inf, 5.0, 2.5, 5.0, 0.02) is None
    assert trajectory._c.leg_advance(0.0, 1.0, 0.0, 10.0, 5.0, 2.5, 5.0, 0.02) is not None
