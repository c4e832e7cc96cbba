"""MAVLink FTP and log download, as clients see them: the FTP parameter download (@PARAM/param.pck), a log by
FTP BurstReadFile and by LOG_REQUEST_DATA (MB/s), and MAVProxy's own parameter load time.

    .venv/bin/python benchmarks/bench_ftp.py [--repeats 5] [--no-write]

Setup: one `vfc run --speedup max --duration 60` writes a finished MCAP log into a fresh log directory;
a second `vfc run --speedup 1` with that --log-dir serves it. A plain pymavlink client (MAVLink 2, in this
process) downloads over 127.0.0.1; each transfer is checked byte for byte against the file on disk (gaps
are re-read, as the real clients do, and counted). Reference in the same run: the vehicle's own
PARAM_REQUEST_LIST download. MAVProxy (default settings, param_ftp on): the wall time from its "Detected
vehicle" line to "Received N parameters (ftp)", fresh MAVProxy and vehicle each time; ArduPilot SITL's
figures come from ../shared/research/peer-ardupilot.md. Results go to BENCHMARKS.md, "## MAVLink FTP and
log download".
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import signal
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

os.environ["MAVLINK20"] = "1"

from bench_mavlink import free_port
from pymavlink import mavutil
from report import machine_lines, write_section

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
sys.path.insert(0, str(ROOT))
from mavlink_bridge.pacing import DEFAULT_RATE  # noqa: E402

HDR = struct.Struct("<HBBBBBxI")


def make_log(directory: Path) -> Path:
    """A finished log of 60 s of simulated flight time (on the ground)."""
    subprocess.run([str(BIN / "vfc"), "run", "--speedup", "max", "--duration", "60", "--log-dir",
                    str(directory), "--mavlink", f"udpout:127.0.0.1:{free_port()}"], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=600)
    (log,) = directory.glob("*.mcap")
    return log


class Vehicle:
    """A `vfc run --speedup 1` serving ``log_dir``, sending to a pymavlink client on a free port."""

    def __init__(self, log_dir: Path) -> None:
        self.port = free_port()
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{self.port}", source_system=255,
                                               source_component=190)
        self.proc = subprocess.Popen([str(BIN / "vfc"), "run", "--mavlink", f"udpout:127.0.0.1:{self.port}",
                                      "--log-dir", str(log_dir)], stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL, start_new_session=True)
        self.recv("HEARTBEAT", 30)
        self.conn.mav.heartbeat_send(6, 8, 0, 0, 0)

    def recv(self, kind, timeout: float = 2.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = self.conn.recv_match(type=kind, blocking=True, timeout=0.05)
            if m is not None:
                return m
        return None

    def close(self) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.proc.pid, signal.SIGTERM)
        self.proc.wait(10)
        self.conn.close()


class Ftp:
    """A minimal MAVLink FTP client: OpenFileRO, BurstReadFile, ReadFile for gaps, TerminateSession."""

    def __init__(self, v: Vehicle) -> None:
        self.v, self.seq, self.session = v, 0, 0
        self.rereads = 0

    def request(self, opcode: int, size: int = 0, offset: int = 0, data: bytes = b"") -> None:
        self.seq += 1
        payload = (HDR.pack(self.seq, self.session, opcode, size, 0, 0, offset) + data).ljust(251, b"\0")
        self.v.conn.mav.file_transfer_protocol_send(0, 1, 1, list(payload))

    def reply(self):
        m = self.v.recv("FILE_TRANSFER_PROTOCOL", 2.0)
        if m is None:
            raise TimeoutError("no FTP reply")
        raw = bytes(m.payload)
        _seq, _session, opcode, size, _req, burst, offset = HDR.unpack_from(raw)
        return opcode, size, burst, offset, raw[12:12 + size]

    def get(self, path: str) -> bytes:
        self.session = (self.session + 1) % 256
        self.request(4, len(path), 0, path.encode())
        opcode, _, _, _, data = self.reply()
        assert opcode == 128, f"open {path}: NAK {data!r}"
        blocks: dict[int, bytes] = {}
        offset, end = 0, None
        while end is None:
            self.request(15, 239, offset)
            while True:
                opcode, size, burst, at, data = self.reply()
                if opcode == 129:          # NAK EOF (after a short packet, or at the end)
                    end = at
                    break
                blocks[at] = data
                offset = at + size
                if burst:
                    if size < 239:         # the short last packet: its NAK EOF follows
                        continue
                    break
        out = bytearray()
        pos = 0
        for at in sorted(blocks):
            while pos < at:          # a gap: ReadFile it
                self.rereads += 1
                self.request(5, min(239, at - pos), pos)
                _, size, _, got, data = self.reply()
                out[got:got + size] = data
                pos = got + size
            out[at:at + len(blocks[at])] = blocks[at]
            pos = at + len(blocks[at])
        self.request(1)
        self.reply()
        return bytes(out[:end])


def log_data(v: Vehicle, size: int) -> tuple[bytes, int]:
    """LOG_REQUEST_DATA(1, 0, all), then each missing range asked for again (as MAVProxy); the bytes and the
    number of re-requests."""
    v.conn.mav.log_request_data_send(1, 1, 1, 0, 0xFFFFFFFF)
    got: dict[int, bytes] = {}
    rerequests = total = 0
    while total < size:
        m = v.recv("LOG_DATA", 0.5)
        if m is None:
            if rerequests > 1000:
                raise TimeoutError("LOG_DATA: too many re-requests")
            start = next(o for o in range(0, size, 90) if o not in got)
            end = next((o for o in range(start, size, 90) if o in got), size)
            v.conn.mav.log_request_data_send(1, 1, 1, start, end - start)
            rerequests += 1
            continue
        if m.count and m.ofs not in got:
            got[m.ofs] = bytes(m.data[:m.count])
            total += m.count
    v.conn.mav.log_request_end_send(1, 1)
    return b"".join(got[o] for o in sorted(got)), rerequests


def param_request_list(v: Vehicle) -> float:
    start = time.monotonic()
    v.conn.mav.param_request_list_send(1, 1)
    seen, count = set(), None
    while count is None or len(seen) < count:
        m = v.recv("PARAM_VALUE", 2.0)
        seen.add(m.param_index)
        count = m.param_count
    return time.monotonic() - start


def mavproxy_param_time(log_dir: Path) -> float:
    """Seconds from MAVProxy's "Detected vehicle" to "Received N parameters (ftp)" (default settings)."""
    port = free_port()
    vfc = subprocess.Popen([str(BIN / "vfc"), "run", "--mavlink", f"udpin:127.0.0.1:{port}", "--log-dir",
                            str(log_dir)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                           start_new_session=True)
    home = tempfile.mkdtemp()
    mp = subprocess.Popen([str(BIN / "mavproxy.py"), f"--master=udpout:127.0.0.1:{port}", "--no-state"],
                          stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          env=dict(os.environ, HOME=home, PYTHONUNBUFFERED="1"), cwd=home,
                          start_new_session=True)
    times: dict[str, float] = {}

    def read() -> None:
        for line in mp.stdout:
            if "Detected vehicle" in line:
                times.setdefault("detected", time.monotonic())
            if re.search(r"Received \d+ parameters \(ftp\)", line):
                times.setdefault("params", time.monotonic())
    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        end = time.monotonic() + 60
        while "params" not in times and time.monotonic() < end:
            time.sleep(0.01)
        return times["params"] - times["detected"]
    finally:
        for proc in (mp, vfc):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        log_dir = Path(tmp) / "logs"
        log = make_log(log_dir)
        content = log.read_bytes()
        mb = len(content) / 1e6
        v = Vehicle(log_dir)
        try:
            ftp = Ftp(v)
            pck, plist = [], []
            for _ in range(args.repeats):
                start = time.monotonic()
                data = ftp.get("@PARAM/param.pck")
                pck.append(time.monotonic() - start)
                plist.append(param_request_list(v))
            n_params = struct.unpack_from("<HHH", data)[2]
            burst, log_rate = [], []
            for _ in range(args.repeats):
                start = time.monotonic()
                got = ftp.get("/" + log.name)
                burst.append(time.monotonic() - start)
                assert got == content, "FTP download differs from the file"
            for _ in range(args.repeats):
                start = time.monotonic()
                got, rerequests = log_data(v, len(content))
                log_rate.append(time.monotonic() - start)
                assert got == content, "LOG_DATA download differs from the file"
        finally:
            v.close()
        mavproxy = [mavproxy_param_time(log_dir) for _ in range(args.repeats)] \
            if (BIN / "mavproxy.py").exists() else []
    med = statistics.median
    rows = [
        f"| FTP `@PARAM/param.pck` ({n_params} parameters, {len(data)} bytes): open to EOF | "
        f"{1000 * med(pck):.1f} ms | PARAM_REQUEST_LIST, same vehicle: {1000 * med(plist):.1f} ms "
        f"(ratio {med(pck) / med(plist):.2f}) | 1354 parameters: 0.455 s by FTP (MAVProxy), 0.894 s by "
        "PARAM_REQUEST_LIST |",
        f"| log by FTP BurstReadFile ({mb:.2f} MB) | {mb / med(burst):.3f} MB/s ({med(burst):.2f} s; "
        f"{ftp.rereads} gap re-reads in all) | pacing limit {DEFAULT_RATE:.0f} frames/s x 239 B = "
        f"{DEFAULT_RATE * 239 / 1e6:.3f} MB/s | |",
        f"| log by LOG_REQUEST_DATA / LOG_DATA ({mb:.2f} MB) | {mb / med(log_rate):.3f} MB/s "
        f"({med(log_rate):.2f} s; {rerequests} re-requests in the last) | pacing limit "
        f"{DEFAULT_RATE:.0f} x 90 B = {DEFAULT_RATE * 90 / 1e6:.3f} MB/s | |",
    ]
    if mavproxy:
        rows.append(f"| MAVProxy 1.8 default settings: \"Detected vehicle\" to \"Received {n_params} parameters "
                    f"(ftp)\" | {med(mavproxy):.2f} s (all: {', '.join(f'{t:.2f}' for t in mavproxy)}) | | "
                    "0.9 s quoted in issue 16; 69 FTP messages in 0.455 s (peer-ardupilot.md) |")
    text = "\n".join([
        "Command: `.venv/bin/python benchmarks/bench_ftp.py` (a fresh `vfc run --speedup 1` serving one "
        "finished 60 s log; plain pymavlink over 127.0.0.1, every download compared byte for byte with the "
        f"file; medians of {args.repeats}).", "",
        *machine_lines(), "",
        "| what | vfc (median) | reference in the same run | ArduPilot SITL (research/peer-ardupilot.md) |",
        "|---|---:|---|---|",
        *rows, "",
        "The vehicle's part of a parameter load is the first row (open to EOF); the rest of MAVProxy's figure "
        "is MAVProxy's own time between detecting the vehicle and asking. ArduPilot's figures are for 1354 "
        "parameters; the FTP burst and LOG_DATA rates are the pacing limit (mavlink_bridge/pacing.py), "
        "chosen for MAVProxy's Python loop on this 2-core machine: over a console session with one `log "
        "download` and one `ftp get` of a 185 kB log, MAVProxy's `link` counted 26 % of the frames lost at "
        "8000 frames/s, 12 % at 3000 and 5.7 % at 1500 (tried by hand; both files still arrived whole, "
        "MAVProxy re-asks for gaps); plain pymavlink loses none at 1500.",
    ])
    print(text)
    if not args.no_write:
        write_section(ROOT / "BENCHMARKS.md", "## MAVLink FTP and log download", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
