"""End-to-end tests of the flight logs: real ``vfc run`` processes driven by a pymavlink ground station over
UDP on 127.0.0.1, their MCAP logs read back, re-streamed (``vfc replay``) and re-simulated (``--resim``).

The vehicle launcher and the pymavlink client are the protocol tests' (``tests/protocol/conftest.py``:
``Launcher``, ``MavlinkClient``, ``wait_until``, ``free_udp_port``). A conftest cannot be imported by
name (pytest imports every directory's ``conftest.py`` as the module ``conftest`` and replaces it with
the next), so that file is loaded once by path as the module ``vfc_protocol_harness``; its fixtures
``launch_vehicle`` and ``mavlink_client`` are re-exported here. (Its port bookkeeping is therefore
separate from the protocol tests' copy; ports are still checked free before they are handed out.)

What this file adds:

* ``UdpTap``: the capture on the client's side of the wire. The vehicle sends to the tap; the tap hands
  every datagram unchanged to the client and every datagram of the client back to the vehicle, keeping a
  copy of each. The vehicle sees the tap as its one peer.
* ``GcsHeartbeat``: the ground station's 1 Hz HEARTBEAT, which a test can pause (to lose the link).
* ``scripted_flight`` (session scope): one flight driven over MAVLink through a tap, shared by the count,
  SIGTERM, replay and re-simulation tests: GUIDED, arm, takeoff, mission upload, AUTO, LOITER mid-mission
  and back to AUTO, then the ground station goes silent until the vehicle declares the link lost
  (FS_GCS_TIMEOUT 2 s of wall time: RTL), heartbeats again until it is back, and SIGTERM.
"""

from __future__ import annotations

import errno
import importlib.util
import math
import select
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest


def _load_harness():
    name = "vfc_protocol_harness"
    module = sys.modules.get(name)
    if module is None:
        path = Path(__file__).resolve().parents[1] / "protocol" / "conftest.py"
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return module


harness = _load_harness()
Launcher = harness.Launcher
MavlinkClient = harness.MavlinkClient
wait_until = harness.wait_until
free_udp_port = harness.free_udp_port
launch_vehicle = harness.launch_vehicle
mavlink_client = harness.mavlink_client

SPEEDUP = 10
HOME = (-35.363261, 149.165230, 584.0)
FS_GCS_TIMEOUT = 2.0          # s of wall time (the parameter's minimum)
LOG_LINE = "vfc: log "        # what vfc run prints once the log is open


class UdpTap:
    """A recording relay on the client's side (see the module docstring).

    Args:
        port: where the vehicle sends (``--mavlink udpout:127.0.0.1:PORT``).
        client_port: where the client listens (``MavlinkClient(client_port)``).

    Attributes:
        from_vehicle, from_client: every datagram relayed, in arrival order.
    """

    def __init__(self, port: int, client_port: int) -> None:
        self.port, self.client_port = port, client_port
        self.from_vehicle: list[bytes] = []
        self.from_client: list[bytes] = []
        self._vehicle_side = self._socket(("127.0.0.1", port))
        self._client_side = self._socket(("127.0.0.1", 0))
        self._vehicle_addr: tuple[str, int] | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name=f"udp-tap-{port}", daemon=True)
        self._thread.start()

    @staticmethod
    def _socket(addr: tuple[str, int]) -> socket.socket:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
        s.bind(addr)
        s.setblocking(False)
        return s

    def _run(self) -> None:
        vs, cs = self._vehicle_side, self._client_side
        while not self._stop.is_set():
            ready, _, _ = select.select([vs, cs], [], [], 0.05)
            for sock in ready:
                while True:
                    try:
                        data, addr = sock.recvfrom(65535)
                    except BlockingIOError:
                        break
                    except OSError as err:   # ICMP "port unreachable" from a side that went away
                        if err.errno in (errno.ECONNREFUSED, errno.ECONNRESET):
                            continue
                        raise
                    with self._lock:
                        if sock is vs:
                            self._vehicle_addr = addr
                            self.from_vehicle.append(data)
                            self._forward(cs, data, ("127.0.0.1", self.client_port))
                        elif self._vehicle_addr is not None:
                            self.from_client.append(data)
                            self._forward(vs, data, self._vehicle_addr)

    @staticmethod
    def _forward(sock: socket.socket, data: bytes, addr: tuple[str, int]) -> None:
        try:
            sock.sendto(data, addr)
        except OSError as err:
            if err.errno not in (errno.ECONNREFUSED, errno.ECONNRESET):
                raise

    def counts(self) -> tuple[int, int]:
        """(datagrams from the vehicle, datagrams from the client) so far."""
        with self._lock:
            return len(self.from_vehicle), len(self.from_client)

    def close(self) -> None:
        """Stop relaying and close both sockets."""
        self._stop.set()
        self._thread.join(2.0)
        self._vehicle_side.close()
        self._client_side.close()


class GcsHeartbeat:
    """A ground station's HEARTBEAT (MAV_TYPE_GCS) at 1 Hz of wall time from a client made with
    ``heartbeat=False``; ``paused`` stops it (the link goes silent), ``close`` ends it."""

    def __init__(self, client: MavlinkClient) -> None:
        self.client = client
        self.paused = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="gcs-heartbeat", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        mav = self.client.mavlink
        while not self._stop.is_set():
            if not self.client.received:   # nothing can go out before the vehicle is heard
                self._stop.wait(0.05)
                continue
            if not self.paused:
                self.client.send(lambda m: m.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID,
                                                            0, 0, 0))
            self._stop.wait(1.0)

    def close(self) -> None:
        """Stop sending."""
        self._stop.set()
        self._thread.join(2.0)


def mode_of(client: MavlinkClient, sysid: int) -> str | None:
    """The mode name of the latest HEARTBEAT from ``sysid`` (None before the first)."""
    from pymavlink import mavutil

    hb = client.last("HEARTBEAT", sysid)
    return None if hb is None else mavutil.mode_string_v10(hb)


def set_mode(client: MavlinkClient, vehicle, mode: str, timeout: float = 10.0) -> None:
    """Switch mode by name (pymavlink's ArduCopter mapping) and wait for the HEARTBEAT that shows it."""
    client.send(lambda m: client.conn.set_mode(mode))
    wait_until(lambda: mode_of(client, vehicle.sysid) == mode, timeout, f"mode {mode} in HEARTBEAT",
               vehicle.describe)


def upload_mission(client: MavlinkClient, vehicle, items: list[tuple], timeout: float = 20.0) -> int:
    """The mission protocol from the ground station's side: MISSION_COUNT, then the MISSION_ITEM_INT each
    MISSION_REQUEST(_INT) asks for, until MISSION_ACK; returns the ACK's type."""
    mav = client.mavlink
    t0 = time.monotonic()
    client.send(lambda m: m.mission_count_send(vehicle.sysid, 1, len(items), mav.MAV_MISSION_TYPE_MISSION))
    answered = 0
    deadline = t0 + timeout
    while time.monotonic() < deadline:
        acks = client.messages("MISSION_ACK", vehicle.sysid, t0)
        if acks:
            return acks[-1].type
        requests = [m for m in client.messages(sysid=vehicle.sysid, since=t0)
                    if m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST")]
        for req in requests[answered:]:
            item = items[req.seq]
            client.send(lambda m, item=item: m.mission_item_int_send(vehicle.sysid, 1, *item))
        answered = len(requests)
        time.sleep(0.01)
    pytest.fail(f"mission upload: no MISSION_ACK within {timeout:g} s\n{vehicle.describe()}")


def square_mission(mav, north_m: float = 30.0, east_m: float = 30.0, alt: float = 10.0) -> list[tuple]:
    """MISSION_ITEM_INT field tuples: home, takeoff, then north, north-east and east corners of a square."""
    dlat = north_m / 111_320.0
    dlon = east_m / (111_320.0 * math.cos(math.radians(HOME[0])))
    rel = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    home = (0, mav.MAV_FRAME_GLOBAL_INT, mav.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, round(HOME[0] * 1e7),
            round(HOME[1] * 1e7), HOME[2], mav.MAV_MISSION_TYPE_MISSION)
    mission = mav.MAV_MISSION_TYPE_MISSION
    takeoff = (1, rel, mav.MAV_CMD_NAV_TAKEOFF, 0, 1, 0, 0, 0, math.nan, 0, 0, alt, mission)
    corners = [(HOME[0] + dlat, HOME[1]), (HOME[0] + dlat, HOME[1] + dlon), (HOME[0], HOME[1] + dlon)]
    wps = [(seq, rel, mav.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, math.nan, round(la * 1e7), round(lo * 1e7),
            alt, mission) for seq, (la, lo) in enumerate(corners, start=2)]
    return [home, takeoff, *wps]


def log_path(vehicle) -> Path:
    """The log file ``vfc run`` reported (relative paths are relative to the vehicle's directory)."""
    text = wait_until(lambda: LOG_LINE in vehicle.output() and vehicle.output(), 10, "the log line",
                      vehicle.describe)
    line = next(ln for ln in text.splitlines() if ln.startswith(LOG_LINE))
    path = Path(line[len(LOG_LINE):].split(" (")[0].strip())
    return path if path.is_absolute() else vehicle.log.parent / path


def wait_armable(client: MavlinkClient, vehicle, timeout: float = 30.0) -> None:
    """Until SYS_STATUS reports the pre-arm checks passed."""
    mav = client.mavlink
    wait_until(lambda: (s := client.last("SYS_STATUS", vehicle.sysid)) is not None
               and s.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK,
               timeout, "the pre-arm checks to pass (SYS_STATUS)", vehicle.describe)


def arm_and_take_off(client: MavlinkClient, vehicle, alt: float = 10.0) -> None:
    """GUIDED, arm, NAV_TAKEOFF to ``alt`` m (both ACKs ACCEPTED), without waiting for the climb."""
    mav = client.mavlink
    wait_armable(client, vehicle)
    set_mode(client, vehicle, "GUIDED")
    takeoff = (0, 0, 0, 0, 0, 0, alt)
    for cmd, params in ((mav.MAV_CMD_COMPONENT_ARM_DISARM, (1,)), (mav.MAV_CMD_NAV_TAKEOFF, takeoff)):
        ack = client.command_long(vehicle.sysid, cmd, *params)
        assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, (cmd, ack, vehicle.describe())


@dataclass(frozen=True)
class E2EKit:
    """The helpers the ``e2e_kit`` fixture hands a test (conftest modules cannot be imported by name)."""

    speedup: float
    wait_until: Callable[..., object]
    free_udp_port: Callable[[], int]
    arm_and_take_off: Callable[..., None]
    log_path: Callable[[object], Path]
    vfc: Callable[..., subprocess.CompletedProcess]


def run_vfc(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """``vfc ARGS...`` (``python -m vfc`` of this interpreter), its output captured as text."""
    return subprocess.run([sys.executable, "-m", "vfc", *args], capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope="session")
def e2e_kit() -> E2EKit:
    """``E2EKit``: vehicle speedup, ``wait_until``, ``free_udp_port``, ``arm_and_take_off``, ``log_path``,
    ``vfc(*args)``."""
    return E2EKit(SPEEDUP, wait_until, free_udp_port, arm_and_take_off, log_path, run_vfc)


@dataclass
class ScriptedFlight:
    """The shared flight: its log, the tap's capture, the client's GLOBAL_POSITION_INT and the vehicle."""

    log: Path
    tap: UdpTap
    vehicle: object
    auto_started_at: float        # simulated time [s] of the first AUTO (time_boot_ms of the client's view)


def _reached(client: MavlinkClient, sysid: int, seq: int, since: float) -> bool:
    return any(m.seq == seq for m in client.messages("MISSION_ITEM_REACHED", sysid, since))


def _boot_s(client: MavlinkClient, sysid: int) -> float:
    m = client.last("GLOBAL_POSITION_INT", sysid)
    return m.time_boot_ms / 1000.0 if m is not None else 0.0


@pytest.fixture(scope="session")
def scripted_flight(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ScriptedFlight]:
    """The flight of the module docstring, flown once per session; the vehicle is stopped with SIGTERM."""
    launcher = Launcher(tmp_path_factory.mktemp("scripted_flight"))
    port, client_port = free_udp_port(), free_udp_port()
    tap = UdpTap(port, client_port)
    client = MavlinkClient(client_port, heartbeat=False)
    gcs = GcsHeartbeat(client)
    try:
        v = launcher.start(mavlink=[f"udpout:127.0.0.1:{port}"], speedup=SPEEDUP,
                           params={"FS_GCS_ENABLE": 1, "FS_GCS_TIMEOUT": FS_GCS_TIMEOUT}, args=["--seed", "7"])
        wait_until(lambda: client.last("HEARTBEAT", v.sysid), 10, "a HEARTBEAT", v.describe)
        client.conn.target_system, client.conn.target_component = v.sysid, 1
        mav = client.mavlink
        arm_and_take_off(client, v)
        wait_until(lambda: client.relative_alt(v.sysid) > 8.0, 30, "8 m", v.describe)
        assert upload_mission(client, v, square_mission(mav)) == mav.MAV_MISSION_ACCEPTED
        t_auto = time.monotonic()
        set_mode(client, v, "AUTO")
        auto_at = _boot_s(client, v.sysid)
        wait_until(lambda: _reached(client, v.sysid, 2, t_auto), 30, "waypoint 2 reached", v.describe)
        set_mode(client, v, "LOITER")
        time.sleep(0.5)
        set_mode(client, v, "AUTO")
        wait_until(lambda: _reached(client, v.sysid, 3, t_auto), 30, "waypoint 3 reached", v.describe)
        gcs.paused = True
        wait_until(lambda: mode_of(client, v.sysid) == "RTL", FS_GCS_TIMEOUT + 5, "RTL by the GCS failsafe",
                   v.describe)
        gcs.paused = False

        def cleared() -> bool:
            return any("GCS Failsafe Cleared" in m.text for m in client.messages("STATUSTEXT", v.sysid))
        wait_until(cleared, 10, "the GCS failsafe cleared", v.describe)
        gcs.close()
        client.close()           # nothing more goes to the vehicle: everything it was sent, it has read
        time.sleep(0.5)
        v.stop()                 # SIGTERM
        time.sleep(0.2)
        tap.close()
        yield ScriptedFlight(log_path(v), tap, v, auto_at)
    finally:
        gcs.close()
        client.close()
        tap.close()
        launcher.stop_all()
