"""PX4's parameter names (vfc/px4_params.py) over the one registry: every PX4 name maps to its registry
parameter and back exactly, with PX4's types and defaults; the ArduCopter names are hidden on the PX4 flavour
and unchanged on the ArduPilot one; ``--params`` files and ``vfc params --flavour px4`` in PX4's names.

PX4's declarations are PX4-Autopilot's parameter definitions (src/modules/mc_pos_control/
multicopter_autonomous_params.yaml, multicopter_takeoff_land_params.yaml,
multicopter_position_control_limits_params.yaml, src/modules/navigator/rtl_params.yaml, mission_params.yaml,
navigator_params.yaml, src/modules/commander/commander_params.yaml). Comparisons are exact (tolerance 0):
values are float32 as MAVLink carries them.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from vfc.app.options import RunOptions, build_simulation, named_params, registry_for
from vfc.param_names import NamedParam, ParamNames
from vfc.params import ParamError, ParamFileError, ParamRegistry, ParamSpec, ParamType, to_float32
from vfc.px4_params import HIDDEN_ON_PX4, PX4_ACCEPTED_ONLY, PX4_DEFAULTS, PX4_NAMED, px4_view

INT, FLOAT = ParamType.INT, ParamType.FLOAT


def _px4() -> ParamNames:
    return named_params(registry_for("px4", "luukkonen2011")[0], "px4")


@pytest.mark.parametrize(("name", "default", "kind"), [
    ("RTL_RETURN_ALT", 60.0, FLOAT), ("MPC_XY_CRUISE", 5.0, FLOAT), ("MIS_TAKEOFF_ALT", 2.5, FLOAT),
    ("MPC_Z_V_AUTO_UP", 3.0, FLOAT), ("MPC_Z_V_AUTO_DN", 1.5, FLOAT), ("MPC_Z_VEL_MAX_UP", 3.0, FLOAT),
    ("MPC_Z_VEL_MAX_DN", 1.5, FLOAT), ("MPC_LAND_SPEED", 0.7, FLOAT), ("MPC_LAND_ALT2", 5.0, FLOAT),
    ("MPC_ACC_HOR", 3.0, FLOAT), ("MPC_TILTMAX_AIR", 45.0, FLOAT), ("NAV_ACC_RAD", 10.0, FLOAT),
    ("RTL_LAND_DELAY", 0.0, FLOAT), ("NAV_DLL_ACT", 0, INT), ("COM_DL_LOSS_T", 10, INT), ("MAV_SYS_ID", 1, INT),
    ("COM_OF_LOSS_T", 1.0, FLOAT), ("NAV_RCL_ACT", 2, INT), ("COM_RC_LOSS_T", 0.5, FLOAT),
    ("EKF2_HGT_REF", 1, INT), ("EKF2_GPS_CTRL", 7, INT), ("SYS_AUTOSTART", 4001, INT), ("GF_ACTION", 2, INT),
    ("BAT_LOW_THR", 0.15, FLOAT), ("MC_ROLL_P", 6.5, FLOAT),
])
def test_px4_names_read_pxs_defaults_with_pxs_types(name, default, kind):
    """A PX4 vehicle reads each PX4 name at PX4's default (float32), with PX4's type (INT32 or FLOAT)."""
    view = _px4()
    assert view.spec(name).type is kind
    assert view.get(name) == (to_float32(default) if kind is FLOAT else default)
    assert view.default(name) == view.get(name)


def test_the_registry_takes_pxs_defaults_converted():
    """RTL_RETURN_ALT 60 m is RTL_ALT 6000 cm, MPC_Z_V_AUTO_UP 3 m/s WPNAV_SPEED_UP 300 cm/s, RTL_LAND_DELAY
    0 s RTL_LOIT_TIME 0 ms on the PX4 flavour; the ArduPilot flavour keeps ArduCopter's (1500, 250, 5000)."""
    px4, _ = registry_for("px4", "luukkonen2011")
    ap, _ = registry_for("ardupilot", "luukkonen2011")
    assert (px4["RTL_ALT"], px4["WPNAV_SPEED_UP"], px4["RTL_LOIT_TIME"]) == (6000, 300.0, 0)
    assert (ap["RTL_ALT"], ap["WPNAV_SPEED_UP"], ap["RTL_LOIT_TIME"]) == (1500, 250.0, 5000)
    assert PX4_DEFAULTS["LAND_SPEED"] == 70 and PX4_DEFAULTS["LAND_ALT_LOW"] == 500


@pytest.mark.parametrize("named", PX4_NAMED, ids=lambda n: n.name)
def test_every_px4_name_maps_there_and_back_exactly(named: NamedParam):
    """For the default and both ends of the range the registry can hold, setting the PX4 name stores the
    exact converted value in its registry parameter and reads back the float32 of what was set."""
    view = _px4()
    reg = view.registry
    target = reg.spec(named.target)
    assert named.target in HIDDEN_ON_PX4 and named.target not in view and named.name in view
    candidates = [named.spec.default] + ([a for a, _ in named.values] if named.values else
                                         [target.min / named.factor, target.max / named.factor])
    for value in candidates:
        if not named.values and not (named.spec.min <= value <= named.spec.max):
            continue
        if named.zero is not None and value == 0:   # 0 there means the default: no PX4 value reads as it
            with pytest.raises(ParamError, match="has no equivalent"):
                view.set(named.name, value)
            continue
        view.set(named.name, value)
        expected = to_float32(value) if named.spec.type is FLOAT else value
        assert view.get(named.name) == expected, (named.name, value)
        if not named.values:
            assert reg[named.target] == pytest.approx(value * named.factor, rel=1e-7, abs=0)


def test_enumerations_map_value_by_value():
    """NAV_DLL_ACT 0/1/2/3 (disabled/Hold/Return/Land) is FS_GCS_ENABLE 0/7/1/5, ArduPilot-only values read
    as the nearest PX4 one; 5 (Terminate) has no equivalent and is refused, nothing changed. MPC_YAW_MODE 0
    (towards the waypoint) is WP_YAW_BEHAVIOR 1."""
    view = _px4()
    reg = view.registry
    for px4, ap in ((0, 0), (1, 7), (2, 1), (3, 5)):
        view.set("NAV_DLL_ACT", px4)
        assert reg["FS_GCS_ENABLE"] == ap and view.get("NAV_DLL_ACT") == px4
    reg.set("FS_GCS_ENABLE", 2)
    assert view.get("NAV_DLL_ACT") == 2
    before = reg.snapshot()
    with pytest.raises(ParamError, match="NAV_DLL_ACT 5 has no equivalent"):
        view.set("NAV_DLL_ACT", 5)
    assert reg.snapshot() == before
    assert reg["WP_YAW_BEHAVIOR"] == 1 and view.get("MPC_YAW_MODE") == 0


def test_a_value_the_registry_cannot_hold_is_refused_naming_both():
    """RTL_LAND_DELAY -1 (PX4: never land) has no RTL_LOIT_TIME; MPC_LAND_SPEED 0.655 m/s is no whole cm/s
    of LAND_SPEED; both refused with the PX4 name, nothing changed. A value outside PX4's documented range
    that the registry holds is taken when the view is unranged (PX4's PARAM_SET checks no range)."""
    view = _px4()
    before = view.registry.snapshot()
    with pytest.raises(ParamError, match=r"RTL_LAND_DELAY -1 refused: .*RTL_LOIT_TIME"):
        view.set("RTL_LAND_DELAY", -1.0)
    with pytest.raises(ParamError, match=r"MPC_LAND_SPEED 0\.655 m/s is not a whole number of cm/s"):
        view.set("MPC_LAND_SPEED", 0.655)
    with pytest.raises(ParamError, match="COM_DL_LOSS_T 4 out of range"):
        view.set("COM_DL_LOSS_T", 4)
    assert view.registry.snapshot() == before
    unranged = px4_view(view.registry, ranged=False)
    assert unranged.set("COM_DL_LOSS_T", 4) == 4 and view.registry["FS_GCS_TIMEOUT"] == 4.0


def test_arducopter_names_are_not_served_on_px4_and_say_so():
    """The PX4 listing has no ArduCopter name (VFC_* and SIM_* are served in both flavours); asking for one
    names what PX4 calls it, or says it has no name there."""
    view = _px4()
    names = set(view.names())
    assert not names & HIDDEN_ON_PX4
    assert {"VFC_GAINS", "SIM_GPS_DISABLE", "RTL_RETURN_ALT", "EKF2_HGT_REF", "CAL_GYRO0_ID"} <= names
    with pytest.raises(ParamError, match=r"WPNAV_SPEED.*set MPC_XY_CRUISE \(in m/s\)"):
        view.get("WPNAV_SPEED")
    with pytest.raises(ParamError, match=r"FENCE_RADIUS.*has no name in this flavour"):
        view.set("FENCE_RADIUS", 100.0)


def test_accepted_only_parameters_are_stored_and_flagged():
    """EKF2_*, SENS_*, battery percentages, geofence distances and MC_*_P are stored with PX4's default,
    take a set value, and are marked compatibility-only (nothing flies on them)."""
    view = _px4()
    assert all(s.compat for s in PX4_ACCEPTED_ONLY)
    assert view.set("EKF2_GPS_CTRL", 3) == 3 and view.registry["EKF2_GPS_CTRL"] == 3
    assert view.spec("GF_MAX_HOR_DIST").compat and "no effect" in view.spec("MC_ROLL_P").description


def test_the_ardupilot_flavour_is_unchanged():
    """The ArduPilot flavour's view is the registry itself, in its order; no PX4 name exists there."""
    reg, _ = registry_for("ardupilot", "luukkonen2011")
    view = named_params(reg, "ardupilot")
    assert view.names() == reg.names() and "RTL_RETURN_ALT" not in view and "EKF2_HGT_REF" not in reg


def test_params_file_in_px4_names(tmp_path):
    """A ``--params`` file on the PX4 flavour sets PX4 names (MAVProxy lines and QGroundControl's .params
    lines alike); an ArduCopter name in it is refused naming the file, the line and PX4's name, nothing set."""
    good = tmp_path / "px4.params"
    good.write_text("# QGC\n1\t1\tMPC_XY_CRUISE\t3.000000000000000000\t9\nRTL_RETURN_ALT 25\n"
                    "1\t1\tNAV_DLL_ACT\t3\t6\n", encoding="utf-8")
    sim = build_simulation(RunOptions(flavour="px4", params_file=str(good)))
    assert (sim.params["WPNAV_SPEED"], sim.params["RTL_ALT"], sim.params["FS_GCS_ENABLE"]) == (300.0, 2500, 5)
    bad = tmp_path / "bad.params"
    bad.write_text("MPC_XY_CRUISE 3\nWPNAV_SPEED 300\n", encoding="utf-8")
    with pytest.raises(ParamFileError, match=r"bad\.params:2: .*WPNAV_SPEED.*MPC_XY_CRUISE"):
        build_simulation(RunOptions(flavour="px4", params_file=str(bad)))


def test_vfc_params_lists_px4_names(tmp_path):
    """``vfc params --flavour px4`` lists PX4's names with PX4's defaults and types (REAL32, INT32 only),
    no ArduCopter name; without ``--flavour`` the listing is ArduCopter's."""
    run = subprocess.run([sys.executable, "-m", "vfc", "params", "--flavour", "px4"], capture_output=True,
                         text=True, check=True, timeout=120)
    rows = {line.split()[0]: line.split() for line in run.stdout.splitlines() if line.strip()}
    assert rows["RTL_RETURN_ALT"][1:4] == ["60", "[m]", "REAL32"]
    assert rows["NAV_DLL_ACT"][1:3] == ["0", "INT32"] and rows["EKF2_HGT_REF"][3] == "compat"
    assert not set(rows) & HIDDEN_ON_PX4
    assert {row[2] if row[2] in ("REAL32", "INT32") else row[3] for row in rows.values()} == {"REAL32", "INT32"}
    ap = subprocess.run([sys.executable, "-m", "vfc", "params"], capture_output=True, text=True, check=True,
                        timeout=120)
    assert ap.stdout.startswith("VFC_GAINS") and "WPNAV_SPEED " in ap.stdout and "RTL_RETURN_ALT" not in ap.stdout


def test_a_view_refuses_two_names_for_one_parameter_in_one_change():
    """Two served names setting one registry parameter in one update is an error, nothing set."""
    reg = ParamRegistry([ParamSpec("A", 1.0, 0.0, 10.0)])
    view = ParamNames(reg, (NamedParam(ParamSpec("B", 100.0, 0.0, 1000.0), "A", 0.01),), hidden=())
    with pytest.raises(ParamError, match="sets A"):
        view.update({"A": 2.0, "B": 300.0})
    assert reg["A"] == 1.0
