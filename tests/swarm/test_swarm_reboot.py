"""One vehicle of a ``vfc swarm`` reboots (MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, param1 = 1, as ArduPilot's
GCS_Common.cpp handle_preflight_reboot) while the others fly on: a per-vehicle protocol on one clock.

GIVEN ``vfc swarm --count 2 --instance N --speedup 5`` (in one process, and with ``--workers 2``: each vehicle
in its own worker process) and one pymavlink station per vehicle,
WHEN the station of sysid N+2 sets RTL_ALT to 2000 (cm) and then sends the reboot,
THEN the reboot is ACCEPTED; sysid N+2's clock (time_boot_ms of its GLOBAL_POSITION_INT) restarts below
RESTARTED_MS while sysid N+1's keeps counting on; sysid N+2 keeps the changed parameter across the reboot
(PARAM_VALUE on request), and the log directory holds a second log for the rebooted vehicle only.
"""

from __future__ import annotations

import time

import pytest

from vfc.testing.client import MavlinkClient
from vfc.testing.ports import free_instance
from vfc.testing.process import wait_for

pytestmark = pytest.mark.protocol

RESTARTED_MS = 10_000   # time_boot_ms of the rebooted vehicle's first report after the reboot: a fresh clock
WAIT = 60.0


@pytest.mark.timeout(180)
@pytest.mark.parametrize("workers", [1, 2])
def test_one_vehicle_reboots_the_other_flies_on(tmp_path, launch_swarm, workers):
    n = free_instance(2)
    sysids = (n + 1, n + 2)
    clients = [MavlinkClient(14550 + 10 * (n + k)) for k in range(2)]
    swarm = launch_swarm(["--count", "2", "--instance", str(n), "--speedup", "5", "--workers", str(workers),
                          "--log-dir", str(tmp_path / "logs")])
    try:
        mav = clients[0].mavlink
        for s, c in zip(sysids, clients):
            wait_for(lambda s=s, c=c: (m := c.last("GLOBAL_POSITION_INT", s)) is not None
                     and m.time_boot_ms > 2 * RESTARTED_MS, WAIT, f"sysid {s} past {2 * RESTARTED_MS} ms",
                     swarm.describe)
        target, other = sysids[1], sysids[0]
        c = clients[1]
        c.send(lambda m: m.param_set_send(target, 1, b"RTL_ALT", 2000.0, mav.MAV_PARAM_TYPE_INT16))
        wait_for(lambda: any(p.param_id == "RTL_ALT" and p.param_value == 2000.0
                             for p in c.messages("PARAM_VALUE", target)), WAIT, "RTL_ALT set", swarm.describe)
        before_other = clients[0].last("GLOBAL_POSITION_INT", other).time_boot_ms
        ack = c.command_long(target, mav.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1, timeout=10.0)
        assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, ack
        sent = time.monotonic()
        fresh = wait_for(lambda: next((m for m in c.messages("GLOBAL_POSITION_INT", target, sent)
                                       if m.time_boot_ms < RESTARTED_MS), None), WAIT,
                         f"sysid {target} reporting a fresh clock", swarm.describe)
        assert fresh.time_boot_ms < RESTARTED_MS
        # the other vehicle's next reports count on from where they were (waited for: its next report may
        # still be on the way when the rebooted one's first arrives)
        later_other = wait_for(lambda: (m := clients[0].last("GLOBAL_POSITION_INT", other)) is not None
                               and m.time_boot_ms > before_other and m, WAIT,
                               f"sysid {other} reporting on", swarm.describe).time_boot_ms
        assert later_other > before_other, "the other vehicle's clock stopped or restarted"
        asked = time.monotonic()
        c.send(lambda m: m.param_request_read_send(target, 1, b"RTL_ALT", -1))
        value = wait_for(lambda: next((p for p in c.messages("PARAM_VALUE", target, asked)
                                       if p.param_id == "RTL_ALT"), None), WAIT, "RTL_ALT after reboot",
                         swarm.describe)
        assert value.param_value == 2000.0
        assert f"sysid {target} rebooted" in swarm.output()
    finally:
        for cl in clients:
            cl.close()
    assert swarm.stop() == 0, swarm.describe()
    logs = sorted(p.name for p in (tmp_path / "logs").glob("*.mcap"))
    assert sum(f"_sys{target}" in name for name in logs) == 2, logs
    assert sum(f"_sys{other}" in name for name in logs) == 1, logs
