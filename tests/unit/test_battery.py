"""LiPo battery: resting voltage curve, sag under load, coulomb counting at hover, fault injection."""

from __future__ import annotations

import dataclasses
import itertools
import math

import pytest

from sim import airframes
from sim.battery import LIPO_CELL_CURVE, Battery, BatteryConfig, cell_voltage

AF = airframes.get("luukkonen2011")
W_HOVER = AF.hover_rotor_speed(9.80665)
HOVER = (W_HOVER,) * 4
KM = AF.torque_coefficient
DT = 1.0 / 400.0


def _hover_power(cfg: BatteryConfig) -> float:
    """Electrical power of the four rotors at hover [W]: torque times speed over efficiency."""
    return 4 * KM * W_HOVER**3 / cfg.efficiency


def test_full_pack():
    """A full 3S pack rests at 3 x 4.20 V = 12.6 V (1e-12), draws nothing and reports 100%."""
    bat = Battery(BatteryConfig(cells=3))
    assert bat.voltage == pytest.approx(12.6, abs=1e-12)
    assert bat.cell_voltage == pytest.approx(4.2, abs=1e-12)
    assert bat.current == 0.0 and bat.consumed_mah == 0.0 and bat.remaining_percent == 100.0
    assert Battery(BatteryConfig(cells=6)).voltage == pytest.approx(25.2, abs=1e-12)


def test_cell_curve_runs_from_4v2_to_3v3_and_interpolates():
    """Curve ends 4.20 V (full) and 3.27 V (empty), non-decreasing; 50% is the table's 3.84 V; half-way
    between two rows is their mean (1e-12)."""
    assert cell_voltage(LIPO_CELL_CURVE, 1.0) == 4.2 and cell_voltage(LIPO_CELL_CURVE, 0.0) == 3.27
    assert cell_voltage(LIPO_CELL_CURVE, 0.5) == pytest.approx(3.84, abs=1e-12)
    assert cell_voltage(LIPO_CELL_CURVE, 0.975) == pytest.approx((4.15 + 4.20) / 2, abs=1e-12)
    assert cell_voltage(LIPO_CELL_CURVE, -0.1) == 3.27 and cell_voltage(LIPO_CELL_CURVE, 1.5) == 4.2
    values = [cell_voltage(LIPO_CELL_CURVE, k / 1000) for k in range(1001)]
    assert all(b >= a for a, b in itertools.pairwise(values))


def test_hover_current_and_discharge_rate_on_a_flat_curve():
    """Ideal source (R = 0, flat 3.7 V cells): hover current = P / V + avionics exactly (1e-9), and after
    60 s at 400 Hz the pack has given I x 60 s / 3.6 mAh (relative 1e-9)."""
    cfg = BatteryConfig(cells=3, internal_resistance=0.0, cell_curve=(3.7, 3.7))
    bat = Battery(cfg)
    for _ in range(24000):
        bat.step(HOVER, KM, DT)
    expected = _hover_power(cfg) / (3 * 3.7) + cfg.avionics_current
    assert bat.current == pytest.approx(expected, rel=1e-9)
    assert bat.consumed_mah == pytest.approx(expected * 60.0 / 3.6, rel=1e-9)
    assert bat.remaining_percent == pytest.approx(100.0 * (1 - bat.consumed_mah / cfg.capacity_mah),
                                                  rel=1e-12)


def test_hover_discharge_with_the_default_pack():
    """Default 3S 2200 mAh pack, Luukkonen hover (109 W mechanical): the current is 12 to 16 A; the charge
    drawn in 60 s is the integral of the reported current (1e-9) and within 3% of the starting current x 60 s;
    about 9 to 11 minutes of hover to empty."""
    bat = Battery(BatteryConfig())
    bat.step(HOVER, KM, 0.0)
    start_current = bat.current
    assert 12.0 < start_current < 16.0
    integral = 0.0
    for _ in range(24000):
        bat.step(HOVER, KM, DT)
        integral += bat.current * DT / 3.6
    assert bat.consumed_mah == pytest.approx(integral, rel=1e-9)
    assert bat.consumed_mah == pytest.approx(start_current * 60.0 / 3.6, rel=0.03)
    minutes_to_empty = BatteryConfig().capacity_mah / bat.consumed_mah   # consumed_mah is one minute's
    assert 9.0 < minutes_to_empty < 11.0


def test_voltage_sags_with_current_and_conserves_power():
    """Under hover load V = Voc - I R (1e-12) below Voc; the ESCs get their power, V (I - I_avionics) = P
    (1e-5: the current is solved at the start of the step, the voltage read at its end); more resistance sags
    more; the voltage recovers when the load stops."""
    cfg = BatteryConfig()
    bat = Battery(cfg)
    bat.step(HOVER, KM, DT)
    assert bat.voltage == pytest.approx(bat.open_circuit_voltage - bat.current * cfg.internal_resistance,
                                        abs=1e-12)
    assert bat.voltage < bat.open_circuit_voltage - 0.3
    assert bat.voltage * (bat.current - cfg.avionics_current) == pytest.approx(_hover_power(cfg), rel=1e-5)
    healthy = bat.voltage
    bat.extra_resistance = 0.1
    bat.step(HOVER, KM, DT)
    assert bat.voltage < healthy - 1.0
    assert bat.voltage * (bat.current - cfg.avionics_current) == pytest.approx(_hover_power(cfg), rel=1e-5)
    bat.step((0.0,) * 4, KM, DT)
    assert bat.current == cfg.avionics_current
    assert bat.voltage == pytest.approx(bat.open_circuit_voltage - cfg.avionics_current * bat.resistance,
                                        abs=1e-12)


def test_more_power_than_the_pack_can_give_collapses_to_half_voltage():
    """Beyond the maximum power Voc^2 / 4R the terminal voltage collapses to half the source (1e-6)."""
    cfg = BatteryConfig(avionics_current=0.0)
    bat = Battery(cfg)
    bat.extra_resistance = 5.0
    bat.step(HOVER, KM, DT)
    assert bat.voltage == pytest.approx(bat.open_circuit_voltage / 2, rel=1e-6)


def test_voltage_falls_as_the_pack_discharges():
    """Hovering a 500 mAh pack to empty: remaining % and resting voltage never rise, the resting voltage
    ends at 3 x 3.27 V, remaining at 0%, and the loaded voltage is always below the resting voltage."""
    bat = Battery(BatteryConfig(capacity_mah=500.0))
    last_soc, last_voc = 1.0, bat.open_circuit_voltage
    while bat.remaining_percent > 0.0:
        bat.step(HOVER, KM, 0.1)
        assert bat.state_of_charge <= last_soc and bat.open_circuit_voltage <= last_voc + 1e-12
        assert bat.voltage < bat.open_circuit_voltage
        last_soc, last_voc = bat.state_of_charge, bat.open_circuit_voltage
    assert bat.open_circuit_voltage == pytest.approx(3 * 3.27, abs=1e-12)
    assert bat.consumed_mah >= 500.0


def test_start_low():
    """set_state_of_charge(0.3) reads 30% at the curve's 3 x 3.77 V (1e-12) and then drains from there."""
    bat = Battery(BatteryConfig(), state_of_charge=0.3)
    assert bat.remaining_percent == pytest.approx(30.0, abs=1e-12)
    assert bat.voltage == pytest.approx(3 * 3.77, abs=1e-12)
    bat.step(HOVER, KM, 1.0)
    assert bat.remaining_percent == pytest.approx(30.0 - 100 * bat.consumed_mah / 2200.0, abs=1e-12)


def test_capacity_fault():
    """A pack holding half its rated capacity: the charge already drawn counts double at once (1e-12), the
    consumed counter is untouched, and it then drains twice as fast per mAh."""
    bat = Battery(BatteryConfig())
    for _ in range(4000):
        bat.step(HOVER, KM, DT)
    drawn, used = 1.0 - bat.state_of_charge, bat.consumed_mah
    bat.capacity_scale = 0.5
    assert bat.state_of_charge == pytest.approx(1.0 - 2.0 * drawn, abs=1e-12)
    assert bat.consumed_mah == used
    bat.step(HOVER, KM, 1.0)
    assert bat.state_of_charge == pytest.approx(1.0 - 2.0 * bat.consumed_mah / 2200.0, abs=1e-12)


@pytest.mark.parametrize(("change", "word"), [
    ({"cells": 0}, "cells"), ({"cells": 2.0}, "cells"), ({"capacity_mah": 0.0}, "capacity_mah"),
    ({"internal_resistance": -0.01}, "internal_resistance"), ({"efficiency": 1.2}, "efficiency"),
    ({"avionics_current": math.nan}, "avionics_current"), ({"cell_curve": (4.2, 3.7)}, "cell_curve")])
def test_bad_config_is_rejected(change, word):
    """Invalid configuration raises ValueError naming the field."""
    with pytest.raises(ValueError, match=word):
        dataclasses.replace(BatteryConfig(), **change)


def test_bad_runtime_input_is_rejected():
    """Negative dt, a negative torque coefficient, a state of charge outside [0, 1] and invalid fault values
    raise ValueError naming them."""
    bat = Battery(BatteryConfig())
    with pytest.raises(ValueError, match="dt"):
        bat.step(HOVER, KM, -0.1)
    with pytest.raises(ValueError, match="torque_coefficient"):
        bat.step(HOVER, -KM, DT)
    with pytest.raises(ValueError, match="state_of_charge"):
        bat.set_state_of_charge(1.1)
    with pytest.raises(ValueError, match="extra_resistance"):
        bat.extra_resistance = -1.0
    with pytest.raises(ValueError, match="capacity_scale"):
        bat.capacity_scale = 0.0


# --- the compiled step (sim._kernel.battery_step) ---------------------------------------------------------
def test_compiled_battery_step_is_the_python_step_exactly():
    """2000 random packs, states of charge, faults, rotor speeds and steps (the sag past the pack's maximum
    power included): the compiled step's current and charge drawn equal the Python's (==, no tolerance)."""
    import numpy as np

    from sim import battery

    if battery._ckernel is None:
        pytest.skip("sim._kernel is not built")
    rng = np.random.default_rng(15)
    collapsed = 0
    for i in range(2000):
        config = BatteryConfig(cells=int(rng.integers(1, 7)), capacity_mah=float(rng.uniform(100, 20000)),
                               internal_resistance=float(rng.choice([0.0, rng.uniform(0, 0.5)])),
                               efficiency=float(rng.uniform(0.3, 1.0)), avionics_current=float(rng.uniform(0, 2)))
        soc = float(rng.uniform(0, 1))
        fast, slow = Battery(config, soc), Battery(config, soc)
        slow.use_fastpath = False
        extra = float(rng.choice([0.0, 0.3])) if i % 2 else 0.0
        for b in (fast, slow):
            b.extra_resistance = extra
            b.capacity_scale = 0.5 if i % 5 == 0 else 1.0
        speeds = tuple(float(w) for w in rng.uniform(0, 2500, 4))
        tc, dt = float(rng.uniform(0, 3e-7)), float(rng.uniform(0, 5))
        for _ in range(3):
            assert battery._ckernel.battery_step(fast, speeds, tc, dt) is True
            fast._current, fast._consumed_mah = slow.current, slow.consumed_mah   # undo: compare via step()
            fast.step(speeds, tc, dt)
            slow.step(speeds, tc, dt)
            assert (fast.current, fast.consumed_mah, fast.voltage) == (slow.current, slow.consumed_mah,
                                                                        slow.voltage), i
        collapsed += slow.voltage < 0.55 * config.cells * config.cell_curve[0]
    assert collapsed > 10   # some packs were driven past their maximum power


def test_compiled_battery_step_declines_what_it_cannot_take():
    """A NaN rotor speed: the compiled step returns None and changes nothing (the Python step then runs)."""
    from sim import battery

    if battery._ckernel is None:
        pytest.skip("sim._kernel is not built")
    bat = Battery(BatteryConfig())
    before = (bat.current, bat.consumed_mah)
    assert battery._ckernel.battery_step(bat, (float("nan"), 0.0, 0.0, 0.0), 1e-7, 0.02) is None
    assert (bat.current, bat.consumed_mah) == before
