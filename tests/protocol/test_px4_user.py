"""The PX4 flavour as PX4 users meet it (issue 14): MAVSDK 4.1.0 (native binding, sync API) scripts of the
kind PX4's tutorials start from, run unmodified against ``vfc run --flavour px4`` with no ``--home``.

One flight at ``--speedup 10``, shared by the tests of this module; every flight test judges the vehicle's
logged truth (the run's MCAP log, ``/vehicle/state``, read with ``logs.read`` after the run), not only what
MAVSDK returned:

* the vehicle boots at PX4 SITL's home (PX4_HOME_LAT/LON/ALT: 47.397742, 8.545594, 488 m);
* a mission whose first waypoint is 16 000 km away (ArduPilot's CMAC field) is stored but cannot be
  started, as PX4 1.15's navigator and commander say: "First waypoint too far away: ...m, 900 max" and
  "Switching to Mission is currently not available", and the vehicle stays on the ground;
* MAVSDK's geofence upload of an inclusion polygon plus a zero-radius circle at 0,0 is accepted;
* offboard from the ground: arm, stream a position setpoint at 0,0,0, start OFFBOARD, then 5 m up and a
  10 m square: flown (PX4 takes off in OFFBOARD on a setpoint above the vehicle);
* ``action.do_orbit``: a 10 m orbit at 2 m/s around home, front to the centre, clockwise.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
from mavsdk.plugins.action.action import OrbitYawBehavior
from mavsdk.plugins.geofence.geofence import (
    Circle,
    FenceType,
    Geofence,
    GeofenceData,
    GeofenceError,
    GeofenceResult,
    Point,
    Polygon,
)
from mavsdk.plugins.mission.mission import MissionError, MissionPlan
from mavsdk.plugins.mission.mission import MissionItem as PlanItem
from mavsdk.plugins.offboard.offboard import PositionNedYaw
from mavsdk.plugins.telemetry.telemetry import FlightMode
from test_mavsdk import geo_of
from test_px4_mavsdk import PHASE_TIMEOUT, Px4Client, _start_client, sim_now

import logs
from sim.geodesy import Home, distance_m
from vfc.mission.feasibility import great_circle_m
from vfc.testing.client import MavlinkClient

pytestmark = pytest.mark.protocol

SPEEDUP = 10
PX4_HOME = (47.397742, 8.545594, 488.0)         # PX4 SITL's PX4_HOME_LAT, PX4_HOME_LON, PX4_HOME_ALT
PX4_HOME_GEO = Home(*PX4_HOME)
CMAC = (-35.363261, 149.165230)                  # ArduPilot SITL's home: 16 000 km from PX4's
OFFBOARD_ALT = 5.0                               # m: the offboard climb
SQUARE = ((10.0, 0.0), (10.0, 10.0), (0.0, 10.0), (0.0, 0.0))   # (north, east) m: the offboard square
ORBIT_RADIUS = 10.0                              # m
ORBIT_SPEED = 2.0                                # m/s
ORBIT_WATCH = 35.0                               # s of simulated time the orbit is watched (> one turn: 31 s)

# --- tolerances ---------------------------------------------------------------------------------------
CORNER_TOL = 0.6      # m: the truth comes this close to each corner of the square (the wait's 0.5 m + noise)
# m: the truth's distance from the square's edges while flying it: each next corner is sent once the truth is
# within 0.5 m of the last, so the turn is flown with the speed carried into it (measured 1.3 m)
TRACK_TOL = 1.8
ALT_TOL = 0.6         # m: the truth's altitude on the square and the orbit vs the altitude asked for
# m: the truth's distance from the orbit's centre: the vehicle circles its estimate of the centre, so the
# estimator's horizontal error (GPS) is in it; measured 9.5-10.6 m
RADIUS_TOL = 1.0
SPEED_TOL = 0.3       # m/s: the truth's horizontal speed on the orbit vs the speed asked for
YAW_TOL = 10.0        # deg: the truth's heading vs the direction to the centre


def _near_ne(c: Px4Client, north: float, east: float, alt: float, tol: float) -> bool:
    t = c.truths[-1]
    lat, lon = geo_of(PX4_HOME_GEO, north, east)
    return distance_m(lat, lon, t.lat, t.lon) < tol and abs(t.alt - PX4_HOME[2] - alt) < tol


def _upload_fence(gcs: MavlinkClient, corners: list[tuple[float, float]], timeout: float = 10.0) -> int:
    """Upload what MAVSDK would send for the polygon plus the zero circle (MAVLink's fence protocol, with
    pymavlink): the MISSION_ACK type the vehicle answers (-1: none within ``timeout`` s of wall time)."""
    m = gcs.mavlink
    items = [(m.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, len(corners), lat, lon) for lat, lon in corners]
    items.append((m.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, 0.0, 0.0, 0.0))
    fence = m.MAV_MISSION_TYPE_FENCE
    start = time.monotonic()
    gcs.send(lambda mav: mav.mission_count_send(1, 1, len(items), fence))
    sent: set[int] = set()
    while time.monotonic() < start + timeout:
        for ack in gcs.messages("MISSION_ACK", 1, start):
            if ack.mission_type == fence:
                return int(ack.type)
        for req in gcs.messages("MISSION_REQUEST_INT", 1, start) + gcs.messages("MISSION_REQUEST", 1, start):
            if req.mission_type == fence and req.seq not in sent and req.seq < len(items):
                sent.add(req.seq)
                cmd, p1, lat, lon = items[req.seq]
                gcs.send(lambda mav, q=req.seq, cmd=cmd, p1=p1, lat=lat, lon=lon: mav.mission_item_int_send(
                    1, 1, q, m.MAV_FRAME_GLOBAL, cmd, 0, 1, p1, 0, 0, 0, round(lat * 1e7), round(lon * 1e7), 0.0,
                    fence))
        time.sleep(0.02)
    return -1


def fly(c: Px4Client, gcs: MavlinkClient, kit) -> tuple[dict[str, float], dict[str, object]]:
    """The flight of the module docstring: the simulated time of each step and what MAVSDK returned."""
    m: dict[str, float] = {}
    v: dict[str, object] = {}
    wait = kit.wait_until
    wait(lambda: c.ready() and c.truths and c.mode() == FlightMode.HOLD, PHASE_TIMEOUT,
         "health_all_ok, is_armable, the truth and the boot into Hold", c.state)
    v["home"] = c.telemetry.home()
    v["RTL_RETURN_ALT"] = c.param.get_param_float("RTL_RETURN_ALT")
    v["MPC_XY_CRUISE"] = c.param.get_param_float("MPC_XY_CRUISE")

    # A mission planned at ArduPilot's home: stored, not startable.
    far = PlanItem(latitude_deg=CMAC[0], longitude_deg=CMAC[1], relative_altitude_m=10.0, speed_m_s=5.0,
                   is_fly_through=True, acceptance_radius_m=3.0, yaw_deg=float("nan"))
    m["far_mission"] = sim_now(c)
    c.mission.upload_mission(MissionPlan([far]))
    try:
        c.mission.start_mission()
        v["far_start"] = "started"
    except MissionError as err:
        v["far_start"] = err.result
    wait(lambda: any("currently not available" in t for t in c.text_lines()), PHASE_TIMEOUT,
         "the refusal's STATUSTEXT", c.state)
    time.sleep(0.3)
    m["far_mission_end"] = sim_now(c)
    v["far_texts"] = c.text_lines()
    v["far_armed"] = c.telemetry.armed()

    # The geofence as MAVSDK users send "no circle": an inclusion polygon and a zero-radius circle at 0,0.
    corners = [geo_of(PX4_HOME_GEO, n, e) for n, e in ((-200, -200), (-200, 200), (200, 200), (200, -200))]
    fence = GeofenceData([Polygon([Point(lat, lon) for lat, lon in corners], FenceType.INCLUSION)],
                         [Circle(Point(0.0, 0.0), 0.0, FenceType.INCLUSION)])
    try:
        Geofence(c.system).upload_geofence(fence)
        v["mavsdk_fence"] = "uploaded"
    except GeofenceError as err:
        v["mavsdk_fence"] = err.result
    v["fence_ack"] = _upload_fence(gcs, corners)

    # Offboard from the ground.
    c.action.arm()
    c.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 0.0))
    c.offboard.start()
    m["offboard"] = sim_now(c)
    c.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -OFFBOARD_ALT, 0.0))
    wait(lambda: _near_ne(c, 0.0, 0.0, OFFBOARD_ALT, 0.5), PHASE_TIMEOUT, "the offboard climb to 5 m", c.state)
    m["square"] = sim_now(c)
    for i, (n, e) in enumerate(SQUARE):
        c.offboard.set_position_ned(PositionNedYaw(n, e, -OFFBOARD_ALT, 0.0))
        wait(lambda n=n, e=e: _near_ne(c, n, e, OFFBOARD_ALT, 0.5), PHASE_TIMEOUT, f"square corner {i}", c.state)
        m[f"corner{i}"] = sim_now(c)
    v["offboard_mode"] = c.mode()
    c.offboard.stop()
    wait(lambda: c.mode() == FlightMode.HOLD, PHASE_TIMEOUT, "Hold after offboard.stop", c.state)

    # Orbit around home, 5 m up.
    m["orbit"] = sim_now(c)
    c.action.do_orbit(ORBIT_RADIUS, ORBIT_SPEED, OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER,
                      PX4_HOME[0], PX4_HOME[1], PX4_HOME[2] + OFFBOARD_ALT)
    v["orbit_mode"] = c.mode()
    wait(lambda: sim_now(c) > m["orbit"] + ORBIT_WATCH + 15.0, 3 * PHASE_TIMEOUT, "the orbit", c.state)
    m["orbit_end"] = sim_now(c)
    c.action.hold()
    c.action.land()
    wait(lambda: not c.telemetry.armed(), PHASE_TIMEOUT, "the landing and disarm", c.state)
    m["end"] = sim_now(c)
    return m, v


def logged_flight(launcher, log_dir: Path, fly_with, links: int = 1):
    """Start ``vfc run --flavour px4`` logging into ``log_dir``, fly ``fly_with(client, vehicle)`` with a
    MAVSDK client, stop the vehicle and return (what ``fly_with`` returned, the run's log)."""
    vehicle = launcher.start(speedup=SPEEDUP, links=links, args=["--flavour", "px4", "--log-dir", str(log_dir)])
    c = _start_client(vehicle)
    try:
        result = fly_with(c, vehicle)
    except Exception as err:
        print(vehicle.describe())
        raise AssertionError(f"{err}\n{c.state()}") from err
    finally:
        c.close()
        vehicle.stop()
    (path,) = sorted(Path(log_dir).glob("*.mcap"))
    return result, logs.read(path)


def _fly_with_gcs(c: Px4Client, vehicle, kit):
    gcs = MavlinkClient(vehicle.ports[1])
    try:
        return fly(c, gcs, kit)
    finally:
        gcs.close()


@pytest.fixture(scope="module")
def flight(launch_vehicle_module, protocol_kit, tmp_path_factory):
    """The flight: (marks, MAVSDK values, the log read after the run)."""
    (marks, values), log = logged_flight(launch_vehicle_module, tmp_path_factory.mktemp("px4_user_logs"),
                                         lambda c, vehicle: _fly_with_gcs(c, vehicle, protocol_kit), links=2)
    return marks, values, log


def window(log, topic: str, start: float, end: float) -> dict[str, np.ndarray]:
    """The samples of numeric channel ``topic`` with ``start`` <= t <= ``end`` (simulated seconds)."""
    s = log.series(topic)
    keep = (s["t"] >= start) & (s["t"] <= end)
    return {k: a[keep] for k, a in s.items()}


def _truth(log, start: float, end: float) -> dict[str, np.ndarray]:
    return window(log, "/vehicle/state", start, end)


@pytest.mark.timeout(240)
def test_boots_at_px4_sitl_home(flight):
    """No --home: MAVSDK's home and the log's resolved home are PX4 SITL's (1e-7 deg, 1 cm), not CMAC."""
    _, v, log = flight
    home = v["home"]
    assert abs(home.latitude_deg - PX4_HOME[0]) <= 1e-7 and abs(home.longitude_deg - PX4_HOME[1]) <= 1e-7
    assert home.absolute_altitude_m == pytest.approx(PX4_HOME[2], abs=0.01)
    assert log.run["home_resolved"] == pytest.approx(list(PX4_HOME), abs=1e-7)


@pytest.mark.timeout(240)
def test_px4_defaults(flight):
    """PX4's defaults through MAVSDK's param plugin: RTL_RETURN_ALT 60 m (ArduCopter's RTL_ALT is 15 m),
    MPC_XY_CRUISE 5 m/s; the run's logged parameters hold the setting the vehicle flies (RTL_ALT 6000 cm)."""
    _, v, log = flight
    assert v["RTL_RETURN_ALT"] == pytest.approx(60.0) and v["MPC_XY_CRUISE"] == pytest.approx(5.0)
    assert log.params["RTL_ALT"] == pytest.approx(6000.0)


@pytest.mark.timeout(240)
def test_first_waypoint_too_far_is_refused(flight):
    """PX4 1.15 FeasibilityChecker::checkHorizontalDistanceToFirstWaypoint (MIS_DIST_1WP 900 m) and
    Commander::printRejectMode: the upload is stored, start_mission is refused (MAVSDK raises), both
    STATUSTEXTs say so in PX4's words with the distance in whole metres, and the truth never leaves the
    ground (the vehicle does not arm)."""
    m, v, log = flight
    assert v["far_start"] != "started", v["far_start"]
    dist = int(great_circle_m(PX4_HOME[0], PX4_HOME[1], *CMAC))
    texts = v["far_texts"]
    said = [t for t in texts if t.startswith("First waypoint too far away: ")]
    assert said, texts
    got = int(said[0].split(": ")[1].split("m,")[0])
    assert abs(got - dist) <= dist * 1e-3 and said[0].endswith("m, 900 max\t"), said
    assert "Switching to Mission is currently not available\t" in texts, texts
    assert not [t for t in texts if t.startswith("DO_SET_MODE") or t.startswith("MISSION_START")], texts
    assert v["far_armed"] is False
    t = _truth(log, m["far_mission"], m["far_mission_end"])
    assert len(t["t"]) > 10 and float(np.max(t["z"])) < 0.2


@pytest.mark.timeout(240)
def test_geofence_with_zero_radius_circle_is_accepted(flight):
    """The fence MAVSDK users are told to send for "no circle" (an inclusion polygon plus an inclusion circle
    of radius 0 at 0,0), uploaded item by item with pymavlink, is accepted (MAV_MISSION_ACCEPTED) as PX4
    accepts it (the zero circle contains nothing; a point is allowed inside any inclusion zone, so it changes
    nothing): the offboard flight inside the polygon then logs no fence breach. MAVSDK 4.1's own
    upload_geofence refuses that fence before sending anything (INVALID_ARGUMENT, client-side): pinned here,
    so a MAVSDK that sends it shows up."""
    _, v, log = flight
    assert v["fence_ack"] == 0, v["fence_ack"]   # MAV_MISSION_ACCEPTED
    assert v["mavsdk_fence"] in ("uploaded", GeofenceResult.INVALID_ARGUMENT), v["mavsdk_fence"]
    assert not [e for e in log.events if "fence" in str(e).lower() and "breach" in str(e).lower()]


def _segment_distance(p: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
    ax, ay = a
    bx, by = b
    dx, dy = bx - ax, by - ay
    k = max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / (dx * dx + dy * dy)))
    return math.hypot(p[0] - ax - k * dx, p[1] - ay - k * dy)


@pytest.mark.timeout(240)
def test_offboard_from_the_ground_flies_the_square(flight):
    """The truth climbs from the ground in OFFBOARD to 5 m (ALT_TOL), passes within CORNER_TOL of every
    corner of the 10 m square, keeps within TRACK_TOL of its edges and ALT_TOL of 5 m while flying it, and
    MAVSDK reports Offboard throughout."""
    m, v, log = flight
    assert v["offboard_mode"] == FlightMode.OFFBOARD
    check_square(log, m)


def check_square(log, m: dict[str, float]) -> None:
    """The truth of the offboard square (marks "offboard", "square", "corner3") against the tolerances above
    (shared with tests/protocol/test_px4_grpc.py)."""
    start = _truth(log, m["offboard"] - 0.5, m["offboard"])
    assert len(start["z"]) and float(np.max(start["z"])) < 0.2   # on the ground when OFFBOARD started
    sq = _truth(log, m["square"], m["corner3"])
    north, east, up = sq["y"], sq["x"], sq["z"]
    assert len(north) > 50
    assert float(np.max(np.abs(up - OFFBOARD_ALT))) < ALT_TOL, (float(up.min()), float(up.max()))
    for n, e in SQUARE:
        assert float(np.min(np.hypot(north - n, east - e))) < CORNER_TOL, (n, e)
    path = [(0.0, 0.0), *SQUARE]
    worst = max(min(_segment_distance((a, b), path[i], path[i + 1]) for i in range(len(path) - 1))
                for a, b in zip(north, east))
    assert worst < TRACK_TOL, worst


@pytest.mark.timeout(240)
def test_orbit_radius_speed_heading(flight):
    """action.do_orbit(10 m, 2 m/s, front to centre, around home at 5 m): once on the circle, the truth keeps
    RADIUS_TOL of 10 m from home, ALT_TOL of 5 m, SPEED_TOL of 2 m/s, goes round clockwise (its bearing from
    the centre decreasing, counter-clockwise positive in ENU) more than once, and faces the centre
    (YAW_TOL). MAVSDK's do_orbit returned without error."""
    m, _, log = flight
    check_orbit(log, m)


def check_orbit(log, m: dict[str, float]) -> None:
    """The truth of the orbit (marks "orbit", "orbit_end") against the tolerances above (shared with
    tests/protocol/test_px4_grpc.py)."""
    s = _truth(log, m["orbit"], m["orbit_end"])
    r = np.hypot(s["x"], s["y"])
    on = np.nonzero(np.abs(r - ORBIT_RADIUS) < RADIUS_TOL / 2)[0]
    assert len(on), float(r.max())
    first = int(on[0])
    t0 = s["t"][first] + 3.0   # settled on the circle (the speed ramps up)
    keep = (s["t"] >= t0) & (s["t"] <= t0 + ORBIT_WATCH)
    x, y, z, vx, vy, yaw = (s[k][keep] for k in ("x", "y", "z", "vx", "vy", "yaw"))
    assert len(x) > 100
    radius = np.hypot(x, y)
    assert float(np.max(np.abs(radius - ORBIT_RADIUS))) < RADIUS_TOL, (float(radius.min()), float(radius.max()))
    assert float(np.max(np.abs(z - OFFBOARD_ALT))) < ALT_TOL
    speed = np.hypot(vx, vy)
    assert float(np.max(np.abs(speed - ORBIT_SPEED))) < SPEED_TOL, (float(speed.min()), float(speed.max()))
    bearing = np.unwrap(np.arctan2(y, x))
    assert bearing[-1] - bearing[0] < -2 * math.pi, bearing[-1] - bearing[0]   # clockwise, over a full turn
    to_center = np.arctan2(-y, -x)
    err = np.degrees(np.abs((yaw - to_center + math.pi) % (2 * math.pi) - math.pi))
    assert float(np.max(err)) < YAW_TOL, float(np.max(err))
