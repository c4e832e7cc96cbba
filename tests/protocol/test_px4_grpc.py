"""The PX4 flavour through the gRPC API of MAVSDK-Python < 4 (PyPI ``mavsdk-grpc`` 4.0.5, module
``mavsdk_grpc``, with its own bundled ``mavsdk_server``): the async API most PX4 tutorials are written in
(``System``, ``await drone.action.arm()``, ``async for ... in drone.telemetry.position()``), run against
``vfc run --flavour px4`` with no ``--home`` (issue 14). tests/protocol/test_px4_user.py and
test_px4_failures.py fly the same points with the native binding (``mavsdk`` 4.1); this module reuses their
tolerances and checks, so both APIs are held to the same truth.

One tutorial-style script (``asyncio.run``), one flight at ``--speedup 10``, shared by the tests below; every
flight test judges the run's MCAP log (``/vehicle/state``, ``/vehicle/status``, read with ``logs.read``):

* telemetry.home() is PX4 SITL's home; param.get_all_params() lists PX4's names (RTL_RETURN_ALT 60);
* a mission whose first waypoint is 16 000 km away: start_mission raises MissionError, the vehicle stays down;
* the geofence of an inclusion polygon plus a zero-radius circle through MAVSDK's geofence plugin;
* takeoff and land; offboard from the ground (arm, position 0,0,0, start, 5 m up, the 10 m square);
* action.do_orbit (10 m, 2 m/s, front to the centre);
* manual_control in POSCTL: centred sticks hold, the forward stick is a velocity along the heading;
* failure.inject (SYS_FAILURE_EN 1 set through param.set_param_int): GPS off lands, a motor off falls.

And one more pair of runs: ``ftp`` and ``log_files`` download a finished run's MCAP log byte for byte.

The test owns the ``mavsdk_server`` process: ``System()`` + ``connect(system_address=...)`` would start the
bundled binary itself (on gRPC port 50051 unless told otherwise, killed only when the System is collected);
instead the test starts that binary with the same arguments on a free TCP port (two xdist workers never share
a gRPC port), kills it at teardown, and ``System(mavsdk_server_address="127.0.0.1", port=...)`` only
connects to it.
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
import subprocess
import time
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path

import numpy as np
import pytest
import test_px4_manual as manual
from mavsdk_grpc import System
from mavsdk_grpc.action import OrbitYawBehavior
from mavsdk_grpc.failure import FailureType, FailureUnit
from mavsdk_grpc.geofence import Circle, FenceType, GeofenceData, GeofenceError, Point, Polygon
from mavsdk_grpc.mission import MissionError, MissionItem, MissionPlan, MissionResult
from mavsdk_grpc.offboard import PositionNedYaw
from mavsdk_grpc.telemetry import FlightMode
from test_mavsdk import geo_of
from test_px4_failures import HOVER_ALT, check_gps_failure_lands, check_motor_failure_falls
from test_px4_ftp_logs import check_first_run_log, serve_a_finished_log
from test_px4_manual import check_centred_sticks_hold, check_forward_stick
from test_px4_user import (
    CMAC,
    OFFBOARD_ALT,
    ORBIT_RADIUS,
    ORBIT_SPEED,
    ORBIT_WATCH,
    PX4_HOME,
    PX4_HOME_GEO,
    SPEEDUP,
    SQUARE,
    check_orbit,
    check_square,
    window,
)

import logs
from sim.geodesy import distance_m
from vfc.testing.ports import free_udp_port

pytestmark = pytest.mark.protocol

PHASE_TIMEOUT = 90.0    # s of wall time for one phase (a busy 2-core machine; gRPC adds a process hop)
TRUTH_RATE = 50.0       # Hz of HIL_STATE_QUATERNION (telemetry.ground_truth), simulated time
ARRIVE = 0.5            # m: the truth's distance to a target before the script sends the next one
TAKEOFF_ALT = HOVER_ALT   # m: action.set_takeoff_altitude (test_px4_failures' hover: 5 m)
ALT_TOL = 0.6           # m: the truth's hover altitude after takeoff vs TAKEOFF_ALT (estimator + baro)


def free_grpc_port() -> int:
    """A port free for UDP (vfc.testing.ports: below the ephemeral range, this xdist worker's own slice) and
    for TCP now: mavsdk_server's gRPC port."""
    for _ in range(50):
        port = free_udp_port()
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
        return port
    raise RuntimeError("no free TCP port for mavsdk_server")


class MavsdkServer:
    """The ``mavsdk_server`` binary of the ``mavsdk_grpc`` package, serving gRPC on ``port`` and listening for
    the vehicle on ``udpin://127.0.0.1:<vehicle_port>``; its output goes to ``log_path``."""

    def __init__(self, vehicle_port: int, log_path: Path) -> None:
        self.port = free_grpc_port()
        binary = files("mavsdk_grpc.bin") / "mavsdk_server"
        self.log_path = log_path
        self._out = log_path.open("wb")
        self.process = subprocess.Popen(
            [str(binary), "-p", str(self.port), "--sysid", "245", "--compid", "190",   # System()'s own arguments
             f"udpin://127.0.0.1:{vehicle_port}"],
            stdout=self._out, stderr=subprocess.STDOUT, start_new_session=True)

    def output(self) -> str:
        """What the server printed so far (its last lines)."""
        return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-20:])

    def stop(self) -> None:
        """Kill the server (it does not exit with the client) and wait for it."""
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait(10)
        self._out.close()


@dataclass
class Watch:
    """What the script's telemetry tasks saw last: the truth (telemetry.ground_truth, whose timestamp is the
    vehicle's simulated time), the flight mode, armed, and every STATUSTEXT."""

    truth: object | None = None
    mode: FlightMode | None = None
    armed: bool = False
    texts: list[str] = field(default_factory=list)

    @property
    def now(self) -> float:
        """The latest truth's simulated time [s]."""
        return self.truth.timestamp_us / 1e6 if self.truth is not None else 0.0

    def near(self, north: float, east: float, up: float, tol: float = ARRIVE) -> bool:
        """The truth is within ``tol`` m of (north, east) from PX4's home and of ``up`` m above it."""
        t = self.truth
        if t is None:
            return False
        lat, lon = geo_of(PX4_HOME_GEO, north, east)
        return (distance_m(lat, lon, t.latitude_deg, t.longitude_deg) < tol
                and abs(t.absolute_altitude_m - PX4_HOME[2] - up) < tol)

    def up(self) -> float:
        """The truth's height above PX4's home [m]."""
        return self.truth.absolute_altitude_m - PX4_HOME[2] if self.truth is not None else 0.0


async def _follow(stream, keep) -> None:
    async for item in stream:
        keep(item)


async def until(check, what: str, w: Watch, timeout: float = PHASE_TIMEOUT) -> None:
    """Wait (polling what the telemetry tasks recorded) until ``check()``; fail naming ``what`` after
    ``timeout`` s of wall time."""
    end = time.monotonic() + timeout
    while not check():
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {what} (mode {w.mode}, armed {w.armed}, up {w.up():.2f} m, "
                                 f"sim t {w.now:.1f} s, texts {w.texts[-5:]})")
        await asyncio.sleep(0.02)


def far_mission() -> MissionPlan:
    """One waypoint at ArduPilot's CMAC field (16 000 km from PX4's home)."""
    nan = float("nan")
    return MissionPlan([MissionItem(CMAC[0], CMAC[1], 10.0, 5.0, True, nan, nan, MissionItem.CameraAction.NONE,
                                    nan, nan, 3.0, nan, nan, MissionItem.VehicleAction.NONE)])


async def tutorial(drone: System, m: dict[str, float], v: dict[str, object]) -> None:
    """The script: what a PX4 tutorial does, step by step, recording the simulated time of each step in ``m``
    and what MAVSDK returned in ``v``."""
    await drone.connect()
    async for state in drone.core.connection_state():
        if state.is_connected:
            break
    w = Watch()
    await drone.telemetry.set_rate_ground_truth(TRUTH_RATE)
    tasks = [asyncio.create_task(_follow(drone.telemetry.ground_truth(), lambda t: setattr(w, "truth", t))),
             asyncio.create_task(_follow(drone.telemetry.flight_mode(), lambda f: setattr(w, "mode", f))),
             asyncio.create_task(_follow(drone.telemetry.armed(), lambda a: setattr(w, "armed", a))),
             asyncio.create_task(_follow(drone.telemetry.status_text(), lambda s: w.texts.append(s.text)))]
    try:
        await _fly(drone, w, m, v)
    finally:
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)


async def _fly(drone: System, w: Watch, m: dict[str, float], v: dict[str, object]) -> None:
    async for health in drone.telemetry.health():
        if health.is_global_position_ok and health.is_home_position_ok and health.is_armable:
            break
    await until(lambda: w.truth is not None and w.mode == FlightMode.HOLD, "the truth and Hold", w)
    async for home in drone.telemetry.home():
        v["home"] = home
        break
    params = await drone.param.get_all_params()
    v["params"] = {p.name: p.value for p in [*params.int_params, *params.float_params]}
    await drone.param.set_param_int("SYS_FAILURE_EN", 1)

    # A mission planned at ArduPilot's home: stored, not startable.
    m["far_mission"] = w.now
    await drone.mission.upload_mission(far_mission())
    try:
        await drone.mission.start_mission()
        v["far_start"] = "started"
    except MissionError as err:
        v["far_start"] = err._result.result
    await until(lambda: any("currently not available" in t for t in w.texts), "the refusal's STATUSTEXT", w)
    refused = w.now
    await until(lambda: w.now > refused + 1.0, "1 s after the refusal", w)
    m["far_mission_end"] = w.now
    v["far_texts"], v["far_armed"] = list(w.texts), w.armed

    # The geofence as MAVSDK users send "no circle".
    corners = [geo_of(PX4_HOME_GEO, n, e) for n, e in ((-200, -200), (-200, 200), (200, 200), (200, -200))]
    fence = GeofenceData([Polygon([Point(lat, lon) for lat, lon in corners], FenceType.INCLUSION)],
                         [Circle(Point(0.0, 0.0), 0.0, FenceType.INCLUSION)])
    m["fence"] = w.now
    try:
        await drone.geofence.upload_geofence(fence)
        v["fence"] = "uploaded"
    except GeofenceError as err:
        v["fence"] = err._result.result
    m["fence_end"] = w.now

    # Takeoff and land.
    await drone.action.set_takeoff_altitude(TAKEOFF_ALT)
    await drone.action.arm()
    await drone.action.takeoff()
    m["takeoff"] = w.now
    await until(lambda: w.mode == FlightMode.HOLD and w.up() > TAKEOFF_ALT - 0.3, "the takeoff, then Hold", w)
    m["hover"] = w.now
    await until(lambda: w.now > m["hover"] + 2.0, "2 s of hover", w)
    m["hover_end"] = w.now
    await drone.action.land()
    await until(lambda: not w.armed, "the landing and disarm", w)
    m["landed"] = w.now

    # Offboard from the ground.
    await drone.action.arm()
    await drone.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 0.0))
    await drone.offboard.start()
    m["offboard"] = w.now
    await drone.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -OFFBOARD_ALT, 0.0))
    await until(lambda: w.near(0.0, 0.0, OFFBOARD_ALT), "the offboard climb to 5 m", w)
    m["square"] = w.now
    for i, (n, e) in enumerate(SQUARE):
        await drone.offboard.set_position_ned(PositionNedYaw(n, e, -OFFBOARD_ALT, 0.0))
        await until(lambda n=n, e=e: w.near(n, e, OFFBOARD_ALT), f"square corner {i}", w)
        m[f"corner{i}"] = w.now
    v["offboard_mode"] = w.mode
    await drone.offboard.stop()
    await until(lambda: w.mode == FlightMode.HOLD, "Hold after offboard.stop", w)

    # Orbit around home, 5 m up.
    m["orbit"] = w.now
    await drone.action.do_orbit(ORBIT_RADIUS, ORBIT_SPEED, OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER,
                                PX4_HOME[0], PX4_HOME[1], PX4_HOME[2] + OFFBOARD_ALT)
    await until(lambda: w.now > m["orbit"] + ORBIT_WATCH + 15.0, "the orbit", w, 3 * PHASE_TIMEOUT)
    m["orbit_end"] = w.now
    await drone.action.hold()
    await until(lambda: w.mode == FlightMode.HOLD and abs(w.up() - HOVER_ALT) < 0.3, "Hold after the orbit", w)

    # POSCTL with the sticks, from a settled hover: centred, forward, centred (test_px4_manual's flight).
    held = w.now
    await until(lambda: w.now > held + 3.0, "the hover settling after the orbit", w)
    await _sticks(drone, w, m)
    await drone.action.hold()
    await until(lambda: w.mode == FlightMode.HOLD and abs(w.up() - HOVER_ALT) < 0.3, "Hold after POSCTL", w)

    # GPS off in the hover: PX4 lands. Then GPS back, a new takeoff, a motor off.
    settled = w.now
    await until(lambda: w.now > settled + 3.0, "the hover settling", w)
    m["gps"] = w.now
    await drone.failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
    await until(lambda: not w.armed, "the landing without GPS", w)
    m["gps_landed"] = w.now
    await drone.failure.inject(FailureUnit.SENSOR_GPS, FailureType.OK, 0)
    async for health in drone.telemetry.health():
        if health.is_global_position_ok and health.is_armable:
            break
    await until(lambda: w.mode == FlightMode.HOLD, "Hold again with GPS", w)
    await drone.action.arm()
    await drone.action.takeoff()
    await until(lambda: w.mode == FlightMode.HOLD and abs(w.up() - HOVER_ALT) < 0.3, "the second takeoff", w)
    await until(lambda: w.now > m["gps_landed"] + 1.0 and abs(w.up() - HOVER_ALT) < 0.3, "the second hover", w)
    m["motor"] = w.now
    await drone.failure.inject(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, 1)
    await until(lambda: not w.armed, "the fall and disarm", w)
    disarmed = w.now   # then 0.5 simulated s more, so the log's 10 Hz status has the disarm in the window
    await until(lambda: w.now > disarmed + 0.5 or w.truth is None, "0.5 s on the ground", w)
    m["end"] = w.now


async def _sticks(drone: System, w: Watch, m: dict[str, float]) -> None:
    """MANUAL_CONTROL streamed at 20 Hz of wall time by a task for the whole POSCTL part (PX4 counts pilot input
    lost after COM_RC_LOSS_T of silence); marks "hold1", "push", "release", "hold2"."""
    sticks = [0.0, 0.0, 0.5, 0.0]   # x pitch, y roll, z throttle (0.5 centred), r yaw

    async def stream() -> None:
        while True:
            await drone.manual_control.set_manual_control_input(*sticks)
            await asyncio.sleep(0.05)

    await drone.manual_control.set_manual_control_input(*sticks)   # MAVSDK enters POSCTL only once input was set
    task = asyncio.create_task(stream())
    try:
        await drone.manual_control.start_position_control()
        await until(lambda: w.mode == FlightMode.POSCTL, "POSCTL", w)

        async def after(seconds: float, what: str) -> float:
            t0 = w.now
            await until(lambda: w.now >= t0 + seconds, what, w)
            return t0

        m["hold1"] = await after(manual.HOLD_S, "the first centred hold")
        sticks[0] = manual.PUSH
        m["push"] = await after(manual.PUSH_S, "the forward push")
        sticks[0] = 0.0
        m["release"] = w.now
        await after(manual.STOP_S, "the stop")
        m["hold2"] = await after(manual.HOLD_S, "the second centred hold")
    finally:
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)


@dataclass
class Flight:
    """The flight's marks (simulated times), MAVSDK's values and the run's log."""

    marks: dict[str, float]
    values: dict[str, object]
    log: object
    wall_s: float


def run_script(vehicle, script, server_log: Path, timeout: float) -> float:
    """Run ``script(drone)`` (a coroutine function) with ``asyncio.run`` against ``vehicle`` through a
    mavsdk_server this test owns (output in ``server_log``), then stop both; the wall time it took [s]."""
    server = MavsdkServer(vehicle.port, server_log)
    start = time.monotonic()
    try:
        drone = System(mavsdk_server_address="127.0.0.1", port=server.port)
        asyncio.run(asyncio.wait_for(script(drone), timeout))
    except Exception as err:
        raise AssertionError(f"{err!r}\nmavsdk_server:\n{server.output()}\n{vehicle.describe()}") from err
    finally:
        with contextlib.suppress(Exception):
            server.stop()
        vehicle.stop()
    return time.monotonic() - start


@pytest.fixture(scope="module")
def flight(launch_vehicle_module, tmp_path_factory) -> Flight:
    """Fly ``tutorial`` against ``vfc run --flavour px4``; read the run's log."""
    log_dir = tmp_path_factory.mktemp("px4_grpc_logs")
    vehicle = launch_vehicle_module.start(speedup=SPEEDUP, args=["--flavour", "px4", "--log-dir", str(log_dir)])
    m: dict[str, float] = {}
    v: dict[str, object] = {}
    try:
        wall = run_script(vehicle, lambda drone: tutorial(drone, m, v), log_dir.parent / f"{log_dir.name}-server.txt",
                          12 * PHASE_TIMEOUT)
    except AssertionError as err:
        raise AssertionError(f"{err}\nmarks {m}") from err
    print(f"the gRPC flight: {wall:.1f} s wall, {m.get('end', 0.0):.1f} s simulated")
    (path,) = sorted(log_dir.glob("*.mcap"))
    return Flight(m, v, logs.read(path), wall)


@pytest.mark.timeout(900)
def test_home_and_px4_parameter_names(flight):
    """telemetry.home() is PX4 SITL's home (1e-7 deg, 1 cm) and so is the log's resolved home;
    param.get_all_params() lists PX4's names with PX4's defaults (RTL_RETURN_ALT 60 m, MPC_XY_CRUISE 5 m/s,
    MIS_DIST_1WP 900 m, SYS_FAILURE_EN 0 before the script set it) and none of ArduCopter's."""
    home, params = flight.values["home"], flight.values["params"]
    assert abs(home.latitude_deg - PX4_HOME[0]) <= 1e-7 and abs(home.longitude_deg - PX4_HOME[1]) <= 1e-7
    assert home.absolute_altitude_m == pytest.approx(PX4_HOME[2], abs=0.01)
    assert flight.log.run["home_resolved"] == pytest.approx(list(PX4_HOME), abs=1e-7)
    assert params["RTL_RETURN_ALT"] == pytest.approx(60.0) and params["MPC_XY_CRUISE"] == pytest.approx(5.0)
    assert params["MIS_DIST_1WP"] == pytest.approx(900.0) and params["SYS_FAILURE_EN"] == 0
    assert not {"RTL_ALT", "WPNAV_SPEED", "WPNAV_SPEED_DN"} & set(params), sorted(params)[:20]


@pytest.mark.timeout(900)
def test_first_waypoint_too_far_is_refused(flight):
    """As tests/protocol/test_px4_user.py states for the native binding (PX4 1.15's FeasibilityChecker,
    MIS_DIST_1WP 900 m): start_mission raises MissionError DENIED (PX4's Commander answers the refused
    DO_SET_MODE TEMPORARILY_REJECTED; MAVSDK's mission_impl.cpp maps it and DENIED both to Mission DENIED),
    PX4's STATUSTEXTs say why, the vehicle does not arm and the truth stays on the ground."""
    m, v = flight.marks, flight.values
    assert v["far_start"] == MissionResult.Result.DENIED, v["far_start"]
    assert any(t.startswith("First waypoint too far away: ") and t.rstrip().endswith("m, 900 max")
               for t in v["far_texts"]), v["far_texts"]
    assert v["far_armed"] is False
    t = window(flight.log, "/vehicle/state", m["far_mission"], m["far_mission_end"])
    assert len(t["t"]) > 10 and float(np.max(t["z"])) < 0.2


@pytest.mark.timeout(900)
def test_geofence_with_zero_radius_circle(flight):
    """The fence MAVSDK users send for "no circle": uploaded, or refused by mavsdk_server itself before any
    MAVLink goes out (INVALID_ARGUMENT, as MAVSDK 4.1's native library does): then the log shows no fence
    MISSION_COUNT received, so the vehicle never refused it."""
    got = flight.values["fence"]
    if got == "uploaded":
        return
    assert got.name == "INVALID_ARGUMENT", got
    m = flight.marks
    sent = [f["name"] for f in flight.log.mavlink("in") if m["fence"] <= f["t"] <= m["fence_end"] + 1.0
            and f["name"].startswith("MISSION_")]
    assert not sent, sent


@pytest.mark.timeout(900)
def test_takeoff_and_land(flight):
    """arm + takeoff: the truth climbs to TAKEOFF_ALT (ALT_TOL) and hovers there; land: it comes down and the
    vehicle disarms on the ground."""
    m, log = flight.marks, flight.log
    hover = window(log, "/vehicle/state", m["hover"], m["hover_end"])
    assert len(hover["z"]) > 20
    assert float(np.max(np.abs(hover["z"] - TAKEOFF_ALT))) < ALT_TOL, (float(hover["z"].min()),
                                                                       float(hover["z"].max()))
    st = window(log, "/vehicle/status", m["hover_end"], m["landed"] + 1.0)
    disarmed = np.nonzero(st["armed"] == 0)[0]
    assert len(disarmed), "no disarm after the landing"
    t_disarm = float(st["t"][disarmed[0]])
    down = window(log, "/vehicle/state", t_disarm - 0.5, t_disarm)
    assert float(np.max(down["z"])) < 0.3 and down["on_ground"][-1] == 1, (float(np.max(down["z"])), t_disarm)


@pytest.mark.timeout(900)
def test_offboard_from_the_ground_flies_the_square(flight):
    """test_px4_user's check_square: from the ground in OFFBOARD to 5 m, every corner of the 10 m square within
    its CORNER_TOL, its edges within TRACK_TOL, the altitude within ALT_TOL; MAVSDK reported Offboard."""
    assert flight.values["offboard_mode"] == FlightMode.OFFBOARD
    check_square(flight.log, flight.marks)


NATIVE_CHECKS = {
    "orbit": check_orbit,                          # 10 m (RADIUS_TOL) at 2 m/s (SPEED_TOL), clockwise, facing in
    "posctl_hold": check_centred_sticks_hold,      # centred sticks hold position (HOLD_DRIFT) and altitude
    "posctl_forward": check_forward_stick,         # the forward stick: a steady velocity along the heading
    "gps_off_lands": check_gps_failure_lands,      # GPS off in a 5 m hover: LAND, down within 5 m, disarmed
    "motor_off_falls": check_motor_failure_falls,  # motor 1 off in a 5 m hover: down within 5 s, disarmed
}


@pytest.mark.timeout(900)
@pytest.mark.parametrize("check", NATIVE_CHECKS.values(), ids=NATIVE_CHECKS.keys())
def test_flown_as_with_the_native_binding(flight, check):
    """The orbit (test_px4_user's check_orbit), POSCTL's sticks (test_px4_manual's checks) and the injected
    failures' reactions (test_px4_failures' checks), each judged on this flight's logged truth with the
    tolerances the native tests state."""
    check(flight.log, flight.marks)


async def fetch_log(drone: System, name: str, size: int, out: Path) -> dict[str, object]:
    """ftp.list_directory('/'), ftp.download of ``name`` into ``out``/ftp, log_files.get_entries and
    download_log_file of the entry of ``size`` bytes to ``out``/log_files.mcap: what each returned."""
    await drone.connect()
    async for state in drone.core.connection_state():
        if state.is_connected:
            break
    got: dict[str, object] = {"listing": [str(e) for e in (await drone.ftp.list_directory("/")).entries]}
    (out / "ftp").mkdir()
    got["ftp_progress"] = [p async for p in drone.ftp.download(f"/{name}", str(out / "ftp"), False)]
    entries = await drone.log_files.get_entries()
    got["entries"] = [(e.id, e.size_bytes) for e in entries]
    (entry,) = [e for e in entries if e.size_bytes == size]
    got["log_progress"] = [p async for p in drone.log_files.download_log_file(entry, str(out / "log_files.mcap"))]
    return got


@pytest.mark.timeout(300)
def test_ftp_and_log_files_download_a_runs_mcap(launch_vehicle, tmp_path):
    """As tests/protocol/test_px4_ftp_logs.py with the native binding: a finished run's MCAP log is listed by
    ftp.list_directory('/') and downloaded byte for byte by ftp.download and by log_files.download_log_file
    (the entry of its size); the copy reads as test_px4_ftp_logs' check_first_run_log says."""
    log_path, vehicle = serve_a_finished_log(launch_vehicle, tmp_path / "logs")
    original = log_path.read_bytes()
    got: dict[str, object] = {}

    async def script(drone: System) -> None:
        got.update(await fetch_log(drone, log_path.name, len(original), tmp_path))

    run_script(vehicle, script, tmp_path / "server.txt", 3 * PHASE_TIMEOUT)
    assert any(log_path.name in f for f in got["listing"]), got["listing"]
    assert (tmp_path / "ftp" / log_path.name).read_bytes() == original
    copy = tmp_path / "log_files.mcap"
    assert copy.read_bytes() == original, got["entries"]
    check_first_run_log(copy)
