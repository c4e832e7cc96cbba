"""The descent of a landing, shared by LAND, RTL and the mission's landing items."""

from __future__ import annotations

from vfc.control.position import attitude_from_acceleration
from vfc.modes.context import Controller
from vfc.types import LandedState, Severity


class Lander:
    """The descent of a landing: LAND_SPEED_HIGH above LAND_ALT_LOW, LAND_SPEED below (ArduCopter).

    Without a position estimate it holds the lean the position loop last needed to stay put (its integral
    term through eq. (26): the trim of the estimated attitude, the wind) rather than the estimate's level.
    Without GPS nothing onboard sees a tilt error (the accelerometer of a drag-free airframe reads thrust
    alone), so levelling the estimate turned a trim of about 1 deg into a drift: GPS lost in a hover at 10 m
    (LAND_ALT_LOW 3 m), the isogai2016 frame touched down at 3.8-5.3 m/s in 4 of 6 seeds; holding the trim,
    at most 2.7 m/s. Drift from the gyro-bias error remains (tests/reliability/test_faults.py).
    """

    def __init__(self, fc: Controller) -> None:
        self.fc = fc

    def start(self) -> None:
        """Begin descending from here."""
        fc = self.fc
        if not fc.landed:
            fc.landed_state = LandedState.LANDING
            fc.emit(Severity.INFO, "Landing", "land")

    def speed(self) -> float:
        """Descent speed now [m/s]."""
        cfg = self.fc.cfg
        return cfg.land_speed_high if self.fc.alt_above_home() > cfg.land_alt_low else cfg.land_speed

    def update(self, dt: float) -> None:
        """Descend one navigation tick."""
        fc = self.fc
        if fc.landed:
            return
        fc.landed_state = LandedState.LANDING
        if fc.est.position_ok:
            fc.guidance.descend(self.speed())
            fc.fly_reference(dt)
        else:
            ix, iy, _ = fc.position_control.integral
            roll, pitch, _ = attitude_from_acceleration((ix, iy, 0.0), fc.est.euler[2], fc.model.mass,
                                                        fc.model.gravity)
            fc.fly_attitude(roll, pitch, 0.0, None, -self.speed(), dt)
