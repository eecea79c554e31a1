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

   Further bounds close what this one leaves open (see :mod:`._bound`):
   matchings of the tasks that must use distinct vehicles (per node, and per
   candidate *time* of the current task, with every other task's times
   restricted to it), and a table of exact heading-free completions over the
   sets of vehicles already taken (:class:`~._bound.SuffixTable`), built once
   per group and again, smaller, on each deeper node's domains; and once per
   group the same table on costs plus the heading prices of the decoupled
   dual (point 4), which brings back some of what dropping the headings
   loses.  Every one is a relaxation of the remaining problem, or one priced
   (prices >= 0, their constant subtracted), so any maximum of them is a
   valid bound.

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

import contextlib
import math
import time
from collections import deque
from typing import ClassVar

import numpy as np

from collabtask.costs import FloatArray

from ._bound import (
    MAX_SUBSET_VEHICLES,
    SuffixTable,
    VehicleTables,
    greedy_clique,
)
from ._brute import BudgetExceeded
from ._lagrange import prices
from ._model import EPS, BoolArray, Group, GroupResult, IntArray
from ._node_bounds import Domain, NodeBounds, Tables
from ._reduce import implied_windows, top_bidders
from ._solver import Solver, register

__all__ = ["Exact"]


PROBE_NODES = 40
"""Nodes the unpriced search may expand before prices are computed and it restarts.

Measured on the benchmark's instances: easy groups (the paper's case, large
teams on the coarse grid) finish in a few nodes, and the 60-step price ascent
would be most of their time; hard ones (k = 6 on the fine grid, small teams)
take hundreds to thousands of nodes, where priced bounds cut the count.
"""


class _Found(Exception):
    """The ordering pass reached a plan of the optimal cost (internal to :class:`_Search`)."""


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


class _Search(NodeBounds):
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
            c, vl, vg = top_bidders(td.cost, degree[i] + 1, group.vindex[i])
            self.cost.append(c)
            self.vloc.append(vl)
            self.vgrp.append(vg)
        implied = implied_windows(group)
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
        self.vtables = VehicleTables(self.vgrp)
        self.vlast = [np.ascontiguousarray(v.transpose(1, 2, 0)) for v in self.vgrp]
        # The time chain the priced bounds keep: consecutive tasks in search
        # order, joined where an (implied) offset links them.
        self.chain: list[tuple[int, BoolArray | None]] = [
            (j, self.tcomp.get((self.order[p - 1], j)) if p else None)
            for p, j in enumerate(self.order)
        ]
        self.best_total = math.inf
        self.best_choice: list[tuple[int, int, int]] | None = None
        self.nodes = 0
        self._stacks = {}
        # Real costs drive the incumbent.  Prices (see :mod:`._lagrange`: any
        # prices >= 0 give valid bounds) cost a fixed ascent per group, which
        # dominates easy groups, so they are computed only once an unpriced
        # probe of PROBE_NODES nodes has not finished (see :meth:`run`).
        self._dive()
        self.mcost: list[FloatArray] = self.cost
        self.constant = 0.0
        self.priced = False
        self.node_limit: int | None = None
        self.suffix: SuffixTable | None = None
        self.suffix_clique: set[int] = set()
        self.suffix_bit = np.zeros(0, dtype=np.intp)
        self.chain_comp = {j: c for j, c in self.chain if c is not None}
        self.extended = False
        self.target: float | None = None
        """The optimal cost during the ordering pass (see :meth:`run`), else ``None``."""
        self.ccost: list[FloatArray] = self.cost
        self.cconstant = 0.0
        self.cpriced = False
        """Whether the bounds that only prune are on (after the probe; see :meth:`run`)."""
        self.hprice: list[FloatArray] = []
        """Per task ``(H,)``: heading prices alone, for :attr:`hsuffix` (empty: none)."""
        self.hconstant = 0.0
        self.hsuffix: SuffixTable | None = None
        """:class:`SuffixTable` on costs plus heading prices (see :meth:`_build_suffix`)."""

    def _price(self) -> None:
        """Compute Lagrangian prices, steered by the incumbent if there is one."""
        upper = self.best_total if math.isfinite(self.best_total) else None
        priced = prices(self.group, self.cost, self.vgrp, upper)
        self.mcost = list(priced.mcost)
        self.constant = priced.constant
        self.priced = priced.constant > 0.0
        # Prices on the relaxation that keeps the time chain: tighter with
        # offset windows, used only to prune (the order above keeps the
        # decoupled prices it always had).
        chained = prices(self.group, self.cost, self.vgrp, upper, self.chain)
        self.ccost = list(chained.mcost)
        self.cconstant = chained.constant
        self.cpriced = chained.constant > 0.0
        self._stacks.clear()
        if priced.heading_constant > 0.0:
            self.hprice = list(priced.heading)
            self.hconstant = priced.heading_constant
        self._build_suffix()

    def _build_suffix(self) -> None:
        """The exact heading-free completions (:class:`SuffixTable`), where they are affordable."""
        if self.suffix is not None or not self.group.distinct:
            return
        clique = set(greedy_clique(self.order, self.differ))
        per_all = [self.vtables.per_vehicle_time(j, c) for j, c in enumerate(self.cost)]
        n_used = self.vtables.n_used
        bit = np.arange(n_used, dtype=np.intp)
        if n_used > MAX_SUBSET_VEHICLES:
            # Track the vehicles the clique's tasks want most (cheapest best
            # bids); the others share one reusable row (a relaxation).
            score = np.zeros(n_used)
            for j in clique:
                score += np.minimum(per_all[j].min(axis=1), 1e300)
            tracked = np.sort(np.argsort(score, kind="stable")[:MAX_SUBSET_VEHICLES])
            bit = np.full(n_used, -1, dtype=np.intp)
            bit[tracked] = np.arange(len(tracked))
        n_bits = int((bit >= 0).sum())

        def table(per: list[FloatArray]) -> SuffixTable:
            """The table on per-(vehicle, time) costs ``per``, with these tracked vehicles."""
            if n_bits == n_used:
                return SuffixTable(per, self.chain, clique, n_bits)
            pooled: list[FloatArray | None] = [p[bit < 0].min(axis=0) for p in per]
            return SuffixTable([p[bit >= 0] for p in per], self.chain, clique, n_bits, pooled)

        self.suffix = table(per_all)
        if self.hprice:
            self.hsuffix = table(
                [
                    self.vtables.per_vehicle_time(j, c + self.hprice[j][None, None, :])
                    for j, c in enumerate(self.cost)
                ]
            )
        self.suffix_clique = clique
        self.suffix_bit = bit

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
            self.extended = True
            probe = self.best_choice
            # The cost pass: the optimum's cost, with every bound and the
            # children in the order of the tightest one.
            self._dfs(0, 0.0, 0.0, tmask, hmask, [None] * n)  # type: ignore[list-item]
            if self.best_choice is not probe and self.best_choice is not None:
                # The ordering pass.  Of several equally cheap plans the one
                # returned has always been the first in the order of the
                # lookahead keys (decoupled prices), so search that order
                # again, now pruning everything that cannot reach the
                # optimum's cost, and stop at the first plan that does.
                self.target = self.best_total
                self.best_total = self.target + 1e-9 * max(1.0, abs(self.target))
                with contextlib.suppress(_Found):
                    self._dfs(0, 0.0, 0.0, tmask, hmask, [None] * n)  # type: ignore[list-item]
                self.target = None
        if self.best_choice is None:
            return GroupResult(None)
        out = []
        for i, (r, t, h) in enumerate(self.best_choice):
            out.append((int(self.vloc[i][r, t, h]), t, h))
        return GroupResult(tuple(out))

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
            bad = vg == forbidden[0]
            for g in forbidden[1:]:
                bad |= vg == g
            cost = np.where(bad, np.inf, cost)
        if not rest:
            # Last task: the cheapest real completion, no bound needed.
            flat = so_far + cost.ravel()
            k = int(np.argmin(flat))
            if flat[k] < self.best_total:
                if self.target is not None and not flat[k] <= self.target:
                    return  # ordering pass: only a plan of the optimal cost will do
                r, ti, hi = np.unravel_index(k, cost.shape)
                choice[i] = (int(r), int(t_idx[ti]), int(h_idx[hi]))
                self.best_total = float(flat[k])
                self.best_choice = list(choice)
                if self.target is not None:
                    raise _Found
            return
        banned = [
            [int(self.vgrp[a][choice[a]]) for a in self.order[:level] if self.differ[a][j]]
            for j in range(len(self.group.tasks))
        ]
        tasks = [i, *rest]
        masked = self._masked(tasks, tmask, hmask, banned, self.cost)
        coupled = bool(self.group.distinct or self.heading_clash)
        tables = self._tables(masked) if coupled else None
        if tables is not None and self._prunes_real(so_far + self._matching_bound(tasks, tables)):
            return
        # (Matchings on priced costs were measured to prune no further node.)
        # The lookahead on every cost source this node needs, in one pass:
        # real costs, decoupled prices (the order), chained prices (pruning).
        names: tuple[str, ...] = ("cost",)
        if len(rest) > 1:
            if self.priced:
                names += ("mcost",)
            if self.extended and self.cpriced:
                names += ("ccost",)
        dom = self._domains(rest, tmask, hmask, banned, self._sources(names))
        vcand = self.vgrp[i][:, t_idx][:, :, h_idx]
        looks = self._lookahead(i, rest, dom, len(names), t_idx, h_idx, vcand)
        look = looks[0]
        if len(rest) == 1:
            # One task left: the lookahead on real costs is its exact best
            # completion, so only the best child can improve the incumbent.
            exact = so_far + cost + look
            k = int(np.argmin(exact))
            if not exact.flat[k] < self.best_total:
                return
            r, ti, hi = np.unravel_index(k, exact.shape)
            t, h = int(t_idx[ti]), int(h_idx[hi])
            choice[i] = (int(r), t, h)
            new_t, new_h = self._propagate(i, t, h, rest, tmask, hmask)
            self._dfs(level + 1, so_far + float(cost[r, ti, hi]), 0.0, new_t, new_h, choice)
            return
        # The children's ORDER: the lookahead on real costs and (when prices
        # were found) on priced costs minus the constant, their max.  This
        # order decides which of several equally cheap plans is returned
        # (the first found), so it stays what it always was.
        key = so_far + cost + look
        mcost = self.mcost[i][:, t_idx][:, :, h_idx]
        mcost = np.where(np.isfinite(cost), mcost, np.inf)
        if self.priced:
            pbound = priced + mcost + looks[names.index("mcost")] - self.constant
            key = np.maximum(key, pbound)
        ahead = (looks[-1], len(names) - 1) if "ccost" in names else None
        prune = self._more_bounds(
            level, i, rest, tmask, dom, ahead, t_idx, h_idx, cost, so_far, tables, choice
        )
        flat = key.ravel()
        pflat = flat if prune is None else np.maximum(key, prune).ravel()
        if self.extended and self.target is None:
            flat = pflat  # the cost pass: tightest bounds first, any order will do
        order = np.argsort(flat, kind="stable")
        for k in order:
            if self._prunes_real(float(flat[k])):
                break  # every later child's key is at least as high
            if self._prunes_real(float(pflat[k])):
                continue  # a tighter bound: this child's subtree holds nothing better
            r, ti, hi = np.unravel_index(int(k), key.shape)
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

    def _more_bounds(
        self,
        level: int,
        i: int,
        rest: list[int],
        tmask: list[BoolArray],
        dom: dict[int, Domain],
        ahead: tuple[FloatArray, int] | None,
        t_idx: IntArray,
        h_idx: IntArray,
        cost: FloatArray,
        so_far: float,
        tables: Tables | None,
        choice: list[tuple[int, int, int]],
    ) -> FloatArray | None:
        """Per child, the max of the bounds that only prune (``None`` during the probe).

        The matching per candidate time, the subset tables (once per group
        and on this node's domains) and the priced time chain: all lower
        bounds on the child's best completion, so skipping a child whose
        bound reaches the incumbent never skips a strictly better plan, and
        never changes which of several equally cheap plans comes first.
        """
        if not self.extended:
            return None
        bound = np.full(cost.shape, -np.inf)
        if tables is not None and len(t_idx) > 1:
            tb = so_far + self._time_bound(i, rest, tmask, t_idx, tables)
            bound = np.maximum(bound, tb[None, :, None])
        if self.suffix is not None:
            used = 0
            for a in self.order[:level]:
                b = int(self.suffix_bit[self.vtables.compact[a][choice[a]]])
                if a in self.suffix_clique and b >= 0:
                    used |= 1 << b
            sets = np.full(cost.shape, used, dtype=np.intp)
            if i in self.suffix_clique:
                bits = self.suffix_bit[self.vtables.compact[i][:, t_idx][:, :, h_idx]]
                sets = sets | np.where(bits >= 0, 1 << np.maximum(bits, 0), 0)
            after = self.suffix.table[i][t_idx[None, :, None], sets]
            bound = np.maximum(bound, so_far + cost + after)
            if self.hsuffix is not None:
                # The same completions with the heading arcs priced (any prices >= 0
                # give a bound: docs/assign.md); the prefix pays its own prices.
                paid = sum(float(self.hprice[a][choice[a][2]]) for a in self.order[:level])
                hafter = self.hsuffix.table[i][t_idx[None, :, None], sets]
                own = self.hprice[i][h_idx][None, None, :]
                bound = np.maximum(bound, so_far + paid + cost + own + hafter - self.hconstant)
            if level > 0 and tables is not None:
                node = self._node_suffix(i, rest, tmask, t_idx, h_idx, tables[0], used)
                bound = np.maximum(bound, so_far + cost + node)
        if self.cpriced and ahead is not None:
            # ``ahead``: the lookahead on chained prices, and their source in ``dom``.
            look, src = ahead
            ccost = self.ccost[i][:, t_idx][:, :, h_idx]
            cprice = sum(float(self.ccost[a][choice[a]]) for a in self.order[:level])
            bound = np.maximum(bound, cprice + ccost + look - self.cconstant)
            chained = cprice + self._chain_look(i, rest, dom, src, t_idx) - self.cconstant
            bound = np.maximum(bound, chained[None, :, None] + ccost)
        return bound


register(Exact())
