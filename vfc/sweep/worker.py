"""One run of a sweep, in a worker process: ``vfc fly``'s headless flight, its summary as one row.

The function a Dask worker executes. It never raises for a flight that goes wrong: an exception in the
flight (a mission the vehicle refuses, a wall-clock timeout) is the row's ``error``. The mission travels
as its text, so a worker on another machine needs no shared file system.
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import socket
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from vfc.app.fly import fly_mission
from vfc.app.options import RunOptions

RESULT_COLUMNS = (
    "completed", "ended_by", "ended_detail", "items_reached", "items_total", "flight_time_s", "distance_m",
    "energy_used_wh", "energy_remaining_wh", "landing_error_m", "max_tracking_error_m", "crashed",
    "failsafes", "sim_time_s", "wall_time_s", "worker", "error", "log",
)


class RunTimeoutError(Exception):
    """A run that took longer than its wall-clock limit."""


@dataclass(frozen=True)
class MissionText:
    """A mission file carried to the workers: its name (the suffix matters to nobody, but logs show it) and
    its text; ``path`` is where the sweep read it (what a replay command names)."""

    path: str
    text: str

    @classmethod
    def read(cls, path: str) -> MissionText:
        return cls(str(path), Path(path).read_text(encoding="utf-8-sig"))

    def local_copy(self) -> str:
        """A file with this text on this machine (written once per worker machine, by content hash)."""
        digest = hashlib.sha256(self.text.encode()).hexdigest()[:16]
        target = Path(tempfile.gettempdir()) / "vfc-sweep-missions" / digest / Path(self.path).name
        if not target.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            partial = target.with_name(f".{target.name}.{os.getpid()}")
            partial.write_text(self.text, encoding="utf-8")
            os.replace(partial, target)   # atomic: a concurrent worker sees the whole file or none
        return str(target)


@dataclass(frozen=True)
class RunSettings:
    """What is the same for every run of a sweep."""

    keep_logs: str = "failures"        # failures | all | none
    logs_dir: str | None = None        # where kept logs go (one folder per run key)
    timeout_s: float = 600.0           # wall-clock limit of one run


def run_options(values: dict, log_dir: str | None) -> RunOptions:
    """The ``vfc fly`` options of a run's axis values (``vfc.sweep.axes.Run.values``)."""
    wind = None
    if values.get("wind_speed") is not None:
        wind = (values["wind_speed"], values["wind_dir"], values["wind_gust"] or 0.0)
    params = {k.removeprefix("param."): v for k, v in values.items() if k.startswith("param.")}
    faults = values["fault"].split("+") if values.get("fault") else []
    return RunOptions(airframe=values["airframe"], speedup=math.inf, seed=int(values["seed"]), wind=wind,
                      extra_params=params, faults=faults, log_dir=log_dir, no_log=log_dir is None)


def worker_name() -> str:
    """The Dask worker's address, or host:pid outside a worker."""
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()}"


def fly_run(mission: MissionText, key: str, values: dict, settings: RunSettings) -> dict:
    """Fly one run; its row: the key, the axis values, then ``RESULT_COLUMNS``."""
    row: dict = {"key": key, **values, **dict.fromkeys(RESULT_COLUMNS)}
    row.update(worker=worker_name(), error="")
    log_dir = None
    if settings.keep_logs != "none" and settings.logs_dir is not None:
        log_dir = str(Path(settings.logs_dir) / key)
        shutil.rmtree(log_dir, ignore_errors=True)   # a retried run (its worker was killed) starts clean
        Path(log_dir).mkdir(parents=True, exist_ok=True)
    wall0 = time.monotonic()

    def watchdog(_text: str) -> None:   # called every simulated second of the flight
        if time.monotonic() - wall0 > settings.timeout_s:
            raise RunTimeoutError(f"timed out: over {settings.timeout_s:g} s of wall time")

    try:
        summary = fly_mission(mission.local_copy(), run_options(values, log_dir), progress=watchdog)
    except Exception as err:   # the row says what went wrong; the sweep goes on
        row.update(completed=False, error=f"{type(err).__name__}: {err}", wall_time_s=time.monotonic() - wall0)
        row["log"] = _kept_log(log_dir, failed=True, keep=settings.keep_logs)
        return row
    row.update(summary_row(summary))
    row["log"] = _kept_log(log_dir, failed=not summary.completed, keep=settings.keep_logs)
    return row


def summary_row(summary) -> dict:
    """The result columns of a ``FlightSummary`` (``vfc fly --json`` prints the same numbers)."""
    return {
        "completed": bool(summary.completed),
        "ended_by": summary.ended_by,
        "ended_detail": summary.ended_detail,
        "items_reached": len(summary.items_reached),
        "items_total": summary.items_total,
        "flight_time_s": summary.flight_time_s,
        "distance_m": summary.distance_m,
        "energy_used_wh": summary.energy_used_wh,
        "energy_remaining_wh": summary.energy_remaining_wh,
        "landing_error_m": summary.landing_error_m,
        "max_tracking_error_m": summary.max_tracking_error_m,
        "crashed": bool(summary.crashed),
        "failsafes": ";".join(summary.failsafes),
        "sim_time_s": summary.sim_time_s,
        "wall_time_s": summary.wall_time_s,
    }


def _kept_log(log_dir: str | None, failed: bool, keep: str) -> str | None:
    if log_dir is None:
        return None
    logs = sorted(Path(log_dir).glob("*.mcap"))
    if keep == "all" or (keep == "failures" and failed):
        return str(logs[-1]) if logs else None
    shutil.rmtree(log_dir, ignore_errors=True)
    return None
