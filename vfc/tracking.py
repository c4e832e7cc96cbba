"""The one definition of "max tracking error" that ``vfc fly`` and ``vfc log info`` both report.

The controller's cross-track error: the distance of its position estimate from the straight leg it is
flying, sampled at ``TRACKING_RATE_HZ`` (the rate of the log's ``/vehicle/status``, which records the
same value as ``xtrack_error``), counted only while the mode is AUTO and the landed state is IN_AIR (not
on the ground, not taking off, not landing). The largest such sample is the max tracking error; a log
therefore reproduces the number ``vfc fly`` printed for the same flight.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

from vfc.types import LandedState, Mode

if TYPE_CHECKING:
    from vfc.flight_controller import FlightController

TRACKING_RATE_HZ = 10.0
TRACKING_ERROR_OF = "cross-track error of the estimate from the leg flown, AUTO in the air, 10 Hz"


def cross_track_error(fc: FlightController) -> float:
    """The controller's cross-track error now [m] (0 with no leg)."""
    leg = fc.guidance.leg
    return leg.cross_track_error(fc.est.pos) if leg is not None else 0.0


def counts(mode: Mode, landed_state: LandedState) -> bool:
    """Whether a sample in this mode and landed state counts towards the max tracking error."""
    return mode is Mode.AUTO and landed_state is LandedState.IN_AIR


def max_tracking_error(samples: Iterable[tuple[Mode, LandedState, float]]) -> float:
    """The largest cross-track error [m] of the (mode, landed state, error) samples that count (0 if none)."""
    return max((float(x) for mode, landed, x in samples if counts(mode, landed)), default=0.0)
