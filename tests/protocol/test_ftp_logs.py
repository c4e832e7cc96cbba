"""MAVLink FTP, the log protocol and sequence numbers with the real clients over UDP on 127.0.0.1.

* MAVProxy 1.8 with its default settings (``param_ftp`` on): parameters by FTP within 2 s of "Detected
  vehicle" (ArduPilot SITL: 0.455 s by FTP, research/peer-ardupilot.md), ``link`` 0 lost after 30 s of
  simulated time, ``ftp list /``, ``ftp get`` of a log, ``log list``, ``log download`` giving the previous
  run's MCAP file byte for byte, and ``log erase`` refused (nothing deleted).
* QGroundControl's parameter load replayed in pymavlink from its sources (src/FactSystem/ParameterManager.cc
  ``refreshAllParameters``: FTP download of ``@PARAM/param.pck``, no size check; src/Vehicle/FTPManager.cc:
  1000 ms ack timeout, seq = last incoming + 1, OpenFileRO with session 0 and the session from the ack,
  BurstReadFile of 239 bytes, burst_complete -> next burst, NAK EOF with the expected seq -> ResetSessions
  -> done; ParameterManager's ``_parseParamFile`` types: AP_Param 1/2/3/4 -> INT8/INT16/INT32/REAL32):
  "parameters ready" under 1 s, each parameter's type the PARAM_VALUE one.
* pymavlink's own ``packet_loss()``: 0 over 1000 frames on each of two links, whose sequences are
  independent (one link also gets a parameter download the other does not see).
* Hostile FTP paths over the wire: NAKs and a STATUSTEXT, never a byte from outside the log directory.

The vehicle whose logs are served is the second of two runs sharing one log directory: the first
(``--speedup max --duration``) ends by itself, so its log is finished; the second serves it.
"""

from __future__ import annotations

import itertools
import re
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_mavproxy import MAVPROXY, mavproxy  # noqa: F401  (the fixture)

from vfc.params import ParamRegistry
from vfc.sitl import parameter_specs

pytestmark = [pytest.mark.protocol, pytest.mark.timeout(120)]

ACK_TIMEOUT = 1.0          # s, FTPManager's _ackOrNakTimeoutMsecs
OP_OPEN, OP_BURST, OP_READ, OP_RESET, OP_LIST = 4, 15, 5, 2, 3
ACK, NAK, ERR_EOF = 128, 129, 6
N_PARAMS = len(ParamRegistry(parameter_specs()))


def finished_log(launch_vehicle, directory: Path) -> Path:
    """Run a vehicle that ends by itself (10 s of simulated time at --speedup max) and return its log."""
    first = launch_vehicle.start(links=1, speedup="max", args=["--duration", "10"])
    assert first.process.wait(60) == 0, first.describe()
    logs = sorted((directory / "vfc-logs").glob("*.mcap"))
    assert len(logs) == 1, logs
    return logs[0]


def same_file(kit, path: Path, content: bytes) -> None:
    """``path`` holds ``content`` (MAVProxy prints its "done" line just before it closes the file)."""
    kit.wait_until(lambda: path.exists() and path.read_bytes() == content, 5.0, f"{path.name} == the log",
                   lambda: f"{path.stat().st_size if path.exists() else 'no'} bytes, want {len(content)}")


@pytest.mark.skipif(not MAVPROXY.exists(), reason=f"MAVProxy is not installed ({MAVPROXY} missing)")
def test_mavproxy_default_settings_params_link_ftp_and_logs(launch_vehicle, mavproxy, mavlink_client,  # noqa: F811
                                                             protocol_kit, tmp_path):
    """MAVProxy with default settings: "Received N parameters (ftp)" (every parameter) within 2 s of
    "Detected vehicle"; after 30 s of simulated time ``link`` counts 0 lost; ``ftp list /`` lists the
    finished log with its size; ``ftp get`` and ``log download 1`` both write the file on disk, byte for
    byte; ``log list`` numbers it 1 of 1; ``log erase`` is refused with a STATUSTEXT and deletes nothing."""
    log = finished_log(launch_vehicle, tmp_path)
    content = log.read_bytes()
    vehicle = launch_vehicle.start(links=2, speedup=5)   # 30 simulated seconds in 6 s of wall time
    observer = mavlink_client(vehicle.ports[1], heartbeat=False)
    mp = mavproxy(f"udpin:127.0.0.1:{vehicle.ports[0]}")
    mp.expect(r"Detected vehicle 1:1", 30.0)
    detected = time.monotonic()
    count = int(mp.expect(r"Received (\d+) parameters \(ftp\)", 2.0).group(1))
    took = time.monotonic() - detected
    assert count == N_PARAMS and took < 2.0, (count, took)

    protocol_kit.wait_until(lambda: (observer.last("ATTITUDE") is not None
                                     and observer.last("ATTITUDE").time_boot_ms >= 30_000), 30.0,
                            "30 s of simulated time")
    found = mp.expect(r"link 1 OK \((\d+) packets.*?, (\d+) lost, ([\d.]+)% loss", 10.0, mp.send("link"))
    assert int(found.group(1)) > 300 and int(found.group(2)) == 0, found.group(0)

    mark = mp.send("ftp list /")
    mp.expect(rf"^\s+{re.escape(log.name)}\t{len(content)}$", 10.0, mark)
    mark = mp.send(f"ftp get /{log.name} ftp.mcap")
    mp.expect(rf"Wrote {len(content)} bytes to ftp.mcap", 20.0, mark)
    same_file(protocol_kit, tmp_path / "ftp.mcap", content)

    mark = mp.send("log list")
    mp.expect(rf"Log 1\s+numLogs 1 lastLog 1 size {len(content)}", 10.0, mark)
    mark = mp.send("log download 1 dl.mcap")
    mp.expect(r"Finished downloading dl.mcap", 30.0, mark)
    same_file(protocol_kit, tmp_path / "dl.mcap", content)

    mark = mp.send("log erase")
    mp.expect(r"AP: Log erase refused", 10.0, mark)
    assert log.read_bytes() == content
    assert vehicle.running(), vehicle.describe()


MISSION = Path(__file__).parents[1] / "data" / "missions" / "square.waypoints"


@pytest.mark.skipif(not MAVPROXY.exists(), reason=f"MAVProxy is not installed ({MAVPROXY} missing)")
def test_mavproxy_ftp_gets_a_previous_runs_mission_attachment(launch_vehicle, mavproxy, protocol_kit,  # noqa: F811
                                                              tmp_path):
    """A run that flew a mission (``vfc fly``, which uploads it) leaves a log with the attachment
    ``mission_1.waypoints``; the next ``vfc run`` with the same log directory shows ``/<stem>`` as a
    directory in MAVProxy's ``ftp list /``, lists the attachment with its size in ``ftp list /<stem>``, and
    ``ftp get /<stem>/mission_1.waypoints`` writes exactly the attachment ``logs.read`` finds in the MCAP
    file; a path out of that directory gets a NAK and a STATUSTEXT."""
    import logs
    flown = subprocess.run([sys.executable, "-m", "vfc", "fly", str(MISSION), "--speedup", "max"],
                           cwd=tmp_path, capture_output=True, text=True, timeout=90)
    assert flown.returncode == 0, flown.stderr
    (log,) = sorted((tmp_path / "vfc-logs").glob("*.mcap"))
    attachments = dict(logs.read(log).attachments)
    mission = attachments["mission_1.waypoints"]
    assert mission.startswith(b"QGC WPL 110\n") and list(attachments) == ["mission_1.waypoints"]
    stem = log.name[:-len(".mcap")]

    vehicle = launch_vehicle.start(links=1, speedup=1)
    mp = mavproxy(f"udpin:127.0.0.1:{vehicle.ports[0]}")
    mp.expect(r"Detected vehicle 1:1", 30.0)
    mark = mp.send("ftp list /")
    mp.expect(rf"^ D {re.escape(stem)}$", 10.0, mark)
    mark = mp.send(f"ftp list /{stem}")
    mp.expect(rf"^\s+mission_1\.waypoints\t{len(mission)}$", 10.0, mark)
    mark = mp.send(f"ftp get /{stem}/mission_1.waypoints m1.waypoints")
    mp.expect(rf"Wrote {len(mission)} bytes to m1.waypoints", 20.0, mark)
    same_file(protocol_kit, tmp_path / "m1.waypoints", mission)
    mark = mp.send(f"ftp get /{stem}/../{log.name} escaped.mcap")
    mp.expect(r"AP: FTP: refused", 10.0, mark)
    assert not (tmp_path / "escaped.mcap").exists() or (tmp_path / "escaped.mcap").stat().st_size == 0
    assert vehicle.running(), vehicle.describe()


# --- QGroundControl's parameter load, replayed -------------------------------------------------------------
def ftp_payload(seq: int, session: int, opcode: int, size: int = 0, offset: int = 0, data: bytes = b"") -> list:
    raw = struct.pack("<HBBBBBxI", seq, session, opcode, size, 0, 0, offset) + data
    return list(raw.ljust(251, b"\0"))


def decode_ftp(msg) -> tuple:
    raw = bytes(msg.payload)
    seq, session, opcode, size, req, burst, offset = struct.unpack_from("<HBBBBBxI", raw)
    return seq, session, opcode, size, req, burst, offset, raw[12:12 + size]


class QgcFtp:
    """FTPManager's download state machine (src/Vehicle/FTPManager.cc), over a MavlinkClient."""

    def __init__(self, client, target: int) -> None:
        self.client, self.target = client, target
        self.expected = 0          # _expectedIncomingSeqNumber
        self.seen = 0

    def send(self, session: int, opcode: int, size: int = 0, offset: int = 0, data: bytes = b"") -> None:
        seq = self.expected + 1     # _sendRequestExpectAck: outgoing is 1 past last incoming
        self.expected += 2
        payload = ftp_payload(seq, session, opcode, size, offset, data)
        self.client.send(lambda mav: mav.file_transfer_protocol_send(0, self.target, 1, payload))

    def next_reply(self):
        """The next FILE_TRANSFER_PROTOCOL for us within the ack timeout, or None (a timeout)."""
        deadline = time.monotonic() + ACK_TIMEOUT
        while time.monotonic() < deadline:
            replies = self.client.messages("FILE_TRANSFER_PROTOCOL", self.target)
            if len(replies) > self.seen:
                self.seen += 1
                reply = decode_ftp(replies[self.seen - 1])
                if (self.expected - 1 - reply[0]) & 0xFFFF < 0x7FFF:   # an old or reordered packet
                    continue
                return reply
            time.sleep(0.002)
        return None

    def download(self, path: str) -> bytes | None:
        """OpenFileRO, bursts, missing blocks, ResetSessions; the file or None ("Download failed")."""
        self.send(0, OP_OPEN, len(path), 0, path.encode())
        reply = self.next_reply()
        if reply is None or reply[2] != ACK or reply[3] != 4:
            return None
        session, data, missing, offset = reply[1], bytearray(), [], 0
        self.send(session, OP_BURST, 239, offset)
        while True:
            reply = self.next_reply()
            if reply is None:
                return None
            seq, _, opcode, size, _, burst_complete, at, chunk = reply
            if opcode == NAK:
                if chunk[:1] != bytes((ERR_EOF,)):
                    return None
                if seq != self.expected:
                    self.expected = seq
                    self.send(session, OP_BURST, 239, offset)
                    continue
                break
            if at > offset:
                missing.append((offset, at - offset))
            data[at:at + size] = chunk
            offset = at + size
            if burst_complete:
                self.expected = seq
                self.send(session, OP_BURST, 239, offset)
            else:
                self.expected = seq + 1
        for start, length in missing:      # _fillMissingBlocks: ReadFile
            self.send(session, OP_READ, min(length, 239), start)
            reply = self.next_reply()
            if reply is None or reply[2] != ACK:
                return None
            data[reply[6]:reply[6] + reply[3]] = reply[7]
        self.send(0, OP_RESET)
        self.next_reply()
        return bytes(data)


def parse_param_file(data: bytes) -> dict[str, tuple[int, float]]:
    """ParameterManager::_parseParamFile: name -> (MAV_PARAM_TYPE, value)."""
    magic, _, total = struct.unpack_from("<HHH", data)
    assert magic in (0x671B, 0x671C)
    types = {1: (2, "<b", 1), 2: (4, "<h", 2), 3: (6, "<i", 4), 4: (9, "<f", 4)}
    out, name, i = {}, b"", 6
    while i < len(data):
        if data[i] == 0:
            i += 1
            continue
        ptype, lengths = data[i] & 0x0F, data[i + 1]
        common, length = lengths & 0x0F, (lengths >> 4) + 1
        name = name[:common] + data[i + 2:i + 2 + length]
        mav_type, fmt, size = types[ptype]
        value = struct.unpack_from(fmt, data, i + 2 + length)[0]
        out[name.decode()] = (mav_type, value)
        i += 2 + length + size * (2 if (data[i] >> 4) & 1 and magic == 0x671C else 1)
    assert len(out) == total
    return out


def test_qgroundcontrol_parameters_ready_under_one_second(launch_vehicle, mavlink_client):
    """QGroundControl's FTP parameter load (see the module docstring), timed from the OpenFileRO to the
    parsed file: under 1 s, every served parameter, each with the type and value PARAM_VALUE reports. The
    AUTOPILOT_VERSION QGroundControl asks for first advertises FTP (MAV_PROTOCOL_CAPABILITY_FTP), as
    ArduPilot's does when it serves FTP (research/peer-ardupilot.md: capabilities 64495)."""
    vehicle = launch_vehicle.start(links=1, speedup=1)
    client = mavlink_client(vehicle.port)
    deadline = time.monotonic() + 30
    while client.last("HEARTBEAT", vehicle.sysid) is None and time.monotonic() < deadline:
        time.sleep(0.02)
    mav = client.mavlink
    ack = client.command_long(vehicle.sysid, mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, ack
    version = client.last("AUTOPILOT_VERSION", vehicle.sysid)
    assert version is not None and version.capabilities & mav.MAV_PROTOCOL_CAPABILITY_FTP
    ftp = QgcFtp(client, vehicle.sysid)
    start = time.monotonic()
    data = ftp.download("@PARAM/param.pck")
    assert data is not None, "Download failed"
    params = parse_param_file(data)
    ready = time.monotonic() - start
    assert ready < 1.0 and len(params) == N_PARAMS, (ready, len(params))
    for name in ("WPNAV_SPEED", "FS_GCS_ENABLE", "RTL_ALT", "SYSID_THISMAV"):
        sent = time.monotonic()
        client.send(lambda mav, n=name: mav.param_request_read_send(vehicle.sysid, 1, n.encode(), -1))
        value = None
        while value is None and time.monotonic() - sent < 3.0:
            value = next((m for m in client.messages("PARAM_VALUE", vehicle.sysid, sent)
                          if m.param_id == name), None)
            time.sleep(0.01)
        assert value is not None, name
        assert params[name][0] == value.param_type and params[name][1] == pytest.approx(value.param_value), name


# --- sequence numbers ----------------------------------------------------------------------------------
def test_packet_loss_is_zero_and_links_count_their_own_sequence(launch_vehicle, mavlink_client, protocol_kit):
    """pymavlink's packet_loss() is 0 after 1000 frames on each of two links; the first link also receives
    a whole PARAM_REQUEST_LIST download the second never sees, and both sequences still advance by one per
    frame, mod 256 (so they differ: each link has its own)."""
    vehicle = launch_vehicle.start(links=2, speedup=10)
    first = mavlink_client(vehicle.ports[0])
    second = mavlink_client(vehicle.ports[1], heartbeat=False)
    protocol_kit.wait_until(lambda: first.messages(sysid=vehicle.sysid), 30.0, "the first frames")
    first.send(lambda mav: mav.param_request_list_send(vehicle.sysid, 1))
    protocol_kit.wait_until(lambda: min(len(first.messages(sysid=1)), len(second.messages(sysid=1))) >= 1000,
                            60.0, "1000 frames on each link")
    for client in (first, second):
        frames = client.messages(sysid=vehicle.sysid)
        seqs = [m.get_seq() for m in frames]
        steps = {(b - a) % 256 for a, b in itertools.pairwise(seqs)}
        assert steps == {1}, steps
        assert client.conn.packet_loss() == 0.0
    assert len(first.messages("PARAM_VALUE")) >= N_PARAMS and not second.messages("PARAM_VALUE")


def test_hostile_ftp_paths_over_udp_get_naks_and_a_statustext(launch_vehicle, mavlink_client, protocol_kit,
                                                                tmp_path):
    """A pymavlink client opens paths that leave the log directory (traversal, absolute, symlink out,
    encoded, NUL, over-long): each answered by one NAK (FileNotFound or InvalidDataSize), a STATUSTEXT says
    why, and no reply ever carries a byte of the file outside."""
    log = finished_log(launch_vehicle, tmp_path)
    secret = tmp_path / "secret.mcap"
    secret.write_bytes(b"outside secret")
    (log.parent / "out.mcap").symlink_to(secret)
    vehicle = launch_vehicle.start(links=1, speedup=1)
    client = mavlink_client(vehicle.port)
    protocol_kit.wait_until(lambda: client.last("HEARTBEAT", vehicle.sysid), 30.0, "a heartbeat")
    paths = [b"../secret.mcap", b"/../secret.mcap", str(secret).encode(), b"/etc/passwd", b"out.mcap",
             b"%2e%2e%2fsecret.mcap", b"..\\secret.mcap", log.name.encode() + b"\0../secret.mcap",
             b"a" * 230 + b".mcap", b"@PARAM/../../secret.mcap"]
    since = time.monotonic()
    for n, path in enumerate(paths):
        payload = ftp_payload(2 * n + 1, 0, OP_OPEN, len(path), 0, path)
        client.send(lambda mav, p=payload: mav.file_transfer_protocol_send(0, vehicle.sysid, 1, p))
    replies = protocol_kit.wait_until(
        lambda: (r := client.messages("FILE_TRANSFER_PROTOCOL", vehicle.sysid, since)) and len(r) >= len(paths)
        and r, 10.0, "a reply to every path")
    decoded = [decode_ftp(m) for m in replies]
    assert [(r[0], r[2]) for r in decoded] == [(2 * n + 2, NAK) for n in range(len(paths))]
    assert all(r[7][:1] in (b"\x0a", b"\x03") for r in decoded), decoded
    assert not any(b"outside" in bytes(m.payload) for m in replies)
    texts = [m.text for m in client.messages("STATUSTEXT", vehicle.sysid, since)]
    assert any(t.startswith("FTP: refused") for t in texts), texts


def test_two_ground_stations_on_one_udpin_link_each_see_a_gap_free_sequence(launch_vehicle, protocol_kit):
    """Two pymavlink ground stations send to one ``udpin`` link; the first downloads every parameter (frames
    only it receives). Each sees its own sequence advance by one per frame with packet_loss() 0: each peer
    is its own channel, so replies to one never show as loss to the other."""
    import os

    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    port = protocol_kit.free_udp_port()
    vehicle = launch_vehicle.start(mavlink=[f"udpin:127.0.0.1:{port}"], speedup=10)
    stations = [mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255 - n,
                                           source_component=190, dialect="ardupilotmega") for n in range(2)]
    try:
        frames: list[list] = [[], []]
        asked = False
        deadline = time.monotonic() + 60
        while min(len(f) for f in frames) < 600 and time.monotonic() < deadline:
            for n, conn in enumerate(stations):
                conn.mav.heartbeat_send(6, 8, 0, 0, 0)   # a udpout client is heard by what it sends
                while (m := conn.recv_msg()) is not None:
                    if m.get_type() != "BAD_DATA" and m.get_srcSystem() == vehicle.sysid:
                        frames[n].append(m)
            if frames[0] and not asked:
                stations[0].mav.param_request_list_send(vehicle.sysid, 1)
                asked = True
            time.sleep(0.01)
        for n, conn in enumerate(stations):
            seqs = [m.get_seq() for m in frames[n]]
            assert len(seqs) >= 600 and {(b - a) % 256 for a, b in itertools.pairwise(seqs)} == {1}, n
            assert conn.packet_loss() == 0.0, n
        assert sum(m.get_type() == "PARAM_VALUE" for m in frames[0]) >= N_PARAMS
        assert not any(m.get_type() == "PARAM_VALUE" for m in frames[1])
    finally:
        for conn in stations:
            conn.close()
