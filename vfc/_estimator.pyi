"""Types of the estimator's compiled fast path (vfc/_estimator.c), used through vfc.estimator.fastpath."""

from collections.abc import Sequence

from sim.sensors import SensorReadings
from vfc.estimator.attitude import AttitudeFilter
from vfc.estimator.estimator import Estimator
from vfc.estimator.kalman import AxisKalman
from vfc.types import NavEstimate

Vec3 = tuple[float, float, float]

def mahony_update(att: AttitudeFilter, gyro: Sequence[float], accel: Sequence[float], dt: float, /) -> Vec3: ...
def imu_step(att: AttitudeFilter, gyro: Sequence[float], accel: Sequence[float], dt: float, gravity: float,
             up: AxisKalman, east: AxisKalman | None, north: AxisKalman | None, /) -> Vec3: ...
def euler_from_quat(w: float, x: float, y: float, z: float, /) -> Vec3: ...
def estimate_vectors(east: AxisKalman, north: AxisKalman, up: AxisKalman, att: AttitudeFilter,
                     acc: Sequence[float], /) -> tuple[Vec3, Vec3, Vec3, Vec3, float]: ...
def fuse(axis: AxisKalman, now: float, z_pos: float, var_pos: float, z_vel: float | None, var_vel: float,
         /) -> None: ...
def update(est: Estimator, readings: SensorReadings, dt: float, estimate_class: type[NavEstimate],
           /) -> NavEstimate | None: ...
def constants(gps_height_tau: float, wgs84_a: float, wgs84_e2: float, fix_3d: int, /) -> None: ...

class AttitudeState:
    """AttitudeFilter's numbers as C doubles (its base when the extension is built)."""

class AxisState:
    """AxisKalman's numbers as C doubles (its base when the extension is built)."""
