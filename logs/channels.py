"""The log's channels: topic, schema, encoding and the field layout each message carries.

Numeric channels are ROS 1 messages of ``float64`` fields only, so their bytes are exactly
``struct.pack('<Nd', ...)``: Foxglove decodes them (``ros1`` / ``ros1msg``) with no setup, a reader decodes a
whole channel with one ``numpy.frombuffer``, and writing one costs a struct pack. Every numeric message
starts with ``t``, simulated seconds. Frames and units: ENU world, FLU body, SI (as inside ``sim`` and
``vfc``), angles in radians.

Foxglove's well-known schemas (JSON encoding, JSON Schema) make the 3D panel and the map work with no
setup: ``/tf`` (``foxglove.FrameTransform``, ``world`` -> ``base_link``, ENU is Foxglove's z-up world) and
``/vehicle/gps`` (``foxglove.LocationFix``); ``/events`` is ``foxglove.Log`` (its fields as Foxglove means
them: ``name`` the process, "vfc"; no source ``file`` or ``line``), and ``/vehicle/events`` (``vfc.Event``)
carries each event's kind and mission item.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from typing import TypedDict

from logs.foxglove_schemas import SCHEMAS as FOXGLOVE_SCHEMAS
from vfc.types import LandedState, Mode


@dataclass(frozen=True)
class NumericChannel:
    """A channel of float64 fields (a ROS 1 message of ``float64`` fields)."""

    topic: str
    schema_name: str
    fields: tuple[str, ...]
    doc: str

    @property
    def packer(self) -> struct.Struct:
        """The struct that packs one message (little-endian float64 fields)."""
        return struct.Struct(f"<{len(self.fields)}d")

    @property
    def schema_text(self) -> bytes:
        """The ROS 1 message definition."""
        return "".join(f"float64 {f}\n" for f in self.fields).encode()


def _f(*names: str) -> tuple[str, ...]:
    return names


STATE = NumericChannel(
    "/vehicle/state", "vfc_msgs/VehicleState",
    _f("t", "x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "p", "q", "r",
       "qw", "qx", "qy", "qz", "fx", "fy", "fz", "wind_x", "wind_y", "wind_z", "on_ground", "crashed"),
    "True state of the airframe: position [m] and velocity [m/s] ENU, ZYX Euler angles [rad], body rates FLU "
    "[rad/s], attitude quaternion (w, x, y, z) body->world, specific force FLU [m/s^2], wind ENU [m/s], "
    "on_ground and crashed (0/1).")
ESTIMATE = NumericChannel(
    "/vehicle/estimate", "vfc_msgs/Estimate",
    _f("t", "x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az", "roll", "pitch", "yaw", "p", "q", "r",
       "attitude_ok", "altitude_ok", "position_ok", "err_x", "err_y", "err_z", "err_vx", "err_vy", "err_vz",
       "err_roll", "err_pitch", "err_yaw"),
    "What the controller believes: position, velocity, acceleration ENU, Euler angles, body rates, health flags "
    "(0/1), and its error against the truth (estimate - truth, angles wrapped).")
SENSORS = NumericChannel(
    "/vehicle/sensors", "vfc_msgs/Sensors",
    _f("t", "gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z", "baro_pressure", "baro_alt",
       "gps_fix", "gps_lat", "gps_lon", "gps_alt", "gps_ve", "gps_vn", "gps_vu", "mag_x", "mag_y", "mag_z",
       "mag_heading"),
    "Latest sample of each sensor: gyro FLU [rad/s], accelerometer specific force FLU [m/s^2], pressure [Pa] "
    "and pressure altitude AMSL [m], GPS fix type, latitude/longitude [deg], altitude AMSL [m], velocity ENU "
    "[m/s], magnetic field FLU [G] and heading [rad, clockwise from north].")
SETPOINT = NumericChannel(
    "/vehicle/setpoint", "vfc_msgs/Setpoint",
    _f("t", "x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az", "roll", "pitch", "yaw", "yaw_rate", "thrust"),
    "The position reference (position [m], velocity [m/s], acceleration [m/s^2] ENU) and the attitude target "
    "(ZYX angles [rad], yaw rate [rad/s], total thrust [N]).")
MOTORS = NumericChannel(
    "/vehicle/motors", "vfc_msgs/Motors",
    _f("t", "cmd1", "cmd2", "cmd3", "cmd4", "actual1", "actual2", "actual3", "actual4"),
    "Commanded and actual rotor speeds [rad/s], paper numbering.")
STATUS = NumericChannel(
    "/vehicle/status", "vfc_msgs/Status",
    _f("t", "mode", "armed", "landed_state", "battery_voltage", "battery_current", "battery_remaining",
       "battery_consumed_mah", "mission_current", "mission_count", "failsafes", "gps_fix", "crashed",
       "xtrack_error", "wp_distance"),
    "Mode (index into MODES), armed (0/1), landed state (index into LANDED_STATES), battery voltage [V], "
    "current [A], remaining (0..1), consumed [mAh], mission item (vfc index, -1 none) and count, failsafes "
    "(bitmask of FAILSAFE_BITS), GPS 3D fix (0/1), crashed (0/1), cross-track error and waypoint distance [m].")

NUMERIC_CHANNELS = (STATE, ESTIMATE, SENSORS, SETPOINT, MOTORS, STATUS)

MODES: tuple[Mode, ...] = tuple(Mode)
LANDED_STATES: tuple[LandedState, ...] = tuple(LandedState)
FAILSAFE_BITS = {"gcs": 1, "battery_low": 2, "battery_critical": 4, "fence": 8, "gps": 16, "crash": 32,
                 "baro": 64}

# ROS 1 message of one MAVLink frame as it crossed the wire.
MAVLINK_SCHEMA_NAME = "vfc_msgs/MavlinkFrame"
MAVLINK_SCHEMA = (b"string name\nuint32 msgid\nuint8 sysid\nuint8 compid\nuint8 link\nstring peer\n"
                  b"float64 wall_time\nuint8[] data\n")
MAVLINK_TOPICS = ("/mavlink/in", "/mavlink/out")


def pack_mavlink_frame(name: str, msgid: int, sysid: int, compid: int, link: int, peer: str,
                       wall_time: float, data: bytes) -> bytes:
    """A ``vfc_msgs/MavlinkFrame`` in ROS 1 serialisation (strings and arrays: uint32 length + bytes)."""
    n, p = name.encode(), peer.encode()
    return b"".join((struct.pack("<I", len(n)), n, struct.pack("<IBBB", msgid, sysid, compid, link),
                     struct.pack("<I", len(p)), p, struct.pack("<dI", wall_time, len(data)), data))


class MavlinkFrame(TypedDict):
    """The fields of a ``vfc_msgs/MavlinkFrame``."""

    name: str
    msgid: int
    sysid: int
    compid: int
    link: int
    peer: str
    wall_time: float
    data: bytes


class LoggedFrame(MavlinkFrame):
    """A ``MavlinkFrame`` as ``FlightLog.mavlink`` returns it, with ``t``: its simulated time [s]."""

    t: float


def unpack_mavlink_frame(buf: bytes) -> MavlinkFrame:
    """The fields of a ``vfc_msgs/MavlinkFrame``."""
    (n,) = struct.unpack_from("<I", buf, 0)
    o = 4 + n
    name = buf[4:o].decode()
    msgid, sysid, compid, link = struct.unpack_from("<IBBB", buf, o)
    o += 7
    (pn,) = struct.unpack_from("<I", buf, o)
    peer = buf[o + 4:o + 4 + pn].decode()
    o += 4 + pn
    wall_time, dn = struct.unpack_from("<dI", buf, o)
    o += 12
    return {"name": name, "msgid": msgid, "sysid": sysid, "compid": compid, "link": link, "peer": peer,
            "wall_time": wall_time, "data": bytes(buf[o:o + dn])}


PARAM_SCHEMA_NAME = "vfc_msgs/ParamChange"
PARAM_SCHEMA = b"float64 t\nstring name\nfloat64 old\nfloat64 new\n"
PARAM_TOPIC = "/params"


def pack_param_change(t: float, name: str, old: float, new: float) -> bytes:
    """A ``vfc_msgs/ParamChange`` (t [s], name, old and new value)."""
    b = name.encode()
    return struct.pack("<dI", t, len(b)) + b + struct.pack("<dd", old, new)


def unpack_param_change(buf: bytes) -> tuple[float, str, float, float]:
    """(t, name, old, new) of a ``vfc_msgs/ParamChange``."""
    t, n = struct.unpack_from("<dI", buf, 0)
    name = buf[12:12 + n].decode()
    old, new = struct.unpack_from("<dd", buf, 12 + n)
    return t, name, old, new


LINK_TOPIC = "/mavlink/link"
LINK_SCHEMA_NAME = "vfc_msgs/LinkState"
LINK_SCHEMA = b"float64 t\nfloat64 gcs_lost\n"

# The JSON channels: Foxglove's well-known schemas (complete, ``logs.foxglove_schemas``) and two of vfc's own.
_NUMBER_OR_NULL = {"type": ["number", "null"]}
JSON_SCHEMAS: dict[str, dict] = {
    **FOXGLOVE_SCHEMAS,
    "vfc.Mission": {
        "$schema": "https://json-schema.org/draft/2020-12/schema", "title": "vfc.Mission", "type": "object",
        "description": "A mission as uploaded: t [s simulated], items as MAVLink numbers, home",
        "properties": {
            "t": {"type": "number", "description": "Simulated time of the upload [s]"},
            "items": {"type": "array", "description": "[command, frame, param1, param2, param3, param4, x (lat "
                      "deg), y (lon deg), z (alt m), autocontinue]; a null param is one the file left empty",
                      "items": {"type": "array", "minItems": 10, "maxItems": 10,
                                "prefixItems": [{"type": "integer"}, {"type": "integer"}, *[_NUMBER_OR_NULL] * 7,
                                                {"type": "integer"}]}},
            "home": {"type": "array", "items": {"type": "number"},
                     "description": "lat [deg], lon [deg], alt [m AMSL] of the file's home; empty if none"}},
        "required": ["t", "items", "home"]},
    "vfc.Event": {
        "$schema": "https://json-schema.org/draft/2020-12/schema", "title": "vfc.Event", "type": "object",
        "description": "An event of the flight controller with its machine-readable kind and mission item",
        "properties": {
            "t": {"type": "number", "description": "Simulated time [s]"},
            "severity": {"type": "integer", "minimum": 0, "maximum": 7,
                         "description": "MAV_SEVERITY (RFC 5424): 0 EMERGENCY .. 7 DEBUG"},
            "kind": {"type": "string", "description": "mode, arm, prearm, takeoff, land, failsafe, "
                     "mission_reached, mission_complete, mission, payload, param, signing, ..."},
            "item": {"type": ["integer", "null"], "minimum": 0,
                     "description": "The mission item it concerns (vfc index, 0 = first after home) or null"},
            "mission_current": {"type": "integer", "minimum": -1,
                                "description": "The mission's current item when it happened (-1: none)"},
            "text": {"type": "string", "description": "The text (also sent as STATUSTEXT)"}},
        "required": ["t", "severity", "kind", "item", "mission_current", "text"]},
}
JSON_CHANNELS = {"/events": "foxglove.Log", "/vehicle/events": "vfc.Event", "/tf": "foxglove.FrameTransform",
                 "/vehicle/gps": "foxglove.LocationFix", "/mission": "vfc.Mission"}
EVENT_PROCESS = "vfc"   # foxglove.Log name: the process that logged it

# foxglove.Log levels from the events' MAV_SEVERITY (RFC 5424): EMERGENCY is FATAL (the vehicle is lost:
# a crash); ALERT, CRITICAL and ERROR are ERROR (failsafes, refused arming: the flight goes on); WARNING is
# WARNING; NOTICE and INFO are INFO; DEBUG is DEBUG.
LOG_LEVEL = {0: 5, 1: 4, 2: 4, 3: 4, 4: 3, 5: 2, 6: 2, 7: 1}


def schema_bytes(name: str) -> bytes:
    """The JSON Schema text of a JSON channel's schema."""
    return json.dumps(JSON_SCHEMAS[name]).encode()
