"""ArduCopter 4.5's parameter names, types and defaults, mission-progress rule and mode-switch bands, checked
without a vehicle: each test states ArduCopter's behaviour and the source file it comes from.

GIVEN vfc's parameter registry, its mission executor and its RC input,
WHEN they are asked what ArduCopter would answer,
THEN the answers are ArduCopter's.
"""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from mavlink_bridge.params import mav_param_type
from vfc.mission.executor import MissionCallbacks, MissionExecutor
from vfc.mission.items import Cmd, Frame, MissionItem
from vfc.params import ParamError, ParamRegistry, ParamSpec, ParamType
from vfc.rc_input import switch_position
from vfc.sitl import parameter_specs

I8, I16, I32, F = mav.MAV_PARAM_TYPE_INT8, mav.MAV_PARAM_TYPE_INT16, mav.MAV_PARAM_TYPE_INT32, mav.MAV_PARAM_TYPE_REAL32

# Every parameter QGroundControl's ArduPilot setup pages read without checking it exists, with the file
# that reads it (mavlink/qgroundcontrol, src/AutoPilotPlugins/APM/), and ArduCopter's type for it.
QGC_READS: dict[str, tuple[str, int]] = {
    **{f"COMPASS_DEV_ID{n}": ("APMSensorsComponent.cc compassSetupNeeded", I32) for n in ("", "2", "3")},
    **{f"COMPASS_USE{n}": ("APMSensorsComponent.cc compassSetupNeeded", I8) for n in ("", "2", "3")},
    **{f"COMPASS_OFS{n}_{a}": ("APMSensorsComponent.cc compassSetupNeeded", F) for n in ("", "2", "3")
       for a in "XYZ"},
    **{f"INS_ACCOFFS_{a}": ("APMSensorsComponent.cc accelSetupNeeded", F) for a in "XYZ"},
    **{f"RCMAP_{axis}": ("APMRadioComponent.cc _mapParams", I8) for axis in ("ROLL", "PITCH", "YAW", "THROTTLE")},
    **{f"RC{ch}_{what}": ("APMRadioComponent.cc setupComplete (the RCMAP channels)", I16) for ch in range(1, 5)
       for what in ("MIN", "MAX", "TRIM")},
    "FRAME_CLASS": ("APMAirframeComponent.cc _newFrameParam", I8),
    **{f"FLTMODE{k}": ("APMFlightModesComponentController.cc usedParams", I8) for k in range(1, 7)},
    "FLTMODE_CH": ("APMFlightModesComponentController.cc _modeChannelParam", I8),
}

# ArduCopter 4.5's storage type of the parameters vfc had before (ArduCopter/Parameters.h; AP_Arming,
# AP_BattMonitor, AC_Fence, AC_WPNav, AC_Loiter, AC_AttitudeControl, AP_Motors for the library ones).
ARDUCOPTER_TYPES: dict[str, int] = {
    "ANGLE_MAX": I16, "WP_YAW_BEHAVIOR": I8, "PILOT_SPEED_UP": I16, "PILOT_SPEED_DN": I16, "PILOT_TKOFF_ALT": F,
    "RTL_ALT": I32, "RTL_ALT_FINAL": I16, "RTL_SPEED": I16, "RTL_LOIT_TIME": I32, "LAND_SPEED": I16,
    "LAND_SPEED_HIGH": I16, "LAND_ALT_LOW": I16, "ARMING_CHECK": I32, "DISARM_DELAY": I8, "FS_GCS_ENABLE": I8,
    "FS_GCS_TIMEOUT": F, "FS_EKF_ACTION": I8, "FS_CRASH_CHECK": I8, "BATT_MONITOR": I8, "BATT_CAPACITY": I32,
    "BATT_LOW_VOLT": F, "BATT_LOW_TIMER": I8, "BATT_FS_LOW_ACT": I8, "BATT_FS_CRT_ACT": I8, "FENCE_ENABLE": I8,
    "FENCE_TYPE": I8, "FENCE_ACTION": I8, "FENCE_ALT_MAX": F, "FENCE_RADIUS": F, "SYSID_THISMAV": I16,
    "SYSID_MYGCS": I16, "WPNAV_SPEED": F, "WPNAV_RADIUS": F, "LOIT_SPEED": F, "MOT_SPIN_ARM": F,
    "FRAME_TYPE": I8, "SIMPLE": I8, "SUPER_SIMPLE": I8,
}

# ArduCopter's defaults (ArduCopter/Parameters.cpp, config.h; the libraries' tables). Values that mean "not
# set up" on real hardware are SITL's in vfc (a simulated vehicle is set up): see param_specs.SETUP.
ARDUCOPTER_DEFAULTS: dict[str, float] = {
    "FS_GCS_ENABLE": 0, "FLTMODE_CH": 5, **{f"FLTMODE{k}": 0 for k in range(1, 7)}, "ARMING_CHECK": 1,
    "SYSID_MYGCS": 255, "SYSID_THISMAV": 1, "RCMAP_ROLL": 1, "RCMAP_PITCH": 2, "RCMAP_THROTTLE": 3, "RCMAP_YAW": 4,
    "RTL_ALT": 1500, "WPNAV_SPEED": 500, "LAND_SPEED": 50, "DISARM_DELAY": 10, "FS_GCS_TIMEOUT": 5,
}


@pytest.fixture(scope="module")
def registry() -> ParamRegistry:
    return ParamRegistry(parameter_specs())


def test_every_parameter_qgroundcontrol_reads_exists_with_arducopters_type(registry):
    """QGroundControl's ArduPilot plugin builds its Sensors, Radio, Airframe and Flight Modes pages from
    these parameters without checking they exist (src/AutoPilotPlugins/APM/APMSensorsComponent.cc,
    APMRadioComponent.cc, APMAirframeComponent.cc, APMFlightModesComponentController.cc): every one is
    served, with ArduCopter's MAVLink type."""
    missing = [name for name in QGC_READS if name not in registry]
    assert not missing, missing
    wrong = {name: mav_param_type(registry.spec(name)) for name, (_, want) in QGC_READS.items()
             if mav_param_type(registry.spec(name)) != want}
    assert not wrong, wrong


def test_qgroundcontrol_sees_a_vehicle_that_is_set_up(registry):
    """QGroundControl's setupComplete rules (APMSensorsComponent.cc: a used compass with an offset of 0, or all
    three accelerometer offsets 0, need calibration; APMRadioComponent.cc: RC MIN/MAX/TRIM all at 1100/1900/
    1500 need calibration; APMAirframeComponent.cc: FRAME_CLASS > 0): none holds for vfc's defaults."""
    d = registry.defaults()
    for n in ("", "2", "3"):
        if d[f"COMPASS_DEV_ID{n}"] and d[f"COMPASS_USE{n}"]:
            assert all(d[f"COMPASS_OFS{n}_{a}"] != 0 for a in "XYZ"), n
    assert any(d[f"INS_ACCOFFS_{a}"] != 0 for a in "XYZ")
    channels = [int(d[f"RCMAP_{a}"]) for a in ("ROLL", "PITCH", "YAW", "THROTTLE")]
    assert all(c > 0 for c in channels)
    assert any((d[f"RC{c}_MIN"], d[f"RC{c}_MAX"], d[f"RC{c}_TRIM"]) != (1100, 1900, 1500) for c in channels)
    assert d["FRAME_CLASS"] > 0


def test_parameter_types_are_arducopters(registry):
    """PARAM_VALUE.param_type is ArduCopter's per parameter (INT8 for an AP_Int8, INT16, INT32, REAL32 for an
    AP_Float: ArduCopter/Parameters.h and the libraries' var_info tables), from the one function
    ``mav_param_type``; a FLOAT parameter is always REAL32."""
    wrong = {n: mav_param_type(registry.spec(n)) for n, want in ARDUCOPTER_TYPES.items()
             if mav_param_type(registry.spec(n)) != want}
    assert not wrong, wrong
    for name in registry:
        spec = registry.spec(name)
        if spec.type is ParamType.FLOAT:
            assert mav_param_type(spec) == F, name


def test_defaults_are_arducopters(registry):
    """ArduCopter's defaults: FS_GCS_ENABLE 0 (ArduCopter/Parameters.cpp ``GSCALAR(failsafe_gcs,
    "FS_GCS_ENABLE", FS_GCS_DISABLED)``), FLTMODE_CH 5 and FLTMODE1..6 STABILIZE (config.h), ARMING_CHECK 1
    (all), SYSID_MYGCS 255, RCMAP 1/2/3/4 (AETR)."""
    d = registry.defaults()
    assert {n: d[n] for n in ARDUCOPTER_DEFAULTS} == ARDUCOPTER_DEFAULTS


def test_every_parameter_is_documented_as_acting_or_compatibility_only(registry):
    """``vfc params`` says what each parameter changes; the ones nothing reads are marked compatibility only."""
    for name in registry:
        spec = registry.spec(name)
        assert spec.description, name
        if spec.compat:
            assert "compatibility only" in spec.description, name


def test_param_set_without_range_check_keeps_the_storage_type():
    """ArduPilot's PARAM_SET stores a value outside the documented range (GCS_Param.cpp ``handle_param_set``
    calls ``set_float`` with no range check): ``ranged=False`` does so; a value no int8 holds, a fraction for
    an integer, or a non-finite value is still refused (vfc stricter on purpose)."""
    reg = ParamRegistry([ParamSpec("WPNAV_SPEED", 500.0, 20.0, 2000.0), ParamSpec("FENCE_ENABLE", 0, 0, 1, type=
                                                                                  ParamType.INT, bits=8)])
    assert reg.set("WPNAV_SPEED", 99999.0, ranged=False) == 99999.0
    assert reg.set("FENCE_ENABLE", 5, ranged=False) == 5
    for name, bad in (("FENCE_ENABLE", 128), ("FENCE_ENABLE", 1.5), ("WPNAV_SPEED", math.nan),
                      ("WPNAV_SPEED", math.inf)):
        with pytest.raises(ParamError):
            reg.set(name, bad, ranged=False)
    with pytest.raises(ParamError):
        reg.set("WPNAV_SPEED", 99999.0)   # the documented range still holds for .parm files and the API


@pytest.mark.parametrize(("pwm", "position"), [(801, 0), (1230, 0), (1231, 1), (1360, 1), (1361, 2), (1490, 2),
                                                (1491, 3), (1620, 3), (1621, 4), (1749, 4), (1750, 5), (2199, 5),
                                                (800, None), (2200, None), (0, None)])
def test_mode_switch_bands_are_arducopters(pwm, position):
    """libraries/RC_Channel/RC_Channel.cpp ``read_6pos_switch``: below 1231, 1361, 1491, 1621, 1750 are
    positions 0-4, the rest 5; at or beyond RC_MIN_LIMIT_PWM (800) / RC_MAX_LIMIT_PWM (2200) no position."""
    assert switch_position(pwm) == position


def _run(items: list[MissionItem]) -> list[int]:
    """Fly ``items`` through the executor with NAV items that complete at once; the reached indices."""
    reached: list[int] = []
    cb = MissionCallbacks(start_nav=lambda i, it: None, verify_nav=lambda i, it: True,
                          do_command=lambda i, it: None, verify_condition=lambda i, it, t: True,
                          on_reached=reached.append, on_current=lambda i: None, on_complete=lambda: None)
    ex = MissionExecutor(tuple(items), cb)
    ex.start(0.0)
    for k in range(50):
        ex.update(0.1 * k)
    return reached


def test_reached_rule_is_arducopters():
    """ArduCopter reports MISSION_ITEM_REACHED for every item its ModeAuto::verify_command completes
    (ArduCopter/mode_auto.cpp: NAV items, CONDITION_DELAY/DISTANCE/YAW, and DO_CHANGE_SPEED, DO_SET_HOME,
    DO_SET_ROI*, DO_MOUNT_CONTROL "always return true"), never for the DO items AP_Mission's own
    verify_command completes (libraries/AP_Mission/AP_Mission.cpp: DO_SET_SERVO, DO_SET_RELAY, DO_REPEAT_*,
    DO_DIGICAM_*, DO_SET_CAM_TRIGG_DIST, DO_GIMBAL_MANAGER_PITCHYAW), nor for the DO items after the last NAV
    item (the mission is complete by then)."""
    wp = MissionItem(Cmd.NAV_WAYPOINT, Frame.LOCAL_ENU, x=1.0)
    items = [MissionItem(Cmd.NAV_TAKEOFF, Frame.LOCAL_ENU, z=5.0),     # 0 reached
             MissionItem(Cmd.DO_CHANGE_SPEED, Frame.LOCAL_ENU, param1=1, param2=3),   # 1 reached
             MissionItem(Cmd.DO_SET_SERVO, Frame.LOCAL_ENU, param1=9, param2=1900),   # 2 not
             MissionItem(Cmd.CONDITION_DELAY, Frame.LOCAL_ENU, param1=1),             # 3 reached
             MissionItem(Cmd.DO_SET_ROI, Frame.LOCAL_ENU),                             # 4 reached
             MissionItem(Cmd.DO_DIGICAM_CONTROL, Frame.LOCAL_ENU),                     # 5 not
             wp,                                                                       # 6 reached
             MissionItem(Cmd.DO_SET_RELAY, Frame.LOCAL_ENU),                           # 7 not
             MissionItem(Cmd.CONDITION_YAW, Frame.LOCAL_ENU, param1=90),              # 8 reached
             wp,                                                                       # 9 reached
             MissionItem(Cmd.DO_CHANGE_SPEED, Frame.LOCAL_ENU, param1=1, param2=3)]   # 10 not: after the last
    assert _run(items) == [0, 1, 3, 4, 6, 8, 9]
