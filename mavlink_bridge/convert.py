"""The one place where the controller's frames and units meet MAVLink's.

Inside ``sim`` and ``vfc``: ENU world (x east, y north, z up), FLU body, SI units, yaw 0 = east,
counter-clockwise. On the wire: NED world, FRD body, and the spec's integer units (1e7 deg, mm, cm, cm/s,
cdeg). ZYX Euler angles in both; ENU/FLU -> NED/FRD keeps roll, negates pitch and maps yaw
psi_ned = pi/2 - psi_enu (DESIGN.md). Property tests prove every pair round-trips.
"""

from __future__ import annotations

import math

from sim.rotation import quat_from_euler, wrap_pi


# --- vectors -------------------------------------------------------------------------------------------
def ned_from_enu(v: tuple[float, float, float]) -> tuple[float, float, float]:
    """World vector ENU -> NED."""
    return (v[1], v[0], -v[2])


def enu_from_ned(v: tuple[float, float, float]) -> tuple[float, float, float]:
    """World vector NED -> ENU."""
    return (v[1], v[0], -v[2])


def frd_from_flu(v: tuple[float, float, float]) -> tuple[float, float, float]:
    """Body vector FLU -> FRD (also body rates p, q, r)."""
    return (v[0], -v[1], -v[2])


flu_from_frd = frd_from_flu   # the map is its own inverse


# --- attitude ------------------------------------------------------------------------------------------
def yaw_ned_from_enu(yaw_enu: float) -> float:
    """Heading in NED (0 = north, clockwise) [rad, -pi..pi) of an ENU yaw (0 = east, counter-clockwise)."""
    return wrap_pi(math.pi / 2 - yaw_enu)


yaw_enu_from_ned = yaw_ned_from_enu   # pi/2 - x is its own inverse (modulo 2 pi)


def euler_ned_from_enu(e: tuple[float, float, float]) -> tuple[float, float, float]:
    """ZYX Euler angles of the FLU body in ENU -> of the FRD body in NED: (roll, -pitch, pi/2 - yaw)."""
    return (e[0], -e[1], yaw_ned_from_enu(e[2]))


def euler_enu_from_ned(e: tuple[float, float, float]) -> tuple[float, float, float]:
    """ZYX Euler angles of the FRD body in NED -> of the FLU body in ENU."""
    return (e[0], -e[1], yaw_enu_from_ned(e[2]))


def quat_ned_from_euler_enu(e: tuple[float, float, float]) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) FRD -> NED (ATTITUDE_QUATERNION) of ENU/FLU Euler angles."""
    return quat_from_euler(*euler_ned_from_enu(e))


def compass_deg(yaw_enu: float) -> float:
    """Compass heading [deg, 0..360) of an ENU yaw."""
    return math.degrees(yaw_ned_from_enu(yaw_enu)) % 360.0


def cdeg_heading(yaw_enu: float) -> int:
    """Compass heading in centidegrees 0..35999 (GLOBAL_POSITION_INT.hdg, GPS_RAW_INT.cog)."""
    return round(compass_deg(yaw_enu) * 100.0) % 36000


# --- body-heading frames (BODY_NED / BODY_OFFSET_NED setpoints) ------------------------------------------
def enu_from_body_heading(v_frd_heading: tuple[float, float, float], yaw_enu: float) -> tuple[float, float, float]:
    """A (forward, right, down) vector in the vehicle's heading frame -> ENU."""
    f, r, d = v_frd_heading
    c, s = math.cos(yaw_enu), math.sin(yaw_enu)
    return (f * c + r * s, f * s - r * c, -d)


# --- integer units -------------------------------------------------------------------------------------
def e7(deg: float) -> int:
    """Degrees -> 1e-7 degrees (lat/lon on the wire)."""
    return round(deg * 1e7)


def deg_from_e7(v: int) -> float:
    """1e-7 degrees -> degrees."""
    return v * 1e-7


def mm(m: float) -> int:
    """Metres -> millimetres."""
    return round(m * 1000.0)


def cm(m: float) -> int:
    """Metres (or m/s) -> centimetres (cm/s)."""
    return round(m * 100.0)


def clamp_int(v: int, lo: int, hi: int) -> int:
    """Clamp an integer into a field's range (a message never carries an out-of-range value)."""
    return lo if v < lo else (hi if v > hi else v)
