"""Control allocation, Luukkonen eq. (24) for any rotor geometry, with saturation by priority.

The mixing matrices are checked against the papers as printed (Luukkonen eq. (7)-(8) and (24), Isogai
eq. (29)); the saturation against an independent oracle: the lexicographic optimum (largest roll/pitch
fraction, then largest yaw fraction) of the small linear programme by vertex enumeration, over random
demands for both airframes, whose rotor numbering and spin directions differ.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim import airframes
from vfc.control.allocation import Allocator, mixing_matrix
from vfc.control.model import VehicleModel

AIRFRAMES = ("luukkonen2011", "isogai2016")
IDLE_FRACTIONS = (0.0, 0.15)    # lower rotor-speed limit as a fraction of the maximum (0.15: armed idle)
REL = 1e-9                      # "met exactly": relative to the largest thrust / torque the rotors give
FRACTION_TOL = 1e-9             # agreement with the vertex-enumeration oracle, of full scale


def _model(name: str) -> VehicleModel:
    af = airframes.get(name)
    return VehicleModel.from_airframe(af, af.reference_gravity)


def _allocator(name: str, idle: float) -> Allocator:
    model = _model(name)
    return Allocator(model, idle_speed=idle * model.max_rotor_speed)


def _scales(al: Allocator) -> np.ndarray:
    """Largest thrust, roll, pitch and yaw torque the rotor range can give (one pair / group at full
    differential): the yardsticks of the relative tolerances."""
    m = al.model
    hi = m.max_rotor_speed**2
    arm = max(math.hypot(x, y) for x, y in m.rotor_positions)
    kl = m.thrust_coefficient * arm * hi
    return np.array([4 * m.thrust_coefficient * hi, kl, kl, 2 * m.torque_coefficient * hi])


def _limits(al: Allocator) -> tuple[float, float]:
    """The allocator's (low, high) rotor-speed limits, squared, as set through its public interface."""
    k = al.model.thrust_coefficient
    t_min, t_max = al.thrust_range
    return t_min / (4 * k), t_max / (4 * k)


def _oracle(al: Allocator, thrust: float, tau: tuple[float, float, float]) -> tuple[float, float]:
    """Lexicographic optimum by vertex enumeration: the largest a in [0, 1] such that some c in [0, 1] keeps
    lo <= base + a rp + c yaw <= hi on every rotor, then the largest c at that a. The optimum of a 2-D linear
    programme is a vertex of its polygon, so every intersection of two constraint lines is tried (feasible
    to 1e-12 of the top speed squared)."""
    lo, hi = _limits(al)
    inv = np.linalg.inv(mixing_matrix(al.model))
    t = min(max(thrust, al.thrust_range[0]), al.thrust_range[1])
    base, rp, yaw = ([float(v) for v in inv @ col / hi] for col in
                     ([t, 0, 0, 0], [0, tau[0], tau[1], 0], [0, 0, 0, tau[2]]))
    lines = [(r, y, bound - b0) for b0, r, y in zip(base, rp, yaw) for bound in (lo / hi, 1.0)]
    lines += [(1.0, 0.0, 0.0), (1.0, 0.0, 1.0), (0.0, 1.0, 0.0), (0.0, 1.0, 1.0)]   # the box [0, 1]^2
    tol = 1e-12
    vertices = []
    for (r1, y1, e1), (r2, y2, e2) in itertools.combinations(lines, 2):
        det = r1 * y2 - r2 * y1
        if det == 0.0:
            continue
        a, c = (e1 * y2 - e2 * y1) / det, (r1 * e2 - r2 * e1) / det
        w = [b0 + a * r + c * y for b0, r, y in zip(base, rp, yaw)]
        if -tol <= a <= 1 + tol and -tol <= c <= 1 + tol and all(lo / hi - tol <= v <= 1 + tol for v in w):
            vertices.append((a, c))
    a_best = max(v[0] for v in vertices)
    return a_best, max(v[1] for v in vertices if v[0] >= a_best - tol)


# --- the mixing matrices as printed -----------------------------------------------------------------------
def test_mixing_matrix_of_luukkonen2011_is_eq_7_and_8():
    """M maps w^2 to (T, tau_phi, tau_theta, tau_psi) exactly (==) as Luukkonen eq. (7)-(8) with eq. (24)'s
    yaw signs: T = k sum w^2, tau_phi = l k (w4^2 - w2^2), tau_theta = l k (w3^2 - w1^2),
    tau_psi = b (-w1^2 + w2^2 - w3^2 + w4^2)."""
    af = airframes.get("luukkonen2011")
    k, b, lk = af.thrust_coefficient, af.torque_coefficient, af.arm_length * af.thrust_coefficient
    expected = np.array([[k, k, k, k], [0, -lk, 0, lk], [-lk, 0, lk, 0], [-b, b, -b, b]])
    assert np.array_equal(mixing_matrix(_model("luukkonen2011")), expected)


def test_mixing_matrix_of_isogai2016_is_its_eq_29():
    """Isogai eq. (29), with its own numbering: roll L (F4 - F1), pitch L (F2 - F3), yaw M1 - M2 - M3 + M4
    (rotors 1 and 4 clockwise); exactly (==)."""
    af = airframes.get("isogai2016")
    k, b, lk = af.thrust_coefficient, af.torque_coefficient, af.arm_length * af.thrust_coefficient
    expected = np.array([[k, k, k, k], [-lk, 0, 0, lk], [0, lk, -lk, 0], [b, -b, -b, b]])
    assert np.array_equal(mixing_matrix(_model("isogai2016")), expected)


def test_inverse_is_luukkonen_eq_24_as_printed():
    """The inverse of M is eq. (24) term by term: w1^2 = T/(4k) - tau_theta/(2kl) - tau_psi/(4b),
    w2^2 = T/(4k) - tau_phi/(2kl) + tau_psi/(4b), w3^2 = T/(4k) + tau_theta/(2kl) - tau_psi/(4b),
    w4^2 = T/(4k) + tau_phi/(2kl) + tau_psi/(4b) (1e-12 of the largest entry; the printed zeros come out
    of the numerical inverse as ~1e-17 of it)."""
    af = airframes.get("luukkonen2011")
    k, b, l = af.thrust_coefficient, af.torque_coefficient, af.arm_length
    t, r, y = 1 / (4 * k), 1 / (2 * k * l), 1 / (4 * b)
    printed = np.array([[t, 0, -r, -y], [t, -r, 0, y], [t, 0, r, -y], [t, r, 0, y]])
    np.testing.assert_allclose(np.linalg.inv(mixing_matrix(_model("luukkonen2011"))), printed,
                               rtol=0, atol=1e-12 * np.abs(printed).max())


def test_an_unsaturated_demand_gets_the_rotor_speeds_of_eq_24():
    """Hover thrust plus moderate torques: the allocator's w_i^2 are eq. (24)'s (relative 1e-12), nothing is
    scaled, and the commands give back the demand (1e-9 relative)."""
    af = airframes.get("luukkonen2011")
    k, b, l = af.thrust_coefficient, af.torque_coefficient, af.arm_length
    al = _allocator("luukkonen2011", 0.15)
    T, tp, tt, ts = af.mass * af.reference_gravity, 0.02, -0.03, 0.004
    eq24 = [T / (4 * k) - tt / (2 * k * l) - ts / (4 * b), T / (4 * k) - tp / (2 * k * l) + ts / (4 * b),
            T / (4 * k) + tt / (2 * k * l) - ts / (4 * b), T / (4 * k) + tp / (2 * k * l) + ts / (4 * b)]
    out = al.allocate(T, tp, tt, ts)
    np.testing.assert_allclose(np.square(out.rotor_speeds), eq24, rtol=1e-12)
    assert (out.rp_scale, out.yaw_scale, out.saturated) == (1.0, 1.0, False)
    np.testing.assert_allclose([out.thrust, *out.torque], [T, tp, tt, ts], rtol=REL)


# --- saturation: random demands, both geometries ----------------------------------------------------------
unit = st.floats(-1.0, 1.0, allow_nan=False)


@pytest.mark.parametrize("idle", IDLE_FRACTIONS)
@pytest.mark.parametrize("name", AIRFRAMES)
@settings(max_examples=150, deadline=None)
@given(thrust=st.floats(-0.2, 1.2, allow_nan=False), tau=st.tuples(unit, unit, unit),
       big=st.sampled_from([0.05, 0.5, 3.0]))
def test_any_demand_gets_a_feasible_command_by_priority(name: str, idle: float, thrust: float,
                                                        tau: tuple[float, float, float], big: float):
    """Thrust from -20% to 120% of full, torques up to 3x what the rotors can give. Every rotor speed is
    finite and within [low, high] (1e-12 relative); thrust is the demand clamped to the thrust range (thrust
    kept whenever it is feasible); the torques given are (a tau_x, a tau_y, c tau_z) (1e-9 of full scale);
    and they are those of the LP optimum (a, c) that gives up yaw before roll/pitch (1e-9 of full scale;
    compared as torques, since a fraction of a negligible torque means nothing)."""
    al = _allocator(name, idle)
    scale = _scales(al)
    T = thrust * scale[0]
    demand = (tau[0] * big * scale[1], tau[1] * big * scale[2], tau[2] * big * scale[3])
    out = al.allocate(T, *demand)
    low, high = (math.sqrt(v) for v in _limits(al))
    w = np.array(out.rotor_speeds)
    assert np.isfinite(w).all()
    assert (w >= low * (1 - 1e-12)).all() and (w <= high * (1 + 1e-12)).all(), f"{w} outside [{low}, {high}]"
    t_min, t_max = al.thrust_range
    assert out.thrust == pytest.approx(min(max(T, t_min), t_max), abs=REL * scale[0]), "thrust not kept"
    a, c = _oracle(al, T, demand)
    rp_size = math.hypot(demand[0], demand[1])
    assert abs(out.rp_scale - a) * rp_size <= FRACTION_TOL * scale[1], "roll/pitch torque is not the most"
    assert abs(out.yaw_scale - c) * abs(demand[2]) <= FRACTION_TOL * scale[3], "yaw torque is not the most"
    given_ = np.array([out.rp_scale * demand[0], out.rp_scale * demand[1], out.yaw_scale * demand[2]])
    np.testing.assert_allclose(out.torque, given_, rtol=0, atol=REL * scale[1:].max())


@pytest.mark.parametrize("idle", IDLE_FRACTIONS)
@pytest.mark.parametrize("name", AIRFRAMES)
@settings(max_examples=150, deadline=None)
@given(fractions=st.tuples(*(st.floats(0.0, 1.0, allow_nan=False),) * 4))
def test_a_feasible_demand_is_met_exactly(name: str, idle: float, fractions: tuple[float, ...]):
    """Any (T, tau) that some rotor speeds inside [low, high] produce (drawn as those speeds squared, corners
    included) is met: thrust and torques to 1e-9 of full scale, with the same rotor speeds squared (1e-9 of
    the top speed squared)."""
    al = _allocator(name, idle)
    lo, hi = _limits(al)
    w2 = lo + np.array(fractions) * (hi - lo)
    demand = mixing_matrix(al.model) @ w2
    out = al.allocate(*(float(v) for v in demand))
    scale = _scales(al)
    for got, want, s in zip([out.thrust, *out.torque], demand, scale):
        assert abs(got - want) <= REL * s, f"demand {demand} met as {[out.thrust, *out.torque]}"
    np.testing.assert_allclose(np.square(out.rotor_speeds), w2, rtol=0, atol=REL * hi)


def test_yaw_is_given_up_before_roll():
    """Luukkonen frame at hover thrust: a roll torque that fits on its own plus a yaw torque that does not
    fit with it: the roll is kept whole (rp_scale 1), the yaw cut (0 < yaw_scale < 1) to the most that fits,
    so some rotor sits on a limit (1e-9 relative)."""
    al = _allocator("luukkonen2011", 0.15)
    lo, hi = _limits(al)
    m = al.model
    T = m.mass * m.gravity
    arm = airframes.get("luukkonen2011").arm_length
    roll = 0.6 * m.thrust_coefficient * arm * (hi - T / (4 * m.thrust_coefficient))
    out = al.allocate(T, roll, 0.0, _scales(al)[3])
    assert out.rp_scale == 1.0 and 0.0 < out.yaw_scale < 1.0
    w2 = np.square(out.rotor_speeds)
    assert min(abs(w2 - lo).min(), abs(w2 - hi).min()) <= REL * hi, "yaw not the largest that fits"
    assert out.torque[0] == pytest.approx(roll, rel=REL)
    assert out.thrust == pytest.approx(T, rel=REL)


def test_full_thrust_keeps_thrust_and_gives_up_torque():
    """Thrust demanded above full: thrust is the full thrust (1e-9 relative) and, every rotor being at the
    top, no roll/pitch/yaw torque is given (fractions 0 to 1e-12: the headroom is a difference of rounded
    speeds, 3.5e-15 with numpy 2.4's summation)."""
    al = _allocator("isogai2016", 0.15)
    out = al.allocate(2 * al.thrust_range[1], 0.1, -0.1, 0.01)
    assert out.thrust == pytest.approx(al.thrust_range[1], rel=REL)
    assert out.rp_scale == pytest.approx(0.0, abs=1e-12) and out.yaw_scale == pytest.approx(0.0, abs=1e-12)
    assert out.saturated


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_parts_of_a_demand_are_dropped(bad: float):
    """A non-finite thrust becomes the lowest thrust; a non-finite roll/pitch or yaw torque is dropped (its
    fraction 0) while the finite part is still met (1e-9 relative); speeds stay finite and in range."""
    al = _allocator("luukkonen2011", 0.15)
    m = al.model
    T = m.mass * m.gravity
    out = al.allocate(bad, 0.0, 0.0, 0.0)
    assert out.thrust == pytest.approx(al.thrust_range[0], rel=REL)
    out = al.allocate(T, bad, 0.01, 0.002)
    assert out.rp_scale == 0.0 and out.torque[2] == pytest.approx(0.002, rel=REL)
    out = al.allocate(T, 0.01, -0.02, bad)
    assert out.yaw_scale == 0.0 and out.torque[:2] == pytest.approx((0.01, -0.02), rel=REL)
    low, high = (math.sqrt(v) for v in _limits(al))
    assert all(math.isfinite(w) and low <= w <= high for w in out.rotor_speeds)


def test_bad_limits_and_geometry_are_rejected():
    """set_limits(low >= high) and a three-rotor model raise ValueError naming the problem."""
    al = _allocator("luukkonen2011", 0.0)
    with pytest.raises(ValueError, match="low < high"):
        al.set_limits(500.0, 400.0)
    m = _model("luukkonen2011")
    three = VehicleModel(**{**{f: getattr(m, f) for f in m.__dataclass_fields__},
                            "rotor_positions": m.rotor_positions[:3], "rotor_directions": (1, -1, 1)})
    with pytest.raises(ValueError, match="four rotors"):
        Allocator(three)
