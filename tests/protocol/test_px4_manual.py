"""MANUAL_CONTROL in POSCTL after a takeoff, through MAVSDK 4.1.0's ``manual_control`` plugin, on
``vfc run --flavour px4``: sticks are velocities, centred sticks hold (PX4's Position mode). Judged on the run's
logged truth (MCAP ``/vehicle/state``).

The stick stream runs on its own thread at 20 Hz of wall time for the whole manual part (PX4 counts pilot
input lost after COM_RC_LOSS_T of silence); the test waits on simulated time seen through the truth.
"""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
from mavsdk.plugins.manual_control.manual_control import ManualControl
from mavsdk.plugins.telemetry.telemetry import FlightMode
from test_px4_mavsdk import PHASE_TIMEOUT, Px4Client, sim_now
from test_px4_user import logged_flight, window

pytestmark = pytest.mark.protocol

ALT = 5.0            # m: the takeoff
HOLD_S = 4.0         # simulated s each centred-stick hold is watched
PUSH_S = 7.0         # simulated s the pitch stick is held forward (the speed is reached within 5 s)
PUSH = 0.35          # the forward stick (MANUAL_CONTROL x = 350)

HOLD_DRIFT = 0.5     # m: the truth's largest horizontal movement over a centred-stick hold, once stopped
# deg: the track's direction vs the truth's heading while pushing forward (the vehicle flies along its
# estimated heading: the magnetometer-aided yaw's error, test_mavsdk's YAW_TOL)
TRACK_TOL = 5.0
ALT_TOL = 0.6        # m: the altitude throughout (centred throttle holds it)
STOP_S = 5.0         # simulated s allowed for the stop after the stick is released


class Sticks:
    """Streams MANUAL_CONTROL at 20 Hz of wall time from its own thread; ``set`` changes what is sent."""

    def __init__(self, control: ManualControl) -> None:
        self.control = control
        self.values = (0.0, 0.0, 0.5, 0.0)   # x pitch, y roll, z throttle (0.5 centred), r yaw
        self._stop = threading.Event()
        control.set_manual_control_input(*self.values)   # MAVSDK enters POSCTL only once input was set
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(0.05):
            self.control.set_manual_control_input(*self.values)

    def set(self, x: float = 0.0, y: float = 0.0, z: float = 0.5, r: float = 0.0) -> None:
        self.values = (x, y, z, r)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)


def fly(c: Px4Client, kit) -> dict[str, float]:
    """Takeoff to 5 m, POSCTL with centred sticks, forward stick, centred again; then Hold and land."""
    m: dict[str, float] = {}
    wait = kit.wait_until
    wait(lambda: c.ready() and c.truths and c.mode() == FlightMode.HOLD, PHASE_TIMEOUT, "ready, Hold", c.state)
    c.action.set_takeoff_altitude(ALT)
    c.action.arm()
    c.action.takeoff()
    home = c.telemetry.home().absolute_altitude_m
    wait(lambda: c.mode() == FlightMode.HOLD and abs(c.truths[-1].alt - home - ALT) < 0.3, PHASE_TIMEOUT,
         "the takeoff", c.state)
    control = ManualControl(c.system)
    sticks = Sticks(control)
    try:
        control.start_position_control()
        wait(lambda: c.mode() == FlightMode.POSCTL, PHASE_TIMEOUT, "POSCTL", c.state)

        def after(seconds: float, what: str) -> float:
            t0 = sim_now(c)
            wait(lambda: sim_now(c) >= t0 + seconds, PHASE_TIMEOUT, what, c.state)
            return t0

        m["hold1"] = after(HOLD_S, "the first centred hold")
        sticks.set(x=PUSH)
        m["push"] = after(PUSH_S, "the forward push")
        sticks.set()
        m["release"] = sim_now(c)
        after(STOP_S, "the stop")
        m["hold2"] = after(HOLD_S, "the second centred hold")
        m["hold2_end"] = sim_now(c)
        c.action.hold()
        wait(lambda: c.mode() == FlightMode.HOLD, PHASE_TIMEOUT, "Hold", c.state)
    finally:
        sticks.stop()
    c.action.land()
    wait(lambda: not c.telemetry.armed(), PHASE_TIMEOUT, "the landing", c.state)
    return m


@pytest.fixture(scope="module")
def flight(launch_vehicle_module, protocol_kit, tmp_path_factory):
    """(marks, the run's log)."""
    return logged_flight(launch_vehicle_module, tmp_path_factory.mktemp("px4_manual_logs"),
                         lambda c, vehicle: fly(c, protocol_kit))


def _horizontal_span(s: dict[str, np.ndarray]) -> float:
    return float(np.max(np.hypot(s["x"] - s["x"][0], s["y"] - s["y"][0])))


@pytest.mark.timeout(240)
def test_centred_sticks_hold(flight):
    """Centred sticks in POSCTL hold position: the truth moves at most HOLD_DRIFT over each HOLD_S hold (the
    first right after entering POSCTL from Hold, the second STOP_S after the stick is released: stopped), at
    ALT_TOL of 5 m."""
    m, log = flight
    check_centred_sticks_hold(log, m)


def check_centred_sticks_hold(log, m: dict[str, float]) -> None:
    """The holds of the test above (marks "hold1", "hold2"; shared with tests/protocol/test_px4_grpc.py)."""
    for start in (m["hold1"], m["hold2"]):
        s = window(log, "/vehicle/state", start, start + HOLD_S)
        assert len(s["t"]) > 50
        assert _horizontal_span(s) < HOLD_DRIFT, (start, _horizontal_span(s))
        assert float(np.max(np.abs(s["z"] - ALT))) < ALT_TOL


@pytest.mark.timeout(240)
def test_forward_stick_is_a_forward_velocity(flight):
    """The pitch stick forward is a velocity along the heading: over the push the truth moves forward (along
    its heading) by more than 1 m per second of its last 2 s, at a speed steady to 20% over them,
    along a track within TRACK_TOL of the heading, at ALT_TOL of 5 m; released, it stops (the second hold)."""
    m, log = flight
    check_forward_stick(log, m)


def check_forward_stick(log, m: dict[str, float]) -> None:
    """The push of the test above (marks "push", "release"; shared with tests/protocol/test_px4_grpc.py)."""
    s = window(log, "/vehicle/state", m["push"], m["release"])
    yaw = float(s["yaw"][0])
    fwd = (s["x"] - s["x"][0]) * math.cos(yaw) + (s["y"] - s["y"][0]) * math.sin(yaw)
    side = -(s["x"] - s["x"][0]) * math.sin(yaw) + (s["y"] - s["y"][0]) * math.cos(yaw)
    half = s["t"] >= m["push"] + PUSH_S - 2.0   # the last 2 s: at speed
    speed = (s["vx"] * math.cos(yaw) + s["vy"] * math.sin(yaw))[half]
    assert float(fwd[-1]) > 2.0 * 1.0, float(fwd[-1])
    assert float(speed.min()) > 0.8 * float(speed.max()), (float(speed.min()), float(speed.max()))
    track = math.degrees(math.atan2(float(side[-1]), float(fwd[-1])))
    assert abs(track) < TRACK_TOL, track
    assert float(np.max(np.abs(s["z"] - ALT))) < ALT_TOL
