"""``vfc.testing``: a pytest plugin so ground-station code is tested against a simulated vehicle.

Installed with vfc (entry point ``pytest11: vfc``), so any project that has vfc installed gets the
``vfc_vehicle`` and ``vfc_vehicles`` fixtures, the ``--vfc-*`` options and the ``vfc`` marker
(``vfc.testing.plugin``). The pieces: ``vehicle`` (the in-process test vehicle), ``proxy`` (the seeded UDP
impairment proxy), ``faults`` (fault names -> SIM_* parameters), ``ports`` (xdist-safe free ports),
``client`` (a pymavlink ground station for tests), ``process`` (vehicles as ``vfc run`` processes),
``report`` (what a failed test shows). docs/testing.md is the user's guide.

This package is a composition root (it wires ``vfc``, ``mavlink_bridge`` and ``logs`` together, as
``vfc.app`` does); nothing heavy is imported here, so loading the plugin costs a project nothing.
"""
