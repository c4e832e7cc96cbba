"""A finished log's attachments (the missions as uploaded), from its summary: ``read_attachments(f)``.

Read through the summary's attachment index (mcap's ``SeekingReader``), so no message is read: a log
without a summary (cut short by a crash; ``vfc log recover`` rewrites it with one) or one that is not a
readable MCAP file has no attachments here. The file is the caller's (opened and closed by it).
"""

from __future__ import annotations

import struct
from typing import BinaryIO

from mcap.exceptions import McapError
from mcap.reader import SeekingReader


def read_attachments(f: BinaryIO) -> list[tuple[str, bytes]]:
    """(name, bytes) of each attachment of the MCAP file ``f`` in file order ([] without a summary)."""
    try:
        reader = SeekingReader(f)
        if reader.get_summary() is None:
            return []
        return [(a.name, bytes(a.data)) for a in reader.iter_attachments()]
    except (McapError, EOFError, ValueError, OSError, StopIteration, struct.error):
        return []
