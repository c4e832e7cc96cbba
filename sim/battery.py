"""A LiPo battery pack: resting voltage from state of charge, sag from internal resistance, coulomb counting.

    >>> from sim.battery import Battery, BatteryConfig
    >>> bat = Battery(BatteryConfig(cells=3, capacity_mah=2200.0))
    >>> round(bat.voltage, 2), bat.remaining_percent
    (12.6, 100.0)
    >>> bat.step((620.6,) * 4, 1.14e-7, 60.0)   # a minute of Luukkonen hover
    >>> 12.0 < bat.current < 16.0, 95.0 > bat.remaining_percent > 85.0
    (True, True)

Models:
- Equivalent circuit: the internal-resistance ("Rint") model, an ideal source Voc(SoC) in series with a
  resistance, V = Voc(SoC) - I R (He, Xiong & Fan 2011, "Evaluation of lithium-ion battery equivalent
  circuit models for state of charge estimation", Energies 4(4), 582-598, sec. 2.1), as ArduPilot's SITL
  battery (libraries/SITL/SIM_Battery.cpp) does. No polarisation (RC) branch: the voltage recovers at once
  when the load drops.
- Resting voltage: a per-cell LiPo curve, 4.20 V full to 3.27 V empty, tabulated every 5% of charge and
  linearly interpolated: the resting-voltage chart in common use in the RC hobby, the same shape as
  ArduPilot SITL's table (a steep first 10%, a long plateau near 3.8 V, a knee below 10%).
- Load: electrical power = mechanical rotor power / efficiency + avionics. The rotor's mechanical power is
  its drag torque times its speed, tau_i w_i = k_M w_i^3 (Luukkonen eq. (6): tau_Mi = b w_i^2). With the
  terminal voltage V = Voc - I R, the power P = V I gives I = (Voc - sqrt(Voc^2 - 4 R P)) / (2 R); above
  the pack's maximum power Voc^2 / (4 R) the current stays at Voc / (2 R) (the voltage collapses to half).
- State of charge by coulomb counting: SoC = 1 - drawn charge / capacity.
Fault injection: ``extra_resistance`` (a sagging, cold or damaged pack) and ``capacity_scale`` (a pack with
less charge than it claims) can be set at any time.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from types import ModuleType

_ckernel: ModuleType | None
try:  # the compiled step is optional (sim._kernel, built by setup.py when a C compiler is present)
    from sim import _kernel as _ckernel
except ImportError:  # pragma: no cover - exercised on machines without a compiler
    _ckernel = None

# Resting (open-circuit) voltage of one LiPo cell [V] at 0%, 5%, ..., 100% state of charge.
LIPO_CELL_CURVE: tuple[float, ...] = (
    3.27, 3.61, 3.69, 3.71, 3.73, 3.75, 3.77, 3.79, 3.80, 3.82, 3.84,
    3.85, 3.87, 3.91, 3.95, 3.98, 4.02, 4.08, 4.11, 4.15, 4.20,
)


def _check_finite(name: str, value: float, low: float, low_open: bool = False,
                  high: float = math.inf) -> None:
    """ValueError naming ``name`` unless ``value`` is finite and within [low, high] ((low, high] if open)."""
    ok = math.isfinite(value) and (value > low if low_open else value >= low) and value <= high
    if not ok:
        lo = "(" if low_open else "["
        hi = f"{high:g}]" if math.isfinite(high) else "inf)"
        raise ValueError(f"{name} must be a finite number within {lo}{low:g}, {hi}, got {value}")


@dataclass(frozen=True, slots=True)
class BatteryConfig:
    """A battery pack and its load (defaults: a 3S 2200 mAh pack, the usual size for a 0.5 kg quad).

    Attributes:
        cells: cells in series.
        capacity_mah: rated capacity [mAh].
        internal_resistance: the whole pack's internal resistance [ohm] (3 cells of about 8 mOhm each plus
            wiring and connector: 30 mOhm).
        efficiency: motor and ESC efficiency, mechanical power over electrical power [-] (brushless
            outrunner about 0.8 times ESC about 0.9).
        avionics_current: constant draw of the flight controller, receiver, GPS and telemetry [A].
        cell_curve: resting cell voltage [V] at evenly spaced states of charge from 0% to 100%
            (non-decreasing, at least 2 points).
    """

    cells: int = 3
    capacity_mah: float = 2200.0
    internal_resistance: float = 0.03
    efficiency: float = 0.7
    avionics_current: float = 0.3
    cell_curve: tuple[float, ...] = LIPO_CELL_CURVE

    def __post_init__(self) -> None:
        if isinstance(self.cells, bool) or not isinstance(self.cells, int) or self.cells < 1:
            raise ValueError(f"BatteryConfig.cells must be an integer >= 1, got {self.cells!r}")
        _check_finite("BatteryConfig.capacity_mah", self.capacity_mah, low=0.0, low_open=True)
        _check_finite("BatteryConfig.internal_resistance", self.internal_resistance, low=0.0)
        _check_finite("BatteryConfig.efficiency", self.efficiency, low=0.0, low_open=True, high=1.0)
        _check_finite("BatteryConfig.avionics_current", self.avionics_current, low=0.0)
        curve = self.cell_curve
        if len(curve) < 2 or not all(math.isfinite(v) and v > 0.0 for v in curve) \
                or any(b < a for a, b in itertools.pairwise(curve)):
            raise ValueError("BatteryConfig.cell_curve must be at least 2 positive, non-decreasing voltages, "
                             f"got {curve!r}")

    @property
    def full_voltage(self) -> float:
        """Resting voltage of the full pack [V]."""
        return self.cells * self.cell_curve[-1]


def cell_energy_wh_per_ah(curve: Sequence[float], soc: float) -> float:
    """Energy one cell holds at state of charge ``soc`` per amp-hour of capacity [Wh/Ah]: the integral of
    its resting voltage from empty to ``soc`` (exact for the piecewise-linear table)."""
    soc = min(max(soc, 0.0), 1.0)
    step = 1.0 / (len(curve) - 1)
    total = 0.0
    for i in range(len(curve) - 1):
        lo = i * step
        if soc <= lo:
            break
        hi = min(soc, lo + step)
        total += (hi - lo) * (cell_voltage(curve, lo) + cell_voltage(curve, hi)) / 2.0
    return total


def cell_voltage(curve: Sequence[float], soc: float) -> float:
    """Resting voltage of one cell [V] at state of charge ``soc`` (clamped to [0, 1]), linear in the table."""
    x = min(max(soc, 0.0), 1.0) * (len(curve) - 1)
    i = min(int(x), len(curve) - 2)
    return curve[i] + (x - i) * (curve[i + 1] - curve[i])


class Battery:
    """The pack's state: charge drawn, current and terminal voltage, advanced by ``step``.

    Args:
        config: the pack.
        state_of_charge: initial state of charge, 0..1 (e.g. 0.3 to start a failsafe test low).
    """

    def __init__(self, config: BatteryConfig, state_of_charge: float = 1.0) -> None:
        self.config = config
        self._extra_resistance = 0.0
        self._capacity_scale = 1.0
        self._consumed_mah = 0.0
        self._current = 0.0
        self._initial_drawn_mah = 0.0   # charge already missing when counting began [mAh]
        self.use_fastpath = True   # False: ``step`` runs in Python only (the reference)
        self.set_state_of_charge(state_of_charge)

    # --- fault injection and set-up ---------------------------------------------------------------------
    def set_state_of_charge(self, soc: float) -> None:
        """Set the charge left, 0..1 of the (scaled) capacity; the consumed-mAh counter is kept."""
        _check_finite("state_of_charge", soc, low=0.0, high=1.0)
        self._initial_drawn_mah = (1.0 - soc) * self._capacity() - self._consumed_mah

    @property
    def extra_resistance(self) -> float:
        """Resistance added to the pack's internal resistance [ohm] (fault injection; 0 = healthy)."""
        return self._extra_resistance

    @extra_resistance.setter
    def extra_resistance(self, ohm: float) -> None:
        _check_finite("extra_resistance", ohm, low=0.0)
        self._extra_resistance = float(ohm)

    @property
    def capacity_scale(self) -> float:
        """Fraction of the rated capacity the pack really holds (fault injection; 1 = healthy).

        The charge already drawn counts against the smaller capacity at once (a failing cell, an aged pack).
        """
        return self._capacity_scale

    @capacity_scale.setter
    def capacity_scale(self, scale: float) -> None:
        _check_finite("capacity_scale", scale, low=0.0, low_open=True, high=1.0)
        self._capacity_scale = float(scale)

    # --- dynamics ---------------------------------------------------------------------------------------
    def _capacity(self) -> float:
        return self.config.capacity_mah * self._capacity_scale

    def step(self, rotor_speeds: Sequence[float], torque_coefficient: float, dt: float) -> None:
        """Draw the current of the rotors at ``rotor_speeds`` [rad/s] and the avionics for ``dt`` seconds.

        Rotor power sum k_M w^3 [W] (``torque_coefficient`` k_M [N m/(rad/s)^2], Luukkonen eq. (6)) over the
        efficiency is what the ESCs take at the terminals; the avionics add a constant current. The current
        follows from the Rint model (module doc) and is counted into the charge drawn.

        With ``sim._kernel`` built and ``use_fastpath``, the same step in C in the same operation order
        (``battery_step``: the same numbers, tests/unit/test_battery.py); it declines (the Python below runs)
        for a number that is not finite.
        """
        if not (0.0 <= dt < math.inf and 0.0 <= torque_coefficient < math.inf):   # the checks' fast test
            _check_finite("dt", dt, low=0.0)
            _check_finite("torque_coefficient", torque_coefficient, low=0.0)
        if _ckernel is not None and self.use_fastpath and _ckernel.battery_step(self, rotor_speeds,
                                                                                 torque_coefficient, dt):
            return
        cube_sum = 0.0
        for w in rotor_speeds:
            cube_sum += abs(w) ** 3
        c = self.config
        power = torque_coefficient * cube_sum / c.efficiency
        r = c.internal_resistance + self._extra_resistance   # self.resistance, inlined (once per 20 ms)
        # The ESCs see the source Voc - I_avionics R behind R: solve V I = P for their current. Voc is
        # self.open_circuit_voltage at self.state_of_charge, inlined.
        drawn = (self._initial_drawn_mah + self._consumed_mah) / (c.capacity_mah * self._capacity_scale)
        soc = min(max(1.0 - drawn, 0.0), 1.0)
        v_src = c.cells * cell_voltage(c.cell_curve, soc) - c.avionics_current * r
        if power <= 0.0 or v_src <= 0.0:
            motor = 0.0
        elif r <= 0.0:
            motor = power / v_src
        else:
            disc = v_src * v_src - 4.0 * r * power
            motor = v_src / (2.0 * r) if disc <= 0.0 else (v_src - math.sqrt(disc)) / (2.0 * r)
        self._current = motor + c.avionics_current
        self._consumed_mah += self._current * dt / 3.6   # A s -> mAh

    # --- read-only state --------------------------------------------------------------------------------
    @property
    def state_of_charge(self) -> float:
        """Charge left as a fraction of the (scaled) capacity, 0..1."""
        return min(max(1.0 - (self._initial_drawn_mah + self._consumed_mah) / self._capacity(), 0.0), 1.0)

    @property
    def remaining_percent(self) -> float:
        """Charge left [%], 0..100."""
        return 100.0 * self.state_of_charge

    @property
    def consumed_mah(self) -> float:
        """Charge drawn since the battery was created [mAh]."""
        return self._consumed_mah

    @property
    def current(self) -> float:
        """Current drawn during the last step [A] (solved at the state of charge the step began with)."""
        return self._current

    @property
    def resistance(self) -> float:
        """Total internal resistance now, pack plus injected [ohm]."""
        return self.config.internal_resistance + self._extra_resistance

    @property
    def open_circuit_voltage(self) -> float:
        """Resting voltage of the pack at the present state of charge [V]."""
        c = self.config
        return c.cells * cell_voltage(c.cell_curve, self.state_of_charge)

    @property
    def voltage(self) -> float:
        """Terminal voltage under the last step's current [V]: V = Voc(SoC) - I R."""
        return self.open_circuit_voltage - self._current * self.resistance

    @property
    def stored_energy_wh(self) -> float:
        """Energy left in the cells [Wh]: the resting voltage integrated over the charge left. What the pack
        has delivered since is the fall of this figure (the terminals get that less the I^2 R loss)."""
        c = self.config
        return c.cells * self._capacity() / 1000.0 * cell_energy_wh_per_ah(c.cell_curve, self.state_of_charge)

    @property
    def cell_voltage(self) -> float:
        """Terminal voltage per cell [V]."""
        return self.voltage / self.config.cells


@dataclass(frozen=True, slots=True)
class HoverEndurance:
    """How long a full pack keeps rotors at a steady speed (``hover_endurance``).

    Attributes:
        seconds: from full until the terminal voltage under load first falls below the cut-off [s].
        rotor_power_w: mechanical power of all rotors, sum k_M w^3 [W].
        pack_power_w: electrical power at the terminals at the start (rotors / efficiency + avionics) [W].
        current_a: current at the start [A].
        energy_wh: energy stored in the full pack [Wh].
    """

    seconds: float
    rotor_power_w: float
    pack_power_w: float
    current_a: float
    energy_wh: float


def hover_endurance(config: BatteryConfig, rotor_speeds: Sequence[float], torque_coefficient: float,
                    cutoff_voltage: float, dt: float = 1.0) -> HoverEndurance:
    """Run a full ``Battery`` at constant ``rotor_speeds`` [rad/s] in steps of ``dt`` seconds until its
    terminal voltage falls below ``cutoff_voltage`` [V] (e.g. the low-battery failsafe's) or it is empty."""
    bat = Battery(config)
    energy = bat.stored_energy_wh
    bat.step(rotor_speeds, torque_coefficient, 0.0)
    current, volts = bat.current, bat.voltage
    t = 0.0
    while bat.voltage >= cutoff_voltage and bat.state_of_charge > 0.0 and t < 86400.0:
        bat.step(rotor_speeds, torque_coefficient, dt)
        t += dt
    rotor = torque_coefficient * sum(abs(w) ** 3 for w in rotor_speeds)
    return HoverEndurance(seconds=t, rotor_power_w=rotor, pack_power_w=volts * current, current_a=current,
                          energy_wh=energy)
