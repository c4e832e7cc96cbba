"""RTL (ArduCopter/mode_rtl.cpp): climb, return to the nearest rally point or home, hover, land or hold at
RTL_ALT_FINAL. ``ReturnToLaunch`` is the behaviour (the RTL mode and the mission's NAV_RETURN_TO_LAUNCH fly
it), ``Rtl`` the mode."""

from __future__ import annotations

import enum
import math

from vfc.mission.rally import nearest_rally_point
from vfc.modes.base import ModeHandler
from vfc.modes.context import Controller
from vfc.modes.lander import Lander
from vfc.types import Mode


class RtlPhase(enum.Enum):
    """Where a return is (ArduCopter's RTL states, and before and after them)."""

    IDLE = "idle"        # not started
    CLIMB = "climb"      # to the return altitude, over the start (RTL_InitialClimb)
    RETURN = "return"    # to the return point at that altitude (RTL_ReturnHome)
    LOITER = "loiter"    # hovering RTL_LOIT_TIME over it (RTL_LoiterAtHome)
    FINAL = "final"      # descending to RTL_ALT_FINAL over it (RTL_FinalDescent)
    LAND = "land"        # landing there (RTL_Land)
    DONE = "done"        # started on the ground: nothing to do


class ReturnToLaunch:
    """RTL: climb to RTL_ALT (or stay higher; never above an enabled altitude fence), fly to the nearest
    rally point or home (``vfc.mission.rally``; at least at the rally point's altitude), hover
    RTL_LOIT_TIME, then land or descend to RTL_ALT_FINAL (ArduCopter's RTL)."""

    def __init__(self, fc: Controller) -> None:
        self.fc = fc
        self.phase = RtlPhase.IDLE
        self.lander = Lander(fc)
        self._timer = 0.0
        self._alt = 0.0
        self.rally_point: tuple[float, float, float] | None = None   # where it returns (ENU, m); None: home

    def start(self) -> None:
        """Begin the return from where the vehicle is."""
        fc = self.fc
        cfg = fc.cfg
        if fc.landed:
            self.phase = RtlPhase.DONE
            return
        fc.hold_position_here()
        cur = fc.alt_above_home()
        alt = max(cur, cfg.rtl_alt) if cfg.rtl_alt > 0 else cur
        hz = fc.home_local[2]
        points = [fc.local_from_global(lat, lon, alt_rel) for lat, lon, alt_rel in fc.rally.points]
        self.rally_point = nearest_rally_point(fc.est.pos, fc.home_local, points, cfg.rally_limit,
                                               cfg.rally_include_home)
        if self.rally_point is not None:
            alt = max(alt, self.rally_point[2] - hz)   # as ArduCopter: not below the rally point's altitude
        p = fc.params
        if int(p["FENCE_ENABLE"]) and int(p["FENCE_TYPE"]) & 1:
            # As ArduCopter: never climb above the altitude fence (less its margin) to return; never descend.
            alt = min(alt, p["FENCE_ALT_MAX"] - p["FENCE_MARGIN"])
        self._alt = max(alt, cur)
        x, y, _ = fc.est.pos
        fc.guidance.goto((x, y, hz + self._alt))
        self.phase = RtlPhase.CLIMB

    def update(self, dt: float) -> None:
        """One navigation tick of the return."""
        fc, cfg = self.fc, self.fc.cfg
        g = fc.guidance
        tx, ty, hz = fc.home_local
        if self.rally_point is not None:
            tx, ty = self.rally_point[0], self.rally_point[1]
        if self.phase is RtlPhase.CLIMB and g.leg_done:
            leg = g.goto((tx, ty, hz + self._alt), cfg.speed_limits(cfg.rtl_speed))
            if cfg.wp_yaw_behavior == 1 and leg.length > 2.0:
                g.face(math.atan2(leg.direction[1], leg.direction[0]))
            self.phase = RtlPhase.RETURN
        elif self.phase is RtlPhase.RETURN and g.leg_done:
            self.phase, self._timer = RtlPhase.LOITER, 0.0
        elif self.phase is RtlPhase.LOITER:
            self._timer += dt
            if self._timer >= cfg.rtl_loiter_time:
                if cfg.rtl_alt_final > 0:
                    g.goto((tx, ty, hz + cfg.rtl_alt_final))
                    self.phase = RtlPhase.FINAL
                else:
                    self.phase = RtlPhase.LAND
                    self.lander.start()
        if self.phase is RtlPhase.LAND:
            self.lander.update(dt)
        else:
            fc.fly_reference(dt)

    @property
    def done(self) -> bool:
        """True once landed (or holding at RTL_ALT_FINAL)."""
        fc = self.fc
        return self.phase is RtlPhase.DONE or (self.phase is RtlPhase.LAND and fc.landed) or (
            self.phase is RtlPhase.FINAL and fc.guidance.leg_done)


class Rtl(ModeHandler):
    """Return to launch (see ``ReturnToLaunch``); disarm on touchdown."""

    mode = Mode.RTL
    needs_position = True

    def __init__(self, fc: Controller) -> None:
        super().__init__(fc)
        self.rtl = ReturnToLaunch(fc)

    def enter(self, previous: Mode) -> None:
        self.rtl.start()

    def update(self, dt: float) -> None:
        self.rtl.update(dt)

    def on_landed(self) -> None:
        self.fc.disarm(reason="landed")
