"""``exact``: the proven optimum over the sample points, by branch and bound.

Theory of operation
-------------------
The paper's prototype (Section 3) evaluates "all consistent pairings at these
constraint sample points", which grows as ``(V * T * H) ** k`` for ``k``
coupled tasks.  This solver returns the same optimum (the tests check it
against ``brute-force`` on hundreds of random instances) with far less work,
using three facts about the problem's structure.

1. **Few bidders matter per point.**  If task ``i`` must use a vehicle
   different from ``d`` other tasks, only its ``d + 1`` cheapest bidders at
   each grid point can appear in an optimum: in any solution using a worse
   one, at most ``d`` of the ``d + 1`` best are taken by those tasks, so one
   is free, no costlier, and swapping it in changes no constraint value.
   This shrinks ``V`` (up to thousands) to ``k`` before any search.

2. **Implied time offsets.**  Time offsets form a Simple Temporal Network:
   ``t_b - t_a <= hi`` and ``t_a - t_b <= -lo``.  All-pairs shortest paths
   (Floyd-Warshall) give the tightest implied window between *every* pair of
   tasks, e.g. 10 s between the first and third task of a 5 s + 5 s chain.
   They are implied, so adding them changes no answer, but they let a choice
   for one task prune every other task's times at once.

3. **Depth-first branch and bound with a forward-checking bound.**  Tasks are
   taken in breadth-first order of the constraint graph.  At each node every
   unassigned task ``j`` has a domain of times and headings compatible with
   all assigned tasks.  The lower bound is the cost so far plus, for each
   unassigned task, its cheapest bid inside its domain; this relaxes only
   the constraints *among* unassigned tasks, so it never exceeds the best
   completion.  Children are the current task's ``(bidder, time, heading)``
   candidates, scored in one vectorised step by their own cost plus the
   bound *after* choosing them (each unassigned task's cheapest bid among
   the points compatible with that candidate); they are tried cheapest
   first and the loop stops at the first whose bound reaches the incumbent.
   Pruning only discards nodes whose bound is at least a solution already
   found, so the first solution that survives to the end of the search is
   optimal over the sample points.

Tasks in no constraint are their own groups (see :mod:`._model`) and are a
single vectorised ``argmin``.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from typing import ClassVar

import numpy as np

from collabtask.costs import FloatArray

from ._model import EPS, BoolArray, Group, GroupResult, IntArray
from ._solver import Solver, register

__all__ = ["Exact"]


def _top_bidders(
    cost: FloatArray, keep: int, vindex: IntArray
) -> tuple[FloatArray, IntArray, IntArray]:
    """Per grid point, the ``keep`` cheapest bidders: (cost, local vehicle, group vehicle).

    Returned arrays have shape ``(keep', T, H)``, ``keep' = min(keep, V)``,
    sorted by cost per point (ties: lower vehicle id first when ``V`` is
    small; deterministic in any case, since bids arrive sorted by id).
    """
    n_v = cost.shape[0]
    keep = min(keep, n_v)
    if keep == n_v:
        idx = np.argsort(cost, axis=0, kind="stable")
    else:
        part = np.argpartition(cost, keep - 1, axis=0)[:keep]
        part.sort(axis=0)  # ties at equal cost: lower vehicle index first
        sub = np.take_along_axis(cost, part, axis=0)
        idx = np.take_along_axis(part, np.argsort(sub, axis=0, kind="stable"), axis=0)
    idx = idx.astype(np.intp)
    return np.take_along_axis(cost, idx, axis=0), idx, vindex[idx]


def _implied_windows(group: Group) -> dict[tuple[int, int], tuple[float, float]]:
    """Tightest ``(lo, hi)`` on ``t_b - t_a`` for every pair linked through time offsets."""
    n = len(group.tasks)
    dist = np.full((n, n), np.inf)
    np.fill_diagonal(dist, 0.0)
    for a, b, lo, hi in group.offsets:
        dist[a, b] = min(dist[a, b], hi)  # t_b - t_a <= hi
        dist[b, a] = min(dist[b, a], -lo)  # t_a - t_b <= -lo
    for m in range(n):
        dist = np.minimum(dist, dist[:, m : m + 1] + dist[m : m + 1, :])
    out: dict[tuple[int, int], tuple[float, float]] = {}
    for a in range(n):
        for b in range(n):
            if a != b and (math.isfinite(dist[a, b]) or math.isfinite(dist[b, a])):
                out[(a, b)] = (-float(dist[b, a]), float(dist[a, b]))
    return out


def _matching(
    tasks: list[int], rows: dict[int, FloatArray], clash: Callable[[int, int], bool]
) -> float:
    """Min-cost matching of a greedy clique of pairwise-clashing ``tasks`` to resources.

    Tasks outside the clique contribute their own cheapest resource.
    """
    clique: list[int] = []
    for j in tasks:
        if all(clash(j, c) for c in clique):
            clique.append(j)
    total = math.fsum(float(rows[j].min()) for j in tasks if j not in clique)
    m = len(clique)
    if m <= 1:
        return total + sum(float(rows[j].min()) for j in clique)
    cmat = np.stack([rows[j] for j in clique])  # (m, resources)
    # Only each task's m cheapest resources can matter (exchange argument).
    keep = np.unique(np.argsort(cmat, axis=1, kind="stable")[:, :m])
    cmat = cmat[:, keep]
    masks = np.arange(1 << m)
    dp = np.full(1 << m, np.inf)
    dp[0] = 0.0
    for v in range(cmat.shape[1]):
        new = dp.copy()
        for j in range(m):
            bit = 1 << j
            without = masks[(masks & bit) == 0]
            new[without | bit] = np.minimum(new[without | bit], dp[without] + cmat[j, v])
        dp = new
    return total + float(dp[(1 << m) - 1])


class Exact(Solver):
    """Optimum over the sample points by bidder reduction and branch and bound."""

    name: ClassVar[str] = "exact"

    def __init__(self) -> None:
        self.nodes = 0
        """Search nodes expanded by the last call (for benchmarks)."""

    def solve_group(self, group: Group) -> GroupResult:
        n = len(group.tasks)
        self.nodes = 0
        if n == 1:
            td = group.tasks[0]
            flat = int(np.argmin(td.cost))
            if not math.isfinite(float(td.cost.flat[flat])):
                return GroupResult(None)
            v, t, h = np.unravel_index(flat, td.cost.shape)
            return GroupResult(((int(v), int(t), int(h)),))
        search = _Search(group)
        result = search.run()
        self.nodes = search.nodes
        return result


class _Search:
    """One branch-and-bound search over a group (see the module docstring)."""

    def __init__(self, group: Group) -> None:
        self.group = group
        n = len(group.tasks)
        degree = [0] * n
        for a, b in group.distinct:
            degree[a] += 1
            degree[b] += 1
        self.cost: list[FloatArray] = []
        self.vloc: list[IntArray] = []
        self.vgrp: list[IntArray] = []
        for i, td in enumerate(group.tasks):
            c, vl, vg = _top_bidders(td.cost, degree[i] + 1, group.vindex[i])
            self.cost.append(c)
            self.vloc.append(vl)
            self.vgrp.append(vg)
        # best[j][t, h]: cheapest bid at each point, ignoring distinctness.
        self.best: list[FloatArray] = [c[0] for c in self.cost]
        implied = _implied_windows(group)
        slack = EPS * (n + 1)  # implied bounds add up several EPS-tolerant offsets
        self.tcomp: dict[tuple[int, int], BoolArray] = {}
        self.hcomp: dict[tuple[int, int], BoolArray] = {}
        for a in range(n):
            for b in range(n):
                if a == b:
                    continue
                tc = group.time_compat(a, b)
                if (a, b) in implied:
                    lo, hi = implied[(a, b)]
                    d = group.tasks[b].times[None, :] - group.tasks[a].times[:, None]
                    imp = (d >= lo - slack) & (d <= hi + slack)
                    tc = imp if tc is None else tc & imp
                if tc is not None:
                    self.tcomp[(a, b)] = tc
                hc = group.heading_compat(a, b)
                if hc is not None:
                    self.hcomp[(a, b)] = hc
        self.differ = [[group.must_differ(a, b) for b in range(n)] for a in range(n)]
        self.n_vehicles = len(group.vehicles)
        # heading_clash[a][b]: a and b may never share a heading sample.
        self.heading_clash: list[list[bool]] = [
            [
                a != b
                and (a, b) in self.hcomp
                and np.array_equal(group.tasks[a].headings, group.tasks[b].headings)
                and not bool(np.diag(self.hcomp[(a, b)]).any())
                for b in range(n)
            ]
            for a in range(n)
        ]
        if not any(any(row) for row in self.heading_clash):
            self.heading_clash = []
        self.order = self._bfs_order()
        self.best_total = math.inf
        self.best_choice: list[tuple[int, int, int]] | None = None
        self.nodes = 0

    def _bfs_order(self) -> list[int]:
        n = len(self.group.tasks)
        adj = [
            sorted(
                b
                for b in range(n)
                if b != a and ((a, b) in self.tcomp or (a, b) in self.hcomp or self.differ[a][b])
            )
            for a in range(n)
        ]
        seen = [False] * n
        order: list[int] = []
        for s in range(n):
            if seen[s]:
                continue
            seen[s] = True
            q = deque([s])
            while q:
                a = q.popleft()
                order.append(a)
                for b in adj[a]:
                    if not seen[b]:
                        seen[b] = True
                        q.append(b)
        return order

    def run(self) -> GroupResult:
        n = len(self.group.tasks)
        tmask = [np.ones(len(td.times), dtype=np.bool_) for td in self.group.tasks]
        hmask = [np.ones(len(td.headings), dtype=np.bool_) for td in self.group.tasks]
        self._dfs(0, 0.0, tmask, hmask, [None] * n)  # type: ignore[list-item]
        if self.best_choice is None:
            return GroupResult(None)
        out = []
        for i, (r, t, h) in enumerate(self.best_choice):
            out.append((int(self.vloc[i][r, t, h]), t, h))
        return GroupResult(tuple(out))

    def _matching_bound(
        self,
        tasks: list[int],
        tmask: list[BoolArray],
        hmask: list[BoolArray],
        banned: list[list[int]],
    ) -> float:
        """Lower bound on the cost of ``tasks`` that keeps one all-different, dropping the rest.

        Two relaxations, of which the larger is returned.  (a) Tasks that
        must pairwise use distinct vehicles: each task's cost for each
        vehicle is its cheapest bid in its domain, and the tasks form a
        min-cost matching to vehicles.  (b) Tasks whose heading separations
        forbid equal headings: the same with headings as the resource.
        Every solution is feasible for both relaxations, so both are lower
        bounds; matchings are solved exactly by DP over subsets (k is small).
        """
        n = len(self.group.tasks)
        masked: dict[int, FloatArray] = {}
        for j in tasks:
            m = np.where(tmask[j][None, :, None] & hmask[j][None, None, :], self.cost[j], np.inf)
            if banned[j]:
                m = np.where(np.isin(self.vgrp[j], banned[j]), np.inf, m)
            masked[j] = m
        # (a) vehicles
        vrows: dict[int, FloatArray] = {}
        for j in tasks:
            per_v = np.full(self.n_vehicles, np.inf)
            np.minimum.at(per_v, self.vgrp[j].ravel(), masked[j].ravel())
            vrows[j] = per_v
        best = _matching(tasks, vrows, lambda a, b: self.differ[a][b])
        # (b) headings
        if self.heading_clash and n > 1:
            hrows = {j: masked[j].min(axis=(0, 1)) for j in tasks}
            best = max(best, _matching(tasks, hrows, lambda a, b: self.heading_clash[a][b]))
        return best

    def _lookahead(
        self,
        i: int,
        rest: list[int],
        tmask: list[BoolArray],
        hmask: list[BoolArray],
        t_idx: IntArray,
        h_idx: IntArray,
    ) -> FloatArray:
        """``(len(t_idx), len(h_idx))``: sum over ``rest`` of each task's cheapest
        bid compatible with task ``i`` at each (time, heading) and with its domain."""
        total = np.zeros((len(t_idx), len(h_idx)))
        for j in rest:
            masked = np.where(tmask[j][:, None] & hmask[j][None, :], self.best[j], np.inf)
            tc = self.tcomp.get((i, j))
            hc = self.hcomp.get((i, j))
            if tc is None and hc is None:
                total += masked.min()
                continue
            if hc is not None:
                hsub = hc[h_idx]  # (h_i, H_j)
                # g[t', h]: cheapest of task j at time t' over headings compatible with h
                g = np.where(hsub[None, :, :], masked[:, None, :], np.inf).min(axis=2)
            else:
                g = np.broadcast_to(masked.min(axis=1)[:, None], (masked.shape[0], len(h_idx)))
            if tc is not None:
                tsub = tc[t_idx]  # (t_i, T_j)
                lb = np.where(tsub[:, :, None], g[None, :, :], np.inf).min(axis=1)
            else:
                lb = np.broadcast_to(g.min(axis=0)[None, :], (len(t_idx), len(h_idx)))
            total += lb
        return total

    def _dfs(
        self,
        level: int,
        so_far: float,
        tmask: list[BoolArray],
        hmask: list[BoolArray],
        choice: list[tuple[int, int, int]],
    ) -> None:
        self.nodes += 1
        i = self.order[level]
        rest = self.order[level + 1 :]
        t_idx = np.flatnonzero(tmask[i])
        h_idx = np.flatnonzero(hmask[i])
        if len(t_idx) == 0 or len(h_idx) == 0:
            return
        cost = self.cost[i][:, t_idx][:, :, h_idx]  # (R, t, h)
        forbidden = [self.vgrp[a][choice[a]] for a in self.order[:level] if self.differ[a][i]]
        if rest and (self.group.distinct or self.heading_clash):
            banned = [
                [int(self.vgrp[a][choice[a]]) for a in self.order[:level] if self.differ[a][j]]
                for j in range(len(self.group.tasks))
            ]
            if so_far + self._matching_bound([i, *rest], tmask, hmask, banned) >= self.best_total:
                return
        if forbidden:
            vg = self.vgrp[i][:, t_idx][:, :, h_idx]
            cost = np.where(np.isin(vg, forbidden), np.inf, cost)
        bound = cost + self._lookahead(i, rest, tmask, hmask, t_idx, h_idx)[None, :, :]
        bound = so_far + bound
        flat = bound.ravel()
        if not rest:
            k = int(np.argmin(flat))
            if flat[k] < self.best_total:
                r, ti, hi = np.unravel_index(k, bound.shape)
                choice[i] = (int(r), int(t_idx[ti]), int(h_idx[hi]))
                self.best_total = float(flat[k])
                self.best_choice = list(choice)
            return
        order = np.argsort(flat, kind="stable")
        order = order[flat[order] < self.best_total]
        for k in order:
            if not flat[k] < self.best_total:
                break  # every later child's bound is at least as high
            r, ti, hi = np.unravel_index(int(k), bound.shape)
            t, h = int(t_idx[ti]), int(h_idx[hi])
            choice[i] = (int(r), t, h)
            new_t = list(tmask)
            new_h = list(hmask)
            for j in rest:
                tc = self.tcomp.get((i, j))
                if tc is not None:
                    new_t[j] = tmask[j] & tc[t]
                hc = self.hcomp.get((i, j))
                if hc is not None:
                    new_h[j] = hmask[j] & hc[h]
            self._dfs(level + 1, so_far + float(cost[r, ti, hi]), new_t, new_h, choice)


register(Exact())
