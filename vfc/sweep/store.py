"""The results file of a sweep: one CSV row per run, appended and flushed to disk as each run arrives.

CSV, not Parquet: a Parquet file is readable only once its footer is written, so a sweep killed mid-way
would leave nothing; a CSV row is on disk the moment it is written (``fsync``), a torn last line is dropped
on reopening, and ``--resume`` reads the keys already there. Floats are written by ``repr``, so they read
back bit for bit. ``read_results`` gives a ``pyarrow.Table`` (write it as Parquet with
``pyarrow.parquet.write_table`` when the sweep is done).
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

from vfc.sweep.worker import RESULT_COLUMNS

INT_COLUMNS = {"seed", "items_reached", "items_total"}
BOOL_COLUMNS = {"completed", "crashed"}
STR_COLUMNS = {"key", "mission", "airframe", "fault", "ended_by", "ended_detail", "failsafes", "worker",
               "error", "log"}


class ResultsFileError(ValueError):
    """A results file that does not fit the sweep (another sweep's columns, a bad value)."""


def columns_for(axis_columns: list[str]) -> list[str]:
    """Every column of a results file: the key, the mission, the axis values, the results."""
    return ["key", "mission", *axis_columns, *RESULT_COLUMNS]


def _text(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _value(column: str, text: str):
    if column in STR_COLUMNS:
        return (text or None) if column == "log" else text
    if text == "":
        return None
    if column in BOOL_COLUMNS:
        if text not in ("True", "False"):
            raise ResultsFileError(f"column {column}: {text!r} is not True or False")
        return text == "True"
    try:
        return int(text) if column in INT_COLUMNS else float(text)
    except ValueError:
        raise ResultsFileError(f"column {column}: {text!r} is not a number") from None


class ResultsFile:
    """Append-only rows of one sweep (module doc). ``open`` creates it or, to resume, reads what is there."""

    def __init__(self, path: str | os.PathLike[str], columns: list[str]) -> None:
        self.path = Path(path)
        self.columns = columns
        self.rows: dict[str, dict] = {}
        self._file: io.TextIOWrapper | None = None

    def open(self, resume: bool) -> ResultsFile:
        if self.path.exists() and self.path.stat().st_size > 0:
            if not resume:
                raise ResultsFileError(f"{self.path}: exists; --resume to run only what it lacks, or name "
                                       "another file")
            _drop_torn_line(self.path)
            header, rows = _read(self.path)
            if header != self.columns:
                raise ResultsFileError(f"{self.path}: its columns ({', '.join(header)}) are not this sweep's "
                                       f"({', '.join(self.columns)})")
            self.rows = {row["key"]: row for row in rows}
            self._file = open(self.path, "a", newline="", encoding="utf-8")  # noqa: SIM115 (open until close())
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "w", newline="", encoding="utf-8")  # noqa: SIM115 (open until close())
            self._write([*self.columns])
        return self

    def add(self, row: dict) -> bool:
        """Append ``row`` (on disk when this returns); False when its key is already there."""
        if row["key"] in self.rows:
            return False
        self._write([_text(row.get(c)) for c in self.columns])
        self.rows[row["key"]] = {c: row.get(c) for c in self.columns}
        return True

    def _write(self, fields: list[str]) -> None:
        assert self._file is not None
        csv.writer(self._file, lineterminator="\n").writerow(fields)
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def _drop_torn_line(path: Path) -> None:
    """A sweep killed while writing a row leaves a last line without its newline: cut it off."""
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with open(path, "r+b") as f:
            f.truncate(data.rfind(b"\n") + 1)


def _read(path: Path) -> tuple[list[str], list[dict]]:
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader, [])
        rows = []
        for n, fields in enumerate(reader, start=2):
            if len(fields) != len(header):
                raise ResultsFileError(f"{path}:{n}: {len(fields)} fields, the header has {len(header)}")
            try:
                rows.append({c: _value(c, t) for c, t in zip(header, fields)})
            except ResultsFileError as err:
                raise ResultsFileError(f"{path}:{n}: {err}") from None
    return header, rows


def read_rows(path: str | os.PathLike[str]) -> list[dict]:
    """The rows of a results file, typed (ints, floats, bools; None for an empty cell)."""
    return _read(Path(path))[1]


def to_table(rows: list[dict], columns: list[str] | None = None):
    """Rows as a ``pyarrow.Table`` (columns in file order)."""
    import pyarrow as pa

    if columns is None:
        columns = list(rows[0]) if rows else []
    return pa.Table.from_pylist([{c: r.get(c) for c in columns} for r in rows], schema=_schema(columns))


def _schema(columns: list[str]):
    import pyarrow as pa

    def kind(c: str):
        if c in STR_COLUMNS:
            return pa.string()
        if c in BOOL_COLUMNS:
            return pa.bool_()
        return pa.int64() if c in INT_COLUMNS else pa.float64()
    return pa.schema([(c, kind(c)) for c in columns])


def read_results(path: str | os.PathLike[str]):
    """A results file as a ``pyarrow.Table``."""
    header, rows = _read(Path(path))
    return to_table(rows, header)
