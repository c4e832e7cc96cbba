"""``Quadcopter``: the simulated airframe that scripts, tests and the flight controller step.

    >>> from sim import Quadcopter, airframes
    >>> af = airframes.get("luukkonen2011")
    >>> quad = Quadcopter(af, position=(0, 0, 10), ground=False)
    >>> w = af.hover_rotor_speed(quad.environment.gravity)
    >>> quad.step((w, w, w, w), 1.0)
    >>> round(quad.time, 6), quad.crashed
    (1.0, False)

World frame ENU (x east, y north, z up), body frame FLU, SI units. Rotor commands are rotor speeds in rad/s,
held for ``dt`` and integrated with fixed-step RK4 at ``physics_rate`` (Luukkonen eq. (6)-(12), (21)).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from types import ModuleType

import numpy as np

from sim import dynamics as dyn
from sim.airframes import Airframe
from sim.environment import Environment, WindModel, WindState
from sim.rotation import euler_from_quat, quat_from_euler

_ckernel: ModuleType | None
try:  # the compiled kernel is optional (built by setup.py when a C compiler is present)
    from sim import _kernel as _ckernel
except ImportError:  # pragma: no cover - exercised on machines without a compiler
    _ckernel = None

DEFAULT_PHYSICS_RATE = 1200.0


def compiled_kernel_available() -> bool:
    """True when the C physics kernel ``sim._kernel`` was built and imports."""
    return _ckernel is not None


class Quadcopter:
    """One simulated quadcopter: rigid body, four motors, wind, ground contact.

    Args:
        airframe: the airframe (see ``sim.airframes``).
        position: initial position, ENU [m].
        euler: initial (roll, pitch, yaw), ZYX [rad].
        velocity: initial velocity, ENU [m/s].
        body_rates: initial body rates (p, q, r), FLU [rad/s].
        rotor_speeds: initial rotor speeds [rad/s] (default: stopped).
        ground: whether the ground plane exists (False: free flight, for paper experiments).
        environment: gravity, ground height, wind, crash thresholds.
        physics_rate: RK4 steps per simulated second [Hz].
        seed: seed of the wind-gust generator.
        backend: "auto" (C if built, else Python), "c" or "python".
    """

    def __init__(
        self,
        airframe: Airframe,
        position: Sequence[float] = (0.0, 0.0, 0.0),
        euler: Sequence[float] = (0.0, 0.0, 0.0),
        velocity: Sequence[float] = (0.0, 0.0, 0.0),
        body_rates: Sequence[float] = (0.0, 0.0, 0.0),
        rotor_speeds: Sequence[float] | None = None,
        ground: bool = True,
        environment: Environment | None = None,
        physics_rate: float = DEFAULT_PHYSICS_RATE,
        seed: int = 0,
        backend: str = "auto",
    ) -> None:
        if not physics_rate > 0:
            raise ValueError(f"physics_rate must be > 0, got {physics_rate}")
        self.airframe = airframe
        self.environment = environment or Environment()
        self.physics_rate = float(physics_rate)
        self._wind = WindState(self.environment.wind, np.random.default_rng(seed))
        env = self.environment
        params = dyn.pack_params(
            airframe, gravity=env.gravity, ground=ground, ground_z=env.ground_altitude,
            crash_speed=env.crash_speed, crash_tilt=math.radians(env.crash_tilt_deg),
            wind=self._wind.velocity())
        rotors = tuple(rotor_speeds) if rotor_speeds is not None else (0.0,) * 4
        state = [*position, *velocity, *quat_from_euler(*euler), *body_rates, *rotors]
        if len(state) != dyn.STATE_SIZE:
            raise ValueError("position, velocity and body_rates need 3 values, euler 3, rotor_speeds 4")
        self._kernel = self._make_kernel(backend, params, state)
        self.backend = "c" if _ckernel is not None and isinstance(self._kernel, _ckernel.Kernel) else "python"
        if ground and state[2] <= env.ground_altitude:
            self._kernel.set_aux(dyn.AUX_ON_GROUND, 1.0)
            s = list(state)
            s[2] = env.ground_altitude
            self._kernel.set_state(s)
        self._ground = ground
        self._time = 0.0
        self._substeps: tuple[float, float, int, float] = (math.nan, math.nan, 1, 0.0)   # dt, rate, n, h
        self._s = self._kernel.get_state()
        self._aux = self._kernel.get_aux()
        self._stale = False   # True: the kernel stepped since _s and _aux were read from it (_refresh reads them)
        if not self._aux[dyn.AUX_ON_GROUND]:
            self._refresh_aux_force()

    @staticmethod
    def _make_kernel(backend: str, params: list[float], state: list[float]):
        if backend not in ("auto", "c", "python"):
            raise ValueError(f"backend must be 'auto', 'c' or 'python', got {backend!r}")
        if backend == "c" and _ckernel is None:
            raise RuntimeError("the compiled kernel sim._kernel is not built (reinstall with a C compiler)")
        if backend != "python" and _ckernel is not None:
            return _ckernel.Kernel(params, state)
        return dyn.PyKernel(params, state)

    def _refresh_aux_force(self) -> None:
        self._kernel.step(*self._s[13:17], 0, 1.0)
        self._aux = self._kernel.get_aux()

    # --- stepping -------------------------------------------------------------------------------------
    def step(self, rotor_speeds: Sequence[float], dt: float) -> None:
        """Hold the commanded rotor speeds [rad/s] for ``dt`` seconds, substepped at the physics rate."""
        substeps = self._substeps
        if substeps[0] != dt or substeps[1] != self.physics_rate:   # a new period: its substep count, once
            rate = self.physics_rate
            n = round(dt * rate)
            if n < 1 or abs(n - dt * rate) > 1e-6:
                n = max(1, math.ceil(dt * rate - 1e-9))
            substeps = self._substeps = (dt, rate, n, dt / n)
        if self._wind.model.gust > 0.0:
            self._wind.advance(dt)
            self._push_wind()
        c = rotor_speeds
        k = self._kernel
        k.step(c[0], c[1], c[2], c[3], substeps[2], substeps[3])
        self._stale = True   # the state and aux tuples are made when next read (most ticks read none)
        self._time += dt

    def _aux_now(self) -> tuple[float, ...]:
        """The aux outputs after the last step."""
        if self._stale:
            self._refresh()
        return self._aux

    def _refresh(self) -> None:
        """Read the state and aux tuples from the kernel after a step."""
        k = self._kernel
        self._s = k.get_state()
        self._aux = k.get_aux()
        self._stale = False

    def _push_wind(self) -> None:
        wx, wy, wz = self._wind.velocity()
        k = self._kernel
        k.set_param(dyn.P_WIND, wx)
        k.set_param(dyn.P_WIND + 1, wy)
        k.set_param(dyn.P_WIND + 2, wz)

    # --- changes between steps (faults, wind, resets) -----------------------------------------------
    def set_wind(self, model: WindModel) -> None:
        """Change the wind model (speed, direction, gusts)."""
        self._wind.set_model(model)
        self._push_wind()

    def share_wind(self, wind) -> None:
        """Take the wind from ``wind`` instead of this airframe's own ``WindState``: an object with the same
        ``model``, ``velocity()``, ``advance(dt)`` and ``set_model(model)``, which several airframes may share
        (a swarm's one wind field, advanced by its owner once per tick)."""
        self._wind = wind
        self._push_wind()

    def set_rotor_efficiency(self, rotor: int, factor: float) -> None:
        """Scale rotor ``rotor``'s (0-based) thrust and torque by ``factor`` (1 = healthy, 0.7 = 30% lost)."""
        if not 0 <= rotor < 4:
            raise ValueError(f"rotor index must be 0..3, got {rotor}")
        if not (math.isfinite(factor) and 0.0 <= factor <= 1.0):
            raise ValueError(f"rotor efficiency must be within [0, 1], got {factor}")
        self._kernel.set_param(dyn.P_EFFICIENCY + rotor, factor)

    def rotor_efficiency(self) -> tuple[float, ...]:
        """Thrust scale of each rotor (1 = healthy)."""
        P = self._kernel.get_params()
        return tuple(P[dyn.P_EFFICIENCY:dyn.P_EFFICIENCY + 4])

    # --- read-only view --------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time since construction [s]."""
        return self._time

    @property
    def kernel(self):
        """The physics kernel stepping this airframe (``sim._kernel.Kernel`` when ``backend`` is "c", else
        ``sim.dynamics.PyKernel``); its state is ``state``. Read-only use: change it through this class."""
        return self._kernel

    @property
    def state(self) -> tuple[float, ...]:
        """The raw 17-element state (see ``sim.dynamics``)."""
        if self._stale:
            self._refresh()
        return self._s

    @property
    def position(self) -> tuple[float, float, float]:
        """Position, ENU [m]."""
        if self._stale:
            self._refresh()
        s = self._s
        return (s[0], s[1], s[2])

    @property
    def velocity(self) -> tuple[float, float, float]:
        """Velocity, ENU [m/s]."""
        if self._stale:
            self._refresh()
        s = self._s
        return (s[3], s[4], s[5])

    @property
    def quaternion(self) -> tuple[float, float, float, float]:
        """Attitude quaternion (w, x, y, z), body FLU -> world ENU."""
        if self._stale:
            self._refresh()
        s = self._s
        return (s[6], s[7], s[8], s[9])

    @property
    def euler(self) -> tuple[float, float, float]:
        """(roll, pitch, yaw) [rad], ZYX as the papers' R (Luukkonen eq. (3))."""
        return euler_from_quat(self.state[6:10])

    @property
    def body_rates(self) -> tuple[float, float, float]:
        """Body rates (p, q, r), FLU [rad/s]."""
        if self._stale:
            self._refresh()
        s = self._s
        return (s[10], s[11], s[12])

    @property
    def rotor_speeds(self) -> tuple[float, float, float, float]:
        """Actual rotor speeds [rad/s], paper numbering."""
        if self._stale:
            self._refresh()
        s = self._s
        return (s[13], s[14], s[15], s[16])

    @property
    def specific_force(self) -> tuple[float, float, float]:
        """Non-gravitational acceleration in the body frame (what an ideal accelerometer reads) [m/s^2]."""
        if self._stale:
            self._refresh()
        a = self._aux
        return (a[0], a[1], a[2])

    @property
    def wind(self) -> tuple[float, float, float]:
        """Current wind velocity, ENU [m/s]."""
        return self._wind.velocity()

    @property
    def on_ground(self) -> bool:
        """True while the vehicle rests on the ground."""
        return self._aux_now()[dyn.AUX_ON_GROUND] > 0.5

    @property
    def crashed(self) -> bool:
        """True once a touchdown was harder than the environment's crash speed or tilt."""
        return self._aux_now()[dyn.AUX_CRASHED] > 0.5

    @property
    def touchdown_speed(self) -> float:
        """Speed at the last touchdown [m/s] (0 before any)."""
        return self._aux_now()[dyn.AUX_TOUCHDOWN_SPEED]

    @property
    def touchdowns(self) -> int:
        """Number of touchdowns so far."""
        return int(self._aux_now()[dyn.AUX_TOUCHDOWNS])

    def total_thrust(self) -> float:
        """Sum of rotor thrusts at the actual rotor speeds [N] (Luukkonen eq. (7))."""
        P = self._kernel.get_params()
        return sum(P[dyn.P_KF] * P[dyn.P_EFFICIENCY + i] * w * w for i, w in enumerate(self.rotor_speeds))
