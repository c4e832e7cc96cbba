"""The log protocol core (``mavlink_bridge.log_transfer``) without sockets, against ArduPilot's answers
(libraries/AP_Logger/AP_Logger_MAVLinkLogTransfer.cpp): LOG_ENTRY ids 1..N, id 0 / num_logs 0 with no
logs, LOG_DATA of 90 bytes ending with a short one, only while disarmed, LOG_ERASE refused by default.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from mavlink_bridge.log_transfer import LogServer
from mavlink_bridge.logfiles import LogDirectory

CLIENT = ("peer", 255, 190)


@pytest.fixture
def logdir(tmp_path: Path) -> Path:
    root = tmp_path / "vfc-logs"
    root.mkdir()
    (root / "20261201T100000Z_quad_sys1.mcap").write_bytes(bytes(range(251)) * 7)   # 1757 bytes
    (root / "20261201T110000Z_quad_sys1.mcap").write_bytes(b"m" * 180)             # a multiple of 90
    (root / "20261201T120000Z_quad_sys1.mcap").write_bytes(b"being written")
    return root


def served(logdir: Path, armed=lambda: False, allow_erase: bool = False) -> LogServer:
    current = logdir / "20261201T120000Z_quad_sys1.mcap"
    return LogServer(LogDirectory(logdir, allow_erase=allow_erase, writing=lambda: current), armed)


def test_list_numbers_the_finished_logs_oldest_first(logdir):
    """LOG_REQUEST_LIST(0, 0xffff): LOG_ENTRY 1 and 2 with num_logs 2, last_log_num 2 and their sizes; the
    log still being written is not listed."""
    reply = served(logdir).handle(mav.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF), CLIENT)
    entries = [(m.id, m.num_logs, m.last_log_num, m.size) for m in reply.stream]
    assert entries == [(1, 2, 2, 1757), (2, 2, 2, 180)]


def test_list_with_no_logs_is_one_entry_id_0(tmp_path):
    """No logs: one LOG_ENTRY id 0, num_logs 0 (MAVProxy prints "No logs")."""
    server = LogServer(LogDirectory(tmp_path / "none"), lambda: False)
    reply = server.handle(mav.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF), CLIENT)
    assert [(m.id, m.num_logs, m.last_log_num, m.size) for m in reply.stream] == [(0, 0, 0, 0)]


@pytest.mark.parametrize("log_id, name", [(1, "20261201T100000Z_quad_sys1.mcap"),
                                          (2, "20261201T110000Z_quad_sys1.mcap")])
def test_data_is_the_file_byte_for_byte(logdir, log_id, name):
    """LOG_REQUEST_DATA(id, 0, 0xffffffff): LOG_DATA at consecutive offsets whose bytes are the file; a short
    LOG_DATA ends it (for a multiple of 90 the last full one ends it: the remaining count is 0)."""
    server = served(logdir)
    frames = list(server.handle(mav.MAVLink_log_request_data_message(1, 1, log_id, 0, 0xFFFFFFFF), CLIENT).stream)
    data = b"".join(bytes(m.data[:m.count]) for m in frames)
    assert data == (logdir / name).read_bytes()
    assert [m.ofs for m in frames] == list(range(0, len(data), 90))
    assert not server.busy


def test_data_range_and_past_the_end(logdir):
    server = served(logdir)
    part = list(server.handle(mav.MAVLink_log_request_data_message(1, 1, 1, 100, 200), CLIENT).stream)
    assert b"".join(bytes(m.data[:m.count]) for m in part) == (bytes(range(251)) * 7)[100:300]
    end = list(server.handle(mav.MAVLink_log_request_data_message(1, 1, 2, 180, 0xFFFFFFFF), CLIENT).stream)
    assert [(m.ofs, m.count) for m in end] == [(180, 0)]
    assert server.handle(mav.MAVLink_log_request_data_message(1, 1, 3, 0, 90), CLIENT).stream is None


def test_armed_vehicle_refuses_with_one_statustext(logdir):
    """While armed: "Disarm for log download" once, nothing sent; disarmed again, it answers."""
    armed = [True]
    server = served(logdir, armed=lambda: armed[0])
    request = mav.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF)
    first, second = server.handle(request, CLIENT), server.handle(request, CLIENT)
    assert first.notice == "Disarm for log download" and first.stream is None
    assert second.notice is None and second.stream is None
    armed[0] = False
    assert len(list(server.handle(request, CLIENT).stream)) == 2


def test_erase_is_refused_by_default_and_deletes_nothing(logdir):
    before = sorted((p.name, p.read_bytes()) for p in logdir.iterdir())
    reply = served(logdir).handle(mav.MAVLink_log_erase_message(1, 1), CLIENT)
    assert "refused" in reply.notice and "--allow-log-erase" in reply.notice
    assert sorted((p.name, p.read_bytes()) for p in logdir.iterdir()) == before


def test_erase_with_allow_erase_keeps_the_log_being_written(logdir):
    reply = served(logdir, allow_erase=True).handle(mav.MAVLink_log_erase_message(1, 1), CLIENT)
    assert reply.notice == "Log erase: 2 log(s) deleted"
    assert [p.name for p in logdir.iterdir()] == ["20261201T120000Z_quad_sys1.mcap"]


def test_a_second_client_is_told_a_download_runs(logdir):
    server = served(logdir)
    stream = server.handle(mav.MAVLink_log_request_data_message(1, 1, 1, 0, 0xFFFFFFFF), CLIENT).stream
    next(stream)
    other = server.handle(mav.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF), ("other", 250, 190))
    assert other.notice == "Log download in progress" and other.stream is None
    assert server.handle(mav.MAVLink_log_request_data_message(1, 1, 1, 90, 90), CLIENT).stream is None
    server.handle(mav.MAVLink_log_request_end_message(1, 1), CLIENT)
    assert list(stream) == [] and not server.busy


def test_a_transfer_whose_file_fails_is_dropped_not_raised():
    """PacedStreams: a transfer whose iterator raises OSError mid-way (the disk went away) ends; the bridge
    round goes on and other transfers keep their pace (at most ``burst`` frames at once)."""
    from mavlink_bridge.pacing import PacedStreams

    def failing():
        yield "first"
        raise OSError(5, "Input/output error")

    sent: list[tuple[object, object]] = []
    paced = PacedStreams(rate=1000.0, burst=10)
    paced.start("bad", "peer-a", failing())
    paced.start("good", "peer-b", iter(range(100)))
    paced.pump(0.0, lambda msg, peer: sent.append((peer, msg)))
    assert [m for p, m in sent if p == "peer-a"] == ["first"] and paced.running() == ["good"]
    assert len([m for p, m in sent if p == "peer-b"]) == 10
    paced.pump(0.005, lambda msg, peer: sent.append((peer, msg)))   # 5 ms at 1000/s: 5 more
    assert len([m for p, m in sent if p == "peer-b"]) == 15
