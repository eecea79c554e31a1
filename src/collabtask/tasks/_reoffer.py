"""Re-offering one task of a coupled group whose other tasks stay as assigned.

When an assignee is lost mid-mission (paper Section 2: a peer challenges,
claims the lead and re-offers the task), its siblings in the same composite
are still assigned, with fixed performance times and headings.  The
re-offered task must still satisfy its couplings *with those fixed values*:
the three-phase "act" must still come 4-6 s after the verify that is already
flying, on a heading clear of the verifier's.  This module reduces the
original coupling constraints to what they imply for the one task.

When even that cannot be met, a lead may *relax* the coupling (docs/protocol.md,
re-offers): ``order_only`` keeps only the bound of each time offset that
preserves the template's order (the "act" still comes at least ``lo`` seconds
after the verify, however late); by how much an award then lies outside the
constraint is :func:`~collabtask.tasks.coupling_violations`'s to say.

What a lead does with the result is here too, so that tools and the protocol
share one implementation: :func:`reoffer_axes` cuts a task's axes to the window
for a round, and :func:`mask_headings` makes the excluded headings of a bid's
cost function infeasible.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from collabtask.costs import Axis, CostFunction

from ._coupling import heading_gap
from ._library import GridSpec
from ._model import Constraint, HeadingSeparation, TimeOffset, TimeWindow

__all__ = ["mask_headings", "reoffer_axes", "reoffer_constraints"]


def reoffer_constraints(
    constraints: Iterable[Constraint],
    assigned: Mapping[int, Mapping[str, float]],
    task: int,
    *,
    order_only: bool = False,
) -> tuple[float, float, tuple[tuple[float, float], ...]]:
    """The window and heading exclusions for re-offering ``task`` with its siblings fixed.

    ``constraints`` are the group's original constraints (task indices, as in
    :class:`~collabtask.tasks.Decomposition`); ``assigned`` maps the index of
    each sibling that stays assigned to its awarded values (``{"time": ...,
    "heading": ...}``).  Returns ``(lo, hi, exclusions)``:

    * ``lo, hi``: the absolute performance-time window for ``task``, the
      intersection of what every :class:`TimeOffset` with a fixed sibling and
      every :class:`TimeWindow` on ``task`` allow; ``(-inf, inf)`` when
      nothing constrains it.  ``lo > hi`` means no time works (the caller
      should not re-offer, or should re-offer the whole group).
    * ``exclusions``: one ``(heading, min_sep)`` per :class:`HeadingSeparation`
      with a fixed sibling: ``task``'s heading must be at least ``min_sep``
      degrees (on the circle) from ``heading``.

    Constraints between ``task`` and siblings that are not in ``assigned``
    (themselves being re-offered) and :class:`DistinctVehicles` are not
    reflected: the caller knows which vehicles hold the siblings and must
    exclude them.  A sibling in ``assigned`` without a ``"time"`` (or
    ``"heading"``) value imposes no time (or heading) restriction.

    With ``order_only``, a :class:`TimeOffset` with a fixed sibling keeps only
    the bound that orders the two tasks (``lo`` after an earlier sibling,
    ``lo`` before a later one) and drops the other: the window may then reach
    as late (or as early) as need be, never across the sibling.  An offset
    that orders nothing (``lo < 0 < hi``: the views of a simultaneous
    inspection) keeps neither bound, whichever of the two is ``first``.
    """
    lo, hi = -math.inf, math.inf
    exclusions: list[tuple[float, float]] = []
    for c in constraints:
        if isinstance(c, TimeOffset):
            # t_second - t_first in [c.lo, c.hi]
            # Relaxed, an offset keeps only the bound that orders the two tasks: its
            # lower bound when the second comes after the first (lo >= 0), its upper
            # bound when before (hi <= 0), neither when it orders nothing (a
            # simultaneity window, lo < 0 < hi, which binds each side alike).
            after, before = c.lo >= 0, c.hi <= 0
            if c.second == task and c.first != task and c.first in assigned:
                t = assigned[c.first].get("time")
                if t is not None:
                    if not order_only or after:
                        lo = max(lo, t + c.lo)
                    if not order_only or before:
                        hi = min(hi, t + c.hi)
            elif c.first == task and c.second != task and c.second in assigned:
                t = assigned[c.second].get("time")
                if t is not None:
                    if not order_only or before:
                        lo = max(lo, t - c.hi)
                    if not order_only or after:
                        hi = min(hi, t - c.lo)
        elif isinstance(c, TimeWindow):
            if c.task == task:
                lo, hi = max(lo, c.lo), min(hi, c.hi)
        elif isinstance(c, HeadingSeparation):
            other = c.second if c.first == task else c.first if c.second == task else None
            if other is not None and other != task and other in assigned:
                h = assigned[other].get("heading")
                if h is not None:
                    exclusions.append((float(h), float(c.min_deg)))
    return float(lo), float(hi), tuple(exclusions)


def reoffer_axes(
    axes: Iterable[Axis], lo: float, hi: float, now: float, grid: GridSpec
) -> tuple[Axis, ...] | None:
    """A task's ``axes`` for a round from ``now``, the time cut to ``[lo, hi]``; None if past.

    ``lo, hi`` is the window :func:`reoffer_constraints` leaves.  A narrow
    window is sampled finely (at least five samples); an open or long one on
    the grid's lattice, at most the grid's horizon long, so that every bid
    still fits the grid a datagram can carry.
    """
    start = max(now + grid.lead_time, lo)
    if hi < start - 1e-9:
        return None
    out = []
    for a in axes:
        if a.name != "time":
            out.append(a)
        elif hi - start < 1e-9:
            out.append(Axis("time", start, 1.0, 1))
        elif hi - start <= 4 * grid.time_step:
            out.append(Axis.time(start, hi, min(grid.time_step, (hi - start) / 4)))
        else:
            first = math.ceil(start / grid.time_step - 1e-9) * grid.time_step
            out.append(Axis.time(first, min(hi, first + grid.time_horizon), grid.time_step))
    return tuple(out)


def mask_headings(cf: CostFunction, exclusions: Sequence[tuple[float, float]]) -> CostFunction:
    """``cf`` with headings closer than ``min_sep`` to a fixed sibling's made infeasible.

    ``exclusions`` are :func:`reoffer_constraints`'s ``(heading, min_sep)``
    pairs; a cost function without a heading axis is returned as it is.
    """
    try:
        k = cf.axis_index("heading")
    except KeyError:
        return cf
    headings = cf.axes[k].values()
    bad = np.zeros(headings.shape, dtype=bool)
    for h, sep in exclusions:
        bad |= np.array([heading_gap(x, h) < sep - 1e-9 for x in headings])
    shape = [1] * cf.values.ndim
    shape[k] = len(headings)
    vals = np.where(bad.reshape(shape), np.inf, cf.values)
    return CostFunction(cf.axes, vals)
