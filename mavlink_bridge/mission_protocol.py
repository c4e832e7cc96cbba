"""The MAVLink mission microservice, vehicle (server) side, as a sans-IO engine.

:class:`MissionServer` answers a ground station's mission, geofence and rally-point transfers
(https://mavlink.io/en/services/mission.html): upload (MISSION_COUNT, then MISSION_REQUEST_INT /
MISSION_ITEM_INT pairs, then MISSION_ACK), download (MISSION_REQUEST_LIST, MISSION_COUNT, then
MISSION_REQUEST_INT / MISSION_ITEM_INT pairs, then the GCS's MISSION_ACK), MISSION_CLEAR_ALL and
MISSION_SET_CURRENT. It does no I/O and reads no clock of its own: the caller feeds it parsed pymavlink
messages with :meth:`MissionServer.handle`, calls :meth:`MissionServer.poll` often for timeouts, and gets
the replies through the ``send`` callback. What the lists mean (home at item 0, validation, storage) is the
:class:`MissionStore`'s business; this module only moves :class:`WireItem` values.

Where the specification leaves a choice, ArduPilot's GCS_MAVLink/MissionItemProtocol is followed, since the
vehicle presents itself as ArduCopter:

- One upload per mission type at a time. MISSION_COUNT from another peer while one is in progress is
  answered MAV_MISSION_DENIED; from the same peer it restarts the upload. Downloads of that type
  (MISSION_REQUEST_LIST, MISSION_REQUEST[_INT]) are DENIED until the upload ends.
- An item that arrives when no upload of its type is in progress is answered MAV_MISSION_ERROR, one from a
  peer that is not the uploader MAV_MISSION_DENIED.
- The vehicle times the upload out: a request unanswered for ``timeout`` seconds is sent again, and after
  ``retries`` such re-requests without progress the upload ends with MAV_MISSION_OPERATION_CANCELLED
  (ArduPilot re-requests after 1 s and gives up after 8 s; the defaults here, 1.5 s x (5 + 1) = 9 s, are
  the specification's recommended timeout and retry count).
- MISSION_REQUEST (legacy) is answered with MISSION_ITEM, MISSION_REQUEST_INT with MISSION_ITEM_INT.
  (The current specification says to answer both with MISSION_ITEM_INT; ArduPilot, and legacy clients,
  expect the legacy item.)

Where this differs from ArduPilot, the specification is followed:

- Uploads are atomic: the list is handed to :meth:`MissionStore.replace` only when complete; a refused,
  cancelled or timed-out upload leaves the previous list untouched.
- An out-of-sequence item (ahead or a duplicate) is dropped and the expected item re-requested at once
  (ArduPilot answers MAV_MISSION_INVALID_SEQUENCE, which makes MAVSDK abandon the upload).
- Requests are MISSION_REQUEST_INT (ArduPilot sends MISSION_REQUEST). Once a client answers with the
  legacy MISSION_ITEM, it is asked with MISSION_REQUEST for the rest of that upload and the next ones; a
  client that answers nothing to the first request is asked the other way on each re-request (so a
  legacy-only script still uploads), and a MISSION_ACK MAV_MISSION_UNSUPPORTED answering a legacy request
  switches back to MISSION_REQUEST_INT (what MAVSDK sends to a non-ArduPilot vehicle).
- A MISSION_ACK from the uploading peer during its upload cancels it (the specification's cancellation).

Additions the protocol allows, for robustness on a lossy link:

- Lost final ACK: when the uploader sends an item of an upload that has just completed again (it never
  got the ACK), the same ACK is sent again; the store is not called twice.
- Each download works on a snapshot of the list taken at MISSION_REQUEST_LIST, so a download that overlaps
  another peer's upload still returns one consistent list. The snapshot lives until the GCS's MISSION_ACK,
  a new MISSION_REQUEST_LIST, or ``timeout x (retries + 1)`` of silence; requests without a snapshot are
  served from the store.

Legacy MISSION_ITEM carries x/y as float32: in the global frames they are degrees (x 1e7 in
MISSION_ITEM_INT), in the local frames metres (x 1e4), otherwise plain numbers; the few commands whose
x/y are never positions (ArduPilot's list: DO_DIGICAM_CONFIGURE, DO_DIGICAM_CONTROL, NAV_ATTITUDE_TIME,
DO_GIMBAL_MANAGER_PITCHYAW) pass through unscaled. An x/y that cannot become an int32 (NaN, infinite, out
of range) ends the upload with MAV_MISSION_INVALID_PARAM5_X / PARAM6_Y. Every other value is passed to the
store as received (NaN params included): the store validates and answers the specific
MAV_MISSION_INVALID_PARAMx code.

Not supported (answered MAV_MISSION_UNSUPPORTED): partial lists (MISSION_WRITE_PARTIAL_LIST,
MISSION_REQUEST_PARTIAL_LIST) and MAV_MISSION_TYPE_ALL except in MISSION_CLEAR_ALL. MISSION_ITEM with
``current`` = 2 or 3 (ArduPilot's guided-mode "fly to" and altitude change outside an upload) is not
special-cased here: it is an item outside an upload (MAV_MISSION_ERROR) unless the caller intercepts it
first.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import Any, Generic, Protocol, TypeVar, cast

from pymavlink.dialects.v20 import ardupilotmega as mav

log = logging.getLogger(__name__)

Peer = Hashable
"""The caller's handle for where a message came from and where a reply goes (opaque here)."""

P = TypeVar("P", bound=Hashable)
"""The caller's peer type: :class:`MissionServer` hands its own peers back to ``send``."""

Src = tuple[int, int]
"""A sender's MAVLink address (system id, component id): replies go to it."""

ItemMessage = mav.MAVLink_mission_item_int_message | mav.MAVLink_mission_item_message
"""A mission item on the wire: MISSION_ITEM_INT, or the legacy MISSION_ITEM (float x/y)."""

RequestMessage = mav.MAVLink_mission_request_int_message | mav.MAVLink_mission_request_message
"""A request for one item: MISSION_REQUEST_INT, or the legacy MISSION_REQUEST."""

PartialListMessage = mav.MAVLink_mission_write_partial_list_message | mav.MAVLink_mission_request_partial_list_message
"""MISSION_WRITE_PARTIAL_LIST or MISSION_REQUEST_PARTIAL_LIST (both refused)."""


class _Addressed(Protocol):
    """What every message the engine handles has: a target and a sender (pymavlink messages match it)."""

    @property
    def target_system(self) -> int: ...
    @property
    def target_component(self) -> int: ...
    def get_type(self) -> str: ...
    def get_srcSystem(self) -> int: ...
    def get_srcComponent(self) -> int: ...


class _OfType(_Addressed, Protocol):
    """A handled message that names its mission type."""

    @property
    def mission_type(self) -> int: ...


_Handler = Callable[[Any, P, Src, float], None]
"""A handler of one message type. Its message is ``Any`` here because the table pairs each message name
with the handler of that message's class (``get_type()`` names the class), which mypy cannot follow; each
handler's own signature names its class."""

MISSION_TYPES = frozenset({mav.MAV_MISSION_TYPE_MISSION, mav.MAV_MISSION_TYPE_FENCE,
                           mav.MAV_MISSION_TYPE_RALLY})
"""The mission types stored separately (spec: "Mission Types")."""

_RESULT_NAMES = {v: k for k, v in vars(mav).items()
                 if k.startswith("MAV_MISSION_") and not k.startswith("MAV_MISSION_TYPE")
                 and k != "MAV_MISSION_RESULT_ENUM_END"}
_TYPE_NAMES = {mav.MAV_MISSION_TYPE_MISSION: "mission", mav.MAV_MISSION_TYPE_FENCE: "fence",
               mav.MAV_MISSION_TYPE_RALLY: "rally", mav.MAV_MISSION_TYPE_ALL: "all"}

GLOBAL_FRAMES = frozenset({
    mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})
"""Frames whose x/y are latitude/longitude: degrees in MISSION_ITEM, degrees x 1e7 in MISSION_ITEM_INT."""

LOCAL_FRAMES = frozenset({
    mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_LOCAL_ENU, mav.MAV_FRAME_LOCAL_OFFSET_NED, mav.MAV_FRAME_BODY_NED,
    mav.MAV_FRAME_BODY_OFFSET_NED, mav.MAV_FRAME_BODY_FRD, mav.MAV_FRAME_LOCAL_FRD, mav.MAV_FRAME_LOCAL_FLU})
"""Frames whose x/y are metres: as-is in MISSION_ITEM, metres x 1e4 in MISSION_ITEM_INT (spec)."""

RAW_XY_COMMANDS = frozenset({
    mav.MAV_CMD_DO_DIGICAM_CONFIGURE, mav.MAV_CMD_DO_DIGICAM_CONTROL, mav.MAV_CMD_NAV_ATTITUDE_TIME,
    mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW})
"""Commands whose x/y are never positions, whatever the frame says (ArduPilot AP_Mission's exceptions)."""

_INT32 = (-(2**31), 2**31 - 1)


def result_name(result: int) -> str:
    """Readable name of a MAV_MISSION_RESULT (for logs and error messages)."""
    return _RESULT_NAMES.get(result, f"MAV_MISSION_RESULT {result}")


def type_name(mission_type: int) -> str:
    """Readable name of a MAV_MISSION_TYPE."""
    return _TYPE_NAMES.get(mission_type, f"mission_type {mission_type}")


@dataclass(frozen=True, slots=True)
class WireItem:
    """One mission item exactly as MISSION_ITEM_INT carries it (MAVLink units: x/y int32 degrees x 1e7 in
    global frames, metres x 1e4 in local frames; z float; params as the MAV_CMD defines them)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int


class MissionStore(Protocol):
    """What the engine reads and replaces; items are wire items (MISSION_ITEM_INT field values)."""

    def get(self, mission_type: int) -> list[WireItem]:
        """The whole list of ``mission_type`` as the GCS sees it (for missions: item 0 is home)."""
        ...

    def replace(self, mission_type: int, items: list[WireItem]) -> tuple[int, str]:
        """Install a complete upload. Return (MAV_MISSION_RESULT, reason): ACCEPTED -> installed; anything
        else -> refused, the previous list must stay intact (the engine answers that result in
        MISSION_ACK)."""
        ...

    def clear(self, mission_type: int) -> tuple[int, str]:
        """Empty the list of ``mission_type``; (MAV_MISSION_RESULT, reason) as :meth:`replace`."""
        ...

    def set_current(self, seq: int) -> bool:
        """MISSION_SET_CURRENT (mission type only): make ``seq`` current; False if refused."""
        ...

    def current(self) -> int:
        """Sequence number of the current mission item."""
        ...


class ItemConversionError(ValueError):
    """A legacy MISSION_ITEM whose x or y cannot be carried in MISSION_ITEM_INT's int32 field.

    Attributes:
        result: the MAV_MISSION_RESULT to answer (INVALID_PARAM5_X or INVALID_PARAM6_Y).
    """

    def __init__(self, result: int, message: str) -> None:
        super().__init__(message)
        self.result = result


def xy_scale(frame: int, command: int) -> float:
    """Factor from MISSION_ITEM's float x/y to MISSION_ITEM_INT's int32 x/y (spec: "Frames & Positional
    Information"): 1e7 in global frames, 1e4 in local frames, 1 otherwise and for :data:`RAW_XY_COMMANDS`."""
    if command in RAW_XY_COMMANDS:
        return 1.0
    if frame in GLOBAL_FRAMES:
        return 1e7
    if frame in LOCAL_FRAMES:
        return 1e4
    return 1.0


def _int32(value: float, scale: float, name: str, result: int, seq: int) -> int:
    scaled = value * scale
    if not math.isfinite(scaled) or not _INT32[0] <= round(scaled) <= _INT32[1]:
        raise ItemConversionError(result, f"MISSION_ITEM seq {seq}: {name} = {value!r} does not fit "
                                          f"MISSION_ITEM_INT's int32 {name} (scaled by {scale:g})")
    return round(scaled)


def wire_item(msg: ItemMessage) -> WireItem:
    """The :class:`WireItem` of a parsed MISSION_ITEM_INT, or of a legacy MISSION_ITEM (x/y scaled by
    :func:`xy_scale`; raises :class:`ItemConversionError` when x or y does not fit an int32)."""
    if msg.get_type() == "MISSION_ITEM":
        scale = xy_scale(msg.frame, msg.command)
        x = _int32(msg.x, scale, "x", mav.MAV_MISSION_INVALID_PARAM5_X, msg.seq)
        y = _int32(msg.y, scale, "y", mav.MAV_MISSION_INVALID_PARAM6_Y, msg.seq)
    else:
        x, y = int(msg.x), int(msg.y)  # MISSION_ITEM_INT's int32 fields: already integers
    return WireItem(seq=msg.seq, frame=msg.frame, command=msg.command, current=msg.current,
                    autocontinue=msg.autocontinue, param1=msg.param1, param2=msg.param2, param3=msg.param3,
                    param4=msg.param4, x=x, y=y, z=msg.z, mission_type=msg.mission_type)


def item_message(item: WireItem, *, legacy: bool, target_system: int, target_component: int,
                 seq: int | None = None, current: int | None = None,
                 mission_type: int | None = None) -> ItemMessage:
    """MISSION_ITEM_INT (or, ``legacy``, MISSION_ITEM with x/y divided by :func:`xy_scale`) carrying
    ``item``; ``seq``, ``current`` and ``mission_type`` override the item's own fields when given."""
    seq = item.seq if seq is None else seq
    current = item.current if current is None else current
    mission_type = item.mission_type if mission_type is None else mission_type
    if legacy:
        scale = xy_scale(item.frame, item.command)
        return mav.MAVLink_mission_item_message(
            target_system, target_component, seq, item.frame, item.command, current, item.autocontinue,
            item.param1, item.param2, item.param3, item.param4, item.x / scale, item.y / scale, item.z,
            mission_type)
    return mav.MAVLink_mission_item_int_message(
        target_system, target_component, seq, item.frame, item.command, current, item.autocontinue,
        item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z, mission_type)


@dataclass(slots=True)
class _Upload(Generic[P]):
    """An upload in progress (mutable protocol state, private to the engine)."""

    peer: P
    sysid: int  # the uploader's MAVLink address: our requests and ACK go to it
    compid: int
    mission_type: int
    count: int
    legacy: bool  # ask with MISSION_REQUEST instead of MISSION_REQUEST_INT
    sent_at: float  # when the pending request was last sent
    items: list[WireItem] = field(default_factory=list)
    heard: bool = False  # an item has arrived (until then, re-requests alternate the request type)
    retries: int = 0  # re-requests sent since the last progress


@dataclass(frozen=True, slots=True)
class _Finished(Generic[P]):
    """The outcome of a completed upload, kept for a while to answer its uploader's repeats."""

    peer: P
    sysid: int
    compid: int
    count: int
    result: int
    at: float


@dataclass(slots=True)
class _Download:
    """A download's snapshot of the list and when its GCS was last heard."""

    items: list[WireItem]
    heard_at: float


class MissionServer(Generic[P]):
    """Vehicle side of the MAVLink mission protocol for missions, geofences and rally points.

    Args:
        store: the lists and what they accept (:class:`MissionStore`).
        send: ``send(msg, peer)`` sends a pymavlink message object to ``peer`` (the caller packs it).
        clock: seconds, monotonic; wall time, so the retries keep pace with the GCS's at any speedup.
        target_system: this vehicle's system id; messages for another system are not handled.
        target_component: this vehicle's component id; messages for another component are not handled
            (0 addresses every component, as in ArduPilot's routing).
        timeout: seconds a request waits for its item before it is sent again (spec default 1.5 s).
        retries: re-requests without progress before an upload is cancelled (spec maximum 5).
        max_items: the most items one list may hold (MISSION_COUNT above it -> MAV_MISSION_NO_SPACE).
    """

    def __init__(self, store: MissionStore, send: Callable[[mav.MAVLink_message, P], None],
                 clock: Callable[[], float], *, target_system: int, target_component: int = 1,
                 timeout: float = 1.5, retries: int = 5, max_items: int = 700) -> None:
        for name, value, lo, hi in (("target_system", target_system, 1, 255),
                                    ("target_component", target_component, 0, 255),
                                    ("retries", retries, 0, 1000), ("max_items", max_items, 0, 65535)):
            if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
                raise ValueError(f"MissionServer: {name} = {value!r}, need an integer in [{lo}, {hi}]")
        if not (isinstance(timeout, (int, float)) and math.isfinite(timeout) and timeout > 0):
            raise ValueError(f"MissionServer: timeout = {timeout!r}, need a positive number of seconds")
        self._store = store
        self._send = send
        self._clock = clock
        self._sysid = target_system
        self._compid = target_component
        self._timeout = float(timeout)
        self._retries = retries
        self._max_items = max_items
        self._linger = self._timeout * (retries + 1)  # how long silence may last before state is dropped
        self._uploads: dict[int, _Upload[P]] = {}  # by mission type
        self._finished: dict[int, _Finished[P]] = {}  # by mission type
        self._downloads: dict[tuple[P, int], _Download] = {}
        self._legacy_peers: set[P] = set()  # peers that last uploaded with MISSION_ITEM
        # message type -> (handler, whether its mission_type must be one of MISSION_TYPES)
        self._handlers: dict[str, tuple[_Handler[P], bool]] = {
            "MISSION_COUNT": (self._on_count, True),
            "MISSION_ITEM_INT": (self._on_item, True),
            "MISSION_ITEM": (self._on_item, True),
            "MISSION_REQUEST_LIST": (self._on_request_list, True),
            "MISSION_REQUEST_INT": (self._on_request, True),
            "MISSION_REQUEST": (self._on_request, True),
            "MISSION_ACK": (self._on_ack, False),
            "MISSION_CLEAR_ALL": (self._on_clear_all, False),  # also takes MAV_MISSION_TYPE_ALL
            "MISSION_SET_CURRENT": (self._on_set_current, False),
            "MISSION_WRITE_PARTIAL_LIST": (self._on_partial, False),
            "MISSION_REQUEST_PARTIAL_LIST": (self._on_partial, False),
        }

    # --- the caller's interface ------------------------------------------------------------------------
    def handle(self, msg: mav.MAVLink_message, peer: P) -> bool:
        """Process one parsed message from ``peer``. True when it was a mission-protocol message addressed
        to this vehicle (its target system is ours or 0, its target component ours or 0) and was handled;
        False for anything else, which is left to the caller."""
        entry = self._handlers.get(msg.get_type())
        if entry is None:
            return False
        handler, typed = entry
        addressed = cast(_Addressed, msg)  # every message type in the table has a target
        if addressed.target_system not in (0, self._sysid) or addressed.target_component not in (0, self._compid):
            return False
        src = addressed.get_srcSystem(), addressed.get_srcComponent()  # the sender's address: replies go to it
        if typed and cast(_OfType, msg).mission_type not in MISSION_TYPES:
            self._unsupported(cast(_OfType, msg), peer, src)
        else:
            handler(msg, peer, src, self._clock())
        return True

    def poll(self) -> None:
        """Re-send requests that timed out, cancel uploads whose GCS has gone, drop stale state. Call it
        often (every 0.1 s is plenty: the timeout's resolution is the polling interval)."""
        now = self._clock()
        for up in list(self._uploads.values()):
            if now - up.sent_at < self._timeout:
                continue
            if up.retries >= self._retries:
                log.warning("%s upload from %s: no item %d after %d re-requests; cancelled, previous "
                            "list kept", type_name(up.mission_type), up.peer, len(up.items), up.retries)
                del self._uploads[up.mission_type]
                self._ack(up.peer, up.sysid, up.compid, mav.MAV_MISSION_OPERATION_CANCELLED, up.mission_type)
                continue
            up.retries += 1
            if not up.heard:
                up.legacy = not up.legacy  # nothing back yet: maybe the client speaks only the other kind
            self._request(up, now)
        for key, dl in list(self._downloads.items()):
            if now - dl.heard_at > self._linger:
                del self._downloads[key]
        for mission_type, fin in list(self._finished.items()):
            if now - fin.at > self._linger:
                del self._finished[mission_type]

    def uploading(self, mission_type: int) -> bool:
        """True while an upload of ``mission_type`` is in progress."""
        return mission_type in self._uploads

    # --- upload ----------------------------------------------------------------------------------------
    def _on_count(self, msg: mav.MAVLink_mission_count_message, peer: P, src: Src, now: float) -> None:
        mission_type = msg.mission_type
        up = self._uploads.get(mission_type)
        if up is not None:
            if up.peer != peer:
                log.info("%s upload from %s denied: %s is uploading", type_name(mission_type), peer, up.peer)
                self._ack(peer, *src, mav.MAV_MISSION_DENIED, mission_type)
                return
            log.info("%s upload from %s restarted (count %d)", type_name(mission_type), peer, msg.count)
            del self._uploads[mission_type]
        self._finished.pop(mission_type, None)
        if not 0 <= msg.count <= self._max_items:
            log.info("%s upload from %s: count %d, at most %d items fit", type_name(mission_type), peer,
                     msg.count, self._max_items)
            self._ack(peer, *src, mav.MAV_MISSION_NO_SPACE, mission_type)
            return
        if msg.count == 0:  # spec: uploading an empty list is clearing it
            result, reason = self._store.clear(mission_type)
            self._log_result("empty upload", mission_type, peer, result, reason)
            self._ack(peer, *src, result, mission_type)
            return
        up = _Upload(peer, *src, mission_type, msg.count, legacy=peer in self._legacy_peers, sent_at=now)
        self._uploads[mission_type] = up
        self._request(up, now)

    def _on_item(self, msg: ItemMessage, peer: P, src: Src, now: float) -> None:
        mission_type = msg.mission_type
        up = self._uploads.get(mission_type)
        if up is None:
            fin = self._finished.get(mission_type)
            if fin is not None and fin.peer == peer and msg.seq < fin.count and now - fin.at <= self._linger:
                self._ack(peer, fin.sysid, fin.compid, fin.result, mission_type)  # its ACK was lost
            else:
                self._ack(peer, *src, mav.MAV_MISSION_ERROR, mission_type)
            return
        if up.peer != peer:
            self._ack(peer, *src, mav.MAV_MISSION_DENIED, mission_type)
            return
        up.legacy = msg.get_type() == "MISSION_ITEM"
        if up.legacy:
            self._legacy_peers.add(peer)
        else:
            self._legacy_peers.discard(peer)
        expected = len(up.items)
        if msg.seq != expected:  # spec: drop it and ask for the expected one again
            log.debug("%s upload from %s: got item %d, expected %d", type_name(mission_type), peer, msg.seq,
                      expected)
            self._request(up, up.sent_at)
            return
        try:
            item = wire_item(msg)
        except ItemConversionError as err:
            log.info("%s upload from %s refused: %s", type_name(mission_type), peer, err)
            del self._uploads[mission_type]
            self._ack(peer, up.sysid, up.compid, err.result, mission_type)
            return
        up.items.append(item)
        up.heard = True
        up.retries = 0
        if len(up.items) < up.count:
            self._request(up, now)
            return
        del self._uploads[mission_type]
        result, reason = self._store.replace(mission_type, up.items)
        self._log_result(f"upload of {up.count} items", mission_type, peer, result, reason)
        self._finished[mission_type] = _Finished(peer, up.sysid, up.compid, up.count, result, now)
        self._ack(peer, up.sysid, up.compid, result, mission_type)

    def _request(self, up: _Upload[P], now: float) -> None:
        cls = mav.MAVLink_mission_request_message if up.legacy else mav.MAVLink_mission_request_int_message
        self._send(cls(up.sysid, up.compid, len(up.items), up.mission_type), up.peer)
        up.sent_at = now

    # --- download --------------------------------------------------------------------------------------
    def _on_request_list(self, msg: mav.MAVLink_mission_request_list_message, peer: P, src: Src, now: float) -> None:
        mission_type = msg.mission_type
        if self._denied_while_uploading(mission_type, peer, src):
            return
        items = list(self._store.get(mission_type))
        self._downloads[(peer, mission_type)] = _Download(items, now)
        self._send(mav.MAVLink_mission_count_message(*src, len(items), mission_type), peer)

    def _on_request(self, msg: RequestMessage, peer: P, src: Src, now: float) -> None:
        mission_type = msg.mission_type
        if self._denied_while_uploading(mission_type, peer, src):
            return
        dl = self._downloads.get((peer, mission_type))
        if dl is not None:
            dl.heard_at = now
            items = dl.items
        else:
            items = self._store.get(mission_type)
        if not 0 <= msg.seq < len(items):
            log.info("%s download by %s: item %d requested, the list has %d", type_name(mission_type), peer,
                     msg.seq, len(items))
            self._ack(peer, *src, mav.MAV_MISSION_INVALID_SEQUENCE, mission_type)
            return
        current = None
        if mission_type == mav.MAV_MISSION_TYPE_MISSION:
            current = int(msg.seq == self._store.current())
        legacy = msg.get_type() == "MISSION_REQUEST"
        self._send(item_message(items[msg.seq], legacy=legacy, target_system=src[0], target_component=src[1],
                                seq=msg.seq, current=current, mission_type=mission_type), peer)

    # --- the rest --------------------------------------------------------------------------------------
    def _on_ack(self, msg: mav.MAVLink_mission_ack_message, peer: P, src: Src, now: float) -> None:
        up = self._uploads.get(msg.mission_type)
        if up is not None and up.peer == peer:
            if up.legacy and msg.type == mav.MAV_MISSION_UNSUPPORTED:  # MAVSDK's "ask me with _INT"
                up.legacy = False
                self._legacy_peers.discard(peer)
                self._request(up, now)
                return
            log.info("%s upload from %s cancelled by the GCS (%s); previous list kept",
                     type_name(up.mission_type), peer, result_name(msg.type))
            del self._uploads[msg.mission_type]
            return
        self._downloads.pop((peer, msg.mission_type), None)  # the end of a download (or nothing)

    def _on_clear_all(self, msg: mav.MAVLink_mission_clear_all_message, peer: P, src: Src, now: float) -> None:
        mission_type = msg.mission_type
        if mission_type == mav.MAV_MISSION_TYPE_ALL:
            types = sorted(MISSION_TYPES)
        elif mission_type in MISSION_TYPES:
            types = [mission_type]
        else:
            self._unsupported(msg, peer, src)
            return
        for t in types:
            up = self._uploads.get(t)
            if up is not None and up.peer != peer:
                self._ack(peer, *src, mav.MAV_MISSION_DENIED, mission_type)
                return
        outcome = mav.MAV_MISSION_ACCEPTED
        for t in types:
            self._uploads.pop(t, None)  # the same peer's own upload: clearing supersedes it
            self._finished.pop(t, None)
            result, reason = self._store.clear(t)
            self._log_result("clear", t, peer, result, reason)
            if outcome == mav.MAV_MISSION_ACCEPTED:
                outcome = result
        self._ack(peer, *src, outcome, mission_type)

    def _on_set_current(self, msg: mav.MAVLink_mission_set_current_message, peer: P, src: Src, now: float) -> None:
        if not self._store.set_current(msg.seq):
            log.info("MISSION_SET_CURRENT %d from %s refused by the store", msg.seq, peer)

    def _on_partial(self, msg: PartialListMessage, peer: P, src: Src, now: float) -> None:
        log.info("%s from %s: partial lists are not supported", msg.get_type(), peer)
        self._ack(peer, *src, mav.MAV_MISSION_UNSUPPORTED, msg.mission_type)

    # --- helpers ---------------------------------------------------------------------------------------
    def _unsupported(self, msg: _OfType, peer: P, src: Src) -> None:
        log.info("%s for %s from %s: unsupported", msg.get_type(), type_name(msg.mission_type), peer)
        self._ack(peer, *src, mav.MAV_MISSION_UNSUPPORTED, msg.mission_type)

    def _denied_while_uploading(self, mission_type: int, peer: P, src: Src) -> bool:
        """Downloads wait for an upload of their type to end (ArduPilot): answer DENIED and return True."""
        if mission_type not in self._uploads:
            return False
        self._ack(peer, *src, mav.MAV_MISSION_DENIED, mission_type)
        return True

    def _ack(self, peer: P, sysid: int, compid: int, result: int, mission_type: int) -> None:
        self._send(mav.MAVLink_mission_ack_message(sysid, compid, result, mission_type), peer)

    @staticmethod
    def _log_result(what: str, mission_type: int, peer: Peer, result: int, reason: str) -> None:
        if result == mav.MAV_MISSION_ACCEPTED:
            log.info("%s %s from %s: accepted", type_name(mission_type), what, peer)
        else:
            log.info("%s %s from %s: %s (%s)", type_name(mission_type), what, peer, result_name(result),
                     reason)
