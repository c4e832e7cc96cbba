"""The axes of a sweep: value grammar, Cartesian product, sampling, stable keys, sweep files."""

from __future__ import annotations

import pytest

from vfc.sweep.axes import Axes, AxisError, Uniform, parse_faults, parse_values, parse_wind, run_key
from vfc.sweep.spec import AxisTexts, SweepFileError, build_axes, file_texts

AIRFRAMES = ["luukkonen2011", "isogai2016"]


def test_values_lists_ranges_and_draws():
    assert parse_values("--seed", "0:12:3") == [0, 3, 6, 9, 12]          # hi included on the grid
    assert parse_values("--seed", "0:10:3") == [0, 3, 6, 9]
    assert parse_values("--seed", "1,4:6,9") == [1, 4, 5, 6, 9]          # step 1 by default
    assert parse_values("--p", "0.6:1:0.1") == [0.6, 0.7, 0.8, 0.9, 1.0]  # no float drift past 1.0
    assert parse_values("--p", "2~3#4") == [Uniform(2.0, 3.0, 4)]


@pytest.mark.parametrize(("text", "says"), [
    ("a", "'a' is not a number"), ("3:1", "upper bound below"), ("0:1:0", "step must be > 0"),
    ("1~2#0", "positive integer"), ("", "no values"), ("0:1e9:1", "at most 100000"),
])
def test_bad_values_name_flag_and_text(text, says):
    with pytest.raises(AxisError, match=r"^--seed: ") as err:
        parse_values("--seed", text)
    assert says in str(err.value)


def test_held_back_grid_is_5_speeds_8_directions_3_seeds():
    """0:360:45 has 9 grid points but 360 is 0: 8 directions."""
    axes = Axes(seeds=parse_values("--seed", "0:2"), winds=[parse_wind("0:12:3,0:360:45")])
    plan = axes.plan()
    assert len(plan) == 5 * 8 * 3
    assert sorted({r.values["wind_dir"] for r in plan}) == [0, 45, 90, 135, 180, 225, 270, 315]
    assert len({r.key for r in plan}) == len(plan)
    assert [r.key for r in axes.plan()] == [r.key for r in plan]   # deterministic


def test_key_is_stable_and_order_free():
    a = {"seed": 1, "wind_speed": 0.1, "fault": ""}
    assert run_key(a) == run_key(dict(reversed(a.items())))
    assert run_key(a) != run_key({**a, "wind_speed": 0.1 + 1e-15})   # exact floats


def test_product_of_every_axis():
    axes = build_axes(AxisTexts(seed="0,1", wind=["0:4:4,90", "9,0,2"], airframe=["luukkonen2011,isogai2016"],
                                fault=["none,gps@10:30:10"], param=["SIM_ENGINE_MUL=0.5,1"]), AIRFRAMES)
    plan = axes.plan()
    assert len(plan) == 2 * 3 * 2 * 4 * 2
    assert {r.values["fault"] for r in plan} == {"", "gps@10", "gps@20", "gps@30"}
    assert {(r.values["wind_speed"], r.values["wind_gust"]) for r in plan} == {(0, 0), (4, 0), (9, 2)}
    assert axes.columns()[-1] == "param.SIM_ENGINE_MUL"


def test_sampling_is_seeded_and_within_bounds():
    texts = AxisTexts(seed="0:99", wind=["0~12,0~360,0:2"], param=["SIM_BATT_RES=0~0.5"], runs=50)
    plan = build_axes(texts).plan()
    assert len(plan) == 50
    assert [r.key for r in build_axes(texts).plan()] == [r.key for r in plan]
    texts.sample_seed = 1
    assert {r.key for r in build_axes(texts).plan()}.isdisjoint(r.key for r in plan)
    for r in plan:
        v = r.values
        assert 0 <= v["wind_speed"] <= 12 and 0 <= v["wind_dir"] < 360 and v["wind_gust"] in (0, 1, 2)
        assert 0 <= v["param.SIM_BATT_RES"] <= 0.5 and 0 <= v["seed"] <= 99


def test_draw_rules():
    with pytest.raises(AxisError, match="--wind: 0~12 needs a count"):
        build_axes(AxisTexts(wind=["0~12,0"])).plan()
    with pytest.raises(AxisError, match="no count"):
        build_axes(AxisTexts(seed="0~5#2", runs=3)).plan()
    assert len(build_axes(AxisTexts(wind=["0~12#3,0:90:90"])).plan()) == 6


def test_faults_values():
    assert parse_faults("none,gps@10+motor1@20:0.5") == ["", "gps@10+motor1@20:0.5"]
    assert parse_faults("motor3@0:10:10:0.25") == ["motor3@0:0.25", "motor3@10:0.25"]
    with pytest.raises(AxisError, match="--fault"):
        parse_faults("gps@1:2:3:4")


def test_unknown_names_are_refused():
    with pytest.raises(AxisError, match="unknown airframe"):
        build_axes(AxisTexts(airframe=["nope"]), AIRFRAMES)
    with pytest.raises(AxisError, match="unknown parameter SIM_NOPE"):
        build_axes(AxisTexts(param=["SIM_NOPE=1"]), None, {"SIM_ENGINE_MUL"})
    with pytest.raises(AxisError, match="given twice"):
        build_axes(AxisTexts(param=["SIM_ENGINE_MUL=1", "SIM_ENGINE_MUL=0.5"]))


FLAGS = AxisTexts(seed="0:2", wind=["0:12:6,0:360:90"], fault=["none,gps@30"], param=["SIM_ENGINE_MUL=0.8,1"])


def test_toml_file_gives_the_flags_plan(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('mission = "m.plan"\nseed = [0, 1, 2]\nwind = "0:12:6,0:360:90"\nfault = ["none", "gps@30"]\n'
                 '[param]\nSIM_ENGINE_MUL = "0.8,1"\n')
    texts, mission = file_texts(str(f))
    assert mission == str(tmp_path / "m.plan")
    assert [r.key for r in build_axes(texts).plan()] == [r.key for r in build_axes(FLAGS).plan()]


def test_yaml_file_gives_the_flags_plan(tmp_path):
    pytest.importorskip("yaml")
    f = tmp_path / "s.yaml"
    f.write_text("seed: 0:2\nwind: ['0:12:6,0:360:90']\nfault: none,gps@30\nparam:\n  SIM_ENGINE_MUL: [0.8, 1]\n")
    texts, _ = file_texts(str(f))
    assert [r.key for r in build_axes(texts).plan()] == [r.key for r in build_axes(FLAGS).plan()]


def test_bad_sweep_file_names_file_and_key(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("seeds = [1]\n")
    with pytest.raises(SweepFileError, match=r"s\.toml: unknown key\(s\) seeds"):
        file_texts(str(f))
    f.write_text("runs = 'many'\n")
    with pytest.raises(SweepFileError, match="runs: 'many' is not an integer"):
        file_texts(str(f))
    f.write_text("seed = [\n")
    with pytest.raises(SweepFileError, match=r"s\.toml: "):
        file_texts(str(f))
