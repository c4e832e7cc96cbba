"""Reading a flight log: ``logs.read(path) -> FlightLog``.

One pass over the file with mcap's ``StreamReader`` collects every record; a numeric channel is decoded
with one ``numpy.frombuffer`` over its concatenated payloads (never per message in Python). A file cut
short by a crash (no summary, a torn last chunk) reads up to its last complete chunk, and says so
(``FlightLog.complete`` is False); one cut before its first chunk (a vehicle killed in its first simulated
second) reads as its metadata and attachments with no channels and no messages, as ``vfc log recover``
rewrites it.

    >>> flight = logs.read("vfc-logs/20261213T120000Z_luukkonen2011_sys1.mcap")   # doctest: +SKIP
    >>> s = flight.series("/vehicle/state")                                        # doctest: +SKIP
    >>> s["t"], s["x"], s["z"]                                                      # doctest: +SKIP
"""

from __future__ import annotations

import json
import math
import os
import struct
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from logs import channels as ch


class LogError(ValueError):
    """A file that is not a vfc flight log (the message names the file and what is wrong)."""


@dataclass
class FlightLog:
    """A flight log read into memory.

    Attributes:
        path: the file.
        metadata: metadata records by name (``run``, ``airframe``, ``params``, ``home``, ``channels``).
        topics: message count per topic.
        complete: True when the file has its summary (it was closed, not killed).
        attachments: (name, bytes) of each attachment (the missions as uploaded).
    """

    path: Path
    metadata: dict[str, dict[str, str]]
    topics: dict[str, int]
    complete: bool
    attachments: list[tuple[str, bytes]] = field(default_factory=list)
    _payloads: dict[str, list[bytes]] = field(default_factory=dict, repr=False)
    _times: dict[str, list[int]] = field(default_factory=dict, repr=False)
    _fields: dict[str, tuple[str, ...]] = field(default_factory=dict, repr=False)

    @property
    def run(self) -> dict[str, Any]:
        """The run's configuration (metadata ``run``, JSON values decoded where they are JSON)."""
        out: dict[str, Any] = {}
        for k, v in self.metadata.get("run", {}).items():
            try:
                out[k] = json.loads(v)
            except ValueError:
                out[k] = v
        return out

    @property
    def time_base_ns(self) -> int:
        """The wall-clock epoch log times count from (log_time = time_base + simulated time)."""
        return int(self.metadata.get("run", {}).get("time_base_ns", "0"))

    @property
    def params(self) -> dict[str, float]:
        """Every parameter's value at the start of the run."""
        return {k: float(v) for k, v in self.metadata.get("params", {}).items()}

    @property
    def duration(self) -> float:
        """Simulated seconds from the first to the last state sample."""
        t = self.series("/vehicle/state")["t"] if self.topics.get("/vehicle/state") else np.zeros(0)
        return float(t[-1] - t[0]) if len(t) > 1 else 0.0

    def raw(self, topic: str) -> list[bytes]:
        """The payloads of ``topic`` in file order."""
        return self._payloads.get(topic, [])

    def log_times(self, topic: str) -> np.ndarray:
        """log_time [ns] of each message of ``topic``."""
        return np.asarray(self._times.get(topic, []), dtype=np.int64)

    def series(self, topic: str) -> dict[str, np.ndarray]:
        """A numeric channel as field name -> array (``t`` in simulated seconds, then its fields)."""
        names = self._fields.get(topic)
        if names is None:
            known = ", ".join(sorted(self._fields)) or "none"
            raise KeyError(f"{self.path}: no numeric channel {topic!r} (numeric channels: {known})")
        payloads = self._payloads.get(topic, [])
        data = np.frombuffer(b"".join(payloads), dtype="<f8").reshape(len(payloads), len(names)) \
            if payloads else np.zeros((0, len(names)))
        return {name: data[:, i] for i, name in enumerate(names)}

    @property
    def events(self) -> list[dict[str, Any]]:
        """Every event (``/events``, foxglove.Log) as a dict with ``t`` in simulated seconds."""
        out = []
        base = self.time_base_ns
        for ns, raw in zip(self._times.get("/events", []), self._payloads.get("/events", [])):
            ev = json.loads(raw)
            ev["t"] = (ns - base) / 1e9
            out.append(ev)
        return out

    def mavlink(self, direction: str = "out") -> list[ch.LoggedFrame]:
        """Every MAVLink frame sent (``"out"``) or received (``"in"``), with ``t`` in simulated seconds."""
        topic = "/mavlink/in" if direction == "in" else "/mavlink/out"
        base = self.time_base_ns
        return [ch.LoggedFrame(**ch.unpack_mavlink_frame(raw), t=(ns - base) / 1e9)
                for ns, raw in zip(self._times.get(topic, []), self._payloads.get(topic, []))]

    def param_changes(self) -> list[tuple[float, str, float, float]]:
        """(t, name, old, new) of every parameter change during the run."""
        return [ch.unpack_param_change(raw) for raw in self._payloads.get(ch.PARAM_TOPIC, [])]

    def missions(self) -> list[dict[str, Any]]:
        """The missions as uploaded (``/mission``: t, items, home); a null parameter (one the file left
        empty) reads back as NaN, as the mission held it. Older logs wrote a bare NaN, read the same."""
        out = []
        for raw in self._payloads.get("/mission", []):
            body = json.loads(raw)
            body["items"] = [[math.nan if v is None else v for v in row] for row in body.get("items", [])]
            out.append(body)
        return out

    @property
    def vehicle_events(self) -> list[dict[str, Any]]:
        """Every event with its kind and mission item (``/vehicle/events``, vfc.Event: t, severity, kind,
        item (or None), mission_current, text). For a log from before that channel, built from ``/events``,
        whose ``name`` then held the kind and ``line`` the item."""
        if self._payloads.get("/vehicle/events"):
            return [json.loads(raw) for raw in self._payloads["/vehicle/events"]]
        return [{"t": e["t"], "severity": None, "kind": e.get("name", ""), "item": e.get("line"),
                 "mission_current": None, "text": e.get("message", "")} for e in self.events]


def read(path: str | os.PathLike[str]) -> FlightLog:
    """Read a vfc flight log (complete, or cut short by a crash)."""
    path = Path(path)
    try:
        f = open(path, "rb")   # noqa: SIM115 - closed below
    except OSError as err:
        raise LogError(f"{path}: cannot open: {err.strerror}") from None
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    payloads: dict[str, list[bytes]] = defaultdict(list)
    times: dict[str, list[int]] = defaultdict(list)
    metadata: dict[str, dict[str, str]] = {}
    attachments: list[tuple[str, bytes]] = []
    complete = False
    try:
        for record in StreamReader(f, record_size_limit=1 << 31).records:
            if isinstance(record, Message):
                c = channels.get(record.channel_id)
                if c is not None:
                    payloads[c.topic].append(record.data)
                    times[c.topic].append(record.log_time)
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Metadata):
                metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Attachment):
                attachments.append((record.name, bytes(record.data)))
            elif isinstance(record, Footer):
                complete = True
    except (McapError, EOFError, ValueError, OSError, struct.error) as err:
        if not channels and not metadata and not attachments:
            raise LogError(f"{path}: not a readable MCAP file ({err or type(err).__name__})") from None
        complete = False    # torn at the end (or before its first chunk): everything before it is kept
    finally:
        f.close()
    if "run" not in metadata and not channels:
        raise LogError(f"{path}: no vfc metadata or channels: not a vfc flight log")
    fields = {}
    for c in channels.values():
        s = schemas.get(c.schema_id)
        if s is not None and s.encoding == "ros1msg" and c.metadata.get("fields"):
            fields[c.topic] = tuple(c.metadata["fields"].split(","))
    topics = {c.topic: len(payloads.get(c.topic, [])) for c in channels.values()}
    return FlightLog(path=path, metadata=metadata, topics=topics, complete=complete, attachments=attachments,
                     _payloads=dict(payloads), _times=dict(times), _fields=fields)
