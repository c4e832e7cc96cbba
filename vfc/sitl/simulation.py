"""Software-in-the-loop: the simulated airframe, its sensors and battery, and the flight controller, stepped
together on one integer tick clock.

Per controller tick (the attitude rate, 400 Hz by default): sample the sensors due at this tick, update
the estimator, run the controller tasks that are due (a PX4 vehicle's policies 50 Hz, attitude every
tick, navigation 50 Hz, failsafes 10 Hz), then hold the rotor commands for one controller period while
the physics integrates it at the physics rate (zero-order hold; the substeps run in one kernel call).
Observers (the MAVLink bridge, the log recorder) are called after each tick. Same configuration and seed
give the same flight, bit for bit.

With the compiled extensions built, a tick with an IMU sample (every tick at the default rates) takes its
sensor samples and the estimator's update in one C call (``vfc.sitl._tick``), and when the
attitude loop is its first task (every tick of an ArduPilot vehicle) the compiled attitude law in the same
call, instead of the Python around them; the numbers are the same (``use_fused_tick`` False: every tick
runs the Python path, the reference).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from types import ModuleType

import numpy as np

from sim import Environment, Quadcopter, WindModel, airframes, geodesy
from sim import sensors as _sensors
from sim.airframes import STANDARD_GRAVITY
from sim.battery import Battery, BatteryConfig, HoverEndurance
from sim.battery import hover_endurance as hover_endurance_of
from sim.geodesy import Home
from sim.sensors import BaroSample, GpsFix, GpsSample, ImuSample, MagSample, SensorConfig, SensorReadings, SensorSuite
from vfc import param_specs
from vfc.control.model import VehicleModel
from vfc.estimator import Estimator, TruthEstimator
from vfc.flight_controller import FlightController
from vfc.params import ParamRegistry, ParamSpec, ParamType
from vfc.scheduler import Scheduler, ticks_per_run
from vfc.snapshot import SensorReport, TruthState
from vfc.types import Flavour, NavEstimate
from vfc.vehicle import Vehicle, VehicleHarness

_ctick: ModuleType | None
try:  # the fused tick is optional (built by setup.py when a C compiler is present)
    from vfc.sitl import _tick as _ctick
except ImportError:  # pragma: no cover - exercised on machines without a compiler
    _ctick = None
if _ctick is not None:   # the barometer's ISA and the GPS's WGS-84, from the modules that define them
    _ctick.constants(_sensors.ISA_SEA_LEVEL_PRESSURE, _sensors.ISA_SEA_LEVEL_TEMPERATURE, _sensors.ISA_LAPSE_RATE,
                     _sensors.ISA_TROPOPAUSE, _sensors._ISA_EXP, _sensors._ISA_P11, _sensors._ISA_H_STRAT,
                     geodesy.WGS84_A, geodesy.WGS84_B, geodesy.WGS84_E2, geodesy.WGS84_EP2, GpsFix.FIX_3D)
_FUSED_CLASSES = (SensorReadings, ImuSample, BaroSample, GpsSample, MagSample, NavEstimate)
# A controller tick in the fused plan: the tasks after the attitude loop (None: it is not the first task),
# whether the barometer, the GPS and the magnetometer are due.
_FusedEntry = tuple[tuple[Callable[[int], None], ...] | None, bool, bool, bool]
_FUSED_PLAN_MAX = 100_000   # controller ticks: a longer pattern of due sensors and tasks is not tabulated


# Simulation-side parameters, as ArduPilot SITL names them: faults and weather a test can inject. Their range
# holds even for PARAM_SET (strict): the physics takes nothing outside it.
def _sim(name, default, lo, hi, units, doc, type_=ParamType.FLOAT, bits=32) -> ParamSpec:
    return ParamSpec(name, default, lo, hi, units, doc, type_, bits=bits, strict=True)


INT8 = {"type_": ParamType.INT, "bits": 8}
SIM_PARAMS = (
    _sim("SIM_GPS_DISABLE", 0, 0, 1, "", "1 = the GPS stops sending (GPS loss)", **INT8),
    _sim("SIM_BARO_DISABLE", 0, 0, 1, "", "1 = the barometer stops sending", **INT8),
    _sim("SIM_ENGINE_FAIL", -1, -1, 3, "", "Motor (0-3) that loses thrust; -1 = none", **INT8),
    _sim("SIM_ENGINE_MUL", 1.0, 0.0, 1.0, "", "Thrust multiplier of the SIM_ENGINE_FAIL motor"),
    _sim("SIM_WIND_SPD", 0.0, 0.0, 40.0, "m/s", "Steady wind speed"),
    _sim("SIM_WIND_DIR", 0.0, 0.0, 360.0, "deg", "Direction the wind blows from (0 = north)"),
    _sim("SIM_WIND_TURB", 0.0, 0.0, 20.0, "m/s", "Gust standard deviation"),
    _sim("SIM_BATT_RES", 0.0, 0.0, 5.0, "ohm", "Extra battery resistance (voltage sag)"),
)

# Default packs (not in the papers), sized so that each preset hovers at least 15 minutes on the simulated
# power draw (``hover_endurance``): the rotors' drag power sum k_M w^3 with the papers' torque coefficients
# (109 W for Luukkonen's 0.468 kg, 198 W for Isogai's 1.656 kg at hover), over 70 % motor and ESC
# efficiency. 3S 4000 mAh (46 Wh) and 4S 6000 mAh (93 Wh). The papers' masses are not changed with the pack
# (a LiPo of that energy weighs about 0.33 kg and 0.66 kg).
BATTERIES = {
    "luukkonen2011": BatteryConfig(cells=3, capacity_mah=4000.0, internal_resistance=0.03),
    "isogai2016": BatteryConfig(cells=4, capacity_mah=6000.0, internal_resistance=0.025),
}
HOVER_ENDURANCE_MIN_S = 15 * 60.0   # what the default packs are sized for


def hover_endurance(airframe: str) -> HoverEndurance:
    """How long the preset's default pack hovers it, to the low-battery voltage (BATT_LOW_VOLT's default,
    under load); the low-battery failsafe follows BATT_LOW_TIMER later."""
    af = airframes.get(airframe)
    cutoff = ParamRegistry(parameter_specs(), airframe=airframe)["BATT_LOW_VOLT"]
    w = af.hover_rotor_speed(STANDARD_GRAVITY)
    return hover_endurance_of(BATTERIES[airframe], (w,) * af.rotor_count, af.torque_coefficient, cutoff)


def parameter_specs() -> tuple[ParamSpec, ...]:
    """Every parameter of a simulated vehicle: the controller's and the simulation's."""
    return param_specs.ALL + SIM_PARAMS


@dataclass(frozen=True)
class SimConfig:
    """How to build a simulated vehicle.

    Attributes:
        airframe: preset name (``sim.airframes.names()``).
        home: boot home (the local origin).
        seed: seed of every random stream (sensor noise, gusts).
        wind: the wind (overridden by SIM_WIND_* parameters when they are set).
        sensor_noise: False = ideal sensors.
        physics_rate, attitude_rate, navigation_rate, failsafe_rate: loop rates [Hz].
        start_position: initial position, ENU [m] (z = 0 on the ground).
        start_yaw: initial heading, ENU [rad] (0 = east).
        params: parameter values to set before start (name -> value).
        battery_soc: initial battery state of charge, 0..1.
        flavour: whose flight policy the controller follows (``vfc.types.Flavour``: failsafe table, habits).
    """

    airframe: str = "luukkonen2011"
    home: Home = field(default_factory=lambda: Home(-35.363261, 149.165230, 584.0))
    seed: int = 0
    wind: WindModel = field(default_factory=WindModel)
    sensor_noise: bool = True
    physics_rate: float = 1200.0
    attitude_rate: float = 400.0
    navigation_rate: float = 50.0
    failsafe_rate: float = 10.0
    start_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    start_yaw: float = math.pi / 2
    params: dict[str, float] = field(default_factory=dict)
    battery_soc: float = 1.0
    flavour: Flavour = Flavour.ARDUPILOT


class Simulation:
    """One simulated vehicle: airframe, sensors, battery, estimator and flight controller (module doc)."""

    def __init__(self, config: SimConfig = SimConfig(), params: ParamRegistry | None = None) -> None:
        self.config = config
        self.airframe = airframes.get(config.airframe)
        self.params = params or ParamRegistry(parameter_specs(), airframe=config.airframe)
        for name, value in config.params.items():
            self.params.set(name, value)
        env = Environment(wind=self._wind_model())
        rng = np.random.default_rng(config.seed)
        wind_rng, sensor_rng = rng.spawn(2)
        self.quad = Quadcopter(self.airframe, position=config.start_position, euler=(0.0, 0.0, config.start_yaw),
                               ground=True, environment=env, physics_rate=config.physics_rate,
                               seed=int(wind_rng.integers(2**31)))
        self.sensor_config = SensorConfig(noise_free=not config.sensor_noise)
        self.sensors = SensorSuite(self.sensor_config, config.home, sensor_rng)
        self.battery = Battery(BATTERIES.get(config.airframe, BatteryConfig()), config.battery_soc)
        self.estimator = Estimator(config.home)
        self.truth_estimator = TruthEstimator(self.quad)
        model = VehicleModel.from_airframe(self.airframe, env.gravity)
        self.fc = FlightController(model, self.params, config.home, config.navigation_rate,
                                   Flavour(config.flavour))
        b = self.battery
        self.fc.set_battery(b.voltage, b.current, b.consumed_mah, b.state_of_charge)
        self.base_rate = config.physics_rate
        self.ctrl_ticks = ticks_per_run("attitude", config.attitude_rate, self.base_rate)
        self.ctrl_dt = self.ctrl_ticks / self.base_rate
        self.tick = 0
        self.scheduler = Scheduler(self.base_rate, step=self.ctrl_ticks)
        if self.fc.habits is not None:   # PX4's policies: first in their tick, on the state the last tick left
            self.scheduler.add("policy", config.navigation_rate, self._policy_task)
        self._attitude_fn = self._attitude_task   # one bound method: the fused tick's plan compares it by identity
        self.scheduler.add("attitude", config.attitude_rate, self._attitude_fn)
        self.scheduler.add("navigation", config.navigation_rate, self._navigation_task)
        self.scheduler.add("failsafe", config.failsafe_rate, self._failsafe_task)
        self.failsafe_dt = 1.0 / config.failsafe_rate
        self.observers: list[Callable[[Simulation], None]] = []
        self.estimate = self.truth_estimator.update(None)
        self.readings: SensorReadings | None = None
        # the latest sample of each sensor
        self.last_gps: GpsSample | None = None
        self.last_imu: ImuSample | None = None
        self.last_baro: BaroSample | None = None
        self.last_mag: MagSample | None = None
        self._sim_param_version = -1
        self._was_armed = False
        self.use_fused_tick = True   # False: every tick runs the Python path (the reference)
        # The fused tick's plan (_make_fused_plan) and the scheduler version and sensor configuration it is for
        self._fused_version = -1
        self._fused_config: SensorConfig | None = None
        self._fused_plan: list[_FusedEntry | None] = []
        self._apply_sim_params()
        self.vehicle = Vehicle(self.fc, VehicleHarness(
            ticks=lambda: self.tick, tick_rate=self.base_rate, truth=self.truth_state,
            sensors=self.sensor_report, battery_cells=self.battery.config.cells,
            add_task=self.scheduler.add, remove_task=self.scheduler.remove, describe=self._describe))

    # --- what the vehicle is told ------------------------------------------------------------------------
    def truth_state(self) -> TruthState:
        """The airframe's true state now."""
        q = self.quad
        s = q.state
        return TruthState(s[0:3], s[3:6], s[6:10], q.euler, s[10:13], s[13:17],  # type: ignore[arg-type]
                          q.specific_force, q.wind, q.on_ground, q.crashed)

    def sensor_report(self) -> SensorReport:
        """Which sensors send and their latest samples."""
        sn = self.sensors
        return SensorReport(sn.imu.enabled, sn.baro.enabled, sn.gps.enabled, sn.mag.enabled,
                            self.last_imu, self.last_baro, self.last_gps, self.last_mag)

    def _describe(self) -> dict[str, object]:
        return {"physics_backend": self.quad.backend, "airframe": asdict(self.airframe)}

    # --- the clock ------------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time [s] = tick / base rate."""
        return self.tick / self.base_rate

    def step(self) -> None:
        """One controller tick: sense, estimate, control, then physics for one controller period."""
        self.vehicle.world_changed()   # the world may have changed since the last tick (a swarm's wind)
        if self.params.version != self._sim_param_version:
            self._apply_sim_params()
        tick = self.tick
        if not (self.use_fused_tick and self._fused_step(tick)):
            self._python_step(tick)
        self.tick = tick + self.ctrl_ticks
        for obs in self.observers:
            obs(self)

    def _python_step(self, tick: int) -> None:
        quad, fc = self.quad, self.fc
        readings = self.readings = self.sensors.sample(quad, tick, self.base_rate)
        est = self.estimator.update(readings, self.ctrl_dt)
        if fc.cfg.use_truth:   # the estimator still runs, so its error stays observable
            est = self.truth_estimator.update(readings, self.ctrl_dt)
        self.estimate = est
        imu, baro, gps, mag = readings.imu, readings.baro, readings.gps, readings.mag
        if imu is not None:
            self.last_imu = imu
        if baro is not None:
            self.last_baro = baro
        if mag is not None:
            self.last_mag = mag
        if gps is not None:
            self.last_gps = gps
            fc.gps_fix = gps.fix_type >= GpsFix.FIX_3D
        elif not self.sensors.gps.enabled:
            fc.gps_fix = False
        armed = fc.armed
        if armed and not self._was_armed:
            self.estimator.finish_alignment()   # armed: it may move now, the at-rest alignment is over
        self._was_armed = armed
        self.scheduler.run(tick)
        quad.step(fc.rotor_commands, self.ctrl_dt)

    def _fused_step(self, tick: int) -> bool:
        """``_python_step`` for a tick with an IMU sample: its sensor samples and the estimator's update (and,
        when the attitude loop is the first task due, the compiled attitude law) in one C call
        (``vfc.sitl._tick``), the other tasks in Python; False, having done nothing, for a tick it does not
        take."""
        if _ctick is None:
            return False
        sensors = self.sensors
        if self._fused_version != self.scheduler.version or self._fused_config is not sensors.config:
            self._fused_version, self._fused_config, self._fused_plan = self._make_fused_plan()
        plan = self._fused_plan
        entry = plan[(tick // self.ctrl_ticks) % len(plan)] if plan else None
        fc, estimator, quad = self.fc, self.estimator, self.quad
        if (entry is None or not sensors.imu.enabled or fc.cfg.use_truth or fc.armed != self._was_armed
                or not estimator.use_fastpath or quad.backend != "c"):
            return False
        after_attitude, baro_due, gps_due, mag_due = entry
        t = tick / self.base_rate
        baro = sensors.baro if baro_due and sensors.baro.enabled else None
        gps_sensor = sensors.gps if gps_due and sensors.gps.enabled else None
        mag = sensors.mag if mag_due and sensors.mag.enabled else None
        law = fc.compiled_attitude_law() if after_attitude is not None else None
        dt = self.ctrl_dt
        done = _ctick.imu_tick(quad.kernel, sensors.imu, baro, gps_sensor, mag, tick, t, estimator, dt, law,
                               fc.target, _FUSED_CLASSES)
        if done is None:   # a GPS sample the C leaves to the Python (before the first fix, a new noise block)
            return False
        readings, est, commands = done
        gps = readings.gps
        self.readings = readings
        self.last_imu = readings.imu
        if baro is not None:
            self.last_baro = readings.baro
        if mag is not None:
            self.last_mag = readings.mag
        if est is None:   # a tick the Python estimator takes
            est = estimator.update(readings, dt)
        self.estimate = est
        if gps is not None:
            self.last_gps = gps
            fc.gps_fix = gps.fix_type >= GpsFix.FIX_3D
        elif not sensors.gps.enabled:
            fc.gps_fix = False
        if commands is None:   # the tasks as the scheduler runs them (no compiled law now, or it saturates)
            self.scheduler.run(tick)
        else:                  # the attitude loop first: what attitude_update does on its compiled branch
            fc.time = t
            fc.est = est
            fc.rotor_commands = commands
            for task in after_attitude or ():   # then the tasks after it, in the scheduler's order
                task(tick)
        quad.step(fc.rotor_commands, dt)
        return True

    def _make_fused_plan(self) -> tuple[int, SensorConfig, list[_FusedEntry | None]]:
        """For each controller tick of the repeating pattern of due sensors and tasks, what ``_fused_step``
        does: None (the tick is Python's: the IMU is not due), else (the tasks due after the attitude loop
        when it is the first, else None; whether the barometer, the GPS, the magnetometer is due). Empty: a
        pattern too long to tabulate. Returned with the scheduler version and sensor configuration it is for."""
        version, config = self.scheduler.version, self.sensors.config
        c = self.ctrl_ticks
        divisors = self.sensors.divisors(self.base_rate)
        length = self.scheduler.cycle_ticks // c
        for d in divisors:
            period = d // math.gcd(d, c)
            length = length * period // math.gcd(length, period)
        if length > _FUSED_PLAN_MAX:
            return version, config, []
        di, db, dg, dm = divisors
        entries: list[_FusedEntry | None] = []
        for k in range(length):
            tick = k * c
            due = self.scheduler.due(tick)
            after = due[1:] if due and due[0] is self._attitude_fn else None
            entries.append(None if tick % di else (after, not tick % db, not tick % dg, not tick % dm))
        return version, config, entries

    def run(self, seconds: float, until: Callable[[Simulation], bool] | None = None) -> bool:
        """Step for ``seconds`` of simulated time, or until ``until(sim)`` is true (then return True)."""
        end = self.tick + round(seconds * self.base_rate)
        while self.tick < end:
            self.step()
            if until is not None and until(self):
                return True
        return False

    # --- tasks ----------------------------------------------------------------------------------------
    def _policy_task(self, tick: int) -> None:
        self.fc.policy_update()

    def _attitude_task(self, tick: int) -> None:
        self.fc.attitude_update(tick / self.base_rate, self.estimate)

    def _navigation_task(self, tick: int) -> None:
        # The battery drains at the navigation rate (rotor power changes slowly against 20 ms).
        self.battery.step(self.quad.rotor_speeds, self.airframe.torque_coefficient, self.fc.navigation_dt)
        self.fc.navigation_update(tick / self.base_rate)

    def _failsafe_task(self, tick: int) -> None:
        b = self.battery
        self.fc.set_battery(b.voltage, b.current, b.consumed_mah, b.state_of_charge)
        self.fc.failsafe_update(tick / self.base_rate, self.failsafe_dt)

    # --- simulation parameters (faults, weather) -------------------------------------------------------
    def _wind_model(self) -> WindModel:
        p = self.params
        base = self.config.wind
        if p["SIM_WIND_SPD"] > 0 or p["SIM_WIND_TURB"] > 0:
            return WindModel(speed=p["SIM_WIND_SPD"], direction_deg=p["SIM_WIND_DIR"], gust=p["SIM_WIND_TURB"])
        return base

    def _apply_sim_params(self) -> None:
        p = self.params
        self._sim_param_version = p.version
        if hasattr(self, "quad"):
            self.quad.set_wind(self._wind_model())
            failed = int(p["SIM_ENGINE_FAIL"])
            for i in range(4):
                self.quad.set_rotor_efficiency(i, p["SIM_ENGINE_MUL"] if i == failed else 1.0)
            self.sensors.gps.enabled = not p["SIM_GPS_DISABLE"]
            self.sensors.baro.enabled = not p["SIM_BARO_DISABLE"]
            self.battery.extra_resistance = p["SIM_BATT_RES"]
