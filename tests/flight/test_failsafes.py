"""Must-show 4, every failsafe with ArduCopter's parameters and actions, each checked by its event text:
ground-station loss (FS_GCS_ENABLE 1 -> RTL, 5 -> LAND, in GUIDED and AUTO, after FS_GCS_TIMEOUT; nothing
before any heartbeat; control back only by an explicit mode change), battery low -> RTL and critical ->
LAND (voltage sag from SIM_BATT_RES), geofence altitude and radius -> RTL, GPS lost -> LAND, a dead motor ->
crash -> disarm, a motor at 70% thrust -> still holds and lands. Noisy sensors and the estimator.
"""

from __future__ import annotations

import math

import pytest

from vfc.mission import Cmd, Frame, Mission, MissionItem
from vfc.types import Mode

GCS_TIMEOUT = 5.0
FAST_LAND = {"LAND_ALT_LOW": 300}   # LAND_SPEED 0.5 m/s only below 3 m: shorter descents


def _fly_gcs(kit, mode: Mode, enable: int):
    """Heartbeats at 1 Hz from before arming; the vehicle flying in ``mode``; then the heartbeats stop."""
    f = kit.Flight(params={"FS_GCS_ENABLE": enable, "FS_GCS_TIMEOUT": GCS_TIMEOUT, **FAST_LAND})
    f.gcs_connected = True
    if mode is Mode.GUIDED:
        f.takeoff(10.0)
        assert f.vehicle.goto((30.0, 0.0, 10.0)).ok
    else:
        far = MissionItem(Cmd.NAV_WAYPOINT, Frame.LOCAL_ENU, x=60.0, y=0.0, z=10.0)
        mission = Mission((MissionItem(Cmd.NAV_TAKEOFF, Frame.LOCAL_ENU, z=10.0), far))
        f.wait_armable()
        for result in (f.vehicle.upload_mission(mission), f.vehicle.set_mode(Mode.AUTO), f.vehicle.arm()):
            assert result.ok, result.reason
        f.run_until(lambda: f.fc.mission_runner.current == 1, 20.0, "takeoff done")
    f.run(2.0)
    f.gcs_connected = False
    return f


@pytest.mark.parametrize(("mode", "enable", "action"), [
    (Mode.GUIDED, 1, Mode.RTL), (Mode.AUTO, 1, Mode.RTL), (Mode.GUIDED, 5, Mode.LAND), (Mode.AUTO, 5, Mode.LAND),
])
def test_gcs_failsafe(kit, mode, enable, action):
    """Heartbeats stop while flying in GUIDED / AUTO: 'GCS Failsafe' and the action's mode change come
    FS_GCS_TIMEOUT (5 s) after the last heartbeat, within 0.2 s (the failsafe runs at 10 Hz). When the
    heartbeats resume: 'GCS Failsafe Cleared', the mode stays; an explicit mode change is accepted."""
    f = _fly_gcs(kit, mode, enable)
    last = f.last_heartbeat
    f.run_until(lambda: f.event("GCS Failsafe") is not None, 10.0, "GCS failsafe")
    ev = f.event("GCS Failsafe")
    waited = ev.time - last
    assert GCS_TIMEOUT <= waited <= GCS_TIMEOUT + 0.2, f"failsafe {waited:.2f} s after the last heartbeat"
    assert f.fc.mode is action and f"Mode {action.value} (GCS Failsafe)" in f.texts("mode"), f.texts()
    f.gcs_connected = True
    f.run(2.0)
    assert "GCS Failsafe Cleared" in f.texts("failsafe") and f.fc.mode is action, f.texts()
    assert f.vehicle.set_mode(Mode.GUIDED).ok and f.fc.mode is Mode.GUIDED


def test_gcs_failsafe_not_before_a_heartbeat_was_heard(kit):
    """No heartbeat ever (FS_GCS_ENABLE 1, RTL): 20 s in GUIDED raise no failsafe and keep the mode."""
    f = kit.Flight(params={"FS_GCS_ENABLE": 1})
    f.takeoff(10.0)
    f.run(20.0)
    assert f.fc.mode is Mode.GUIDED and not f.texts("failsafe"), f.texts()


def test_gcs_failsafe_off_by_default_as_arducopter(kit):
    """ArduCopter's FS_GCS_ENABLE defaults to 0, disabled (ArduCopter/Parameters.cpp: ``GSCALAR(failsafe_gcs,
    "FS_GCS_ENABLE", FS_GCS_DISABLED)``): a script that sent one heartbeat, took off in GUIDED and fell silent
    flies on; 20 s (4 FS_GCS_TIMEOUTs) later no failsafe, still GUIDED."""
    f = kit.Flight()
    assert f.vehicle.params["FS_GCS_ENABLE"] == 0
    f.gcs_connected = True
    f.takeoff(10.0)
    f.gcs_connected = False
    f.run(20.0)
    assert f.fc.mode is Mode.GUIDED and not f.texts("failsafe"), f.texts()


@pytest.fixture(scope="module", params=(("luukkonen2011", 0.12), ("isogai2016", 0.12)))
def battery_flight(request, kit):
    """Hover over home at 10 m; SIM_BATT_RES sags the pack into the low band, then below critical."""
    airframe, low_res = request.param
    f = kit.Flight(airframe, params={"BATT_LOW_TIMER": 2, "RTL_ALT": 1000, **FAST_LAND})
    f.takeoff(10.0)
    f.run(2.0)
    t0 = f.time
    f.vehicle.params.set("SIM_BATT_RES", low_res)
    f.run_until(lambda: f.fc.mode is Mode.RTL, 10.0, "battery low -> RTL")
    low = (f.time - t0, f.sim.battery.voltage)
    f.run(1.0)
    t1 = f.time
    f.vehicle.params.set("SIM_BATT_RES", 0.2)
    f.run_until(lambda: f.fc.mode is Mode.LAND, 10.0, "battery critical -> LAND")
    critical = (f.time - t1, f.sim.battery.voltage)
    f.run_until_disarmed(60.0)
    return airframe, f, low, critical


def test_battery_low_rtl_then_critical_land(battery_flight):
    """Voltage under BATT_LOW_VOLT (10.5 V 3S / 14.0 V 4S) but over BATT_CRT_VOLT for BATT_LOW_TIMER (2 s;
    1.9-2.2 s after the sag, the 10 Hz failsafe's counting): 'Battery Failsafe: low' -> RTL; under
    BATT_CRT_VOLT (9.9 / 13.2 V) for 2 s: 'Battery Failsafe: critical' -> LAND; lands and disarms, no crash."""
    airframe, f, (t_low, v_low), (t_crit, v_crit) = battery_flight
    low_volt, crit_volt = (10.5, 9.9) if airframe == "luukkonen2011" else (14.0, 13.2)
    assert crit_volt < v_low < low_volt and 1.9 <= t_low <= 2.2, f"low: {v_low:.2f} V after {t_low:.2f} s"
    assert v_crit < crit_volt and 1.9 <= t_crit <= 2.2, f"critical: {v_crit:.2f} V after {t_crit:.2f} s"
    texts = f.texts()
    assert any(t.startswith("Battery Failsafe: low") for t in texts), texts
    assert any(t.startswith("Mode RTL (Battery Failsafe: low") for t in texts), texts
    assert any(t.startswith("Mode LAND (Battery Failsafe: critical") for t in texts), texts
    assert not f.fc.armed and not f.sim.quad.crashed and texts[-1] == "Disarming motors (landed)", texts


@pytest.mark.parametrize("airframe", ["luukkonen2011", "isogai2016"])
def test_fence_altitude_breach_rtl_stays_under_the_fence(kit, airframe):
    """FENCE_ALT_MAX 12 m (breach at 12 - FENCE_MARGIN = 10 m): climbing to 20 m in GUIDED gives 'Fence
    Breach: altitude' and RTL, which neither climbs to RTL_ALT (15 m) nor ever goes above 12 m; it lands
    at home and disarms."""
    f = kit.Flight(airframe, params={"FENCE_ENABLE": 1, "FENCE_ALT_MAX": 12, **FAST_LAND})
    f.takeoff(6.0)
    assert f.vehicle.goto((0.0, 0.0, 20.0)).ok
    top = 0.0
    while f.fc.armed and f.time < 120.0:
        f.run(0.1)
        top = max(top, f.altitude)
    texts = f.texts()
    assert "Fence Breach: altitude" in texts and "Mode RTL (Fence Breach: altitude)" in texts, texts
    assert top < 12.0, f"climbed to {top:.2f} m"
    assert texts[-1] == "Disarming motors (landed)" and not f.sim.quad.crashed, f.describe()


def test_fence_radius_breach_rtl_returns_inside(kit):
    """FENCE_RADIUS 30 m (breach at 28 m): flying out to 50 m gives 'Fence Breach: circle' and RTL; the
    vehicle stops within 37 m of home (the jerk-limited stop from 5 m/s takes about 6 m), comes back and
    lands with the estimate within 1 m of home."""
    f = kit.Flight(params={"FENCE_ENABLE": 1, "FENCE_RADIUS": 30, **FAST_LAND})
    f.takeoff(10.0)
    assert f.vehicle.goto((50.0, 0.0, 10.0)).ok
    far = 0.0
    while f.fc.armed and f.time < 150.0:
        f.run(0.1)
        far = max(far, math.hypot(*f.truth[:2]))
    texts = f.texts()
    assert "Fence Breach: circle" in texts and "Mode RTL (Fence Breach: circle)" in texts, texts
    assert far < 37.0, f"went {far:.1f} m from home"
    assert math.hypot(*f.fc.est.pos[:2]) < 1.0 and texts[-1] == "Disarming motors (landed)", f.describe()


def test_gps_loss_lands(kit):
    """SIM_GPS_DISABLE 1 while hovering in GUIDED: 'GPS Failsafe: position lost' and LAND within 1.5 s
    (the estimator's 1 s fix timeout plus the 10 Hz failsafe); it descends without position, lands under
    1 m/s and disarms."""
    f = kit.Flight(params=FAST_LAND)
    f.takeoff(10.0)
    f.run(2.0)
    t0 = f.time
    f.vehicle.params.set("SIM_GPS_DISABLE", 1)
    f.run_until(lambda: f.fc.mode is Mode.LAND, 5.0, "GPS loss -> LAND")
    assert f.time - t0 <= 1.5, f"LAND after {f.time - t0:.2f} s"
    assert "Mode LAND (GPS Failsafe: position lost)" in f.texts("mode")
    f.run_until_disarmed(60.0)
    assert f.touchdown_speeds and f.touchdown_speeds[-1] < 1.0 and not f.sim.quad.crashed, f.describe()
    assert f.texts()[-1] == "Disarming motors (landed)"


@pytest.mark.parametrize("airframe", ["luukkonen2011", "isogai2016"])
def test_dead_motor_crash_disarms(kit, airframe):
    """SIM_ENGINE_FAIL 0 with SIM_ENGINE_MUL 0 at 10 m: the vehicle falls and crashes; the crash check
    disarms it within 6 s ('Crash: Disarming', 'Disarming motors (crash)') and then refuses to arm."""
    f = kit.Flight(airframe)
    f.takeoff(10.0)
    f.run(2.0)
    t0 = f.time
    f.vehicle.params.set("SIM_ENGINE_FAIL", 0)
    f.vehicle.params.set("SIM_ENGINE_MUL", 0.0)
    f.run_until(lambda: not f.fc.armed, 6.0, "crash -> disarm")
    assert f.sim.quad.crashed, "the simulator saw no crash"
    assert f.texts()[-2:] == ["Crash: Disarming", "Disarming motors (crash)"], f.texts()
    f.run(1.0)
    r = f.vehicle.arm()
    assert not r.ok and "crash detected; reboot to clear" in r.reason, r
    assert f.time - t0 < 8.0


@pytest.mark.parametrize("airframe", ["luukkonen2011", "isogai2016"])
def test_motor_at_70_percent_still_holds_and_lands(kit, airframe):
    """Motor 0 at 70% thrust (SIM_ENGINE_MUL 0.7) while hovering in GUIDED: for 10 s the estimate stays
    within 2 m of the hold point and the tilt under 15 deg; LAND then touches down under 1 m/s, no crash,
    disarmed ('Disarming motors (landed)')."""
    f = kit.Flight(airframe, params=FAST_LAND)
    f.takeoff(10.0)
    f.run(2.0)
    ref = tuple(f.fc.guidance.ref.pos)
    f.vehicle.params.set("SIM_ENGINE_FAIL", 0)
    f.vehicle.params.set("SIM_ENGINE_MUL", 0.7)
    worst = tilt = 0.0
    for _ in range(100):
        f.run(0.1)
        worst = max(worst, math.dist(f.fc.est.pos, ref))
        roll, pitch, _ = f.sim.quad.euler
        tilt = max(tilt, math.acos(math.cos(roll) * math.cos(pitch)))
    assert worst < 2.0 and tilt < math.radians(15.0), f"off {worst:.2f} m, tilted {math.degrees(tilt):.1f} deg"
    assert f.vehicle.land().ok
    f.run_until_disarmed(60.0)
    assert f.touchdown_speeds[-1] < 1.0 and not f.sim.quad.crashed, f.describe()
    assert f.texts()[-1] == "Disarming motors (landed)"
