"""The attitude loop's compiled fast path: Luukkonen eq. (4), (23) and the unsaturated eq. (24) in one C call.

``vfc._fastpath`` (built by setup.py when a C compiler is present) evaluates ``euler_rates``,
``attitude_torques`` and the unsaturated branch of ``Allocator.allocate`` in the same operation order, so
its rotor speeds are the Python laws' (tests/unit/test_fastpath.py holds them to 1e-12 relative). It
returns None whenever the allocation would saturate (exactly when the allocator reports ``rp_scale`` or
``yaw_scale`` < 1), and the flight controller then runs the Python laws, whose saturation by priority stays
the one implementation. Without the extension ``attitude_law`` returns None and the Python laws fly alone.

The same extension holds the position controller's law (``position_update``, which
``PositionController.update`` calls itself: vfc/control/position.py).
"""

from __future__ import annotations

from collections.abc import Callable
from types import ModuleType

from vfc.control.allocation import Allocator
from vfc.control.attitude import AttitudeGains

_c: ModuleType | None
try:  # the compiled fast path is optional (built by setup.py when a C compiler is present)
    from vfc import _fastpath as _c
except ImportError:  # pragma: no cover - exercised on machines without a compiler
    _c = None

RotorSpeeds = tuple[float, float, float, float]
# rotor_speeds(euler, rates, roll, pitch, yaw, yaw_rate, thrust) -> rotor speeds [rad/s], or None if saturated
AttitudeLaw = Callable[[tuple[float, float, float], tuple[float, float, float], float, float, float, float,
                        float], RotorSpeeds | None]


def available() -> bool:
    """True when the compiled fast path ``vfc._fastpath`` was built and imports."""
    return _c is not None


def attitude_law(gains: AttitudeGains, inertia: tuple[float, float, float],
                 allocator: Allocator) -> AttitudeLaw | None:
    """The compiled attitude law for one configuration, or None when ``vfc._fastpath`` is not built.

    Build it again whenever the gains or the allocator's limits change: it copies them. The returned
    ``law(euler, rates, roll, pitch, yaw, yaw_rate, thrust)`` takes the estimate's ZYX angles [rad] and FLU
    body rates [rad/s] and the attitude target (angles [rad], yaw rate [rad/s], thrust [N]), and returns
    what ``euler_rates`` (Luukkonen eq. (4)), ``attitude_torques`` (eq. (23)) with target rates
    (0, 0, yaw_rate) and ``allocator.allocate`` (eq. (24)) give as rotor speeds, or None when that
    allocation saturates.
    """
    if _c is None:
        return None
    # The allocator's own inverse and squared limits, so both paths use the very same numbers.
    t_min, t_max = allocator.thrust_range
    law = _c.AttitudeLaw(gains.kp, gains.kd, inertia, allocator._inv, allocator._lo, allocator._hi, t_min, t_max)
    return law.rotor_speeds
