"""MAVSDK 4.1.0 (the native ctypes binding from PyPI, sync API) flies ``vfc run`` over UDP on 127.0.0.1.

One flight per speedup (``--speedup 5`` and ``--speedup 20``), shared by the tests of this module: MAVSDK
connects as a ground station, waits for the autopilot and for health (global position, home, armable),
arms, takes off with ``action.takeoff()``, uploads a 20 m square with ``mission_raw`` (item 0 = home, as
ArduPilot numbers missions), starts it, watches the progress until every item is reached, returns to
launch and waits for the disarm. Throughout, MAVSDK's telemetry is held against the truth of the flight:
the vehicle sends the simulator's true state as HIL_STATE_QUATERNION on request (what
``telemetry.ground_truth()`` reads), which this test receives through ``mavlink_direct``. The vehicle flies
on its estimator (the default), so the tolerances are the estimator's error plus the time between the
paired samples.

Where MAVSDK cannot work against an ArduPilot-numbered vehicle, a test pins the behaviour down (the
high-level ``mission`` plugin loses the first waypoint and cannot download; ``import_mission_planner_mission``
adds a second home item), so a change on either side shows up here.
"""

from __future__ import annotations

import bisect
import json
import math
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk, log_subscribe, log_unsubscribe
from mavsdk.autopilot import Autopilot
from mavsdk.plugins.action.action import Action
from mavsdk.plugins.mavlink_direct.mavlink_direct import MavlinkDirect
from mavsdk.plugins.mission.mission import Mission, MissionError, MissionPlan, MissionResult
from mavsdk.plugins.mission.mission import MissionItem as PlanItem
from mavsdk.plugins.mission_raw.mission_raw import MissionItem, MissionRaw
from mavsdk.plugins.telemetry.telemetry import FlightMode, LandedState, Telemetry
from mavsdk.vehicle import Vehicle
from pymavlink.dialects.v20 import ardupilotmega as mav

from sim.geodesy import Home, LocalTangentPlane, distance_m
from vfc.mission import Cmd, Frame, save_plan, save_wpl
from vfc.mission import Mission as VfcMission
from vfc.mission import MissionItem as VfcItem

pytestmark = pytest.mark.protocol

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "mavsdk_mission.py"

HOME = (-35.363261, 149.165230, 584.0, 353.0)      # lat, lon, alt AMSL, heading: passed as --home
HOME_ARG = ",".join(f"{v}" for v in HOME)
TAKEOFF_ALT = 10.0                                  # m above home
SQUARE = ((20.0, 0.0), (20.0, 20.0), (0.0, 20.0), (0.0, 0.0))   # (north, east) m from home
# A shorter return than the defaults (15 m, 5 s hover) keeps the flight brief; nothing else is changed.
# The GCS failsafe on (ArduCopter's default is off), counting MAVSDK's heartbeats: a MAVSDK ground station
# is system 245, and ArduPilot counts only SYSID_MYGCS's (GCS_Common.cpp handle_heartbeat).
PARAMS = {"RTL_ALT": 1000, "RTL_LOIT_TIME": 1000, "FS_GCS_ENABLE": 1, "SYSID_MYGCS": 245}
TRUTH_RATE = 50.0                                   # Hz of simulated time: HIL_STATE_QUATERNION (the truth)
TELEMETRY_RATE = 10.0                               # Hz of simulated time: the position and attitude compared
FS_GCS_TIMEOUT = 5.0                                # the vehicle's default [s]
CONNECT_TIMEOUT = 20.0                              # s of wall time for the first heartbeat
PHASE_TIMEOUT = 60.0                                # s of wall time for any one phase of the flight

# --- tolerances (each assert names the one it uses) ------------------------------------------------------
HORIZONTAL_TOL = 1.5      # m: estimator error + one truth period of motion at 5 m/s (0.1 m); measured 0.5 m
VERTICAL_TOL = 1.0        # m: baro/GPS blend error + one period of a 2.5 m/s climb
ATTITUDE_TOL = 3.0        # deg: roll and pitch, estimate vs truth at the same simulated time; measured 1.3
YAW_TOL = 5.0             # deg: the magnetometer-aided heading; measured 2.7
ITEM_RADIUS = 2.5         # m: WPNAV_RADIUS (2 m) + estimator error: the truth passes this close to each item
HOME_TOL_DEG = 1e-7       # HOME_POSITION carries 1e-7 deg
LANDING_TOL = 1.5         # m from home after the RTL (truth)


def local_ne(home: Home, lat: float, lon: float) -> tuple[float, float]:
    """(north, east) metres of a point from ``home`` (exact WGS-84 local tangent plane)."""
    e, n, _ = LocalTangentPlane(home).enu_from_geodetic(lat, lon, home.alt_m)
    return n, e


def geo_of(home: Home, north: float, east: float) -> tuple[float, float]:
    """(lat, lon) of a point ``north``, ``east`` metres from ``home``."""
    lat, lon, _ = LocalTangentPlane(home).geodetic_from_enu(east, north, 0.0)
    return lat, lon


def angle_diff_deg(a: float, b: float) -> float:
    """|a - b| wrapped to [0, 180] degrees."""
    return abs((a - b + 180.0) % 360.0 - 180.0)


def interpolate(a: Truth, b: Truth, t: float) -> Truth:
    """The truth at ``t`` between samples ``a`` and ``b`` (linear; angles along the short way round)."""
    f = (t - a.time) / (b.time - a.time) if b.time > a.time else 0.0

    def ang(x: float, y: float) -> float:
        return x + f * ((y - x + 180.0) % 360.0 - 180.0)

    return Truth(t, a.lat + f * (b.lat - a.lat), a.lon + f * (b.lon - a.lon), a.alt + f * (b.alt - a.alt),
                 ang(a.roll, b.roll), ang(a.pitch, b.pitch), ang(a.yaw, b.yaw))


@dataclass(frozen=True, slots=True)
class Truth:
    """One HIL_STATE_QUATERNION: simulated time [s], WGS-84 position, ZYX Euler angles FRD->NED [deg]."""

    time: float
    lat: float
    lon: float
    alt: float
    roll: float
    pitch: float
    yaw: float

    @staticmethod
    def from_json(text: str) -> Truth:
        """Decode the JSON MAVSDK's ``mavlink_direct`` hands over."""
        f = json.loads(text)
        w, x, y, z = f["attitude_quaternion"]
        roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
        yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        return Truth(f["time_usec"] * 1e-6, f["lat"] * 1e-7, f["lon"] * 1e-7, f["alt"] * 1e-3,
                     math.degrees(roll), math.degrees(pitch), math.degrees(yaw))


class Client:
    """A MAVSDK ground station with every callback recording into lists (MAVSDK calls them on its own
    thread; list appends are atomic). ``close()`` destroys it (its heartbeats stop)."""

    def __init__(self, url: str, timeout: float = CONNECT_TIMEOUT) -> None:
        self.logs: list[tuple[int, str, str]] = []
        log_subscribe(self._log)
        self.mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        result = self.mavsdk.add_any_connection(url)
        assert result == ConnectionResult.SUCCESS, f"add_any_connection({url}) -> {result!r}"
        self.t0 = time.monotonic()
        system = self.mavsdk.first_autopilot(timeout)
        assert system is not None, f"no autopilot heard on {url} within {timeout} s"
        self.system = system
        self.connect_s = time.monotonic() - self.t0
        self.telemetry = Telemetry(system)
        self.action = Action(system)
        self.mission_raw = MissionRaw(system)
        self.direct = MavlinkDirect(system)
        self.lock = threading.Lock()
        self.texts: list[tuple[float, str]] = []
        self.modes: list[FlightMode] = []
        self.armed: list[bool] = []
        self.progress: list[tuple[int, int]] = []
        self.truths: list[Truth] = []
        self.positions: list[tuple[object, Truth | None]] = []   # (MAVSDK position, the latest truth then)
        self.attitudes: list[object] = []
        self.batteries: list[object] = []
        t = self.telemetry
        t.subscribe_status_text(lambda s, _: self.texts.append((self.wall(), s.text)))
        t.subscribe_flight_mode(lambda m, _: self._change(self.modes, FlightMode(m)))
        t.subscribe_armed(lambda a, _: self._change(self.armed, bool(a)))
        t.subscribe_battery(lambda b, _: self.batteries.append(b))
        t.subscribe_attitude_euler(lambda a, _: self.attitudes.append(a))
        t.subscribe_position(lambda p, _: self.positions.append((p, self.truths[-1] if self.truths else None)))
        self.mission_raw.subscribe_mission_progress(lambda p, _: self.progress.append((p.current, p.total)))
        self.direct.subscribe_message("HIL_STATE_QUATERNION",
                                      lambda m, _: self.truths.append(Truth.from_json(m.fields_json)))

    def _log(self, level, message, file, line) -> bool:
        self.logs.append((int(level), message.decode() if isinstance(message, bytes) else str(message),
                          f"{file}:{line}"))
        return True   # keep MAVSDK's own console output out of the test log

    @staticmethod
    def _change(log: list, value) -> None:
        if not log or log[-1] != value:
            log.append(value)

    def wall(self) -> float:
        """Seconds since connecting."""
        return time.monotonic() - self.t0

    def ready(self) -> bool:
        """Healthy and armable. ``health_all_ok()`` leaves out ``is_armable`` (SYS_STATUS' PREARM_CHECK bit):
        it turns true with the GPS fix, seconds before the attitude estimate lets the vehicle arm."""
        return self.telemetry.health_all_ok() and self.telemetry.health().is_armable

    def text_lines(self) -> list[str]:
        """Every STATUSTEXT so far."""
        return [t for _, t in self.texts]

    def state(self) -> str:
        """What MAVSDK sees now (for failure messages)."""
        t = self.telemetry
        return (f"mode {FlightMode(t.flight_mode()).name}, armed {t.armed()}, {t.position()}, "
                f"progress {self.progress[-3:]}, texts {self.text_lines()[-8:]}")

    def close(self) -> None:
        """Destroy the MAVSDK instance (its heartbeats stop) and release the log callback."""
        self.mavsdk.destroy()
        log_unsubscribe()


def raw_item(seq: int, lat: float, lon: float, alt: float, frame: int, current: int = 0,
             command: int = Cmd.NAV_WAYPOINT) -> MissionItem:
    """A MISSION_ITEM_INT-shaped item for ``mission_raw``."""
    return MissionItem(seq, frame, command, current, 1, 0.0, 0.0, 0.0, 0.0, round(lat * 1e7), round(lon * 1e7),
                       alt, mav.MAV_MISSION_TYPE_MISSION)


def square_mission(home: Home) -> list[MissionItem]:
    """Home at seq 0 (absolute altitude, ArduPilot's home item), then the square at TAKEOFF_ALT, the first
    real item marked current (MAVSDK refuses an upload without exactly one)."""
    items = [raw_item(0, home.lat_deg, home.lon_deg, home.alt_m, Frame.GLOBAL_INT)]
    for i, (n, e) in enumerate(SQUARE, start=1):
        lat, lon = geo_of(home, n, e)
        items.append(raw_item(i, lat, lon, TAKEOFF_ALT, Frame.GLOBAL_RELATIVE_ALT_INT, current=int(i == 1)))
    return items


@dataclass
class FlightRecord:
    """What one MAVSDK flight left behind (the tests assert on it)."""

    speedup: float
    client: Client
    vehicle: object
    home: Home
    autopilot: Autopilot
    vehicle_type: Vehicle
    sysid: int
    health_before_arm: object
    armable_before_arm: bool
    home_reported: object
    before_arm: tuple[FlightMode, bool]     # flight mode and armed, polled just before arming
    downloaded: list[MissionItem]
    wall: dict[str, float] = field(default_factory=dict)
    sim_span: float = 0.0      # simulated seconds from the first to the last truth sample
    wall_span: float = 0.0     # wall seconds over the same span


def fly(vehicle, speedup: float, kit) -> FlightRecord:
    """The MAVSDK flight of the module docstring, against a started ``vehicle``."""
    home = Home(HOME[0], HOME[1], HOME[2])
    c = Client(f"udpin://127.0.0.1:{vehicle.port}")
    wait = kit.wait_until
    wall: dict[str, float] = {"connect": c.connect_s}
    t = c.telemetry
    wait(c.ready, PHASE_TIMEOUT, "health_all_ok and is_armable", c.state)
    wall["healthy"] = c.wall()
    health, armable = t.health(), t.health().is_armable
    home_reported = t.home()
    before_arm = (FlightMode(t.flight_mode()), bool(t.armed()))
    t.set_rate_ground_truth(TRUTH_RATE)
    t.set_rate_position(TELEMETRY_RATE)
    t.set_rate_attitude_euler(TELEMETRY_RATE)
    wait(lambda: c.truths, PHASE_TIMEOUT, "the first HIL_STATE_QUATERNION", c.state)
    truth_start = (c.truths[-1].time, time.monotonic())

    c.action.set_takeoff_altitude(TAKEOFF_ALT)
    c.action.arm()
    c.action.takeoff()
    wait(lambda: c.truths[-1].alt - home.alt_m > TAKEOFF_ALT - 0.5, PHASE_TIMEOUT, "the takeoff altitude",
         c.state)
    wall["airborne"] = c.wall()

    items = square_mission(home)
    c.mission_raw.upload_mission(items)
    downloaded = c.mission_raw.download_mission()
    c.mission_raw.start_mission()
    total = len(items)
    wait(lambda: c.progress and c.progress[-1] == (total, total), PHASE_TIMEOUT,
         f"mission progress ({total}, {total})", c.state)
    wall["mission_done"] = c.wall()

    c.action.return_to_launch()
    wait(lambda: c.armed and c.armed[-1] is False, PHASE_TIMEOUT, "the disarm after RTL", c.state)
    wait(lambda: t.landed_state() == LandedState.ON_GROUND, PHASE_TIMEOUT, "landed state ON_GROUND", c.state)
    wall["disarmed"] = c.wall()
    truth_end = (c.truths[-1].time, time.monotonic())
    return FlightRecord(speedup, c, vehicle, home, c.system.autopilot_type(), c.system.vehicle_type(),
                        c.system.get_system_id(), health, armable, home_reported, before_arm, downloaded, wall,
                        truth_end[0] - truth_start[0], truth_end[1] - truth_start[1])


@pytest.fixture(scope="module", params=[5, 20], ids=lambda s: f"x{s}")
def flight(request, launch_vehicle_module, protocol_kit):
    """One MAVSDK flight of the square at ``--speedup 5`` and one at ``--speedup 20``."""
    vehicle = launch_vehicle_module.start(speedup=request.param, params=PARAMS, args=["--home", HOME_ARG])
    try:
        record = fly(vehicle, request.param, protocol_kit)
    except BaseException:
        print(vehicle.describe())
        raise
    yield record
    record.client.close()
    vehicle.stop()


# --- the flight -------------------------------------------------------------------------------------------
@pytest.mark.timeout(120)
def test_connects_to_an_ardupilot_copter(flight):
    """MAVSDK finds the autopilot and recognises ArduPilot and a multicopter (from HEARTBEAT type/autopilot)."""
    assert flight.autopilot == Autopilot.ARDUPILOT
    assert flight.vehicle_type == Vehicle.MULTICOPTER
    assert flight.sysid == 1
    assert flight.client.system.is_connected()


@pytest.mark.timeout(60)
def test_health_is_ok_before_arming(flight):
    """SYS_STATUS health bits and HOME_POSITION make MAVSDK's health all true before arming, and the home it
    reports is the ``--home`` the vehicle was started with (to HOME_TOL_DEG, 1 cm in altitude)."""
    h = flight.health_before_arm
    assert h.is_global_position_ok and h.is_local_position_ok and h.is_home_position_ok, h
    assert flight.armable_before_arm, h
    assert h.is_gyrometer_calibration_ok and h.is_accelerometer_calibration_ok
    assert h.is_magnetometer_calibration_ok
    home = flight.home_reported
    assert abs(home.latitude_deg - HOME[0]) <= HOME_TOL_DEG and abs(home.longitude_deg - HOME[1]) <= HOME_TOL_DEG
    assert home.absolute_altitude_m == pytest.approx(HOME[2], abs=0.01)
    assert home.relative_altitude_m == pytest.approx(0.0, abs=0.01)


@pytest.mark.timeout(60)
def test_position_matches_the_truth(flight):
    """Every GLOBAL_POSITION_INT MAVSDK decoded is within HORIZONTAL_TOL / VERTICAL_TOL of the true position
    received just before it; relative altitude = absolute - home altitude (1 cm, the wire's mm; home is the
    boot home until arming re-sets it)."""
    pairs = [(p, tr) for p, tr in flight.client.positions if tr is not None]
    assert len(pairs) > 50, f"only {len(pairs)} position samples paired with the truth"
    worst_h = worst_v = 0.0
    homes = (HOME[2], flight.client.telemetry.home().absolute_altitude_m)   # boot home, home set at arming
    for p, tr in pairs:
        worst_h = max(worst_h, distance_m(p.latitude_deg, p.longitude_deg, tr.lat, tr.lon))
        worst_v = max(worst_v, abs(p.absolute_altitude_m - tr.alt))
        assert min(abs(p.relative_altitude_m - (p.absolute_altitude_m - h)) for h in homes) < 0.01, p
    assert worst_h < HORIZONTAL_TOL, f"horizontal error up to {worst_h:.2f} m (tolerance {HORIZONTAL_TOL} m)"
    assert worst_v < VERTICAL_TOL, f"vertical error up to {worst_v:.2f} m (tolerance {VERTICAL_TOL} m)"
    top = max(p.relative_altitude_m for p, _ in pairs)
    assert top == pytest.approx(TAKEOFF_ALT, abs=1.0), f"highest reported altitude {top:.2f} m"


@pytest.mark.timeout(60)
def test_attitude_matches_the_truth(flight):
    """ATTITUDE as MAVSDK decodes it (NED/FRD, degrees) matches the true attitude at its timestamp (the truth
    interpolated between its two neighbours, TRUTH_RATE apart) to ATTITUDE_TOL in roll and pitch and YAW_TOL
    in yaw; the true heading on the ground is the --home heading (353 deg, 0.5 deg)."""
    # Snapshots: MAVSDK's callback threads may still append (an attitude after the last truth copied).
    truths = list(flight.client.truths)
    times = [tr.time for tr in truths]
    paired = 0
    worst = {"roll": 0.0, "pitch": 0.0, "yaw": 0.0}
    for a in list(flight.client.attitudes):
        t = a.timestamp_us * 1e-6
        i = bisect.bisect_left(times, t)
        if not 0 < i < len(times) or times[i] - times[i - 1] > 1.5 / TRUTH_RATE:
            continue
        paired += 1
        tr = interpolate(truths[i - 1], truths[i], t)
        worst["roll"] = max(worst["roll"], angle_diff_deg(a.roll_deg, tr.roll))
        worst["pitch"] = max(worst["pitch"], angle_diff_deg(a.pitch_deg, tr.pitch))
        worst["yaw"] = max(worst["yaw"], angle_diff_deg(a.yaw_deg, tr.yaw))
    assert paired > 50, f"only {paired} ATTITUDE samples fall between two truth samples"
    assert worst["roll"] < ATTITUDE_TOL and worst["pitch"] < ATTITUDE_TOL, worst
    assert worst["yaw"] < YAW_TOL, worst
    assert angle_diff_deg(truths[0].yaw, HOME[3]) < 0.5
    banked = max(abs(tr.pitch) + abs(tr.roll) for tr in truths)
    assert banked > 5.0, f"the flight never leaned more than {banked:.1f} deg: the comparison saw no manoeuvre"


@pytest.mark.timeout(60)
def test_battery_is_the_pack_draining(flight):
    """BATTERY_STATUS as MAVSDK sums it: a 3S pack between 9.9 V and 12.7 V, current well above idle while
    flying (hover of a 0.5 kg frame draws amperes), charge consumed grows, remaining falls below 100 %, and
    the voltage sags under load (the highest-current sample is below the first, resting one)."""
    # The first reports can come from SYS_STATUS (no current: NaN) before MAVSDK has a BATTERY_STATUS.
    b = [x for x in flight.client.batteries if math.isfinite(x.current_battery_a)]
    assert len(b) > 5
    assert all(9.9 < x.voltage_v < 12.7 for x in b), [x.voltage_v for x in b[:5]]
    assert max(x.current_battery_a for x in b) > 2.0
    assert b[-1].capacity_consumed_ah > b[0].capacity_consumed_ah
    assert b[-1].remaining_percent < 100.0
    loaded = max(b, key=lambda x: x.current_battery_a)
    assert loaded.voltage_v < b[0].voltage_v, (loaded.voltage_v, b[0].voltage_v)


@pytest.mark.timeout(60)
def test_flight_modes_and_armed_follow_the_commands(flight):
    """HEARTBEAT custom_mode through MAVSDK's ArduPilot table: STABILIZE (boot) -> GUIDED (takeoff, which
    MAVSDK names OFFBOARD) -> AUTO (MISSION) -> RTL; armed once, disarmed once, by the landing."""
    assert flight.before_arm == (FlightMode.STABILIZED, False)
    modes = flight.client.modes   # the changes MAVSDK reported (the first may have come before subscribing)
    assert modes[-3:] == [FlightMode.OFFBOARD, FlightMode.MISSION, FlightMode.RETURN_TO_LAUNCH], modes
    assert set(modes[:-3]) <= {FlightMode.STABILIZED}, modes
    assert flight.client.armed in ([False, True, False], [True, False]), flight.client.armed
    texts = flight.client.text_lines()
    assert "Arming motors" in texts and any(t.startswith("Disarming motors") for t in texts), texts


@pytest.mark.timeout(60)
def test_mission_raw_upload_keeps_home_at_item_zero(flight):
    """The mission downloaded back is the one uploaded: at seq 0 the vehicle's own home (reset to where it
    stood when it armed, as ArduPilot does: the HOME_POSITION MAVSDK last got, 1e-7 deg; within 1 m of
    --home), then every waypoint at its place (1e-7 deg, 1 mm)."""
    got = flight.downloaded
    sent = square_mission(flight.home)
    assert [i.seq for i in got] == list(range(len(sent)))
    home = flight.client.telemetry.home()
    assert (got[0].x, got[0].y) == (round(home.latitude_deg * 1e7), round(home.longitude_deg * 1e7))
    assert got[0].z == pytest.approx(home.absolute_altitude_m, abs=1e-3)
    assert distance_m(home.latitude_deg, home.longitude_deg, HOME[0], HOME[1]) < 1.0
    for g, s in zip(got[1:], sent[1:]):
        assert (g.command, g.frame, g.x, g.y) == (s.command, s.frame, s.x, s.y)
        assert g.z == pytest.approx(s.z, abs=1e-3)


@pytest.mark.timeout(60)
def test_every_item_is_reached_and_reported(flight):
    """MissionRaw progress counts up to (total, total) through every item; each waypoint has its
    MISSION_ITEM_REACHED ("Reached command #k") and the true track passed within ITEM_RADIUS of it."""
    total = len(SQUARE) + 1
    currents = [cur for cur, tot in flight.client.progress if tot == total]
    assert set(range(1, total + 1)) <= set(currents), flight.client.progress
    assert currents == sorted(currents), f"progress went backwards: {flight.client.progress}"
    texts = flight.client.text_lines()
    for k in range(1, total):
        assert f"Reached command #{k}" in texts, texts
    for k, (n, e) in enumerate(SQUARE, start=1):
        closest = min(math.dist((n, e), local_ne(flight.home, tr.lat, tr.lon)) for tr in flight.client.truths)
        assert closest < ITEM_RADIUS, f"item {k} at ({n}, {e}) m: the truth came no closer than {closest:.2f} m"


@pytest.mark.timeout(60)
def test_lands_at_home_and_disarms(flight):
    """After RTL the true position is within LANDING_TOL of home on the ground (0.3 m), MAVSDK says on ground."""
    last = flight.client.truths[-1]
    n, e = local_ne(flight.home, last.lat, last.lon)
    assert math.hypot(n, e) < LANDING_TOL
    assert abs(last.alt - HOME[2]) < 0.3
    assert flight.client.telemetry.landed_state() == LandedState.ON_GROUND
    assert not flight.client.telemetry.armed()


@pytest.mark.timeout(60)
def test_no_failsafe_while_the_client_is_connected(flight):
    """MAVSDK heartbeats once a wall second. At 20x that is 20 simulated seconds apart, four times the
    5 s FS_GCS_TIMEOUT: only a link watch on wall time keeps the failsafe quiet. No "Failsafe" text, no mode
    but the commanded ones, and at 20x the run really was fast enough for that to matter: the heartbeats
    were more than 1.2 FS_GCS_TIMEOUT of simulated time apart (a real-time factor above 6; a busy machine
    runs a 20x vehicle well below 20x, so no closer match to the speedup is asked)."""
    texts = flight.client.text_lines()
    assert not [t for t in texts if "failsafe" in t.lower()], texts
    rtf = flight.sim_span / flight.wall_span
    assert rtf > 0.2 * flight.speedup, f"real-time factor {rtf:.1f}"
    if flight.speedup >= 10:
        assert 1.0 * rtf > 1.2 * FS_GCS_TIMEOUT, f"real-time factor {rtf:.1f}"   # heartbeat spacing, sim s
    # Connected for more than two wall seconds before the landing: the vehicle heard MAVSDK's heartbeats, so
    # its failsafe was armed (it arms only once a ground station was heard; the next test shows it firing).
    assert flight.wall["disarmed"] > 2.0, flight.wall


# --- the failsafe does fire once the client is gone --------------------------------------------------------
@pytest.mark.timeout(120)
def test_gcs_failsafe_counts_wall_time(launch_vehicle, mavlink_client, protocol_kit):
    """A control for the test above: at 20x, once MAVSDK is destroyed in the air, the GCS failsafe fires
    FS_GCS_TIMEOUT of wall time after its last heartbeat (which went out up to 1 s before the destroy: so
    from 4 s after it; the upper margin, 4 s past the timeout, is for a busy machine that runs the vehicle's
    rounds late) -- about 100 s of simulated time at 20x (at least 10 s asked: a busy machine runs slower),
    where counting simulated time would fire 0.25 s after the destroy -- and switches to RTL. A second,
    silent listener (it sends nothing, so it is no ground station)
    watches; its list is searched once, on a snapshot (it grows by thousands of messages a second)."""
    listener_port = protocol_kit.free_udp_port()
    listener = mavlink_client(listener_port, heartbeat=False)
    vehicle = launch_vehicle.start(speedup=20, params=PARAMS, args=["--home", HOME_ARG],
                                   mavlink=[f"udpout:127.0.0.1:{protocol_kit.free_udp_port()}",
                                            f"udpout:127.0.0.1:{listener_port}"])
    c = Client(f"udpin://127.0.0.1:{vehicle.port}")
    try:
        protocol_kit.wait_until(c.ready, PHASE_TIMEOUT, "health_all_ok and is_armable", c.state)
        c.action.set_takeoff_altitude(TAKEOFF_ALT)
        c.action.arm()
        c.action.takeoff()
        protocol_kit.wait_until(lambda: c.telemetry.position().relative_altitude_m > 5.0, PHASE_TIMEOUT,
                                "5 m", c.state)
        # MAVSDK heartbeats once a wall second, the first one up to a second after connecting; the vehicle
        # arms the failsafe only once it has heard a ground station (as ArduPilot). Hover until it has.
        time.sleep(max(0.0, 2.5 - c.wall()))
    finally:
        c.close()
    gone = time.monotonic()

    def failsafe_text():
        return next((m for m in listener.messages("STATUSTEXT", since=gone) if m.text.startswith("GCS Failsafe")),
                    None)

    text = protocol_kit.wait_until(failsafe_text, FS_GCS_TIMEOUT + 15.0, "the GCS failsafe", vehicle.describe)
    received = list(listener.received)
    fired = next(t for t, m in received if m is text)
    delay = fired - gone
    assert FS_GCS_TIMEOUT - 1.0 < delay < FS_GCS_TIMEOUT + 4.0, f"failsafe {delay:.2f} s after the client left"
    protocol_kit.wait_until(lambda: any(m.custom_mode == 6 for m in listener.messages("HEARTBEAT", since=fired)),
                            15.0, "RTL (custom_mode 6) after the failsafe")
    # Simulated time from the client's going to the failsafe, read off the vehicle's own SYSTEM_TIME: a
    # failsafe that counted simulated time would have fired after FS_GCS_TIMEOUT of it. At 20x that is about
    # 100 s; a busy machine runs the vehicle slower than 20x, so the margin asked is only 2x the timeout.
    boots = [(t, m.time_boot_ms) for t, m in received if m.get_type() == "SYSTEM_TIME" and gone <= t <= fired]
    sim_gone = (boots[-1][1] - boots[0][1]) / 1000.0
    assert sim_gone > 2 * FS_GCS_TIMEOUT, f"only {sim_gone:.0f} simulated seconds passed before the failsafe"


# --- what cannot work against ArduPilot numbering -----------------------------------------------------------
@pytest.fixture(scope="module")
def idle(launch_vehicle_module):
    """A vehicle on the ground and a connected MAVSDK client (no flight)."""
    vehicle = launch_vehicle_module.start(speedup=5, args=["--home", HOME_ARG])
    client = Client(f"udpin://127.0.0.1:{vehicle.port}")
    yield vehicle, client
    client.close()
    vehicle.stop()


@pytest.mark.timeout(60)
def test_mission_plugin_loses_the_first_waypoint(idle, protocol_kit):
    """The high-level ``mission`` plugin numbers the first waypoint 0 (PX4's way); the vehicle, as ArduPilot,
    takes seq 0 for home and keeps only the rest. MAVSDK reports SUCCESS. Three waypoints go up as six
    items (each with a DO_CHANGE_SPEED); the vehicle's list is home + the last five, without waypoint 1."""
    _, c = idle
    home = Home(HOME[0], HOME[1], HOME[2])
    plan = [PlanItem(latitude_deg=lat, longitude_deg=lon, relative_altitude_m=TAKEOFF_ALT, speed_m_s=5.0,
                     is_fly_through=True)
            for lat, lon in (geo_of(home, n, e) for n, e in SQUARE[:3])]
    Mission(c.system).upload_mission(MissionPlan(plan))
    stored = c.mission_raw.download_mission()
    assert len(stored) == 6
    assert (stored[0].x, stored[0].y) == (round(HOME[0] * 1e7), round(HOME[1] * 1e7)), "seq 0 is not home"
    waypoints = [(i.x, i.y) for i in stored if i.command == Cmd.NAV_WAYPOINT][1:]
    wanted = [(round(p.latitude_deg * 1e7), round(p.longitude_deg * 1e7)) for p in plan]
    assert wanted[0] not in waypoints and waypoints == wanted[1:], (waypoints, wanted)


@pytest.mark.timeout(60)
def test_mission_plugin_cannot_download(idle):
    """``mission.download_mission()`` fails UNSUPPORTED: ArduPilot's home item has frame 0 (MAV_FRAME_GLOBAL),
    which the plugin refuses ("Waypoint frame 0 not supported" in MAVSDK's log)."""
    _, c = idle
    with pytest.raises(MissionError) as err:
        Mission(c.system).download_mission()
    assert err.value.result == MissionResult.UNSUPPORTED
    assert any("Waypoint frame 0 not supported" in m for _, m, _ in c.logs), c.logs[-5:]


def _vfc_mission(home: Home, rtl: bool = True) -> VfcMission:
    """Takeoff, the square, and (``rtl``) a RETURN_TO_LAUNCH item, as a vfc mission with its home."""
    items = [VfcItem(command=Cmd.NAV_TAKEOFF, frame=Frame.GLOBAL_RELATIVE_ALT, z=TAKEOFF_ALT)]
    for n, e in SQUARE:
        lat, lon = geo_of(home, n, e)
        items.append(VfcItem(command=Cmd.NAV_WAYPOINT, frame=Frame.GLOBAL_RELATIVE_ALT, x=lat, y=lon, z=TAKEOFF_ALT))
    if rtl:
        items.append(VfcItem(command=Cmd.NAV_RETURN_TO_LAUNCH, frame=Frame.MISSION))
    return VfcMission(items=tuple(items), home=(home.lat_deg, home.lon_deg, home.alt_m))


@pytest.mark.timeout(60)
def test_mission_planner_import_adds_a_second_home(idle, tmp_path):
    """``import_qgroundcontrol_mission`` puts the plan's home at seq 0 for ArduPilot (right), but
    ``import_mission_planner_mission`` adds one more home before the file's own home line, so every item moves
    up one and the file's home becomes a waypoint at ground level. (The example loads .waypoints with
    ``vfc.mission.load_mission`` for this reason.)"""
    _, c = idle
    home = Home(HOME[0], HOME[1], HOME[2])
    mission = _vfc_mission(home)
    save_plan(mission, tmp_path / "square.plan")
    save_wpl(mission, tmp_path / "square.waypoints")
    plan = c.mission_raw.import_qgroundcontrol_mission(str(tmp_path / "square.plan")).mission_items
    wpl = c.mission_raw.import_mission_planner_mission(str(tmp_path / "square.waypoints")).mission_items
    n = len(mission.items)
    assert len(plan) == n + 1 and plan[0].command == Cmd.NAV_WAYPOINT and plan[1].command == Cmd.NAV_TAKEOFF
    assert len(wpl) == n + 2, [(i.seq, i.command, i.frame) for i in wpl]
    assert (wpl[1].frame, wpl[1].command) == (Frame.GLOBAL, Cmd.NAV_WAYPOINT) and wpl[2].command == Cmd.NAV_TAKEOFF


# --- the example script ------------------------------------------------------------------------------------
@pytest.mark.timeout(120)
@pytest.mark.parametrize(("suffix", "rtl"), [(".plan", False), (".waypoints", True)])
def test_example_flies_a_mission_file(suffix, rtl, launch_vehicle, protocol_kit, tmp_path):
    """examples/mavsdk_mission.py, as a user runs it, against a vehicle on the default links of a free
    ``--instance``: it reports every item reached, returns to launch itself when the mission does not end
    with a landing (the .plan case) and leaves it to the mission's RTL item otherwise, and ends with the
    vehicle disarmed on the ground (exit status 0)."""
    instance = protocol_kit.free_instance()
    vehicle = launch_vehicle.start(instance=instance, speedup=20, params=PARAMS, args=["--home", HOME_ARG])
    path = tmp_path / f"square{suffix}"
    mission = _vfc_mission(Home(HOME[0], HOME[1], HOME[2]), rtl=rtl)
    (save_plan if suffix == ".plan" else save_wpl)(mission, path)
    url = f"udpin://127.0.0.1:{14540 + 10 * instance}"
    run = subprocess.run([sys.executable, str(EXAMPLE), str(path), "--connect", url, "--timeout", "60"],
                         capture_output=True, text=True, timeout=100, cwd=tmp_path)
    out = run.stdout + run.stderr
    assert run.returncode == 0, f"{out}\n{vehicle.describe()}"
    total = len(mission.items)
    for k in range(1, total + 1):
        assert f"reached item {k} of {total}" in out, out
    assert ("returning to launch" in out) is not rtl, out
    assert "disarmed on the ground" in out and f"{total} of {total} items reached" in out, out


@pytest.mark.timeout(30)
def test_example_names_a_bad_mission_file(tmp_path, protocol_kit):
    """A .waypoints file with a bad line: exit status 2 at once, before connecting, the file and line named
    (vfc's loader); a missing file likewise."""
    url = f"udpin://127.0.0.1:{protocol_kit.free_udp_port()}"
    bad = tmp_path / "bad.waypoints"
    bad.write_text("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t-35.36\t149.16\t584\t1\n1\t0\t3\tsixteen\n")
    for path, why in ((bad, "bad.waypoints:3: expected 12 tab-separated fields"), (tmp_path / "none.plan",
                                                                                  "none.plan: no such file")):
        run = subprocess.run([sys.executable, str(EXAMPLE), str(path), "--connect", url, "--timeout", "20"],
                             capture_output=True, text=True, timeout=25, cwd=tmp_path)
        assert run.returncode == 2, run.stdout + run.stderr
        assert why in run.stderr, run.stderr
        assert "waiting for a vehicle" not in run.stdout
