"""``vfc run``: a vehicle paced to wall time (``--speedup X``: simulated time = X * wall time, or ``max``)
with its MAVLink links and its log, until stopped."""

from __future__ import annotations

import logging
import math
import select
import signal
import sys
import time
from collections.abc import Callable

from vfc.app.options import RunOptions, build_simulation
from vfc.app.pacing import Pacer, status_line
from vfc.app.recording import served_logs, start_log
from vfc.sitl import Simulation

log = logging.getLogger("vfc")



def _idle_on(links) -> Callable[[float], None]:
    """An idle function that waits on the links' sockets (so a message is answered at once)."""
    socks = [link.sock for link in links]

    def idle(seconds: float) -> None:
        if socks:
            select.select(socks, [], [], seconds)
        else:
            time.sleep(seconds)
    return idle


def run_vehicle(opts: RunOptions, out=sys.stdout) -> int:
    """``vfc run``: start a vehicle on its MAVLink links and run it until Ctrl-C, SIGTERM or ``--duration``."""
    from mavlink_bridge.bridge import MavlinkBridge
    from mavlink_bridge.dialect import dialect_named
    from mavlink_bridge.links import default_links, parse_link_url

    dialect = dialect_named(opts.flavour)
    specs = [parse_link_url(u) for u in opts.mavlink] if opts.mavlink else default_links(opts.instance,
                                                                                         dialect.name)
    sysid = opts.sysid if opts.sysid is not None else opts.instance + 1
    opts.extra_params.setdefault("SYSID_THISMAV", sysid)
    sim = build_simulation(opts)
    logger = {"now": None}
    bridge = MavlinkBridge(sim.vehicle, specs, dialect=dialect, sysid=sysid, instance=opts.instance,
                           signing_key=opts.signing_key, log_files=served_logs(opts, lambda: logger["now"]))
    sim.observers.append(lambda _s: bridge.pump())
    logger["now"] = start_log(sim, opts, sysid, bridge)
    pacer = Pacer(opts.speedup)
    end = opts.duration
    tty = out.isatty()
    speed = "max" if not math.isfinite(opts.speedup) else f"{opts.speedup:g}"
    print(f"vfc: vehicle sysid {sysid}, airframe {opts.airframe}, home {sim.fc.home_geo[0]:.6f},"
          f"{sim.fc.home_geo[1]:.6f},{sim.fc.home_geo[2]:.1f}, speedup {speed}, flavour {dialect.name}", file=out)
    for link in bridge.links:
        local = "{}:{}".format(*link.local_address)
        where = f"sending to {link.spec.host}:{link.spec.port}" if link.spec.kind == "udpout" else "listening"
        print(f"vfc: MAVLink {link.spec.url}: {where} (local {local})", file=out)
    if bridge.signing.active:
        print("vfc: signing on: every frame sent is signed; unsigned, wrongly signed and replayed ones are "
              "dropped", file=out)
    if logger["now"] is not None:
        print(f"vfc: log {logger['now'].path}", file=out)
    out.flush()
    stop = {"now": False}
    now = {"sim": sim}   # the simulation flying now (a reboot makes a new one)

    def on_signal(signum, frame) -> None:
        stop["now"] = True

    previous = signal.signal(signal.SIGTERM, on_signal)
    idle = _idle_on(bridge.links)

    def wait(seconds: float) -> None:
        idle(seconds)
        bridge.pump()

    def show() -> None:
        if tty:
            out.write("\r" + status_line(now["sim"], pacer.real_time_factor(now["sim"].time)) + "\033[K")
            out.flush()

    def done() -> bool:
        if bridge.reboot_requested:
            if logger["now"] is not None:
                logger["now"].close()
            now["sim"] = reboot_vehicle(bridge, opts)
            logger["now"] = start_log(now["sim"], opts, sysid, bridge)
            if logger["now"] is not None:
                print(f"\nvfc: rebooted; log {logger['now'].path}", file=out, flush=True)
            pacer.restart(0.0)
        return stop["now"] or (end is not None and now["sim"].time >= end)

    try:
        while not done():
            delay = pacer.wait(now["sim"].time)
            if delay > 0.0005:
                wait(min(delay, 0.05))
                continue
            before = now["sim"].time
            now["sim"].step()
            if math.floor(now["sim"].time) != math.floor(before):
                show()
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        bridge.close()
        if logger["now"] is not None:
            logger["now"].close()
    if tty:
        out.write("\n")
    print(f"vfc: stopped at t = {now['sim'].time:.1f} s", file=out, flush=True)
    if bridge.signing.active or any(bridge.signing.counters.values()):
        print(f"vfc: signing: {bridge.signing.summary()}", file=out, flush=True)
    if logger["now"] is not None:
        state = f" (incomplete: {logger['now'].error})" if logger["now"].error else ""
        print(f"vfc: log {logger['now'].path}{state}", file=out, flush=True)
    return 0


def reboot_vehicle(bridge, opts: RunOptions) -> Simulation:
    """PREFLIGHT_REBOOT_SHUTDOWN: a fresh vehicle with the same options and the current parameter values, the
    bridge speaking for it; returns its simulation."""
    values = bridge.vehicle.params.snapshot()
    new_opts = RunOptions(**{**opts.__dict__, "extra_params": {**opts.extra_params, **values}})
    new_opts.params_file = None
    sim = build_simulation(new_opts)
    sim.observers.append(lambda _s: bridge.pump())
    bridge.rebind(sim.vehicle)
    return sim
