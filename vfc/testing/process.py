"""Vehicles as real ``vfc run`` processes (the installed console script), and a wall-clock ``wait_until``.

Each vehicle is started in its own process group with its stdout and stderr going to a file (a pipe nobody
reads could fill and stall the vehicle). ``Launcher.start`` returns once the vehicle has printed one
``vfc: MAVLink ...`` line per link, so its sockets are bound; teardown ends the whole group (SIGTERM, then
SIGKILL). The child also asks the kernel to send it SIGTERM when the test process dies
(``PR_SET_PDEATHSIG``), so a test run that is killed outright leaves no vehicle behind to talk into a later
run. This is the backend for tests of the command line itself (its output, signals, ``--instance``); the
plugin's fixtures run the vehicle in-process (``vfc.testing.vehicle``), which starts far faster.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

import pytest

from vfc.testing.ports import free_udp_port

T = TypeVar("T")

STARTUP_TIMEOUT = 30.0        # s of wall time for ``vfc run`` to import, build the vehicle and bind its links
STOP_TIMEOUT = 5.0            # s between SIGTERM and SIGKILL at teardown
LINK_LINE = "vfc: MAVLink "   # what ``vfc run`` prints once per bound link
PR_SET_PDEATHSIG = 1


def wait_for(predicate: Callable[[], T], timeout: float, what: str,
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
    """The installed ``vfc`` console script of this interpreter's environment (else ``python -m vfc``)."""
    script = Path(sys.executable).with_name("vfc")
    if script.exists():
        return [str(script)]
    found = shutil.which("vfc")
    return [found] if found else [sys.executable, "-m", "vfc"]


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
