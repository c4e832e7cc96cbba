"""MAVSDK 4.1.0 (PyPI, sync API) flies ``vfc run --flavour px4`` with its PX4 support: the whole API.

Two flights at ``--speedup 10``, each shared by the tests of this module, each a real ``vfc run`` over UDP:

* ``flight``: health and telemetry held against the simulator's truth (HIL_STATE_QUATERNION through
  ``mavlink_direct``, as tests/protocol/test_mavsdk.py does for the ArduPilot flavour); ``action``: arm,
  set_takeoff_altitude + takeoff, goto_location at MPC_XY_CRUISE and at set_current_speed, the high-level
  ``mission`` plugin (upload, download identical, start, pause and resume, progress to the end,
  is_mission_finished, clear, set_return_to_launch_after_mission), hold during the return, return_to_launch
  at RTL_RETURN_ALT, land, disarm, kill; parameters set through MAVSDK change what the vehicle flies.
* ``offboard_flight``: OFFBOARD refused without a setpoint stream, position and velocity NED setpoints
  flown, a velocity capped at MPC_XY_VEL_MAX; then the client is destroyed in the air: the setpoint stream
  stops (OFFBOARD left with COM_OBL_RC_ACT after COM_OF_LOSS_T) and so do its heartbeats (NAV_DLL_ACT after
  COM_DL_LOSS_T), watched by a silent pymavlink listener on a second link.

Plus one pymavlink check of NAV_RCL_ACT (pilot input lost in POSCTL). The ArduPilot flavour's script
(examples/mavsdk_mission.py) keeps passing against the default flavour in tests/protocol/test_mavsdk.py:
one core, two dialects, both tested on every commit. Tolerances are stated in each test (truth vs commanded
flight: the estimator's error plus the time between samples).
"""

from __future__ import annotations

import bisect
import math
import time
from dataclasses import dataclass, field

import pytest
from mavsdk.plugins.mission.mission import Mission, MissionError, MissionPlan, MissionResult
from mavsdk.plugins.mission.mission import MissionItem as PlanItem
from mavsdk.plugins.offboard.offboard import Offboard, OffboardError, PositionNedYaw, VelocityNedYaw
from mavsdk.plugins.param.param import Param
from mavsdk.plugins.telemetry.telemetry import FlightMode, LandedState
from pymavlink.dialects.v20 import ardupilotmega as mav
from test_mavsdk import HOME, HOME_ARG, Client, Truth, angle_diff_deg, geo_of, interpolate, local_ne

from mavlink_bridge.px4_modes import PX4_AUTO_LAND, PX4_AUTO_LOITER, PX4_AUTO_RTL, PX4_OFFBOARD, PX4_POSCTL
from sim.geodesy import Home, distance_m

pytestmark = pytest.mark.protocol

SPEEDUP = 10
HOME_GEO = Home(HOME[0], HOME[1], HOME[2])
# In PX4's names (a --params file on this flavour): a quicker landing than PX4's defaults (below 5 m at
# 0.7 m/s): below 2 m at 1 m/s; a 1 s hover over home; nothing else changed.
PARAMS = {"RTL_LAND_DELAY": 1.0, "MPC_LAND_ALT2": 2.0, "MPC_LAND_SPEED": 1.0}
TRUTH_RATE = 50.0          # Hz (simulated time) of HIL_STATE_QUATERNION
TELEMETRY_RATE = 10.0      # Hz of the position and attitude MAVSDK decodes
PHASE_TIMEOUT = 40.0       # s of wall time for one phase of a flight
TAKEOFF_ALT = 8.0          # m: MIS_TAKEOFF_ALT set through action.set_takeoff_altitude
CRUISE = 3.0               # m/s: MPC_XY_CRUISE set through the param plugin
CURRENT_SPEED = 6.0        # m/s: action.set_current_speed
RTL_RETURN_ALT = 12.0      # m: action.set_return_to_launch_altitude
SQUARE = ((15.0, 0.0), (15.0, 15.0), (0.0, 15.0))   # (north, east) m: the mission's waypoints
MISSION_SPEED = 5.0        # m/s of every mission item

# --- tolerances -----------------------------------------------------------------------------------------
ALT_TOL = 0.6              # m: the truth's altitude at a hold vs the altitude asked for (estimator + baro)
ARRIVE_TOL = 1.5           # m: how close the truth must come to a goto or setpoint target
SPEED_TOL = 0.45           # m/s: the truth's steadiest speed on a leg vs the speed asked for
CAPPED_LEG = 20.0          # m flown east with MPC_XY_VEL_MAX = 1.5 m/s (fly_offboard)
CAPPED_WINDOW = 3.0        # s of simulated time at the capped leg's end whose speed is measured


def sim_now(c: Client) -> float:
    """The latest truth's simulated time [s] (the flight's clock as the client sees it)."""
    return c.truths[-1].time if c.truths else 0.0


def ne(t: Truth) -> tuple[float, float]:
    """(north, east) m of a truth sample from the --home."""
    return local_ne(HOME_GEO, t.lat, t.lon)


def window(c: Client, start: float, end: float) -> list[Truth]:
    """The truth samples with ``start`` <= time <= ``end`` (simulated seconds)."""
    return [t for t in c.truths if start <= t.time <= end]


def cruise_speed(samples: list[Truth], span: float = 1.0) -> float:
    """The highest horizontal speed held over ``span`` seconds of simulated time in ``samples`` [m/s]."""
    best = 0.0
    j = 0
    for i, a in enumerate(samples):
        while j < len(samples) and samples[j].time - a.time < span:
            j += 1
        if j >= len(samples):
            break
        b = samples[j]
        best = max(best, distance_m(a.lat, a.lon, b.lat, b.lon) / (b.time - a.time))
        del i
    return best


def plan_items(points, speed: float = MISSION_SPEED) -> list[PlanItem]:
    """MAVSDK mission items through ``points`` (north, east) at TAKEOFF_ALT, flown through, at ``speed``."""
    items = []
    for n, e in points:
        lat, lon = geo_of(HOME_GEO, n, e)
        items.append(PlanItem(latitude_deg=lat, longitude_deg=lon, relative_altitude_m=TAKEOFF_ALT,
                              speed_m_s=speed, is_fly_through=True, acceptance_radius_m=3.0,
                              yaw_deg=float("nan")))
    return items


def same_item(a: PlanItem, b: PlanItem) -> bool:
    """Equal in every field the plan sets (NaN equals NaN; positions to the wire's 1e-7 deg and 1 mm)."""
    def eq(x: float, y: float, tol: float = 0.0) -> bool:
        return (math.isnan(x) and math.isnan(y)) or abs(x - y) <= tol
    return (eq(a.latitude_deg, b.latitude_deg, 1e-7) and eq(a.longitude_deg, b.longitude_deg, 1e-7)
            and eq(a.relative_altitude_m, b.relative_altitude_m, 1e-3) and eq(a.speed_m_s, b.speed_m_s)
            and a.is_fly_through == b.is_fly_through and eq(a.acceptance_radius_m, b.acceptance_radius_m)
            and eq(a.yaw_deg, b.yaw_deg) and eq(a.loiter_time_s, b.loiter_time_s))


class Px4Client(Client):
    """test_mavsdk's MAVSDK ground station plus the plugins PX4 users use: mission, offboard, param; mode
    changes, in-air, landed state and mission progress are recorded with the simulated time they came at."""

    def __init__(self, url: str) -> None:
        super().__init__(url)
        self.mission = Mission(self.system)
        self.offboard = Offboard(self.system)
        self.param = Param(self.system)
        self.mode_log: list[tuple[float, FlightMode]] = []
        self.in_air_log: list[tuple[float, bool]] = []
        self.landed_log: list[tuple[float, LandedState]] = []
        self.mission_progress: list[tuple[int, int]] = []
        t = self.telemetry
        t.subscribe_flight_mode(lambda m, _: self._stamp(self.mode_log, FlightMode(m)))
        t.subscribe_in_air(lambda a, _: self._stamp(self.in_air_log, bool(a)))
        t.subscribe_landed_state(lambda s, _: self._stamp(self.landed_log, LandedState(s)))
        self.mission.subscribe_mission_progress(lambda p, _: self.mission_progress.append((p.current, p.total)))

    def _stamp(self, log: list, value) -> None:
        if not log or log[-1][1] != value:
            log.append((sim_now(self), value))

    def mode(self) -> FlightMode:
        """The flight mode MAVSDK reports now."""
        return FlightMode(self.telemetry.flight_mode())

    def modes_between(self, start: float, end: float = math.inf) -> list[FlightMode]:
        """The flight modes reported from simulated time ``start`` to ``end`` (the one in force at ``start``
        first)."""
        before = [m for t, m in self.mode_log if t <= start]
        return ([before[-1]] if before else []) + [m for t, m in self.mode_log if start < t <= end]


@dataclass
class Flight:
    """What the MAVSDK flight left behind: the client and the simulated time of each step."""

    client: Px4Client
    vehicle: object
    marks: dict[str, float] = field(default_factory=dict)
    values: dict[str, object] = field(default_factory=dict)


def _start_client(vehicle) -> Px4Client:
    c = Px4Client(f"udpin://127.0.0.1:{vehicle.port}")
    c.telemetry.set_rate_ground_truth(TRUTH_RATE)
    c.telemetry.set_rate_position(TELEMETRY_RATE)
    c.telemetry.set_rate_attitude_euler(TELEMETRY_RATE)
    return c


def _near(c: Client, north: float, east: float, alt: float, tol: float = ARRIVE_TOL) -> bool:
    t = c.truths[-1]
    n, e = ne(t)
    return math.dist((n, e, t.alt - HOME[2]), (north, east, alt)) < tol


def _arm_and_climb(c: Px4Client, wait, above: float, what: str) -> None:
    """arm() and takeoff(), then wait until the truth is ``above`` metres over home."""
    c.action.arm()
    c.action.takeoff()
    wait(lambda: c.truths[-1].alt - HOME[2] > above, PHASE_TIMEOUT, what, c.state)


def fly(vehicle, kit) -> Flight:
    """The ``flight`` of the module docstring."""
    c = _start_client(vehicle)
    try:
        return _fly(c, vehicle, kit)
    except Exception as err:   # say what the vehicle said (MAVSDK errors carry only the result)
        raise AssertionError(f"{err}\n{c.state()}") from err


def _fly(c: Px4Client, vehicle, kit) -> Flight:
    f = Flight(c, vehicle)
    wait, m, v = kit.wait_until, f.marks, f.values
    wait(lambda: c.ready() and c.truths and c.mode() == FlightMode.HOLD, PHASE_TIMEOUT,
         "health_all_ok, is_armable, the truth and the boot into Hold", c.state)
    v["health"], v["home"], v["mode_before_arm"] = c.telemetry.health(), c.telemetry.home(), c.mode()
    v["armed_before_arm"], v["in_air_before_arm"] = c.telemetry.armed(), c.telemetry.in_air()

    # MIS_TAKEOFF_ALT through the action plugin, read back through param.
    c.action.set_takeoff_altitude(TAKEOFF_ALT)
    v["MIS_TAKEOFF_ALT"] = c.param.get_param_float("MIS_TAKEOFF_ALT")
    m["arm"] = sim_now(c)
    c.action.arm()
    c.action.takeoff()
    m["takeoff"] = sim_now(c)
    wait(lambda: c.mode() == FlightMode.HOLD and c.truths[-1].alt - HOME[2] > TAKEOFF_ALT - 0.5,
         PHASE_TIMEOUT, "the takeoff to MIS_TAKEOFF_ALT, then Hold", c.state)
    time.sleep(0.2)
    m["airborne"] = sim_now(c)

    # goto_location at MPC_XY_CRUISE (set through param), then back at set_current_speed.
    c.param.set_param_float("MPC_XY_CRUISE", CRUISE)
    v["MPC_XY_CRUISE"] = c.param.get_param_float("MPC_XY_CRUISE")
    lat, lon = geo_of(HOME_GEO, 30.0, 0.0)
    m["goto_out"] = sim_now(c)
    c.action.goto_location(lat, lon, HOME[2] + TAKEOFF_ALT, float("nan"))
    wait(lambda: _near(c, 30.0, 0.0, TAKEOFF_ALT, 0.5), PHASE_TIMEOUT, "the goto 30 m north", c.state)
    m["goto_out_done"] = sim_now(c)
    c.action.set_current_speed(CURRENT_SPEED)
    lat, lon = geo_of(HOME_GEO, 0.0, 0.0)
    m["goto_back"] = sim_now(c)
    c.action.goto_location(lat, lon, HOME[2] + TAKEOFF_ALT, float("nan"))
    wait(lambda: _near(c, 0.0, 0.0, TAKEOFF_ALT, 0.5), PHASE_TIMEOUT, "the goto back over home", c.state)
    m["goto_back_done"] = sim_now(c)

    # The mission plugin: upload, download, start, pause (Hold) and resume, to the end.
    plan = MissionPlan(plan_items(SQUARE))
    c.mission.upload_mission(plan)
    v["uploaded"], v["downloaded"] = plan.mission_items, c.mission.download_mission().mission_items
    m["mission"] = sim_now(c)
    c.mission.start_mission()
    wait(lambda: c.mission.mission_progress().current >= 1, PHASE_TIMEOUT, "the first waypoint", c.state)
    time.sleep(0.2)
    c.mission.pause_mission()
    m["pause"] = sim_now(c)
    time.sleep(0.6)
    v["paused_progress"] = c.mission.mission_progress()
    m["resume"] = sim_now(c)
    c.mission.start_mission()
    wait(lambda: c.mission.is_mission_finished(), PHASE_TIMEOUT, "is_mission_finished", c.state)
    m["mission_done"] = sim_now(c)
    v["final_progress"] = c.mission.mission_progress()
    # is_mission_finished is polled; the progress subscription's 3 of 3 comes on MAVSDK's callback thread,
    # which a busy machine may run later: wait for it (a missing one still fails, after the timeout)
    wait(lambda: (3, 3) in c.mission_progress, PHASE_TIMEOUT, "the 3 of 3 mission progress callback", c.state)
    v["progress_log"] = list(c.mission_progress)
    c.mission.clear_mission()
    try:
        v["after_clear"] = c.mission.download_mission().mission_items
    except MissionError as err:
        v["after_clear"] = err.result

    # RTL after the mission, at RTL_RETURN_ALT; hold during the return, then return_to_launch.
    c.action.set_return_to_launch_altitude(RTL_RETURN_ALT)
    v["RTL_RETURN_ALT"] = c.param.get_param_float("RTL_RETURN_ALT")   # a float, as PX4's
    c.mission.set_return_to_launch_after_mission(True)
    c.mission.upload_mission(MissionPlan(plan_items([(0.0, 30.0)])))
    m["mission2"] = sim_now(c)
    c.mission.start_mission()
    wait(lambda: c.mode() == FlightMode.RETURN_TO_LAUNCH, PHASE_TIMEOUT, "RTL at the mission's end", c.state)
    m["rtl"] = sim_now(c)
    v["finished_at_rtl"] = c.mission.is_mission_finished()
    wait(lambda: math.dist(ne(c.truths[-1]), (0.0, 30.0)) > 4.0, PHASE_TIMEOUT, "the return, under way", c.state)
    m["returning"] = sim_now(c)
    c.action.hold()
    m["hold"] = sim_now(c)
    time.sleep(0.8)
    m["hold_end"] = sim_now(c)
    c.action.return_to_launch()
    wait(lambda: not c.telemetry.armed(), PHASE_TIMEOUT, "the RTL landing and disarm", c.state)
    m["rtl_landed"] = sim_now(c)

    # land, disarm, kill.
    c.action.set_takeoff_altitude(3.0)
    time.sleep(0.3)
    m["arm2"] = sim_now(c)
    _arm_and_climb(c, wait, 2.7, "the 3 m takeoff")
    m["land"] = sim_now(c)
    c.action.land()
    wait(lambda: not c.telemetry.armed() and c.telemetry.landed_state() == LandedState.ON_GROUND,
         PHASE_TIMEOUT, "the landing and disarm", c.state)
    m["landed"] = sim_now(c)
    c.action.arm()
    m["disarm"] = sim_now(c)
    c.action.disarm()
    wait(lambda: not c.telemetry.armed(), 5.0, "the disarm", c.state)
    m["disarmed"] = sim_now(c)
    _arm_and_climb(c, wait, 2.5, "the 3 m takeoff before the kill")
    m["kill"] = sim_now(c)
    c.action.kill()
    wait(lambda: not c.telemetry.armed(), 5.0, "the kill's disarm", c.state)
    wait(lambda: c.truths[-1].time > m["kill"] + 1.5, PHASE_TIMEOUT, "the fall", c.state)
    m["end"] = sim_now(c)
    return f


@pytest.fixture(scope="module")
def flight(launch_vehicle_module, protocol_kit):
    """The MAVSDK flight of the module docstring."""
    vehicle = launch_vehicle_module.start(speedup=SPEEDUP, params=PARAMS,
                                          args=["--flavour", "px4", "--home", HOME_ARG])
    try:
        record = fly(vehicle, protocol_kit)
    except BaseException:
        print(vehicle.describe())
        raise
    yield record
    record.client.close()
    vehicle.stop()


# --- health and telemetry ---------------------------------------------------------------------------------
@pytest.mark.timeout(150)
def test_health_all_ok_and_identity(flight):
    """MAVSDK recognises PX4 and reaches health_all_ok with every part true before arming, home at --home
    (1e-7 deg, 1 cm); the vehicle boots into Hold, disarmed, on the ground."""
    c, v = flight.client, flight.values
    assert c.system.autopilot_type().name == "PX4"
    h = v["health"]
    assert h.is_global_position_ok and h.is_local_position_ok and h.is_home_position_ok and h.is_armable, h
    assert h.is_gyrometer_calibration_ok and h.is_accelerometer_calibration_ok and h.is_magnetometer_calibration_ok
    home = v["home"]
    assert abs(home.latitude_deg - HOME[0]) <= 1e-7 and abs(home.longitude_deg - HOME[1]) <= 1e-7
    assert home.absolute_altitude_m == pytest.approx(HOME[2], abs=0.01)
    assert v["mode_before_arm"] == FlightMode.HOLD
    assert v["armed_before_arm"] is False and v["in_air_before_arm"] is False


@pytest.mark.timeout(60)
def test_position_and_attitude_are_the_truth(flight):
    """Up to the kill, every position MAVSDK decoded is within 1.5 m horizontally and 1.0 m vertically of the
    truth received just before it (estimator error + one truth period of motion), and attitude_euler within
    3 deg (roll, pitch) and 5 deg (yaw) of the truth at its timestamp (interpolated; test_mavsdk's
    tolerances)."""
    c = flight.client
    # Up to the kill: the free fall after it moves 0.7 m between two truth samples.
    pairs = [(p, tr) for p, tr in c.positions if tr is not None and tr.time < flight.marks["kill"]]
    assert len(pairs) > 100
    worst_h = max(distance_m(p.latitude_deg, p.longitude_deg, tr.lat, tr.lon) for p, tr in pairs)
    worst_v = max(abs(p.absolute_altitude_m - tr.alt) for p, tr in pairs)
    assert worst_h < 1.5 and worst_v < 1.0, (worst_h, worst_v)
    times = [t.time for t in c.truths]
    worst = [0.0, 0.0, 0.0]
    for a in c.attitudes:
        at = a.timestamp_us * 1e-6
        i = bisect.bisect_left(times, at)
        if not 0 < i < len(times) or times[i] - times[i - 1] > 1.5 / TRUTH_RATE or at > flight.marks["kill"]:
            continue
        tr = interpolate(c.truths[i - 1], c.truths[i], at)
        for k, (x, y) in enumerate(((a.roll_deg, tr.roll), (a.pitch_deg, tr.pitch), (a.yaw_deg, tr.yaw))):
            worst[k] = max(worst[k], angle_diff_deg(x, y))
    assert worst[0] < 3.0 and worst[1] < 3.0 and worst[2] < 5.0, worst


@pytest.mark.timeout(60)
def test_battery_drains(flight):
    """BATTERY_STATUS through MAVSDK: a 3S pack (9.9-12.7 V) drawing amperes in flight, consumed charge
    growing."""
    b = [x for x in flight.client.batteries if math.isfinite(x.current_battery_a)]
    assert len(b) > 5 and all(9.9 < x.voltage_v < 12.7 for x in b)
    assert max(x.current_battery_a for x in b) > 2.0 and b[-1].capacity_consumed_ah > b[0].capacity_consumed_ah


def _changes(values: list) -> list:
    """``values`` without consecutive repeats: the changes. MAVSDK's first callback (the mode it had before
    arming) can be stamped after the arm mark when its thread waits for the CPU, repeating the polled value."""
    return [x for i, x in enumerate(values) if i == 0 or x != values[i - 1]]


@pytest.mark.timeout(60)
def test_flight_modes_armed_in_air_landed_state(flight):
    """flight_mode (MAVSDK reports changes; the first value is the one polled before arming) follows PX4's
    names: Hold -> Takeoff -> Hold (goto) -> Mission -> Hold (pause) -> Mission (to the end, and the second
    mission uploaded in it) -> Return -> Hold -> Return -> Hold (disarmed: back to the last mode that
    allows arming, as PX4); then Takeoff -> Land -> Hold. in_air and landed_state follow: on the ground,
    TAKING_OFF, IN_AIR, LANDING (the RTL's descent), ON_GROUND."""
    c, m, v = flight.client, flight.marks, flight.values
    modes = _changes([v["mode_before_arm"]] + [x for t, x in c.mode_log if m["arm"] <= t <= m["arm2"]])
    assert modes == [FlightMode.HOLD, FlightMode.TAKEOFF, FlightMode.HOLD, FlightMode.MISSION, FlightMode.HOLD,
                     FlightMode.MISSION, FlightMode.RETURN_TO_LAUNCH, FlightMode.HOLD,
                     FlightMode.RETURN_TO_LAUNCH, FlightMode.HOLD], modes
    assert [x for t, x in c.mode_log if m["land"] <= t <= m["disarm"]][-2:] == [FlightMode.LAND, FlightMode.HOLD]
    states = [LandedState.ON_GROUND] + [x for t, x in c.landed_log if m["arm"] <= t <= m["arm2"]]
    assert states == [LandedState.ON_GROUND, LandedState.TAKING_OFF, LandedState.IN_AIR, LandedState.LANDING,
                      LandedState.ON_GROUND], states
    assert [a for t, a in c.in_air_log if m["arm"] <= t <= m["arm2"]] == [True, False], c.in_air_log


# --- action --------------------------------------------------------------------------------------------
@pytest.mark.timeout(60)
def test_takeoff_climbs_to_mis_takeoff_alt(flight):
    """set_takeoff_altitude writes MIS_TAKEOFF_ALT (read back as 8 m); takeoff (no altitude given) climbs
    there: the truth holds 8 m to ALT_TOL once in Hold."""
    v, m, c = flight.values, flight.marks, flight.client
    assert v["MIS_TAKEOFF_ALT"] == pytest.approx(TAKEOFF_ALT)
    held = window(c, m["airborne"], m["goto_out"])
    assert held and all(abs(t.alt - HOME[2] - TAKEOFF_ALT) < ALT_TOL for t in held), [t.alt for t in held]


@pytest.mark.timeout(60)
def test_goto_at_cruise_speed_and_current_speed(flight):
    """goto_location flies 30 m north at MPC_XY_CRUISE = 3 m/s (set and read back through param), and back
    after set_current_speed(6) at 6 m/s, each held to SPEED_TOL, arriving within 0.5 m
    (the wait) at the commanded altitude (ALT_TOL)."""
    v, m, c = flight.values, flight.marks, flight.client
    assert v["MPC_XY_CRUISE"] == pytest.approx(CRUISE)
    out = cruise_speed(window(c, m["goto_out"], m["goto_out_done"]))
    back = cruise_speed(window(c, m["goto_back"], m["goto_back_done"]))
    assert out == pytest.approx(CRUISE, abs=SPEED_TOL), out
    assert back == pytest.approx(CURRENT_SPEED, abs=SPEED_TOL), back
    for t in window(c, m["goto_out"], m["goto_back_done"]):
        assert abs(t.alt - HOME[2] - TAKEOFF_ALT) < ALT_TOL


@pytest.mark.timeout(60)
def test_hold_stops_the_return_and_rtl_climbs_to_rtl_return_alt(flight):
    """The mission's RTL climbs from 8 m to RTL_RETURN_ALT (12 m, set through action, read back through
    param) before it returns (the truth's highest point to ALT_TOL); action.hold() on the way stops the
    vehicle: 3 s of simulated time later its speed is below 0.3 m/s and stays so; return_to_launch()
    resumes and lands within 1.5 m of home."""
    v, m, c = flight.values, flight.marks, flight.client
    assert v["RTL_RETURN_ALT"] == pytest.approx(RTL_RETURN_ALT)
    still = window(c, m["hold"] + 3.0, m["hold_end"])
    assert len(still) > 10 and cruise_speed(still, 0.5) < 0.3, cruise_speed(still, 0.5)
    top = max(t.alt for t in window(c, m["rtl"], m["hold"])) - HOME[2]
    assert top == pytest.approx(RTL_RETURN_ALT, abs=ALT_TOL), top
    n, e = ne(window(c, m["rtl_landed"] - 0.5, m["rtl_landed"])[-1])
    assert math.hypot(n, e) < 1.5


@pytest.mark.timeout(60)
def test_land_disarm_and_kill(flight):
    """land() comes down where it is (within 1 m of where it began) and disarms; disarm() on the ground
    disarms; kill() in the air at 3 m disarms at once: the truth falls (1 s later 1.5 m lower, or on the
    ground)."""
    m, c = flight.marks, flight.client
    start, end = window(c, m["land"], m["land"] + 0.1)[0], window(c, m["landed"] - 0.1, m["landed"])[-1]
    assert distance_m(start.lat, start.lon, end.lat, end.lon) < 1.0 and end.alt - HOME[2] < 0.3
    assert m["disarmed"] - m["disarm"] < 2.0
    at_kill = window(c, m["kill"], m["kill"] + 0.1)[0]
    later = window(c, m["kill"] + 1.0, m["kill"] + 1.1)[0]
    assert later.alt < at_kill.alt - 1.5 or later.alt - HOME[2] < 0.3, (at_kill.alt, later.alt)


# --- mission -------------------------------------------------------------------------------------------
@pytest.mark.timeout(60)
def test_mission_download_is_the_upload(flight):
    """download_mission returns the plan uploaded, item by item (the first waypoint is item 0: no home)."""
    up, down = flight.values["uploaded"], flight.values["downloaded"]
    assert len(down) == len(up) and all(same_item(a, b) for a, b in zip(up, down)), (up, down)


@pytest.mark.timeout(60)
def test_mission_flies_pauses_resumes_and_finishes(flight):
    """start_mission flies the square through every waypoint (the truth within 3.5 m: the acceptance radius
    plus the estimator); pause_mission stops it in Hold (speed below 0.3 m/s after 3 s) at the same item;
    start_mission resumes; progress counts 0 -> 3 of 3 and is_mission_finished turns true; after
    clear_mission there is nothing to download."""
    v, m, c = flight.values, flight.marks, flight.client
    flown = window(c, m["mission"], m["mission_done"])
    for n, e in SQUARE:
        closest = min(math.dist((n, e), ne(t)) for t in flown)
        assert closest < 3.5, (n, e, closest)
    paused = window(c, m["pause"] + 3.0, m["resume"])
    assert len(paused) > 5 and cruise_speed(paused, 0.5) < 0.3
    assert v["paused_progress"].current == 1 and v["paused_progress"].total == 3
    currents = [cur for cur, tot in v["progress_log"] if tot == 3]
    assert currents == sorted(currents) and currents[-1] == 3 and {0, 1, 2} <= set(currents), v["progress_log"]
    assert (v["final_progress"].current, v["final_progress"].total) == (3, 3)
    assert v["after_clear"] in ([], MissionResult.NO_MISSION_AVAILABLE), v["after_clear"]


@pytest.mark.timeout(60)
def test_return_to_launch_after_mission(flight):
    """set_return_to_launch_after_mission: the mission ends with the vehicle in Return (AUTO.RTL) and
    is_mission_finished true then (MAVSDK expects no MISSION_ITEM_REACHED for the RTL item)."""
    assert flight.values["finished_at_rtl"] is True


# --- offboard and the failsafes ----------------------------------------------------------------------------
@dataclass
class OffboardFlight:
    """What the OFFBOARD flight left behind."""

    client: Px4Client
    listener: object
    marks: dict[str, float]
    values: dict[str, object]
    closing: float     # wall time the client's destruction began (its streams stop within closing..gone)
    gone: float        # wall time it was destroyed


def fly_offboard(vehicle, listener, kit) -> OffboardFlight:
    """The ``offboard_flight`` of the module docstring."""
    c = _start_client(vehicle)
    wait = kit.wait_until
    m: dict[str, float] = {}
    v: dict[str, object] = {}
    wait(lambda: c.ready() and c.truths, PHASE_TIMEOUT, "health_all_ok, is_armable and the truth", c.state)
    c.param.set_param_int("COM_OBL_RC_ACT", 5)     # offboard lost: Hold
    c.param.set_param_int("NAV_DLL_ACT", 3)        # data link lost: Land
    c.param.set_param_int("COM_DL_LOSS_T", 4)
    v["NAV_DLL_ACT"] = c.param.get_param_int("NAV_DLL_ACT")
    v["COM_DL_LOSS_T"] = c.param.get_param_int("COM_DL_LOSS_T")   # 4 s: below PX4's documented 5, taken as PX4 does
    c.action.set_takeoff_altitude(5.0)
    c.action.arm()
    c.action.takeoff()
    wait(lambda: c.mode() == FlightMode.HOLD and c.truths[-1].alt - HOME[2] > 4.5, PHASE_TIMEOUT, "5 m", c.state)
    v["refused"] = listener.command_long(vehicle.sysid, mav.MAV_CMD_DO_SET_MODE,
                                         mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0)
    with pytest.raises(OffboardError):
        c.offboard.start()    # MAVSDK itself: no setpoint set yet
    c.offboard.set_position_ned(PositionNedYaw(10.0, 0.0, -5.0, 0.0))
    c.offboard.start()
    m["position"] = sim_now(c)
    wait(lambda: _near(c, 10.0, 0.0, 5.0, 0.5), PHASE_TIMEOUT, "the position setpoint", c.state)
    m["velocity"] = sim_now(c)
    c.offboard.set_velocity_ned(VelocityNedYaw(0.0, 2.0, 0.0, 0.0))
    wait(lambda: ne(c.truths[-1])[1] > 12.0, PHASE_TIMEOUT, "12 m east at 2 m/s", c.state)
    m["capped"] = sim_now(c)
    c.param.set_param_float("MPC_XY_VEL_MAX", 1.5)
    c.offboard.set_velocity_ned(VelocityNedYaw(0.0, 4.0, 0.0, 0.0))
    # The capped leg: CAPPED_LEG m east from where the client's latest truth puts the vehicle once both are
    # sent. That truth lags the vehicle on a busy machine (at 10x, 0.1 s of wall time is 1 s of flight), and so
    # does the parameter's round trip, so only the leg's last CAPPED_WINDOW s are sure to be capped: up to
    # (CAPPED_LEG - 1.5 x CAPPED_WINDOW) / 2 = 7.75 s of flight (0.78 s of wall time) of lag still leave them so.
    east = ne(c.truths[-1])[1]
    wait(lambda: ne(c.truths[-1])[1] > east + CAPPED_LEG, PHASE_TIMEOUT, f"{CAPPED_LEG:g} m east, capped", c.state)
    m["stop"] = sim_now(c)
    c.offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
    time.sleep(0.3)
    closing = time.monotonic()
    c.close()
    return OffboardFlight(c, listener, m, v, closing, time.monotonic())


def _first(listener, since: float, predicate) -> float | None:
    return next((t for t, mm in listener.received if t >= since and predicate(mm)), None)


def _heartbeat(custom_mode: int):
    return lambda mm: mm.get_type() == "HEARTBEAT" and mm.custom_mode == custom_mode


def _last_before(listener, since: float, until: float, predicate) -> float | None:
    """Wall time of the last message after ``since`` and before ``until`` that matches ``predicate``."""
    return max((t for t, mm in listener.received if since <= t < until and predicate(mm)), default=None)


FAILSAFE_TEXTS = ("Failsafe: offboard setpoints lost: hold", "GCS Failsafe")
LOAD_LAG = 0.8     # s of wall time a busy machine may add to a link failsafe's upper bound (see the test)
AWAIT_LAND = 30.0  # s of wall time to wait for LAND and the texts; how soon they came is asserted after it


def _heard_since(listener, since: float) -> str:
    """What the listener heard after ``since`` (the modes of the heartbeats with the wall times each was first
    and last heard, and the texts): the failure message of a wait that timed out."""
    modes: dict[int, list[float]] = {}
    for t, mm in listener.received:
        if t >= since and mm.get_type() == "HEARTBEAT":
            modes.setdefault(mm.custom_mode, [t, t])[1] = t
    spans = ", ".join(f"mode {m:#x} {a - since:.2f}-{b - since:.2f} s" for m, (a, b) in modes.items())
    return f"heard after the close: {spans or 'no heartbeat'}; texts {_texts(listener, since)}"


def _texts(listener, since: float) -> list[str]:
    return [mm.text for mm in listener.messages("STATUSTEXT", since=since)]


@pytest.mark.timeout(120)
def test_offboard_setpoints_and_the_failsafes_when_they_stop(launch_vehicle, mavlink_client, protocol_kit):
    """OFFBOARD: DO_SET_MODE OFFBOARD before any setpoint is refused (TEMPORARILY_REJECTED); with MAVSDK's
    stream it is entered and the position setpoint (10 m north, 5 m up) is reached within 0.5 m; velocity
    2 m/s east is flown at 2 m/s (SPEED_TOL); 4 m/s east with MPC_XY_VEL_MAX = 1.5 m/s at 1.5 m/s (over the
    last CAPPED_WINDOW s of a CAPPED_LEG m leg); the altitude holds 5 m (ALT_TOL) throughout.

    Then the client is destroyed: its setpoints stop (while it is being destroyed, at 20 Hz until then), so
    0.5 s (below 2 Hz) + COM_OF_LOSS_T (1 s) later the vehicle leaves OFFBOARD for Hold (COM_OBL_RC_ACT 5),
    seen by a silent listener: 1.5 s, within 1.4 s after the destruction began and 1.7 s after it ended (one
    20 ms watch, the listener's lag); its heartbeats stop too, so COM_DL_LOSS_T (4 s, read back as 4) after
    the last one (once a wall second, so up to 1 s before) it lands (NAV_DLL_ACT 3, read back as 3): 2.9 s
    after the destruction began to 4.2 s after it ended. Each switch lies between the last heartbeat of the
    old mode and the first of the new one: the first new one comes after the switch, so it must be later
    than the earliest allowed switch; the last old one before it, so it must be earlier than the latest
    allowed. A busy machine that spaces the heartbeats out (0.1 s wall at 10x when quiet) cannot fail
    either check; a switch too early or too late still does. The upper bounds get LOAD_LAG (0.8 s) more:
    on a busy machine the vehicle reads the last setpoint late and the listener's thread stamps what it
    reads late (measured: the last OFFBOARD heartbeat 2.07 s after the destruction ended, with the suite's
    other worker and other sessions beside it, load 5). Both failsafes announce themselves (STATUSTEXT,
    waited for with the LAND heartbeat for up to AWAIT_LAND, 30 s of wall time: a
    load margin only, since how soon they came is what the bounds above assert)."""
    listener_port = protocol_kit.free_udp_port()
    listener = mavlink_client(listener_port, heartbeat=False)
    vehicle = launch_vehicle.start(
        speedup=SPEEDUP, params=PARAMS, args=["--flavour", "px4", "--home", HOME_ARG],
        mavlink=[f"udpout:127.0.0.1:{protocol_kit.free_udp_port()}", f"udpout:127.0.0.1:{listener_port}"])
    try:
        f = fly_offboard(vehicle, listener, protocol_kit)
        protocol_kit.wait_until(lambda: _first(listener, f.closing, _heartbeat(PX4_AUTO_LAND)) and
                                all(text in _texts(listener, f.closing) for text in FAILSAFE_TEXTS), AWAIT_LAND,
                                "LAND and both failsafe texts after the links' loss",
                                lambda: f"{_heard_since(listener, f.closing)}\n{vehicle.describe()}")
    except BaseException:
        print(vehicle.describe())
        raise
    c, m = f.client, f.marks
    assert f.values["refused"] is not None and f.values["refused"].result == mav.MAV_RESULT_TEMPORARILY_REJECTED
    assert FlightMode.OFFBOARD in c.modes_between(m["position"], m["stop"])
    free = cruise_speed(window(c, m["velocity"] + 1.5, m["capped"]))
    capped = cruise_speed(window(c, m["stop"] - CAPPED_WINDOW, m["stop"]))   # the leg's end (fly_offboard)
    assert free == pytest.approx(2.0, abs=SPEED_TOL), free
    assert capped == pytest.approx(1.5, abs=SPEED_TOL), capped
    for t in window(c, m["velocity"], m["stop"]):
        assert abs(t.alt - HOME[2] - 5.0) < ALT_TOL

    assert f.values["NAV_DLL_ACT"] == 3 and f.values["COM_DL_LOSS_T"] == 4
    assert _first(listener, f.closing - 0.2, _heartbeat(PX4_OFFBOARD)) is not None
    hold = _first(listener, f.closing, _heartbeat(PX4_AUTO_LOITER))
    land = _first(listener, f.closing, _heartbeat(PX4_AUTO_LAND))
    assert hold is not None and hold < land
    still_offboard = _last_before(listener, f.closing, hold, _heartbeat(PX4_OFFBOARD))
    still_hold = _last_before(listener, hold, land, _heartbeat(PX4_AUTO_LOITER))
    span = (f.closing, f.gone)
    assert hold - f.closing > 1.4 and still_offboard is not None and \
        still_offboard - f.gone < 1.7 + LOAD_LAG, (hold, still_offboard, span)
    assert land - f.closing > 2.9 and still_hold is not None and still_hold - f.gone < 4.2 + LOAD_LAG, \
        (land, still_hold, span)
    texts = _texts(listener, f.closing)
    assert all(text in texts for text in FAILSAFE_TEXTS), texts


# --- parameters -------------------------------------------------------------------------------------------
@pytest.mark.timeout(60)
def test_rc_loss_in_position_mode_returns(launch_vehicle, mavlink_client, protocol_kit):
    """NAV_RCL_ACT (default 2, Return): a pymavlink ground station takes off (NAV_TAKEOFF to 4 m), flies
    POSCTL on MANUAL_CONTROL sticks at 10 Hz (wall), then stops sending them: COM_RC_LOSS_T (0.5 s) after
    the last one, within 0.45-1.2 s (a 20 ms watch, the ground station's view), the vehicle switches to
    Return (AUTO.RTL), announced "Failsafe: manual control lost: return"; while sticks still came it stayed
    in POSCTL."""
    port = protocol_kit.free_udp_port()
    gcs = mavlink_client(port)
    vehicle = launch_vehicle.start(speedup=SPEEDUP, params=PARAMS, mavlink=[f"udpout:127.0.0.1:{port}"],
                                   args=["--flavour", "px4", "--home", HOME_ARG])
    sysid = vehicle.sysid

    def ack(command: int, *params: float) -> int:
        a = gcs.command_long(sysid, command, *params)
        assert a is not None, f"no COMMAND_ACK for {command}"
        return a.result

    protocol_kit.wait_until(lambda: (gcs.last("HEARTBEAT", sysid) is not None and
                                     gcs.last("HEARTBEAT", sysid).custom_mode == PX4_AUTO_LOITER and
                                     ack(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED),
                            PHASE_TIMEOUT, "armed in Hold", vehicle.describe, poll=0.5)
    assert ack(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, HOME[2] + 4.0) == \
        mav.MAV_RESULT_ACCEPTED
    protocol_kit.wait_until(lambda: gcs.relative_alt(sysid) > 3.5, PHASE_TIMEOUT, "4 m", vehicle.describe)

    def sticks() -> None:
        gcs.send(lambda m: m.manual_control_send(sysid, 0, 0, 500, 0, 0))

    sticks()
    assert ack(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 3, 0) == mav.MAV_RESULT_ACCEPTED
    end = time.monotonic() + 1.5
    while True:
        sticks()
        last = time.monotonic()   # the latest stick input sent
        if last > end:
            break
        time.sleep(0.1)
    assert gcs.last("HEARTBEAT", sysid).custom_mode == PX4_POSCTL
    protocol_kit.wait_until(lambda: gcs.last("HEARTBEAT", sysid).custom_mode == PX4_AUTO_RTL, 5.0,
                            "Return after the sticks stopped", vehicle.describe)
    texts = [(t, m.text) for t, m in gcs.received if m.get_type() == "STATUSTEXT" and t >= last]
    fired = next((t for t, text in texts if text == "Failsafe: manual control lost: return"), None)
    assert fired is not None and 0.45 < fired - last < 1.2, (fired and fired - last, texts)
