"""``vfc swarm --resim LOG...``: a swarm run re-simulated from its per-vehicle logs matches them bit for bit.

GIVEN ``vfc swarm --count 3 --instance N --wind 3,45,1.5 --seed 4`` (gusts: the shared wind field matters)
with a pymavlink station on sysid N+2's port that puts it in GUIDED, arms it and takes it off to 6 m, and
another station on sysid N+3's port that only listens (its heartbeats are logged traffic too),
WHEN the swarm is stopped and ``vfc swarm --resim`` is given the three logs,
THEN it exits 0 and says every logged ``/vehicle/state`` sample of every vehicle matched; with the log of
another run in place of one vehicle's it refuses (exit 2: the logs are of different runs).
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from vfc.testing.client import MavlinkClient
from vfc.testing.ports import free_instance
from vfc.testing.process import wait_for

pytestmark = pytest.mark.protocol

WAIT = 60.0
ALTITUDE = 6.0


def _resim(paths) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "vfc", "swarm", "--resim", *map(str, paths)], capture_output=True,
                          text=True, timeout=300)


@pytest.mark.timeout(400)
def test_a_swarm_run_resimulates_bit_for_bit(tmp_path, launch_swarm):
    n = free_instance(3)
    flier, listener = n + 2, n + 3
    clients = {flier: MavlinkClient(14550 + 10 * (flier - 1)), listener: MavlinkClient(14550 + 10 * (listener - 1))}
    logdir = tmp_path / "logs"
    swarm = launch_swarm(["--count", "3", "--instance", str(n), "--wind", "3,45,1.5", "--seed", "4",
                          "--speedup", "4", "--log-dir", str(logdir)])
    try:
        c = clients[flier]
        mav = c.mavlink
        wait_for(lambda: (m := c.last("SYS_STATUS", flier)) is not None
                 and m.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK, WAIT, "armable",
                 swarm.describe)
        for command, params in ((mav.MAV_CMD_DO_SET_MODE, (mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)),
                                (mav.MAV_CMD_COMPONENT_ARM_DISARM, (1,)),
                                (mav.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, ALTITUDE))):
            ack = c.command_long(flier, command, *params, timeout=10.0)
            assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, ack
        wait_for(lambda: abs(c.relative_alt(flier) - ALTITUDE) < 0.5, WAIT, "at 6 m", swarm.describe)
    finally:
        for cl in clients.values():
            cl.close()
    assert swarm.stop() == 0, swarm.describe()
    paths = sorted(logdir.glob("*.mcap"))
    assert len(paths) == 3, paths
    run = _resim(paths)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "re-simulation of the swarm of 3 matches its logs bit for bit" in run.stdout, run.stdout

    other = tmp_path / "other"
    solo = launch_swarm(["--count", "1", "--instance", str(n), "--duration", "2", "--speedup", "max",
                         "--log-dir", str(other)])
    assert solo.process.wait(120) == 0, solo.describe()
    mixed = [p for p in paths if f"_sys{n + 1}." not in p.name] + sorted(other.glob("*.mcap"))
    run = _resim(mixed)
    assert run.returncode == 2, run.stdout + run.stderr
    assert "the logs are of different vfc swarm runs" in run.stderr, run.stderr
