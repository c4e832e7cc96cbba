"""``AttitudeFilter``: quaternion attitude and gyro bias from gyro, accelerometer and magnetometer.

Mahony, Hamel & Pflimlin (2008), "Nonlinear complementary filters on the special orthogonal group", IEEE
TAC 53(5), the passive filter with bias estimation (their eq. (32)-(33), written with vector measurements as
in their sec. V):

    w_mes = sum_i k_i v_i x v_i_hat          (v_i measured, v_i_hat = R_hat^T v0_i predicted, body frame)
    q_hat' = 1/2 q_hat (x) (gyro - b_hat + k_P w_mes),    b_hat' = -k_I w_mes

Why this filter: it costs a few dozen multiplications per IMU sample (the budget is 10 us per tick in plain
Python; an EKF's 7x7 covariance at 400 Hz would be ten times that), it is globally stable, and its
integral term is exactly the gyro-bias estimate the task asks for. Two changes from the textbook filter,
both as in PX4's ``attitude_estimator_q``:

* Tilt. A multirotor's accelerometer sees thrust and drag, not gravity: in a sustained acceleration ``a``
  it reads R^T (a + g e_z). The filter compares the measured specific force *minus* ``a`` (``comp``, from
  GPS velocity differences, horizontal only) with the vertical. Its weight falls linearly from 1 at
  |f - a| = g to 0 at |f - a| = g (1 +- gate), so turns, climbs and bumps do not drag the tilt.
  Working in the world frame: u = (R_hat f - comp) / |.|, the error is u x e_z = (u_y, -u_x, 0).
* Heading. The magnetometer corrects yaw only: the measured field is rotated into the world with R_hat,
  the angle of its horizontal part is compared with the expected one (90 deg - declination in ENU), and the
  difference drives a world z rotation. A disturbed field therefore never tilts the estimate. The error is
  held between magnetometer samples (50 Hz against 400 Hz).

The world-frame error e_w is taken to the body with R_hat^T before it enters the filter's equations.
Integration: first-order quaternion step q += dt/2 q (x) (0, w), then normalised (the angle increment is
below 1 mrad per step at 400 Hz for rates under 20 deg/s; the normalisation removes the first-order
growth of the norm).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

from sim.rotation import euler_from_quat, quat_from_euler, rotation_matrix, wrap_pi
from vfc.estimator.fastpath import compiled

_TILT_TAU = 1.0   # s, time constant of the low-passed tilt error (a health figure)


def tilt_from_accel(accel: Sequence[float]) -> tuple[float, float]:
    """Roll and pitch [rad] of a vehicle at rest from its specific force f = R^T (0, 0, g), FLU body.

    f = g (-sin(pitch), sin(roll) cos(pitch), cos(roll) cos(pitch)) (Luukkonen eq. (3), third row of R).
    """
    fx, fy, fz = accel[0], accel[1], accel[2]
    if fx * fx + fy * fy + fz * fz <= 0.0:
        raise ValueError(f"accelerometer reading {tuple(accel)!r} has no direction: cannot level")
    return (math.atan2(fy, fz), math.atan2(-fx, math.hypot(fy, fz)))


def field_angle(q: Sequence[float], field: Sequence[float]) -> float | None:
    """ENU angle [rad] of the horizontal part of the body-frame ``field`` rotated into the world with ``q``.

    None when the rotated field has no horizontal part (a heading is then undefined).
    """
    R = rotation_matrix(q)
    mx, my, mz = field[0], field[1], field[2]
    wx = R[0][0] * mx + R[0][1] * my + R[0][2] * mz
    wy = R[1][0] * mx + R[1][1] * my + R[1][2] * mz
    if wx * wx + wy * wy <= 1e-18:
        return None
    return math.atan2(wy, wx)


STATE_NAMES = ("bx", "by", "bz", "comp_x", "comp_y", "err_x", "err_y", "gate_scale", "gravity", "ki", "kp",
               "mag_angle", "mag_weight", "qw", "qx", "qy", "qz", "rates", "yaw_err")
"""The attributes that hold an ``AttitudeFilter``'s state (all floats but ``rates``, a 3-tuple)."""

if TYPE_CHECKING or compiled is None:
    class _State:
        """``AttitudeFilter``'s state in slots (without the compiled ``vfc._estimator``)."""

        __slots__ = STATE_NAMES
else:   # the same attributes as C doubles, which the compiled fast path reads and writes without boxing
    _State = compiled.AttitudeState


class AttitudeFilter(_State):
    """Mahony's passive complementary filter with gyro bias (see the module docstring).

    Args:
        gravity: g [m/s^2] (the specific force magnitude at rest).
        accel_gate: relative departure of |f| from g at which the accelerometer weight reaches 0.
        mag_angle: expected ENU angle of the horizontal magnetic field [rad] (pi/2 - declination).
        mag_weight: weight of the heading error relative to the tilt error.

    State: the quaternion ``qw, qx, qy, qz`` (body FLU -> world ENU) and the gyro bias ``bx, by, bz``
    [rad/s]. ``comp_x, comp_y`` is the world-frame acceleration to subtract from the specific force [m/s^2];
    ``yaw_err`` the held, weighted heading error [rad]; ``err_x, err_y`` the low-passed world-frame tilt
    error (held while the accelerometer is not trusted): zero-mean noise averages out of it, a lasting
    disagreement does not (``tilt_error``).
    """

    __slots__ = ()
    STATE = STATE_NAMES

    def __init__(self, gravity: float, accel_gate: float, mag_angle: float, mag_weight: float) -> None:
        self.gravity = gravity
        self.gate_scale = 1.0 / (accel_gate * gravity)
        self.mag_angle = mag_angle
        self.mag_weight = mag_weight
        self.kp = 0.0
        self.ki = 0.0
        self.reset((1.0, 0.0, 0.0, 0.0))

    def reset(self, q: Sequence[float], bias: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        """Set the attitude quaternion (w, x, y, z) and the gyro bias [rad/s]; clear the corrections."""
        self.qw, self.qx, self.qy, self.qz = q[0], q[1], q[2], q[3]
        self.bx, self.by, self.bz = bias[0], bias[1], bias[2]
        self.comp_x = self.comp_y = 0.0
        self.yaw_err = 0.0
        self.err_x = self.err_y = 0.0
        self.rates = (0.0, 0.0, 0.0)

    def set_gains(self, kp: float, ki: float) -> None:
        """Proportional [1/s] and integral [1/s^2] gains (Mahony's k_P, k_I)."""
        self.kp = kp
        self.ki = ki

    def level(self, accel: Sequence[float], field: Sequence[float] | None) -> bool:
        """Attitude from a vehicle at rest: roll and pitch from ``accel``, yaw from the magnetometer
        ``field`` (yaw 0 without one). Returns whether the heading was set from the field."""
        roll, pitch = tilt_from_accel(accel)
        self.reset(quat_from_euler(roll, pitch, 0.0), (self.bx, self.by, self.bz))
        return self.align_heading(field) if field is not None else False

    def align_heading(self, field: Sequence[float]) -> bool:
        """Turn the estimate about the world vertical so that ``field`` points at ``mag_angle``; keeps the
        tilt. Returns False (and changes nothing) when the field has no horizontal part."""
        angle = field_angle(self.quaternion, field)
        if angle is None:
            return False
        roll, pitch, yaw = euler_from_quat(self.quaternion)
        self.qw, self.qx, self.qy, self.qz = quat_from_euler(roll, pitch, yaw + wrap_pi(self.mag_angle - angle))
        self.yaw_err = 0.0
        return True

    def mag_update(self, field: Sequence[float]) -> float:
        """Hold a new heading error from a magnetometer sample (body FLU, any unit); returns it [rad]
        (0 when the field has no horizontal part)."""
        angle = field_angle(self.quaternion, field)
        err = 0.0 if angle is None else wrap_pi(self.mag_angle - angle)
        self.yaw_err = self.mag_weight * err
        return err

    @property
    def quaternion(self) -> tuple[float, float, float, float]:
        """Attitude quaternion (w, x, y, z), body FLU -> world ENU."""
        return (self.qw, self.qx, self.qy, self.qz)

    @property
    def tilt_error(self) -> float:
        """Low-passed disagreement between the estimated vertical and the compensated specific force [rad]
        (the sine of the angle, weighted by the accelerometer's trust)."""
        return math.hypot(self.err_x, self.err_y)

    @property
    def gyro_bias(self) -> tuple[float, float, float]:
        """Estimated gyro bias (FLU) [rad/s]."""
        return (self.bx, self.by, self.bz)

    def update(self, gyro: Sequence[float], accel: Sequence[float], dt: float) -> tuple[float, float, float]:
        """One IMU sample: correct, integrate over ``dt`` [s]; returns the specific force in the world frame
        R_hat f [m/s^2] (with the attitude before this step, the one the sample was taken in)."""
        w, x, y, z = self.qw, self.qx, self.qy, self.qz
        # Body -> world rotation R_hat (Luukkonen eq. (3) in quaternion form).
        xx, yy, zz = x * x, y * y, z * z
        xy, xz, yz = x * y, x * z, y * z
        wx, wy, wz = w * x, w * y, w * z
        r00 = 1.0 - 2.0 * (yy + zz)
        r01 = 2.0 * (xy - wz)
        r02 = 2.0 * (xz + wy)
        r10 = 2.0 * (xy + wz)
        r11 = 1.0 - 2.0 * (xx + zz)
        r12 = 2.0 * (yz - wx)
        r20 = 2.0 * (xz - wy)
        r21 = 2.0 * (yz + wx)
        r22 = 1.0 - 2.0 * (xx + yy)
        fx, fy, fz = accel
        fwx = r00 * fx + r01 * fy + r02 * fz
        fwy = r10 * fx + r11 * fy + r12 * fz
        fwz = r20 * fx + r21 * fy + r22 * fz
        # Tilt error in the world frame: u x e_z, u the compensated specific force direction.
        ux = fwx - self.comp_x
        uy = fwy - self.comp_y
        n = math.sqrt(ux * ux + uy * uy + fwz * fwz)
        weight = 1.0 - abs(n - self.gravity) * self.gate_scale
        if weight > 0.0:
            k = weight / n
            ex = uy * k
            ey = -ux * k
            c = dt / _TILT_TAU
            self.err_x += (ex - self.err_x) * c
            self.err_y += (ey - self.err_y) * c
        else:
            ex = ey = 0.0
        ez = self.yaw_err
        # To the body frame: e_b = R_hat^T e_w.
        ebx = r00 * ex + r10 * ey + r20 * ez
        eby = r01 * ex + r11 * ey + r21 * ez
        ebz = r02 * ex + r12 * ey + r22 * ez
        ki = self.ki * dt
        bx = self.bx - ki * ebx
        by = self.by - ki * eby
        bz = self.bz - ki * ebz
        self.bx, self.by, self.bz = bx, by, bz
        gx, gy, gz = gyro
        p, q, r = gx - bx, gy - by, gz - bz
        self.rates = (p, q, r)
        kp = self.kp
        p += kp * ebx
        q += kp * eby
        r += kp * ebz
        h = 0.5 * dt
        nw = w - h * (x * p + y * q + z * r)
        nx = x + h * (w * p + y * r - z * q)
        ny = y + h * (w * q + z * p - x * r)
        nz = z + h * (w * r + x * q - y * p)
        s = 1.0 / math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
        self.qw, self.qx, self.qy, self.qz = nw * s, nx * s, ny * s, nz * s
        return (fwx, fwy, fwz)
