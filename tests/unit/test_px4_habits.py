"""PX4's flight habits live in the vehicle (``vfc.px4_policy``, ``vfc.failsafe.px4``): a PX4-flavoured
simulation without any MAVLink bridge boots into Hold, refuses Mission for a mission whose first waypoint
is MIS_DIST_1WP or farther (PX4 1.15 navigator/MissionFeasibility/FeasibilityChecker.cpp,
checkHorizontalDistanceToFirstWaypoint; Commander::printRejectMode), takes off first for a mission without
a takeoff item, and ends a mission at its RETURN_TO_LAUNCH item (navigator/mission.cpp); an ArduPilot one
does none of that."""

from __future__ import annotations

import pytest

from vfc.app.options import RunOptions, build_simulation
from vfc.mission.feasibility import great_circle_m
from vfc.mission.items import Cmd, Frame, Mission, MissionItem
from vfc.px4_policy import MISSION_UNAVAILABLE
from vfc.types import Flavour, Mode, Result

HOME = (47.397742, 8.545594, 488.0)


def _vehicle(flavour: str):
    sim = build_simulation(RunOptions(flavour=flavour, home=HOME))
    events = []
    sim.fc.listeners.append(events.append)
    sim.run(30.0, until=lambda s: not s.fc.prearm_failures())
    sim.run(0.1)
    return sim, events


def _wp(lat: float, lon: float, z: float = 5.0) -> MissionItem:
    return MissionItem(command=Cmd.NAV_WAYPOINT, frame=Frame.GLOBAL_RELATIVE_ALT, x=lat, y=lon, z=z)


@pytest.fixture(scope="module")
def px4():
    return _vehicle("px4")


def test_the_flavour_is_the_controllers():
    sim, _ = _vehicle("ardupilot")
    assert sim.fc.flavour is Flavour.ARDUPILOT and sim.fc.habits is None and sim.fc.mode is Mode.STABILIZE
    assert not sim.fc.mission_runner.takeoff_if_missing and not sim.fc.takeoff_on_setpoint


def test_boots_into_hold_once_it_has_a_position(px4):
    sim, events = px4
    assert sim.fc.flavour is Flavour.PX4 and sim.fc.mode is Mode.GUIDED
    assert any(e.text == "Mode GUIDED (boot: Hold)" for e in events)
    assert sim.fc.mission_runner.takeoff_if_missing and sim.fc.takeoff_on_setpoint


def test_first_waypoint_too_far_refuses_mission(px4):
    """A mission 0.01 deg (1112 m) north: "First waypoint too far away: <m>m, 900 max" once (the distance
    from the estimated position, within 5 m of home's), and AUTO is
    refused TEMPORARILY_REJECTED with "Switching to Mission is currently not available"; the vehicle stays
    in Hold, disarmed. A near one (100 m) is accepted and flown."""
    sim, events = px4
    v = sim.vehicle
    assert v.upload_mission(Mission(items=(_wp(HOME[0] + 0.01, HOME[1]),))).ok
    r = v.set_mode(Mode.AUTO)
    assert r.result is Result.TEMPORARILY_REJECTED and sim.fc.mode is Mode.GUIDED
    said = [e.text for e in events if e.kind == "feasibility"]
    assert len(said) == 1 and said[0].startswith("First waypoint too far away: ") and said[0].endswith("m, 900 max")
    dist = great_circle_m(HOME[0], HOME[1], HOME[0] + 0.01, HOME[1])
    assert abs(int(said[0].split(": ")[1].split("m,")[0]) - dist) < 5.0, said
    assert ("mode_rejected", MISSION_UNAVAILABLE) in [(e.kind, e.text) for e in events]
    sim.run(0.5)
    assert [k for k, _ in ((e.kind, e.text) for e in events)].count("feasibility") == 1
    assert v.upload_mission(Mission(items=(_wp(HOME[0] + 0.0009, HOME[1]),
                                           MissionItem(command=Cmd.NAV_RETURN_TO_LAUNCH)))).ok
    assert v.set_mode(Mode.AUTO).ok and v.arm().ok
    sim.run(10.0)
    assert any(e.text == "Takeoff to 2.5 m" for e in events), [e.text for e in events]


def test_mission_ends_at_its_rtl_item(px4):
    """Flown on from the test above: at the RETURN_TO_LAUNCH item the vehicle switches to RTL (one
    ``mission_end`` event), and lands home."""
    sim, events = px4
    sim.run(120.0, until=lambda s: s.fc.mode is Mode.RTL)
    assert sim.fc.mode is Mode.RTL
    assert [e.index for e in events if e.kind == "mission_end"] == [1]
    assert any(e.text == "Mode RTL (mission: return to launch)" for e in events)


def test_a_disarm_returns_to_the_mode_chosen_last():
    """PX4's UserModeIntention::onDisarm (commander/UserModeIntention.cpp): the user chose Position (LOITER)
    and then took off in Hold; landed and disarmed in Land, the vehicle is back in LOITER within one
    navigation tick (and may be armed again), the return counted once."""
    sim, events = _vehicle("px4")
    v = sim.vehicle
    v.intend_mode(Mode.LOITER)
    assert v.arm().ok and v.takeoff(3.0).ok
    sim.run(20.0, until=lambda s: not s.fc.taking_off)
    assert v.land().ok
    sim.run(40.0, until=lambda s: not s.fc.armed)
    assert sim.fc.mode is Mode.LAND and v.intention_restores == 0
    sim.run(0.04)
    assert sim.fc.mode is Mode.LOITER and v.intention_restores == 1
    assert any(e.text == "Mode LOITER (disarmed)" for e in events)
    assert v.arm().ok
