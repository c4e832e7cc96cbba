"""MAVSDK 4.1.0 (the native binding, sync API) connects to 2 vehicles of one ``vfc swarm`` at once.

GIVEN ``vfc swarm --count 2 --instance N --speedup 5`` (sysid N+1 and N+2, 5 m apart to the east),
WHEN one MAVSDK instance (a ground station) listens on both vehicles' ground-station ports (14550 + 10 i,
``udpin://``), waits for two autopilots, and through each ``System``'s Action plugin arms and takes off to its
own altitude (4 m for the first, 7 m for the second; ``set_takeoff_altitude`` + ``takeoff``),
THEN MAVSDK sees two systems with the two sysids, each armed, each at its own relative altitude within
ALT_TOL at the same moment, and their positions (MAVSDK's telemetry, GPS-based) 5 m apart east within
PLACE_TOL.
"""

from __future__ import annotations

import math

import pytest
from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk, log_subscribe, log_unsubscribe
from mavsdk.plugins.action.action import Action
from mavsdk.plugins.telemetry.telemetry import Telemetry

from sim.geodesy import Home, LocalTangentPlane
from vfc.testing.ports import free_instance
from vfc.testing.process import wait_for

pytestmark = pytest.mark.protocol

ALTITUDES = (4.0, 7.0)     # m above home, first and second vehicle
ALT_TOL = 0.7              # m: MAVSDK's relative altitude (the vehicle's estimate) against the takeoff target
PLACE_TOL = 2.0            # m: the east spacing by the two vehicles' own GPS (0.5 m std per axis each)
SPACING = 5.0              # m, --auto-offset-line 90,5
WAIT = 60.0                # wall s for any one step (a loaded machine)


@pytest.mark.timeout(240)
def test_one_mavsdk_flies_two_vehicles_of_one_swarm(launch_swarm):
    n = free_instance(2)
    sysids = (n + 1, n + 2)
    log_subscribe(lambda *_: True)   # MAVSDK's console chatter stays out of the test log
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    for k in range(2):
        result = sdk.add_any_connection(f"udpin://127.0.0.1:{14550 + 10 * (n + k)}")
        assert result == ConnectionResult.SUCCESS, result
    swarm = launch_swarm(["--count", "2", "--instance", str(n), "--speedup", "5", "--no-log"])

    def detail() -> str:
        return f"systems {[s.get_system_id() for s in sdk.get_systems()]}; {swarm.describe()}"

    try:
        wait_for(lambda: sum(1 for s in sdk.get_systems() if s.has_autopilot()) == 2, WAIT,
                 "MAVSDK to see two autopilots", detail)
        systems = {s.get_system_id(): s for s in sdk.get_systems()}
        assert set(systems) == set(sysids), detail()
        telemetry = {sid: Telemetry(systems[sid]) for sid in sysids}
        action = {sid: Action(systems[sid]) for sid in sysids}
        for sid in sysids:
            wait_for(lambda t=telemetry[sid]: t.health_all_ok() and t.health().is_armable, WAIT,
                     f"sysid {sid} healthy and armable", detail)
        for sid, alt in zip(sysids, ALTITUDES):
            action[sid].set_takeoff_altitude(alt)
            action[sid].arm()
            action[sid].takeoff()

        def both_up():
            alts = [telemetry[sid].position().relative_altitude_m for sid in sysids]
            return alts if all(abs(a - want) < ALT_TOL for a, want in zip(alts, ALTITUDES)) else None

        alts = wait_for(both_up, WAIT, f"both vehicles at {ALTITUDES} m",
                        lambda: f"{[telemetry[s].position() for s in sysids]}\n{detail()}")
        assert all(telemetry[sid].armed() for sid in sysids)
        first, second = (telemetry[sid].position() for sid in sysids)
        e, n_, _ = LocalTangentPlane(Home(first.latitude_deg, first.longitude_deg, 0.0)).enu_from_geodetic(
            second.latitude_deg, second.longitude_deg, 0.0)
        assert math.hypot(e - SPACING, n_) < PLACE_TOL, (f"second vehicle {e:.2f} m east, {n_:.2f} m north of the "
                                                        f"first; altitudes {alts}")
    finally:
        sdk.destroy()
        log_unsubscribe()
    assert swarm.stop() == 0, detail()
