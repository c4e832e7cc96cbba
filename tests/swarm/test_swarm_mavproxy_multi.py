"""MAVProxy 1.8.75 in its multi-vehicle mode flies 3 vehicles of one ``vfc swarm`` over one shared port.

GIVEN ``vfc swarm --count 3 --instance N --shared-port P`` (sysid N+1..N+3, 5 m apart east) and MAVProxy
with ``--master=udpout:127.0.0.1:P`` (one link carrying all three), a pymavlink observer on each vehicle's
own ground-station port 14550 + 10 i recording where it really flew,
WHEN for each vehicle MAVProxy is told ``vehicle <sysid>`` (its target system), ``mode guided``, ``arm
throttle``, ``takeoff <alt>`` (10, 14, 18 m: one altitude each, so their squares never meet) and ``wp load``
of its own QGC WPL 110 square (25 m sides, from its home), then ``mode auto``,
THEN MAVProxy detects the three vehicles on its one link; each vehicle (and only it) takes off, announces
"Mission complete" and passes within WP_TOL of each of its waypoints (its observer's GLOBAL_POSITION_INT).

MAVProxy is driven as in tests/protocol/test_mavproxy.py (its console class is loaded from there), and its
replies are awaited as COMMAND_ACK lines: its prompt and its ARMED/DISARMED lines follow the link, not the
selected vehicle (switching to a vehicle in the state of the previous one prints nothing).
"""

from __future__ import annotations

import importlib.util
import sys
import time
from pathlib import Path

import pytest

from sim.geodesy import Home, LocalTangentPlane, distance_m
from vfc.app.options import DEFAULT_HOME
from vfc.testing.client import MavlinkClient
from vfc.testing.ports import free_instance, free_udp_port
from vfc.testing.process import wait_for

MAVPROXY = Path(sys.executable).with_name("mavproxy.py")
pytestmark = [pytest.mark.protocol,
              pytest.mark.skipif(not MAVPROXY.exists(), reason=f"MAVProxy is not installed ({MAVPROXY} missing)")]

ALTITUDES = (10.0, 14.0, 18.0)   # m above home, per vehicle
SIDE = 25.0                      # m, the square's side
ALT_TOL = 1.0                    # m, altitude after takeoff
WP_TOL = 3.0                     # m, closest approach of the observed track to each waypoint
WAIT = 60.0                      # wall s for any one step


def _console_class():
    path = Path(__file__).resolve().parents[1] / "protocol" / "test_mavproxy.py"
    spec = importlib.util.spec_from_file_location("_vfc_mavproxy_console", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.MavproxyConsole


def _square(path: Path, east: float, alt: float) -> list[tuple[float, float]]:
    """A QGC WPL 110 square from the home ``east`` m east of the base; returns its waypoints (lat, lon)."""
    plane = LocalTangentPlane(Home(*DEFAULT_HOME[:3]))
    home = plane.geodetic_from_enu(east, 0.0, 0.0)
    corners = [plane.geodetic_from_enu(east + e, n, 0.0) for e, n in ((0, SIDE), (SIDE, SIDE), (SIDE, 0))]
    lines = ["QGC WPL 110", f"0\t1\t0\t16\t0\t0\t0\t0\t{home[0]:.8f}\t{home[1]:.8f}\t{DEFAULT_HOME[2]:.6f}\t1",
             f"1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t{alt:.6f}\t1"]
    lines += [f"{k}\t0\t3\t16\t0\t0\t0\t0\t{lat:.8f}\t{lon:.8f}\t{alt:.6f}\t1"
              for k, (lat, lon, _) in enumerate(corners, start=2)]
    path.write_text("\n".join(lines) + "\n")
    return [(lat, lon) for lat, lon, _ in corners]


@pytest.mark.timeout(400)
def test_mavproxy_multi_vehicle_flies_three_missions_over_one_port(tmp_path, launch_swarm):
    console_class = _console_class()
    n = free_instance(3)
    port = free_udp_port()
    sysids = [n + 1 + k for k in range(3)]
    observers = {s: MavlinkClient(14550 + 10 * (s - 1), heartbeat=False) for s in sysids}
    swarm = launch_swarm(["--count", "3", "--instance", str(n), "--shared-port", str(port), "--speedup", "3",
                          "--no-log", "--param", "DISARM_DELAY=0"])
    mp = console_class(f"udpout:127.0.0.1:{port}", tmp_path)
    try:
        for s in sysids:
            mp.expect(rf"Detected vehicle {s}:1", WAIT)
        for s in sysids:   # armable (SYS_STATUS' pre-arm bit), as a pilot would wait for it
            wait_for(lambda s=s: (m := observers[s].last("SYS_STATUS", s)) is not None
                     and m.onboard_control_sensors_health & observers[s].mavlink.MAV_SYS_STATUS_PREARM_CHECK,
                     WAIT, f"sysid {s} armable", swarm.describe)
        waypoints = {}
        for k, (s, alt) in enumerate(zip(sysids, ALTITUDES)):
            waypoints[s] = _square(tmp_path / f"square{s}.waypoints", 5.0 * k, alt)
            mark = mp.send(f"vehicle {s}")
            mp.expect(rf"Set vehicle {s}\b", WAIT, mark)
            mark = mp.send("mode guided")
            mp.expect(r"COMMAND_ACK: DO_SET_MODE: ACCEPTED", WAIT, mark)
            mark = mp.send("arm throttle")
            mp.expect(r"COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED", WAIT, mark)
            mp.send(f"takeoff {alt:g}")
            obs = observers[s]
            wait_for(lambda obs=obs, s=s, alt=alt: abs(obs.relative_alt(s) - alt) < ALT_TOL, WAIT,
                     f"sysid {s} at {alt:g} m", lambda obs=obs, s=s: f"at {obs.relative_alt(s):.2f} m")
            mark = mp.send(f"wp load {tmp_path / f'square{s}.waypoints'}")
            mp.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED", WAIT, mark)
        started = time.monotonic()
        for s in sysids:
            mark = mp.send(f"vehicle {s}")
            mp.expect(rf"Set vehicle {s}\b", WAIT, mark)
            mark = mp.send("mode auto")
            mp.expect(r"COMMAND_ACK: DO_SET_MODE: ACCEPTED", WAIT, mark)
        for s in sysids:
            wait_for(lambda s=s: any(m.text.startswith("Mission complete")
                                     for m in observers[s].messages("STATUSTEXT", s, started)), 3 * WAIT,
                     f"sysid {s}: Mission complete", swarm.describe)
    finally:
        mp.close()
        for obs in observers.values():
            obs.close()
    assert swarm.stop() == 0, swarm.describe()
    for s in sysids:
        track = observers[s].positions(s, since=started)
        assert observers[s].sysids() == {s}, f"port of sysid {s} heard {observers[s].sysids()}"
        for lat, lon in waypoints[s]:
            closest = min(distance_m(lat, lon, p[0], p[1]) for p in track)
            assert closest < WP_TOL, f"sysid {s}: waypoint {lat:.7f},{lon:.7f}: closest approach {closest:.2f} m"
