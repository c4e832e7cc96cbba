"""What a mode needs of the flight controller (``Controller``) and of the mission runner (``AutoMission``).

The modes, the landing and return behaviours and the mission runner are written against these protocols,
not against ``vfc.flight_controller.FlightController``: the controller imports the modes, and nothing here
imports it back (tests/unit/test_architecture.py forbids the cycle, even for the type checker). Members the
modes only read are properties; the ones they set are attributes.
"""

from __future__ import annotations

from typing import Protocol

from vfc.config import ControlConfig
from vfc.control.model import VehicleModel
from vfc.control.position import PositionController
from vfc.guidance import Guidance
from vfc.mission.items import Mission, RallyPoints
from vfc.params import ParamRegistry
from vfc.types import CommandResult, LandedState, Mode, NavEstimate, Severity, Sticks


class AutoMission(Protocol):
    """The mission runner as AUTO drives it (``vfc.mission.runner.MissionRunner``)."""

    @property
    def landing(self) -> bool:
        """The current item lands (NAV_LAND, NAV_RETURN_TO_LAUNCH)."""

    def can_start_from_ground(self) -> bool:
        """Whether the mission can start on the ground now."""

    def start(self) -> None:
        """Start or resume the mission at the current item."""

    def pause(self) -> None:
        """Stop flying the mission (a mode change)."""

    def pause_on_track(self) -> CommandResult:
        """DO_PAUSE_CONTINUE 0."""

    def resume_on_track(self) -> CommandResult:
        """DO_PAUSE_CONTINUE 1."""

    def wants_takeoff(self) -> bool:
        """On the ground: whether the mission wants to take off now."""

    def update(self, dt: float) -> None:
        """One navigation tick of AUTO in the air."""

    def update_on_ground(self) -> None:
        """One navigation tick of AUTO armed on the ground."""

    def verify_touchdown(self) -> None:
        """The vehicle landed on a landing item: let the mission verify it (and complete)."""


class Controller(Protocol):
    """The flight controller as the modes see it: its estimate, configuration, guidance and position
    control, its state, and the shared flying primitives."""

    landed_state: LandedState
    home_local: tuple[float, float, float]
    home_geo: tuple[float, float, float]

    @property
    def time(self) -> float:
        """Simulated time of the current tick [s]."""

    @property
    def est(self) -> NavEstimate:
        """The navigation estimate."""

    @property
    def cfg(self) -> ControlConfig:
        """The frozen configuration."""

    @property
    def params(self) -> ParamRegistry:
        """The parameter registry (settings not yet in ``cfg``)."""

    @property
    def model(self) -> VehicleModel:
        """What the controller assumes about the airframe."""

    @property
    def guidance(self) -> Guidance:
        """The position reference's behaviour."""

    @property
    def position_control(self) -> PositionController:
        """The position controller (eq. (25)-(29))."""

    @property
    def armed(self) -> bool:
        """Motors armed."""

    @property
    def landed(self) -> bool:
        """On the ground (the land detector's verdict)."""

    @property
    def taking_off(self) -> bool:
        """A takeoff is climbing to its altitude."""

    @property
    def takeoff_on_setpoint(self) -> bool:
        """A GUIDED position target above the ground takes off (PX4's OFFBOARD)."""

    @property
    def pilot(self) -> Sticks | None:
        """The latest pilot sticks, if any."""

    @property
    def mode(self) -> Mode:
        """The active mode."""

    @property
    def mission(self) -> Mission:
        """The installed mission."""

    @property
    def rally(self) -> RallyPoints:
        """The rally points RTL may return to."""

    @property
    def mission_runner(self) -> AutoMission:
        """The mission runner AUTO flies."""

    def emit(self, severity: Severity, text: str, kind: str = "info", index: int = -1) -> None:
        """Record an event."""

    def fly_reference(self, dt: float) -> None:
        """Advance the guidance and track its reference."""

    def fly_attitude(self, roll: float, pitch: float, yaw_rate: float, thrust: float | None,
                     climb_rate: float | None, dt: float) -> None:
        """Fly lean angles and a yaw rate with a thrust or a held climb rate."""

    def hold_yaw(self, yaw: float) -> None:
        """The heading ``fly_attitude`` holds from now."""

    def hold_position_here(self) -> None:
        """Bumpless start of a position mode."""

    def start_takeoff(self, alt: float) -> CommandResult:
        """Climb vertically to ``alt`` metres above home."""

    def takeoff_complete(self) -> bool:
        """True once a takeoff reached its altitude."""

    def disarm(self, force: bool = False, reason: str = "") -> CommandResult:
        """Disarm (on the ground)."""

    def alt_above_home(self) -> float:
        """Estimated altitude above home [m]."""

    def local_from_global(self, lat: float, lon: float, alt_rel_home: float) -> tuple[float, float, float]:
        """ENU position of a latitude/longitude at an altitude above home."""

    def global_from_local(self, pos: tuple[float, float, float]) -> tuple[float, float, float]:
        """Latitude, longitude and altitude AMSL of an ENU position."""
