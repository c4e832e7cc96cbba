"""Every parameter at its storage type's extremes through the unranged PARAM_SET path (ArduPilot sets a
value without a range check, GCS_Param.cpp handle_param_set): the vehicle never stops.

Its own file so that pytest-xdist (``--dist loadfile``) runs it beside the long hostile-traffic file.
"""

from __future__ import annotations

import copy

from vfc.types import Mode


def test_extreme_param_values_never_stop_the_vehicle():
    """Every parameter (the SIM_ faults aside) set by the unranged PARAM_SET path to its storage type's
    extremes, -1 and 0 in turn on a copy of one hovering vehicle: each value is stored or refused with a
    ParamError, and 0.5 s of flight after it (200 attitude ticks, 25 of navigation, 5 of failsafes: every
    task the value reaches runs) raise nothing (a value the controller cannot fly with is refused,
    ``ParamRegistry.validators``)."""
    from vfc.params import ParamError
    from vfc.sitl import SimConfig, Simulation

    hover = Simulation(SimConfig())
    hover.run(30.0, until=lambda s: not s.fc.prearm_failures())
    for result in (hover.vehicle.set_mode(Mode.GUIDED), hover.vehicle.arm(), hover.vehicle.takeoff(5.0)):
        assert result.ok, result.reason
    hover.run(3.0)
    stored = 0
    for name in hover.params.names():
        if name.startswith("SIM_"):
            continue
        lo, hi = hover.params.spec(name).storage_range
        sim = copy.deepcopy(hover)   # one copy a parameter: its four values in turn, each flown 0.5 s
        for value in (lo, hi, -1, 0):
            try:
                sim.params.set(name, value, ranged=False)
            except ParamError:
                continue
            stored += 1
            sim.run(0.5)
    assert stored > 100, stored
