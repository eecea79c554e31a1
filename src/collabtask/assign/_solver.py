"""Solver strategy ABC, the registry by name, and :func:`solve`."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

from ._check import diagnose
from ._model import (
    Assignment,
    Group,
    GroupResult,
    Prepared,
    Problem,
    Solution,
    frozen_values,
    prepare,
)

__all__ = ["SOLVERS", "Solver", "register", "solve"]


class Solver(ABC):
    """A strategy that picks bidders and constraint values for an assignment problem.

    Subclasses implement :meth:`solve_group` for one group of coupled tasks;
    validation, splitting into independent groups, the "no eligible bid"
    check and building the :class:`Solution` are shared here, so every
    solver reports infeasibility in the same words.
    """

    name: ClassVar[str]
    """Registry name, e.g. ``"exact"``."""

    def solve(self, problem: Problem, *, refine: bool = False) -> Solution:
        """Solve ``problem``; ``refine`` interpolates the chosen values between samples."""
        prepared = prepare(problem)
        for td in prepared.tasks:
            if not td.vehicles:
                return self._infeasible(f"task {td.index} has no eligible bid (nobody bid)")
            if not np.isfinite(td.cost).any():
                return self._infeasible(
                    f"task {td.index} has no eligible bid (every bid is infeasible "
                    "at every sample point inside its time window)"
                )
        chosen: list[Assignment] = []
        for group in prepared.groups:
            result = self.solve_group(group)
            if result.choice is None:
                return self._infeasible(result.reason or diagnose(group))
            chosen.extend(_assignments(group, result))
        chosen.sort(key=lambda a: a.task)
        if refine:
            from ._refine import refine_solution

            chosen = refine_solution(prepared, chosen)
        return Solution(
            feasible=True,
            assignments=tuple(chosen),
            total_cost=math.fsum(a.cost for a in chosen),
            reason=None,
            solver=self.name,
        )

    @abstractmethod
    def solve_group(self, group: Group) -> GroupResult:
        """The optimum (for this strategy) of one group of coupled tasks."""

    def _infeasible(self, reason: str) -> Solution:
        return Solution(
            feasible=False, assignments=(), total_cost=math.inf, reason=reason, solver=self.name
        )


def _assignments(group: Group, result: GroupResult) -> list[Assignment]:
    assert result.choice is not None
    out = []
    for td, (v, t, h) in zip(group.tasks, result.choice, strict=True):
        out.append(
            Assignment(
                task=td.index,
                vehicle=td.vehicles[v],
                values=frozen_values(td.values_at(t, h, v)),
                cost=float(td.cost[v, t, h]),
            )
        )
    return out


SOLVERS: dict[str, Solver] = {}
"""Registered solvers by name."""


def register(solver: Solver) -> Solver:
    """Add ``solver`` to :data:`SOLVERS` under its ``name``."""
    SOLVERS[solver.name] = solver
    return solver


def solve(problem: Problem, *, solver: str = "exact", refine: bool = False) -> Solution:
    """Solve ``problem`` with the named solver (``ValueError`` naming the known ones otherwise)."""
    try:
        strategy = SOLVERS[solver]
    except KeyError:
        raise ValueError(f"unknown solver {solver!r}; known: {sorted(SOLVERS)}") from None
    return strategy.solve(problem, refine=refine)


def prepared_group_results(prepared: Prepared, strategy: Solver) -> list[GroupResult]:
    """Solve every group of ``prepared`` with ``strategy`` (benchmark helper)."""
    return [strategy.solve_group(g) for g in prepared.groups]
