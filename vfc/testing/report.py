"""What a failed test's report shows about a vehicle: where its MCAP log is, ``vfc log info`` of it, and
the ``vfc log plot`` figure when matplotlib is installed."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from logs import LogError, read
from logs.info import format_info, summarize


def plot_available() -> bool:
    """True when matplotlib can be imported (the plot is optional)."""
    return importlib.util.find_spec("matplotlib") is not None


def log_report(description: str, log_path: Path | None, plot: bool = True) -> str:
    """The report section's text for one vehicle: ``description``, the log's path, its ``vfc log info``
    and, with ``plot`` and matplotlib, the path of a PNG drawn next to it (``<log>.png``)."""
    lines = [description]
    if log_path is None:
        return "\n".join([*lines, "no log (logging was off)"])
    lines.append(f"MCAP log: {log_path}")
    try:
        flight = read(log_path)
    except (LogError, OSError) as err:
        return "\n".join([*lines, f"the log cannot be read: {err}"])
    if plot and plot_available():
        from logs.plot import plot_report

        try:
            lines.append(f"plot: {plot_report(flight, log_path.with_suffix('.png'))}")
        except (LogError, OSError, ValueError) as err:
            lines.append(f"no plot: {err}")
    lines += ["", f"vfc log info {log_path}:", format_info(summarize(flight))]
    return "\n".join(lines)
