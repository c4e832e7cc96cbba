"""``FlightLogger``: one MCAP file per run, written while the vehicle flies.

It observes the simulation (after every controller tick), the controller's events, the parameter registry
and the MAVLink bridge's traffic; nothing in ``sim`` or ``vfc`` knows it exists. Cost control (the log may
take at most a tenth of a run's time at ``--speedup max``): the numeric channels are pre-packed ``float64``
ROS 1 messages (one ``struct.pack`` each, added to the chunk by ``logs.mcap_fast.FastWriter`` in one more
pack) written at ``rate`` Hz of simulated time (state, estimate, setpoint, motors: 20 Hz by default) or
10 Hz (sensors, status), rates chosen by measurement (see BENCHMARKS.md; the controller runs at 400);
``/tf`` and ``/vehicle/gps`` at 5 Hz as Foxglove JSON; MAVLink frames as they cross the wire;
events and parameter changes as they happen. The logger's writes are tasks on the simulation's own
scheduler, so the ticks that log nothing cost nothing.

Nothing lost: the open chunk is closed and written at least once per simulated second and at every mode
change, so a killed run keeps everything up to the last flush; ``close`` (also on SIGTERM and Ctrl-C, via
the caller) writes the summary. A full disk or an unwritable directory is reported once and logging stops;
the flight never does.

Times: ``log_time`` = the run's time base (wall clock at start, UTC, in metadata ``run.time_base_ns``) +
simulated time; every numeric message also carries ``t`` in simulated seconds.
"""

from __future__ import annotations

import json
import logging
import math
import os
import platform
import struct
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import BinaryIO

from mcap.writer import CompressionType

from logs import channels as ch
from logs.mcap_fast import FastWriter
from sim.rotation import wrap_pi
from sim.sensors import GpsFix
from vfc import __version__
from vfc.control import fastpath
from vfc.mission.items import Mission
from vfc.tracking import cross_track_error
from vfc.types import Event

log = logging.getLogger("vfc.logs")

DEFAULT_LOG_DIR = "vfc-logs"
DEFAULT_RATE = 20.0     # Hz of simulated time for the numeric channels (benchmarks/bench_stack.py: cost)
FLUSH_PERIOD = 1.0      # s of simulated time between forced chunk flushes
TF_RATE = 5.0
SLOW_RATE = 10.0        # Hz of simulated time for /vehicle/sensors and /vehicle/status
GPS_RATE = 5.0


_TF_JSON = ('{{"timestamp":{{"sec":{},"nsec":{}}},"parent_frame_id":"world","child_frame_id":"base_link",'
            '"translation":{{"x":{!r},"y":{!r},"z":{!r}}},"rotation":{{"x":{!r},"y":{!r},"z":{!r},"w":{!r}}}}}')
_GPS_JSON = ('{{"timestamp":{{"sec":{0},"nsec":{1}}},"frame_id":"gps","latitude":{2!r},"longitude":{3!r},'
             '"altitude":{4!r},"position_covariance":[{5!r},0,0,0,{5!r},0,0,0,{6!r}],"position_covariance_type":2}}')


_STATE_PACK = ch.STATE.packer.pack


def state_message(sim) -> bytes:
    """The ``/vehicle/state`` message (``channels.STATE``) of the simulation as it is now: what the log
    writes and what a re-simulation compares with it, byte for byte."""
    q = sim.quad
    s, e = q.state, q.euler
    sf, wind = q.specific_force, q.wind
    return _STATE_PACK(sim.time, s[0], s[1], s[2], s[3], s[4], s[5], e[0], e[1], e[2], s[10], s[11], s[12],
                       s[6], s[7], s[8], s[9], sf[0], sf[1], sf[2], wind[0], wind[1], wind[2],
                       float(q.on_ground), float(q.crashed))


def frame_ids(data: bytes) -> tuple[int, int, int]:
    """(message id, system id, component id) from the header of a MAVLink 2 (0xFD) or 1 (0xFE) frame.

    pymavlink reports a message of an id its dialect does not know with id -2 and system 0: the log keeps
    what the frame says."""
    if data[:1] == b"\xfd" and len(data) >= 10:
        return int.from_bytes(data[7:10], "little"), data[5], data[6]
    if data[:1] == b"\xfe" and len(data) >= 6:
        return data[5], data[3], data[4]
    return 0, 0, 0


def log_file_name(airframe: str, sysid: int, when: float | None = None) -> str:
    """``<UTC time>_<airframe>_sys<id>.mcap``: names sort by time."""
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(time.time() if when is None else when))
    return f"{stamp}_{airframe}_sys{sysid}.mcap"


def _open_new(path: Path) -> BinaryIO:
    """Open ``path`` for writing, never over an existing log: ``<stem>_2.mcap``, ``_3``... when it exists (a
    vehicle rebooted within the same second of wall time would otherwise overwrite its first log)."""
    candidate, n = path, 1
    while True:
        try:
            return open(candidate, "xb")
        except FileExistsError:
            n += 1
            candidate = path.with_name(f"{path.stem}_{n}{path.suffix}")


class FlightLogger:
    """Writes the MCAP log of one simulated vehicle (see the module docstring).

    Args:
        path: the file to write (its directory is created; an existing file is never overwritten: the log
            goes to ``<stem>_2.mcap`` and so on, and ``path`` says where).
        sim: the ``vfc.sitl.Simulation`` to record.
        run: what rebuilds the run (airframe, home, seed, command line...), stored as metadata ``run``.
        rate: numeric channels' rate [Hz of simulated time]; must divide the controller rate.
        compression: chunk compression ("zstd", "lz4" or "none").
    """

    def __init__(self, path: str | os.PathLike[str], sim, run: dict[str, object], rate: float = DEFAULT_RATE,
                 compression: str = "lz4") -> None:
        self.path = Path(path)
        self.sim = sim
        self.error: str | None = None
        self.counts: dict[str, int] = {}
        self._time_base = time.time_ns()
        self._numeric_rate = rate
        self._mission: Mission | None = None
        self._missions = 0
        self._channel: dict[str, int] = {}
        self._packers = {c.topic: c.packer.pack for c in ch.NUMERIC_CHANNELS}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = _open_new(self.path)
        self.path = Path(self._file.name)
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression]
        self._writer = FastWriter(self._file, compression=comp, chunk_size=1 << 20)
        self._writer.start(profile="", library=f"vfc {__version__}")
        self._register()
        self._metadata(run)
        self._flush()
        # Scheduled on the simulation's own tick clock: nothing runs on the ticks that log nothing.
        add = sim.scheduler.add
        self._tasks = [add("log.numeric", self._numeric_rate, self._numeric_task),
                       add("log.slow", SLOW_RATE, lambda _tick: self._slow(self.sim)),
                       add("log.tf", TF_RATE, self._tf_task), add("log.gps", GPS_RATE, self._gps_task),
                       add("log.flush", 1.0 / FLUSH_PERIOD, lambda _tick: self._flush())]
        sim.fc.listeners.append(self._on_event)
        self._unsubscribe = sim.params.on_change(self._on_param)

    # --- setup -------------------------------------------------------------------------------------------
    def _register(self) -> None:
        w = self._writer
        for c in ch.NUMERIC_CHANNELS:
            sid = w.register_schema(c.schema_name, "ros1msg", c.schema_text)
            self._channel[c.topic] = w.register_channel(c.topic, "ros1", sid, {"fields": ",".join(c.fields)})
        sid = w.register_schema(ch.MAVLINK_SCHEMA_NAME, "ros1msg", ch.MAVLINK_SCHEMA)
        for topic in ch.MAVLINK_TOPICS:
            self._channel[topic] = w.register_channel(topic, "ros1", sid)
        sid = w.register_schema(ch.PARAM_SCHEMA_NAME, "ros1msg", ch.PARAM_SCHEMA)
        self._channel[ch.PARAM_TOPIC] = w.register_channel(ch.PARAM_TOPIC, "ros1", sid)
        sid = w.register_schema(ch.LINK_SCHEMA_NAME, "ros1msg", ch.LINK_SCHEMA)
        self._channel[ch.LINK_TOPIC] = w.register_channel(ch.LINK_TOPIC, "ros1", sid)
        for topic, name in ch.JSON_CHANNELS.items():
            sid = w.register_schema(name, "jsonschema", ch.schema_bytes(name))
            self._channel[topic] = w.register_channel(topic, "json", sid)

    def _metadata(self, run: dict[str, object]) -> None:
        sim = self.sim
        meta_run = {k: json.dumps(v) for k, v in run.items()}
        meta_run.update({
            "vfc_version": __version__, "python": platform.python_version(), "physics_backend": sim.quad.backend,
            "attitude_backend": "c" if fastpath.available() and sim.fc.use_fastpath else "python",
            "time_base_ns": str(self._time_base), "command_line": json.dumps(sys.argv),
            "log_rate_hz": str(self._numeric_rate),
            "log_slow_rate_hz": str(SLOW_RATE),
        })
        w = self._writer
        w.add_metadata("run", meta_run)
        w.add_metadata("airframe", {k: json.dumps(v) for k, v in asdict(sim.airframe).items()})
        w.add_metadata("params", {name: repr(value) for name, value in sim.params.snapshot().items()})
        lat, lon, alt = sim.fc.home_geo
        w.add_metadata("home", {"lat": repr(lat), "lon": repr(lon), "alt": repr(alt)})
        w.add_metadata("channels", {c.topic: c.doc for c in ch.NUMERIC_CHANNELS})

    # --- writing -----------------------------------------------------------------------------------------
    def _ns(self, t: float) -> int:
        return self._time_base + round(t * 1e9)

    def _write(self, topic: str, t: float, data: bytes) -> None:
        if self.error is not None:
            return
        ns = self._ns(t)
        try:
            self._writer.add_message(self._channel[topic], ns, data, ns)
        except OSError as err:
            self._fail(err)
            return
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def _write_json(self, topic: str, t: float, obj: dict) -> None:
        self._write(topic, t, json.dumps(obj, separators=(",", ":")).encode())

    def _fail(self, err: OSError) -> None:
        self.error = f"{self.path}: {err.strerror or err}"
        log.error("logging stopped: %s (the flight goes on)", self.error)

    def _flush(self) -> None:
        """Close the open chunk and push it to the disk (everything so far survives a kill)."""
        if self.error is not None:
            return
        try:
            finalize = getattr(self._writer, "_Writer__finalize_chunk", None)
            if finalize is not None:
                finalize()
            self._file.flush()
        except OSError as err:
            self._fail(err)

    def _stamp(self, t: float) -> dict[str, int]:
        ns = self._ns(t)
        return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}

    def _numeric_task(self, _tick: int) -> None:
        sim = self.sim
        if sim.fc.mission is not self._mission:
            self._mission = sim.fc.mission
            self.record_mission(sim.fc.mission, sim.time)
        self._numeric(sim)

    def _tf_task(self, _tick: int) -> None:
        self._tf(self.sim)

    def _gps_task(self, _tick: int) -> None:
        if self.sim.last_gps is not None:
            self._gps(self.sim)

    def _emit(self, t: float, messages: list[tuple[str, bytes]]) -> None:
        """Write one tick's messages with one timestamp and one error guard (the per-message cost is the
        budget's: see the module docstring)."""
        if self.error is not None:
            return
        ns = self._time_base + round(t * 1e9)
        add, chan, counts = self._writer.add_message, self._channel, self.counts
        try:
            for topic, data in messages:
                add(chan[topic], ns, data, ns)
                counts[topic] = counts.get(topic, 0) + 1
        except OSError as err:
            self._fail(err)

    def _numeric(self, sim) -> None:
        """The fast numeric channels: state, estimate, setpoint, motors."""
        t = sim.time
        q, fc, est = sim.quad, sim.fc, sim.estimate
        pk = self._packers
        s = q.state
        e = q.euler
        p, v, a, ee, r = est.pos, est.vel, est.acc, est.euler, est.rates
        ref, tg = fc.guidance.ref, fc.target
        c, w = fc.rotor_commands, q.rotor_speeds
        self._emit(t, [
            ("/vehicle/state", state_message(sim)),
            ("/vehicle/estimate", pk["/vehicle/estimate"](
                t, p[0], p[1], p[2], v[0], v[1], v[2], a[0], a[1], a[2], ee[0], ee[1], ee[2], r[0], r[1], r[2],
                float(est.attitude_ok), float(est.altitude_ok), float(est.position_ok),
                p[0] - s[0], p[1] - s[1], p[2] - s[2], v[0] - s[3], v[1] - s[4], v[2] - s[5],
                wrap_pi(ee[0] - e[0]), wrap_pi(ee[1] - e[1]), wrap_pi(ee[2] - e[2]))),
            ("/vehicle/setpoint", pk["/vehicle/setpoint"](
                t, ref.pos[0], ref.pos[1], ref.pos[2], ref.vel[0], ref.vel[1], ref.vel[2], ref.acc[0], ref.acc[1],
                ref.acc[2], tg.roll, tg.pitch, tg.yaw, tg.yaw_rate, tg.thrust)),
            ("/vehicle/motors", pk["/vehicle/motors"](t, c[0], c[1], c[2], c[3], w[0], w[1], w[2], w[3])),
        ])

    def _slow(self, sim) -> None:
        """The slow numeric channels: sensors (their latest samples) and status."""
        t = sim.time
        q, fc, est = sim.quad, sim.fc, sim.estimate
        pk = self._packers
        imu, baro, gps, mag = sim.last_imu, sim.last_baro, sim.last_gps, sim.last_mag
        nan = math.nan
        g = imu.gyro if imu is not None else (nan, nan, nan)
        ac = imu.accel if imu is not None else (nan, nan, nan)
        bp, ba = (baro.pressure, baro.altitude) if baro is not None else (nan, nan)
        if gps is not None:
            gv = gps.velocity
            gps_vals = (float(gps.fix_type), gps.lat_deg, gps.lon_deg, gps.alt_m, gv[0], gv[1], gv[2])
        else:
            gps_vals = (float(GpsFix.NO_GPS), nan, nan, nan, nan, nan, nan)
        m = mag.field_gauss if mag is not None else (nan, nan, nan)
        volt, cur, mah, rem = fc.battery
        bits = 0
        for name in fc.failsafes:
            bits |= ch.FAILSAFE_BITS.get(name, 0)
        runner = fc.mission_runner
        target = runner._target
        self._emit(t, [
            ("/vehicle/sensors", pk["/vehicle/sensors"](
                t, g[0], g[1], g[2], ac[0], ac[1], ac[2], bp, ba, *gps_vals, m[0], m[1], m[2],
                mag.heading if mag is not None else nan)),
            ("/vehicle/status", pk["/vehicle/status"](
                t, float(ch.MODES.index(fc.mode)), float(fc.armed), float(ch.LANDED_STATES.index(fc.landed_state)),
                volt, cur, rem, mah, float(runner.current), float(len(fc.mission.items)), float(bits),
                float(fc.gps_fix), float(q.crashed), cross_track_error(fc),
                math.dist(est.pos, target) if target is not None else 0.0)),
        ])

    def _tf(self, sim) -> None:
        s, t = sim.quad.state, sim.time
        ns = self._ns(t)
        # foxglove.FrameTransform as JSON, formatted directly (json.dumps costs four times as much).
        self._write("/tf", t, _TF_JSON.format(ns // 1_000_000_000, ns % 1_000_000_000, s[0], s[1], s[2], s[7], s[8],
                                              s[9], s[6]).encode())

    def _gps(self, sim) -> None:
        g, t = sim.last_gps, sim.time
        if not math.isfinite(g.lat_deg):
            return
        var_h, var_v = g.eph * g.eph, g.epv * g.epv
        ns = self._ns(t)
        self._write("/vehicle/gps", t, _GPS_JSON.format(ns // 1_000_000_000, ns % 1_000_000_000, g.lat_deg, g.lon_deg,
                                                        g.alt_m, var_h, var_v).encode())

    def _on_event(self, ev: Event) -> None:
        # Stamped when the simulation is: an event raised by a MAVLink command the bridge handles after a tick
        # carries the controller's last tick time, one tick before the frame that caused it (logged at the
        # simulation's time); stamping it at the later of the two keeps cause before effect and the file in
        # log-time order (mcap doctor --strict-message-order).
        t = max(ev.time, self.sim.time)
        self._write_json("/events", t, {
            "timestamp": self._stamp(t), "level": ch.LOG_LEVEL.get(int(ev.severity), 2), "message": ev.text,
            "name": ch.EVENT_PROCESS, "file": "", "line": 0})
        self._write_json("/vehicle/events", t, {
            "t": t, "severity": int(ev.severity), "kind": ev.kind, "item": ev.index if ev.index >= 0 else None,
            "mission_current": self.sim.fc.mission_runner.current, "text": ev.text})
        if ev.kind == "mode":
            self._flush()   # a mode change is a moment a user will look for: on disk at once

    def _on_param(self, name: str, old: float, new: float) -> None:
        t = self.sim.time
        self._write(ch.PARAM_TOPIC, t, ch.pack_param_change(t, name, float(old), float(new)))

    def record_mission(self, mission: Mission, t: float) -> None:
        """The mission as uploaded: a ``/mission`` message and a QGC WPL 110 attachment."""
        items = [[it.command, it.frame, it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z,
                  int(it.autocontinue)] for it in mission.items]
        # Strict JSON: a parameter the file left empty (QGC's null yaw, NaN inside) is null, never a bare NaN.
        items = [[v if not isinstance(v, float) or math.isfinite(v) else None for v in row] for row in items]
        body = {"t": t, "items": items, "home": list(mission.home) if mission.home else []}
        self._write("/mission", t, json.dumps(body, allow_nan=False).encode())
        if self.error is None:
            lines = ["QGC WPL 110"]
            home = mission.home or self.sim.fc.home_geo
            lines.append(f"0\t0\t0\t16\t0\t0\t0\t0\t{home[0]:.8f}\t{home[1]:.8f}\t{home[2]:.3f}\t1")
            for i, it in enumerate(mission.items, start=1):
                p1 = it.param1 + 1 if it.command == 177 else it.param1   # DO_JUMP targets a WPL seq
                lines.append("\t".join(str(v) for v in (i, 0, it.frame, it.command, p1, it.param2, it.param3,
                                                       it.param4, repr(it.x), repr(it.y), repr(it.z),
                                                       int(it.autocontinue))))
            try:
                ns = self._ns(t)
                self._missions += 1
                self._writer.add_attachment(ns, ns, f"mission_{self._missions}.waypoints", "text/plain",
                                            ("\n".join(lines) + "\n").encode())
            except OSError as err:
                self._fail(err)

    def link_state(self, gcs_lost: bool) -> None:
        """The bridge declared the ground-station link lost (True) or back (False) at this tick."""
        t = self.sim.time
        self._write(ch.LINK_TOPIC, t, struct.pack("<dd", t, float(gcs_lost)))

    def mavlink(self, direction: str, link: int, peer: str, msg, data: bytes, wall_time: float) -> None:
        """One MAVLink message in (``"in"``) or out (``"out"``), with its wire bytes."""
        topic = "/mavlink/in" if direction == "in" else "/mavlink/out"
        t = self.sim.time
        msgid, sysid, compid = msg.get_msgId(), msg.get_srcSystem(), msg.get_srcComponent()
        if msgid < 0:   # a message id the dialect does not know (pymavlink's MAVLink_unknown): from the frame
            msgid, sysid, compid = frame_ids(data)
        self._write(topic, t, ch.pack_mavlink_frame(msg.get_type(), msgid, sysid, compid, link, peer, wall_time,
                                                    data))

    def close(self) -> None:
        """Write the summary and close the file (idempotent)."""
        if self._file.closed:
            return
        self._unsubscribe()
        for task in self._tasks:
            self.sim.scheduler.remove(task)
        if self._on_event in self.sim.fc.listeners:
            self.sim.fc.listeners.remove(self._on_event)
        try:
            if self.error is None:
                self._writer.finish()
        except OSError as err:
            self._fail(err)
        finally:
            self._file.close()
