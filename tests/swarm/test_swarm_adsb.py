"""``vfc swarm --adsb``: each vehicle reports the others to its ground station as ADSB_VEHICLE, as ArduPilot's
AP_ADSB forwards the aircraft its receiver hears (libraries/AP_ADSB/AP_ADSB.cpp ``send_adsb_vehicle``: the list
once per second, ICAO address, position, geometric altitude, heading, velocities, callsign, emitter type, flags).

GIVEN ``vfc swarm --count 3 --instance N --adsb --speedup 5`` (sysid N+1..N+3 on the ground, 5 m apart east),
WHEN a pymavlink station listens on vehicle N+1's ground-station port,
THEN it hears ADSB_VEHICLE from sysid N+1 about ICAO N+2 and N+3 (never about itself): each at its home (base +
5 k m east) within POSITION_TOL, altitude within ALT_TOL of the field's 584 m AMSL, callsign VFC<sysid>, emitter
UAV, coordinates/altitude/heading/velocity/callsign valid; once per simulated second (counted against the
time_boot_ms of its GLOBAL_POSITION_INT over the same wall window, within one report).
"""

from __future__ import annotations

import time

import pytest

from sim.geodesy import Home, LocalTangentPlane
from vfc.app.options import DEFAULT_HOME
from vfc.testing.client import MavlinkClient
from vfc.testing.ports import free_instance
from vfc.testing.process import wait_for

pytestmark = pytest.mark.protocol

POSITION_TOL = 3.0     # m: each vehicle reports its own GPS-based estimate (0.5 m std per axis)
ALT_TOL = 3.0          # m: its estimated altitude (baro/GPS blend) on the ground
WAIT = 60.0            # wall s


@pytest.mark.timeout(180)
def test_each_vehicle_reports_the_others_as_adsb_vehicle(launch_swarm):
    n = free_instance(3)
    me, others = n + 1, (n + 2, n + 3)
    client = MavlinkClient(14550 + 10 * n)
    swarm = launch_swarm(["--count", "3", "--instance", str(n), "--adsb", "--speedup", "5", "--no-log"])
    detail = swarm.describe
    try:
        mav = client.mavlink
        wait_for(lambda: {m.ICAO_address for m in client.messages("ADSB_VEHICLE", me)} >= set(others), WAIT,
                 "ADSB_VEHICLE about both other vehicles", detail)
        start_wall = time.monotonic()
        first = client.last("GLOBAL_POSITION_INT", me)
        wait_for(lambda: client.last("GLOBAL_POSITION_INT", me).time_boot_ms - first.time_boot_ms >= 10_000,
                 WAIT, "10 simulated seconds", detail)
        last = client.last("GLOBAL_POSITION_INT", me)
        window = client.messages("ADSB_VEHICLE", me, start_wall)
    finally:
        client.close()
    assert swarm.stop() == 0, detail()
    seconds = (last.time_boot_ms - first.time_boot_ms) / 1000.0
    base = LocalTangentPlane(Home(*DEFAULT_HOME[:3]))
    assert {m.ICAO_address for m in window} == set(others), "a vehicle reported itself or a stranger"
    for k, icao in enumerate(others, start=1):
        reports = [m for m in window if m.ICAO_address == icao]
        assert abs(len(reports) - seconds) <= 1.5, f"ICAO {icao}: {len(reports)} reports in {seconds:.1f} s"
        for m in reports:
            e, north, _ = base.enu_from_geodetic(m.lat * 1e-7, m.lon * 1e-7, DEFAULT_HOME[2])
            assert abs(e - 5.0 * k) < POSITION_TOL and abs(north) < POSITION_TOL, (icao, e, north)
            assert abs(m.altitude / 1000.0 - DEFAULT_HOME[2]) < ALT_TOL, m
            assert m.altitude_type == mav.ADSB_ALTITUDE_TYPE_GEOMETRIC and m.emitter_type == mav.ADSB_EMITTER_TYPE_UAV
            assert m.callsign == f"VFC{icao}", m.callsign
            want = (mav.ADSB_FLAGS_VALID_COORDS | mav.ADSB_FLAGS_VALID_ALTITUDE | mav.ADSB_FLAGS_VALID_HEADING
                    | mav.ADSB_FLAGS_VALID_VELOCITY | mav.ADSB_FLAGS_VALID_CALLSIGN)
            assert m.flags & want == want, m.flags
