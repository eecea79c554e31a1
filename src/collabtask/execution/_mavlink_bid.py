"""What a MAVLink body bids with: the kind's cost model, through the gate its approach flies.

The body's timed approach (:mod:`._mavlink_eta`) crosses a target on the
assigned heading by flying through a gate ``run_in`` metres upstream of it.
A fixed wing's bid must price that path, not the bare Dubins path to the
target (which may turn onto the heading at the very target): the
:class:`GatedFixedWingEstimator` is the fixed-wing estimator with the run-in
added -- the Dubins path to the gate on the heading, then the run-in, the
kind's ``approach_distance``.  Rotorcraft already bid a run-in
(:class:`~collabtask.vehicles.RotorcraftEstimator`).  :class:`MavlinkBidder`
bids nothing while the autopilot cannot fly an award.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from collabtask.costs import CostFunction, FloatArray
from collabtask.tasks import Commitment, ExecutableTask
from collabtask.vehicles import (
    Approach,
    CostEstimator,
    FixedWingEstimator,
    Pose,
    VehicleBidder,
    VehicleKind,
    VehicleState,
    dubins_lengths,
)

__all__ = ["GatedBidder", "GatedFixedWingEstimator", "MavlinkBidder"]


class GatedFixedWingEstimator(FixedWingEstimator):
    """A fixed wing that flies a straight run-in of ``approach_distance`` m before the target."""

    name = "fixed-wing"

    def approach(
        self,
        *,
        kind: VehicleKind,
        start: Pose,
        target: tuple[float, float],
        headings: FloatArray,
    ) -> Approach:
        run_in = kind.approach_distance
        radius = kind.min_turn_radius
        h = np.radians(np.asarray(headings, dtype=np.float64))
        gx = target[0] - run_in * np.cos(h)
        gy = target[1] - run_in * np.sin(h)
        pose = (start.x, start.y, math.radians(start.heading))
        if radius > 0:
            to_gate = np.array(
                [
                    float(dubins_lengths(pose, (float(x), float(y)), [float(t)], radius)[0])
                    for x, y, t in zip(gx.ravel(), gy.ravel(), h.ravel(), strict=True)
                ]
            ).reshape(h.shape)
        else:
            to_gate = np.hypot(gx - start.x, gy - start.y)
        length = np.asarray(to_gate + run_in, dtype=np.float64)
        return Approach(length, length / kind.max_speed)


class GatedBidder(VehicleBidder):
    """The kind's :class:`~collabtask.vehicles.VehicleBidder` pricing a fixed wing's approach
    through the gate (:class:`GatedFixedWingEstimator`).  Not a registered estimator:
    only a MAVLink body flies a gate, and every registered estimator has a flight model."""

    def __init__(self, kind: VehicleKind, state: Callable[[], VehicleState]) -> None:
        super().__init__(kind, state)
        self._estimator: CostEstimator = GatedFixedWingEstimator()

    @property
    def estimator(self) -> CostEstimator:
        return self._estimator


class MavlinkBidder:
    """The kind's cost model (:class:`~collabtask.vehicles.VehicleBidder`), silent while
    ``unready()`` names a reason or the target lies outside the fence."""

    def __init__(
        self,
        inner: VehicleBidder,
        unready: Callable[[], str | None],
        fence: float,
        stats: Counter[str],
    ) -> None:
        self.inner = inner
        self._unready = unready
        self._fence = fence
        self._stats = stats

    def cost(
        self, task: ExecutableTask, *, now: float, commitments: Sequence[Commitment]
    ) -> CostFunction | None:
        why = self._unready()
        if why is None and math.hypot(*task.location) > self._fence:
            why = "fence"
        if why is not None:
            self._stats[f"mavlink.no_bid.{why.split()[0]}"] += 1
            return None
        return self.inner.cost(task, now=now, commitments=commitments)

    def displaced(
        self,
        task: ExecutableTask,
        values: Mapping[str, float],
        *,
        commitments: Sequence[Commitment],
    ) -> list[str]:
        return self.inner.displaced(task, values, commitments=commitments)
