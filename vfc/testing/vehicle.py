"""An in-process test vehicle: the simulation and its MAVLink bridge stepped by one thread, paced to wall
time, behind a seeded impairment proxy.

Why in-process and not a ``vfc run`` subprocess: a child process spends about a second importing numpy,
scipy and pymavlink before it binds a socket (benchmarks/bench_testing.py measures both); a thread only
builds the vehicle. Everything the test does to the vehicle (``truth``, ``set_param``, ``inject``) runs in
the vehicle's thread between two controller ticks, so it never sees half a step.

The warm-up: the estimator aligns at rest for its first seconds of simulated time before the vehicle is
armable. With ``warmup`` (the default) ``start`` runs that part unpaced (as fast as the machine goes, the
bridge already sending), then paces at ``speedup``; the simulated clock does not jump, it only runs faster
while nothing but the vehicle is on the field. Clients that must watch the boot itself turn it off.

Links: the vehicle has a ``udpout`` link to the proxy (bound to port 0 and kept), which forwards to
``gcs_port``, where a ground station listens (``pymavlink``, ``mavsdk``, ``mavproxy_master``); link faults
apply there. A second ``udpin`` link listens on a port the kernel chose (``pymavlink_udpout``,
``mavsdk_udpout``), unimpaired, for clients that send first.
"""

from __future__ import annotations

import contextlib
import queue
import select
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, TypeVar

from mavlink_bridge.bridge import MavlinkBridge
from mavlink_bridge.dialect import dialect_named
from mavlink_bridge.links import LinkSpec
from vfc.app.options import RunOptions, build_simulation
from vfc.app.pacing import Pacer
from vfc.app.recording import start_log
from vfc.app.run import reboot_vehicle
from vfc.testing.faults import LINK_FAULTS, cleared_params, fault_params
from vfc.testing.ports import free_udp_port
from vfc.testing.proxy import CLEAN, CUT, ImpairmentProxy

T = TypeVar("T")

WARMUP_LIMIT = 60.0      # simulated s the warm-up may take before the vehicle is declared not armable
CALL_TIMEOUT = 30.0      # wall s a call into the vehicle thread may wait (a stopped thread fails sooner)
STALL_TIMEOUT = 60.0     # wall s without a tick after which a wait gives up (a hung vehicle, not a slow one)
NOTIFY_TICKS = 12        # base ticks (10 ms simulated) between wake-ups of ``wait_until`` waiters


class VehicleError(RuntimeError):
    """The vehicle thread stopped, or did not do what it was asked within its time."""


@dataclass(frozen=True)
class VehicleConfig:
    """How the plugin builds a test vehicle (the ``vfc`` marker and ``--vfc-*`` options fill it).

    Attributes:
        speedup: simulated seconds per wall second once started (``math.inf``: unpaced).
        airframe, flavour: as ``vfc run --airframe / --flavour``.
        home: lat, lon, alt[, heading deg]; None = ArduPilot SITL's CMAC field.
        params: parameter values set before start.
        seed: seed of the vehicle's random streams; ``link_seed`` seeds the proxy's.
        sysid: its MAVLink system id.
        warmup: run the at-rest alignment unpaced (module docstring).
        log: write an MCAP log.
        signing_key: a MAVLink 2 signing key (32 bytes) the vehicle starts with, as ``vfc run --signing-key``.
    """

    speedup: float = 10.0
    airframe: str = "luukkonen2011"
    flavour: str = "ardupilot"
    home: tuple[float, ...] | None = None
    params: dict[str, float] = field(default_factory=dict)
    seed: int = 0
    link_seed: int = 0
    sysid: int = 1
    warmup: bool = True
    log: bool = True
    signing_key: bytes | None = None


@dataclass(frozen=True)
class Truth:
    """The vehicle's true state (the simulation's, not its estimate) at simulated time ``time``.

    Positions ENU [m] from the boot home, velocity ENU [m/s], attitude roll/pitch/yaw [rad] of FLU in ENU
    (yaw 0 = east); ``lat``, ``lon`` [deg] and ``alt`` [m above mean sea level, as GLOBAL_POSITION_INT.alt]
    from the same position; ``relative_alt`` [m] above the current home.
    """

    time: float
    position: tuple[float, float, float]
    velocity: tuple[float, float, float]
    attitude: tuple[float, float, float]
    lat: float
    lon: float
    alt: float
    relative_alt: float
    armed: bool
    mode: str
    on_ground: bool
    crashed: bool


class LinkFaults:
    """The ground-station link's impairments (through the proxy), each direction on its own.

    ``direction``: "both" (default), "up" (client to vehicle) or "down" (vehicle to client). Each call
    changes one property and keeps the others; ``restore()`` clears everything.
    """

    def __init__(self, proxy: ImpairmentProxy) -> None:
        self.proxy = proxy
        self.current = {"up": CLEAN, "down": CLEAN}

    def _change(self, direction: str, **changes: float) -> None:
        if direction not in ("both", "up", "down"):
            raise ValueError(f"direction {direction!r}: need 'both', 'up' or 'down'")
        for d in ("up", "down") if direction == "both" else (direction,):
            self.current[d] = replace(self.current[d], **changes)
        self.proxy.set(uplink=self.current["up"], downlink=self.current["down"])

    def drop(self, probability: float, direction: str = "both") -> None:
        """Drop each datagram with ``probability``."""
        self._change(direction, loss=probability)

    def delay(self, seconds: float, jitter: float = 0.0, direction: str = "both") -> None:
        """Hold each datagram ``seconds`` (plus up to ``jitter``) of wall time."""
        self._change(direction, delay=seconds, jitter=jitter)

    def duplicate(self, probability: float, direction: str = "both") -> None:
        """Send each datagram twice with ``probability``."""
        self._change(direction, duplicate=probability)

    def reorder(self, probability: float, hold: float = 0.03, direction: str = "both") -> None:
        """Hold a datagram back ``hold`` s with ``probability``, so later ones overtake it."""
        self._change(direction, reorder=probability, reorder_delay=hold)

    def cut(self, direction: str = "both") -> None:
        """Drop everything."""
        self._change(direction, loss=CUT.loss)

    def restore(self) -> None:
        """A clean link both ways."""
        self.current = {"up": CLEAN, "down": CLEAN}
        self.proxy.set(uplink=CLEAN, downlink=CLEAN)

    @property
    def stats(self) -> dict[str, dict[str, int]]:
        """The proxy's counters per direction (received, dropped, duplicated, reordered, sent, overflow)."""
        return {d: dict(c) for d, c in self.proxy.stats.items()}


class TestVehicle:
    """One vehicle for a test (see the module docstring); ``start()``, then talk to it, then ``stop()``.

    Args:
        config: how to build it.
        directory: where its log goes (a test's tmp_path).
    """

    __test__ = False   # not a test class, whatever pytest's naming rules say

    def __init__(self, config: VehicleConfig, directory: Path) -> None:
        self.config = config
        self.directory = Path(directory)
        self.sysid = config.sysid
        self.gcs_port = free_udp_port()
        self.proxy = ImpairmentProxy(self.gcs_port, seed=config.link_seed, lifetime=24 * 3600.0)
        self.link = LinkFaults(self.proxy)
        self.log_paths: list[Path] = []
        self._calls: queue.SimpleQueue = queue.SimpleQueue()
        self._schedule: list[tuple[float, int, Callable[[], None]]] = []
        self._scheduled = 0
        self._stop = threading.Event()
        self._stopped = False
        self._ticked = threading.Condition()
        self._error: BaseException | None = None
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._thread: threading.Thread | None = None
        self._sim_time = 0.0
        opts = RunOptions(airframe=config.airframe, speedup=config.speedup, home=config.home, seed=config.seed,
                          sysid=config.sysid, flavour=config.flavour, log_dir=str(self.directory),
                          no_log=not config.log, signing_key=config.signing_key,
                          extra_params={"SYSID_THISMAV": config.sysid, **config.params})
        self.options = opts
        self.sim = build_simulation(opts)
        specs = [LinkSpec("udpout", "127.0.0.1", self.proxy.port), LinkSpec("udpin", "127.0.0.1", 0)]
        self.bridge = MavlinkBridge(self.sim.vehicle, specs, dialect=dialect_named(config.flavour), sysid=config.sysid,
                                    signing_key=config.signing_key)
        self.port = self.bridge.links[1].local_address[1]
        self.sim.observers.append(lambda _s: self.bridge.pump())
        self.logger = start_log(self.sim, opts, config.sysid, self.bridge)
        if self.logger is not None:
            self.log_paths.append(Path(self.logger.path))

    # --- connection strings ---------------------------------------------------------------------------
    @property
    def pymavlink(self) -> str:
        """``mavutil.mavlink_connection(...)`` for a ground station listening where the vehicle sends."""
        return f"udpin:127.0.0.1:{self.gcs_port}"

    @property
    def pymavlink_udpout(self) -> str:
        """``mavutil.mavlink_connection(...)`` for a client that sends first (to the vehicle's udpin link)."""
        return f"udpout:127.0.0.1:{self.port}"

    @property
    def mavsdk(self) -> str:
        """``System().connect(system_address=...)`` / ``mavsdk_server -p ... <this>`` (MAVSDK 2+)."""
        return f"udpin://127.0.0.1:{self.gcs_port}"

    @property
    def mavsdk_udpout(self) -> str:
        """MAVSDK's address of the vehicle's udpin link (MAVSDK sends first)."""
        return f"udpout://127.0.0.1:{self.port}"

    @property
    def mavproxy_master(self) -> str:
        """``mavproxy.py --master=<this>``."""
        return f"udpin:127.0.0.1:{self.gcs_port}"

    # --- life ------------------------------------------------------------------------------------------
    def start(self, timeout: float = 60.0) -> TestVehicle:
        """Start the vehicle thread; with ``warmup``, return once the vehicle is armable."""
        armable = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(armable,), name=f"vfc-vehicle-{self.sysid}",
                                        daemon=True)
        self._thread.start()
        if not armable.wait(timeout):
            self.stop()
            raise VehicleError(f"the vehicle was not armable within {timeout:g} s of wall time")
        self._raise_if_dead()
        return self

    def stop(self) -> None:
        """Stop the thread, close the links, the proxy and the log (a second call does nothing)."""
        if self._stopped:
            return
        self._stopped = True
        self._stop.set()
        self._wake()
        if self._thread is not None:
            self._thread.join(10.0)
        self.bridge.close()
        self.proxy.close()
        if self.logger is not None:
            self.logger.close()
            self.logger = None
        self._wake_r.close()
        self._wake_w.close()

    @property
    def alive(self) -> bool:
        """True while the vehicle thread runs."""
        return self._thread is not None and self._thread.is_alive()

    @property
    def time(self) -> float:
        """Simulated time [s] (as of the last tick)."""
        return self._sim_time

    def _run(self, armable: threading.Event) -> None:
        sim = self.sim
        try:
            if self.config.warmup:
                sim.run(WARMUP_LIMIT, until=lambda s: not s.fc.prearm_failures())
                if sim.fc.prearm_failures():
                    raise VehicleError(f"not armable after {WARMUP_LIMIT:g} simulated s: "
                                       f"{'; '.join(sim.fc.prearm_failures())}")
            armable.set()
            self._loop()
        except BaseException as err:   # reported to the test thread by the next call
            self._error = err
            armable.set()
        finally:
            with self._ticked:
                self._ticked.notify_all()

    def _loop(self) -> None:
        sim, bridge = self.sim, self.bridge
        pacer = Pacer(self.config.speedup)
        pacer.restart(sim.time)
        socks = [link.sock for link in bridge.links] + [self._wake_r]
        while not self._stop.is_set():
            self._serve_calls()
            delay = pacer.wait(sim.time)
            if delay > 0.0005:
                ready, _, _ = select.select(socks, [], [], min(delay, 0.05))
                if self._wake_r in ready:
                    self._drain_wake()
                bridge.pump()
                continue
            sim.step()
            if bridge.reboot_requested:   # PREFLIGHT_REBOOT_SHUTDOWN: a fresh vehicle, as ``vfc run`` does
                sim = self._reboot()
                pacer.restart(sim.time)
            self._sim_time = sim.time
            while self._schedule and self._schedule[0][0] <= sim.time:
                self._schedule.pop(0)[2]()
            if sim.tick % NOTIFY_TICKS == 0:
                with self._ticked:
                    self._ticked.notify_all()

    def _reboot(self):
        """A fresh simulation with the current parameter values on the same links; a new log."""
        if self.logger is not None:
            self.logger.close()
        self.bridge.taps.clear()
        self.bridge.link_listeners.clear()
        self.sim = reboot_vehicle(self.bridge, self.options)
        self.logger = start_log(self.sim, self.options, self.sysid, self.bridge)
        if self.logger is not None:
            self.log_paths.append(Path(self.logger.path))
        return self.sim

    @property
    def log_path(self) -> Path | None:
        """The MCAP log of the current run (after a reboot, the new one; ``log_paths`` has them all)."""
        return self.log_paths[-1] if self.log_paths else None

    def _serve_calls(self) -> None:
        while True:
            try:
                fn, box, done = self._calls.get_nowait()
            except queue.Empty:
                return
            try:
                box.append((True, fn(self.sim)))
            except Exception as err:   # handed back to the caller
                box.append((False, err))
            done.set()

    def _wake(self) -> None:
        with contextlib.suppress(OSError):
            self._wake_w.send(b"x")

    def _drain_wake(self) -> None:
        try:
            while self._wake_r.recv(4096):
                pass
        except (BlockingIOError, OSError):
            pass

    def _raise_if_dead(self) -> None:
        if self._error is not None:
            raise VehicleError(f"the vehicle thread stopped: {self._error!r}") from self._error

    # --- talking to it ---------------------------------------------------------------------------------
    def call(self, fn: Callable[[Any], T], timeout: float = CALL_TIMEOUT) -> T:
        """Run ``fn(simulation)`` in the vehicle thread between two ticks and return its result."""
        self._raise_if_dead()
        if not self.alive:
            raise VehicleError("the vehicle is not running")
        box: list[tuple[bool, Any]] = []
        done = threading.Event()
        self._calls.put((fn, box, done))
        self._wake()
        while not done.wait(0.1):
            self._raise_if_dead()
            timeout -= 0.1
            if timeout <= 0 or not self.alive:
                raise VehicleError("the vehicle thread did not answer a call")
        ok, value = box[0]
        if not ok:
            raise value
        return value

    def truth(self) -> Truth:
        """The true state now (see ``Truth``)."""
        def read(sim) -> Truth:
            q = sim.quad
            x, y, z = (float(v) for v in q.position)
            ve, vn, vu = (float(v) for v in q.velocity)
            roll, pitch, yaw = (float(v) for v in q.euler)
            pos = (x, y, z)
            lat, lon, alt = sim.fc.global_from_local(pos)
            return Truth(time=sim.time, position=pos, velocity=(ve, vn, vu),
                         attitude=(roll, pitch, yaw), lat=lat, lon=lon, alt=alt,
                         relative_alt=pos[2] - sim.fc.home_local[2], armed=sim.fc.armed,
                         mode=sim.fc.mode.value, on_ground=q.on_ground, crashed=q.crashed)
        return self.call(read)

    def set_param(self, name: str, value: float) -> float:
        """Set a parameter directly (as a parameter file would; no MAVLink); return the value it took."""
        def set_(sim) -> float:
            sim.params.set(name, value)
            return sim.params[name]
        return self.call(set_)

    def param(self, name: str) -> float:
        """A parameter's current value."""
        return self.call(lambda sim: sim.params[name])

    def at(self, sim_time: float | None, action: Callable[[], None]) -> None:
        """Run ``action()`` in the vehicle thread at simulated time ``sim_time`` (None or past: now)."""
        def schedule(sim) -> None:
            if sim_time is None or sim_time <= sim.time:
                action()
                return
            self._scheduled += 1
            self._schedule.append((sim_time, self._scheduled, action))
            self._schedule.sort()
        self.call(schedule)

    def inject(self, fault: str, at: float | None = None, **settings: float) -> None:
        """Inject ``fault`` at simulated time ``at`` (None: now).

        Vehicle faults (SIM_* parameters): ``"gps"`` (no more fixes), ``"baro"``, ``"motor"`` (``motor=0..3``,
        ``thrust=`` its remaining fraction), ``"wind"`` (``speed=`` m/s, ``direction=`` deg it blows from,
        ``gust=`` m/s), ``"battery"`` (``resistance=`` extra ohms: voltage sag). Link faults (the proxy):
        ``"drop"`` (``probability=``), ``"delay"`` (``seconds=``, ``jitter=``), ``"duplicate"``,
        ``"reorder"`` (``probability=``), ``"cut"``; each takes ``direction=`` too.
        """
        if fault in LINK_FAULTS:
            method = getattr(self.link, fault)
            self.at(at, lambda: method(**settings))
            return
        values = fault_params(fault, settings)
        self.at(at, lambda: self._set_all(values))

    def clear(self, fault: str, at: float | None = None) -> None:
        """End ``fault`` at simulated time ``at`` (a link fault: the link is restored)."""
        if fault in LINK_FAULTS:
            self.at(at, self.link.restore)
            return
        values = cleared_params(fault)
        self.at(at, lambda: self._set_all(values))

    def _set_all(self, values: dict[str, float]) -> None:
        for name, value in values.items():
            self.sim.params.set(name, value)

    def wait_until(self, predicate: Callable[[], T], sim_seconds: float, what: str | None = None) -> T:
        """Wait until ``predicate()`` returns something true and return it; raise ``AssertionError`` once
        ``sim_seconds`` of *simulated* time have passed (however slow the machine) or the vehicle stopped.
        ``predicate`` runs in the test's thread (it may read a client's state or call ``truth()``). A vehicle
        whose clock does not move for STALL_TIMEOUT s of wall time is an error (hung, not slow)."""
        deadline = self.time + sim_seconds
        last_time, last_move = self.time, time.monotonic()
        while True:
            value = predicate()
            if value:
                return value
            self._raise_if_dead()
            if self.time >= deadline:
                name = what or getattr(predicate, "__name__", "the condition")
                raise AssertionError(f"{name} not true after {sim_seconds:g} simulated s "
                                     f"(vehicle time {self.time:.1f} s)")
            if not self.alive:
                raise VehicleError("the vehicle stopped")
            if self.time != last_time:
                last_time, last_move = self.time, time.monotonic()
            elif time.monotonic() - last_move > STALL_TIMEOUT:
                raise VehicleError(f"the vehicle's clock stood still at {self.time:.2f} s for "
                                   f"{STALL_TIMEOUT:g} s of wall time")
            with self._ticked:
                self._ticked.wait(0.05)

    def describe(self) -> str:
        """One line: sysid, ports, time, log (for failure messages)."""
        return (f"vfc vehicle sysid {self.sysid}: GCS {self.pymavlink}, udpin {self.pymavlink_udpout}, "
                f"t {self.time:.1f} s, log {self.log_path}")

