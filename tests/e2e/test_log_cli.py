"""A logged mission flight, read back three ways, and the ``vfc log`` commands on it.

One ``vfc fly tests/data/missions/square.waypoints --json --log-dir DIR`` (the installed console script, a
real process) makes the log every test of this module reads; its JSON summary is what the log's numbers
are checked against. The log is read with ``logs.read``, with the plain ``mcap`` reader and the decoders
a Foxglove-style tool uses (``mcap_ros1``'s ROS 1 decoder built from the schema embedded in the file;
``json.loads`` for the JSON channels, checked against their embedded JSON Schema), and through
``vfc log info | export | plot | recover``. The ``vfc log`` commands run in-process through
``vfc.app.cli.main`` (the console script's entry point) except one, which runs as a process to hold the script
wired.
"""

from __future__ import annotations

import csv
import io
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.decoder import DecoderFactory
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap_ros1.decoder import DecoderFactory as Ros1DecoderFactory

import logs
from logs import channels as ch
from logs.export import stem
from vfc.app.cli import main
from vfc.mission import load_mission

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "tests" / "data" / "missions" / "square.waypoints"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _vfc() -> list[str]:
    script = Path(sys.executable).with_name("vfc")
    return [str(script)] if script.exists() else [sys.executable, "-m", "vfc"]


class Flown:
    """The flight of this module: its JSON summary, its log file and the log as ``logs.read`` gives it."""

    def __init__(self, summary: dict, path: Path) -> None:
        self.summary = summary
        self.path = path
        self.log = logs.read(path)


@pytest.fixture(scope="module")
def flown(tmp_path_factory) -> Flown:
    out = tmp_path_factory.mktemp("flight")
    done = subprocess.run([*_vfc(), "fly", str(MISSION), "--json", "--log-dir", str(out / "logs")],
                          capture_output=True, text=True, timeout=120, cwd=out)
    assert done.returncode == 0, f"vfc fly failed ({done.returncode}):\n{done.stdout}\n{done.stderr}"
    summary = json.loads(done.stdout)
    assert summary["completed"] and summary["log"], summary
    path = Path(summary["log"])
    assert path.parent == out / "logs", f"the log went to {path}, not to --log-dir"
    return Flown(summary, path)


def _vfc_log(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(["log", *argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


# --- must-show 1: logs.read ------------------------------------------------------------------------------

def test_state_series_reads_back_at_the_documented_rate(flown):
    """The state series has the documented fields; t rises by exactly 1 / log rate (metadata
    ``run.log_rate_hz``; tolerance 1e-9 s, the clock is an integer tick count) from the first sample to the
    end of the flight (within two samples of the summary's ``sim_time_s``)."""
    flight = flown.log
    assert flight.complete, "a cleanly closed run must leave a complete file"
    s = flight.series("/vehicle/state")
    for name in ("t", "x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "p", "q", "r"):
        assert name in s, f"/vehicle/state has no field {name}"
        assert len(s[name]) == flight.topics["/vehicle/state"]
    rate = float(flight.metadata["run"]["log_rate_hz"])
    assert rate > 0
    dt = np.diff(s["t"])
    assert np.all(dt > 0), "t must increase"
    assert np.max(np.abs(dt - 1.0 / rate)) < 1e-9, f"t steps {dt.min()}..{dt.max()} s, not 1/{rate:g} s"
    assert s["t"][0] <= 1.0 / rate + 1e-9, "logging starts with the run"
    assert abs(s["t"][-1] - flown.summary["sim_time_s"]) <= 2.0 / rate, "the log covers the whole flight"
    slow = float(flight.metadata["run"]["log_slow_rate_hz"])
    for c in ch.NUMERIC_CHANNELS:   # the fast channels on the state's clock, the slow ones on theirs
        t = flight.series(c.topic)["t"]
        if c.topic in ("/vehicle/sensors", "/vehicle/status"):
            assert np.max(np.abs(np.diff(t) - 1.0 / slow)) < 1e-9, c.topic
        else:
            np.testing.assert_array_equal(t, s["t"], err_msg=c.topic)


def test_state_values_match_the_flight(flown):
    """Max altitude = the mission altitude within 0.5 m; it ends on the ground where the summary says it
    landed (its distance from home, the estimate at the first armed sample, = the summary's landing error
    within 0.02 m: the vehicle is at rest then and the sample is at most one log period after arming);
    never crashed; the attitude stays within 45 deg and the rotor
    speeds within the airframe's limits (from the metadata ``airframe``)."""
    flight = flown.log
    s = flight.series("/vehicle/state")
    altitude = max(it.z for it in load_mission(str(MISSION)).items if it.command == 16)
    assert abs(s["z"].max() - altitude) < 0.5, f"max altitude {s['z'].max():.2f} m, mission {altitude} m"
    assert s["on_ground"][-1] == 1.0 and not s["crashed"].any()
    est, status = flight.series("/vehicle/estimate"), flight.series("/vehicle/status")
    armed = int(np.argmax(status["armed"] == 1))   # home is where it armed, on its estimate
    landed = math.hypot(s["x"][-1] - est["x"][armed], s["y"][-1] - est["y"][armed])
    assert abs(landed - flown.summary["landing_error_m"]) < 0.02, (landed, flown.summary["landing_error_m"])
    assert np.degrees(np.abs(s["roll"])).max() < 45 and np.degrees(np.abs(s["pitch"])).max() < 45
    speed = np.hypot(s["vx"], s["vy"])
    assert 1.0 < speed.max() < 20.0, f"max ground speed {speed.max():.1f} m/s"
    m = flight.series("/vehicle/motors")
    w_max = json.loads(flight.metadata["airframe"]["max_rotor_speed"])
    for k in range(1, 5):
        assert m[f"actual{k}"].min() >= 0.0 and m[f"actual{k}"].max() <= w_max + 1e-6
    reached = [e["item"] for e in flight.vehicle_events if e["kind"] == "mission_reached"]
    assert reached == flown.summary["items_reached"]


# --- must-show 1: the plain mcap reader and Foxglove-style decoders --------------------------------------

class JsonDecoderFactory(DecoderFactory):
    """JSON messages with a JSON Schema: ``json.loads``, as Foxglove decodes them."""

    def decoder_for(self, message_encoding, schema):
        if message_encoding == "json" and schema is not None and schema.encoding == "jsonschema":
            return json.loads
        return None


_JSON_TYPES = {"object": dict, "array": list, "string": str, "number": (int, float), "integer": int,
               "null": type(None)}


def _is_type(value, want: str) -> bool:
    if isinstance(value, bool):
        return False
    return isinstance(value, _JSON_TYPES[want]) and not (want == "integer" and isinstance(value, float))


def _schema_mismatch(value, schema: dict, where: str = "") -> str | None:
    """Where ``value`` breaks ``schema`` (types, declared properties; an unknown key breaks it), or None."""
    want = schema.get("type")
    if want is not None:
        wants = want if isinstance(want, list) else [want]
        if not any(_is_type(value, w) for w in wants):
            return f"{where or '.'}: {type(value).__name__} is not {want}"
    if want == "object":
        props = schema.get("properties", {})
        for key, item in value.items():
            if key not in props:
                return f"{where}.{key}: not in the schema"
            bad = _schema_mismatch(item, props[key], f"{where}.{key}")
            if bad:
                return bad
    if want == "array" and "items" in schema:
        for i, item in enumerate(value):
            bad = _schema_mismatch(item, schema["items"], f"{where}[{i}]")
            if bad:
                return bad
    return None


def test_plain_mcap_reader_decodes_every_channel_by_its_embedded_schema(flown):
    """Every message of every channel decodes with the decoder its embedded schema selects (ROS 1 from the
    ``ros1msg`` text, JSON checked against its ``jsonschema``); the file's summary counts every message;
    each numeric field equals ``logs.read``'s array exactly (NaN where NaN); /tf, /vehicle/gps, /events and
    /mission say exactly what the state, sensors and ``logs.read`` say at the same log time."""
    flight = flown.log
    decoded: dict[str, list] = {}
    times: dict[str, list[int]] = {}
    with open(flown.path, "rb") as f:
        reader = make_reader(f, decoder_factories=[Ros1DecoderFactory(), JsonDecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes, "a complete log is indexed"
        assert summary.statistics.message_count == sum(flight.topics.values())
        encodings = {c.topic: (c.message_encoding, summary.schemas[c.schema_id])
                     for c in summary.channels.values()}
        assert set(encodings) == set(flight.topics)
        for topic, (enc, schema) in encodings.items():
            assert (enc, schema.encoding) in (("ros1", "ros1msg"), ("json", "jsonschema")), topic
            if enc == "json":
                assert schema.name == ch.JSON_CHANNELS[topic], "Foxglove keys its panels on the schema name"
        json_schemas = {s.id: json.loads(s.data) for s in summary.schemas.values()
                        if s.encoding == "jsonschema"}
        for schema, channel, message, obj in reader.iter_decoded_messages():
            decoded.setdefault(channel.topic, []).append(obj)
            times.setdefault(channel.topic, []).append(message.log_time)
            if schema.encoding == "jsonschema":
                bad = _schema_mismatch(obj, json_schemas[schema.id])
                assert bad is None, f"{channel.topic} message at {message.log_time}: {bad}"
    assert {t: len(v) for t, v in decoded.items()} == {t: n for t, n in flight.topics.items() if n}
    for c in ch.NUMERIC_CHANNELS:
        series = flight.series(c.topic)
        for name in c.fields:
            values = np.array([getattr(m, name) for m in decoded[c.topic]])
            np.testing.assert_array_equal(values, series[name], err_msg=f"{c.topic}.{name}")
    state = flight.series("/vehicle/state")
    at = {ns: i for i, ns in enumerate(flight.log_times("/vehicle/state"))}
    matched = 0
    for ns, tf in zip(times["/tf"], decoded["/tf"]):
        if ns in at:
            i = at[ns]
            tr, rot = tf["translation"], tf["rotation"]
            assert (tr["x"], tr["y"], tr["z"]) == (state["x"][i], state["y"][i], state["z"][i])
            quat = tuple(state[k][i] for k in ("qw", "qx", "qy", "qz"))
            assert (rot["w"], rot["x"], rot["y"], rot["z"]) == quat
            assert tf["parent_frame_id"] == "world" and tf["child_frame_id"] == "base_link"
            matched += 1
    assert matched >= len(decoded["/tf"]) // 3, "the 10 Hz /tf shares a tick with the state every 0.2 s"
    sensors = flight.series("/vehicle/sensors")   # on its own (10 Hz) clock
    at_sensors = {int(ns): i for i, ns in enumerate(flight.log_times("/vehicle/sensors"))}
    checked = 0
    for ns, fix in zip(times["/vehicle/gps"], decoded["/vehicle/gps"]):
        if ns in at_sensors:
            i = at_sensors[ns]
            assert (fix["latitude"], fix["longitude"]) == (sensors["gps_lat"][i], sensors["gps_lon"][i])
            checked += 1
    assert checked >= len(decoded["/vehicle/gps"]) // 2, "the 5 Hz fix shares a tick with the 10 Hz sensors"
    assert [e["message"] for e in decoded["/events"]] == [e["message"] for e in flight.events]
    assert decoded["/mission"] == flight.missions()
    with open(flown.path, "rb") as f:
        reader = make_reader(f)
        assert [a.name for a in reader.iter_attachments()] == [n for n, _ in flight.attachments]
        assert {m.name for m in reader.iter_metadata()} >= {"run", "airframe", "params", "home", "channels"}


# --- vfc log info -----------------------------------------------------------------------------------------

def test_log_info_json_agrees_with_the_flight_summary(flown, capsys):
    """``vfc log info --json`` against ``vfc fly --json``: items reached and their count exactly; crash
    exactly; distance within 0.5 % (the summary sums the 400 Hz ticks, info the logged samples); flight
    time within two samples; max tracking error within the estimator's largest position error (the
    summary measures the true position, the status channel the estimate) + 0.1 m for sampling."""
    code, out, _ = _vfc_log(capsys, "info", str(flown.path), "--json")
    assert code == 0
    info, summary = json.loads(out), flown.summary
    rate = info["log_rate_hz"]
    assert info["complete"] is True and info["airframe"] == "luukkonen2011" and info["seed"] == 0
    assert info["vfc_version"] == logs.read(flown.path).run["vfc_version"]
    assert info["items_reached"] == summary["items_reached"]
    assert info["items_total"] == summary["items_total"]
    assert (len(info["crashes"]) > 0) == summary["crashed"]
    assert info["distance_m"] == pytest.approx(summary["distance_m"], rel=0.005)
    assert abs(info["flight_time_s"] - summary["flight_time_s"]) <= 2.0 / rate
    assert abs(info["duration_s"] - summary["sim_time_s"]) <= 2.0 / rate
    est = flown.log.series("/vehicle/estimate")
    est_error = float(np.sqrt(est["err_x"] ** 2 + est["err_y"] ** 2 + est["err_z"] ** 2).max())
    assert abs(info["max_tracking_error_m"] - summary["max_tracking_error_m"]) <= est_error + 0.1
    assert [m["mode"] for m in info["modes"]] == ["STABILIZE", "AUTO"], "disarmed on the ground, then AUTO"
    auto = info["modes"][1]
    assert auto["end"] - auto["start"] == pytest.approx(info["duration_s"] - info["modes"][0]["end"] +
                                                        info["modes"][0]["start"], abs=2.0 / rate)
    assert info["messages"] == flown.log.topics
    assert info["failsafes"] == []


def test_log_info_text_names_the_numbers(flown, capsys):
    """The plain ``vfc log info`` (a real process) prints the same numbers as ``--json``."""
    done = subprocess.run([*_vfc(), "log", "info", str(flown.path)], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    _, out, _ = _vfc_log(capsys, "info", str(flown.path), "--json")
    info = json.loads(out)
    text = done.stdout
    assert "complete   yes" in text
    assert f"{info['distance_m']:.1f} m flown" in text
    assert f"{len(info['items_reached'])} reached: " + ", ".join(map(str, info["items_reached"])) in text
    assert "crashes    none" in text
    for topic, n in info["messages"].items():
        assert any(line.split() == [topic, str(n)] for line in text.splitlines()), f"no count of {topic}"


# --- must-show 6: export and plot ------------------------------------------------------------------------

def _csv_rows(path: Path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def test_export_csv_row_counts_and_values_match_the_log(flown, capsys, tmp_path):
    """One CSV per numeric channel (header = field names, rows = messages, values exactly the log's), and
    events, MAVLink in/out and parameter changes with one row per message; the mission attachment as is."""
    flight = flown.log
    code, _, _ = _vfc_log(capsys, "export", str(flown.path), "--format", "csv", "-o", str(tmp_path / "csv"))
    assert code == 0
    d = tmp_path / "csv"
    for c in ch.NUMERIC_CHANNELS:
        header, rows = _csv_rows(d / f"{stem(c.topic)}.csv")
        assert tuple(header) == c.fields
        assert len(rows) == flight.topics[c.topic], c.topic
        values = np.array(rows, dtype=float)
        series = flight.series(c.topic)
        for i, name in enumerate(c.fields):
            np.testing.assert_array_equal(values[:, i], series[name], err_msg=f"{c.topic}.{name}")
    for name, topic in (("events", "/events"), ("mavlink_in", "/mavlink/in"), ("mavlink_out", "/mavlink/out"),
                        ("params", "/params"), ("mavlink_link", "/mavlink/link")):
        header, rows = _csv_rows(d / f"{name}.csv")
        assert len(rows) == flight.topics[topic], name
    header, rows = _csv_rows(d / "events.csv")
    assert header[0] == "t"
    assert [r[header.index("message")] for r in rows] == [e["message"] for e in flight.events]
    assert _csv_rows(d / "mavlink_in.csv")[0] == ["t", "name", "msgid", "sysid", "compid", "link", "peer",
                                                 "wall_time", "data"]
    for name, data in flight.attachments:
        assert (d / name).read_bytes() == data


def test_export_npz_has_every_numeric_channel(flown, capsys, tmp_path):
    """One .npz, a key ``<channel>.<field>`` per numeric field, each array exactly the log's series."""
    flight = flown.log
    code, out, _ = _vfc_log(capsys, "export", str(flown.path), "--format", "npz", "-o", str(tmp_path))
    assert code == 0
    path = Path(out.strip())
    assert path.parent == tmp_path and path.suffix == ".npz"
    with np.load(path) as npz:
        expected = {f"{stem(c.topic)}.{f}" for c in ch.NUMERIC_CHANNELS for f in c.fields}
        expected |= {"mavlink_link.t", "mavlink_link.gcs_lost"}
        assert set(npz.files) == expected
        for c in ch.NUMERIC_CHANNELS:
            series = flight.series(c.topic)
            for name in c.fields:
                arr = npz[f"{stem(c.topic)}.{name}"]
                assert len(arr) == flight.topics[c.topic]
                np.testing.assert_array_equal(arr, series[name], err_msg=f"{c.topic}.{name}")


def test_plot_writes_a_report_png(flown, capsys, tmp_path):
    """A PNG (signature, IHDR at least 1200 x 800 px) of non-trivial size (> 100 kB: six panels of data)."""
    out = tmp_path / "report.png"
    code, printed, _ = _vfc_log(capsys, "plot", str(flown.path), "-o", str(out))
    assert code == 0 and printed.strip() == str(out)
    data = out.read_bytes()
    assert data[:8] == PNG_MAGIC
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert width >= 1200 and height >= 800, (width, height)
    assert len(data) > 100_000, f"{len(data)} bytes"


# --- recover ----------------------------------------------------------------------------------------------

def _chunks(path: Path) -> list[tuple[int, int, list[Message]]]:
    """(start, end, messages) of every chunk of a file, by the plain mcap stream reader."""
    data = path.read_bytes()
    f = io.BytesIO(data)
    records = StreamReader(f, emit_chunks=True).records
    out, start = [], f.tell()
    for record in records:
        end = f.tell()
        if isinstance(record, Chunk):
            out.append((start, end, [r for r in breakup_chunk(record) if isinstance(r, Message)]))
        start = end
    return out


def test_recover_a_log_cut_in_the_middle_of_a_chunk(flown, capsys, tmp_path):
    """Cut the file's bytes in the middle of a chunk: ``vfc log recover`` writes ``<name>.recovered.mcap``,
    a complete, indexed file with every message of the complete chunks before the cut (same payloads, log
    times and order), the metadata and the attachment; nothing of the torn chunk."""
    chunks = _chunks(flown.path)
    k = len(chunks) // 2
    start, end, _ = chunks[k]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(flown.path.read_bytes()[: (start + end) // 2])
    torn = logs.read(cut)
    assert not torn.complete
    code, out, _ = _vfc_log(capsys, "recover", str(cut))
    assert code == 0
    rec = tmp_path / "cut.recovered.mcap"
    assert out.startswith(str(rec))
    kept = [m for _, _, msgs in chunks[:k] for m in msgs]
    fixed = logs.read(rec)
    assert fixed.complete
    assert sum(fixed.topics.values()) == len(kept)
    with open(flown.path, "rb") as f:
        by_id = {c.id: c.topic for c in make_reader(f).get_summary().channels.values()}
    for topic in flown.log.topics:
        want = [m for m in kept if by_id[m.channel_id] == topic]
        assert fixed.raw(topic) == [m.data for m in want], topic
        assert list(fixed.log_times(topic)) == [m.log_time for m in want], topic
        assert fixed.raw(topic) == torn.raw(topic), topic
    for name, meta in flown.log.metadata.items():
        assert fixed.metadata[name] == meta, name
    assert fixed.metadata["recovered"]["source"] == str(cut)
    assert fixed.attachments == flown.log.attachments
    with open(rec, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics.message_count == len(kept) and summary.chunk_indexes
    code, out, _ = _vfc_log(capsys, "info", str(rec), "--json")
    assert json.loads(out)["recovered_from"] == str(cut)


def test_recover_a_log_cut_in_a_message_index(flown, capsys, tmp_path):
    """Cut inside the message index that follows a chunk (where a killed writer often stops): that chunk is
    whole, so recover keeps its messages too."""
    chunks = _chunks(flown.path)
    k = len(chunks) // 3
    _, end, _ = chunks[k]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(flown.path.read_bytes()[: end + 20])
    out = tmp_path / "fixed.mcap"
    code, printed, _ = _vfc_log(capsys, "recover", str(cut), "-o", str(out))
    assert code == 0 and "torn bytes at the end dropped" in printed
    fixed = logs.read(out)
    assert fixed.complete
    assert sum(fixed.topics.values()) == sum(len(msgs) for _, _, msgs in chunks[: k + 1])


# --- bad input --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def bad_files(tmp_path_factory, flown) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("bad")
    text = d / "notes.mcap"
    text.write_text("QGC WPL 110\n")
    header_only = d / "header_only.mcap"
    header_only.write_bytes(flown.path.read_bytes()[:12])
    return {"missing": d / "missing.mcap", "not an MCAP": text, "a directory": d,
            "cut in its header": header_only}


COMMANDS = [("info",), ("info", "--json"), ("export", "-o", "OUT"),
            ("export", "--format", "npz", "-o", "OUT"), ("plot", "-o", "OUT/r.png"),
            ("recover", "-o", "OUT/r.mcap")]
CASES = [(kind, c) for kind in ("missing", "not an MCAP", "a directory", "cut in its header") for c in COMMANDS]


@pytest.mark.parametrize(("kind", "command"), CASES)
def test_bad_input_is_one_clear_error_naming_the_file(bad_files, capsys, tmp_path, command, kind):
    """Exit status 2, one line on stderr that names the file, nothing on stdout, no output written."""
    path = bad_files[kind]
    args = [a.replace("OUT", str(tmp_path / "out")) for a in command]
    code, out, err = _vfc_log(capsys, args[0], str(path), *args[1:])
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and lines[0].startswith("vfc: error: "), err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_bad_output_directory_is_named(flown, capsys, tmp_path):
    """``-o`` that is a file: exit 2, the error names ``-o`` and the path."""
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code, _, err = _vfc_log(capsys, "export", str(flown.path), "-o", str(blocker))
    assert code == 2 and "-o" in err and str(blocker) in err, err


def test_recover_refuses_to_overwrite_the_log(flown, capsys, tmp_path):
    """``recover LOG -o LOG`` is refused (exit 2) and leaves the log as it was."""
    copy = tmp_path / "copy.mcap"
    shutil.copy(flown.path, copy)
    before = copy.read_bytes()
    code, _, err = _vfc_log(capsys, "recover", str(copy), "-o", str(copy))
    assert code == 2 and str(copy) in err
    assert copy.read_bytes() == before
