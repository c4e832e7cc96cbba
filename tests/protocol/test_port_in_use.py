"""A udpin port another vehicle already listens on is an error (issue 11): one line on stderr naming the
port, exit status 2, and the first vehicle keeps the port. With SO_REUSEADDR on the listening socket,
Linux let both bind and split the ground station's datagrams between them."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def _vfc() -> list[str]:
    script = Path(sys.executable).with_name("vfc")
    return [str(script)] if script.exists() else [sys.executable, "-m", "vfc"]


def test_a_second_vehicle_on_a_udpin_port_in_use_fails_naming_the_port(launch_vehicle, protocol_kit, tmp_path):
    port = protocol_kit.free_udp_port()
    url = f"udpin:127.0.0.1:{port}"
    first = launch_vehicle.start(mavlink=[url])
    second = subprocess.run([*_vfc(), "run", "--mavlink", url, "--duration", "5", "--no-log", "--speedup", "max"],
                            capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert second.returncode == 2, (second.stdout, second.stderr)
    lines = second.stderr.strip().splitlines()
    assert len(lines) == 1 and str(port) in lines[0] and "in use" in lines[0], second.stderr
    assert first.running(), first.describe()
