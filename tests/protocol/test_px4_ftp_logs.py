"""MAVSDK 4.1.0's ``ftp`` and ``log_files`` plugins on ``vfc run --flavour px4``: a finished run's MCAP log is
listed and downloaded byte for byte by both (MAVLink FTP, and the LOG_REQUEST_* protocol), and the download
is a flight log ``logs.read`` reads, with the first run's truth in it.

Two runs share one ``--log-dir``: the first flies nothing for 3 simulated seconds and ends (its log is
finished); the second serves the directory to MAVSDK.
"""

from __future__ import annotations

import threading
from pathlib import Path

import pytest
from mavsdk.plugins.ftp.ftp import Ftp, FtpResult
from mavsdk.plugins.log_files.log_files import LogFiles, LogFilesResult
from test_px4_mavsdk import PHASE_TIMEOUT, _start_client

import logs

pytestmark = pytest.mark.protocol

FIRST_RUN = 3.0   # simulated s


def _wait_result(start, done_results, timeout: float = PHASE_TIMEOUT):
    """Run an async MAVSDK transfer ``start(callback)``; the first result in ``done_results`` or a failure."""
    finished = threading.Event()
    results: list[object] = []

    def callback(result, _progress, _user) -> None:
        results.append(result)
        if result.name != "NEXT":
            finished.set()

    start(callback)
    assert finished.wait(timeout), f"no end of the transfer within {timeout} s: {results[-3:]}"
    assert results[-1] in done_results, results[-3:]


@pytest.mark.timeout(240)
def test_ftp_and_log_files_download_a_runs_mcap(launch_vehicle, tmp_path):
    """ftp.list_directory('/') lists the first run's log with its size; ftp.download and
    log_files.download_log_file (the entry of that size) both fetch it byte for byte; the copy reads as a
    complete flight log of FIRST_RUN simulated seconds (within 0.1 s) at PX4's SITL home."""
    log_path, vehicle = serve_a_finished_log(launch_vehicle, tmp_path / "logs")
    original = log_path.read_bytes()
    c = _start_client(vehicle)
    try:
        ftp = Ftp(c.system)   # one instance, kept while its transfers run (a collected one frees their callbacks)
        listing = ftp.list_directory("/")
        files = [str(f) for f in listing.entries]
        assert any(log_path.name in f for f in files), files
        ftp_dir = tmp_path / "ftp"
        ftp_dir.mkdir()
        _wait_result(lambda cb: ftp.download_async(f"/{log_path.name}", str(ftp_dir), False, cb),
                     (FtpResult.SUCCESS,))
        assert (ftp_dir / log_path.name).read_bytes() == original
        log_files = LogFiles(c.system)   # one instance: it downloads only entries it listed itself
        entries = log_files.get_entries()
        (entry,) = [e for e in entries if e.size_bytes == len(original)]
        copy = tmp_path / "log_files.mcap"
        _wait_result(lambda cb: log_files.download_log_file_async(entry, str(copy), cb),
                     (LogFilesResult.SUCCESS,))
        assert copy.read_bytes() == original
    finally:
        c.close()
    check_first_run_log(copy)


def serve_a_finished_log(launch_vehicle, log_dir: Path):
    """Run ``vfc run --flavour px4`` for FIRST_RUN simulated s logging into ``log_dir``, then start a second
    run serving that directory: (the first run's finished log, the second vehicle)."""
    first = launch_vehicle.start(speedup="max", args=["--flavour", "px4", "--log-dir", str(log_dir),
                                                      "--duration", str(FIRST_RUN)])
    assert first.process.wait(PHASE_TIMEOUT) == 0, first.describe()
    (log_path,) = log_dir.glob("*.mcap")
    return log_path, launch_vehicle.start(speedup=5, args=["--flavour", "px4", "--log-dir", str(log_dir)])


def check_first_run_log(copy: Path) -> None:
    """The downloaded copy reads as a complete flight log of FIRST_RUN simulated s (0.1 s) at PX4's home."""
    log = logs.read(copy)
    assert log.complete and log.duration == pytest.approx(FIRST_RUN, abs=0.1)
    assert log.run["home_resolved"] == pytest.approx([47.397742, 8.545594, 488.0], abs=1e-7)
