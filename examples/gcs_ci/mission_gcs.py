"""A small ground-station script: upload a waypoint mission, arm, take off, fly it in AUTO, and report what it
saw (modes, waypoints reached, the vehicle's STATUSTEXTs). It speaks plain MAVLink 2 with pymavlink, to an
ArduCopter-style vehicle: a real one, ArduPilot SITL, or vfc. Every exchange is retried, so it survives a
lossy radio link.

    python mission_gcs.py --connect udpin:127.0.0.1:14550 -35.3632 149.1652 -35.3629 149.1656

Nothing here knows about vfc; tests/test_mission_gcs.py flies it against vfc's pytest fixtures.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import dataclass, field

os.environ.setdefault("MAVLINK20", "1")   # before pymavlink is imported: speak MAVLink 2

from pymavlink import mavutil

mav = mavutil.mavlink


@dataclass
class Seen:
    """What the ground station has heard from the vehicle so far."""

    mode: str | None = None
    armed: bool = False
    armable: bool = False
    relative_alt: float = float("nan")   # m above home
    reached: list[int] = field(default_factory=list)
    modes: list[str] = field(default_factory=list)      # every mode in the order they were reported
    texts: list[str] = field(default_factory=list)      # every STATUSTEXT


class MissionGcs:
    """One pymavlink connection to one vehicle, and the operations this script needs.

    Args:
        url: a pymavlink connection string (``udpin:127.0.0.1:14550``: listen where the vehicle sends).
        retry: wall seconds without an answer before a request is sent again (a test vehicle that runs
            faster than real time wants a shorter one: the vehicle's clock runs on meanwhile).
        retries: re-sends of one request before an operation gives up.
    """

    def __init__(self, url: str, retry: float = 0.5, retries: int = 40) -> None:
        self.m = mavutil.mavlink_connection(url, source_system=255, source_component=190)
        self.retry = retry
        self.retries = retries
        self.seen = Seen()
        self._last_heartbeat = 0.0

    def close(self) -> None:
        """Close the connection."""
        self.m.close()

    # --- receiving -------------------------------------------------------------------------------------
    def poll(self, timeout: float = 0.0) -> list:
        """Send our heartbeat when due, take in every waiting message (updating ``seen``) and return them,
        blocking up to ``timeout`` s for the first."""
        if time.monotonic() - self._last_heartbeat >= 1.0 and self.m.target_system:
            self.m.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            self._last_heartbeat = time.monotonic()
        got = []
        msg = self.m.recv_match(blocking=True, timeout=timeout) if timeout > 0 else self.m.recv_match()
        while msg is not None:
            if msg.get_type() != "BAD_DATA":
                self._note(msg)
                got.append(msg)
            msg = self.m.recv_match()
        return got

    def _note(self, msg) -> None:
        kind, seen = msg.get_type(), self.seen
        if kind == "HEARTBEAT" and msg.get_srcSystem() == self.m.target_system and msg.type != mav.MAV_TYPE_GCS:
            seen.armed = bool(msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
            seen.mode = self.m.flightmode
            if not seen.modes or seen.modes[-1] != seen.mode:
                seen.modes.append(seen.mode)
        elif kind == "SYS_STATUS":
            seen.armable = bool(msg.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK)
        elif kind == "GLOBAL_POSITION_INT":
            seen.relative_alt = msg.relative_alt / 1000.0
        elif kind == "MISSION_ITEM_REACHED" and msg.seq not in seen.reached:
            seen.reached.append(msg.seq)
        elif kind == "STATUSTEXT":
            seen.texts.append(msg.text)

    def _exchange(self, send, answer, what: str):
        """``send()`` until ``answer(msg)`` returns something not None (re-sent every ``retry`` s); return it."""
        for _ in range(self.retries):
            send()
            end = time.monotonic() + self.retry
            while time.monotonic() < end:
                for msg in self.poll(timeout=0.05):
                    value = answer(msg)
                    if value is not None:
                        return value
        raise TimeoutError(f"no answer to {what} after {self.retries} tries")

    # --- operations --------------------------------------------------------------------------------------
    def connect(self, timeout: float = 30.0) -> int:
        """Wait for the vehicle's heartbeat; return its system id."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            msg = self.m.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            if msg is not None and msg.type != mav.MAV_TYPE_GCS:
                self._note(msg)
                return self.m.target_system
        raise TimeoutError(f"no heartbeat within {timeout:g} s")

    def upload(self, waypoints: list[tuple[float, float, float]]) -> int:
        """Upload waypoints (lat, lon deg, alt m above home), then RTL; return the number of items sent."""
        sysid = self.m.target_system
        frame = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        items = [(mav.MAV_FRAME_GLOBAL_INT, mav.MAV_CMD_NAV_WAYPOINT, 0, 0, 0)]   # seq 0: home
        items += [(frame, mav.MAV_CMD_NAV_WAYPOINT, round(lat * 1e7), round(lon * 1e7), alt)
                  for lat, lon, alt in waypoints]
        items.append((frame, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0))
        last_sent = [lambda: self.m.mav.mission_count_send(sysid, 1, len(items), mav.MAV_MISSION_TYPE_MISSION)]

        def answer(msg):
            if msg.get_type() == "MISSION_ACK" and msg.mission_type == mav.MAV_MISSION_TYPE_MISSION:
                if msg.type != mav.MAV_MISSION_ACCEPTED:
                    raise RuntimeError(f"mission refused: MAV_MISSION_RESULT {msg.type}")
                return len(items)
            if msg.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and msg.seq < len(items):
                f, cmd, x, y, z = items[msg.seq]
                last_sent[0] = lambda: self.m.mav.mission_item_int_send(
                    sysid, 1, msg.seq, f, cmd, 0, 1, 0, 0, 0, 0, x, y, z, mav.MAV_MISSION_TYPE_MISSION)
                last_sent[0]()
            return None
        return self._exchange(lambda: last_sent[0](), answer, "the mission upload")

    def command(self, command: int, *params: float, done=None) -> None:
        """COMMAND_LONG until its COMMAND_ACK (or until ``done()``: the vehicle shows it was done, the ACK
        having been lost); raise if the vehicle refused it."""
        p = [*params, 0, 0, 0, 0, 0, 0, 0][:7]
        confirmation = [0]

        def send():
            self.m.mav.command_long_send(self.m.target_system, 1, command, confirmation[0], *p)
            confirmation[0] = min(confirmation[0] + 1, 255)

        def answer(msg):
            if msg.get_type() == "COMMAND_ACK" and msg.command == command:
                return msg.result
            return mav.MAV_RESULT_ACCEPTED if done is not None and done() else None
        result = self._exchange(send, answer, f"command {command}")
        if result != mav.MAV_RESULT_ACCEPTED:
            raise RuntimeError(f"command {command} refused: MAV_RESULT {result}")

    def set_mode(self, name: str) -> None:
        """Change the flight mode and wait until the heartbeat reports it."""
        number = self.m.mode_mapping()[name]
        self._exchange(lambda: self.m.mav.command_long_send(self.m.target_system, 1, mav.MAV_CMD_DO_SET_MODE, 0,
                                                            mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number,
                                                            0, 0, 0, 0, 0),
                       lambda msg: True if self.seen.mode == name else None, f"mode {name}")

    def wait_armable(self) -> None:
        """Until SYS_STATUS says the pre-arm checks pass."""
        self._exchange(lambda: None, lambda msg: True if self.seen.armable else None, "the pre-arm checks")

    def start_mission(self, waypoints: list[tuple[float, float, float]], alt: float = 10.0) -> None:
        """Upload, arm in GUIDED, take off to ``alt``, then AUTO (the mission flies on by itself)."""
        self.upload(waypoints)
        self.wait_armable()
        self.set_mode("GUIDED")
        self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, done=lambda: self.seen.armed)
        self.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt, done=lambda: self.seen.relative_alt > 1.0)
        self._exchange(lambda: None, lambda msg: True if self.seen.relative_alt > 0.9 * alt else None,
                       "the takeoff")
        self.set_mode("AUTO")

    def flying(self) -> bool:
        """Take in what has arrived; True while the vehicle is still armed."""
        self.poll()
        return self.seen.armed


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("coordinates", type=float, nargs="+", help="lat lon pairs of the waypoints [deg]")
    parser.add_argument("--connect", default="udpin:127.0.0.1:14550", help="pymavlink connection string")
    parser.add_argument("--alt", type=float, default=10.0, help="altitude above home [m]")
    args = parser.parse_args()
    if len(args.coordinates) % 2:
        parser.error("waypoints are lat lon pairs")
    pairs = zip(args.coordinates[::2], args.coordinates[1::2])
    gcs = MissionGcs(args.connect)
    print(f"connected to system {gcs.connect()}")
    gcs.start_mission([(lat, lon, args.alt) for lat, lon in pairs], args.alt)
    while gcs.flying():
        gcs.poll(timeout=0.5)
    print(f"landed; modes {' -> '.join(gcs.seen.modes)}; reached {gcs.seen.reached}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
