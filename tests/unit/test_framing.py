"""``mavlink_bridge.framing.frame_v2`` writes pymavlink's own MAVLink 2 frame, byte for byte, for every message of
the dialects the bridge speaks (ardupilotmega; development, whose CURRENT_MODE the PX4 flavour sends; random
field values, all-zero payloads, every sequence number), and pymavlink's parser reads it back."""

from __future__ import annotations

import random

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav
from pymavlink.dialects.v20 import development as mav_dev

from mavlink_bridge import framing

pytestmark = pytest.mark.skipif(not framing.available, reason="fastcrc is not installed")

_INT_RANGES = {"int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-32768, 32767), "uint16_t": (0, 65535),
               "int32_t": (-2 ** 31, 2 ** 31 - 1), "uint32_t": (0, 2 ** 32 - 1),
               "int64_t": (-2 ** 63, 2 ** 63 - 1), "uint64_t": (0, 2 ** 64 - 1), "uint8_t_mavlink_version": (0, 255)}


def _value(rng: random.Random, ftype: str, length: int, zero: bool):
    def one():
        if zero:
            return 0.0 if ftype in ("float", "double") else 0
        if ftype in ("float", "double"):
            return rng.choice([0.0, -1.5, 3.25e7, rng.uniform(-1e3, 1e3)])
        lo, hi = _INT_RANGES[ftype]
        return rng.choice([0, lo, hi, rng.randint(lo, hi)])
    if ftype == "char":
        return b"" if zero else bytes(rng.randint(1, 126) for _ in range(rng.randint(0, max(length, 1))))
    return [one() for _ in range(length)] if length else one()


def _arguments(cls, rng: random.Random, zero: bool) -> list:
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))   # pymavlink lists them in wire order
    return [_value(rng, t, lengths[name], zero) for name, t in zip(cls.fieldnames, cls.fieldtypes)]


@pytest.mark.parametrize("dialect", [mav, mav_dev], ids=["ardupilotmega", "development"])
@pytest.mark.parametrize("zero", [False, True], ids=["random", "all-zero"])
def test_every_dialect_message_frames_as_pymavlink_does(zero, dialect):
    rng = random.Random(15)
    packer = dialect.MAVLink(None, 7, 1)
    parser = dialect.MAVLink(None, 0, 0)
    for msg_id, cls in sorted(dialect.mavlink_map.items()):
        for trial in range(1 if zero else 4):
            seq = rng.randrange(256)
            args = _arguments(cls, rng, zero)
            packer.seq = seq
            want = cls(*args).pack(packer)
            got = framing.frame_v2(cls(*args), seq, 7, 1)   # a message pymavlink never packed
            assert got == want, f"{cls.msgname} (trial {trial}): {got.hex()} != {want.hex()}"
            back = parser.parse_char(got)
            assert back is not None and back.get_msgId() == msg_id and back.get_seq() == seq


def test_trailing_zeros_are_trimmed_to_one_byte():
    frame = framing.frame_v2(mav.MAVLink_heartbeat_message(0, 0, 0, 0, 0, 0), 0, 1, 1)
    assert frame[1] == 1 and len(frame) == 10 + 1 + 2
