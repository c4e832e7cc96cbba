"""``Vehicle``: the one object the outside (MAVLink bridge, logs, CLI, scripts, tests) talks to.

A narrow command API in the controller's terms (ENU metres, radians, SI) where every command returns a
``CommandResult`` (accepted, denied, unsupported, temporarily rejected, failed), and one read-only
``snapshot()`` per tick (``vfc.snapshot.VehicleSnapshot``). Commands act at the next controller tick.

A vehicle is built from its flight controller and what the harness that runs it injects
(``VehicleHarness``: the tick clock, the true state, the sensors' report, a task table on the tick clock),
so vfc never imports the harness and a bridge or a logger can be driven against any object of this shape.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

from vfc import modes
from vfc.control import fastpath
from vfc.failsafe.px4 import STREAM_PERIOD
from vfc.flight_controller import FlightController
from vfc.mission.items import Fence, Mission, RallyPoints
from vfc.mission.validate import MissionLimits, MissionRejected, validate_mission
from vfc.orbit import OrbitRequest, clamp_request
from vfc.params import ParamRegistry
from vfc.px4_policy import Intention
from vfc.snapshot import SensorReport, TruthState, VehicleFigures, VehicleSnapshot
from vfc.tracking import cross_track_error
from vfc.types import ACCEPTED, CommandResult, Event, Mode, Result, Severity, Sticks

_make_snapshot = VehicleSnapshot._make   # checks the field count

LIMITS = MissionLimits()
"""What a command may ask of the vehicle: the limits a mission is held to (altitude, speed) ..."""
MAX_TARGET_DISTANCE = 100_000.0
"""... and a GUIDED target at most this far from home [m] (far beyond what the presets' batteries fly)."""

_F = TypeVar("_F", bound=Callable[..., Any])


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _changes(method: _F) -> _F:
    """A method that may change the vehicle: the snapshot of this tick is built again on the next read."""

    @functools.wraps(method)
    def wrapper(self: Vehicle, *args: Any, **kwargs: Any) -> Any:
        try:
            return method(self, *args, **kwargs)
        finally:
            self._snapshot = None

    return wrapper  # type: ignore[return-value]


def _no_task(name: str, rate: float, fn: Callable[[int], None]) -> object:
    raise RuntimeError(f"task {name!r}: this vehicle's harness runs no tasks")


@dataclass(frozen=True)
class VehicleHarness:
    """What the harness running a vehicle gives it (all but the clock optional).

    Attributes:
        ticks: the base tick count now (the one clock: simulated time = ticks / tick_rate).
        tick_rate: base ticks per second [Hz].
        truth: the true state now (None: no truth, e.g. on real hardware).
        sensors: which sensors send and their latest samples.
        battery_cells: cells of the pack in series.
        add_task: run ``fn(tick)`` at ``rate`` Hz on the tick clock, among the controller's tasks (after them
            at the same tick); returns a handle for ``remove_task``.
        remove_task: take a task out.
        describe: facts a log records about the harness (physics backend, airframe...).
    """

    ticks: Callable[[], int]
    tick_rate: float
    truth: Callable[[], TruthState] | None = None
    sensors: Callable[[], SensorReport] = SensorReport
    battery_cells: int = 0
    add_task: Callable[[str, float, Callable[[int], None]], object] = _no_task
    remove_task: Callable[[object], None] = lambda task: None
    describe: Callable[[], dict[str, object]] = field(default=dict)


class Vehicle:
    """Command API and per-tick snapshot of one vehicle (see the module docstring).

    Args:
        controller: its flight controller (private from here on: nothing outside reaches it).
        harness: what the harness injects (``VehicleHarness``).
    """

    def __init__(self, controller: FlightController, harness: VehicleHarness) -> None:
        self._fc = controller
        self._harness = harness
        self._ticks = harness.ticks
        self._snapshot: VehicleSnapshot | None = None
        self._snapshot_key: tuple[int, float] = (-1, math.nan)
        model = controller.model
        self._figures = VehicleFigures(model.max_thrust, model.max_rotor_speed, model.mass)
        self._fence_enabled = bool(int(controller.params["FENCE_ENABLE"]))   # kept by _on_param
        controller.listeners.append(self._on_event)
        controller.params.on_change(self._on_param)

    def world_changed(self) -> None:
        """The harness changed what the vehicle's snapshot reports outside the controller's tick (a swarm's
        shared wind, a fault): the next read builds a new snapshot."""
        self._snapshot = None

    # --- clock ---------------------------------------------------------------------------------------------
    @property
    def tick(self) -> int:
        """The base tick count (the harness's clock)."""
        return self._ticks()

    @property
    def tick_rate(self) -> float:
        """Base ticks per second [Hz]."""
        return self._harness.tick_rate

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self._ticks() / self._harness.tick_rate

    @property
    def time_us(self) -> int:
        """Simulated time [us], an integer."""
        return int(self._ticks() * 1_000_000 // self._harness.tick_rate)

    @property
    def params(self) -> ParamRegistry:
        """The parameter registry (read and set parameters here; changes act at the next tick)."""
        return self._fc.params

    # --- state -------------------------------------------------------------------------------------------
    def snapshot(self) -> VehicleSnapshot:
        """The vehicle now: built on the first read of a tick and shared until the next tick or a change
        (a command, an event, a parameter set)."""
        key = (self._ticks(), self._fc.time)
        snap = self._snapshot
        if snap is None or key != self._snapshot_key:
            snap = self._snapshot = self._build(key[0])
            self._snapshot_key = key
        return snap

    status = snapshot   # the older name

    def _build(self, tick: int) -> VehicleSnapshot:
        # Positional, in the field order of VehicleSnapshot (one C call; 48 keyword arguments cost about six
        # times as much: the log builds 20 snapshots per simulated second). tests/unit/test_snapshot_fields.py
        # checks every field against its source by name.
        fc = self._fc
        h = self._harness
        est = fc.est
        pos = est.pos
        ref = fc.guidance.ref
        rp, rv, ra = ref.pos, ref.vel, ref.acc
        t = fc.target
        runner = fc.mission_runner
        target = runner._target
        volt, cur, mah, rem = fc.battery
        rate = h.tick_rate
        truth = h.truth
        failsafes = fc.failsafes
        return _make_snapshot((
            # clock
            tick / rate, int(tick * 1_000_000 // rate), tick,
            # mode and state
            fc.mode, fc.armed, fc.landed, fc.landed_state, fc.taking_off,
            bool(getattr(fc.handler, "orbiting", False)),
            # the estimate
            pos, est.vel, est.acc, est.euler, est.rates, est.attitude_ok, est.altitude_ok, est.position_ok,
            # home
            fc.home_geo, fc.home_local,
            # battery
            volt, cur, rem, mah, h.battery_cells,
            # mission progress
            runner.current, len(fc.mission.items), runner.executor.state, runner.paused, target,
            math.dist(pos, target) if target is not None else 0.0,
            cross_track_error(fc),
            # setpoints
            (rp[0], rp[1], rp[2]), (rv[0], rv[1], rv[2]), (ra[0], ra[1], ra[2]), ref.yaw,
            (t.roll, t.pitch, t.yaw), t.yaw_rate, t.thrust,
            # motors
            fc.rotor_commands,
            # health
            tuple(sorted(failsafes)) if failsafes else (), fc.gps_fix, not fc.prearm_failures(), fc.crashed,
            self._fence_enabled,
            # pilot input
            fc.pilot,
            # from the harness
            h.sensors(), truth() if truth is not None else None,
            # the airframe
            self._figures))

    def _on_event(self, ev: Event) -> None:
        self._snapshot = None

    def _on_param(self, name: str, old: float, new: float) -> None:
        self._snapshot = None
        if name == "FENCE_ENABLE":
            self._fence_enabled = bool(int(new))

    @property
    def mission(self) -> Mission:
        """The mission installed (``Mission.items`` empty without one)."""
        return self._fc.mission

    @property
    def fence(self) -> Fence | None:
        """The geofence zones installed (None: none)."""
        return self._fc.fence

    @property
    def takeoff_altitude_default(self) -> float:
        """The altitude a takeoff without one climbs to [m above home] (PILOT_TKOFF_ALT)."""
        return self._fc.cfg.takeoff_alt_default

    @property
    def gcs_link_lost(self) -> bool:
        """Whether the ground-station link is declared lost (``set_gcs_link_lost``)."""
        return self._fc.gcs_link_lost

    def prearm_failures(self) -> list[str]:
        """Why the vehicle may not arm now (empty: it may)."""
        return self._fc.prearm_failures()

    def global_from_local(self, pos: tuple[float, float, float]) -> tuple[float, float, float]:
        """Latitude, longitude [deg] and altitude AMSL [m] of an ENU position."""
        return self._fc.global_from_local(pos)

    def local_from_global(self, lat: float, lon: float, alt_rel_home: float) -> tuple[float, float, float]:
        """ENU position [m] of a latitude/longitude [deg] at an altitude above home [m]."""
        return self._fc.local_from_global(lat, lon, alt_rel_home)

    def describe(self) -> dict[str, object]:
        """Facts a log records: the attitude loop's backend and what the harness says of itself."""
        backend = "c" if fastpath.available() and self._fc.use_fastpath else "python"
        return {"attitude_backend": backend, **self._harness.describe()}

    # --- events and tasks ----------------------------------------------------------------------------------
    def add_listener(self, fn: Callable[[Event], None]) -> None:
        """Call ``fn(event)`` for every event from now on (mode changes, arming, failsafes, mission...)."""
        self._fc.listeners.append(fn)

    def remove_listener(self, fn: Callable[[Event], None]) -> None:
        """Stop calling ``fn`` (nothing when it is not listening)."""
        if fn in self._fc.listeners:
            self._fc.listeners.remove(fn)

    def add_task(self, name: str, rate: float, fn: Callable[[int], None]) -> object:
        """Run ``fn(tick)`` at ``rate`` Hz of simulated time, after the controller's tasks of the tick."""
        return self._harness.add_task(name, rate, fn)

    def remove_task(self, task: object) -> None:
        """Take out a task ``add_task`` returned."""
        self._harness.remove_task(task)

    @_changes
    def report(self, severity: Severity, text: str, kind: str = "info") -> None:
        """Raise an event from outside (a signing change, dropped frames): listeners and the log hear it."""
        self._fc.emit(severity, text, kind)

    @_changes
    def set_gcs_link_watched(self) -> None:
        """The ground-station link is watched outside (a MAVLink bridge on wall time): the GCS failsafe
        follows ``set_gcs_link_lost`` instead of counting simulated time since ``gcs_heartbeat``."""
        self._fc.gcs_link_external = True

    def set_gcs_link_lost(self, lost: bool) -> None:
        """Declare the ground-station link lost (True) or back (False)."""
        if lost != self._fc.gcs_link_lost:
            self._fc.gcs_link_lost = lost
            self._snapshot = None

    @_changes
    def set_takeoff_on_setpoint(self, on: bool) -> None:
        """A GUIDED position target above the ground takes off towards it (PX4's OFFBOARD) when on;
        ArduCopter needs a takeoff first."""
        self._fc.takeoff_on_setpoint = on

    @_changes
    def hold_position_here(self) -> None:
        """Stop where the vehicle is, smoothly (the reference starts on it), and hold."""
        self._fc.hold_position_here()

    @_changes
    def set_fence(self, fence: Fence | None) -> CommandResult:
        """Install geofence zones (None or no zones: no fence)."""
        self._fc.fence = fence if fence is not None and fence.zones else None
        return ACCEPTED

    @_changes
    def clear_mission(self) -> CommandResult:
        """Remove the mission."""
        return self._fc.set_mission(Mission(items=()))

    # --- the MAVLink link (its wall clock; the PX4 link failsafes of vfc.failsafe.px4 count it) ----------
    def link_round(self, now: float) -> None:
        """The link's wall clock [s] at a bridge round."""
        self._fc.link.time = now

    def setpoint_heard(self, now: float) -> None:
        """A position, velocity or attitude setpoint arrived at wall time ``now`` (flown or not)."""
        self._fc.link.last_setpoint = now

    def pilot_heard(self, now: float) -> None:
        """Pilot input (MANUAL_CONTROL, RC override) arrived at wall time ``now``."""
        self._fc.link.last_pilot = now

    def setpoints_streaming(self, now: float) -> bool:
        """Setpoints arrive above 2 Hz at wall time ``now`` (PX4 enters OFFBOARD only then)."""
        return now - self._fc.link.last_setpoint <= STREAM_PERIOD

    @property
    def offboard(self) -> bool:
        """Setpoints fly the vehicle (PX4's OFFBOARD, in GUIDED)."""
        return self._fc.link.offboard

    def set_offboard(self, on: bool) -> None:
        """Enter (True) or leave OFFBOARD: whether setpoints fly the vehicle."""
        self._fc.link.offboard = on

    # --- PX4's user mode intention (vfc.px4_policy) -------------------------------------------------------
    def intend_mode(self, mode: Mode, offboard: bool = False) -> None:
        """The user chose ``mode`` (with setpoints flying it: OFFBOARD); a PX4-flavoured vehicle returns to it
        after a disarm. Nothing for other flavours."""
        if self._fc.habits is not None:
            self._fc.habits.intend(Intention(mode, offboard))

    @property
    def intention_restores(self) -> int:
        """How often a PX4-flavoured vehicle has returned to the chosen mode after a disarm (0 for others)."""
        return self._fc.habits.restores if self._fc.habits is not None else 0

    # --- commands ----------------------------------------------------------------------------------------
    @_changes
    def arm(self, force: bool = False) -> CommandResult:
        """Arm (pre-arm checks unless ``force``)."""
        return self._fc.arm(force)

    @_changes
    def disarm(self, force: bool = False) -> CommandResult:
        """Disarm (in the air only with ``force``)."""
        return self._fc.disarm(force)

    @_changes
    def set_mode(self, mode: Mode) -> CommandResult:
        """Switch flight mode (a PX4-flavoured vehicle may refuse it first: ``vfc.px4_policy``)."""
        fc = self._fc
        habits = fc.habits
        if habits is not None:
            refused = habits.refuses(fc, mode)
            if refused is not None:
                return refused
        r = fc.set_mode(mode)
        if r.ok and habits is not None:
            habits.mode_chosen()
        return r

    @_changes
    def takeoff(self, altitude: float) -> CommandResult:
        """Take off to ``altitude`` metres above home (GUIDED only, as ArduCopter)."""
        fc = self._fc
        if fc.mode is not Mode.GUIDED:
            return CommandResult(Result.DENIED, f"takeoff needs GUIDED mode (mode is {fc.mode.value})")
        if not _finite(altitude) or altitude <= 0:
            return CommandResult(Result.DENIED, f"takeoff altitude {altitude} must be > 0")
        return fc.start_takeoff(altitude)

    @_changes
    def land(self) -> CommandResult:
        """Land here (LAND mode)."""
        return self._fc.set_mode(Mode.LAND)

    @_changes
    def return_to_launch(self) -> CommandResult:
        """Return home and land (RTL mode)."""
        return self._fc.set_mode(Mode.RTL)

    def _guided(self) -> modes.Guided | None:
        h = self._fc.handler
        return h if isinstance(h, modes.Guided) else None

    @_changes
    def goto(self, position: tuple[float, float, float], yaw: float | None = None) -> CommandResult:
        """GUIDED: fly to ``position`` (ENU, m from the local origin); ``yaw`` [rad ENU] optional."""
        g = self._guided()
        if g is None:
            return CommandResult(Result.DENIED, "needs GUIDED mode")
        if not _finite(*position) or (yaw is not None and not _finite(yaw)):
            return CommandResult(Result.DENIED, "position target not finite")
        why = self._out_of_reach("target", position)
        if why is not None:
            return CommandResult(Result.DENIED, why)
        return g.goto(position, yaw)

    def _out_of_reach(self, what: str, position: tuple[float, float, float]) -> str | None:
        """Why ``position`` (ENU) is too far from home (``MAX_TARGET_DISTANCE``) or above or below it
        (``LIMITS.max_altitude``) for a command; None when it is within reach."""
        hx, hy, hz = self._fc.home_local
        distance, height = math.hypot(position[0] - hx, position[1] - hy), position[2] - hz
        if distance > MAX_TARGET_DISTANCE:
            return f"{what} {distance:.4g} m from home, beyond the {MAX_TARGET_DISTANCE:g} m limit"
        if abs(height) > LIMITS.max_altitude:
            return f"{what} {height:.4g} m above home, outside +-{LIMITS.max_altitude:g} m"
        return None

    @_changes
    def goto_global(self, lat: float, lon: float, alt_rel_home: float,
                    yaw: float | None = None) -> CommandResult:
        """GUIDED: fly to a latitude/longitude [deg] at an altitude above home [m]."""
        if not _finite(lat, lon, alt_rel_home) or not (-90 <= lat <= 90 and -180 <= lon <= 180):
            return CommandResult(Result.DENIED, f"invalid target {lat}, {lon}, {alt_rel_home}")
        return self.goto(self._fc.local_from_global(lat, lon, alt_rel_home), yaw)

    @_changes
    def set_velocity(self, velocity: tuple[float, float, float], yaw: float | None = None,
                     yaw_rate: float | None = None) -> CommandResult:
        """GUIDED: fly at ``velocity`` (ENU, m/s) for 3 s unless refreshed."""
        g = self._guided()
        if g is None:
            return CommandResult(Result.DENIED, "needs GUIDED mode")
        if not _finite(*velocity) or not _finite(*(v for v in (yaw, yaw_rate) if v is not None)):
            return CommandResult(Result.DENIED, "velocity target not finite")
        speed = math.sqrt(sum(v * v for v in velocity))
        if speed > LIMITS.max_speed:
            return CommandResult(Result.DENIED, f"velocity target {speed:.4g} m/s, above the "
                                                f"{LIMITS.max_speed:g} m/s limit")
        return g.velocity(velocity, yaw, yaw_rate)

    @_changes
    def orbit(self, req: OrbitRequest, max_radius: float) -> CommandResult:
        """GUIDED: fly PX4's Orbit (vfc.orbit), the radius at most ``max_radius`` [m]."""
        g = self._guided()
        if g is None:
            return CommandResult(Result.DENIED, "needs GUIDED mode")
        if not _finite(*req.center, req.radius, req.speed) or req.radius == 0:
            return CommandResult(Result.DENIED, "orbit centre, radius or speed not finite (or radius 0)")
        why = self._out_of_reach("orbit centre", req.center)
        if why is not None:
            return CommandResult(Result.DENIED, why)
        return g.start_orbit(clamp_request(req, max_radius))

    @_changes
    def set_attitude(self, roll: float, pitch: float, yaw: float, thrust_fraction: float) -> CommandResult:
        """GUIDED: fly given angles [rad] and thrust fraction [0, 1] for 1 s unless refreshed."""
        g = self._guided()
        if g is None:
            return CommandResult(Result.DENIED, "needs GUIDED mode")
        if not _finite(roll, pitch, yaw, thrust_fraction) or not 0.0 <= thrust_fraction <= 1.0:
            return CommandResult(Result.DENIED, "attitude target not finite or thrust outside [0, 1]")
        return g.attitude(roll, pitch, yaw, thrust_fraction)

    @_changes
    def set_sticks(self, sticks: Sticks) -> CommandResult:
        """Pilot input (roll, pitch, yaw in [-1, 1], throttle in [0, 1])."""
        vals = (sticks.roll, sticks.pitch, sticks.yaw, sticks.throttle)
        if not _finite(*vals) or not all(-1.0 <= v <= 1.0 for v in vals) or sticks.throttle < 0.0:
            return CommandResult(Result.DENIED, "stick values outside their range")
        self._fc.set_sticks(sticks)
        return ACCEPTED

    @_changes
    def set_rc_channels(self, pwms: Sequence[int]) -> CommandResult:
        """RC channels 1.. from a ground station (RC_CHANNELS_OVERRIDE): a PWM in 800..2200 overrides its
        channel (0 and 65535 do not). The channels RCMAP_* names make the sticks (``vfc.rc_input``), channel
        FLTMODE_CH is the mode switch. DENIED when no channel is overridden."""
        fc = self._fc
        if not any(800 <= pwm <= 2200 for pwm in pwms):
            return CommandResult(Result.DENIED, "no channel overridden")
        fc.rc.override(pwms, fc.time)
        sticks = fc.rc.sticks(fc.params, fc.pilot or Sticks(throttle=0.0), fc.time)
        if sticks is not None:
            fc.set_sticks(sticks)
        return ACCEPTED

    @_changes
    def set_speed(self, speed: float, kind: int = 1) -> CommandResult:
        """Change the speed of waypoint legs [m/s] (DO_CHANGE_SPEED): horizontal (``kind`` 0 or 1), climb (2)
        or descent (3); -2 restores the parameter's speed. At most the speed a mission's DO_CHANGE_SPEED may
        ask for (``MissionLimits.max_speed``)."""
        top = LIMITS.max_speed
        if speed != -2.0 and (not _finite(speed) or not 0 < speed <= top):
            return CommandResult(Result.DENIED, f"speed {speed:g} m/s must be in (0, {top:g}]")
        self._fc.mission_runner.change_speed(kind, speed)
        return ACCEPTED

    @_changes
    def set_yaw(self, heading: float | None, rate: float = 0.0) -> CommandResult:
        """Turn to ``heading`` [rad ENU] (CONDITION_YAW) in position modes."""
        if heading is not None and not _finite(heading):
            return CommandResult(Result.DENIED, "heading not finite")
        if self._fc.landed:
            return CommandResult(Result.TEMPORARILY_REJECTED, "not flying")
        self._fc.guidance.face(heading, rate)
        return ACCEPTED

    @_changes
    def set_home(self, lat: float | None = None, lon: float | None = None,
                 alt_amsl: float | None = None) -> CommandResult:
        """Set home to the current position (no arguments) or to a location within reach of the current home
        (as a GUIDED target must be)."""
        fc = self._fc
        if lat is None or lon is None or alt_amsl is None:
            fc.home_local = fc.est.pos
        else:
            if not _finite(lat, lon, alt_amsl) or not (-90 <= lat <= 90 and -180 <= lon <= 180):
                return CommandResult(Result.DENIED, "invalid home location")
            home = fc.local_from_global(lat, lon, alt_amsl - fc.origin.alt_m)
            why = self._out_of_reach("new home", home)
            if why is not None:
                return CommandResult(Result.DENIED, why)
            fc.home_local = home
        fc.home_geo = fc.global_from_local(fc.home_local)
        return ACCEPTED

    @_changes
    def upload_mission(self, mission: Mission) -> CommandResult:
        """Validate and install a mission; an invalid one is refused and the current mission kept."""
        try:
            validate_mission(mission)
        except MissionRejected as err:
            return CommandResult(Result.DENIED, str(err))
        return self._fc.set_mission(mission)

    @_changes
    def set_rally_points(self, rally: RallyPoints) -> CommandResult:
        """Install the rally points RTL may return to instead of home (RALLY_LIMIT_KM, RALLY_INCL_HOME); none
        clears them. Each (lat, lon [deg], alt above home [m]) must be within reach of home, as a GUIDED
        target; otherwise all are refused and the previous ones kept."""
        for k, (lat, lon, alt) in enumerate(rally.points):
            if not _finite(lat, lon, alt) or not (-90 <= lat <= 90 and -180 <= lon <= 180):
                return CommandResult(Result.DENIED, f"rally point {k}: invalid location {lat}, {lon}, {alt}")
            why = self._out_of_reach(f"rally point {k}", self._fc.local_from_global(lat, lon, alt))
            if why is not None:
                return CommandResult(Result.DENIED, why)
        self._fc.rally = rally
        return ACCEPTED

    @_changes
    def start_mission(self, first: int = 0) -> CommandResult:
        """Start the mission at item ``first`` in AUTO (MISSION_START)."""
        fc = self._fc
        if not fc.mission.items:
            return CommandResult(Result.DENIED, "no mission")
        if not 0 <= first < len(fc.mission.items):
            return CommandResult(Result.DENIED, f"item {first} out of range")
        fc.mission_runner.set_current(first)
        return fc.set_mode(Mode.AUTO)

    @_changes
    def resume_mission(self) -> CommandResult:
        """MISSION_START as ArduCopter's: switch to AUTO and start the mission, or resume it where it
        stopped (from the first item once it was complete)."""
        fc = self._fc
        r = fc.set_mode(Mode.AUTO)
        if r.ok and not fc.mission_runner.running:
            fc.mission_runner.start()
        return r

    @_changes
    def pause(self) -> CommandResult:
        """Stop on the track and hold (AUTO on the way to a waypoint, GUIDED); DO_PAUSE_CONTINUE 0."""
        return self._fc.handler.pause()

    @_changes
    def resume(self) -> CommandResult:
        """Carry on after ``pause``; DO_PAUSE_CONTINUE 1."""
        return self._fc.handler.resume()

    @_changes
    def set_mission_current(self, index: int) -> CommandResult:
        """Make mission item ``index`` current."""
        if not self._fc.mission_runner.set_current(index):
            return CommandResult(Result.DENIED, f"no mission item {index}")
        return ACCEPTED

    @_changes
    def gcs_heartbeat(self) -> None:
        """A ground-station heartbeat arrived (feeds the FS_GCS_ENABLE failsafe)."""
        self._fc.gcs_heartbeat()
