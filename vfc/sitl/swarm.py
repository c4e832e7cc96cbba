"""``Swarm``: several simulated vehicles in one world, stepped on one integer tick clock.

Every ``step()`` is one controller tick of every vehicle, in order (vehicle 0 .. N-1): all vehicles step
tick k before any steps tick k + 1, and each vehicle's observers (its MAVLink bridge, its log) run right
after its own tick, as in a single ``Simulation``. Usable in-process without sockets: ``swarm.vehicles[i]``
is vehicle i's ``Vehicle`` (the command API of a single vehicle), ``swarm.sims[i]`` its ``Simulation``.

One world:

* one wind field: every airframe takes its wind from one ``SharedWind`` (the swarm's ``WindModel``, gusts
  from one generator seeded by ``wind_seed``, advanced once per tick), so all vehicles feel the same wind at
  the same tick; a vehicle's SIM_WIND_* parameters do not change it (``set_wind`` does).
* one frame: vehicle i's home (``sim.config.home``) sits at ``origins[i]``, ENU metres on the tangent plane
  of the swarm's origin (default vehicle 0's home); ``world_position(i)`` = origin + its local truth position.
* collisions: two vehicles whose airframe spheres (radius: the arm length) overlap in truth collide. The
  collision is recorded (``collisions``, ``listeners``), announced by both controllers as an EMERGENCY event
  (in each vehicle's log and STATUSTEXT) and crashes both as the controller's crash check does: crash
  latched (pre-arm then refuses until a reboot), disarmed in the air, so both fall. Each pair collides once.
  Checked after every tick (``collision_period`` = 1) or every ``collision_period`` controller ticks (a
  sharded swarm checks at its barriers). Spheres overlapping at the start are a placement error (with
  collisions off they may overlap).

Same simulations, wind and seeds give the same swarm flight, bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from sim.environment import WindModel, WindState
from sim.geodesy import Home, LocalTangentPlane
from vfc.sitl.simulation import Simulation
from vfc.types import Severity
from vfc.vehicle import Vehicle


class SharedWind:
    """One wind field for many airframes (``Quadcopter.share_wind``): the airframes read it; only the swarm
    advances it (``tick``) or changes it (``set``); an airframe's own ``advance``/``set_model`` do nothing."""

    def __init__(self, model: WindModel, seed: int) -> None:
        self._state = WindState(model, np.random.default_rng(seed))

    @property
    def model(self) -> WindModel:
        """The swarm's wind model."""
        return self._state.model

    def velocity(self) -> tuple[float, float, float]:
        """The wind now, ENU [m/s] (the same everywhere)."""
        return self._state.velocity()

    def advance(self, dt: float) -> None:
        """An airframe's step: nothing (``tick`` advances the shared gusts once per swarm tick)."""

    def set_model(self, model: WindModel) -> None:
        """An airframe's SIM_WIND_* change: nothing (the world's wind is the swarm's, ``set``)."""

    def tick(self, dt: float) -> None:
        """Advance the gusts by one swarm tick."""
        self._state.advance(dt)

    def set(self, model: WindModel) -> None:
        """Change the world's wind (gusts keep their current value)."""
        self._state.set_model(model)


@dataclass(frozen=True)
class Collision:
    """Two vehicles' airframe spheres overlapped at ``time`` (indices into the swarm, their sysids, the
    distance between their centres [m] and the midpoint in the swarm frame, ENU [m])."""

    time: float
    a: int
    b: int
    sysid_a: int
    sysid_b: int
    distance: float
    position: tuple[float, float, float]


def sysid_of(sim: Simulation) -> int:
    """The vehicle's MAVLink system id (its SYSID_THISMAV)."""
    return int(sim.params["SYSID_THISMAV"])


class Swarm:
    """N simulations on one tick clock in one world (module doc).

    Args:
        sims: fresh simulations (not stepped yet), all with the same loop rates.
        origin: the swarm frame's origin (default: the first vehicle's home).
        wind: the world's wind (default: the first vehicle's ``config.wind``).
        wind_seed: seed of the shared gusts.
        collisions: False = vehicles pass through each other.
        collision_period: controller ticks between collision checks (1: every tick; a sharded swarm,
            ``vfc.app.swarm_shards``, checks at its barriers, and its re-simulation with the same period).
    """

    def __init__(self, sims: Sequence[Simulation], origin: Home | None = None, wind: WindModel | None = None,
                 wind_seed: int = 0, collisions: bool = True, collision_period: int = 1) -> None:
        if not sims:
            raise ValueError("a swarm needs at least one vehicle")
        first = sims[0]
        for i, sim in enumerate(sims):
            if sim.tick != 0:
                raise ValueError(f"vehicle {i} has already been stepped (tick {sim.tick}); a swarm starts fresh")
            if (sim.base_rate, sim.ctrl_ticks) != (first.base_rate, first.ctrl_ticks):
                raise ValueError(f"vehicle {i} runs its controller at {sim.base_rate / sim.ctrl_ticks:g} Hz on a "
                                 f"{sim.base_rate:g} Hz clock, vehicle 0 at {first.base_rate / first.ctrl_ticks:g} Hz "
                                 f"on {first.base_rate:g} Hz: one swarm clock needs the same rates")
        self.sims: list[Simulation] = list(sims)
        self.base_rate = first.base_rate
        self.ctrl_ticks = first.ctrl_ticks
        self.tick = 0
        self.origin = origin or first.config.home
        plane = LocalTangentPlane(self.origin)
        self.origins = np.array([plane.enu_from_geodetic(s.config.home.lat_deg, s.config.home.lon_deg,
                                                         s.config.home.alt_m) for s in self.sims])
        self.wind = SharedWind(wind or first.config.wind, wind_seed)
        for sim in self.sims:
            sim.quad.share_wind(self.wind)
        self.collisions_enabled = collisions
        if collision_period < 1:
            raise ValueError(f"collision_period must be >= 1 controller tick, got {collision_period}")
        self._collision_ticks = collision_period * self.ctrl_ticks
        self.collisions: list[Collision] = []
        self.listeners: list[Callable[[Collision], None]] = []
        self._collided: set[tuple[int, int]] = set()
        self._axis = 0
        self._axis_period = round(self.base_rate / self.ctrl_ticks) * self.ctrl_ticks   # ticks of about 1 s
        self._refresh_reach()
        overlapping = self._overlaps() if collisions else []   # passing through each other, they may start so
        if overlapping:
            i, j, d = overlapping[0]
            raise ValueError(f"vehicles {i} and {j} (sysid {sysid_of(self.sims[i])} and {sysid_of(self.sims[j])}) "
                             f"start {d:.2f} m apart: their airframe spheres overlap (place them apart)")

    # --- the clock -----------------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time of the swarm [s] (a rebooted vehicle's own clock restarts at 0)."""
        return self.tick / self.base_rate

    @property
    def vehicles(self) -> list[Vehicle]:
        """Each vehicle's command API, by index."""
        return [sim.vehicle for sim in self.sims]

    def __len__(self) -> int:
        return len(self.sims)

    def step(self) -> None:
        """One controller tick of every vehicle (vehicle 0 first), then the collision check."""
        self.wind.tick(self.ctrl_ticks / self.base_rate)
        for sim in self.sims:
            sim.step()
        self.tick += self.ctrl_ticks
        if self.collisions_enabled and len(self.sims) > 1 and self.tick % self._collision_ticks == 0:
            self._check_collisions()

    def run(self, seconds: float, until: Callable[[Swarm], bool] | None = None) -> bool:
        """Step for ``seconds`` of simulated time, or until ``until(swarm)`` is true (then return True)."""
        end = self.tick + round(seconds * self.base_rate)
        while self.tick < end:
            self.step()
            if until is not None and until(self):
                return True
        return False

    def set_wind(self, model: WindModel) -> None:
        """Change the world's wind, for every vehicle at once."""
        self.wind.set(model)
        for sim in self.sims:
            sim.quad.share_wind(self.wind)

    def replace(self, index: int, sim: Simulation) -> None:
        """Put a fresh simulation in vehicle ``index``'s place (a reboot: same home, its own clock from 0)."""
        if (sim.base_rate, sim.ctrl_ticks) != (self.base_rate, self.ctrl_ticks):
            raise ValueError("the new simulation runs at other loop rates than the swarm")
        sim.quad.share_wind(self.wind)
        self.sims[index] = sim
        self._collided = {pair for pair in self._collided if index not in pair}
        self._refresh_reach()

    # --- one world -----------------------------------------------------------------------------------------
    def world_position(self, index: int) -> tuple[float, float, float]:
        """Vehicle ``index``'s true position in the swarm frame, ENU [m]."""
        p, o = self.sims[index].quad.position, self.origins[index]
        return (float(o[0] + p[0]), float(o[1] + p[1]), float(o[2] + p[2]))

    def world_positions(self) -> np.ndarray:
        """Every vehicle's true position in the swarm frame, ENU [m], shape (N, 3) (``world_points`` as an array)."""
        return np.array(self.world_points())

    def _refresh_reach(self) -> None:
        self._radii = [sim.airframe.arm_length for sim in self.sims]
        self._max_reach = 2.0 * max(self._radii)
        self._quads = [sim.quad for sim in self.sims]
        self._origin_list = [tuple(float(c) for c in o) for o in self.origins]

    def _overlaps(self) -> list[tuple[int, int, float]]:
        """Pairs (i < j) whose spheres overlap now, with their distance (``find_overlaps``; the sweep's axis,
        east or north, is the one of the larger spread, re-chosen once a second)."""
        if self.tick % self._axis_period == 0:
            self._axis = sweep_axis(self.world_points())
        axis = self._axis
        along = [o[axis] + q.position[axis] for o, q in zip(self._origin_list, self._quads)]
        return find_overlaps(along, self.world_points, self._radii, self._max_reach)

    def world_points(self) -> list[tuple[float, float, float]]:
        """Every vehicle's true position in the swarm frame, ENU [m], as tuples (what the collision check uses)."""
        return [(o[0] + p[0], o[1] + p[1], o[2] + p[2])
                for o, p in zip(self._origin_list, [q.position for q in self._quads])]

    def _check_collisions(self) -> None:
        for i, j, distance in self._overlaps():
            if (i, j) in self._collided:
                continue
            self._collided.add((i, j))
            event = collision_of(self.time, i, j, sysid_of(self.sims[i]), sysid_of(self.sims[j]), distance,
                                 self.world_position(i), self.world_position(j))
            self.collisions.append(event)
            crash(self.sims[i], event.sysid_b, distance)
            crash(self.sims[j], event.sysid_a, distance)
            for listener in self.listeners:
                listener(event)


def sweep_axis(points: Sequence[tuple[float, float, float]]) -> int:
    """The axis (0 east, 1 north) along which ``points`` spread more: the one ``find_overlaps`` sweeps."""
    spread = [max(p[k] for p in points) - min(p[k] for p in points) for k in (0, 1)]
    return 0 if spread[0] >= spread[1] else 1


def find_overlaps(along: Sequence[float], points_of: Callable[[], Sequence[tuple[float, float, float]]],
                  radii: Sequence[float], reach: float) -> list[tuple[int, int, float]]:
    """Pairs (i < j, sorted) of spheres (radii ``radii``, centres ``points_of()``, asked for only when two are
    within reach along the axis, ``along``: their coordinates on it) that overlap, with the distance between
    their centres; ``reach`` >= any two radii summed. Sort and sweep: a pair within reach along the axis has
    every pair between them in the sorted order within reach too, so only the points whose next one in the
    order is within reach start a sweep: a spread-out swarm costs one nearly sorted sort and one pass of N
    subtractions, instead of N^2 / 2 distances. The pairs found do not depend on the axis."""
    order = sorted(range(len(along)), key=along.__getitem__)
    ranked = [along[i] for i in order]
    starts = [k for k in range(len(ranked) - 1) if ranked[k + 1] - ranked[k] < reach]
    if not starts:
        return []
    points, hits = points_of(), []
    for k in starts:
        i = order[k]
        pi = points[i]
        for m in range(k + 1, len(order)):
            if ranked[m] - ranked[k] >= reach:
                break
            j = order[m]
            pj = points[j]
            dx, dy, dz = pj[0] - pi[0], pj[1] - pi[1], pj[2] - pi[2]
            d2 = dx * dx + dy * dy + dz * dz
            r = radii[i] + radii[j]
            if d2 < r * r:
                hits.append((min(i, j), max(i, j), math.sqrt(d2)))
    return sorted(hits)


def collision_of(time: float, i: int, j: int, sysid_i: int, sysid_j: int, distance: float,
                 at_i: Sequence[float], at_j: Sequence[float]) -> Collision:
    """The ``Collision`` of vehicles i < j, whose centres are at ``at_i`` and ``at_j`` (swarm frame, ENU m)."""
    (ax, ay, az), (bx, by, bz) = at_i, at_j
    return Collision(time, i, j, sysid_i, sysid_j, distance,
                     (float((ax + bx) / 2), float((ay + by) / 2), float((az + bz) / 2)))


def crash(sim: Simulation, other_sysid: int, distance: float) -> None:
    """The collision as the controller's crash check handles a crash (``vfc.failsafe.check_crash``): crash
    latched, an EMERGENCY event, the crash failsafe raised, disarmed in the air (the motors stop)."""
    fc = sim.fc
    fc.crashed = True
    fc.emit(Severity.EMERGENCY, f"Crash: collision with vehicle {other_sysid} ({distance:.2f} m): Disarming",
            "collision")
    fc.failsafes.add("crash")
    fc.disarm(force=True, reason="collision")
