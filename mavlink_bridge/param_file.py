"""ArduPilot's packed parameter file, served as ``@PARAM/param.pck`` over MAVLink FTP.

The format (ArduPilot libraries/AP_Filesystem/AP_Filesystem_Param.cpp, read by QGroundControl's and
MAVProxy's ArduPilot support to load every parameter in one FTP download):

* header: uint16 magic (0x671b; 0x671c when defaults are included), uint16 number of parameters in the
  file, uint16 total number of parameters on the vehicle; little-endian, as everything here;
* per parameter: one byte AP_Param type (1 INT8, 2 INT16, 3 INT32, 4 FLOAT) | flags << 4 (bit 0: a
  default value follows the value), one byte common_len | (name_len - 1) << 4 (name bytes shared with the
  previous name, 0..15, then the rest of the name, 1..16 bytes), the value in its type's size, and with
  the flag the default in the same type;
* zero pad bytes before an entry whose value would otherwise cross a read-block boundary (the block is the
  client's read size), so a block re-read to fill a gap never splits a value.

Query options, as ArduPilot's: ``?start=N`` (skip the first N), ``&count=C`` (at most C), ``withdefaults=1``
(a default after every value that differs from it). Anything else in the query, or a bad number, is an
error (ArduPilot: EINVAL).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mav

MAGIC = 0x671B
MAGIC_WITH_DEFAULTS = 0x671C
HEADER = struct.Struct("<HHH")
# MAV_PARAM_TYPE -> (AP_Param type number, struct format of the value)
AP_TYPES: dict[int, tuple[int, str]] = {
    mav.MAV_PARAM_TYPE_INT8: (1, "<b"), mav.MAV_PARAM_TYPE_INT16: (2, "<h"),
    mav.MAV_PARAM_TYPE_INT32: (3, "<i"), mav.MAV_PARAM_TYPE_REAL32: (4, "<f"),
}
MAX_NAME = 16


@dataclass(frozen=True, slots=True)
class PackedParam:
    """One parameter as the file carries it: name, MAV_PARAM_TYPE (the PARAM_VALUE one), value, default."""

    name: str
    mav_type: int
    value: float
    default: float


@dataclass(frozen=True, slots=True)
class PackOptions:
    """The query options of ``param.pck?...``."""

    start: int = 0
    count: int = 0            # 0: all
    with_defaults: bool = False


def parse_query(query: str) -> PackOptions:
    """The options of ``start=N&count=C&withdefaults=0|1`` (ValueError naming the bad part)."""
    options = {"start": 0, "count": 0, "withdefaults": 0}
    for part in filter(None, query.split("&")):
        key, _, text = part.partition("=")
        if key not in options or not text.isdigit():
            raise ValueError(f"param.pck option {part!r}: expected start=N, count=N or withdefaults=0|1")
        value = int(text)
        if value >= 0xFFFF or (key == "withdefaults" and value > 1):
            raise ValueError(f"param.pck option {part!r} out of range")
        options[key] = value
    return PackOptions(options["start"], options["count"], bool(options["withdefaults"]))


def _entry(param: PackedParam, previous: str, with_default: bool) -> tuple[bytes, int]:
    """(entry bytes without padding, value size) of ``param`` after the name ``previous``."""
    ap_type, fmt = AP_TYPES[param.mav_type]
    name = param.name.encode("ascii")
    if not 0 < len(name) <= MAX_NAME:
        raise ValueError(f"parameter name {param.name!r}: 1 to {MAX_NAME} characters")
    prev = previous.encode("ascii")
    common = 0
    while common < min(len(name), len(prev), 15) and name[common] == prev[common]:
        common += 1
    if common == len(name):     # the whole name is a prefix of the previous one: keep one byte of it
        common -= 1
    rest = name[common:]
    value = int(param.value) if fmt != "<f" else param.value
    data = struct.pack(fmt, value)
    flags = 0
    if with_default:
        flags = 1
        default = int(param.default) if fmt != "<f" else param.default
        data += struct.pack(fmt, default)
    head = bytes((ap_type | flags << 4, common | (len(rest) - 1) << 4))
    return head + rest + data, struct.calcsize(fmt)


def _differs(param: PackedParam) -> bool:
    """Whether the value differs from the default as the file stores them (float32 or the integer)."""
    fmt = AP_TYPES[param.mav_type][1]
    if fmt == "<f":
        return struct.pack(fmt, param.value) != struct.pack(fmt, param.default)
    return int(param.value) != int(param.default)


def pack_params(params: Sequence[PackedParam], options: PackOptions = PackOptions(), block: int = 239) -> bytes:
    """The file for ``params`` (every parameter, in index order) read in blocks of ``block`` bytes."""
    if block <= 0:
        raise ValueError(f"block size {block} must be positive")
    total = len(params)
    if total <= options.start:
        raise ValueError(f"param.pck start={options.start}: the vehicle has {total} parameters")
    chosen = params[options.start:]
    if options.count:
        chosen = chosen[:options.count]
    magic = MAGIC_WITH_DEFAULTS if options.with_defaults else MAGIC
    out = bytearray(HEADER.pack(magic, len(chosen), total))
    previous = ""
    for param in chosen:
        entry, size = _entry(param, previous, options.with_defaults and _differs(param))
        if size > 1:   # a value never crosses a block boundary (AP_Filesystem_Param::pack_param)
            over = (len(out) + len(entry)) % block
            if 0 < over < size:
                out += bytes(size - over)
        out += entry
        previous = param.name
    return bytes(out)
