"""The hostile side of the reliability tests: what attacks the vehicle and the bench it is attacked on.

- :class:`HostileCorpus`: the seeded generator of hostile datagrams: random bytes, truncated, bit-flipped
  and bad-CRC frames, unknown message ids, wrong payload lengths, frames glued together, MAVLink 1, and valid
  frames of EVERY message type the vehicle handles (COMMAND_LONG / COMMAND_INT for every MAV_CMD it knows,
  MISSION_*, PARAM_*, SET_POSITION_TARGET_*, SET_ATTITUDE_TARGET, MANUAL_CONTROL, RC_CHANNELS_OVERRIDE,
  REQUEST_DATA_STREAM, TIMESYNC, SET_MODE, HEARTBEAT) built from pymavlink's message classes with extreme or
  non-finite fields, or addressed to another system or component.
- :class:`Bench`: one in-process vehicle (``vfc.app.options.build_simulation`` and a real ``MavlinkBridge`` on a
  ``udpin`` link on 127.0.0.1) with a ground-station socket and hostile sockets, all real UDP, stepped in
  lockstep with the traffic. The bridge's clock is the simulated time, so the bridge sees the traffic exactly
  as a ``vfc run --speedup 1`` does (every tick reads its socket; retries and timeouts count the same seconds
  the traffic rates count), only faster than real time.
- ``harness``: tests/protocol/conftest.py as a module (its ``launch_vehicle``, ``mavlink_client``,
  ``protocol_kit``, ``free_udp_port``), loaded once.

A module of its own (not conftest.py) so that test modules import it by a name no other folder uses.
"""

from __future__ import annotations

import importlib.util
import math
import os
import select
import socket
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import ardupilotmega as mav

ROOT = Path(__file__).resolve().parents[2]
PROTOCOL_CONFTEST = ROOT / "tests" / "protocol" / "conftest.py"


def load_module(name: str, path: Path):
    """Import the file ``path`` as module ``name`` (once: a second call returns the first module)."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


# The protocol tests' launcher and client, shared rather than copied. Their ports come from
# vfc.testing.ports, one record per process, so this copy of that conftest and pytest's own never hand out
# the same port.
harness = load_module("_vfc_protocol_conftest", PROTOCOL_CONFTEST)
free_udp_port = harness.free_udp_port


# --- the hostile corpus --------------------------------------------------------------------------------
FLOAT32_MAX = 3.4028234e38
EXTREME_FLOATS = (math.nan, math.inf, -math.inf, FLOAT32_MAX, -FLOAT32_MAX, 1e30, -1e30)
"""Values no field of a real command carries: non-finite, or finite but absurd for any unit."""
INT_RANGES = {"int8_t": (-2**7, 2**7 - 1), "uint8_t": (0, 2**8 - 1), "int16_t": (-2**15, 2**15 - 1),
              "uint16_t": (0, 2**16 - 1), "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1),
              "int64_t": (-2**63, 2**63 - 1), "uint64_t": (0, 2**64 - 1)}

HANDLED_TYPES = (
    "HEARTBEAT", "COMMAND_LONG", "COMMAND_INT", "SET_MODE",
    "MISSION_COUNT", "MISSION_ITEM", "MISSION_ITEM_INT", "MISSION_REQUEST_LIST", "MISSION_REQUEST",
    "MISSION_REQUEST_INT", "MISSION_ACK", "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT",
    "MISSION_WRITE_PARTIAL_LIST", "MISSION_REQUEST_PARTIAL_LIST",
    "PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET",
    "SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "SET_ATTITUDE_TARGET",
    "MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE", "REQUEST_DATA_STREAM", "TIMESYNC",
)
"""Every message type ``MavlinkBridge._dispatch`` acts on."""

OBEYED_WHATEVER_THE_PARAMS = frozenset({mav.MAV_CMD_NAV_LAND, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH,
                                        mav.MAV_CMD_NAV_LOITER_UNLIM})
"""Commands whose parameters may all be NaN ("use the current value", MAVLink's convention): a COMMAND_LONG
of one with garbage parameters is still a valid order, so in the hold corpus an extreme command of one to the
vehicle becomes DO_CHANGE_SPEED (they still come as wrong-target messages; test_every_command_answers_once
sends them to the vehicle)."""

KINDS = ("random_bytes", "random_frame_start", "truncated", "bit_flipped", "bad_crc", "unknown_id",
         "bad_length", "glued", "mavlink1", "extreme_fields", "wrong_target")
"""The kinds of hostile datagram ``HostileCorpus.datagram`` draws from (``flood`` adds "flood")."""


def message_class(name: str):
    """pymavlink's class of message type ``name``."""
    return getattr(mav, f"MAVLink_{name.lower()}_message")


def field_specs(cls) -> list[tuple[str, str, int]]:
    """(name, C type, array length or 0) of each field, in constructor order."""
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    return [(name, ctype, lengths[name]) for name, ctype in zip(cls.fieldnames, cls.fieldtypes)]


@dataclass
class Hostile:
    """One hostile datagram: its kind, the message type inside it (None when there is none) and bytes."""

    kind: str
    message: str | None
    data: bytes


@dataclass
class HostileCorpus:
    """A seeded generator of hostile datagrams for a vehicle ``sysid``/``compid``.

    Args:
        rng: the only source of randomness.
        sysid, compid: the vehicle's MAVLink ids (extreme messages are addressed to it, wrong-target ones
            to anybody else).
        commands: the MAV_CMD numbers the vehicle knows (``CommandHandler.handlers``).
        param_names: the vehicle's parameter names (PARAM_SET / READ of real names with absurd values).
        hold: only messages the vehicle must refuse or ignore (extreme fields for the commands in
            ``OBEYED_WHATEVER_THE_PARAMS`` go to other systems).
    """

    rng: np.random.Generator
    sysid: int
    compid: int
    commands: tuple[int, ...]
    param_names: tuple[str, ...]
    hold: bool = True
    counts: dict[str, int] = field(default_factory=dict)
    messages: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._packer = mav.MAVLink(None, 255, 190)   # a ground station's ids, as an attacker would use

    # --- values ------------------------------------------------------------------------------------------
    def _choice(self, seq):
        return seq[int(self.rng.integers(len(seq)))]

    def _extreme_int(self, ctype: str) -> int:
        lo, hi = INT_RANGES[ctype]
        return int(self._choice((lo, hi, hi - 1, lo + 1, (lo + hi) // 2 + int(self.rng.integers(-3, 4)))))

    def _any_value(self, ctype: str, length: int):
        if ctype == "char":
            raw = bytes(self.rng.integers(0, 256, int(self.rng.integers(0, length + 1)), dtype=np.uint8))
            return raw
        if ctype in ("float", "double"):
            vals = [self._choice(EXTREME_FLOATS) for _ in range(max(1, length))]
            return vals if length else vals[0]
        vals = [self._extreme_int(ctype) for _ in range(max(1, length))]
        return vals if length else vals[0]

    def _other_target(self, has_component: bool) -> tuple[int, int]:
        """(system, component) that is not this vehicle: another system, or (for a message that names a
        component) this system's other component."""
        if not has_component or self.rng.random() < 0.5:
            system = int(self.rng.integers(1, 256))
            while system == self.sysid:
                system = int(self.rng.integers(1, 256))
            return system, int(self.rng.integers(0, 256))
        component = int(self.rng.integers(2, 256))
        return self.sysid, component if component != self.compid else 154

    # --- messages ----------------------------------------------------------------------------------------
    def message(self, name: str, wrong_target: bool = False):
        """A message of type ``name`` with extreme fields (each float NaN, +-inf, +-1e30 or +-3.4e38, each
        integer at or next to an end of its range or mid-range, strings random bytes) addressed to the
        vehicle, or (``wrong_target``) to another system or another component of the vehicle's system.
        Addressed to the vehicle, a few fields are narrowed (``_make_invalid``) so that the message is one
        the vehicle must refuse or ignore on purpose."""
        cls = message_class(name)
        values = {n: self._any_value(t, k) for n, t, k in field_specs(cls)}
        ours = (self.sysid, self.compid)
        target = self._other_target("target_component" in values) if wrong_target else ours
        for key, value in zip(("target_system", "target_component"), target):
            if key in values:
                values[key] = value
        if "target" in values:     # MANUAL_CONTROL
            values["target"] = target[0] if wrong_target else self.sysid
        if not wrong_target:
            self._make_invalid(name, values)
        return cls(**values)

    def _make_invalid(self, name: str, v: dict) -> None:
        """Narrow the random fields so that the message is one the vehicle must refuse or ignore: a command
        it knows (or any number) with absurd parameters; a real parameter name with an absurd value; a mode
        number no supported mode has; a stick axis out of range; no RC channel in range; a stream id that
        names no stream; half the TIMESYNCs requests (answered, nothing else); half the MISSION_COUNTs of a
        real mission type (with an absurd count: NO_SPACE, an upload never finished, or 0 = clear)."""
        rng = self.rng
        if name in ("COMMAND_LONG", "COMMAND_INT"):
            v["command"] = int(self._choice(self.commands) if rng.random() < 0.8 else rng.integers(0, 65536))
            if self.hold and v["command"] in OBEYED_WHATEVER_THE_PARAMS:
                v["command"] = mav.MAV_CMD_DO_CHANGE_SPEED
        elif name in ("PARAM_SET", "PARAM_REQUEST_READ") and rng.random() < 0.7:
            v["param_id"] = self._choice(self.param_names).encode()
            if name == "PARAM_SET":   # ArduPilot stores any finite value: only a non-finite one must be refused
                v["param_value"] = float(self._choice((math.nan, math.inf, -math.inf)))
        elif name == "SET_MODE":
            v["custom_mode"] = int(self._choice((2**32 - 1, 1, 7, 8, 10, 11, 13, 14, 15, 18, 19, 100, 1000)))
        elif name == "MANUAL_CONTROL":   # at least one axis outside [-1000, 1000] (0x7FFF = "not used")
            axis = self._choice(("x", "y", "z", "r"))
            v[axis] = int(self._choice((-32768, -1001, 1001, 20000, 32766)))
        elif name == "RC_CHANNELS_OVERRIDE":   # no channel 1-4 inside the PWM range: nothing to override
            for k in range(1, 5):
                v[f"chan{k}_raw"] = int(self._choice((0, 65535, 65534, 1, 799, 2201, 40000)))
        elif name == "REQUEST_DATA_STREAM":   # a stream id that names no stream
            v["req_stream_id"] = int(self._choice((5, 7, 8, 9, 13, 100, 254, 255)))
        elif name == "TIMESYNC" and rng.random() < 0.5:
            v["tc1"] = 0   # a request: answered, whatever its ts1
        elif name == "MISSION_COUNT" and rng.random() < 0.5:
            v["mission_type"] = int(self._choice((0, 1, 2)))

    def pack(self, msg, mavlink1: bool = False) -> bytes:
        """The wire bytes of ``msg`` (MAVLink 2 unless ``mavlink1``)."""
        return bytes(msg.pack(self._packer, force_mavlink1=mavlink1))

    def valid_frame(self, wrong_target: bool | None = None, mavlink1: bool = False) -> tuple[str, bytes]:
        """(type, bytes) of a random handled message with extreme fields or a wrong target."""
        name = self._choice(HANDLED_TYPES)
        if mavlink1 and message_class(name).id > 255:
            name = "COMMAND_LONG"
        if wrong_target is None:
            wrong_target = self.rng.random() < 0.3
        if name in ("HEARTBEAT", "TIMESYNC"):
            wrong_target = False   # no target field
        return name, self.pack(self.message(name, wrong_target), mavlink1)

    # --- datagrams ---------------------------------------------------------------------------------------
    def flood(self, name: str) -> Hostile:
        """One datagram of a flood of type ``name``: the message with extreme fields, to the vehicle."""
        self.counts["flood"] = self.counts.get("flood", 0) + 1
        self.messages[name] = self.messages.get(name, 0) + 1
        return Hostile("flood", name, self.pack(self.message(name)))

    def datagram(self, kind: str | None = None) -> Hostile:
        """One hostile datagram of ``kind`` (random kind if None)."""
        rng = self.rng
        kind = kind or self._choice(KINDS)
        name: str | None = None
        if kind == "random_bytes":
            data = bytes(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8))
        elif kind == "random_frame_start":
            body = bytes(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8))
            data = self._choice((b"\xfd", b"\xfe")) + body
        elif kind == "truncated":
            name, frame = self.valid_frame()
            data = frame[:int(rng.integers(1, len(frame)))]
        elif kind == "bit_flipped":
            name, frame = self.valid_frame()
            buf = bytearray(frame)
            for _ in range(int(rng.integers(1, 4))):
                bit = int(rng.integers(len(buf) * 8))
                buf[bit // 8] ^= 1 << (bit % 8)
            data = bytes(buf)
        elif kind == "bad_crc":
            name, frame = self.valid_frame()
            buf = bytearray(frame)
            buf[-1] ^= int(rng.integers(1, 256))
            data = bytes(buf)
        elif kind == "unknown_id":
            name, frame = self.valid_frame()
            buf = bytearray(frame)
            msgid = int(rng.integers(20000, 2**24))
            while msgid in mav.mavlink_map:
                msgid = int(rng.integers(20000, 2**24))
            buf[7:10] = msgid.to_bytes(3, "little")
            data = bytes(buf)
            name = None
        elif kind == "bad_length":
            name, frame = self.valid_frame()
            buf = bytearray(frame)
            buf[1] = int(rng.integers(0, 256))    # the length byte no longer matches the payload
            data = bytes(buf)
        elif kind == "glued":   # frames, garbage between them, one datagram
            parts = []
            for _ in range(int(rng.integers(2, 6))):
                parts.append(self.valid_frame()[1])
                parts.append(bytes(rng.integers(0, 256, int(rng.integers(0, 20)), dtype=np.uint8)))
            data = b"".join(parts)
        elif kind == "mavlink1":
            name, data = self.valid_frame(mavlink1=True)
        elif kind == "extreme_fields":
            name, data = self.valid_frame(wrong_target=False)
        elif kind == "wrong_target":
            name, data = self.valid_frame(wrong_target=True)
        else:
            raise ValueError(f"unknown kind {kind!r}")
        self.counts[kind] = self.counts.get(kind, 0) + 1
        if name is not None:
            self.messages[name] = self.messages.get(name, 0) + 1
        return Hostile(kind, name, data)


# --- the in-process bench ------------------------------------------------------------------------------
class Bench:
    """One in-process vehicle under fire (see the module docstring).

    Args:
        tmp_path: where its log goes (``log=True``).
        truth: fly on the true state (VFC_EST_TRUTH 1) instead of the estimator.
        hostile_peers: how many hostile sockets (distinct source ports) there are.
        log: write the run's MCAP log through ``vfc.app.start_log``, as ``vfc run`` does.
        seed: the simulation's seed.
        keep: keep every message the ground station receives (``received``); False reads and drops them.
    """

    def __init__(self, tmp_path: Path, *, truth: bool = False, hostile_peers: int = 6, log: bool = False,
                 seed: int = 0, keep: bool = True) -> None:
        from mavlink_bridge.bridge import MavlinkBridge
        from mavlink_bridge.links import LinkSpec
        from vfc.app.options import RunOptions, build_simulation
        from vfc.app.recording import start_log

        self.port = free_udp_port()
        self.opts = RunOptions(seed=seed, log_dir=str(tmp_path / "logs"), no_log=not log,
                               extra_params={"VFC_EST_TRUTH": int(truth)})
        self.sim = build_simulation(self.opts)
        self.bridge = MavlinkBridge(self.sim.vehicle, [LinkSpec("udpin", "127.0.0.1", self.port)],
                                    clock=lambda: self.sim.time)
        self.sim.observers.append(lambda _s: self.bridge.pump())
        self.logger = start_log(self.sim, self.opts, 1, self.bridge)
        self.vehicle = self.sim.vehicle
        self.address = ("127.0.0.1", self.port)
        self.gcs = self._socket()
        self.gcs_mav = mav.MAVLink(None, 255, 190)
        self.gcs_parser = mav.MAVLink(None, 0, 0)
        self.gcs_parser.robust_parsing = True
        self.hostile = [self._socket() for _ in range(hostile_peers)]
        self.received: list[tuple[float, object]] = []   # (simulated time, message) the GCS received
        self.keep = keep
        self.sent_gcs: list[bytes] = []
        self._unread = 0
        self._next_heartbeat = 0.0

    @staticmethod
    def _socket() -> socket.socket:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        s.setblocking(False)
        return s

    @property
    def link_socket(self) -> socket.socket:
        """The bridge's own socket (the one under fire)."""
        return self.bridge.links[0].sock

    # --- traffic -----------------------------------------------------------------------------------------
    def send_gcs(self, msg) -> bytes:
        """Send a message from the ground station (sysid 255, compid 190); returns its bytes."""
        data = bytes(msg.pack(self.gcs_mav))
        self.gcs.sendto(data, self.address)
        self.sent_gcs.append(data)
        self._unread += 1
        return data

    def send_hostile(self, data: bytes, index: int) -> None:
        """Send a datagram from hostile socket ``index``."""
        self.hostile[index % len(self.hostile)].sendto(data, self.address)
        self._unread += 1

    def _drain_gcs(self) -> None:
        while True:
            try:
                data = self.gcs.recv(65535)
            except BlockingIOError:
                return
            for m in self.gcs_parser.parse_buffer(data) or []:
                if self.keep and m.get_type() != "BAD_DATA":
                    self.received.append((self.sim.time, m))

    def _drain_hostile(self) -> None:
        for s in self.hostile:
            while True:
                try:
                    s.recv(65535)
                except BlockingIOError:
                    break

    def step(self, ticks: int = 1) -> None:
        """Step the vehicle ``ticks`` controller ticks, the GCS heartbeating at 1 Hz and reading replies.
        When many datagrams are in flight it first steps until the bridge has read them all (so the
        kernel never drops one: every datagram sent is a datagram the bridge handled)."""
        for _ in range(ticks):
            if self.sim.time >= self._next_heartbeat:
                self._next_heartbeat += 1.0
                self.send_gcs(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID,
                                                            0, 0, 0, 3))
            self.sim.step()
            self._drain_gcs()
        if self._unread > 64:
            self.settle()

    def settle(self, limit: int = 10_000) -> None:
        """Step until the bridge's socket holds nothing unread."""
        for _ in range(limit):
            if not select.select([self.link_socket], [], [], 0)[0]:
                break
            self.sim.step()
            self._drain_gcs()
        self._unread = 0
        self._drain_hostile()

    def run(self, seconds: float, until: Callable[[], bool] | None = None) -> bool:
        """Step ``seconds`` of simulated time (or until ``until()``); True if ``until`` was met."""
        end = self.sim.time + seconds
        while self.sim.time < end - 1e-9:
            self.step()
            if until is not None and until():
                return True
        return until is None

    def messages(self, kind: str, since: float = -1.0) -> list:
        """Messages of type ``kind`` the GCS received at or after simulated time ``since``."""
        return [m for t, m in self.received if t >= since and m.get_type() == kind]

    def command(self, command: int, *params: float, target: tuple[int, int] = (1, 1)):
        """Send COMMAND_LONG and step until its COMMAND_ACK arrives; returns the ACK (None after 2 s)."""
        p = (list(params) + [0.0] * 7)[:7]
        since = self.sim.time
        self.send_gcs(mav.MAVLink_command_long_message(*target, command, 0, *p))
        for _ in range(800):
            self.step()
            acks = [a for a in self.messages("COMMAND_ACK", since) if a.command == command]
            if acks:
                return acks[0]
        return None

    # --- flying ------------------------------------------------------------------------------------------
    def take_off(self, altitude: float = 10.0) -> None:
        """Arm in GUIDED, climb to ``altitude`` m and settle (through the command API: the flight is not what
        is tested)."""
        from vfc.types import Mode

        assert self.run(30.0, until=lambda: not self.sim.fc.prearm_failures()), "never armable"
        for r in (self.vehicle.set_mode(Mode.GUIDED), self.vehicle.arm(), self.vehicle.takeoff(altitude)):
            assert r.ok, r.reason
        self.run(15.0)

    def close(self) -> None:
        """Close the log, the bridge and every socket."""
        if self.logger is not None:
            self.logger.close()
        self.bridge.close()
        for s in (self.gcs, *self.hostile):
            s.close()


def udp_drops(port: int) -> int:
    """Datagrams the kernel dropped for the UDP socket bound to 127.0.0.1:``port`` (/proc/net/udp)."""
    want = f"0100007F:{port:04X}"
    for line in Path("/proc/net/udp").read_text().splitlines()[1:]:
        cols = line.split()
        if cols[1] == want:
            return int(cols[-1])
    raise LookupError(f"no UDP socket on 127.0.0.1:{port}")


# --- shared by the test_fuzz* files ----------------------------------------------------------------------
SEED = 20261213
NORMAL_RATE = 50.0                  # datagrams/s a busy ground station sends
HOSTILE_RATE = 10 * NORMAL_RATE     # what the hostile ports send together
HOSTILE_PORTS = 24                  # more than a link remembers (links.PEER_LIMIT = 16): peers churn
FLOOD_TYPES = ("HEARTBEAT", "PARAM_REQUEST_LIST", "PARAM_SET", "MISSION_REQUEST_LIST", "MISSION_COUNT",
               "MISSION_ITEM_INT", "COMMAND_LONG", "COMMAND_INT", "SET_POSITION_TARGET_LOCAL_NED",
               "SET_POSITION_TARGET_GLOBAL_INT", "MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE", "TIMESYNC",
               "SET_MODE")
HOLD_TOLERANCE = 0.5                # m: true position against the quiet twin, or the hold point
RATE_TOLERANCE = 0.10               # relative
PROCESS_DATAGRAMS = 10_000          # what test_fuzz_vfc_run.py sends to a real ``vfc run``


def vehicle_commands(bench: Bench) -> tuple[int, ...]:
    """The MAV_CMDs the bench's vehicle handles."""
    return tuple(sorted(bench.bridge.commands.handlers))


def bench_corpus(bench: Bench, seed: int, hold: bool = True) -> HostileCorpus:
    """A corpus aimed at the bench's vehicle: its ids, its commands, its parameter names."""
    return HostileCorpus(np.random.default_rng(seed), bench.bridge.sysid, bench.bridge.compid,
                         vehicle_commands(bench), tuple(bench.sim.params.names()), hold)


def rss_kib(pid: int | str = "self") -> int:
    """Resident memory of a process [KiB] (/proc/PID/status VmRSS)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0
