"""Position and altitude laws: Luukkonen eq. (23), (25)-(27) and the integrated PD of eq. (29)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim import Environment, Quadcopter, airframes
from sim.environment import WindModel
from sim.rotation import rotation_matrix_from_euler
from vfc.control.allocation import Allocator
from vfc.control.attitude import DEFAULT_GAINS, attitude_torques, euler_rates
from vfc.control.model import VehicleModel
from vfc.control.position import (
    LUUKKONEN_TABLE2_Z,
    LUUKKONEN_TABLE3,
    AxisGains,
    Limits,
    PositionController,
    PositionGains,
    Reference,
    altitude_thrust,
    attitude_from_acceleration,
)

G = 9.81
MASS = 0.468
DRAG = (0.25, 0.25, 0.25)
LIMITS = Limits(max_tilt=math.radians(35.0), max_accel_z_down=0.8 * G, thrust_min=0.5, thrust_max=8.0)


def _thrust_acceleration(roll: float, pitch: float, yaw: float, thrust: float, mass: float) -> np.ndarray:
    """Eq. (10) without gravity: (T / m) R(roll, pitch, yaw) e_z."""
    return np.array(rotation_matrix_from_euler(roll, pitch, yaw))[:, 2] * thrust / mass


def test_gain_sets_are_the_papers_tables():
    """Table 3's position rows (K_P 1.85 / 8.55 / 1.85, K_D 0.75, K_DD 1) and Table 2's altitude gains
    (K_z,P 1.5, K_z,D 2.5), no integrators: exactly."""
    assert (LUUKKONEN_TABLE3.x.kp, LUUKKONEN_TABLE3.y.kp, LUUKKONEN_TABLE3.z.kp) == (1.85, 8.55, 1.85)
    for ax in (LUUKKONEN_TABLE3.x, LUUKKONEN_TABLE3.y, LUUKKONEN_TABLE3.z):
        assert (ax.kd, ax.kdd, ax.ki) == (0.75, 1.0, 0.0)
    assert (LUUKKONEN_TABLE2_Z.kp, LUUKKONEN_TABLE2_Z.kd, LUUKKONEN_TABLE2_Z.ki) == (1.5, 2.5, 0.0)


# --- eq. (26) inverts eq. (10) ------------------------------------------------------------------------------
accel = st.floats(-15.0, 15.0, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(dx=accel, dy=accel, dz=st.floats(-0.9 * G, 15.0, allow_nan=False),
       yaw=st.floats(-math.pi, math.pi, allow_nan=False))
def test_attitude_from_acceleration_inverts_eq_10(dx: float, dy: float, dz: float, yaw: float):
    """For any d with d_z + g > 0 (eq. (26)'s domain) and any yaw, the returned roll, pitch and thrust put
    (T/m) R e_z at d + g e_z (1e-12 of its size), with T > 0 and |roll|, |pitch| < 90 deg."""
    roll, pitch, thrust = attitude_from_acceleration((dx, dy, dz), yaw, MASS, G)
    want = np.array([dx, dy, dz + G])
    got = _thrust_acceleration(roll, pitch, yaw, thrust, MASS)
    assert np.abs(got - want).max() <= 1e-12 * np.linalg.norm(want)
    assert thrust > 0 and abs(roll) < math.pi / 2 and abs(pitch) < math.pi / 2


def test_eq_26_as_printed_would_not_invert_eq_10():
    """The paper prints eq. (26)'s roll as arcsin(num / |d + g e_z|^2); with that roll (and the same pitch and
    thrust formula) d = (3, 4, 0) at yaw 0 comes out more than 1 m/s^2 wrong, while the norm in the
    denominator (as implemented) is exact (1e-12): the square is a misprint."""
    d, yaw = (3.0, 4.0, 0.0), 0.0
    norm2 = d[0] ** 2 + d[1] ** 2 + (d[2] + G) ** 2
    roll_printed = math.asin((d[0] * math.sin(yaw) - d[1] * math.cos(yaw)) / norm2)
    pitch = math.atan((d[0] * math.cos(yaw) + d[1] * math.sin(yaw)) / (d[2] + G))
    sf, cf, st_, ct = math.sin(roll_printed), math.cos(roll_printed), math.sin(pitch), math.cos(pitch)
    thrust = MASS * (d[0] * st_ * cf + d[1] * (-sf) + (d[2] + G) * ct * cf)
    got = _thrust_acceleration(roll_printed, pitch, yaw, thrust, MASS)
    assert np.abs(got - [d[0], d[1], d[2] + G]).max() > 1.0
    roll, pitch2, thrust2 = attitude_from_acceleration(d, yaw, MASS, G)
    assert pitch2 == pytest.approx(pitch, abs=1e-15)
    exact = _thrust_acceleration(roll, pitch2, yaw, thrust2, MASS)
    assert np.abs(exact - [d[0], d[1], d[2] + G]).max() < 1e-12


# --- eq. (23) altitude thrust -------------------------------------------------------------------------------
@pytest.mark.parametrize(("roll", "pitch"), [(0.0, 0.0), (0.3, -0.2), (-0.7, 0.5)])
@pytest.mark.parametrize("d_z", [-3.0, 0.0, 2.5])
def test_altitude_thrust_gives_d_z_at_any_tilt(roll: float, pitch: float, d_z: float):
    """T = (g + d_z) m / (C_phi C_theta), eq. (23): the vertical part of the thrust acceleration is g + d_z
    (1e-12) while C_phi C_theta >= 1/2."""
    thrust = altitude_thrust(d_z, roll, pitch, MASS, G)
    assert _thrust_acceleration(roll, pitch, 0.3, thrust, MASS)[2] == pytest.approx(G + d_z, rel=1e-12)


def test_altitude_thrust_tilt_compensation_is_capped():
    """Beyond C_phi C_theta = 1/2 (max_tilt_compensation = 2) the thrust stays at 2 m (g + d_z) (1e-12), so
    a vehicle on its side is not sent to full power."""
    assert altitude_thrust(1.0, 1.3, 0.4, MASS, G) == pytest.approx(2 * MASS * (G + 1.0), rel=1e-12)


# --- PositionController: eq. (29) terms, eq. (27) drag, limits --------------------------------------------
GAINS = PositionGains(x=AxisGains(kp=1.85, kd=0.75, kdd=1.0), y=AxisGains(kp=8.55, kd=0.75, kdd=1.0),
                      z=AxisGains(kp=1.85, kd=0.75, kdd=1.0))


def _controller(gains: PositionGains = GAINS, limits: Limits = LIMITS, drag=DRAG) -> PositionController:
    return PositionController(gains, limits, MASS, G, drag)


def test_at_the_reference_it_hovers():
    """On the reference at rest: roll = pitch = 0 and T = m g (1e-12)."""
    roll, pitch, thrust = _controller().update(Reference(pos=[1.0, 2.0, 3.0]), (1.0, 2.0, 3.0), (0, 0, 0),
                                               (0, 0, 0), 0.02)
    assert (roll, pitch) == (0.0, 0.0) and thrust == pytest.approx(MASS * G, rel=1e-12)


def test_each_term_of_eq_29_and_the_drag_of_eq_27():
    """d_i = a_ff,i + K_P e + K_D e' + K_DD (a_ref,i - a_i) + A_i v_i / m, axis by axis with Table 3's gains
    (``last_accel``, 1e-12): a position, a velocity, an acceleration error and a feed-forward on different
    axes."""
    pc = _controller()
    ref = Reference(pos=[0.1, 0.0, 0.0], vel=[0.0, 0.2, 0.0], acc=[0.0, 0.0, 0.3])
    vel, acc = (0.05, -0.1, 0.02), (0.01, 0.02, -0.03)
    pc.update(ref, (0.0, 0.0, 0.0), vel, acc, 0.02)
    expected = (
        1.85 * 0.1 + 0.75 * (0.0 - vel[0]) + 1.0 * (0.0 - acc[0]) + DRAG[0] * vel[0] / MASS,
        0.75 * (0.2 - vel[1]) + 1.0 * (0.0 - acc[1]) + DRAG[1] * vel[1] / MASS,
        0.3 + 0.75 * (0.0 - vel[2]) + 1.0 * (0.3 - acc[2]) + DRAG[2] * vel[2] / MASS,
    )
    np.testing.assert_allclose(pc.last_accel, expected, rtol=0, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(err=st.tuples(*(st.floats(-200.0, 200.0, allow_nan=False),) * 3),
       vel=st.tuples(*(st.floats(-20.0, 20.0, allow_nan=False),) * 3), yaw=st.floats(-math.pi, math.pi))
def test_tilt_thrust_and_descent_limits_hold(err, vel, yaw: float):
    """Any position error and velocity: the commanded tilt acos(C_phi C_theta) <= max_tilt (1e-12), the
    thrust within [thrust_min, thrust_max], d_z >= -max_accel_z_down, and a horizontal demand that is cut
    keeps its direction (1e-9)."""
    pc = _controller()
    ref = Reference(pos=list(err), yaw=yaw)
    roll, pitch, thrust = pc.update(ref, (0.0, 0.0, 0.0), vel, (0.0, 0.0, 0.0), 0.02)
    assert math.acos(math.cos(roll) * math.cos(pitch)) <= LIMITS.max_tilt + 1e-12
    assert LIMITS.thrust_min <= thrust <= LIMITS.thrust_max
    d = pc.last_accel
    assert d[2] >= -LIMITS.max_accel_z_down
    raw = [GAINS.x.kp * err[0] - GAINS.x.kd * vel[0] + DRAG[0] * vel[0] / MASS,
           GAINS.y.kp * err[1] - GAINS.y.kd * vel[1] + DRAG[1] * vel[1] / MASS]
    if math.hypot(*raw) > 1e-6:
        assert abs(raw[0] * d[1] - raw[1] * d[0]) <= 1e-9 * math.hypot(*raw) * (1 + math.hypot(d[0], d[1]))
        assert raw[0] * d[0] + raw[1] * d[1] >= 0.0


def test_reset_and_freeze_clear_the_integrators():
    """With K_I > 0 a held error winds the integrators up (to the limit i_limit); freeze_integrator_xy clears
    x and y only, reset all three (exactly 0 contribution afterwards)."""
    gains = PositionGains(*(AxisGains(kp=1.0, kd=0.0, ki=2.0, i_limit=0.5),) * 3)
    pc = _controller(gains, drag=(0.0, 0.0, 0.0))
    ref = Reference(pos=[1.0, 1.0, 1.0])
    for _ in range(100):
        pc.update(ref, (0.0, 0.0, 0.0), (0, 0, 0), (0, 0, 0), 0.02)
    assert pc.last_accel == pytest.approx((1.5, 1.5, 1.5), abs=1e-12), "integrator held at i_limit"
    pc.freeze_integrator_xy()
    pc.update(ref, (0.0, 0.0, 0.0), (0, 0, 0), (0, 0, 0), 0.02, integrate=False)
    assert pc.last_accel == pytest.approx((1.0, 1.0, 1.5), abs=1e-12)
    pc.reset()
    pc.update(ref, (0.0, 0.0, 0.0), (0, 0, 0), (0, 0, 0), 0.02, integrate=False)
    assert pc.last_accel == pytest.approx((1.0, 1.0, 1.0), abs=1e-12)


# --- the integrator removes a steady bias, in closed loop with the simulator ----------------------------
AXIS = AxisGains(kp=6.75, kd=4.5)           # with K_I = 3.375: a triple pole at -1.5 rad/s
AXIS_I = AxisGains(kp=6.75, kd=4.5, ki=3.375)


def _hold_position(gains: PositionGains, *, wind: float = 0.0, mass_scale: float = 1.0,
                   seconds: float = 16.0) -> np.ndarray:
    """Hold (0, 0, 10) with luukkonen2011 (30 ms motors, DEFAULT_GAINS attitude loop) and the truth fed back:
    physics 1200 Hz, attitude 400 Hz, position 50 Hz. ``wind`` blows toward +x [m/s]; ``mass_scale`` is the
    mass the controller believes over the true mass. Returns the position error at the end, ref - pos."""
    af = airframes.get("luukkonen2011")
    g = af.reference_gravity
    model = VehicleModel.from_airframe(af, g, mass_scale=mass_scale)
    alloc = Allocator(model, idle_speed=0.1 * af.max_rotor_speed)
    limits = Limits(math.radians(35.0), 0.8 * g, alloc.thrust_range[0], 0.9 * alloc.thrust_range[1])
    pc = PositionController(gains, limits, model.mass, g, model.drag)
    env = Environment(gravity=g, wind=WindModel(speed=wind, direction_deg=270.0))
    w = af.hover_rotor_speed(g)
    quad = Quadcopter(af, position=(0.0, 0.0, 10.0), ground=False, environment=env, rotor_speeds=(w,) * 4)
    ref = Reference(pos=[0.0, 0.0, 10.0])
    for i in range(round(seconds * 400)):
        if i % 8 == 0:
            roll, pitch, thrust = pc.update(ref, quad.position, quad.velocity, (0.0, 0.0, 0.0), 1 / 50)
        rates = euler_rates(quad.euler[0], quad.euler[1], *quad.body_rates)
        tau = attitude_torques(DEFAULT_GAINS, model.inertia, quad.euler, rates, (roll, pitch, 0.0))
        quad.step(alloc.allocate(thrust, *tau).rotor_speeds, 1 / 400)
    return np.array(ref.pos) - np.array(quad.position)


WIND = 3.0                                  # m/s toward +x
WIND_BIAS = DRAG[0] * WIND / MASS           # 1.60 m/s^2: the drag force A w on the vehicle at rest, per kg


def test_without_integrator_wind_leaves_the_pd_offset():
    """K_I = 0 in a 3 m/s wind: the vehicle settles downwind by the PD offset bias / K_P = 0.237 m
    (0.1% of it), as eq. (29) predicts at rest (d_x = -bias); y and z stay within 0.1 mm."""
    err = _hold_position(PositionGains(AXIS, AXIS, AXIS), wind=WIND)
    assert err[0] == pytest.approx(-WIND_BIAS / AXIS.kp, rel=1e-3)
    assert abs(err[1]) < 1e-4 and abs(err[2]) < 1e-4


def test_integrator_removes_the_wind_offset():
    """K_I > 0 in the same wind: after 16 s the vehicle is on the reference within 0.1 mm on every axis."""
    err = _hold_position(PositionGains(AXIS_I, AXIS_I, AXIS_I), wind=WIND)
    assert np.abs(err).max() < 1e-4, f"error {err} m"


def test_integrator_limit_bounds_what_it_removes():
    """i_limit = 0.5 m/s^2 < the 1.60 m/s^2 wind bias: the integrator saturates and the offset left is
    (bias - i_limit) / K_P = 0.163 m (0.1%)."""
    capped = dataclasses.replace(AXIS_I, i_limit=0.5)
    err = _hold_position(PositionGains(capped, AXIS_I, AXIS_I), wind=WIND)
    assert err[0] == pytest.approx(-(WIND_BIAS - 0.5) / AXIS.kp, rel=1e-3)


def test_integrator_removes_a_mass_error():
    """The controller believes the vehicle 10% lighter than it is: without K_I it sags by
    g (1/0.9 - 1) / K_P = 0.161 m (0.1%); with K_I it holds altitude within 0.1 mm."""
    err = _hold_position(PositionGains(AXIS, AXIS, AXIS), mass_scale=0.9)
    assert err[2] == pytest.approx(G * (1 / 0.9 - 1) / AXIS.kp, rel=1e-3)
    err = _hold_position(PositionGains(AXIS_I, AXIS_I, AXIS_I), mass_scale=0.9)
    assert np.abs(err).max() < 1e-4, f"error {err} m"


def test_vertical_accel_is_the_z_row_with_its_integrator():
    """``vertical_accel`` (the altitude hold under pilot lean angles): d_z = a_ff + K_P e + K_D (v_d - v) + I,
    the integrator advancing by K_I e dt only with ``integrate``, held within i_limit (the full law's own
    integrator: ``integral`` reports it), and no more than max_accel_z_down downward."""
    z = AxisGains(kp=4.0, kd=4.0, ki=1.0, i_limit=0.5)
    pc = PositionController(PositionGains(x=z, y=z, z=z), LIMITS, MASS, G, DRAG)
    ref = Reference(pos=[0.0, 0.0, 10.0], vel=[0.0, 0.0, 0.5], acc=[0.0, 0.0, 0.2])
    assert pc.vertical_accel(ref, 9.0, 0.0, 0.02, integrate=False) == pytest.approx(0.2 + 4.0 + 2.0)
    assert pc.integral == (0.0, 0.0, 0.0)
    assert pc.vertical_accel(ref, 9.0, 0.0, 0.02) == pytest.approx(0.2 + 4.0 + 2.0 + 0.02)
    assert pc.integral[2] == pytest.approx(0.02)
    for _ in range(100):
        pc.vertical_accel(ref, 9.0, 0.0, 0.02)
    assert pc.integral[2] == pytest.approx(0.5)
    assert pc.vertical_accel(ref, 30.0, 5.0, 0.02, integrate=False) == -LIMITS.max_accel_z_down


# --- the compiled law (vfc._fastpath.position_update) -----------------------------------------------------
def _random_case(rng: np.random.Generator) -> tuple[PositionController, PositionController, Reference, tuple]:
    """Two equal controllers (random gains, limits, drag, integrators) and a random reference and estimate."""
    def axis() -> AxisGains:
        return AxisGains(kp=float(rng.uniform(0, 10)), kd=float(rng.uniform(0, 3)), kdd=float(rng.uniform(0, 1.5)),
                         ki=float(rng.choice([0.0, rng.uniform(0, 2)])), i_limit=float(rng.uniform(0.1, 4)))
    gains = PositionGains(axis(), axis(), axis())
    limits = Limits(max_tilt=float(rng.uniform(0.1, 1.2)), max_accel_z_down=float(rng.uniform(1, 9)),
                    thrust_min=float(rng.uniform(0, 2)), thrust_max=float(rng.uniform(3, 20)))
    drag = tuple(float(v) for v in rng.uniform(0, 0.5, 3))
    pcs = []
    for _ in range(2):
        pc = PositionController(gains, limits, float(rng.uniform(0.2, 3)), G, drag) if not pcs else \
            PositionController(gains, limits, pcs[0].mass, G, drag)
        pcs.append(pc)
    start = [float(v) for v in rng.normal(0, 2, 3)]
    pcs[0]._integral, pcs[1]._integral = list(start), list(start)
    ref = Reference(pos=[float(v) for v in rng.normal(0, 30, 3)], vel=[float(v) for v in rng.normal(0, 4, 3)],
                    acc=[float(v) for v in rng.normal(0, 3, 3)], yaw=float(rng.uniform(-4, 4)))
    est = tuple(tuple(float(v) for v in rng.normal(0, s, 3)) for s in (30.0, 4.0, 3.0))
    return pcs[0], pcs[1], ref, est


def test_compiled_position_law_is_the_python_law_exactly():
    """On 3000 random controllers, references and estimates (the tilt limit active and not, integrating and
    not): the compiled law's targets, integrators and last_accel equal the Python law's (==, no tolerance)."""
    from vfc.control import position

    if position._c is None:
        pytest.skip("vfc._fastpath is not built")
    rng = np.random.default_rng(15)
    limited = 0
    for i in range(3000):
        fast, slow, ref, (pos, vel, acc) = _random_case(rng)
        slow.use_fastpath = False
        integrate = bool(i % 3)
        dt = float(rng.uniform(0.001, 0.05))
        assert position._c.position_update(fast, ref, pos, vel, acc, dt, integrate) is not None
        fast._integral = list(slow._integral)   # the call above wrote them: start again from the same state
        a = fast.update(ref, pos, vel, acc, dt, integrate=integrate)
        b = slow.update(ref, pos, vel, acc, dt, integrate=integrate)
        assert a == b and fast._integral == slow._integral and fast.last_accel == slow.last_accel, i
        dx, dy, dz = slow.last_accel
        h_max = (dz + G) * math.tan(slow.limits.max_tilt)
        limited += abs(math.hypot(dx, dy) - h_max) <= 1e-9 * max(1.0, h_max)   # on the tilt limit: scaled
    assert 100 < limited < 2900   # the tilt limit scaled the demand on many of them, not on all


def test_compiled_position_law_declines_what_it_cannot_take():
    """A NaN in the estimate: the compiled law returns None and changes nothing (the Python law then runs and
    carries the NaN as it always did)."""
    from vfc.control import position

    if position._c is None:
        pytest.skip("vfc._fastpath is not built")
    pc = _controller(dataclasses.replace(GAINS, x=AxisGains(kp=1.0, kd=1.0, ki=0.5)))
    pc._integral = [0.25, 0.0, 0.0]
    before = (list(pc._integral), pc.last_accel)
    ref = Reference(pos=[1.0, 2.0, 3.0])
    assert position._c.position_update(pc, ref, (math.nan, 0.0, 0.0), (0.0,) * 3, (0.0,) * 3, 0.02, True) is None
    assert (pc._integral, pc.last_accel) == before
    roll, pitch, thrust = pc.update(ref, (math.nan, 0.0, 0.0), (0.0,) * 3, (0.0,) * 3, 0.02)
    assert math.isnan(roll) or math.isnan(pitch) or math.isnan(thrust)
