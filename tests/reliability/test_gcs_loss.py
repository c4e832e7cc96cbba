"""Lost ground station: the link to the only GCS is cut (proxy.py) while the vehicle flies in GUIDED, then in
AUTO, at ``--speedup 10`` and at ``--speedup 1``.

GIVEN ``vfc run`` with FS_GCS_TIMEOUT 3 s, a pymavlink ground station behind the impairment proxy (heartbeats
at 1 Hz, as QGroundControl and MAVSDK send them) and a passive observer on a second, direct link,
WHEN the proxy drops everything both ways,
THEN the configured failsafe fires FS_GCS_TIMEOUT of wall time after the last heartbeat that got through
(within 20 %, at both speedups): RTL with FS_GCS_ENABLE 1 (set: ArduCopter's default is 0), LAND with 5;
once the link is back (heartbeats heard again: "GCS Failsafe Cleared") the vehicle stays in RTL/LAND; only
an explicit mode change from the ground station gives it back control.
"""

from __future__ import annotations

import math
import time

import pytest
from proxy import CLEAN, CUT, ImpairmentProxy, RetryingGcs

pytestmark = [pytest.mark.protocol, pytest.mark.timeout(90)]

HOME = (-35.363261, 149.165230, 584.0)
FS_GCS_TIMEOUT = 3.0     # s of wall time
DELAY_TOL = 0.2          # relative: the measured delay is within 20 % of FS_GCS_TIMEOUT
HOLD = 2.0               # s of wall time the vehicle must keep its failsafe mode once heartbeats are back
TAKEOFF_ALT = 8.0        # m
RTL_LOITER_MS = 60_000   # RTL hovers 60 s over home: at 10x still in the air when the ground station is back
STABILIZE, AUTO, GUIDED, RTL, LAND = 0, 3, 4, 6, 9
MODE_NAMES = {AUTO: "AUTO", GUIDED: "GUIDED", RTL: "RTL", LAND: "LAND"}


def far_mission() -> list[tuple]:
    """Home, takeoff, a waypoint 400 m north (long enough to be still on its way at any failsafe), home."""
    lat, lon = HOME[0], HOME[1]
    north = lat + 400.0 / 111_320.0
    return [(0, 0, 16, 0, 1, 0.0, 0.0, 0.0, 0.0, round(lat * 1e7), round(lon * 1e7), HOME[2], 0),
            (1, 6, 22, 0, 1, 0.0, 0.0, 0.0, math.nan, 0, 0, TAKEOFF_ALT, 0),
            (2, 6, 16, 0, 1, 0.0, 2.0, 0.0, math.nan, round(north * 1e7), round(lon * 1e7), TAKEOFF_ALT, 0),
            (3, 6, 20, 0, 1, 0.0, 0.0, 0.0, 0.0, 0, 0, 0.0, 0)]


def _is_heartbeat(frame: bytes) -> bool:
    """Whether a datagram is a MAVLink 2 HEARTBEAT (message id 0 in header bytes 7-9) or a MAVLink 1 one."""
    if frame[:1] == b"\xfd":
        return len(frame) > 9 and frame[7:10] == b"\x00\x00\x00"
    return frame[:1] == b"\xfe" and len(frame) > 5 and frame[5] == 0


class Flight:
    """A vehicle, its ground station behind a proxy, and an observer; the steps the tests take."""

    def __init__(self, launch, mavlink_client, kit, speedup: float, fs_gcs_enable: int) -> None:
        self.kit = kit
        gcs_port, watcher_port = kit.free_udp_port(), kit.free_udp_port()
        self.proxy = ImpairmentProxy(gcs_port, seed=3)
        self.watcher = mavlink_client(watcher_port, heartbeat=False)
        self.vehicle = launch.start(
            speedup=speedup, params={"FS_GCS_TIMEOUT": FS_GCS_TIMEOUT, "FS_GCS_ENABLE": fs_gcs_enable,
                                     "RTL_LOIT_TIME": RTL_LOITER_MS},
            mavlink=[f"udpout:127.0.0.1:{self.proxy.port}", f"udpout:127.0.0.1:{watcher_port}"],
            args=["--home", "{},{},{}".format(*HOME), "--no-log"])
        self.client = mavlink_client(gcs_port)   # a ground station: a GCS HEARTBEAT every wall second
        self.sysid = self.vehicle.sysid
        self.gcs = RetryingGcs(self.client, self.sysid, timeout=0.5, retries=6)
        self.mav = self.client.mavlink
        kit.wait_until(lambda: self.client.last("HEARTBEAT", self.sysid), 15, "a HEARTBEAT",
                       self.vehicle.describe)

    def mode(self) -> int | None:
        """custom_mode of the latest HEARTBEAT the observer heard."""
        hb = self.watcher.last("HEARTBEAT", self.sysid)
        return None if hb is None else hb.custom_mode

    def texts(self, since: float) -> list[tuple[float, str]]:
        """(arrival wall time, text) of every STATUSTEXT the observer heard since ``since``."""
        return [(t, m.text) for t, m in self.watcher.received
                if t >= since and m.get_type() == "STATUSTEXT" and m.get_srcSystem() == self.sysid]

    def command(self, command: int, *params: float) -> None:
        """A command that must be ACCEPTED."""
        ack = self.gcs.command(command, *params)
        assert ack is not None and ack.result == self.mav.MAV_RESULT_ACCEPTED, \
            f"command {command} {params}: {ack and ack.result}"

    def set_mode(self, custom: int) -> None:
        """DO_SET_MODE, accepted, and seen in the observer's HEARTBEAT."""
        self.command(self.mav.MAV_CMD_DO_SET_MODE, self.mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom)
        self.kit.wait_until(lambda: self.mode() == custom, 5, f"mode {MODE_NAMES.get(custom, custom)}",
                            self.vehicle.describe)

    def take_off(self) -> None:
        """GUIDED, armed, climbing past 5 m."""
        self.kit.wait_until(lambda: (s := self.watcher.last("SYS_STATUS", self.sysid)) is not None
                            and s.onboard_control_sensors_health & self.mav.MAV_SYS_STATUS_PREARM_CHECK,
                            30, "the pre-arm checks to pass", self.vehicle.describe)
        self.set_mode(GUIDED)
        self.command(self.mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        self.command(self.mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, TAKEOFF_ALT)
        self.kit.wait_until(lambda: self.watcher.relative_alt(self.sysid) > 5.0, 30, "5 m",
                            self.vehicle.describe)

    def lose_gcs(self, failsafe_mode: int) -> float:
        """Cut the link both ways; wait for the failsafe; return its delay [s of wall time] after the last
        heartbeat the proxy let through. The mode must become ``failsafe_mode``.

        The last heartbeat is read once the failsafe has fired: one the proxy received before the cut may be
        passed on just after it (its thread forwards what it already holds; on a busy machine a heartbeat
        due at the cut often is), and the vehicle counts from that one."""
        time.sleep(1.1)   # a heartbeat just went through: the delay is measured from a fresh one
        cut = time.monotonic()
        self.proxy.set(uplink=CUT, downlink=CUT)

        def failsafe():
            return next((t for t, text in self.texts(cut) if text == "GCS Failsafe"), None)
        fired = self.kit.wait_until(failsafe, FS_GCS_TIMEOUT * 3, "the GCS failsafe", self.vehicle.describe)
        name = MODE_NAMES[failsafe_mode]
        self.kit.wait_until(lambda: any(text == f"Mode {name} (GCS Failsafe)" for _, text in self.texts(cut)),
                            5, f"Mode {name} (GCS Failsafe)", lambda: str(self.texts(cut)))
        self.kit.wait_until(lambda: self.mode() == failsafe_mode, 5, f"{name} in HEARTBEAT")
        last_heartbeat = max(t for t, frame in self.proxy.forwarded("up") if _is_heartbeat(frame))
        return fired - last_heartbeat

    def link_back_keeps(self, failsafe_mode: int) -> None:
        """Restore the link; once heartbeats are heard again the vehicle stays in ``failsafe_mode`` for
        HOLD seconds, without a mode change."""
        back = time.monotonic()
        self.proxy.set(uplink=CLEAN, downlink=CLEAN)
        self.kit.wait_until(lambda: any(text == "GCS Failsafe Cleared" for _, text in self.texts(back)),
                            FS_GCS_TIMEOUT, "GCS Failsafe Cleared (heartbeats back)",
                            lambda: str(self.texts(back)))
        held = time.monotonic()
        time.sleep(HOLD)
        changes = [text for _, text in self.texts(back) if text.startswith("Mode ")]
        assert not changes, f"mode changed once the ground station was back: {changes}"
        modes = {m.custom_mode for m in self.watcher.messages("HEARTBEAT", self.sysid, held)}
        assert modes == {failsafe_mode}, f"modes after the link came back: {modes}"


@pytest.mark.parametrize(("speedup", "fs_gcs_enable", "failsafe_mode"), [(10, 1, RTL), (1, 5, LAND)],
                         ids=["speedup10-RTL", "speedup1-LAND"])
def test_lost_ground_station(launch_vehicle, mavlink_client, protocol_kit, speedup, fs_gcs_enable,
                             failsafe_mode, record_property):
    """GUIDED, then AUTO: each time the cut link fires the failsafe FS_GCS_TIMEOUT (3 s) of wall time after
    the last heartbeat, within 20 %; the vehicle keeps the failsafe mode (RTL for FS_GCS_ENABLE 1, LAND for 5)
    once the heartbeats are back; an explicit DO_SET_MODE from the ground station then takes it back."""
    f = Flight(launch_vehicle, mavlink_client, protocol_kit, speedup, fs_gcs_enable)
    try:
        assert f.gcs.upload(far_mission()) == f.mav.MAV_MISSION_ACCEPTED
        f.take_off()
        delays = {}
        delays["GUIDED"] = f.lose_gcs(failsafe_mode)
        f.link_back_keeps(failsafe_mode)
        f.set_mode(GUIDED)          # the ground station takes control back: explicitly
        assert f.watcher.relative_alt(f.sysid) > 2.0, "landed before AUTO could be tried"
        f.set_mode(AUTO)
        delays["AUTO"] = f.lose_gcs(failsafe_mode)
        f.link_back_keeps(failsafe_mode)
        f.set_mode(GUIDED)
        record_property("failsafe_delays_s", {k: round(v, 3) for k, v in delays.items()})
        for mode, delay in delays.items():
            assert abs(delay - FS_GCS_TIMEOUT) <= DELAY_TOL * FS_GCS_TIMEOUT, \
                f"{mode}: failsafe {delay:.2f} s after the last heartbeat (FS_GCS_TIMEOUT {FS_GCS_TIMEOUT} s)"
        print(f"speedup {speedup}: failsafe delays {delays}")
    finally:
        f.proxy.close()
