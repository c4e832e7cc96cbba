"""The faults a test injects into a vehicle, as the SIM_* parameters vfc already has (``vfc.sitl.SIM_PARAMS``,
ArduPilot SITL's names), and the link faults the impairment proxy applies."""

from __future__ import annotations

from collections.abc import Callable


def _gps() -> dict[str, float]:
    return {"SIM_GPS_DISABLE": 1}


def _baro() -> dict[str, float]:
    return {"SIM_BARO_DISABLE": 1}


def _motor(motor: int = 0, thrust: float = 0.0) -> dict[str, float]:
    return {"SIM_ENGINE_FAIL": motor, "SIM_ENGINE_MUL": thrust}


def _wind(speed: float = 8.0, direction: float = 0.0, gust: float = 0.0) -> dict[str, float]:
    return {"SIM_WIND_SPD": speed, "SIM_WIND_DIR": direction, "SIM_WIND_TURB": gust}


def _battery(resistance: float = 0.5) -> dict[str, float]:
    return {"SIM_BATT_RES": resistance}


# fault -> (settings -> SIM_* parameter values that inject it); clearing sets the parameters' defaults.
VEHICLE_FAULTS: dict[str, Callable[..., dict[str, float]]] = {
    "gps": _gps, "baro": _baro, "motor": _motor, "wind": _wind, "battery": _battery,
}
CLEARED: dict[str, dict[str, float]] = {
    "gps": {"SIM_GPS_DISABLE": 0},
    "baro": {"SIM_BARO_DISABLE": 0},
    "motor": {"SIM_ENGINE_FAIL": -1, "SIM_ENGINE_MUL": 1.0},
    "wind": {"SIM_WIND_SPD": 0.0, "SIM_WIND_DIR": 0.0, "SIM_WIND_TURB": 0.0},
    "battery": {"SIM_BATT_RES": 0.0},
}
LINK_FAULTS = ("drop", "delay", "duplicate", "reorder", "cut")


class FaultError(ValueError):
    """A fault name or setting the plugin does not know (the message lists the known ones)."""


def fault_params(fault: str, settings: dict[str, float]) -> dict[str, float]:
    """The SIM_* parameter values that inject ``fault`` with ``settings`` (e.g. ``motor=1, thrust=0.3``)."""
    make = VEHICLE_FAULTS.get(fault)
    if make is None:
        known = ", ".join([*VEHICLE_FAULTS, *LINK_FAULTS])
        raise FaultError(f"unknown fault {fault!r}; known: {known}")
    try:
        return make(**settings)
    except TypeError:
        raise FaultError(f"fault {fault!r}: bad settings {sorted(settings)}; "
                         f"takes {list(make.__code__.co_varnames[:make.__code__.co_argcount])}") from None


def cleared_params(fault: str) -> dict[str, float]:
    """The SIM_* parameter values that end ``fault``."""
    if fault not in CLEARED:
        raise FaultError(f"unknown fault {fault!r}; known: {', '.join(CLEARED)}")
    return CLEARED[fault]
