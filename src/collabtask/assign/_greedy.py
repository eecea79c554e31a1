"""``greedy``: every task to its cheapest bidder, independently -- the single-item auction baseline.

This is what single-item auctions such as Open-RMF's task dispatcher and
MURDOCH do: each task is awarded on its own to the lowest bid.  Coupling
constraints (time offsets, heading separation, distinct vehicles) are
ignored; only each task's own time window is respected.  The result is
checked afterwards with :func:`violations`: when it breaks a coupling the
solution is reported infeasible, with the violated constraints as the
reason and the greedy choice kept in ``assignments`` for comparison.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from ._check import violations
from ._model import Group, GroupResult, Problem, Solution
from ._solver import Solver, register

__all__ = ["Greedy"]


class Greedy(Solver):
    """Each task to its cheapest (vehicle, sample point), ignoring couplings."""

    name: ClassVar[str] = "greedy"

    def solve_group(self, group: Group) -> GroupResult:
        choice = []
        for td in group.tasks:
            # argmin in C order over (vehicle sorted by id, time, heading): ties go
            # to the lowest vehicle id, then the earliest time, then lowest heading.
            flat = int(np.argmin(td.cost))
            if not math.isfinite(float(td.cost.flat[flat])):
                return GroupResult(None, f"task {td.index} has no eligible bid")
            v, t, h = np.unravel_index(flat, td.cost.shape)
            choice.append((int(v), int(t), int(h)))
        return GroupResult(tuple(choice))

    def solve(self, problem: Problem, *, refine: bool = False) -> Solution:
        sol = super().solve(problem, refine=refine)
        if not sol.feasible:
            return sol
        broken = violations(problem, sol)
        if not broken:
            return sol
        return Solution(
            feasible=False,
            assignments=sol.assignments,
            total_cost=math.inf,
            reason="greedy assignment violates: " + "; ".join(broken),
            solver=self.name,
        )


register(Greedy())
