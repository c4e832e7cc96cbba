"""The results file (append, torn line, resume checks, exact floats) and the report's statistics."""

from __future__ import annotations

import math
import shlex
from pathlib import Path

import pytest

from vfc.sweep.report import badness, fly_command, format_report, plot_report, rates_by, wilson
from vfc.sweep.store import ResultsFile, ResultsFileError, columns_for, read_results, read_rows

COLUMNS = columns_for(["seed", "airframe", "wind_speed", "wind_dir", "wind_gust", "fault", "param.SIM_BATT_RES"])


def row(key: str, **kw) -> dict:
    base = {"key": key, "mission": "m.plan", "seed": 0, "airframe": "luukkonen2011", "wind_speed": 0.1 + 0.2,
            "wind_dir": 45.0, "wind_gust": 0.0, "fault": "", "param.SIM_BATT_RES": None, "completed": True,
            "ended_by": "mission_complete", "items_reached": 3, "items_total": 3, "landing_error_m": 1 / 3,
            "crashed": False, "failsafes": "", "error": ""}
    return {**base, **kw}


def test_rows_read_back_exactly(tmp_path):
    path = tmp_path / "r.csv"
    store = ResultsFile(path, COLUMNS).open(resume=False)
    assert store.add(row("a")) and store.add(row("b", completed=False, ended_detail='say "x", y'))
    assert not store.add(row("a"))   # a key is written once
    store.close()
    rows = read_rows(path)
    assert [r["key"] for r in rows] == ["a", "b"]
    assert rows[0]["wind_speed"] == 0.1 + 0.2 and rows[0]["landing_error_m"] == 1 / 3   # bit for bit
    assert rows[0]["param.SIM_BATT_RES"] is None and rows[0]["log"] is None and rows[1]["completed"] is False
    assert rows[1]["ended_detail"] == 'say "x", y'
    table = read_results(path)
    assert table.num_rows == 2 and str(table.schema.field("completed").type) == "bool"


def test_resume_drops_a_torn_line_and_keeps_the_rest(tmp_path):
    path = tmp_path / "r.csv"
    store = ResultsFile(path, COLUMNS).open(resume=False)
    store.add(row("a"))
    store.close()
    whole = path.read_bytes()
    path.write_bytes(whole + b"b,m.plan,0,luukk")   # killed while writing row b
    with pytest.raises(ResultsFileError, match="exists; --resume"):
        ResultsFile(path, COLUMNS).open(resume=False)
    store = ResultsFile(path, COLUMNS).open(resume=True)
    assert set(store.rows) == {"a"}
    store.add(row("b"))
    store.close()
    assert path.read_bytes().startswith(whole) and [r["key"] for r in read_rows(path)] == ["a", "b"]


def test_resume_refuses_another_sweeps_file(tmp_path):
    path = tmp_path / "r.csv"
    ResultsFile(path, COLUMNS).open(resume=False).close()
    with pytest.raises(ResultsFileError, match="are not this sweep's"):
        ResultsFile(path, COLUMNS[:-1]).open(resume=True)


@pytest.mark.parametrize(("k", "n", "low", "high"), [
    (0, 10, 0.0, 0.27753),     # z^2 / (n + z^2)
    (10, 10, 0.72247, 1.0),
    (5, 10, 0.23659, 0.76341),
    (81, 263, 0.25529, 0.36621),   # (k + z^2/2)/(n + z^2) -+ z/(n + z^2) sqrt(k(n-k)/n + z^2/4), by hand
])
def test_wilson_interval(k, n, low, high):
    r = wilson(k, n)
    assert r.low == pytest.approx(low, abs=2e-5) and r.high == pytest.approx(high, abs=2e-5)
    assert r.low <= k / n <= r.high


def test_rates_worst_and_report_text():
    rows = [row("a", wind_speed=0.0), row("b", wind_speed=12.0, completed=False, ended_by="crash", crashed=True),
            row("c", wind_speed=12.0, completed=False, error="KilledWorker: x", ended_by=None),
            row("d", wind_speed=12.0, completed=False, ended_by="failsafe", items_reached=1)]
    rates = rates_by(rows, "wind_speed")
    assert (rates[0.0].completed, rates[0.0].n, rates[12.0].completed, rates[12.0].n) == (1, 1, 0, 3)
    assert [r["key"] for r in sorted(rows, key=badness)] == ["c", "b", "d", "a"]
    text = format_report(rows)
    assert "4 runs; completed" in text and "by wind_speed:" in text and "worst 3 run(s)" in text
    assert text.index("KilledWorker") < text.index("crash")


def test_fly_command_quotes_and_carries_every_axis():
    r = row("a", mission="my missions/m.plan", seed=7, wind_speed=3.0000000000000004, wind_dir=90.0,
            wind_gust=1.5, fault="gps@30+motor1@40:0.5", **{"param.SIM_BATT_RES": 0.1})
    argv = shlex.split(fly_command(r))
    assert argv[:3] == ["vfc", "fly", "my missions/m.plan"]
    assert argv[argv.index("--wind") + 1] == "3.0000000000000004,90.0,1.5"
    assert argv[argv.index("--param") + 1] == "SIM_BATT_RES=0.1"
    assert [argv[i + 1] for i, a in enumerate(argv) if a == "--fault"] == ["gps@30", "motor1@40:0.5"]


def test_plot_writes_a_png(tmp_path):
    pytest.importorskip("matplotlib")
    rows = [row(str(i), wind_speed=float(s), wind_dir=float(d), completed=s < 9, energy_remaining_wh=20.0 - s)
            for i, (s, d) in enumerate((s, d) for s in (0, 6, 12) for d in (0, 90, 180, 270))]
    out = plot_report(rows, str(tmp_path / "r.png"))
    data = Path(out).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert not math.isnan(wilson(3, 4).rate)


def test_wind_grid_shows_where_completion_stops():
    rows = [row(f"{s}-{d}", wind_speed=float(s), wind_dir=float(d), completed=s < 12) for s in (0, 6, 12)
            for d in (0, 90)]
    grid = format_report(rows).split("completed/runs by wind speed")[1].splitlines()
    assert grid[1].split() == ["speed", "0", "90"]
    assert grid[2].split() == ["0", "1/1", "1/1"] and grid[4].split() == ["12", "0/1", "0/1"]


def test_sweep_report_is_its_own_command():
    from vfc.sweep.cli import sweep_argv

    assert sweep_argv(["sweep", "report", "r.csv"]) == ["sweep-report", "r.csv"]
    assert sweep_argv(["-v", "sweep", "report", "r.csv"]) == ["-v", "sweep-report", "r.csv"]
    assert sweep_argv(["sweep", "./report", "--seed", "1"]) == ["sweep", "./report", "--seed", "1"]
    assert sweep_argv(["fly", "report"]) == ["fly", "report"]
