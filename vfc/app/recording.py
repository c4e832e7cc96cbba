"""A run's MCAP log (``logs.writer``) and the log directory MAVLink FTP serves."""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Protocol

from vfc.app.options import RunOptions, run_record
from vfc.sitl import Simulation

log = logging.getLogger("vfc")



def start_log(sim: Simulation, opts: RunOptions, sysid: int, bridge=None):
    """Open the run's MCAP log (None with --no-log); it records the bridge's traffic too."""
    if opts.no_log:
        return None
    from logs.writer import DEFAULT_LOG_DIR, FlightLogger, log_file_name

    path = Path(opts.log_dir or DEFAULT_LOG_DIR) / log_file_name(opts.airframe, sysid)
    try:
        logger = FlightLogger(path, sim.vehicle, run_record(opts, sim))
    except OSError as err:
        log.error("cannot write the log %s: %s (flying without a log)", path, err.strerror or err)
        print(f"vfc: warning: cannot write the log {path}: {err.strerror or err}; flying without a log",
              file=sys.stderr)
        return None
    if bridge is not None:
        links = bridge.links

        def tap(direction, peer, msg, data, now) -> None:   # every datagram, as sent (its own sequence number)
            logger.mavlink(direction, links.index(peer.link), "{}:{}".format(*peer.address), msg, data, now)
        bridge.taps.append(tap)
        bridge.link_listeners.append(logger.link_state)
    return logger


class _OpenLog(Protocol):
    """What ``served_logs`` needs of the log being written: where it is."""

    @property
    def path(self) -> Path: ...


def served_logs(opts: RunOptions, current: Callable[[], _OpenLog | None]):
    """The log directory MAVLink FTP and the log protocol serve (``mavlink_bridge.logfiles``): the run's
    --log-dir (default vfc-logs/), read-only unless --allow-log-erase, never the log ``current()`` writes;
    each finished log's attachments (its missions) read by ``logs.attachments``."""
    from logs.attachments import read_attachments
    from logs.writer import DEFAULT_LOG_DIR
    from mavlink_bridge.logfiles import LogDirectory

    def writing() -> Path | None:
        logger = current()
        return None if logger is None else logger.path
    return LogDirectory(Path(opts.log_dir or DEFAULT_LOG_DIR), allow_erase=opts.allow_log_erase, writing=writing,
                        attachments=read_attachments)


