"""The paced loop (``vfc.app.pacing.run_paced``) and ``vfc run``'s idle and wake period (``vfc.app.run``):
a paced vehicle steps its due ticks in batches and sleeps in between (one wake per WAKE_PERIOD of wall time,
not one per tick), never steps a tick before it is due, and a datagram ends the sleep and is handled at once.

The loop runs on a fake wall clock that only the idle function advances, so these tests count wakes and
check deadlines exactly, whatever the machine's load.
"""

from __future__ import annotations

import selectors
import socket

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from mavlink_bridge.bridge import MavlinkBridge
from mavlink_bridge.links import LinkSpec
from vfc.app.pacing import IDLE_LIMIT, WAKE_PERIOD, Pacer, run_paced
from vfc.app.run import _idle_on, _wake_period
from vfc.sitl import SimConfig, Simulation

TICK = 1.0 / 400.0   # s: the controller tick of the default SimConfig


class FakeWall:
    """A wall clock that stands still until ``idle`` sleeps (by ``fraction`` of what it is asked)."""

    def __init__(self, fraction: float = 1.0) -> None:
        self.now = 1000.0
        self.fraction = fraction
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.now

    def idle(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.now += seconds * self.fraction


def paced_run(speedup: float, sim_seconds: float, wall: FakeWall, **kwargs) -> tuple[Simulation, list[float]]:
    """Run a fresh simulation paced on ``wall`` for ``sim_seconds``; returns it and, per tick, how far its
    start was ahead of the wall clock [simulated s] (positive: stepped before it was due)."""
    sim = Simulation(SimConfig())
    pacer = Pacer(speedup, clock=wall)
    start = wall.now
    leads: list[float] = []   # after each tick: when it started (its time minus a tick) against the wall
    sim.observers.append(lambda s: leads.append(s.time - s.ctrl_dt - (wall.now - start) * speedup))
    run_paced(sim, pacer, lambda: sim.time >= sim_seconds, wall.idle, **kwargs)
    return sim, leads


def test_a_paced_second_wakes_once_per_wake_period_not_at_every_tick():
    """At 1x, 2 simulated s (800 ticks) take 2/WAKE_PERIOD wakes (40, +-1 for the edges), each sleep ends
    when the tick one wake period later is due (to 1e-9 s), and no tick is stepped before its time."""
    wall = FakeWall()
    sim, leads = paced_run(1.0, 2.0, wall)
    assert sim.tick == round(2.0 * sim.base_rate)
    assert abs(len(wall.sleeps) - 2.0 / WAKE_PERIOD) <= 1
    assert all(abs(s - WAKE_PERIOD) < TICK + 1e-9 for s in wall.sleeps[1:])
    assert max(leads) <= 1e-9


def test_the_wake_period_scales_with_the_callers_choice_and_the_speedup():
    """At 10x with a 10 ms wake period: 1 simulated s is 0.1 s of wall time, 10 wakes (+-1) of 10 ms, each
    stepping 40 ticks; still nothing early."""
    wall = FakeWall()
    sim, leads = paced_run(10.0, 1.0, wall, wake_period=lambda: 0.01)
    assert abs(len(wall.sleeps) - 10) <= 1
    assert all(abs(s - 0.01) <= TICK / 10.0 + 1e-9 for s in wall.sleeps[1:])
    assert max(leads) <= 1e-9
    assert abs((wall.now - 1000.0) - 0.1) < 0.01
    assert sim.tick == round(1.0 * sim.base_rate)


def test_an_idle_that_returns_early_never_makes_a_tick_early():
    """An idle woken early (a datagram: here every sleep ends after a tenth of what was asked) steps only the
    ticks that are due by then; the run still completes at real time."""
    wall = FakeWall(fraction=0.1)
    sim, leads = paced_run(1.0, 0.5, wall)
    assert sim.tick == round(0.5 * sim.base_rate)
    assert max(leads) <= 1e-9
    assert len(wall.sleeps) > 0.5 / WAKE_PERIOD * 5    # many more, shorter sleeps


def test_unpaced_never_idles():
    """--speedup max steps flat out: no sleep at all."""
    wall = FakeWall()
    sim, _ = paced_run(float("inf"), 0.25, wall)
    assert wall.sleeps == [] and sim.tick == round(0.25 * sim.base_rate)


@pytest.fixture
def bridge():
    """A bridge on a udpin link at a free port of 127.0.0.1 whose wall clock stands still (so its own
    RECEIVE_PERIOD never lets it read the sockets again by itself), and a client socket."""
    sim = Simulation(SimConfig())
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    b = MavlinkBridge(sim.vehicle, [LinkSpec("udpin", "127.0.0.1", port)], clock=lambda: 500.0)
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.bind(("127.0.0.1", 0))
    client.settimeout(5.0)
    yield b, sim, client, ("127.0.0.1", port)
    client.close()
    b.close()


def test_a_datagram_ends_the_idle_and_is_answered_in_it(bridge):
    """A TIMESYNC request sent while the loop would sleep 30 s ends the sleep and is answered by a TIMESYNC
    (tc1 = simulated ns, ts1 echoed), though the bridge read its sockets this same wall-clock instant."""
    b, _sim, client, address = bridge
    b.pump()                                  # reads now: its RECEIVE_PERIOD would skip the next read
    selector = selectors.DefaultSelector()
    idle = _idle_on(b, selector)
    packer = mav.MAVLink(None, 255, 190)
    client.sendto(mav.MAVLink_timesync_message(0, 123456789).pack(packer), address)
    idle(30.0)
    selector.close()
    assert b.counters["rx"] == 1
    parser = mav.MAVLink(None, 0, 0)
    while True:   # the bridge streams telemetry to the client it just learned; find the answer among them
        msgs = parser.parse_buffer(client.recv(65535)) or []
        replies = [m for m in msgs if m.get_type() == "TIMESYNC"]
        if replies:
            break
    assert replies[0].ts1 == 123456789 and replies[0].tc1 == b.now_us() * 1000


def test_the_wake_period_ends_at_the_next_telemetry_message_and_for_bulk_transfers(bridge):
    """Default streams, all just sent at t = 0 (the fastest, 4 Hz, next due at 0.25 s): WAKE_PERIOD; 0.22 s
    later: 0.03 s (the wake sends them on time); ATTITUDE at 50 Hz: 20 ms at 1x, 2 ms at 10x; an FTP or log
    transfer running: at most ``PacedStreams.round_gap`` (its rate is kept)."""
    b, sim, _client, _address = bridge
    b.streams.due(b.now_us())
    assert _wake_period(b, 1.0)() == pytest.approx(WAKE_PERIOD)
    sim.run(0.22)
    assert _wake_period(b, 1.0)() == pytest.approx(0.03)
    assert _wake_period(b, 10.0)() == pytest.approx(0.003)
    b.streams.set_rate(mav.MAVLINK_MSG_ID_ATTITUDE, 50.0, now_us=b.now_us())
    b.streams.due(b.now_us())
    assert _wake_period(b, 1.0)() == pytest.approx(0.02)
    assert _wake_period(b, 10.0)() == pytest.approx(0.002)
    b.streams.set_rate(mav.MAVLINK_MSG_ID_ATTITUDE, 0.0, now_us=b.now_us())
    sim.run(0.25)
    b.streams.due(b.now_us())
    peer = next(iter(b.links[0].peers.values()), None)
    b.paced.start("transfer", peer, iter([]))
    assert b.paced.round_gap < WAKE_PERIOD
    assert _wake_period(b, 1.0)() == pytest.approx(b.paced.round_gap)


def test_a_slow_speedup_still_wakes_four_times_a_wall_second():
    """At 0.001x a tick is due every 2.5 s of wall time: the loop sleeps at most IDLE_LIMIT at a time (so a
    stop request is seen), and still steps nothing early."""
    wall = FakeWall()
    sim, leads = paced_run(0.001, 0.01, wall)
    assert max(wall.sleeps) <= IDLE_LIMIT + 1e-12
    assert max(leads) <= 1e-9 and sim.tick == round(0.01 * sim.base_rate)
