"""ArduCopter's RC mode switch, ARMING_CHECK bits, BATT_MONITOR and DO_PAUSE_CONTINUE semantics, on the
simulated vehicle (simulated time: the 200 ms debounce is exact). Each test states ArduCopter's behaviour and
the source it comes from.
"""

from __future__ import annotations

import math

from vfc.types import Mode, Result

# FLTMODE1..6 as ArduCopter mode numbers: LOITER, ALT_HOLD, GUIDED, BRAKE, POSHOLD, RTL (all fly with the
# throttle stick centred).
FLTMODES = {"FLTMODE1": 5, "FLTMODE2": 2, "FLTMODE3": 4, "FLTMODE4": 17, "FLTMODE5": 16, "FLTMODE6": 6}
BANDS = ((1100, Mode.LOITER), (1300, Mode.ALT_HOLD), (1425, Mode.GUIDED), (1555, Mode.BRAKE),
         (1685, Mode.POSHOLD), (1900, Mode.RTL))


def _rc(f, ch5: int) -> None:
    """An RC override: sticks centred, throttle mid, channel 5 at ``ch5``."""
    r = f.vehicle.set_rc_channels([1500, 1500, 1500, 1500, ch5])
    assert r.ok, r.reason


def test_mode_switch_debounce_is_arducopters(kit):
    """libraries/RC_Channel/RC_Channel.cpp ``debounce_completed``: a new switch position acts once it has held
    200 ms (SWITCH_DEBOUNCE_TIME_MS); a 100 ms glitch into another band changes nothing; a position only acts
    when it changes (ArduCopter/RC_Channel_Copter.cpp ``mode_switch_changed``), so a mode set by a command
    stays while the switch stays."""
    f = kit.Flight(params=FLTMODES)
    f.takeoff(10.0)
    t0 = f.time
    _rc(f, 1100)
    f.run_until(lambda: f.fc.mode is Mode.LOITER, 1.0, "LOITER from position 1")
    assert 0.2 - 0.03 <= f.time - t0 <= 0.2 + 0.05, f.time - t0     # the debounce, one nav tick of slack
    t1 = f.time
    while f.time - t1 < 0.1:            # a glitch into position 6 (RTL) for 100 ms
        _rc(f, 1900)
        f.run(0.01)
    while f.time - t1 < 1.0:
        _rc(f, 1100)
        f.run(0.05)
    assert f.fc.mode is Mode.LOITER, f.texts("mode")
    assert f.vehicle.set_mode(Mode.GUIDED).ok   # a command: the switch (still at position 1) does not undo it
    for _ in range(20):
        _rc(f, 1100)
        f.run(0.05)
    assert f.fc.mode is Mode.GUIDED, f.texts("mode")


def test_mode_switch_flies_every_position(kit):
    """Each FLTMODE_CH band selects FLTMODE1..6 in flight (ArduCopter's read_mode_switch): LOITER, ALT_HOLD,
    GUIDED, BRAKE, POSHOLD, RTL here, each within 0.5 s of the switch moving, and the vehicle keeps flying."""
    f = kit.Flight(params=FLTMODES)
    f.takeoff(10.0)
    for pwm, mode in BANDS:
        t0 = f.time
        while f.fc.mode is not mode and f.time - t0 < 0.5:
            _rc(f, pwm)
            f.run(0.05)
        assert f.fc.mode is mode, (pwm, f.texts("mode"))
        assert f"Mode {mode.value} (RC mode switch)" in f.texts("mode")
    assert f.altitude > 5.0 and not f.sim.quad.crashed, f.describe()


def test_fltmode_ch_zero_disables_the_switch(kit):
    """FLTMODE_CH 0: no channel is the mode switch (ArduCopter: flight_mode_chan 0 reads no switch)."""
    f = kit.Flight(params={**FLTMODES, "FLTMODE_CH": 0})
    f.takeoff(10.0)
    for _ in range(20):
        _rc(f, 1900)
        f.run(0.05)
    assert f.fc.mode is Mode.GUIDED, f.texts("mode")


def test_arming_check_bits_are_arducopters(kit):
    """libraries/AP_Arming/AP_Arming.h ArmingChecks: 1 all, 8 GPS; without the GPS bit (or with 0) no GPS check
    in a mode that needs no position, but a position mode still refuses (ArduCopter's mandatory checks)."""
    f = kit.Flight(params={"SIM_GPS_DISABLE": 1})
    f.run(3.0)
    assert "need 3D GPS fix" in f.fc.prearm_failures()
    f.vehicle.params.set("ARMING_CHECK", 2 | 16 | 256)    # barometer, INS, battery: no GPS bit
    f.run(0.1)
    assert "need 3D GPS fix" not in f.fc.prearm_failures()
    f.vehicle.params.set("ARMING_CHECK", 0)
    f.run(0.1)
    assert f.fc.mode is Mode.STABILIZE and f.fc.prearm_failures() == []
    r = f.vehicle.arm()
    assert r.ok, r.reason
    assert f.vehicle.disarm().ok
    f.vehicle.params.set("ARMING_CHECK", 8)                # GPS only
    f.run(0.1)
    assert f.fc.prearm_failures() == ["need 3D GPS fix"]


def test_arming_check_zero_still_needs_a_position_for_a_position_mode(kit):
    """ArduCopter's mandatory checks (AP_Arming_Copter ``mandatory_checks``) hold with ARMING_CHECK 0: no
    arming in a mode that needs a position without a position estimate."""
    f = kit.Flight(params={"SIM_GPS_DISABLE": 1, "ARMING_CHECK": 0})
    f.run(30.0)
    f.fc.mode, f.fc.handler = Mode.LOITER, f.fc._mode_table[Mode.LOITER](f.fc)   # as if entered with a fix
    fails = f.fc.prearm_failures()
    assert fails and all("position" in x for x in fails), fails


def test_batt_monitor_zero_means_no_battery_failsafe(kit):
    """BATT_MONITOR 0 (AP_BattMonitor: no monitor): no battery failsafe however low the pack sags."""
    f = kit.Flight(params={"BATT_MONITOR": 0, "BATT_LOW_TIMER": 1, "SIM_BATT_RES": 0.3})
    f.takeoff(10.0)
    f.run(5.0)
    assert f.fc.mode is Mode.GUIDED and "battery_low" not in f.fc.failsafes, f.texts()


def test_pause_continue_in_guided_and_auto(kit):
    """ArduCopter/GCS_MAVLink_Copter.cpp ``handle_command_pause_continue`` with ModeGuided::pause/resume and
    ModeAuto::pause (only on the way to a waypoint): pause stops and holds, continue flies on to the same
    target; other modes FAILED."""
    f = kit.Flight()
    f.takeoff(10.0)
    assert f.vehicle.goto((40.0, 0.0, 10.0)).ok
    f.run_until(lambda: f.fc.est.pos[0] > 10.0, 20.0, "on the way east")
    assert f.vehicle.pause().ok
    f.run(4.0)
    stopped = f.truth
    f.run(2.0)
    assert math.dist(stopped, f.truth) < 0.3 and stopped[0] < 30.0, (stopped, f.truth)
    assert f.vehicle.resume().ok
    f.run_until(lambda: abs(f.truth[0] - 40.0) < 1.0, 30.0, "at the target after resume")
    assert f.vehicle.set_mode(Mode.LOITER).ok
    r = f.vehicle.pause()
    assert r.result is Result.FAILED, r
