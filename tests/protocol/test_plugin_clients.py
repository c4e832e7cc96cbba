"""The plugin's connection strings work with the real clients they name: MAVSDK connects on
``vfc_vehicle.mavsdk`` and reports the vehicle armable; MAVProxy on ``--master=vfc_vehicle.mavproxy_master``
detects it and switches its mode (ArduCopter's mode names, as MAVProxy knows them from the HEARTBEAT)."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

pytestmark = [pytest.mark.protocol, pytest.mark.timeout(180)]

MAVPROXY = Path(sys.executable).with_name("mavproxy.py")


def test_mavsdk_connects_on_the_mavsdk_string_and_sees_it_armable(vfc_vehicle):
    mavsdk = pytest.importorskip("mavsdk")
    from mavsdk.plugins.telemetry.telemetry import Telemetry

    sdk = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION))
    try:
        assert sdk.add_any_connection(vfc_vehicle.mavsdk) == mavsdk.ConnectionResult.SUCCESS
        system = sdk.first_autopilot(20.0)
        assert system is not None, f"MAVSDK heard no autopilot on {vfc_vehicle.mavsdk}"
        telemetry = Telemetry(system)
        vfc_vehicle.wait_until(lambda: telemetry.health().is_armable, sim_seconds=20, what="MAVSDK: armable")
    finally:
        sdk.destroy()


@pytest.mark.skipif(not MAVPROXY.exists(), reason=f"MAVProxy is not installed ({MAVPROXY} missing)")
def test_mavproxy_on_the_master_string_detects_the_vehicle_and_sets_a_mode(vfc_vehicle, tmp_path: Path):
    lines: list[str] = []
    env = dict(os.environ, PYTHONUNBUFFERED="1", HOME=str(tmp_path))
    process = subprocess.Popen([str(MAVPROXY), f"--master={vfc_vehicle.mavproxy_master}", "--no-state"],
                               stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                               bufsize=1, env=env, cwd=tmp_path, start_new_session=True)
    reader = threading.Thread(target=lambda: lines.extend(line.rstrip("\n") for line in process.stdout),
                              daemon=True)
    reader.start()

    def printed(text: str) -> bool:
        return any(text in line for line in list(lines))
    try:
        # MAVProxy takes seconds of wall time to start (imports, modules): 600 simulated s are 60 s of wall
        # time at the default speedup 10, ample on a busy machine.
        vfc_vehicle.wait_until(lambda: printed(f"Detected vehicle {vfc_vehicle.sysid}:1"), sim_seconds=600,
                               what="MAVProxy: Detected vehicle")
        process.stdin.write("mode GUIDED\n")   # typed after the first heartbeat (--cmd would run before it)
        process.stdin.flush()
        vfc_vehicle.wait_until(lambda: vfc_vehicle.truth().mode == "GUIDED", sim_seconds=100,
                               what="the vehicle in GUIDED")
        vfc_vehicle.wait_until(lambda: printed("Mode GUIDED"), sim_seconds=100, what="MAVProxy: Mode GUIDED")
    finally:
        with contextlib.suppress(OSError):
            process.stdin.close()
        for sig in (signal.SIGTERM, signal.SIGKILL):   # its module children outlive it: end the group
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, sig)
            with contextlib.suppress(subprocess.TimeoutExpired):
                process.wait(5)
                break
        reader.join(5)
