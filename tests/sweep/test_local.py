"""Sweeps on a LocalCluster of 2 worker processes: rows, errors in rows, timeouts, logs kept, resume, the
Python API's table, the CLI with its report, and a failed row replayed by ``vfc fly`` bit for bit."""

from __future__ import annotations

import json
import shlex
from pathlib import Path

import pytest
from sweep_harness import HOP, VFC, vfc

from vfc.sweep import Axes, run
from vfc.sweep.axes import parse_values
from vfc.sweep.engine import run_plan
from vfc.sweep.report import fly_command
from vfc.sweep.store import read_rows
from vfc.sweep.worker import MissionText, RunSettings

# The flight's own numbers: what `vfc fly --json` prints and a sweep row holds.
SAME = ("completed", "ended_by", "ended_detail", "items_total", "flight_time_s", "distance_m", "energy_used_wh",
        "energy_remaining_wh", "landing_error_m", "max_tracking_error_m", "crashed", "sim_time_s")

pytestmark = pytest.mark.slow   # real clusters of worker processes: minutes on a busy machine


def test_api_table_every_row_once_and_replay_bit_for_bit(local_client, tmp_path):
    axes = Axes(seeds=[0, 1], faults=["", "gps@10"], params={"SIM_BATT_RES": parse_values("--param", "0.02")})
    axes.winds = []
    results = tmp_path / "r.csv"
    table = run(HOP, axes, client=local_client, results=results,
                settings=RunSettings(keep_logs="failures", logs_dir=str(tmp_path / "logs")))
    rows = table.to_pylist()
    assert table.num_rows == 4 and [r["key"] for r in rows] == [r.key for r in axes.plan()]
    assert len(read_rows(results)) == 4
    assert len({r["worker"] for r in rows}) >= 1 and all(r["worker"].startswith("tcp://127.0.0.1:") for r in rows)
    calm = [r for r in rows if r["fault"] == ""]
    lost = [r for r in rows if r["fault"] == "gps@10"]
    assert all(r["completed"] and r["ended_by"] == "mission_complete" and r["log"] is None for r in calm)
    assert all(not r["completed"] and r["ended_by"] == "failsafe" and "gps@" in r["failsafes"] for r in lost)
    assert all(Path(r["log"]).is_file() and r["log"].endswith(".mcap") for r in lost)   # kept: a failure
    assert not any((tmp_path / "logs" / r["key"]).exists() for r in calm)
    for r in (lost[0], calm[1]):
        argv = shlex.split(fly_command(r))
        assert argv[:2] == ["vfc", "fly"]
        done = vfc(*argv[1:], "--json", "--no-log")
        assert done.stdout, done.stderr
        flown = json.loads(done.stdout)
        assert done.returncode == (0 if r["completed"] else 1), done.stderr
        assert {k: flown[k] for k in SAME} == {k: r[k] for k in SAME}   # == on floats: bit for bit
        assert len(flown["items_reached"]) == r["items_reached"]


def test_a_run_that_raises_or_times_out_records_it(local_client, tmp_path):
    axes = Axes(params={"SIM_ENGINE_MUL": [0.9, 1.5]})   # 1.5 is outside the parameter's range [0, 1]
    rows = run(HOP, axes, client=local_client, settings=RunSettings(keep_logs="none")).to_pylist()
    bad = next(r for r in rows if r["param.SIM_ENGINE_MUL"] == 1.5)
    good = next(r for r in rows if r["param.SIM_ENGINE_MUL"] == 0.9)
    assert bad["error"].startswith("ParamRangeError: SIM_ENGINE_MUL") and bad["completed"] is False
    assert good["error"] == "" and good["completed"]
    slow = run(HOP, Axes(), client=local_client, settings=RunSettings(keep_logs="none", timeout_s=1e-6))
    (row,) = slow.to_pylist()
    assert row["error"].startswith("RunTimeoutError: timed out") and row["completed"] is False


def test_resume_runs_only_what_is_missing(local_client, tmp_path):
    axes = Axes(seeds=[0, 1, 2, 3])
    results = tmp_path / "r.csv"
    mission = MissionText.read(str(HOP))
    settings = RunSettings(keep_logs="none")
    first = run_plan(mission, axes, results, client=local_client, settings=settings)
    lines = results.read_bytes().splitlines(keepends=True)
    results.write_bytes(b"".join(lines[:3]) + lines[3][:25])   # header, 2 rows, half of the third: killed
    again = run_plan(mission, axes, results, client=local_client, resume=True, settings=settings)
    after = results.read_bytes()
    assert after.startswith(b"".join(lines[:3]))   # what was done is untouched
    rows = read_rows(results)
    assert sorted(r["key"] for r in rows) == sorted(r.key for r in axes.plan())   # each run once
    kept = {r["key"]: r for r in read_rows(results)[:2]}
    assert all(r["wall_time_s"] == kept[r["key"]]["wall_time_s"] for r in again if r["key"] in kept)
    assert [r["flight_time_s"] for r in again] == [r["flight_time_s"] for r in first]
    nothing = run_plan(mission, axes, results, client=None, resume=True, settings=settings)   # no cluster needed
    assert len(nothing) == 4 and results.read_bytes() == after


def test_cli_sweep_and_report(tmp_path):
    results = tmp_path / "out.csv"
    done = vfc("sweep", str(HOP), "--seed", "0", "--wind", "0:8:8,0:180:180", "--workers", "2", "-o", str(results),
               "--no-progress", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "the product of the axes, 4 runs" in done.stderr and "4 runs, " in done.stdout
    again = vfc("sweep", str(HOP), "--seed", "0", "-o", str(results), cwd=tmp_path)
    assert again.returncode == 2 and "exists; --resume" in again.stderr
    report = vfc("sweep", "report", str(results), "--png", str(tmp_path / "r.png"))
    assert report.returncode == 0, report.stderr
    assert "4 runs; completed" in report.stdout and "by wind_speed:" in report.stdout
    assert (tmp_path / "r.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(("args", "says"), [
    (["--seed", "x"], "--seed: 'x' is not a number"),
    (["--param", "SIM_NOPE=1"], "unknown parameter SIM_NOPE"),
    (["--wind", "1,2,3,4"], "--wind: expected SPD,DIR[,GUST]"),
    (["--fault", "gps"], "--fault: 'gps' is not"),
])
def test_cli_bad_axis_exits_2_naming_it(args, says, tmp_path):
    done = vfc("sweep", str(HOP), *args, "--dry-run")
    assert done.returncode == 2 and says in done.stderr, done.stderr


def test_vfc_launcher_is_the_installed_cli():
    assert VFC[-1].endswith("sys.exit(main())")


def test_cli_sweep_file_and_flags_over_it(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(f'mission = "{HOP}"\nseed = "0:2"\nwind = ["0:12:3,0:360:45"]\n')
    done = vfc("sweep", "--file", str(f), "--dry-run")
    assert done.returncode == 0 and "the product of the axes, 120 runs" in done.stdout, done.stderr
    done = vfc("sweep", "--file", str(f), "--seed", "5", "--runs", "7", "--dry-run")   # flags replace the file's
    assert done.returncode == 0 and "7 sampled runs" in done.stdout and "'seed': 5" in done.stdout
