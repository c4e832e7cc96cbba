"""Faults at a simulated time (vfc.sitl.faults), shared by ``vfc fly --fault`` and ``vfc sweep --fault``.

A fault is the SIM_* parameter change ArduPilot SITL uses for the same failure (SIM_GPS_DISABLE,
SIM_BARO_DISABLE, SIM_ENGINE_FAIL + SIM_ENGINE_MUL: libraries/SITL/SITL.cpp), made after the first
controller tick at or past its time and applied on the next tick.
"""

from __future__ import annotations

import json
import math

import pytest
from sweep_harness import HOP

from vfc.app.cli import main
from vfc.app.fly import fly_mission
from vfc.app.options import RunOptions, build_simulation
from vfc.sitl.faults import Fault, FaultSpecError, parse_fault


@pytest.mark.parametrize(("text", "fault"), [
    ("gps@30", Fault("gps", 30.0)),
    ("baro@12.5", Fault("baro", 12.5)),
    ("motor2@40", Fault("motor", 40.0, motor=2, thrust=0.0)),
    ("motor0@0:0.6", Fault("motor", 0.0, motor=0, thrust=0.6)),
])
def test_parse_and_normalise(text, fault):
    assert parse_fault(text) == fault
    assert parse_fault(str(fault)) == fault   # the text a row stores parses back to the same fault


@pytest.mark.parametrize(("text", "says"), [
    ("gps", "is not gps@T"), ("motor4@1", "is not gps@T"), ("gps@x", "time 'x'"), ("gps@-1", "must be >= 0"),
    ("gps@1:0.5", "only a motor fault"), ("motor1@1:1.5", "outside [0, 1]"), ("gps@inf", "must be >= 0"),
])
def test_bad_fault_names_the_text(text, says):
    with pytest.raises(FaultSpecError, match="--fault") as err:
        parse_fault(text)
    assert says in str(err.value) and text in str(err.value)


def test_fault_fires_at_its_tick_and_acts_on_the_next():
    sim = build_simulation(RunOptions(no_log=True, faults=["gps@1.5", "motor1@2:0.25"]))
    while (sim.tick + sim.ctrl_ticks) / sim.base_rate < 1.5:
        sim.step()
    assert sim.params["SIM_GPS_DISABLE"] == 0 and sim.sensors.gps.enabled
    sim.step()   # the first tick at or past 1.5 s sets the parameter...
    assert 1.5 <= sim.time < 1.5 + sim.ctrl_dt and sim.params["SIM_GPS_DISABLE"] == 1
    sim.step()   # ...which the simulation applies at the start of the next
    assert not sim.sensors.gps.enabled
    sim.run(0.6)
    assert sim.params["SIM_ENGINE_FAIL"] == 1 and sim.params["SIM_ENGINE_MUL"] == 0.25
    assert tuple(sim.quad.rotor_efficiency()) == (1.0, 0.25, 1.0, 1.0)


def test_fly_with_a_gps_fault_ends_by_failsafe_and_is_deterministic():
    """As ``vfc fly`` flies (--speedup max: RunOptions' default of 1 paced each flight at real time, 21 s
    of wall time for nothing; the simulated time drives everything, so the flights are the same)."""
    opts = dict(no_log=True, faults=["gps@10"], speedup=math.inf)
    a = fly_mission(str(HOP), RunOptions(**opts))
    b = fly_mission(str(HOP), RunOptions(**opts))
    assert not a.completed and a.ended_by == "failsafe"
    assert any(f.startswith("gps@") for f in a.failsafes)
    same = {k: v for k, v in a.as_dict().items() if k != "wall_time_s"}
    assert same == {k: v for k, v in b.as_dict().items() if k != "wall_time_s"}


def test_cli_fly_fault_and_param(capsys):
    code = main(["fly", str(HOP), "--no-log", "--json", "--fault", "gps@10", "--param", "SIM_BATT_RES=0.01"])
    summary = json.loads(capsys.readouterr().out)
    assert code == 1 and summary["ended_by"] == "failsafe"


@pytest.mark.parametrize(("args", "says"), [
    (["--fault", "gps@x"], "--fault: time 'x'"),
    (["--param", "SIM_BATT_RES"], "--param: expected NAME=VALUE"),
    (["--param", "SIM_BATT_RES=abc"], "value 'abc' is not a number"),
])
def test_cli_bad_fault_or_param_exits_2_naming_it(args, says, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["fly", str(HOP), "--no-log", *args])
    assert exit_.value.code == 2 and says in capsys.readouterr().err


def test_a_logged_flight_with_a_fault_re_simulates_exactly(tmp_path, capsys):
    """The faults are in the log's run metadata, so ``vfc replay --resim`` schedules them again."""
    code = main(["fly", str(HOP), "--json", "--log-dir", str(tmp_path), "--fault", "gps@10"])
    log = json.loads(capsys.readouterr().out)["log"]
    assert code == 1 and log is not None
    assert main(["replay", log, "--resim"]) == 0, capsys.readouterr().out
