"""The MAVLink log protocol, sans-IO: LOG_REQUEST_LIST, LOG_REQUEST_DATA, LOG_REQUEST_END and LOG_ERASE in;
LOG_ENTRY and LOG_DATA out, as ArduPilot answers them (libraries/AP_Logger/AP_Logger_MAVLinkLogTransfer.cpp).

* Only while disarmed: a request while armed gets one STATUSTEXT "Disarm for log download" (once, until a
  request is made disarmed again) and nothing else; a transfer stops when the vehicle arms.
* The logs are the log directory's finished MCAP files (``mavlink_bridge.logfiles``), numbered 1..N oldest
  first. The log this run is still writing is not listed (it has no summary yet; it is from the next run).
* LOG_REQUEST_LIST(start, end): LOG_ENTRY(id, num_logs, last_log_num, time_utc, size) for ids
  max(start, 1)..min(end, N); with no logs one LOG_ENTRY with id 0 and num_logs 0 (MAVProxy: "No logs").
* LOG_REQUEST_DATA(id, ofs, count): LOG_DATA of 90 bytes from ofs until count bytes or the end; a short (or
  empty, at or past the end) LOG_DATA ends it. An unknown id ends any transfer, silently. While a transfer
  runs, further requests from the same client are dropped (MAVProxy streams gap requests) and another
  client is told "Log download in progress".
* LOG_REQUEST_END ends the transfer. LOG_ERASE deletes the served logs only when the log directory allows
  it (``vfc run --allow-log-erase``); otherwise it is refused with a STATUSTEXT and nothing is deleted.

``handle`` returns a ``LogReply``: messages for a paced stream (the bridge sends them a few per round) and
a notice for a STATUSTEXT.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Iterator
from dataclasses import dataclass
from typing import BinaryIO, cast

from pymavlink.dialects.v20 import ardupilotmega as mav

from mavlink_bridge.logfiles import LogAccessError, LogDirectory

LOG_DATA_LEN = 90


@dataclass
class LogReply:
    """What one request asks to send: ``stream`` (messages, paced), ``notice`` (a STATUSTEXT)."""

    stream: Iterator[mav.MAVLink_message] | None = None
    notice: str | None = None


class LogServer:
    """The log protocol of one vehicle (see the module docstring).

    Args:
        logs: the log directory served.
        armed: whether the vehicle is armed now.
    """

    def __init__(self, logs: LogDirectory, armed: Callable[[], bool]) -> None:
        self.logs, self.armed = logs, armed
        self._active: Hashable | None = None   # the client a transfer runs for
        self._transfer = 0                     # bumped to end the running transfer
        self._warned_armed = False

    @property
    def busy(self) -> bool:
        """Whether a listing or download is running."""
        return self._active is not None

    def end(self) -> None:
        """End the running transfer (its stream yields nothing more)."""
        self._transfer += 1
        self._active = None

    def handle(self, msg: mav.MAVLink_message, client: Hashable) -> LogReply:
        """Answer one LOG_* message from ``client`` (``msg.get_type()`` names its class)."""
        if self.armed():
            if self._warned_armed:
                return LogReply()
            self._warned_armed = True
            return LogReply(notice="Disarm for log download")
        self._warned_armed = False
        kind = msg.get_type()
        if kind == "LOG_REQUEST_END":
            self.end()
            return LogReply()
        if kind == "LOG_ERASE":
            return LogReply(notice=self._erase())
        if self._active is not None:
            if self._active == client and kind == "LOG_REQUEST_DATA":
                return LogReply()                    # a gap request while sending: dropped, as ArduPilot
            return LogReply(notice="Log download in progress")
        if kind == "LOG_REQUEST_LIST":
            return LogReply(stream=self._listing(cast(mav.MAVLink_log_request_list_message, msg),
                                                 self._begin(client)))
        if kind == "LOG_REQUEST_DATA":
            return self._data(cast(mav.MAVLink_log_request_data_message, msg), client)
        return LogReply()

    def _begin(self, client: Hashable) -> int:
        self.end()
        self._active = client
        return self._transfer

    def _running(self, token: int) -> bool:
        return self._transfer == token and not self.armed()

    def _finish(self, token: int) -> None:
        if self._transfer == token:
            self.end()

    def _listing(self, msg: mav.MAVLink_log_request_list_message, token: int
                 ) -> Iterator[mav.MAVLink_log_entry_message]:
        logs = self.logs.logs()
        try:
            if not logs:
                yield mav.MAVLink_log_entry_message(0, 0, 0, 0, 0)
                return
            first, last = max(msg.start, 1), min(msg.end, len(logs))
            for log_id in range(first, last + 1):
                if not self._running(token):
                    return
                log = logs[log_id - 1]
                yield mav.MAVLink_log_entry_message(log_id, len(logs), last, log.mtime, log.size)
        finally:
            self._finish(token)

    def _data(self, msg: mav.MAVLink_log_request_data_message, client: Hashable) -> LogReply:
        logs = self.logs.logs()
        if not 1 <= msg.id <= len(logs):
            self.end()
            return LogReply()
        try:
            handle = self.logs.open(logs[msg.id - 1].name)
        except LogAccessError as err:
            self.end()
            return LogReply(notice=f"Log {msg.id}: {err.reason}")
        return LogReply(stream=self._send_data(handle, msg.id, msg.ofs, msg.count, self._begin(client)))

    def _send_data(self, handle: BinaryIO, log_id: int, offset: int, count: int, token: int
                   ) -> Iterator[mav.MAVLink_log_data_message]:
        try:
            size = handle.seek(0, 2)
            remaining = max(0, min(size - offset, count))
            while self._running(token):
                n = min(remaining, LOG_DATA_LEN)
                data = b""
                if n:
                    handle.seek(offset)
                    data = handle.read(n)
                yield mav.MAVLink_log_data_message(log_id, offset, len(data), data.ljust(LOG_DATA_LEN, b"\0"))
                offset += len(data)
                remaining -= len(data)
                if len(data) < LOG_DATA_LEN or remaining == 0:
                    return
        finally:
            handle.close()
            self._finish(token)

    def _erase(self) -> str:
        if not self.logs.allow_erase:
            return "Log erase refused: logs are read-only (vfc run --allow-log-erase allows it)"
        self.end()
        removed = 0
        for log in self.logs.logs():
            try:
                self.logs.remove(log.name)
                removed += 1
            except (LogAccessError, OSError):
                continue
        return f"Log erase: {removed} log(s) deleted"
