"""Where to draw each simulated vehicle.

The simulator's executors decide when a vehicle performs a task; whether
they also fly a track depends on the executor (a kinematic fixed-wing
executor is being added in ``sim/_flight.py``).  The console draws what the
executor exposes when it exposes a pose -- an attribute ``state`` holding, or
a method returning, an object with ``x``, ``y``, ``heading`` (degrees, 0 = +x,
counter-clockwise) and ``fuel`` -- and otherwise a *display track*: a
turn-rate-limited flight from the vehicle's start pose toward its earliest
pending task, timed to arrive at the awarded time from the awarded heading,
and a loiter when it has nothing to do.  The display track is only a
picture; it never feeds back into the simulation.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from collabtask.sim import Vehicle
from collabtask.tasks import Commitment
from collabtask.vehicles import VehicleKind, load_vehicle_kinds

__all__ = ["DisplayTrack", "VehicleView"]

_TRAIL_POINTS = 90
_TRAIL_EVERY = 1.0  # mission seconds between trail points
_STEP = 0.2  # integration step (mission seconds)


@dataclass(frozen=True, slots=True)
class VehicleView:
    """One vehicle as the page draws it."""

    id: str
    kind: str
    x: float
    y: float
    heading: float
    fuel: float | None
    """Fuel left, or ``None`` when the kind has no fuel model."""
    fuel_capacity: float | None
    alive: bool
    trail: tuple[tuple[float, float], ...]
    task: str
    """Task id it is flying to (``""`` if none)."""
    modelled: bool
    """True when the pose is the console's display track, not the executor's."""
    accepted: int | None = None
    """Datagrams its node accepted so far (``None``: unknown, e.g. no telemetry)."""
    refused: int | None = None
    """Datagrams its node refused (undecodable, nonsensical, failing authentication)."""
    refusal: str = ""
    """Its node's most frequent refusal reason (``""``: none, or unknown)."""
    started: bool = True
    """False before a simulated vehicle's start time (not alive, and not lost either)."""


def _kinds() -> dict[str, VehicleKind]:
    return dict(load_vehicle_kinds())


_KINDS: dict[str, VehicleKind] | None = None


def _kind(name: str) -> VehicleKind | None:
    global _KINDS
    if _KINDS is None:
        _KINDS = _kinds()
    return _KINDS.get(name)


def _wrap(deg: float) -> float:
    return deg % 360.0


def _turn(current: float, wanted: float, limit: float) -> float:
    diff = (wanted - current + 180.0) % 360.0 - 180.0
    return _wrap(current + max(-limit, min(limit, diff)))


class DisplayTrack:
    """The display pose of one vehicle, integrated forward as mission time passes."""

    def __init__(self, vehicle: Vehicle) -> None:
        self.vehicle = vehicle
        self.kind = _kind(vehicle.kind)
        x, y, heading = vehicle.at
        self.x, self.y, self.heading = float(x), float(y), _wrap(float(heading))
        capacity = self.kind.fuel_capacity if self.kind is not None else math.inf
        self.capacity: float | None = capacity if math.isfinite(capacity) else None
        self.fuel: float | None = vehicle.fuel if vehicle.fuel is not None else self.capacity
        self.t = vehicle.start
        self.trail: list[tuple[float, float]] = [(self.x, self.y)]
        self._trail_t = self.t
        self.goal = ""
        self.lost_at: float | None = None

    # ---- kinematics

    def _speeds(self) -> tuple[float, float]:
        k = self.kind
        top = self.vehicle.speed or (k.max_speed if k is not None else 25.0)
        low = min(k.min_speed, top) if k is not None else 0.0
        return low, top

    def _turn_limit(self, speed: float, dt: float) -> float:
        k = self.kind
        if k is None or k.min_turn_radius <= 0 or speed <= 0:
            return 360.0
        return math.degrees(speed / k.min_turn_radius) * dt

    def _burn(self, dt: float, flying: bool) -> None:
        if self.fuel is None or self.kind is None:
            return
        rate = self.kind.burn_rate if flying else self.kind.burn_idle
        self.fuel = max(0.0, self.fuel - rate * dt)

    def _step(self, t: float, dt: float, goal: Commitment | None) -> None:
        low, top = self._speeds()
        if goal is None:
            # Loiter: a fixed wing circles at its slowest speed, others hold.
            if low > 0:
                self.heading = _turn(self.heading, self.heading + 90.0, self._turn_limit(low, dt))
                self._move(low, dt)
            self._burn(dt, flying=False)
            return
        tx, ty = goal.task.location
        when = goal.values.get("time", t)
        approach = goal.values.get("heading")
        dist = math.hypot(tx - self.x, ty - self.y)
        aim_x, aim_y = tx, ty
        if approach is not None and self.kind is not None:
            # Aim at an entry point behind the target on the awarded heading so the
            # vehicle crosses the target flying that heading (its corridor).
            lead = max(self.kind.min_turn_radius * 1.5, 150.0)
            if dist > lead * 1.2:
                aim_x = tx - lead * math.cos(math.radians(approach))
                aim_y = ty - lead * math.sin(math.radians(approach))
        left = max(when - t, 1e-6)
        speed = max(low, min(top, dist / left)) if dist > 1.0 else low
        wanted = math.degrees(math.atan2(aim_y - self.y, aim_x - self.x))
        self.heading = _turn(self.heading, wanted, self._turn_limit(max(speed, 1.0), dt))
        self._move(min(speed, dist / dt) if dist < speed * dt else speed, dt)
        self._burn(dt, flying=True)

    def _move(self, speed: float, dt: float) -> None:
        h = math.radians(self.heading)
        self.x += speed * dt * math.cos(h)
        self.y += speed * dt * math.sin(h)

    # ---- the view

    def view(
        self, now: float, alive: bool, executor: Any, commitments: Iterable[Commitment]
    ) -> VehicleView:
        """Advance to ``now`` and describe the vehicle."""
        pending = sorted(commitments, key=lambda c: c.values.get("time", now))
        goal = pending[0] if pending else None
        self.goal = goal.task_id if goal is not None else ""
        pose = _executor_pose(executor) if alive else None
        if not alive:
            if self.lost_at is None and now >= self.vehicle.start:
                self.lost_at = now
            self.t = max(self.t, now)
        elif pose is not None:
            self.x, self.y, self.heading, fuel = pose
            if fuel is not None:
                self.fuel = fuel
            self.t = now
        else:
            self.lost_at = None
            while self.t < now - 1e-9:
                dt = min(_STEP, now - self.t)
                self._step(self.t, dt, goal)
                self.t += dt
        if now - self._trail_t >= _TRAIL_EVERY and alive:
            self._trail_t = now
            self.trail.append((round(self.x, 1), round(self.y, 1)))
            del self.trail[:-_TRAIL_POINTS]
        return VehicleView(
            id=self.vehicle.id,
            kind=self.vehicle.kind,
            x=self.x,
            y=self.y,
            heading=self.heading,
            fuel=self.fuel,
            fuel_capacity=self.capacity,
            alive=alive and now >= self.vehicle.start,
            trail=tuple(self.trail),
            task=self.goal,
            modelled=pose is None,
            started=now >= self.vehicle.start,
        )


def _executor_pose(executor: Any) -> tuple[float, float, float, float | None] | None:
    """``(x, y, heading, fuel)`` from an executor that exposes its vehicle's state."""
    if executor is None:
        return None
    state = getattr(executor, "state", None)
    if callable(state):
        state = state()
    if state is None:
        return None
    try:
        x, y, heading = float(state.x), float(state.y), float(state.heading)
    except (AttributeError, TypeError, ValueError):
        return None
    fuel = getattr(state, "fuel", None)
    return x, y, _wrap(heading), float(fuel) if isinstance(fuel, int | float) else None
