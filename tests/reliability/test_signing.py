"""MAVLink 2 signing: ``vfc run --signing-key-file``, and SETUP_SIGNING, against pymavlink's own signing.

GIVEN a vehicle started with a key (or without one) and several pymavlink clients, each on its own link:
one signing with the key (``mavutil.setup_signing``), one unsigned, one signing with another key,
WHEN each sends commands, and one frame the signed client sent is sent again later (a replay),
THEN every frame the vehicle sends is signed; only the signed client's commands are obeyed; the unsigned,
wrongly signed, replayed and too-old frames are dropped, each kind announced (STATUSTEXT, the log's
/events) and counted exactly (the stop line); RADIO_STATUS passes unsigned; the key is not in the log.
Without a key the vehicle sends unsigned frames and obeys unsigned clients; SETUP_SIGNING sets a key from
anyone while none is set, afterwards only from a signed sender, never while armed; all zeros clear it.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

import logs
from vfc.app.cli import main as vfc_main

pytestmark = [pytest.mark.protocol, pytest.mark.timeout(90)]

STABILIZE, GUIDED = 0, 4
ACK_WAIT = 1.0            # s of wall time a dropped command is given to (not) answer
EPOCH_2015 = 1_420_070_400


def _keys(n: int) -> list[bytes]:
    rng = np.random.default_rng(2024)
    return [rng.bytes(32) for _ in range(n)]


def _stamp(seconds_ago: float = 0.0) -> int:
    """A signing timestamp (10 us since 2015-01-01 UTC) of ``seconds_ago`` before now."""
    return int((time.time() - seconds_ago - EPOCH_2015) * 100_000)


def _sign(client, key: bytes | None, link_id: int) -> None:
    """Make ``client`` sign with ``key`` from its next frame on (pymavlink's own signing), or stop."""
    if key is None:
        client.send(lambda m: client.conn.disable_signing())
    else:
        client.send(lambda m: client.conn.setup_signing(key, sign_outgoing=True, link_id=link_id))


def _mode(client, sysid: int) -> int | None:
    hb = client.last("HEARTBEAT", sysid)
    return None if hb is None else hb.custom_mode


def _set_mode(client, sysid: int, custom: int):
    """DO_SET_MODE with confirmation 0; the COMMAND_ACK, or None within ACK_WAIT."""
    mav = client.mavlink
    return client.command_long(sysid, mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom,
                               timeout=ACK_WAIT)


def _texts(client, sysid: int, since: float = 0.0) -> list[str]:
    """Every STATUSTEXT since ``since``, the 50-character chunks of a longer one joined (same id; a chunk 0
    starts a new text, since the vehicle gives two texts of the same millisecond the same id)."""
    out: list[str | list[str]] = []
    chunks: dict[int, list[str]] = {}
    for m in client.messages("STATUSTEXT", sysid, since):
        if m.id == 0:
            out.append(m.text)
        elif m.id in chunks and m.chunk_seq > 0:
            chunks[m.id].append(m.text)
        else:
            chunks[m.id] = [m.text]
            out.append(chunks[m.id])
    return ["".join(t) if isinstance(t, list) else t for t in out]


def _signed_frames(client, sysid: int, since: float) -> tuple[int, int]:
    """(signed, total) frames of ``sysid`` the client parsed since ``since`` (the header's signed flag)."""
    got = client.messages(sysid=sysid, since=since)
    return sum(bool(m.get_header().incompat_flags & 1) for m in got), len(got)


def _connected(kit, vehicle, *clients) -> None:
    for c in clients:
        kit.wait_until(lambda c=c: c.last("HEARTBEAT", vehicle.sysid), 15, "a HEARTBEAT", vehicle.describe)


def _heard_since(kit, vehicle, client, since: float, what: str) -> None:
    kit.wait_until(lambda: client.messages("HEARTBEAT", vehicle.sysid, since), 5, what, vehicle.describe)


def test_signed_client_controls_the_others_are_ignored(launch_vehicle, mavlink_client, protocol_kit,
                                                       tmp_path: Path):
    """With ``--signing-key-file``: the signed client's mode changes are ACCEPTED and flown; 3 unsigned
    commands, 2 with a wrong key, 1 replayed and 1 too-old (a new stream 2 minutes behind) frame get no
    answer and change nothing; a RADIO_STATUS passes unsigned. Every frame the unsigned client parsed
    (> 100) carries a signature; every one the signed client accepted verified with the key. The stop line
    counts 1 unsigned allowed, 3 unsigned, 2 bad signature, 1 replayed, 1 too old; STATUSTEXT and the log
    name each kind; the key appears nowhere in the log."""
    key, wrong = _keys(2)
    key_file = tmp_path / "signing.key"
    key_file.write_text(key.hex() + "\n")
    log_dir = tmp_path / "logs"
    v = launch_vehicle.start(links=3, args=["--signing-key-file", str(key_file), "--log-dir", str(log_dir)])
    kit, sysid = protocol_kit, v.sysid
    assert "vfc: signing on" in v.output()
    signed = mavlink_client(v.ports[0], source_system=255, heartbeat=False)
    unsigned = mavlink_client(v.ports[1], source_system=250, heartbeat=False)
    other_key = mavlink_client(v.ports[2], source_system=251, heartbeat=False)
    _connected(kit, v, signed, unsigned, other_key)
    mav = signed.mavlink
    keyed = time.monotonic()
    _sign(signed, key, link_id=1)
    _sign(other_key, wrong, link_id=2)
    _heard_since(kit, v, signed, keyed, "a HEARTBEAT that verifies with the key")
    signed.send(lambda m: m.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0))

    ack = _set_mode(signed, sysid, GUIDED)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, "the signed client was not obeyed"
    kit.wait_until(lambda: _mode(signed, sysid) == GUIDED, 5, "GUIDED")

    for _ in range(3):
        assert _set_mode(unsigned, sysid, STABILIZE) is None, "an unsigned command was answered"
    unsigned.send(lambda m: m.radio_status_send(200, 180, 90, 40, 30, 0, 0))   # what the spec lets through
    for _ in range(2):
        assert _set_mode(other_key, sysid, STABILIZE) is None, "a command signed with another key answered"
    assert _mode(signed, sysid) == GUIDED

    # A replay: a signed frame captured (here: kept) and sent again after the vehicle moved on.
    frame: list[bytes] = []

    def send_kept(m) -> None:
        frame.append(m.command_long_encode(sysid, 1, mav.MAV_CMD_DO_SET_MODE, 0,
                                           mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, STABILIZE, 0, 0, 0, 0, 0)
                     .pack(m))
        signed.conn.write(frame[0])
    t0 = time.monotonic()
    signed.send(send_kept)
    kit.wait_until(lambda: _mode(signed, sysid) == STABILIZE, 5, "STABILIZE from the frame kept to replay")
    assert [a.result for a in signed.messages("COMMAND_ACK", sysid, t0)] == [mav.MAV_RESULT_ACCEPTED]
    ack = _set_mode(signed, sysid, GUIDED)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    kit.wait_until(lambda: _mode(signed, sysid) == GUIDED, 5, "GUIDED again")
    replayed = time.monotonic()
    signed.send(lambda m: signed.conn.write(frame[0]))

    # Too old: the right key, a new stream (link 9, system 252), its timestamp two minutes behind.
    old = mav.MAVLink(None, 252, 190)
    old.signing.secret_key, old.signing.sign_outgoing, old.signing.link_id = key, True, 9
    old.signing.timestamp = _stamp(120.0)
    stale = old.command_long_encode(sysid, 1, mav.MAV_CMD_DO_SET_MODE, 0,
                                    mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, STABILIZE, 0, 0, 0, 0, 0).pack(old)
    unsigned.send(lambda m: unsigned.conn.write(stale))
    time.sleep(ACK_WAIT)
    assert not signed.messages("COMMAND_ACK", sysid, replayed), "the replayed or too-old frame was answered"
    # a HEARTBEAT sent after both (waited for: on a loaded machine none may have left within ACK_WAIT)
    kit.wait_until(lambda: signed.messages("HEARTBEAT", sysid, replayed), 10, "a HEARTBEAT after the replay")
    assert _mode(signed, sysid) == GUIDED and {m.custom_mode for m in
                                               signed.messages("HEARTBEAT", sysid, replayed)} == {GUIDED}

    count, total = _signed_frames(unsigned, sysid, 0.0)
    assert total > 100 and count == total, f"{total - count} of {total} frames the vehicle sent are unsigned"
    accepted = signed.messages(sysid=sysid, since=keyed)
    assert accepted and all(m.get_signed() for m in accepted)

    texts = _texts(signed, sysid)
    port = {c: c.conn.port.getsockname()[1] for c in (signed, unsigned, other_key)}
    wanted = [f"Signing: dropped unsigned COMMAND_LONG from 127.0.0.1:{port[unsigned]} (250/190)",
              f"Signing: dropped bad signature COMMAND_LONG from 127.0.0.1:{port[other_key]} (251/190)",
              f"Signing: dropped replayed COMMAND_LONG from 127.0.0.1:{port[signed]} (255/190)",
              f"Signing: dropped too old COMMAND_LONG from 127.0.0.1:{port[unsigned]} (252/190)"]
    for text in wanted:
        assert any(t.startswith(text) for t in texts), (text, texts)
    assert v.stop() == 0
    # signed and accepted: the GCS heartbeat, GUIDED, the kept frame, GUIDED again
    assert ("vfc: signing: 4 signed accepted, 1 unsigned allowed; dropped 3 unsigned, 2 bad signature, "
            "1 replayed, 1 too old") in v.output(), v.output()
    (log_file,) = log_dir.glob("*.mcap")
    events = [e["text"] for e in logs.read(log_file).vehicle_events if e["kind"] == "signing"]
    for text in wanted:
        assert any(e.startswith(text) for e in events), (text, events)
    raw = log_file.read_bytes()
    assert key not in raw and key.hex().encode() not in raw and key.hex().upper().encode() not in raw


def test_setup_signing(launch_vehicle, mavlink_client, protocol_kit):
    """No key: unsigned frames both ways, an unsigned client is obeyed. Its SETUP_SIGNING sets the key (as
    ArduPilot while none is set): the vehicle signs from then on and ignores that client unsigned; an
    unsigned SETUP_SIGNING from another client changes nothing; a signed one changes the key (the old key is
    then ignored); while armed it is refused ("Won't setup signing when armed"); all zeros turn signing off
    and unsigned clients are obeyed again."""
    key, second, intruder, third = _keys(4)
    v = launch_vehicle.start(links=3, args=["--no-log"])
    kit, sysid = protocol_kit, v.sysid
    assert "vfc: signing" not in v.output()
    first = mavlink_client(v.ports[0], source_system=250, heartbeat=False)
    gcs = mavlink_client(v.ports[1], source_system=255, heartbeat=False)
    other = mavlink_client(v.ports[2], source_system=249, heartbeat=False)
    _connected(kit, v, first, gcs, other)
    mav = first.mavlink

    ack = _set_mode(first, sysid, GUIDED)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    count, total = _signed_frames(first, sysid, 0.0)
    assert total > 20 and count == 0, f"{count} of {total} frames signed without a key"

    t0 = time.monotonic()
    first.send(lambda m: m.setup_signing_send(sysid, 1, list(key), _stamp()))
    kit.wait_until(lambda: "Signing key set (SETUP_SIGNING from 250/190)" in _texts(first, sysid, t0), 5,
                   "the key set by an unsigned SETUP_SIGNING", v.describe)
    after = time.monotonic()
    _heard_since(kit, v, first, after, "a HEARTBEAT after the key was set")
    count, total = _signed_frames(first, sysid, after)
    assert count == total > 0
    assert _set_mode(first, sysid, STABILIZE) is None, "an unsigned command obeyed with a key set"

    other.send(lambda m: m.setup_signing_send(sysid, 1, list(intruder), _stamp()))
    _sign(gcs, key, link_id=1)
    ack = _set_mode(gcs, sysid, STABILIZE)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, "unsigned SETUP_SIGNING changed the key"

    t1 = time.monotonic()
    gcs.send(lambda m: m.setup_signing_send(sysid, 1, list(second), _stamp()))
    _sign(gcs, second, link_id=1)
    kit.wait_until(lambda: "Signing key set (SETUP_SIGNING from 255/190)" in _texts(other, sysid, t1), 5,
                   "the key changed by a signed SETUP_SIGNING", v.describe)   # other: it never checks
    ack = _set_mode(gcs, sysid, GUIDED)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    _sign(first, key, link_id=3)
    assert _set_mode(first, sysid, STABILIZE) is None, "the replaced key still obeyed"

    kit.wait_until(lambda: (s := gcs.last("SYS_STATUS", sysid)) is not None
                   and s.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK, 30, "armable")
    ack = gcs.command_long(sysid, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    t2 = time.monotonic()
    gcs.send(lambda m: m.setup_signing_send(sysid, 1, list(third), _stamp()))
    kit.wait_until(lambda: "ERROR: Won't setup signing when armed" in _texts(gcs, sysid, t2), 5,
                   "SETUP_SIGNING refused while armed", v.describe)
    ack = gcs.command_long(sysid, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, "the key changed while armed"

    t3 = time.monotonic()
    gcs.send(lambda m: m.setup_signing_send(sysid, 1, [0] * 32, 0))
    kit.wait_until(lambda: "Signing off (SETUP_SIGNING from 255/190)" in _texts(gcs, sysid, t3), 5,
                   "signing off", v.describe)
    _sign(first, None, link_id=0)
    ack = _set_mode(first, sysid, STABILIZE)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, "unsigned not obeyed after signing off"
    late = time.monotonic()
    _heard_since(kit, v, first, late, "a HEARTBEAT after signing off")
    count, total = _signed_frames(first, sysid, late)
    assert total > 0 and count == 0


FILE = "argument --signing-key-file: "
BAD_KEYS = {
    "short": (["--signing-key", "abc"], "argument --signing-key: expected 64 hex digits (32 bytes), got 3 "
              "characters"),
    "not-hex": (["--signing-key", "g" * 64], "argument --signing-key: expected 64 hex digits (32 bytes), "
                "got a character that is not hex"),
    "zero": (["--signing-key", "0" * 64], "argument --signing-key: an all-zero key means 'signing off'"),
    "both": (["--signing-key", "ab" * 32, "--signing-key-file", "{good}"],
             FILE + "not allowed with argument --signing-key"),
    "missing-file": (["--signing-key-file", "{missing}"], FILE + "{missing}: cannot read the signing key"),
    "two-lines": (["--signing-key-file", "{two_lines}"],
                  FILE + "{two_lines}: expected one line of 64 hex digits, found 2 non-empty lines"),
    "short-in-file": (["--signing-key-file", "{short}"], FILE + "{short} line 2: expected 64 hex digits"),
}


@pytest.mark.parametrize(("args", "message"), BAD_KEYS.values(), ids=BAD_KEYS.keys())
def test_bad_keys_are_refused(args, message, tmp_path: Path, capsys):
    """``vfc run`` exits 2 before starting, and the message names the flag, or the file and line."""
    files = {name: tmp_path / f"{name}.key" for name in ("missing", "two_lines", "short", "good")}
    files["good"].write_text("ab" * 32 + "\n")
    files["two_lines"].write_text("ab" * 32 + "\n" + "cd" * 32 + "\n")
    files["short"].write_text("\n" + "ab" * 31 + "\n")
    args = [a.format(**files) for a in args]
    with pytest.raises(SystemExit) as exit_:
        vfc_main(["run", "--no-log", *args])
    assert exit_.value.code == 2
    assert message.format(**files) in capsys.readouterr().err
