"""Bad input at the edges, and what the vehicle exposes.

Exposure. GIVEN a default ``vfc run`` (no --mavlink), THEN every UDP socket it holds is bound to 127.0.0.1
(read from /proc: the process's socket inodes in /proc/net/udp and udp6). GIVEN ``--mavlink
udpin:0.0.0.0:PORT`` (a free port; no datagram is sent anywhere but 127.0.0.1), THEN it binds 0.0.0.0 and says
so in a warning; a udpin on 127.0.0.1 warns of nothing; a udpout to another machine warns too (checked on
the link alone: nothing is sent).

Bad input. GIVEN a malformed mission file (.plan and .waypoints: bad JSON, a bad field, an unknown command, a
bad line, a missing file), parameter file (a bad line, an unknown name, a value out of range, a missing
file) or command-line value (``--home 91,0,0``, ``--speedup -1``, ``--mavlink tcp:x``, ``--wind abc``,
``--airframe nope``, ``--seed -3``), THEN ``vfc`` prints ONE line on stderr naming the file, the line and the
field (or the flag and the value), no traceback, nothing on stdout, and exits with status 2. The cases run
through ``vfc.app.cli.main`` (the console script's entry point) in-process, and two through the installed script.

Mission upload. GIVEN a vehicle with a mission, WHEN a ground station uploads an invalid one over MAVLink
(a latitude of 95, an unknown command, NaN in a legacy MISSION_ITEM, 65535 items, an upload cancelled or
abandoned half-way, items out of order, a bad fence), THEN the answer is the specific MAV_MISSION_RESULT and
the mission downloaded back is identical to the one before.
"""

from __future__ import annotations

import json
import logging
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hostile import Bench
from pymavlink.dialects.v20 import ardupilotmega as mav

from mavlink_bridge.links import LinkSpec, UdpLink
from vfc.app.cli import main

HOME = "-35.363261,149.165230,584"
PLAN_ITEM = {"type": "SimpleItem", "command": 16, "frame": 3, "params": [0, 0, 0, 0, -35.3632, 149.1652, 10],
             "autoContinue": True, "doJumpId": 1}
WPL_HEAD = "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t-35.363261\t149.165230\t584\t1\n"


def _plan(*items, extra: str = "") -> str:
    doc = {"fileType": "Plan", "version": 1, "mission": {"version": 2, "items": list(items)}}
    return json.dumps(doc) + extra


def _cli(argv: list[str], capsys) -> tuple[int, str, str]:
    try:
        code = main(argv)
    except SystemExit as exit_:
        code = exit_.code
    out, err = capsys.readouterr()
    return code, out, err


def _one_clear_error(code: int, out: str, err: str, *must: str) -> None:
    lines = err.strip().splitlines()
    assert code == 2, (code, err)
    assert len(lines) == 1, f"not one line: {err!r}"
    assert "Traceback" not in err and not out.strip(), (out, err)
    for text in must:
        assert text in lines[0], f"{text!r} not in {lines[0]!r}"


# --- command-line values -------------------------------------------------------------------------------
@pytest.mark.parametrize(("argv", "must"), [
    (["run", "--home", "91,0,0"], ("--home", "latitude 91", "[-90, 90]")),
    (["run", "--speedup", "-1"], ("--speedup", "'-1'", "> 0")),
    (["run", "--mavlink", "tcp:x"], ("--mavlink", "'tcp:x'", "udpout:HOST:PORT")),
    (["run", "--wind", "abc"], ("--wind", "'abc'", "SPD,DIR")),
    (["run", "--airframe", "nope"], ("--airframe", "'nope'", "luukkonen2011")),
    (["run", "--seed", "-3"], ("--seed", "-3", "[0, ")),
    (["run", "--duration", "nan"], ("--duration", "'nan'")),
    (["run", "--mavlink", "udpin:127.0.0.1:99999"], ("--mavlink", "99999", "1..65535")),
    (["fly", "x.plan", "--home", "0,0"], ("--home", "'0,0'", "LAT,LON,ALT")),
], ids=lambda v: " ".join(v) if isinstance(v, list) else None)
def test_a_bad_command_line_value_is_one_clear_error(argv, must, capsys):
    """The flag and its value on one line of stderr, exit status 2, no traceback."""
    _one_clear_error(*_cli(argv, capsys), *must)


# --- parameter files -----------------------------------------------------------------------------------
@pytest.mark.parametrize(("name", "text", "must"), [
    ("bad_line.parm", "WPNAV_SPEED 500\nthis is bad\n", (":2:", "'this is bad'", "NAME VALUE")),
    ("unknown.parm", "# tuned\nNOPE_PARAM 1\n", (":2:", "NOPE_PARAM", "unknown")),
    ("range.parm", "WPNAV_SPEED 1e9\n", (":1:", "WPNAV_SPEED", "1000000000", "[20, 2000]")),
    ("nan.parm", "RTL_ALT nan\n", (":1:", "RTL_ALT", "'nan'", "not finite")),
    ("missing.parm", None, ("No such file",)),
])
def test_a_bad_parameter_file_is_one_clear_error(tmp_path, capsys, name, text, must):
    """``vfc run --params FILE``: the file, the line and the field on one line, status 2, nothing applied
    (the vehicle never starts)."""
    path = tmp_path / name
    if text is not None:
        path.write_text(text)
    _one_clear_error(*_cli(["run", "--params", str(path), "--no-log", "--mavlink",
                            "udpout:127.0.0.1:9"], capsys), str(path), *must)


# --- mission files -------------------------------------------------------------------------------------
MISSION_CASES = [
    ("bad_json.plan", _plan(PLAN_ITEM)[:-3], (":1:", "invalid JSON")),
    ("bad_field.plan", _plan({**PLAN_ITEM, "params": [0, 0, 0, 0, "x", 149.1, 10]}),
     (":mission.items[0]:", "params[4]", '"x"')),
    ("bad_command.plan", _plan(PLAN_ITEM, {**PLAN_ITEM, "command": 9999, "doJumpId": 2}),
     (":mission.items[1]:", "MAV_CMD 9999", "UNSUPPORTED")),
    ("bad_latitude.plan", _plan({**PLAN_ITEM, "params": [0, 0, 0, 0, 95.0, 149.1, 10]}),
     (":mission.items[0]:", "latitude", "95")),
    ("missing.plan", None, ("No such file",)),
    ("bad_field.waypoints", WPL_HEAD + "1\t0\t3\t22\t0\t0\t0\t0\t0\t0\tabc\t1\n",
     (":3:", "field 'z'", "'abc'")),
    ("bad_line.waypoints", WPL_HEAD + "1\t0\t3\t22\t0\t0\n", (":3:", "12 tab-separated fields", "got 6")),
    ("bad_command.waypoints", WPL_HEAD + "# a comment\n1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t10\t1\n"
     "2\t0\t3\t9999\t0\t0\t0\t0\t0\t0\t10\t1\n", (":5:", "MAV_CMD 9999", "UNSUPPORTED")),
    ("bad_latitude.waypoints", WPL_HEAD + "1\t0\t3\t16\t0\t0\t0\t0\t-95\t149.1\t10\t1\n",
     (":3:", "param5 (latitude) -95", "[-90, 90]")),
    ("bad_header.waypoints", "QGC WPL 999\n", (":1:", "header", "QGC WPL 110")),
    ("missing.waypoints", None, ("No such file",)),
]


@pytest.mark.parametrize(("name", "text", "must"), MISSION_CASES, ids=[c[0] for c in MISSION_CASES])
def test_a_bad_mission_file_is_one_clear_error(tmp_path, capsys, name, text, must, figures):
    """``vfc fly FILE``: the file, the line (or JSON path) and the field on one line, status 2."""
    path = tmp_path / name
    if text is not None:
        path.write_text(text)
    code, out, err = _cli(["fly", str(path), "--no-log"], capsys)
    _one_clear_error(code, out, err, str(path), *must)
    figures["edges"][f"mission file {name}"] = "`" + err.strip().replace(str(tmp_path) + os.sep, "") + "`"


def test_the_installed_script_says_it_the_same_way(tmp_path):
    """The console script as a user runs it: ``vfc run --home 91,0,0`` and ``vfc fly`` of a missing file each
    print one line on stderr, no traceback, and exit 2."""
    script = Path(sys.executable).with_name("vfc")
    missing = str(tmp_path / "nothere.plan")
    for argv, must in ((["run", "--home", "91,0,0"], ("--home", "latitude 91")),
                       (["fly", missing], (missing, "No such file"))):
        done = subprocess.run([str(script), *argv], capture_output=True, text=True, timeout=60)
        _one_clear_error(done.returncode, done.stdout, done.stderr, *must)


# --- exposure ------------------------------------------------------------------------------------------
def _udp_sockets(pid: int) -> list[tuple[str, int]]:
    """(local address, port) of every UDP socket the process ``pid`` holds (from /proc)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    found = []
    for table, v6 in (("/proc/net/udp", False), ("/proc/net/udp6", True)):
        for line in Path(table).read_text().splitlines()[1:]:
            cols = line.split()
            if cols[9] not in inodes:
                continue
            addr, port = cols[1].split(":")
            raw = bytes.fromhex(addr)
            if v6:
                text = ":".join(raw[i:i + 4][::-1].hex() for i in range(0, 16, 4))
            else:
                text = ".".join(str(b) for b in raw[::-1])
            found.append((text, int(port, 16)))
    return found


@pytest.mark.protocol
def test_a_default_vehicle_listens_on_loopback_only(launch_vehicle, protocol_kit, figures):
    """A default ``vfc run`` (its two udpout links, shifted by a free --instance): every UDP socket it holds
    is bound to 127.0.0.1, and it prints so."""
    v = launch_vehicle.start(instance=protocol_kit.free_instance())
    sockets = protocol_kit.wait_until(lambda: (s := _udp_sockets(v.process.pid)) and len(s) >= 2 and s, 10,
                                      "its sockets", v.describe)
    assert {addr for addr, _ in sockets} == {"127.0.0.1"}, sockets
    assert v.output().count("(local 127.0.0.1:") == 2, v.output()
    assert "WARNING" not in v.output()
    figures["edges"]["exposure (default vfc run)"] = (f"{len(sockets)} UDP sockets, all bound to 127.0.0.1 "
                                                      f"({', '.join(f'{a}:{p}' for a, p in sockets)})")


@pytest.mark.protocol
def test_binding_every_interface_is_explicit_and_warned(launch_vehicle, protocol_kit, figures):
    """``--mavlink udpin:0.0.0.0:PORT`` binds 0.0.0.0:PORT and warns 'reachable from other machines'."""
    port = protocol_kit.free_udp_port()
    v = launch_vehicle.start(mavlink=[f"udpin:0.0.0.0:{port}"])
    sockets = protocol_kit.wait_until(lambda: _udp_sockets(v.process.pid), 10, "its socket", v.describe)
    assert ("0.0.0.0", port) in sockets, sockets
    warning = f"vfc: WARNING: listening on 0.0.0.0:{port}: reachable from other machines"
    assert warning in v.output(), v.output()
    figures["edges"]["exposure (udpin:0.0.0.0)"] = f"bound 0.0.0.0:{port}, warned: `{warning}`"


def test_loopback_udpin_is_quiet_and_remote_udpout_warns(caplog, protocol_kit):
    """A udpin on 127.0.0.1 warns of nothing; a udpout to another machine (192.0.2.1, TEST-NET-1: the link is
    only built, nothing is sent) binds 0.0.0.0 and warns."""
    with caplog.at_level(logging.WARNING, logger="vfc.mavlink"):
        quiet = UdpLink(LinkSpec("udpin", "127.0.0.1", protocol_kit.free_udp_port()))
        quiet.close()
        assert not caplog.records
        remote = UdpLink(LinkSpec("udpout", "192.0.2.1", 14550))
        local = remote.local_address
        remote.close()
    assert local[0] == "0.0.0.0"
    assert [r.getMessage() for r in caplog.records] == [
        f"sending to 192.0.2.1:14550 from 0.0.0.0:{local[1]}: reachable from other machines"]


# --- an invalid mission upload ---------------------------------------------------------------------------
MISSION, FENCE = mav.MAV_MISSION_TYPE_MISSION, mav.MAV_MISSION_TYPE_FENCE
LAT, LON = -353632610, 1491652300


def _item(seq: int, command: int = mav.MAV_CMD_NAV_WAYPOINT, x: int = LAT, y: int = LON, z: float = 10.0,
          frame: int = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mission_type: int = MISSION, p1: float = 0.0):
    return mav.MAVLink_mission_item_int_message(1, 1, seq, frame, command, 0, 1, p1, 0.0, 0.0, math.nan, x, y,
                                                z, mission_type)


GOOD = [_item(0), _item(1, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 10.0), _item(2, x=LAT + 5000),
        _item(3, x=LAT + 5000, y=LON + 5000), _item(4, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0.0)]


def _wait(b: Bench, kind: str, since: float, test=lambda m: True, seconds: float = 12.0):
    end = b.sim.time + seconds
    while b.sim.time < end:
        found = [m for m in b.messages(kind, since) if test(m)]
        if found:
            return found[0]
        b.step()
    return None


def _upload(b: Bench, items: list, mission_type: int = MISSION, stop_after: int | None = None,
            cancel_after: int | None = None, legacy: bool = False, count: int | None = None):
    """Upload ``items`` answering the vehicle's requests; returns its MISSION_ACK (None if none came). With
    ``stop_after`` the ground station goes silent after that many items, with ``cancel_after`` it sends
    MISSION_ACK CANCELLED instead of the next one."""
    since = b.sim.time
    b.send_gcs(mav.MAVLink_mission_count_message(1, 1, len(items) if count is None else count, mission_type))
    answered = 0
    end = b.sim.time + 15.0
    while b.sim.time < end:
        b.step()
        acks = [a for a in b.messages("MISSION_ACK", since) if a.mission_type == mission_type]
        if acks:
            return acks[0]
        requests = [r for r in b.messages("MISSION_REQUEST_INT", since) + b.messages("MISSION_REQUEST", since)
                    if r.mission_type == mission_type]
        for r in requests[answered:]:
            answered += 1
            if cancel_after is not None and r.seq >= cancel_after:
                b.send_gcs(mav.MAVLink_mission_ack_message(1, 1, mav.MAV_MISSION_OPERATION_CANCELLED,
                                                           mission_type))
                return "cancelled"
            if stop_after is not None and r.seq >= stop_after:
                continue
            item = items[r.seq]
            if legacy:
                item = mav.MAVLink_mission_item_message(1, 1, item.seq, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                                        item.command, 0, 1, item.param1, 0, 0, math.nan,
                                                        item.x * 1e-7 if math.isfinite(item.x) else item.x,
                                                        item.y * 1e-7, item.z, mission_type)
            b.send_gcs(item)
    return None


def _download(b: Bench, mission_type: int = MISSION) -> list[tuple]:
    since = b.sim.time
    b.send_gcs(mav.MAVLink_mission_request_list_message(1, 1, mission_type))
    count = _wait(b, "MISSION_COUNT", since, lambda m: m.mission_type == mission_type)
    assert count is not None, "no MISSION_COUNT"
    out = []
    for seq in range(count.count):
        t = b.sim.time
        b.send_gcs(mav.MAVLink_mission_request_int_message(1, 1, seq, mission_type))
        item = _wait(b, "MISSION_ITEM_INT", t, lambda m, s=seq: m.seq == s)
        assert item is not None, f"no item {seq}"
        out.append(tuple(getattr(item, f) for f in ("seq", "frame", "command", "autocontinue", "param1",
                                                     "param2", "param3", "x", "y", "z")))
    b.send_gcs(mav.MAVLink_mission_ack_message(1, 1, mav.MAV_MISSION_ACCEPTED, mission_type))
    b.step(2)
    return out


def test_an_invalid_mission_upload_leaves_the_mission_intact(bench, figures):
    """After a valid 5-item upload, each invalid upload is answered with its specific MAV_MISSION_RESULT (or,
    abandoned, cancelled by the vehicle after its retries) and the mission downloaded back is identical."""
    b = bench(seed=7)
    b.run(1.0)
    ack = _upload(b, GOOD)
    assert ack is not None and ack.type == mav.MAV_MISSION_ACCEPTED, ack
    before = _download(b)
    assert len(before) == len(GOOD) and before[2][7] == LAT + 5000
    mission = b.sim.fc.mission
    bad_latitude = [*GOOD[:2], _item(2, x=950000000), *GOOD[3:]]
    cases = {
        "latitude 95": (lambda: _upload(b, bad_latitude), mav.MAV_MISSION_INVALID_PARAM5_X),
        "unknown command": (lambda: _upload(b, [*GOOD[:3], _item(3, command=9999)]),
                            mav.MAV_MISSION_UNSUPPORTED),
        "NaN x, legacy MISSION_ITEM": (lambda: _upload(b, [*GOOD[:2], _item(2, x=math.nan)], legacy=True),
                                       mav.MAV_MISSION_INVALID_PARAM5_X),
        "65535 items": (lambda: _upload(b, GOOD, count=65535), mav.MAV_MISSION_NO_SPACE),
        "cancelled half-way": (lambda: _upload(b, GOOD, cancel_after=2), "cancelled"),
        "abandoned half-way": (lambda: _upload(b, GOOD, stop_after=3), mav.MAV_MISSION_OPERATION_CANCELLED),
        "DO_JUMP to nowhere": (lambda: _upload(b, [*GOOD[:3], _item(3, mav.MAV_CMD_DO_JUMP, 0, 0, 0.0,
                                                                       p1=99)]), None),
        "bad fence": (lambda: _upload(b, [_item(0, mission_type=FENCE), _item(1, mission_type=FENCE)],
                                      mission_type=FENCE), mav.MAV_MISSION_UNSUPPORTED),
    }
    seen = {}
    for name, (attempt, want) in cases.items():
        got = attempt()
        result = got if isinstance(got, str) or got is None else got.type
        assert result is not None and result != mav.MAV_MISSION_ACCEPTED, (name, result)
        if want is not None:
            assert result == want, (name, result, want)
        seen[name] = result if isinstance(result, str) else mav.enums["MAV_MISSION_RESULT"][result].name
        assert b.sim.fc.mission is mission, name
        assert _download(b) == before, f"{name}: the mission changed"
    assert b.bridge.counters["errors"] == 0
    figures["edges"]["invalid mission uploads"] = (
        "each answered, the mission downloaded back identical: "
        + ", ".join(f"{k} -> {v}" for k, v in seen.items()))
