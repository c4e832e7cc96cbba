"""Hostile MAVLink traffic: the vehicle survives it, keeps flying where it was, keeps answering.

GIVEN a vehicle hovering at 10 m, flying on its estimator (noisy IMU, GPS, barometer, magnetometer), and a
ground station that streams ATTITUDE at 20 Hz and GLOBAL_POSITION_INT at 10 Hz and keeps asking questions
(PARAM_REQUEST_READ, COMMAND_LONG GET_MESSAGE_INTERVAL, TIMESYNC),
WHEN 24 hostile source ports send it datagrams at ten times the rate a busy ground station sends (500 a
second against 50: setpoints or sticks at 20-50 Hz and a heartbeat), every other second as a flood of one
message type, for 90 s in LOITER and 90 s in GUIDED (90 000 datagrams: random bytes, truncated,
bit-flipped and bad-CRC frames, unknown ids, wrong lengths, glued frames, MAVLink 1, and every message type
the vehicle handles with NaN, infinite, huge or out-of-range fields or a wrong target; hostile.HostileCorpus),
THEN nothing reaches the bridge's last-resort handler (``counters["errors"]`` stays 0: every bad input is
refused or ignored on purpose), the kernel drops none of them (each was handled), the telemetry keeps its
rates within 10 % (measured on time_boot_ms), the true position stays within 0.5 m of a twin flight with the
same seed and no hostile traffic (the vehicle does not move for any of it), every question gets its right
answer, and the MCAP log reads back complete with every received frame, the ground station's among them.

The hold corpus contains only what the vehicle must refuse or ignore. A COMMAND_LONG of LAND, RTL or
LOITER_UNLIM is a valid order whatever its (NaN = "current") parameters, so those go to other systems there;
test_every_command_answers_once sends every command the vehicle knows to the vehicle itself.

The bulk runs in-process (hostile.Bench: a real MavlinkBridge on a real UDP socket, the bridge's clock the
simulated time, as at --speedup 1); test_hostile_traffic_against_vfc_run does a smaller set to a real
``vfc run`` process. Figures go to RELIABILITY.md "## Hostile traffic" (VFC_RELIABILITY_MD=1).
"""

from __future__ import annotations

import math
import os
import re
import socket
import time
import tracemalloc
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from hostile import (
    FLOAT32_MAX,
    HANDLED_TYPES,
    INT_RANGES,
    Bench,
    HostileCorpus,
    field_specs,
    message_class,
    udp_drops,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mav

import logs
from vfc.types import Mode

SEED = 20261213
NORMAL_RATE = 50.0                  # datagrams/s a busy ground station sends
HOSTILE_RATE = 10 * NORMAL_RATE     # what the hostile ports send together
PHASES = ((Mode.LOITER, 90.0), (Mode.GUIDED, 90.0))   # s of simulated time under fire, in order
HOSTILE_PORTS = 24                  # more than a link remembers (links.PEER_LIMIT = 16): peers churn
FLOOD_TYPES = ("HEARTBEAT", "PARAM_REQUEST_LIST", "PARAM_SET", "MISSION_REQUEST_LIST", "MISSION_COUNT",
               "MISSION_ITEM_INT", "COMMAND_LONG", "COMMAND_INT", "SET_POSITION_TARGET_LOCAL_NED",
               "SET_POSITION_TARGET_GLOBAL_INT", "MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE", "TIMESYNC",
               "SET_MODE")
STREAMS = {"ATTITUDE": 20.0, "GLOBAL_POSITION_INT": 10.0, "LOCAL_POSITION_NED": 4.0, "SYSTEM_TIME": 1.0,
           "SCALED_PRESSURE": 1.0}
"""Telemetry checked for its rate [Hz of simulated time]: the first two as the GCS asks, the rest default."""
REQUEST_PERIOD = 0.5                # s between the ground station's questions
HOLD_TOLERANCE = 0.5                # m: true position against the quiet twin
RATE_TOLERANCE = 0.10               # relative


def _commands(bench: Bench) -> tuple[int, ...]:
    return tuple(sorted(bench.bridge.commands.handlers))


def _corpus(bench: Bench, seed: int, hold: bool = True) -> HostileCorpus:
    return HostileCorpus(np.random.default_rng(seed), bench.bridge.sysid, bench.bridge.compid,
                         _commands(bench), tuple(bench.sim.params.names()), hold)


class GroundStation:
    """The questions the ground station asks during the flight and the answers it must get."""

    def __init__(self, bench: Bench) -> None:
        self.bench = bench
        self.reads: list[str] = []
        self.intervals: list[int] = []
        self.timesyncs: list[int] = []
        self._n = 0

    def ask_rates(self) -> None:
        for name, rate in (("ATTITUDE", 20.0), ("GLOBAL_POSITION_INT", 10.0)):
            msg_id = getattr(mav, f"MAVLINK_MSG_ID_{name}")
            ack = self.bench.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / rate)
            assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, ack

    def ask(self) -> None:
        """One round of questions."""
        b, n = self.bench, self._n
        self._n += 1
        names = b.sim.params.names()
        name = names[n % len(names)]
        b.send_gcs(mav.MAVLink_param_request_read_message(1, 1, name.encode(), -1))
        self.reads.append(name)
        msg_id = (mav.MAVLINK_MSG_ID_ATTITUDE, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT)[n % 2]
        b.send_gcs(mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_GET_MESSAGE_INTERVAL, 0, msg_id,
                                                    0, 0, 0, 0, 0, 0))
        self.intervals.append(msg_id)
        ts1 = 1_000_000_007 * (n + 1)
        b.send_gcs(mav.MAVLink_timesync_message(0, ts1))
        self.timesyncs.append(ts1)

    def check_answers(self, since: float) -> dict[str, int]:
        """Every question has its right answer (the GCS hears only its own answers: hostile ones go to the
        hostile peers)."""
        b = self.bench
        values = b.messages("PARAM_VALUE", since)
        # In order, among the announcements of the hostile sets the vehicle took (ArduPilot announces an
        # accepted PARAM_SET to every ground station).
        heard = iter(v.param_id for v in values)
        assert all(name in heard for name in self.reads), "a PARAM_REQUEST_READ was not answered, or wrongly"
        for v in values:
            assert v.param_value == pytest.approx(float(b.sim.params.get(v.param_id)), rel=1e-6), v
        expected_us = {mav.MAVLINK_MSG_ID_ATTITUDE: 50_000, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 100_000}
        intervals = b.messages("MESSAGE_INTERVAL", since)
        assert [m.message_id for m in intervals] == self.intervals
        assert all(m.interval_us == expected_us[m.message_id] for m in intervals), intervals
        acks = [a for a in b.messages("COMMAND_ACK", since) if a.command == mav.MAV_CMD_GET_MESSAGE_INTERVAL]
        assert len(acks) == len(self.intervals) and all(a.result == mav.MAV_RESULT_ACCEPTED for a in acks)
        replies = [m.ts1 for m in b.messages("TIMESYNC", since)]
        assert replies == self.timesyncs, "a TIMESYNC was not answered with its ts1"
        return {"PARAM_REQUEST_READ": len(values), "GET_MESSAGE_INTERVAL": len(intervals),
                "TIMESYNC": len(replies)}


def _rss_kib(pid: int | str = "self") -> int:
    """Resident memory of a process [KiB] (/proc/PID/status VmRSS)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def _fly_under_fire(bench: Bench, corpus: HostileCorpus | None) -> dict[str, object]:
    """Take off, hold in LOITER then GUIDED under fire (``corpus`` None: no hostile traffic), land nothing;
    return what was measured. Mode changes happen at the same ticks with or without the traffic."""
    b, sim = bench, bench.sim
    b.take_off(10.0)
    gcs = GroundStation(b)
    gcs.ask_rates()
    assert b.vehicle.set_mode(Mode.LOITER).ok
    b.run(2.0)
    start_tick, start_time = sim.tick, sim.time
    switches, at = {}, start_tick
    for mode, seconds in PHASES:
        switches[at] = mode
        at += round(seconds * sim.base_rate)
    end_tick = at

    def switch(s) -> None:
        mode = switches.get(s.tick)
        if mode is not None and s.fc.mode is not mode:
            assert s.vehicle.set_mode(mode).ok
    sim.observers.append(switch)
    track: list[tuple[float, float, float]] = []
    sent, credit, next_question = 0, 0.0, start_time
    rss0, wall0 = _rss_kib(), time.monotonic()
    while sim.tick < end_tick:
        if sim.time >= next_question:
            next_question += REQUEST_PERIOD
            gcs.ask()
        if corpus is not None:
            credit += HOSTILE_RATE / 400.0
            second = int(sim.time - start_time)
            while credit >= 1.0:
                credit -= 1.0
                if second % 2:
                    data = corpus.flood(FLOOD_TYPES[(second // 2) % len(FLOOD_TYPES)]).data
                else:
                    data = corpus.datagram().data
                b.send_hostile(data, sent)
                sent += 1
        b.step()
        if sim.tick % 120 == 0:
            track.append(sim.quad.position)
    wall = time.monotonic() - wall0
    rss1 = _rss_kib()
    sim.observers.remove(switch)
    b.run(1.0)
    b.settle()
    answers = gcs.check_answers(start_time)
    end_time = start_time + (end_tick - start_tick) / sim.base_rate
    return {"track": np.array(track), "sent": sent, "start": start_time, "end": end_time, "answers": answers,
            "wall": wall, "rss_kib": rss1 - rss0, "mode": sim.fc.mode}


def _rates(bench: Bench, start: float, end: float) -> dict[str, tuple[float, float]]:
    """(rate [Hz] from time_boot_ms, largest gap [s]) of each checked stream between ``start`` and ``end``."""
    out = {}
    for name in STREAMS:
        t = np.array([m.time_boot_ms / 1000.0 for m in bench.messages(name, start)])
        t = t[t <= end]
        assert len(t) > 10, f"{name}: only {len(t)} messages"
        out[name] = ((len(t) - 1) / (t[-1] - t[0]), float(np.diff(t).max()))
    return out


@pytest.fixture(scope="module")
def quiet_twin(tmp_path_factory):
    """The same flight without hostile traffic (same seed, same ticks): where the vehicle would have been."""
    b = Bench(tmp_path_factory.mktemp("quiet"), hostile_peers=1, seed=SEED)
    try:
        yield _fly_under_fire(b, None)
    finally:
        b.close()


@pytest.mark.slow
def test_hostile_flood_in_process(bench, quiet_twin, figures):
    """The bulk (see the module docstring): 90 000 hostile datagrams at 10x a ground station's rate (with
    the 10 000 of test_hostile_traffic_against_vfc_run, 100 000).
    Tolerances: errors 0, kernel drops 0, telemetry rates within 10 % with no gap over two periods, true
    position within 0.5 m of the quiet twin, every question answered, log complete; the RSS of the whole test
    process (the ground station's record of every message included) grows less than 64 MiB."""
    b = bench(hostile_peers=HOSTILE_PORTS, log=True, seed=SEED)
    corpus = _corpus(b, SEED)
    run = _fly_under_fire(b, corpus)
    counters = dict(b.bridge.counters)
    assert counters["errors"] == 0, counters
    assert run["sent"] + PROCESS_DATAGRAMS >= 100_000, run["sent"]
    assert udp_drops(b.port) == 0, "the kernel dropped datagrams: not every one was handled"
    assert run["mode"] is Mode.GUIDED and b.sim.fc.armed and not b.sim.fc.crashed

    rates = _rates(b, run["start"], run["end"])
    for name, (rate, gap) in rates.items():
        want = STREAMS[name]
        assert abs(rate / want - 1.0) < RATE_TOLERANCE, f"{name}: {rate:.3f} Hz, want {want:g} Hz +-10 %"
        assert gap <= 2.0 / want + 1e-6, f"{name}: a gap of {gap:.3f} s"

    quiet, loud = quiet_twin["track"], run["track"]
    assert quiet.shape == loud.shape
    twin_error = float(np.max(np.linalg.norm(loud - quiet, axis=1)))
    assert twin_error < HOLD_TOLERANCE, f"the traffic moved the vehicle {twin_error:.3f} m from its twin"
    hold = float(np.max(np.linalg.norm(loud - loud[0], axis=1)))

    b.logger.close()
    flight = logs.read(b.logger.path)
    assert flight.complete
    frames = flight.mavlink("in")
    assert len(frames) == counters["rx"], (len(frames), counters)
    logged = {f["data"] for f in frames}
    assert all(d in logged for d in b.sent_gcs), "a ground-station message is missing from /mavlink/in"
    unknown = [f for f in frames if f["name"].startswith("UNKNOWN_")]
    assert unknown and all(f["msgid"] == int(f["name"].split("_")[1]) for f in unknown)
    assert run["rss_kib"] < 64 * 1024, f"RSS grew {run['rss_kib']} KiB"

    f = figures["hostile"]
    f["in-process datagrams"] = (f"{run['sent']} from {HOSTILE_PORTS} hostile ports at {HOSTILE_RATE:g}/s "
                                 f"(10x a ground station's {NORMAL_RATE:g}/s), every other second a flood of "
                                 "one type, "
                                 f"{sum(s for _, s in PHASES):g} s simulated ({PHASES[0][1]:g} s LOITER, "
                                 f"{PHASES[1][1]:g} s GUIDED), {run['wall']:.1f} s wall; kernel drops 0")
    f["kinds"] = ", ".join(f"{k} {n}" for k, n in sorted(corpus.counts.items()))
    f["message types inside"] = ", ".join(f"{k} {n}" for k, n in sorted(corpus.messages.items()))
    f["bridge counters"] = ", ".join(f"{k} {v}" for k, v in counters.items()) + " (errors must stay 0)"
    f["telemetry rates kept"] = ", ".join(f"{n} {r:.3f} Hz (want {STREAMS[n]:g}, largest gap {g:.3f} s)"
                                          for n, (r, g) in rates.items())
    f["position"] = (f"flying on the estimator; true position {twin_error:.3g} m from the same-seed flight "
                     f"without the traffic (limit {HOLD_TOLERANCE} m); {hold:.2f} m from the hold point at "
                     "most (GPS wander, the same in the quiet twin)")
    f["answers"] = ", ".join(f"{k} {n}/{n}" for k, n in run["answers"].items()) + " answered right"
    f["log"] = (f"complete; /mavlink/in holds all {len(frames)} received frames ({len(unknown)} of unknown "
                "ids, with the id from the frame), every ground-station message among them; "
                f"{os.path.getsize(b.logger.path) / 1e6:.1f} MB")
    f["memory (bulk)"] = (f"RSS of the test process +{run['rss_kib'] / 1024:.1f} MiB over the run "
                          "(limit 64 MiB)")


WARM_UP, MEASURED = 4_000, 6_400


@pytest.mark.slow
def test_memory_stays_bounded(bench, figures):
    """Under fire (every other 400 datagrams a flood of one type, 4 datagrams a tick), after a warm-up of
    4 000 datagrams and 1 600 more, what the bridge, the controller, the logger and pymavlink hold
    (tracemalloc: allocations in mavlink_bridge/, vfc/, logs/ and pymavlink) changes by less than 512 KiB
    over the next 6 400: under 82 bytes a datagram, so one leaked 100-byte object per datagram would fail it
    (the measured jitter, the log's open chunk and index coming and going, is about 200 KiB)."""
    b = bench(hostile_peers=HOSTILE_PORTS, log=True, seed=SEED + 1, keep=False)
    b.take_off(10.0)
    assert b.vehicle.set_mode(Mode.LOITER).ok
    corpus = _corpus(b, SEED + 1)
    ours = [tracemalloc.Filter(True, f"*/{d}/*") for d in ("mavlink_bridge", "vfc", "logs", "pymavlink")]

    def fire(n: int) -> None:
        for k in range(n):
            flood = (k // 400) % 2
            b.send_hostile(corpus.flood(FLOOD_TYPES[(k // 800) % len(FLOOD_TYPES)]).data if flood
                           else corpus.datagram().data, k)
            if k % 4 == 3:
                b.step()
        b.settle()

    fire(WARM_UP)
    tracemalloc.start()
    try:
        fire(1_600)
        before = tracemalloc.take_snapshot().filter_traces(ours)
        fire(MEASURED)
        after = tracemalloc.take_snapshot().filter_traces(ours)
    finally:
        tracemalloc.stop()
    growth = sum(s.size_diff for s in after.compare_to(before, "filename"))
    top = after.compare_to(before, "lineno")[:3]
    assert b.bridge.counters["errors"] == 0
    assert growth < 512 * 1024, f"grew {growth} B: {top}"
    sizes = {"peers": sum(len(link.peers) for link in b.bridge.links), "recent commands":
             len(b.bridge.commands._recent), "parameter downloads": len(b.bridge.params._downloads)}
    figures["hostile"]["memory (tracemalloc)"] = (
        f"{growth / 1024:+.1f} KiB held by the bridge, controller, logger and pymavlink over {MEASURED} "
        f"datagrams after the first {WARM_UP + 1600} (limit 512 KiB, jitter about 200 KiB); tables at the "
        f"end: {sizes}")


def test_every_command_answers_once(bench, figures):
    """COMMAND_LONG and COMMAND_INT of every MAV_CMD the vehicle knows (and 20 it does not), each with all
    parameters NaN, +inf, -inf, +-3.4e38 and a random mix, to the vehicle: each gets exactly one COMMAND_ACK
    for that command, nothing reaches the last-resort handler."""
    b = bench(seed=SEED + 2)
    assert b.run(30.0, until=lambda: not b.sim.fc.prearm_failures())
    rng = np.random.default_rng(SEED + 2)
    commands = list(_commands(b)) + [int(c) for c in rng.integers(1000, 65535, 20)]
    patterns = [[math.nan] * 7, [math.inf] * 7, [-math.inf] * 7, [FLOAT32_MAX] * 7, [-FLOAT32_MAX] * 7]
    sent: Counter[int] = Counter()
    since = b.sim.time
    for command in commands:
        for params in [*patterns, [float(rng.choice([math.nan, math.inf, 1e30, -FLOAT32_MAX, 0.0]))
                                   for _ in range(7)]]:
            b.send_gcs(mav.MAVLink_command_long_message(1, 1, command, 0, *params))
            x, y = (int(rng.choice(INT_RANGES["int32_t"])) for _ in range(2))
            frame = int(rng.choice([mav.MAV_FRAME_GLOBAL_INT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 1, 255]))
            b.send_gcs(mav.MAVLink_command_int_message(1, 1, frame, command, 0, 0, *params[:4], x, y,
                                                       params[6]))
            sent[command] += 2
            b.step(2)
    b.run(1.0)
    acks = Counter(a.command for a in b.messages("COMMAND_ACK", since))
    assert acks == sent, {c: (sent[c], acks[c]) for c in sent if sent[c] != acks[c]}
    assert b.bridge.counters["errors"] == 0, b.bridge.counters
    figures["hostile"]["every command"] = (f"{sum(sent.values())} COMMAND_LONG/INT of {len(_commands(b))} "
                                           "known and 20 unknown commands with NaN/inf/3.4e38 parameters: "
                                           "one COMMAND_ACK each")


# --- targeted: each of the bugs the fuzzing found, alone ------------------------------------------------
def _hover(bench, mode: Mode = Mode.LOITER) -> Bench:
    b = bench(truth=True, seed=SEED + 3)
    b.take_off(10.0)
    assert b.vehicle.set_mode(mode).ok
    b.run(1.0)
    return b


def _send_and_watch(b: Bench, msg, seconds: float = 3.0) -> float:
    """Send ``msg`` from a hostile port, fly ``seconds``; the largest true displacement [m] meanwhile."""
    start = b.sim.quad.position
    b.send_hostile(msg.pack(mav.MAVLink(None, 255, 190)), 0)
    worst = 0.0
    end = b.sim.time + seconds
    while b.sim.time < end:
        b.step()
        worst = max(worst, math.dist(b.sim.quad.position, start))
    return worst


@pytest.mark.parametrize("case", [
    "other component", "manual control for another vehicle", "manual control out of range",
    "rc override with no channel", "change speed 1e30", "condition yaw 1e30", "reposition out of range",
    "home 1e30 m up", "velocity 3e38", "local target 1e30",
])
def test_refused_on_purpose(bench, case):
    """Each hostile message the fuzzing first found obeyed (or crashing the vehicle) is now refused or
    ignored: the vehicle stays within 0.1 m (flying on the truth), in its mode, and no error is counted."""
    mode = Mode.GUIDED if case in ("velocity 3e38", "local target 1e30") else Mode.LOITER
    b = _hover(bench, mode)
    cmd = mav.MAVLink_command_long_message
    msg = {
        "other component": cmd(1, 154, mav.MAV_CMD_DO_SET_MODE, 0, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0,
                               0, 0, 0, 0, 0),
        "manual control for another vehicle": mav.MAVLink_manual_control_message(2, 1000, 1000, 0, 1000, 0),
        "manual control out of range": mav.MAVLink_manual_control_message(1, -32768, 32000, -32768, 32000, 0),
        "rc override with no channel": mav.MAVLink_rc_channels_override_message(1, 1, 1, 65534, 40000, 799,
                                                                               0, 0, 0, 0),
        "change speed 1e30": cmd(1, 1, mav.MAV_CMD_DO_CHANGE_SPEED, 0, 1, 1e30, 0, 0, 0, 0, 0),
        "condition yaw 1e30": cmd(1, 1, mav.MAV_CMD_CONDITION_YAW, 0, 1e30, 0, 1, 0, 0, 0, 0),
        "reposition out of range": cmd(1, 1, mav.MAV_CMD_DO_REPOSITION, 0, 5, 1, 0, 0, 95.0, 0.0, 10.0),
        "home 1e30 m up": mav.MAVLink_command_int_message(1, 1, mav.MAV_FRAME_GLOBAL_INT,
                                                          mav.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, 0, 0,
                                                          -353632610, 1491652300, 1e30),
        "velocity 3e38": mav.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, mav.MAV_FRAME_LOCAL_NED, 0b0000_1111_1100_0111, 0, 0, 0, FLOAT32_MAX, 0, 0, 0, 0, 0, 0,
            0),
        "local target 1e30": mav.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, mav.MAV_FRAME_LOCAL_NED, 0b0000_1111_1111_1000, 1e30, 0, -10, 0, 0, 0, 0, 0, 0, 0, 0),
    }[case]
    home = b.sim.fc.home_geo
    moved = _send_and_watch(b, msg)
    assert b.bridge.counters["errors"] == 0 and b.bridge.counters["rx"] > 0
    assert b.sim.fc.mode is mode, b.sim.fc.mode
    assert moved < 0.1, f"moved {moved:.2f} m"
    assert b.sim.fc.home_geo == home
    assert b.sim.fc.mission_runner.speed_override is None


def test_many_hostile_ports_do_not_push_the_ground_station_out(bench):
    """40 hostile ports (a link remembers 16 heard peers) sending garbage: the ground station, which sends its
    heartbeat and never a bad frame, keeps its telemetry (ATTITUDE at 4 Hz: no gap over 0.5 s)."""
    b = bench(hostile_peers=40, seed=SEED + 4)
    b.run(2.0)
    corpus = _corpus(b, SEED + 4)
    since = b.sim.time
    for k in range(8000):
        b.send_hostile(corpus.datagram("random_bytes" if k % 3 else "extreme_fields").data, k)
        if k % 2:
            b.step()
    t = np.array([m.time_boot_ms for m in b.messages("ATTITUDE", since)]) / 1000.0
    assert len(t) > 30 and np.diff(t).max() <= 0.5 + 1e-6, f"gap of {np.diff(t).max():.2f} s"
    assert sum(len(link.peers) for link in b.bridge.links) <= 16


# --- property-based -------------------------------------------------------------------------------------
def _field_strategy(ctype: str, length: int):
    if ctype == "char":
        return st.binary(max_size=length)
    if ctype in ("float", "double"):
        one = st.floats(width=32 if ctype == "float" else 64, allow_nan=True, allow_infinity=True)
    else:
        lo, hi = INT_RANGES[ctype]
        one = st.integers(lo, hi)
    return st.lists(one, min_size=length, max_size=length) if length else one


@st.composite
def any_message(draw, types=HANDLED_TYPES):
    """A message of a handled type with any field values pymavlink can pack."""
    name = draw(st.sampled_from(types))
    cls = message_class(name)
    return cls(**{n: draw(_field_strategy(t, k)) for n, t, k in field_specs(cls)})


@pytest.fixture(scope="module")
def hovering(tmp_path_factory):
    """One hovering vehicle (truth) the property tests share (module scope: hypothesis runs many examples)."""
    b = Bench(tmp_path_factory.mktemp("hover"), truth=True, hostile_peers=2, seed=SEED + 5)
    b.take_off(10.0)
    assert b.vehicle.set_mode(Mode.LOITER).ok
    try:
        yield b
    finally:
        b.close()


_PROPERTY = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@_PROPERTY
@given(data=st.binary(min_size=1, max_size=600), mavlink1=st.booleans())
def test_any_bytes_never_reach_the_last_resort(hovering, data, mavlink1):
    """Any datagram (raw, or behind a MAVLink start byte): nothing reaches the last-resort handler."""
    b = hovering
    b.send_hostile((b"\xfe" if mavlink1 else b"\xfd") + data if data[0] % 2 else data, 1)
    b.step(2)
    assert b.bridge.counters["errors"] == 0


@_PROPERTY
@given(msg=any_message(), mavlink1=st.booleans())
def test_any_field_values_are_handled_on_purpose(hovering, msg, mavlink1):
    """A message of every handled type with any values, in either framing: handled or refused on purpose,
    never by the last resort."""
    b = hovering
    if mavlink1 and msg.id > 255:
        mavlink1 = False
    b.send_hostile(msg.pack(mav.MAVLink(None, 255, 190), force_mavlink1=mavlink1), 1)
    b.step(2)
    assert b.bridge.counters["errors"] == 0


def _state(b: Bench):
    fc = b.sim.fc
    return (fc.mode, fc.armed, fc.home_geo, fc.mission, fc.fence, fc.pilot, fc.mission_runner.speed_override,
            dict(b.bridge.streams.interval_us), b.sim.params.snapshot(), fc.guidance.ref.pos)


@_PROPERTY
@given(msg=any_message(types=tuple(t for t in HANDLED_TYPES if t not in ("HEARTBEAT", "TIMESYNC"))),
       other=st.integers(2, 255))
def test_a_message_for_another_vehicle_changes_nothing(hovering, msg, other):
    """Any message addressed to another system (2..255): the vehicle's mode, arming, home, mission, fence,
    sticks, speed, streams, parameters and position target stay exactly as they were."""
    b = hovering
    if hasattr(msg, "target_system"):
        msg.target_system = other
    else:
        msg.target = other
    before = _state(b)
    b.send_hostile(msg.pack(mav.MAVLink(None, 255, 190)), 1)
    b.step(1)
    assert _state(b)[:-1] == before[:-1]
    assert b.bridge.counters["errors"] == 0


@_PROPERTY
@given(index=st.integers(0, 10_000), value=st.one_of(st.just(math.nan), st.just(math.inf), st.just(-math.inf),
                                                      st.floats(width=32).filter(lambda v: abs(v) > 3e9)))
def test_a_bad_param_set_changes_nothing(hovering, index, value):
    """PARAM_SET with a non-finite value (any parameter), or of an integer parameter with a value no int32
    holds: refused, the value unchanged, the old value echoed to the sender. (A finite value outside the
    documented range is stored, as ArduPilot's handle_param_set does, when the controller can fly with it:
    ``test_extreme_param_values_never_stop_the_vehicle``.)"""
    b = hovering
    names = [n for n in b.sim.params.names()
             if not math.isfinite(value) or b.sim.params.spec(n).type.value == "int32"]
    name = names[index % len(names)]
    old = b.sim.params.get(name)
    since = b.sim.time
    b.send_gcs(mav.MAVLink_param_set_message(1, 1, name.encode(), value, mav.MAV_PARAM_TYPE_REAL32))
    b.step(2)
    assert b.sim.params.get(name) == old
    echo = [m for m in b.messages("PARAM_VALUE", since) if m.param_id == name]
    assert echo and echo[-1].param_value == pytest.approx(float(old), rel=1e-6)


# --- against a real vfc run ------------------------------------------------------------------------------
PROCESS_DATAGRAMS = 10_000
PROCESS_RATE = 1000.0               # datagrams per wall second: 10x a ground station's per simulated second


def _local_port(output: str) -> int:
    found = re.search(r"vfc: MAVLink udpout:\S+: sending to \S+ \(local 127\.0\.0\.1:(\d+)\)", output)
    assert found, output
    return int(found.group(1))


def _vehicle_vocabulary() -> tuple[tuple[int, ...], tuple[str, ...]]:
    """The commands and parameter names a default vehicle knows (a bridge without links, nothing bound)."""
    from mavlink_bridge.bridge import MavlinkBridge
    from vfc.app.options import RunOptions, build_simulation

    sim = build_simulation(RunOptions(no_log=True))
    bridge = MavlinkBridge(sim.vehicle, [])
    return tuple(sorted(bridge.commands.handlers)), tuple(sim.params.names())


def _fly_to_loiter(c, v, kit) -> None:
    m = c.mavlink
    kit.wait_until(lambda: c.last("HEARTBEAT", v.sysid), 10, "the first HEARTBEAT", v.describe)
    kit.wait_until(lambda: (s := c.last("SYS_STATUS", v.sysid))
                   and s.onboard_control_sensors_health & m.MAV_SYS_STATUS_PREARM_CHECK, 20, "armable",
                   v.describe)
    for command, params in ((m.MAV_CMD_DO_SET_MODE, (m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)),
                            (m.MAV_CMD_COMPONENT_ARM_DISARM, (1,)),
                            (m.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, 10)),
                            (m.MAV_CMD_SET_MESSAGE_INTERVAL, (m.MAVLINK_MSG_ID_ATTITUDE, 50_000))):
        ack = c.command_long(v.sysid, command, *params)
        assert ack is not None and ack.result == m.MAV_RESULT_ACCEPTED, (command, ack)
    kit.wait_until(lambda: c.relative_alt(v.sysid) > 9.8, 30, "10 m", v.describe)
    ack = c.command_long(v.sysid, m.MAV_CMD_DO_SET_MODE, m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5)
    assert ack is not None and ack.result == m.MAV_RESULT_ACCEPTED
    time.sleep(2.0)


@pytest.mark.protocol
@pytest.mark.timeout(120)
def test_hostile_traffic_against_vfc_run(launch_vehicle, mavlink_client, protocol_kit, tmp_path, figures):
    """A real ``vfc run --speedup 2`` flying on the truth (VFC_EST_TRUTH 1) in LOITER at 10 m, a pymavlink
    ground station on its udpout link, and 6 hostile ports sending 10 000 datagrams to the vehicle's own
    socket at 1000 a wall second (500 a simulated second: 10x a ground station's rate), in blocks of 1000:
    random kinds, extreme-field messages, a flood of one type. Tolerances: the process keeps running, prints
    no error and exits 0 on SIGTERM; ATTITUDE keeps 20 Hz within 10 % (time_boot_ms); the reported position
    stays within 0.5 m of the hold point; every PARAM_REQUEST_READ and GET_MESSAGE_INTERVAL sent meanwhile
    is answered right; the RSS grows less than 16 MiB; the log reads back complete with the ground
    station's messages in /mavlink/in."""
    kit, m = protocol_kit, mav
    log_dir = tmp_path / "logs"
    v = launch_vehicle.start(speedup=2, params={"VFC_EST_TRUTH": 1}, args=["--log-dir", str(log_dir)])
    c = mavlink_client(v.port)
    _fly_to_loiter(c, v, kit)
    hold = c.last("LOCAL_POSITION_NED", v.sysid)
    target = ("127.0.0.1", _local_port(v.output()))
    rss0 = _rss_kib(v.process.pid)
    commands, names = _vehicle_vocabulary()
    corpus = HostileCorpus(np.random.default_rng(SEED + 6), v.sysid, 1, commands, names)
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(6)]
    questions, sent = 0, 0
    t_start = time.monotonic()
    try:
        while sent < PROCESS_DATAGRAMS:
            due = min(PROCESS_DATAGRAMS, int((time.monotonic() - t_start) * PROCESS_RATE))
            while sent < due:
                block = sent // 1000
                hostile = (corpus.datagram(), corpus.datagram("extreme_fields"),
                           corpus.flood(FLOOD_TYPES[block % len(FLOOD_TYPES)]))[block % 3]
                socks[sent % 6].sendto(hostile.data, target)
                sent += 1
            if sent // 500 > questions:
                questions += 1
                c.send(lambda link: link.param_request_read_send(v.sysid, 1, b"WPNAV_SPEED", -1))
                c.send(lambda link: link.command_long_send(v.sysid, 1, m.MAV_CMD_GET_MESSAGE_INTERVAL, 0,
                                                           m.MAVLINK_MSG_ID_ATTITUDE, 0, 0, 0, 0, 0, 0))
            time.sleep(0.002)
    finally:
        for s in socks:
            s.close()
    wall = time.monotonic() - t_start
    time.sleep(1.0)
    assert v.running(), v.describe()
    rss1 = _rss_kib(v.process.pid)
    worst = max(math.dist((p.x, p.y, p.z), (hold.x, hold.y, hold.z))
                for p in c.messages("LOCAL_POSITION_NED", v.sysid, t_start))
    att = np.array([a.time_boot_ms for a in c.messages("ATTITUDE", v.sysid, t_start)]) / 1000.0
    rate = (len(att) - 1) / (att[-1] - att[0])
    values = [p for p in c.messages("PARAM_VALUE", v.sysid, t_start) if p.param_id == "WPNAV_SPEED"]
    answers = [a for a in c.messages("MESSAGE_INTERVAL", v.sysid, t_start)
               if a.message_id == m.MAVLINK_MSG_ID_ATTITUDE]
    assert c.last("HEARTBEAT", v.sysid).custom_mode == 5, "no longer in LOITER"
    assert worst < HOLD_TOLERANCE, f"moved {worst:.3f} m"
    assert abs(rate / 20.0 - 1.0) < RATE_TOLERANCE, f"ATTITUDE at {rate:.2f} Hz"
    assert len(values) == questions and all(p.param_value == 500.0 for p in values), values
    assert len(answers) == questions and all(a.interval_us == 50_000 for a in answers), answers
    assert rss1 - rss0 < 16 * 1024, f"RSS grew {rss1 - rss0} KiB"
    assert v.stop() == 0
    out = v.output()
    assert "Traceback" not in out and "ERROR" not in out, out
    flight = logs.read(next(log_dir.glob("*.mcap")))
    assert flight.complete
    from_gcs = Counter(f["name"] for f in flight.mavlink("in") if (f["sysid"], f["compid"]) == (255, 190))
    assert from_gcs["PARAM_REQUEST_READ"] >= questions and from_gcs["HEARTBEAT"] > 0, from_gcs
    figures["hostile"]["vfc run process"] = (
        f"{sent} datagrams from 6 ports in {wall:.1f} s wall (blocks of random kinds, extreme-field "
        f"messages, floods) to a `vfc run --speedup 2` in LOITER flying on the truth: position within "
        f"{worst:.3f} m of the hold point (limit {HOLD_TOLERANCE}), ATTITUDE {rate:.2f} Hz (want 20), "
        f"{len(values)}/{questions} PARAM_REQUEST_READ and {len(answers)}/{questions} GET_MESSAGE_INTERVAL "
        f"answered, RSS "
        f"{rss0 / 1024:.1f} -> {rss1 / 1024:.1f} MiB, exit 0, log complete, no error in its output")
