"""Types of the fused controller tick (vfc/sitl/_tick.c), used by vfc.sitl.simulation."""

from sim import sensors as s
from sim._kernel import Kernel
from vfc.estimator.estimator import Estimator
from vfc.types import AttitudeTarget, NavEstimate

Classes = tuple[type[s.SensorReadings], type[s.ImuSample], type[s.BaroSample], type[s.GpsSample],
                type[s.MagSample], type[NavEstimate]]
Done = tuple[s.SensorReadings, NavEstimate | None, tuple[float, float, float, float] | None]

def imu_tick(kernel: Kernel, imu: s.Imu, baro: s.Barometer | None, gps: s.Gps | None, mag: s.Magnetometer | None,
             tick: int, t: float, est: Estimator, dt: float, law: object | None, target: AttitudeTarget,
             classes: Classes, /) -> Done | None: ...
def constants(p0: float, t0: float, lapse: float, tropopause: float, exponent: float, p11: float,
              h_strat: float, wgs84_a: float, wgs84_b: float, wgs84_e2: float, wgs84_ep2: float,
              fix_3d: s.GpsFix, /) -> None: ...
