"""vfc: the onboard flight controller (estimator, control, modes, missions, arming, failsafes).

Sees only sensor samples and commands and produces rotor commands. ENU world frame and FLU body frame, SI
units. Imports ``sim`` (for sensor sample types and geodesy) but never ``mavlink_bridge`` or ``logs``; only
the composition roots package ``vfc.app`` wires all four packages together; ``vfc.sitl`` is the simulation harness.
"""

__version__ = "0.1.0"
