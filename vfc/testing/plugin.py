"""The pytest plugin (entry point ``pytest11: vfc = vfc.testing.plugin``): fixtures, options, the ``vfc``
marker and the failure report.

- ``vfc_vehicle``: one started in-process vehicle (``vfc.testing.vehicle.TestVehicle``), armable.
- ``vfc_vehicles``: a factory, ``vfc_vehicles(n, **overrides)`` -> n vehicles (sysids 1..n, each its own
  thread, proxy and ports), or ``vfc_vehicles.start(**overrides)`` -> one more. Independent vehicles: the
  swarm API (one process serving several vehicles) has not landed, so this is not it.
- ``vfc_config``: the ``VehicleConfig`` the two build from (options, then the test's marker).
- Options: ``--vfc-speedup`` (default 10), ``--vfc-airframe``, ``--vfc-flavour``, ``--vfc-keep-logs``.
- Marker: ``@pytest.mark.vfc(speedup=20, home=(lat, lon, alt), params={...}, seed=..., link_seed=...,
  airframe=..., flavour=..., warmup=..., log=..., signing_key=...)``: any ``VehicleConfig`` field, for that test.
- When a test fails, its report gets one section per vehicle: ``vfc log info`` of the vehicle's run, the
  path of its MCAP file and of its plot (with matplotlib). A passing test's logs are deleted unless
  ``--vfc-keep-logs``.

Only this module's own imports are done at pytest start-up; the vehicle machinery (numpy, pymavlink) is
imported by the first fixture that needs it, so projects that have vfc installed but do not use it pay
nothing.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

DEFAULT_SPEEDUP = 10.0
VEHICLES = pytest.StashKey[list]()        # the item's vehicles, for the report
REPORTS = pytest.StashKey[dict]()         # phase -> TestReport


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("vfc", "vfc test vehicles")
    group.addoption("--vfc-speedup", type=_speedup, default=None,
                    help=f"simulated seconds per wall second for test vehicles (default {DEFAULT_SPEEDUP:g}; "
                         "'max' = unpaced)")
    group.addoption("--vfc-airframe", default=None, help="airframe preset of test vehicles (default luukkonen2011)")
    group.addoption("--vfc-flavour", default=None, choices=("ardupilot", "px4"),
                    help="MAVLink flavour of test vehicles (default ardupilot)")
    group.addoption("--vfc-keep-logs", action="store_true", default=False,
                    help="keep the MCAP logs of passing tests too (failed tests' are always kept)")


def _speedup(text: str) -> float:
    if text == "max":
        return math.inf
    value = float(text)
    if not value > 0:
        raise ValueError(f"--vfc-speedup {text}: need a positive number or 'max'")
    return value


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "vfc(**settings): settings of this test's vfc vehicles (speedup, home, "
                                       "params, seed, link_seed, sysid, airframe, flavour, warmup, log, "
                                       "signing_key)")


@pytest.hookimpl(wrapper=True, tryfirst=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo):
    vehicles = item.stash.get(VEHICLES, [])
    if vehicles and call.excinfo is not None and call.when in ("call", "setup") \
            and not call.excinfo.errisinstance(pytest.skip.Exception):
        from vfc.testing.report import log_report

        for vehicle in vehicles:
            vehicle.stop()   # closes the log so it reads complete
            runs = vehicle.log_paths or [None]   # one log per run (a reboot starts a new one)
            text = "\n\n".join(log_report(vehicle.describe(), path) for path in runs)
            item.add_report_section(call.when, f"vfc vehicle sysid {vehicle.sysid}", text)
    report = yield
    item.stash.setdefault(REPORTS, {})[report.when] = report
    return report


def _config(request: pytest.FixtureRequest):
    from vfc.testing.vehicle import VehicleConfig

    opts = request.config.option
    settings: dict[str, Any] = {}
    if opts.vfc_speedup is not None:
        settings["speedup"] = opts.vfc_speedup
    if opts.vfc_airframe is not None:
        settings["airframe"] = opts.vfc_airframe
    if opts.vfc_flavour is not None:
        settings["flavour"] = opts.vfc_flavour
    marker = request.node.get_closest_marker("vfc")
    if marker is not None:
        if marker.args:
            raise pytest.UsageError(f"{request.node.nodeid}: @pytest.mark.vfc takes keyword settings only")
        known = {f.name for f in dataclasses.fields(VehicleConfig)}
        unknown = set(marker.kwargs) - known
        if unknown:
            raise pytest.UsageError(f"{request.node.nodeid}: @pytest.mark.vfc: unknown settings "
                                    f"{sorted(unknown)}; known: {sorted(known)}")
        settings.update(marker.kwargs)
    settings.setdefault("speedup", DEFAULT_SPEEDUP)
    if "home" in settings and settings["home"] is not None:
        settings["home"] = tuple(float(v) for v in settings["home"])
    return VehicleConfig(**settings)


@pytest.fixture
def vfc_config(request: pytest.FixtureRequest):
    """The ``VehicleConfig`` of this test's vehicles (``--vfc-*`` options, then its ``vfc`` marker)."""
    return _config(request)


class VehicleFactory:
    """Starts test vehicles for one test; stops them (and deletes a passing test's logs) after it."""

    def __init__(self, config, directory: Path, item: pytest.Item) -> None:
        self.config = config
        self.directory = Path(directory)
        self.item = item
        self.vehicles: list = []

    def start(self, **overrides):
        """One more vehicle, started and armable; its sysid, unless given: the configured one (1, or the
        marker's) for the first, one more for each next."""
        from vfc.testing.vehicle import TestVehicle

        sysid = overrides.pop("sysid", self.config.sysid + len(self.vehicles))
        config = dataclasses.replace(self.config, sysid=sysid, **overrides)
        directory = self.directory / f"vehicle{sysid}"
        directory.mkdir(parents=True, exist_ok=True)
        vehicle = TestVehicle(config, directory)
        self.vehicles.append(vehicle)
        self.item.stash.setdefault(VEHICLES, []).append(vehicle)
        return vehicle.start()

    def __call__(self, count: int, **overrides) -> list:
        """``count`` more vehicles, sysids numbered on (from ``first_sysid`` if given)."""
        first = overrides.pop("first_sysid", self.config.sysid + len(self.vehicles))
        return [self.start(sysid=first + k, **overrides) for k in range(count)]

    def finish(self, keep_logs: bool) -> None:
        """Stop every vehicle; delete their logs if the test passed and logs are not kept."""
        for vehicle in self.vehicles:
            vehicle.stop()
        reports = self.item.stash.get(REPORTS, {})
        passed = all(r.passed for r in reports.values()) and "call" in reports
        if passed and not keep_logs:
            for vehicle in self.vehicles:
                for path in vehicle.log_paths:
                    path.unlink(missing_ok=True)


@pytest.fixture
def vfc_vehicles(request: pytest.FixtureRequest, vfc_config, tmp_path: Path) -> Iterator[VehicleFactory]:
    """A factory of vehicles for this test: ``vfc_vehicles(3)`` or ``vfc_vehicles.start(speedup=5)``."""
    factory = VehicleFactory(vfc_config, tmp_path / "vfc", request.node)
    yield factory
    factory.finish(request.config.option.vfc_keep_logs)


@pytest.fixture
def vfc_vehicle(vfc_vehicles: VehicleFactory):
    """One started, armable vehicle (``vfc.testing.vehicle.TestVehicle``): connection strings, ``truth()``,
    ``wait_until``, ``set_param``, ``inject``, ``link`` faults, ``log_path``."""
    return vfc_vehicles.start()
