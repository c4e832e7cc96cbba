"""MAVProxy 1.8.75 (the real ground station, from PyPI) flies the vehicle through its console.

MAVProxy runs as a subprocess with its console on pipes: the test types commands into its stdin and waits
for the lines it prints. Two things about driving it that were measured here: ``--cmd`` runs before the
first HEARTBEAT (so ``mode guided`` would use the Plane mode table), and ``--daemon`` / ``--non-interactive``
do not read stdin, so the plain interactive console is used; its module child processes outlive ``exit``,
so it runs in its own process group and the group is ended.

The vehicle runs at ``--speedup 10`` with two links: MAVProxy listens on the first
(``--master=udpin:127.0.0.1:PORT``, as it listens on 14550 by default); a pymavlink observer on the
second records where the vehicle really flew, so the test checks both what MAVProxy printed and what
the vehicle did.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from sim.geodesy import distance_m
from vfc.mission import load_mission
from vfc.mission.items import Cmd
from vfc.params import ParamRegistry
from vfc.sitl import parameter_specs

MISSION = Path(__file__).resolve().parents[1] / "data" / "missions" / "mavproxy_square.waypoints"
MAVPROXY = Path(sys.executable).with_name("mavproxy.py")
SPEEDUP = 10
TAKEOFF_ALT = 10.0        # m, the `takeoff` command and the mission's altitude
ALT_TOL = 1.0             # m, altitude reached after takeoff
WP_TOL = 3.0              # m, closest approach of the observed track to each mission waypoint
HOME_TOL = 2.0            # m, horizontal distance of the RTL touchdown from home

pytestmark = [
    pytest.mark.protocol,
    pytest.mark.skipif(not MAVPROXY.exists(), reason=f"MAVProxy is not installed ({MAVPROXY} missing)"),
]


class MavproxyConsole:
    """MAVProxy's interactive console on pipes, in its own process group.

    Every line it prints is kept (with the wall time it arrived); ``expect`` waits for a regular expression
    in the lines after a mark and fails with MAVProxy's recent output when it does not come.

    Args:
        master: MAVProxy's ``--master`` link.
        directory: its working directory and ``HOME`` (so no user start-up script is read).
    """

    def __init__(self, master: str, directory: Path) -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1", HOME=str(directory))
        self.process = subprocess.Popen(
            [str(MAVPROXY), f"--master={master}", "--no-state"], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1, env=env, cwd=directory,
            start_new_session=True)
        self.lines: list[str] = []
        self._lock = threading.Condition()
        self._reader = threading.Thread(target=self._read, name="mavproxy-stdout", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            with self._lock:
                self.lines.append(line.rstrip("\n"))
                self._lock.notify_all()

    def mark(self) -> int:
        """The number of lines printed so far (``expect`` looks only after a mark)."""
        with self._lock:
            return len(self.lines)

    def send(self, command: str) -> int:
        """Type one command; return the mark just before it."""
        mark = self.mark()
        assert self.process.stdin is not None
        self.process.stdin.write(command + "\n")
        self.process.stdin.flush()
        return mark

    def expect(self, pattern: str, timeout: float, since: int = 0) -> re.Match[str]:
        """The first match of ``pattern`` in a line printed after ``since``; fail after ``timeout`` s."""
        regex = re.compile(pattern)
        deadline = time.monotonic() + timeout
        with self._lock:
            while True:
                for line in self.lines[since:]:
                    found = regex.search(line)
                    if found:
                        return found
                left = deadline - time.monotonic()
                if left <= 0 or (self.process.poll() is not None and not self._reader.is_alive()):
                    tail = "\n".join(self.lines[-40:])
                    pytest.fail(f"MAVProxy did not print /{pattern}/ within {timeout:g} s; its last lines:\n{tail}")
                self._lock.wait(min(left, 0.1))

    def after(self, since: int) -> list[str]:
        """The lines printed after mark ``since``."""
        with self._lock:
            return self.lines[since:]

    def close(self) -> None:
        """End MAVProxy: end of input (its console then quits), then its whole process group (SIGTERM,
        SIGKILL), since its module child processes outlive it."""
        with contextlib.suppress(OSError):
            assert self.process.stdin is not None
            self.process.stdin.close()
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.process.wait(3)
        for sig in (signal.SIGTERM, signal.SIGKILL):
            try:
                os.killpg(self.process.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.process.wait(5)
                break
            except subprocess.TimeoutExpired:
                continue
        with contextlib.suppress(ProcessLookupError):   # module children that ignore SIGTERM
            os.killpg(self.process.pid, signal.SIGKILL)
        self._reader.join(5)


@pytest.fixture
def mavproxy(tmp_path: Path):
    """Start MAVProxy consoles (``mavproxy(master)``); every one is ended after the test."""
    consoles: list[MavproxyConsole] = []

    def start(master: str) -> MavproxyConsole:
        console = MavproxyConsole(master, tmp_path)
        consoles.append(console)
        return console

    yield start
    for console in consoles:
        console.close()


@pytest.mark.timeout(90)
def test_mavproxy_flies_guided_takeoff_mission_and_rtl(launch_vehicle, mavproxy, mavlink_client, protocol_kit):
    """MAVProxy: GUIDED, arm, takeoff 10 m, `wp load` of a QGC WPL 110 square, AUTO to "Mission complete",
    RTL to DISARMED.

    Tolerances: altitude after takeoff within 1 m of 10 m; the observed track passes within 3 m of every
    waypoint; RTL touches down within 2 m of home. MAVProxy must receive every parameter and never print
    "fence breach" (the vehicle has no fence) or a refused command.
    """
    wait_until = protocol_kit.wait_until
    vehicle = launch_vehicle.start(links=2, speedup=SPEEDUP)
    observer = mavlink_client(vehicle.ports[1], heartbeat=False)
    mp = mavproxy(f"udpin:127.0.0.1:{vehicle.ports[0]}")
    timeout = 20.0   # s of wall time for any one step (each takes well under 10 s here)

    mp.expect(r"Detected vehicle 1:1", timeout)
    start = mp.mark()

    # Each mode change: the COMMAND_ACK, the vehicle's STATUSTEXT, and MAVProxy's prompt, which it sets from
    # HEARTBEAT.custom_mode through its ArduCopter table (its "Mode X" line is held back 2 s, so not used).
    guided = mp.send("mode guided")
    mp.expect(r"Got COMMAND_ACK: DO_SET_MODE: ACCEPTED", timeout, guided)
    mp.expect(r"AP: Mode GUIDED$", timeout, guided)

    mark = mp.send("arm throttle")
    mp.expect(r"Got COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED", timeout, mark)
    mp.expect(r"^(\S+> )?ARMED$", timeout, mark)
    mp.expect(r"^(\S+> )*GUIDED> ", timeout, guided)   # the prompt, maybe after the previous one

    mark = mp.send(f"takeoff {TAKEOFF_ALT:g}")   # at once: a vehicle armed on the ground disarms itself later
    mp.expect(r"Got COMMAND_ACK: NAV_TAKEOFF: ACCEPTED", timeout, mark)
    alt = wait_until(lambda: observer.relative_alt(1) if abs(observer.relative_alt(1) - TAKEOFF_ALT) < ALT_TOL
                     else None, timeout, f"the vehicle at {TAKEOFF_ALT:g} +- {ALT_TOL:g} m",
                     lambda: f"relative altitude {observer.relative_alt(1):.2f} m")
    assert abs(alt - TAKEOFF_ALT) < ALT_TOL

    mark = mp.send(f"wp load {MISSION}")
    mp.expect(r"Sent all 5 waypoints", timeout, mark)
    mp.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED", timeout, mark)

    track_from = time.monotonic()
    mark = mp.send("mode auto")
    mp.expect(r"Got COMMAND_ACK: DO_SET_MODE: ACCEPTED", timeout, mark)
    mp.expect(r"AP: Mode AUTO$", timeout, mark)
    for seq in (2, 3, 4):   # MISSION_CURRENT as MAVProxy announces it, then the vehicle's STATUSTEXT
        mp.expect(rf"waypoint {seq}$", timeout, mark)
        mp.expect(rf"AP: Reached command #{seq}$", timeout, mark)
    mp.expect(r"AP: Mission complete$", timeout, mark)
    mp.expect(r"^(\S+> )*AUTO> ", timeout, mark)
    reached = [int(m) for m in re.findall(r"AP: Reached command #(\d+)$", "\n".join(mp.after(mark)), re.M)]
    assert reached == sorted(reached) and reached[-3:] == [2, 3, 4], f"reached in this order: {reached}"

    mark = mp.send("rtl")
    mp.expect(r"Got COMMAND_ACK: DO_SET_MODE: ACCEPTED", timeout, mark)
    mp.expect(r"AP: Mode RTL$", timeout, mark)
    mp.expect(r"^(\S+> )?DISARMED$", timeout, mark)
    mp.expect(r"^(\S+> )*RTL> ", timeout, mark)

    mission = load_mission(str(MISSION))
    track = observer.positions(1, since=track_from)
    for item in mission.items:
        if item.command == Cmd.NAV_WAYPOINT:
            closest = min(distance_m(item.x, item.y, p[0], p[1]) for p in track)
            assert closest < WP_TOL, f"waypoint {item.x:.7f},{item.y:.7f}: closest approach {closest:.2f} m"
    home = mission.home
    touchdown = track[-1]
    assert distance_m(home[0], home[1], touchdown[0], touchdown[1]) < HOME_TOL, f"landed at {touchdown}"
    assert touchdown[2] < 0.5, f"relative altitude after landing {touchdown[2]:.2f} m"

    # MAVProxy asks for the parameters by MAVFTP first, which the vehicle does not serve (nor advertise);
    # after its FTP retries (about 12 s) it falls back to PARAM_REQUEST_LIST.
    params = int(mp.expect(r"Received (\d+) parameters", 30.0).group(1))
    output = mp.after(0)
    assert params == len(ParamRegistry(parameter_specs())), "MAVProxy did not receive every parameter"
    assert not [line for line in output if "fence breach" in line], "MAVProxy reported a fence breach"
    refused = [line for line in mp.after(start) if re.search(r"COMMAND_ACK: \w+: (?!ACCEPTED)", line)
               or "Unknown command" in line]
    assert not refused, f"refused or unknown commands: {refused}"
    assert vehicle.running(), vehicle.describe()

