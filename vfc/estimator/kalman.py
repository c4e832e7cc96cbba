"""``AxisKalman``: a 3-state Kalman filter of one world axis (position, velocity, accelerometer bias).

Why a per-axis Kalman filter and not a fixed-gain complementary filter: the measurements come at their own
rates (barometer 50 Hz, GPS 10 Hz) and go missing (a GPS outage, a barometer fault). A Kalman filter's
covariance grows during a gap, so the first sample after it is weighted as it deserves, and it estimates
the accelerometer bias as a state instead of by a hand-tuned integrator. Splitting the axes keeps each
filter at three states: the world-frame axes are coupled only through the attitude, which the attitude
filter owns.

Model (continuous time, per axis, ``a`` the accelerometer's world-frame kinematic acceleration R f - g e_z):

    p' = v,   v' = a - b + w_a,   b' = w_b        (w_a, w_b white, densities q_a, q_b)

The cheap part runs at the IMU rate: ``predict`` moves the state with the measured acceleration (scalar
math, no covariance). The covariance does not depend on the measurements, so ``propagate`` advances it
only when a measurement arrives, over the whole time since the last one, with the exact discretisation
(F(T) composes: F(t1) F(t2) = F(t1 + t2)):

    F(T) = [[1, T, -T^2/2], [0, 1, -T], [0, 0, 1]]
    Q(T) = q_a [[T^3/3, T^2/2, 0], [T^2/2, T, 0], [0, 0, 0]]
         + q_b [[T^5/20, T^4/8, -T^3/6], [T^4/8, T^3/3, -T^2/2], [-T^3/6, -T^2/2, T]]

The measurement update is the scalar Kalman update of one state (position or velocity); independent
measurements are applied one after the other, which equals the joint update.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from vfc.estimator.fastpath import compiled

POSITION = 0
VELOCITY = 1


STATE_NAMES = ("P00", "P01", "P02", "P11", "P12", "P22", "accel_psd", "b", "bias_psd", "p", "t_cov", "v")
"""The attributes (floats) that hold an ``AxisKalman``'s state."""

if TYPE_CHECKING or compiled is None:
    class _State:
        """``AxisKalman``'s state in slots (without the compiled ``vfc._estimator``)."""

        __slots__ = STATE_NAMES
else:   # the same attributes as C doubles, which the compiled fast path reads and writes without boxing
    _State = compiled.AxisState


class AxisKalman(_State):
    """Position, velocity and accelerometer bias of one world axis (see the module docstring).

    Args:
        accel_psd: q_a, white-noise density of the acceleration [(m/s^2)^2/Hz].
        bias_psd: q_b, random-walk density of the bias [(m/s^3)^2/Hz].

    Attributes ``p``, ``v``, ``b`` are the state [m, m/s, m/s^2]; the covariance's six distinct entries are
    ``P00`` .. ``P22``; ``t_cov`` is the time the covariance refers to [s].
    """

    __slots__ = ()
    STATE = STATE_NAMES

    def __init__(self, accel_psd: float, bias_psd: float) -> None:
        self.accel_psd = accel_psd
        self.bias_psd = bias_psd
        self.reset(0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0)

    def reset(self, p: float, v: float, b: float, p_std: float, v_std: float, b_std: float,
              now: float) -> None:
        """Set the state and a diagonal covariance (standard deviations given) valid at time ``now``."""
        self.p, self.v, self.b = p, v, b
        self.P00, self.P11, self.P22 = p_std * p_std, v_std * v_std, b_std * b_std
        self.P01 = self.P02 = self.P12 = 0.0
        self.t_cov = now

    def predict(self, a: float, dt: float) -> None:
        """Move the state over ``dt`` [s] with the measured acceleration ``a`` [m/s^2] (held constant)."""
        u = a - self.b
        v = self.v
        self.p += (v + 0.5 * u * dt) * dt
        self.v = v + u * dt

    def propagate(self, now: float) -> None:
        """Advance the covariance to time ``now`` [s]: P = F P F^T + Q over T = now - t_cov."""
        T = now - self.t_cov
        if T <= 0.0:
            return
        self.t_cov = now
        c = -0.5 * T * T
        P00, P01, P02, P11, P12, P22 = self.P00, self.P01, self.P02, self.P11, self.P12, self.P22
        # A = F P (rows 0 and 1; row 2 is P's), then F P F^T.
        a00 = P00 + T * P01 + c * P02
        a01 = P01 + T * P11 + c * P12
        a02 = P02 + T * P12 + c * P22
        a11 = P11 - T * P12
        a12 = P12 - T * P22
        qa, qb = self.accel_psd, self.bias_psd
        T2 = T * T
        T3 = T2 * T
        self.P00 = a00 + T * a01 + c * a02 + qa * T3 / 3.0 + qb * T2 * T3 / 20.0
        self.P01 = a01 - T * a02 + qa * T2 / 2.0 + qb * T2 * T2 / 8.0
        self.P02 = a02 - qb * T3 / 6.0
        self.P11 = a11 - T * a12 + qa * T + qb * T3 / 3.0
        self.P12 = a12 - qb * T2 / 2.0
        self.P22 = P22 + qb * T

    def update(self, state: int, z: float, var: float) -> float:
        """Fuse a measurement ``z`` of ``state`` (POSITION or VELOCITY) with noise variance ``var``.

        Scalar Kalman update: S = P_ii + var, K = P[:, i] / S, x += K (z - x_i), P -= K P[i, :].
        Returns the innovation z - x_i. Call ``propagate`` first.
        """
        if state == POSITION:
            c0, c1, c2 = self.P00, self.P01, self.P02
            y = z - self.p
            s = c0 + var
        elif state == VELOCITY:
            c0, c1, c2 = self.P01, self.P11, self.P12
            y = z - self.v
            s = c1 + var
        else:
            raise ValueError(f"state must be POSITION (0) or VELOCITY (1), got {state!r}")
        k0, k1, k2 = c0 / s, c1 / s, c2 / s
        self.p += k0 * y
        self.v += k1 * y
        self.b += k2 * y
        self.P00 -= k0 * c0
        self.P01 -= k0 * c1
        self.P02 -= k0 * c2
        self.P11 -= k1 * c1
        self.P12 -= k1 * c2
        self.P22 -= k2 * c2
        return y

    @property
    def std(self) -> tuple[float, float, float]:
        """Standard deviations of (p, v, b) at ``t_cov``."""
        return (math.sqrt(max(self.P00, 0.0)), math.sqrt(max(self.P11, 0.0)), math.sqrt(max(self.P22, 0.0)))
