"""Simulated time paced to wall time: ``Pacer`` (absolute deadlines) and the stepping loop."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable

from vfc.sitl import Simulation

log = logging.getLogger("vfc")



class Pacer:
    """Keeps simulated time = speedup x wall time (absolute deadlines, so nothing drifts)."""

    def __init__(self, speedup: float) -> None:
        self.speedup = speedup
        self._t0_wall = time.monotonic()
        self._t0_sim = 0.0

    def restart(self, sim_time: float) -> None:
        """Re-anchor at ``sim_time`` now (after a pause)."""
        self._t0_wall = time.monotonic()
        self._t0_sim = sim_time

    def wait(self, sim_time: float) -> float:
        """Seconds of wall time still to wait before ``sim_time`` is due (0 when late or unpaced)."""
        if not math.isfinite(self.speedup):
            return 0.0
        due = self._t0_wall + (sim_time - self._t0_sim) / self.speedup
        return max(0.0, due - time.monotonic())

    def real_time_factor(self, sim_time: float) -> float:
        """Simulated seconds per wall second since the anchor."""
        wall = time.monotonic() - self._t0_wall
        return (sim_time - self._t0_sim) / wall if wall > 0 else 0.0


def run_paced(sim: Simulation, pacer: Pacer, stop: Callable[[], bool],
              idle: Callable[[float], None] = time.sleep, on_second: Callable[[], None] | None = None) -> None:
    """Step ``sim`` paced by ``pacer`` until ``stop()``; ``idle(seconds)`` waits (a socket poll later)."""
    next_second = math.floor(sim.time) + 1.0
    while not stop():
        delay = pacer.wait(sim.time)
        if delay > 0.0005:
            idle(min(delay, 0.05))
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
