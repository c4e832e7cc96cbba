"""Types of the fused controller tick (vfc/sitl/_tick.c), used by vfc.sitl.simulation."""

from sim._kernel import Kernel
from sim.sensors import Barometer, BaroSample, GpsSample, Imu, ImuSample, Magnetometer, MagSample, SensorReadings
from vfc.estimator.estimator import Estimator
from vfc.types import AttitudeTarget, NavEstimate

def imu_tick(kernel: Kernel, imu: Imu, baro: Barometer | None, gps_sample: GpsSample | None,
             mag: Magnetometer | None, tick: int, t: float, est: Estimator, dt: float, law: object | None,
             target: AttitudeTarget,
             classes: tuple[type[SensorReadings], type[ImuSample], type[BaroSample], type[MagSample],
                            type[NavEstimate]], /
             ) -> tuple[SensorReadings, NavEstimate | None, tuple[float, float, float, float] | None]: ...
def constants(p0: float, t0: float, lapse: float, tropopause: float, exponent: float, p11: float,
              h_strat: float, /) -> None: ...
