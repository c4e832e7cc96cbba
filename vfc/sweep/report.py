"""``vfc sweep report``: completion rates with Wilson intervals per axis value, the worst runs with the
``vfc fly`` command that replays each, and a PNG (completion by wind, landing error, energy margin)."""

from __future__ import annotations

import math
import shlex
from collections import defaultdict
from dataclasses import dataclass

from vfc.sweep.engine import failed

Z95 = 1.959963984540054   # the two-sided 95 % normal quantile


@dataclass(frozen=True)
class Rate:
    """``completed`` of ``n`` runs and its Wilson score interval (95 %)."""

    completed: int
    n: int
    low: float
    high: float

    @property
    def rate(self) -> float:
        return self.completed / self.n if self.n else math.nan


def wilson(completed: int, n: int, z: float = Z95) -> Rate:
    """The Wilson score interval of a binomial proportion (Wilson 1927): good at 0 %, 100 % and small n,
    where the normal interval collapses to a point."""
    if n == 0:
        return Rate(0, 0, math.nan, math.nan)
    p = completed / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    low = 0.0 if completed == 0 else max(0.0, centre - half)     # exact at the ends (rounding aside)
    high = 1.0 if completed == n else min(1.0, centre + half)
    return Rate(completed, n, low, high)


def rates_by(rows: list[dict], column: str) -> dict:
    """Completion rate per value of ``column`` (sorted by value)."""
    groups: dict = defaultdict(list)
    for row in rows:
        groups[row.get(column)].append(row)
    return {value: wilson(sum(not failed(r) for r in group), len(group))
            for value, group in sorted(groups.items(), key=lambda kv: (kv[0] is None, kv[0]))}


def varying_axes(rows: list[dict]) -> list[str]:
    """The axis columns that take more than one value in these rows."""
    from vfc.sweep.axes import AXIS_COLUMNS

    axis = [c for c in rows[0] if c in AXIS_COLUMNS or c.startswith("param.")] if rows else []
    return [c for c in axis if len({r.get(c) for r in rows}) > 1]


def badness(row: dict) -> tuple:
    """Sort key, worst first: runs that did not run, crashes, incomplete runs (fewest items reached), then
    completed runs by landing error."""
    return (not row.get("error"), not row.get("crashed"), not failed(row), row.get("items_reached") or 0,
            -(row.get("landing_error_m") or 0.0))


def fly_command(row: dict) -> str:
    """The ``vfc fly`` command line that flies this row's run again (same options, same result)."""
    argv = ["vfc", "fly", row["mission"], "--seed", str(row["seed"]), "--airframe", row["airframe"]]
    if row.get("wind_speed") is not None:
        argv += ["--wind", ",".join(repr(float(row[c] or 0.0)) for c in ("wind_speed", "wind_dir", "wind_gust"))]
    for column, value in row.items():
        if column.startswith("param.") and value is not None:
            argv += ["--param", f"{column.removeprefix('param.')}={float(value)!r}"]
    for fault in (row.get("fault") or "").split("+"):
        if fault:
            argv += ["--fault", fault]
    return shlex.join(argv)


def _fmt_rate(r: Rate) -> str:
    return f"{r.completed:4d}/{r.n:<4d} {100 * r.rate:5.1f} %  [{100 * r.low:5.1f}, {100 * r.high:5.1f}]"


def format_report(rows: list[dict], worst: int = 10) -> str:
    """The text of ``vfc sweep report``."""
    lines = [f"{len(rows)} runs; completed (95 % Wilson interval): {_fmt_rate(wilson_all(rows))}"]
    errors = sum(bool(r.get("error")) for r in rows)
    if errors:
        lines.append(f"{errors} run(s) did not run to an end (error column)")
    for column in varying_axes(rows):
        lines.append(f"\nby {column}:")
        for value, rate in rates_by(rows, column).items():
            shown = "none" if value in ("", None) else (f"{value:g}" if isinstance(value, float) else value)
            lines.append(f"  {shown!s:>14s}  {_fmt_rate(rate)}")
    varying = varying_axes(rows)
    if "wind_speed" in varying and "wind_dir" in varying:
        lines += ["", *wind_grid(rows)]
    bad = sorted((r for r in rows if failed(r)), key=badness)[:worst]
    if bad:
        lines.append(f"\nworst {len(bad)} run(s) (replay each with its command):")
        for r in bad:
            what = r.get("error") or f"{r.get('ended_by') or '?'}: {r.get('ended_detail') or ''}".rstrip(": ")
            lines.append(f"  {r['key']}  {what}; items {r.get('items_reached')}/{r.get('items_total')}"
                         f"{', CRASHED' if r.get('crashed') else ''}")
            lines.append(f"    {fly_command(r)}")
    return "\n".join(lines)


def wind_grid(rows: list[dict]) -> list[str]:
    """Completed / runs per wind speed (rows) and direction (columns): where the mission stops completing."""
    cells: dict = defaultdict(lambda: [0, 0])
    for r in rows:
        cell = cells[(r["wind_speed"], r["wind_dir"])]
        cell[0] += not failed(r)
        cell[1] += 1
    speeds = sorted({k[0] for k in cells})
    dirs = sorted({k[1] for k in cells})
    out = ["completed/runs by wind speed (m/s, rows) and direction it blows from (deg, columns):",
           "  speed " + "".join(f"{d:>7g}" for d in dirs)]
    for s in speeds:
        shown = [f"{cells[(s, d)][0]}/{cells[(s, d)][1]}" if (s, d) in cells else "-" for d in dirs]
        out.append(f"  {s:5g} " + "".join(f"{c:>7s}" for c in shown))
    return out


def wilson_all(rows: list[dict]) -> Rate:
    return wilson(sum(not failed(r) for r in rows), len(rows))


def plot_report(rows: list[dict], path: str) -> str:
    """One PNG: completion rate by wind speed and direction (polar), landing error and energy margin."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.projections.polar import PolarAxes

    fig = plt.figure(figsize=(15, 5))
    polar = fig.add_subplot(1, 3, 1, projection="polar")
    assert isinstance(polar, PolarAxes)
    polar.set_theta_zero_location("N")
    polar.set_theta_direction(-1)   # compass: clockwise from north
    cells: dict = defaultdict(list)
    for r in rows:
        if r.get("wind_speed") is not None:
            cells[(r["wind_dir"], r["wind_speed"])].append(not failed(r))
    if cells:
        keys = sorted(cells)
        theta = np.radians([k[0] for k in keys])
        radius = [k[1] for k in keys]
        rate = [float(np.mean(cells[k])) for k in keys]
        dots = polar.scatter(theta, radius, c=rate, cmap="RdYlGn", vmin=0, vmax=1, s=140, edgecolors="k")
        polar.set_rmax(max(radius) * 1.12 if max(radius) > 0 else 1.0)
        fig.colorbar(dots, ax=polar, pad=0.12, label="completion rate")
        polar.set_title("completion by wind\n(direction it blows from; radius = speed m/s)", fontsize=10, pad=14)
    else:
        polar.set_title("no wind axis", fontsize=10)
    ax = fig.add_subplot(1, 3, 2)
    landed = [(r["landing_error_m"], not failed(r)) for r in rows if r.get("landing_error_m") is not None]
    if landed:   # log-spaced bins: a landing a few decimetres off and one hundreds of metres off on one axis
        lo = max(min(e for e, _ in landed), 1e-3)
        bins = np.logspace(np.log10(lo), np.log10(max(max(e for e, _ in landed), lo * 10)), 30)
        ax.hist([[e for e, ok in landed if ok], [e for e, ok in landed if not ok]], bins=bins.tolist(), stacked=True,
                color=["tab:green", "tab:red"], label=["completed", "not completed"])
        ax.set_xscale("log")
        ax.legend(fontsize=8)
    ax.set_xlabel("landing error [m] (log scale)")
    ax.set_ylabel("runs")
    ax.set_title(f"landing error ({len(landed)} landed runs)", fontsize=10)
    ax = fig.add_subplot(1, 3, 3)
    margin = [(r.get("wind_speed") or 0.0, r["energy_remaining_wh"], not failed(r))
              for r in rows if r.get("energy_remaining_wh") is not None]
    for ok, colour, label in ((True, "tab:green", "completed"), (False, "tab:red", "not completed")):
        pts = [(w, e) for w, e, c in margin if c == ok]
        if pts:
            winds, energies = zip(*pts)
            ax.scatter(winds, energies, color=colour, label=label, s=18)
    ax.set_xlabel("wind speed [m/s]")
    ax.set_ylabel("energy remaining [Wh]")
    ax.set_title("energy margin at the end of the flight", fontsize=10)
    if margin:
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
