"""Refinement of the chosen constraint values between sample points (``refine=True``).

Theory of operation
-------------------
The paper (Section 3) notes that evaluating bids only at sample points
"precludes generating optimal solutions": an offset window of 3..8 s on a
5 s grid can only be met at 5 s, and the true optimum may sit between
samples.  Each bid's :meth:`CostFunction.interpolate` is multilinear between
samples, so once the vehicles are fixed the assigner can move every task's
values off the grid.

The method is coordinate descent on the interpolated total cost, keeping
the vehicles the solver chose:

* take one task and one of its axes, holding every other value fixed;
* the values that axis may take without breaking any constraint form one
  interval around the current value: its time window, the windows implied
  by each time offset to a coupled sibling's current time, and the grid's
  range; for headings, the arc around the current heading left free by the
  separations to the siblings' current headings;
* restricted to that axis the interpolated cost is piecewise linear with
  breakpoints at the samples, so its minimum over the interval is attained
  at a sample inside it or at one of the interval's ends: evaluating those
  points (vectorised) gives the exact 1-D optimum, no golden-section
  tolerance needed;
* a move is accepted only when it lowers the cost strictly; sweeps over all
  tasks and axes repeat until none improves (or a sweep limit).

Every accepted point lies inside the interval, so every constraint keeps
holding, and every accepted move lowers the total, so the result never
costs more than the sampled solution.  The final solution is checked again
with :func:`violations`; should that ever fail (it cannot, short of a bug),
the unrefined assignment is returned.
"""

from __future__ import annotations

import math

import numpy as np

from collabtask.costs import Axis, CostFunction, FloatArray
from collabtask.tasks import HeadingSeparation, TimeOffset, TimeWindow

from ._check import violations
from ._model import Assignment, Prepared, Solution, frozen_values

__all__ = ["refine_solution"]

MAX_SWEEPS = 25
"""Coordinate-descent sweeps over every task and axis (each one never raises the cost)."""

_IMPROVE = 1e-12
"""Relative decrease a move needs to be accepted (ignores rounding noise)."""


def _wrap(x: FloatArray | float) -> FloatArray:
    """Angles into ``(-180, 180]``."""
    return 180.0 - np.mod(180.0 - np.asarray(x, dtype=np.float64), 360.0)


def _time_interval(
    task: int, axis: Axis, values: list[dict[str, float]], prepared: Prepared
) -> tuple[float, float]:
    lo, hi = axis.start, axis.start + axis.step * (axis.count - 1)
    lo, hi = min(lo, hi), max(lo, hi)
    for c in prepared.problem.constraints:
        if isinstance(c, TimeWindow) and c.task == task:
            lo, hi = max(lo, c.lo), min(hi, c.hi)
        elif isinstance(c, TimeOffset) and c.first == task:
            other = values[c.second]["time"]  # t_other - t in [lo, hi]
            lo, hi = max(lo, other - c.hi), min(hi, other - c.lo)
        elif isinstance(c, TimeOffset) and c.second == task:
            other = values[c.first]["time"]  # t - t_other in [lo, hi]
            lo, hi = max(lo, other + c.lo), min(hi, other + c.hi)
    return lo, hi


def _heading_offsets(
    task: int, current: float, values: list[dict[str, float]], prepared: Prepared
) -> tuple[float, float]:
    """Free arc around ``current`` as offsets ``[lo, hi]`` (degrees, ``lo <= 0 <= hi``)."""
    lo, hi = -180.0, 180.0
    for c in prepared.problem.constraints:
        if not isinstance(c, HeadingSeparation) or task not in (c.first, c.second):
            continue
        if c.min_deg <= 0.0:
            continue
        other = values[c.second if c.first == task else c.first]["heading"]
        d = float(_wrap(other - current))
        s = c.min_deg
        if d >= 0.0:  # the sibling's forbidden arc [d - s, d + s] lies ahead
            hi = min(hi, d - s)
            lo = max(lo, d + s - 360.0)
        if d <= 0.0:
            lo = max(lo, d + s)
            hi = min(hi, d - s + 360.0)
    return min(lo, 0.0), max(hi, 0.0)


def _candidates(
    cost: CostFunction, values: dict[str, float], name: str, xs: FloatArray
) -> FloatArray:
    """Interpolated cost at ``values`` with axis ``name`` set to each of ``xs``."""
    points = {a.name: np.full(xs.shape, values[a.name]) for a in cost.axes}
    points[name] = xs
    return cost.interpolate_many(points)


def _best_on_axis(
    task: int,
    axis: Axis,
    cost: CostFunction,
    values: list[dict[str, float]],
    current_cost: float,
    prepared: Prepared,
) -> tuple[float, float] | None:
    """The best value of ``axis`` for ``task`` in its free interval, if it beats ``current``."""
    cur = values[task][axis.name]
    samples = axis.values()
    if axis.name == "heading" and axis.periodic:
        lo, hi = _heading_offsets(task, cur, values, prepared)
        offs = _wrap(samples - cur)
        inside = offs[(offs > lo) & (offs < hi)]
        xs = np.mod(cur + np.concatenate([[lo, hi], inside]), 360.0)
    else:
        if axis.name == "time":
            lo, hi = _time_interval(task, axis, values, prepared)
        else:
            lo = min(axis.start, axis.start + axis.step * (axis.count - 1))
            hi = max(axis.start, axis.start + axis.step * (axis.count - 1))
        lo, hi = min(lo, cur), max(hi, cur)  # the sampled value may sit EPS outside
        inside = samples[(samples > lo) & (samples < hi)]
        xs = np.concatenate([[lo, hi], inside])
    got = _candidates(cost, values[task], axis.name, xs)
    k = int(np.argmin(got))
    best = float(got[k])
    if not math.isfinite(best) or best >= current_cost - _IMPROVE * max(1.0, abs(current_cost)):
        return None
    return float(xs[k]), best


def refine_solution(prepared: Prepared, chosen: list[Assignment]) -> list[Assignment]:
    """Move ``chosen``'s constraint values between samples to lower the interpolated cost.

    Vehicles are kept; values change only inside intervals where every
    constraint still holds; each accepted move lowers the total (see the
    module docstring).  Returns new assignments (sorted by task).
    """
    problem = prepared.problem
    bids = {(b.task, b.vehicle): b.cost for b in problem.bids}
    by_task = {a.task: a for a in chosen}
    funcs = [bids[(t, by_task[t].vehicle)] for t in range(problem.n_tasks)]
    values = [dict(by_task[t].values) for t in range(problem.n_tasks)]
    costs = [funcs[t].interpolate(values[t]) for t in range(problem.n_tasks)]
    for _ in range(MAX_SWEEPS):
        improved = False
        for t in range(problem.n_tasks):
            for axis in funcs[t].axes:
                if axis.count < 2:
                    continue
                move = _best_on_axis(t, axis, funcs[t], values, costs[t], prepared)
                if move is not None:
                    values[t][axis.name], costs[t] = move
                    improved = True
        if not improved:
            break
    out = [
        Assignment(
            task=t,
            vehicle=by_task[t].vehicle,
            values=frozen_values(values[t]),
            cost=float(costs[t]),
        )
        for t in range(problem.n_tasks)
    ]
    check = Solution(True, tuple(out), math.fsum(costs), None, "refine")
    if violations(problem, check):
        return chosen
    return out
