"""``vfc log info``: what a flight log says about its flight, in numbers.

``summarize(flight)`` reduces a ``FlightLog`` to a ``LogInfo``: duration, airframe, seed, vfc version,
whether the file is complete, the modes with their times and the time armed (``/vehicle/status``, 10 Hz:
each sample holds until the next; mode index into ``logs.channels.MODES``), mission progress (``/vehicle/events``
of kind ``mission_reached``; items numbered as in ``/mission``, 0 = the first item after home), distance
flown and the flight time from takeoff to the last touchdown (``/vehicle/state``, the true state, 20 Hz),
the max tracking error as ``vfc.tracking`` defines it (from ``/vehicle/status`` ``xtrack_error``, the same
number ``vfc fly`` reports), crashes, failsafes and the message count of every channel. A log cut before
its first chunk has metadata but no channels: its info says so. ``format_info`` renders it for a terminal,
``LogInfo.as_dict`` for ``--json``.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from logs import channels as ch
from logs.reader import FlightLog
from vfc.tracking import TRACKING_ERROR_OF, max_tracking_error

STATE, STATUS = ch.STATE.topic, ch.STATUS.topic


@dataclass(frozen=True, slots=True)
class Span:
    """A stretch of time over which a logged value stayed the same (``start`` to ``end``, seconds)."""

    value: str
    start: float
    end: float

    @property
    def seconds(self) -> float:
        """Its length [s]."""
        return self.end - self.start


@dataclass(frozen=True, slots=True)
class LogInfo:
    """The numbers ``vfc log info`` prints (times in simulated seconds, distances in metres).

    Attributes:
        path: the log file.
        complete: the file was closed cleanly (it has its summary); False for a file cut short.
        recovered_from: the original file when this one was written by ``vfc log recover``, else None.
        started_utc: wall-clock start of the run (the log's time base), ISO 8601 UTC.
        duration_s: simulated seconds from the first to the last state sample.
        airframe, seed, vfc_version: from the metadata ``run``.
        log_rate_hz: rate of the numeric channels.
        modes: the mode spans, in order.
        armed_s: seconds armed (each ``/vehicle/status`` sample counts until the next one).
        flight_time_s: from first leaving the ground to the last touchdown (to the end of the log when it
            ends in the air), as ``vfc fly`` counts it; 0 if it never left the ground.
        items_total: items of the last mission uploaded (without home).
        items_reached: the index of each item reached, in the order reached (repeats under DO_JUMP).
        distance_m: length of the true track (sum of the 3-D steps between state samples).
        max_altitude_m: highest true z above the local origin.
        max_tracking_error_m: ``vfc.tracking``'s max tracking error (``max_tracking_error_of`` names it).
        crashes: the times the airframe was declared crashed.
        failsafes: (failsafe name, time) of every failsafe that came on.
        messages: message count per channel.
        metadata: names of the metadata records; attachments: names of the attachments.
        max_tracking_error_of: what ``max_tracking_error_m`` measures.
    """

    path: str
    complete: bool
    recovered_from: str | None
    started_utc: str
    duration_s: float
    airframe: str
    seed: int | None
    vfc_version: str
    log_rate_hz: float
    modes: tuple[Span, ...]
    armed_s: float
    flight_time_s: float
    items_total: int
    items_reached: tuple[int, ...]
    distance_m: float
    max_altitude_m: float
    max_tracking_error_m: float
    crashes: tuple[float, ...]
    failsafes: tuple[tuple[str, float], ...]
    messages: dict[str, int]
    metadata: tuple[str, ...] = ()
    attachments: tuple[str, ...] = ()
    max_tracking_error_of: str = TRACKING_ERROR_OF

    def as_dict(self) -> dict[str, object]:
        """JSON-ready form (modes as ``{"mode", "start", "end"}``)."""
        out = asdict(self)
        out["modes"] = [{"mode": s.value, "start": s.start, "end": s.end} for s in self.modes]
        out["failsafes"] = [{"failsafe": name, "t": t} for name, t in self.failsafes]
        return out


def spans(t: np.ndarray, values: np.ndarray, names: tuple[str, ...] | None = None) -> tuple[Span, ...]:
    """The runs of equal ``values`` along ``t``; a run ends where the next begins (the last at ``t[-1]``).

    ``names`` maps an integer value to its name (e.g. a mode index to the mode); without it the value is
    printed as a number.
    """
    if len(t) == 0:
        return ()
    change = np.flatnonzero(values[1:] != values[:-1]) + 1
    starts = np.concatenate(([0], change))
    ends = np.concatenate((change, [len(t) - 1]))
    out = []
    for i, j in zip(starts, ends):
        v = values[i]
        name = names[int(v)] if names is not None and 0 <= int(v) < len(names) else f"{v:g}"
        out.append(Span(str(name), float(t[i]), float(t[j])))
    return tuple(out)


def rising_edges(t: np.ndarray, flag: np.ndarray) -> np.ndarray:
    """The times at which ``flag`` goes from 0 to non-zero (a flag already set at the first sample counts)."""
    on = flag != 0
    starts = np.flatnonzero(on[1:] & ~on[:-1]) + 1
    if len(on) and on[0]:
        starts = np.concatenate(([0], starts))
    return t[starts]


def held_seconds(t: np.ndarray, flag: np.ndarray) -> float:
    """Seconds ``flag`` was non-zero, each sample holding until the next (the last for one median step)."""
    if len(t) == 0:
        return 0.0
    steps = np.diff(t)
    last = float(np.median(steps)) if len(steps) else 0.0
    return float(np.sum(np.append(steps, last)[flag != 0]))


def airborne_time(t: np.ndarray, on_ground: np.ndarray) -> float:
    """From the first sample off the ground to the first on-ground sample after the last one off it (the
    last touchdown), or to ``t[-1]`` when the log ends in the air; 0 if it never left the ground."""
    up = np.flatnonzero(on_ground == 0)
    if len(up) == 0:
        return 0.0
    end = t[up[-1] + 1] if up[-1] + 1 < len(t) else t[-1]
    return float(end - t[up[0]])


def track_length(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> float:
    """Length of the polyline through the points (x, y, z) [m]."""
    if len(x) < 2:
        return 0.0
    return float(np.sum(np.sqrt(np.diff(x) ** 2 + np.diff(y) ** 2 + np.diff(z) ** 2)))


def _mode_names() -> tuple[str, ...]:
    return tuple(m.value for m in ch.MODES)


def summarize(flight: FlightLog) -> LogInfo:
    """The ``LogInfo`` of a flight log (see the module docstring for where each number comes from)."""
    run = flight.run
    empty = np.zeros(0)
    st = flight.series(STATE) if flight.topics.get(STATE) else {f: empty for f in ch.STATE.fields}
    ss = flight.series(STATUS) if flight.topics.get(STATUS) else {f: empty for f in ch.STATUS.fields}
    t = st["t"]
    ts = ss["t"]
    rate = float(run.get("log_rate_hz", 50.0) or 50.0)
    modes = [ch.MODES[int(m)] for m in ss["mode"]]
    landed = [ch.LANDED_STATES[int(x)] for x in ss["landed_state"]]
    failsafes: list[tuple[str, float]] = []
    bits = ss["failsafes"].astype(np.int64)
    for name, bit in ch.FAILSAFE_BITS.items():
        failsafes.extend((name, float(x)) for x in rising_edges(ts, bits & bit))
    failsafes.sort(key=lambda item: item[1])
    reached = [e for e in flight.vehicle_events if e["kind"] == "mission_reached"]
    missions = flight.missions()
    base = flight.time_base_ns
    seed = run.get("seed")
    return LogInfo(
        path=str(flight.path),
        complete=flight.complete,
        recovered_from=flight.metadata.get("recovered", {}).get("source"),
        started_utc=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(base / 1e9)) if base else "",
        duration_s=flight.duration,
        airframe=str(run.get("airframe", "?")),
        seed=int(seed) if isinstance(seed, int | float) else None,
        vfc_version=str(run.get("vfc_version", "?")),
        log_rate_hz=rate,
        modes=spans(ts, ss["mode"], _mode_names()),
        armed_s=held_seconds(ts, ss["armed"]),
        flight_time_s=airborne_time(t, st["on_ground"]),
        items_total=len(missions[-1]["items"]) if missions else int(ss["mission_count"].max(initial=0)),
        items_reached=tuple(int(e["item"]) for e in reached if e["item"] is not None),
        distance_m=track_length(st["x"], st["y"], st["z"]),
        max_altitude_m=float(st["z"].max()) if len(t) else 0.0,
        max_tracking_error_m=max_tracking_error(zip(modes, landed, ss["xtrack_error"])),
        crashes=tuple(float(x) for x in rising_edges(t, st["crashed"])),
        failsafes=tuple(failsafes),
        messages=dict(flight.topics),
        metadata=tuple(flight.metadata),
        attachments=tuple(name for name, _ in flight.attachments),
    )


def format_info(info: LogInfo) -> str:
    """``info`` as the lines ``vfc log info`` prints."""
    if info.complete:
        state = "yes (closed cleanly)"
    else:
        state = "NO: cut short; read up to its last complete chunk (`vfc log recover` rewrites it)"
    if info.recovered_from:
        state += f"; recovered from {info.recovered_from}"
    if not info.messages:
        state += "; it ends before its first chunk: metadata and attachments only, no channels, no messages"
    totals: dict[str, float] = {}
    for s in info.modes:
        totals[s.value] = totals.get(s.value, 0.0) + s.seconds
    modes = ", ".join(f"{s.value} {s.start:.2f}-{s.end:.2f} s" for s in info.modes) or "-"
    reached = ", ".join(str(i) for i in info.items_reached) or "none"
    crashes = ", ".join(f"at {t:.2f} s" for t in info.crashes) or "none"
    failsafes = ", ".join(f"{n} at {t:.2f} s" for n, t in info.failsafes) or "none"
    width = max((len(k) for k in info.messages), default=0)
    lines = [
        f"log        {info.path}",
        f"complete   {state}",
        f"run        vfc {info.vfc_version}, airframe {info.airframe}, seed {info.seed}, "
        f"started {info.started_utc or '?'}",
        f"duration   {info.duration_s:.2f} s simulated, logged at {info.log_rate_hz:g} Hz; armed "
        f"{info.armed_s:.2f} s, flight (takeoff to landing) {info.flight_time_s:.2f} s",
        f"modes      {modes}",
        "mode time  " + (", ".join(f"{m} {s:.2f} s" for m, s in totals.items()) or "-"),
        f"mission    {info.items_total} item(s); {len(info.items_reached)} reached: {reached}",
        f"track      {info.distance_m:.1f} m flown, max altitude {info.max_altitude_m:.2f} m, "
        f"max tracking error {info.max_tracking_error_m:.2f} m ({info.max_tracking_error_of})",
        f"crashes    {crashes}",
        f"failsafes  {failsafes}",
        f"metadata   {', '.join(info.metadata) or 'none'}; attachments {', '.join(info.attachments) or 'none'}",
        "messages" + ("   none" if not info.messages else ""),
    ]
    lines.extend(f"  {topic:{width}s} {n:8d}" for topic, n in info.messages.items())
    return "\n".join(lines)
