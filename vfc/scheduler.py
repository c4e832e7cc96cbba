"""Fixed-rate scheduling over the simulated clock.

Simulated time is an integer tick count at the base rate (the physics rate); seconds = tick / base rate,
so nothing drifts. Each task runs every N ticks, N = base rate / task rate, which must be a whole number.
The schedule is precomputed as one cycle of task lists, so the per-tick cost is one list lookup.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import reduce

from sim.sensors import rate_divisor


@dataclass(frozen=True, slots=True)
class Task:
    """A periodic task: its name, rate [Hz], period in ticks, and the function called with the tick."""

    name: str
    rate: float
    period: int
    fn: Callable[[int], None]


def ticks_per_run(name: str, rate: float, base_rate: float) -> int:
    """The whole number of base ticks between runs of a task at ``rate``; ValueError if it is not whole."""
    if not (math.isfinite(rate) and rate > 0):
        raise ValueError(f"task {name!r}: rate must be a finite number > 0 Hz, got {rate}")
    return rate_divisor(f"task {name!r}", rate, base_rate)


class Scheduler:
    """A table of tasks and their rates over one integer tick clock (see the module docstring)."""

    def __init__(self, base_rate: float, step: int = 1) -> None:
        """``step``: the scheduler is advanced ``step`` base ticks at a time (every task period must be a
        multiple of it)."""
        if not (math.isfinite(base_rate) and base_rate > 0):
            raise ValueError(f"base rate must be a finite number > 0 Hz, got {base_rate}")
        self.base_rate = float(base_rate)
        self.step = step
        self.tasks: list[Task] = []
        self._cycle: list[tuple[Callable[[int], None], ...]] = []
        self._cycle_len = 1
        self.version = 0   # counts the changes of the table (a cached view of it compares this)

    def add(self, name: str, rate: float, fn: Callable[[int], None]) -> Task:
        """Add a task; tasks due at the same tick run in the order they were added."""
        period = ticks_per_run(name, rate, self.base_rate)
        if period % self.step:
            raise ValueError(f"task {name!r}: {rate:g} Hz is not a whole number of controller ticks")
        task = Task(name, rate, period, fn)
        self.tasks.append(task)
        self._build()
        return task

    def remove(self, task: object) -> None:
        """Take a task out of the table (a log closing, say)."""
        if task in self.tasks:
            self.tasks.remove(task)
            self._build()

    def _build(self) -> None:
        periods = [t.period // self.step for t in self.tasks]
        n = reduce(lambda a, b: a * b // math.gcd(a, b), periods, 1)
        self._cycle_len = n
        self._cycle = [tuple(t.fn for t, p in zip(self.tasks, periods) if k % p == 0) for k in range(n)]
        self.version += 1

    @property
    def cycle_ticks(self) -> int:
        """Base ticks after which the pattern of due tasks repeats."""
        return self._cycle_len * self.step

    def due(self, tick: int) -> tuple[Callable[[int], None], ...]:
        """The functions due at ``tick`` (a multiple of ``step``), in the order ``run`` calls them."""
        return self._cycle[(tick // self.step) % self._cycle_len]

    def run(self, tick: int) -> None:
        """Run the tasks due at ``tick`` (a multiple of ``step``)."""
        for fn in self._cycle[(tick // self.step) % self._cycle_len]:
            fn(tick)
