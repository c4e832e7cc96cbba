"""``vfc run``: a vehicle paced to wall time (``--speedup X``: simulated time = X * wall time, or ``max``)
with its MAVLink links and its log, until stopped."""

from __future__ import annotations

import logging
import math
import selectors
import signal
import sys
from collections.abc import Callable

from vfc.app.options import RunOptions, build_simulation
from vfc.app.pacing import WAKE_PERIOD, Pacer, run_paced, status_line
from vfc.app.recording import served_logs, start_log
from vfc.sitl import Simulation

log = logging.getLogger("vfc")



def _idle_on(bridge, selector: selectors.BaseSelector) -> Callable[[float], None]:
    """An idle function that sleeps on the links' sockets: a datagram ends the sleep and is handled at once
    (the bridge reads them then, whatever its RECEIVE_PERIOD)."""
    for link in bridge.links:
        selector.register(link.sock, selectors.EVENT_READ)

    def idle(seconds: float) -> None:
        if selector.select(seconds):
            bridge.pump(receive=True)
    return idle


def _wake_period(bridge, speedup: float) -> Callable[[], float]:
    """How long the paced loop may sleep [s of wall time]: WAKE_PERIOD, but no longer than until the next
    telemetry message is due (each goes out at its tick, as at one wake per tick; at a high speedup a wake's
    burst stays small for the ground station's socket) and than a running bulk transfer's round gap (FTP and
    log downloads keep their rate)."""
    def period() -> float:
        p = WAKE_PERIOD
        upcoming = bridge.streams.next_us.values()
        if upcoming:
            p = min(p, max(0.0, min(upcoming) * 1e-6 - bridge.vehicle.time) / speedup)
        return min(p, bridge.paced.round_gap) if bridge.paced else p
    return period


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
    selector = selectors.DefaultSelector()
    idle = _idle_on(bridge, selector)
    wake_period = _wake_period(bridge, opts.speedup)

    def show() -> None:
        if tty:
            out.write("\r" + status_line(now["sim"], pacer.real_time_factor(now["sim"].time)) + "\033[K")
            out.flush()

    def stopping() -> bool:   # a reboot ends this simulation's loop too
        return stop["now"] or bridge.reboot_requested or (end is not None and now["sim"].time >= end)

    try:
        while True:
            run_paced(now["sim"], pacer, stopping, idle, on_second=show, wake_period=wake_period)
            if not bridge.reboot_requested:
                break
            if logger["now"] is not None:
                logger["now"].close()
            now["sim"] = reboot_vehicle(bridge, opts)
            logger["now"] = start_log(now["sim"], opts, sysid, bridge)
            if logger["now"] is not None:
                print(f"\nvfc: rebooted; log {logger['now'].path}", file=out, flush=True)
            pacer.restart(0.0)
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        selector.close()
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
