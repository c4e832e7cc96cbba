"""A QGroundControl survey plan of a given size, in the form QGC saves it (as tests/data/missions/survey.plan,
a real QGC file): a takeoff SimpleItem, one ComplexItem ``"survey"`` whose generated simple items sit in
``TransectStyleComplexItem.Items`` (per transect: turn-around waypoint, camera trigger on
(DO_SET_CAM_TRIGG_DIST 206), transect start, transect end, turn-around waypoint; the trigger off at the
end), then RTL. Null param4 (yaw) on every waypoint, as QGC writes it."""

from __future__ import annotations

import json
import math
from pathlib import Path

HOME = (47.3977419, 8.5455938, 488.0)   # survey.plan's planned home
M_PER_DEG_LAT = 111_320.0


def _waypoint(lat: float, lon: float, alt: float, jump: int) -> dict:
    return {"autoContinue": True, "command": 16, "doJumpId": jump, "frame": 3,
            "params": [0, 0, 0, None, lat, lon, alt], "type": "SimpleItem"}


def _trigger(dist: float, jump: int) -> dict:
    return {"autoContinue": True, "command": 206, "doJumpId": jump, "frame": 2,
            "params": [dist, 0, 1, 0, 0, 0, 0], "type": "SimpleItem"}


def survey_plan(transects: int, length_m: float, spacing_m: float = 25.0, alt: float = 50.0,
                turnaround_m: float = 10.0) -> dict:
    """A lawn-mower survey north-east of HOME: ``transects`` east-west lines of ``length_m``."""
    lat0, lon0 = HOME[0] + 30.0 / M_PER_DEG_LAT, HOME[1]
    m_per_deg_lon = M_PER_DEG_LAT * math.cos(math.radians(lat0))
    items, inner, visual, jump = [], [], [], 2
    items.append({"AMSLAltAboveTerrain": None, "Altitude": alt, "AltitudeMode": 1, "autoContinue": True,
                  "command": 22, "doJumpId": 1, "frame": 3, "params": [0, 0, 0, None, HOME[0], HOME[1], alt],
                  "type": "SimpleItem"})
    for k in range(transects):
        lat = lat0 + k * spacing_m / M_PER_DEG_LAT
        east = [0.0, length_m] if k % 2 == 0 else [length_m, 0.0]
        step = turnaround_m if k % 2 == 0 else -turnaround_m
        pts = [east[0] - step, east[0], east[1], east[1] + step]
        lons = [lon0 + e / m_per_deg_lon for e in pts]
        inner.append(_waypoint(lat, lons[0], alt, jump))
        inner.append(_trigger(spacing_m, jump + 1))
        inner.append(_waypoint(lat, lons[1], alt, jump + 2))
        inner.append(_waypoint(lat, lons[2], alt, jump + 3))
        inner.append(_waypoint(lat, lons[3], alt, jump + 4))
        visual += [[lat, lons[1]], [lat, lons[2]]]
        jump += 5
    inner.append(_trigger(0, jump))
    lat_top = lat0 + (transects - 1) * spacing_m / M_PER_DEG_LAT
    lon_end = lon0 + length_m / m_per_deg_lon
    polygon = [[lat_top, lon0], [lat_top, lon_end], [lat0, lon_end], [lat0, lon0]]
    items.append({
        "TransectStyleComplexItem": {
            "CameraCalc": {"AdjustedFootprintFrontal": spacing_m, "AdjustedFootprintSide": spacing_m,
                           "CameraName": "Manual (no camera specs)", "DistanceMode": 1,
                           "DistanceToSurface": alt, "version": 2},
            "CameraShots": int(transects * length_m / spacing_m), "CameraTriggerInTurnAround": True,
            "HoverAndCapture": False, "Items": inner, "Refly90Degrees": False,
            "TurnAroundDistance": turnaround_m, "VisualTransectPoints": visual, "version": 2},
        "angle": 90, "complexItemType": "survey", "entryLocation": 0, "flyAlternateTransects": False,
        "polygon": polygon, "splitConcavePolygons": False, "type": "ComplexItem", "version": 5})
    items.append({"autoContinue": True, "command": 20, "doJumpId": jump + 1, "frame": 2,
                  "params": [0, 0, 0, 0, 0, 0, 0], "type": "SimpleItem"})
    return {"fileType": "Plan", "geoFence": {"circles": [], "polygons": [], "version": 2},
            "groundStation": "QGroundControl",
            "mission": {"cruiseSpeed": 15, "firmwareType": 3, "globalPlanAltitudeMode": 1, "hoverSpeed": 5,
                        "items": items, "plannedHomePosition": list(HOME), "vehicleType": 2, "version": 2},
            "rallyPoints": {"points": [], "version": 2}, "version": 1}


def write_survey(path: Path, transects: int, length_m: float) -> Path:
    """Write ``survey_plan(transects, length_m)`` to ``path`` (JSON with nulls, as QGC writes)."""
    path.write_text(json.dumps(survey_plan(transects, length_m), indent=4), encoding="utf-8")
    return path
