"""The vehicle's missions as the mission protocol sees them: wire items (MISSION_ITEM_INT fields) of the
mission, fence and rally types, converted to and from the controller's ``vfc.mission`` vocabulary.

ArduPilot numbering: wire sequence 0 is home (sent on download, ignored on upload, as ArduCopter does);
wire seq k is vfc item k - 1, and a DO_JUMP's target is renumbered the same way. An upload replaces the
active mission only when it is complete and valid: a refused upload leaves the previous one intact.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mav

from mavlink_bridge import convert as cv
from mavlink_bridge.mission_protocol import WireItem
from vfc.mission import (
    Fence,
    FenceCircle,
    FencePolygon,
    Frame,
    Mission,
    MissionItem,
    MissionRejected,
    RallyPoints,
    validate_mission,
)
from vfc.mission.items import Cmd

if TYPE_CHECKING:
    from mavlink_bridge.bridge import MavlinkBridge

GLOBAL_FRAMES = frozenset({Frame.GLOBAL, Frame.GLOBAL_INT, Frame.GLOBAL_RELATIVE_ALT, Frame.GLOBAL_RELATIVE_ALT_INT,
                           Frame.GLOBAL_TERRAIN_ALT, Frame.GLOBAL_TERRAIN_ALT_INT})
LOCAL_SCALE = 1e4   # MISSION_ITEM_INT x/y in local frames: metres * 1e4

FENCE_COMMANDS = {mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
                  mav.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, mav.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
                  mav.MAV_CMD_NAV_FENCE_RETURN_POINT}


def item_from_wire(w: WireItem) -> MissionItem:
    """A wire item as a vfc MissionItem (x, y in degrees for global frames, metres for local ones)."""
    if w.frame in GLOBAL_FRAMES:
        x, y = cv.deg_from_e7(w.x), cv.deg_from_e7(w.y)
    elif w.frame == Frame.MISSION:
        x, y = float(w.x), float(w.y)
    else:
        x, y = w.x / LOCAL_SCALE, w.y / LOCAL_SCALE
    return MissionItem(command=w.command, frame=w.frame, param1=w.param1, param2=w.param2, param3=w.param3,
                       param4=w.param4, x=x, y=y, z=w.z, autocontinue=bool(w.autocontinue))


def wire_from_item(seq: int, item: MissionItem, mission_type: int, current: int = 0) -> WireItem:
    """A vfc MissionItem as a wire item at ``seq``."""
    if item.frame in GLOBAL_FRAMES:
        x, y = cv.e7(item.x), cv.e7(item.y)
    elif item.frame == Frame.MISSION:
        x, y = int(item.x) if math.isfinite(item.x) else 0, int(item.y) if math.isfinite(item.y) else 0
    else:
        x, y = round(item.x * LOCAL_SCALE), round(item.y * LOCAL_SCALE)
    return WireItem(seq=seq, frame=item.frame, command=item.command, current=current,
                    autocontinue=int(item.autocontinue), param1=item.param1, param2=item.param2,
                    param3=item.param3, param4=item.param4, x=x, y=y, z=item.z, mission_type=mission_type)


def _renumber_jump(item: MissionItem, delta: int) -> MissionItem:
    if item.command != Cmd.DO_JUMP:
        return item
    return MissionItem(command=item.command, frame=item.frame, param1=item.param1 + delta, param2=item.param2,
                       param3=item.param3, param4=item.param4, x=item.x, y=item.y, z=item.z,
                       autocontinue=item.autocontinue)


class VehicleMissionStore:
    """``MissionStore`` over the vehicle: its mission, fence and rally points."""

    def __init__(self, bridge: MavlinkBridge) -> None:
        self.bridge = bridge
        self.fence_items: list[WireItem] = []
        self.rally_items: list[WireItem] = []

    @property
    def offset(self) -> int:
        """Wire seq of vfc item 0 (1 when home is item 0)."""
        return 1 if self.bridge.dialect.home_is_item_zero else 0

    def _home_item(self) -> WireItem:
        lat, lon, alt = self.bridge.vehicle.snapshot().home
        return WireItem(seq=0, frame=Frame.GLOBAL, command=Cmd.NAV_WAYPOINT, current=0, autocontinue=1,
                        param1=0.0, param2=0.0, param3=0.0, param4=0.0, x=cv.e7(lat), y=cv.e7(lon), z=alt,
                        mission_type=mav.MAV_MISSION_TYPE_MISSION)

    def get(self, mission_type: int) -> list[WireItem]:
        """The whole list of ``mission_type`` as ground stations see it."""
        if mission_type == mav.MAV_MISSION_TYPE_FENCE:
            return list(self.fence_items)
        if mission_type == mav.MAV_MISSION_TYPE_RALLY:
            return list(self.rally_items)
        vehicle = self.bridge.vehicle
        off = self.offset
        out = [self._home_item()] if off else []
        current = vehicle.snapshot().mission_current
        for i, item in enumerate(vehicle.mission.items):
            out.append(wire_from_item(i + off, _renumber_jump(item, off), mission_type, int(i == current)))
        return out

    def replace(self, mission_type: int, items: list[WireItem]) -> tuple[int, str]:
        """Install a complete upload if it is valid; otherwise keep the previous list and say why."""
        if mission_type == mav.MAV_MISSION_TYPE_FENCE:
            return self._replace_fence(items)
        if mission_type == mav.MAV_MISSION_TYPE_RALLY:
            return self._replace_rally(items)
        off = self.offset
        body = items[off:] if off else items
        vfc_items = tuple(_renumber_jump(item_from_wire(w), -off) for w in body)
        home = self.bridge.vehicle.snapshot().home
        mission = Mission(items=vfc_items, home=home)
        try:
            validate_mission(mission, home=home)
        except MissionRejected as err:
            index = None if err.index is None else err.index + off
            where = f"item {index}: " if index is not None else ""
            return int(err.code), f"{where}{err.reason}"
        result = self.bridge.vehicle.upload_mission(mission)
        if not result.ok:
            return mav.MAV_MISSION_DENIED, result.reason
        return mav.MAV_MISSION_ACCEPTED, ""

    def clear(self, mission_type: int) -> tuple[int, str]:
        """Remove every item of ``mission_type``."""
        if mission_type == mav.MAV_MISSION_TYPE_FENCE:
            self.fence_items = []
            self.bridge.vehicle.set_fence(None)
        elif mission_type == mav.MAV_MISSION_TYPE_RALLY:
            self.rally_items = []
            self.bridge.vehicle.set_rally_points(RallyPoints())
        else:
            self.bridge.vehicle.clear_mission()
        return mav.MAV_MISSION_ACCEPTED, ""

    def set_current(self, seq: int) -> bool:
        """MISSION_SET_CURRENT."""
        return self.bridge.vehicle.set_mission_current(seq - self.offset).ok

    def current(self) -> int:
        """Wire seq of the current item."""
        return max(0, self.bridge.vehicle.snapshot().mission_current) + self.offset

    # --- fence and rally ----------------------------------------------------------------------------------
    def _replace_fence(self, items: list[WireItem]) -> tuple[int, str]:
        polygons: list[FencePolygon] = []
        circles: list[FenceCircle] = []
        ret = None
        i = 0
        try:
            while i < len(items):
                w = items[i]
                if w.command not in FENCE_COMMANDS:
                    return mav.MAV_MISSION_UNSUPPORTED, f"item {w.seq}: command {w.command} is not a fence item"
                lat, lon = cv.deg_from_e7(w.x), cv.deg_from_e7(w.y)
                if w.command in (mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                                 mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION):
                    n = int(w.param1)
                    if n < 3 or i + n > len(items):
                        return mav.MAV_MISSION_INVALID_PARAM1, f"item {w.seq}: polygon vertex count {w.param1:g}"
                    verts = [(cv.deg_from_e7(v.x), cv.deg_from_e7(v.y)) for v in items[i:i + n]]
                    polygons.append(FencePolygon(tuple(verts),
                                                 w.command == mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION))
                    i += n
                    continue
                if w.command == mav.MAV_CMD_NAV_FENCE_RETURN_POINT:
                    ret = (lat, lon, w.z)
                elif w.param1 == 0 and self.bridge.dialect.autopilot == mav.MAV_AUTOPILOT_PX4:
                    pass   # PX4 stores it; a point is allowed inside any inclusion zone, so it changes nothing
                else:
                    circles.append(FenceCircle((lat, lon), w.param1,
                                               w.command == mav.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION))
                i += 1
        except ValueError as err:
            return mav.MAV_MISSION_INVALID, str(err)
        self.fence_items = list(items)
        fence = Fence(polygons=tuple(polygons), circles=tuple(circles), breach_return=ret)
        self.bridge.vehicle.set_fence(fence)
        return mav.MAV_MISSION_ACCEPTED, ""

    def _replace_rally(self, items: list[WireItem]) -> tuple[int, str]:
        points = []
        for w in items:
            if w.command != mav.MAV_CMD_NAV_RALLY_POINT:
                return mav.MAV_MISSION_UNSUPPORTED, f"item {w.seq}: command {w.command} is not a rally point"
            lat, lon = cv.deg_from_e7(w.x), cv.deg_from_e7(w.y)
            if not (-90 <= lat <= 90 and -180 <= lon <= 180) or not math.isfinite(w.z):
                return mav.MAV_MISSION_INVALID, f"item {w.seq}: invalid rally point"
            points.append((lat, lon, w.z))
        result = self.bridge.vehicle.set_rally_points(RallyPoints(tuple(points)))
        if not result.ok:
            return mav.MAV_MISSION_DENIED, result.reason
        self.rally_items = list(items)
        return mav.MAV_MISSION_ACCEPTED, ""
