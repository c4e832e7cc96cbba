"""Mission files: QGroundControl ``.plan`` (JSON) and ``QGC WPL 110`` text (MAVProxy, Mission Planner).

:func:`load_mission` tells the two apart by content, not by file name.

``.plan`` (QGroundControl's own format, as its PlanMasterController / MissionController save it):
``{"fileType": "Plan", "version": 1, "mission": {"version": 2, "items": [...], "plannedHomePosition":
[lat, lon, alt], ...}, "geoFence": {...}, "rallyPoints": {...}}``. ``SimpleItem`` entries carry
``command``, ``frame``, ``params`` (7 numbers, ``null`` = NaN), ``autoContinue`` and ``doJumpId``;
the older form with ``coordinate`` [lat, lon, alt] and 4 params is read too. Survey (``"survey"``) and
corridor scan (``"CorridorScan"``) complex items are flattened, in order, into the simple items QGC
generated and saved under ``TransectStyleComplexItem.Items``. A DO_JUMP's param1 there is the target's
``doJumpId``; it becomes the target's item index, as QGC itself does when loading. Structure scans and
landing patterns store only their geometry (no generated items), so they are rejected with an error that
says so.

``QGC WPL 110``: a header line, then one tab-separated line per item ``seq current frame command p1 p2 p3
p4 x y z autocontinue``. Line seq 0 is HOME (ArduPilot numbering): it becomes ``Mission.home``, not an
item, and a DO_JUMP's param1 (a seq number) becomes ``seq - 1``. A home of latitude = longitude = 0 means
"no home" in both formats (what tools write when they have none).

Every parse error is a :class:`MissionFileError` naming the file, the line (WPL) or JSON path (plan), the
field and the value.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any

from .items import (
    Cmd,
    Fence,
    FenceCircle,
    FencePolygon,
    Mission,
    MissionItem,
    RallyPoints,
)

WPL_HEADER = "QGC WPL 110"
WPL_FIELDS = ("seq", "current", "frame", "command", "param1", "param2", "param3", "param4", "x", "y", "z",
              "autocontinue")
TRANSECT_COMPLEX_TYPES = ("survey", "CorridorScan")
"""QGC complex items whose generated simple items are saved in the file (TransectStyleComplexItem.Items)."""
_GEOMETRY_ONLY = {
    "StructureScan": "a structure scan",
    "fwLandingPattern": "a fixed-wing landing pattern",
    "vtolLandingPattern": "a VTOL landing pattern",
}
# What vfc writes in a .plan's mission section: MAV_AUTOPILOT_ARDUPILOTMEGA, MAV_TYPE_QUADROTOR, QGC's
# default speeds [m/s] and AltitudeModeRelative (QGroundControlQmlGlobal::AltMode).
_PLAN_FIRMWARE, _PLAN_VEHICLE, _PLAN_CRUISE, _PLAN_HOVER, _ALT_RELATIVE, _ALT_ABSOLUTE = 3, 2, 15, 5, 1, 2


class MissionFileError(ValueError):
    """A mission file that cannot be read; ``str()`` is ``"path:where: message"`` where ``where`` is the
    line number (WPL, JSON syntax) or the JSON path of the bad object (plan)."""

    def __init__(self, path: str | os.PathLike[str], where: int | str, message: str) -> None:
        self.path, self.where, self.message = str(path), where, message
        super().__init__(f"{self.path}:{where}: {message}")


def _read_text(path: str | os.PathLike[str]) -> str:
    data = Path(path).read_bytes()
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise MissionFileError(path, data.count(b"\n", 0, exc.start) + 1,
                               f"not UTF-8 text (byte 0x{data[exc.start]:02x})") from None


def load_mission(path: str | os.PathLike[str]) -> Mission:
    """Read a .plan or QGC WPL 110 file (told apart by content) into a :class:`Mission`."""
    text = _read_text(path)
    start = text.lstrip()
    if start.startswith("{"):
        return _PlanReader(path).mission(text)
    if start.startswith("QGC WPL"):
        return _read_wpl(path, text)
    first = start.splitlines()[0][:40] if start else ""
    line = text[: len(text) - len(start)].count("\n") + 1
    raise MissionFileError(path, line, f"not a mission file: expected a '{WPL_HEADER}' header or "
                           f"QGroundControl .plan JSON, got {first!r}")


# --- QGC WPL 110 ------------------------------------------------------------------------------------
def _wpl_value(path: str | os.PathLike[str], line: int, field: str, text: str, kind: type) -> Any:
    try:
        return kind(text)
    except ValueError:
        what = "an integer" if kind is int else "a number"
        raise MissionFileError(path, line, f"field {field!r}: {text!r} is not {what}") from None


def _read_wpl(path: str | os.PathLike[str], text: str) -> Mission:
    rows: list[tuple[int, MissionItem]] = []  # (line number, item), seq 0 (home) included
    header_seen = False
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if not header_seen:
            if line != WPL_HEADER:
                raise MissionFileError(path, number, f"unsupported header {line!r} (expected {WPL_HEADER!r})")
            header_seen = True
            continue
        fields = line.split()
        if len(fields) != len(WPL_FIELDS):
            raise MissionFileError(path, number, f"expected {len(WPL_FIELDS)} tab-separated fields "
                                   f"({' '.join(WPL_FIELDS)}), got {len(fields)}")
        seq, current, frame, command = (_wpl_value(path, number, WPL_FIELDS[k], fields[k], int)
                                        for k in range(4))
        p1, p2, p3, p4, x, y, z = (_wpl_value(path, number, WPL_FIELDS[k], fields[k], float) for k in range(4, 11))
        autocontinue = _wpl_value(path, number, "autocontinue", fields[11], int)
        if seq != len(rows):
            raise MissionFileError(path, number, f"field 'seq': {seq}, expected {len(rows)} "
                                   "(items must be numbered 0, 1, 2, ... with 0 the home position)")
        for field, value in (("current", current), ("autocontinue", autocontinue)):
            if value not in (0, 1):
                raise MissionFileError(path, number, f"field {field!r}: {value} is not 0 or 1")
        try:
            item = MissionItem(command, frame, p1, p2, p3, p4, x, y, z, autocontinue=bool(autocontinue))
        except ValueError as exc:
            raise MissionFileError(path, number, str(exc)) from None
        rows.append((number, item))
    if not header_seen:
        raise MissionFileError(path, 1, f"missing {WPL_HEADER!r} header")
    home = None
    if rows:
        home_item = rows.pop(0)[1]
        home = _home_or_none(home_item.x, home_item.y, home_item.z)
    items = []
    for _number, item in rows:
        if item.command == Cmd.DO_JUMP:
            item = dataclasses.replace(item, param1=item.param1 - 1)  # seq (home = 0) -> item index
        items.append(item)
    return Mission(tuple(items), home)


def _home_or_none(lat: float, lon: float, alt: float) -> tuple[float, float, float] | None:
    return None if lat == 0.0 and lon == 0.0 else (lat, lon, alt)


def _wpl_number(value: float) -> str:
    if math.isfinite(value) and value.is_integer() and abs(value) < 2**53:
        return str(int(value))
    return repr(value)


def save_wpl(mission: Mission, path: str | os.PathLike[str]) -> None:
    """Write ``mission`` as QGC WPL 110 (home on line seq 0; zeros if the mission has none), which
    MAVProxy, Mission Planner and QGroundControl load; :func:`load_mission` reads it back identically."""
    home = mission.home or (0.0, 0.0, 0.0)
    lines = [WPL_HEADER,
             "\t".join(["0", "1", "0", str(int(Cmd.NAV_WAYPOINT)), "0", "0", "0", "0",
                        *(_wpl_number(v) for v in home), "1"])]
    for seq, item in enumerate(mission.items, start=1):
        params = list(item.params)
        if item.command == Cmd.DO_JUMP:
            params[0] += 1  # item index -> seq (home = 0)
        lines.append("\t".join([str(seq), "0", str(int(item.frame)), str(int(item.command)),
                                *(_wpl_number(v) for v in params), str(int(item.autocontinue))]))
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


# --- QGroundControl .plan ---------------------------------------------------------------------------
_KINDS: dict[str, type | tuple[type, ...]] = {
    "an integer": int, "a number": (int, float), "true or false": bool, "a list": list, "an object": dict,
    "a string": str}


class _PlanReader:
    """Reads one .plan file; every error names the file, the JSON path and the field."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = path

    def fail(self, where: str | int, message: str) -> MissionFileError:
        return MissionFileError(self.path, where, message)

    def field(self, obj: dict[str, Any], key: str, where: str, kind: str, required: bool = True,
              default: Any = None) -> Any:
        if key not in obj:
            if required:
                raise self.fail(where, f"field {key!r} is missing")
            return default
        return self.check(obj[key], where, key, kind)

    def check(self, value: Any, where: str, label: str, kind: str) -> Any:
        ok = isinstance(value, _KINDS[kind]) and (kind == "true or false" or not isinstance(value, bool))
        if kind == "an integer" and isinstance(value, float) and not isinstance(value, bool) \
                and value.is_integer():
            return int(value)
        if not ok:
            raise self.fail(where, f"field {label!r}: {json.dumps(value)} is not {kind}")
        return value

    def number_or_null(self, value: Any, where: str, label: str) -> float:
        if value is None:
            return math.nan
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(where, f"field {label!r}: {json.dumps(value)} is not a number or null")
        return float(value)

    def coordinate(self, value: Any, where: str, label: str, size: int) -> tuple[float, ...]:
        """[lat, lon] or [lat, lon, alt] with latitude/longitude range checks."""
        self.check(value, where, label, "a list")
        if len(value) != size:
            raise self.fail(where, f"field {label!r}: {json.dumps(value)} must have {size} values "
                            f"({'lat, lon, alt' if size == 3 else 'lat, lon'})")
        coords = tuple(self.number_or_null(v, where, f"{label}[{k}]") for k, v in enumerate(value))
        for k, bound, name in ((0, 90.0, "latitude"), (1, 180.0, "longitude")):
            if not -bound <= coords[k] <= bound:
                raise self.fail(where, f"field '{label}[{k}]': {name} {coords[k]!r} must be in "
                                f"[{-bound:g}, {bound:g}]")
        return coords

    # --- structure ----------------------------------------------------------------------------------
    def mission(self, text: str) -> Mission:
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as exc:
            raise self.fail(exc.lineno, f"invalid JSON: {exc.msg} (column {exc.colno})") from None
        self.check(doc, "(top level)", "(document)", "an object")
        file_type = self.field(doc, "fileType", "(top level)", "a string")
        if file_type != "Plan":
            raise self.fail("fileType", f"field 'fileType': {file_type!r} is not 'Plan' (only "
                            "QGroundControl .plan files are read)")
        version = self.field(doc, "version", "(top level)", "an integer")
        if version != 1:
            raise self.fail("version", f"field 'version': plan file version {version} is not supported "
                            "(expected 1)")
        section = self.field(doc, "mission", "(top level)", "an object")
        mission_version = self.field(section, "version", "mission", "an integer")
        if mission_version != 2:
            raise self.fail("mission", f"field 'version': mission version {mission_version} is not "
                            "supported (expected 2; re-save the plan with a current QGroundControl)")
        home = None
        if "plannedHomePosition" in section:
            lat, lon, alt = self.coordinate(section["plannedHomePosition"], "mission",
                                            "plannedHomePosition", 3)
            home = _home_or_none(lat, lon, alt)
        items, wheres, jump_ids = self.items(self.field(section, "items", "mission", "a list"))
        items = self.resolve_jumps(items, wheres, jump_ids)
        fence = self.fence(doc["geoFence"]) if "geoFence" in doc else None
        rally = self.rally(doc["rallyPoints"]) if "rallyPoints" in doc else None
        return Mission(tuple(items), home, fence, rally)

    def items(self, entries: list[Any]) -> tuple[list[MissionItem], list[str], list[int | None]]:
        items: list[MissionItem] = []
        wheres: list[str] = []
        jump_ids: list[int | None] = []
        for k, entry in enumerate(entries):
            where = f"mission.items[{k}]"
            self.check(entry, where, "(item)", "an object")
            kind = self.field(entry, "type", where, "a string")
            if kind == "SimpleItem":
                subs = [(entry, where)]
            elif kind == "ComplexItem":
                subs = self.complex_item(entry, where)
            else:
                raise self.fail(where, f"field 'type': {kind!r} is not 'SimpleItem' or 'ComplexItem'")
            for obj, sub_where in subs:
                item, jump_id = self.simple_item(obj, sub_where)
                items.append(item)
                wheres.append(sub_where)
                jump_ids.append(jump_id)
        return items, wheres, jump_ids

    def complex_item(self, entry: dict[str, Any], where: str) -> list[tuple[dict[str, Any], str]]:
        complex_type = self.field(entry, "complexItemType", where, "a string")
        if complex_type in _GEOMETRY_ONLY:
            raise self.fail(where, f"field 'complexItemType': {complex_type!r} is "
                            f"{_GEOMETRY_ONLY[complex_type]}, "
                            "which QGroundControl saves as geometry only (no generated mission items), so "
                            "vfc cannot fly it: upload it from QGroundControl to a vehicle and save the "
                            "downloaded mission as a .waypoints file, or replace it by simple items")
        if complex_type not in TRANSECT_COMPLEX_TYPES:
            raise self.fail(where, f"field 'complexItemType': {complex_type!r} is not supported "
                            f"(supported: {', '.join(TRANSECT_COMPLEX_TYPES)})")
        inner_where = f"{where}.TransectStyleComplexItem"
        inner = self.field(entry, "TransectStyleComplexItem", where, "an object")
        generated = self.field(inner, "Items", inner_where, "a list")
        subs = []
        for k, obj in enumerate(generated):
            sub_where = f"{inner_where}.Items[{k}]"
            self.check(obj, sub_where, "(item)", "an object")
            kind = self.field(obj, "type", sub_where, "a string")
            if kind != "SimpleItem":
                raise self.fail(sub_where, f"field 'type': {kind!r} is not 'SimpleItem'")
            subs.append((obj, sub_where))
        return subs

    def simple_item(self, obj: dict[str, Any], where: str) -> tuple[MissionItem, int | None]:
        command = self.field(obj, "command", where, "an integer")
        frame = self.field(obj, "frame", where, "an integer")
        autocontinue = self.field(obj, "autoContinue", where, "true or false")
        jump_id = self.field(obj, "doJumpId", where, "an integer", required=False)
        raw = self.field(obj, "params", where, "a list")
        if "coordinate" in obj:  # QGC's older item format: 4 params + coordinate [lat, lon, alt]
            if len(raw) != 4:
                raise self.fail(where, f"field 'params': {len(raw)} values, expected 4 with 'coordinate'")
            coord = self.check(obj["coordinate"], where, "coordinate", "a list")
            if len(coord) != 3:
                raise self.fail(where, f"field 'coordinate': {json.dumps(coord)} must have 3 values")
            raw = [*raw, *coord]
        elif len(raw) != 7:
            raise self.fail(where, f"field 'params': {len(raw)} values, expected 7")
        p1, p2, p3, p4, x, y, z = (self.number_or_null(v, where, f"params[{k}]") for k, v in enumerate(raw))
        try:
            item = MissionItem(command, frame, p1, p2, p3, p4, x, y, z, autocontinue=autocontinue)
        except ValueError as exc:
            raise self.fail(where, str(exc)) from None
        return item, jump_id

    def resolve_jumps(self, items: list[MissionItem], wheres: list[str],
                      jump_ids: list[int | None]) -> list[MissionItem]:
        index_of: dict[int, int] = {}
        for index, jump_id in enumerate(jump_ids):
            if jump_id is not None:
                index_of.setdefault(jump_id, index)
        resolved = []
        for item, where in zip(items, wheres):
            if item.command == Cmd.DO_JUMP:
                target = item.param1
                if not (math.isfinite(target) and target.is_integer() and int(target) in index_of):
                    raise self.fail(where, f"field 'params[0]': DO_JUMP target doJumpId {target:g} matches "
                                    "no item's doJumpId")
                item = dataclasses.replace(item, param1=float(index_of[int(target)]))
            resolved.append(item)
        return resolved

    def fence(self, section: Any) -> Fence | None:
        where = "geoFence"
        self.check(section, where, "geoFence", "an object")
        version = self.field(section, "version", where, "an integer")
        polygons: list[FencePolygon] = []
        circles: list[FenceCircle] = []
        if version == 1:  # one inclusion polygon
            vertices = self.field(section, "polygon", where, "a list", required=False, default=[])
            if vertices:
                polygons.append(self.polygon(vertices, True, f"{where}.polygon"))
        elif version == 2:
            for k, obj in enumerate(self.field(section, "polygons", where, "a list")):
                sub = f"{where}.polygons[{k}]"
                self.check(obj, sub, "(polygon)", "an object")
                inclusion = self.field(obj, "inclusion", sub, "true or false")
                polygons.append(self.polygon(self.field(obj, "polygon", sub, "a list"), inclusion, sub))
            for k, obj in enumerate(self.field(section, "circles", where, "a list")):
                sub = f"{where}.circles[{k}]"
                self.check(obj, sub, "(circle)", "an object")
                inclusion = self.field(obj, "inclusion", sub, "true or false")
                circle = self.field(obj, "circle", sub, "an object")
                center = self.coordinate(self.field(circle, "center", f"{sub}.circle", "a list"),
                                         f"{sub}.circle", "center", 2)
                radius = self.field(circle, "radius", f"{sub}.circle", "a number")
                if not (math.isfinite(radius) and radius > 0):
                    raise self.fail(f"{sub}.circle", f"field 'radius': {radius!r} must be > 0 m")
                circles.append(FenceCircle((center[0], center[1]), float(radius), inclusion))
        else:
            raise self.fail(where, f"field 'version': geofence version {version} is not supported (1 or 2)")
        breach = None
        if "breachReturn" in section:
            breach = self.coordinate(section["breachReturn"], where, "breachReturn", 3)
        if not polygons and not circles and breach is None:
            return None
        return Fence(tuple(polygons), tuple(circles), breach)  # type: ignore[arg-type]

    def polygon(self, vertices: list[Any], inclusion: bool, where: str) -> FencePolygon:
        points = [self.coordinate(v, where, f"polygon[{k}]", 2) for k, v in enumerate(vertices)]
        if len(points) < 3:
            raise self.fail(where, f"field 'polygon': {len(points)} vertices, a polygon needs at least 3")
        return FencePolygon(tuple((p[0], p[1]) for p in points), inclusion)

    def rally(self, section: Any) -> RallyPoints | None:
        where = "rallyPoints"
        self.check(section, where, "rallyPoints", "an object")
        version = self.field(section, "version", where, "an integer")
        if version not in (1, 2):
            raise self.fail(where, f"field 'version': rally point version {version} is not supported "
                            "(1 or 2)")
        points = [self.coordinate(p, where, f"points[{k}]", 3)
                  for k, p in enumerate(self.field(section, "points", where, "a list"))]
        return RallyPoints(tuple(points)) if points else None  # type: ignore[arg-type]


def _json_number(value: float) -> float | int | None:
    """NaN -> null (as QGC writes it), integral values without a fraction (as Qt writes doubles)."""
    if math.isnan(value):
        return None
    if math.isfinite(value) and value.is_integer() and abs(value) < 2**53:
        return int(value)
    return value


def _plan_item(item: MissionItem, index: int, n_items: int) -> dict[str, Any]:
    params = list(item.params)
    if item.command == Cmd.DO_JUMP:
        target = params[0]
        if not (target.is_integer() and 0 <= target < n_items):
            raise ValueError(f"item {index} DO_JUMP: target index {target!r} is not an item of this mission "
                             f"(0 to {n_items - 1}), so it has no doJumpId to point at")
        params[0] = target + 1  # item index -> doJumpId
    obj: dict[str, Any] = {
        "autoContinue": item.autocontinue,
        "command": int(item.command),
        "doJumpId": index + 1,
        "frame": int(item.frame),
        "params": [_json_number(v) for v in params],
        "type": "SimpleItem",
    }
    if item.has_position and item.frame in (3, 0):  # QGC's editor keys (AltitudeModeRelative / Absolute)
        obj.update({"AMSLAltAboveTerrain": None, "Altitude": _json_number(item.z),
                    "AltitudeMode": _ALT_RELATIVE if item.frame == 3 else _ALT_ABSOLUTE})
    return obj


def save_plan(mission: Mission, path: str | os.PathLike[str]) -> None:
    """Write ``mission`` as a QGroundControl .plan (QGC's key names and layout), with its fence and rally
    points; :func:`load_mission` reads it back identically. Complex items are written as the simple items
    they were flattened to. ValueError for a DO_JUMP whose target is not an item index."""
    n = len(mission.items)
    home = mission.home or (0.0, 0.0, 0.0)
    fence = mission.fence or Fence()
    rally = mission.rally or RallyPoints()
    geofence: dict[str, Any] = {
        "circles": [{"circle": {"center": list(c.center), "radius": _json_number(c.radius)},
                     "inclusion": c.inclusion, "version": 1} for c in fence.circles],
        "polygons": [{"inclusion": p.inclusion, "polygon": [list(v) for v in p.vertices], "version": 1}
                     for p in fence.polygons],
        "version": 2,
    }
    if fence.breach_return is not None:
        geofence["breachReturn"] = [_json_number(v) for v in fence.breach_return]
    doc = {
        "fileType": "Plan",
        "geoFence": geofence,
        "groundStation": "vfc",
        "mission": {
            "cruiseSpeed": _PLAN_CRUISE,
            "firmwareType": _PLAN_FIRMWARE,
            "globalPlanAltitudeMode": _ALT_RELATIVE,
            "hoverSpeed": _PLAN_HOVER,
            "items": [_plan_item(item, i, n) for i, item in enumerate(mission.items)],
            "plannedHomePosition": [_json_number(v) for v in home],
            "vehicleType": _PLAN_VEHICLE,
            "version": 2,
        },
        "rallyPoints": {"points": [[_json_number(v) for v in p] for p in rally.points], "version": 2},
        "version": 1,
    }
    Path(path).write_text(json.dumps(doc, indent=4, sort_keys=True, allow_nan=False) + "\n", encoding="utf-8")
