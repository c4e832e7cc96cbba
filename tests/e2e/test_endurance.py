"""Default packs: every preset hovers at least 15 minutes on its own pack, on the simulation's own power
draw, and a 10-minute QGroundControl survey flies to completion on the defaults (issue 11).

The endurance figure (``vfc.sitl.hover_endurance``) runs the pack model at the hover rotor speed until the
terminal voltage falls below BATT_LOW_VOLT's default; the test that flies a hover checks that the simulated
vehicle really draws the current that figure assumes, so the figure cannot drift from the flight.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from survey_plan import write_survey

from sim import airframes
from vfc.app.cli import main
from vfc.app.options import RunOptions, build_simulation
from vfc.mission import load_mission
from vfc.sitl import BATTERIES, hover_endurance
from vfc.types import Mode


@pytest.mark.parametrize("name", airframes.names())
def test_every_preset_hovers_at_least_15_minutes_on_its_default_pack(name):
    """At least 900 s from full to the low-battery voltage, and the pack's capacity is BATT_CAPACITY's
    default (so the failsafe's mAh arithmetic counts the same pack)."""
    e = hover_endurance(name)
    assert e.seconds >= 900.0, (name, e)
    sim = build_simulation(RunOptions(airframe=name))
    assert sim.params["BATT_CAPACITY"] == BATTERIES[name].capacity_mah


def test_vfc_airframes_says_how_the_pack_is_sized_and_its_endurance(capsys):
    """Each preset's line gives its pack, the hover power and the endurance in minutes (0.1 min)."""
    assert main(["airframes"]) == 0
    out = capsys.readouterr().out
    for name in airframes.names():
        pack, e = BATTERIES[name], hover_endurance(name)
        assert f"pack {pack.cells}S {pack.capacity_mah:.0f} mAh" in out
        assert f"hover endurance {e.seconds / 60:.1f} min" in out
        assert f"{e.rotor_power_w:.0f} W at the rotors" in out


@pytest.mark.parametrize("name", airframes.names())
def test_the_simulated_hover_draws_the_current_the_figure_assumes(name):
    """GUIDED takeoff to 10 m, settle 20 s, then the mean battery current over 30 s of hover is the
    endurance figure's hover current within 5 % (the figure's is at full charge; the pack then sits about
    3 % lower in charge, so its voltage is lower and its current about 1 % higher; the controller's small
    corrections add a little)."""
    sim = build_simulation(RunOptions(airframe=name))
    v = sim.vehicle
    sim.run(30.0, until=lambda s: not s.fc.prearm_failures())
    assert v.set_mode(Mode.GUIDED).ok and v.arm().ok and v.takeoff(10.0).ok
    sim.run(60.0, until=lambda s: s.quad.position[2] > 9.5)
    sim.run(20.0)
    currents = []
    sim.observers.append(lambda s: currents.append(s.battery.current))
    sim.run(30.0)
    mean = sum(currents) / len(currents)
    assert mean == pytest.approx(hover_endurance(name).current_a, rel=0.05)


@pytest.mark.slow
def test_a_ten_minute_qgc_survey_flies_to_completion_on_the_defaults(tmp_path):
    """A QGC survey (complex item, 8 transects of 200 m at 50 m, camera trigger items, RTL: about 10
    minutes) flown by ``vfc fly --speedup max`` on the default airframe and pack: completed, no failsafe,
    at least 8 minutes of flight, energy left. With the old 2200 mAh pack the low-battery failsafe took over
    before the end."""
    plan = write_survey(tmp_path / "survey.plan", transects=8, length_m=200.0)
    assert len(load_mission(plan).items) > 40
    script = Path(sys.executable).with_name("vfc")
    cmd = [str(script)] if script.exists() else [sys.executable, "-m", "vfc"]
    done = subprocess.run([*cmd, "fly", str(plan), "--json", "--no-log", "--speedup", "max"],
                          capture_output=True, text=True, timeout=600, cwd=tmp_path)
    s = json.loads(done.stdout)
    assert done.returncode == 0 and s["completed"], (s, done.stderr)
    assert s["failsafes"] == [] and s["flight_time_s"] > 480.0, s
    assert s["energy_remaining_wh"] > 0.15 * (s["energy_used_wh"] + s["energy_remaining_wh"]), s
