"""The failsafe, battery and fence settings, frozen: built from the parameter registry when it changes
(``FailsafeSettings.from_params``), read by the failsafe table and the pre-arm checks, never the registry
itself (``vfc.config``'s rule). Units are SI; the parameters' meaning is in ``vfc.param_specs`` (FAILSAFE)
and, for PX4's, ``mavlink_bridge.dialect.PX4_PARAMS``."""

from __future__ import annotations

from dataclasses import dataclass

from vfc.params import ParamRegistry


@dataclass(frozen=True, slots=True)
class BatterySettings:
    """BATT_*: the monitor, the pack, the low and critical thresholds and actions."""

    monitor: bool = True            # BATT_MONITOR != 0
    capacity_mah: float = 4000.0
    low_volt: float = 10.5          # V (0: off)
    crit_volt: float = 9.9
    low_mah: float = 0.0            # mAh remaining (0: off)
    crit_mah: float = 0.0
    timer: float = 10.0             # s below a threshold first (BATT_LOW_TIMER)
    low_action: int = 2             # BATT_FS_LOW_ACT
    crit_action: int = 1            # BATT_FS_CRT_ACT
    arm_volt: float = 0.0           # V (0: low_volt)


@dataclass(frozen=True, slots=True)
class FenceSettings:
    """FENCE_*: which fences, where, and the breach action."""

    enabled: bool = False
    kinds: int = 7                  # bitmask: 1 altitude, 2 circle, 4 polygon
    action: int = 1
    alt_max: float = 100.0          # m above home
    radius: float = 300.0           # m from home
    margin: float = 2.0             # m


@dataclass(frozen=True, slots=True)
class FailsafeSettings:
    """Everything the failsafe table reads."""

    gcs_enable: int = 0             # FS_GCS_ENABLE
    gcs_timeout: float = 5.0        # FS_GCS_TIMEOUT, s
    ekf_action: int = 1             # FS_EKF_ACTION
    crash_check: bool = True        # FS_CRASH_CHECK
    battery: BatterySettings = BatterySettings()
    fence: FenceSettings = FenceSettings()
    offboard_loss_time: float = 1.0     # COM_OF_LOSS_T, s (PX4)
    offboard_loss_action: int = 0       # COM_OBL_RC_ACT (PX4)
    pilot_loss_time: float = 0.5        # COM_RC_LOSS_T, s (PX4)
    pilot_loss_action: int = 2          # NAV_RCL_ACT (PX4)
    first_waypoint_max: float = 900.0   # MIS_DIST_1WP, m (PX4's mission feasibility check; 0: none)
    version: int = -1

    @classmethod
    def from_params(cls, p: ParamRegistry) -> FailsafeSettings:
        """The settings of the registry's current values (PX4's only where the registry has them)."""
        d = cls()

        def px4(name: str, default: float) -> float:
            return float(p[name]) if name in p else default

        return cls(
            gcs_enable=int(p["FS_GCS_ENABLE"]),
            gcs_timeout=float(p["FS_GCS_TIMEOUT"]),
            ekf_action=int(p["FS_EKF_ACTION"]),
            crash_check=bool(int(p["FS_CRASH_CHECK"])),
            battery=BatterySettings(
                monitor=bool(int(p["BATT_MONITOR"])), capacity_mah=p["BATT_CAPACITY"],
                low_volt=p["BATT_LOW_VOLT"], crit_volt=p["BATT_CRT_VOLT"], low_mah=p["BATT_LOW_MAH"],
                crit_mah=p["BATT_CRT_MAH"], timer=float(p["BATT_LOW_TIMER"]),
                low_action=int(p["BATT_FS_LOW_ACT"]), crit_action=int(p["BATT_FS_CRT_ACT"]),
                arm_volt=p["BATT_ARM_VOLT"]),
            fence=FenceSettings(
                enabled=bool(int(p["FENCE_ENABLE"])), kinds=int(p["FENCE_TYPE"]), action=int(p["FENCE_ACTION"]),
                alt_max=p["FENCE_ALT_MAX"], radius=p["FENCE_RADIUS"], margin=p["FENCE_MARGIN"]),
            offboard_loss_time=px4("COM_OF_LOSS_T", d.offboard_loss_time),
            offboard_loss_action=int(px4("COM_OBL_RC_ACT", d.offboard_loss_action)),
            pilot_loss_time=px4("COM_RC_LOSS_T", d.pilot_loss_time),
            pilot_loss_action=int(px4("NAV_RCL_ACT", d.pilot_loss_action)),
            first_waypoint_max=px4("MIS_DIST_1WP", d.first_waypoint_max),
            version=p.version,
        )
