"""The flight controller: the attitude loop, the navigation loop, modes, arming, land detection, failsafes.

Sees only its estimate (``NavEstimate``), battery readings, pilot sticks and commands; outputs rotor speed
commands. Pure: no clock of its own (the scheduler calls it with simulated time), no I/O. The loops:

* ``attitude_update`` (400 Hz): attitude PD (Luukkonen eq. (23)) on the attitude target, then allocation
  (eq. (24)) to rotor speeds; idle rotors on the ground, stopped rotors when disarmed.
* ``policy_update`` (50 Hz, before the attitude loop): the flavour's link failsafes and habits (PX4's).
* ``navigation_update`` (50 Hz): the mode's guidance, position control
  (eq. (25)-(27), (29)), land detection, auto-disarm, mission progress.
* ``failsafe_update`` (10 Hz): ground-station loss, battery, geofence, position loss, crash.

Positions are ENU metres from the local origin (the home at boot); ``home_local`` is where home is now.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from sim.geodesy import Home, LocalTangentPlane
from sim.rotation import wrap_pi
from vfc.config import ControlConfig
from vfc.control import fastpath
from vfc.control.allocation import Allocator
from vfc.control.attitude import attitude_torques, euler_rates
from vfc.control.model import VehicleModel
from vfc.control.position import PositionController, altitude_thrust
from vfc.failsafe import FailsafeSettings, link_policy_for, policy_for, react
from vfc.guidance import Guidance
from vfc.mission.items import Fence, Mission, RallyPoints
from vfc.mission.runner import MissionRunner
from vfc.modes import MODE_TABLE
from vfc.params import ParamRegistry
from vfc.px4_policy import Px4Policy
from vfc.rc_input import MODE_FROM_NUMBER, RcInput
from vfc.types import (
    ACCEPTED,
    ARMABLE_MODES,
    AttitudeTarget,
    CommandResult,
    Event,
    Flavour,
    LandedState,
    Mode,
    NavEstimate,
    Result,
    Severity,
    Sticks,
)

# ARMING_CHECK bits (libraries/AP_Arming/AP_Arming.h, ArmingChecks) of the checks vfc has.
ARMING_CHECK_ALL, ARMING_CHECK_BARO, ARMING_CHECK_GPS, ARMING_CHECK_INS, ARMING_CHECK_BATTERY = 1, 2, 8, 16, 256
LAND_DETECT_TIME = 1.0        # s the landed condition must hold (ArduCopter LAND_DETECTOR_TRIGGER_SEC)
CRASH_ANGLE_ERROR = math.radians(30.0)
CRASH_TIME = 2.0
CRASH_THRUST_FRACTION = 0.98  # of the thrust limit: the thrust demand is saturated
CRASH_STILL_SPEED = 0.5       # m/s: below it the vehicle is not moving
DISARMED_MOVING_SPEED = 1.0   # m/s: a disarmed vehicle moving faster is not landed


class FlightController:
    """The onboard controller of one quadcopter (see the module docstring).

    Args:
        model: what the controller assumes about the airframe.
        params: the parameter registry (built from ``vfc.param_specs.ALL`` plus others).
        home: the boot home (the local origin): latitude, longitude [deg], altitude AMSL [m].
        navigation_rate: navigation loop rate [Hz] (the attitude loop takes no fixed step: it runs on each
            estimate it is given).
        flavour: whose failsafes (``vfc.failsafe.TABLES``) and habits the vehicle has.
    """

    def __init__(self, model: VehicleModel, params: ParamRegistry, home: Home,
                 navigation_rate: float = 50.0, flavour: Flavour = Flavour.ARDUPILOT) -> None:
        self.model = model
        self.params = params
        self.flavour = Flavour(flavour)
        self.origin = home
        self.ltp = LocalTangentPlane(home)
        self.home_geo = (home.lat_deg, home.lon_deg, home.alt_m)
        self.home_local = (0.0, 0.0, 0.0)
        self.navigation_dt = 1.0 / navigation_rate
        self.cfg = ControlConfig.from_params(params, model)
        self.allocator = Allocator(model)
        self._alloc_version = -1
        self._fast_law: fastpath.AttitudeLaw | None = None
        self.position_control = PositionController(self.cfg.position_gains, self.cfg.limits, model.mass,
                                                   model.gravity, model.drag)
        self.guidance = Guidance(self.cfg.wp_limits, self.cfg.yaw_slew)
        self.use_fastpath = True   # False: the attitude, position and leg laws run in Python only (the reference)
        self.time = 0.0
        # No estimate until the first attitude tick brings one: nothing healthy, so nothing arms before.
        self.est = NavEstimate(attitude_ok=False, altitude_ok=False, position_ok=False)
        self.armed = False
        self.landed = True
        self.landed_state = LandedState.ON_GROUND
        self.taking_off = False
        self.takeoff_alt = 0.0
        # A GUIDED position target above the ground takes off towards it (PX4's OFFBOARD); ArduCopter
        # needs a takeoff first.
        self.takeoff_on_setpoint = self.flavour is Flavour.PX4
        self.pilot: Sticks | None = None
        self.rc = RcInput()   # RC_CHANNELS_OVERRIDE channels and the FLTMODE_CH mode switch
        self.target = AttitudeTarget(0.0, 0.0, 0.0, 0.0, 0.0)
        self.rotor_commands = (0.0, 0.0, 0.0, 0.0)
        self.listeners: list[Callable[[Event], None]] = []
        self.mission = Mission(items=(), home=None)
        self.mission_runner = MissionRunner(self)
        # PX4 takes off first when a mission started on the ground has no takeoff item.
        self.mission_runner.takeoff_if_missing = self.flavour is Flavour.PX4
        self.failsafes: set[str] = set()
        self.fence: Fence | None = None     # inclusion/exclusion zones (FENCE_TYPE bit 4)
        self.rally = RallyPoints()          # where RTL may return to instead of home (RALLY_*)
        self.failsafe_policy = policy_for(self.flavour)
        self.link_policy = link_policy_for(self.flavour)   # PX4's setpoint and pilot loss (navigation rate)
        self.habits = Px4Policy() if self.flavour is Flavour.PX4 else None   # PX4's boot, mission habits
        self._failsafe_settings = FailsafeSettings.from_params(params)
        self.link = react.LinkState()       # what the MAVLink link reports (setpoints, pilot input, OFFBOARD)
        self.battery = (0.0, 0.0, 0.0, 1.0)  # voltage [V], current [A], consumed [mAh], remaining [0, 1]
        self.gps_fix = True
        self.gcs_last_heartbeat: float | None = None
        # When a MAVLink bridge watches the link (on wall time), it sets gcs_link_external and reports loss
        # through gcs_link_lost; otherwise FS_GCS_TIMEOUT counts simulated time since gcs_heartbeat().
        self.gcs_link_external = False
        self.gcs_link_lost = False
        self.crashed = False
        self._mode_table = MODE_TABLE
        self.mode = Mode.STABILIZE
        self.handler = self._mode_table[Mode.STABILIZE](self)
        self._landed_timer = 0.0
        self._disarm_timer = 0.0
        self._crash_timer = 0.0
        self._yaw_manual = 0.0
        self._hover_thrust = model.hover_thrust
        self.params.on_change(self._on_param_change)
        # A value outside a parameter's documented range (ArduPilot's PARAM_SET takes one) must still give a
        # configuration the controller can fly with: refused otherwise.
        self.params.validators.append(self._check_params)

    @property
    def use_fastpath(self) -> bool:
        """Whether the attitude loop, the position controller and the guidance's legs use their compiled
        laws (``vfc._fastpath``, when built); False: the Python laws only, the reference they are checked
        against."""
        return self._use_fastpath

    @use_fastpath.setter
    def use_fastpath(self, on: bool) -> None:
        self._use_fastpath = on
        self.position_control.use_fastpath = on
        self.guidance.use_fastpath = on

    # --- events -----------------------------------------------------------------------------------------
    def emit(self, severity: Severity, text: str, kind: str = "info", index: int = -1) -> None:
        """Record an event (a STATUSTEXT on the wire, a ``/events`` entry in the log)."""
        ev = Event(self.time, severity, text, kind, index)
        for fn in self.listeners:
            fn(ev)

    def _on_param_change(self, name: str, old: float, new: float) -> None:
        self.emit(Severity.INFO, f"Param {name} set to {new:g}", "param")

    def _check_params(self, params: ParamRegistry) -> None:
        """ValueError unless ``params`` make a configuration and rotor range this controller can fly with."""
        cfg = ControlConfig.from_params(params, self.model)
        wmax = self.model.max_rotor_speed
        if not 0.0 <= max(cfg.spin_min * wmax, self.model.min_rotor_speed) < wmax:
            raise ValueError(f"MOT_SPIN_MIN {cfg.spin_min:g} leaves no rotor speed range")

    def _refresh_config(self) -> None:
        if self.params.version == self.cfg.version:
            return
        self.cfg = ControlConfig.from_params(self.params, self.model)
        pc = self.position_control
        pc.gains, pc.limits = self.cfg.position_gains, self.cfg.limits
        self.guidance.set_limits(self.mission_runner.limits(), self.cfg.yaw_slew)

    # --- modes ------------------------------------------------------------------------------------------
    def set_mode(self, mode: Mode, reason: str = "") -> CommandResult:
        """Switch flight mode; the new mode may refuse (e.g. a position mode without GPS)."""
        if mode == self.mode:
            return ACCEPTED
        new = self._mode_table[mode](self)
        check = new.can_enter()
        if not check.ok:
            self.emit(Severity.WARNING, f"Mode change to {mode.value} failed: {check.reason}", "mode")
            return check
        self.handler.exit()
        if self.taking_off and not self.landed:
            # The new mode takes over a takeoff in progress (e.g. AUTO entered during a GUIDED climb).
            self.taking_off = False
            self.landed_state = LandedState.IN_AIR
        previous = self.mode
        self.mode, self.handler = mode, new
        new.enter(previous)
        why = f" ({reason})" if reason else ""
        self.emit(Severity.INFO, f"Mode {mode.value}{why}", "mode")
        return ACCEPTED

    def _read_mode_switch(self, now: float) -> None:
        """Set the mode the FLTMODE_CH switch selects when its position changed (``vfc.rc_input``)."""
        moved = self.rc.update_mode_switch(self.params, now)
        if moved is None:
            return
        slot, number = moved
        mode = MODE_FROM_NUMBER.get(number)
        if mode is None:
            self.emit(Severity.WARNING, f"Mode switch: mode {number} (FLTMODE{slot}) is not flown", "mode")
            return
        self.set_mode(mode, "RC mode switch")

    # --- arming -----------------------------------------------------------------------------------------
    def prearm_failures(self) -> list[str]:
        """Reasons the vehicle may not arm now (empty = armable). Checks as ArduCopter's pre-arm checks,
        each under its ARMING_CHECK bit (AP_Arming's ArmingChecks: 1 all, 2 barometer, 8 GPS, 16 INS, 256
        battery; 0 none); landed, no crash, and a position estimate in a mode that needs one are mandatory,
        whatever ARMING_CHECK says (ArduCopter's ``mandatory_checks``)."""
        mask = self.cfg.arming_check
        enabled = -1 if mask & ARMING_CHECK_ALL else mask   # the bits of the checks that run
        est = self.est
        out = []
        if enabled & ARMING_CHECK_INS and not est.attitude_ok:
            out.append("attitude estimate not healthy")
        if enabled & ARMING_CHECK_BARO and not est.altitude_ok:
            out.append("altitude estimate not healthy (barometer)")
        if enabled & ARMING_CHECK_GPS:
            if not self.gps_fix:
                out.append("need 3D GPS fix")
            elif not est.position_ok:
                out.append("position estimate not healthy")
        elif self.handler.needs_position and not est.position_ok:
            out.append(f"mode {self.mode.value} requires position")
        if not self.landed:
            out.append("not landed")
        batt = self.failsafe_settings().battery
        if enabled & ARMING_CHECK_BATTERY and batt.monitor:
            volt, _, consumed, _ = self.battery
            arm_volt = batt.arm_volt or batt.low_volt
            if arm_volt > 0 and volt < arm_volt:
                out.append(f"battery {volt:.2f} V below {arm_volt:.2f} V")
            low_mah = batt.low_mah
            if low_mah > 0 and batt.capacity_mah - consumed < low_mah:
                out.append("battery capacity below BATT_LOW_MAH")
        if self.crashed:
            out.append("crash detected; reboot to clear")
        return out

    def arm(self, force: bool = False) -> CommandResult:
        """Arm the motors: pre-arm checks unless ``force``; the mode must be armable."""
        if self.armed:
            return ACCEPTED
        if self.mode not in ARMABLE_MODES and not force:
            reason = f"mode {self.mode.value} not armable"
            self.emit(Severity.CRITICAL, f"Arm: {reason}", "prearm")
            return CommandResult(Result.DENIED, reason)
        if self.mode is Mode.AUTO and not force and not self.mission.items:
            self.emit(Severity.CRITICAL, "Arm: AUTO mode needs a mission", "prearm")
            return CommandResult(Result.DENIED, "AUTO mode needs a mission")
        if self.mode is Mode.AUTO and not force and not self.mission_runner.can_start_from_ground():
            self.emit(Severity.CRITICAL, "Arm: Auto: Missing Takeoff Cmd", "prearm")
            return CommandResult(Result.DENIED, "Auto: Missing Takeoff Cmd")
        failures = [] if force else self.prearm_failures()
        if failures:
            for f in failures:
                self.emit(Severity.CRITICAL, f"PreArm: {f}", "prearm")
            return CommandResult(Result.FAILED, "; ".join(failures))
        self.armed = True
        self._disarm_timer = 0.0
        if self.est.position_ok and self.landed:
            # Home is where the vehicle arms, as the estimate sees it (ArduPilot's behaviour): an RTL
            # comes back to the take-off point even when the GPS is off by a constant error.
            self.home_local = self.est.pos
            self.home_geo = self.global_from_local(self.home_local)
        self.guidance.reset_to(self.est.pos, (0.0, 0.0, 0.0), self.est.euler[2])
        self.position_control.reset()
        self._yaw_manual = self.est.euler[2]
        self.emit(Severity.INFO, "Arming motors" + (" (forced)" if force else ""), "arm")
        self.handler.on_armed()
        return ACCEPTED

    def disarm(self, force: bool = False, reason: str = "") -> CommandResult:
        """Disarm; in the air only with ``force`` (the motors stop: the vehicle falls)."""
        if not self.armed:
            return ACCEPTED
        if not self.landed and not force:
            self.emit(Severity.WARNING, "Disarm refused: vehicle in the air", "arm")
            return CommandResult(Result.DENIED, "vehicle in the air")
        self.armed = False
        self.taking_off = False
        self.rotor_commands = (0.0, 0.0, 0.0, 0.0)
        why = f" ({reason})" if reason else ""
        self.emit(Severity.INFO, f"Disarming motors{why}", "arm")
        self.handler.on_disarmed()
        return ACCEPTED

    # --- takeoff / landing state ----------------------------------------------------------------------
    def start_takeoff(self, alt: float) -> CommandResult:
        """Climb vertically to ``alt`` metres above home (GUIDED takeoff, mission NAV_TAKEOFF)."""
        if not self.armed:
            return CommandResult(Result.DENIED, "not armed")
        if not self.landed:
            return CommandResult(Result.DENIED, "already flying")
        if not (math.isfinite(alt) and alt > 0):
            return CommandResult(Result.DENIED, f"takeoff altitude {alt} must be > 0")
        self.taking_off = True
        self.takeoff_alt = alt
        self.landed = False
        self.landed_state = LandedState.TAKEOFF
        self._landed_timer = 0.0
        x, y, _ = self.est.pos
        self.guidance.reset_to(self.est.pos, (0.0, 0.0, 0.0), self.est.euler[2])
        self.guidance.face(self.est.euler[2])
        self.position_control.reset()
        self.guidance.goto((x, y, self.home_local[2] + alt))
        self.emit(Severity.INFO, f"Takeoff to {alt:.1f} m", "takeoff")
        return ACCEPTED

    def takeoff_complete(self) -> bool:
        """True once a takeoff reached (within 10%) its altitude; clears the takeoff state."""
        if not self.taking_off:
            return True
        if self.est.pos[2] - self.home_local[2] >= 0.9 * self.takeoff_alt:
            self.taking_off = False
            self.landed_state = LandedState.IN_AIR
            return True
        return False

    # --- pilot and GCS input ----------------------------------------------------------------------------
    def set_sticks(self, sticks: Sticks) -> None:
        """Pilot stick input (MANUAL_CONTROL, RC override)."""
        self.pilot = sticks

    def gcs_heartbeat(self) -> None:
        """A ground-station heartbeat arrived now (the bridge calls this; see ``FS_GCS_TIMEOUT``)."""
        self.gcs_last_heartbeat = self.time

    def set_battery(self, voltage: float, current: float, consumed_mah: float, remaining: float) -> None:
        """Latest battery readings: voltage [V], current [A], consumed [mAh], remaining fraction."""
        self.battery = (voltage, current, consumed_mah, remaining)

    # --- loops ------------------------------------------------------------------------------------------
    def attitude_update(self, time: float, est: NavEstimate) -> tuple[float, float, float, float]:
        """Attitude loop: targets -> torques (eq. (23)) -> rotor speeds (eq. (24))."""
        self.time = time
        self.est = est
        if not self.armed:
            self.rotor_commands = (0.0, 0.0, 0.0, 0.0)
            return self.rotor_commands
        wmax = self.model.max_rotor_speed
        if self.landed and not self.taking_off and not self.handler.wants_thrust():
            idle = self.cfg.spin_arm * wmax
            self.rotor_commands = (idle, idle, idle, idle)
            return self.rotor_commands
        if self._alloc_version != self.cfg.version:
            self.allocator.set_limits(self.cfg.spin_min * wmax, wmax)
            self._alloc_version = self.cfg.version
            self._fast_law = fastpath.attitude_law(self.cfg.attitude_gains, self.model.inertia, self.allocator)
        t = self.target
        if self._fast_law is not None and self.use_fastpath:
            # Compiled eq. (4), (23), (24); None when the allocation saturates: the Python laws below do that.
            speeds = self._fast_law(est.euler, est.rates, t.roll, t.pitch, t.yaw, t.yaw_rate, t.thrust)
            if speeds is not None:
                self.rotor_commands = speeds
                return speeds
        roll, pitch, _ = est.euler
        p, q, r = est.rates
        rates = euler_rates(roll, pitch, p, q, r)
        tau = attitude_torques(self.cfg.attitude_gains, self.model.inertia, est.euler, rates,
                               (t.roll, t.pitch, t.yaw), (0.0, 0.0, t.yaw_rate))
        alloc = self.allocator.allocate(t.thrust, *tau)
        self.rotor_commands = alloc.rotor_speeds
        return self.rotor_commands

    def compiled_attitude_law(self) -> object | None:
        """The compiled law (a ``vfc._fastpath.AttitudeLaw``) the next ``attitude_update`` flies with, when that
        update is sure to take its compiled branch (armed and off the ground or taking off, the law built for
        the current configuration, ``use_fastpath``); else None. For a harness that evaluates the law itself
        (vfc.sitl's fused tick): it then sets ``time``, ``est`` and ``rotor_commands`` as ``attitude_update``
        does, and calls ``attitude_update`` instead when the law saturates."""
        if (not self.armed or (self.landed and not self.taking_off) or not self.use_fastpath
                or self._alloc_version != self.cfg.version):
            return None
        # The law object behind the bound rotor_speeds, looked up here rather than kept: a bound built-in
        # method is atomic to copy.deepcopy (a copied controller shares the immutable law), the object is not.
        return getattr(self._fast_law, "__self__", None)

    def navigation_update(self, time: float) -> None:
        """Navigation loop: mode guidance, position control, land detection, mission progress."""
        self.time = time
        self._refresh_config()
        self._read_mode_switch(time)
        if self.armed and self.landed and not self.taking_off and not self.handler.wants_thrust():
            self._on_ground_idle()
        else:
            self.handler.update(self.navigation_dt)
        self._detect_landing()
        self._auto_disarm()

    def _on_ground_idle(self) -> None:
        est = self.est
        self.guidance.reset_to(est.pos, (0.0, 0.0, 0.0), est.euler[2])
        self.guidance.hold()
        self.guidance.face(est.euler[2])
        self.position_control.reset()
        self._yaw_manual = est.euler[2]
        self.target = AttitudeTarget(0.0, 0.0, est.euler[2], 0.0, 0.0)
        self.handler.update_on_ground(self.navigation_dt)

    # --- shared flying primitives (used by the modes) -------------------------------------------------
    def fly_reference(self, dt: float) -> None:
        """Advance the guidance reference and track it with the position controller (eq. (26), (29))."""
        est = self.est
        self.guidance.update(dt, est.pos)
        ref = self.guidance.ref
        integrate = not self.landed
        roll, pitch, thrust = self.position_control.update(ref, est.pos, est.vel, est.acc, dt,
                                                           integrate=integrate)
        self.target = AttitudeTarget(roll, pitch, ref.yaw, ref.yaw_rate, thrust)

    def fly_attitude(self, roll: float, pitch: float, yaw_rate: float, thrust: float | None,
                     climb_rate: float | None, dt: float) -> None:
        """Fly given lean angles and yaw rate, with either a thrust [N] or a held climb rate [m/s] (eq. (23))."""
        est = self.est
        self._yaw_manual = wrap_pi(self._yaw_manual + yaw_rate * dt)
        lim = self.cfg.limits
        tilt = lim.max_tilt
        roll = max(-tilt, min(tilt, roll))
        pitch = max(-tilt, min(tilt, pitch))
        if thrust is None:
            # Altitude hold: the reference altitude moves at the climb rate; z-axis PD + I of eq. (23).
            ref = self.guidance.ref
            self.guidance.shaper.update(ref, (est.vel[0], est.vel[1], climb_rate or 0.0), dt, est.pos)
            ref.pos[0], ref.pos[1] = est.pos[0], est.pos[1]
            d_z = self.position_control.vertical_accel(ref, est.pos[2], est.vel[2], dt, integrate=not self.landed)
            thrust = altitude_thrust(d_z, est.euler[0], est.euler[1], self.model.mass, self.model.gravity)
        thrust = max(lim.thrust_min, min(lim.thrust_max, thrust))
        self.target = AttitudeTarget(roll, pitch, self._yaw_manual, yaw_rate, thrust)

    def hold_yaw(self, yaw: float) -> None:
        """The heading [rad ENU] ``fly_attitude`` holds from now (its yaw rate turns it from there)."""
        self._yaw_manual = yaw

    def hold_position_here(self) -> None:
        """Bumpless start of a position mode: the reference starts on the vehicle and stops smoothly."""
        est = self.est
        self.guidance.reset_to(est.pos, est.vel, est.euler[2])
        self.guidance.hold()
        self.guidance.face(est.euler[2])

    def alt_above_home(self) -> float:
        """Estimated altitude above home [m]."""
        return self.est.pos[2] - self.home_local[2]

    # --- land detection, auto-disarm, crash -----------------------------------------------------------
    def _detect_landing(self) -> None:
        est = self.est
        dt = self.navigation_dt
        if not self.armed:
            # Disarmed: on the ground unless the estimate shows the vehicle moving (falling after a disarm in
            # the air, thrown, carried), which the pre-arm checks then report as "not landed".
            vx, vy, vz = est.vel
            self.landed = vx * vx + vy * vy + vz * vz < DISARMED_MOVING_SPEED * DISARMED_MOVING_SPEED
            self.landed_state = LandedState.ON_GROUND if self.landed else LandedState.IN_AIR
            self._landed_timer = 0.0
            return
        if self.landed:
            # Lift-off: thrust above hover and climbing, or clearly off the ground.
            if self.taking_off or (self.handler.wants_thrust() and self.target.thrust > self._hover_thrust
                                   and est.vel[2] > 0.1):
                self.landed = False
                if self.landed_state is LandedState.ON_GROUND:
                    self.landed_state = LandedState.TAKEOFF if self.taking_off else LandedState.IN_AIR
            return
        low_thrust = self.target.thrust < 0.35 * self._hover_thrust
        still = abs(est.vel[2]) < 0.5 and math.hypot(est.vel[0], est.vel[1]) < 1.0
        if low_thrust and still and not self.taking_off:
            self._landed_timer += dt
        else:
            self._landed_timer = 0.0
        if self._landed_timer >= LAND_DETECT_TIME:
            self.landed = True
            self.landed_state = LandedState.ON_GROUND
            self._landed_timer = 0.0
            self.position_control.reset()
            self.emit(Severity.INFO, "Landed", "land")
            self.handler.on_landed()
        elif self.landed_state is LandedState.TAKEOFF and not self.taking_off:
            self.landed_state = LandedState.IN_AIR

    def _auto_disarm(self) -> None:
        delay = self.cfg.disarm_delay
        if not self.armed or delay <= 0 or not self.landed or self.taking_off or self.handler.wants_thrust():
            self._disarm_timer = 0.0
            return
        self._disarm_timer += self.navigation_dt
        if self._disarm_timer >= delay:
            self.disarm(reason="auto-disarm after landing")

    def check_crash(self, dt: float) -> bool:
        """Crash check, in the air, for 2 s without a break (True when it fires): ArduCopter's attitude error
        over 30 deg (or upside down); or the thrust demand at its limit while the estimate shows the vehicle
        at rest. The second catches a crash that leaves the airframe level on the ground, as the simulator
        (like ArduPilot's SITL) rests a crashed vehicle, which the attitude check cannot see: without it the
        motors would run at full power on the ground until the battery is flat."""
        if not self.armed or self.landed:
            self._crash_timer = 0.0
            return False
        t, e = self.target, self.est.euler
        err = max(abs(wrap_pi(t.roll - e[0])), abs(wrap_pi(t.pitch - e[1])))
        upside_down = math.cos(e[0]) * math.cos(e[1]) < 0.0
        vx, vy, vz = self.est.vel
        stuck = (t.thrust >= CRASH_THRUST_FRACTION * self.cfg.limits.thrust_max
                 and vx * vx + vy * vy + vz * vz < CRASH_STILL_SPEED * CRASH_STILL_SPEED)
        if err > CRASH_ANGLE_ERROR or upside_down or stuck:
            self._crash_timer += dt
        else:
            self._crash_timer = 0.0
        return self._crash_timer >= CRASH_TIME

    def policy_update(self) -> None:
        """The flavour's policies that run at the navigation rate (PX4's link failsafes and habits), before the
        attitude loop of a navigation tick, on the state the previous tick left (the clock not advanced):
        where and when the PX4 bridge's round used to decide them."""
        habits = self.habits
        if habits is not None:
            habits.update_mode(self)
        if self.link_policy.table:
            react.run(self, self.link_policy, self.failsafe_settings(),
                      react.link_inputs_of(self, self.navigation_dt))
        if habits is not None:
            habits.update_mission(self)

    def failsafe_settings(self) -> FailsafeSettings:
        """The failsafe, battery and fence settings, rebuilt when a parameter changed."""
        if self._failsafe_settings.version != self.params.version:
            self._failsafe_settings = FailsafeSettings.from_params(self.params)
        return self._failsafe_settings

    def failsafe_update(self, time: float, dt: float) -> None:
        """Failsafe checks: the flavour's table (``vfc.failsafe``)."""
        self.time = time
        settings = self.failsafe_settings()
        react.run(self, self.failsafe_policy, settings, react.inputs_of(self, settings, dt))

    # --- missions ---------------------------------------------------------------------------------------
    def set_mission(self, mission: Mission) -> CommandResult:
        """Replace the mission (already validated). A running mission restarts from its first item."""
        self.mission = mission
        return self.mission_runner.load(mission)

    def local_from_global(self, lat: float, lon: float, alt_rel_home: float) -> tuple[float, float, float]:
        """ENU position [m] of a latitude/longitude [deg] at an altitude above home [m]."""
        e, n, _ = self.ltp.enu_from_geodetic(lat, lon, self.origin.alt_m)
        return (e, n, self.home_local[2] + alt_rel_home)

    def global_from_local(self, pos: tuple[float, float, float]) -> tuple[float, float, float]:
        """Latitude, longitude [deg] and altitude AMSL [m] of an ENU position."""
        lat, lon, _ = self.ltp.geodetic_from_enu(pos[0], pos[1], 0.0)
        return (lat, lon, self.origin.alt_m + pos[2])
