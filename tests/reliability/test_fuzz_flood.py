"""Hostile MAVLink traffic: the vehicle survives it, keeps flying where it was, keeps answering.

GIVEN a vehicle hovering at 10 m, flying on its estimator (noisy IMU, GPS, barometer, magnetometer), and a
ground station that streams ATTITUDE at 20 Hz and GLOBAL_POSITION_INT at 10 Hz and keeps asking questions
(PARAM_REQUEST_READ, COMMAND_LONG GET_MESSAGE_INTERVAL, TIMESYNC),
WHEN 24 hostile source ports send it datagrams at ten times the rate a busy ground station sends (500 a
second against 50: setpoints or sticks at 20-50 Hz and a heartbeat), every other second as a flood of one
message type, for 30 s in LOITER and 30 s in GUIDED (30 000 datagrams: random bytes, truncated,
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
simulated time, as at --speedup 1); test_fuzz_vfc_run.py does a smaller set to a real ``vfc run`` process,
test_fuzz_memory.py bounds what the vehicle holds under fire, test_fuzz.py has the targeted and
property-based tests. (Four files so that pytest-xdist's ``--dist loadfile`` can run them on both workers.)
Figures go to RELIABILITY.md "## Hostile traffic" (VFC_RELIABILITY_MD=1).
"""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
from hostile import (
    FLOOD_TYPES,
    HANDLED_TYPES,
    HOLD_TOLERANCE,
    HOSTILE_PORTS,
    HOSTILE_RATE,
    KINDS,
    NORMAL_RATE,
    RATE_TOLERANCE,
    SEED,
    Bench,
    HostileCorpus,
    bench_corpus,
    rss_kib,
    udp_drops,
)
from pymavlink.dialects.v20 import ardupilotmega as mav

import logs
from vfc.types import Mode

PHASES = ((Mode.LOITER, 30.0), (Mode.GUIDED, 30.0))   # s of simulated time under fire, in order
"""30 s a phase: 15 flood seconds each, so every one of the 14 FLOOD_TYPES floods the vehicle in LOITER and
again in GUIDED (the type is ``(second // 2) % 14``), at the same rates as the 90 s phases this replaced (a
third of the wall time; the same checks: a flood type, a kind, a rate is not tested less often per second)."""
STREAMS = {"ATTITUDE": 20.0, "GLOBAL_POSITION_INT": 10.0, "LOCAL_POSITION_NED": 4.0, "SYSTEM_TIME": 1.0,
           "SCALED_PRESSURE": 1.0}
"""Telemetry checked for its rate [Hz of simulated time]: the first two as the GCS asks, the rest default."""
REQUEST_PERIOD = 0.5                # s between the ground station's questions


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
    rss0, wall0 = rss_kib(), time.monotonic()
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
    rss1 = rss_kib()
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
    """The bulk (see the module docstring): 30 000 hostile datagrams at 10x a ground station's rate, every
    flood type in both modes (with the 10 000 of test_hostile_traffic_against_vfc_run, 40 000).
    Tolerances: errors 0, kernel drops 0, telemetry rates within 10 % with no gap over two periods, true
    position within 0.5 m of the quiet twin, every question answered, log complete; the RSS of the whole test
    process (the ground station's record of every message included) grows less than 64 MiB."""
    b = bench(hostile_peers=HOSTILE_PORTS, log=True, seed=SEED)
    corpus = bench_corpus(b, SEED)
    run = _fly_under_fire(b, corpus)
    counters = dict(b.bridge.counters)
    assert counters["errors"] == 0, counters
    under_fire = sum(seconds for _, seconds in PHASES)
    assert run["sent"] == round(HOSTILE_RATE * under_fire), run["sent"]      # the rate, every tick
    assert set(corpus.counts) == {*KINDS, "flood"}, corpus.counts               # every kind was sent
    assert set(corpus.messages) == set(HANDLED_TYPES), corpus.messages         # every handled type inside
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


