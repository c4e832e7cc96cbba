"""Must-show 3, RTL as ArduCopter's: below RTL_ALT it climbs to RTL_ALT before it moves toward home; above
it returns at its altitude; over home it hovers RTL_LOIT_TIME, lands, and disarms on touchdown.

Two flights of luukkonen2011 on noisy sensors and the estimator: from 5 m and from 20 m, 40 m from home.
RTL_ALT 15 m (1500 cm, the default), RTL_LOIT_TIME 2 s, LAND_ALT_LOW 3 m to keep the descent short.
"""

from __future__ import annotations

import itertools
import math

import pytest

from vfc.modes import RtlPhase
from vfc.types import Mode

RTL_ALT = 15.0
LOITER = 2.0
PARAMS = {"RTL_ALT": 1500, "RTL_LOIT_TIME": 2000, "LAND_ALT_LOW": 300}


def fly_rtl(kit, altitude: float) -> dict:
    """Take off, fly 40 m east at ``altitude``, switch to RTL and record the return (every 0.1 s)."""
    f = kit.Flight("luukkonen2011", params=PARAMS)
    f.takeoff(altitude)
    assert f.vehicle.goto((40.0, 0.0, altitude)).ok
    f.run_until(lambda: math.dist(f.fc.est.pos, (40.0, 0.0, altitude)) < 0.5, 30.0, "out 40 m")
    f.run(2.0)
    start = f.truth
    assert f.vehicle.return_to_launch().ok
    track = []   # (time, true position, phase of the return)
    rtl = f.fc.handler.rtl
    while f.fc.armed and f.time < 300.0:
        f.run(0.1)
        track.append((f.time, f.truth, rtl.phase))
    f.run(0.1)
    return {"start": start, "track": track, "texts": f.texts(), "est": f.fc.est.pos, "truth": f.truth,
            "touchdown": f.touchdown_speeds[-1] if f.touchdown_speeds else math.inf,
            "crashed": f.sim.quad.crashed, "armed": f.fc.armed, "mode": f.fc.mode, "describe": f.describe()}


@pytest.fixture(scope="module")
def rtl_low(kit) -> dict:
    """RTL from 5 m, below RTL_ALT."""
    return fly_rtl(kit, 5.0)


@pytest.fixture(scope="module")
def rtl_high(kit) -> dict:
    """RTL from 20 m, above RTL_ALT."""
    return fly_rtl(kit, 20.0)


def test_rtl_climbs_to_rtl_alt_before_returning(rtl_low):
    """From 5 m: the vehicle moves less than 1 m horizontally until it is within 0.5 m of RTL_ALT (15 m),
    and tops out within 0.5 m of it."""
    r = rtl_low
    x0, y0, _ = r["start"]
    climb = list(itertools.takewhile(lambda p: p[2] < RTL_ALT - 0.5, (p for _, p, _ in r["track"])))
    assert len(climb) < len(r["track"]), "never reached RTL_ALT"
    moved = max(math.hypot(p[0] - x0, p[1] - y0) for p in climb)
    assert moved < 1.0, f"moved {moved:.2f} m toward home before reaching RTL_ALT"
    top = max(p[2] for _, p, _ in r["track"])
    assert top == pytest.approx(RTL_ALT, abs=0.5), f"topped out at {top:.2f} m"


def test_rtl_above_rtl_alt_returns_at_its_altitude(rtl_high):
    """From 20 m: the return leg stays within 0.5 m of 20 m (no climb, no descent before the landing)."""
    alts = [p[2] for _, p, phase in rtl_high["track"] if phase in (RtlPhase.CLIMB, RtlPhase.RETURN)]
    assert alts and max(alts) < 20.5 and min(alts) > 19.5, f"return altitudes {min(alts):.2f}-{max(alts):.2f} m"


@pytest.mark.parametrize("which", ["rtl_low", "rtl_high"])
def test_rtl_hovers_lands_at_home_and_disarms(which, request):
    """Over home: hovers RTL_LOIT_TIME (2 s) within 0.2 s before descending, lands with the estimate within
    1 m of home, touchdown under 1 m/s, disarmed ('Landed', 'Disarming motors (landed)'), still in RTL."""
    r = request.getfixturevalue(which)
    loiter = [t for t, _, phase in r["track"] if phase is RtlPhase.LOITER]
    assert loiter and max(loiter) - min(loiter) == pytest.approx(LOITER, abs=0.2), \
        f"hovered {max(loiter) - min(loiter):.2f} s over home"
    assert math.hypot(*r["est"][:2]) < 1.0, f"landed {math.hypot(*r['est'][:2]):.2f} m from home (estimate)"
    assert r["touchdown"] < 1.0 and not r["crashed"], f"touchdown at {r['touchdown']:.2f} m/s"
    assert not r["armed"] and r["mode"] is Mode.RTL, r["describe"]
    assert r["texts"][-3:] == ["Landing", "Landed", "Disarming motors (landed)"], r["texts"]
