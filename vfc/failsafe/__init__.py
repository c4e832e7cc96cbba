"""Failsafes as tables over one pure update (``policy``): ArduCopter's (``arducopter``) and PX4's (``px4``),
their frozen settings (``settings``) and the hookup to the controller (``react``)."""

from __future__ import annotations

from vfc.failsafe import arducopter, px4
from vfc.failsafe.policy import Action, Failsafe, FailsafePolicy, Inputs, Outcome, Px4Action, Row
from vfc.failsafe.settings import BatterySettings, FailsafeSettings, FenceSettings
from vfc.types import Flavour

TABLES: dict[Flavour, tuple[Row, ...]] = {Flavour.ARDUPILOT: arducopter.TABLE, Flavour.PX4: px4.TABLE}


def policy_for(flavour: Flavour) -> FailsafePolicy:
    """A fresh policy over the flavour's table."""
    return FailsafePolicy(TABLES[flavour])


__all__ = ["TABLES", "Action", "BatterySettings", "Failsafe", "FailsafePolicy", "FailsafeSettings",
           "FenceSettings", "Inputs", "Outcome", "Px4Action", "Row", "policy_for"]
