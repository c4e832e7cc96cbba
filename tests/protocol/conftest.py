"""Protocol tests: real MAVLink clients (pymavlink, MAVProxy, MAVSDK) against ``vfc run`` over UDP on 127.0.0.1.

Each vehicle is a real ``vfc run`` process (the installed console script), started in its own process
group with its stdout and stderr going to a file (a pipe nobody reads could fill and stall the vehicle).
``start`` returns once the vehicle has printed one ``vfc: MAVLink ...`` line per link, so its sockets
are bound; teardown ends the whole group (SIGTERM, then SIGKILL). The child also asks the kernel to send
it SIGTERM when the test process dies (``PR_SET_PDEATHSIG``), so a test run that is killed outright
(a ``pytest-timeout`` in thread mode, Ctrl-C twice) leaves no vehicle behind to talk into a later run.

Ports: ``free_udp_port`` hands out ports below the kernel's ephemeral range, so no socket bound to port 0
(the vehicle's own udpout sockets, a client's) can ever be given the same one, and never the same port
twice in one test session, so a vehicle or client that is slow to go away cannot be heard by the next
test. ``free_instance`` does the same for ``--instance N`` (both default ports, 14540 + 10 N and
14550 + 10 N, must be free).

Tests get the helpers through fixtures: ``launch_vehicle`` (function scope) and ``launch_vehicle_module``
(module scope, for one flight shared by several tests) are ``Launcher`` objects whose ``start(...)``
returns a ``VehicleProcess``; ``protocol_kit`` carries ``wait_until``, ``free_udp_port`` and
``free_instance``; ``mavlink_client(port)`` starts a ``MavlinkClient``, a pymavlink ground station (or,
with ``heartbeat=False``, a passive observer) listening where a vehicle sends.
"""

from __future__ import annotations

import contextlib
import math
import os
import random
import select
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

import pytest

T = TypeVar("T")

STARTUP_TIMEOUT = 30.0        # s of wall time for ``vfc run`` to import, build the vehicle and bind its links
STOP_TIMEOUT = 5.0            # s between SIGTERM and SIGKILL at teardown
LINK_LINE = "vfc: MAVLink "   # what ``vfc run`` prints once per bound link
PR_SET_PDEATHSIG = 1

_handed_out: set[int] = set()   # every port given out in this session (never given again)
_rng = random.Random(os.getpid())   # where each session starts looking (so parallel sessions rarely meet)


def _ephemeral_range() -> tuple[int, int]:
    try:
        lo, hi = Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()
        return int(lo), int(hi)
    except (OSError, ValueError):
        return 32768, 60999


def _bindable(port: int) -> bool:
    """True if UDP ``port`` can be bound on 127.0.0.1 now (nobody listens there)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _worker_slice(first: int, last: int) -> tuple[int, int]:
    """The part of [first, last) that this pytest-xdist worker uses (all of it without xdist), so two workers
    never hand out the same port or instance, whatever their timing."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    count = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1") or 1)
    if not worker.startswith("gw") or count <= 1:
        return first, last
    k = int(worker[2:]) % count
    size = (last - first) // count
    return first + k * size, first + (k + 1) * size


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that is free now, below the ephemeral range, new to this session and in this
    xdist worker's slice of the range."""
    lo, _ = _ephemeral_range()
    first, last = _worker_slice(20000, min(lo, 32768) - 1)
    start = _rng.randrange(first, last)
    for offset in range(last - first):
        port = first + (start - first + offset) % (last - first)
        if port not in _handed_out and _bindable(port):
            _handed_out.add(port)
            return port
    raise RuntimeError(f"no free UDP port in {first}..{last}")


def free_instance(count: int = 1) -> int:
    """An ``--instance N`` (100..200) whose default ports 14540 + 10 N and 14550 + 10 N are both free and new;
    with ``count``, the first of that many consecutive instances whose default ports all are."""
    lo, hi = _worker_slice(100, 202)
    candidates = range(lo, hi - count)
    for n in _rng.sample(candidates, len(candidates)):
        ports = {14540 + 10 * k for k in range(n, n + count)} | {14550 + 10 * k for k in range(n, n + count)}
        if not _handed_out.intersection(ports) and all(_bindable(p) for p in ports):
            _handed_out.update(ports)
            return n
    raise RuntimeError(f"no {count} consecutive --instance numbers with their default ports free")


def wait_until(predicate: Callable[[], T], timeout: float, what: str,
               detail: Callable[[], str] | None = None, poll: float = 0.05) -> T:
    """Poll ``predicate`` until it returns something true and return that; fail the test after ``timeout``
    seconds of wall time, saying ``what`` was awaited and ``detail()`` (the state at that moment)."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            more = f"\n{detail()}" if detail is not None else ""
            pytest.fail(f"timed out after {timeout:g} s waiting for {what}{more}")
        time.sleep(poll)


def _vfc_command() -> list[str]:
    """The installed ``vfc`` console script of this interpreter's environment (else ``python -m vfc.cli``)."""
    script = Path(sys.executable).with_name("vfc")
    if script.exists():
        return [str(script)]
    found = shutil.which("vfc")
    return [found] if found else [sys.executable, "-m", "vfc.cli"]


# Runs in the child before it becomes ``vfc``: die with the parent, then exec the real command.
# (Linux only: elsewhere the teardown alone ends the vehicle.)
_BOOT = ("import ctypes, os, sys\n"
         "if sys.platform.startswith('linux'): ctypes.CDLL(None, use_errno=True).prctl({sig_opt}, {sig})\n"
         "os.execv(sys.argv[1], sys.argv[1:])")


@dataclass
class VehicleProcess:
    """One running ``vfc run``.

    Attributes:
        process: the child (its pid is its process group id).
        argv: the ``vfc`` arguments it was started with.
        ports: the UDP ports it sends to (where clients listen), in link order.
        instance: its ``--instance`` (0 unless given).
        log: the file holding its stdout and stderr.
    """

    process: subprocess.Popen
    argv: list[str]
    ports: tuple[int, ...]
    instance: int
    log: Path
    returncode: int | None = field(default=None, init=False)

    @property
    def port(self) -> int:
        """The first port it sends to."""
        return self.ports[0]

    @property
    def sysid(self) -> int:
        """Its MAVLink system id (``--instance N`` gives N + 1 unless ``--sysid`` is given)."""
        if "--sysid" in self.argv:
            return int(self.argv[self.argv.index("--sysid") + 1])
        return self.instance + 1

    def output(self) -> str:
        """Everything it printed so far."""
        try:
            return self.log.read_text(errors="replace")
        except OSError:
            return ""

    def running(self) -> bool:
        """True while the process is alive."""
        return self.process.poll() is None

    def describe(self) -> str:
        """Its command, state and output, for failure messages."""
        state = "running" if self.running() else f"exited with {self.process.returncode}"
        return f"vfc {' '.join(self.argv)} ({state}); its output:\n{self.output()}"

    def stop(self, timeout: float = STOP_TIMEOUT) -> int:
        """End its process group (SIGTERM, SIGKILL after ``timeout`` s); return its exit status."""
        if self.returncode is not None:
            return self.returncode
        pgid = self.process.pid
        for sig, wait in ((signal.SIGTERM, timeout), (signal.SIGKILL, timeout)):
            try:
                os.killpg(pgid, sig)
            except ProcessLookupError:
                break
            try:
                self.process.wait(wait)
                break
            except subprocess.TimeoutExpired:
                continue
        self.returncode = self.process.wait(timeout)
        with contextlib.suppress(ProcessLookupError):   # anything else left in the group (nothing, normally)
            os.killpg(pgid, signal.SIGKILL)
        return self.returncode


def _write_params(path: Path, params: dict[str, float]) -> Path:
    path.write_text("".join(f"{name} {value:g}\n" for name, value in params.items()))
    return path


class Launcher:
    """Starts vehicles for a test (or a module) and stops them all at teardown."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        self.vehicles: list[VehicleProcess] = []

    def start(self, *, links: int = 1, mavlink: Sequence[str] | None = None, instance: int | None = None,
              speedup: float | str = 1, params: dict[str, float] | None = None, args: Sequence[str] = (),
              startup_timeout: float = STARTUP_TIMEOUT) -> VehicleProcess:
        """Start ``vfc run`` and wait until every link is bound.

        Args:
            links: how many ``udpout:127.0.0.1:<free port>`` links to give it (ignored with ``mavlink`` or
                ``instance``).
            mavlink: explicit ``--mavlink`` URLs instead (the ports of udpout ones are reported).
            instance: ``--instance N``: alone, the default links shifted by 10 N (``free_instance()`` finds
                one); with ``mavlink``, only its sysid N + 1 (the explicit links replace the defaults).
            speedup: ``--speedup`` (a number or ``"max"``).
            params: written to a parameter file and passed as ``--params``.
            args: further ``vfc run`` arguments (``--home``, ``--seed``, ...).
        """
        n = len(self.vehicles)
        argv = ["run", "--speedup", str(speedup)]
        if instance is not None:
            argv += ["--instance", str(instance)]
        if instance is not None and mavlink is None:
            urls: list[str] = []
            ports: tuple[int, ...] = (14550 + 10 * instance, 14540 + 10 * instance)
        else:
            urls = list(mavlink) if mavlink is not None else [f"udpout:127.0.0.1:{free_udp_port()}"
                                                               for _ in range(links)]
            ports = tuple(int(u.rsplit(":", 1)[1]) for u in urls if u.startswith("udpout:"))
            for url in urls:
                argv += ["--mavlink", url]
        if params:
            argv += ["--params", str(_write_params(self.directory / f"vehicle{n}.parm", params))]
        argv += list(args)
        log = self.directory / f"vehicle{n}.log"
        boot = _BOOT.format(sig_opt=PR_SET_PDEATHSIG, sig=int(signal.SIGTERM))
        cmd = [sys.executable, "-c", boot, *_vfc_command(), *argv]
        with open(log, "wb") as out:
            proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                                    start_new_session=True, cwd=self.directory)
        vehicle = VehicleProcess(proc, argv, ports, instance or 0, log)
        self.vehicles.append(vehicle)
        expected = len(urls) if urls else 2
        deadline = time.monotonic() + startup_timeout
        while vehicle.output().count(LINK_LINE) < expected:
            if not vehicle.running():
                pytest.fail(f"the vehicle stopped before binding its links: {vehicle.describe()}")
            if time.monotonic() > deadline:
                vehicle.stop()
                pytest.fail(f"the vehicle did not bind its links within {startup_timeout:g} s: "
                            f"{vehicle.describe()}")
            time.sleep(0.05)
        return vehicle

    def stop_all(self) -> None:
        """Stop every vehicle started here."""
        for vehicle in self.vehicles:
            vehicle.stop()


@pytest.fixture
def launch_vehicle(tmp_path: Path) -> Iterator[Launcher]:
    """Start ``vfc run`` processes for one test (``launch_vehicle.start(...)``); all are stopped after it."""
    launcher = Launcher(tmp_path)
    yield launcher
    launcher.stop_all()


@pytest.fixture(scope="module")
def launch_vehicle_module(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Launcher]:
    """As ``launch_vehicle``, for a vehicle shared by the tests of one module."""
    launcher = Launcher(tmp_path_factory.mktemp("vehicles"))
    yield launcher
    launcher.stop_all()


@dataclass(frozen=True)
class ProtocolKit:
    """The helpers the ``protocol_kit`` fixture hands a test."""

    wait_until: Callable[..., object]
    free_udp_port: Callable[[], int]
    free_instance: Callable[..., int]


@pytest.fixture(scope="session")
def protocol_kit() -> ProtocolKit:
    """``wait_until``, ``free_udp_port`` and ``free_instance`` (see the module docstring)."""
    return ProtocolKit(wait_until, free_udp_port, free_instance)


class MavlinkClient:
    """A pymavlink ground station on ``udpin:127.0.0.1:PORT``, the port a vehicle's udpout link sends to.

    A background thread receives every message (kept with its wall time of arrival, so a test asks what
    came after a moment) and, with ``heartbeat``, sends a GCS HEARTBEAT once a second as ground stations
    do (a passive observer sends nothing, so the vehicle never takes it for a GCS). MAVLink 2 framing:
    ``MAVLINK20`` is set before pymavlink's ``mavutil`` is imported.

    Args:
        port: the UDP port to listen on.
        source_system, source_component: this client's ids (255/190: a ground station's usual ones).
        heartbeat: send GCS heartbeats.
    """

    def __init__(self, port: int, *, source_system: int = 255, source_component: int = 190,
                 heartbeat: bool = True) -> None:
        os.environ["MAVLINK20"] = "1"
        from pymavlink import mavutil

        self.port = port
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=source_system,
                                               source_component=source_component, dialect="ardupilotmega")
        self.mavlink = mavutil.mavlink
        self.received: list[tuple[float, object]] = []
        self._heartbeat = heartbeat
        self._lock = threading.Lock()
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"mavlink-client-{port}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        next_heartbeat = time.monotonic()
        while not self._stop.is_set():
            if self._heartbeat and time.monotonic() >= next_heartbeat:
                next_heartbeat += 1.0
                self.send(lambda mav: mav.heartbeat_send(self.mavlink.MAV_TYPE_GCS,
                                                         self.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0))
            ready, _, _ = select.select([self.conn.port], [], [], 0.05)
            while ready:
                try:
                    msg = self.conn.recv_msg()
                except OSError:   # ICMP "port unreachable" from a vehicle that went away
                    msg = None
                if msg is None:
                    break
                if msg.get_type() != "BAD_DATA":
                    with self._lock:
                        self.received.append((time.monotonic(), msg))

    def send(self, build: Callable[[object], None]) -> None:
        """Send with ``build(mav)`` (e.g. ``lambda mav: mav.command_long_send(...)``), one sender at a time.
        Nothing goes out before the vehicle has been heard (a udpin socket knows no address until then)."""
        with self._send_lock:
            build(self.conn.mav)

    def messages(self, kind: str | None = None, sysid: int | None = None, since: float = 0.0) -> list:
        """Messages received at or after wall time ``since``, of type ``kind`` from system ``sysid``
        (``None``: any)."""
        with self._lock:
            return [m for t, m in self.received if t >= since and (kind is None or m.get_type() == kind)
                    and (sysid is None or m.get_srcSystem() == sysid)]

    def last(self, kind: str, sysid: int | None = None):
        """The latest message of type ``kind`` (from ``sysid``), or None."""
        with self._lock:
            for _, m in reversed(self.received):
                if m.get_type() == kind and (sysid is None or m.get_srcSystem() == sysid):
                    return m
        return None

    def sysids(self, since: float = 0.0) -> set[int]:
        """The system ids heard from since wall time ``since``."""
        return {m.get_srcSystem() for m in self.messages(since=since)}

    def relative_alt(self, sysid: int | None = None) -> float:
        """Altitude above home [m] from the latest GLOBAL_POSITION_INT (NaN before the first)."""
        m = self.last("GLOBAL_POSITION_INT", sysid)
        return m.relative_alt / 1000.0 if m is not None else math.nan

    def positions(self, sysid: int | None = None, since: float = 0.0) -> list[tuple[float, float, float]]:
        """(lat deg, lon deg, altitude above home m) of every GLOBAL_POSITION_INT since ``since``."""
        return [(m.lat * 1e-7, m.lon * 1e-7, m.relative_alt / 1000.0)
                for m in self.messages("GLOBAL_POSITION_INT", sysid, since)]

    def armed(self, sysid: int | None = None) -> bool | None:
        """Whether the latest HEARTBEAT (from ``sysid``) says armed (None before the first)."""
        m = self.last("HEARTBEAT", sysid)
        return None if m is None else bool(m.base_mode & self.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    def command_long(self, target_system: int, command: int, *params: float, timeout: float = 3.0,
                     target_component: int = 1):
        """Send COMMAND_LONG (params padded to seven with zeros) and return the COMMAND_ACK for it from
        ``target_system``, or None when none comes within ``timeout`` s of wall time."""
        p = (list(params) + [0.0] * 7)[:7]
        sent = time.monotonic()
        self.send(lambda mav: mav.command_long_send(target_system, target_component, command, 0, *p))
        deadline = sent + timeout
        while time.monotonic() < deadline:
            for ack in self.messages("COMMAND_ACK", target_system, sent):
                if ack.command == command:
                    return ack
            time.sleep(0.01)
        return None

    def close(self) -> None:
        """Stop the thread and close the socket."""
        self._stop.set()
        self._thread.join(2.0)
        self.conn.close()


@pytest.fixture
def mavlink_client() -> Iterator[Callable[..., MavlinkClient]]:
    """Start ``MavlinkClient``s (``mavlink_client(port, **options)``); all are closed after the test."""
    clients: list[MavlinkClient] = []

    def start(port: int, **options) -> MavlinkClient:
        client = MavlinkClient(port, **options)
        clients.append(client)
        return client

    yield start
    for client in clients:
        client.close()
