"""The PX4 flavour in-process: its tables (px4_custom_mode.h numbering, PX4 SITL's ports, byte-wise
parameters; PX4's parameter names are tests/unit/test_px4_param_names.py) and its behaviours on a real
simulation with a bridge that has no sockets (the wall clock is the test's, 1:1 with simulated time).
The flights over UDP with MAVSDK are tests/protocol/test_px4_mavsdk.py."""

from __future__ import annotations

import math
import struct

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from mavlink_bridge.bridge import MavlinkBridge
from mavlink_bridge.commands import Command
from mavlink_bridge.dialect import ARDUPILOT, PX4, dialect_named
from mavlink_bridge.links import default_links
from mavlink_bridge.params import decode_value, encode_value
from mavlink_bridge.px4_modes import (
    PX4_ACCEPTED,
    PX4_AUTO_LOITER,
    PX4_AUTO_MISSION,
    PX4_AUTO_TAKEOFF,
    PX4_MODES,
    PX4_OFFBOARD,
    px4_custom_mode,
    px4_mode_parts,
)
from vfc.app.options import RunOptions, build_simulation
from vfc.mission import Cmd, Frame, Mission, MissionItem
from vfc.params import ParamRegistry, ParamSpec, ParamType
from vfc.types import Mode

HOME = (-35.363261, 149.165230, 584.0, 353.0)


# --- tables ------------------------------------------------------------------------------------------------
def test_custom_mode_packs_main_and_sub_mode():
    """px4_custom_mode.h: main mode in bits 16-23, sub mode in bits 24-31 (AUTO.MISSION = 0x04040000)."""
    assert px4_custom_mode(4, 4) == 0x04040000 == PX4_AUTO_MISSION
    assert px4_custom_mode(6) == 0x00060000 == PX4_OFFBOARD
    assert px4_mode_parts(PX4_AUTO_LOITER) == (4, 3)
    assert all(px4_custom_mode(*px4_mode_parts(c)) == c for c in PX4_ACCEPTED)


@pytest.mark.parametrize("mode", list(Mode))
def test_every_mode_is_reported_as_a_px4_mode_that_flies_it(mode):
    """Each vehicle mode is reported as a PX4 mode a client may ask for; asking for it flies the same vehicle
    mode, except the two without a PX4 twin: POSHOLD (a position mode: POSCTL, flown by LOITER) and BRAKE
    (it holds: Hold, flown by GUIDED)."""
    custom = PX4_MODES[mode]
    back = PX4.mode_from_custom(custom)
    assert back is {Mode.POSHOLD: Mode.LOITER, Mode.BRAKE: Mode.GUIDED}.get(mode, mode)


def test_identity_and_capabilities():
    """PX4: MAV_AUTOPILOT_PX4, flight_sw_version 1.15.0 official (QGroundControl wants 1.4.1 or later),
    byte-wise parameter encoding advertised (and not C cast); ArduPilot keeps ArduCopter 4.5.0 and C cast."""
    assert PX4.autopilot == mav.MAV_AUTOPILOT_PX4 and ARDUPILOT.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
    v = PX4.flight_sw_version
    assert (v >> 24, (v >> 16) & 0xFF, (v >> 8) & 0xFF, v & 0xFF) == (1, 15, 0, mav.FIRMWARE_VERSION_TYPE_OFFICIAL)
    assert PX4.capabilities & mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    assert not PX4.capabilities & mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
    assert ARDUPILOT.capabilities & mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
    assert PX4.bytewise_params and not ARDUPILOT.bytewise_params
    assert not PX4.home_is_item_zero and ARDUPILOT.home_is_item_zero
    with pytest.raises(ValueError, match="--flavour: unknown flavour 'inav'; valid: ardupilot, px4"):
        dialect_named("inav")


@pytest.mark.parametrize(("flavour", "instance", "ports"), [
    ("ardupilot", 0, (14550, 14540)), ("ardupilot", 3, (14580, 14570)),
    ("px4", 0, (14550, 14540)), ("px4", 3, (14550, 14543)), ("px4", 9, (14550, 14549)), ("px4", 12, (14550, 14549)),
])
def test_default_links_follow_each_autopilots_sitl(flavour, instance, ports):
    """ArduPilot: both ports shifted by 10 per instance; PX4 SITL (px4-rc.mavlink): the ground station always
    14550, the API 14540 + instance, 14549 from instance 10 on."""
    assert tuple(s.port for s in default_links(instance, flavour)) == ports
    assert all(s.kind == "udpout" and s.host == "127.0.0.1" for s in default_links(instance, flavour))


@pytest.mark.parametrize("value", [0, 1, -1, 2, 21196, 1310988, 2**31 - 1, -(2**31)])
def test_bytewise_encoding_carries_the_int32_bytes(value):
    """Byte-wise (PX4): an integer parameter's four bytes travel as the float field and come back exactly,
    NaN patterns (-1, 2**31 - 1) included; C cast (ArduPilot): the float of the value."""
    spec = ParamSpec("X", 0, -(2**31), 2**31 - 1, type=ParamType.INT)
    wire = encode_value(value, spec, bytewise=True)
    assert struct.pack("<f", wire) == struct.pack("<i", value)
    assert decode_value(wire, mav.MAV_PARAM_TYPE_INT32, bytewise=True) == value
    assert encode_value(value, spec, bytewise=False) == float(value)
    assert decode_value(2.5, mav.MAV_PARAM_TYPE_REAL32, bytewise=True) == 2.5


def _registry() -> ParamRegistry:
    return build_simulation(RunOptions(flavour="px4")).params


def test_px4_parameters_exist_only_in_the_px4_flavour():
    """COM_OF_LOSS_T, COM_OBL_RC_ACT, MPC_XY_VEL_MAX, NAV_RCL_ACT, COM_RC_LOSS_T and the fixed calibration
    ids join the registry of a PX4 vehicle (logged like any parameter); an ArduPilot vehicle has none."""
    px4 = _registry()
    ap = build_simulation(RunOptions()).params
    for name in ("COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MPC_XY_VEL_MAX", "NAV_RCL_ACT", "CAL_GYRO0_ID", "SYS_HITL"):
        assert name in px4 and name not in ap
    assert px4["COM_OF_LOSS_T"] == 1.0 and px4["CAL_ACC0_ID"] == 1310988


# --- behaviours on a simulation ---------------------------------------------------------------------------
class Px4Vehicle:
    """A PX4-flavoured vehicle with a socketless bridge: its outgoing messages are recorded, its wall clock
    follows simulated time (set ``lag`` to let wall time pass without simulated time)."""

    def __init__(self, **params: float) -> None:
        self.sim = build_simulation(RunOptions(flavour="px4", home=HOME, extra_params=dict(params)))
        self.wall = 0.0
        self.bridge = MavlinkBridge(self.sim.vehicle, [], dialect=PX4, clock=lambda: self.wall)
        self.sent: list[tuple[float, object]] = []
        self.bridge.sent_listeners.append(lambda msg: self.sent.append((self.sim.time, msg)))
        self.sim.observers.append(self._tick)
        self.fc = self.sim.fc
        self.flavour = self.bridge.flavour

    def _tick(self, _sim) -> None:
        self.wall = self.sim.time
        self.bridge.pump()

    def run(self, seconds: float, until=None) -> None:
        """Fly ``seconds`` of simulated time (or until ``until(sim)``)."""
        self.sim.run(seconds, until=until)

    def command(self, command: int, *params: float, frame: int | None = None):
        """Execute a command as COMMAND_LONG (frame None) or COMMAND_INT carries it; its CommandResult."""
        p = (list(params) + [math.nan] * 7)[:7]
        return self.bridge.commands.handlers[command](Command(command, tuple(p), 0, frame, (255, 190)), None)

    def reported(self) -> int:
        """HEARTBEAT.custom_mode now."""
        return self.flavour.custom_mode(self.sim.vehicle.status())

    def messages(self, kind: str, since: float = 0.0) -> list:
        return [m for t, m in self.sent if t >= since and m.get_type() == kind]


def _texts(v: Px4Vehicle) -> list[str]:
    return [m.text.decode() if isinstance(m.text, bytes) else m.text for m in v.messages("STATUSTEXT")]


@pytest.fixture
def px4() -> Px4Vehicle:
    v = Px4Vehicle()
    v.run(30.0, until=lambda s: not s.fc.prearm_failures() and s.fc.mode is Mode.GUIDED)
    return v


def test_boots_into_hold_and_takeoff_uses_mis_takeoff_alt(px4):
    """Once it has a position the vehicle is in Hold (GUIDED, reported AUTO.LOITER); NAV_TAKEOFF without an
    altitude is reported AUTO.TAKEOFF while it climbs to MIS_TAKEOFF_ALT (set just before, 6 m: the PX4 name is
    read at the command, not at the next configuration refresh), then Hold; the truth holds 6 m to 0.3 m."""
    assert px4.fc.mode is Mode.GUIDED and px4.reported() == PX4_AUTO_LOITER
    px4.bridge.params.view.set("MIS_TAKEOFF_ALT", 6.0)
    assert px4.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).ok
    assert px4.command(mav.MAV_CMD_NAV_TAKEOFF).ok
    px4.run(0.5)
    assert px4.reported() == PX4_AUTO_TAKEOFF
    px4.run(20.0, until=lambda s: not s.fc.taking_off)
    px4.run(3.0)
    assert px4.reported() == PX4_AUTO_LOITER
    assert px4.sim.quad.position[2] == pytest.approx(6.0, abs=0.3)


def test_offboard_needs_a_stream_and_is_left_when_it_stops(px4):
    """OFFBOARD is refused without setpoints, entered while they come (one in the last 0.5 s) and left for
    COM_OBL_RC_ACT's mode (4: Land) once none has come for 0.5 s + COM_OF_LOSS_T (1 s): the switch happens
    1.5 s (one 20 ms watch period) after the last setpoint."""
    px4.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    px4.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, HOME[2] + 5.0)
    px4.run(20.0, until=lambda s: not s.fc.taking_off)
    assert not px4.flavour.set_mode(PX4_OFFBOARD).ok
    px4.sim.params.set("COM_OBL_RC_ACT", 4)
    assert px4.flavour.accept_setpoint(px4.wall) is False   # counted, not flown outside OFFBOARD
    assert px4.flavour.set_mode(PX4_OFFBOARD).ok and px4.reported() == PX4_OFFBOARD
    for _ in range(20):                    # 2 s of setpoints at 10 Hz: still OFFBOARD
        last = px4.sim.time
        assert px4.flavour.accept_setpoint(px4.wall)
        px4.run(0.1)
    assert px4.reported() == PX4_OFFBOARD
    px4.run(3.0, until=lambda s: s.fc.mode is Mode.LAND)
    assert px4.fc.mode is Mode.LAND
    assert px4.sim.time - last == pytest.approx(1.5, abs=0.03)
    assert "Failsafe: offboard setpoints lost: land" in _texts(px4)


def test_velocity_setpoints_are_capped_at_mpc_xy_vel_max(px4):
    """The horizontal part of a velocity setpoint is scaled to MPC_XY_VEL_MAX, the vertical kept."""
    px4.sim.params.set("MPC_XY_VEL_MAX", 2.0)
    vx, vy, vz = px4.flavour.limit_velocity((3.0, 4.0, -1.0))
    assert (vx, vy, vz) == pytest.approx((1.2, 1.6, -1.0))
    assert px4.flavour.limit_velocity((1.0, 1.0, 0.5)) == (1.0, 1.0, 0.5)


def test_mission_start_arms_takes_off_and_reports_every_item(px4):
    """MISSION_START on the ground with a mission that has no takeoff item (as MAVSDK's mission plugin
    makes): AUTO.MISSION, armed, a climb to MIS_TAKEOFF_ALT first, then the items from seq 0 (no home item).
    MISSION_ITEM_REACHED comes for waypoint 0, then for the DO_CHANGE_SPEED after it (passed with it), then 2
    and, at the end, the last item 3 (a DO item), each repeated once a second; MISSION_CURRENT as PX4's:
    total 4 (no home), state NOT_STARTED before and COMPLETE at the end, mission mode 1 (in AUTO.MISSION)."""
    lat, lon = HOME[0] + 10 / 111_320, HOME[1]
    items = (MissionItem(command=Cmd.NAV_WAYPOINT, frame=Frame.GLOBAL_RELATIVE_ALT, x=lat, y=lon, z=5.0),
             MissionItem(command=Cmd.DO_CHANGE_SPEED, frame=Frame.MISSION, param1=1, param2=3.0, param3=-1),
             MissionItem(command=Cmd.NAV_WAYPOINT, frame=Frame.GLOBAL_RELATIVE_ALT, x=HOME[0], y=HOME[1], z=5.0),
             MissionItem(command=Cmd.DO_CHANGE_SPEED, frame=Frame.MISSION, param1=1, param2=5.0, param3=-1))
    assert px4.sim.vehicle.upload_mission(Mission(items=items)).ok
    assert px4.bridge.mission_seq_offset == 0
    assert px4.flavour.mission_current(px4.sim.vehicle.status())[1:3] == (4, mav.MISSION_STATE_NOT_STARTED)
    assert px4.command(mav.MAV_CMD_MISSION_START).ok
    assert px4.fc.armed and px4.fc.mode is Mode.AUTO and px4.reported() == PX4_AUTO_MISSION
    px4.run(60.0, until=lambda s: px4.flavour.finished)
    reached = [m.seq for m in px4.messages("MISSION_ITEM_REACHED")]
    changes = [s for i, s in enumerate(reached) if i == 0 or reached[i - 1] != s]   # less the 1 Hz repeats
    assert changes == [0, 1, 2, 3], reached
    assert max(px4.sim.fc.mission_runner.reached) == 2
    assert "Takeoff to 2.5 m" in _texts(px4)
    _, total, state, mode = px4.flavour.mission_current(px4.sim.vehicle.status())
    assert (total, state, mode) == (4, mav.MISSION_STATE_COMPLETE, 1)


def test_rtl_item_ends_the_mission_in_return(px4):
    """A NAV_RETURN_TO_LAUNCH item ends the mission: the vehicle switches to RTL (AUTO.RTL) when it
    becomes current, the item before it is the last reported reached, the mission state is COMPLETE."""
    lat, lon = HOME[0] + 8 / 111_320, HOME[1]
    items = (MissionItem(command=Cmd.NAV_WAYPOINT, frame=Frame.GLOBAL_RELATIVE_ALT, x=lat, y=lon, z=4.0),
             MissionItem(command=Cmd.NAV_RETURN_TO_LAUNCH, frame=Frame.MISSION))
    px4.sim.vehicle.upload_mission(Mission(items=items))
    assert px4.command(mav.MAV_CMD_MISSION_START).ok
    px4.run(60.0, until=lambda s: s.fc.mode is Mode.RTL)
    assert px4.fc.mode is Mode.RTL and px4.flavour.finished
    assert [m.seq for m in px4.messages("MISSION_ITEM_REACHED")][:1] == [0]
    assert 1 not in {m.seq for m in px4.messages("MISSION_ITEM_REACHED")}
    assert px4.flavour.mission_current(px4.sim.vehicle.status())[2] == mav.MISSION_STATE_COMPLETE


def test_reposition_keeps_what_is_nan_and_takes_yaw_in_radians(px4):
    """DO_REPOSITION with MAV_DO_REPOSITION_FLAGS_CHANGE_MODE from another mode switches to Hold; NaN
    latitude/longitude keep the position and a new altitude (relative frame) is flown there; param4 is the
    yaw in radians (pi/2: east, ENU 0). Without the flag, outside Hold, it is refused."""
    px4.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    px4.command(mav.MAV_CMD_NAV_TAKEOFF)
    px4.run(20.0, until=lambda s: not s.fc.taking_off)
    px4.fc.set_mode(Mode.LOITER)
    x, y, _ = px4.sim.quad.position
    assert not px4.command(mav.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.pi / 2, math.nan, math.nan, 6.0,
                           frame=mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT).ok
    assert px4.command(mav.MAV_CMD_DO_REPOSITION, -1, mav.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, math.pi / 2,
                       math.nan, math.nan, 6.0, frame=mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT).ok
    assert px4.reported() == PX4_AUTO_LOITER
    px4.run(15.0)
    qx, qy, qz = px4.sim.quad.position
    assert math.hypot(qx - x, qy - y) < 0.5 and qz == pytest.approx(6.0, abs=0.3)
    assert abs(math.remainder(px4.sim.quad.euler[2] - 0.0, 2 * math.pi)) < math.radians(3)


def test_disarm_returns_to_the_last_mode_that_allows_arming(px4):
    """Landed and disarmed in Land, the vehicle is back in Hold (the last mode chosen that allows arming, as
    PX4's user mode intention), so it can be armed again."""
    px4.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    px4.command(mav.MAV_CMD_NAV_TAKEOFF)
    px4.run(20.0, until=lambda s: not s.fc.taking_off)
    assert px4.command(mav.MAV_CMD_NAV_LAND).ok and px4.fc.mode is Mode.LAND
    px4.run(40.0, until=lambda s: not s.fc.armed)
    px4.run(0.1)
    assert px4.fc.mode is Mode.GUIDED and px4.reported() == PX4_AUTO_LOITER
    assert px4.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).ok


def test_unknown_and_unflown_modes_are_refused_by_name(px4):
    """DO_SET_MODE with PX4's main/sub modes: ACRO and AUTO.FOLLOW_TARGET are refused naming the mode; an
    unknown number as unknown; without the custom-mode flag it is refused."""
    flag = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    r = px4.command(mav.MAV_CMD_DO_SET_MODE, flag, 5, 0)
    assert not r.ok and "ACRO" in r.reason
    r = px4.command(mav.MAV_CMD_DO_SET_MODE, flag, 4, 8)
    assert not r.ok and "AUTO.FOLLOW_TARGET" in r.reason
    assert "unknown mode" in px4.command(mav.MAV_CMD_DO_SET_MODE, flag, 42, 0).reason
    assert not px4.command(mav.MAV_CMD_DO_SET_MODE, 0, 3, 0).ok
    assert px4.command(mav.MAV_CMD_DO_SET_MODE, flag, 3, 0).ok and px4.fc.mode is Mode.LOITER
