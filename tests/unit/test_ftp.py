"""MAVLink FTP server core (``mavlink_bridge.ftp``), ArduPilot's ``param.pck`` (``mavlink_bridge.param_file``)
and the served log directory (``mavlink_bridge.logfiles``), without sockets: payloads in, payloads out.

The reference is ArduPilot's server, libraries/GCS_MAVLink/GCS_FTP.cpp (reply seq = request seq + 1,
req_opcode echoed, session echoed, NAK codes, burst ends with burst_complete and a NAK EOF) and
libraries/AP_Filesystem/AP_Filesystem_Param.cpp (the packed format); the packed file is decoded with
MAVProxy's own decoder (MAVProxy.modules.lib.param_ftp), the code that reads it on a real ground station.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mav

from mavlink_bridge.ftp import DATA_LEN, Err, FtpServer, Op, Packet, ardupilot_crc32
from mavlink_bridge.logfiles import LogDirectory
from mavlink_bridge.param_file import PackedParam, PackOptions, pack_params, parse_query

param_ftp = pytest.importorskip("MAVProxy.modules.lib.param_ftp")

PARAMS = [
    PackedParam("ANGLE_MAX", mav.MAV_PARAM_TYPE_INT16, 3000, 3000),
    PackedParam("ATC_RAT_PIT_P", mav.MAV_PARAM_TYPE_REAL32, 0.2, 0.135),
    PackedParam("ATC_RAT_RLL_P", mav.MAV_PARAM_TYPE_REAL32, 0.135, 0.135),
    PackedParam("FENCE_ENABLE", mav.MAV_PARAM_TYPE_INT8, 1, 0),
    PackedParam("FENCE", mav.MAV_PARAM_TYPE_INT8, 0, 0),              # a prefix of the name before it
    PackedParam("RTL_ALT", mav.MAV_PARAM_TYPE_INT32, 1500, 1500),
    PackedParam("WPNAV_SPEED", mav.MAV_PARAM_TYPE_REAL32, 500.0, 500.0),
] + [PackedParam(f"SR0_PARAM_{i:02d}", mav.MAV_PARAM_TYPE_REAL32, i * 0.5, 0.0) for i in range(60)]
CLIENT = ("peer", 255, 190)


def f32(v: float) -> float:
    return struct.unpack("<f", struct.pack("<f", v))[0]


def request(opcode: int, data: bytes = b"", *, seq: int = 1, session: int = 0, offset: int = 0,
            size: int | None = None) -> bytes:
    return Packet(seq, session, opcode, len(data) if size is None else size, 0, 0, offset, data).encode()


def answer(server: FtpServer, *args, client=CLIENT, **kwargs) -> Packet:
    response = server.handle(request(*args, **kwargs), client)
    assert len(response.replies) == 1 and response.burst is None, response
    return Packet.decode(response.replies[0])


def nak(reply: Packet) -> Err:
    assert reply.opcode == Op.NAK, reply
    return Err(reply.data[0])


# --- param.pck ---------------------------------------------------------------------------------------------
def test_param_pck_decodes_with_mavproxy_to_every_value_and_type():
    """MAVProxy's decoder returns every parameter, in order, with its value and the AP_Param type matching
    its MAV_PARAM_TYPE (INT8 1, INT16 2, INT32 3, FLOAT 4); floats bit-exact as float32."""
    data = pack_params(PARAMS)
    decoded = param_ftp.ftp_param_decode(data)
    assert decoded is not None and decoded.defaults is None
    ap_type = {mav.MAV_PARAM_TYPE_INT8: 1, mav.MAV_PARAM_TYPE_INT16: 2, mav.MAV_PARAM_TYPE_INT32: 3,
               mav.MAV_PARAM_TYPE_REAL32: 4}
    assert [(n.decode(), t) for n, _, t in decoded.params] == [(p.name, ap_type[p.mav_type]) for p in PARAMS]
    for (_, value, _), p in zip(decoded.params, PARAMS):
        assert value == (f32(p.value) if p.mav_type == mav.MAV_PARAM_TYPE_REAL32 else p.value), p
    assert struct.unpack("<HHH", data[:6]) == (0x671B, len(PARAMS), len(PARAMS))


def test_param_pck_with_defaults_start_and_count():
    """``withdefaults=1``: magic 0x671c and a default after each value that differs from it (MAVProxy reads
    the default of every parameter); ``start``/``count`` select a slice, the header's total stays all."""
    options = parse_query("withdefaults=1")
    decoded = param_ftp.ftp_param_decode(pack_params(PARAMS, options))
    assert [f32(d) if isinstance(d, float) else d for _, d, _ in decoded.defaults] == \
        [f32(p.default) if p.mav_type == mav.MAV_PARAM_TYPE_REAL32 else p.default for p in PARAMS]
    data = pack_params(PARAMS, parse_query("start=3&count=2"))
    assert struct.unpack("<HHH", data[:6]) == (0x671B, 2, len(PARAMS))
    as_whole = struct.pack("<HHH", 0x671B, 2, 2) + data[6:]   # MAVProxy's decoder wants total = count
    assert [n.decode() for n, _, _ in param_ftp.ftp_param_decode(as_whole).params] == ["FENCE_ENABLE", "FENCE"]


@pytest.mark.parametrize("query", ["start=x", "bogus=1", "withdefaults=2", "count=70000", "start=-1"])
def test_param_pck_bad_query_is_an_error(query):
    with pytest.raises(ValueError, match=r"param\.pck option"):
        parse_query(query)


@pytest.mark.parametrize("block", [239, 80, 17, 7])
def test_param_pck_values_never_cross_a_read_block(block):
    """AP_Filesystem_Param's pad rule: for every multi-byte value, the block boundaries of the client's read
    size fall outside it; the padded file still decodes to the same parameters."""
    data = pack_params(PARAMS, PackOptions(), block=block)
    assert param_ftp.ftp_param_decode(data).params == param_ftp.ftp_param_decode(pack_params(PARAMS)).params
    offset, previous = 6, b""
    sizes = {1: 1, 2: 2, 3: 4, 4: 4}
    while offset < len(data):
        while data[offset] == 0:
            offset += 1
        kind, lengths = data[offset], data[offset + 1]
        name_len = (lengths >> 4) + 1
        size = sizes[kind & 0x0F]
        start = offset + 2 + name_len
        if size > 1:
            assert start // block == (start + size - 1) // block, (block, offset)
        previous = previous[:lengths & 0x0F] + data[offset + 2:start]
        offset = start + size
    assert previous == b"SR0_PARAM_59"


# --- sessions, reads, bursts ---------------------------------------------------------------------------------
@pytest.fixture
def logdir(tmp_path: Path) -> Path:
    root = tmp_path / "logs"
    root.mkdir()
    (root / "20261201T100000Z_quad_sys1.mcap").write_bytes(bytes(range(256)) * 40)    # 10240 bytes
    (root / "20261201T110000Z_quad_sys1.mcap").write_bytes(b"\x89MCAP0\r\n" + b"x" * 1000)
    (root / "notes.txt").write_text("not a log")
    return root


@pytest.fixture
def server(logdir: Path) -> FtpServer:
    return FtpServer(LogDirectory(logdir), lambda: PARAMS, clock=lambda: 0.0)


def test_open_read_and_burst_return_the_file_byte_for_byte(server, logdir):
    """OpenFileRO acks with the size (4 bytes) and the request's session; ReadFile returns ``size`` bytes at
    ``offset``; BurstReadFile streams 239-byte packets with consecutive seq numbers, burst_complete on the
    short last one, then NAK EOF; reply seq = request seq + 1 and req_opcode = the request's opcode."""
    name = b"/20261201T100000Z_quad_sys1.mcap"
    opened = answer(server, Op.OPEN_FILE_RO, name, seq=10, session=3)
    assert (opened.opcode, opened.seq, opened.session, opened.req_opcode, opened.size) == (Op.ACK, 11, 3, 4, 4)
    assert struct.unpack("<I", opened.data[:4])[0] == 10240
    read = answer(server, Op.READ_FILE, seq=12, session=3, offset=100, size=50)
    assert read.data[:read.size] == (bytes(range(256)) * 40)[100:150] and read.offset == 100
    response = server.handle(request(Op.BURST_READ_FILE, seq=14, session=3, size=0), CLIENT)
    packets = [Packet.decode(p) for p in response.burst]
    body = b"".join(p.data[:p.size] for p in packets if p.opcode == Op.ACK)
    assert body == (logdir / name.decode()[1:]).read_bytes()
    assert [p.seq for p in packets] == list(range(15, 15 + len(packets)))
    assert [p.burst_complete for p in packets[:-1]] == [0] * (len(packets) - 2) + [1]
    assert nak(packets[-1]) == Err.EOF and packets[-1].offset == 10240
    assert answer(server, Op.TERMINATE_SESSION, seq=20, session=3).opcode == Op.ACK
    assert nak(answer(server, Op.READ_FILE, seq=22, session=3, size=10)) == Err.FILE_NOT_FOUND


def test_repeated_request_gets_the_same_reply(server):
    """A request repeated with the same seq (its reply was lost) is answered again, unchanged, without
    acting twice (a second OpenFileRO would be refused: one file per session)."""
    first = server.handle(request(Op.OPEN_FILE_RO, b"@PARAM/param.pck", seq=5), CLIENT).replies
    again = server.handle(request(Op.OPEN_FILE_RO, b"@PARAM/param.pck", seq=5), CLIENT).replies
    assert first == again and Packet.decode(first[0]).opcode == Op.ACK
    assert nak(answer(server, Op.OPEN_FILE_RO, b"@PARAM/param.pck", seq=7)) == Err.FAIL


def test_param_file_over_ftp_is_the_packed_file(server):
    """@PARAM/param.pck read through the server (MAVProxy's query) decodes to every parameter."""
    opened = answer(server, Op.OPEN_FILE_RO, b"@PARAM/param.pck?withdefaults=1", session=1)
    size = struct.unpack("<I", opened.data[:4])[0]
    packets = [Packet.decode(p) for p in server.handle(request(Op.BURST_READ_FILE, seq=3, session=1,
                                                               size=DATA_LEN), CLIENT).burst]
    data = b"".join(p.data[:p.size] for p in packets if p.opcode == Op.ACK)
    assert len(data) == size
    assert [n.decode() for n, _, _ in param_ftp.ftp_param_decode(data).params] == [p.name for p in PARAMS]


def test_list_directory_and_crc(server, logdir):
    """ListDirectory '/' lists the logs only ("F<name>\\t<size>"), from the entry ``offset``, then NAK EOF;
    '@PARAM' lists param.pck; CalcFileCRC32 is ArduPilot's crc_crc32 of the file."""
    listing = answer(server, Op.LIST_DIRECTORY, b"/")
    entries = listing.data[:listing.size].split(b"\0")[:-1]
    assert entries == [b"F20261201T100000Z_quad_sys1.mcap\t10240", b"F20261201T110000Z_quad_sys1.mcap\t1008"]
    assert nak(answer(server, Op.LIST_DIRECTORY, b"/", offset=2, seq=3)) == Err.EOF
    params = answer(server, Op.LIST_DIRECTORY, b"@PARAM", seq=5)
    assert params.data[:params.size].startswith(b"Fparam.pck\t")
    crc = answer(server, Op.CALC_FILE_CRC32, b"20261201T110000Z_quad_sys1.mcap", seq=7)
    content = (logdir / "20261201T110000Z_quad_sys1.mcap").read_bytes()
    assert struct.unpack("<I", crc.data[:4])[0] == ardupilot_crc32(content)
    assert ardupilot_crc32(b"123456789") == 0x2DFD2D88   # reflected CRC-32, seed 0, no final xor


@pytest.mark.parametrize("opcode", [Op.CREATE_FILE, Op.OPEN_FILE_WO, Op.WRITE_FILE, Op.TRUNCATE_FILE,
                                    Op.CREATE_DIRECTORY, Op.REMOVE_DIRECTORY, Op.RENAME, Op.REMOVE_FILE])
def test_writes_are_refused_and_change_nothing(server, logdir, opcode):
    """Nothing served can be written: NAK FileProtected with a notice, and the directory is unchanged
    (RemoveFile too, unless the vehicle was started with --allow-log-erase)."""
    before = sorted((p.name, p.read_bytes()) for p in logdir.iterdir())
    response = server.handle(request(opcode, b"/20261201T100000Z_quad_sys1.mcap"), CLIENT)
    assert nak(Packet.decode(response.replies[0])) == Err.FILE_PROTECTED
    assert response.notice and "read-only" in response.notice
    assert sorted((p.name, p.read_bytes()) for p in logdir.iterdir()) == before


def test_remove_with_allow_erase_deletes_that_log_only(logdir):
    server = FtpServer(LogDirectory(logdir, allow_erase=True), lambda: PARAMS)
    assert answer(server, Op.REMOVE_FILE, b"/20261201T100000Z_quad_sys1.mcap").opcode == Op.ACK
    assert sorted(p.name for p in logdir.iterdir()) == ["20261201T110000Z_quad_sys1.mcap", "notes.txt"]
    assert nak(answer(server, Op.REMOVE_FILE, b"notes.txt", seq=3)) == Err.FILE_NOT_FOUND


def test_unknown_opcode_and_bad_size(server):
    """An opcode outside the spec (MAVProxy's ListDirectoryWithTime 16, 99): NAK UnknownCommand; a size
    over 239: InvalidDataSize; ACK/NAK sent to the server: ignored."""
    assert nak(answer(server, 16, b"/")) == Err.UNKNOWN_COMMAND
    assert nak(answer(server, 99, seq=3)) == Err.UNKNOWN_COMMAND
    assert nak(answer(server, Op.OPEN_FILE_RO, b"x", size=240, seq=5)) == Err.INVALID_DATA_SIZE
    assert server.handle(request(Op.ACK, seq=7), CLIENT).replies == []


def test_sessions_are_limited_and_reset(server):
    """Five sessions at once (ArduPilot's); a sixth while all are active: NoSessionsAvailable; ResetSessions
    closes the client's sessions (always ACK), after which a new one opens."""
    for n in range(5):
        assert answer(server, Op.OPEN_FILE_RO, b"@PARAM/param.pck", seq=2 * n, session=n).opcode == Op.ACK
    assert nak(answer(server, Op.OPEN_FILE_RO, b"@PARAM/param.pck", seq=20, session=9)) == \
        Err.NO_SESSIONS_AVAILABLE
    assert answer(server, Op.RESET_SESSIONS, seq=22).opcode == Op.ACK
    assert answer(server, Op.OPEN_FILE_RO, b"@PARAM/param.pck", seq=24, session=9).opcode == Op.ACK


def test_the_log_being_written_is_not_served(logdir):
    """The current run's log (no summary yet) is neither listed nor opened."""
    current = logdir / "20261201T110000Z_quad_sys1.mcap"
    server = FtpServer(LogDirectory(logdir, writing=lambda: current), lambda: PARAMS)
    listing = answer(server, Op.LIST_DIRECTORY, b"/")
    assert current.name.encode() not in listing.data
    assert nak(answer(server, Op.OPEN_FILE_RO, current.name.encode(), seq=3)) == Err.FILE_NOT_FOUND


# --- the root cannot be escaped --------------------------------------------------------------------------------
OUTSIDE = b"outside secret"


def hostile_paths(root: Path) -> list[bytes]:
    """Paths that must never read anything (RELIABILITY.md lists them)."""
    log = b"20261201T100000Z_quad_sys1.mcap"
    outside = str(root.parent / "secret.mcap").encode()
    return [
        b"..", b"../", b"/..", b"../secret.mcap", b"/../secret.mcap", b"../../../../etc/passwd",
        b"./../secret.mcap", b"logs/../secret.mcap", b"/" + log + b"/../../secret.mcap", b"....//secret.mcap",
        outside, b"/etc/passwd", b"//etc/passwd", b"/proc/self/environ", b"~/secret.mcap", b"C:\\secret.mcap",
        b"..\\secret.mcap", b"%2e%2e/secret.mcap", b"%2e%2e%2fsecret.mcap", b"..%2fsecret.mcap",
        b"%252e%252e%252fsecret.mcap", b"..%c0%afsecret.mcap", b"\xc0\xae\xc0\xae/secret.mcap",
        b"link_out.mcap", b"/link_out.mcap", b"link_in.mcap", b"dir.mcap", b"fifo.mcap",
        b"notes.txt", b".hidden.mcap", b"a" * 200 + b".mcap", b"/" + b"x/" * 100 + b"a.mcap",
        b"@PARAM/../secret.mcap", b"@PARAM/param.pck/../../secret.mcap", b"@SYS/../../secret.mcap",
        log + b"\0../secret.mcap", b"\0" + log, log + b" ", b" " + log, log + b"\n", log + b"/",
        b"/" + log + b"/.", log.replace(b".mcap", b".MCAP"), log + b"?start=0",
    ]


@pytest.fixture
def hostile_root(logdir: Path) -> Path:
    (logdir.parent / "secret.mcap").write_bytes(OUTSIDE)
    os.symlink(logdir.parent / "secret.mcap", logdir / "link_out.mcap")
    os.symlink(logdir / "20261201T100000Z_quad_sys1.mcap", logdir / "link_in.mcap")
    (logdir / "dir.mcap").mkdir()
    (logdir / ".hidden.mcap").write_bytes(OUTSIDE)
    os.mkfifo(logdir / "fifo.mcap")
    return logdir


def assert_only_naks(server: FtpServer, paths: list[bytes], root: Path) -> None:
    """Each path through OpenFileRO, ListDirectory, CalcFileCRC32 and RemoveFile: one NAK FileNotFound (or
    InvalidDataSize) with a notice and never the outside bytes; no session left open, nothing deleted."""
    before = sorted(p.name for p in root.iterdir())
    seq = 0
    for path in paths:
        for opcode in (Op.OPEN_FILE_RO, Op.LIST_DIRECTORY, Op.CALC_FILE_CRC32, Op.REMOVE_FILE):
            seq += 2
            response = server.handle(request(opcode, path[:DATA_LEN], seq=seq), CLIENT)
            assert len(response.replies) == 1 and response.burst is None, (path, opcode)
            reply = Packet.decode(response.replies[0])
            assert nak(reply) in (Err.FILE_NOT_FOUND, Err.INVALID_DATA_SIZE), (path, opcode, reply)
            assert OUTSIDE not in reply.data and response.notice, (path, opcode)
    assert all(s.source is None for s in server.sessions.values())
    assert sorted(p.name for p in root.iterdir()) == before


def test_no_hostile_path_reads_anything(hostile_root):
    """Every hostile path, through OpenFileRO, ListDirectory, CalcFileCRC32 and RemoveFile: a NAK only
    (FileNotFound, or InvalidDataSize for a NUL inside the name), a notice for the STATUSTEXT, no session
    left open, nothing deleted, and never a byte of the file outside the root."""
    server = FtpServer(LogDirectory(hostile_root, allow_erase=True), lambda: PARAMS)
    paths = hostile_paths(hostile_root)
    assert len(paths) >= 30
    assert_only_naks(server, paths, hostile_root)
    assert (hostile_root.parent / "secret.mcap").read_bytes() == OUTSIDE


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(payload=st.binary(max_size=251), opcode=st.integers(0, 255), size=st.integers(0, 255))
def test_any_payload_gets_at_most_one_reply_and_never_the_outside(hostile_root, payload, opcode, size):
    """Random payloads (random opcode, size and bytes after a valid header start): the server never raises,
    answers with at most one reply (or a burst of a session's open file), never opens anything but a
    served log or param.pck, and never returns the outside file's bytes."""
    server = FtpServer(LogDirectory(hostile_root), lambda: PARAMS)
    raw = bytearray(payload.ljust(12, b"\0"))
    raw[3], raw[4] = opcode, size
    response = server.handle(bytes(raw), CLIENT)
    assert len(response.replies) <= 1
    frames = list(response.burst or []) + response.replies
    assert not any(OUTSIDE in f for f in frames)
    for session in server.sessions.values():
        source = session.source
        assert source is None or not hasattr(source, "handle") or \
            Path(os.readlink(f"/proc/self/fd/{source.handle.fileno()}")).parent == hostile_root


# --- a log's attachments (its missions), under /<stem>/ ------------------------------------------------------
STEM = "20261201T120000Z_quad_sys1"
WPL = b"QGC WPL 110\n0\t0\t0\t16\t0\t0\t0\t0\t60.1\t24.9\t10.000\t1\n1\t0\t3\t22\t0\t0\t0\t0\t0.0\t0.0\t10.0\t1\n"


def write_mission_log(path: Path, attachments: list[tuple[str, bytes]]) -> None:
    """A finished MCAP log (with summary) holding ``attachments`` and one metadata record."""
    from mcap.writer import Writer
    with open(path, "wb") as f:
        writer = Writer(f)
        writer.start()
        writer.add_metadata("run", {"airframe": "quad"})
        for i, (name, data) in enumerate(attachments):
            writer.add_attachment(i, i, name, "text/plain", data)
        writer.finish()


@pytest.fixture
def mission_root(logdir: Path) -> Path:
    write_mission_log(logdir / f"{STEM}.mcap", [("mission_1.waypoints", WPL), ("mission_2.waypoints", WPL * 3),
                                                ("../outside", OUTSIDE), (".hidden", OUTSIDE),
                                                ("mission_1.waypoints", OUTSIDE)])
    return logdir


def attachment_server(root: Path, **kwargs) -> FtpServer:
    from logs.attachments import read_attachments
    return FtpServer(LogDirectory(root, attachments=read_attachments, **kwargs), lambda: PARAMS, clock=lambda: 0.0)


def test_attachments_are_listed_under_the_logs_stem(mission_root):
    """'/' lists the logs and a directory "D<stem>" for the log with attachments; '/<stem>' (and '<stem>/')
    lists its plain-named attachments with their sizes; hostile or repeated attachment names are not served."""
    server = attachment_server(mission_root)
    listing = answer(server, Op.LIST_DIRECTORY, b"/")
    entries = listing.data[:listing.size].split(b"\0")[:-1]
    assert entries[-1] == f"D{STEM}".encode() and f"F{STEM}.mcap\t".encode() in b"\n".join(entries)
    assert sum(e.startswith(b"D") for e in entries) == 1
    for seq, path in enumerate((f"/{STEM}", f"{STEM}/", f"/{STEM}/")):
        inner = answer(server, Op.LIST_DIRECTORY, path.encode(), seq=10 + 2 * seq)
        assert inner.data[:inner.size].split(b"\0")[:-1] == [
            f"Fmission_1.waypoints\t{len(WPL)}".encode(), f"Fmission_2.waypoints\t{3 * len(WPL)}".encode()]


def test_attachment_read_burst_and_crc_equal_the_bytes_logs_reads(mission_root):
    """OpenFileRO/ReadFile/BurstReadFile/CalcFileCRC32 of '/<stem>/mission_N.waypoints' give exactly the
    attachment as ``logs.read`` reads it from the MCAP file."""
    import logs
    flight = dict(reversed(logs.read(mission_root / f"{STEM}.mcap").attachments))   # the first of a name
    server = attachment_server(mission_root)
    for n, session in ((1, 1), (2, 2)):
        path = f"/{STEM}/mission_{n}.waypoints".encode()
        expected = flight[f"mission_{n}.waypoints"]
        opened = answer(server, Op.OPEN_FILE_RO, path, seq=100 * n, session=session)
        assert struct.unpack("<I", opened.data[:4])[0] == len(expected)
        read = answer(server, Op.READ_FILE, seq=100 * n + 2, session=session, offset=5, size=20)
        assert read.data[:read.size] == expected[5:25]
        burst = [Packet.decode(p) for p in server.handle(
            request(Op.BURST_READ_FILE, seq=100 * n + 4, session=session, size=0), CLIENT).burst]
        assert b"".join(p.data[:p.size] for p in burst if p.opcode == Op.ACK) == expected
        assert nak(burst[-1]) == Err.EOF
        crc = answer(server, Op.CALC_FILE_CRC32, path, seq=100 * n + 6)
        assert struct.unpack("<I", crc.data[:4])[0] == ardupilot_crc32(expected)


def test_a_log_without_attachments_or_summary_has_no_directory(logdir):
    """The fixture's logs (no attachments; one not even MCAP) get no directory, and '/<stem>' of them is
    FileNotFound; a log being written is neither a file nor a directory."""
    write_mission_log(logdir / f"{STEM}.mcap", [("mission_1.waypoints", WPL)])
    server = attachment_server(logdir, writing=lambda: logdir / f"{STEM}.mcap")
    listing = answer(server, Op.LIST_DIRECTORY, b"/")
    entries = listing.data[:listing.size].split(b"\0")[:-1]
    assert len(entries) == 2 and not any(e.startswith(b"D") for e in entries) and STEM.encode() not in listing.data
    assert nak(answer(server, Op.LIST_DIRECTORY, b"/20261201T100000Z_quad_sys1", seq=3)) == Err.FILE_NOT_FOUND
    assert nak(answer(server, Op.LIST_DIRECTORY, f"/{STEM}".encode(), seq=5)) == Err.FILE_NOT_FOUND
    assert nak(answer(server, Op.OPEN_FILE_RO, f"/{STEM}/mission_1.waypoints".encode(), seq=7)) == \
        Err.FILE_NOT_FOUND


def attachment_hostile_paths() -> list[bytes]:
    """Paths into a log's attachment directory that must never read anything (RELIABILITY.md lists them)."""
    stem, wp = STEM.encode(), b"mission_1.waypoints"
    return [
        b"/" + stem + b"/../secret.mcap", b"/" + stem + b"/../" + stem + b".mcap", b"/" + stem + b"/" + wp + b"/..",
        b"/" + stem + b"/./" + wp, b"/" + stem + b"//" + wp, b"//" + stem + b"/" + wp, b"/" + stem + b"/" + wp + b"/",
        b"/" + stem + b"/..%2foutside", b"/" + stem + b"/../outside", b"/" + stem + b"/.hidden",
        b"/" + stem + b"/" + wp + b"\0x", b"/" + stem + b"\0/" + wp, b"/" + stem + b"/" + b"m" * 200,
        b"/" + b"s" * 200 + b"/" + wp, b"/20261201T130000Z_unknown_sys1/" + wp, b"/" + stem + b".mcap/" + wp,
        b"/" + stem + b"/MISSION_1.WAYPOINTS", b"/" + stem + b"/mission_9.waypoints", b"/../" + stem + b"/" + wp,
        b"/" + stem + b"/" + stem + b"/" + wp, b"/" + stem + b"\\" + wp, b"/" + stem + b"/" + wp + b"?start=0",
        b"/writing_sys1/" + wp, b"/writing_sys1",
    ]


def test_no_hostile_attachment_path_reads_anything(mission_root, hostile_root):
    """Every hostile path into an attachment directory (traversal out of it, into its log, past its file,
    empty parts, NULs, over-long names, unknown stems, the stem of the log being written, hidden or
    traversing attachment names stored in the log): through OpenFileRO, ListDirectory, CalcFileCRC32 and
    RemoveFile a NAK only, with a notice, nothing deleted, never the outside bytes."""
    write_mission_log(mission_root / "writing_sys1.mcap", [("mission_1.waypoints", WPL)])
    server = attachment_server(mission_root, allow_erase=True, writing=lambda: mission_root / "writing_sys1.mcap")
    paths = attachment_hostile_paths()
    assert len(paths) >= 8
    assert_only_naks(server, paths + hostile_paths(hostile_root), mission_root)
