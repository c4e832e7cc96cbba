"""The compiled estimator path ``vfc._estimator`` gives exactly what the Python filters give.

``imu_step`` runs ``AttitudeFilter.update`` and the three ``AxisKalman.predict`` in the Python code's
operation order on the Python objects' own state, ``fuse`` an axis's propagate and measurement updates,
``estimate_vectors`` the vectors of the published estimate, ``euler_from_quat`` is ``sim.rotation``'s, and
``update`` is ``Estimator.update`` whole for the ticks it takes (None, nothing changed, for the others). The
comparisons here are exact (``==`` on every float, no tolerance): on random states and samples, including
the accelerometer gate closed and open, and on the recorded sensor readings of a flown mission with a GPS
outage. A closed-loop flight on the fast path is the Python one bit for bit.

The equivalence tests skip when the extension is not built; ``test_estimator_fastpath_is_built_when_a_compiler
_exists`` fails instead of skipping when a C compiler is on the PATH, so a broken build cannot hide.
"""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from sim.rotation import euler_from_quat
from sim.sensors import GpsFix
from vfc.estimator import fastpath
from vfc.estimator.attitude import AttitudeFilter
from vfc.estimator.estimator import Estimator
from vfc.estimator.kalman import POSITION, VELOCITY, AxisKalman
from vfc.sitl import SimConfig, Simulation
from vfc.types import Mode, NavEstimate

_c = fastpath.compiled
needs_c = pytest.mark.skipif(_c is None, reason="the compiled estimator path vfc._estimator is not built")
SAMPLES = 3000
ATT_SLOTS = AttitudeFilter.STATE
AXIS_SLOTS = AxisKalman.STATE


def test_estimator_fastpath_is_built_when_a_compiler_exists() -> None:
    """With a C compiler on the PATH, ``pip install -e .`` must have built vfc._estimator."""
    compiler = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if compiler is None:
        pytest.skip("no C compiler (cc, gcc, clang) on the PATH: the Python filters are the expected backend")
    assert fastpath.available(), (
        f"a C compiler exists ({compiler}) but vfc._estimator does not import: the build of vfc/_estimator.c "
        "failed (rebuild with `.venv/bin/pip install -e .` and read the compiler output)")


def _random_filter(rng: np.random.Generator) -> AttitudeFilter:
    att = AttitudeFilter(9.80665, float(rng.uniform(0.05, 0.5)), float(rng.uniform(-3, 3)), float(rng.uniform(0, 2)))
    q = rng.normal(size=4)
    att.reset(tuple(float(v) for v in q / np.linalg.norm(q)), tuple(float(v) for v in rng.normal(0, 0.02, 3)))
    att.set_gains(float(rng.uniform(0, 5)), float(rng.uniform(0, 0.5)))
    att.comp_x, att.comp_y = (float(v) for v in rng.normal(0, 2, 2))
    att.err_x, att.err_y = (float(v) for v in rng.normal(0, 0.05, 2))
    att.yaw_err = float(rng.normal(0, 0.3))
    return att


def _clone(obj, slots):
    twin = type(obj).__new__(type(obj))
    for name in slots:
        setattr(twin, name, getattr(obj, name))
    return twin


def _state(obj, slots) -> tuple:
    return tuple(getattr(obj, name) for name in slots)


def _random_axis(rng: np.random.Generator) -> AxisKalman:
    axis = AxisKalman(float(rng.uniform(0.01, 1)), float(rng.uniform(1e-5, 1e-2)))
    axis.reset(*(float(v) for v in rng.normal(0, 10, 3)), 1.0, 1.0, 0.1, 0.0)
    return axis


def _sample(rng: np.random.Generator) -> tuple[tuple, tuple]:
    """A gyro sample and a specific force that is gravity-like (gate open) or far from it (gate closed)."""
    gyro = tuple(float(v) for v in rng.normal(0, 1.0, 3))
    scale = rng.choice((1.0, 1.0, 0.3, 2.5))
    accel = tuple(float(v) for v in rng.normal(0, 1.5, 3) + np.array((0.0, 0.0, 9.8 * scale)))
    return gyro, accel


@needs_c
def test_mahony_update_equals_the_python_filter_on_random_states() -> None:
    """Random attitude, bias, gains, compensation and held errors, random samples and dt: the C update
    leaves every slot of the filter equal (==) to the Python update's and returns the same world-frame
    specific force. Both branches of the accelerometer gate are taken."""
    rng = np.random.default_rng(11)
    gate = {True: 0, False: 0}
    for _ in range(SAMPLES):
        py = _random_filter(rng)
        c = _clone(py, ATT_SLOTS)
        gyro, accel = _sample(rng)
        dt = float(rng.choice((0.0, 0.0025, float(rng.uniform(1e-4, 0.05)))))
        before = py.err_x
        fw_py = py.update(gyro, accel, dt)
        fw_c = _c.mahony_update(c, gyro, accel, dt)
        assert fw_c == fw_py
        assert _state(c, ATT_SLOTS) == _state(py, ATT_SLOTS)
        gate[py.err_x != before or dt == 0.0] += 1
    assert min(gate.values()) > SAMPLES // 10, gate


@needs_c
def test_imu_step_equals_update_and_three_predicts() -> None:
    """``imu_step`` = AttitudeFilter.update, then AxisKalman.predict of up (acceleration fwz - g) and, when
    given, east and north: every slot of the four objects equal (==), the returned acceleration too."""
    rng = np.random.default_rng(12)
    g = 9.80665
    for i in range(SAMPLES):
        att = _random_filter(rng)
        axes = [_random_axis(rng) for _ in range(3)]
        att_c, axes_c = _clone(att, ATT_SLOTS), [_clone(a, AXIS_SLOTS) for a in axes]
        gyro, accel = _sample(rng)
        dt = float(rng.uniform(1e-4, 0.05))
        live = i % 2 == 0
        fwx, fwy, fwz = att.update(gyro, accel, dt)
        want = (fwx, fwy, fwz - g)
        axes[2].predict(want[2], dt)
        if live:
            axes[0].predict(want[0], dt)
            axes[1].predict(want[1], dt)
        got = _c.imu_step(att_c, gyro, accel, dt, g, axes_c[2], axes_c[0] if live else None,
                          axes_c[1] if live else None)
        assert got == want
        assert _state(att_c, ATT_SLOTS) == _state(att, ATT_SLOTS)
        for a, b in zip(axes_c, axes):
            assert _state(a, AXIS_SLOTS) == _state(b, AXIS_SLOTS)


@needs_c
def test_fuse_equals_propagate_and_updates() -> None:
    """``fuse`` = AxisKalman.propagate(now), update(POSITION, ...) and, unless z_vel is None,
    update(VELOCITY, ...): every slot equal (==), also when now is not after t_cov (no propagation)."""
    rng = np.random.default_rng(16)
    for i in range(SAMPLES):
        py = _random_axis(rng)
        py.propagate(float(rng.uniform(0.0, 1.0)))   # a full covariance
        py.t_cov = float(rng.uniform(0.0, 2.0))
        c = _clone(py, AXIS_SLOTS)
        now = py.t_cov + float(rng.choice((-0.1, 0.0, rng.uniform(1e-3, 1.0))))
        z_pos, z_vel = (float(v) for v in rng.normal(0, 10, 2))
        var_pos, var_vel = (float(v) for v in rng.uniform(1e-4, 4.0, 2))
        with_vel = i % 3 != 0
        py.propagate(now)
        py.update(POSITION, z_pos, var_pos)
        if with_vel:
            py.update(VELOCITY, z_vel, var_vel)
        assert _c.fuse(c, now, z_pos, var_pos, z_vel if with_vel else None, var_vel) is None
        assert _state(c, AXIS_SLOTS) == _state(py, AXIS_SLOTS)


@needs_c
def test_euler_from_quat_equals_sim_rotation() -> None:
    """Unit and non-unit quaternions (|sin(pitch)| beyond 1 is clipped the same way), and the special values
    Python's math.atan2 treats itself: the same three angles (==; NaN where the Python gives NaN)."""
    rng = np.random.default_rng(13)
    qs = [tuple(float(v) for v in rng.normal(size=4) * rng.choice((1.0, 0.3, 3.0))) for _ in range(SAMPLES)]
    qs += [(1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0), (-0.0, 0.0, -0.0, 0.0), (math.sqrt(0.5), 0.0,
           math.sqrt(0.5), 0.0), (math.inf, 1.0, 0.0, 0.0), (1.0, math.nan, 0.0, 0.0), (1.0, 0.0, 0.0, -0.0)]
    for q in qs:
        want, got = euler_from_quat(q), _c.euler_from_quat(*q)
        for a, b in zip(got, want):
            assert a == b or (math.isnan(a) and math.isnan(b)), (q, got, want)
            assert math.copysign(1.0, a) == math.copysign(1.0, b), (q, got, want)


@needs_c
def test_estimate_vectors_equal_the_python_publish() -> None:
    """The vectors Estimator._publish builds: positions, velocities, acceleration less the axes' biases,
    the attitude's Euler angles and err_x^2 + err_y^2, equal (==) to the Python expressions."""
    rng = np.random.default_rng(14)
    for _ in range(SAMPLES):
        e, n, u = (_random_axis(rng) for _ in range(3))
        att = _random_filter(rng)
        acc = tuple(float(v) for v in rng.normal(0, 3, 3))
        want = ((e.p, n.p, u.p), (e.v, n.v, u.v), (acc[0] - e.b, acc[1] - n.b, acc[2] - u.b),
                euler_from_quat(att.quaternion), att.err_x * att.err_x + att.err_y * att.err_y)
        assert _c.estimate_vectors(e, n, u, att, acc) == want


class _WatchedFilter(AttitudeFilter):
    """An AttitudeFilter whose ``qw`` is a property (not a plain slot) and that counts its writes."""

    __slots__ = ("_qw", "writes")

    @property
    def qw(self) -> float:
        return self._qw

    @qw.setter
    def qw(self, value: float) -> None:
        self._qw = value
        self.writes = getattr(self, "writes", 0) + 1


@needs_c
def test_an_attribute_that_is_not_a_plain_slot_goes_through_setattr() -> None:
    """A subclass that turns ``qw`` into a property: the C update still reads and writes it through the
    property (one write per update) and gives the Python update's state (==)."""
    rng = np.random.default_rng(15)
    for _ in range(200):
        src = _random_filter(rng)
        py, c = _WatchedFilter(9.80665, 0.2, 0.0, 1.0), _WatchedFilter(9.80665, 0.2, 0.0, 1.0)
        for twin in (py, c):
            for name in ATT_SLOTS:
                setattr(twin, name, getattr(src, name))
            twin.writes = 0
        gyro, accel = _sample(rng)
        assert _c.mahony_update(c, gyro, accel, 0.0025) == py.update(gyro, accel, 0.0025)
        assert _state(c, ATT_SLOTS) == _state(py, ATT_SLOTS) and c.writes == py.writes == 1


@needs_c
def test_bad_arguments_are_named() -> None:
    """A wrong-length or non-numeric sample names the argument; a zero quaternion raises as Python does."""
    att = AttitudeFilter(9.80665, 0.2, 0.0, 1.0)
    with pytest.raises(ValueError, match="gyro must have 3 values, got 2"):
        _c.mahony_update(att, (0.0, 0.0), (0.0, 0.0, 9.8), 0.01)
    with pytest.raises(TypeError, match="accel must be a real number, not str"):
        _c.mahony_update(att, (0.0, 0.0, 0.0), (0.0, "x", 9.8), 0.01)
    with pytest.raises(TypeError, match="east and north must both be axes or both be None"):
        _c.imu_step(att, (0.0,) * 3, (0.0, 0.0, 9.8), 0.01, 9.8, AxisKalman(1.0, 1.0), AxisKalman(1.0, 1.0), None)
    att.reset((0.0, 0.0, 0.0, 0.0))
    with pytest.raises(ZeroDivisionError):
        att.update((0.0,) * 3, (0.0, 0.0, 20.0), 0.01)
    with pytest.raises(ZeroDivisionError):
        _c.mahony_update(att, (0.0,) * 3, (0.0, 0.0, 20.0), 0.01)


# --- recorded readings and closed loop ---------------------------------------------------------------------
def _mission_flight(use_fastpath: bool, record: list | None = None) -> list[tuple]:
    """GUIDED takeoff to 8 m, a 30 m goto with a 6 s GPS outage in it, on the noisy sensors (seed 4): the
    physics state every 0.05 s. ``record`` receives every tick's sensor readings."""
    sim = Simulation(SimConfig(seed=4))
    sim.estimator.use_fastpath = use_fastpath
    states: list[tuple] = []
    every = round(0.05 * sim.base_rate)

    def observe(s: Simulation) -> None:
        if record is not None:
            record.append(s.readings)
        if s.tick % every == 0:
            states.append(s.quad.state)

    sim.observers.append(observe)
    v = sim.vehicle
    assert sim.run(2.0, until=lambda s: not s.fc.prearm_failures())
    assert v.set_mode(Mode.GUIDED).ok and v.arm().ok and v.takeoff(8.0).ok
    assert sim.run(20.0, until=lambda s: s.quad.position[2] > 7.7), "the takeoff did not reach 8 m"
    x, y, _ = sim.quad.position
    assert v.goto((x + 30.0, y, 8.0)).ok
    sim.run(3.0)
    sim.params.set("SIM_GPS_DISABLE", 1)
    sim.run(6.0)
    sim.params.set("SIM_GPS_DISABLE", 0)
    sim.run(8.0)
    return states


@pytest.fixture(scope="module")
def recorded() -> tuple[list[tuple], list]:
    readings: list = []
    return _mission_flight(use_fastpath=False, record=readings), readings


@needs_c
def test_recorded_readings_give_the_same_estimates(recorded) -> None:
    """The sensor readings of a flown mission (takeoff, goto, GPS outage) fed to a fast-path and a Python
    Estimator: every field of every tick's NavEstimate is equal (==), and so are the filters' states."""
    _, readings = recorded
    assert sum(1 for r in readings if r.gps is not None and r.gps.fix_type >= GpsFix.FIX_3D) > 100
    fast, slow = Estimator(SimConfig().home), Estimator(SimConfig().home)
    slow.use_fastpath = False
    dt = 1.0 / 400.0
    for i, r in enumerate(readings):
        if i == 800:
            fast.finish_alignment()
            slow.finish_alignment()
        a, b = fast.update(r, dt), slow.update(r, dt)
        assert a == b, f"tick {i}: {a} != {b}"
    assert _state(fast.attitude, ATT_SLOTS) == _state(slow.attitude, ATT_SLOTS)
    for name in ("east", "north", "up"):
        assert _state(getattr(fast, name), AXIS_SLOTS) == _state(getattr(slow, name), AXIS_SLOTS)


@needs_c
def test_closed_loop_flight_is_the_same_on_the_fast_path(recorded) -> None:
    """The same mission flown with the estimator's fast path on: the 17-float physics state is equal (==)
    to the Python estimator's flight every 0.05 s."""
    slow, _ = recorded
    fast = _mission_flight(use_fastpath=True)
    assert len(fast) == len(slow) > 400
    for i, (a, b) in enumerate(zip(fast, slow)):
        assert a == b, f"sample {i} ({0.05 * i:.2f} s)"


def _estimator_state(est: Estimator) -> tuple:
    """Every value the estimator holds, its filters' slots included (floats compared with ==)."""
    own = tuple(getattr(est, name) for name in Estimator.__slots__
                if name not in ("attitude", "east", "north", "up", "watch", "estimate", "_ltp", "use_fastpath"))
    return (own, est.estimate, _state(est.attitude, ATT_SLOTS),
            *(_state(getattr(est, a), AXIS_SLOTS) for a in ("east", "north", "up")),
            _state(est.watch, ("baro", "fix", "imu", "mag")))


@needs_c
def test_update_takes_whole_ticks_or_declines_them_untouched(recorded) -> None:
    """``vfc._estimator.update`` on the recorded readings, beside the Python estimator: on the ticks it takes
    the estimate and every state value equal (==) the Python update's; on the ticks it declines (None) it
    changed nothing, and the Python update then runs. It takes every IMU-only tick, and once aligned (the
    alignment ends at tick 800) the ticks with a barometer, magnetometer or GPS sample, except the first fix
    after the 6 s outage (it re-initialises the horizontal filters: the Python's)."""
    _, readings = recorded
    c_est, py_est = Estimator(SimConfig().home), Estimator(SimConfig().home)
    py_est.use_fastpath = False
    dt = 1.0 / 400.0
    taken: dict[str, list[int]] = {}
    declined: dict[str, list[int]] = {}
    for i, r in enumerate(readings):
        if i == 800:
            c_est.finish_alignment()
            py_est.finish_alignment()
        before = _estimator_state(c_est)
        got = _c.update(c_est, r, dt, NavEstimate)
        want = py_est.update(r, dt)
        kind = "no imu" if r.imu is None else "gps" if r.gps is not None else (
            "baro+mag" if r.baro is not None and r.mag is not None else "imu only" if r.baro is None
            and r.mag is None else "other")
        taken.setdefault(kind, [0, 0])[got is None] += 1
        if got is None:
            declined.setdefault(kind, []).append(i)
        if got is None:
            assert _estimator_state(c_est) == before, f"tick {i}: declined but changed the estimator"
            c_est.use_fastpath = False
            got = c_est.update(r, dt)
            c_est.use_fastpath = True
        assert got == want, f"tick {i}: {got} != {want}"
        assert _estimator_state(c_est) == _estimator_state(py_est), f"tick {i}"
    assert taken["imu only"][1] == 0 and taken["imu only"][0] > 7000, taken
    assert taken["baro+mag"][0] > 800 and max(declined["baro+mag"]) < 800, taken   # declined while aligning
    late_gps = [i for i in declined["gps"] if i >= 800]
    assert taken["gps"][0] > 100 and len(late_gps) == 1, (taken, late_gps)   # and the fix after the outage


@needs_c
def test_update_declines_a_zero_dt_and_an_uninitialised_estimator() -> None:
    """dt <= 0 and an estimator not yet reset are Estimator.update's: None, so it raises or resets."""
    est = Estimator(SimConfig().home)
    sim = Simulation(SimConfig(seed=2))
    r = sim.sensors.sample(sim.quad, 0, sim.base_rate)
    assert _c.update(est, r, 0.0025, NavEstimate) is None and not est.initialised
    est.update(r, 0.0025)
    assert _c.update(est, r, 0.0, NavEstimate) is None
    with pytest.raises(ValueError, match="dt must be > 0 s"):
        est.update(r, 0.0)


@needs_c
def test_update_equals_the_python_through_a_barometer_outage() -> None:
    """A hover with the barometer off for 4 s (the GPS height then corrects the vertical filter) and back:
    the readings fed to a fast-path and a Python estimator give equal (==) estimates and states every tick,
    and the C update took ticks with a GPS sample while the barometer was stale."""
    sim = Simulation(SimConfig(seed=6))
    readings: list = []
    sim.observers.append(lambda s: readings.append(s.readings))
    v = sim.vehicle
    assert sim.run(2.0, until=lambda s: not s.fc.prearm_failures())
    assert v.set_mode(Mode.GUIDED).ok and v.arm().ok and v.takeoff(5.0).ok
    sim.run(6.0)
    sim.params.set("SIM_BARO_DISABLE", 1)
    sim.run(4.0)
    sim.params.set("SIM_BARO_DISABLE", 0)
    sim.run(2.0)
    fast, slow = Estimator(SimConfig().home), Estimator(SimConfig().home)
    slow.use_fastpath = False
    dt = 1.0 / 400.0
    stale_gps_taken = 0
    for i, r in enumerate(readings):
        if i == 800:
            fast.finish_alignment()
            slow.finish_alignment()
        stale = fast.time + dt - fast.watch.baro > fast.config.baro_timeout
        before = _estimator_state(fast)
        got = _c.update(fast, r, dt, NavEstimate)
        if got is None:
            fast.use_fastpath = False
            assert _estimator_state(fast) == before, f"tick {i}"
            got = fast.update(r, dt)
            fast.use_fastpath = True
        elif r.gps is not None and stale:
            stale_gps_taken += 1
        assert got == slow.update(r, dt), f"tick {i}"
        assert _estimator_state(fast) == _estimator_state(slow), f"tick {i}"
    assert stale_gps_taken > 20


@needs_c
def test_the_c_state_types_hold_the_python_filters_attributes() -> None:
    """``AttitudeState`` and ``AxisState`` (the filters' bases when the extension is built) have exactly the
    attributes the Python slots would (``STATE``), as C doubles but ``rates``; copy.deepcopy and pickle keep
    every one of them (==)."""
    import copy
    import pickle

    for cls, names in ((_c.AttitudeState, ATT_SLOTS), (_c.AxisState, AXIS_SLOTS)):
        members = {n for n in dir(cls) if type(getattr(cls, n)).__name__ == "member_descriptor"}
        assert members == set(names), cls
    rng = np.random.default_rng(17)
    att, axis = _random_filter(rng), _random_axis(rng)
    axis.propagate(0.3)
    for obj, names in ((att, ATT_SLOTS), (axis, AXIS_SLOTS)):
        for twin in (copy.deepcopy(obj), pickle.loads(pickle.dumps(obj))):
            assert type(twin) is type(obj) and _state(twin, names) == _state(obj, names)
    att.qw = 2   # an int is stored as the double it equals, as float arithmetic would use it
    assert att.qw == 2.0 and isinstance(att.qw, float)
    with pytest.raises(TypeError):
        att.qx = "x"
