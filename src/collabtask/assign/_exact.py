"""``exact``: the proven optimum over the sample points (first version: top-k reduction)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ._brute import BruteForce
from ._model import Group, GroupResult, TaskData
from ._solver import Solver, register

__all__ = ["Exact"]


def _keep_top(group: Group) -> Group:
    """Keep, per task and grid point, only the ``d + 1`` cheapest bidders.

    ``d`` is the number of other tasks the task's vehicle must differ from.
    Exchange argument: if an optimal solution gives task ``i`` at point ``p``
    a vehicle outside its ``d + 1`` best at ``p``, at most ``d`` of those best
    are taken by tasks that must differ from ``i``, so one is free and no
    costlier; swapping it in keeps every constraint (points are unchanged)
    and does not increase the cost.
    """
    tasks = []
    for i, td in enumerate(group.tasks):
        d = sum(1 for a, b in group.distinct if i in (a, b))
        keep = d + 1
        if td.cost.shape[0] <= keep:
            tasks.append(td)
            continue
        # stable order: cost, then vehicle id (index order)
        order = np.argsort(td.cost, axis=0, kind="stable")[:keep]
        used = np.unique(order)
        mask = np.full(td.cost.shape, np.inf)
        np.put_along_axis(mask, order, 0.0, axis=0)
        cost = (td.cost + mask)[used]
        tasks.append(
            TaskData(
                index=td.index,
                axes=td.axes,
                vehicles=tuple(td.vehicles[k] for k in used),
                cost=cost,
                rest_arg=td.rest_arg[used],
                times=td.times,
                headings=td.headings,
                time_axis=td.time_axis,
                heading_axis=td.heading_axis,
                rest_shape=td.rest_shape,
                rest_axes=td.rest_axes,
            )
        )
    vind = tuple(
        gv[np.searchsorted(np.array(orig.vehicles), np.array(new.vehicles))]
        if new.vehicles
        else gv[:0]
        for gv, orig, new in zip(group.vindex, group.tasks, tasks, strict=True)
    )
    return Group(
        tasks=tuple(tasks),
        vehicles=group.vehicles,
        vindex=vind,
        offsets=group.offsets,
        separations=group.separations,
        distinct=group.distinct,
        constraints=group.constraints,
    )


class Exact(Solver):
    """Optimum over the sample points."""

    name: ClassVar[str] = "exact"

    def solve_group(self, group: Group) -> GroupResult:
        reduced = _keep_top(group)
        res = BruteForce().solve_group(reduced)
        if res.choice is None:
            return res
        out = []
        for td_new, td_old, (v, t, h) in zip(reduced.tasks, group.tasks, res.choice, strict=True):
            out.append((td_old.vehicles.index(td_new.vehicles[v]), t, h))
        return GroupResult(tuple(out))


register(Exact())
