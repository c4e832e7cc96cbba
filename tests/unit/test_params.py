"""The parameter registry and .parm files: typing, float32 round trip, ranges, listeners, version, files.

All comparisons are exact (tolerance 0): a stored FLOAT is bit-for-bit the float32 of what was set, and a
saved file reloads to bit-identical values.
"""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vfc.params import (
    ParamError,
    ParamFileError,
    ParamRangeError,
    ParamRegistry,
    ParamSpec,
    ParamType,
    ParamTypeError,
    UnknownParamError,
    apply_parm,
    load_parm,
    save_parm,
)

INT = ParamType.INT
FORMATS = "'NAME VALUE', 'NAME,VALUE' or QGroundControl's 'SYSID COMPID NAME VALUE TYPE'"
SPECS = (
    ParamSpec("WPNAV_SPEED", 500, 10, 2000, "cm/s", "Waypoint horizontal speed"),
    ParamSpec("SYSID_THISMAV", 1, 1, 255, "", "MAVLink system id", type=INT, reboot_required=True),
    ParamSpec("ATC_RAT_RLL_P", 0.135, 0.01, 0.5, "", "Roll rate P gain", per_airframe={"isogai2016": 0.2}),
    ParamSpec("FS_BATT_ENABLE", 0, 0, 2, "", "Battery failsafe action", type=INT),
    ParamSpec("MOT_SPIN_MIN", 0.15, 0.0, 0.3, "", "Lowest rotor speed in flight, fraction"),
)


def f32(v: float) -> float:
    return struct.unpack("<f", struct.pack("<f", v))[0]


@pytest.fixture
def reg() -> ParamRegistry:
    return ParamRegistry(SPECS)


def test_order_is_declaration_order_and_is_the_param_index(reg):
    assert reg.names() == tuple(s.name for s in SPECS)
    assert len(reg) == 5 and "WPNAV_SPEED" in reg and "NOPE" not in reg
    for i, name in enumerate(reg.names()):
        assert reg.index(name) == i and reg.name_at(i) == name
    with pytest.raises(IndexError, match=r"parameter index 5 out of range \[0, 5\)"):
        reg.name_at(5)
    with pytest.raises(IndexError, match="-1"):
        reg.name_at(-1)
    with pytest.raises(UnknownParamError, match="'NOPE'"):
        reg.index("NOPE")


def test_float_values_are_stored_as_float32(reg):
    """What a GCS reads back (float32) is what get() returns: exact equality with struct's float32."""
    stored = reg.set("MOT_SPIN_MIN", 0.1)
    assert stored == f32(0.1) and stored != 0.1
    assert reg.get("MOT_SPIN_MIN") == stored == reg["MOT_SPIN_MIN"]
    assert isinstance(stored, float)
    assert reg.defaults()["ATC_RAT_RLL_P"] == f32(0.135)


def test_float32_rounding_at_the_range_bounds_is_accepted(reg):
    """max 0.3: float32(0.3) = 0.30000001192... > 0.3, yet setting 0.3 must succeed (bounds are compared
    in float32 too), and the stored value must reload from a file."""
    assert reg.set("MOT_SPIN_MIN", 0.3) == f32(0.3)
    assert reg.set("ATC_RAT_RLL_P", 0.01) == f32(0.01)
    with pytest.raises(ParamRangeError):
        reg.set("MOT_SPIN_MIN", 0.3001)


def test_int_values(reg):
    assert reg.set("FS_BATT_ENABLE", 2.0) == 2 and type(reg.get("FS_BATT_ENABLE")) is int
    with pytest.raises(ParamTypeError, match=r"FS_BATT_ENABLE 1\.5 is not an integer"):
        reg.set("FS_BATT_ENABLE", 1.5)
    with pytest.raises(ParamRangeError, match=r"SYSID_THISMAV 256 out of range \[1, 255\]$"):
        reg.set("SYSID_THISMAV", 256)


@pytest.mark.parametrize(("value", "message"), [
    (True, "is a bool, not a number"),
    ("5", "is a str, not a number"),
    (None, "is a NoneType, not a number"),
    (math.nan, "is not a finite number"),
    (math.inf, "is not a finite number"),
])
def test_type_errors_name_parameter_and_value(reg, value, message):
    with pytest.raises(ParamTypeError) as info:
        reg.set("WPNAV_SPEED", value)
    assert str(info.value) == f"WPNAV_SPEED {value!r} {message}"
    assert isinstance(info.value, ParamError) and info.value.name == "WPNAV_SPEED"
    assert reg.get("WPNAV_SPEED") == 500 and reg.version == 0


def test_range_error_message_and_fields(reg):
    with pytest.raises(ParamRangeError) as info:
        reg.set("WPNAV_SPEED", 9999)
    err = info.value
    assert str(err) == "WPNAV_SPEED 9999 out of range [10, 2000] cm/s"
    assert (err.name, err.value, err.min, err.max, err.units) == ("WPNAV_SPEED", 9999, 10, 2000, "cm/s")
    assert reg.get("WPNAV_SPEED") == 500 and reg.version == 0


def test_unknown_parameter(reg):
    with pytest.raises(UnknownParamError) as info:
        reg.set("WPNAV_SPED", 100)
    assert str(info.value) == "unknown parameter 'WPNAV_SPED' (did you mean 'WPNAV_SPEED'?)"
    assert info.value.name == "WPNAV_SPED"
    with pytest.raises(KeyError):  # [] raises a KeyError, as a mapping should
        reg["XYZ"]
    with pytest.raises(UnknownParamError):
        reg.spec("XYZ")


def test_version_counts_changes_only(reg):
    reg.set("WPNAV_SPEED", 600)
    reg.set("WPNAV_SPEED", 600)  # same value: not a change
    assert reg.version == 1
    with pytest.raises(ParamRangeError):
        reg.set("WPNAV_SPEED", 1)
    assert reg.version == 1
    reg.update({"WPNAV_SPEED": 700, "FS_BATT_ENABLE": 1})
    assert reg.version == 3
    reg.reset("WPNAV_SPEED")
    assert reg.version == 4 and reg.get("WPNAV_SPEED") == 500


def test_update_is_all_or_nothing(reg):
    with pytest.raises(ParamRangeError, match="FS_BATT_ENABLE 7"):
        reg.update({"WPNAV_SPEED": 700, "FS_BATT_ENABLE": 7})
    assert reg.get("WPNAV_SPEED") == 500 and reg.version == 0


def test_listeners_get_name_old_new_and_can_unsubscribe(reg):
    seen = []
    unsubscribe = reg.on_change(lambda *args: seen.append(args))
    reg.set("WPNAV_SPEED", 800)
    reg.set("WPNAV_SPEED", 800)
    unsubscribe()
    reg.set("WPNAV_SPEED", 900)
    assert seen == [("WPNAV_SPEED", 500.0, 800.0)]


def test_a_raising_listener_cannot_corrupt_the_registry(reg):
    """Documented choice: the value is stored and version bumped first, every listener still runs, then
    the first listener exception propagates to the caller of set()."""
    seen = []

    def bad(name, old, new):
        raise RuntimeError("listener broke")

    reg.on_change(bad)
    reg.on_change(lambda *args: seen.append(args))
    with pytest.raises(RuntimeError, match="listener broke"):
        reg.set("FS_BATT_ENABLE", 2)
    assert reg.get("FS_BATT_ENABLE") == 2 and reg.version == 1
    assert seen == [("FS_BATT_ENABLE", 0, 2)]


def test_snapshot_is_a_copy_and_changed_lists_non_defaults(reg):
    snap = reg.snapshot()
    snap["WPNAV_SPEED"] = 1.0
    assert reg.get("WPNAV_SPEED") == 500
    assert reg.changed() == []
    reg.set("MOT_SPIN_MIN", 0.2)
    reg.set("SYSID_THISMAV", 3)
    assert reg.changed() == ["SYSID_THISMAV", "MOT_SPIN_MIN"]  # declaration order


def test_per_airframe_defaults():
    reg = ParamRegistry(SPECS, airframe="isogai2016")
    assert reg.get("ATC_RAT_RLL_P") == f32(0.2) == reg.defaults()["ATC_RAT_RLL_P"]
    assert reg.changed() == []
    reg.set("ATC_RAT_RLL_P", 0.135)
    assert reg.changed() == ["ATC_RAT_RLL_P"]
    assert reg.reset("ATC_RAT_RLL_P") == f32(0.2)
    assert ParamRegistry(SPECS, airframe="luukkonen2011").get("ATC_RAT_RLL_P") == f32(0.135)


def test_specs_are_hashable_and_validated():
    spec = SPECS[2]
    assert spec.per_airframe == (("isogai2016", 0.2),)
    assert hash(spec) == hash(ParamSpec("ATC_RAT_RLL_P", 0.135, 0.01, 0.5, "", "Roll rate P gain",
                                        per_airframe={"isogai2016": 0.2}))
    assert spec.type is ParamType.FLOAT and not spec.reboot_required and SPECS[1].reboot_required


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"name": "wpnav_speed"}, "invalid parameter name 'wpnav_speed'"),
    ({"name": "A_VERY_LONG_NAME_X"}, "invalid parameter name 'A_VERY_LONG_NAME_X'"),
    ({"default": 5}, r"P \(default\) 5 out of range \[10, 20\]"),
    ({"min": 30}, "min 30 > max 20"),
    ({"max": math.inf}, "max inf is not a finite number"),
    ({"type": INT, "default": 10.5}, r"P \(default\) 10.5 is not an integer"),
    ({"type": INT, "max": 20.5}, "max 20.5 is not an int32"),
    ({"per_airframe": {"x": 99}}, r"default for airframe 'x'\) 99 out of range"),
])
def test_bad_specs_are_rejected_with_the_reason(kwargs, message):
    base = {"name": "P", "default": 15, "min": 10, "max": 20}
    with pytest.raises(ValueError, match=message):
        ParamSpec(**{**base, **kwargs})


def test_duplicate_names_are_rejected():
    with pytest.raises(ValueError, match="duplicate parameter name 'WPNAV_SPEED'"):
        ParamRegistry([*SPECS, ParamSpec("WPNAV_SPEED", 100, 0, 200)])


# --- .parm files ------------------------------------------------------------------------------------
def test_load_parm_reads_both_separators_comments_and_blank_lines(tmp_path):
    path = tmp_path / "p.parm"
    path.write_text("# saved by MAVProxy\n\nWPNAV_SPEED     750.000000\nSYSID_THISMAV,3\n"
                    "  MOT_SPIN_MIN\t0.12  # inline comment\n")
    assert load_parm(path) == [("WPNAV_SPEED", 750.0, 3), ("SYSID_THISMAV", 3.0, 4), ("MOT_SPIN_MIN", 0.12, 5)]


@pytest.mark.parametrize(("line", "message"), [
    ("WPNAV_SPEED", f"expected {FORMATS}, got 'WPNAV_SPEED'"),
    ("WPNAV_SPEED 1 2", f"expected {FORMATS}, got 'WPNAV_SPEED 1 2'"),
    ("wpnav_speed 100", "field 'name': invalid parameter name 'wpnav_speed': use 1 to 16 characters of "
                        "A-Z, 0-9 and _"),
    ("WPNAV_SPEED fast", "WPNAV_SPEED: field 'value': 'fast' is not a number"),
    ("WPNAV_SPEED nan", "WPNAV_SPEED: field 'value': 'nan' is not finite"),
    ("SYSID_THISMAV 1", "SYSID_THISMAV is already set on line 1"),
])
def test_load_parm_errors_name_file_line_and_field(tmp_path, line, message):
    path = tmp_path / "bad.parm"
    path.write_text(f"SYSID_THISMAV 2\n# comment\n{line}\n")
    with pytest.raises(ParamFileError) as info:
        load_parm(path)
    assert str(info.value) == f"{path}:3: {message}"
    assert (info.value.line, info.value.message) == (3, message)


def test_load_parm_rejects_non_utf8_with_its_line(tmp_path):
    path = tmp_path / "bin.parm"
    path.write_bytes(b"WPNAV_SPEED 100\nMOT_SPIN_MIN \xff\n")
    with pytest.raises(ParamFileError, match=r"bin\.parm:2: not UTF-8 text \(byte 0xff\)"):
        load_parm(path)


@pytest.mark.parametrize(("line", "message"), [
    ("WPNAV_SPEED 9999", "WPNAV_SPEED 9999 out of range [10, 2000] cm/s"),
    ("FS_BATT_ENABLE 1.5", "FS_BATT_ENABLE 1.5 is not an integer (INT parameter)"),
    ("WPNAV_SPEEDX 100", "unknown parameter 'WPNAV_SPEEDX' (did you mean 'WPNAV_SPEED'?)"),
])
def test_apply_parm_is_all_or_nothing(tmp_path, reg, line, message):
    path = tmp_path / "params.parm"
    path.write_text(f"SYSID_THISMAV 7\nMOT_SPIN_MIN 0.2\n{line}\n")
    with pytest.raises(ParamFileError) as info:
        apply_parm(reg, path)
    assert str(info.value) == f"{path}:3: {message}"
    assert reg.snapshot() == reg.defaults() and reg.version == 0


def test_apply_parm_applies_every_line(tmp_path, reg):
    path = tmp_path / "params.parm"
    path.write_text("SYSID_THISMAV,7\nMOT_SPIN_MIN 0.2\n")
    assert apply_parm(reg, path) == {"SYSID_THISMAV": 7, "MOT_SPIN_MIN": f32(0.2)}
    assert reg.get("SYSID_THISMAV") == 7 and reg.changed() == ["SYSID_THISMAV", "MOT_SPIN_MIN"]


def test_save_and_reload_is_exact(tmp_path, reg):
    reg.update({"WPNAV_SPEED": 1 / 3 * 1000, "SYSID_THISMAV": 42, "ATC_RAT_RLL_P": 0.1234567,
                "MOT_SPIN_MIN": 1e-7})
    path = tmp_path / "all.parm"
    save_parm(reg, path)
    text = path.read_text()
    assert "SYSID_THISMAV    42\n" in text and "MOT_SPIN_MIN     1e-07\n" in text
    assert "FS_BATT_ENABLE   0\n" in text  # ints without a fraction
    fresh = ParamRegistry(SPECS)
    apply_parm(fresh, path)
    assert fresh.snapshot() == reg.snapshot()

    changed = tmp_path / "changed.parm"
    save_parm(reg, changed, only_changed=True)
    names = [name for name, _value, _line in load_parm(changed)]
    assert names == ["WPNAV_SPEED", "SYSID_THISMAV", "ATC_RAT_RLL_P", "MOT_SPIN_MIN"]


@settings(max_examples=300, deadline=None)
@given(st.floats(min_value=10, max_value=2000), st.floats(min_value=0.0, max_value=0.3))
def test_any_stored_float_reloads_bit_identically(tmp_path_factory, speed, spin):
    """Property: for any in-range value, save_parm + apply_parm reproduce the float32 exactly."""
    reg = ParamRegistry(SPECS)
    reg.update({"WPNAV_SPEED": speed, "MOT_SPIN_MIN": spin})
    path = tmp_path_factory.mktemp("p") / "x.parm"
    save_parm(reg, path, only_changed=True)
    fresh = ParamRegistry(SPECS)
    apply_parm(fresh, path)
    assert fresh.snapshot() == reg.snapshot()
