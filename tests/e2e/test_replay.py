"""Must-shows 4 and 5 of "MCAP flight logs": ``vfc replay`` re-streams a logged flight, ``--resim``
re-simulates it exactly.

GIVEN the scripted flight (``conftest.scripted_flight``: a pymavlink ground station arms, takes off, uploads
a mission, flies AUTO, switches to LOITER and back mid-mission, falls silent until the GCS failsafe makes
it RTL, and comes back; stopped with SIGTERM),
WHEN ``vfc replay LOG --speed 4 --start 10 --end 30`` streams it to a pymavlink client,
THEN the client receives the logged GLOBAL_POSITION_INT track (same messages, same order, same bytes),
heartbeats included, and the 20 simulated seconds take 5 s of wall time within 10 %;
WHEN ``vfc replay LOG --resim`` re-simulates it,
THEN every logged /vehicle/state sample is reproduced bit for bit (exit 0), and a copy of the log with one
parameter changed in its metadata diverges (exit 1) once that parameter matters, not before.
Also: a ``vfc fly`` log re-simulates through the headless procedure; a reboot mid-run is reported as
what it is, not as a divergence; bad options name the option (exit 2).
"""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest

import logs

pytestmark = [pytest.mark.protocol, pytest.mark.timeout(120)]

MISSIONS = Path(__file__).resolve().parents[1] / "data" / "missions"


def test_replay_streams_the_logged_track_at_the_requested_speed(scripted_flight, mavlink_client, e2e_kit):
    """GLOBAL_POSITION_INT received == logged in [10, 30] s (bytes, order); HEARTBEATs too; wall time of
    the stream (first to last datagram) = 20 s / 4 within 10 %."""
    kit = e2e_kit
    start, end, speed = 10.0, 30.0, 4.0
    port = kit.free_udp_port()
    client = mavlink_client(port, heartbeat=False)
    done = kit.vfc("replay", str(scripted_flight.log), "--speed", str(speed), "--start", str(start),
                   "--end", str(end), "--mavlink", f"udpout:127.0.0.1:{port}")
    assert done.returncode == 0, done.stdout + done.stderr
    time.sleep(0.3)   # the last datagrams reach the client's thread
    frames = [f for f in logs.read(scripted_flight.log).mavlink("out") if start <= f["t"] <= end]
    received = list(client.received)
    for kind in ("GLOBAL_POSITION_INT", "HEARTBEAT"):
        logged = [f["data"] for f in frames if f["name"] == kind]
        got = [bytes(m.get_msgbuf()) for _, m in received if m.get_type() == kind]
        assert len(logged) >= 10 and got == logged, (kind, len(got), len(logged))
    assert len(received) == len(frames), "every frame in the window, nothing else"
    want = (frames[-1]["t"] - frames[0]["t"]) / speed
    took = received[-1][0] - received[0][0]
    assert abs(took - want) <= 0.10 * want, f"took {took:.3f} s of wall time, want {want:.3f} s +- 10 %"


def test_resim_of_a_mavlink_driven_flight_is_exact(scripted_flight, e2e_kit):
    """Exit 0 and 'bit for bit' over every sample; the log holds what makes it a real test: the mission
    upload, the mode commands and the two link decisions (lost, back) the re-simulation had to replay."""
    flight = logs.read(scripted_flight.log)
    names = [f["name"] for f in flight.mavlink("in")]
    assert names.count("MISSION_ITEM_INT") == 5 and names.count("COMMAND_LONG") >= 5, names
    assert flight.topics["/mavlink/link"] == 2, flight.topics
    modes = [e["text"] for e in flight.vehicle_events if e["kind"] == "mode"]
    assert any("RTL" in m for m in modes) and any("LOITER" in m for m in modes), modes
    done = e2e_kit.vfc("replay", str(scripted_flight.log), "--resim")
    assert done.returncode == 0, done.stdout + done.stderr
    n = flight.topics["/vehicle/state"]
    assert f"bit for bit: {n} of {n} /vehicle/state samples" in done.stdout, done.stdout
    assert "2 link decisions" in done.stdout, done.stdout


def _copy_with_metadata(src: Path, dst: Path, record: str, name: str, value: str) -> None:
    """A valid, indexed MCAP copy of ``src`` (every schema, channel, message in file order, metadata and
    attachment) with metadata ``record[name]`` replaced by ``value``."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with open(src, "rb") as f, open(dst, "wb") as out:
        reader = make_reader(f)
        header, summary = reader.get_header(), reader.get_summary()
        w = Writer(out)
        w.start(profile=header.profile, library=header.library)
        schemas = {sid: w.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        chans = {cid: w.register_channel(c.topic, c.message_encoding, schemas[c.schema_id], dict(c.metadata))
                 for cid, c in summary.channels.items()}
        for m in reader.iter_metadata():
            data = dict(m.metadata)
            if m.name == record:
                assert name in data
                data[name] = value
            w.add_metadata(m.name, data)
        for _, c, msg in reader.iter_messages(log_time_order=False):
            w.add_message(chans[c.id], msg.log_time, msg.data, msg.publish_time, msg.sequence)
        for a in reader.iter_attachments():
            w.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)
        w.finish()


def test_resim_reports_a_tampered_parameter(scripted_flight, e2e_kit, tmp_path):
    """WPNAV_SPEED 500 -> 600 cm/s in the metadata: exit 1, the first divergence printed (time, field,
    logged, re-simulated), no earlier than AUTO (the speed only shapes mission legs): the copy itself is
    faithful up to there."""
    flight = logs.read(scripted_flight.log)
    assert flight.params["WPNAV_SPEED"] == 500.0
    tampered = tmp_path / "tampered.mcap"
    _copy_with_metadata(scripted_flight.log, tampered, "params", "WPNAV_SPEED", "600.0")
    assert logs.read(tampered).params["WPNAV_SPEED"] == 600.0
    done = e2e_kit.vfc("replay", str(tampered), "--resim")
    assert done.returncode == 1, done.stdout + done.stderr
    m = re.search(r"DIVERGED at t = ([0-9.]+) s: /vehicle/state field (\w+): logged (\S+), "
                  r"re-simulated (\S+)", done.stdout)
    assert m is not None, done.stdout
    auto = scripted_flight.auto_started_at
    assert float(m.group(1)) >= auto - 0.5, f"diverged at {m.group(1)} s, before AUTO at {auto} s"
    assert m.group(3) != m.group(4)


def test_resim_of_a_vfc_fly_log_reruns_the_headless_procedure(e2e_kit, tmp_path):
    """``vfc fly`` (20 s of a square, from the mission's home) then ``--resim``: exit 0, every sample."""
    fly = e2e_kit.vfc("fly", str(MISSIONS / "square.waypoints"), "--duration", "20", "--seed", "5", "--json",
                      "--log-dir", str(tmp_path))
    assert fly.returncode in (0, 1), fly.stdout + fly.stderr   # 1: not completed within --duration
    (path,) = tmp_path.glob("*.mcap")
    done = e2e_kit.vfc("replay", str(path), "--resim")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "(vfc fly," in done.stdout and "bit for bit" in done.stdout, done.stdout


def test_resim_stops_at_a_reboot_instead_of_diverging(launch_vehicle, mavlink_client, e2e_kit):
    """PREFLIGHT_REBOOT_SHUTDOWN mid-run: the first log re-simulates to the reboot and says so (exit 0);
    the log the rebooted vehicle wrote re-simulates on its own (exit 0)."""
    kit = e2e_kit
    v = launch_vehicle.start(speedup=kit.speedup, args=["--seed", "4"])
    c = mavlink_client(v.port)
    kit.wait_until(lambda: c.last("HEARTBEAT", v.sysid), 10, "a HEARTBEAT", v.describe)
    mav = c.mavlink
    ack = c.command_long(v.sysid, mav.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, ack
    kit.wait_until(lambda: "rebooted; log" in v.output(), 10, "the reboot", v.describe)
    time.sleep(0.5)
    v.stop()
    paths = sorted((v.log.parent / "vfc-logs").glob("*.mcap"), key=lambda p: p.stat().st_mtime)
    assert len(paths) == 2, paths
    first = kit.vfc("replay", str(paths[0]), "--resim")
    assert first.returncode == 0, first.stdout + first.stderr
    assert "rebooted" in first.stdout and "up to the reboot" in first.stdout, first.stdout
    second = kit.vfc("replay", str(paths[1]), "--resim")
    assert second.returncode == 0, second.stdout + second.stderr


def _vfc_in_process(capsys, *args: str) -> tuple[int, str]:
    """``vfc ARGS`` through ``vfc.app.cli.main`` in this process (the parser and command the console script
    runs): (exit status, stderr)."""
    from vfc.app.cli import main

    capsys.readouterr()
    try:
        code = main(list(args))
    except SystemExit as stop:   # argparse's own errors
        code = stop.code
    return code, capsys.readouterr().err


def test_bad_replay_options_name_the_option(scripted_flight, e2e_kit, tmp_path, capsys):
    """Exit 2 with the option and the value named: --start past the end, --resim with --speed, a bad
    --speed or --mavlink, a file that is not a log, a log of another physics backend (said, not diverged).
    The first case runs the console script in a process of its own (its exit status and stderr); the others
    call the same ``main`` in this process, each an error found before anything starts (a process start
    apiece added some 15 s of worker time and showed nothing more)."""
    log = str(scripted_flight.log)
    cases = [(("replay", log, "--start", "1e6"), "--start"),
             (("replay", log, "--resim", "--speed", "2"), "--speed"),
             (("replay", log, "--speed", "0"), "--speed"),
             (("replay", log, "--mavlink", "udpout:nowhere:1"), "--mavlink")]
    not_a_log = tmp_path / "notes.mcap"
    not_a_log.write_text("not an MCAP file\n")
    cases.append((("replay", str(not_a_log), "--resim"), str(not_a_log)))
    other_backend = tmp_path / "python_backend.mcap"
    _copy_with_metadata(scripted_flight.log, other_backend, "run", "physics_backend", "python")
    cases.append((("replay", str(other_backend), "--resim"), "python physics backend"))
    (args, named), *others = cases
    done = e2e_kit.vfc(*args)
    assert done.returncode == 2 and named in done.stderr, (args, done.stdout, done.stderr)
    for args, named in others:
        code, err = _vfc_in_process(capsys, *args)
        assert code == 2 and named in err, (args, code, err)
