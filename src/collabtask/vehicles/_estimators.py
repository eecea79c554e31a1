"""Cost estimators: how a kind of vehicle gets to a target, and what that takes.

Theory of operation
-------------------
An estimator answers two questions for one vehicle kind, vectorised over the
approach headings of a bid grid (paper Section 3, Figure 4):

* :meth:`CostEstimator.approach` -- the shortest path to the target that
  crosses it moving on each heading: its length (m) and the minimum time to
  fly it (s).  This is the inner edge of the paper's "central tower": no
  arrival before it is feasible.
* :meth:`CostEstimator.effort` -- for an arrival ``duration`` seconds after
  the vehicle is free, the fuel used and the distance covered.  A vehicle
  that can stop (rotorcraft, ground) travels at full speed and waits at the
  target burning ``burn_idle``; a fixed-wing aircraft cannot stop, so it
  first flies the same path slower (down to ``min_speed``) and beyond that
  loiters, covering more distance (paper Section 4: "a later time means
  loitering").  Both are non-decreasing in ``duration`` because
  ``burn_idle <= burn_rate``, which is what makes costs rise with delay
  (paper Figure 6).

Estimators are strategies chosen by name (``VehicleKind.estimator``) from
:data:`ESTIMATORS`, in the manner of aioquic's congestion-control registry:
a small ABC with keyword-only arguments and a dict of classes.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from collabtask.costs import FloatArray

from ._dubins import dubins_lengths
from ._kinds import VehicleKind

__all__ = [
    "ESTIMATORS",
    "Approach",
    "CostEstimator",
    "FixedWingEstimator",
    "GroundEstimator",
    "Pose",
    "RotorcraftEstimator",
    "get_estimator",
]


@dataclass(frozen=True, slots=True)
class Pose:
    """A position (m) and heading (deg, 0 = +x, counter-clockwise)."""

    x: float
    y: float
    heading: float


@dataclass(frozen=True, slots=True)
class Approach:
    """Shortest approach to a target, one entry per requested heading."""

    length: FloatArray
    """Path length, metres."""
    min_duration: FloatArray
    """Shortest time to fly it from when the vehicle is free, seconds."""


def _wrap_deg(a: FloatArray | float) -> FloatArray:
    """Absolute angle difference folded into [0, 180] degrees."""
    return np.abs((np.asarray(a, dtype=np.float64) + 180.0) % 360.0 - 180.0)


class CostEstimator(ABC):
    """Kinematics and consumables of one family of vehicles (see module docstring)."""

    name: ClassVar[str]
    heading_matters: ClassVar[bool] = True
    """False when the approach does not depend on the heading (ground vehicles)."""

    @abstractmethod
    def approach(
        self,
        *,
        kind: VehicleKind,
        start: Pose,
        target: tuple[float, float],
        headings: FloatArray,
    ) -> Approach:
        """Shortest approach from ``start`` crossing ``target`` on each of ``headings`` (deg)."""

    def effort(
        self, *, kind: VehicleKind, approach: Approach, duration: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Fuel used and distance covered arriving ``duration`` s after the vehicle is free.

        ``duration`` broadcasts against the approach arrays (shape ``(T, H)``
        against ``(H,)``).  Values are only meaningful where ``duration >=
        approach.min_duration``.  The default is a vehicle that can stop:
        travel at full speed, then wait at ``burn_idle``.
        """
        travel = approach.min_duration
        wait = np.maximum(duration - travel, 0.0)
        fuel = kind.burn_rate * travel + kind.burn_idle * wait
        return fuel, np.broadcast_to(approach.length, np.shape(fuel)).astype(np.float64)


class FixedWingEstimator(CostEstimator):
    """Fixed-wing aircraft: shortest Dubins paths at the minimum turn radius.

    The turn radius is taken at its minimum for all speeds (a conservative
    simplification: slower flight would allow tighter turns).
    """

    name = "fixed-wing"

    def approach(
        self,
        *,
        kind: VehicleKind,
        start: Pose,
        target: tuple[float, float],
        headings: FloatArray,
    ) -> Approach:
        radius = kind.min_turn_radius
        if radius > 0:
            length = dubins_lengths(
                (start.x, start.y, math.radians(start.heading)),
                target,
                np.radians(headings),
                radius,
            )
        else:
            length = np.full(
                np.shape(headings), math.hypot(target[0] - start.x, target[1] - start.y)
            )
        return Approach(length, length / kind.max_speed)

    def effort(
        self, *, kind: VehicleKind, approach: Approach, duration: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        # It cannot stop: first stretch the same path by flying slower, down to
        # min_speed; any further delay is a loiter at min_speed.
        slowest = (
            approach.length / kind.min_speed
            if kind.min_speed > 0
            else np.full_like(approach.length, np.inf)
        )
        moving = np.clip(duration, approach.min_duration, slowest)
        loiter = np.maximum(duration - moving, 0.0)
        fuel = kind.burn_rate * moving + kind.burn_idle * loiter
        distance = approach.length + kind.min_speed * loiter
        return fuel, distance


class RotorcraftEstimator(CostEstimator):
    """Rotorcraft: turn in place, fly straight to a run-in point, then along the heading.

    To cross the target moving on heading ``h`` it flies to the point
    ``approach_distance`` before the target on that line, turns in place to
    ``h`` and runs in.  It can hover, so waiting costs only ``burn_idle``.
    """

    name = "rotorcraft"

    def approach(
        self,
        *,
        kind: VehicleKind,
        start: Pose,
        target: tuple[float, float],
        headings: FloatArray,
    ) -> Approach:
        length, turn_time = self._route(kind, start, target, headings)
        return Approach(length, length / kind.max_speed + turn_time)

    @staticmethod
    def _route(
        kind: VehicleKind, start: Pose, target: tuple[float, float], headings: FloatArray
    ) -> tuple[FloatArray, FloatArray | float]:
        """Straight-line length (m) to the run-in point and along it, and the turning time (s)."""
        h = np.radians(headings)
        a = kind.approach_distance
        px = target[0] - a * np.cos(h)
        py = target[1] - a * np.sin(h)
        leg = np.hypot(px - start.x, py - start.y)
        bearing = np.degrees(np.arctan2(py - start.y, px - start.x))
        # No first turn is needed when already at the run-in point.
        turn1 = np.where(leg > 1e-9, _wrap_deg(bearing - start.heading), 0.0)
        turn2 = np.where(
            leg > 1e-9, _wrap_deg(headings - bearing), _wrap_deg(headings - start.heading)
        )
        if a == 0:
            turn2 = np.zeros_like(turn2)
        turn_time = (turn1 + turn2) / kind.turn_rate if kind.turn_rate > 0 else 0.0
        return leg + a, turn_time


class GroundEstimator(RotorcraftEstimator):
    """Ground vehicle: a rotorcraft's route on the ground, every metre x ``detour_factor``.

    It turns in place, drives to the point ``approach_distance`` before the
    target on the crossing heading, turns to it and drives through, so that it
    crosses on the heading it was awarded (a three-phase mission's corridors
    hold on the ground too); the road is ``detour_factor`` times the straight
    line.  A kind with no ``approach_distance`` cannot keep a heading: it
    drives straight at the target, and every heading costs the same.
    """

    name = "ground"

    def approach(
        self,
        *,
        kind: VehicleKind,
        start: Pose,
        target: tuple[float, float],
        headings: FloatArray,
    ) -> Approach:
        line, turn_time = self._route(kind, start, target, headings)
        length = line * kind.detour_factor
        return Approach(length, length / kind.max_speed + turn_time)


ESTIMATORS: dict[str, type[CostEstimator]] = {
    cls.name: cls for cls in (FixedWingEstimator, RotorcraftEstimator, GroundEstimator)
}
"""Cost estimators by name; ``VehicleKind.estimator`` picks one."""


def get_estimator(name: str) -> CostEstimator:
    """An instance of the estimator registered as ``name``."""
    try:
        return ESTIMATORS[name]()
    except KeyError:
        raise KeyError(f"unknown estimator {name!r}; known: {sorted(ESTIMATORS)}") from None
