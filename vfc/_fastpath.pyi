"""Types of the attitude loop's compiled fast path (vfc/_fastpath.c), used through vfc.control.fastpath."""

from collections.abc import Sequence

class AttitudeLaw:
    """AttitudeLaw(kp, kd, inertia, inverse, lo, hi, thrust_min, thrust_max): copies of the gains, the
    allocator's 4x4 inverse and its squared rotor-speed and thrust limits."""

    def __init__(self, kp: Sequence[float], kd: Sequence[float], inertia: Sequence[float],
                 inverse: Sequence[Sequence[float]], lo: float, hi: float, thrust_min: float,
                 thrust_max: float) -> None: ...
    def rotor_speeds(self, euler: Sequence[float], rates: Sequence[float], roll: float, pitch: float, yaw: float,
                     yaw_rate: float, thrust: float, /) -> tuple[float, float, float, float] | None: ...

def position_update(pc: object, ref: object, pos: Sequence[float], vel: Sequence[float], acc: Sequence[float],
                    dt: float, integrate: bool, /) -> tuple[float, float, float] | None: ...
def leg_advance(s: float, v: float, a: float, length: float, v_max: float, accel: float, jerk: float, dt: float,
                /) -> tuple[float, float, float] | None: ...
