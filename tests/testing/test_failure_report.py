"""A test that fails gets a report section per vehicle: where its MCAP log is, ``vfc log info`` of it, and
the plot; a passing test's log is deleted unless ``--vfc-keep-logs``. Shown with a real pytest run in a
subprocess of a test file that fails on purpose."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

USER_TESTS = '''
def test_passes(vfc_vehicle):
    assert vfc_vehicle.truth().on_ground


def test_fails_on_purpose(vfc_vehicle):
    vfc_vehicle.wait_until(lambda: vfc_vehicle.time > 3.0, sim_seconds=5)
    assert vfc_vehicle.truth().armed, "the vehicle was never armed"
'''


@pytest.mark.slow
def test_a_failing_test_reports_the_vehicle_log_and_a_passing_one_deletes_it(run_user_tests, tmp_path: Path):
    result = run_user_tests(USER_TESTS)
    out = result.stdout
    assert result.returncode == 1, out + result.stderr
    assert "1 failed, 1 passed" in out, out
    section = out[out.index("Captured vfc vehicle sysid 1 call"):]
    logs = re.findall(r"^MCAP log: (.+\.mcap)$", section, re.M)
    assert len(logs) == 1, section
    log = Path(logs[0])
    assert log.is_file() and "test_fails_on_purpose" in str(log)
    assert f"vfc log info {log}:" in section
    assert re.search(r"^complete +yes \(closed cleanly\)$", section, re.M), section   # vfc log info's lines
    assert re.search(r"^modes +STABILIZE 0\.00-", section, re.M), section
    duration = float(re.search(r"^duration +([0-9.]+) s simulated", section, re.M).group(1))
    assert duration >= 3.0                              # the failing test ran the vehicle past 3 simulated s
    plot = re.search(r"^plot: (.+\.png)$", section, re.M)
    assert plot is not None and Path(plot.group(1)).stat().st_size > 10_000, section   # matplotlib is in [test]
    assert "the vehicle was never armed" in out
    kept = sorted((tmp_path / "base").rglob("*.mcap"))
    assert kept == [log]                               # the passing test's log was deleted


@pytest.mark.slow
def test_keep_logs_keeps_the_passing_tests_log(run_user_tests, tmp_path: Path):
    result = run_user_tests(USER_TESTS, "--vfc-keep-logs", "-k", "passes")
    assert result.returncode == 0, result.stdout + result.stderr
    kept = list((tmp_path / "base").rglob("*.mcap"))
    assert len(kept) == 1 and "test_passes" in str(kept[0]), kept
    assert "Captured vfc vehicle" not in result.stdout
