"""``vfc log export``: a flight log as CSV files or one NumPy ``.npz``, for tools that do not read MCAP.

CSV (``export_csv``): one file per numeric channel, named after its topic (``/vehicle/state`` ->
``vehicle_state.csv``), header = the channel's field names, one row per message, floats written with
``repr`` so they read back bit for bit; plus ``events.csv`` (t, level (foxglove.Log), severity (MAV_SEVERITY),
kind, item (empty: none), mission_current, message: ``/events`` and ``/vehicle/events`` side by side),
``mavlink_in.csv`` / ``mavlink_out.csv`` (t, name, msgid, sysid, compid, link, peer, wall_time, data as
hex), ``params.csv`` (t, name, old, new) and the mission attachments as they are (``mission_N.waypoints``).
Every channel gets its file, header only when it has no message, so each file has exactly as many rows as
the log has messages.

NPZ (``export_npz``): every numeric channel's arrays in one file, keyed ``<channel>.<field>``
(``vehicle_state.x``, ``vehicle_status.mode``...).
"""

from __future__ import annotations

import csv
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from logs import channels as ch
from logs.reader import FlightLog, LogError

# /mavlink/link is a float64 ROS 1 message too (t, gcs_lost), without the "fields" channel metadata.
LINK_FIELDS = tuple(line.split()[1] for line in ch.LINK_SCHEMA.decode().splitlines())
EVENT_COLUMNS = ("t", "level", "severity", "kind", "item", "mission_current", "message")
MAVLINK_COLUMNS = ("t", "name", "msgid", "sysid", "compid", "link", "peer", "wall_time", "data")


def stem(topic: str) -> str:
    """The file / key name of a topic: ``/vehicle/state`` -> ``vehicle_state``."""
    return topic.strip("/").replace("/", "_")


def numeric_tables(flight: FlightLog) -> dict[str, dict[str, np.ndarray]]:
    """Every numeric channel of the log as topic -> field -> array (``/mavlink/link`` included)."""
    tables = {c.topic: flight.series(c.topic) for c in ch.NUMERIC_CHANNELS if c.topic in flight.topics}
    if ch.LINK_TOPIC in flight.topics:
        raw = flight.raw(ch.LINK_TOPIC)
        data = np.frombuffer(b"".join(raw), dtype="<f8").reshape(len(raw), len(LINK_FIELDS))
        tables[ch.LINK_TOPIC] = {name: data[:, i] for i, name in enumerate(LINK_FIELDS)}
    return tables


def _out_dir(out: str | os.PathLike[str]) -> Path:
    d = Path(out)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise LogError(f"-o {d}: cannot create the output directory: {err.strerror or err}") from None
    return d


def _write_csv(path: Path, header: tuple[str, ...], rows) -> Path:
    try:
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(header)
            w.writerows(rows)
    except OSError as err:
        raise LogError(f"{path}: cannot write: {err.strerror or err}") from None
    return path


def _columns(record: Mapping[str, object], names: tuple[str, ...]) -> list[object]:
    return [record[name] for name in names]


def export_csv(flight: FlightLog, out: str | os.PathLike[str]) -> list[Path]:
    """Write the CSV files (see the module docstring) into directory ``out``; return their paths."""
    d = _out_dir(out)
    written = []
    for topic, table in numeric_tables(flight).items():
        names = tuple(table)
        rows = np.column_stack([table[n] for n in names]).tolist() if table[names[0]].size else []
        written.append(_write_csv(d / f"{stem(topic)}.csv", names, rows))
    events = [(e["t"], log.get("level"), e["severity"], e["kind"], e["item"], e["mission_current"], e["text"])
              for e, log in zip(flight.vehicle_events, flight.events)]
    written.append(_write_csv(d / "events.csv", EVENT_COLUMNS, events))
    for direction in ("in", "out"):
        frames = [[*_columns(f, MAVLINK_COLUMNS[:-1]), f["data"].hex()] for f in flight.mavlink(direction)]
        written.append(_write_csv(d / f"mavlink_{direction}.csv", MAVLINK_COLUMNS, frames))
    written.append(_write_csv(d / "params.csv", ("t", "name", "old", "new"), flight.param_changes()))
    for name, data in flight.attachments:
        path = d / Path(name).name
        try:
            path.write_bytes(data)
        except OSError as err:
            raise LogError(f"{path}: cannot write: {err.strerror or err}") from None
        written.append(path)
    return written


def export_npz(flight: FlightLog, out: str | os.PathLike[str]) -> Path:
    """Write every numeric channel's arrays to one ``.npz``: ``out`` itself when it ends in ``.npz``, else
    ``out/<log name>.npz``; return its path."""
    out = Path(out)
    path = out if out.suffix == ".npz" else _out_dir(out) / f"{flight.path.stem}.npz"
    if path is out:
        _out_dir(out.parent)
    arrays = {f"{stem(topic)}.{name}": np.ascontiguousarray(values)
              for topic, table in numeric_tables(flight).items() for name, values in table.items()}
    try:
        np.savez_compressed(path, allow_pickle=False, **arrays)
    except OSError as err:
        raise LogError(f"{path}: cannot write: {err.strerror or err}") from None
    return path
