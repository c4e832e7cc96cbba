"""The simulation harness (software in the loop): the airframe of ``sim`` and the onboard ``vfc`` stepped
together on one tick clock (``simulation``), and the faults a run injects into the simulator at a simulated
time (``faults``). Onboard code never imports this package; the composition roots (``vfc.app``) do."""

from vfc.sitl.simulation import (
    BATTERIES,
    HOVER_ENDURANCE_MIN_S,
    SIM_PARAMS,
    SimConfig,
    Simulation,
    hover_endurance,
    parameter_specs,
)

__all__ = ["BATTERIES", "HOVER_ENDURANCE_MIN_S", "SIM_PARAMS", "SimConfig", "Simulation", "hover_endurance",
           "parameter_specs"]
