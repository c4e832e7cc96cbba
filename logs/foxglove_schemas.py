"""Foxglove's well-known message schemas that the log uses, as JSON Schema (draft 2020-12), complete:
every property of the published schema, its ``required`` list, the integer bounds of ``time`` and the enums
(``oneOf`` of ``const`` values) of the log level and the covariance type.

Written from the definitions Foxglove publishes (docs.foxglove.dev, "Message schemas": Log, LogLevel,
FrameTransform, LocationFix, PositionCovarianceType; the generated files are foxglove-sdk
``schemas/jsonschema/{Log,FrameTransform,LocationFix}.json``). No PyPI package ships them as JSON
(``foxglove-sdk`` and ``foxglove-schemas-protobuf`` carry compiled forms), so they are spelled out here;
the titles are the schema names Foxglove keys its panels on.
"""

from __future__ import annotations


def _time(what: str) -> dict:
    return {"type": "object", "title": "time", "description": what,
            "properties": {"sec": {"type": "integer", "minimum": 0},
                           "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}}


def _enum(title: str, description: str, names: tuple[str, ...], what: str) -> dict:
    return {"title": title, "description": description,
            "oneOf": [{"title": name, "const": value, "description": f"{name.replace('_', ' ').lower()} {what}"}
                      for value, name in enumerate(names)]}


def _object(title: str, description: str, fields: dict[str, dict], required: tuple[str, ...]) -> dict:
    return {"title": title, "description": description, "type": "object", "properties": fields,
            "required": list(required)}


def _numbers(title: str, description: str, names: str, what: str) -> dict:
    return _object(title, description, {k: {"type": "number", "description": f"{k} {what}"} for k in names},
                   tuple(names))


_REFERENCE = {"topic": {"type": "string", "description": "Topic of the referenced message"},
              "message_id": {"type": "string", "description": "Identifier of the referenced message"}}

LOG_LEVELS = ("UNKNOWN", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL")   # foxglove.LogLevel, 0..5
POSITION_COVARIANCE_TYPES = ("UNKNOWN", "APPROXIMATED", "DIAGONAL_KNOWN", "KNOWN")   # 0..3

LOG = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    **_object("foxglove.Log", "A log message", {
        "timestamp": _time("Timestamp of log message"),
        "level": _enum("foxglove.LogLevel", "Log level", LOG_LEVELS, "log level"),
        "message": {"type": "string", "description": "Log message"},
        "name": {"type": "string", "description": "Process or node name"},
        "file": {"type": "string", "description": "Filename"},
        "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"},
        "message_id": {"type": "string", "description": "Unique identifier of this message"},
        "lineage": _object("foxglove.LineageInfo", "Lineage information for tracking data provenance", {
            "inputs": {"type": "array", "description": "Input messages that contributed to this one",
                       "items": _object("foxglove.InputReference", "Reference to an input message",
                                        _REFERENCE, ("topic", "message_id"))},
            "processing_node": {"type": "string", "description": "Node that produced this message"},
            "state": _object("foxglove.StateReference", "Reference to the processing node's state",
                             _REFERENCE, ("topic", "message_id")),
        }, ("inputs", "processing_node")),
    }, ("timestamp", "level", "message", "name", "file", "line")),
}

FRAME_TRANSFORM = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    **_object("foxglove.FrameTransform", "A transform between two reference frames in 3D space", {
        "timestamp": _time("Timestamp of transform"),
        "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
        "child_frame_id": {"type": "string", "description": "Name of the child frame"},
        "translation": _numbers("foxglove.Vector3", "Position of the child frame's origin in the parent frame",
                                "xyz", "component"),
        "rotation": _numbers("foxglove.Quaternion", "Orientation of the child frame in the parent frame",
                             "xyzw", "value"),
    }, ("timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation")),
}

LOCATION_FIX = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    **_object("foxglove.LocationFix", "A navigation satellite fix for any Global Navigation Satellite System", {
        "timestamp": _time("Timestamp of the message"),
        "frame_id": {"type": "string", "description": "Frame for the sensor"},
        "latitude": {"type": "number", "description": "Latitude in degrees"},
        "longitude": {"type": "number", "description": "Longitude in degrees"},
        "altitude": {"type": "number", "description": "Altitude in meters"},
        "position_covariance": {"type": "array", "items": {"type": "number"}, "minItems": 9, "maxItems": 9,
                                "description": "Position covariance (m^2), East-North-Up, row-major"},
        "position_covariance_type": _enum("foxglove.PositionCovarianceType", "Type of the covariance",
                                          POSITION_COVARIANCE_TYPES, "position covariance"),
        "heading": {"type": "number", "description": "Heading in radians, clockwise from north"},
        "velocity": _numbers("foxglove.Vector3", "Velocity in local East-North-Up (ENU) frame in m/s", "xyz",
                             "coordinate length"),
        "color": _numbers("foxglove.Color", "Color used to visualize the location", "rgba", "value, 0 to 1"),
        "metadata": {"type": "array", "description": "Additional metadata; keys must be unique",
                     "items": _object("foxglove.KeyValuePair", "A key with its value",
                                      {"key": {"type": "string", "description": "Key"},
                                       "value": {"type": "string", "description": "Value"}}, ("key", "value"))},
    }, ("timestamp", "frame_id", "latitude", "longitude", "altitude", "position_covariance",
        "position_covariance_type")),
}

SCHEMAS = {s["title"]: s for s in (LOG, FRAME_TRANSFORM, LOCATION_FIX)}
