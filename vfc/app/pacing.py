"""Simulated time paced to wall time: ``Pacer`` (absolute deadlines) and the stepping loop.

A paced loop steps every tick that is due, then sleeps until the tick one wake period of wall time later is due
(WAKE_PERIOD, or shorter as its caller asks): at ``--speedup 1`` it wakes 20 times a second and steps 20 ticks at
each wake, not once per 400 Hz tick (on a shared machine a wake costs as much as ten ticks: the sleep's system
calls and the caches the other processes emptied; benchmarks/bench_idle.py). Whatever ``idle`` waits on (the
MAVLink sockets) ends the sleep early, so an incoming message is answered at once, not at the next wake.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from typing import Protocol

from vfc.sitl import Simulation

log = logging.getLogger("vfc")

WAKE_PERIOD = 0.05   # s of wall time between the wakes of a paced loop that nothing wakes sooner
IDLE_LIMIT = 0.25    # s of wall time at most in one sleep (at a low speedup a stop request is seen within it)


class Pacer:
    """Keeps simulated time = speedup x wall time (absolute deadlines, so nothing drifts) on ``clock`` [s]."""

    def __init__(self, speedup: float, clock: Callable[[], float] = time.monotonic) -> None:
        self.speedup = speedup
        self.clock = clock
        self._t0_wall = clock()
        self._t0_sim = 0.0

    def restart(self, sim_time: float) -> None:
        """Re-anchor at ``sim_time`` now (after a pause)."""
        self._t0_wall = self.clock()
        self._t0_sim = sim_time

    def wait(self, sim_time: float) -> float:
        """Seconds of wall time still to wait before ``sim_time`` is due (0 when late or unpaced)."""
        if not math.isfinite(self.speedup):
            return 0.0
        due = self._t0_wall + (sim_time - self._t0_sim) / self.speedup
        return max(0.0, due - self.clock())

    def next_wake(self, sim_time: float, period: float = WAKE_PERIOD) -> float:
        """Seconds of wall time to sleep before stepping again: until the tick ``period`` seconds of wall time
        after ``sim_time`` is due (0 when unpaced)."""
        if not math.isfinite(self.speedup):
            return 0.0
        return self.wait(sim_time + period * self.speedup)

    def real_time_factor(self, sim_time: float) -> float:
        """Simulated seconds per wall second since the anchor."""
        wall = self.clock() - self._t0_wall
        return (sim_time - self._t0_sim) / wall if wall > 0 else 0.0


class Stepped(Protocol):
    """What the paced loop steps: a ``Simulation``, or a swarm's loop (``vfc.app.swarm``)."""

    @property
    def time(self) -> float: ...

    def step(self) -> None: ...


def run_paced(sim: Stepped, pacer: Pacer, stop: Callable[[], bool],
              idle: Callable[[float], None] = time.sleep, on_second: Callable[[], None] | None = None,
              wake_period: Callable[[], float] = lambda: WAKE_PERIOD) -> None:
    """Step ``sim`` (a ``Stepped``) paced by ``pacer`` until ``stop()``: every due tick at once, then
    ``idle(seconds)`` (which may return early) until the tick ``wake_period()`` seconds of wall time later is
    due (module docstring)."""
    next_second = math.floor(sim.time) + 1.0
    while not stop():
        if pacer.wait(sim.time) > 0.0:
            idle(min(pacer.next_wake(sim.time, wake_period()), IDLE_LIMIT))
            continue
        sim.step()
        if on_second is not None and sim.time >= next_second:
            next_second += 1.0
            on_second()


def status_line(sim: Simulation, rtf: float) -> str:
    """One line of live status: mode, armed, altitude, speed, mission item, real-time factor."""
    s = sim.vehicle.status()
    speed = math.hypot(s.velocity[0], s.velocity[1])
    item = f"{s.mission_current + 1}/{s.mission_count}" if s.mission_count else "-"
    armed = "ARMED" if s.armed else "disarmed"
    return (f"t {s.time:7.1f} s  {s.mode.value:9s} {armed:8s} alt {s.position[2] - s.home_local[2]:6.1f} m  "
            f"speed {speed:4.1f} m/s  item {item:7s} x{rtf:6.1f}")
