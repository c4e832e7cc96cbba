"""The fused controller tick ``vfc.sitl._tick`` flies exactly the flight of the Python path.

``Simulation.step`` takes a tick with an IMU sample in one C call (the IMU, barometer, GPS and magnetometer
samples, the estimator's update and, when the attitude loop is the first task due, the compiled attitude law:
vfc/sitl/_tick.c; the other tasks after it in Python); ``use_fused_tick = False`` runs every tick in Python.
The reference here is the all-Python vehicle (``use_fused_tick``, ``Estimator.use_fastpath``,
``FlightController.use_fastpath`` and ``Battery.use_fastpath`` all off; the C physics kernel in both, as the
fused tick needs it). Every tick's physics state, estimate, rotor commands, sensor samples and readings are
compared with ``==`` (no tolerance), over flights that take every branch: GPS and barometer outages (the
estimator's Python ticks), a magnetometer switched off, gusts, PX4's policy task, ideal sensors, sensors
reconfigured (a GPS lock time), and a task added at the controller rate.

The equivalence tests skip when the extension is not built; ``test_fused_tick_is_built_when_a_compiler_
exists`` fails instead of skipping when a C compiler is on the PATH, so a broken build cannot hide.
"""

from __future__ import annotations

import dataclasses
import shutil
from collections.abc import Callable

import pytest

from vfc.sitl import SimConfig, Simulation
from vfc.sitl import simulation as simulation_module
from vfc.types import Flavour, Mode

_c = simulation_module._ctick
needs_c = pytest.mark.skipif(_c is None, reason="the fused tick vfc.sitl._tick is not built")


def test_fused_tick_is_built_when_a_compiler_exists() -> None:
    """With a C compiler on the PATH, ``pip install -e .`` must have built vfc.sitl._tick."""
    compiler = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if compiler is None:
        pytest.skip("no C compiler (cc, gcc, clang) on the PATH: the Python tick is the expected path")
    assert _c is not None, (
        f"a C compiler exists ({compiler}) but vfc.sitl._tick does not import: the build of vfc/sitl/_tick.c "
        "failed (rebuild with `.venv/bin/pip install -e .` and read the compiler output)")


def _record(s: Simulation) -> tuple:
    e = s.estimate
    return (s.tick, s.quad.state, s.quad.specific_force, e.pos, e.vel, e.acc, e.euler, e.rates, e.attitude_ok,
            e.altitude_ok, e.position_ok, s.fc.rotor_commands, s.readings, s.last_imu, s.last_baro, s.last_gps,
            s.last_mag, s.fc.gps_fix, s.fc.time)


def _fly(fused: bool, config: SimConfig, script: Callable[[Simulation], None]) -> tuple[list[tuple], int]:
    """The flight ``script`` flies, every tick recorded (``_record``), and how many ticks were fused."""
    sim = Simulation(config)
    sim.use_fused_tick = fused
    sim.estimator.use_fastpath = fused
    sim.fc.use_fastpath = fused
    sim.battery.use_fastpath = fused
    fused_ticks = [0]
    step = sim._fused_step

    def counted(tick: int) -> bool:
        took = step(tick)
        fused_ticks[0] += took
        return took

    sim._fused_step = counted   # type: ignore[method-assign]
    records: list[tuple] = []
    sim.observers.append(lambda s: records.append(_record(s)))
    script(sim)
    return records, fused_ticks[0]


def _assert_same(config: SimConfig, script: Callable[[Simulation], None], min_fused: float) -> None:
    fast, fused = _fly(True, config, script)
    slow, none = _fly(False, config, script)
    assert none == 0
    assert len(fast) == len(slow) > 2000
    assert fused >= min_fused * len(fast), f"only {fused} of {len(fast)} ticks took the fused path"
    for i, (a, b) in enumerate(zip(fast, slow)):
        assert a == b, f"tick {i}: the fused flight differs from the Python one"


def _guided_outages(sim: Simulation) -> None:
    """GUIDED takeoff to 8 m and a 30 m goto with a GPS outage (past the estimator's coast time), a
    barometer outage and the magnetometer off on the way."""
    v = sim.vehicle
    assert sim.run(2.0, until=lambda s: not s.fc.prearm_failures())
    assert v.set_mode(Mode.GUIDED).ok and v.arm().ok and v.takeoff(8.0).ok
    assert sim.run(20.0, until=lambda s: s.quad.position[2] > 7.7), "the takeoff did not reach 8 m"
    x, y, _ = sim.quad.position
    assert v.goto((x + 30.0, y, 8.0)).ok
    sim.run(2.0)
    sim.params.set("SIM_GPS_DISABLE", 1)
    sim.run(6.0)
    sim.params.set("SIM_GPS_DISABLE", 0)
    sim.run(2.0)
    sim.params.set("SIM_BARO_DISABLE", 1)
    sim.run(1.5)
    sim.params.set("SIM_BARO_DISABLE", 0)
    sim.sensors.mag.enabled = False
    sim.run(1.5)
    sim.sensors.mag.enabled = True
    sim.run(2.0)


@needs_c
def test_fused_flight_with_sensor_outages_is_the_python_flight() -> None:
    """Takeoff, goto, GPS, barometer and magnetometer outages on noisy sensors: the same flight, tick by
    tick, with most ticks fused."""
    _assert_same(SimConfig(seed=4), _guided_outages, min_fused=0.95)


@needs_c
def test_fused_flight_in_gusts_on_ideal_sensors_is_the_python_flight() -> None:
    """Ideal sensors (no noise, no biases) and gusty wind (the airframe's own gusts advance every step)."""
    config = SimConfig(seed=7, sensor_noise=False, params={"SIM_WIND_SPD": 4.0, "SIM_WIND_TURB": 1.5})
    _assert_same(config, _guided_outages, min_fused=0.95)


def _takeoff(sim: Simulation) -> None:
    v = sim.vehicle
    assert sim.run(5.0, until=lambda s: not s.fc.prearm_failures())
    assert v.set_mode(Mode.GUIDED).ok and v.arm().ok and v.takeoff(5.0).ok
    sim.run(12.0)
    assert sim.quad.position[2] > 4.0, "the takeoff did not climb"


@needs_c
def test_fused_px4_flight_is_the_python_flight() -> None:
    """A PX4 vehicle: its policy task runs first on the navigation ticks, which the fused tick leaves to the
    scheduler (the attitude law in Python on those)."""
    _assert_same(SimConfig(seed=2, flavour=Flavour.PX4), _takeoff, min_fused=0.95)


@needs_c
def test_reconfigured_sensors_keep_the_flight() -> None:
    """Sensors reconfigured before the flight (a GPS at 5 Hz with a 4 s lock time, a magnetometer at 100 Hz):
    the fused tick's plan follows the new rates, the ticks before the first fix are the Python's, and the
    flight stays the same."""
    def script(sim: Simulation) -> None:
        c = sim.sensor_config
        sim.sensors.reconfigure(dataclasses.replace(c, gps=dataclasses.replace(c.gps, rate=5.0, lock_time=4.0),
                                                    mag=dataclasses.replace(c.mag, rate=100.0)))
        _takeoff(sim)

    _assert_same(SimConfig(seed=5), script, min_fused=0.9)


@needs_c
def test_a_controller_rate_task_keeps_the_flight() -> None:
    """A task added at the controller rate (as a re-simulation's check is) runs after the attitude loop on
    every tick (the compiled law in the fused call, the task in Python): the flight stays the same."""
    seen: list[int] = []

    def script(sim: Simulation) -> None:
        sim.scheduler.add("watch", sim.base_rate / sim.ctrl_ticks, seen.append)
        _takeoff(sim)

    config = SimConfig(seed=3)
    _assert_same(config, script, min_fused=0.95)
    assert len(seen) > 2 * 4000   # both flights ran the task every tick


@needs_c
def test_imu_tick_refuses_wrong_objects() -> None:
    """The C entry point checks what it is given: a kernel of the C physics and an AttitudeLaw or None."""
    sim = Simulation(SimConfig())
    sim.step()
    args = [sim.quad.kernel, sim.sensors.imu, None, None, None, 3, 0.0025, sim.estimator, 0.0025, None,
            sim.fc.target, simulation_module._FUSED_CLASSES]
    with pytest.raises(TypeError, match=r"kernel must be a sim\._kernel\.Kernel"):
        _c.imu_tick(object(), *args[1:])
    with pytest.raises(TypeError, match="law must be"):
        _c.imu_tick(*args[:9], object(), *args[10:])
    with pytest.raises(TypeError, match="classes must be"):
        _c.imu_tick(*args[:11], ())
    with pytest.raises(TypeError, match="takes 12 arguments"):
        _c.imu_tick(*args[:11])
