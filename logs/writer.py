"""``FlightLogger``: one MCAP file per run, written while the vehicle flies.

It observes one ``vfc.vehicle.Vehicle`` (its per-tick snapshot, truth included, its events, its parameter
registry) and the MAVLink bridge's traffic; nothing in ``sim`` or ``vfc`` knows it exists. Cost control (the log may
take at most a tenth of a run's time at ``--speedup max``): the numeric channels are pre-packed ``float64``
ROS 1 messages (state, estimate, setpoint and motors: their four MCAP records in one ``struct.pack``,
``logs.mcap_fast.PackedRecords``; sensors and status one pack each, added to the chunk by
``logs.mcap_fast.FastWriter`` in one more) written at ``rate`` Hz of simulated time (state, estimate,
setpoint, motors: 20 Hz by default) or 10 Hz (sensors, status), rates chosen by measurement (see
BENCHMARKS.md; the controller runs at 400); ``/tf`` and ``/vehicle/gps`` at 5 Hz as Foxglove JSON; MAVLink
frames as they cross the wire; events and parameter changes as they happen. The logger's writes are tasks on
the vehicle's own tick clock (``Vehicle.add_task``), so the ticks that log nothing cost nothing.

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
from pathlib import Path
from typing import BinaryIO

from mcap.writer import CompressionType

from logs import channels as ch
from logs.mcap_fast import FastWriter, PackedRecords
from sim.rotation import wrap_pi
from vfc import __version__
from vfc.mission.items import Mission
from vfc.snapshot import VehicleSnapshot
from vfc.types import Event
from vfc.vehicle import Vehicle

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


NO_GPS_FIX = 0.0   # GPS_FIX_TYPE_NO_GPS: /vehicle/sensors before the first GPS sample


def state_values(snap: VehicleSnapshot) -> tuple[float, ...]:
    """The fields of the ``/vehicle/state`` message (``channels.STATE``) of a snapshot's true state."""
    q = snap.truth
    if q is None:
        raise ValueError("no true state: this vehicle's harness gives none")
    p, v, e, r, qt = q.position, q.velocity, q.euler, q.body_rates, q.quaternion
    sf, wind = q.specific_force, q.wind
    return (snap.time, p[0], p[1], p[2], v[0], v[1], v[2], e[0], e[1], e[2], r[0], r[1], r[2],
            qt[0], qt[1], qt[2], qt[3], sf[0], sf[1], sf[2], wind[0], wind[1], wind[2],
            float(q.on_ground), float(q.crashed))


def state_message(snap: VehicleSnapshot) -> bytes:
    """The ``/vehicle/state`` message of a snapshot's true state: what the log writes and what a
    re-simulation compares with it, byte for byte."""
    return _STATE_PACK(*state_values(snap))


def frame_ids(data: bytes) -> tuple[int, int, int]:
    """(message id, system id, component id) from the header of a MAVLink 2 (0xFD) or 1 (0xFE) frame.

    The log keeps what the frame says (pymavlink reports a message of an id its dialect does not know with id
    -2 and system 0)."""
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
        vehicle: the ``vfc.vehicle.Vehicle`` to record (its snapshot's true state fills ``/vehicle/state``
            and ``/tf``; a vehicle without one has neither).
        run: what rebuilds the run (airframe, home, seed, command line...), stored as metadata ``run``.
        rate: numeric channels' rate [Hz of simulated time]; must divide the controller rate.
        compression: chunk compression ("zstd", "lz4" or "none").
    """

    def __init__(self, path: str | os.PathLike[str], vehicle: Vehicle, run: dict[str, object],
                 rate: float = DEFAULT_RATE,
                 compression: str = "lz4") -> None:
        self.path = Path(path)
        self.vehicle = vehicle
        self.error: str | None = None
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
        cid = self._channel
        fast = [(cid[c.topic], c.packer) for c in (ch.STATE, ch.ESTIMATE, ch.SETPOINT, ch.MOTORS)]
        self._fast_records = (PackedRecords(fast), PackedRecords(fast[1:]))   # with a true state, without
        self._metadata(run)
        self._flush()
        # Scheduled on the vehicle's own tick clock: nothing runs on the ticks that log nothing.
        add = vehicle.add_task
        self._tasks = [add("log.numeric", self._numeric_rate, self._numeric_task),
                       add("log.slow", SLOW_RATE, lambda _tick: self._slow(vehicle.snapshot())),
                       add("log.tf", TF_RATE, self._tf_task), add("log.gps", GPS_RATE, self._gps_task),
                       add("log.flush", 1.0 / FLUSH_PERIOD, lambda _tick: self._flush())]
        vehicle.add_listener(self._on_event)
        self._unsubscribe = vehicle.params.on_change(self._on_param)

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
        vehicle = self.vehicle
        facts = vehicle.describe()
        meta_run = {k: json.dumps(v) for k, v in run.items()}
        meta_run.update({
            "vfc_version": __version__, "python": platform.python_version(),
            "physics_backend": str(facts.get("physics_backend", "none")),
            "attitude_backend": str(facts["attitude_backend"]),
            "time_base_ns": str(self._time_base), "command_line": json.dumps(sys.argv),
            "log_rate_hz": str(self._numeric_rate),
            "log_slow_rate_hz": str(SLOW_RATE),
        })
        w = self._writer
        w.add_metadata("run", meta_run)
        airframe = facts.get("airframe", {})
        assert isinstance(airframe, dict)
        w.add_metadata("airframe", {k: json.dumps(v) for k, v in airframe.items()})
        w.add_metadata("params", {name: repr(value) for name, value in vehicle.params.snapshot().items()})
        lat, lon, alt = vehicle.snapshot().home
        w.add_metadata("home", {"lat": repr(lat), "lon": repr(lon), "alt": repr(alt)})
        w.add_metadata("channels", {c.topic: c.doc for c in ch.NUMERIC_CHANNELS})

    # --- writing -----------------------------------------------------------------------------------------
    def _ns(self, t: float) -> int:
        return self._time_base + round(t * 1e9)

    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far, per topic (the topics with any)."""
        by_id = self._writer.message_counts()
        return {topic: by_id[cid] for topic, cid in self._channel.items() if by_id.get(cid)}

    def _write(self, topic: str, t: float, data: bytes) -> None:
        if self.error is not None:
            return
        ns = self._ns(t)
        try:
            self._writer.add_messages(((self._channel[topic], data),), ns)
        except OSError as err:
            self._fail(err)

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
        vehicle = self.vehicle
        snap = vehicle.snapshot()
        if vehicle.mission is not self._mission:
            self._mission = vehicle.mission
            self.record_mission(vehicle.mission, snap.time)
        self._numeric(snap)

    def _tf_task(self, _tick: int) -> None:
        snap = self.vehicle.snapshot()
        if snap.truth is not None:
            self._tf(snap)

    def _gps_task(self, _tick: int) -> None:
        snap = self.vehicle.snapshot()
        if snap.sensors.gps is not None:
            self._gps(snap)

    def _emit(self, t: float, messages: list[tuple[int, bytes]]) -> None:
        """Write one tick's messages (channel id, data) with one timestamp and one error guard (the per-message
        cost is the budget's: see the module docstring)."""
        if self.error is not None:
            return
        try:
            self._writer.add_messages(messages, self._time_base + round(t * 1e9))
        except OSError as err:
            self._fail(err)

    def _numeric(self, snap: VehicleSnapshot) -> None:
        """The fast numeric channels: state (with a true state), estimate, setpoint, motors, packed as their
        records in one go (``_fast_records``)."""
        if self.error is not None:
            return
        t = snap.time
        q = snap.truth
        nan = math.nan
        tp, tv, e, w = (q.position, q.velocity, q.euler, q.rotor_speeds) if q is not None else \
            ((nan,) * 3, (nan,) * 3, (nan,) * 3, (nan,) * 4)
        p, v, a, ee, r = snap.position, snap.velocity, snap.acceleration, snap.euler, snap.rates
        rp, rv, ra, tg = snap.target_position, snap.target_velocity, snap.target_acceleration, snap.target_euler
        c = snap.rotor_commands
        estimate = (t, p[0], p[1], p[2], v[0], v[1], v[2], a[0], a[1], a[2], ee[0], ee[1], ee[2], r[0], r[1], r[2],
                    float(snap.attitude_ok), float(snap.altitude_ok), float(snap.position_ok),
                    p[0] - tp[0], p[1] - tp[1], p[2] - tp[2], v[0] - tv[0], v[1] - tv[1], v[2] - tv[2],
                    wrap_pi(ee[0] - e[0]), wrap_pi(ee[1] - e[1]), wrap_pi(ee[2] - e[2]))
        setpoint = (t, rp[0], rp[1], rp[2], rv[0], rv[1], rv[2], ra[0], ra[1], ra[2], tg[0], tg[1], tg[2],
                    snap.target_yaw_rate, snap.target_thrust)
        motors = (t, c[0], c[1], c[2], c[3], w[0], w[1], w[2], w[3])
        ns = self._time_base + round(t * 1e9)
        with_state, without_state = self._fast_records
        try:
            if q is not None:
                self._writer.add_records(with_state, ns, with_state.pack(ns, state_values(snap), estimate, setpoint,
                                                                         motors))
            else:
                self._writer.add_records(without_state, ns, without_state.pack(ns, estimate, setpoint, motors))
        except OSError as err:
            self._fail(err)

    def _slow(self, snap: VehicleSnapshot) -> None:
        """The slow numeric channels: sensors (their latest samples) and status."""
        t = snap.time
        pk, cid = self._packers, self._channel
        sn = snap.sensors
        imu, baro, gps, mag = sn.imu, sn.baro, sn.gps, sn.mag
        nan = math.nan
        g = imu.gyro if imu is not None else (nan, nan, nan)
        ac = imu.accel if imu is not None else (nan, nan, nan)
        bp, ba = (baro.pressure, baro.altitude) if baro is not None else (nan, nan)
        if gps is not None:
            gv = gps.velocity
            gps_vals = (float(gps.fix_type), gps.lat_deg, gps.lon_deg, gps.alt_m, gv[0], gv[1], gv[2])
        else:
            gps_vals = (NO_GPS_FIX, nan, nan, nan, nan, nan, nan)
        m = mag.field_gauss if mag is not None else (nan, nan, nan)
        bits = 0
        for name in snap.failsafes:
            bits |= ch.FAILSAFE_BITS.get(name, 0)
        crashed = snap.truth.crashed if snap.truth is not None else snap.crashed
        self._emit(t, [
            (cid["/vehicle/sensors"], pk["/vehicle/sensors"](
                t, g[0], g[1], g[2], ac[0], ac[1], ac[2], bp, ba, *gps_vals, m[0], m[1], m[2],
                mag.heading if mag is not None else nan)),
            (cid["/vehicle/status"], pk["/vehicle/status"](
                t, float(ch.MODES.index(snap.mode)), float(snap.armed),
                float(ch.LANDED_STATES.index(snap.landed_state)), snap.battery_voltage, snap.battery_current,
                snap.battery_remaining, snap.battery_consumed_mah, float(snap.mission_current),
                float(snap.mission_count), float(bits), float(snap.gps_fix), float(crashed), snap.xtrack_error,
                snap.wp_distance)),
        ])

    def _tf(self, snap: VehicleSnapshot) -> None:
        assert snap.truth is not None
        p, q, t = snap.truth.position, snap.truth.quaternion, snap.time
        ns = self._ns(t)
        # foxglove.FrameTransform as JSON, formatted directly (json.dumps costs four times as much).
        self._write("/tf", t, _TF_JSON.format(ns // 1_000_000_000, ns % 1_000_000_000, p[0], p[1], p[2], q[1], q[2],
                                              q[3], q[0]).encode())

    def _gps(self, snap: VehicleSnapshot) -> None:
        g, t = snap.sensors.gps, snap.time
        assert g is not None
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
        t = max(ev.time, self.vehicle.time)
        self._write_json("/events", t, {
            "timestamp": self._stamp(t), "level": ch.LOG_LEVEL.get(int(ev.severity), 2), "message": ev.text,
            "name": ch.EVENT_PROCESS, "file": "", "line": 0})
        self._write_json("/vehicle/events", t, {
            "t": t, "severity": int(ev.severity), "kind": ev.kind, "item": ev.index if ev.index >= 0 else None,
            "mission_current": self.vehicle.snapshot().mission_current, "text": ev.text})
        if ev.kind == "mode":
            self._flush()   # a mode change is a moment a user will look for: on disk at once

    def _on_param(self, name: str, old: float, new: float) -> None:
        t = self.vehicle.time
        self._write(ch.PARAM_TOPIC, t, ch.pack_param_change(t, name, float(old), float(new)))

    def record_mission(self, mission: Mission, t: float) -> None:
        """The mission as uploaded: a ``/mission`` message and a QGC WPL 110 attachment."""
        rows = [[it.command, it.frame, it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z,
                 int(it.autocontinue)] for it in mission.items]
        # Strict JSON: a parameter the file left empty (QGC's null yaw, NaN inside) is null, never a bare NaN.
        items = [[v if not isinstance(v, float) or math.isfinite(v) else None for v in row] for row in rows]
        body = {"t": t, "items": items, "home": list(mission.home) if mission.home else []}
        self._write("/mission", t, json.dumps(body, allow_nan=False).encode())
        if self.error is None:
            lines = ["QGC WPL 110"]
            home = mission.home or self.vehicle.snapshot().home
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
        t = self.vehicle.time
        self._write(ch.LINK_TOPIC, t, struct.pack("<dd", t, float(gcs_lost)))

    def mavlink(self, direction: str, link: int, peer: str, msg, data: bytes, wall_time: float) -> None:
        """One MAVLink message in (``"in"``) or out (``"out"``), with its wire bytes."""
        topic = "/mavlink/in" if direction == "in" else "/mavlink/out"
        t = self.vehicle.time
        # The ids as the frame says (a frame the bridge packed itself leaves the message object unpacked:
        # mavlink_bridge.framing), also for an id the dialect does not know (pymavlink's MAVLink_unknown).
        msgid, sysid, compid = frame_ids(data)
        self._write(topic, t, ch.pack_mavlink_frame(msg.get_type(), msgid, sysid, compid, link, peer, wall_time,
                                                    data))

    def close(self) -> None:
        """Write the summary and close the file (idempotent)."""
        if self._file.closed:
            return
        self._unsubscribe()
        for task in self._tasks:
            self.vehicle.remove_task(task)
        self.vehicle.remove_listener(self._on_event)
        try:
            if self.error is None:
                self._writer.finish()
        except OSError as err:
            self._fail(err)
        finally:
            self._file.close()
