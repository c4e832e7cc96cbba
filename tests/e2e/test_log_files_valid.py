"""The log's files are what they claim (issue 11): strict JSON, messages in log-time order with ground-station
traffic, Foxglove's schemas embedded complete and obeyed, Foxglove Log fields as Foxglove means them.

The official ``mcap`` CLI is not on any package registry reachable here (PyPI has no ``mcap-cli``; the Go
module proxy refuses ``github.com/foxglove/mcap/go/cli/mcap``), so ``strict_order_problems`` does the check
of ``mcap doctor --strict-message-order`` (foxglove/mcap go/cli/mcap/cmd/doctor.go: every message's
log_time at least the latest log_time before it in file order) plus the chunk-overlap count that
``mcap info`` prints, on the records as the stock ``mcap`` reader streams them.

The ground-station traffic is real: a pymavlink client over UDP on 127.0.0.1 talks to a ``MavlinkBridge``
stepped in this process (heartbeats, SET_MODE GUIDED, arm, takeoff), with the log recording both.
"""

from __future__ import annotations

import json
import math
import os
import socket
from pathlib import Path

import jsonschema
import pytest
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk

import logs
from logs import channels as ch
from logs.foxglove_schemas import LOCATION_FIX, LOG

ROOT = Path(__file__).resolve().parents[2]
PLAN = ROOT / "tests" / "data" / "missions" / "simple.plan"   # QGC file with null yaw params


def strict_order_problems(path: Path) -> tuple[list[str], int]:
    """(messages whose log_time is less than the latest before them in file order, chunks whose time range
    starts before the previous chunk's ends)."""
    problems, overlaps = [], 0
    latest, last_chunk_end = -1, -1
    with open(path, "rb") as f:
        for record in StreamReader(f, emit_chunks=True).records:
            if isinstance(record, Chunk):
                if record.message_start_time < last_chunk_end:
                    overlaps += 1
                last_chunk_end = max(last_chunk_end, record.message_end_time)
                inner = breakup_chunk(record)
            else:
                inner = [record]
            for r in inner:
                if isinstance(r, Message):
                    if r.log_time < latest:
                        problems.append(f"channel {r.channel_id}: log_time {r.log_time} < latest {latest}")
                    latest = max(latest, r.log_time)
    return problems, overlaps


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def gcs_log(tmp_path_factory) -> Path:
    """A log of a vehicle that a pymavlink ground station put in GUIDED, armed and took off to 5 m."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    from mavlink_bridge.bridge import MavlinkBridge
    from mavlink_bridge.links import parse_link_url
    from vfc.app.options import RunOptions, build_simulation
    from vfc.app.recording import start_log
    from vfc.types import Mode

    out = tmp_path_factory.mktemp("gcs")
    port = _free_port()
    opts = RunOptions(log_dir=str(out))
    sim = build_simulation(opts)
    bridge = MavlinkBridge(sim.vehicle, [parse_link_url(f"udpin:127.0.0.1:{port}")], sysid=1)
    sim.observers.append(lambda _s: bridge.pump())
    logger = start_log(sim, opts, 1, bridge)
    gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
    m = gcs.mav
    try:
        def run(seconds: float, until=None) -> bool:
            next_beat = sim.time
            end = sim.time + seconds
            while sim.time < end:
                if sim.time >= next_beat:
                    m.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                    next_beat += 1.0
                sim.run(0.05)
                while gcs.recv_match(blocking=False) is not None:
                    pass
                if until is not None and until():
                    return True
            return False

        assert run(30.0, lambda: not sim.fc.prearm_failures())
        m.set_mode_send(1, mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)   # GUIDED
        assert run(10.0, lambda: sim.fc.mode is Mode.GUIDED)
        m.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        assert run(10.0, lambda: sim.fc.armed)
        m.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, math.nan, 0, 0, 5.0)
        assert run(30.0, lambda: sim.quad.position[2] > 4.5)
        m.set_mode_send(1, mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 9)   # LAND
        assert run(60.0, lambda: not sim.fc.armed)
    finally:
        gcs.close()
        bridge.close()
        logger.close()
    return logger.path


@pytest.fixture(scope="module")
def plan_log(tmp_path_factory) -> Path:
    from vfc.app.fly import fly_mission
    from vfc.app.options import RunOptions

    out = tmp_path_factory.mktemp("plan")
    summary = fly_mission(str(PLAN), RunOptions(speedup=math.inf, log_dir=str(out)))
    assert summary.completed and summary.log, summary
    return Path(summary.log)


def test_the_log_is_in_strict_message_order_with_ground_station_traffic(gcs_log):
    """No message's log_time is earlier than one before it in the file, and no chunk's time range overlaps
    the previous one's; the log has the GCS's frames and the events they caused ("Mode GUIDED" at or after
    the SET_MODE frame that asked for it). The old stamps put the event one controller tick (2.5 ms) before
    its frame, written after it."""
    problems, overlaps = strict_order_problems(gcs_log)
    assert problems == [] and overlaps == 0, (problems[:5], overlaps)
    flight = logs.read(gcs_log)
    set_mode = [f["t"] for f in flight.mavlink("in") if f["name"] == "SET_MODE"]
    guided = [e["t"] for e in flight.events if e["message"].startswith("Mode GUIDED")]
    assert set_mode and guided and guided[0] >= set_mode[0], (set_mode, guided)


def test_mission_messages_are_strict_json_with_null_params(plan_log):
    """A .plan with QGC's null yaw: each /mission payload parses with a parser that refuses NaN and
    Infinity, the null params are JSON null, and ``FlightLog.missions`` gives them back as NaN."""
    flight = logs.read(plan_log)
    raw = flight.raw("/mission")
    assert raw

    def refuse(name: str) -> None:
        raise ValueError(f"not JSON: {name}")
    bodies = [json.loads(r, parse_constant=refuse) for r in raw]
    assert any(v is None for row in bodies[0]["items"] for v in row[2:9]), bodies[0]["items"][:3]
    assert any(math.isnan(v) for row in flight.missions()[0]["items"] for v in row[2:9])


# Foxglove's published schemas (docs.foxglove.dev message schemas; foxglove-sdk schemas/jsonschema/*.json):
PUBLISHED_REQUIRED = {
    "foxglove.Log": ["timestamp", "level", "message", "name", "file", "line"],
    "foxglove.FrameTransform": ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"],
    "foxglove.LocationFix": ["timestamp", "frame_id", "latitude", "longitude", "altitude", "position_covariance",
                             "position_covariance_type"],
}
PUBLISHED_PROPERTIES = {
    "foxglove.Log": {"timestamp", "level", "message", "name", "file", "line", "message_id", "lineage"},
    "foxglove.FrameTransform": {"timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"},
    "foxglove.LocationFix": {"timestamp", "frame_id", "latitude", "longitude", "altitude", "position_covariance",
                             "position_covariance_type", "heading", "velocity", "color", "metadata"},
}


def test_the_embedded_foxglove_schemas_are_the_published_ones_and_every_message_obeys(gcs_log, plan_log):
    """Each embedded Foxglove schema has the published properties and ``required`` list, LogLevel's enum
    0..5 (UNKNOWN DEBUG INFO WARNING ERROR FATAL), PositionCovarianceType's 0..3, time's nsec bounded to
    999999999 and 9 covariance entries; every JSON message of both logs validates (Draft 2020-12) against the
    schema embedded in its own file."""
    for name, required in PUBLISHED_REQUIRED.items():
        schema = ch.JSON_SCHEMAS[name]
        assert schema["required"] == required and set(schema["properties"]) == PUBLISHED_PROPERTIES[name]
        assert schema["properties"]["timestamp"]["properties"]["nsec"]["maximum"] == 999_999_999
    assert [(o["const"], o["title"]) for o in LOG["properties"]["level"]["oneOf"]] == list(enumerate(
        ("UNKNOWN", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL")))
    cov = LOCATION_FIX["properties"]
    assert [o["title"] for o in cov["position_covariance_type"]["oneOf"]] == ["UNKNOWN", "APPROXIMATED",
                                                                              "DIAGONAL_KNOWN", "KNOWN"]
    assert cov["position_covariance"]["minItems"] == cov["position_covariance"]["maxItems"] == 9
    for path in (gcs_log, plan_log):
        checked = 0
        validators: dict[int, jsonschema.Draft202012Validator] = {}
        with open(path, "rb") as f:
            reader = make_reader(f)
            for schema, _channel, message in reader.iter_messages():
                if schema.encoding != "jsonschema":
                    continue
                if schema.id not in validators:
                    embedded = json.loads(schema.data)
                    jsonschema.Draft202012Validator.check_schema(embedded)
                    validators[schema.id] = jsonschema.Draft202012Validator(embedded)
                validators[schema.id].validate(json.loads(message.data))
                checked += 1
        assert checked > 100 and len(validators) == len(ch.JSON_CHANNELS), validators


def test_foxglove_log_fields_mean_what_foxglove_means(gcs_log, plan_log):
    """/events: ``name`` is the process ("vfc"), no source ``file`` or ``line`` (0); MAVLink CRITICAL
    (arming refused, failsafes) is ERROR (4), not FATAL; INFO is INFO (2). The kind and item are in
    /vehicle/events: each mission_reached names its item, and the final landing of the plan happens with the
    mission at its last item (``mission_current``), which the old ``line`` said was 0."""
    for path in (gcs_log, plan_log):
        flight = logs.read(path)
        assert flight.events and all(e["name"] == "vfc" and e["file"] == "" and e["line"] == 0
                                     for e in flight.events)
        vehicle = flight.vehicle_events
        assert len(vehicle) == len(flight.events)
        for e, v in zip(flight.events, vehicle):
            assert e["message"] == v["text"] and e["t"] == pytest.approx(v["t"], abs=1e-9)
            assert e["level"] == ch.LOG_LEVEL[v["severity"]]
    assert ch.LOG_LEVEL[2] == 4 and ch.LOG_LEVEL[6] == 2 and ch.LOG_LEVEL[0] == 5
    flight = logs.read(plan_log)
    items = len(flight.missions()[0]["items"])
    reached = [v["item"] for v in flight.vehicle_events if v["kind"] == "mission_reached"]
    assert reached and all(isinstance(i, int) and 0 <= i < items for i in reached)
    landing = [v for v in flight.vehicle_events if v["text"] == "Landing"]
    assert landing and landing[-1]["mission_current"] == items - 1, landing
