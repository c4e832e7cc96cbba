"""ADSB_VEHICLE: the other aircraft a vehicle's ADS-B receiver hears, reported to its ground stations.

As ArduPilot's AP_ADSB (libraries/AP_ADSB/AP_ADSB.cpp): the vehicle keeps a list of the aircraft within
ADSB_LIST_RADIUS (2000 m for Copter) of it, at most ADSB_LIST_MAX (25, the nearest kept), and sends the list
to each ground station one ADSB_VEHICLE per aircraft, a new pass starting at most once a second
(``send_adsb_vehicle``). Here the whole list goes out at once, once per simulated second (ArduPilot spreads a
pass over its ADSB stream rate). Each report is what that aircraft's own transponder broadcasts: its own
position estimate (``Traffic``, ENU/SI, converted here to MAVLink units), ICAO address = its sysid, callsign
``VFC<sysid>``, emitter type UAV, geometric (GNSS) altitude.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mav

LIST_RADIUS = 2000.0   # m, ADSB_LIST_RADIUS's Copter default
LIST_MAX = 25          # ADSB_LIST_MAX's default
PERIOD = 1.0           # s of simulated time between passes over the list
FLAGS = (mav.ADSB_FLAGS_VALID_COORDS | mav.ADSB_FLAGS_VALID_ALTITUDE | mav.ADSB_FLAGS_VALID_HEADING
         | mav.ADSB_FLAGS_VALID_VELOCITY | mav.ADSB_FLAGS_VALID_CALLSIGN)


@dataclass(frozen=True)
class Traffic:
    """An aircraft as its transponder reports it: sysid, WGS-84 position (altitude AMSL [m]), velocity ENU
    [m/s], and its distance from the receiving vehicle [m] (for the list radius and the nearest-first cut)."""

    sysid: int
    lat_deg: float
    lon_deg: float
    alt_m: float
    velocity: tuple[float, float, float]
    distance: float


def adsb_vehicle(t: Traffic):
    """The ADSB_VEHICLE message of one aircraft (MAVLink units: degE7, mm, cdeg clockwise from north, cm/s,
    vertical velocity positive up)."""
    ve, vn, vu = t.velocity
    heading = math.degrees(math.atan2(ve, vn)) % 360.0
    return mav.MAVLink_adsb_vehicle_message(
        t.sysid, round(t.lat_deg * 1e7), round(t.lon_deg * 1e7), mav.ADSB_ALTITUDE_TYPE_GEOMETRIC,
        round(t.alt_m * 1000.0), min(round(heading * 100.0), 35999), min(round(math.hypot(ve, vn) * 100.0), 65535),
        max(-32768, min(32767, round(vu * 100.0))), f"VFC{t.sysid}".encode(), mav.ADSB_EMITTER_TYPE_UAV, 0,
        FLAGS, 0)


def heard(traffic: list[Traffic]) -> list[Traffic]:
    """The list a receiver keeps: within LIST_RADIUS, the LIST_MAX nearest."""
    return sorted((t for t in traffic if t.distance <= LIST_RADIUS), key=lambda t: t.distance)[:LIST_MAX]


def send_traffic(bridge, traffic: list[Traffic]) -> None:
    """Broadcast one pass over the list ``heard(traffic)`` on every link of ``bridge``."""
    for t in heard(traffic):
        bridge.broadcast(adsb_vehicle(t))
