"""logs.mcap_fast.FastWriter writes exactly the bytes mcap's own Writer writes (it only skips work)."""

from __future__ import annotations

import io
import random

import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from logs.mcap_fast import FastWriter


def _write(cls, compression, chunk_size: int) -> bytes:
    rng = random.Random(5)
    f = io.BytesIO()
    w = cls(f, compression=compression, chunk_size=chunk_size)
    w.start(profile="", library="test")
    sid = w.register_schema("s", "ros1msg", b"float64 t\n")
    channels = [w.register_channel(f"/c{i}", "ros1", sid) for i in range(4)]
    t = 1_000
    for k in range(3000):
        t += rng.choice((0, 1, 1000, 2500))   # equal and rising times, like ticks
        size = rng.choice((8, 64, 200, 1500))
        w.add_message(rng.choice(channels), t, rng.randbytes(size), t, sequence=k % 7)
        if k % 500 == 250:
            w.add_metadata("m", {"k": str(k)})
    w.finish()
    return f.getvalue()


@pytest.mark.parametrize("compression", [CompressionType.NONE, CompressionType.LZ4, CompressionType.ZSTD])
@pytest.mark.parametrize("chunk_size", [4096, 1 << 20])
def test_fast_writer_is_byte_identical(compression, chunk_size):
    """Same calls, same file, byte for byte, with small chunks (many finalisations) and large ones; and the
    file reads back with every message."""
    fast = _write(FastWriter, compression, chunk_size)
    assert fast == _write(Writer, compression, chunk_size)
    summary = make_reader(io.BytesIO(fast)).get_summary()
    assert summary.statistics.message_count == 3000


def _write_batches(batched: bool, compression, chunk_size: int) -> bytes:
    """Ticks of 1-5 messages at one time each: ``add_messages`` per tick, or mcap's ``add_message`` per message."""
    rng = random.Random(6)
    f = io.BytesIO()
    w = FastWriter(f, compression=compression, chunk_size=chunk_size) if batched else \
        Writer(f, compression=compression, chunk_size=chunk_size)
    w.start(profile="", library="test")
    sid = w.register_schema("s", "ros1msg", b"float64 t\n")
    channels = [w.register_channel(f"/c{i}", "ros1", sid) for i in range(5)]
    t = 1_000
    for _ in range(1500):
        t += rng.choice((0, 1000, 2500))
        tick = [(rng.choice(channels), rng.randbytes(rng.choice((8, 200, 1500)))) for _ in range(rng.randint(1, 5))]
        if batched:
            w.add_messages(tick, t)
        else:
            for channel, data in tick:
                w.add_message(channel, t, data, t)
    w.finish()
    return f.getvalue()


@pytest.mark.parametrize("chunk_size", [4096, 1 << 20])
def test_add_messages_writes_what_add_message_writes(chunk_size):
    """A tick's messages in one ``add_messages`` call: the stock writer's bytes, also when a chunk fills up in
    the middle of a tick (4 kB chunks)."""
    fast = _write_batches(True, CompressionType.LZ4, chunk_size)
    assert fast == _write_batches(False, CompressionType.LZ4, chunk_size)
    assert make_reader(io.BytesIO(fast)).get_summary().statistics.message_count > 1500


def _write_records(packed: bool, chunk_size: int) -> bytes:
    """Ticks of three fixed-size float64 messages (as the log's numeric channels): ``PackedRecords`` and
    ``add_records``, or mcap's ``add_message`` per message."""
    import struct

    from logs.mcap_fast import PackedRecords

    rng = random.Random(7)
    f = io.BytesIO()
    w = FastWriter(f, compression=CompressionType.LZ4, chunk_size=chunk_size) if packed else \
        Writer(f, compression=CompressionType.LZ4, chunk_size=chunk_size)
    w.start(profile="", library="test")
    sid = w.register_schema("s", "ros1msg", b"float64 t\n")
    structs = [struct.Struct(f"<{n}d") for n in (25, 28, 9)]
    channels = [w.register_channel(f"/c{i}", "ros1", sid) for i in range(3)]
    records = PackedRecords(list(zip(channels, structs)))
    t = 1_000
    for _ in range(1500):
        t += rng.choice((0, 1000, 2500))
        values = [tuple(rng.uniform(-1e3, 1e3) for _ in range(s.size // 8)) for s in structs]
        if packed:
            w.add_records(records, t, records.pack(t, *values))
        else:
            for channel, s, v in zip(channels, structs, values):
                w.add_message(channel, t, s.pack(*v), t)
    w.finish()
    return f.getvalue()


@pytest.mark.parametrize("chunk_size", [4096, 1 << 20])
def test_packed_records_write_what_add_message_writes(chunk_size):
    """The log's numeric records packed in one go: the stock writer's bytes, also when the records of a tick
    would fill a chunk (4 kB chunks: the chunk is written between two of them, as mcap writes it)."""
    fast = _write_records(True, chunk_size)
    assert fast == _write_records(False, chunk_size)
    assert make_reader(io.BytesIO(fast)).get_summary().statistics.message_count == 4500
