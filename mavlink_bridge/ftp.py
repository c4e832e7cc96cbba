"""MAVLink FTP server, sans-IO: a FILE_TRANSFER_PROTOCOL payload in, reply payloads out.

The protocol is the MAVLink spec's (https://mavlink.io/en/services/ftp.html) as ArduPilot serves it
(libraries/GCS_MAVLink/GCS_FTP.cpp): a 12-byte header (uint16 seq_number, session, opcode, size,
req_opcode, burst_complete, padding, uint32 offset) and up to 239 data bytes. Every reply carries the
request's session, ``req_opcode`` = the request's opcode and ``seq_number`` = the request's + 1; a request
repeated with the same seq_number gets the same reply again (the client lost it). Sessions are the
client's session numbers, per client (ArduPilot: per sysid, compid and channel), at most
``MAX_SESSIONS`` at once; one idle for ``SESSION_TIMEOUT`` s may be taken over, one idle for
``SESSION_KILL`` s is closed.

Served, read-only (``mavlink_bridge.logfiles`` says what is a log and how the directory is confined):

* ``@PARAM/param.pck`` (and its ``?start=&count=&withdefaults=`` options): every parameter in ArduPilot's
  packed format (``mavlink_bridge.param_file``);
* ``/`` (also ``""`` and ``.``): the vehicle's finished MCAP logs, ``/NAME.mcap`` (or ``NAME.mcap``), and
  for each of them with attachments a directory ``/NAME/`` holding them (``/NAME/mission_1.waypoints``:
  the missions as uploaded, byte for byte as in the log). A path names a log, ``@PARAM/param.pck`` or
  exactly one of those directories and one of its files: nothing deeper, no empty parts.

Opcodes: OpenFileRO, ReadFile, BurstReadFile, ListDirectory, CalcFileCRC32, TerminateSession,
ResetSessions and None are served. RemoveFile deletes a log only when the log directory allows it
(``vfc run --allow-log-erase``), else NAK FileProtected. CreateFile, OpenFileWO, WriteFile, TruncateFile,
CreateDirectory, RemoveDirectory and Rename are refused with NAK FileProtected: nothing served can be
written. Any other opcode: NAK UnknownCommand. A path that cannot name a served file (``..``, absolute
paths, symlinks, ``%``-encodings, backslashes, over-long names) or that is not there: NAK FileNotFound; a
name whose declared size disagrees with its bytes (a NUL inside, size 0 or over 239): NAK InvalidDataSize.
Every refusal of a path also yields a ``notice`` (the bridge sends it as a STATUSTEXT).
"""

from __future__ import annotations

import enum
import struct
import time
import zlib
from collections.abc import Callable, Hashable, Iterator, Sequence
from dataclasses import dataclass, field

from mavlink_bridge.logfiles import LogAccessError, LogDirectory
from mavlink_bridge.param_file import PackedParam, pack_params, parse_query

HEADER = struct.Struct("<HBBBBBxI")
PAYLOAD_LEN = 251
DATA_LEN = PAYLOAD_LEN - HEADER.size       # 239
MAX_SESSIONS = 5                            # ArduPilot's AP_MAVLINK_FTP_MAX_SESSIONS
SESSION_TIMEOUT = 3.0                       # s idle before a session may be taken over (ArduPilot's)
SESSION_KILL = 20.0                         # s idle before a session is closed (ArduPilot's)
BURST_PACKETS = 2000                        # packets per BurstReadFile (ArduPilot's transfer_size)
PARAM_DIR = "@PARAM"
PARAM_FILE = "param.pck"


class Op(enum.IntEnum):
    """FTP opcodes (MAVLink spec, "Opcodes")."""

    NONE = 0
    TERMINATE_SESSION = 1
    RESET_SESSIONS = 2
    LIST_DIRECTORY = 3
    OPEN_FILE_RO = 4
    READ_FILE = 5
    CREATE_FILE = 6
    WRITE_FILE = 7
    REMOVE_FILE = 8
    CREATE_DIRECTORY = 9
    REMOVE_DIRECTORY = 10
    OPEN_FILE_WO = 11
    TRUNCATE_FILE = 12
    RENAME = 13
    CALC_FILE_CRC32 = 14
    BURST_READ_FILE = 15
    ACK = 128
    NAK = 129


class Err(enum.IntEnum):
    """NAK error codes (MAVLink spec, "NAK Error Information")."""

    NONE = 0
    FAIL = 1
    FAIL_ERRNO = 2
    INVALID_DATA_SIZE = 3
    INVALID_SESSION = 4
    NO_SESSIONS_AVAILABLE = 5
    EOF = 6
    UNKNOWN_COMMAND = 7
    FILE_EXISTS = 8
    FILE_PROTECTED = 9
    FILE_NOT_FOUND = 10


WRITE_OPS = frozenset({Op.CREATE_FILE, Op.OPEN_FILE_WO, Op.WRITE_FILE, Op.TRUNCATE_FILE, Op.CREATE_DIRECTORY,
                       Op.REMOVE_DIRECTORY, Op.RENAME})
EINVAL = 22


@dataclass(frozen=True, slots=True)
class Packet:
    """One FTP payload, decoded."""

    seq: int
    session: int
    opcode: int
    size: int
    req_opcode: int
    burst_complete: int
    offset: int
    data: bytes

    @classmethod
    def decode(cls, payload: bytes | Sequence[int]) -> Packet:
        """From the FILE_TRANSFER_PROTOCOL payload (shorter ones are zero-padded, as MAVLink 2 trims)."""
        raw = bytes(payload)[:PAYLOAD_LEN].ljust(PAYLOAD_LEN, b"\0")
        seq, session, opcode, size, req, burst, offset = HEADER.unpack_from(raw)
        return cls(seq, session, opcode, size, req, burst, offset, raw[HEADER.size:])

    def encode(self) -> bytes:
        """The 251-byte payload."""
        head = HEADER.pack(self.seq & 0xFFFF, self.session, self.opcode, self.size, self.req_opcode,
                           self.burst_complete, self.offset & 0xFFFFFFFF)
        return (head + self.data[:DATA_LEN]).ljust(PAYLOAD_LEN, b"\0")


def ardupilot_crc32(data: bytes, crc: int = 0) -> int:
    """ArduPilot's crc_crc32 (reflected CRC-32 table, seed 0, no final inversion), continued from ``crc``."""
    return zlib.crc32(data, crc ^ 0xFFFFFFFF) ^ 0xFFFFFFFF


class _ParamSource:
    """``@PARAM/param.pck``: built at open for 239-byte blocks; rebuilt for the client's block size at the
    first read if that differs (before any byte of it was sent, so what a client reads is one file)."""

    def __init__(self, params: Sequence[PackedParam], query: str) -> None:
        self.params, self.options = params, parse_query(query)
        self.data = pack_params(params, self.options)
        self._fixed = False

    @property
    def size(self) -> int:
        return len(self.data)

    def read(self, offset: int, count: int) -> bytes:
        if not self._fixed:
            self._fixed = True
            if count and count != DATA_LEN:
                self.data = pack_params(self.params, self.options, block=count)
        return self.data[offset:offset + count]

    def close(self) -> None:
        pass


class _BytesSource:
    """An attachment, read whole at OpenFileRO."""

    def __init__(self, data: bytes) -> None:
        self.data, self.size = data, len(data)

    def read(self, offset: int, count: int) -> bytes:
        return self.data[offset:offset + count]

    def close(self) -> None:
        pass


class _FileSource:
    """A served log, opened at OpenFileRO (its size then is what is served, should it still change)."""

    def __init__(self, handle) -> None:
        self.handle = handle
        self.size = handle.seek(0, 2)

    def read(self, offset: int, count: int) -> bytes:
        if offset >= self.size or self.handle.closed:
            return b""
        self.handle.seek(offset)
        return self.handle.read(min(count, self.size - offset))

    def close(self) -> None:
        self.handle.close()


@dataclass
class _Session:
    source: _ParamSource | _FileSource | _BytesSource | None = None
    last_active: float = 0.0

    def close(self) -> None:
        if self.source is not None:
            self.source.close()
            self.source = None


@dataclass
class Response:
    """What to send for one request: ``replies`` now, then ``burst`` (BurstReadFile's data packets, to be
    sent paced, one at a time); ``notice``: a refusal worth telling the user (a STATUSTEXT)."""

    replies: list[bytes] = field(default_factory=list)
    burst: Iterator[bytes] | None = None
    notice: str | None = None


class _RefusedError(Exception):
    def __init__(self, error: Err, notice: str | None = None, errno: int | None = None) -> None:
        super().__init__(notice)
        self.error, self.notice, self.errno = error, notice, errno


def _printable(text: str, limit: int = 40) -> str:
    shown = "".join(c if c.isprintable() and c != "\\" else f"\\x{ord(c):02x}" for c in text)
    return shown if len(shown) <= limit else shown[:limit] + "..."


class FtpServer:
    """The FTP server of one vehicle (see the module docstring).

    Args:
        logs: the log directory served under ``/``.
        params: the parameters (index order) for ``@PARAM/param.pck``, asked at every open; None: no
            ``@PARAM`` directory (PX4 serves none: its clients download parameters by PARAM_REQUEST_LIST).
        clock: wall time [s] for session timeouts.
    """

    def __init__(self, logs: LogDirectory, params: Callable[[], Sequence[PackedParam]] | None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.logs, self.params, self.clock = logs, params, clock
        self.sessions: dict[tuple[Hashable, int], _Session] = {}
        self._last: dict[Hashable, tuple[int, int, list[bytes]]] = {}   # client -> (session, seq, replies)

    # --- entry point -----------------------------------------------------------------------------------
    def handle(self, payload: bytes | Sequence[int], client: Hashable) -> Response:
        """Answer one request from ``client`` (any hashable naming the sender: its link, address and ids)."""
        req = Packet.decode(payload)
        if req.opcode in (Op.ACK, Op.NAK):
            return Response()                      # replies are not requests: ignored, as ArduPilot
        now = self.clock()
        self._expire(now)
        last = self._last.get(client)
        if last is not None and last[0] == req.session and last[1] == req.seq and req.opcode != Op.BURST_READ_FILE:
            return Response(replies=list(last[2]))     # a repeat: the reply was lost
        response = Response()
        reply: bytes | None
        try:
            if req.size > DATA_LEN:
                raise _RefusedError(Err.INVALID_DATA_SIZE)
            if req.opcode == Op.RESET_SESSIONS:
                self._reset(client)
                reply = self._ack(req)
            else:
                session = self._session(client, req.session, now)
                reply = self._dispatch(req, session, client, response)
                session.last_active = now
        except _RefusedError as refused:
            reply = self._nak(req, refused.error, refused.errno)
            response.notice = refused.notice
        if reply is not None:
            response.replies.append(reply)
        self._last[client] = (req.session, req.seq, list(response.replies))
        return response

    # --- sessions --------------------------------------------------------------------------------------
    def _expire(self, now: float) -> None:
        for key, session in list(self.sessions.items()):
            if now - session.last_active > SESSION_KILL:
                session.close()
                del self.sessions[key]

    def _session(self, client: Hashable, number: int, now: float) -> _Session:
        key = (client, number)
        session = self.sessions.get(key)
        if session is not None:
            return session
        if len(self.sessions) >= MAX_SESSIONS:
            oldest_key = min(self.sessions, key=lambda k: self.sessions[k].last_active)
            if now - self.sessions[oldest_key].last_active < SESSION_TIMEOUT:
                raise _RefusedError(Err.NO_SESSIONS_AVAILABLE)
            self.sessions.pop(oldest_key).close()
        session = self.sessions[key] = _Session(last_active=now)
        return session

    def _reset(self, client: Hashable) -> None:
        for key in [k for k in self.sessions if k[0] == client]:
            self.sessions.pop(key).close()

    def close(self) -> None:
        """Close every session's file."""
        for session in self.sessions.values():
            session.close()
        self.sessions.clear()

    # --- replies ---------------------------------------------------------------------------------------
    @staticmethod
    def _reply(req: Packet, opcode: int, data: bytes = b"", offset: int = 0, burst_complete: int = 0,
               seq: int | None = None) -> bytes:
        return Packet(req.seq + 1 if seq is None else seq, req.session, opcode, len(data), req.opcode,
                      burst_complete, offset, data).encode()

    def _ack(self, req: Packet, data: bytes = b"", offset: int = 0) -> bytes:
        return self._reply(req, Op.ACK, data, offset)

    def _nak(self, req: Packet, error: Err, errno: int | None = None, offset: int | None = None) -> bytes:
        data = bytes((error,)) if errno is None else bytes((error, errno))
        return self._reply(req, Op.NAK, data, req.offset if offset is None else offset)

    # --- opcodes ---------------------------------------------------------------------------------------
    def _dispatch(self, req: Packet, session: _Session, client: Hashable, response: Response) -> bytes | None:
        op = req.opcode
        if op == Op.NONE:
            return self._ack(req)
        if op == Op.TERMINATE_SESSION:
            session.close()
            self.sessions.pop((client, req.session), None)
            return self._ack(req)
        if op == Op.LIST_DIRECTORY:
            return self._list(req)
        if op == Op.OPEN_FILE_RO:
            return self._open(req, session)
        if op in (Op.READ_FILE, Op.BURST_READ_FILE):
            if session.source is None:
                raise _RefusedError(Err.FILE_NOT_FOUND)
            if op == Op.READ_FILE:
                data = session.source.read(req.offset, min(req.size or DATA_LEN, DATA_LEN))
                if not data:
                    raise _RefusedError(Err.EOF)
                return self._ack(req, data, req.offset)
            response.burst = self._burst(req, session.source)
            return None
        if op == Op.CALC_FILE_CRC32:
            return self._crc(req)
        if op == Op.REMOVE_FILE:
            return self._remove(req)
        if op in WRITE_OPS:
            raise _RefusedError(Err.FILE_PROTECTED, f"FTP: {Op(op).name} refused: the vehicle's files are read-only")
        raise _RefusedError(Err.UNKNOWN_COMMAND)

    def _path(self, req: Packet) -> str:
        """The path in a request's data: the bytes before the first NUL, whose count ``size`` must be (or
        that plus the NUL): ArduPilot's check_name_len; anything else is InvalidDataSize."""
        length = req.data.find(b"\0")
        length = len(req.data) if length == -1 else length
        if req.size == 0 or req.size not in (length, length + 1):
            shown = _printable(req.data[:max(req.size, length)].decode("latin-1"))
            raise _RefusedError(Err.INVALID_DATA_SIZE, f"FTP: refused path {shown!r}: NUL byte or bad size")
        return req.data[:length].decode("latin-1")

    @staticmethod
    def _not_found(path: str, reason: str) -> _RefusedError:
        return _RefusedError(Err.FILE_NOT_FOUND, f"FTP: refused {_printable(path)!r}: {reason}")

    def _log_name(self, path: str) -> str:
        """The log a path names (``/NAME.mcap`` or ``NAME.mcap``), else a FileNotFound refusal."""
        name = path[1:] if path.startswith("/") else path
        try:
            LogDirectory.check_name(name)
        except LogAccessError as err:
            raise self._not_found(path, err.reason) from None
        return name

    def _param_query(self, path: str) -> str | None:
        """The query of a ``@PARAM/param.pck[?query]`` path (None for any other path, and for every path
        without a ``@PARAM`` directory)."""
        if self.params is None:
            return None
        for prefix in (f"{PARAM_DIR}/{PARAM_FILE}", f"/{PARAM_DIR}/{PARAM_FILE}"):
            if path == prefix:
                return ""
            if path.startswith(prefix + "?"):
                return path[len(prefix) + 1:]
        return None

    def _source(self, path: str) -> _ParamSource | _FileSource | _BytesSource:
        query = self._param_query(path)
        if query is not None and self.params is not None:
            try:
                return _ParamSource(self.params(), query)
            except ValueError as err:
                raise _RefusedError(Err.FAIL_ERRNO, f"FTP: {_printable(path)!r}: {err}", EINVAL) from None
        inner = path[1:] if path.startswith("/") else path
        if "/" in inner:
            parts = inner.split("/")
            if len(parts) != 2:
                raise self._not_found(path, "not a served file (a log, or a log's directory and one of its files)")
            try:
                return _BytesSource(self.logs.attachment(*parts))
            except LogAccessError as err:
                raise self._not_found(path, err.reason) from None
        name = self._log_name(path)
        try:
            return _FileSource(self.logs.open(name))
        except LogAccessError as err:
            raise self._not_found(path, err.reason) from None

    def _open(self, req: Packet, session: _Session) -> bytes:
        if session.source is not None:
            raise _RefusedError(Err.FAIL)               # one file per session (ArduPilot)
        path = self._path(req)
        session.source = self._source(path)
        return self._ack(req, struct.pack("<I", session.source.size))

    def _burst(self, req: Packet, source) -> Iterator[bytes]:
        """BurstReadFile's packets from ``req.offset`` (ArduPilot's GCS_FTP: up to BURST_PACKETS of
        ``size`` bytes, 239 for 0; burst_complete on the last, a short one ends it, then a NAK EOF)."""
        chunk = min(req.size or DATA_LEN, DATA_LEN)
        seq = req.seq + 1
        offset = req.offset
        for i in range(BURST_PACKETS):
            data = source.read(offset, chunk)
            if not data:
                yield self._reply(req, Op.NAK, bytes((Err.EOF,)), offset, seq=seq)
                return
            last = len(data) < chunk or i == BURST_PACKETS - 1
            yield self._reply(req, Op.ACK, data, offset, burst_complete=int(last), seq=seq)
            seq += 1
            offset += len(data)
            if len(data) < chunk:
                yield self._reply(req, Op.NAK, bytes((Err.EOF,)), offset, seq=seq)
                return

    def _crc(self, req: Packet) -> bytes:
        source = self._source(self._path(req))
        try:
            crc, offset = 0, 0
            while True:
                block = source.read(offset, 1 << 16)
                if not block:
                    break
                crc = ardupilot_crc32(block, crc)
                offset += len(block)
        finally:
            source.close()
        return self._ack(req, struct.pack("<I", crc))

    def _list(self, req: Packet) -> bytes:
        path = self._path(req)
        trimmed = path.rstrip("/") if len(path) > 1 else path
        if trimmed in ("", "/", ".", "/."):
            entries = [f"F{log.name}\t{log.size}" for log in self.logs.logs()]
            entries += [f"D{stem}" for stem in self.logs.attachment_dirs()]
        elif self.params is not None and trimmed in (PARAM_DIR, "/" + PARAM_DIR):
            entries = [f"F{PARAM_FILE}\t{_ParamSource(self.params(), '').size}"]
        else:
            entries = [f"F{name}\t{len(data)}" for name, data in self._attachment_dir(path, trimmed).items()]
        entries = entries[req.offset:]
        if not entries:
            raise _RefusedError(Err.EOF)
        out = bytearray()
        for entry in entries:
            raw = entry.encode("ascii") + b"\0"
            if len(out) + len(raw) > DATA_LEN:
                break
            out += raw
        return self._ack(req, bytes(out), req.offset)

    def _attachment_dir(self, path: str, trimmed: str) -> dict[str, bytes]:
        """The attachments listed by ``/NAME`` (or ``NAME``), else a FileNotFound refusal."""
        stem = trimmed[1:] if trimmed.startswith("/") else trimmed
        if "/" in stem or not stem:
            raise self._not_found(path, "not a served directory ('/' holds the logs and their directories)")
        try:
            found = self.logs.attachments_of(stem)
        except LogAccessError as err:
            raise self._not_found(path, f"not a served directory: {err.reason}") from None
        if not found:
            raise self._not_found(path, "not a served directory: that log has no attachments")
        return found

    def _remove(self, req: Packet) -> bytes:
        path = self._path(req)
        if self._param_query(path) is not None:
            raise _RefusedError(Err.FILE_PROTECTED, "FTP: @PARAM/param.pck cannot be removed")
        name = self._log_name(path)
        try:
            self.logs.remove(name)
        except LogAccessError as err:
            raise self._not_found(path, err.reason) from None
        except PermissionError as err:
            raise _RefusedError(Err.FILE_PROTECTED, f"FTP: remove refused: {err}") from None
        except OSError as err:
            raise _RefusedError(Err.FAIL_ERRNO, f"FTP: remove {name} failed: {err.strerror}", err.errno or 0) from None
        return self._ack(req)
