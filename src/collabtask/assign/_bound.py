"""Vectorised matching bounds for the exact search, per node and per candidate time.

Theory of operation
-------------------
Tasks that must pairwise use different vehicles (or may never share a
heading sample) can be relaxed to a min-cost *matching*: each task's cost for
a resource (a vehicle, a heading) is its cheapest bid with that resource
inside its domain, and the tasks take pairwise different resources.  Every
feasible completion is feasible for the matching, so its optimum is a lower
bound (the search in :mod:`._exact` relies on nothing else).

Two things make this cheap enough to use many times per node:

* **Tables once per node.**  For each unassigned task, the cheapest bid per
  ``(vehicle, time)`` (over the headings and bidders of its domain) and per
  ``(time, heading)`` (over its bidders) are computed once, vehicle minima by
  one ``minimum.reduceat`` over bids presorted by ``(vehicle, time)``.
* **A batch of matchings at once.**  The per-time bound fixes the branching
  task's *time* to each of its candidate times in turn and restricts every
  other task's times to those compatible with it (the implied offsets make
  this every task of a chain).  Ignoring time coupling was what made the
  old bound loose (k = 6 on the fine grid: 5-10 % below the optimum at the
  root, against 0.3 % with each time fixed), so whole time slices of
  children are pruned before any is expanded.  All the slices' matchings are
  solved together by one dynamic programme over task subsets, vectorised
  over the batch, each on only the ``m`` cheapest resources of each of its
  ``m`` tasks (exchange argument: any other resource of a task can be
  swapped for one of those, free and no costlier).
"""

from __future__ import annotations

import numpy as np

from collabtask.costs import FloatArray

from ._model import BoolArray, IntArray

__all__ = ["VehicleTables", "batched_matching", "greedy_clique"]


def greedy_clique(tasks: list[int], clash: list[list[bool]]) -> list[int]:
    """The tasks, in order, that clash with every task taken before them."""
    clique: list[int] = []
    for j in tasks:
        if all(clash[j][c] for c in clique):
            clique.append(j)
    return clique


_PRED: dict[int, IntArray] = {}


def _predecessors(m: int) -> IntArray:
    """``(2**m, m)``: ``mask`` without task ``j``, or ``2**m`` (an infinite slot) if absent."""
    pred = _PRED.get(m)
    if pred is None:
        masks = np.arange(1 << m)[:, None]
        bits = 1 << np.arange(m)[None, :]
        pred = np.where(masks & bits, masks ^ bits, 1 << m).astype(np.intp)
        _PRED[m] = pred
    return pred


def batched_matching(rows: FloatArray) -> FloatArray:
    """``(B,)``: per batch element, the min-cost assignment of ``m`` tasks to distinct columns.

    ``rows`` is ``(B, m, U)``: task ``j``'s cost for resource ``u``
    (``inf``: unavailable).  ``inf`` where no assignment exists.
    """
    n_b, m, n_u = rows.shape
    if m == 0:
        return np.zeros(n_b)
    arg = np.argmin(rows, axis=2)  # (B, m)
    mins = np.take_along_axis(rows, arg[:, :, None], axis=2)[:, :, 0]
    out: FloatArray = mins.sum(axis=1)
    if m == 1:
        return out
    # Where the tasks' cheapest resources already differ, that is the matching.
    srt = np.sort(arg, axis=1)
    clash = (srt[:, 1:] == srt[:, :-1]).any(axis=1) & np.isfinite(out)
    if n_u < m:
        out[:] = np.inf
        return out
    todo = np.flatnonzero(clash)
    if len(todo) == 0:
        return out
    sub = rows[todo]  # (b, m, U)
    keep = min(m, n_u)
    if keep < n_u:
        cand = np.argpartition(sub, keep - 1, axis=2)[:, :, :keep].reshape(len(todo), -1)
    else:
        cand = np.broadcast_to(np.arange(n_u)[None, :], (len(todo), n_u))
    cand = np.sort(cand, axis=1)
    if cand.shape[1] > 1:
        # Each resource once: repeats go last (as an absent resource, n_u) and
        # are dropped where every row has them; an absent resource costs inf,
        # so the programme below skips it without changing any value.
        dup = np.concatenate(
            [np.zeros((len(todo), 1), dtype=np.bool_), cand[:, 1:] == cand[:, :-1]], axis=1
        )
        cand = np.sort(np.where(dup, n_u, cand), axis=1)
        cand = cand[:, : int((~dup).sum(axis=1).max())]
    padded = np.concatenate([sub, np.full((*sub.shape[:2], 1), np.inf)], axis=2)
    cols = np.take_along_axis(
        padded, np.broadcast_to(cand[:, None, :], (*sub.shape[:2], cand.shape[1])), axis=2
    )
    pred = _predecessors(m)
    dp = np.full((len(todo), (1 << m) + 1), np.inf)
    dp[:, 0] = 0.0
    for c in range(cols.shape[2]):
        step = (dp[:, pred] + cols[:, None, :, c]).min(axis=2)  # (b, 2**m)
        np.minimum(dp[:, :-1], step, out=dp[:, :-1])
    out[todo] = dp[:, (1 << m) - 1]
    return out


class VehicleTables:
    """Per task, bids presorted by ``(vehicle, time)`` for per-node vehicle minima.

    ``vgrp[j]`` holds group-wide vehicle indices ``(R, T, H)``; vehicles are
    renumbered ``0..U-1`` over those that appear in any task.
    """

    def __init__(self, vgrp: list[IntArray]) -> None:
        used = np.unique(np.concatenate([v.ravel() for v in vgrp])) if vgrp else np.zeros(0)
        self.used = used.astype(np.intp)
        """Group-wide indices of the vehicles that appear, increasing (compact id = position)."""
        self.n_used = len(used)
        self.compact: list[IntArray] = []
        self.perm: list[IntArray] = []
        self.starts: list[IntArray] = []
        self.keys: list[IntArray] = []
        for v in vgrp:
            cv = np.searchsorted(used, v).astype(np.intp)  # (R, T, H)
            n_t = v.shape[1]
            key = (cv * n_t + np.arange(n_t)[None, :, None]).ravel()
            perm = np.argsort(key, kind="stable")
            sk = key[perm]
            starts = np.flatnonzero(np.concatenate([[True], sk[1:] != sk[:-1]]))
            self.compact.append(cv)
            self.perm.append(perm.astype(np.intp))
            self.starts.append(starts.astype(np.intp))
            self.keys.append(sk[starts].astype(np.intp))

    def per_vehicle_time(self, j: int, masked: FloatArray) -> FloatArray:
        """``(U, T)``: task ``j``'s cheapest ``masked`` bid per vehicle and time."""
        n_t = masked.shape[1]
        vals = np.minimum.reduceat(masked.ravel()[self.perm[j]], self.starts[j])
        out = np.full(self.n_used * n_t, np.inf)
        out[self.keys[j]] = vals
        table: FloatArray = out.reshape(self.n_used, n_t)
        return table


def allowed_min(table: FloatArray, allowed: BoolArray) -> FloatArray:
    """``(B, X)``: per batch row of ``allowed`` ``(B, T)``, the minimum of ``table`` ``(X, T)``."""
    out: FloatArray = np.where(allowed[:, None, :], table[None, :, :], np.inf).min(axis=2)
    return out


MAX_SUBSET_VEHICLES = 10
"""Vehicles :class:`SuffixTable` tracks; beyond them, the rest share one reusable row."""


def _range_min(values: FloatArray, comp: BoolArray) -> FloatArray:
    """``(T_a, S)``: per row ``t`` of ``comp`` ``(T_a, T_b)``, the minimum of ``values[comp[t]]``.

    ``values`` is ``(T_b, S)``.  Rows that are intervals (the usual case:
    offsets between uniform grids) use a sparse table of range minima;
    others a masked minimum.
    """
    n_a, n_b = comp.shape
    out = np.full((n_a, values.shape[1]), np.inf)
    any_ok = comp.any(axis=1)
    lo = np.argmax(comp, axis=1)
    hi = n_b - 1 - np.argmax(comp[:, ::-1], axis=1)
    interval = any_ok & (comp.sum(axis=1) == hi - lo + 1)
    if interval.any():
        rows = np.flatnonzero(interval)
        span = hi[rows] - lo[rows] + 1
        k = np.floor(np.log2(span)).astype(np.intp)
        levels = [values]
        while len(levels) <= int(k.max()):  # only the levels the spans need
            prev, w = levels[-1], 1 << (len(levels) - 1)
            levels.append(np.minimum(prev[:-w], prev[w:]))
        for lev in np.unique(k):
            sel = rows[k == lev]
            tab = levels[int(lev)]
            out[sel] = np.minimum(tab[lo[sel]], tab[hi[sel] - (1 << int(lev)) + 1])
    for t in np.flatnonzero(any_ok & ~interval):
        out[t] = values[comp[t]].min(axis=0)
    return out


class SuffixTable:
    """Exact cheapest completions of a time chain with distinct vehicles, headings relaxed.

    For the search order ``o_0 .. o_{n-1}`` (a chain: each task linked to the
    previous one by a time compatibility, or starting a new segment),
    ``table[p][t, S]`` is the cheapest cost of tasks ``o_{p+1} ..`` given
    that ``o_p`` is at time index ``t`` and the vehicles in the bit set ``S``
    (bits of the tracked vehicles) are taken by earlier tasks of ``clique``;
    tasks of ``clique`` use pairwise different tracked vehicles outside
    ``S``.  With ``pooled`` (per task, its cheapest untracked bid per time),
    untracked vehicles may be reused: a relaxation that keeps the table at
    ``2 ** MAX_SUBSET_VEHICLES`` sets for any team.  Every other
    constraint is dropped (a relaxation), so ``cost so far + cost of o_p's
    choice + table[p][t, S]`` is a lower bound on every completion.  The
    offset-window instances where the chain prices and the matchings both
    stay 3 % below the optimum (k = 6, V = 10, 101 x 36) are exactly those
    where the relaxation that drops only headings is within 0.3 %.
    """

    def __init__(
        self,
        per_vt: list[FloatArray],
        chain: list[tuple[int, BoolArray | None]],
        clique: set[int],
        n_vehicles: int,
        pooled: list[FloatArray | None] | None = None,
    ) -> None:
        n_s = 1 << n_vehicles
        self.table: dict[int, FloatArray] = {}
        items = list(chain)
        last = items[-1][0]
        n_t_last = per_vt[last].shape[1]
        after = np.zeros((n_t_last, n_s))  # table of the position after p (in its own times)
        self.table[last] = after
        for pos in range(len(items) - 2, -1, -1):
            j = items[pos][0]
            nj, comp = items[pos + 1]
            cvt = per_vt[nj]  # (U, T_next)
            if nj in clique:
                inner = np.full(after.shape, np.inf)
                n_t_next = after.shape[0]
                for v in range(n_vehicles):
                    # Sets without bit v face their union with it: a view, no gather.
                    shape = (n_t_next, n_s >> (v + 1), 2, 1 << v)
                    with_v = after.reshape(shape)[:, :, 1, :]
                    without = inner.reshape(shape)[:, :, 0, :]
                    np.minimum(without, cvt[v][:, None, None] + with_v, out=without)
                pool = None if pooled is None else pooled[nj]
                if pool is not None:  # untracked vehicles: reusable, no bit
                    np.minimum(inner, pool[:, None] + after, out=inner)
            else:
                best = cvt.min(axis=0)
                pool = None if pooled is None else pooled[nj]
                if pool is not None:
                    best = np.minimum(best, pool)
                inner = best[:, None] + after
            n_t = per_vt[j].shape[1]
            if comp is None:
                here = np.broadcast_to(inner.min(axis=0)[None], (n_t, n_s)).copy()
            else:
                here = _range_min(inner, comp)
            self.table[j] = here
            after = here
