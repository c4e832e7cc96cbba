"""``Estimator``: the controller's navigation estimate from the IMU, barometer, GPS and magnetometer.

Three filters, each doing one job (why these and not one EKF: the budget of about 10 us per 400 Hz tick
in plain Python; a 15-state EKF's covariance alone costs a hundred times that):

* attitude and gyro bias: Mahony's complementary filter on a quaternion (``vfc.estimator.attitude``), its
  tilt correction compensated with the GPS-derived acceleration and de-weighted when |f| departs from g;
* altitude and vertical speed: a 3-state Kalman filter (height, vertical speed, accelerometer bias) driven
  by the world-frame vertical acceleration and corrected by the barometer (``vfc.estimator.kalman``);
* horizontal position and velocity: the same filter per axis (east, north), corrected by GPS position and
  velocity. The prediction runs at the IMU rate with scalar math; the covariance is advanced only when a
  GPS (10 Hz) or barometer (50 Hz) sample arrives, over the whole interval, exactly. GPS latency ignored.

Cost per 400 Hz tick, and why the prediction is not down-sampled: ArduPilot's EKF3 runs its state and
covariance prediction at about 80 Hz on IMU delta angles and velocities accumulated over several loop
frames (AP_NavEKF3_core.h: EKF_TARGET_DT = 0.012 s; AP_NavEKF3_core.cpp setup_core: dtEkfAvg =
MAX(1 / loop rate, EKF_TARGET_DT), "Non-IMU data coming in faster is downsampled") and gives the controller
an estimate at the IMU rate from an output predictor that integrates each frame's delta angle and velocity
(calcOutputStates); PX4's EKF2 does the same (EKF/imu_down_sampler; EKF2_PREDICT_US, 10000 us by default
in src/modules/ekf2/module.yaml). What that saves there is the 24-state covariance prediction. Here the
covariances are already off the per-tick path (the axes' ``propagate`` runs only when a measurement
arrives, exactly over the interval), and what runs per tick (one Mahony quaternion step and three scalar
state predictions) is what an output predictor would itself have to run: down-sampling would save nothing
and change the flight. The per-tick cost was the Python around the filters; ``vfc.estimator.fastpath``
runs most ticks whole in one C call.

Origins: positions are ENU metres from ``home`` (the boot home, the local origin). Horizontal position is
the GPS fix mapped into home's tangent plane (``sim.geodesy``), so the estimate inherits the receiver's
slowly wandering error. Height is barometric, zeroed at the reset (the vehicle is then ``height`` above
home, 0 on the ground), as autopilots calibrate the barometer at boot.

Health: ``attitude_ok`` once the heading is set from the magnetometer, att_ok_time (0.5 s) has passed,
the IMU is fresh and the tilt agrees with the accelerometer; ``altitude_ok`` while the barometer is fresh
(at most ``baro_timeout`` old); ``position_ok`` while a 3D fix is fresh (``gps_timeout``). Without a fix
the horizontal filter dead-reckons on the accelerometer for ``coast_time``, then holds its position with
zero velocity; the first fix after a gap re-initialises it at the fix.

Barometer loss: while the barometer is fresh, the offset of the GPS height from the filter's height is
learned (a ``GPS_HEIGHT_TAU`` low-pass; the receiver's error wanders over minutes). Once the barometer is
stale, the GPS height less that offset, and the GPS climb rate, correct the vertical filter instead, so the
height stays continuous and bounded (dead reckoning alone runs away quadratically: 25 m in a minute) as
long as a fix lasts, as ArduPilot's EKF falls back to GPS height. ``altitude_ok`` still says the barometer
is stale (the failsafe acts on it). A barometer that comes back is re-referenced to the height it finds.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from sim.geodesy import WGS84_A, WGS84_E2, Home, LocalTangentPlane
from sim.rotation import euler_from_quat, wrap_pi
from sim.sensors import BaroSample, GpsFix, GpsSample, SensorReadings
from vfc.estimator.attitude import AttitudeFilter
from vfc.estimator.config import DEFAULT_CONFIG, EstimatorConfig
from vfc.estimator.fastpath import compiled as _fast
from vfc.estimator.health import SensorWatch
from vfc.estimator.kalman import POSITION, VELOCITY, AxisKalman
from vfc.types import NavEstimate

_NEVER = math.inf
_ZUPT_STD = 0.02   # m/s, the velocity of a vehicle at rest during the alignment (vibration, a shove)
GPS_HEIGHT_TAU = 10.0   # s, time constant of the learned GPS-height offset (the GPS error's is 300 s)
if _fast is not None:   # the constants of the GPS tick, for the C update
    _fast.constants(GPS_HEIGHT_TAU, WGS84_A, WGS84_E2, GpsFix.FIX_3D)


@dataclass(frozen=True, slots=True)
class EstimateError:
    """Estimate minus truth.

    Attributes:
        pos: position error, ENU [m].
        vel: velocity error, ENU [m/s].
        euler: (roll, pitch, yaw) error, each wrapped to [-pi, pi) [rad].
    """

    pos: tuple[float, float, float]
    vel: tuple[float, float, float]
    euler: tuple[float, float, float]

    @property
    def horizontal(self) -> float:
        """Horizontal position error [m]."""
        return math.hypot(self.pos[0], self.pos[1])

    @property
    def horizontal_speed(self) -> float:
        """Horizontal velocity error [m/s]."""
        return math.hypot(self.vel[0], self.vel[1])

    @property
    def tilt(self) -> float:
        """Largest of the roll and pitch errors [rad]."""
        return max(abs(self.euler[0]), abs(self.euler[1]))


def estimate_error(est: NavEstimate, truth_pos: Sequence[float], truth_vel: Sequence[float],
                   truth_euler: Sequence[float]) -> EstimateError:
    """The error of ``est`` against the truth (ENU position [m], velocity [m/s], ZYX Euler angles [rad])."""
    for name, value in (("truth_pos", truth_pos), ("truth_vel", truth_vel), ("truth_euler", truth_euler)):
        if len(value) != 3:
            raise ValueError(f"{name} must have 3 values, got {len(value)}: {tuple(value)!r}")
    return EstimateError(
        _triple(e - t for e, t in zip(est.pos, truth_pos)),
        _triple(e - t for e, t in zip(est.vel, truth_vel)),
        _triple(wrap_pi(e - t) for e, t in zip(est.euler, truth_euler)),
    )


def _triple(values: Iterable[float]) -> tuple[float, float, float]:
    x, y, z = values
    return x, y, z


class Estimator:
    """Attitude, altitude and horizontal filters with health flags (see the module docstring).

    Args:
        home: the boot home, origin of the ENU estimate.
        config: gains, noise figures and timeouts.

    Call ``update`` at the IMU rate with the samples due that tick; the first call that carries an IMU
    sample initialises the filters (``reset``) unless ``reset`` was called before. The estimator's clock is
    the sum of the ``dt`` given since the reset.
    """

    __slots__ = ("_acc_in", "_baro_ref", "_baro_zero", "_comp_until", "_err_limit2", "_gain_switch", "_gps_height_ref",
                 "_gps_vel", "_heading_set", "_horizontal_live", "_ltp", "attitude", "config", "east", "estimate",
                 "home", "initialised", "north", "time", "up", "use_fastpath", "watch")

    def __init__(self, home: Home, config: EstimatorConfig = DEFAULT_CONFIG) -> None:
        if not isinstance(config, EstimatorConfig):
            raise TypeError(f"config must be an EstimatorConfig, got {type(config).__name__}")
        self.home = home
        self.config = config
        self._ltp = LocalTangentPlane(home)
        c = config
        self.attitude = AttitudeFilter(c.gravity, c.accel_gate, 0.5 * math.pi - c.mag_declination, c.mag_weight)
        self.east = AxisKalman(c.horiz_accel_psd, c.horiz_bias_psd)
        self.north = AxisKalman(c.horiz_accel_psd, c.horiz_bias_psd)
        self.up = AxisKalman(c.vert_accel_psd, c.vert_bias_psd)
        self.watch = SensorWatch()
        self.use_fastpath = True   # False: the per-tick filters run in Python only (the reference)
        self.time = 0.0
        self.initialised = False
        self.estimate = NavEstimate(attitude_ok=False, altitude_ok=False, position_ok=False)
        self._heading_set = False
        self._gain_switch = _NEVER      # end of the alignment at rest: fast gains, barometer zeroing
        self._err_limit2 = c.attitude_error_limit ** 2
        self._baro_ref: float | None = None
        self._gps_height_ref: tuple[float, float] | None = None   # (time, GPS height - filter height)
        self._baro_zero = (0.0, 0, 0.0)   # (sum of altitudes, count, height) while zeroing at rest
        self._horizontal_live = False   # False: position held, velocity zero (no fix yet, or coasted out)
        self._acc_in = (0.0, 0.0, 0.0)  # the last world-frame kinematic acceleration R f - g e_z
        self._gps_vel: tuple[float, float, float] | None = None   # (time, east, north) of the last fix
        self._comp_until = _NEVER       # the GPS-derived acceleration expires then (1.5 fix intervals)

    # --- initialisation -------------------------------------------------------------------------------------
    def reset(self, readings: SensorReadings, height: float = 0.0) -> None:
        """Initialise from one tick's samples, the vehicle at rest: roll and pitch from the accelerometer,
        heading from the magnetometer (else at its first sample), position and velocity from a 3D fix
        (else held at home until the first fix); gyro bias 0; the clock restarts at 0.

        The alignment that follows assumes the vehicle stays at rest for ``att_init_time``: the attitude
        filter runs with its fast gains and without GPS acceleration compensation, the barometer is
        zeroed on the mean of its samples with the vehicle ``height`` [m] above home, and each barometer
        sample comes with a zero vertical velocity (a zero-velocity update, which finds the vertical
        accelerometer bias within the alignment).
        """
        imu = readings.imu
        if imu is None:
            raise ValueError("Estimator.reset needs an IMU sample: readings.imu is None")
        if not math.isfinite(height):
            raise ValueError(f"height must be finite, got {height}")
        c = self.config
        att = self.attitude
        att.reset((1.0, 0.0, 0.0, 0.0))
        mag = readings.mag
        self._heading_set = att.level(imu.accel, mag.field_gauss if mag is not None else None)
        if c.att_init_time > 0.0:
            att.set_gains(c.att_kp_init, c.att_ki_init)
            self._gain_switch = c.att_init_time
        else:
            att.set_gains(c.att_kp, c.att_ki)
            self._gain_switch = _NEVER
        self.time = 0.0
        self.watch.clear()
        self.up.reset(height, 0.0, 0.0, c.baro_std, c.init_vel_std, c.init_bias_std, 0.0)
        baro = readings.baro
        self._baro_ref = None
        self._gps_height_ref = None
        self._baro_zero = (0.0, 0, height)
        if baro is not None:
            self._baro_update(baro, 0.0)
        self._horizontal_live = False
        self._gps_vel = None
        self._comp_until = _NEVER
        for axis in (self.east, self.north):
            axis.reset(0.0, 0.0, 0.0, c.init_pos_std, c.init_vel_std, c.init_bias_std, 0.0)
        gps = readings.gps
        if gps is not None and gps.fix_type >= GpsFix.FIX_3D:
            self._gps_update(gps, 0.0)
        self.watch.note(readings, 0.0)
        # The reset's own sample with dt = 0: rates and the first estimate's ``acc``; the attitude stays.
        fw = att.update(imu.gyro, imu.accel, 0.0)
        self._acc_in = (fw[0], fw[1], fw[2] - c.gravity)
        self.initialised = True
        self.estimate = self._publish(0.0)

    # --- the per-tick path ----------------------------------------------------------------------------------
    def update(self, readings: SensorReadings, dt: float) -> NavEstimate:
        """Fuse one tick's samples (None where a sensor has nothing new) after ``dt`` [s]; the new estimate.

        Before the first IMU sample there is nothing to estimate: the default estimate, all flags false.
        """
        if _fast is not None and self.use_fastpath:
            # Most ticks whole in one C call (vfc.estimator.fastpath); None: this tick is the code below's.
            est = _fast.update(self, readings, dt, NavEstimate)
            if est is not None:
                return est
        if not self.initialised:
            if readings.imu is not None:
                self.reset(readings)
            return self.estimate
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        t = self.time + dt
        self.time = t
        c = self.config
        att = self.attitude
        watch = self.watch
        imu = readings.imu
        if imu is not None and _fast is not None and self.use_fastpath:
            # The same as the branch below, in one C call (vfc.estimator.fastpath).
            live = self._horizontal_live
            self._acc_in = _fast.imu_step(att, imu.gyro, imu.accel, dt, c.gravity, self.up,
                                          self.east if live else None, self.north if live else None)
            watch.imu = t
        else:
            if imu is not None:
                fwx, fwy, fwz = att.update(imu.gyro, imu.accel, dt)
                acc = self._acc_in = (fwx, fwy, fwz - c.gravity)
                watch.imu = t
            elif t - watch.imu <= c.imu_timeout:
                acc = self._acc_in     # a missed sample: hold the last one
            else:
                acc = self._acc_in = (self.east.b, self.north.b, self.up.b)   # no IMU: no acceleration
            self.up.predict(acc[2], dt)
            if self._horizontal_live:
                self.east.predict(acc[0], dt)
                self.north.predict(acc[1], dt)
        if t >= self._gain_switch:
            self.finish_alignment()
        if t > self._comp_until:
            att.comp_x = att.comp_y = 0.0
            self._comp_until = _NEVER
        if readings.baro is not None:
            self._baro_update(readings.baro, t)
        gps = readings.gps
        if gps is not None and gps.fix_type >= GpsFix.FIX_3D:
            self._gps_update(gps, t)
        elif t - watch.fix > c.gps_timeout:
            self._gps_lost(t)
        mag = readings.mag
        if mag is not None:
            watch.mag = t
            if self._heading_set:
                att.mag_update(mag.field_gauss)
            else:
                self._heading_set = att.align_heading(mag.field_gauss)
        elif att.yaw_err and t - watch.mag > c.mag_timeout:
            att.yaw_err = 0.0
        est = self.estimate = self._publish(t)
        return est

    def _publish(self, t: float) -> NavEstimate:
        c = self.config
        e, n, u, att, watch = self.east, self.north, self.up, self.attitude, self.watch
        acc = self._acc_in
        if _fast is not None and self.use_fastpath:
            pos, vel, acc_est, euler, err2 = _fast.estimate_vectors(e, n, u, att, acc)
        else:
            pos, vel, acc_est = (e.p, n.p, u.p), (e.v, n.v, u.v), (acc[0] - e.b, acc[1] - n.b, acc[2] - u.b)
            euler = euler_from_quat((att.qw, att.qx, att.qy, att.qz))
            err2 = att.err_x * att.err_x + att.err_y * att.err_y
        return NavEstimate(
            pos, vel, acc_est, euler, att.rates,
            self._heading_set and t >= c.att_ok_time and t - watch.imu <= c.imu_timeout and err2 < self._err_limit2,
            self._baro_ref is not None and t - watch.baro <= c.baro_timeout,
            t - watch.fix <= c.gps_timeout,
        )

    def finish_alignment(self) -> None:
        """End the at-rest alignment now (its fast gains, barometer zeroing and zero-velocity updates).

        Called at the end of ``att_init_time``, or earlier when the vehicle is armed: from then on it may
        move, and the at-rest assumptions would corrupt the estimate."""
        if self._gain_switch != _NEVER:
            self.attitude.set_gains(self.config.att_kp, self.config.att_ki)
            self._gain_switch = _NEVER

    # --- measurements ---------------------------------------------------------------------------------------
    def _baro_update(self, baro: BaroSample, t: float) -> None:
        """Barometric height into the vertical filter (zeroed during the alignment, else at the first sample,
        and again at the first sample after an outage: the height the filter kept meanwhile is kept)."""
        stale = t - self.watch.baro > self.config.baro_timeout
        self.watch.baro = t
        up = self.up
        aligning = self._gain_switch != _NEVER
        if aligning:                            # at rest: zero on the mean of the samples so far
            total, count, height = self._baro_zero
            self._baro_zero = (total + baro.altitude, count + 1, height)
            self._baro_ref = (total + baro.altitude) / (count + 1) - height
        elif self._baro_ref is None or stale:   # first sample after the alignment or an outage: keep height
            self._baro_ref = baro.altitude - up.p
            return
        z, var = baro.altitude - self._baro_ref, self.config.baro_std ** 2
        if _fast is not None and self.use_fastpath:   # the same three calls in one (vfc.estimator.fastpath)
            _fast.fuse(up, t, z, var, 0.0 if aligning else None, _ZUPT_STD * _ZUPT_STD)
            return
        up.propagate(t)
        up.update(POSITION, z, var)
        if aligning:                            # and at rest means zero velocity (a ZUPT)
            up.update(VELOCITY, 0.0, _ZUPT_STD * _ZUPT_STD)

    def _gps_update(self, gps: GpsSample, t: float) -> None:
        """A 3D fix into the horizontal filters; after a gap longer than gps_timeout, re-initialise at it."""
        c = self.config
        e, n, u = self._ltp.enu_from_geodetic(gps.lat_deg, gps.lon_deg, gps.alt_m)
        ve, vn = gps.velocity[0], gps.velocity[1]
        pos_var = gps.eph * gps.eph
        vel_var = c.gps_vel_std * c.gps_vel_std
        gap = t - self.watch.fix
        self.watch.fix = t
        if gap > c.gps_timeout:
            for axis, p, v in ((self.east, e, ve), (self.north, n, vn)):
                axis.reset(p, v, axis.b, gps.eph, c.gps_vel_std, axis.std[2], t)
        elif _fast is not None and self.use_fastpath:   # the same calls in one each (vfc.estimator.fastpath)
            _fast.fuse(self.east, t, e, pos_var, ve, vel_var)
            _fast.fuse(self.north, t, n, pos_var, vn, vel_var)
        else:
            for axis, p, v in ((self.east, e, ve), (self.north, n, vn)):
                axis.propagate(t)
                axis.update(POSITION, p, pos_var)
                axis.update(VELOCITY, v, vel_var)
        self._horizontal_live = True
        self._gps_height(u, gps, t)
        prev = self._gps_vel
        if c.accel_comp and prev is not None and t > prev[0] and self._gain_switch == _NEVER:
            # Acceleration over the last fix interval (PX4 ATT_ACC_COMP), for the tilt correction.
            interval = t - prev[0]
            self.attitude.comp_x = (ve - prev[1]) / interval
            self.attitude.comp_y = (vn - prev[2]) / interval
            self._comp_until = t + 1.5 * interval
        self._gps_vel = (t, ve, vn)

    def _gps_height(self, u: float, gps: GpsSample, t: float) -> None:
        """GPS height ``u`` [m, ENU up]: learn its offset while the barometer is fresh; without the barometer,
        correct the vertical filter with it (less the offset) and the GPS climb rate (module docstring)."""
        up, c = self.up, self.config
        ref = self._gps_height_ref
        if t - self.watch.baro <= c.baro_timeout or ref is None:
            offset = u - up.p
            if ref is not None:
                offset = ref[1] + (offset - ref[1]) * min(1.0, (t - ref[0]) / GPS_HEIGHT_TAU)
            self._gps_height_ref = (t, offset)
            return
        if _fast is not None and self.use_fastpath:   # the same three calls in one (vfc.estimator.fastpath)
            _fast.fuse(up, t, u - ref[1], gps.epv * gps.epv, gps.velocity[2], c.gps_vel_std * c.gps_vel_std)
            return
        up.propagate(t)
        up.update(POSITION, u - ref[1], gps.epv * gps.epv)
        up.update(VELOCITY, gps.velocity[2], c.gps_vel_std * c.gps_vel_std)

    def _gps_lost(self, t: float) -> None:
        """No fix for longer than gps_timeout: forget the last velocity; after coast_time hold the position."""
        self._gps_vel = None
        if self._horizontal_live and t - self.watch.fix > self.config.coast_time:
            self._horizontal_live = False
            self.east.v = self.north.v = 0.0

    # --- views ----------------------------------------------------------------------------------------------
    def estimate_error(self, truth_pos: Sequence[float], truth_vel: Sequence[float],
                       truth_euler: Sequence[float]) -> EstimateError:
        """The current estimate's error against the truth (ENU [m], [m/s], ZYX Euler [rad])."""
        return estimate_error(self.estimate, truth_pos, truth_vel, truth_euler)

    @property
    def gyro_bias(self) -> tuple[float, float, float]:
        """Estimated gyro bias (FLU) [rad/s]."""
        return self.attitude.gyro_bias

    @property
    def accel_bias(self) -> tuple[float, float, float]:
        """Estimated accelerometer bias in the world frame (ENU) [m/s^2]."""
        return (self.east.b, self.north.b, self.up.b)

    @property
    def quaternion(self) -> tuple[float, float, float, float]:
        """Attitude quaternion (w, x, y, z), body FLU -> world ENU."""
        return self.attitude.quaternion

    @property
    def heading_set(self) -> bool:
        """Whether the heading has been taken from the magnetometer."""
        return self._heading_set

    @property
    def mag_ok(self) -> bool:
        """Whether the magnetometer is correcting the heading (a sample within mag_timeout)."""
        return self.time - self.watch.mag <= self.config.mag_timeout
