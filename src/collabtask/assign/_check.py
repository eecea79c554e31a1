"""The constraint checker, and diagnosis of why a group of tasks has no assignment.

:func:`violations` is deliberately independent of every solver: it works
from the :class:`Problem` and the :class:`Solution` only, so tests can use it
to judge any solver (and the benchmark to judge the ``greedy`` baseline).
"""

from __future__ import annotations

import math

import numpy as np

from collabtask.tasks import DistinctVehicles, HeadingSeparation, TimeOffset, coupling_violations

from ._model import EPS, Assignment, BoolArray, Group, Problem, Solution

__all__ = ["diagnose", "violations"]


def violations(problem: Problem, solution: Solution) -> list[str]:
    """Every way ``solution``'s assignments break ``problem``; empty when they satisfy it all.

    Checks that each task is assigned exactly once to a vehicle that bid for
    it, at values inside the bid's grid, and every coupling constraint with
    :func:`collabtask.tasks.coupling_violations` (time windows and offsets,
    heading separations on the circle, distinct vehicles).  A solution without
    assignments has nothing to violate (an infeasible answer is judged by
    comparing against another solver, not here).
    """
    if not solution.assignments:
        return []
    out: list[str] = []
    by_task: dict[int, Assignment] = {}
    for a in solution.assignments:
        if not 0 <= a.task < problem.n_tasks:
            out.append(f"assignment to unknown task {a.task}")
        elif a.task in by_task:
            out.append(f"task {a.task} assigned twice")
        else:
            by_task[a.task] = a
    for t in range(problem.n_tasks):
        if t not in by_task:
            out.append(f"task {t} is not assigned")
    bids = {(b.task, b.vehicle): b for b in problem.bids}
    for t, a in sorted(by_task.items()):
        bid = bids.get((t, a.vehicle))
        if bid is None:
            out.append(f"task {t}: vehicle {a.vehicle!r} did not bid for it")
            continue
        for axis in bid.cost.axes:
            v = a.values.get(axis.name)
            if v is None:
                out.append(f"task {t}: no value for axis {axis.name!r}")
            elif not axis.periodic and not axis.start - EPS <= v <= axis.stop + EPS:
                out.append(f"task {t}: {axis.name}={v} outside the bid's grid")
        if not math.isfinite(a.cost):
            out.append(f"task {t}: infeasible cost at the chosen values")

    # The coupling itself is judged by the one rule the simulator also uses.
    found = coupling_violations(problem.constraints, by_task, tolerance=EPS)
    out += [f"{problem.constraints[v.constraint]}: {v.detail}" for v in found]
    return out


def _matching_exists(eligible: list[set[int]]) -> bool:
    """Whether every task can get its own vehicle (Kuhn's augmenting paths; groups are small)."""
    owner: dict[int, int] = {}

    def augment(task: int, seen: set[int]) -> bool:
        for v in sorted(eligible[task]):
            if v in seen:
                continue
            seen.add(v)
            if v not in owner or augment(owner[v], seen):
                owner[v] = task
                return True
        return False

    return all(augment(t, set()) for t in range(len(eligible)))


def diagnose(group: Group) -> str:
    """Name the constraint that alone cannot be met in an infeasible group, if there is one."""
    feas: list[BoolArray] = [np.isfinite(td.cost) for td in group.tasks]  # (V, T, H)
    index = {td.index: k for k, td in enumerate(group.tasks)}
    point_ok: list[BoolArray] = [np.any(f, axis=0) for f in feas]  # (T, H)
    for c in group.constraints:
        if isinstance(c, TimeOffset):
            a, b = index[c.first], index[c.second]
            comp = group.time_compat(a, b)
            assert comp is not None
            ta, tb = np.any(point_ok[a], axis=1), np.any(point_ok[b], axis=1)
            if not (comp & ta[:, None] & tb[None, :]).any():
                return f"constraint {c} cannot be met: no feasible times of tasks {c.first} and {c.second} are that far apart"
        elif isinstance(c, HeadingSeparation):
            a, b = index[c.first], index[c.second]
            comp = group.heading_compat(a, b)
            assert comp is not None
            ha, hb = np.any(point_ok[a], axis=0), np.any(point_ok[b], axis=0)
            if not (comp & ha[:, None] & hb[None, :]).any():
                return f"constraint {c} cannot be met: no feasible headings of tasks {c.first} and {c.second} are that far apart"
        elif isinstance(c, DistinctVehicles):
            eligible = [
                {
                    int(group.vindex[index[t]][v])
                    for v in np.flatnonzero(feas[index[t]].any(axis=(1, 2)))
                }
                for t in c.tasks
            ]
            if not _matching_exists(eligible):
                return f"constraint {c} cannot be met: too few distinct eligible vehicles"
    names = sorted(td.index for td in group.tasks)
    return f"the constraints among tasks {names} cannot all be met at the sample points"
