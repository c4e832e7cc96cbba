"""A faster ``mcap.writer.Writer.add_message`` for pre-packed messages, byte-identical to mcap's own.

mcap's pure-Python writer spends most of a message's cost building a ``Message`` record object and writing
its header field by field. ``FastWriter.add_message`` writes the same record (opcode, length, channel id,
sequence, log and publish time, data) with one ``struct.pack`` into the open chunk and keeps the same
message index and statistics. It relies on the internals of the mcap versions it was checked against
(``mcap`` 1.x: ``Writer`` name-mangled fields, ``ChunkBuilder``, ``RecordBuilder._buffer``); when they are
not there it falls back to mcap's own ``add_message``. ``tests/unit/test_mcap_fast.py`` holds the output
byte-identical to the stock writer's.

Memory: mcap keeps a ``ChunkIndex`` (a dataclass and a dict of channel offsets, about 1 kB) per chunk until
``finish`` writes them into the summary; a log flushed every simulated second has 3600 chunks a simulated
hour, and the vehicle's resident memory grew by 4.2 MB an hour for them alone (benchmarks/bench_soak.py).
``FastWriter`` keeps each chunk index as its serialised record instead (``PackedChunkIndexes``, 10 bytes a
channel plus 60), the same bytes ``finish`` would have written.
"""

from __future__ import annotations

import struct

from mcap.data_stream import RecordBuilder
from mcap.records import ChunkIndex, MessageIndex, Opcode
from mcap.writer import Writer

_HEAD = struct.Struct("<BQHIQQ")   # opcode, record length, channel id, sequence, log time, publish time
_HEAD_FIELDS = 2 + 4 + 8 + 8
_MESSAGE = int(Opcode.MESSAGE)   # a plain int: struct packs an IntEnum through a slower path
# mcap's Writer's private fields, by their mangled names (read with getattr: mypy does not mangle names)
_CHUNK_BUILDER, _STATISTICS, _CHUNK_SIZE, _FINALIZE_CHUNK = (
    "_Writer__chunk_builder", "_Writer__statistics", "_Writer__chunk_size", "_Writer__finalize_chunk")


class _Serialised:
    """Records already serialised: ``write`` copies their bytes into the summary."""

    __slots__ = ("data",)

    def __init__(self, data: bytes) -> None:
        self.data = data

    def write(self, stream: RecordBuilder) -> None:
        stream.write(self.data)


class PackedChunkIndexes:
    """Stands in for mcap's list of ``ChunkIndex`` records: ``append`` serialises each into one growing
    buffer; iterating yields the whole buffer once, for ``Writer.finish`` to write (same bytes)."""

    def __init__(self) -> None:
        self._data = bytearray()
        self._count = 0

    def append(self, index: ChunkIndex) -> None:
        """Keep one chunk index (as its record's bytes)."""
        builder = RecordBuilder()
        index.write(builder)
        self._data += builder.end()
        self._count += 1

    def __len__(self) -> int:
        return self._count

    def __iter__(self):
        if self._count:
            yield _Serialised(bytes(self._data))


class _FastMessageIndex(MessageIndex):
    """A MessageIndex that writes its records with one pack (mcap writes two 8-byte fields per message)."""

    def write(self, stream: RecordBuilder) -> None:
        n = len(self.records)
        flat = [v for pair in self.records for v in pair]
        stream.write(struct.pack(f"<BQHI{2 * n}Q", Opcode.MESSAGE_INDEX, 6 + 16 * n, self.channel_id, 16 * n, *flat))


class PackedRecords:
    """The message records of several channels at one time, packed by one ``struct`` (each channel's data a
    fixed-size struct): ``pack(log_time, values, ...)`` gives the records' bytes, exactly what ``add_message``
    of each would write, for ``FastWriter.add_records``.

    Args:
        channels: (channel id, the struct of its data) per record, in the order they are written.
    """

    def __init__(self, channels) -> None:
        self.entries = tuple((cid, _HEAD_FIELDS + data.size) for cid, data in channels)
        self.struct = struct.Struct("<" + "".join("BQHIQQ" + data.format.lstrip("<=") for _, data in channels))
        args = ", ".join(f"{_MESSAGE}, {size}, {cid}, 0, t, t, *v{k}" for k, (cid, size) in enumerate(self.entries))
        params = ", ".join(f"v{k}" for k in range(len(self.entries)))
        namespace = {"pack_struct": self.struct.pack}
        exec(f"def pack(t, {params}):\n    return pack_struct({args})\n", namespace)   # ids and sizes: ints
        self.pack = namespace["pack"]


class FastWriter(Writer):
    """``mcap.writer.Writer`` whose ``add_message`` is a single pack and whose chunk indexes are kept
    serialised (see the module docstring)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if isinstance(getattr(self, "_Writer__chunk_indices", None), list):
            self._Writer__chunk_indices = PackedChunkIndexes()

    def _internals(self):
        try:
            builder = getattr(self, _CHUNK_BUILDER)
            return builder, builder.record_writer._buffer, getattr(self, _STATISTICS), getattr(self, _CHUNK_SIZE)
        except AttributeError:
            return None

    def message_counts(self) -> dict[int, int]:
        """Messages added so far per channel id (mcap's statistics)."""
        return dict(getattr(self, _STATISTICS).channel_message_counts)

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0):
        """Add one message to the open chunk (mcap's semantics, one pack)."""
        if self._internals() is None:
            return super().add_message(channel_id, log_time, data, publish_time, sequence)
        self.add_messages(((channel_id, data),), log_time, publish_time, sequence)
        return None

    def add_messages(self, messages, log_time: int, publish_time: int | None = None, sequence: int = 0) -> None:
        """``add_message`` for each (channel id, data) of ``messages`` in turn, all at ``log_time`` (and
        ``publish_time``, default ``log_time``): the same records, the shared work (times, statistics) done
        once per call and once more after a chunk it fills is written."""
        publish = log_time if publish_time is None else publish_time
        parts = self._internals()
        if parts is None or parts[0] is None:
            for channel_id, data in messages:
                super().add_message(channel_id, log_time, data, publish, sequence)
            return
        builder, buf, stats, chunk_size = parts
        counts = stats.channel_message_counts
        if stats.message_count == 0 or log_time < stats.message_start_time:
            stats.message_start_time = log_time
        if log_time > stats.message_end_time:
            stats.message_end_time = log_time
        pack = _HEAD.pack
        fresh = True
        for channel_id, data in messages:
            if fresh:   # this chunk's times (and its index and buffer, new after a written chunk)
                fresh = False
                if builder.num_messages == 0 or log_time < builder.message_start_time:
                    builder.message_start_time = log_time
                if log_time > builder.message_end_time:
                    builder.message_end_time = log_time
                indices, write, tell = builder.message_indices, buf.write, buf.tell
            counts[channel_id] += 1
            stats.message_count += 1
            index = indices.get(channel_id)
            if not index:
                index = indices[channel_id] = _FastMessageIndex(channel_id=channel_id, records=[])
            offset = tell()
            index.records.append((log_time, offset))
            builder.num_messages += 1
            size = _HEAD_FIELDS + len(data)
            write(pack(_MESSAGE, size, channel_id, sequence, log_time, publish) + data)
            if offset + 9 + size > chunk_size:
                getattr(self, _FINALIZE_CHUNK)()
                builder = getattr(self, _CHUNK_BUILDER)   # mcap's builder, reset, with a new buffer
                buf = builder.record_writer._buffer
                fresh = True

    def add_records(self, records: PackedRecords, log_time: int, blob: bytes) -> None:
        """Add the messages ``records.pack(log_time, ...)`` packed (sequence 0, publish time = log time): one
        write into the open chunk, the same bytes as ``add_messages`` of each, which it falls back to when the
        records would fill the chunk (mcap writes the chunk between two of them)."""
        parts = self._internals()
        entries = records.entries
        if parts is not None and parts[0] is not None:
            builder, buf, stats, chunk_size = parts
            offset = buf.tell()
            if offset + len(blob) <= chunk_size:
                if stats.message_count == 0 or log_time < stats.message_start_time:
                    stats.message_start_time = log_time
                if log_time > stats.message_end_time:
                    stats.message_end_time = log_time
                if builder.num_messages == 0 or log_time < builder.message_start_time:
                    builder.message_start_time = log_time
                if log_time > builder.message_end_time:
                    builder.message_end_time = log_time
                counts, indices = stats.channel_message_counts, builder.message_indices
                for channel_id, size in entries:
                    counts[channel_id] += 1
                    index = indices.get(channel_id)
                    if not index:
                        index = indices[channel_id] = _FastMessageIndex(channel_id=channel_id, records=[])
                    index.records.append((log_time, offset))
                    offset += 9 + size
                stats.message_count += len(entries)
                builder.num_messages += len(entries)
                buf.write(blob)
                return
        messages, at = [], 0
        for channel_id, size in entries:
            messages.append((channel_id, blob[at + 9 + _HEAD_FIELDS:at + 9 + size]))
            at += 9 + size
        self.add_messages(messages, log_time)
