"""``Vehicle``: the one object the outside (MAVLink bridge, CLI, scripts, tests) talks to.

A narrow command API in the controller's terms (ENU metres, radians, SI) where every command returns a
``CommandResult`` (accepted, denied, unsupported, temporarily rejected, failed), and a read-only
``status()`` snapshot. Commands act at the next controller tick.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

from vfc import modes
from vfc.mission.items import Mission, RallyPoints
from vfc.mission.validate import MissionLimits, MissionRejected, validate_mission
from vfc.orbit import OrbitRequest, clamp_request
from vfc.types import ACCEPTED, CommandResult, Mode, Result, Sticks, VehicleStatus

if TYPE_CHECKING:
    from vfc.sitl import Simulation

LIMITS = MissionLimits()
"""What a command may ask of the vehicle: the limits a mission is held to (altitude, speed) ..."""
MAX_TARGET_DISTANCE = 100_000.0
"""... and a GUIDED target at most this far from home [m] (far beyond what the presets' batteries fly)."""


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


class Vehicle:
    """Command API and status of one simulated vehicle."""

    def __init__(self, sim: Simulation) -> None:
        self._sim = sim
        self.fc = sim.fc

    # --- state -------------------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self._sim.time

    @property
    def params(self):
        """The parameter registry (read and set parameters here; changes act at the next tick)."""
        return self._sim.params

    def status(self) -> VehicleStatus:
        """A snapshot of the vehicle as its controller knows it."""
        fc = self.fc
        est = fc.est
        ref = fc.guidance.ref
        t = fc.target
        runner = fc.mission_runner
        target = runner._target
        wp_dist = math.dist(est.pos, target) if target is not None else 0.0
        xtrack = fc.guidance.leg.cross_track_error(est.pos) if fc.guidance.leg is not None else 0.0
        volt, cur, mah, rem = fc.battery
        return VehicleStatus(
            time=self._sim.time, mode=fc.mode, armed=fc.armed, landed_state=fc.landed_state,
            position=est.pos, velocity=est.vel, euler=est.euler, rates=est.rates, home=fc.home_geo,
            battery_voltage=volt, battery_current=cur, battery_remaining=rem, battery_consumed_mah=mah,
            mission_current=runner.current, mission_count=len(fc.mission.items),
            target_position=tuple(ref.pos), target_velocity=tuple(ref.vel),
            target_euler=(t.roll, t.pitch, t.yaw), target_thrust=t.thrust,
            rotor_commands=fc.rotor_commands, failsafes=tuple(sorted(fc.failsafes)), gps_fix=fc.gps_fix,
            prearm_ok=not fc.prearm_failures(), crashed=fc.crashed, wp_distance=wp_dist, xtrack_error=xtrack)

    # --- commands ----------------------------------------------------------------------------------------
    def arm(self, force: bool = False) -> CommandResult:
        """Arm (pre-arm checks unless ``force``)."""
        return self.fc.arm(force)

    def disarm(self, force: bool = False) -> CommandResult:
        """Disarm (in the air only with ``force``)."""
        return self.fc.disarm(force)

    def set_mode(self, mode: Mode) -> CommandResult:
        """Switch flight mode."""
        return self.fc.set_mode(mode)

    def takeoff(self, altitude: float) -> CommandResult:
        """Take off to ``altitude`` metres above home (GUIDED only, as ArduCopter)."""
        fc = self.fc
        if fc.mode is not Mode.GUIDED:
            return CommandResult(Result.DENIED, f"takeoff needs GUIDED mode (mode is {fc.mode.value})")
        if not _finite(altitude) or altitude <= 0:
            return CommandResult(Result.DENIED, f"takeoff altitude {altitude} must be > 0")
        return fc.start_takeoff(altitude)

    def land(self) -> CommandResult:
        """Land here (LAND mode)."""
        return self.fc.set_mode(Mode.LAND)

    def return_to_launch(self) -> CommandResult:
        """Return home and land (RTL mode)."""
        return self.fc.set_mode(Mode.RTL)

    def _guided(self) -> modes.Guided | None:
        h = self.fc.handler
        return h if isinstance(h, modes.Guided) else None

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
        hx, hy, hz = self.fc.home_local
        distance, height = math.hypot(position[0] - hx, position[1] - hy), position[2] - hz
        if distance > MAX_TARGET_DISTANCE:
            return f"{what} {distance:.4g} m from home, beyond the {MAX_TARGET_DISTANCE:g} m limit"
        if abs(height) > LIMITS.max_altitude:
            return f"{what} {height:.4g} m above home, outside +-{LIMITS.max_altitude:g} m"
        return None

    def goto_global(self, lat: float, lon: float, alt_rel_home: float,
                    yaw: float | None = None) -> CommandResult:
        """GUIDED: fly to a latitude/longitude [deg] at an altitude above home [m]."""
        if not _finite(lat, lon, alt_rel_home) or not (-90 <= lat <= 90 and -180 <= lon <= 180):
            return CommandResult(Result.DENIED, f"invalid target {lat}, {lon}, {alt_rel_home}")
        return self.goto(self.fc.local_from_global(lat, lon, alt_rel_home), yaw)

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

    def set_attitude(self, roll: float, pitch: float, yaw: float, thrust_fraction: float) -> CommandResult:
        """GUIDED: fly given angles [rad] and thrust fraction [0, 1] for 1 s unless refreshed."""
        g = self._guided()
        if g is None:
            return CommandResult(Result.DENIED, "needs GUIDED mode")
        if not _finite(roll, pitch, yaw, thrust_fraction) or not 0.0 <= thrust_fraction <= 1.0:
            return CommandResult(Result.DENIED, "attitude target not finite or thrust outside [0, 1]")
        return g.attitude(roll, pitch, yaw, thrust_fraction)

    def set_sticks(self, sticks: Sticks) -> CommandResult:
        """Pilot input (roll, pitch, yaw in [-1, 1], throttle in [0, 1])."""
        vals = (sticks.roll, sticks.pitch, sticks.yaw, sticks.throttle)
        if not _finite(*vals) or not all(-1.0 <= v <= 1.0 for v in vals) or sticks.throttle < 0.0:
            return CommandResult(Result.DENIED, "stick values outside their range")
        self.fc.set_sticks(sticks)
        return ACCEPTED

    def set_rc_channels(self, pwms: Sequence[int]) -> CommandResult:
        """RC channels 1.. from a ground station (RC_CHANNELS_OVERRIDE): a PWM in 800..2200 overrides its
        channel (0 and 65535 do not). The channels RCMAP_* names make the sticks (``vfc.rc_input``), channel
        FLTMODE_CH is the mode switch. DENIED when no channel is overridden."""
        fc = self.fc
        if not any(800 <= pwm <= 2200 for pwm in pwms):
            return CommandResult(Result.DENIED, "no channel overridden")
        fc.rc.override(pwms, fc.time)
        sticks = fc.rc.sticks(fc.params, fc.pilot or Sticks(throttle=0.0), fc.time)
        if sticks is not None:
            fc.set_sticks(sticks)
        return ACCEPTED

    def set_speed(self, speed: float, kind: int = 1) -> CommandResult:
        """Change the speed of waypoint legs [m/s] (DO_CHANGE_SPEED): horizontal (``kind`` 0 or 1), climb (2)
        or descent (3); -2 restores the parameter's speed. At most the speed a mission's DO_CHANGE_SPEED may
        ask for (``MissionLimits.max_speed``)."""
        top = LIMITS.max_speed
        if speed != -2.0 and (not _finite(speed) or not 0 < speed <= top):
            return CommandResult(Result.DENIED, f"speed {speed:g} m/s must be in (0, {top:g}]")
        self.fc.mission_runner.change_speed(kind, speed)
        return ACCEPTED

    def set_yaw(self, heading: float | None, rate: float = 0.0) -> CommandResult:
        """Turn to ``heading`` [rad ENU] (CONDITION_YAW) in position modes."""
        if heading is not None and not _finite(heading):
            return CommandResult(Result.DENIED, "heading not finite")
        if self.fc.landed:
            return CommandResult(Result.TEMPORARILY_REJECTED, "not flying")
        self.fc.guidance.face(heading, rate)
        return ACCEPTED

    def set_home(self, lat: float | None = None, lon: float | None = None,
                 alt_amsl: float | None = None) -> CommandResult:
        """Set home to the current position (no arguments) or to a location within reach of the current home
        (as a GUIDED target must be)."""
        fc = self.fc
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

    def upload_mission(self, mission: Mission) -> CommandResult:
        """Validate and install a mission; an invalid one is refused and the current mission kept."""
        try:
            validate_mission(mission)
        except MissionRejected as err:
            return CommandResult(Result.DENIED, str(err))
        return self.fc.set_mission(mission)

    def set_rally_points(self, rally: RallyPoints) -> CommandResult:
        """Install the rally points RTL may return to instead of home (RALLY_LIMIT_KM, RALLY_INCL_HOME); none
        clears them. Each (lat, lon [deg], alt above home [m]) must be within reach of home, as a GUIDED
        target; otherwise all are refused and the previous ones kept."""
        for k, (lat, lon, alt) in enumerate(rally.points):
            if not _finite(lat, lon, alt) or not (-90 <= lat <= 90 and -180 <= lon <= 180):
                return CommandResult(Result.DENIED, f"rally point {k}: invalid location {lat}, {lon}, {alt}")
            why = self._out_of_reach(f"rally point {k}", self.fc.local_from_global(lat, lon, alt))
            if why is not None:
                return CommandResult(Result.DENIED, why)
        self.fc.rally = rally
        return ACCEPTED

    def start_mission(self, first: int = 0) -> CommandResult:
        """Start the mission at item ``first`` in AUTO (MISSION_START)."""
        fc = self.fc
        if not fc.mission.items:
            return CommandResult(Result.DENIED, "no mission")
        if not 0 <= first < len(fc.mission.items):
            return CommandResult(Result.DENIED, f"item {first} out of range")
        fc.mission_runner.set_current(first)
        return fc.set_mode(Mode.AUTO)

    def resume_mission(self) -> CommandResult:
        """MISSION_START as ArduCopter's: switch to AUTO and start the mission, or resume it where it
        stopped (from the first item once it was complete)."""
        fc = self.fc
        r = fc.set_mode(Mode.AUTO)
        if r.ok and not fc.mission_runner.running:
            fc.mission_runner.start()
        return r

    def pause(self) -> CommandResult:
        """Stop on the track and hold (AUTO on the way to a waypoint, GUIDED); DO_PAUSE_CONTINUE 0."""
        return self.fc.handler.pause()

    def resume(self) -> CommandResult:
        """Carry on after ``pause``; DO_PAUSE_CONTINUE 1."""
        return self.fc.handler.resume()

    def set_mission_current(self, index: int) -> CommandResult:
        """Make mission item ``index`` current."""
        if not self.fc.mission_runner.set_current(index):
            return CommandResult(Result.DENIED, f"no mission item {index}")
        return ACCEPTED

    def gcs_heartbeat(self) -> None:
        """A ground-station heartbeat arrived (feeds the FS_GCS_ENABLE failsafe)."""
        self.fc.gcs_heartbeat()
