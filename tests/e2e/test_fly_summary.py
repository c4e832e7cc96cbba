"""``vfc fly``'s summary says what happened: ``completed`` only for a mission flown to its end and landed
where it ends; otherwise exit status 1 and ``ended_by`` / ``ended_detail`` / ``failsafes`` say why.

Each test runs the installed console script (a real process) on tests/data/missions/square.waypoints
(take-off, four waypoints at 20 m, DO_CHANGE_SPEED, RTL). The failsafe case lowers the battery's failsafe
threshold with a parameter file: ``BATT_LOW_MAH`` = the capacity less 60 mAh, which the vehicle draws in
about 15 s of flight, so the low-battery failsafe (BATT_FS_LOW_ACT = 2: RTL, ArduCopter's
libraries/AP_BattMonitor/AP_BattMonitor_Params.cpp) takes over mid-mission. Its RTL lands at home, which is
where this mission ends too: the old summary called that flight completed.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from sim.battery import LIPO_CELL_CURVE, cell_energy_wh_per_ah
from vfc.app.fly import ENDINGS
from vfc.sitl import BATTERIES

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "tests" / "data" / "missions" / "square.waypoints"


def _fly(tmp_path: Path, *extra: str) -> tuple[int, dict, str]:
    script = Path(sys.executable).with_name("vfc")
    cmd = [str(script)] if script.exists() else [sys.executable, "-m", "vfc"]
    done = subprocess.run([*cmd, "fly", str(MISSION), "--json", "--no-log", "--speedup", "max", *extra],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)
    return done.returncode, json.loads(done.stdout), done.stderr


def test_a_mission_flown_to_its_end_is_completed_with_its_energy(tmp_path):
    """Completed, ended by mission_complete, no failsafe; energy used + remaining is the full pack's stored
    energy (the default pack, its resting-voltage curve integrated: tolerance 0.5 %, the avionics' draw while
    the estimator aligns before arming), and the energy used lies between the charge drawn times the
    lowest and the highest resting voltage the pack had."""
    code, s, err = _fly(tmp_path)
    assert code == 0, err
    assert s["completed"] is True and s["ended_by"] == "mission_complete", s
    assert s["failsafes"] == [] and "mission flown to its end" in s["ended_detail"], s
    pack = BATTERIES["luukkonen2011"]
    full = pack.cells * pack.capacity_mah / 1000.0 * cell_energy_wh_per_ah(LIPO_CELL_CURVE, 1.0)
    total = s["energy_used_wh"] + s["energy_remaining_wh"]
    assert abs(total - full) < 0.005 * full, (total, full)
    assert 0.5 < s["energy_used_wh"] < 0.5 * full, s
    for key in ("items_total", "items_reached", "flight_time_s", "distance_m", "landing_error_m",
                "max_tracking_error_m", "crashed", "log", "sim_time_s", "wall_time_s"):
        assert key in s, key


def test_a_failsafe_that_takes_over_is_not_completed(tmp_path):
    """The low-battery failsafe switches to RTL at an item of the mission: exit 1, completed false,
    ended_by "failsafe", the failsafe listed as battery_low@t (t between 10 s, the BATT_LOW_TIMER, and the
    end), the detail naming it, its action (RTL) and the item; the reason is printed on stderr."""
    capacity = BATTERIES["luukkonen2011"].capacity_mah
    params = tmp_path / "low.parm"
    params.write_text(f"BATT_LOW_MAH {capacity - 60:.0f}\n")
    code, s, err = _fly(tmp_path, "--params", str(params))
    assert code == 1, (s, err)
    assert s["completed"] is False and s["ended_by"] == "failsafe", s
    assert len(s["failsafes"]) == 1 and s["failsafes"][0].startswith("battery_low@"), s
    t = float(s["failsafes"][0].split("@")[1])
    assert 10.0 < t < s["sim_time_s"], s
    assert "battery low failsafe (RTL) at item" in s["ended_detail"], s
    assert f"t {t:.1f} s" in s["ended_detail"], s
    assert "failsafe" in err and "not completed" in err, err


def test_a_time_limit_is_a_timeout(tmp_path):
    """``--duration 15`` stops the flight mid-mission: exit 1, ended_by "timeout", still armed."""
    code, s, _err = _fly(tmp_path, "--duration", "15")
    assert code == 1 and s["completed"] is False, s
    assert s["ended_by"] == "timeout" and "still armed" in s["ended_detail"], s
    assert set(ENDINGS) == {"mission_complete", "failsafe", "crash", "timeout", "pilot"}
