"""Hostile MAVLink traffic, one message at a time: every command with non-finite parameters answers once,
each hostile message the fuzzing first found obeyed is refused on purpose, many hostile ports do not push
the ground station out, and property-based messages (any bytes, any field values, any target, any bad
PARAM_SET) never reach the bridge's last-resort handler nor change what they must not.

The flood (30 000 datagrams in flight, the quiet twin): test_fuzz_flood.py; memory: test_fuzz_memory.py;
against a real ``vfc run``: test_fuzz_vfc_run.py. Figures go to RELIABILITY.md "## Hostile traffic"
(VFC_RELIABILITY_MD=1).
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest
from hostile import (
    FLOAT32_MAX,
    HANDLED_TYPES,
    INT_RANGES,
    SEED,
    Bench,
    bench_corpus,
    field_specs,
    message_class,
    vehicle_commands,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mav

from vfc.types import Mode


def test_every_command_answers_once(bench, figures):
    """COMMAND_LONG and COMMAND_INT of every MAV_CMD the vehicle knows (and 20 it does not), each with all
    parameters NaN, +inf, -inf, +-3.4e38 and a random mix, to the vehicle: each gets exactly one COMMAND_ACK
    for that command, nothing reaches the last-resort handler."""
    b = bench(seed=SEED + 2)
    assert b.run(30.0, until=lambda: not b.sim.fc.prearm_failures())
    rng = np.random.default_rng(SEED + 2)
    commands = list(vehicle_commands(b)) + [int(c) for c in rng.integers(1000, 65535, 20)]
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
    figures["hostile"]["every command"] = (f"{sum(sent.values())} COMMAND_LONG/INT of {len(vehicle_commands(b))} "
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
    corpus = bench_corpus(b, SEED + 4)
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


