"""The in-process ``Swarm`` (vfc.sitl.swarm) built by ``vfc.app.swarm.build_swarm``: one tick clock, one wind,
placement as ArduPilot's sim_vehicle.py, determinism and collisions. No sockets.

Placement follows ArduPilot Tools/autotest/sim_vehicle.py: ``--auto-offset-line BEARING,DIST`` puts the k-th
instance k * DIST along BEARING, a ``--swarm`` file (Tools/autotest/swarminit.txt format) gives
INSTANCE=EAST,NORTH,UP,HEADING per instance, and --auto-sysid makes sysid = instance + 1.
"""

from __future__ import annotations

import math

import pytest

from sim.geodesy import Home
from vfc.app.options import DEFAULT_HOME, RunOptions
from vfc.app.swarm import SwarmOptions, build_swarm
from vfc.sitl import SimConfig, Simulation
from vfc.sitl.placement import PlacementError, offset_line, read_swarm_file, spawn_homes
from vfc.sitl.swarm import Swarm
from vfc.types import Mode

CRUISE_ALT = 8.0          # m above home
PLACEMENT_TOL = 0.01      # m: a home's offset from where the placement asks (the tangent plane is exact)


def _armable(swarm, timeout: float = 20.0) -> None:
    done = swarm.run(timeout, until=lambda s: all(not sim.fc.prearm_failures() for sim in s.sims))
    assert done, [sim.fc.prearm_failures() for sim in swarm.sims]


def _take_off(swarm, altitude: float = CRUISE_ALT) -> None:
    _armable(swarm)
    for i, v in enumerate(swarm.vehicles):
        for result in (v.set_mode(Mode.GUIDED), v.arm(), v.takeoff(altitude)):
            assert result.ok, f"vehicle {i}: {result.reason}"
    assert swarm.run(30.0, until=lambda s: not any(sim.fc.taking_off for sim in s.sims)), "takeoff not done"


def _swarm(count: int = 3, **kw):
    base = kw.pop("base", RunOptions(no_log=True, wind=(3.0, 45.0, 1.0), seed=5))
    return build_swarm(SwarmOptions(base=base, count=count, **kw))


def test_offset_line_places_homes_along_the_bearing_with_sysid_instance_plus_one():
    """--auto-offset-line 90,5 with 3 vehicles: homes 0, 5 and 10 m east of the base (within 1 cm), sysid 1..3,
    seeds base + k, one world wind field (every airframe reads the same wind at the same tick)."""
    swarm, opts = _swarm(3, offset_line=(90.0, 5.0))
    assert [o.sysid for o in opts] == [1, 2, 3]
    assert [int(s.params["SYSID_THISMAV"]) for s in swarm.sims] == [1, 2, 3]
    assert [o.seed for o in opts] == [5, 6, 7]
    for k, origin in enumerate(swarm.origins):
        assert math.dist(origin, (5.0 * k, 0.0, 0.0)) < PLACEMENT_TOL, (k, origin)
    swarm.run(2.0)
    winds = {sim.quad.wind for sim in swarm.sims}
    assert len(winds) == 1, winds
    assert next(iter(winds)) != (0.0, 0.0, 0.0)


def test_swarm_file_gives_offsets_and_headings_and_instance_numbers(tmp_path):
    """A swarminit.txt file: per-instance ENU offset and absolute heading; --instance 1 reads lines 1..2."""
    path = tmp_path / "swarm.txt"
    path.write_text("#instance=East,North,Up(Offset in meters),Absolute Heading\n"
                    "1=20,20,0,90\n2=40,0,5,45\n")
    swarm, opts = _swarm(2, base=RunOptions(no_log=True, instance=1), swarm_file=str(path))
    assert [o.sysid for o in opts] == [2, 3]
    # the origin is the base location; the homes are offset from it
    assert math.dist(swarm.origins[0], (20.0, 20.0, 0.0)) < PLACEMENT_TOL
    assert math.dist(swarm.origins[1], (40.0, 0.0, 5.0)) < PLACEMENT_TOL
    assert [o.home[3] for o in opts] == [90.0, 45.0]
    # compass 90 (east) = ENU yaw 0; compass 45 = ENU yaw 45 deg
    assert math.isclose(swarm.sims[0].quad.euler[2], 0.0, abs_tol=1e-9)
    assert math.isclose(swarm.sims[1].quad.euler[2], math.radians(45.0), abs_tol=1e-9)


@pytest.mark.parametrize(("text", "expected"), [
    ("1=20,20,0\n", "line 1: 3 values after '=', expected EAST,NORTH,UP,HEADING"),
    ("# c\nx=1,2,3,4\n", "line 2: instance 'x' is not an integer"),
    ("0=1,2,up,4\n", "line 1: UP 'up' is not a number"),
    ("0=1,2,3,4\n0=1,2,3,4\n", "line 2: instance 0 given twice"),
])
def test_bad_swarm_file_names_file_line_and_field(tmp_path, text, expected):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(PlacementError) as err:
        read_swarm_file(path, 1)
    assert str(err.value) == f"--swarm {path} {expected}"


def test_vehicles_placed_on_top_of_each_other_are_refused():
    """Two airframe spheres overlapping at the start are a placement error, not a collision at tick 0."""
    with pytest.raises(ValueError, match=r"vehicles 0 and 1 \(sysid 1 and 2\) start 0.30 m apart"):
        _swarm(2, offset_line=(0.0, 0.3))


def test_per_vehicle_airframe_and_seed():
    """--vehicle overrides: instance 1 flies isogai2016 with seed 42, the others the base airframe."""
    swarm, opts = _swarm(3, overrides={1: {"airframe": "isogai2016", "seed": "42"}})
    assert [o.airframe for o in opts] == ["luukkonen2011", "isogai2016", "luukkonen2011"]
    assert [o.seed for o in opts] == [5, 42, 7]
    assert swarm.sims[1].airframe.arm_length == pytest.approx(0.365)


def _flight_trace(count: int) -> list[tuple]:
    swarm, _ = _swarm(count)
    trace = []
    _take_off(swarm)
    for i, v in enumerate(swarm.vehicles):
        assert v.goto((3.0 * i, 4.0, CRUISE_ALT + i)).ok
    for _ in range(800):   # 2 s of simulated time, a sample every 1/8 s
        swarm.step()
        if swarm.tick % (swarm.base_rate // 8) == 0:
            trace.append(tuple(sim.quad.state for sim in swarm.sims))
    trace.append(tuple(sim.quad.state for sim in swarm.sims))
    return trace


def test_same_configuration_and_seed_fly_the_same_swarm_bit_for_bit():
    """Two swarms of 3 from the same options, gusty wind, take off and fly GUIDED targets: every truth state
    (17 floats per vehicle) equal at every sample, exactly."""
    first, second = _flight_trace(3), _flight_trace(3)
    assert len(first) == len(second) > 5
    for k, (a, b) in enumerate(zip(first, second)):
        assert a == b, f"sample {k} differs"


def _ideal_pair(collisions: bool = True) -> Swarm:
    """Two vehicles 5 m apart (east), ideal sensors and calm air, built on the Swarm API directly: each one's
    estimate is its truth, so two targets at one point put both airframes there."""
    homes = spawn_homes(DEFAULT_HOME, offset_line(2, 90.0, 5.0))
    sims = [Simulation(SimConfig(home=Home(*home[:3]), sensor_noise=False, seed=k,
                                 params={"SYSID_THISMAV": k + 1})) for k, home in enumerate(homes)]
    return Swarm(sims, collisions=collisions)


def test_two_vehicles_sent_to_the_same_point_collide_and_both_crash():
    """Vehicles 5 m apart at 8 m, each sent (in its own frame) to the point between them: their spheres
    (arm length 0.225 m each) overlap -> one Collision recorded, both controllers announce it (EMERGENCY
    event 'Crash: collision with vehicle N'), latch the crash, disarm and fall; the touchdown from 8 m is a
    physical crash too. Pre-arm then refuses with the crash named."""
    swarm = _ideal_pair()
    events = {0: [], 1: []}
    for i, sim in enumerate(swarm.sims):
        sim.fc.listeners.append(lambda ev, i=i: events[i].append(ev))
    _take_off(swarm)
    assert swarm.vehicles[0].goto((2.5, 0.0, CRUISE_ALT)).ok
    assert swarm.vehicles[1].goto((-2.5, 0.0, CRUISE_ALT)).ok
    assert swarm.run(20.0, until=lambda s: bool(s.collisions)), "no collision"
    (hit,) = swarm.collisions
    assert (hit.a, hit.b, hit.sysid_a, hit.sysid_b) == (0, 1, 1, 2)
    assert hit.distance < 0.45
    assert abs(hit.position[0] - 2.5) < 0.5 and abs(hit.position[2] - CRUISE_ALT) < 1.0, hit
    for i, other in ((0, 2), (1, 1)):
        fc = swarm.sims[i].fc
        assert fc.crashed and not fc.armed and "crash" in fc.failsafes
        texts = [e.text for e in events[i] if e.kind == "collision"]
        assert texts and texts[0].startswith(f"Crash: collision with vehicle {other}"), texts
        assert events[i][-1].text == "Disarming motors (collision)"
    assert swarm.run(10.0, until=lambda s: all(sim.quad.on_ground for sim in s.sims))
    assert all(sim.quad.crashed for sim in swarm.sims)
    assert len(swarm.collisions) == 1   # a pair collides once
    assert "crash detected; reboot to clear" in swarm.sims[0].fc.prearm_failures()


def test_without_collisions_vehicles_pass_through():
    """collisions=False: the same two flights meet (spheres overlap) and fly on, armed."""
    swarm = _ideal_pair(collisions=False)
    _take_off(swarm)
    assert swarm.vehicles[0].goto((2.5, 0.0, CRUISE_ALT)).ok
    assert swarm.vehicles[1].goto((-2.5, 0.0, CRUISE_ALT)).ok
    closest = math.inf

    def track(s) -> bool:
        nonlocal closest
        closest = min(closest, math.dist(s.world_position(0), s.world_position(1)))
        return False
    swarm.run(10.0, until=track)
    assert closest < 0.45 and not swarm.collisions
    assert all(sim.fc.armed and not sim.fc.crashed for sim in swarm.sims)


def test_with_collisions_off_vehicles_may_start_overlapping():
    """collisions=False: overlapping starts are not a placement error (they pass through each other anyway)."""
    swarm, _ = _swarm(2, offset_line=(0.0, 0.3), collisions=False)
    swarm.run(0.5)
    assert len(swarm) == 2 and not swarm.collisions


def test_the_sweep_finds_every_overlapping_pair_along_either_axis():
    """``find_overlaps`` (one process's check and the sharded coordinator's) against all N^2 / 2 distances, for
    200 spheres of two radii packed in a 20 m x 6 m x 4 m box (so that many overlap), swept along east and
    along north: the same pairs and distances either way."""
    import random

    from vfc.sitl.swarm import find_overlaps

    rng = random.Random(7)
    points = [(rng.uniform(0, 20), rng.uniform(0, 6), rng.uniform(0, 4)) for _ in range(200)]
    radii = [rng.choice((0.225, 0.365)) for _ in points]
    brute = sorted((i, j, math.dist(points[i], points[j])) for i in range(len(points))
                   for j in range(i + 1, len(points)) if math.dist(points[i], points[j]) < radii[i] + radii[j])
    assert len(brute) > 20
    for axis in (0, 1):
        found = find_overlaps([p[axis] for p in points], lambda: points, radii, 2 * max(radii))
        assert [(i, j) for i, j, _ in found] == [(i, j) for i, j, _ in brute], f"axis {axis}"
        assert all(abs(d - e) < 1e-12 for (_, _, d), (_, _, e) in zip(found, brute))
