"""``VehicleSnapshot``: everything the outside (MAVLink bridge, logs, CLI) reads of a vehicle at one tick.

One frozen, typed value per controller tick (``Vehicle.snapshot()`` builds it on the first read of a tick
and hands out the same one until the vehicle changes: the next tick, or a command). ENU world, FLU body, SI
units, as the rest of vfc; the bridge converts to NED/FRD and MAVLink units.

What the controller knows (its estimate, setpoints, mission progress, failsafes) comes from the flight
controller; what only the simulation knows (the true state, which sensors send and their latest samples)
comes from the harness through ``Vehicle``'s injected callables (``VehicleHarness``), so vfc never imports
the harness.

The values are typed ``NamedTuple``s: immutable, attribute access as a dataclass's, and built in one C call
(a frozen dataclass's ``__init__`` sets its 48 fields one ``object.__setattr__`` at a time: about four times
the cost; the logger reads a snapshot 20 times per simulated second, the bridge at its stream rates). Change
a copy with ``snap._replace(field=value)``.
"""

from __future__ import annotations

from typing import NamedTuple

from sim.airframes import STANDARD_GRAVITY
from sim.sensors import BaroSample, GpsSample, ImuSample, MagSample
from vfc.mission.executor import MissionState
from vfc.types import LandedState, Mode, Sticks

__all__ = ["STANDARD_GRAVITY", "SensorReport", "TruthState", "VehicleFigures", "VehicleSnapshot"]

Vec3 = tuple[float, float, float]
Vec4 = tuple[float, float, float, float]


class TruthState(NamedTuple):
    """The simulated airframe's true state (not the estimate): for the truth channel and the log.

    Attributes:
        position, velocity: ENU [m], [m/s].
        quaternion: attitude (w, x, y, z), body FLU -> world ENU.
        euler: ZYX (roll, pitch, yaw) [rad].
        body_rates: FLU [rad/s].
        rotor_speeds: actual rotor speeds [rad/s].
        specific_force: what an ideal accelerometer reads, FLU [m/s^2].
        wind: wind velocity, ENU [m/s].
        on_ground, crashed: contact and crash state of the physics.
    """

    position: Vec3
    velocity: Vec3
    quaternion: Vec4
    euler: Vec3
    body_rates: Vec3
    rotor_speeds: Vec4
    specific_force: Vec3
    wind: Vec3
    on_ground: bool
    crashed: bool


class SensorReport(NamedTuple):
    """The sensors as the harness knows them: which send (a sensor switched off by a fault does not) and
    the latest sample of each (None before the first)."""

    imu_enabled: bool = True
    baro_enabled: bool = True
    gps_enabled: bool = True
    mag_enabled: bool = True
    imu: ImuSample | None = None
    baro: BaroSample | None = None
    gps: GpsSample | None = None
    mag: MagSample | None = None


class VehicleFigures(NamedTuple):
    """What the controller assumes about the airframe that the outside reports against."""

    max_thrust: float        # total [N]
    max_rotor_speed: float   # [rad/s]
    mass: float              # [kg]


class VehicleSnapshot(NamedTuple):
    """The vehicle at one tick (see the module docstring). Field groups: clock; mode and state; the
    estimate; home; battery; mission progress; setpoints; motors; health; pilot input; sensors and truth
    from the harness; the airframe figures."""

    # clock
    time: float                                  # simulated time [s]
    time_us: int                                 # simulated time [us] (integer: the MAVLink time base)
    tick: int                                    # the harness's base tick count
    # mode and state
    mode: Mode
    armed: bool
    landed: bool                                 # the land detector's verdict
    landed_state: LandedState
    taking_off: bool                             # a takeoff (GUIDED or a mission's) is climbing
    orbiting: bool                               # GUIDED flies an orbit
    # the estimate (ENU from the local origin, FLU rates)
    position: Vec3
    velocity: Vec3
    acceleration: Vec3
    euler: Vec3
    rates: Vec3
    attitude_ok: bool
    altitude_ok: bool
    position_ok: bool
    # home
    home: Vec3                                   # lat [deg], lon [deg], alt AMSL [m]
    home_local: Vec3                             # ENU [m] from the local origin
    # battery
    battery_voltage: float
    battery_current: float
    battery_remaining: float                     # [0, 1]
    battery_consumed_mah: float
    battery_cells: int
    # mission progress
    mission_current: int                         # vfc index of the current item, -1 without a mission
    mission_count: int
    mission_state: MissionState
    mission_paused: bool
    mission_target: Vec3 | None                  # the current item's target, ENU [m]
    wp_distance: float                           # estimate to mission_target [m] (0 without one)
    xtrack_error: float                          # estimate from the leg flown [m] (0 without one)
    # setpoints
    target_position: Vec3                        # guidance reference, ENU [m]
    target_velocity: Vec3
    target_acceleration: Vec3
    target_heading: float                        # guidance reference yaw [rad]
    target_euler: Vec3                           # attitude target [rad]
    target_yaw_rate: float
    target_thrust: float                         # total [N]
    # motors
    rotor_commands: Vec4                         # commanded rotor speeds [rad/s]
    # health
    failsafes: tuple[str, ...]
    gps_fix: bool
    prearm_ok: bool
    crashed: bool                                # the controller's crash detector
    fence_enabled: bool
    # pilot input (None: none heard)
    pilot: Sticks | None
    # from the harness
    sensors: SensorReport
    truth: TruthState | None
    # the airframe
    figures: VehicleFigures
