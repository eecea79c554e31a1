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
vehicle cost more, as in the paper's Figure 5.  A task without a heading
axis is approached along the bearing (no second turn).

Pending tasks chain (as :class:`collabtask.vehicles.VehicleBidder`'s do): the
vehicle's pending tasks, in time order, are a schedule, and a new task fits
into any gap of it.  At a performance time ``t`` between two pending tasks
the vehicle leaves the earlier one (at its time plus its duration, from its
target on its heading), must reach the new target by ``t``, and after the new
task's duration must still reach the later one by that one's time.  The
travel part of the cost is what the task adds to the schedule: the leg in
(from the earlier task, or from where the vehicle is before its first one)
plus the leg on to the later one, less the direct leg between them, so a
vehicle passing by bids low.  ``min_gap`` seconds are kept between
commitments on top of that.

It honours the vehicle's capabilities and payload, and names lower-priority
commitments that an award would displace: those are not chained through (an
award may push them out), and :meth:`DistanceDelayBidder.displaced` names the
ones the awarded values collide with.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from collabtask.costs import CostFunction, FloatArray
from collabtask.tasks import Commitment, ExecutableTask

__all__ = ["DistanceDelayBidder"]

_TIME_EPS = 1e-9


def _ang_diff(a: FloatArray | float, b: FloatArray | float) -> FloatArray:
    """Absolute difference of headings in degrees, in [0, 180]."""
    d = np.abs((np.asarray(a, dtype=np.float64) - b + 180.0) % 360.0 - 180.0)
    return np.asarray(d, dtype=np.float64)


class _Stop:
    """Where and when the vehicle is free: its start, or the end of a pending task."""

    __slots__ = ("fixed_heading", "free", "heading", "time", "x", "y")

    def __init__(
        self, x: float, y: float, heading: float, time: float, free: float, fixed: bool
    ) -> None:
        self.x, self.y, self.heading = x, y, heading
        self.time = time
        """The pending task's performance time (``-inf`` for the start)."""
        self.free = free
        """When it can leave: that time plus the task's duration."""
        self.fixed_heading = fixed
        """Whether the pending task is crossed on an awarded heading."""


class DistanceDelayBidder:
    """Implements :class:`collabtask.tasks.Bidder` for a vehicle at a fixed start state.

    ``ready_at`` is the mission time from which the vehicle may move (it bids
    as though it left its start no earlier); by default it may leave at once.
    ``time_cost`` is the cost of each second the task is performed later than the
    vehicle could first leave (urgency: with it, an earlier performance wins over a
    shorter trip).
    """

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
        ready_at: float = -math.inf,
        time_cost: float = 0.0,
    ) -> None:
        if not speed > 0:
            raise ValueError(f"speed must be > 0, got {speed}")
        for name, value in (
            ("turn_radius", turn_radius),
            ("wait_cost", wait_cost),
            ("min_gap", min_gap),
            ("time_cost", time_cost),
        ):
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value}")
        self.x, self.y, self.heading = float(x), float(y), float(heading)
        self.speed = float(speed)
        self.turn_radius = float(turn_radius)
        self.wait_cost = float(wait_cost)
        self.min_gap = float(min_gap)
        self.capabilities = capabilities
        """``None`` means the vehicle can do any kind of task."""
        self.payload = dict(payload or {})
        self.ready_at = float(ready_at)
        self.time_cost = float(time_cost)

    def _can_do(self, task: ExecutableTask, commitments: Sequence[Commitment]) -> bool:
        if self.capabilities is not None and not task.capabilities <= self.capabilities:
            return False
        for item, amount in task.consumes.items():
            committed = sum(c.task.consumes.get(item, 0.0) for c in commitments)
            if self.payload.get(item, 0.0) - committed < amount:
                return False
        return True

    def _leg(
        self,
        x: float,
        y: float,
        heading: FloatArray | float,
        target: tuple[float, float],
        approach: FloatArray | float | None,
    ) -> FloatArray:
        """Seconds from ``(x, y)`` moving on ``heading`` to ``target``, crossing it on
        ``approach`` (``None``: along the bearing); broadcast over the heading arrays."""
        dx, dy = target[0] - x, target[1] - y
        dist = math.hypot(dx, dy)
        bearing = math.degrees(math.atan2(dy, dx)) if dist > 0 else heading
        turn = np.radians(_ang_diff(bearing, heading))
        if approach is not None:
            turn = turn + np.radians(_ang_diff(approach, bearing))
        return np.asarray((dist + self.turn_radius * turn) / self.speed, dtype=np.float64)

    def earliest(self, task: ExecutableTask, now: float, headings: FloatArray) -> FloatArray:
        """Earliest arrival time at ``task.location`` for each approach heading, from the start."""
        leg = self._leg(self.x, self.y, self.heading, task.location, headings)
        return np.asarray(max(now, self.ready_at) + leg, dtype=np.float64)

    def _kept(self, task: ExecutableTask, commitments: Sequence[Commitment]) -> list[Commitment]:
        """Commitments it chains through: timed and not displaceable by ``task``."""
        kept = [c for c in commitments if "time" in c.values and c.task.priority >= task.priority]
        return sorted(kept, key=lambda c: float(c.values["time"]))

    def _stops(self, now: float, kept: list[Commitment]) -> list[_Stop]:
        """The start, then every pending task in ``kept`` (time order) as a place to leave."""
        stops = [_Stop(self.x, self.y, self.heading, -math.inf, max(now, self.ready_at), False)]
        for c in kept:
            t = float(c.values["time"])
            prev = stops[-1]
            x, y = float(c.task.location[0]), float(c.task.location[1])
            fixed = "heading" in c.values
            if fixed:
                h = float(c.values["heading"])
            else:
                dx, dy = x - prev.x, y - prev.y
                h = math.degrees(math.atan2(dy, dx)) if (dx or dy) else prev.heading
            stops.append(_Stop(x, y, h, t, t + c.task.duration, fixed))
        return stops

    def _grid(
        self,
        task: ExecutableTask,
        now: float,
        kept: list[Commitment],
        times: FloatArray,
        headings: FloatArray | None,
    ) -> FloatArray:
        """Cost per (time, heading) sample, ``inf`` where ``task`` does not fit the schedule.

        ``times`` are sorted; without ``headings`` the result has one column.  The
        samples between two pending tasks (or before the first, after the last) are a
        slice of ``times``: each such gap is priced once, as a whole.
        """
        stops = self._stops(now, kept)
        cols = 1 if headings is None else len(headings)
        out = np.full((len(times), cols), np.inf)
        t0 = max(now, self.ready_at)
        bounds = [s.time for s in stops[1:]]
        cuts = [0, *np.searchsorted(times, bounds, side="left").tolist(), len(times)]
        for j, prev in enumerate(stops):
            lo, hi = cuts[j], cuts[j + 1]
            if lo >= hi:
                continue
            t = times[lo:hi, None]
            leg = self._leg(prev.x, prev.y, prev.heading, task.location, headings)
            earliest = prev.free + np.atleast_1d(leg)[None, :]
            fit = t + _TIME_EPS >= earliest
            added = np.broadcast_to(np.atleast_1d(leg)[None, :], fit.shape)
            if j + 1 < len(stops):
                nxt = stops[j + 1]
                if headings is None:
                    dx, dy = task.location[0] - prev.x, task.location[1] - prev.y
                    out_h: FloatArray | float = (
                        math.degrees(math.atan2(dy, dx)) if (dx or dy) else prev.heading
                    )
                else:
                    out_h = headings
                on = nxt.heading if nxt.fixed_heading else None
                back = np.atleast_1d(self._leg(*task.location, out_h, (nxt.x, nxt.y), on))
                direct = float(self._leg(prev.x, prev.y, prev.heading, (nxt.x, nxt.y), on))
                fit &= t + task.duration + back[None, :] <= nxt.time + _TIME_EPS
                added = added + back[None, :] - direct
            cost = np.maximum(added, 0.0)
            if self.wait_cost:
                cost = cost + self.wait_cost * (t - earliest)
            if self.time_cost and math.isfinite(t0):
                cost = cost + self.time_cost * np.maximum(t - t0, 0.0)
            out[lo:hi] = np.where(fit, cost, np.inf)
        if self.min_gap > 0:
            for c in kept:
                out[np.abs(times - float(c.values["time"])) < self.min_gap] = np.inf
        return out

    def cost(
        self, task: ExecutableTask, *, now: float, commitments: Sequence[Commitment]
    ) -> CostFunction | None:
        """The travel time it adds to the schedule, plus ``wait_cost`` per second of waiting
        and ``time_cost`` per second from now; ``inf`` where the task does not fit the
        schedule of pending tasks."""
        if not self._can_do(task, commitments):
            return None
        by_name = {a.name: a for a in task.axes}
        shape = tuple(a.count for a in task.axes)
        h_axis = by_name.get("heading")
        headings = None if h_axis is None else h_axis.values()
        t_axis = by_name.get("time")
        if t_axis is None:
            hs = np.full(shape, self.heading) if headings is None else headings
            return CostFunction(task.axes, np.maximum(self.earliest(task, now, hs) - now, 0.0))
        grid = self._grid(task, now, self._kept(task, commitments), t_axis.values(), headings)
        if [a.name for a in task.axes] == ["heading", "time"]:
            grid = grid.T
        return CostFunction(task.axes, np.maximum(grid, 0.0).reshape(shape))

    def displaced(
        self,
        task: ExecutableTask,
        values: Mapping[str, float],
        *,
        commitments: Sequence[Commitment],
    ) -> list[str]:
        """Lower-priority commitments the award at ``values`` collides with.

        A lower-priority commitment is displaced when the award would not fit the
        schedule with it kept (its time too close, or no time to fly between).
        """
        t = values.get("time")
        if t is None:
            return []
        h = values.get("heading")
        headings = None if h is None else np.array([float(h)])
        keep = self._kept(task, commitments)
        out = []
        for c in commitments:
            if c.task.priority >= task.priority or "time" not in c.values:
                continue
            trial = sorted([*keep, c], key=lambda x: float(x.values["time"]))
            fits = self._grid(task, -math.inf, trial, np.array([float(t)]), headings)
            if not np.isfinite(fits[0, 0]):
                out.append(c.task_id)
        return out
