"""A simple distance-and-delay cost estimator for simulated vehicles.

This is the stand-in Cost Estimator (paper Figure 2) a body of kind ``"simple"`` bids with:
no richer estimator from :mod:`collabtask.vehicles` is available for that
kind.  It keeps the shape of the paper's Figures 4 and 6: a
performance time earlier than the vehicle can reach the target is infeasible
(``inf``, the "central tower"); at the earliest reachable time the cost is the
travel time; every second of waiting after that adds ``wait_cost``.  The
earliest reachable time depends on the approach heading through a crude
turn model (turning onto the bearing, then onto the approach heading, each
along an arc of radius ``turn_radius``), so headings pointing away from the
vehicle cost more, as in the paper's Figure 5.

It honours the vehicle's capabilities and payload, keeps ``min_gap`` seconds
between its commitments, and names lower-priority commitments that an award
would displace.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from collabtask.costs import CostFunction, FloatArray
from collabtask.tasks import Commitment, ExecutableTask

__all__ = ["DistanceDelayBidder"]


def _ang_diff(a: FloatArray | float, b: float) -> FloatArray:
    """Absolute difference of headings in degrees, in [0, 180]."""
    d = np.abs((np.asarray(a, dtype=np.float64) - b + 180.0) % 360.0 - 180.0)
    return np.asarray(d, dtype=np.float64)


class DistanceDelayBidder:
    """Implements :class:`collabtask.tasks.Bidder` for a vehicle at a fixed start state."""

    def __init__(
        self,
        *,
        x: float,
        y: float,
        heading: float,
        speed: float = 25.0,
        turn_radius: float = 100.0,
        wait_cost: float = 2.0,
        min_gap: float = 5.0,
        capabilities: frozenset[str] | None = None,
        payload: Mapping[str, float] | None = None,
    ) -> None:
        if not speed > 0:
            raise ValueError(f"speed must be > 0, got {speed}")
        self.x, self.y, self.heading = float(x), float(y), float(heading)
        self.speed = float(speed)
        self.turn_radius = float(turn_radius)
        self.wait_cost = float(wait_cost)
        self.min_gap = float(min_gap)
        self.capabilities = capabilities
        """``None`` means the vehicle can do any kind of task."""
        self.payload = dict(payload or {})

    def _can_do(self, task: ExecutableTask, commitments: Sequence[Commitment]) -> bool:
        if self.capabilities is not None and not task.capabilities <= self.capabilities:
            return False
        for item, amount in task.consumes.items():
            committed = sum(c.task.consumes.get(item, 0.0) for c in commitments)
            if self.payload.get(item, 0.0) - committed < amount:
                return False
        return True

    def earliest(self, task: ExecutableTask, now: float, headings: FloatArray) -> FloatArray:
        """Earliest arrival time at ``task.location`` for each approach heading."""
        dx, dy = task.location[0] - self.x, task.location[1] - self.y
        dist = math.hypot(dx, dy)
        bearing = math.degrees(math.atan2(dy, dx)) if dist > 0 else self.heading
        turn = math.radians(float(_ang_diff(bearing, self.heading))) + np.radians(
            _ang_diff(headings, bearing)
        )
        return np.asarray(now + (dist + self.turn_radius * turn) / self.speed, dtype=np.float64)

    def cost(
        self, task: ExecutableTask, *, now: float, commitments: Sequence[Commitment]
    ) -> CostFunction | None:
        """Travel time plus ``wait_cost`` per second of waiting; ``inf`` when unreachable."""
        if not self._can_do(task, commitments):
            return None
        shape = tuple(a.count for a in task.axes)
        names = [a.name for a in task.axes]
        grids = np.meshgrid(*(a.values() for a in task.axes), indexing="ij")
        by_name = dict(zip(names, grids, strict=True))
        headings = by_name.get("heading")
        if headings is None:
            headings = np.full(shape, self.heading)
        earliest = self.earliest(task, now, headings)
        times = by_name.get("time")
        if times is None:
            values = earliest - now
        else:
            values = np.where(
                times + 1e-9 >= earliest,
                (earliest - now) + self.wait_cost * (times - earliest),
                np.inf,
            )
            for c in commitments:
                if c.task.priority < task.priority:
                    continue  # displaceable: the award may push it out (see displaced)
                t = c.values.get("time")
                if t is not None:
                    values = np.where(np.abs(times - t) < self.min_gap, np.inf, values)
        return CostFunction(task.axes, np.maximum(values, 0.0))

    def displaced(
        self,
        task: ExecutableTask,
        values: Mapping[str, float],
        *,
        commitments: Sequence[Commitment],
    ) -> list[str]:
        """Lower-priority commitments within ``min_gap`` of the awarded time."""
        t = values.get("time")
        if t is None:
            return []
        return [
            c.task_id
            for c in commitments
            if c.task.priority < task.priority
            and "time" in c.values
            and abs(c.values["time"] - t) < self.min_gap
        ]
