"""PX4 failure injection through MAVSDK 4.1.0's ``failure`` plugin against ``vfc run --flavour px4``.

MAV_CMD_INJECT_FAILURE is refused while SYS_FAILURE_EN is 0 (PX4's SensorGpsFailureInjector and simulator
only act with it set); with it set, GPS off and motor off become the simulator's faults (SIM_GPS_DISABLE,
SIM_ENGINE_FAIL/SIM_ENGINE_MUL). The reactions are judged on the run's logged truth (MCAP ``/vehicle/state``
and ``/vehicle/status``): GPS lost while hovering in Hold without a pilot's radio: PX4 has no position, so
it lands (Land, the vehicle descends and disarms on the ground); one of four motors off: a quadrotor cannot
stay up (PX4 has no reaction by default, FD_ACT_EN 0): it falls and the crash check disarms it.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from mavsdk.plugins.failure.failure import Failure, FailureError, FailureResult, FailureType, FailureUnit
from mavsdk.plugins.telemetry.telemetry import FlightMode
from test_px4_mavsdk import PHASE_TIMEOUT, Px4Client, sim_now
from test_px4_user import logged_flight, window

from logs.channels import MODES
from vfc.types import Mode

pytestmark = pytest.mark.protocol

SPEEDUP = 10
HOVER_ALT = 5.0        # m: set_takeoff_altitude
HOVER_TOL = 0.6        # m: the hover before each failure (estimator + baro)


def fly(c: Px4Client, kit) -> tuple[dict[str, float], dict[str, object]]:
    """Refused while disabled; then GPS off in a hover, restored; then a motor off in a hover."""
    m: dict[str, float] = {}
    v: dict[str, object] = {}
    wait = kit.wait_until
    failure = Failure(c.system)
    wait(lambda: c.ready() and c.truths and c.mode() == FlightMode.HOLD, PHASE_TIMEOUT, "ready, Hold", c.state)
    try:
        failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
        v["disabled"] = "injected"
    except FailureError as err:
        v["disabled"] = err.result
    v["SYS_FAILURE_EN"] = c.param.get_param_int("SYS_FAILURE_EN")
    c.param.set_param_int("SYS_FAILURE_EN", 1)
    failure = Failure(c.system)   # MAVSDK's plugin reads SYS_FAILURE_EN when it is made (and keeps it)
    c.action.set_takeoff_altitude(HOVER_ALT)

    def hover(what: str) -> None:
        c.action.arm()
        c.action.takeoff()
        wait(lambda: c.mode() == FlightMode.HOLD and abs(c.truths[-1].alt - c.telemetry.home().absolute_altitude_m
                                                         - HOVER_ALT) < 0.3, PHASE_TIMEOUT, what, c.state)
        time.sleep(0.3)

    hover("the hover before the GPS failure")
    m["gps"] = sim_now(c)
    failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
    wait(lambda: not c.telemetry.armed(), PHASE_TIMEOUT, "the landing without GPS", c.state)
    m["gps_landed"] = sim_now(c)
    failure.inject(FailureUnit.SENSOR_GPS, FailureType.OK, 0)
    wait(lambda: c.ready() and c.mode() == FlightMode.HOLD, PHASE_TIMEOUT, "ready again with GPS", c.state)

    hover("the hover before the motor failure")
    m["motor"] = sim_now(c)
    failure.inject(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, 1)
    wait(lambda: not c.telemetry.armed(), PHASE_TIMEOUT, "the fall and disarm", c.state)
    time.sleep(0.5)
    m["end"] = sim_now(c)
    return m, v


@pytest.fixture(scope="module")
def flight(launch_vehicle_module, protocol_kit, tmp_path_factory):
    """(marks, MAVSDK values, the run's log)."""
    (marks, values), log = logged_flight(launch_vehicle_module, tmp_path_factory.mktemp("px4_failure_logs"),
                                         lambda c, vehicle: fly(c, protocol_kit))
    return marks, values, log


@pytest.mark.timeout(300)
def test_injection_refused_while_disabled(flight):
    """SYS_FAILURE_EN reads 0 (PX4's default) and the injection is refused: MAVSDK raises (DENIED from the
    vehicle, or DISABLED when MAVSDK reads the parameter itself); the log shows no SIM_GPS_DISABLE change
    before the parameter was set."""
    m, v, log = flight
    assert v["SYS_FAILURE_EN"] == 0
    assert v["disabled"] in (FailureResult.DENIED, FailureResult.DISABLED), v["disabled"]
    changes = [(t, n, new) for t, n, _, new in log.param_changes() if n == "SIM_GPS_DISABLE"]
    assert changes and changes[0][0] >= m["gps"] - 0.5, changes


@pytest.mark.timeout(300)
def test_gps_failure_lands(flight):
    """GPS off in a 5 m hover: the vehicle switches to LAND (logged status), the truth descends to the ground
    without drifting more than 5 m (attitude and baro hold it level; no position) and the vehicle disarms."""
    m, _, log = flight
    check_gps_failure_lands(log, m)


def check_gps_failure_lands(log, m: dict[str, float]) -> None:
    """The logged reaction to GPS off (marks "gps", "gps_landed"), as the test above states (shared with
    tests/protocol/test_px4_grpc.py)."""
    st = window(log, "/vehicle/status", m["gps"], m["gps_landed"])
    modes = {MODES[int(i)] for i in st["mode"]}
    assert Mode.LAND in modes, modes
    s = window(log, "/vehicle/state", m["gps"], m["gps_landed"])
    assert abs(float(s["z"][0]) - HOVER_ALT) < HOVER_TOL
    assert float(s["z"][-1]) < 0.3 and s["on_ground"][-1] == 1
    drift = np.hypot(s["x"] - s["x"][0], s["y"] - s["y"][0])
    assert float(drift.max()) < 5.0, float(drift.max())
    assert st["armed"][-1] == 0


@pytest.mark.timeout(300)
def test_motor_failure_falls(flight):
    """Motor 1 off in a 5 m hover: the truth falls to the ground within 5 s of simulated time (a quadrotor
    cannot hover on three motors), the crash check marks it crashed or the vehicle disarms."""
    m, _, log = flight
    check_motor_failure_falls(log, m)


def check_motor_failure_falls(log, m: dict[str, float]) -> None:
    """The logged reaction to motor 1 off (marks "motor", "end"), as the test above states (shared with
    tests/protocol/test_px4_grpc.py)."""
    s = window(log, "/vehicle/state", m["motor"], m["end"])
    assert abs(float(s["z"][0]) - HOVER_ALT) < HOVER_TOL
    down = np.nonzero(s["z"] < 0.3)[0]
    assert len(down) and s["t"][down[0]] - m["motor"] < 5.0
    st = window(log, "/vehicle/status", m["motor"], m["end"])
    assert st["armed"][-1] == 0
