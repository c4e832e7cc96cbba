"""Lossy links: a real pymavlink client talks to ``vfc run`` through the impairment proxy (proxy.py).

GIVEN a vehicle whose only ground station sits behind the proxy (seeded loss, duplication, reordering and
delay in both directions) and a client that retries as MAVSDK does (``RetryingGcs``),
WHEN it uploads and downloads a mission, sets parameters and sends a takeoff whose ACK is lost,
THEN at 20 % loss every transfer succeeds through the retries, with the list and values intact; at 100 % loss
it fails cleanly (a timeout, or the vehicle's MISSION_ACK OPERATION_CANCELLED) and the previous mission is
still there when the link comes back; a command retried with a rising confirmation is executed once.
"""

from __future__ import annotations

import math
import threading
import time

import pytest
from proxy import CLEAN, CUT, Impairment, ImpairmentProxy, RetryingGcs

pytestmark = [pytest.mark.protocol, pytest.mark.timeout(90)]

HOME = (-35.363261, 149.165230, 584.0)
HOME_ARG = "{},{},{}".format(*HOME)
LOSSY = Impairment(loss=0.2, duplicate=0.1, reorder=0.1, delay=0.002, jitter=0.004)
"""20 % loss, 10 % duplicated, 10 % held back 30 ms (overtaken), 2-6 ms of delay: each direction."""
MISSION = 0            # MAV_MISSION_TYPE_MISSION
ACCEPTED, CANCELLED = 0, 15   # MAV_MISSION_ACCEPTED, MAV_MISSION_OPERATION_CANCELLED
MISSION_TIMEOUT = 1.5 * (5 + 1)   # s: the vehicle's re-request timeout x (retries + 1) (mission_protocol.py)


def survey(legs: int, size_m: float, alt: float = 10.0) -> list[tuple]:
    """Home, takeoff, then ``legs`` back-and-forth legs of a ``size_m`` square lawnmower (two waypoints a
    leg) and back over home: MISSION_ITEM_INT field tuples, target ids left out."""
    lat, lon = HOME[0], HOME[1]
    d_lat = size_m / 111_320.0
    d_lon = d_lat / math.cos(math.radians(lat))
    corners = []
    for leg in range(legs):
        east = lon + d_lon * leg / max(1, legs - 1)
        ends = (lat, lat + d_lat) if leg % 2 == 0 else (lat + d_lat, lat)
        corners += [(ends[0], east), (ends[1], east)]
    items = [(0, 0, 16, 0, 1, 0.0, 0.0, 0.0, 0.0, round(lat * 1e7), round(lon * 1e7), HOME[2], MISSION),
             (1, 6, 22, 0, 1, 0.0, 0.0, 0.0, math.nan, 0, 0, alt, MISSION)]
    for la, lo in [*corners, (lat, lon)]:
        items.append((len(items), 6, 16, 0, 1, 0.0, 2.0, 0.0, math.nan, round(la * 1e7), round(lo * 1e7), alt,
                      MISSION))
    return items


def same_items(sent: list[tuple], got: list) -> bool:
    """Whether a download is the upload, item for item (item 0, home, is the vehicle's own; NaN == NaN)."""
    if len(sent) != len(got):
        return False
    for s, g in zip(sent[1:], got[1:]):
        fields = (g.seq, g.frame, g.command, g.autocontinue, g.param1, g.param2, g.param3, g.param4, g.x, g.y,
                  g.z)
        want = (s[0], s[1], s[2], s[4], *s[5:12])
        if not all(a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b))
                   for a, b in zip(fields, want)):
            return False
    return True


def behind_proxy(launch, mavlink_client, kit, seed: int, *, observer: bool = False, impairment=CLEAN):
    """A vehicle (speedup 1) whose first link goes through a new proxy to a client; with ``observer``, a
    second, direct link to a passive client that sees everything the vehicle says."""
    client_port = kit.free_udp_port()
    proxy = ImpairmentProxy(client_port, seed=seed, uplink=impairment, downlink=impairment)
    links = [f"udpout:127.0.0.1:{proxy.port}"]
    watcher = None
    if observer:
        watcher_port = kit.free_udp_port()
        watcher = mavlink_client(watcher_port, heartbeat=False)
        links.append(f"udpout:127.0.0.1:{watcher_port}")
    vehicle = launch.start(mavlink=links, args=["--home", HOME_ARG, "--no-log"])
    client = mavlink_client(client_port, heartbeat=False)
    kit.wait_until(lambda: client.last("HEARTBEAT", vehicle.sysid), 15, "a HEARTBEAT through the proxy",
                   vehicle.describe)
    return vehicle, client, proxy, watcher


@pytest.fixture
def proxies():
    """Proxies made by a test, closed after it."""
    made: list[ImpairmentProxy] = []
    yield made
    for p in made:
        p.close()


def test_transfers_succeed_at_20_percent_loss(launch_vehicle, mavlink_client, protocol_kit, proxies):
    """At 20 % loss each way (plus duplicates and reordering) a 25-item survey goes up (MISSION_ACK
    ACCEPTED) and comes back identical, and five PARAM_SETs are each echoed with their value, read back
    unchanged over a clean link. The proxy's counters prove the link was impaired both ways, and the client
    had to re-send."""
    v, c, proxy, _ = behind_proxy(launch_vehicle, mavlink_client, protocol_kit, seed=20, impairment=LOSSY)
    proxies.append(proxy)
    gcs = RetryingGcs(c, v.sysid, timeout=0.3, retries=15)
    items = survey(11, 60.0)
    assert gcs.upload(items) == ACCEPTED, v.describe()
    back = gcs.download()
    assert back is not None and same_items(items, back), back
    wanted = {"WPNAV_SPEED": 700.0, "RTL_ALT": 2500.0, "FS_GCS_TIMEOUT": 7.0, "WPNAV_ACCEL": 150.0,
              "LAND_SPEED": 60.0}
    for name, value in wanted.items():
        assert gcs.set_param(name, value) == value, f"PARAM_SET {name} {value} never echoed"
    proxy.set(uplink=CLEAN, downlink=CLEAN)
    assert {name: gcs.read_param(name) for name in wanted} == wanted
    for direction in ("up", "down"):
        s = proxy.stats[direction]
        assert s["dropped"] > 0 and s["duplicated"] > 0 and s["reordered"] > 0, (direction, s)
    assert gcs.resends > 0, "no re-send was needed: the loss did not bite"


def test_total_loss_fails_cleanly(launch_vehicle, mavlink_client, protocol_kit, proxies):
    """At 100 % loss both ways the upload and the download end in the client's timeout (None); with only the
    uplink cut in the middle of an upload (after item 2 was asked for), the vehicle re-requests for its
    9 s and answers MISSION_ACK OPERATION_CANCELLED, which the client gets. Each time, once the link is back,
    the download is the first mission, untouched."""
    v, c, proxy, _ = behind_proxy(launch_vehicle, mavlink_client, protocol_kit, seed=100)
    proxies.append(proxy)
    gcs = RetryingGcs(c, v.sysid, timeout=0.3, retries=4)
    first, second = survey(2, 60.0), survey(3, 30.0, alt=20.0)
    assert gcs.upload(first) == ACCEPTED

    proxy.set(uplink=CUT, downlink=CUT)
    assert gcs.upload(second) is None
    assert gcs.download() is None
    proxy.set(uplink=CLEAN, downlink=CLEAN)
    back = gcs.download()
    assert back is not None and same_items(first, back), "the first mission did not survive the cut link"

    def cut_at(seq: int) -> None:
        if seq == 2:
            proxy.set(uplink=CUT)
    t0 = time.monotonic()
    result = gcs.upload(second, retries=60, on_request=cut_at)
    waited = time.monotonic() - t0
    assert result == CANCELLED, f"MISSION_ACK {result} after {waited:.1f} s"
    assert MISSION_TIMEOUT - 0.5 < waited < MISSION_TIMEOUT + 2.0, f"cancelled after {waited:.1f} s"
    proxy.set(uplink=CLEAN)
    back = gcs.download()
    assert back is not None and same_items(first, back), "a cancelled upload changed the mission"


def test_retried_takeoff_runs_once(launch_vehicle, mavlink_client, protocol_kit, proxies):
    """A takeoff whose COMMAND_ACKs are lost (downlink cut for 1 s) is re-sent with confirmation 1, 2, ...
    over a 20 %-lossy uplink; once the downlink is back the client gets ACCEPTED. A direct observer sees
    exactly one "Takeoff to" STATUSTEXT and no refusal, and the vehicle climbs. A control: a new takeoff
    (confirmation 0) right after is executed, refused ("already flying"), as the observer sees."""
    v, c, proxy, watcher = behind_proxy(launch_vehicle, mavlink_client, protocol_kit, seed=7, observer=True)
    proxies.append(proxy)
    mav = c.mavlink
    gcs = armed_in_guided(v, c, watcher, protocol_kit)

    proxy.set(uplink=Impairment(loss=0.2), downlink=CUT)
    t0 = time.monotonic()
    restore = _after(1.0, lambda: proxy.set(downlink=CLEAN))
    ack = gcs.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10.0)
    restore.join()
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, ack
    assert gcs.last_confirmation >= 2, f"only {gcs.last_confirmation + 1} transmissions: no retry happened"
    protocol_kit.wait_until(lambda: watcher.relative_alt(v.sysid) > 3.0, 30, "the climb", v.describe)
    texts = [m.text for m in watcher.messages("STATUSTEXT", v.sysid, t0)]
    assert sum(t.startswith("Takeoff to") for t in texts) == 1, texts
    assert not [t for t in texts if "already flying" in t], texts

    proxy.set(uplink=CLEAN)
    t1 = time.monotonic()
    ack = gcs.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10.0)
    assert ack is not None and ack.result == mav.MAV_RESULT_FAILED, ack   # ArduCopter: do_user_takeoff false
    protocol_kit.wait_until(lambda: [m for m in watcher.messages("STATUSTEXT", v.sysid, t1)
                                     if "already flying" in m.text], 5, "the refusal of a second takeoff")


def test_duplicated_takeoff_runs_once(launch_vehicle, mavlink_client, protocol_kit, proxies):
    """A takeoff whose datagram the link delivers twice (the proxy duplicates every uplink datagram) is
    executed once: one "Takeoff to" STATUSTEXT and no refusal, as the observer sees."""
    v, c, proxy, watcher = behind_proxy(launch_vehicle, mavlink_client, protocol_kit, seed=8, observer=True)
    proxies.append(proxy)
    mav = c.mavlink
    gcs = armed_in_guided(v, c, watcher, protocol_kit)
    proxy.set(uplink=Impairment(duplicate=1.0))
    t0 = time.monotonic()
    ack = gcs.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10.0)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, ack
    protocol_kit.wait_until(lambda: watcher.relative_alt(v.sysid) > 2.0, 30, "the climb", v.describe)
    texts = [m.text for m in watcher.messages("STATUSTEXT", v.sysid, t0)]
    assert sum(t.startswith("Takeoff to") for t in texts) == 1, texts
    assert not [t for t in texts if "already flying" in t], texts


def armed_in_guided(v, c, watcher, kit) -> RetryingGcs:
    """Wait for the pre-arm checks (the observer's SYS_STATUS), then GUIDED and arm through ``c``; the
    ground station used."""
    mav = c.mavlink
    gcs = RetryingGcs(c, v.sysid, timeout=0.25, retries=20)
    kit.wait_until(lambda: (s := watcher.last("SYS_STATUS", v.sysid)) is not None
                   and s.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK,
                   30, "the pre-arm checks to pass", v.describe)
    ack = gcs.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)   # GUIDED
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    ack = gcs.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    return gcs


def _after(seconds: float, fn) -> threading.Timer:
    """Call ``fn`` once, ``seconds`` of wall time from now, on a timer thread (join it)."""
    t = threading.Timer(seconds, fn)
    t.start()
    return t
