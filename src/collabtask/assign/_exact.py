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

4. **Two bounds, the larger kept.**  Every bound above is computed both on
   the real costs and on Lagrangian-priced costs (:mod:`._lagrange`) minus
   the price constant; both are valid lower bounds, so their maximum is.
   Measured on the benchmark's instances, priced bounds alone were tighter
   on some seeds and much looser on others (k = 6, V = 100, 101 x 36:
   medians 0.19 s / 1.2 s but single seeds up to 1.2 s / 5.2 s, against
   0.66 s / 1.8 s and up to 4.9 s / 13 s unpriced); the maximum expands
   fewer nodes than either and cut the worst seed to 0.3 s / 0.7 s.

Tasks in no constraint are their own groups (see :mod:`._model`) and are a
single vectorised ``argmin``.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from typing import ClassVar

import numpy as np

from collabtask.costs import FloatArray

from ._brute import BudgetExceeded
from ._lagrange import prices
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


PROBE_NODES = 40
"""Nodes the unpriced search may expand before prices are computed and it restarts.

Measured on the benchmark's instances: easy groups (the paper's case, large
teams on the coarse grid) finish in a few nodes, and the 60-step price ascent
would be most of their time; hard ones (k = 6 on the fine grid, small teams)
take hundreds to thousands of nodes, where priced bounds cut the count.
"""


class _ProbeOver(Exception):
    """The unpriced probe ran out of nodes (internal to :class:`_Search`)."""


class Exact(Solver):
    """Optimum over the sample points by bidder reduction and branch and bound."""

    name: ClassVar[str] = "exact"

    def __init__(self, *, max_nodes: int | None = None, max_seconds: float | None = None) -> None:
        self.max_nodes = max_nodes
        """Search nodes one group may expand before :class:`BudgetExceeded` (benchmarks)."""
        self.max_seconds = max_seconds
        """Wall seconds one group's search may take before :class:`BudgetExceeded`."""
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
        deadline = None if self.max_seconds is None else time.perf_counter() + self.max_seconds
        search = _Search(group, deadline=deadline, max_nodes=self.max_nodes)
        result = search.run()
        self.nodes = search.nodes
        return result


class _Search:
    """One branch-and-bound search over a group (see the module docstring)."""

    def __init__(
        self, group: Group, *, deadline: float | None = None, max_nodes: int | None = None
    ) -> None:
        self.group = group
        self.deadline = deadline
        self.max_nodes = max_nodes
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
        # Real costs drive the incumbent.  Prices (see :mod:`._lagrange`: any
        # prices >= 0 give valid bounds) cost a fixed ascent per group, which
        # dominates easy groups, so they are computed only once an unpriced
        # probe of PROBE_NODES nodes has not finished (see :meth:`run`).
        self._dive()
        self.mcost: list[FloatArray] = self.cost
        self.constant = 0.0
        self.priced = False
        self.node_limit: int | None = None

    def _price(self) -> None:
        """Compute Lagrangian prices, steered by the incumbent if there is one."""
        upper = self.best_total if math.isfinite(self.best_total) else None
        priced = prices(self.group, self.cost, self.vgrp, upper)
        self.mcost = list(priced.mcost)
        self.constant = priced.constant
        self.priced = priced.constant > 0.0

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

    def _roots(self) -> tuple[list[BoolArray], list[BoolArray]]:
        tmask = [np.ones(len(td.times), dtype=np.bool_) for td in self.group.tasks]
        hmask = [np.ones(len(td.headings), dtype=np.bool_) for td in self.group.tasks]
        return tmask, hmask

    def _propagate(
        self,
        i: int,
        t: int,
        h: int,
        rest: list[int],
        tmask: list[BoolArray],
        hmask: list[BoolArray],
    ) -> tuple[list[BoolArray], list[BoolArray]]:
        """Domains of ``rest`` once task ``i`` is fixed at ``(t, h)`` (forward checking)."""
        new_t = list(tmask)
        new_h = list(hmask)
        for j in rest:
            tc = self.tcomp.get((i, j))
            if tc is not None:
                new_t[j] = tmask[j] & tc[t]
            hc = self.hcomp.get((i, j))
            if hc is not None:
                new_h[j] = hmask[j] & hc[h]
        return new_t, new_h

    def _dive(self) -> None:
        """A first incumbent: each task in search order to its cheapest compatible bid.

        Only sets ``best_total`` (an upper bound that steers the price
        ascent and lets the search prune from its first node); it may fail,
        which proves nothing.
        """
        tmask, hmask = self._roots()
        choice: list[tuple[int, int, int]] = []
        total = 0.0
        for level, i in enumerate(self.order):
            done = self.order[:level]
            forbidden = [
                self.vgrp[a][c] for a, c in zip(done, choice, strict=True) if self.differ[a][i]
            ]
            ok = tmask[i][None, :, None] & hmask[i][None, None, :]
            cost = np.where(ok, self.cost[i], np.inf)
            if forbidden:
                cost = np.where(np.isin(self.vgrp[i], forbidden), np.inf, cost)
            k = int(np.argmin(cost))
            if not math.isfinite(float(cost.flat[k])):
                return
            r, t, h = (int(x) for x in np.unravel_index(k, cost.shape))
            choice.append((r, t, h))
            total += float(cost.flat[k])
            tmask, hmask = self._propagate(i, t, h, self.order[level + 1 :], tmask, hmask)
        self.best_total = total
        full: list[tuple[int, int, int]] = [(0, 0, 0)] * len(self.order)
        for i, c in zip(self.order, choice, strict=True):
            full[i] = c
        self.best_choice = full

    def run(self) -> GroupResult:
        n = len(self.group.tasks)
        tmask, hmask = self._roots()
        self.node_limit = PROBE_NODES
        try:
            self._dfs(0, 0.0, 0.0, tmask, hmask, [None] * n)  # type: ignore[list-item]
        except _ProbeOver:
            # A hard group: restart with priced bounds as well, keeping the
            # probe's incumbent (a real solution, so pruning with it is safe).
            self.node_limit = None
            self._price()
            self._dfs(0, 0.0, 0.0, tmask, hmask, [None] * n)  # type: ignore[list-item]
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
        src: list[FloatArray],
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
            m = np.where(tmask[j][None, :, None] & hmask[j][None, None, :], src[j], np.inf)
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
        vcand: IntArray,
        banned: list[list[int]],
        src: list[FloatArray],
    ) -> FloatArray:
        """``(R, len(t_idx), len(h_idx))``: for each candidate of task ``i``, the sum
        over ``rest`` of each task's cheapest bid (costs ``src``) inside its
        domain, compatible with the candidate's time and heading, on a vehicle
        not banned by the assigned tasks and -- when the two must differ --
        other than the candidate's vehicle ``vcand``.

        With one task left this is its exact best completion.  Vehicle
        awareness uses the classic "best and best with another label" pair:
        per point the two cheapest bidders (distinct vehicles by
        construction), reduced over compatible headings then times keeping
        the minimum, its vehicle, and the minimum over other vehicles.
        """
        total = np.zeros(vcand.shape)
        for j in rest:
            layers = src[j]
            dom = tmask[j][None, :, None] & hmask[j][None, None, :]
            if banned[j]:
                dom = dom & ~np.isin(self.vgrp[j], banned[j])
            masked = np.where(dom, layers, np.inf)  # (R, T, H)
            arg = np.argmin(masked, axis=0)
            b1 = np.take_along_axis(masked, arg[None], axis=0)[0]
            lab = np.take_along_axis(self.vgrp[j], arg[None], axis=0)[0]
            if masked.shape[0] > 1:
                b2 = np.partition(masked, 1, axis=0)[1]
            else:
                b2 = np.full_like(b1, np.inf)
            m1, l1, m2 = self._reduce(b1, lab, b2, self.hcomp.get((i, j)), h_idx, axis=1)
            m1, l1, m2 = self._reduce(m1, l1, m2, self.tcomp.get((i, j)), t_idx, axis=0)
            if self.differ[i][j]:
                total += np.where(vcand == l1[None], m2[None], m1[None])
            else:
                total += m1[None]
        return total

    @staticmethod
    def _reduce(
        b1: FloatArray,
        lab: IntArray,
        b2: FloatArray,
        comp: BoolArray | None,
        idx: IntArray,
        axis: int,
    ) -> tuple[FloatArray, IntArray, FloatArray]:
        """Reduce ``axis`` of a (best, its vehicle, best other vehicle) triple.

        With ``comp`` (``(n_i, n_j)`` compatibility of task ``i``'s values
        ``idx`` with task ``j``'s), the result has ``len(idx)`` entries on
        ``axis``, each reducing over the compatible ones only; without it,
        one reduction broadcast to ``len(idx)``.
        """
        b1 = np.moveaxis(b1, axis, 0)
        lab = np.moveaxis(lab, axis, 0)
        b2 = np.moveaxis(b2, axis, 0)  # (n_j, other)
        if comp is None:
            a = np.argmin(b1, axis=0)  # (other,)
            m1 = np.take_along_axis(b1, a[None], axis=0)[0]
            l1 = np.take_along_axis(lab, a[None], axis=0)[0]
            m2 = np.where(lab == l1[None], b2, b1).min(axis=0)
            shape = (len(idx), *m1.shape)
            m1, l1, m2 = (np.broadcast_to(x[None], shape) for x in (m1, l1, m2))
        else:
            ok = comp[idx][:, :, None]  # (n_i, n_j, 1)
            c1 = np.where(ok, b1[None], np.inf)  # (n_i, n_j, other)
            a = np.argmin(c1, axis=1)  # (n_i, other)
            m1 = np.take_along_axis(c1, a[:, None], axis=1)[:, 0]
            l1 = lab[a, np.arange(lab.shape[1])[None, :]]
            alt = np.where(lab[None] == l1[:, None], b2[None], b1[None])
            m2 = np.where(ok, alt, np.inf).min(axis=1)
        return (
            np.moveaxis(m1, 0, axis),
            np.moveaxis(l1, 0, axis),
            np.moveaxis(m2, 0, axis),
        )

    def _prunes(self, bound: float) -> bool:
        """Whether a subtree whose priced bound is ``bound`` can hold no better solution.

        ``bound`` is on priced costs; subtracting the price constant makes it
        a bound on real costs.  A relative slack of 1e-12 absorbs rounding in
        the priced sums (far inside the 1e-9 the tests compare costs with).
        """
        return self._prunes_real(bound - self.constant)

    def _prunes_real(self, real: float) -> bool:
        """Whether a lower bound ``real`` on real costs proves a subtree holds nothing better."""
        if real == math.inf:
            return True  # no feasible completion (also when there is no incumbent yet)
        if self.best_total == math.inf:
            return False
        return real >= self.best_total - 1e-12 * max(1.0, abs(self.best_total))

    def _dfs(
        self,
        level: int,
        so_far: float,
        priced: float,
        tmask: list[BoolArray],
        hmask: list[BoolArray],
        choice: list[tuple[int, int, int]],
    ) -> None:
        """Expand task ``order[level]``; ``so_far`` / ``priced``: real / priced cost so far."""
        self.nodes += 1
        if self.node_limit is not None and self.nodes > self.node_limit:
            raise _ProbeOver
        if self.max_nodes is not None and self.nodes > self.max_nodes:
            raise BudgetExceeded(f"more than {self.max_nodes} search nodes")
        if self.deadline is not None and time.perf_counter() > self.deadline:
            raise BudgetExceeded("search time budget exhausted")
        i = self.order[level]
        rest = self.order[level + 1 :]
        t_idx = np.flatnonzero(tmask[i])
        h_idx = np.flatnonzero(hmask[i])
        if len(t_idx) == 0 or len(h_idx) == 0:
            return
        cost = self.cost[i][:, t_idx][:, :, h_idx]  # (R, t, h), real
        forbidden = [self.vgrp[a][choice[a]] for a in self.order[:level] if self.differ[a][i]]
        if forbidden:
            vg = self.vgrp[i][:, t_idx][:, :, h_idx]
            cost = np.where(np.isin(vg, forbidden), np.inf, cost)
        if not rest:
            # Last task: the cheapest real completion, no bound needed.
            flat = so_far + cost.ravel()
            k = int(np.argmin(flat))
            if flat[k] < self.best_total:
                r, ti, hi = np.unravel_index(k, cost.shape)
                choice[i] = (int(r), int(t_idx[ti]), int(h_idx[hi]))
                self.best_total = float(flat[k])
                self.best_choice = list(choice)
            return
        banned = [
            [int(self.vgrp[a][choice[a]]) for a in self.order[:level] if self.differ[a][j]]
            for j in range(len(self.group.tasks))
        ]
        if self.group.distinct or self.heading_clash:
            if self._prunes_real(
                so_far + self._matching_bound([i, *rest], tmask, hmask, banned, self.cost)
            ):
                return
            if self.priced and self._prunes(
                priced + self._matching_bound([i, *rest], tmask, hmask, banned, self.mcost)
            ):
                return
        vcand = self.vgrp[i][:, t_idx][:, :, h_idx]
        if len(rest) == 1:
            # One task left: the lookahead on real costs is its exact best
            # completion, so only the best child can improve the incumbent.
            exact = (
                so_far
                + cost
                + self._lookahead(i, rest, tmask, hmask, t_idx, h_idx, vcand, banned, self.cost)
            )
            k = int(np.argmin(exact))
            if not exact.flat[k] < self.best_total:
                return
            r, ti, hi = np.unravel_index(k, exact.shape)
            t, h = int(t_idx[ti]), int(h_idx[hi])
            choice[i] = (int(r), t, h)
            new_t, new_h = self._propagate(i, t, h, rest, tmask, hmask)
            self._dfs(level + 1, so_far + float(cost[r, ti, hi]), 0.0, new_t, new_h, choice)
            return
        # Two valid lower bounds on each child's real cost: on real costs,
        # and (when prices were found) on priced costs minus the constant.
        # Their max is valid too and never looser than either.
        bound = (
            so_far
            + cost
            + self._lookahead(i, rest, tmask, hmask, t_idx, h_idx, vcand, banned, self.cost)
        )
        mcost = self.mcost[i][:, t_idx][:, :, h_idx]
        mcost = np.where(np.isfinite(cost), mcost, np.inf)
        if self.priced:
            pbound = (
                priced
                + mcost
                + self._lookahead(i, rest, tmask, hmask, t_idx, h_idx, vcand, banned, self.mcost)
                - self.constant
            )
            bound = np.maximum(bound, pbound)
        flat = bound.ravel()
        order = np.argsort(flat, kind="stable")
        for k in order:
            if self._prunes_real(float(flat[k])):
                break  # every later child's bound is at least as high
            r, ti, hi = np.unravel_index(int(k), bound.shape)
            t, h = int(t_idx[ti]), int(h_idx[hi])
            choice[i] = (int(r), t, h)
            new_t, new_h = self._propagate(i, t, h, rest, tmask, hmask)
            self._dfs(
                level + 1,
                so_far + float(cost[r, ti, hi]),
                priced + float(mcost[r, ti, hi]),
                new_t,
                new_h,
                choice,
            )


register(Exact())
