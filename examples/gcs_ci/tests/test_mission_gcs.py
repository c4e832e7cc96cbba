"""Tests of mission_gcs.py against a simulated vehicle, with vfc's pytest fixtures (installed with vfc: no
conftest, no imports of vfc). Waits are in the vehicle's simulated time (``vfc_vehicle.wait_until``), so a
slow CI machine makes them slower, never flaky."""

from __future__ import annotations

import math

import pytest
from mission_gcs import MissionGcs

HOME = (-35.363261, 149.165230)   # the vehicle's default home (ArduPilot SITL's CMAC field)
SQUARE = [(HOME[0] + 0.00027, HOME[1], 10.0),             # 30 m north
          (HOME[0] + 0.00027, HOME[1] + 0.00033, 10.0),   # then 30 m east
          (HOME[0], HOME[1] + 0.00033, 10.0)]             # then 30 m south; then RTL


@pytest.fixture
def gcs(vfc_vehicle):
    """The script's ground station, listening where the test vehicle sends, connected."""
    station = MissionGcs(vfc_vehicle.pymavlink, retry=0.1)   # 1 simulated s at the default speedup 10
    assert station.connect() == vfc_vehicle.sysid
    yield station
    station.close()


def horizontal_distance(truth, lat: float, lon: float) -> float:
    """Metres between the vehicle's true position and (lat, lon) (flat earth: fine over 100 m)."""
    north = (truth.lat - lat) * 111_320.0
    east = (truth.lon - lon) * 111_320.0 * math.cos(math.radians(lat))
    return math.hypot(north, east)


def fly_to_the_end(vfc_vehicle, gcs: MissionGcs) -> None:
    gcs.start_mission(SQUARE)
    vfc_vehicle.wait_until(lambda: not gcs.flying(), sim_seconds=180, what="the vehicle landed and disarmed")


def test_the_mission_is_flown_and_the_vehicle_lands_at_home(vfc_vehicle, gcs):
    fly_to_the_end(vfc_vehicle, gcs)
    assert gcs.seen.reached == [1, 2, 3, 4]            # three waypoints and the RTL, in order, as the GCS heard
    assert "Mission complete" in gcs.seen.texts
    truth = vfc_vehicle.truth()
    assert truth.on_ground and not truth.armed and not truth.crashed
    assert horizontal_distance(truth, *HOME) < 2.0     # RTL lands within 2 m of home


def test_the_mission_survives_a_20_percent_lossy_link(vfc_vehicle, gcs):
    vfc_vehicle.link.drop(0.2)                         # both directions, seeded: the same datagrams every run
    fly_to_the_end(vfc_vehicle, gcs)
    truth = vfc_vehicle.truth()
    assert truth.on_ground and not truth.armed and not truth.crashed
    assert horizontal_distance(truth, *HOME) < 2.0
    stats = vfc_vehicle.link.stats
    for direction in ("up", "down"):                   # the loss really happened, about 20 % of the traffic
        rate = stats[direction]["dropped"] / stats[direction]["received"]
        assert 0.1 < rate < 0.3, (direction, stats[direction])


def test_gps_loss_mid_mission_makes_the_vehicle_land(vfc_vehicle, gcs):
    gcs.start_mission(SQUARE)
    vfc_vehicle.wait_until(lambda: gcs.flying() and 1 in gcs.seen.reached, sim_seconds=60,
                           what="the first waypoint reached")
    vfc_vehicle.inject("gps")
    vfc_vehicle.wait_until(lambda: gcs.flying() is not None and gcs.seen.mode == "LAND", sim_seconds=30,
                           what="the GCS sees LAND")
    assert any("GPS Failsafe" in text for text in gcs.seen.texts), gcs.seen.texts
    vfc_vehicle.wait_until(lambda: not gcs.flying(), sim_seconds=60, what="the vehicle landed")
    assert 3 not in gcs.seen.reached                   # it did not fly on to the last waypoint


@pytest.mark.vfc(home=(47.397742, 8.545594, 488.0), speedup=20)
def test_the_marker_sets_the_home(vfc_vehicle, gcs):
    truth = vfc_vehicle.truth()
    assert truth.lat == pytest.approx(47.397742, abs=1e-6) and truth.lon == pytest.approx(8.545594, abs=1e-6)
    def position():
        return [m for m in gcs.poll() if m.get_type() == "GLOBAL_POSITION_INT"]
    position = vfc_vehicle.wait_until(position, sim_seconds=5)[-1]
    assert position.lat * 1e-7 == pytest.approx(47.397742, abs=2e-5)   # the estimate, within ~2 m


def test_two_vehicles_each_with_its_own_ground_station(vfc_vehicles):
    vehicles = vfc_vehicles(2)
    stations = [MissionGcs(v.pymavlink, retry=0.1) for v in vehicles]
    try:
        assert [s.connect() for s in stations] == [1, 2]
    finally:
        for s in stations:
            s.close()
