"""Position and altitude control: Luukkonen eq. (23), (25)-(27) and the integrated PD of eq. (29).

The integrated PD of eq. (29) gives the acceleration the vehicle needs,

    d_i = a_ff,i + K_i,P (x_d - x) + K_i,D (x_d' - x') + K_i,DD (x_d'' - x'') + K_i,I int(x_d - x) dt,

with the trajectory's acceleration a_ff as feed-forward and an integral term (not in the paper) so that a
mass, drag or wind mismatch leaves no steady error. Eq. (27) adds the drag the vehicle must overcome,
d_i += A_i x_i' / m. Eq. (26) then turns (d_x, d_y, d_z) and the yaw into roll, pitch and total thrust:

    phi   = arcsin((d_x S_psi - d_y C_psi) / |d + g e_z|)
    theta = arctan((d_x C_psi + d_y S_psi) / (d_z + g))
    T     = m (d_x (S_theta C_psi C_phi + S_psi S_phi) + d_y (S_theta S_psi C_phi - C_psi S_phi)
               + (d_z + g) C_theta C_phi)

(the paper prints eq. (26)'s roll without the norm in the denominator; the norm is what makes the arcsin
argument a sine). Altitude hold alone is eq. (23): T = (g + d_z) m / (C_phi C_theta).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import ModuleType

_c: ModuleType | None
try:  # the compiled position law is optional (vfc._fastpath, built by setup.py when a C compiler is present)
    from vfc import _fastpath as _c
except ImportError:  # pragma: no cover - exercised on machines without a compiler
    _c = None


@dataclass(frozen=True, slots=True)
class AxisGains:
    """Gains of eq. (29) for one axis: P [1/s^2], D [1/s], DD [-], I [1/s^3], and the integrator limit [m/s^2]."""

    kp: float
    kd: float
    kdd: float = 0.0
    ki: float = 0.0
    i_limit: float = 3.0


@dataclass(frozen=True, slots=True)
class PositionGains:
    """Gains of the integrated PD, eq. (29), per world axis (x east, y north, z up)."""

    x: AxisGains
    y: AxisGains
    z: AxisGains


# Luukkonen Table 3.
LUUKKONEN_TABLE3 = PositionGains(
    x=AxisGains(kp=1.85, kd=0.75, kdd=1.0),
    y=AxisGains(kp=8.55, kd=0.75, kdd=1.0),
    z=AxisGains(kp=1.85, kd=0.75, kdd=1.0),
)
# Luukkonen Table 2 (altitude only; the paper does not control x and y there).
LUUKKONEN_TABLE2_Z = AxisGains(kp=1.5, kd=2.5)


@dataclass(frozen=True, slots=True)
class Limits:
    """Output limits of the position controller.

    Attributes:
        max_tilt: largest roll/pitch the controller asks for [rad].
        max_accel_z_down: largest downward acceleration asked for [m/s^2] (< g keeps thrust positive).
        thrust_min: lowest total thrust asked for [N].
        thrust_max: highest total thrust asked for [N] (leave headroom for attitude control).
    """

    max_tilt: float
    max_accel_z_down: float
    thrust_min: float
    thrust_max: float


@dataclass(slots=True)
class Reference:
    """A position reference: position [m], velocity [m/s], acceleration [m/s^2] (ENU) and yaw [rad]."""

    pos: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    vel: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    acc: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    yaw: float = 0.0
    yaw_rate: float = 0.0


def attitude_from_acceleration(
    d: tuple[float, float, float], yaw: float, mass: float, gravity: float
) -> tuple[float, float, float]:
    """Roll, pitch [rad] and total thrust [N] that give the acceleration ``d`` at ``yaw``, eq. (26)."""
    dx, dy, dz = d
    sy, cy = math.sin(yaw), math.cos(yaw)
    dzg = dz + gravity
    norm = math.sqrt(dx * dx + dy * dy + dzg * dzg)
    roll = math.asin(max(-1.0, min(1.0, (dx * sy - dy * cy) / norm)))
    pitch = math.atan2(dx * cy + dy * sy, dzg)
    sf, cf = math.sin(roll), math.cos(roll)
    st, ct = math.sin(pitch), math.cos(pitch)
    thrust = mass * (dx * (st * cy * cf + sy * sf) + dy * (st * sy * cf - cy * sf) + dzg * ct * cf)
    return roll, pitch, thrust


class PositionController:
    """Integrated PD position control with drag compensation, Luukkonen eq. (25)-(27), (29).

    Pure: ``update`` takes the reference and the estimate and returns (roll, pitch, thrust) targets.
    """

    def __init__(self, gains: PositionGains, limits: Limits, mass: float, gravity: float,
                 drag: tuple[float, float, float]) -> None:
        self.gains = gains
        self.limits = limits
        self.mass = mass
        self.gravity = gravity
        self.drag = drag
        self._integral = [0.0, 0.0, 0.0]
        self.last_accel: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.use_fastpath = True   # False: ``update`` runs the Python law only (the reference)

    def reset(self) -> None:
        """Clear the integrators (on a mode change or at takeoff)."""
        self._integral = [0.0, 0.0, 0.0]

    @property
    def integral(self) -> tuple[float, float, float]:
        """The integral terms (ENU) [m/s^2]: in steady flight, the acceleration the model lacks (the trim of
        the estimated attitude, wind, a mass error)."""
        return (self._integral[0], self._integral[1], self._integral[2])

    def freeze_integrator_xy(self) -> None:
        """Clear the horizontal integrators (on the ground, where the vehicle cannot move)."""
        self._integral[0] = self._integral[1] = 0.0

    def vertical_accel(self, ref: Reference, z: float, vz: float, dt: float, *, integrate: bool = True) -> float:
        """Vertical acceleration [m/s^2] to follow ``ref`` from the estimated height ``z`` [m] and climb rate
        ``vz`` [m/s]: the z row of eq. (29) without drag and acceleration error (the altitude hold of eq.
        (23) under pilot-flown lean angles), with the same integrator the full law uses, limited to
        ``max_accel_z_down`` downward."""
        g = self.gains.z
        e = ref.pos[2] - z
        if integrate:
            self._integral[2] = max(-g.i_limit, min(g.i_limit, self._integral[2] + g.ki * e * dt))
        d_z = ref.acc[2] + g.kp * e + g.kd * (ref.vel[2] - vz) + self._integral[2]
        return max(d_z, -self.limits.max_accel_z_down)

    def update(self, ref: Reference, pos: tuple[float, float, float], vel: tuple[float, float, float],
               acc: tuple[float, float, float], dt: float, *, integrate: bool = True
               ) -> tuple[float, float, float]:
        """Roll, pitch [rad] and thrust [N] to follow ``ref`` from the estimated pos, vel, acc (ENU).

        With ``vfc._fastpath`` built and ``use_fastpath``, the same law in C in the same operation order
        (``position_update``: the same numbers, tests/unit/test_position_law.py); it declines (the Python
        below runs) when a number on the way is not finite."""
        if _c is not None and self.use_fastpath:
            out = _c.position_update(self, ref, pos, vel, acc, dt, integrate)
            if out is not None:
                return out
        g = self.gains
        r_pos, r_vel, r_acc = ref.pos, ref.vel, ref.acc
        integral, drag, mass = self._integral, self.drag, self.mass
        d = [0.0, 0.0, 0.0]
        for i, ax in enumerate((g.x, g.y, g.z)):
            e_p = r_pos[i] - pos[i]
            if integrate and ax.ki > 0.0:
                v = integral[i] + ax.ki * e_p * dt
                integral[i] = max(-ax.i_limit, min(ax.i_limit, v))
            d[i] = (r_acc[i] + ax.kp * e_p + ax.kd * (r_vel[i] - vel[i])
                    + ax.kdd * (r_acc[i] - acc[i]) + integral[i]
                    + drag[i] * vel[i] / mass)          # eq. (27)
        lim = self.limits
        d[2] = max(d[2], -lim.max_accel_z_down)
        # Tilt limit: scale the horizontal demand so that atan(|d_xy| / (d_z + g)) <= max_tilt.
        h = math.hypot(d[0], d[1])
        h_max = (d[2] + self.gravity) * math.tan(lim.max_tilt)
        if h > h_max > 0.0:
            d[0] *= h_max / h
            d[1] *= h_max / h
        self.last_accel = (d[0], d[1], d[2])
        roll, pitch, thrust = attitude_from_acceleration((d[0], d[1], d[2]), ref.yaw, self.mass, self.gravity)
        return roll, pitch, max(lim.thrust_min, min(lim.thrust_max, thrust))


def altitude_thrust(d_z: float, roll: float, pitch: float, mass: float, gravity: float,
                    max_tilt_compensation: float = 2.0) -> float:
    """Total thrust [N] that gives vertical acceleration ``d_z`` at the current tilt, Luukkonen eq. (23)."""
    c = math.cos(roll) * math.cos(pitch)
    c = max(c, 1.0 / max_tilt_compensation)
    return (gravity + d_z) * mass / c
