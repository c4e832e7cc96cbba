"""The vehicle's log directory as the MAVLink file services see it: its finished MCAP logs, read-only.

Served: the regular files directly in the directory whose names are plain ``NAME.mcap`` (letters, digits,
``._-``, at most ``MAX_NAME`` characters, not starting with a dot), except the log this vehicle is still
writing (``writing``: it has no summary or footer until the run ends, so no prefix of it is a valid MCAP
file; it is served from the next run on). Nothing else is ever opened: a name is looked up in the
directory's own listing, never joined to a path, so ``..``, ``/``, ``\\``, ``%``-encodings, NUL bytes and
over-long names cannot name anything, and the file is opened relative to the directory with
``O_NOFOLLOW`` and checked to be the regular file the listing named, so a symlink (leaving the directory or
not) or a file swapped in meanwhile is refused. Removing a log needs ``allow_erase`` (``vfc run
--allow-log-erase``); without it nothing is ever deleted.

A finished log's attachments (the missions as uploaded, ``mission_N.waypoints``) are served as the files
of a directory named after the log's stem (``attachments``: a function reading them from an open log,
injected by the composition root, as this package may not read MCAP). Only attachments whose names have
the same plain form (letters, digits, ``._-``, not starting with a dot, at most ``MAX_NAME`` characters)
are served, the first of any repeated name; a name is looked up among them, never used as a path. A stem
that is also a served log's name is not a directory (the file wins).
"""

from __future__ import annotations

import os
import re
import stat
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

MAX_NAME = 128
LOG_NAME = re.compile(rf"[A-Za-z0-9_-][A-Za-z0-9._-]{{0,{MAX_NAME - 6}}}\.mcap")
PLAIN_NAME = re.compile(rf"[A-Za-z0-9_-][A-Za-z0-9._-]{{0,{MAX_NAME - 1}}}")
SUFFIX = ".mcap"
Attachments = Callable[[BinaryIO], Sequence[tuple[str, bytes]]]


class LogAccessError(Exception):
    """A log that cannot be served: ``reason`` says why, ``refused`` is True when the name could never
    name a served file (a path, an encoding, a symlink: worth a warning) and False when it is simply not
    there."""

    def __init__(self, name: str, reason: str, refused: bool) -> None:
        super().__init__(f"{name!r}: {reason}")
        self.name, self.reason, self.refused = name, reason, refused


@dataclass(frozen=True, slots=True)
class LogFile:
    """One served log: its name, size [bytes] and modification time [s since the epoch, UTC]."""

    name: str
    size: int
    mtime: int


@dataclass
class LogDirectory:
    """The served view of one log directory (see the module docstring).

    Attributes:
        root: the directory (it need not exist: then nothing is served; None: nothing is served).
        allow_erase: whether ``remove`` may delete a log.
        writing: the file this vehicle writes now (never served), or a callable returning it.
        attachments: reads (name, bytes) of each attachment of an open log (None: none are served).
    """

    root: Path | None
    allow_erase: bool = False
    writing: Path | Callable[[], Path | None] | None = None
    attachments: Attachments | None = None

    def _writing_name(self) -> str | None:
        current = self.writing() if callable(self.writing) else self.writing
        return None if current is None else Path(current).name

    @staticmethod
    def check_name(name: str) -> None:
        """LogAccessError(refused=True) unless ``name`` has the form of a served log name."""
        if len(name) > MAX_NAME:
            raise LogAccessError(name[:40] + "...", f"name longer than {MAX_NAME} characters", True)
        if not LOG_NAME.fullmatch(name):
            raise LogAccessError(name, "not a log file name (NAME.mcap in the log directory)", True)

    def logs(self) -> list[LogFile]:
        """The served logs, oldest first (names start with their UTC start time, so they sort by it)."""
        if self.root is None:
            return []
        try:
            names = sorted(os.listdir(self.root))
        except OSError:
            return []
        skip = self._writing_name()
        out = []
        for name in names:
            if name == skip or not LOG_NAME.fullmatch(name):
                continue
            try:
                st = os.lstat(self.root / name)
            except OSError:
                continue
            if stat.S_ISREG(st.st_mode):
                out.append(LogFile(name, st.st_size, int(st.st_mtime)))
        return out

    def find(self, name: str) -> LogFile:
        """The served log called ``name`` (LogAccessError when there is none)."""
        self.check_name(name)
        if name == self._writing_name():
            raise LogAccessError(name, "still being written by this run (served once the run has ended)", False)
        for log in self.logs():
            if log.name == name:
                return log
        raise LogAccessError(name, "no such log", False)

    def open(self, name: str) -> BinaryIO:
        """The served log ``name`` opened for reading (a binary file object, the caller closes it)."""
        self.find(name)
        assert self.root is not None   # find found it in the listing
        try:
            dir_fd = os.open(self.root, os.O_RDONLY | os.O_DIRECTORY)
        except OSError as err:
            raise LogAccessError(name, err.strerror or "cannot open the log directory", False) from None
        try:
            fd = os.open(name, os.O_RDONLY | os.O_NOFOLLOW | getattr(os, "O_NONBLOCK", 0), dir_fd=dir_fd)
        except OSError as err:
            raise LogAccessError(name, err.strerror or "cannot open", True) from None
        finally:
            os.close(dir_fd)
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise LogAccessError(name, "not a regular file", True)
        return os.fdopen(fd, "rb")

    def remove(self, name: str) -> None:
        """Delete the served log ``name``: PermissionError unless ``allow_erase``."""
        log = self.find(name)
        if not self.allow_erase:
            raise PermissionError(f"{log.name}: logs are read-only (start the vehicle with --allow-log-erase)")
        assert self.root is not None
        dir_fd = os.open(self.root, os.O_RDONLY | os.O_DIRECTORY)
        try:
            os.unlink(log.name, dir_fd=dir_fd)
        finally:
            os.close(dir_fd)

    def attachment_dirs(self) -> list[str]:
        """The stems of the served logs that have served attachments (their directories), oldest first."""
        if self.attachments is None:
            return []
        logs = self.logs()
        files = {log.name for log in logs}
        return [stem for stem in (log.name[:-len(SUFFIX)] for log in logs)
                if stem not in files and self.attachments_of(stem)]

    def attachments_of(self, stem: str) -> dict[str, bytes]:
        """The served attachments (name -> bytes) of the log ``stem`` + ``.mcap`` (LogAccessError when that
        is not a served log or ``stem`` is also a log's name)."""
        if len(stem) > MAX_NAME:
            raise LogAccessError(stem[:40] + "...", f"name longer than {MAX_NAME} characters", True)
        log = self.find(stem + SUFFIX)
        if any(other.name == stem for other in self.logs()):
            raise LogAccessError(stem, "a log file, not a directory", False)
        if self.attachments is None:
            return {}
        with self.open(log.name) as f:
            found = self.attachments(f)
        out: dict[str, bytes] = {}
        for name, data in found:
            if PLAIN_NAME.fullmatch(name) and name not in out:
                out[name] = bytes(data)
        return out

    def attachment(self, stem: str, name: str) -> bytes:
        """The bytes of the served attachment ``name`` of the log ``stem`` (LogAccessError if there is none)."""
        if len(name) > MAX_NAME:
            raise LogAccessError(name[:40] + "...", f"name longer than {MAX_NAME} characters", True)
        if not PLAIN_NAME.fullmatch(name):
            raise LogAccessError(name, "not an attachment name (NAME in a log's directory)", True)
        found = self.attachments_of(stem)
        if name not in found:
            raise LogAccessError(f"{stem}/{name}", "no such attachment", False)
        return found[name]
