"""``vfc log info`` says what happened (issue 11): armed time at the status channel's true rate, flight time
from takeoff to landing, the same max tracking error as ``vfc fly`` under one named definition, and a log
cut before its first chunk read as what it holds (metadata, no messages), as ``vfc log recover`` does.

Independent references: the arm and disarm events (``/events``, stamped at the controller tick they
happened), the true on-ground flag observed on every simulation tick, ``vfc fly --json``'s own summary,
and ``vfc log recover``'s counts.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.records import Chunk
from mcap.stream_reader import StreamReader

import logs
from logs.info import summarize
from logs.writer import FlightLogger
from vfc.app.cli import main
from vfc.app.options import RunOptions, build_simulation, run_record
from vfc.tracking import TRACKING_ERROR_OF
from vfc.types import Mode

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "tests" / "data" / "missions" / "square.waypoints"


@pytest.fixture(scope="module")
def flown(tmp_path_factory) -> tuple[dict, Path]:
    out = tmp_path_factory.mktemp("fly")
    script = Path(sys.executable).with_name("vfc")
    cmd = [str(script)] if script.exists() else [sys.executable, "-m", "vfc"]
    done = subprocess.run([*cmd, "fly", str(MISSION), "--json", "--log-dir", str(out)],
                          capture_output=True, text=True, timeout=300, cwd=out)
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    return summary, Path(summary["log"])


def _info_json(capsys, path: Path) -> dict:
    assert main(["log", "info", str(path), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_armed_time_is_the_time_between_arming_and_disarming(flown, capsys):
    """armed_s = disarm event time - arm event time, within 0.1 s (one /vehicle/status sample at 10 Hz).
    The old count took the 10 Hz channel for a 20 Hz one and gave half."""
    _, path = flown
    events = logs.read(path).events
    armed = [e["t"] for e in events if e["message"].startswith("Arming motors")]
    disarmed = [e["t"] for e in events if e["message"].startswith("Disarming motors")]
    assert len(armed) == 1 and len(disarmed) == 1, events
    info = _info_json(capsys, path)
    assert info["armed_s"] == pytest.approx(disarmed[0] - armed[0], abs=0.1)


def test_max_tracking_error_is_one_number_named_the_same_in_both(flown, capsys):
    """vfc fly's max_tracking_error_m equals vfc log info's for the same flight (1e-9 m: the same samples
    of the same value), and both name the definition (vfc.tracking.TRACKING_ERROR_OF)."""
    summary, path = flown
    info = _info_json(capsys, path)
    assert summary["max_tracking_error_m"] > 0.05
    assert info["max_tracking_error_m"] == pytest.approx(summary["max_tracking_error_m"], abs=1e-9)
    assert summary["max_tracking_error_of"] == info["max_tracking_error_of"] == TRACKING_ERROR_OF
    assert main(["log", "info", str(path)]) == 0
    assert f"max tracking error {summary['max_tracking_error_m']:.2f} m ({TRACKING_ERROR_OF})" in \
        capsys.readouterr().out


def test_flight_time_ends_at_the_landing_not_at_the_end_of_the_log(tmp_path):
    """Take off (GUIDED, 5 m), hover, LAND, then 30 s on the ground disarmed, all logged: flight_time_s is
    the true airborne time observed every tick (from leaving the ground to touchdown) within 0.1 s (two
    /vehicle/state samples at 20 Hz), not that plus the 30 s on the ground."""
    sim = build_simulation(RunOptions())
    logger = FlightLogger(tmp_path / "f.mcap", sim.vehicle, run_record(RunOptions(), sim))
    v = sim.vehicle
    sim.run(30.0, until=lambda s: not s.fc.prearm_failures())
    times = {"up": None, "down": None}

    def watch(s) -> None:
        if not s.quad.on_ground and times["up"] is None:
            times["up"] = s.time
        if s.quad.on_ground and times["up"] is not None and times["down"] is None:
            times["down"] = s.time
    sim.observers.append(watch)
    assert v.set_mode(Mode.GUIDED).ok and v.arm().ok and v.takeoff(5.0).ok
    sim.run(30.0)
    assert v.set_mode(Mode.LAND).ok
    sim.run(60.0, until=lambda s: not s.fc.armed)
    sim.run(30.0)
    logger.close()
    assert times["down"] is not None
    info = summarize(logs.read(logger.path))
    assert info.flight_time_s == pytest.approx(times["down"] - times["up"], abs=0.1)
    assert info.duration_s > info.flight_time_s + 29.0


def _first_chunk_offset(path: Path) -> int:
    with open(path, "rb") as f:
        reader = StreamReader(f, emit_chunks=True)
        for record in reader.records:
            if isinstance(record, Chunk):
                return f.tell() - len(record.data) - 100   # inside the chunk record's header, a torn record
    raise AssertionError("no chunk")


def test_a_log_cut_before_its_first_chunk_says_what_is_there(flown, tmp_path, capsys):
    """The file cut inside its first chunk keeps its header and metadata: vfc log info exits 0 and says it
    has metadata and no messages, with as many metadata records and attachments as vfc log recover copies
    (the old reader said "not a readable MCAP file ()", exit 2)."""
    _, path = flown
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:_first_chunk_offset(path)])
    assert main(["log", "info", str(cut)]) == 0
    text = capsys.readouterr().out
    assert "ends before its first chunk" in text and "no messages" in text, text
    assert "metadata   run, airframe, params, home, channels; attachments" in text, text
    info = _info_json(capsys, cut)
    assert info["messages"] == {} and info["complete"] is False
    assert main(["log", "recover", str(cut), "-o", str(tmp_path / "r.mcap")]) == 0
    said = capsys.readouterr().out
    assert f"0 messages of 0 complete chunks, {len(info['metadata'])} metadata records, " \
           f"{len(info['attachments'])} attachments" in said, said
