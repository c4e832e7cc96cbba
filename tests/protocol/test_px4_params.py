"""PX4's parameters on ``vfc run --flavour px4`` (issue 14), with the real MAVSDK 4.1.0 native binding and
pymavlink over UDP, judged on the run's MCAP log:

* ``param.get_all_params()`` lists PX4's names only, each with PX4's type (INT32 in ``int_params``, FLOAT in
  ``float_params``: MAVSDK's PX4 support decodes INT32 from the float field's bytes, PX4's byte-wise
  encoding) and the value the PX4 view of a vehicle built from the same options reads (PX4's defaults:
  RTL_RETURN_ALT 60 m, COM_DL_LOSS_T 10 s, NAV_DLL_ACT 0; the ``--params`` file's PX4 names applied);
* MPC_XY_CRUISE set through MAVSDK is the mission speed: the log records WPNAV_SPEED 500 -> 300 cm/s and the
  truth flies the leg at 3 m/s;
* a pymavlink PARAM_SET of an accepted-only EKF2_* parameter is stored and echoed as PX4 echoes it (INT32,
  byte-wise), and reads back so; an ArduCopter name is unknown there;
* PX4 serves no ``@PARAM/param.pck``: MAVSDK's ftp plugin finds no such directory.

Sources: PX4-Autopilot src/modules/mavlink/mavlink_parameters.cpp (PARAM_VALUE with MAV_PARAM_TYPE_INT32
and the int's bytes in param_value), src/modules/navigator/rtl_params.yaml (RTL_RETURN_ALT 60),
src/modules/mc_pos_control/multicopter_autonomous_params.yaml (MPC_XY_CRUISE: the speed of a mission item
that sets none).
"""

from __future__ import annotations

import math
import struct
import time
from pathlib import Path

import numpy as np
import pytest
from mavsdk.plugins.ftp.ftp import Ftp, FtpError, FtpResult
from mavsdk.plugins.mission.mission import MissionItem as PlanItem
from mavsdk.plugins.mission.mission import MissionPlan
from mavsdk.plugins.telemetry.telemetry import FlightMode
from test_mavsdk import geo_of
from test_px4_mavsdk import PHASE_TIMEOUT, Px4Client, _start_client, sim_now

import logs
from sim.geodesy import Home
from vfc.app.options import RunOptions, build_simulation, named_params
from vfc.params import ParamType
from vfc.px4_params import HIDDEN_ON_PX4
from vfc.testing.client import MavlinkClient

pytestmark = pytest.mark.protocol

SPEEDUP = 10
PX4_HOME = Home(47.397742, 8.545594, 488.0)    # PX4 SITL's default home (no --home)
PARAMS = {"MPC_LAND_SPEED": 1.0, "RTL_LAND_DELAY": 2.0}   # a --params file in PX4's names
CRUISE = 3.0          # m/s: MPC_XY_CRUISE set through MAVSDK
LEG = 40.0            # m north: the mission's one waypoint
ALT = 5.0             # m: its altitude above home
SPEED_TOL = 0.3       # m/s: the truth's steadiest horizontal speed on the leg vs MPC_XY_CRUISE
INT32_TYPE = 6        # MAV_PARAM_TYPE_INT32


def _int32_of(param_value: float) -> int:
    """The int32 whose bytes a byte-wise PARAM_VALUE carries in its float field."""
    return struct.unpack("<i", struct.pack("<f", param_value))[0]


def _param_value(gcs: MavlinkClient, name: str, since: float, timeout: float = 5.0):
    """The first PARAM_VALUE for ``name`` received since wall time ``since`` (None within ``timeout``)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for m in gcs.messages("PARAM_VALUE", since=since):
            if m.param_id == name:
                return m
        time.sleep(0.02)
    return None


def fly(c: Px4Client, gcs: MavlinkClient, kit) -> tuple[dict[str, float], dict[str, object]]:
    """List the parameters, set some, fly one mission leg at MPC_XY_CRUISE and land."""
    m: dict[str, float] = {}
    v: dict[str, object] = {}
    wait = kit.wait_until
    wait(lambda: c.ready() and c.truths and c.mode() == FlightMode.HOLD, PHASE_TIMEOUT,
         "health_all_ok, is_armable, the truth and the boot into Hold", c.state)
    v["all"] = c.param.get_all_params()

    # pymavlink: PARAM_SET of an accepted-only INT32 parameter, byte-wise, as PX4's clients send it.
    sent = time.monotonic()
    gcs.send(lambda mav: mav.param_set_send(1, 1, b"EKF2_GPS_CTRL", struct.unpack("<f", struct.pack("<i", 3))[0],
                                            INT32_TYPE))
    v["echo"] = _param_value(gcs, "EKF2_GPS_CTRL", sent)
    sent = time.monotonic()
    gcs.send(lambda mav: mav.param_request_read_send(1, 1, b"EKF2_GPS_CTRL", -1))
    v["read"] = _param_value(gcs, "EKF2_GPS_CTRL", sent)
    sent = time.monotonic()
    gcs.send(lambda mav: mav.param_request_read_send(1, 1, b"WPNAV_SPEED", -1))
    v["ardupilot_name"] = _param_value(gcs, "WPNAV_SPEED", sent, timeout=2.0)
    v["MAV_SYS_ID"] = c.param.get_param_int("MAV_SYS_ID")
    try:
        Ftp(c.system).list_directory("@PARAM")
        v["param_dir"] = "listed"
    except FtpError as err:
        v["param_dir"] = err.result

    # MPC_XY_CRUISE through MAVSDK, then a one-leg mission whose item gives no speed.
    c.param.set_param_float("MPC_XY_CRUISE", CRUISE)
    v["MPC_XY_CRUISE"] = c.param.get_param_float("MPC_XY_CRUISE")
    lat, lon = geo_of(PX4_HOME, LEG, 0.0)
    item = PlanItem(latitude_deg=lat, longitude_deg=lon, relative_altitude_m=ALT, speed_m_s=float("nan"),
                    is_fly_through=False, acceptance_radius_m=1.0, yaw_deg=float("nan"))
    c.mission.upload_mission(MissionPlan([item]))
    c.action.arm()
    m["mission"] = sim_now(c)
    c.mission.start_mission()
    wait(lambda: c.mission.is_mission_finished(), 2 * PHASE_TIMEOUT, "the mission leg", c.state)
    m["mission_done"] = sim_now(c)
    c.action.land()
    wait(lambda: not c.telemetry.armed(), PHASE_TIMEOUT, "the landing and disarm", c.state)
    return m, v


@pytest.fixture(scope="module")
def flight(launch_vehicle_module, protocol_kit, tmp_path_factory):
    """(marks, values, the log read after the run, the vehicle's sysid)."""
    log_dir = tmp_path_factory.mktemp("px4_params_logs")
    vehicle = launch_vehicle_module.start(speedup=SPEEDUP, links=2, params=PARAMS,
                                          args=["--flavour", "px4", "--log-dir", str(log_dir)])
    c = _start_client(vehicle)
    gcs = MavlinkClient(vehicle.ports[1])
    try:
        marks, values = fly(c, gcs, protocol_kit)
    except Exception as err:
        print(vehicle.describe())
        raise AssertionError(f"{err}\n{c.state()}") from err
    finally:
        gcs.close()
        c.close()
        vehicle.stop()
    (path,) = sorted(Path(log_dir).glob("*.mcap"))
    return marks, values, logs.read(path), vehicle.sysid


def _expected(sysid: int, tmp_path: Path):
    """The PX4 view of a vehicle built as ``vfc run`` built this one (the same --params file, its sysid)."""
    path = tmp_path / "px4.parm"
    path.write_text("".join(f"{k} {v}\n" for k, v in PARAMS.items()), encoding="utf-8")
    sim = build_simulation(RunOptions(flavour="px4", params_file=str(path), extra_params={"SYSID_THISMAV": sysid}))
    return named_params(sim.params, "px4")


@pytest.mark.timeout(300)
def test_get_all_params_lists_px4_names_types_and_defaults(flight, tmp_path):
    """Every served name is listed once, none of them ArduCopter's; INT32 ones among MAVSDK's int_params and
    FLOAT ones among its float_params; each value as the PX4 view reads it (exact: float32 both ways);
    RTL_RETURN_ALT 60.0, COM_DL_LOSS_T 10, NAV_DLL_ACT 0, MPC_LAND_SPEED 1.0 (the --params file)."""
    _, v, _, sysid = flight
    view = _expected(sysid, tmp_path)
    got_int = {p.name: p.value for p in v["all"].int_params}
    got_float = {p.name: p.value for p in v["all"].float_params}
    assert not set(got_int) & set(got_float) and not (set(got_int) | set(got_float)) & HIDDEN_ON_PX4
    want_int = {n: view.get(n) for n in view.names() if view.spec(n).type is ParamType.INT}
    want_float = {n: view.get(n) for n in view.names() if view.spec(n).type is ParamType.FLOAT}
    assert got_int == want_int
    assert got_float == pytest.approx(want_float, rel=0, abs=0)
    assert got_float["RTL_RETURN_ALT"] == 60.0 and got_float["MPC_LAND_SPEED"] == pytest.approx(1.0, abs=1e-7)
    assert got_int["COM_DL_LOSS_T"] == 10 and got_int["NAV_DLL_ACT"] == 0 and got_int["EKF2_GPS_CTRL"] == 7
    assert v["MAV_SYS_ID"] == sysid


@pytest.mark.timeout(300)
def test_accepted_only_param_set_is_echoed_as_px4_does(flight):
    """PARAM_SET EKF2_GPS_CTRL 3 (INT32, byte-wise) is echoed as INT32 whose float field's bytes are 3, and a
    PARAM_REQUEST_READ reads 3 back; a read of ArduCopter's WPNAV_SPEED gets no answer (unknown on PX4)."""
    _, v, _, _ = flight
    echo, read = v["echo"], v["read"]
    assert echo is not None and echo.param_type == INT32_TYPE and _int32_of(echo.param_value) == 3
    assert read is not None and read.param_type == INT32_TYPE and _int32_of(read.param_value) == 3
    assert v["ardupilot_name"] is None


@pytest.mark.timeout(300)
def test_no_param_pck_on_px4(flight):
    """MAVSDK's ftp plugin finds no ``@PARAM`` directory (FILE_DOES_NOT_EXIST): PX4 serves none (its
    parameters come by PARAM_REQUEST_LIST), unlike ArduPilot's ``@PARAM/param.pck``."""
    _, v, _, _ = flight
    assert v["param_dir"] == FtpResult.FILE_DOES_NOT_EXIST


@pytest.mark.timeout(300)
def test_mpc_xy_cruise_is_the_mission_speed(flight):
    """MPC_XY_CRUISE 3 m/s set through MAVSDK reads back 3.0 and the log records the registry's WPNAV_SPEED
    500 -> 300 cm/s; the mission leg (40 m, no speed in the item) is flown at 3 m/s: the truth's steadiest
    1 s horizontal speed within SPEED_TOL, never above it by more than SPEED_TOL."""
    m, v, log, _ = flight
    assert v["MPC_XY_CRUISE"] == pytest.approx(CRUISE, abs=0)
    changes = [(name, old, new) for _, name, old, new in log.param_changes() if name == "WPNAV_SPEED"]
    assert changes == [("WPNAV_SPEED", 500.0, 300.0)]
    s = log.series("/vehicle/state")
    keep = (s["t"] >= m["mission"]) & (s["t"] <= m["mission_done"])
    t, x, y = s["t"][keep], s["x"][keep], s["y"][keep]
    assert len(t) > 50
    speeds = []
    j = 0
    for i in range(len(t)):
        while j < len(t) and t[j] - t[i] < 1.0:
            j += 1
        if j >= len(t):
            break
        speeds.append(math.hypot(x[j] - x[i], y[j] - y[i]) / (t[j] - t[i]))
    assert max(speeds) == pytest.approx(CRUISE, abs=SPEED_TOL), max(speeds)
    assert float(np.max(y)) == pytest.approx(LEG, abs=1.5)
