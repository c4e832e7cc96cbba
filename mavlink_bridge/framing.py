"""MAVLink 2 frames of pymavlink messages, byte for byte what ``msg.pack(packer)`` writes, at a fifth of its cost.

pymavlink's ``pack`` builds a header object, several bytearrays and a CRC object per frame (about 4.5 us of a
streamed telemetry message's 6 us before the send). ``frame_v2`` packs the payload with the message class's own
``struct`` in one call (a function generated once per class from pymavlink's field tables, in the field order
pymavlink's generated ``pack`` uses), trims the trailing zero bytes as MAVLink 2 does, and takes the CRC
(MCRF4XX over header, payload and the class's CRC extra) from ``fastcrc``, the C CRC pymavlink itself uses.

Only unsigned MAVLink 2 frames are made here; the bridge packs signed and MAVLink 1 frames with pymavlink.
``frame_v2`` leaves the message object as it was (pymavlink's ``pack`` also records the header it wrote in
the object): what the bridge sends is the returned bytes. ``tests/unit/test_framing.py`` holds every message
the bridge sends byte-identical to pymavlink's frame.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mav

_mcrf4xx: Callable[[bytes, int], int] | None
try:
    from fastcrc.crc16 import mcrf4xx as _mcrf4xx  # what pymavlink's own x25crc uses when it is there
except ImportError:   # pragma: no cover - pymavlink 2.4.4x requires fastcrc
    _mcrf4xx = None

_HEADER = struct.Struct("<BBBBBBBHB")   # magic, length, incompat, compat, seq, sysid, compid, msgid (24 bits)
_CRC = struct.Struct("<H")

Payload = Callable[[object], bytes]
_framers: dict[type, tuple[Payload, bytes, int, int]] = {}

available = _mcrf4xx is not None


def _payload_function(cls: Any, sample: object) -> Payload:
    """``payload(msg)``: the message's full payload, packed as pymavlink's generated ``pack`` packs it (wire
    order; arrays element by element; a char array as one bytes field, the raw bytes pymavlink keeps beside
    the decoded text when ``sample`` shows it does)."""
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))   # array_lengths: wire order
    types = dict(zip(cls.fieldnames, cls.fieldtypes))
    args = []
    for name in cls.ordered_fieldnames:
        n = lengths[name]
        if types[name] == "char":
            args.append(f"m._{name}_raw" if hasattr(sample, f"_{name}_raw") else f"m.{name}")
        elif n:
            args += [f"m.{name}[{i}]" for i in range(n)]
        else:
            args.append(f"m.{name}")
    namespace = {"pack": cls.unpacker.pack}
    exec(f"def payload(m):\n    return pack({', '.join(args)})\n", namespace)   # names from pymavlink's tables
    return namespace["payload"]


def _framer(msg: object) -> tuple[Payload, bytes, int, int]:
    cls: Any = type(msg)   # a generated pymavlink message class: its field tables are class attributes
    found = _framers.get(cls)
    if found is None:
        found = _framers[cls] = (_payload_function(cls, msg), bytes((cls.crc_extra,)), cls.id & 0xFFFF,
                                 cls.id >> 16)
    return found


def frame_v2(msg: mav.MAVLink_message, seq: int, sysid: int, compid: int) -> bytes:
    """The unsigned MAVLink 2 frame of ``msg`` with sequence number ``seq`` from ``sysid``/``compid``."""
    payload_of, extra, id_low, id_high = _framer(msg)
    payload = payload_of(msg)
    trimmed = payload.rstrip(b"\x00") or payload[:1]   # MAVLink 2 drops trailing zeros, keeps one byte
    header = _HEADER.pack(253, len(trimmed), 0, 0, seq, sysid, compid, id_low, id_high)
    body = header + trimmed
    return body + _CRC.pack(_mcrf4xx(body[1:] + extra, 0xFFFF))  # type: ignore[misc]  # None: not available
