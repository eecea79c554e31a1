"""The assignment problem of a round, pure: windows, re-offer axes, heading masks, the solve."""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from collabtask.assign import Bid as AssignBid
from collabtask.assign import Problem, Solution, solve
from collabtask.costs import Axis, CostFunction
from collabtask.tasks import (
    Constraint,
    DistinctVehicles,
    ExecutableTask,
    HeadingSeparation,
    TimeOffset,
    TimeWindow,
    mask_headings,
    reoffer_axes,
    reoffer_constraints,
)

from ._context import GATE_ASKS, NodeConfig
from ._knowledge import _Group, _Round, _Slot


def _with_axes(task: ExecutableTask, axes: tuple[Axis, ...]) -> ExecutableTask:
    return ExecutableTask(
        kind=task.kind,
        location=task.location,
        axes=axes,
        capabilities=task.capabilities,
        consumes=task.consumes,
        priority=task.priority,
        t_peer=task.t_peer,
        duration=task.duration,
        name=task.name,
    )


def fixed_siblings(g: _Group, indices: tuple[int, ...]) -> dict[int, _Slot]:
    return {
        i: s
        for i, s in enumerate(g.slots)
        if i not in indices and (s.assignee or s.done) and s.values
    }


def round_windows(
    g: _Group, indices: Sequence[int], fixed: Mapping[int, _Slot], relax: int
) -> dict[int, tuple[float, float, tuple[tuple[float, float], ...]]]:
    """Per task of a round: the time window and heading exclusions its fixed siblings leave.

    One implementation for leads and for tools: :func:`collabtask.tasks.reoffer_constraints`;
    relaxed rounds keep only the bounds that order the tasks.
    """
    coupling = list(g.constraints)
    assigned = {j: s.values for j, s in fixed.items()}
    return {i: reoffer_constraints(coupling, assigned, i, order_only=relax >= 1) for i in indices}


def escalate(
    config: NodeConfig, g: _Group, indices: tuple[int, ...], relax: int, now: float
) -> tuple[tuple[int, ...], int] | None:
    """The next rung of the re-offer ladder after a round that cannot succeed, if any.

    First re-plan with the siblings not yet flown (nothing relaxed); then
    relax the time offsets to their order; then also the heading separations
    and distinct vehicles.  Nothing to hold fixed: nothing to relax.
    """
    if not fixed_siblings(g, indices):
        return None
    wider = replannable(config, g, indices, now)
    if relax == 0 and wider != indices:
        return wider, 0
    if relax < 2:
        return indices, relax + 1
    return None


def with_open_siblings(g: _Group, indices: tuple[int, ...]) -> tuple[int, ...]:
    """``indices`` and every part of the group not performed and held by nobody alive."""
    return tuple(
        i
        for i, s in enumerate(g.slots)
        if i in indices or not (s.done or (s.assignee and not fallen_away(g, i)))
    )


def replannable(
    config: NodeConfig, g: _Group, indices: tuple[int, ...], now: float
) -> tuple[int, ...]:
    """``indices`` and every sibling that can still be moved: not performed, not crossing now.

    A sibling a few seconds from its crossing is moved too: flying it alone would
    break the coupling for good, and its vehicle can still pass without acting.
    """
    soon = now + config.t_retry
    return tuple(
        i
        for i, s in enumerate(g.slots)
        if i in indices
        or (not s.done and (s.values.get("time", math.inf) > soon or fallen_away(g, i)))
    )


def windowed(lo: float, hi: float) -> bool:
    """Whether a task's window is bounded: its round samples the window, not the lattice
    of the decomposition (which may start long before the window and end before it)."""
    return math.isfinite(lo) or math.isfinite(hi)


def reply_by(
    config: NodeConfig,
    windows: Mapping[int, tuple[float, float, tuple[tuple[float, float], ...]]],
    fixed: Mapping[int, _Slot],
    now: float,
) -> float:
    """When a round opened ``now`` closes: ``t_bid`` later, and for a first round (nothing
    held fixed) of tasks with their own window, later by ``t_bid_stagger`` per second
    until the earliest window opens (capped), so concurrent rounds close in the order
    their windows open."""
    close = now + config.t_bid
    if fixed:
        return close
    opens = [lo for lo, _, _ in windows.values() if math.isfinite(lo) and lo > now]
    if not opens:
        return close
    return close + min(config.t_bid_stagger * (min(opens) - now), config.t_bid_stagger_max)


def round_axes(
    config: NodeConfig, g: _Group, i: int, lo: float, hi: float, now: float
) -> tuple[Axis, ...] | None:
    """Task ``i``'s axes for a round from ``now``, its time cut to ``[lo, hi]``; None if past.

    One implementation for leads and for tools: :func:`collabtask.tasks.reoffer_axes`.
    """
    return reoffer_axes(g.tasks[i].axes, lo, hi, now, config.grid)


def busy_times(groups: Iterable[_Group], exclude: str) -> dict[str, list[tuple[float, float, int]]]:
    """Per vehicle, the ``(time, time + duration, priority)`` of every task it is known to
    hold (awarded, not performed) in a group other than ``exclude``."""
    busy: dict[str, list[tuple[float, float, int]]] = {}
    for other in groups:
        if other.id == exclude:
            continue
        for i, s in enumerate(other.slots):
            t = s.values.get("time")
            if s.assignee and not s.done and t is not None and i < len(other.tasks):
                task = other.tasks[i]
                busy.setdefault(s.assignee, []).append((t, t + task.duration, task.priority))
    return busy


def mask_busy(
    cf: CostFunction, task: ExecutableTask, busy: Sequence[tuple[float, float, int]]
) -> CostFunction:
    """``cf`` infeasible at every time whose busy span ``[t, t + duration]`` meets one of a
    vehicle's known commitments of no lower priority (which it cannot leave for this)."""
    try:
        k = cf.axis_index("time")
    except KeyError:
        return cf
    times = cf.axes[k].values()
    bad = np.zeros(times.shape, dtype=bool)
    for lo, hi, priority in busy:
        if priority >= task.priority:
            bad |= (times <= hi + 1e-9) & (times + task.duration >= lo - 1e-9)
    if not bad.any():
        return cf
    shape = [1] * cf.values.ndim
    shape[k] = len(times)
    return CostFunction(cf.axes, np.where(bad.reshape(shape), np.inf, cf.values))


def assign(
    config: NodeConfig,
    g: _Group,
    r: _Round,
    hold: set[int] | None = None,
    *,
    others: Iterable[_Group] = (),
) -> Solution:
    """Solve the round's assignment problem over the bids in hand.

    Bids were priced with the pending tasks each bidder had then; a bidder may
    have won other tasks since (parallel rounds, re-awards after declines).  The
    lead knows those awards from the records of ``others`` (every group it
    holds), so the times they take are struck from that bidder's bids
    (:func:`mask_busy`) rather than awarded only to be declined.

    Tasks in ``hold`` keep their current award and constrain the others
    exactly as already-assigned siblings do.  A relaxed round (``_Round.relaxed``)
    keeps the order its fixed siblings impose but not the offsets' far
    bounds, and at the second level no longer keeps them off the fixed
    siblings' headings and vehicles either.
    """
    fixed = fixed_siblings(g, r.indices)
    for i in hold or ():
        item = r.items[i]
        fixed[i] = _Slot(assignee=item.vehicle, values=dict(item.values))
    for i in r.indices:
        if g.slots[i].done:  # completed meanwhile (a late completion report)
            fixed[i] = g.slots[i]
    open_idx = [i for i in r.indices if i not in fixed]
    local = {gi: k for k, gi in enumerate(open_idx)}
    windows = round_windows(g, open_idx, fixed, r.relaxed)
    constraints: list[Constraint] = []
    banned: dict[int, set[str]] = {i: set() for i in open_idx}
    for c in list(g.constraints):
        if isinstance(c, TimeOffset):
            if c.first in local and c.second in local:
                constraints.append(TimeOffset(local[c.first], local[c.second], c.lo, c.hi))
        elif isinstance(c, HeadingSeparation):
            if c.first in local and c.second in local:
                constraints.append(HeadingSeparation(local[c.first], local[c.second], c.min_deg))
        elif isinstance(c, DistinctVehicles):
            inside = tuple(local[t] for t in c.tasks if t in local)
            if len(inside) > 1:
                constraints.append(DistinctVehicles(inside))
            if r.relaxed < 2:
                taken = {fixed[t].assignee for t in c.tasks if t in fixed and fixed[t].assignee}
                for t in c.tasks:
                    if t in local:
                        banned[t] |= taken
    for i, (lo, hi, _) in windows.items():
        if lo > hi + 1e-9:
            # The fixed siblings leave no time at all for this task: no assignment.
            name = g.tasks[i].name or f"part {i + 1}"
            why = f"{name}: the parts held fixed leave no time between {lo:g} and {hi:g} s"
            return Solution(False, (), math.inf, why, config.solver)
        if math.isfinite(lo) or math.isfinite(hi):
            constraints.append(TimeWindow(local[i], lo, hi))
    bids = []
    busy = busy_times(others, g.id)
    for vehicle in sorted(r.bids):
        for i, cf in r.bids[vehicle].items():
            if i not in local or (vehicle, i) in r.excluded or vehicle in banned[i]:
                continue
            exclusions = windows[i][2] if r.relaxed < 2 else ()
            if exclusions:
                cf = mask_headings(cf, exclusions)
            if vehicle in busy:
                cf = mask_busy(cf, g.tasks[i], busy[vehicle])
            bids.append(AssignBid(vehicle, local[i], cf))
    sol = solve(Problem(len(open_idx), tuple(bids), tuple(constraints)), solver=config.solver)
    if not sol.feasible:
        names = {k: g.tasks[gi].name or f"part {gi + 1}" for k, gi in enumerate(open_idx)}
        return Solution(False, (), sol.total_cost, in_words(sol.reason, names), sol.solver)
    # Map back to group indices.
    return Solution(
        True,
        tuple(
            type(a)(open_idx[a.task], a.vehicle, a.values, a.cost)  # Assignment
            for a in sol.assignments
        ),
        sol.total_cost,
        None,
        sol.solver,
    )


_CONSTRAINT_WORDS = {
    "TimeOffset": "the time offset",
    "HeadingSeparation": "the heading separation",
    "DistinctVehicles": "distinct vehicles",
    "TimeWindow": "the time window",
}


def in_words(reason: str | None, names: Mapping[int, str]) -> str | None:
    """The solver's reason with its problem's task indices as the roles they are.

    The solver numbers the tasks of the problem it was given (the round's open
    parts, from 0); an operator reads roles: ``task 0 has no eligible bid``
    becomes ``act has no eligible bid``.
    """
    if reason is None:
        return None

    def role(i: str) -> str:
        return names.get(int(i), f"part {int(i) + 1}")

    text = re.sub(
        r"constraint (\w+)\(.*?\) cannot be met",
        lambda m: f"{_CONSTRAINT_WORDS.get(m.group(1), m.group(1))} cannot be met",
        reason,
    )
    text = re.sub(r"\btasks (\d+) and (\d+)", lambda m: f"{role(m[1])} and {role(m[2])}", text)
    return re.sub(r"\btask (\d+)\b", lambda m: role(m[1]), text)


def coupled(g: _Group, idx: int) -> tuple[list[int], list[int]]:
    """The parts tied to ``idx`` through time offsets (directly or through other parts):
    those the template puts before it (offsets with ``lo >= 0`` leading to it), and the rest."""
    links: dict[int, set[int]] = {}
    earlier: dict[int, set[int]] = {}
    for c in list(g.constraints):
        if isinstance(c, TimeOffset) and c.first != c.second:
            links.setdefault(c.first, set()).add(c.second)
            links.setdefault(c.second, set()).add(c.first)
            if c.lo >= 0:
                earlier.setdefault(c.second, set()).add(c.first)

    def reach(edges: dict[int, set[int]]) -> set[int]:
        seen, todo = {idx}, [idx]
        while todo:
            for j in edges.get(todo.pop(), ()):
                if j not in seen:
                    seen.add(j)
                    todo.append(j)
        return seen - {idx}

    before = reach(earlier)
    return sorted(before), sorted(reach(links) - before)


def presumed_lost(g: _Group, j: int) -> bool:
    """Task ``j``'s assignee was asked after it in vain (the gate's asks)."""
    s = g.slots[j]
    asks, first = s.asks()
    return not s.done and asks >= GATE_ASKS and s.heard_from < first


def missed(g: _Group, j: int) -> bool:
    """Task ``j`` was asked after three times from its awarded time on, and no completion
    report came back: it was not performed, whoever still answers for its assignee.

    Any node that saw the crossing answers such an ask with the completion report,
    so three unanswered asks past the time mean the crossing did not happen.
    """
    s = g.slots[j]
    asks, first = s.asks()
    due = s.values.get("time")
    return not s.done and asks >= GATE_ASKS and due is not None and first >= due


def fallen_away(g: _Group, j: int) -> bool:
    """Task ``j`` cannot be counted on: its assignee is presumed lost, or it was missed."""
    return presumed_lost(g, j) or missed(g, j)
