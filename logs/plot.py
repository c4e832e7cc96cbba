"""``vfc log plot``: one PNG that tells how a flight went.

Panels: the true track in plan view (ENU metres from the local origin) with the position reference and the
mission's waypoints (numbered as in ``/mission``, 0 = the first item after home); altitude against its
reference; roll (right wing down positive) and pitch (nose up positive, as a pilot reads them) against their
targets; the compass heading (0 = north, clockwise, unwrapped: a full turn adds 360 degrees) against its
target; the four rotor speeds (actual,
commanded faint); a timeline of the modes, armed time, waypoints reached and failsafes; and the numbers of
``vfc log info``. Needs matplotlib (the optional extra ``plot``); it draws off screen (Agg), so it works on
a machine without a display.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from logs import channels as ch
from logs.info import LogInfo, rising_edges, spans, summarize
from logs.reader import FlightLog, LogError
from sim.geodesy import Home, LocalTangentPlane
from vfc.mission.items import GLOBAL_FRAMES, HAS_LOCATION, NAV_LAST

MODE_COLOURS = dict(zip((m.value for m in ch.MODES),
                        ("#7f7f7f", "#8c564b", "#1f77b4", "#9467bd", "#2ca02c", "#ff7f0e", "#d62728",
                         "#17becf", "#bcbd22")))
ROTOR_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728")


def _origin(flight: FlightLog) -> Home | None:
    """The local ENU origin (the boot home, metadata ``home``)."""
    home = flight.metadata.get("home")
    try:
        return Home(float(home["lat"]), float(home["lon"]), float(home["alt"])) if home else None
    except (KeyError, ValueError):
        return None


def waypoints(flight: FlightLog) -> list[tuple[int, float, float, float]]:
    """(index, x, y, z above origin) [m, ENU] of every located NAV item of the last mission uploaded.

    Items at latitude = longitude = 0 ("where the vehicle is") and items in local frames are left out.
    """
    missions = flight.missions()
    origin = _origin(flight)
    if not missions or origin is None:
        return []
    ltp = LocalTangentPlane(origin)
    out = []
    for i, item in enumerate(missions[-1]["items"]):
        command, frame, lat, lon, alt = item[0], item[1], item[6], item[7], item[8]
        if command >= NAV_LAST or command not in HAS_LOCATION or frame not in GLOBAL_FRAMES:
            continue
        if (lat == 0.0 and lon == 0.0) or not (math.isfinite(lat) and math.isfinite(lon)):
            continue
        e, n, _ = ltp.enu_from_geodetic(lat, lon, origin.alt_m)
        out.append((i, e, n, alt))
    return out


def _import_pyplot():
    try:
        import matplotlib
    except ImportError:
        raise LogError("vfc log plot needs matplotlib: pip install 'vfc[plot]'") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def heading_lines(yaw: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(heading, target heading) to draw [deg]: the compass heading (0 = north, clockwise, as a pilot reads
    it; ``90 - yaw`` for the logged ENU yaw, 0 = east, counter-clockwise) unwrapped, so a turn draws as one
    continuous line (a full turn adds 360), starting within [0, 360); the target is drawn as the heading
    plus the wrapped heading error, so the gap between the lines is the error."""
    if len(yaw) == 0:
        return yaw.copy(), target.copy()
    heading = 90.0 - np.degrees(np.unwrap(yaw))
    heading -= 360.0 * np.floor(heading[0] / 360.0)
    error = (np.degrees(yaw - target) + 180.0) % 360.0 - 180.0   # compass heading error = -(ENU yaw error)
    return heading, heading + error


def pilot_pitch(pitch: np.ndarray) -> np.ndarray:
    """Pitch [rad] as a pilot reads it, nose up positive, from the logged FLU pitch (a rotation about the
    body's left axis: positive is nose down)."""
    return -pitch


def _title(info: LogInfo) -> str:
    if info.crashes:
        outcome = f"CRASHED at {info.crashes[0]:.1f} s"
    elif not info.complete:
        outcome = "log cut short"
    else:
        outcome = "no crash"
    return (f"{Path(info.path).name}   {info.airframe}, seed {info.seed}, vfc {info.vfc_version}   "
            f"{info.duration_s:.1f} s, {info.distance_m:.0f} m flown, "
            f"{len(info.items_reached)} mission item(s) reached, {outcome}")


def _plan(ax, st, sp, wps) -> None:
    ax.plot(sp["x"], sp["y"], "--", color="0.55", lw=1.0, label="reference")
    ax.plot(st["x"], st["y"], color="#1f77b4", lw=1.6, label="track (true)")
    ax.plot(0.0, 0.0, "P", color="k", ms=9, ls="none", label="origin (boot home)")
    if len(st["t"]):
        ax.plot(st["x"][0], st["y"][0], "o", mfc="none", mec="#2ca02c", mew=2, ms=14, label="start")
        ax.plot(st["x"][-1], st["y"][-1], "s", mfc="none", mec="#d62728", mew=2, ms=11, label="end")
    crashed = rising_edges(np.arange(len(st["t"])), st["crashed"]).astype(int)
    if len(crashed):
        ax.plot(st["x"][crashed], st["y"][crashed], "X", color="k", ms=12, label="crash")
    if wps:
        xs, ys = [w[1] for w in wps], [w[2] for w in wps]
        ax.plot(xs, ys, "^", color="#ff7f0e", ms=9, mec="k", mew=0.6, ls="none", label="waypoints")
        seen: dict[tuple[int, int], int] = {}
        for i, x, y, _ in wps:
            key = (round(x), round(y))
            k = seen.get(key, 0)   # several items at one place: stack their labels
            seen[key] = k + 1
            ax.annotate(str(i), (x, y), textcoords="offset points", xytext=(6, 5 + 11 * k), fontsize=9,
                        color="#b35900", weight="bold")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x east [m]")
    ax.set_ylabel("y north [m]")
    ax.set_title("plan view")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8, framealpha=0.85)


def _versus(ax, t, actual, target, label: str, unit: str, colour: str, target_t=None) -> None:
    ax.plot(t if target_t is None else target_t, target, "--", color=colour, lw=1.0, alpha=0.7,
            label=f"{label} target")
    ax.plot(t, actual, color=colour, lw=1.3, label=label)
    ax.set_ylabel(unit)


def _timeline(ax, info: LogInfo, ss, flight: FlightLog) -> None:
    for s in info.modes:
        ax.broken_barh([(s.start, max(s.seconds, 1e-3))], (1.1, 0.8), color=MODE_COLOURS.get(s.value, "0.5"))
        if s.seconds > 0.04 * max(info.duration_s, 1e-9):
            ax.text(s.start + s.seconds / 2, 1.5, s.value, ha="center", va="center", fontsize=8,
                    color="white", weight="bold")
    for s in spans(ss["t"], ss["armed"]):
        if s.value != "0":
            ax.broken_barh([(s.start, s.seconds)], (0.1, 0.8), color="#2ca02c", alpha=0.6)
    for t in info.crashes:
        ax.axvline(t, color="k", lw=2)
    for name, t in info.failsafes:
        ax.axvline(t, color="#d62728", lw=1.2, ls=":")
        ax.text(t, 2.35, f"failsafe {name}", fontsize=7, color="#d62728", rotation=0, va="center")
    for e in flight.vehicle_events:
        if e["kind"] == "mission_reached":
            ax.plot(e["t"], 2.35, "v", color="#ff7f0e", ms=6, mec="k", mew=0.4)
    ax.set_yticks([0.5, 1.5, 2.35])
    ax.set_yticklabels(["armed", "mode", "reached"], fontsize=8)
    ax.set_ylim(0, 2.7)
    ax.set_xlabel("t [s] (simulated)")


def _numbers(ax, info: LogInfo) -> None:
    ax.axis("off")
    totals: dict[str, float] = {}
    for s in info.modes:
        totals[s.value] = totals.get(s.value, 0.0) + s.seconds
    lines = [
        f"complete file: {'yes' if info.complete else 'NO (cut short)'}",
        f"flight (takeoff to landing): {info.flight_time_s:.1f} s, armed {info.armed_s:.1f} s",
        f"distance {info.distance_m:.1f} m, max altitude {info.max_altitude_m:.1f} m",
        f"max tracking error {info.max_tracking_error_m:.2f} m",
        f"  ({info.max_tracking_error_of})",
        f"mission: {info.items_total} items, reached {', '.join(map(str, info.items_reached)) or 'none'}",
        "modes: " + ", ".join(f"{m} {s:.0f} s" for m, s in totals.items()),
        "crashes: " + (", ".join(f"{t:.1f} s" for t in info.crashes) or "none")
        + ";  failsafes: " + (", ".join(f"{n} {t:.1f} s" for n, t in info.failsafes) or "none"),
    ]
    ax.text(0.0, 1.0, "\n".join(lines), va="top", ha="left", fontsize=9, family="monospace",
            transform=ax.transAxes)
    from matplotlib.patches import Patch

    handles = [Patch(color=MODE_COLOURS.get(m, "0.5"), label=m) for m in totals]
    handles.append(Patch(color="#2ca02c", alpha=0.6, label="armed"))
    ax.legend(handles=handles, loc="upper right", fontsize=8, ncol=2, title="timeline",
              title_fontsize=8, framealpha=0.85)


def plot_report(flight: FlightLog, out: str | os.PathLike[str], dpi: int = 110) -> Path:
    """Draw the report of ``flight`` (see the module docstring) to the PNG ``out``; return its path."""
    plt = _import_pyplot()
    for c in (ch.STATE, ch.SETPOINT, ch.MOTORS, ch.STATUS):
        if not flight.topics.get(c.topic):
            raise LogError(f"{flight.path}: no {c.topic} messages to plot")
    info = summarize(flight)
    st, sp = flight.series(ch.STATE.topic), flight.series(ch.SETPOINT.topic)
    mo, ss = flight.series(ch.MOTORS.topic), flight.series(ch.STATUS.topic)
    t = st["t"]
    fig = plt.figure(figsize=(16, 10.5), dpi=dpi)
    grid = fig.add_gridspec(5, 2, width_ratios=(1.0, 1.35), height_ratios=(1, 1, 1, 1, 0.62), hspace=0.32,
                            wspace=0.16, left=0.05, right=0.98, top=0.93, bottom=0.06)
    _plan(fig.add_subplot(grid[0:4, 0]), st, sp, waypoints(flight))
    _numbers(fig.add_subplot(grid[4, 0]), info)
    ax_alt = fig.add_subplot(grid[0, 1])
    _versus(ax_alt, t, st["z"], sp["z"], "z", "altitude [m]", "#1f77b4", sp["t"])
    ax_alt.set_title("altitude, attitude and rotors against their targets")
    ax_att = fig.add_subplot(grid[1, 1], sharex=ax_alt)
    _versus(ax_att, t, np.degrees(st["roll"]), np.degrees(sp["roll"]), "roll (right wing down +)", "[deg]",
            "#d62728", sp["t"])
    _versus(ax_att, t, np.degrees(pilot_pitch(st["pitch"])), np.degrees(pilot_pitch(sp["pitch"])),
            "pitch (nose up +)", "roll, pitch [deg]", "#2ca02c", sp["t"])
    ax_yaw = fig.add_subplot(grid[2, 1], sharex=ax_alt)
    # State and setpoint are written by one task at the same ticks (20 Hz): sample by sample.
    n = min(len(t), len(sp["t"]))
    heading, target = heading_lines(st["yaw"][:n], sp["yaw"][:n])
    _versus(ax_yaw, t[:n], heading, target, "compass heading (0 N, 90 E, unwrapped)", "heading [deg]",
            "#9467bd")
    ax_rot = fig.add_subplot(grid[3, 1], sharex=ax_alt)
    for k, colour in enumerate(ROTOR_COLOURS, start=1):
        ax_rot.plot(mo["t"], mo[f"cmd{k}"], color=colour, lw=0.6, alpha=0.35)
        ax_rot.plot(mo["t"], mo[f"actual{k}"], color=colour, lw=1.0, label=f"rotor {k}")
    ax_rot.set_ylabel("rotor speed [rad/s]")
    for ax in (ax_alt, ax_att, ax_yaw, ax_rot):
        for span in info.modes:
            ax.axvspan(span.start, span.end, color=MODE_COLOURS.get(span.value, "0.5"), alpha=0.07, lw=0)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8, ncol=4, framealpha=0.85)
        ax.tick_params(labelbottom=False)
    ax_tl = fig.add_subplot(grid[4, 1], sharex=ax_alt)
    _timeline(ax_tl, info, ss, flight)
    if len(t):
        ax_tl.set_xlim(t[0], t[-1])
    fig.suptitle(_title(info), fontsize=12, weight="bold")
    path = Path(out)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, format="png")
    except OSError as err:
        raise LogError(f"-o {path}: cannot write: {err.strerror or err}") from None
    finally:
        plt.close(fig)
    return path
