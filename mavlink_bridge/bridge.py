"""``MavlinkBridge``: the vehicle on the wire. Polled once per controller tick from the fixed-rate loop:
drain every link, dispatch each message to its protocol, send the telemetry that is due, turn the
controller's events into STATUSTEXT and MISSION_ITEM_REACHED, and watch the ground-station link.

Timing: telemetry rates count simulated time (time_boot_ms is simulated time, as ArduPilot SITL's); what
depends on the other side counts wall time, because ground stations send heartbeats and retries on wall
time: the ground-station-loss failsafe (FS_GCS_TIMEOUT seconds of wall time without a GCS heartbeat) and
the mission protocol's retries. So a connected client sees the same behaviour at ``--speedup 1`` and
``--speedup 50``; the moment the link is declared lost is applied at a tick boundary and announced as an
event, so the log records when it fired.
"""

from __future__ import annotations

import logging
import struct
import time
from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mav

from mavlink_bridge import framing
from mavlink_bridge import telemetry as tm
from mavlink_bridge.commands import CommandHandler, from_int, from_long
from mavlink_bridge.dialect import ARDUPILOT, Dialect
from mavlink_bridge.ftp import FtpServer, Op
from mavlink_bridge.links import LinkSpec, Peer
from mavlink_bridge.log_transfer import LogServer
from mavlink_bridge.logfiles import LogDirectory
from mavlink_bridge.mission_protocol import MissionServer
from mavlink_bridge.missions import VehicleMissionStore
from mavlink_bridge.offboard import Offboard
from mavlink_bridge.pacing import PacedStreams
from mavlink_bridge.param_file import PackedParam
from mavlink_bridge.params import ParamServer, mav_param_type
from mavlink_bridge.signing import DropReporter, Signing
from mavlink_bridge.tcp_links import open_link
from vfc import __version__
from vfc.types import CommandResult, Event, Mode, Result, Severity
from vfc.vehicle import Vehicle

log = logging.getLogger("vfc.mavlink")

STATUSTEXT_LEN = 50
RECEIVE_PERIOD = 0.001   # s of wall time between socket reads while the loop runs flat out
PREARM_CHECK_TICKS = 30  # base ticks (25 ms at 1200 Hz) between checks whether armable changed
MESSAGE_LOG_LIMIT = 10_000
NEVER = 1 << 62          # a tick no run reaches (the stream table's earliest_us with nothing streamed)


def _version_number(text: str) -> int:
    parts = [int(p) for p in text.split(".")[:3] if p.isdigit()] + [0, 0, 0]
    return (parts[0] << 24) | (parts[1] << 16) | (parts[2] << 8) | mav.FIRMWARE_VERSION_TYPE_DEV


class MavlinkBridge:
    """The MAVLink side of one vehicle (see the module docstring).

    Args:
        vehicle: the vehicle it speaks for (``vfc.vehicle.Vehicle``: commands act on it, telemetry reads its
            snapshot).
        links: where to send and listen.
        dialect: how the vehicle presents itself.
        sysid, compid: this vehicle's MAVLink ids.
        instance: vehicle instance number (for the AUTOPILOT_VERSION uid).
        clock: wall clock [s] for link timeouts and protocol retries.
        watch_gcs_link: declare the ground-station link lost or back on ``clock`` (False: the caller does,
            through ``set_gcs_link_lost``; a re-simulation replays the logged decisions at their ticks).
        signing_key: a 32-byte MAVLink 2 signing key (``mavlink_bridge.signing``): every frame sent is signed,
            unsigned, wrongly signed and replayed frames are dropped and counted; None: no signing until a
            SETUP_SIGNING sets a key.
        log_files: the log directory served by MAVLink FTP and the log protocol (None: no logs served;
            ``@PARAM/param.pck`` always is).
    """

    def __init__(self, vehicle: Vehicle, links: list[LinkSpec], dialect: Dialect = ARDUPILOT, sysid: int = 1,
                 compid: int = 1,
                 instance: int = 0, clock: Callable[[], float] = time.monotonic,
                 watch_gcs_link: bool = True, signing_key: bytes | None = None,
                 log_files: LogDirectory | None = None) -> None:
        self.vehicle = vehicle
        self.dialect = dialect
        self.sysid, self.compid, self.instance = sysid, compid, instance
        self.clock = clock
        self.watch_gcs_link = watch_gcs_link
        self.links = [open_link(spec) for spec in links]
        self.packer = mav.MAVLink(None, sysid, compid)
        self.signing = Signing(self.packer, signing_key)
        self._drops = DropReporter()
        self.streams = tm.StreamTable()
        self.commands = CommandHandler(self)
        self.params = ParamServer(self)
        self.offboard = Offboard(self)
        self.mission_store = VehicleMissionStore(self)
        self.missions = MissionServer(self.mission_store, self.send, clock, target_system=sysid,
                                      target_component=compid)
        self.log_files = log_files if log_files is not None else LogDirectory(None)
        self.ftp = FtpServer(self.log_files, self._packed_params if self.dialect.param_file else None, clock)
        self.log_server = LogServer(self.log_files, lambda: self.vehicle.snapshot().armed)
        self.paced: PacedStreams[Peer] = PacedStreams()   # FTP bursts, log data and listings: a few frames per round
        self.paced.on_start = self._wake
        self.flavour = dialect.flavour(self)   # the dialect's behaviours (flavour.Flavour: ArduPilot's)
        self.commands.handlers.update(self.flavour.command_handlers())
        # Observers of the traffic: tap(direction "in"/"out", peer, message, wire bytes, wall time of the
        # bridge round), once per datagram as it crossed the wire; sent_listeners(message), once per message
        # sent or broadcast (peers or none); and of the ground-station link (True = lost).
        self.taps: list[Callable[[str, Peer, object, bytes, float], None]] = []
        self.sent_listeners: list[Callable[[object], None]] = []
        self.link_listeners: list[Callable[[bool], None]] = []
        self._now = clock()
        self.counters = {"rx": 0, "tx": 0, "bad": 0, "ignored": 0, "unknown": 0, "errors": 0}
        self.reboot_requested = False
        self._gcs_last_wall: float | None = None
        self._gcs_lost_announced = False
        self._throttle: dict[str, float] = {}
        self._last_receive = float("-inf")
        self.receive_period = RECEIVE_PERIOD   # s of wall time between own socket reads (a swarm polls for them)
        self._text_id = 0
        self._next_expiry = float("-inf")
        self._armable = False
        self._quiet_until = -1   # the tick before which no round is needed between socket reads (``pump``)
        self._stream_tick = (-1, 0)   # (streams.earliest_us, the first tick that reaches it)
        self._check_only = False      # the tick _quiet_until has nothing due but the armable check
        self._attach()

    # --- wiring ----------------------------------------------------------------------------------------
    @property
    def mission_seq_offset(self) -> int:
        """Wire seq of vfc mission item 0."""
        return self.mission_store.offset

    def _attach(self) -> None:
        self._tick_rate = self.vehicle.tick_rate   # read by every round
        self._stream_tick = (-1, 0)
        self.streams.on_change = self._wake
        self._wake()
        self.vehicle.add_listener(self._on_event)
        self.vehicle.set_gcs_link_watched()
        self.flavour.attach()

    def rebind(self, vehicle: Vehicle) -> None:
        """Speak for a new vehicle (after PREFLIGHT_REBOOT_SHUTDOWN); links and peers stay."""
        self.vehicle = vehicle
        self.reboot_requested = False
        self.streams = tm.StreamTable()
        self.mission_store.fence_items, self.mission_store.rally_items = [], []
        self._gcs_last_wall = None
        self._armable = False
        self._attach()

    def request_reboot(self) -> None:
        """Ask the composition root to restart the simulated vehicle (after this tick's replies)."""
        self.reboot_requested = True

    def now_us(self) -> int:
        """Simulated time [us]."""
        return self.vehicle.time_us

    # --- sending ---------------------------------------------------------------------------------------
    def _pack(self, msg, peer: Peer) -> bytes:
        """Frame ``msg`` for ``peer`` with the peer's next sequence number (each peer is its own MAVLink
        channel, as each ArduPilot channel has its own ``current_tx_seq``: every datagram it receives is the
        next in its sequence, whatever the other peers are sent)."""
        seq = self.packer.seq = peer.tx_seq
        peer.tx_seq = (seq + 1) & 0xFF
        if self.signing.active:   # signed frames are MAVLink 2 only, whatever the peer spoke
            self.signing.before_pack()
            return msg.pack(self.packer)
        if peer.mavlink1 or not framing.available:
            return msg.pack(self.packer, force_mavlink1=peer.mavlink1)
        packer = self.packer   # pymavlink's frame, without its per-frame objects (mavlink_bridge.framing)
        return framing.frame_v2(msg, seq, packer.srcSystem, packer.srcComponent)

    def _emit(self, msg, peer: Peer) -> None:
        data = self._pack(msg, peer)
        peer.link.send(peer, data)
        self.counters["tx"] += 1
        for tap in self.taps:
            tap("out", peer, msg, data, self._now)

    def send(self, msg, peer: Peer) -> None:
        """Send one message to one peer (MAVLink 1 framing for a MAVLink 1 peer)."""
        for listener in self.sent_listeners:
            listener(msg)
        self._emit(msg, peer)

    def broadcast(self, msg) -> None:
        """Send one message to every peer of every link (framed per peer: each has its own sequence)."""
        for listener in self.sent_listeners:
            listener(msg)
        for link in self.links:
            for peer in list(link.peers.values()):
                self._emit(msg, peer)

    def statustext(self, severity: int, text: str, throttle_key: str | None = None) -> None:
        """Broadcast a STATUSTEXT (split into 50-byte chunks with an id, MAVLink 2 style, when longer)."""
        now = self.clock()
        if throttle_key is not None:
            if now - self._throttle.get(throttle_key, -1e9) < 1.0:
                return
            self._throttle[throttle_key] = now
        raw = text.encode("ascii", errors="replace")
        if len(raw) <= STATUSTEXT_LEN:
            self.broadcast(mav.MAVLink_statustext_message(severity, raw, 0, 0))
            return
        self._text_id = self._text_id % 0xFFFF + 1     # a new id per long text (1..65535; 0 = not chunked)
        ident = self._text_id
        for seq, start in enumerate(range(0, len(raw), STATUSTEXT_LEN)):
            self.broadcast(mav.MAVLink_statustext_message(severity, raw[start:start + STATUSTEXT_LEN], ident, seq))

    def _on_event(self, ev: Event) -> None:
        if not self.flavour.on_event(ev):   # mission progress is the flavour's to report
            self.statustext(int(ev.severity), ev.text)

    def _context(self) -> tm.Context:
        return tm.Context(status=self.vehicle.snapshot(), vehicle=self.vehicle, dialect=self.dialect,
                          time_boot_ms=self.now_us() // 1000, mission_seq_offset=self.mission_seq_offset,
                          flavour=self.flavour)

    def can_stream(self, msg_id: int) -> bool:
        """Whether ``msg_id`` is a telemetry message this vehicle can send."""
        return msg_id in tm.STREAMS

    def _autopilot_version(self):
        d = self.dialect
        uid = 0x5646430000000000 | ((self.instance & 0xFFFF) << 16) | (self.sysid & 0xFF)
        return mav.MAVLink_autopilot_version_message(
            d.capabilities, d.flight_sw_version, _version_number(__version__), 0, 0,
            b"vfc\x00\x00\x00\x00\x00", b"\x00" * 8, b"\x00" * 8, 0, 0, uid, [0] * 18)

    def send_now(self, msg_id: int, peer: Peer | None = None) -> bool:
        """Send ``msg_id`` now (REQUEST_MESSAGE); to ``peer`` or everyone. False if it cannot be sent."""
        if msg_id == mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            msg = self._autopilot_version()
        elif msg_id in tm.STREAMS:
            msg = tm.STREAMS[msg_id][0](self._context())
        else:
            return False
        if peer is None:
            self.broadcast(msg)
        else:
            self.send(msg, peer)
        return True

    # --- modes -------------------------------------------------------------------------------------------
    def set_custom_mode(self, custom: int) -> CommandResult:
        """Switch to the mode numbered ``custom`` in this dialect (the flavour's rules: ``Flavour.set_mode``)."""
        return self.flavour.set_mode(custom)

    # --- receiving ---------------------------------------------------------------------------------------
    def pump(self, receive: bool = False) -> None:
        """One bridge round: receive and dispatch, protocol timers, telemetry, GCS link watch.

        The sockets are read at most once per ``receive_period`` (default RECEIVE_PERIOD) of wall time (at 100x
        a controller tick takes 25 us of wall time; a message still waits at most a millisecond), or now with
        ``receive`` (the caller saw a socket readable). Between reads a round runs only from the tick something
        can be due (``_quiet_until``: the next telemetry message, the next armable check; every tick while a
        transfer, a parameter download or the flavour's own round runs), so most ticks cost one comparison."""
        now = self._now = self.clock()
        tick = self.vehicle.tick
        if not receive and now - self._last_receive < self.receive_period:
            if tick < self._quiet_until:
                return
            if self._check_only and tick < self._stream_tick[1]:   # nothing but the armable check is due
                self._check_armable(tick)
                self._quiet_until = self._next_due_tick(tick)
                return
        self._round(now, tick, receive)

    def _round(self, now: float, tick: int, receive: bool) -> None:
        if receive or now - self._last_receive >= self.receive_period:
            self._last_receive = now
            for link in self.links:
                for peer, data in link.receive(now):
                    self._receive(peer, data, now)
            if now >= self._next_expiry:   # once a second: forget peers silent for links.PEER_TIMEOUT
                self._next_expiry = now + 1.0
                for link in self.links:
                    link.expire(now)
            self.missions.poll()
            dropped = self._drops.summary(now)
            if dropped is not None:
                self.vehicle.report(Severity.WARNING, dropped, "signing")
            if self.watch_gcs_link:
                self._watch_gcs(now)
        self._quiet_until = -1   # what the round does may start something that runs every round
        if self.flavour.every_round:
            self.flavour.pump(now)
        if self.params.downloading:
            self.params.pump()
        if self.paced:
            self.paced.pump(now, self.send, alive=lambda peer: peer.link.peers.get(peer.address) is peer)
        self._check_armable(tick)
        now_us = int(tick * 1_000_000 // self._tick_rate)   # now_us() of this tick
        streams = self.streams
        due = streams.due(now_us) if now_us >= streams.earliest_us else None
        if due:
            ctx = self._context()
            for msg_id in due:
                try:   # built and packed (a field out of its wire range fails the pack): never stop the flight
                    self.broadcast(tm.STREAMS[msg_id][0](ctx))
                except (ValueError, TypeError, OverflowError, struct.error) as err:
                    self.counters["bad"] += 1
                    log.error("telemetry message %d not sent: %s", msg_id, err)
        if self._quiet_until < 0:   # nothing asked for the next tick's round (``_wake``): skip to what is due
            self._quiet_until = self._next_due_tick(tick)

    def _check_armable(self, tick: int) -> None:
        """Every PREARM_CHECK_TICKS: has the vehicle become armable, or stopped being? Then SYS_STATUS now."""
        if tick % PREARM_CHECK_TICKS == 0:
            armable = not self.vehicle.prearm_failures()   # cheaper than a snapshot, 40 times a second
            if armable != self._armable:      # tell clients at once, not at the next SYS_STATUS
                self._armable = armable
                self.send_now(mav.MAVLINK_MSG_ID_SYS_STATUS)

    def _next_due_tick(self, tick: int) -> int:
        """The first tick after ``tick`` whose round may have work without a socket read: ``tick + 1`` while
        something runs every round, else the next armable check or telemetry message, whichever comes first."""
        self._check_only = False
        if self.flavour.every_round or self.params.downloading or self.paced:
            return tick + 1
        check = (tick // PREARM_CHECK_TICKS + 1) * PREARM_CHECK_TICKS
        earliest = self.streams.earliest_us
        if earliest != self._stream_tick[0]:
            rate = self._tick_rate
            first = int(earliest * rate // 1_000_000) - 1   # at or before the first tick whose now_us reaches it
            while first < NEVER and int(first * 1_000_000 // rate) < earliest:
                first += 1
            self._stream_tick = (earliest, first)
        self._check_only = check < self._stream_tick[1]
        return max(tick + 1, min(check, self._stream_tick[1]))

    def _wake(self) -> None:
        """Run the next round whatever is due (the stream table changed, a message was injected)."""
        self._quiet_until = -1
        self._check_only = False

    def _receive(self, peer: Peer, data: bytes, now: float, verified: bool = False) -> None:
        if peer.parser is None:
            parser = mav.MAVLink(None, 0, 0)
            parser.robust_parsing = True
            peer.parser = parser
        if data[:1] == b"\xfe":
            peer.mavlink1 = True
        elif data[:1] == b"\xfd":
            peer.mavlink1 = False
        try:
            msgs = peer.parser.parse_buffer(data) or []
        except Exception as err:  # pymavlink raises bare Exception subclasses on bad frames
            self.counters["bad"] += 1
            peer.stats["bad"] += 1
            log.debug("bad datagram from %s: %s", peer, err)
            return
        for msg in msgs:
            if msg.get_type() == "BAD_DATA":
                self.counters["bad"] += 1
                peer.stats["bad"] += 1
                continue
            if self.signing.active and not verified and not self._signature_ok(msg, peer, now):
                continue
            self.counters["rx"] += 1
            peer.stats["rx"] += 1
            try:   # recording it (the log's tap) is part of handling it
                for tap in self.taps:
                    tap("in", peer, msg, bytes(msg.get_msgbuf()), now)
                self._dispatch(msg, peer, now)
            except Exception:   # a message we mishandle must never stop the vehicle: log it, count it
                self.counters["errors"] += 1
                log.exception("message %s from %s could not be handled", msg.get_type(), peer)

    def inject(self, peer: Peer, data: bytes, now: float) -> None:
        """Handle ``data`` as if it had just arrived from ``peer`` at wall time ``now`` (re-simulation of a
        logged run feeds its recorded incoming frames through here, at their recorded ticks; the log holds
        only frames that passed the signature check, so they are not checked again)."""
        self._now = now
        self._wake()
        self._receive(peer, data, now, verified=True)

    def _signature_ok(self, msg, peer: Peer, now: float) -> bool:
        """Check a frame's signature (signing on); a dropped one is counted and, sparingly, announced."""
        verdict = self.signing.check(bytes(msg.get_msgbuf()), msg.get_msgId(), msg.get_srcSystem(),
                                     msg.get_srcComponent())
        if verdict.ok:
            return True
        self.counters["ignored"] += 1
        sender = "{}:{} ({}/{})".format(*peer.address, msg.get_srcSystem(), msg.get_srcComponent())
        log.info("signing: %s %s from %s dropped", verdict.value, msg.get_type(), sender)
        text = self._drops.note(verdict, sender, msg.get_type(), now)
        if text is not None:
            self.vehicle.report(Severity.WARNING, text, "signing")
        return False

    def _for_us(self, msg) -> bool:
        """Addressed to this system (or all, 0) and this component (or all, 0), as MAVLink routing says: a
        command for this system's camera or for another vehicle is not the autopilot's to obey.
        MANUAL_CONTROL names its system in ``target``."""
        system = getattr(msg, "target_system", getattr(msg, "target", None))
        component = getattr(msg, "target_component", None)
        return system in (None, 0, self.sysid) and component in (None, 0, self.compid)

    def _dispatch(self, msg, peer: Peer, now: float) -> None:
        t = msg.get_type()
        if t == "HEARTBEAT":
            if self.flavour.is_my_gcs(msg):
                self._gcs_seen(peer, now)
            return
        if not self._for_us(msg):
            self.counters["ignored"] += 1
            return
        if t == "COMMAND_LONG":
            self.commands.handle(from_long(msg), peer, now)
        elif t == "COMMAND_INT":
            self.commands.handle(from_int(msg), peer, now)
        elif t == "SET_MODE":
            self.flavour.handle_set_mode(msg, peer)
        elif t in ("MISSION_ITEM", "MISSION_ITEM_INT") and msg.current == 2:
            self._guided_item(msg, peer)
        elif t.startswith("MISSION_"):
            if not self.missions.handle(msg, peer):
                self.counters["unknown"] += 1
        elif t.startswith("PARAM_"):
            if not self.params.handle(msg, peer):
                self.counters["unknown"] += 1
        elif t == "SET_POSITION_TARGET_LOCAL_NED":
            if self.flavour.accept_setpoint(now):
                self.offboard.position_target_local(msg)
        elif t == "SET_POSITION_TARGET_GLOBAL_INT":
            if self.flavour.accept_setpoint(now):
                self.offboard.position_target_global(msg)
        elif t == "SET_ATTITUDE_TARGET":
            if self.flavour.accept_setpoint(now):
                self.offboard.attitude_target(msg)
        elif t in ("MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE"):
            if not self.flavour.obeys_pilot(msg):   # ArduPilot: only from SYSID_MYGCS
                self.counters["ignored"] += 1
                return
            if self.flavour.is_my_gcs(msg):   # ArduPilot: pilot input from the GCS is a heartbeat too
                self._gcs_seen(peer, now)
            self.flavour.pilot_input(now)
            if t == "MANUAL_CONTROL":
                self.offboard.manual_control(msg)
            else:
                self.offboard.rc_override(msg)
        elif t == "REQUEST_DATA_STREAM":
            self._request_data_stream(msg)
        elif t == "TIMESYNC":
            if msg.tc1 == 0:
                self.send(mav.MAVLink_timesync_message(self.now_us() * 1000, msg.ts1), peer)
        elif t == "SETUP_SIGNING":
            self._setup_signing(msg)
        elif t == "FILE_TRANSFER_PROTOCOL":
            self._file_transfer(msg, peer)
        elif t in ("LOG_REQUEST_LIST", "LOG_REQUEST_DATA", "LOG_REQUEST_END", "LOG_ERASE"):
            self._log_request(msg, peer)
        else:
            self.counters["unknown"] += 1

    def _gcs_seen(self, peer: Peer, now: float) -> None:
        """Traffic from this vehicle's ground station: it feeds the GCS failsafe."""
        peer.gcs = True
        self._gcs_last_wall = now
        self.vehicle.gcs_heartbeat()

    def _guided_item(self, msg, peer: Peer) -> None:
        """A MISSION_ITEM(_INT) with current = 2: "fly to here" in GUIDED (MAVProxy's ``guided``, Mission
        Planner's fly-to), answered with MISSION_ACK as ArduPilot does."""
        lat, lon = (msg.x, msg.y) if msg.get_type() == "MISSION_ITEM" else (msg.x * 1e-7, msg.y * 1e-7)
        alt = msg.z
        s = self.vehicle.snapshot()
        if msg.frame in (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT):
            alt -= s.home[2]
        result = self.vehicle.goto_global(lat, lon, alt) if s.mode is Mode.GUIDED else \
            CommandResult(Result.DENIED, "not in GUIDED")
        code = mav.MAV_MISSION_ACCEPTED if result.ok else mav.MAV_MISSION_ERROR
        self.send(mav.MAVLink_mission_ack_message(msg.get_srcSystem(), msg.get_srcComponent(), code,
                                                  msg.mission_type), peer)
        if not result.ok:
            self.statustext(mav.MAV_SEVERITY_WARNING, f"Fly-to refused: {result.reason}", throttle_key="fly-to")

    # --- files: MAVLink FTP and the log protocol -----------------------------------------------------------
    def _packed_params(self) -> list[PackedParam]:
        """Every served parameter for ``@PARAM/param.pck``: its PARAM_VALUE type (``params.mav_param_type``),
        value and default."""
        served = self.params
        defaults = served.registry.defaults()
        out = []
        for index in range(served.count()):
            name = served.name_at(index)
            spec = served.spec(name)
            ptype = mav_param_type(spec, self.dialect.param_int_widths)
            out.append(PackedParam(name, ptype, served.value(name), defaults.get(name, spec.default)))
        return out

    def _file_transfer(self, msg, peer: Peer) -> None:
        """FILE_TRANSFER_PROTOCOL: the FTP server's replies to the sender, a burst paced after them."""
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        client = (peer, *src)
        response = self.ftp.handle(msg.payload, client)
        session, opcode = msg.payload[2], msg.payload[3]
        if opcode in (Op.TERMINATE_SESSION, Op.RESET_SESSIONS, Op.OPEN_FILE_RO):
            for key in [k for k in self.paced.running() if k[:2] == ("ftp", client)
                        and (opcode == Op.RESET_SESSIONS or k[2] == session)]:
                self.paced.cancel(key)
        for payload in response.replies:
            self.send(self._ftp_message(payload, src), peer)
        if response.burst is not None:
            self.paced.start(("ftp", client, session), peer,
                             (self._ftp_message(p, src) for p in response.burst))
        if response.notice:
            self.statustext(mav.MAV_SEVERITY_WARNING, response.notice, throttle_key="ftp")

    @staticmethod
    def _ftp_message(payload: bytes, src: tuple[int, int]):
        return mav.MAVLink_file_transfer_protocol_message(0, src[0], src[1], list(payload))

    def _log_request(self, msg, peer: Peer) -> None:
        """LOG_*: the log server's answer, its listing or data paced."""
        reply = self.log_server.handle(msg, (peer, msg.get_srcSystem(), msg.get_srcComponent()))
        if reply.stream is not None:
            self.paced.start(("log",), peer, reply.stream)
        elif not self.log_server.busy:
            self.paced.cancel(("log",))
        if reply.notice:
            self.statustext(mav.MAV_SEVERITY_WARNING, reply.notice, throttle_key="log")

    def _setup_signing(self, msg) -> None:
        """SETUP_SIGNING: set, change or (all-zero key and timestamp) clear the key, as ArduPilot: refused
        while armed; with a key set it only gets here correctly signed (``_signature_ok``)."""
        sender = f"{msg.get_srcSystem()}/{msg.get_srcComponent()}"
        if self.vehicle.snapshot().armed:
            self.statustext(mav.MAV_SEVERITY_ALERT, "ERROR: Won't setup signing when armed")
            return
        key = bytes(msg.secret_key)
        if not any(key) and msg.initial_timestamp == 0:   # said while still signed: signed peers hear it
            self.vehicle.report(Severity.NOTICE, f"Signing off (SETUP_SIGNING from {sender})", "signing")
            self.signing.set_key(None)
            return
        self.signing.set_key(key, msg.initial_timestamp)
        self.vehicle.report(Severity.NOTICE, f"Signing key set (SETUP_SIGNING from {sender})", "signing")

    def _request_data_stream(self, msg) -> None:
        ids = tm.DATA_STREAMS.get(msg.req_stream_id)
        if ids is None:
            return
        rate = msg.req_message_rate if msg.start_stop else 0
        now = self.now_us()
        for msg_id in ids:
            self.streams.set_rate(msg_id, float(rate), now)

    def _watch_gcs(self, now: float) -> None:
        if self._gcs_last_wall is None:
            self.vehicle.set_gcs_link_lost(False)
            return
        self.set_gcs_link_lost(now - self._gcs_last_wall > float(self.vehicle.params["FS_GCS_TIMEOUT"]))

    def set_gcs_link_lost(self, lost: bool) -> None:
        """Declare the ground-station link lost (True) or back (False); link listeners hear of a change."""
        if lost != self.vehicle.gcs_link_lost:
            for fn in self.link_listeners:
                fn(lost)
        self.vehicle.set_gcs_link_lost(lost)

    def close(self) -> None:
        """Close every link and every file the FTP server has open."""
        self.ftp.close()
        for link in self.links:
            link.close()
