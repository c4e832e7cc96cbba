"""Offboard setpoints and pilot input: SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT, SET_ATTITUDE_TARGET,
MANUAL_CONTROL and RC_CHANNELS_OVERRIDE, converted to the vehicle's ENU/SI commands.

A setpoint with NaN or infinity where its type_mask says a number is used is refused (not flown) and
reported with a STATUSTEXT, and so is one the vehicle's limits refuse (``vfc.vehicle``: distance, altitude,
speed); whether a setpoint is flown at all is the dialect's rule (``Flavour.accept_setpoint``: in GUIDED, as
ArduCopter; in OFFBOARD, as PX4), and so is the largest velocity (``Flavour.limit_velocity``). Pilot input
outside its range (a MANUAL_CONTROL axis beyond +-1000, an RC_CHANNELS_OVERRIDE with no channel 1-4 in
800..2200) is ignored.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mav

from mavlink_bridge import convert as cv
from sim.rotation import euler_from_quat
from vfc.types import CommandResult, Result, Sticks

if TYPE_CHECKING:
    from mavlink_bridge.bridge import MavlinkBridge

POS_IGNORE = (mav.POSITION_TARGET_TYPEMASK_X_IGNORE | mav.POSITION_TARGET_TYPEMASK_Y_IGNORE
              | mav.POSITION_TARGET_TYPEMASK_Z_IGNORE)
VEL_IGNORE = (mav.POSITION_TARGET_TYPEMASK_VX_IGNORE | mav.POSITION_TARGET_TYPEMASK_VY_IGNORE
              | mav.POSITION_TARGET_TYPEMASK_VZ_IGNORE)
YAW_IGNORE = mav.POSITION_TARGET_TYPEMASK_YAW_IGNORE
YAW_RATE_IGNORE = mav.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
ATT_IGNORE = mav.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
THRUST_IGNORE = mav.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE

LOCAL_FRAMES = (mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_LOCAL_OFFSET_NED, mav.MAV_FRAME_BODY_NED,
                mav.MAV_FRAME_BODY_OFFSET_NED)
GLOBAL_FRAMES = (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                 mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


class Offboard:
    """Applies setpoints and pilot input to the vehicle (see the module docstring)."""

    def __init__(self, bridge: MavlinkBridge) -> None:
        self.bridge = bridge
        self.refused = 0

    @property
    def vehicle(self):
        """The vehicle setpoints act on."""
        return self.bridge.vehicle

    def _refuse(self, what: str, why: str) -> None:
        self.refused += 1
        self.bridge.statustext(mav.MAV_SEVERITY_WARNING, f"{what} refused: {why}", throttle_key=what)

    def _yaw(self, mask: int, yaw: float, yaw_rate: float) -> tuple[float | None, float | None]:
        heading = cv.yaw_enu_from_ned(yaw) if not mask & YAW_IGNORE else None
        rate = -yaw_rate if not mask & YAW_RATE_IGNORE else None   # NED yaw rate is clockwise
        return heading, rate

    def position_target_local(self, msg) -> CommandResult:
        """SET_POSITION_TARGET_LOCAL_NED in LOCAL_NED, LOCAL_OFFSET_NED, BODY_NED or BODY_OFFSET_NED."""
        v, mask = self.vehicle, msg.type_mask
        what = "SET_POSITION_TARGET_LOCAL_NED"
        if msg.coordinate_frame not in LOCAL_FRAMES:
            self._refuse(what, f"frame {msg.coordinate_frame} not supported")
            return CommandResult(Result.UNSUPPORTED)
        use_pos, use_vel = not mask & POS_IGNORE, not mask & VEL_IGNORE
        if (use_pos and not _finite(msg.x, msg.y, msg.z)) or (use_vel and not _finite(msg.vx, msg.vy, msg.vz)) or \
                (not mask & YAW_IGNORE and not _finite(msg.yaw)) or \
                (not mask & YAW_RATE_IGNORE and not _finite(msg.yaw_rate)):
            self._refuse(what, "non-finite value in a used field")
            return CommandResult(Result.DENIED)
        heading, rate = self._yaw(mask, msg.yaw, msg.yaw_rate)
        s = v.snapshot()
        yaw_now = s.euler[2]
        frame = msg.coordinate_frame
        if use_pos:
            if frame == mav.MAV_FRAME_LOCAL_NED:
                target = cv.enu_from_ned((msg.x, msg.y, msg.z))
            elif frame == mav.MAV_FRAME_LOCAL_OFFSET_NED:
                off = cv.enu_from_ned((msg.x, msg.y, msg.z))
                target = tuple(p + o for p, o in zip(s.position, off))
            else:
                off = cv.enu_from_body_heading((msg.x, msg.y, msg.z), yaw_now)
                target = tuple(p + o for p, o in zip(s.position, off))
            return v.goto(target, heading)
        if use_vel:
            if frame in (mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_LOCAL_OFFSET_NED):
                vel = cv.enu_from_ned((msg.vx, msg.vy, msg.vz))
            else:
                vel = cv.enu_from_body_heading((msg.vx, msg.vy, msg.vz), yaw_now)
            return v.set_velocity(self.bridge.flavour.limit_velocity(vel), heading, rate)
        if heading is not None or rate is not None:
            return v.set_yaw(heading, rate or 0.0)
        self._refuse(what, "type_mask ignores every field")
        return CommandResult(Result.DENIED)

    def position_target_global(self, msg) -> CommandResult:
        """SET_POSITION_TARGET_GLOBAL_INT (GLOBAL_INT: altitude AMSL; GLOBAL_RELATIVE_ALT_INT: above home)."""
        v, mask = self.vehicle, msg.type_mask
        what = "SET_POSITION_TARGET_GLOBAL_INT"
        if msg.coordinate_frame not in GLOBAL_FRAMES:
            self._refuse(what, f"frame {msg.coordinate_frame} not supported (no terrain data)")
            return CommandResult(Result.UNSUPPORTED)
        use_pos, use_vel = not mask & POS_IGNORE, not mask & VEL_IGNORE
        lat, lon = cv.deg_from_e7(msg.lat_int), cv.deg_from_e7(msg.lon_int)
        if (use_pos and (not _finite(msg.alt) or not (-90 <= lat <= 90 and -180 <= lon <= 180))) or \
                (use_vel and not _finite(msg.vx, msg.vy, msg.vz)) or \
                (not mask & YAW_IGNORE and not _finite(msg.yaw)) or \
                (not mask & YAW_RATE_IGNORE and not _finite(msg.yaw_rate)):
            self._refuse(what, "invalid or non-finite value in a used field")
            return CommandResult(Result.DENIED)
        heading, rate = self._yaw(mask, msg.yaw, msg.yaw_rate)
        if use_pos:
            alt = msg.alt
            if msg.coordinate_frame in (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT):
                alt -= v.snapshot().home[2]
            return v.goto_global(lat, lon, alt, heading)
        if use_vel:
            return v.set_velocity(self.bridge.flavour.limit_velocity(cv.enu_from_ned((msg.vx, msg.vy, msg.vz))),
                                  heading, rate)
        if heading is not None or rate is not None:
            return v.set_yaw(heading, rate or 0.0)
        self._refuse(what, "type_mask ignores every field")
        return CommandResult(Result.DENIED)

    def attitude_target(self, msg) -> CommandResult:
        """SET_ATTITUDE_TARGET: quaternion (FRD -> NED) and thrust in [0, 1]."""
        what = "SET_ATTITUDE_TARGET"
        q = tuple(msg.q)
        if msg.type_mask & ATT_IGNORE or msg.type_mask & THRUST_IGNORE:
            self._refuse(what, "attitude and thrust are both required")
            return CommandResult(Result.UNSUPPORTED)
        if not _finite(*q, msg.thrust) or abs(math.sqrt(sum(c * c for c in q)) - 1.0) > 0.05:
            self._refuse(what, "quaternion not finite or not a unit quaternion")
            return CommandResult(Result.DENIED)
        if not 0.0 <= msg.thrust <= 1.0:
            self._refuse(what, f"thrust {msg.thrust:g} outside [0, 1]")
            return CommandResult(Result.DENIED)
        roll, pitch, yaw = cv.euler_enu_from_ned(euler_from_quat(q))
        return self.vehicle.set_attitude(roll, pitch, yaw, msg.thrust)

    def manual_control(self, msg) -> CommandResult:
        """MANUAL_CONTROL: x pitch (forward +), y roll (right +), z throttle 0..1000, r yaw (clockwise +)."""
        vals = (msg.x, msg.y, msg.z, msg.r)
        if any(v == 0x7FFF for v in vals[:2]) and msg.z == 0x7FFF:
            return CommandResult(Result.DENIED)
        if any(abs(v) > 1000 and v != 0x7FFF for v in vals):   # the axes are -1000..1000, 0x7FFF = unused
            self._refuse("MANUAL_CONTROL", f"axis outside [-1000, 1000] in x {msg.x}, y {msg.y}, z {msg.z}, "
                                           f"r {msg.r}")
            return CommandResult(Result.DENIED)
        def axis(v: int) -> float:
            return max(-1.0, min(1.0, v / 1000.0)) if v != 0x7FFF else 0.0
        throttle = max(0.0, min(1.0, msg.z / 1000.0)) if msg.z != 0x7FFF else 0.5
        return self.vehicle.set_sticks(Sticks(roll=axis(msg.y), pitch=axis(msg.x), throttle=throttle,
                                              yaw=axis(msg.r)))

    def rc_override(self, msg) -> CommandResult:
        """RC_CHANNELS_OVERRIDE channels 1-18 to the vehicle's RC input (``vfc.rc_input``): sticks by RCMAP_*
        (ArduPilot's AETR order by default, PWM scaled by RCn_MIN/MAX/TRIM), the FLTMODE_CH mode switch;
        0 or 65535 = no override of that channel."""
        chans = [getattr(msg, f"chan{k}_raw", 0) for k in range(1, 19)]
        return self.vehicle.set_rc_channels(chans)
