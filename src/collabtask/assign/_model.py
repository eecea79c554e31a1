"""The assignment problem: bids, coupling constraints, solutions, and their preparation.

Theory of operation
-------------------
The Task Assigner of the paper (Section 3, Figure 2) "computes a minimum cost
assignment of tasks and constraints based on the bids": every executable task
gets one bidder *and* one sample point of its constraint axes (time over
target, approach heading, ...), and the coupling constraints between tasks
(:mod:`collabtask.tasks`: time offsets, heading separation, distinct
vehicles, time windows) must hold between the chosen points.

:func:`prepare` turns a :class:`Problem` into solver-ready arrays once, so
that every solver works on the same canonical data:

* bids of each task are sorted by vehicle id, so the result never depends on
  the order bids arrived in (deterministic tie-breaking);
* each task's cost grid is reshaped to ``(vehicle, time, heading, rest)``;
  a task without a time (heading) axis gets a dummy axis of length 1, and
  axes no constraint refers to ("rest") are minimised out up front, which is
  exact because nothing couples them;
* time windows are unary, so they are applied as ``inf`` masks;
* tasks linked by no constraint are independent: the problem is split into
  connected *groups*, each solved on its own.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
import numpy.typing as npt

from collabtask.costs import Axis, CostFunction, FloatArray
from collabtask.tasks import (
    Constraint,
    DistinctVehicles,
    HeadingSeparation,
    TimeOffset,
    TimeWindow,
)

__all__ = [
    "EPS",
    "Assignment",
    "Bid",
    "Group",
    "GroupResult",
    "Prepared",
    "Problem",
    "Solution",
    "TaskData",
    "heading_distance",
    "prepare",
]

IntArray = npt.NDArray[np.intp]
BoolArray = npt.NDArray[np.bool_]

EPS = 1e-6
"""Tolerance (seconds, degrees) when comparing sample values against constraint bounds.

Sample values are ``start + step * i`` in floating point, so an exact 5 s
offset between two 5 s grids may come out as 4.999999999; comparisons allow
this much slack.
"""


@dataclass(frozen=True)
class Bid:
    """One vehicle's bid for one task: its cost function over the task's axes."""

    vehicle: str
    """Bidding vehicle's id."""
    task: int
    """Index of the task in the problem (``0 <= task < n_tasks``)."""
    cost: CostFunction
    """Cost over the task's constraint axes; ``inf`` marks infeasible points."""


@dataclass(frozen=True)
class Problem:
    """An assignment problem: tasks ``0..n_tasks-1``, the bids, and coupling constraints."""

    n_tasks: int
    bids: tuple[Bid, ...]
    constraints: tuple[Constraint, ...] = ()


@dataclass(frozen=True)
class Assignment:
    """One task's award: the winning vehicle, its constraint values and its cost there."""

    task: int
    vehicle: str
    values: Mapping[str, float]
    """Constraint values by axis name, e.g. ``{"time": 20.0, "heading": 45.0}``."""
    cost: float
    """The winner's (possibly interpolated) cost at ``values``."""


@dataclass(frozen=True)
class Solution:
    """A solver's answer.

    When ``feasible`` is false, ``assignments`` is empty and ``total_cost``
    is ``inf`` -- except for the ``greedy`` baseline, which keeps the
    assignments it chose so that a benchmark can report what it would have
    done; its ``reason`` then lists the constraints they break.
    """

    feasible: bool
    assignments: tuple[Assignment, ...]
    """One per task, sorted by task index."""
    total_cost: float
    reason: str | None
    """Why no assignment exists (which task had no eligible bid, which constraint failed)."""
    solver: str


# --------------------------------------------------------------------------- #
# Prepared, solver-ready data


@dataclass(frozen=True)
class TaskData:
    """One task's bids as dense arrays, canonically ordered."""

    index: int
    axes: tuple[Axis, ...]
    vehicles: tuple[str, ...]
    """Bidders, sorted by id."""
    cost: FloatArray
    """``(V, T, H)``: minimum over the unconstrained axes, time windows applied."""
    rest_arg: IntArray
    """``(V, T, H)``: flat index into the unconstrained axes achieving ``cost``."""
    times: FloatArray
    """``(T,)`` time sample values (``[0.0]`` when the task has no time axis)."""
    headings: FloatArray
    """``(H,)`` heading sample values (``[0.0]`` when the task has no heading axis)."""
    time_axis: int | None
    heading_axis: int | None
    rest_shape: tuple[int, ...]
    rest_axes: tuple[int, ...]
    """Positions in ``axes`` of the unconstrained axes, in order."""

    def values_at(self, t: int, h: int, v: int) -> dict[str, float]:
        """Constraint values of grid point ``(t, h)`` for vehicle ``v``'s best rest point."""
        out: dict[str, float] = {}
        if self.time_axis is not None:
            out[self.axes[self.time_axis].name] = float(self.times[t])
        if self.heading_axis is not None:
            out[self.axes[self.heading_axis].name] = float(self.headings[h])
        if self.rest_axes:
            idx = np.unravel_index(int(self.rest_arg[v, t, h]), self.rest_shape)
            for pos, i in zip(self.rest_axes, idx, strict=True):
                out[self.axes[pos].name] = self.axes[pos].value(int(i))
        return {a.name: out[a.name] for a in self.axes}


@dataclass(frozen=True)
class Group:
    """A connected set of tasks and the constraints among them (local task numbering)."""

    tasks: tuple[TaskData, ...]
    """Tasks of the group, in increasing problem index."""
    vehicles: tuple[str, ...]
    """Union of the group's bidders, sorted; ``vindex`` maps into it."""
    vindex: tuple[IntArray, ...]
    """Per task, the group-wide index of each of its bidders (increasing)."""
    offsets: tuple[tuple[int, int, float, float], ...]
    """``(a, b, lo, hi)``: ``lo <= time_b - time_a <= hi`` (local indices)."""
    separations: tuple[tuple[int, int, float], ...]
    """``(a, b, min_deg)``: periodic heading distance ``>= min_deg``."""
    distinct: tuple[tuple[int, int], ...]
    """Pairs ``(a, b)``, ``a < b``, that must use different vehicles."""
    constraints: tuple[Constraint, ...] = field(default=())
    """The original constraints, for diagnostics."""

    def time_compat(self, a: int, b: int) -> BoolArray | None:
        """``(T_a, T_b)`` boolean matrix of consistent time pairs, or None if unconstrained."""
        ta, tb = self.tasks[a].times, self.tasks[b].times
        out: BoolArray | None = None
        for x, y, lo, hi in self.offsets:
            if (x, y) == (a, b):
                d = tb[None, :] - ta[:, None]
            elif (x, y) == (b, a):
                d = ta[:, None] - tb[None, :]
            else:
                continue
            ok = (d >= lo - EPS) & (d <= hi + EPS)
            out = ok if out is None else out & ok
        return out

    def heading_compat(self, a: int, b: int) -> BoolArray | None:
        """``(H_a, H_b)`` boolean matrix of separated heading pairs, or None if unconstrained."""
        ha, hb = self.tasks[a].headings, self.tasks[b].headings
        out: BoolArray | None = None
        for x, y, min_deg in self.separations:
            if {x, y} != {a, b}:
                continue
            ok = heading_distance(ha[:, None], hb[None, :]) >= min_deg - EPS
            out = ok if out is None else out & ok
        return out

    def must_differ(self, a: int, b: int) -> bool:
        return (min(a, b), max(a, b)) in self.distinct


@dataclass(frozen=True)
class GroupResult:
    """A solver's choice for one group: per local task ``(vehicle idx in task, t, h)``."""

    choice: tuple[tuple[int, int, int], ...] | None
    """``None`` when the group is infeasible."""
    reason: str | None = None


@dataclass(frozen=True)
class Prepared:
    """A validated problem, split into independent groups."""

    problem: Problem
    tasks: tuple[TaskData, ...]
    groups: tuple[Group, ...]


def heading_distance(a: npt.ArrayLike, b: npt.ArrayLike) -> FloatArray:
    """Periodic angular distance in degrees, in ``[0, 180]``."""
    d = np.abs(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)) % 360.0
    return np.minimum(d, 360.0 - d)


def _axis_pos(axes: tuple[Axis, ...], name: str) -> int | None:
    for i, a in enumerate(axes):
        if a.name == name:
            return i
    return None


def _validate(problem: Problem) -> dict[int, list[Bid]]:
    n = problem.n_tasks
    if not isinstance(n, int) or n < 0:
        raise ValueError(f"n_tasks must be an integer >= 0, got {n!r}")
    by_task: dict[int, list[Bid]] = {i: [] for i in range(n)}
    for k, bid in enumerate(problem.bids):
        if not isinstance(bid, Bid):
            raise ValueError(f"bids[{k}]: expected a Bid, got {type(bid).__name__}")
        if not isinstance(bid.task, int) or not 0 <= bid.task < n:
            raise ValueError(f"bids[{k}] ({bid.vehicle!r}): task {bid.task!r} is not in 0..{n - 1}")
        if not isinstance(bid.cost, CostFunction):
            raise ValueError(f"bids[{k}] ({bid.vehicle!r}): cost must be a CostFunction")
        by_task[bid.task].append(bid)
    for t, bids in by_task.items():
        seen: set[str] = set()
        for bid in bids:
            if bid.vehicle in seen:
                raise ValueError(f"task {t}: vehicle {bid.vehicle!r} bid more than once")
            seen.add(bid.vehicle)
            if bid.cost.axes != bids[0].cost.axes:
                raise ValueError(
                    f"task {t}: bids must share the task's axes; {bids[0].vehicle!r} bid over "
                    f"{bids[0].cost.axes}, {bid.vehicle!r} over {bid.cost.axes}"
                )

    def need_axis(ci: int, task: int, name: str) -> None:
        bids = by_task[task]
        if bids and _axis_pos(bids[0].cost.axes, name) is None:
            raise ValueError(
                f"constraints[{ci}]: task {task} has no {name!r} axis "
                f"(its axes: {[a.name for a in bids[0].cost.axes]})"
            )

    def check_index(ci: int, what: str, task: object) -> None:
        if not isinstance(task, int) or not 0 <= task < n:
            raise ValueError(
                f"constraints[{ci}]: {what} {task!r} is not a task index in 0..{n - 1}"
            )

    for ci, c in enumerate(problem.constraints):
        if isinstance(c, TimeOffset):
            check_index(ci, "first", c.first)
            check_index(ci, "second", c.second)
            if c.first == c.second:
                raise ValueError(
                    f"constraints[{ci}]: time offset between task {c.first} and itself"
                )
            if not (math.isfinite(c.lo) and math.isfinite(c.hi)) or c.lo > c.hi:
                raise ValueError(f"constraints[{ci}]: need finite lo <= hi, got {c.lo}..{c.hi}")
            need_axis(ci, c.first, "time")
            need_axis(ci, c.second, "time")
        elif isinstance(c, HeadingSeparation):
            check_index(ci, "first", c.first)
            check_index(ci, "second", c.second)
            if c.first == c.second:
                raise ValueError(
                    f"constraints[{ci}]: heading separation between task {c.first} and itself"
                )
            if not math.isfinite(c.min_deg) or c.min_deg < 0:
                raise ValueError(f"constraints[{ci}]: min_deg must be >= 0, got {c.min_deg}")
            need_axis(ci, c.first, "heading")
            need_axis(ci, c.second, "heading")
        elif isinstance(c, DistinctVehicles):
            for t in c.tasks:
                check_index(ci, "task", t)
            if len(set(c.tasks)) != len(c.tasks):
                raise ValueError(f"constraints[{ci}]: repeated task in {c.tasks}")
        elif isinstance(c, TimeWindow):
            check_index(ci, "task", c.task)
            if math.isnan(c.lo) or math.isnan(c.hi) or c.lo > c.hi:
                raise ValueError(f"constraints[{ci}]: need lo <= hi, got {c.lo}..{c.hi}")
            need_axis(ci, c.task, "time")
        else:
            raise ValueError(f"constraints[{ci}]: unknown constraint type {type(c).__name__}")
    return by_task


def _task_data(index: int, bids: list[Bid], windows: list[TimeWindow]) -> TaskData:
    bids = sorted(bids, key=lambda b: b.vehicle)
    if not bids:
        return TaskData(
            index=index,
            axes=(),
            vehicles=(),
            cost=np.full((0, 1, 1), np.inf),
            rest_arg=np.zeros((0, 1, 1), dtype=np.intp),
            times=np.zeros(1),
            headings=np.zeros(1),
            time_axis=None,
            heading_axis=None,
            rest_shape=(),
            rest_axes=(),
        )
    axes = bids[0].cost.axes
    tpos = _axis_pos(axes, "time")
    hpos = _axis_pos(axes, "heading")
    rest = tuple(i for i in range(len(axes)) if i not in (tpos, hpos))
    stacked = np.stack([b.cost.values for b in bids])  # (V, *axes)
    order = [*(1 + i for i in ([tpos] if tpos is not None else [])),
             *(1 + i for i in ([hpos] if hpos is not None else [])),
             *(1 + i for i in rest)]  # fmt: skip
    arr = np.transpose(stacked, (0, *order))
    t_n = axes[tpos].count if tpos is not None else 1
    h_n = axes[hpos].count if hpos is not None else 1
    rest_shape = tuple(axes[i].count for i in rest)
    arr = arr.reshape(len(bids), t_n, h_n, -1)
    if arr.shape[3] == 1:
        # No unconstrained axis (the usual case): nothing to minimise out.
        rest_arg = np.zeros(arr.shape[:3], dtype=np.intp)
        cost = arr[..., 0]
    else:
        rest_arg = np.argmin(arr, axis=3).astype(np.intp)
        cost = np.min(arr, axis=3)
    times = axes[tpos].values() if tpos is not None else np.zeros(1)
    headings = axes[hpos].values() if hpos is not None else np.zeros(1)
    for w in windows:
        outside = (times < w.lo - EPS) | (times > w.hi + EPS)
        if outside.any():
            cost = cost.copy() if not cost.flags.writeable else cost
            cost[:, outside, :] = np.inf
    cost = np.ascontiguousarray(cost)
    return TaskData(
        index=index,
        axes=axes,
        vehicles=tuple(b.vehicle for b in bids),
        cost=cost,
        rest_arg=rest_arg,
        times=times,
        headings=headings,
        time_axis=tpos,
        heading_axis=hpos,
        rest_shape=rest_shape,
        rest_axes=rest,
    )


def prepare(problem: Problem) -> Prepared:
    """Validate ``problem`` (``ValueError`` naming what is wrong) and split it into groups."""
    by_task = _validate(problem)
    n = problem.n_tasks
    windows: dict[int, list[TimeWindow]] = {i: [] for i in range(n)}
    parent = list(range(n))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    def union(a: int, b: int) -> None:
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)

    for c in problem.constraints:
        if isinstance(c, TimeWindow):
            windows[c.task].append(c)
        elif isinstance(c, TimeOffset | HeadingSeparation):
            union(c.first, c.second)
        elif isinstance(c, DistinctVehicles):
            for t in c.tasks[1:]:
                union(c.tasks[0], t)
    tasks = tuple(_task_data(i, by_task[i], windows[i]) for i in range(n))
    members: dict[int, list[int]] = {}
    for i in range(n):
        members.setdefault(find(i), []).append(i)
    groups: list[Group] = []
    for root in sorted(members):
        idx = members[root]
        local = {g: k for k, g in enumerate(idx)}
        vehicles = tuple(sorted({v for i in idx for v in tasks[i].vehicles}))
        vpos = {v: k for k, v in enumerate(vehicles)}
        vindex = tuple(np.array([vpos[v] for v in tasks[i].vehicles], dtype=np.intp) for i in idx)
        offsets: list[tuple[int, int, float, float]] = []
        seps: list[tuple[int, int, float]] = []
        distinct: set[tuple[int, int]] = set()
        cons: list[Constraint] = []
        for c in problem.constraints:
            if isinstance(c, TimeOffset) and c.first in local:
                offsets.append((local[c.first], local[c.second], float(c.lo), float(c.hi)))
                cons.append(c)
            elif isinstance(c, HeadingSeparation) and c.first in local:
                seps.append((local[c.first], local[c.second], float(c.min_deg)))
                cons.append(c)
            elif isinstance(c, DistinctVehicles) and c.tasks and c.tasks[0] in local:
                loc = sorted(local[t] for t in c.tasks)
                distinct.update((a, b) for ai, a in enumerate(loc) for b in loc[ai + 1 :])
                cons.append(c)
            elif isinstance(c, TimeWindow) and c.task in local:
                cons.append(c)
        groups.append(
            Group(
                tasks=tuple(tasks[i] for i in idx),
                vehicles=vehicles,
                vindex=vindex,
                offsets=tuple(offsets),
                separations=tuple(seps),
                distinct=tuple(sorted(distinct)),
                constraints=tuple(cons),
            )
        )
    return Prepared(problem=problem, tasks=tasks, groups=tuple(groups))


def frozen_values(values: Mapping[str, float]) -> Mapping[str, float]:
    """A read-only copy of constraint values."""
    return MappingProxyType(dict(values))
