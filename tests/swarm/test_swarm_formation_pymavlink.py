"""``vfc swarm`` over real UDP on 127.0.0.1: a pymavlink ground station flies its vehicles in formation.

GIVEN ``vfc swarm --count 10 --instance N`` (sysid N+1 .. N+10, 5 m apart on a line to the east,
``--auto-offset-line 90,5``), one pymavlink station per vehicle on its per-instance ground-station port
14550 + 10 (N + k) (sim_vehicle.py's first MAVProxy output of instance N + k),
WHEN each station puts its vehicle in GUIDED, arms it, takes it off to 10 m (COMMAND_LONG, as in ArduPilot's
MAVProxy "mode guided / arm throttle / takeoff"), then the ground station flies a moving line: every 0.2 s it
sends each vehicle SET_POSITION_TARGET_GLOBAL_INT (GLOBAL_RELATIVE_ALT_INT, position only) for its slot,
5 k m east of the base location and V * (t - t0) north, t the simulated time of the vehicles' telemetry,
THEN the swarm's logged truth (one MCAP per vehicle, each vehicle's truth in its own home frame, placed on
the base location's tangent plane by the log's home) shows the line moved at least 15 m north and every
vehicle's offset from vehicle 0 within FORMATION_TOL of its nominal (5 k, 0, 0) m at every sample after
SETTLE s of formation flight.

Sources: ArduPilot Tools/autotest/sim_vehicle.py (--count, -I, --auto-sysid, --auto-offset-line; instance i
on ports 14550 + 10 i), ArduCopter GCS_Mavlink.cpp SET_POSITION_TARGET_GLOBAL_INT in GUIDED.
"""

from __future__ import annotations

import math
import time

import pytest

import logs
from sim.geodesy import Home, LocalTangentPlane
from vfc.app.options import DEFAULT_HOME
from vfc.testing.client import MavlinkClient
from vfc.testing.ports import free_instance
from vfc.testing.process import wait_for

pytestmark = pytest.mark.protocol

COUNT = 10
SPACING = 5.0            # m between neighbours (east)
ALTITUDE = 10.0          # m above home
SPEED = 1.0              # m/s of the line, north
FORMATION_S = 20.0       # simulated s of formation flight
SETTLE = 3.0             # simulated s after the line starts before the formation is judged
# m, each vehicle's offset from vehicle 0 against its nominal offset. Each vehicle navigates on its own GPS, whose
# error wanders slowly (sim.sensors.GpsConfig: 0.5 m std per horizontal axis, 0.8 m vertical, 300 s correlation):
# the difference of two receivers' errors has 0.7 m / 1.1 m std per axis, and that is what a GPS formation holds.
FORMATION_TOL = 3.0
SPEEDUP = 2
WAIT = 60.0              # wall s for any one step (a loaded machine)
POSITION_ONLY = 0b110111111000   # type_mask: ignore velocity, acceleration, yaw, yaw rate


@pytest.mark.timeout(400)
def test_pymavlink_flies_a_swarm_in_a_moving_line(tmp_path, launch_swarm):
    n = free_instance(COUNT)   # instances 100..200 with 14550 + 10 i free (14551 + 10 i is nobody's here)
    sysids = [n + 1 + k for k in range(COUNT)]
    clients = [MavlinkClient(14550 + 10 * (n + k)) for k in range(COUNT)]
    swarm = launch_swarm(["--count", str(COUNT), "--instance", str(n), "--auto-offset-line", f"90,{SPACING:g}",
                          "--speedup", str(SPEEDUP), "--log-dir", str(tmp_path / "logs")])

    def detail() -> str:
        alts = ", ".join(f"{s}: {c.relative_alt(s):.1f} m" for s, c in zip(sysids, clients))
        return f"altitudes {alts}; {swarm.describe()}"

    try:
        mav = clients[0].mavlink
        prearm = mav.MAV_SYS_STATUS_PREARM_CHECK
        for s, c in zip(sysids, clients):
            wait_for(lambda s=s, c=c: (m := c.last("SYS_STATUS", s)) is not None
                     and m.onboard_control_sensors_health & prearm, WAIT, f"sysid {s} armable", detail)
            assert c.sysids() == {s}, f"port {c.port} heard sysids {sorted(c.sysids())}"
        for s, c in zip(sysids, clients):
            for command, params in ((mav.MAV_CMD_DO_SET_MODE, (mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)),
                                    (mav.MAV_CMD_COMPONENT_ARM_DISARM, (1,)),
                                    (mav.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, ALTITUDE))):
                ack = c.command_long(s, command, *params, timeout=10.0)
                assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, f"sysid {s}: {command}: {ack}"
        wait_for(lambda: all(abs(c.relative_alt(s) - ALTITUDE) < 0.5 for s, c in zip(sysids, clients)), WAIT,
                 "every vehicle at 10 m", detail)

        base = LocalTangentPlane(Home(*DEFAULT_HOME[:3]))

        def sim_time() -> float:
            return clients[0].last("GLOBAL_POSITION_INT", sysids[0]).time_boot_ms / 1000.0

        t0 = sim_time()
        while (elapsed := sim_time() - t0) < FORMATION_S:
            north = SPEED * elapsed
            for k, (s, c) in enumerate(zip(sysids, clients)):
                lat, lon, _ = base.geodetic_from_enu(SPACING * k, north, 0.0)
                c.send(lambda m, s=s, lat=lat, lon=lon: m.set_position_target_global_int_send(
                    0, s, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, POSITION_ONLY, round(lat * 1e7),
                    round(lon * 1e7), ALTITUDE, 0, 0, 0, 0, 0, 0, 0, 0))
            time.sleep(0.2)
            assert swarm.process.poll() is None, detail()
    finally:
        for c in clients:
            c.close()
    assert swarm.stop() == 0, detail()

    # The logged truth, one MCAP per vehicle (named by sysid), on the base location's tangent plane.
    paths = {s: next((tmp_path / "logs").glob(f"*_sys{s}.mcap")) for s in sysids}
    tracks = {}
    for s, path in paths.items():
        flight = logs.read(path)
        home = flight.run["home_resolved"]
        origin = base.enu_from_geodetic(*home[:3])
        state = flight.series("/vehicle/state")
        tracks[s] = {round(t * 1000): (origin[0] + x, origin[1] + y, origin[2] + z)
                     for t, x, y, z in zip(state["t"], state["x"], state["y"], state["z"])}
    start = round((t0 + SETTLE) * 1000)
    times = sorted(t for t in set.intersection(*(set(tr) for tr in tracks.values())) if start <= t)
    times = [t for t in times if t <= round((t0 + FORMATION_S) * 1000)]
    assert len(times) > 100, f"only {len(times)} common samples in the formation window"
    lead = tracks[sysids[0]]
    moved = lead[times[-1]][1] - lead[round(t0 * 1000) if round(t0 * 1000) in lead else times[0]][1]
    assert moved > 15.0, f"the line moved only {moved:.1f} m north"
    worst = (0.0, None, None)
    for t in times:
        p0 = lead[t]
        for k, s in enumerate(sysids[1:], start=1):
            p = tracks[s][t]
            err = math.dist((p[0] - p0[0], p[1] - p0[1], p[2] - p0[2]), (SPACING * k, 0.0, 0.0))
            if err > worst[0]:
                worst = (err, s, t / 1000)
    assert worst[0] < FORMATION_TOL, (f"formation error {worst[0]:.2f} m (sysid {worst[1]} at t {worst[2]:.2f} s) "
                                      f"over {FORMATION_TOL} m")
