"""Failsafes as tables over one pure update (``policy``): ArduCopter's (``arducopter``) and PX4's (``px4``),
their frozen settings (``settings``) and the hookup to the controller (``react``)."""

from __future__ import annotations

from vfc.failsafe import arducopter, px4
from vfc.failsafe.policy import Action, Failsafe, FailsafePolicy, Inputs, Outcome, Px4Action, Row
from vfc.failsafe.settings import BatterySettings, FailsafeSettings, FenceSettings
from vfc.types import Flavour

# Each flavour's tables: the one checked at the failsafe rate (10 Hz) and the link rows checked at the
# navigation rate (50 Hz).
TABLES: dict[Flavour, tuple[Row, ...]] = {Flavour.ARDUPILOT: arducopter.TABLE, Flavour.PX4: px4.TABLE}
LINK_TABLES: dict[Flavour, tuple[Row, ...]] = {Flavour.ARDUPILOT: (), Flavour.PX4: px4.LINK_TABLE}


def policy_for(flavour: Flavour) -> FailsafePolicy:
    """A fresh policy over the flavour's failsafe-rate table."""
    return FailsafePolicy(TABLES[flavour])


def link_policy_for(flavour: Flavour) -> FailsafePolicy:
    """A fresh policy over the flavour's link rows (navigation rate; none for ArduPilot)."""
    return FailsafePolicy(LINK_TABLES[flavour])


__all__ = [
    "LINK_TABLES",
    "TABLES",
    "Action",
    "BatterySettings",
    "Failsafe",
    "FailsafePolicy",
    "FailsafeSettings",
    "FenceSettings",
    "Inputs",
    "Outcome",
    "Px4Action",
    "Row",
    "link_policy_for",
    "policy_for",
]
