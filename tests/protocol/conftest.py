"""Protocol tests: real MAVLink clients (pymavlink, MAVProxy, MAVSDK) against ``vfc run`` over UDP on 127.0.0.1.

The machinery is the pytest plugin's (``vfc.testing``, one machinery for the project and its users); this
file keeps the fixture names the protocol, reliability and e2e tests use as thin wrappers over it:

- ``launch_vehicle`` (function scope) and ``launch_vehicle_module`` (module scope, for one flight shared by
  several tests) are ``vfc.testing.process.Launcher`` objects whose ``start(...)`` returns a
  ``VehicleProcess``: a real ``vfc run`` process (these tests exercise the command line too).
- ``protocol_kit`` carries ``wait_until`` (wall time, ``vfc.testing.process.wait_for``), ``free_udp_port``
  and ``free_instance`` (``vfc.testing.ports``: below the ephemeral range, per xdist worker, never twice).
- ``mavlink_client(port)`` starts a ``vfc.testing.client.MavlinkClient``, a pymavlink ground station (or,
  with ``heartbeat=False``, a passive observer) listening where a vehicle sends.

Tests that only need a vehicle to talk to can use the plugin's ``vfc_vehicle`` fixture instead (in-process,
armable in a fraction of a second).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from vfc.testing.client import MavlinkClient
from vfc.testing.ports import free_instance, free_udp_port
from vfc.testing.process import LINK_LINE, STARTUP_TIMEOUT, STOP_TIMEOUT, Launcher, VehicleProcess
from vfc.testing.process import wait_for as wait_until

__all__ = ["LINK_LINE", "STARTUP_TIMEOUT", "STOP_TIMEOUT", "Launcher", "MavlinkClient", "ProtocolKit",
           "VehicleProcess", "free_instance", "free_udp_port", "wait_until"]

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
