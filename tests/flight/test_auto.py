"""Must-show 3, AUTO as ArduCopter's: a mission with DO_JUMP (repeat 1), DO_CHANGE_SPEED, LOITER_TIME,
CONDITION_DELAY, LOITER_TURNS, CONDITION_YAW and payload commands, interrupted by a mode change and
resumed, ending with a landing.

ArduPilot's item semantics (AP_Mission): the DO and CONDITION items after a NAV item run when that NAV item
is reached, while the next one is flown; a CONDITION holds back the DO items after it. One flight of
isogai2016 on noisy sensors and the estimator, WPNAV_SPEED 5 m/s; positions in metres east/north of home.
"""

from __future__ import annotations

import itertools
import math

import pytest

from sim.geodesy import LocalTangentPlane
from vfc.mission import Cmd, Frame, Mission, MissionItem
from vfc.mission.geo import heading_from_compass_deg
from vfc.sitl import SimConfig
from vfc.types import Mode, Result

LTP = LocalTangentPlane(SimConfig().home)
REL = Frame.GLOBAL_RELATIVE_ALT
ALT = 10.0
A, B, C, D = (20.0, 0.0), (20.0, 20.0), (0.0, 20.0), (0.0, 0.0)
CENTRE, RADIUS = (0.0, 10.0), 5.0
YAW_COMPASS = 45.0


def at(cmd: Cmd, e: float, n: float, **params) -> MissionItem:
    """A mission item at (east, north) metres from home, 10 m above home."""
    lat, lon, _ = LTP.geodetic_from_enu(e, n, 0.0)
    return MissionItem(cmd, REL, x=lat, y=lon, z=ALT, **params)


def do(cmd: Cmd, *params: float) -> MissionItem:
    """A DO or CONDITION item with params 1-4."""
    return MissionItem(cmd, REL, **{f"param{i + 1}": p for i, p in enumerate(params)})


MISSION = Mission((
    MissionItem(Cmd.NAV_TAKEOFF, REL, z=ALT),                 # 0
    at(Cmd.NAV_WAYPOINT, *A),                                 # 1
    do(Cmd.DO_SET_SERVO, 9, 1900),                            # 2  when A is reached
    at(Cmd.NAV_WAYPOINT, *B),                                 # 3
    do(Cmd.DO_JUMP, 1, 1),                                    # 4  A, B once more
    do(Cmd.DO_CHANGE_SPEED, 1, 2.0, -1),                      # 5  B -> C at 2 m/s
    at(Cmd.NAV_WAYPOINT, *C),                                 # 6
    do(Cmd.DO_CHANGE_SPEED, 1, 5.0, -1),                      # 7  back to 5 m/s
    at(Cmd.NAV_LOITER_TIME, *C, param1=4.0),                  # 8  4 s over C
    do(Cmd.CONDITION_DELAY, 3.0),                             # 9  3 s after the loiter ends...
    do(Cmd.DO_DIGICAM_CONTROL, 0, 0, 0, 0),                   # 10 ...the camera fires
    at(Cmd.NAV_LOITER_TURNS, *CENTRE, param1=1.0, param3=RADIUS),   # 11 one turn, clockwise, r = 5 m
    do(Cmd.CONDITION_YAW, YAW_COMPASS, 30.0, 1.0, 0.0),       # 12 turn to compass 45 deg...
    do(Cmd.DO_SET_RELAY, 0, 1),                               # 13 ...then the relay
    at(Cmd.NAV_WAYPOINT, *D),                                 # 14
    MissionItem(Cmd.NAV_LAND, REL),                           # 15 land here
))
# ArduCopter reports (MISSION_ITEM_REACHED) the NAV items, the CONDITION items and the DO items its
# ModeAuto::verify_command completes (DO_CHANGE_SPEED 5, 7), not those AP_Mission completes itself (servo 2,
# camera 10, relay 13): ArduCopter/mode_auto.cpp, libraries/AP_Mission/AP_Mission.cpp verify_command.
EXPECTED_ORDER = [0, 1, 3, 1, 3, 5, 6, 7, 8, 9, 11, 12, 14, 15]
PAUSE = 3.0   # s in LOITER during the second A -> B leg


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@pytest.fixture(scope="module")
def auto_flight(kit) -> dict:
    """The mission flown once, paused in LOITER for 3 s halfway through the second A -> B leg."""
    f = kit.Flight("isogai2016", params={"WPNAV_SPEED": 500, "LAND_ALT_LOW": 300}, record_every=0.05)
    v = f.vehicle
    f.wait_armable()
    for result in (v.upload_mission(MISSION), v.set_mode(Mode.AUTO), v.arm()):
        assert result.ok, result.reason
    first_a = f.run_until(lambda: f.event("Reached command #3") is not None, 60.0, "first B") and \
        f.event("Reached command #3")
    f.run_until(lambda: f.event("Reached command #1", after=first_a.time) is not None, 60.0, "second A")
    f.run_until(lambda: f.fc.est.pos[1] > 10.0, 20.0, "halfway to B")
    before = f.fc.mission_runner.current
    assert v.set_mode(Mode.LOITER).ok
    paused_at = f.truth
    f.run(PAUSE)
    paused_moved, paused_speed = f.truth, math.hypot(*f.sim.quad.velocity[:2])
    assert v.set_mode(Mode.AUTO).ok
    after = f.fc.mission_runner.current
    f.run_until_disarmed(200.0)
    f.run(0.5)
    return {"f": f, "current_before": before, "current_after": after, "pause": (paused_at, paused_moved, paused_speed)}


def _reached(f, index: int, nth: int = 1) -> float:
    times = [e.time for e in f.events if e.kind == "mission_reached" and e.index == index]
    assert len(times) >= nth, f"item {index} reached {len(times)} times"
    return times[nth - 1]


def _payload(f, index: int) -> list[float]:
    return [e.time for e in f.events if e.kind == "payload" and e.index == index]


def test_auto_flies_the_items_in_order_with_the_jump(auto_flight):
    """Items reached 0, 1, 3, 1, 3 (DO_JUMP back to 1, repeat 1), 5, 6, 7, 8, 9, 11, 12, 14, 15 (the DO_CHANGE_SPEED,
    CONDITION_DELAY and CONDITION_YAW items too, as ArduCopter reports them; not the servo, camera and
    relay); mission complete, landed and disarmed, no crash."""
    f = auto_flight["f"]
    order = [e.index for e in f.events if e.kind == "mission_reached"]
    assert order == EXPECTED_ORDER, order
    assert f.event("Mission complete") is not None and not f.fc.armed and not f.sim.quad.crashed, f.describe()


def test_auto_resumes_the_interrupted_item_after_a_mode_change(auto_flight):
    """Switching to LOITER mid-leg at 5 m/s stops the vehicle within the 3 s pause (< 0.3 m/s) and within
    6.5 m (the jerk-limited stop at WPNAV_ACCEL 2.5 m/s^2, jerk 5 m/s^3 takes 6.25 m); back in AUTO the same
    item (3) is current and then reached."""
    r = auto_flight
    assert r["current_before"] == r["current_after"] == 3, (r["current_before"], r["current_after"])
    a, b, speed = r["pause"]
    assert speed < 0.3 and math.dist(a, b) < 6.5, f"moved {math.dist(a, b):.2f} m, {speed:.2f} m/s at the end"
    assert _reached(r["f"], 3, 2) > 0


def test_auto_payload_commands_are_events_when_the_waypoint_before_is_reached(auto_flight):
    """DO_SET_SERVO (item 2) fires as an event each time waypoint 1 is reached (twice, within 0.1 s)."""
    f = auto_flight["f"]
    servo = _payload(f, 2)
    assert len(servo) == 2, servo
    for k, t in enumerate(servo, start=1):
        reached = _reached(f, 1, k)
        assert 0.0 <= t - reached <= 0.1, f"servo at {t:.2f} s, waypoint 1 reached at {reached:.2f} s"
    assert f.event("Mission: DO_SET_SERVO (9, 1900, 0, 0)") is not None


def _leg_speeds(f, item: int, a: tuple[float, float], b: tuple[float, float]) -> list[float]:
    """True horizontal speeds over the middle half of the leg a -> b (samples while ``item`` is current)."""
    length = math.dist(a, b)
    out = []
    for s in f.samples:
        if s.item != item:
            continue
        along = ((s.truth[0] - a[0]) * (b[0] - a[0]) + (s.truth[1] - a[1]) * (b[1] - a[1])) / length
        if 0.25 * length < along < 0.75 * length:
            out.append(math.hypot(s.velocity[0], s.velocity[1]))
    return out


def test_auto_do_change_speed_changes_the_measured_speed(auto_flight):
    """Over the middle of each leg: A -> B at WPNAV_SPEED 5 m/s, B -> C after DO_CHANGE_SPEED 2 m/s, both
    within 0.3 m/s (true ground speed, mean)."""
    f = auto_flight["f"]
    fast = _leg_speeds(f, 3, A, B)
    slow = _leg_speeds(f, 6, B, C)
    assert fast and slow
    assert sum(fast) / len(fast) == pytest.approx(5.0, abs=0.3), f"A -> B at {sum(fast) / len(fast):.2f} m/s"
    assert sum(slow) / len(slow) == pytest.approx(2.0, abs=0.3), f"B -> C at {sum(slow) / len(slow):.2f} m/s"
    assert [e.index for e in f.events if e.text.startswith("Mission: speed")] == [5, 7]


def test_auto_loiter_time_and_condition_delay(auto_flight):
    """LOITER_TIME holds 4 s over C (reached 4.0-4.3 s after C, estimate within 1 m of C meanwhile); the
    camera (item 10) fires 3 s after the loiter ends (CONDITION_DELAY 3, within 0.1 s)."""
    f = auto_flight["f"]
    t_c, t_loiter = _reached(f, 6), _reached(f, 8)
    assert 4.0 <= t_loiter - t_c <= 4.3, f"loitered {t_loiter - t_c:.2f} s"
    worst = max(math.dist(s.est[:2], C) for s in f.samples if t_c <= s.time <= t_loiter)
    assert worst < 1.0, f"drifted {worst:.2f} m from C while loitering"
    camera = _payload(f, 10)
    assert len(camera) == 1 and 3.0 <= camera[0] - t_loiter <= 3.1, f"camera {camera}, loiter end {t_loiter:.2f}"


def test_auto_loiter_turns_flies_one_clockwise_circle(auto_flight):
    """LOITER_TURNS 1 turn, radius 5 m: once on the circle, the estimated position stays within 0.3 m of
    the 5 m radius and sweeps 360 deg clockwise (within 10%); the speed is capped at sqrt(WPNAV_ACCEL x r)
    = 3.5 m/s (true speed over the second half of the circle within 0.25 m/s of it). Radius measured on
    the estimate because the true circle is displaced by the estimator's error (the GPS wander, see
    test_square_mission); flown on the true state the true radius stays within 0.2 m."""
    f = auto_flight["f"]
    on = [s for s in f.samples if s.item == 11]
    first = next(i for i, s in enumerate(on) if abs(math.dist(s.est[:2], CENTRE) - RADIUS) < 0.3)
    circle = on[first:]
    radii = [math.dist(s.est[:2], CENTRE) for s in circle]
    assert max(abs(r - RADIUS) for r in radii) < 0.3, f"radius {min(radii):.2f}-{max(radii):.2f} m"
    angles = [math.atan2(s.est[1] - CENTRE[1], s.est[0] - CENTRE[0]) for s in circle]
    swept = sum(_wrap(b - a) for a, b in itertools.pairwise(angles))
    assert swept == pytest.approx(-2.0 * math.pi, rel=0.1), f"swept {math.degrees(swept):.0f} deg"
    speeds = [math.hypot(s.velocity[0], s.velocity[1]) for s in circle[len(circle) // 2:]]
    mean = sum(speeds) / len(speeds)
    assert mean == pytest.approx(math.sqrt(2.5 * RADIUS), abs=0.25), f"second half of the circle at {mean:.2f} m/s"


def test_auto_condition_yaw_holds_back_the_relay(auto_flight):
    """After LOITER_TURNS, CONDITION_YAW turns to compass 45 deg; the relay (item 13) fires only once the
    heading is within 2 deg of it (true heading within 3 deg at that moment), at least 1 s after the turn
    began (from south, 135 deg at ATC_SLEW_YAW 60 deg/s)."""
    f = auto_flight["f"]
    relay = _payload(f, 13)
    assert len(relay) == 1, relay
    assert relay[0] - _reached(f, 11) >= 1.0, f"relay {relay[0] - _reached(f, 11):.2f} s after the turns"
    yaw = f.sample_at(relay[0]).yaw
    err = abs(_wrap(yaw - heading_from_compass_deg(YAW_COMPASS)))
    assert err < math.radians(3.0), f"heading {math.degrees(err):.1f} deg from compass {YAW_COMPASS} at the relay"


LOCAL = Frame.LOCAL_ENU


def test_auto_mission_with_a_do_item_before_the_takeoff_takes_off(kit):
    """A mission whose first item is a DO item (DO_CHANGE_SPEED 3 m/s, as ground stations often put first)
    starts from the ground: the speed change (reported reached while the takeoff flies, as ArduCopter's
    verify_command completes it), the takeoff (item 1) and the waypoint 10 m east are reached, the speed event
    carries index 0."""
    mission = Mission((do(Cmd.DO_CHANGE_SPEED, 1, 3.0, -1), MissionItem(Cmd.NAV_TAKEOFF, LOCAL, z=5.0),
                       MissionItem(Cmd.NAV_WAYPOINT, LOCAL, x=10.0, y=0.0, z=5.0), MissionItem(Cmd.NAV_LAND, LOCAL)))
    f = kit.Flight()
    f.wait_armable()
    for result in (f.vehicle.upload_mission(mission), f.vehicle.set_mode(Mode.AUTO), f.vehicle.arm()):
        assert result.ok, result.reason
    f.run_until(lambda: f.event("Reached command #2") is not None, 30.0, "waypoint reached")
    assert [e.index for e in f.events if e.kind == "mission_reached"] == [0, 1, 2]   # the DO item too (ArduCopter)
    assert [e.index for e in f.events if e.text == "Mission: speed 3.0 m/s"] == [0]


def test_auto_refused_on_the_ground_without_a_takeoff(kit):
    """A mission that does not start with a takeoff: entering AUTO armed on the ground and arming in AUTO are
    DENIED with ArduCopter's 'Auto: Missing Takeoff Cmd' (in the air AUTO is accepted)."""
    mission = Mission((MissionItem(Cmd.NAV_WAYPOINT, LOCAL, x=10.0, y=0.0, z=5.0), MissionItem(Cmd.NAV_LAND, LOCAL)))
    f = kit.Flight()
    f.wait_armable()
    assert f.vehicle.upload_mission(mission).ok
    assert f.vehicle.set_mode(Mode.AUTO).ok          # disarmed: accepted, but arming is refused
    r = f.vehicle.arm()
    assert r.result is Result.DENIED and r.reason == "Auto: Missing Takeoff Cmd", r
    assert f.vehicle.set_mode(Mode.GUIDED).ok and f.vehicle.arm().ok
    r = f.vehicle.set_mode(Mode.AUTO)
    assert r.result is Result.DENIED and r.reason == "Auto: Missing Takeoff Cmd", r
    assert f.vehicle.takeoff(5.0).ok
    f.run_until(lambda: not f.fc.taking_off, 20.0, "takeoff")
    assert f.vehicle.set_mode(Mode.AUTO).ok


def test_auto_do_change_speed_climb_type_sets_the_climb_rate(kit):
    """DO_CHANGE_SPEED with speed type 2 (climb) 1 m/s before a waypoint 10 m straight up: the climb runs at
    1 m/s (true vertical speed over the middle of the climb within 0.1 m/s) instead of WPNAV_SPEED_UP
    2.5 m/s; the horizontal speed limit is untouched (a following 20 m leg at 5 m/s within 0.3 m/s)."""
    mission = Mission((MissionItem(Cmd.NAV_TAKEOFF, LOCAL, z=5.0), do(Cmd.DO_CHANGE_SPEED, 2, 1.0, -1),
                       MissionItem(Cmd.NAV_WAYPOINT, LOCAL, x=0.0, y=0.0, z=15.0),
                       MissionItem(Cmd.NAV_WAYPOINT, LOCAL, x=20.0, y=0.0, z=15.0),
                       MissionItem(Cmd.NAV_LAND, LOCAL)))
    f = kit.Flight(record_every=0.05)
    f.wait_armable()
    for result in (f.vehicle.upload_mission(mission), f.vehicle.set_mode(Mode.AUTO), f.vehicle.arm()):
        assert result.ok, result.reason
    f.run_until(lambda: f.event("Reached command #3") is not None, 60.0, "both waypoints")
    climb = [s.velocity[2] for s in f.samples if s.item == 2 and 8.0 < s.truth[2] < 12.0]
    level = [math.hypot(*s.velocity[:2]) for s in f.samples if s.item == 3 and 7.0 < s.truth[0] < 13.0]
    assert climb and sum(climb) / len(climb) == pytest.approx(1.0, abs=0.1), f"climb {climb}"
    assert level and sum(level) / len(level) == pytest.approx(5.0, abs=0.3), f"level {level}"
    assert "Mission: climb speed 1.0 m/s" in f.texts("mission")
