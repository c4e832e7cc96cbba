"""Simulated sensors: IMU, barometer, GPS and magnetometer, each sampled at an integer divisor of a base rate.

    >>> import numpy as np
    >>> from sim import Quadcopter, airframes
    >>> from sim.geodesy import Home
    >>> from sim.sensors import GpsFix, SensorConfig, SensorSuite
    >>> suite = SensorSuite(SensorConfig(), Home(47.397742, 8.545594, 488.0), np.random.default_rng(1))
    >>> quad = Quadcopter(airframes.get("luukkonen2011"))
    >>> r = suite.sample(quad, tick=0, base_rate=400.0)
    >>> r.imu is not None, r.gps.fix_type == GpsFix.FIX_3D, suite.sample(quad, 1, 400.0).gps is None
    (True, True, True)

Frames and units: body FLU, world ENU, SI, except the magnetic field in gauss (``field_gauss``), latitudes
and longitudes in degrees and compass angles (``heading``, ``course``) in radians clockwise from north.

What each sensor measures in the simulated world (the ENU tangent plane at home, flat, gravity along -z):
- IMU: the body rates and the specific force (``Quadcopter.specific_force``: thrust, drag and, resting on
  the ground, the ground's reaction) plus a constant bias drawn from the seed and white noise.
- Barometer: the ISA pressure at the geopotential altitude home.alt_m + z (gravity is uniform in the flat
  world, so z is geopotential height), plus a constant offset and white noise; the altitude it implies.
- GPS: the exact WGS-84 image of the position (``sim.geodesy``), so ``LocalTangentPlane.enu_from_geodetic``
  maps a noise-free fix back to the true ENU position (its altitude therefore exceeds the baro altitude by
  the Earth's curvature drop d^2 / (2 R): 8 cm at 1 km, 7.8 m at 10 km from home), plus a first-order
  Gauss-Markov error per axis (the slowly wandering error of a real receiver). Velocity in home's ENU axes
  (the local axes turn by only 0.16 mrad per km) with white noise. No latency.
- Magnetometer: a fixed Earth field rotated into the body, plus a hard-iron offset and white noise; the
  true heading it implies (tilt-compensated with the true roll and pitch, corrected by the configured
  declination).

Randomness: the suite spawns one child generator per sensor from the Generator it is given (IMU, baro,
GPS, mag, in that order), so one sensor's configuration, rate or failure never changes another's noise.
Noise is drawn in blocks of 1024 samples and handed out one row at a time (numpy per sample would cost more
than the whole sensor). ``noise_free`` makes every sensor ideal: no noise, no biases, no GPS error.
Fault injection: ``suite.gps.enabled = False`` (likewise ``imu``, ``baro``, ``mag``) and the sensor returns
no samples until it is enabled again.

The samples and a tick's ``SensorReadings`` are typed ``NamedTuple``s: immutable and built in one C call (a
frozen dataclass sets its fields one ``object.__setattr__`` at a time, and an IMU sample and a reading are built
every controller tick).
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from typing import NamedTuple, Protocol

import numpy as np

from sim.geodesy import Home, LocalTangentPlane
from sim.rotation import euler_from_quat, rotation_matrix

_TWO_PI = 2.0 * math.pi
_NOISE_BLOCK = 1024

# --- ISA standard atmosphere (ICAO Doc 7488/3, 1993 = US Standard Atmosphere 1976 below 20 km) -------
ISA_SEA_LEVEL_PRESSURE = 101325.0       # p0 [Pa]
ISA_SEA_LEVEL_TEMPERATURE = 288.15      # T0 [K]
ISA_LAPSE_RATE = 0.0065                 # L, troposphere [K/m]
ISA_TROPOPAUSE = 11000.0                # [m] geopotential
ISA_GAS_CONSTANT = 287.05287            # R of dry air [J/(kg K)]
ISA_GRAVITY = 9.80665                   # g0 [m/s^2]
_ISA_EXP = ISA_GRAVITY / (ISA_GAS_CONSTANT * ISA_LAPSE_RATE)             # 5.25588
_ISA_T11 = ISA_SEA_LEVEL_TEMPERATURE - ISA_LAPSE_RATE * ISA_TROPOPAUSE   # 216.65 K
_ISA_P11 = ISA_SEA_LEVEL_PRESSURE * (_ISA_T11 / ISA_SEA_LEVEL_TEMPERATURE) ** _ISA_EXP  # 22632.06 Pa
_ISA_H_STRAT = ISA_GAS_CONSTANT * _ISA_T11 / ISA_GRAVITY                 # scale height above 11 km [m]


def isa_temperature(alt_m: float) -> float:
    """ISA air temperature [K] at geopotential altitude ``alt_m`` AMSL (valid from -5 km to 20 km)."""
    return ISA_SEA_LEVEL_TEMPERATURE - ISA_LAPSE_RATE * min(alt_m, ISA_TROPOPAUSE)


def isa_pressure(alt_m: float) -> float:
    """ISA static pressure [Pa] at geopotential altitude ``alt_m`` AMSL (valid from -5 km to 20 km).

    Troposphere p = p0 (1 - L h / T0)^(g0 / (R L)); isothermal above 11 km, p = p11 exp(-(h - 11 km) / H).
    """
    if alt_m < ISA_TROPOPAUSE:
        return ISA_SEA_LEVEL_PRESSURE * (1.0 - ISA_LAPSE_RATE * alt_m / ISA_SEA_LEVEL_TEMPERATURE) ** _ISA_EXP
    return _ISA_P11 * math.exp(-(alt_m - ISA_TROPOPAUSE) / _ISA_H_STRAT)


def isa_altitude(pressure_pa: float) -> float:
    """Geopotential altitude AMSL [m] at which the ISA has static pressure ``pressure_pa`` (> 0 Pa).

    The inverse of ``isa_pressure``: the pressure altitude a barometer reports.
    """
    if not pressure_pa > 0.0:
        raise ValueError(f"pressure must be > 0 Pa, got {pressure_pa}")
    if pressure_pa > _ISA_P11:
        ratio = (pressure_pa / ISA_SEA_LEVEL_PRESSURE) ** (1.0 / _ISA_EXP)
        return ISA_SEA_LEVEL_TEMPERATURE * (1.0 - ratio) / ISA_LAPSE_RATE
    return ISA_TROPOPAUSE - _ISA_H_STRAT * math.log(pressure_pa / _ISA_P11)


# --- configuration --------------------------------------------------------------------------------------
def _check_rate(owner: str, rate: float) -> None:
    if not (math.isfinite(rate) and rate > 0.0):
        raise ValueError(f"{owner}.rate must be a finite number > 0 Hz, got {rate}")


def _check_std(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"{owner}.{name} must be a finite number >= 0, got {value}")


def _check_vector(owner: str, name: str, value: Sequence[float]) -> None:
    if len(value) != 3 or not all(math.isfinite(v) for v in value):
        raise ValueError(f"{owner}.{name} must be 3 finite numbers, got {value!r}")


@dataclass(frozen=True, slots=True)
class ImuConfig:
    """Gyroscope and accelerometer (figures of an InvenSense MPU-6000, datasheet PS-MPU-6000A-00 rev. 3.4).

    Attributes:
        rate: sample rate [Hz].
        gyro_noise_std: white noise per axis per sample [rad/s]. Datasheet total RMS noise 0.05 deg/s with
            the 100 Hz low-pass (rate noise density 0.005 deg/s/sqrt(Hz)).
        gyro_bias_std: std of the constant per-axis bias drawn from the seed [rad/s]. The datasheet's
            zero-rate offset is +-20 deg/s uncalibrated; 0.2 deg/s is what is left after the usual
            at-rest calibration at boot.
        accel_noise_std: white noise per axis per sample [m/s^2]. Datasheet noise density 400 ug/sqrt(Hz)
            over a 100 Hz bandwidth: 4 mg = 0.039 m/s^2.
        accel_bias_std: std of the constant per-axis bias drawn from the seed [m/s^2]. Datasheet zero-g
            offset +-50 mg (x, y) / +-80 mg (z) uncalibrated; 0.05 m/s^2 (5 mg) after calibration.
    """

    rate: float = 400.0
    gyro_noise_std: float = math.radians(0.05)
    gyro_bias_std: float = math.radians(0.2)
    accel_noise_std: float = 400e-6 * ISA_GRAVITY * math.sqrt(100.0)
    accel_bias_std: float = 0.05

    def __post_init__(self) -> None:
        _check_rate("ImuConfig", self.rate)
        _check_std("ImuConfig", gyro_noise_std=self.gyro_noise_std, gyro_bias_std=self.gyro_bias_std,
                   accel_noise_std=self.accel_noise_std, accel_bias_std=self.accel_bias_std)


@dataclass(frozen=True, slots=True)
class BaroConfig:
    """Barometer (figures of a TE MS5611-01BA03 at OSR 4096, its datasheet's resolution table).

    Attributes:
        rate: sample rate [Hz].
        pressure_noise_std: white noise per sample [Pa]; datasheet RMS resolution 0.012 mbar = 1.2 Pa
            (about 0.1 m of altitude at sea level).
        pressure_bias: constant pressure offset [Pa] (a positive offset reads lower altitude).
        temperature_noise_std: white noise on the temperature [K]; datasheet resolution 0.002 degC.
    """

    rate: float = 50.0
    pressure_noise_std: float = 1.2
    pressure_bias: float = 0.0
    temperature_noise_std: float = 0.002

    def __post_init__(self) -> None:
        _check_rate("BaroConfig", self.rate)
        _check_std("BaroConfig", pressure_noise_std=self.pressure_noise_std,
                   temperature_noise_std=self.temperature_noise_std)
        if not math.isfinite(self.pressure_bias):
            raise ValueError(f"BaroConfig.pressure_bias must be finite, got {self.pressure_bias}")


@dataclass(frozen=True, slots=True)
class GpsConfig:
    """GNSS receiver (figures of a u-blox NEO-M8N, datasheet UBX-15031086: 2.5 m CEP, 0.05 m/s, 10 Hz).

    The position error is a first-order Gauss-Markov process per axis, e_k+1 = a e_k + sqrt(1 - a^2) s w_k
    with a = exp(-dt / correlation_time) (the exact discretisation of a first-order low-pass of white noise),
    started from its stationary distribution: it wanders slowly, like a real receiver's, instead of jittering.

    Attributes:
        rate: fix rate [Hz] (the M8 does 10 Hz with GPS + GLONASS).
        horizontal_std: stationary std of the east and north errors [m]. 0.5 m per axis (0.6 m CEP): the
            datasheet's 2.5 m CEP is a 24 h figure; over a flight a multi-constellation, SBAS-aided receiver
            does about a quarter of that.
        vertical_std: stationary std of the up error [m] (vertical accuracy is typically 1.5x horizontal).
        correlation_time: time constant of the error [s]. 300 s: the error is dominated by slowly varying
            satellite-geometry, ionospheric and multipath terms (minutes; PX4's Gazebo plugin uses 60 s, which
            makes a parked receiver wander 0.5-1 m in 10 s, several times what real receivers show). The short-
            term wander is horizontal_std * sqrt(2 dt / correlation_time): 0.04 m in 1 s, 0.13 m in 10 s.
        velocity_std: white noise on the east and north velocity [m/s] (datasheet 0.05 m/s).
        vertical_velocity_std: white noise on the up velocity [m/s].
        satellites: satellites reported with a fix.
        lock_time: time from start until the first 3D fix [s]; before it the receiver reports NO_FIX.
    """

    rate: float = 10.0
    horizontal_std: float = 0.5
    vertical_std: float = 0.8
    correlation_time: float = 300.0
    velocity_std: float = 0.05
    vertical_velocity_std: float = 0.1
    satellites: int = 12
    lock_time: float = 0.0

    def __post_init__(self) -> None:
        _check_rate("GpsConfig", self.rate)
        _check_std("GpsConfig", horizontal_std=self.horizontal_std, vertical_std=self.vertical_std,
                   velocity_std=self.velocity_std, vertical_velocity_std=self.vertical_velocity_std,
                   lock_time=self.lock_time)
        if not (math.isfinite(self.correlation_time) and self.correlation_time > 0.0):
            raise ValueError(f"GpsConfig.correlation_time must be a finite number > 0 s, "
                             f"got {self.correlation_time}")
        if isinstance(self.satellites, bool) or not isinstance(self.satellites, int) or self.satellites < 0:
            raise ValueError(f"GpsConfig.satellites must be an integer >= 0, got {self.satellites!r}")


@dataclass(frozen=True, slots=True)
class MagConfig:
    """Magnetometer (figures of a Honeywell HMC5883L, its datasheet: 2 mG noise floor, 75 Hz max).

    Attributes:
        rate: sample rate [Hz].
        earth_field_gauss: the Earth's field in the world frame, (east, north, up) [G]. Default 0.2 G north,
            0.45 G down, declination 0 (a mid-latitude field). Its horizontal part must not be zero.
        noise_std: white noise per axis per sample [G].
        bias_gauss: constant hard-iron offset in the body frame (FLU) [G].
    """

    rate: float = 50.0
    earth_field_gauss: tuple[float, float, float] = (0.0, 0.2, -0.45)
    noise_std: float = 0.002
    bias_gauss: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        _check_rate("MagConfig", self.rate)
        _check_std("MagConfig", noise_std=self.noise_std)
        _check_vector("MagConfig", "earth_field_gauss", self.earth_field_gauss)
        _check_vector("MagConfig", "bias_gauss", self.bias_gauss)
        if math.hypot(self.earth_field_gauss[0], self.earth_field_gauss[1]) <= 0.0:
            raise ValueError("MagConfig.earth_field_gauss needs a horizontal component (heading is undefined "
                             f"without one), got {self.earth_field_gauss!r}")


@dataclass(frozen=True, slots=True)
class SensorConfig:
    """All sensors' configurations.

    Attributes:
        imu, baro, gps, mag: per-sensor configurations.
        noise_free: ideal sensors: no noise, no biases, no GPS error (failures still apply).
    """

    imu: ImuConfig = field(default_factory=ImuConfig)
    baro: BaroConfig = field(default_factory=BaroConfig)
    gps: GpsConfig = field(default_factory=GpsConfig)
    mag: MagConfig = field(default_factory=MagConfig)
    noise_free: bool = False


# --- samples ----------------------------------------------------------------------------------------------
class GpsFix(IntEnum):
    """GNSS fix type (numbered as MAVLink's GPS_FIX_TYPE)."""

    NO_GPS = 0
    NO_FIX = 1
    FIX_2D = 2
    FIX_3D = 3


class ImuSample(NamedTuple):
    """One IMU sample.

    Attributes:
        time: sample time [s].
        gyro: body rates (p, q, r), FLU [rad/s].
        accel: specific force, FLU [m/s^2] (about (0, 0, +9.8) at rest, level).
    """

    time: float
    gyro: tuple[float, float, float]
    accel: tuple[float, float, float]


class BaroSample(NamedTuple):
    """One barometer sample.

    Attributes:
        time: sample time [s].
        pressure: static pressure [Pa].
        temperature: air temperature [K].
        altitude: pressure altitude AMSL implied by ``pressure`` through the ISA (``isa_altitude``) [m].
    """

    time: float
    pressure: float
    temperature: float
    altitude: float


class GpsSample(NamedTuple):
    """One GNSS fix. Without a 3D fix the position, velocity, speed and course are NaN and eph/epv inf.

    Attributes:
        time: sample time [s].
        fix_type: ``GpsFix``.
        lat_deg, lon_deg: WGS-84 latitude and longitude [deg].
        alt_m: altitude AMSL [m] (ellipsoid height, geoid ignored; see ``sim.geodesy``).
        velocity: velocity, ENU [m/s].
        ground_speed: horizontal speed [m/s].
        course: course over ground [rad], clockwise from north, in [0, 2 pi).
        satellites: satellites used.
        eph: 1-sigma horizontal position accuracy per axis [m] (never below 1 cm).
        epv: 1-sigma vertical position accuracy [m] (never below 1 cm).
    """

    time: float
    fix_type: GpsFix
    lat_deg: float
    lon_deg: float
    alt_m: float
    velocity: tuple[float, float, float]
    ground_speed: float
    course: float
    satellites: int
    eph: float
    epv: float


class MagSample(NamedTuple):
    """One magnetometer sample.

    Attributes:
        time: sample time [s].
        field_gauss: magnetic field, body FLU [G].
        heading: true heading implied by the field [rad], clockwise from north, in [0, 2 pi)
            (tilt-compensated with the true roll and pitch, corrected by the configured declination).
    """

    time: float
    field_gauss: tuple[float, float, float]
    heading: float


class SensorReadings(NamedTuple):
    """The samples due at one tick (None for a sensor not due, or disabled).

    Attributes:
        tick: the tick sampled.
        time: tick / base rate [s].
        imu, baro, gps, mag: the samples.
    """

    tick: int
    time: float
    imu: ImuSample | None
    baro: BaroSample | None
    gps: GpsSample | None
    mag: MagSample | None


# --- sensors ----------------------------------------------------------------------------------------------
class VehicleTruth(Protocol):
    """What the sensors read from the vehicle (``sim.Quadcopter`` provides it)."""

    @property
    def position(self) -> tuple[float, float, float]: ...
    @property
    def velocity(self) -> tuple[float, float, float]: ...
    @property
    def quaternion(self) -> tuple[float, float, float, float]: ...
    @property
    def body_rates(self) -> tuple[float, float, float]: ...
    @property
    def specific_force(self) -> tuple[float, float, float]: ...


class _Normals:
    """Rows of ``k`` standard normal draws from one Generator, drawn ``_NOISE_BLOCK`` rows at a time and
    handed out last row first.

    ``block`` holds the rows of the last draw, flat (an ``array`` of doubles: the compiled tick of
    ``vfc.sitl`` reads a row there without a float object per value), and ``left`` how many of them are still
    to hand out: the next row is ``block[(left - 1) * k:left * k]``.
    """

    __slots__ = ("_k", "_rng", "block", "left")

    def __init__(self, rng: np.random.Generator, k: int) -> None:
        self._rng = rng
        self._k = k
        self.block = array("d")
        self.left = 0

    def next(self) -> list[float]:
        """The next row of ``k`` independent N(0, 1) values."""
        left = self.left
        if not left:
            self.block = array("d", self._rng.standard_normal((_NOISE_BLOCK, self._k)).tobytes())
            left = _NOISE_BLOCK
        left -= 1
        self.left = left
        k = self._k
        return self.block[left * k:left * k + k].tolist()


class Imu:
    """Gyroscope and accelerometer: truth + constant bias (drawn from the seed) + white noise."""

    def __init__(self, config: ImuConfig, rng: np.random.Generator, noise_free: bool = False) -> None:
        self.enabled = True
        self._unit_bias = rng.standard_normal(6).tolist()   # drawn first: the bias depends on the seed only
        self._noise = _Normals(rng, 6)
        self.configure(config, noise_free)

    def configure(self, config: ImuConfig, noise_free: bool = False) -> None:
        """Apply a new configuration; the noise stream and the drawn unit biases carry on."""
        self.config = config
        self.noise_free = noise_free
        gb = 0.0 if noise_free else config.gyro_bias_std
        ab = 0.0 if noise_free else config.accel_bias_std
        u = self._unit_bias
        self.gyro_bias = (gb * u[0], gb * u[1], gb * u[2])
        self.accel_bias = (ab * u[3], ab * u[4], ab * u[5])

    def sample(self, vehicle: VehicleTruth, time: float) -> ImuSample | None:
        """Sample now (None when disabled)."""
        if not self.enabled:
            return None
        p, q, r = vehicle.body_rates
        fx, fy, fz = vehicle.specific_force
        gb, ab = self.gyro_bias, self.accel_bias
        if self.noise_free:
            return ImuSample(time, (p, q, r), (fx, fy, fz))
        e = self._noise.next()
        sg, sa = self.config.gyro_noise_std, self.config.accel_noise_std
        return ImuSample(time,
                         (p + gb[0] + sg * e[0], q + gb[1] + sg * e[1], r + gb[2] + sg * e[2]),
                         (fx + ab[0] + sa * e[3], fy + ab[1] + sa * e[4], fz + ab[2] + sa * e[5]))


class Barometer:
    """Static pressure of the ISA at home.alt_m + z, plus offset and white noise; temperature; altitude."""

    def __init__(self, config: BaroConfig, home: Home, rng: np.random.Generator,
                 noise_free: bool = False) -> None:
        self.enabled = True
        self._home_alt = home.alt_m
        self._noise = _Normals(rng, 2)
        self.configure(config, noise_free)

    def configure(self, config: BaroConfig, noise_free: bool = False) -> None:
        """Apply a new configuration; the noise stream carries on."""
        self.config = config
        self.noise_free = noise_free

    def sample(self, vehicle: VehicleTruth, time: float) -> BaroSample | None:
        """Sample now (None when disabled)."""
        if not self.enabled:
            return None
        alt = self._home_alt + vehicle.position[2]
        pressure = isa_pressure(alt)
        temperature = isa_temperature(alt)
        if not self.noise_free:
            c = self.config
            e = self._noise.next()
            pressure += c.pressure_bias + c.pressure_noise_std * e[0]
            temperature += c.temperature_noise_std * e[1]
        return BaroSample(time, pressure, temperature, isa_altitude(pressure))


class Gps:
    """GNSS receiver: Gauss-Markov position error in ENU, white velocity noise, exact WGS-84 mapping."""

    def __init__(self, config: GpsConfig, home: Home, rng: np.random.Generator,
                 noise_free: bool = False) -> None:
        self.enabled = True
        self._ltp = LocalTangentPlane(home)
        self._unit_error = rng.standard_normal(3).tolist()   # stationary start of the error process
        self._noise = _Normals(rng, 6)
        self._last_time: float | None = None
        self.configure(config, noise_free)

    def configure(self, config: GpsConfig, noise_free: bool = False) -> None:
        """Apply a new configuration; the error process keeps its state (in units of its std)."""
        self.config = config
        self.noise_free = noise_free

    @property
    def position_error(self) -> tuple[float, float, float]:
        """The current position error (east, north, up) [m] (zero when noise-free)."""
        if self.noise_free:
            return (0.0, 0.0, 0.0)
        c, u = self.config, self._unit_error
        return (c.horizontal_std * u[0], c.horizontal_std * u[1], c.vertical_std * u[2])

    def _no_fix(self, time: float) -> GpsSample:
        nan, inf = math.nan, math.inf
        return GpsSample(time, GpsFix.NO_FIX, nan, nan, nan, (nan, nan, nan), nan, nan, 0, inf, inf)

    def sample(self, vehicle: VehicleTruth, time: float) -> GpsSample | None:
        """Sample now (None when disabled; NO_FIX before ``lock_time``)."""
        if not self.enabled:
            return None
        c = self.config
        if time < c.lock_time:
            return self._no_fix(time)
        x, y, z = vehicle.position
        ve, vn, vu = vehicle.velocity
        if not self.noise_free:
            e = self._noise.next()
            if self._last_time is not None and time > self._last_time:
                # Exact discretisation of the first-order process over the time since the last fix.
                a = math.exp(-(time - self._last_time) / c.correlation_time)
                b = math.sqrt(1.0 - a * a)
                u = self._unit_error
                u[0] = a * u[0] + b * e[0]
                u[1] = a * u[1] + b * e[1]
                u[2] = a * u[2] + b * e[2]
            self._last_time = time
            dx, dy, dz = self.position_error
            x, y, z = x + dx, y + dy, z + dz
            ve += c.velocity_std * e[3]
            vn += c.velocity_std * e[4]
            vu += c.vertical_velocity_std * e[5]
        lat, lon, alt = self._ltp.geodetic_from_enu(x, y, z)
        course = math.atan2(ve, vn) % _TWO_PI
        return GpsSample(time, GpsFix.FIX_3D, lat, lon, alt, (ve, vn, vu), math.hypot(ve, vn), course,
                         c.satellites, max(c.horizontal_std, 0.01), max(c.vertical_std, 0.01))


class Magnetometer:
    """Body-frame view of a fixed Earth field, plus hard-iron offset and white noise; the implied heading."""

    def __init__(self, config: MagConfig, rng: np.random.Generator, noise_free: bool = False) -> None:
        self.enabled = True
        self._noise = _Normals(rng, 3)
        self.configure(config, noise_free)

    def configure(self, config: MagConfig, noise_free: bool = False) -> None:
        """Apply a new configuration; the noise stream carries on."""
        self.config = config
        self.noise_free = noise_free
        b = config.earth_field_gauss
        self._field_angle = math.atan2(b[1], b[0])   # ENU angle of the horizontal field: 90 deg - declination

    def sample(self, vehicle: VehicleTruth, time: float) -> MagSample | None:
        """Sample now (None when disabled)."""
        if not self.enabled:
            return None
        q = vehicle.quaternion
        R = rotation_matrix(q)
        be, bn, bu = self.config.earth_field_gauss
        # Body field = R^T b_world (columns of R).
        mx = R[0][0] * be + R[1][0] * bn + R[2][0] * bu
        my = R[0][1] * be + R[1][1] * bn + R[2][1] * bu
        mz = R[0][2] * be + R[1][2] * bn + R[2][2] * bu
        if not self.noise_free:
            c = self.config
            e = self._noise.next()
            s, h = c.noise_std, c.bias_gauss
            mx += h[0] + s * e[0]
            my += h[1] + s * e[1]
            mz += h[2] + s * e[2]
        # The measured field back in the world with the true attitude: its horizontal angle differs from the
        # configured field's by exactly the heading error the measurement implies.
        wx = R[0][0] * mx + R[0][1] * my + R[0][2] * mz
        wy = R[1][0] * mx + R[1][1] * my + R[1][2] * mz
        yaw = euler_from_quat(q)[2] + self._field_angle - math.atan2(wy, wx)
        return MagSample(time, (mx, my, mz), (0.5 * math.pi - yaw) % _TWO_PI)


# --- the suite --------------------------------------------------------------------------------------------
def rate_divisor(name: str, rate: float, base_rate: float) -> int:
    """The integer N with rate = base_rate / N; a rate that does not divide the base rate is a ValueError."""
    if not (math.isfinite(base_rate) and base_rate > 0.0):
        raise ValueError(f"base_rate must be a finite number > 0 Hz, got {base_rate}")
    ratio = base_rate / rate
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * ratio:
        raise ValueError(f"{name} = {rate:g} Hz does not divide the base rate {base_rate:g} Hz "
                         f"(base / rate = {ratio:g}); choose base_rate / N for a whole N >= 1")
    return n


class SensorSuite:
    """IMU, barometer, GPS and magnetometer, sampled together on the one tick clock.

    Args:
        config: the sensors' configuration.
        home: the home point (origin of the ENU world, AMSL altitude).
        rng: the generator the sensors' own streams are spawned from (``Generator.spawn``; this advances
            ``rng``'s spawn counter, so give each suite a fresh generator for a repeatable run).

    The sensor objects are attributes (``imu``, ``baro``, ``gps``, ``mag``) with a settable ``enabled``.
    """

    def __init__(self, config: SensorConfig, home: Home, rng: np.random.Generator) -> None:
        imu_rng, baro_rng, gps_rng, mag_rng = rng.spawn(4)   # new sensors go after these, in order
        nf = config.noise_free
        self.home = home
        self.imu = Imu(config.imu, imu_rng, nf)
        self.baro = Barometer(config.baro, home, baro_rng, nf)
        self.gps = Gps(config.gps, home, gps_rng, nf)
        self.mag = Magnetometer(config.mag, mag_rng, nf)
        self.config = config
        self._base_rate: float | None = None
        self._div = (1, 1, 1, 1)

    def reconfigure(self, config: SensorConfig) -> None:
        """Apply a new configuration between ticks (e.g. a SIM_* parameter change); streams carry on."""
        nf = config.noise_free
        self.imu.configure(config.imu, nf)
        self.baro.configure(config.baro, nf)
        self.gps.configure(config.gps, nf)
        self.mag.configure(config.mag, nf)
        self.config = config
        self._base_rate = None

    def divisors(self, base_rate: float) -> tuple[int, int, int, int]:
        """Ticks between samples of (imu, baro, gps, mag) at ``base_rate``; ValueError if a rate won't fit."""
        c = self.config
        return (rate_divisor("imu.rate", c.imu.rate, base_rate),
                rate_divisor("baro.rate", c.baro.rate, base_rate),
                rate_divisor("gps.rate", c.gps.rate, base_rate),
                rate_divisor("mag.rate", c.mag.rate, base_rate))

    def sample(self, vehicle: VehicleTruth, tick: int, base_rate: float) -> SensorReadings:
        """The samples due at ``tick`` of a clock running at ``base_rate`` [Hz] (time = tick / base_rate).

        A sensor is due when ``tick`` is a multiple of base_rate / its rate, so a caller that samples every
        k-th tick only (a 400 Hz loop over a 1200 Hz clock) needs divisors that are multiples of k.
        """
        if base_rate != self._base_rate:
            self._div = self.divisors(base_rate)
            self._base_rate = base_rate
        if tick < 0:
            raise ValueError(f"tick must be >= 0, got {tick}")
        t = tick / base_rate
        di, db, dg, dm = self._div
        return SensorReadings(
            tick, t,
            self.imu.sample(vehicle, t) if tick % di == 0 else None,
            self.baro.sample(vehicle, t) if tick % db == 0 else None,
            self.gps.sample(vehicle, t) if tick % dg == 0 else None,
            self.mag.sample(vehicle, t) if tick % dm == 0 else None,
        )
