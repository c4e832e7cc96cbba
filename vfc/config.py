"""The controller's configuration in SI units, rebuilt from the parameter registry when it changes.

Components read this frozen snapshot, never the registry itself, so a PARAM_SET takes effect at the next
navigation tick and never halfway through a computation (PX4's ``parameters_updated()``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vfc.control import attitude as att
from vfc.control import position as pos
from vfc.control.model import VehicleModel
from vfc.control.trajectory import SpeedLimits
from vfc.params import ParamRegistry


@dataclass(frozen=True, slots=True)
class ControlConfig:
    """Everything the loops need, in SI units (m, m/s, rad, s, N)."""

    attitude_gains: att.AttitudeGains
    position_gains: pos.PositionGains
    limits: pos.Limits
    wp_limits: SpeedLimits
    wp_radius: float
    wp_yaw_behavior: int
    loiter_speed: float
    pilot_speed_up: float
    pilot_speed_down: float
    pilot_yaw_rate: float
    takeoff_alt_default: float
    yaw_slew: float
    rtl_alt: float
    rtl_alt_final: float
    rtl_speed: float
    rtl_loiter_time: float
    rally_limit: float
    rally_include_home: bool
    land_speed: float
    land_speed_high: float
    land_alt_low: float
    spin_arm: float
    spin_min: float
    use_truth: bool
    arming_check: int
    disarm_delay: float
    version: int

    @classmethod
    def from_params(cls, p: ParamRegistry, model: VehicleModel) -> ControlConfig:
        """Build the configuration from the registry's current values (units converted here, once)."""
        gain_set = int(p["VFC_GAINS"])
        if gain_set == 1:
            attitude_gains = att.LUUKKONEN_TABLE2
            z = pos.LUUKKONEN_TABLE2_Z
            xy = pos.AxisGains(kp=0.0, kd=0.0)
            position_gains = pos.PositionGains(x=xy, y=xy, z=z)
        elif gain_set == 2:
            attitude_gains = att.LUUKKONEN_TABLE3
            position_gains = pos.LUUKKONEN_TABLE3
        else:
            attitude_gains = att.AttitudeGains(
                kp=(p["VFC_ATT_RP_P"], p["VFC_ATT_RP_P"], p["VFC_ATT_Y_P"]),
                kd=(p["VFC_ATT_RP_D"], p["VFC_ATT_RP_D"], p["VFC_ATT_Y_D"]))
            xy = pos.AxisGains(kp=p["VFC_POS_XY_P"], kd=p["VFC_POS_XY_D"], kdd=p["VFC_POS_XY_DD"],
                               ki=p["VFC_POS_XY_I"], i_limit=4.0)
            z = pos.AxisGains(kp=p["VFC_POS_Z_P"], kd=p["VFC_POS_Z_D"], ki=p["VFC_POS_Z_I"], i_limit=4.0)
            position_gains = pos.PositionGains(x=xy, y=xy, z=z)
        max_thrust = model.max_thrust
        spin_min = p["MOT_SPIN_MIN"]
        limits = pos.Limits(
            max_tilt=math.radians(p["ANGLE_MAX"] / 100.0),
            max_accel_z_down=0.8 * model.gravity,
            thrust_min=max_thrust * spin_min**2,
            thrust_max=max_thrust * p["MOT_THST_MAX"],
        )
        wp_speed = p["WPNAV_SPEED"] / 100.0
        down = p["WPNAV_SPEED_DN"] / 100.0
        pilot_up = p["PILOT_SPEED_UP"] / 100.0
        return cls(
            attitude_gains=attitude_gains,
            position_gains=position_gains,
            limits=limits,
            wp_limits=SpeedLimits(horizontal=wp_speed, up=p["WPNAV_SPEED_UP"] / 100.0, down=down,
                                  accel=p["WPNAV_ACCEL"] / 100.0, jerk=p["WPNAV_JERK"]),
            wp_radius=p["WPNAV_RADIUS"] / 100.0,
            wp_yaw_behavior=int(p["WP_YAW_BEHAVIOR"]),
            loiter_speed=p["LOIT_SPEED"] / 100.0,
            pilot_speed_up=pilot_up,
            pilot_speed_down=(p["PILOT_SPEED_DN"] / 100.0) or pilot_up,
            pilot_yaw_rate=math.radians(p["PILOT_Y_RATE"]),
            takeoff_alt_default=(p["PILOT_TKOFF_ALT"] / 100.0) or 2.5,
            yaw_slew=math.radians(p["ATC_SLEW_YAW"] / 100.0),
            rtl_alt=p["RTL_ALT"] / 100.0,
            rtl_alt_final=p["RTL_ALT_FINAL"] / 100.0,
            rtl_speed=(p["RTL_SPEED"] / 100.0) or wp_speed,
            rtl_loiter_time=p["RTL_LOIT_TIME"] / 1000.0,
            rally_limit=p["RALLY_LIMIT_KM"] * 1000.0,
            rally_include_home=bool(p["RALLY_INCL_HOME"]),
            land_speed=p["LAND_SPEED"] / 100.0,
            land_speed_high=(p["LAND_SPEED_HIGH"] / 100.0) or down,
            land_alt_low=p["LAND_ALT_LOW"] / 100.0,
            spin_arm=p["MOT_SPIN_ARM"],
            spin_min=spin_min,
            use_truth=bool(p["VFC_EST_TRUTH"]),
            arming_check=int(p["ARMING_CHECK"]),
            disarm_delay=float(p["DISARM_DELAY"]),
            version=p.version,
        )

    def speed_limits(self, horizontal: float | None = None) -> SpeedLimits:
        """The waypoint limits, with the horizontal speed replaced (DO_CHANGE_SPEED, RTL_SPEED)."""
        if horizontal is None:
            return self.wp_limits
        w = self.wp_limits
        return SpeedLimits(horizontal=horizontal, up=w.up, down=w.down, accel=w.accel, jerk=w.jerk)
