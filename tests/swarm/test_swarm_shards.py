"""``vfc swarm --workers K`` (vfc.app.swarm_shards): one swarm clock across K worker processes.

* Determinism: GIVEN ``vfc swarm --count 4 --workers 2 --wind 3,45,1.5 --seed 4 --speedup max --duration 12``
  run twice (no ground station: nothing from outside), THEN every vehicle's logged ``/vehicle/state`` (truth,
  with the shared gusts in its wind fields) and ``/vehicle/estimate`` (its seeded sensors' noise) are equal
  byte for byte between the runs, and equal to the same swarm in one process (no collision happens, so the
  barrier's collision period changes nothing): the wind of every worker is the one seeded field.
* Across shards: GIVEN 2 vehicles on 2 workers (``--param VFC_EST_TRUTH=1``: each controller flies on its
  true state, so two targets at one point put both airframes there), WHEN a pymavlink station on each
  vehicle's port takes it off to 8 m and sends both to the point between them, THEN the coordinator prints the
  collision of sysid N+1 and N+2, each station hears its vehicle's "Crash: collision with vehicle ..."
  STATUSTEXT (EMERGENCY) and sees it disarm; and ``vfc swarm --resim`` of the two logs re-simulates the run
  in one process bit for bit, the collision included (at the default ``--barrier-ticks 8`` and at 3, whose
  barriers do not fall on the once-a-second ADSB ticks). With ``--adsb`` a vehicle of worker 0 reports the
  vehicle of worker 1 as ADSB_VEHICLE.
* Bad combinations are refused before any vehicle starts: more workers than vehicles; ``--shared-port``. A
  port in use by a vehicle of worker 1 is the error of one process (exit 2, naming the URL and port), and
  worker 0, which had started, ends too (the command returns; its port is free again).
"""

from __future__ import annotations

import socket
import subprocess
import sys

import pytest

import logs
from sim.geodesy import Home, LocalTangentPlane
from vfc.app.cli import main
from vfc.app.options import DEFAULT_HOME
from vfc.app.swarm_shards import shard_slices
from vfc.testing.client import MavlinkClient
from vfc.testing.ports import free_instance
from vfc.testing.process import wait_for

WAIT = 90.0            # wall s, beside other sessions' load
ALTITUDE = 8.0         # m above home
SPACING = 5.0          # m between the two homes (the default --auto-offset-line 90,5)
POSITION_ONLY = 0b110111111000


def test_slices_are_contiguous_and_even():
    assert shard_slices(10, 3) == [range(0, 4), range(4, 7), range(7, 10)]
    assert shard_slices(100, 2) == [range(0, 50), range(50, 100)]
    assert shard_slices(2, 2) == [range(0, 1), range(1, 2)]


@pytest.mark.parametrize(("argv", "message"), [
    (["--count", "2", "--workers", "3"], "--workers 3: more workers than vehicles (--count 2)"),
    (["--count", "4", "--workers", "2", "--shared-port", "14700"],
     "--shared-port 14700 cannot be used with --workers 2"),
    (["--count", "2", "--workers", "0"], "--workers: 0 outside [1, 64]"),
])
def test_bad_worker_options_are_refused(capsys, argv, message):
    try:
        code = main(["swarm", "--no-log", *argv])
    except SystemExit as stop:   # argparse's own range check
        code = stop.code
    assert code == 2
    assert message in capsys.readouterr().err


@pytest.mark.timeout(120)
def test_a_port_in_use_in_one_worker_is_an_error_and_every_worker_ends(tmp_path):
    taken, port = _sink_port()   # vehicle 1's udpin port (port + 10 for the swarm's vehicle 1)
    taken.close()
    blocker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        blocker.bind(("127.0.0.1", port + 10))
    except OSError:
        blocker.close()
        pytest.skip(f"port {port + 10} is someone else's")
    try:
        run = subprocess.run([sys.executable, "-m", "vfc", "swarm", "--count", "2", "--workers", "2", "--no-log",
                              "--speedup", "max", "--mavlink", f"udpin:127.0.0.1:{port}"], capture_output=True,
                             text=True, timeout=100)
    finally:
        blocker.close()
    assert run.returncode == 2, run.stdout + run.stderr
    assert f"--mavlink udpin:127.0.0.1:{port + 10}: UDP port {port + 10} on 127.0.0.1 is in use" in run.stderr, \
        run.stderr
    free = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        free.bind(("127.0.0.1", port))   # worker 0 closed its vehicle's link on the way out
    finally:
        free.close()


def _sink_port() -> tuple[socket.socket, int]:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    return s, s.getsockname()[1]


def _run(tmp_path, name: str, workers: int) -> dict[int, tuple[list[bytes], list[bytes]]]:
    """A headless swarm of 4 (its telemetry to a socket nobody reads); each sysid's state and estimate."""
    sink, port = _sink_port()
    logdir = tmp_path / name
    try:
        run = subprocess.run([sys.executable, "-m", "vfc", "swarm", "--count", "4", "--workers", str(workers),
                              "--wind", "3,45,1.5", "--seed", "4", "--speedup", "max", "--duration", "12",
                              "--log-dir", str(logdir), "--mavlink", f"udpout:127.0.0.1:{port}"],
                             capture_output=True, text=True, timeout=300)
    finally:
        sink.close()
    assert run.returncode == 0, run.stdout + run.stderr
    out = {}
    for path in sorted(logdir.glob("*.mcap")):
        flight = logs.read(path)
        out[int(flight.run["sysid"])] = (flight.raw("/vehicle/state"), flight.raw("/vehicle/estimate"))
    assert sorted(out) == [1, 2, 3, 4], run.stdout
    return out


@pytest.mark.timeout(600)
def test_a_sharded_swarm_flies_the_same_bit_for_bit(tmp_path):
    first, second, single = _run(tmp_path, "a", 2), _run(tmp_path, "b", 2), _run(tmp_path, "one", 1)
    for sysid in first:
        state, estimate = first[sysid]
        assert len(state) >= 12 * 20 - 1 and len(estimate) >= 12 * 20 - 1, f"sysid {sysid}: too few samples"
        assert len({s[8:] for s in state[:200]}) > 1, "the logged truth did not change (no gusts?)"
        assert first[sysid] == second[sysid], f"sysid {sysid}: two sharded runs differ"
        assert first[sysid] == single[sysid], f"sysid {sysid}: the sharded run differs from one process"


def _fly_up(c: MavlinkClient, sysid: int, detail) -> None:
    mav = c.mavlink
    wait_for(lambda: (m := c.last("SYS_STATUS", sysid)) is not None
             and m.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK, WAIT, f"sysid {sysid} armable",
             detail)
    for command, params in ((mav.MAV_CMD_DO_SET_MODE, (mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)),
                            (mav.MAV_CMD_COMPONENT_ARM_DISARM, (1,)),
                            (mav.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, ALTITUDE))):
        ack = c.command_long(sysid, command, *params, timeout=10.0)
        assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, f"sysid {sysid}: {command}: {ack}"


@pytest.mark.protocol
@pytest.mark.timeout(600)
@pytest.mark.parametrize("barrier_ticks", ["8", "3"])
def test_vehicles_of_two_workers_collide_see_each_other_and_resimulate_exactly(tmp_path, launch_swarm,
                                                                               barrier_ticks):
    n = free_instance(2)
    sysids = (n + 1, n + 2)
    clients = [MavlinkClient(14550 + 10 * (n + k)) for k in range(2)]
    logdir = tmp_path / "logs"
    swarm = launch_swarm(["--count", "2", "--workers", "2", "--instance", str(n), "--param", "VFC_EST_TRUTH=1",
                          "--adsb", "--wind", "2,45,0.5", "--seed", "3", "--speedup", "3", "--log-dir", str(logdir),
                          "--barrier-ticks", barrier_ticks])
    detail = swarm.describe
    try:
        wait_for(lambda: "worker 1: sysid" in swarm.output(), WAIT, "the workers started", detail)
        mav = clients[0].mavlink
        for s, c in zip(sysids, clients):
            _fly_up(c, s, detail)
        wait_for(lambda: {m.ICAO_address for m in clients[0].messages("ADSB_VEHICLE", sysids[0])} == {sysids[1]},
                 WAIT, "ADSB_VEHICLE about the other worker's vehicle", detail)
        wait_for(lambda: all(abs(c.relative_alt(s) - ALTITUDE) < 0.5 for s, c in zip(sysids, clients)), WAIT,
                 "both at 8 m", detail)
        lat, lon, _ = LocalTangentPlane(Home(*DEFAULT_HOME[:3])).geodetic_from_enu(SPACING / 2, 0.0, 0.0)
        for s, c in zip(sysids, clients):
            c.send(lambda m, s=s: m.set_position_target_global_int_send(
                0, s, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, POSITION_ONLY, round(lat * 1e7), round(lon * 1e7),
                ALTITUDE, 0, 0, 0, 0, 0, 0, 0, 0))
        wait_for(lambda: "vfc: collision at t" in swarm.output(), WAIT, "the collision", detail)
        for (s, c), other in zip(zip(sysids, clients), reversed(sysids)):
            wait_for(lambda s=s, c=c, other=other: any(
                m.text.startswith(f"Crash: collision with vehicle {other}") and m.severity == mav.MAV_SEVERITY_EMERGENCY
                for m in c.messages("STATUSTEXT", s)), WAIT, f"sysid {s}'s crash text", detail)
            wait_for(lambda s=s, c=c: c.armed(s) is False, WAIT, f"sysid {s} disarmed", detail)
    finally:
        for c in clients:
            c.close()
    assert swarm.stop() == 0, detail()
    assert f"sysid {sysids[0]} and {sysids[1]}" in swarm.output(), detail()
    assert swarm.output().count("vfc: collision at t") == 1, detail()
    paths = sorted(logdir.glob("*.mcap"))
    assert len(paths) == 2, paths
    run = subprocess.run([sys.executable, "-m", "vfc", "swarm", "--resim", *map(str, paths)], capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "re-simulation of the swarm of 2 matches its logs bit for bit" in run.stdout, run.stdout
    assert "1 collision(s)" in run.stdout, run.stdout
