"""``Fleet``: many quadcopters of one airframe stepped together with vectorised numpy RK4.

    >>> import numpy as np
    >>> from sim import Environment, airframes
    >>> from sim.fleet import Fleet
    >>> af = airframes.get("luukkonen2011")
    >>> w = af.hover_rotor_speed()
    >>> fleet = Fleet(af, 100, positions=(0, 0, 10), rotor_speeds=(w, w, w, w), ground=False,
    ...               environment=Environment(gravity=af.reference_gravity))
    >>> fleet.step(np.full((100, 4), w), 1.0)       # hover for one second
    >>> fleet.positions.shape, bool(np.allclose(fleet.positions[:, 2], 10.0, atol=1e-9))
    ((100, 3), True)

The equations, the motor clamp and lag, the lift-off check and the ground contact are those of
``sim.dynamics`` (Luukkonen eq. (6)-(8), (10)-(11), (21); see that module), evaluated in the same order on
arrays of vehicles, so vehicle ``i`` of a fleet follows the trajectory a ``Quadcopter`` with the Python
backend flies from the same start under the same commands (``tests/unit/test_fleet.py``: 1e-12).

When it pays off: one numpy RK4 step costs a fixed ~0.2 ms of call overhead whatever the number of
vehicles, plus about 0.4 us per vehicle (measured on the 2-core project machine, BENCHMARKS.md). A loop of
per-vehicle kernels costs about 20 us per vehicle-step with the Python kernel and about 0.3 us with the C
kernel. So a fleet beats a loop of Python-backend quadcopters from about ten vehicles (0.6 us per
vehicle-step at a thousand, 30x faster), but a Python loop over C kernels stays about twice as fast at every
size measured. Use it for many vehicles where the C kernel is not built, or where the states are wanted as
arrays anyway (Monte Carlo runs, swarms, parameter sweeps). ``benchmarks/bench_physics.py`` measures it.

Per vehicle: the whole state, rotor efficiencies and wind. Shared: the airframe, gravity, ground and crash
thresholds. Gusts are not generated here: drive them through ``set_wind`` (one call per step).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim import dynamics as dyn
from sim.airframes import Airframe
from sim.environment import Environment, wind_vector_enu
from sim.quadcopter import DEFAULT_PHYSICS_RATE
from sim.rotation import quat_from_euler

Array = NDArray[np.float64]


def substep_count(dt: float, physics_rate: float) -> int:
    """RK4 substeps for a step of ``dt`` s at ``physics_rate`` Hz, as ``Quadcopter.step`` counts them."""
    n = round(dt * physics_rate)
    if n < 1 or abs(n - dt * physics_rate) > 1e-6:
        n = max(1, math.ceil(dt * physics_rate - 1e-9))
    return n


def _per_vehicle(name: str, value: ArrayLike, n: int, width: int) -> Array:
    """``value`` as an (n, width) float array: one row for all vehicles or one row per vehicle."""
    a = np.asarray(value, dtype=np.float64)
    if a.shape == (width,):
        return np.tile(a, (n, 1))
    if a.shape == (n, width):
        return a.copy()
    raise ValueError(f"{name} must have shape ({width},) or ({n}, {width}), got {a.shape}")


class Fleet:
    """``n`` quadcopters of one airframe with an (n, 17) state (layout of ``sim.dynamics``), stepped at once.

    Args:
        airframe: the airframe every vehicle flies (see ``sim.airframes``).
        n: number of vehicles.
        positions: initial positions, ENU [m]: shape (3,) for all or (n, 3).
        euler: initial (roll, pitch, yaw), ZYX [rad]: (3,) or (n, 3).
        velocities: initial velocities, ENU [m/s]: (3,) or (n, 3).
        body_rates: initial body rates (p, q, r), FLU [rad/s]: (3,) or (n, 3).
        rotor_speeds: initial rotor speeds [rad/s]: (4,) or (n, 4) (default: stopped).
        ground: whether the ground plane exists (False: free flight).
        environment: gravity, ground height, steady wind, crash thresholds (no gusts: see ``set_wind``).
        physics_rate: RK4 steps per simulated second [Hz].
    """

    def __init__(
        self,
        airframe: Airframe,
        n: int,
        positions: ArrayLike = (0.0, 0.0, 0.0),
        euler: ArrayLike = (0.0, 0.0, 0.0),
        velocities: ArrayLike = (0.0, 0.0, 0.0),
        body_rates: ArrayLike = (0.0, 0.0, 0.0),
        rotor_speeds: ArrayLike | None = None,
        ground: bool = True,
        environment: Environment | None = None,
        physics_rate: float = DEFAULT_PHYSICS_RATE,
    ) -> None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n (number of vehicles) must be an integer >= 1, got {n!r}")
        if not physics_rate > 0:
            raise ValueError(f"physics_rate must be > 0, got {physics_rate}")
        env = environment or Environment()
        if env.wind.gust > 0.0:
            raise ValueError(f"Fleet does not generate gusts (environment.wind.gust = {env.wind.gust}); "
                             "pass the steady wind and drive gusts with Fleet.set_wind each step")
        self.airframe = airframe
        self.environment = env
        self.physics_rate = float(physics_rate)
        self._n = int(n)
        P = dyn.pack_params(
            airframe, gravity=env.gravity, ground=ground, ground_z=env.ground_altitude,
            crash_speed=env.crash_speed, crash_tilt=math.radians(env.crash_tilt_deg),
            wind=wind_vector_enu(env.wind.speed, env.wind.direction_deg))
        self._P = P
        self._ground = ground
        # Per-rotor constants as (4, 1) columns; efficiency-scaled ones are (4, n).
        self._rx = np.array(P[dyn.P_ROTOR_X:dyn.P_ROTOR_X + 4])[:, None]
        self._ry = np.array(P[dyn.P_ROTOR_Y:dyn.P_ROTOR_Y + 4])[:, None]
        self._spin = np.array(P[dyn.P_SPIN:dyn.P_SPIN + 4])[:, None]
        self._efficiency = np.ones((4, self._n))
        self._update_rotor_constants()
        self._wind = np.tile(np.array(P[dyn.P_WIND:dyn.P_WIND + 3])[:, None], (1, self._n))

        # The state is stored transposed, (17, n), so each state variable is one contiguous row.
        s = np.empty((dyn.STATE_SIZE, self._n))
        s[0:3] = _per_vehicle("positions", positions, self._n, 3).T
        s[3:6] = _per_vehicle("velocities", velocities, self._n, 3).T
        s[6:10] = np.array([quat_from_euler(*row) for row in _per_vehicle("euler", euler, self._n, 3)]).T
        s[10:13] = _per_vehicle("body_rates", body_rates, self._n, 3).T
        s[13:17] = _per_vehicle("rotor_speeds", (0.0,) * 4 if rotor_speeds is None else rotor_speeds,
                                self._n, 4).T
        self._on_ground = np.zeros(self._n, dtype=bool)
        self._crashed = np.zeros(self._n, dtype=bool)
        self._touchdown_speed = np.zeros(self._n)
        self._touchdowns = np.zeros(self._n, dtype=np.int64)
        if ground:   # as Quadcopter: a vehicle starting at or below the ground rests on it
            start_held = s[2] <= env.ground_altitude
            self._on_ground[start_held] = True
            s[2, start_held] = env.ground_altitude
        self._s = s
        self._time = 0.0
        self._specific_force = self._compute_specific_force(s)
        self._specific_force[:, self._on_ground] = np.array([[0.0], [0.0], [env.gravity]])

    # --- stepping -------------------------------------------------------------------------------------
    def step(self, rotor_speeds: ArrayLike, dt: float) -> None:
        """Hold commanded rotor speeds [rad/s], shape (n, 4) (or (4,) for all), for ``dt`` s, substepped."""
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a finite number > 0, got {dt}")
        cmd = np.asarray(rotor_speeds, dtype=np.float64)
        if cmd.shape == (4,):
            cmd = np.tile(cmd[:, None], (1, self._n))
        elif cmd.shape == (self._n, 4):
            cmd = cmd.T
        else:
            raise ValueError(f"rotor_speeds must have shape ({self._n}, 4) or (4,), got {cmd.shape}")
        P = self._P
        # Python's min(max(c, lo), hi), NaN kept: as PyKernel's clamp.
        cmd = np.where(P[dyn.P_WMIN] > cmd, P[dyn.P_WMIN], cmd)
        cmd = np.where(P[dyn.P_WMAX] < cmd, P[dyn.P_WMAX], cmd)
        n = substep_count(dt, self.physics_rate)
        h = dt / n
        s = self._s
        if P[dyn.P_TAU] <= 0.0:
            s[13:17] = cmd
        weight = P[dyn.P_MASS] * P[dyn.P_GRAVITY]
        for _ in range(n):
            held = self._on_ground & ~self._crashed
            if held.any():
                w = s[13:17]
                f = self._kf_eff * (w * w)
                lift_off = held & (f[0] + f[1] + f[2] + f[3] > weight)
                self._on_ground[lift_off] = False
            resting = self._on_ground.copy()   # resting vehicles do not slide (as PyKernel)
            xy = s[0:2].copy()
            s = self._rk4_step(s, cmd, h)
            if self._ground:
                self._ground_contact(s)
                keep = resting & self._on_ground
                s[0:2, keep] = xy[:, keep]
        self._s = s
        self._specific_force = self._compute_specific_force(s)
        self._time += dt

    def _derivative(self, s: Array, cmd: Array) -> Array:
        """``sim.dynamics.derivative`` for every column of the (17, n) state ``s``."""
        P = self._P
        vx, vy, vz = s[3], s[4], s[5]
        qw, qx, qy, qz = s[6], s[7], s[8], s[9]
        p, q, r = s[10], s[11], s[12]
        w = s[13:17]
        f = self._kf_eff * w * w
        thrust = f[0] + f[1] + f[2] + f[3]
        t = self._ry * f
        tau_x = t[0] + t[1] + t[2] + t[3]
        t = self._rx * f
        tau_y = -t[0] - t[1] - t[2] - t[3]
        t = self._spin_km_eff * w * w
        tau_z = -t[0] - t[1] - t[2] - t[3]
        t = self._spin * w
        w_gamma = t[0] + t[1] + t[2] + t[3]
        ir = P[dyn.P_IR]
        tau_x = tau_x - ir * q * w_gamma       # gyroscopic term -I_r (nu x e_z) w_Gamma, eq. (11)
        tau_y = tau_y + ir * p * w_gamma
        r13 = 2.0 * (qx * qz + qw * qy)
        r23 = 2.0 * (qy * qz - qw * qx)
        r33 = 1.0 - 2.0 * (qx * qx + qy * qy)
        m = P[dyn.P_MASS]
        wind = self._wind
        ixx, iyy, izz = P[dyn.P_IXX], P[dyn.P_IYY], P[dyn.P_IZZ]
        d = np.empty_like(s)
        d[0:3] = s[3:6]
        d[3] = (thrust * r13 - P[dyn.P_AX] * (vx - wind[0])) / m
        d[4] = (thrust * r23 - P[dyn.P_AY] * (vy - wind[1])) / m
        d[5] = (thrust * r33 - P[dyn.P_AZ] * (vz - wind[2])) / m - P[dyn.P_GRAVITY]
        d[6] = 0.5 * (-qx * p - qy * q - qz * r)
        d[7] = 0.5 * (qw * p + qy * r - qz * q)
        d[8] = 0.5 * (qw * q + qz * p - qx * r)
        d[9] = 0.5 * (qw * r + qx * q - qy * p)
        d[10] = ((iyy - izz) * q * r + tau_x) / ixx
        d[11] = ((izz - ixx) * p * r + tau_y) / iyy
        d[12] = ((ixx - iyy) * p * q + tau_z) / izz
        tau_m = P[dyn.P_TAU]
        if tau_m > 0.0:
            d[13:17] = (cmd - w) / tau_m
        else:
            d[13:17] = 0.0
        return d

    def _rk4_step(self, s: Array, cmd: Array, h: float) -> Array:
        """``sim.dynamics.rk4_step`` for every vehicle: classic RK4, quaternions renormalised."""
        hh = 0.5 * h
        k1 = self._derivative(s, cmd)
        k2 = self._derivative(s + hh * k1, cmd)
        k3 = self._derivative(s + hh * k2, cmd)
        k4 = self._derivative(s + h * k3, cmd)
        out = s + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        q = out[6:10]
        q /= np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        return out

    def _ground_contact(self, s: Array) -> None:
        """``PyKernel._ground_contact`` for every vehicle, in place."""
        P = self._P
        touch = ~self._on_ground & ~(s[2] > P[dyn.P_GROUND_Z])
        if touch.any():
            v = s[3:6, touch]
            speed = np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            qx, qy = s[7, touch], s[8, touch]
            r33 = 1.0 - 2.0 * (qx * qx + qy * qy)
            r33 = np.where(r33 < 1.0, r33, 1.0)      # max(-1.0, min(1.0, r33)), NaN as Python
            r33 = np.where(r33 > -1.0, r33, -1.0)
            tilt = np.arccos(r33)
            self._touchdown_speed[touch] = speed
            self._touchdowns[touch] += 1
            self._crashed[touch] |= (speed > P[dyn.P_CRASH_SPEED]) | (tilt > P[dyn.P_CRASH_TILT])
            self._on_ground[touch] = True
        held = self._on_ground
        if held.any():
            s[2, held] = P[dyn.P_GROUND_Z]
            s[3:6, held] = 0.0
            s[10:13, held] = 0.0
            qw, qx, qy, qz = s[6:10, held]          # level, keeping yaw
            yaw = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
            s[6, held] = np.cos(0.5 * yaw)
            s[7:9, held] = 0.0
            s[9, held] = np.sin(0.5 * yaw)

    def _compute_specific_force(self, s: Array) -> Array:
        """``sim.dynamics.specific_force`` for every vehicle, (3, n), body frame [m/s^2]."""
        P = self._P
        qw, qx, qy, qz = s[6], s[7], s[8], s[9]
        c1 = (1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy + qw * qz), 2.0 * (qx * qz - qw * qy))
        c2 = (2.0 * (qx * qy - qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz + qw * qx))
        c3 = (2.0 * (qx * qz + qw * qy), 2.0 * (qy * qz - qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy))
        m = P[dyn.P_MASS]
        wind = self._wind
        fx = -P[dyn.P_AX] * (s[3] - wind[0]) / m
        fy = -P[dyn.P_AY] * (s[4] - wind[1]) / m
        fz = -P[dyn.P_AZ] * (s[5] - wind[2]) / m
        w = s[13:17]
        f = self._kf_eff * w * w
        thrust = f[0] + f[1] + f[2] + f[3]
        out = np.array([c1[0] * fx + c1[1] * fy + c1[2] * fz,
                        c2[0] * fx + c2[1] * fy + c2[2] * fz,
                        c3[0] * fx + c3[1] * fy + c3[2] * fz + thrust / m])
        held = self._on_ground
        if held.any():
            g = P[dyn.P_GRAVITY]
            out[0, held] = c1[2][held] * g
            out[1, held] = c2[2][held] * g
            out[2, held] = c3[2][held] * g
        return out

    # --- changes between steps (faults, wind) ---------------------------------------------------------
    def set_wind(self, velocity: ArrayLike) -> None:
        """Set the wind velocity, ENU [m/s]: (3,) for all vehicles or (n, 3) (e.g. steady wind plus gusts)."""
        self._wind = _per_vehicle("wind velocity", velocity, self._n, 3).T.copy()

    def set_rotor_efficiency(self, vehicle: int | slice | ArrayLike, rotor: int, factor: float) -> None:
        """Scale rotor ``rotor``'s (0-based) thrust and torque on the selected vehicle(s) (1 = healthy)."""
        if not 0 <= rotor < 4:
            raise ValueError(f"rotor index must be 0..3, got {rotor}")
        if not (math.isfinite(factor) and 0.0 <= factor <= 1.0):
            raise ValueError(f"rotor efficiency must be within [0, 1], got {factor}")
        index = vehicle if isinstance(vehicle, (int, slice)) else np.asarray(vehicle)  # a mask or indices
        try:
            self._efficiency[rotor, index] = factor
        except IndexError:
            raise IndexError(f"vehicle {vehicle!r} is out of range for a fleet of {self._n}") from None
        self._update_rotor_constants()

    def _update_rotor_constants(self) -> None:
        P = self._P
        self._kf_eff = P[dyn.P_KF] * self._efficiency                    # k_f e_i, as kf * P[EFF + i]
        self._spin_km_eff = self._spin * P[dyn.P_KM] * self._efficiency  # s_i b e_i, as spin * km * eff

    # --- read-only views (fresh arrays, one row per vehicle) ------------------------------------------
    def __len__(self) -> int:
        """Number of vehicles."""
        return self._n

    @property
    def time(self) -> float:
        """Simulated time since construction [s]."""
        return self._time

    @property
    def state(self) -> Array:
        """The raw (n, 17) state (layout of ``sim.dynamics``)."""
        return self._s.T.copy()

    @property
    def positions(self) -> Array:
        """Positions, ENU [m], (n, 3)."""
        return self._s[0:3].T.copy()

    @property
    def velocities(self) -> Array:
        """Velocities, ENU [m/s], (n, 3)."""
        return self._s[3:6].T.copy()

    @property
    def quaternions(self) -> Array:
        """Attitude quaternions (w, x, y, z), body FLU -> world ENU, (n, 4)."""
        return self._s[6:10].T.copy()

    @property
    def euler(self) -> Array:
        """(roll, pitch, yaw) [rad], ZYX as the papers' R (Luukkonen eq. (3)), (n, 3)."""
        w, x, y, z = self._s[6:10]
        roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
        yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        return np.stack([roll, pitch, yaw], axis=1)

    @property
    def body_rates(self) -> Array:
        """Body rates (p, q, r), FLU [rad/s], (n, 3)."""
        return self._s[10:13].T.copy()

    @property
    def rotor_speeds(self) -> Array:
        """Actual rotor speeds [rad/s], paper numbering, (n, 4)."""
        return self._s[13:17].T.copy()

    @property
    def specific_force(self) -> Array:
        """What an ideal accelerometer reads, body frame [m/s^2], (n, 3)."""
        return self._specific_force.T.copy()

    @property
    def wind(self) -> Array:
        """Wind velocity per vehicle, ENU [m/s], (n, 3)."""
        return self._wind.T.copy()

    @property
    def rotor_efficiency(self) -> Array:
        """Thrust scale of each rotor per vehicle (1 = healthy), (n, 4)."""
        return self._efficiency.T.copy()

    @property
    def on_ground(self) -> NDArray[np.bool_]:
        """True where the vehicle rests on the ground, (n,)."""
        return self._on_ground.copy()

    @property
    def crashed(self) -> NDArray[np.bool_]:
        """True where a touchdown was harder than the crash speed or tilt, (n,)."""
        return self._crashed.copy()

    @property
    def touchdown_speed(self) -> Array:
        """Speed at each vehicle's last touchdown [m/s] (0 before any), (n,)."""
        return self._touchdown_speed.copy()

    @property
    def touchdowns(self) -> NDArray[np.int64]:
        """Number of touchdowns per vehicle, (n,)."""
        return self._touchdowns.copy()
