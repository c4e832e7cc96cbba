"""``Vehicle.snapshot()`` reports each field from its source, by name.

``Vehicle._build`` fills the ``VehicleSnapshot`` positionally (one C call instead of 48 keyword arguments:
the log builds 20 snapshots per simulated second), so a field out of order would put one value under
another's name. Here a simulated vehicle flies a mission leg and its snapshot is compared, field by field
and by name, with what the controller and the harness hold at that tick (exact equality: the snapshot
copies, it computes only the distances).
"""

from __future__ import annotations

import math

import pytest

from sim.geodesy import Home, LocalTangentPlane
from vfc.mission import Mission, MissionItem
from vfc.mission.items import Cmd, Frame
from vfc.sitl import SimConfig, Simulation
from vfc.snapshot import SensorReport, TruthState, VehicleSnapshot
from vfc.tracking import cross_track_error
from vfc.types import Mode

HOME = Home(-35.363261, 149.165230, 584.0)


def _mission() -> Mission:
    ltp = LocalTangentPlane(HOME)
    lat, lon, _ = ltp.geodetic_from_enu(40.0, 30.0, 0.0)
    items = (MissionItem(Cmd.NAV_TAKEOFF, Frame.GLOBAL_RELATIVE_ALT, 0, 0, 0, math.nan, 0.0, 0.0, 10.0),
             MissionItem(Cmd.NAV_WAYPOINT, Frame.GLOBAL_RELATIVE_ALT, 0, 0, 0, math.nan, lat, lon, 10.0))
    return Mission(items, home=(HOME.lat_deg, HOME.lon_deg, HOME.alt_m))


@pytest.fixture(scope="module")
def flying() -> Simulation:
    """A vehicle on its mission's first leg, off the straight line (so every field has a telling value)."""
    sim = Simulation(SimConfig(home=HOME, seed=3))
    v = sim.vehicle
    assert v.upload_mission(_mission()).ok
    sim.run(5.0, until=lambda s: not s.fc.prearm_failures())
    assert v.set_mode(Mode.AUTO).ok and v.arm().ok
    sim.run(60.0, until=lambda s: s.fc.mission_runner.current == 1 and s.quad.state[2] > 9.0)
    sim.run(1.5)
    return sim


def expected(sim: Simulation) -> dict[str, object]:
    """Every snapshot field read from its source by name."""
    fc, tick, rate = sim.fc, sim.tick, sim.base_rate
    est, ref, t, runner = fc.est, fc.guidance.ref, fc.target, fc.mission_runner
    volt, cur, mah, rem = fc.battery
    target = runner._target
    return dict(
        time=tick / rate, time_us=int(tick * 1_000_000 // rate), tick=tick,
        mode=fc.mode, armed=fc.armed, landed=fc.landed, landed_state=fc.landed_state, taking_off=fc.taking_off,
        orbiting=bool(getattr(fc.handler, "orbiting", False)),
        position=est.pos, velocity=est.vel, acceleration=est.acc, euler=est.euler, rates=est.rates,
        attitude_ok=est.attitude_ok, altitude_ok=est.altitude_ok, position_ok=est.position_ok,
        home=fc.home_geo, home_local=fc.home_local,
        battery_voltage=volt, battery_current=cur, battery_remaining=rem, battery_consumed_mah=mah,
        battery_cells=sim.battery.config.cells,
        mission_current=runner.current, mission_count=len(fc.mission.items), mission_state=runner.executor.state,
        mission_paused=runner.paused, mission_target=target,
        wp_distance=math.dist(est.pos, target) if target is not None else 0.0, xtrack_error=cross_track_error(fc),
        target_position=tuple(ref.pos), target_velocity=tuple(ref.vel), target_acceleration=tuple(ref.acc),
        target_heading=ref.yaw, target_euler=(t.roll, t.pitch, t.yaw), target_yaw_rate=t.yaw_rate,
        target_thrust=t.thrust, rotor_commands=fc.rotor_commands, failsafes=tuple(sorted(fc.failsafes)),
        gps_fix=fc.gps_fix, prearm_ok=not fc.prearm_failures(), crashed=fc.crashed,
        fence_enabled=bool(int(fc.params["FENCE_ENABLE"])), pilot=fc.pilot,
        sensors=SensorReport(imu_enabled=sim.sensors.imu.enabled, baro_enabled=sim.sensors.baro.enabled,
                             gps_enabled=sim.sensors.gps.enabled, mag_enabled=sim.sensors.mag.enabled,
                             imu=sim.last_imu, baro=sim.last_baro, gps=sim.last_gps, mag=sim.last_mag),
        truth=TruthState(position=sim.quad.position, velocity=tuple(sim.quad.state[3:6]),
                         quaternion=tuple(sim.quad.state[6:10]), euler=sim.quad.euler,
                         body_rates=sim.quad.body_rates, rotor_speeds=sim.quad.rotor_speeds,
                         specific_force=sim.quad.specific_force, wind=sim.quad.wind,
                         on_ground=sim.quad.on_ground, crashed=sim.quad.crashed),
        figures=(fc.model.max_thrust, fc.model.max_rotor_speed, fc.model.mass))


def test_every_field_comes_from_its_source(flying: Simulation) -> None:
    snap = flying.vehicle.snapshot()
    want = expected(flying)
    assert set(want) == set(VehicleSnapshot._fields)
    wrong = {name: (getattr(snap, name), value) for name, value in want.items() if getattr(snap, name) != value}
    assert not wrong, f"snapshot fields that do not hold their source's value (got, want): {wrong}"


def test_the_fields_tell_apart(flying: Simulation) -> None:
    """The fields that share a type hold different values here, so a swap of two would fail the test above."""
    snap = flying.vehicle.snapshot()
    assert snap.xtrack_error > 0 and snap.wp_distance > snap.xtrack_error
    assert len({snap.battery_voltage, snap.battery_current, snap.battery_remaining, snap.battery_consumed_mah}) == 4
    assert len({snap.position, snap.velocity, snap.acceleration, snap.euler, snap.rates}) == 5
    assert len({snap.target_position, snap.target_velocity, snap.target_acceleration, snap.target_euler}) == 4
    assert snap.armed and not snap.landed and snap.attitude_ok and snap.position_ok


def test_a_snapshot_is_immutable(flying: Simulation) -> None:
    snap = flying.vehicle.snapshot()
    with pytest.raises(AttributeError):
        snap.armed = False   # type: ignore[misc]
    assert snap._replace(armed=False).armed is False and snap.armed
