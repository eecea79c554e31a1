"""``brute-force``: the paper's prototype algorithm, kept as the test oracle.

Section 3 of the paper: "all consistent pairings at these constraint sample
points are evaluated and the lowest cost assignment of tasks and constraint
values is selected."  Here the pairings are built task by task as a table of
partial assignments ``(vehicle, time index, heading index)`` per task; each
new task's feasible ``(vehicle, point)`` candidates are crossed with every
row and the pairs that break a constraint with an earlier task are dropped.
Nothing is pruned by cost, so the result is the optimum over the sample
points by exhaustion.  Work grows as the product of the candidate counts;
``max_pairs`` and ``max_seconds`` bound it for benchmarks.
"""

from __future__ import annotations

import time
from typing import ClassVar

import numpy as np

from ._model import BoolArray, Group, GroupResult, IntArray
from ._solver import Solver, register

__all__ = ["BruteForce", "BudgetExceeded"]

_CHUNK = 1 << 21
"""Row x candidate pairs checked per vectorised step (bounds memory)."""


class BudgetExceeded(RuntimeError):
    """A solver given a work budget (pairings, search nodes or seconds) would exceed it.

    Only solvers constructed with a budget raise it (benchmarks); the
    registered solvers that :func:`solve` uses have none.
    """


class BruteForce(Solver):
    """Exhaustive enumeration of every consistent pairing at the sample points."""

    name: ClassVar[str] = "brute-force"

    def __init__(self, *, max_pairs: int | None = None, max_seconds: float | None = None) -> None:
        self.max_pairs = max_pairs
        """Pairings one :meth:`solve_group` may check before :class:`BudgetExceeded`."""
        self.max_seconds = max_seconds
        """Wall seconds one :meth:`solve_group` may take before :class:`BudgetExceeded`."""
        self.pairs_checked = 0
        """Pairings examined by the last :meth:`solve_group` calls (reset by the caller)."""

    def solve_group(self, group: Group) -> GroupResult:
        n = len(group.tasks)
        deadline = None if self.max_seconds is None else time.perf_counter() + self.max_seconds
        cands: list[tuple[IntArray, IntArray, IntArray]] = [
            tuple(np.nonzero(np.isfinite(td.cost)))  # type: ignore[misc]
            for td in group.tasks
        ]
        v0, t0, h0 = cands[0]
        cols_v: list[IntArray] = [v0]
        cols_t: list[IntArray] = [t0]
        cols_h: list[IntArray] = [h0]
        total = group.tasks[0].cost[v0, t0, h0]
        for i in range(1, n):
            cv, ct, ch = cands[i]
            cgv = group.vindex[i][cv]
            ccost = group.tasks[i].cost[cv, ct, ch]
            checks = []
            for j in range(i):
                checks.append(
                    (
                        j,
                        group.time_compat(j, i),
                        group.heading_compat(j, i),
                        group.must_differ(j, i),
                        group.vindex[j],
                    )
                )
            rows = len(total)
            self.pairs_checked += rows * len(cv)
            if self.max_pairs is not None and self.pairs_checked > self.max_pairs:
                raise BudgetExceeded(f"more than {self.max_pairs} pairings")
            step = max(1, _CHUNK // max(1, len(cv)))
            keep_r: list[IntArray] = []
            keep_c: list[IntArray] = []
            for r0 in range(0, rows, step):
                if deadline is not None and time.perf_counter() > deadline:
                    raise BudgetExceeded(f"more than {self.max_seconds} s")
                r1 = min(rows, r0 + step)
                ok: BoolArray = np.ones((r1 - r0, len(cv)), dtype=np.bool_)
                for j, tc, hc, differ, vidx in checks:
                    if tc is not None:
                        ok &= tc[cols_t[j][r0:r1, None], ct[None, :]]
                    if hc is not None:
                        ok &= hc[cols_h[j][r0:r1, None], ch[None, :]]
                    if differ:
                        ok &= vidx[cols_v[j][r0:r1]][:, None] != cgv[None, :]
                r, c = np.nonzero(ok)
                keep_r.append(r + r0)
                keep_c.append(c)
            rr = np.concatenate(keep_r) if keep_r else np.zeros(0, dtype=np.intp)
            cc = np.concatenate(keep_c) if keep_c else np.zeros(0, dtype=np.intp)
            cols_v = [col[rr] for col in cols_v] + [cv[cc]]
            cols_t = [col[rr] for col in cols_t] + [ct[cc]]
            cols_h = [col[rr] for col in cols_h] + [ch[cc]]
            total = total[rr] + ccost[cc]
            if len(total) == 0:
                return GroupResult(None)
        if len(total) == 0:
            return GroupResult(None)
        # Deterministic tie-break: lowest cost, then vehicle ids task by task,
        # then the earliest grid point task by task (np.lexsort: last key first).
        keys = [*(cols_h[::-1]), *(cols_t[::-1]), *(cols_v[::-1]), total]
        best = int(np.lexsort(keys)[0])
        return GroupResult(
            tuple(
                (int(cols_v[i][best]), int(cols_t[i][best]), int(cols_h[i][best])) for i in range(n)
            )
        )


register(BruteForce())
