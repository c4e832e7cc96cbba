"""Attitude PD control, Luukkonen eq. (23) and (30).

    tau_phi   = (K_phi,D   (phi_d'   - phi')   + K_phi,P   (phi_d   - phi))   I_xx
    tau_theta = (K_theta,D (theta_d' - theta') + K_theta,P (theta_d - theta)) I_yy
    tau_psi   = (K_psi,D   (psi_d'   - psi')   + K_psi,P   (psi_d   - psi))   I_zz

The angle rates are the Euler-angle rates eta' = W^-1 nu (Luukkonen eq. (4)), from the body rates. The yaw
error is wrapped to [-pi, pi) so the vehicle turns the short way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.rotation import wrap_pi


@dataclass(frozen=True, slots=True)
class AttitudeGains:
    """PD gains of eq. (23): proportional [1/s^2] and derivative [1/s] per axis (roll, pitch, yaw)."""

    kp: tuple[float, float, float]
    kd: tuple[float, float, float]


# Luukkonen Table 2 (stabilisation) and Table 3 (trajectory control, the angle rows).
LUUKKONEN_TABLE2 = AttitudeGains(kp=(6.0, 6.0, 6.0), kd=(1.75, 1.75, 1.75))
LUUKKONEN_TABLE3 = AttitudeGains(kp=(3.0, 3.0, 3.0), kd=(0.75, 0.75, 0.75))
# The defaults (of the VFC_ATT_* parameters) fly real missions: roll/pitch natural frequency 12 rad/s with
# damping 0.8 (fast enough to follow the position loop, slow enough for a 30-50 ms motor lag), yaw 4 rad/s
# (rotor drag torque is weak).
DEFAULT_GAINS = AttitudeGains(kp=(144.0, 144.0, 16.0), kd=(19.0, 19.0, 6.4))


def euler_rates(roll: float, pitch: float, p: float, q: float, r: float) -> tuple[float, float, float]:
    """Euler-angle rates (phi', theta', psi') from body rates, eta' = W^-1 nu (Luukkonen eq. (4))."""
    sf, cf = math.sin(roll), math.cos(roll)
    ct = math.cos(pitch)
    if abs(ct) < 1e-6:
        ct = math.copysign(1e-6, ct)
    tt = math.sin(pitch) / ct
    return (p + sf * tt * q + cf * tt * r, cf * q - sf * r, (sf * q + cf * r) / ct)


def attitude_torques(
    gains: AttitudeGains,
    inertia: tuple[float, float, float],
    angles: tuple[float, float, float],
    rates: tuple[float, float, float],
    target_angles: tuple[float, float, float],
    target_rates: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> tuple[float, float, float]:
    """Body torques [N m] of the attitude PD law, Luukkonen eq. (23)/(30).

    Args:
        gains: proportional and derivative gains.
        inertia: (Ixx, Iyy, Izz) the torques are scaled by [kg m^2].
        angles: current (roll, pitch, yaw) [rad].
        rates: current Euler-angle rates (phi', theta', psi') [rad/s] (see ``euler_rates``).
        target_angles: desired (roll, pitch, yaw) [rad].
        target_rates: desired Euler-angle rates [rad/s].
    """
    kp, kd = gains.kp, gains.kd
    e_roll = target_angles[0] - angles[0]
    e_pitch = target_angles[1] - angles[1]
    e_yaw = wrap_pi(target_angles[2] - angles[2])
    return (
        (kd[0] * (target_rates[0] - rates[0]) + kp[0] * e_roll) * inertia[0],
        (kd[1] * (target_rates[1] - rates[1]) + kp[1] * e_pitch) * inertia[1],
        (kd[2] * (target_rates[2] - rates[2]) + kp[2] * e_yaw) * inertia[2],
    )
