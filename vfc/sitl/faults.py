"""Faults at a simulated time: ``gps@30``, ``baro@12.5``, ``motor2@40`` (``motor2@40:0.6`` for a weak motor).

A fault is the same SIM_* parameter change a ground station could make (``SIM_GPS_DISABLE``,
``SIM_BARO_DISABLE``, ``SIM_ENGINE_FAIL`` + ``SIM_ENGINE_MUL``, as ArduPilot SITL names them), made by the
simulation itself after the first tick at or past the fault's time (simulated seconds since boot, the
clock of the log and of ``vfc fly``'s progress line). The change takes effect on the next tick, so the same
faults and seed give the same flight, bit for bit.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

_FAULT = re.compile(r"^(gps|baro|motor([0-3]))@([^:]+)(?::(.+))?$")


class FaultSpecError(ValueError):
    """A fault text that does not parse; the message names the text and what is wrong."""


@dataclass(frozen=True)
class Fault:
    """One scheduled fault: what fails (``gps``, ``baro``, ``motor``), when, and for a motor which and how much
    thrust it keeps (0 = none)."""

    kind: str
    time_s: float
    motor: int = -1
    thrust: float = 0.0

    def params(self) -> dict[str, float]:
        """The SIM_* parameter values that make the fault."""
        if self.kind == "gps":
            return {"SIM_GPS_DISABLE": 1}
        if self.kind == "baro":
            return {"SIM_BARO_DISABLE": 1}
        return {"SIM_ENGINE_FAIL": self.motor, "SIM_ENGINE_MUL": self.thrust}

    def __str__(self) -> str:
        name = f"motor{self.motor}" if self.kind == "motor" else self.kind
        extra = f":{_short(self.thrust)}" if self.kind == "motor" and self.thrust != 0.0 else ""
        return f"{name}@{_short(self.time_s)}{extra}"


def _short(value: float) -> str:
    """The exact value, without a trailing ``.0`` (``30.0`` -> ``30``, ``0.1`` -> ``0.1``)."""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def parse_fault(text: str) -> Fault:
    """``gps@T``, ``baro@T`` or ``motorN@T[:THRUST]`` (N 0..3 as SIM_ENGINE_FAIL, T simulated seconds >= 0,
    THRUST the fraction of thrust the motor keeps, 0..1, default 0)."""
    found = _FAULT.match(text.strip())
    if not found:
        raise FaultSpecError(f"--fault: {text!r} is not gps@T, baro@T or motorN@T[:THRUST] (N 0..3)")
    try:
        when = float(found.group(3))
    except ValueError:
        raise FaultSpecError(f"--fault: time {found.group(3)!r} in {text!r} is not a number") from None
    if not (math.isfinite(when) and when >= 0):
        raise FaultSpecError(f"--fault: time {found.group(3)!r} in {text!r} must be >= 0 simulated seconds")
    if found.group(2) is None:
        if found.group(4) is not None:
            raise FaultSpecError(f"--fault: {text!r}: only a motor fault takes :THRUST")
        return Fault(found.group(1), when)
    thrust = 0.0
    if found.group(4) is not None:
        try:
            thrust = float(found.group(4))
        except ValueError:
            raise FaultSpecError(f"--fault: thrust {found.group(4)!r} in {text!r} is not a number") from None
        if not 0.0 <= thrust <= 1.0:
            raise FaultSpecError(f"--fault: thrust {found.group(4)!r} in {text!r} outside [0, 1]")
    return Fault("motor", when, motor=int(found.group(2)), thrust=thrust)


class FaultSchedule:
    """A simulation observer that sets each fault's SIM_* parameters after the first tick at or past its
    time (``sim.observers.append(FaultSchedule(faults))``)."""

    def __init__(self, faults) -> None:
        self.pending = sorted(faults, key=lambda f: f.time_s)
        self.fired: list[tuple[float, Fault]] = []

    def __call__(self, sim) -> None:
        while self.pending and sim.time >= self.pending[0].time_s:
            fault = self.pending.pop(0)
            for name, value in fault.params().items():
                sim.params.set(name, value)
            self.fired.append((sim.time, fault))
