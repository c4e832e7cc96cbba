"""Must-show 3 of "MCAP flight logs": a killed run keeps its log but the last second; a stopped one is whole.

GIVEN a ``vfc run`` flying (GUIDED takeoff, climbing) with a pymavlink client watching,
WHEN it is killed with SIGKILL,
THEN ``logs.read`` opens the file (``complete`` False) and its last ``/vehicle/state`` sample is at most one
simulated second (the writer's flush period) before the vehicle's simulated time at the kill, known from
below by the last GLOBAL_POSITION_INT ``time_boot_ms`` the client received; and the cut log re-simulates
exactly up to where it ends.
GIVEN a run stopped with SIGTERM (the scripted flight), THEN the file has its summary: mcap's indexed reader
(``make_reader``) reads it, ``complete`` is True, and its last sample is the time the vehicle said it stopped.
"""

from __future__ import annotations

import os
import re
import signal
import time

import pytest
from mcap.reader import make_reader

import logs
from logs.writer import DEFAULT_RATE

pytestmark = [pytest.mark.protocol, pytest.mark.timeout(120)]

FLUSH_PERIOD = 1.0   # s of simulated time (logs.writer.FLUSH_PERIOD): the most a kill may lose


def test_sigkill_mid_flight_loses_at_most_the_last_second(launch_vehicle, mavlink_client, e2e_kit):
    """Killed 5 m up in a climb to 20 m: last logged t >= last time_boot_ms seen - 1 s (flush period)."""
    kit = e2e_kit
    v = launch_vehicle.start(speedup=kit.speedup, args=["--seed", "3"])
    c = mavlink_client(v.port)
    kit.wait_until(lambda: c.last("HEARTBEAT", v.sysid), 10, "a HEARTBEAT", v.describe)
    c.conn.target_system, c.conn.target_component = v.sysid, 1
    kit.arm_and_take_off(c, v, alt=20.0)
    kit.wait_until(lambda: c.relative_alt(v.sysid) > 5.0, 30, "5 m of the climb", v.describe)
    path = kit.log_path(v)
    os.killpg(v.process.pid, signal.SIGKILL)
    v.process.wait(5)
    time.sleep(0.2)   # datagrams already on the way arrive
    t_seen = c.last("GLOBAL_POSITION_INT", v.sysid).time_boot_ms / 1000.0

    flight = logs.read(path)
    assert not flight.complete, "a killed run cannot have written its summary"
    state = flight.series("/vehicle/state")
    t_last = float(state["t"][-1])
    assert t_last >= t_seen - FLUSH_PERIOD, (t_last, t_seen)
    assert state["z"][-1] > 1.0, "the kill came mid-flight and the log shows the vehicle in the air"

    resim = kit.vfc("replay", str(path), "--resim")
    assert resim.returncode == 0, resim.stdout + resim.stderr
    assert "cut short" in resim.stdout and "matches the log bit for bit" in resim.stdout, resim.stdout


def test_sigterm_writes_a_complete_indexed_file(scripted_flight):
    """SIGTERM: summary present (make_reader's statistics count every message logs.read sees), complete is
    True, and the last state sample is within one log period (0.05 s: 20 Hz) of the 'stopped at t' the vehicle
    printed (rounded to 0.1 s: +-0.05 s), with 1 ms for the decimal rounding of both figures."""
    with open(scripted_flight.log, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    flight = logs.read(scripted_flight.log)
    assert flight.complete
    assert summary.statistics.message_count == sum(flight.topics.values())
    stopped = re.search(r"stopped at t = ([0-9.]+) s", scripted_flight.vehicle.output())
    assert stopped is not None, scripted_flight.vehicle.output()
    t_last = float(flight.series("/vehicle/state")["t"][-1])
    assert abs(t_last - float(stopped.group(1))) <= 1 / DEFAULT_RATE + 0.05 + 0.001, (t_last, stopped.group(1))
