"""The exact search's lower bounds at one node of its tree (see ``_exact``).

Given the tasks still open and each one's remaining domain, these bound from
below what any completion can cost: the cheapest bid per (vehicle, time) and
per (time, heading) (``_tables``), a matching of distinct vehicles over them,
the same per fixed time of the branching task (``_time_bound``), the exact
heading-free completion table (``_node_suffix``), and the time chain's
lookahead (``_chain_look``), combined by ``_lookahead``.  They read the
search's prepared tables (declared below) and change none of them.

Cost per node, not the bounds' values, is what the kernels below are for:
every cost source a node needs is gathered once per open task
(``_domains``, from the sources stacked by ``_sources``), the lookahead
reduces all of them in each array operation, and compatibilities whose rows
are runs are reduced by sparse tables of merged (best, vehicle, best other)
triples (``_reduce_runs``).  Each computes exactly the values of the masked
passes it replaced (minima in another order), so the search's path, and the
plan it returns among equally cheap ones, stay the same.
"""

from __future__ import annotations

import math
from typing import NamedTuple, TypeVar

import numpy as np

from collabtask.costs import FloatArray

from ._bound import (
    SuffixTable,
    VehicleTables,
    allowed_min,
    batched_matching,
    greedy_clique,
)
from ._model import BoolArray, Group, IntArray

__all__ = ["Domain", "NodeBounds", "Tables"]

Tables = tuple[dict[int, FloatArray], dict[int, FloatArray]]
"""Per task: cheapest bid per ``(vehicle, time)``, and per ``(time, heading)`` (or none)."""


class NodeBounds:
    """The lower bounds of one search node, over the search's prepared tables."""

    group: Group
    cost: list[FloatArray]
    vgrp: list[IntArray]
    tcomp: dict[tuple[int, int], BoolArray]
    hcomp: dict[tuple[int, int], BoolArray]
    differ: list[list[bool]]
    heading_clash: list[list[bool]]
    vtables: VehicleTables
    suffix_clique: set[int]
    suffix_bit: IntArray
    chain_comp: dict[int, BoolArray]
    n_vehicles: int
    vlast: list[IntArray]
    """Per task, ``vgrp`` as ``(T, H, R)``: the bidders of a point contiguous."""
    _stacks: dict[tuple[str, ...], list[FloatArray]]

    def _masked(
        self,
        tasks: list[int],
        tmask: list[BoolArray],
        hmask: list[BoolArray],
        banned: list[list[int]],
        src: list[FloatArray],
    ) -> dict[int, FloatArray]:
        """Per task, ``src`` with every bid outside its domain (or on a banned vehicle) ``inf``."""
        out: dict[int, FloatArray] = {}
        for j in tasks:
            dom = tmask[j][None, :, None] & hmask[j][None, None, :]
            if banned[j]:
                free = np.ones(self.n_vehicles, dtype=np.bool_)
                free[banned[j]] = False
                dom = dom & free[self.vgrp[j]]  # one lookup for all banned vehicles
            out[j] = np.where(dom, src[j], np.inf)
        return out

    def _tables(self, masked: dict[int, FloatArray]) -> Tables:
        """Per task, its cheapest masked bid per ``(vehicle, time)`` and per ``(time, heading)``."""
        vt = {j: self.vtables.per_vehicle_time(j, m) for j, m in masked.items()}
        ht = {j: m.min(axis=0) for j, m in masked.items()} if self.heading_clash else {}
        return vt, ht

    def _matching_bound(self, tasks: list[int], tables: Tables) -> float:
        """Lower bound on the cost of ``tasks`` that keeps one all-different, dropping the rest.

        Two relaxations, of which the larger is returned.  (a) Tasks that
        must pairwise use distinct vehicles: each task's cost for each
        vehicle is its cheapest bid in its domain, and the tasks form a
        min-cost matching to vehicles.  (b) Tasks whose heading separations
        forbid equal headings: the same with headings as the resource.
        Every solution is feasible for both relaxations, so both are lower
        bounds (see :mod:`._bound`).
        """
        vt, ht = tables
        best = self._match1(tasks, {j: vt[j].min(axis=1) for j in tasks}, self.differ)
        if ht:
            hb = self._match1(tasks, {j: ht[j].min(axis=0) for j in tasks}, self.heading_clash)
            best = max(best, hb)
        return best

    @staticmethod
    def _match1(tasks: list[int], rows: dict[int, FloatArray], clash: list[list[bool]]) -> float:
        clique = greedy_clique(tasks, clash)
        total = math.fsum(float(rows[j].min()) for j in tasks if j not in clique)
        mat = np.stack([rows[j] for j in clique])
        arg = np.argmin(mat, axis=1)
        if len(set(arg.tolist())) == len(clique):  # cheapest resources differ: the matching
            return total + math.fsum(mat[np.arange(len(clique)), arg].tolist())
        return total + float(batched_matching(mat[None])[0])

    def _time_bound(
        self,
        i: int,
        rest: list[int],
        tmask: list[BoolArray],
        t_idx: IntArray,
        tables: Tables,
    ) -> FloatArray:
        """``(len(t_idx),)``: the matching bound of ``[i, *rest]`` with task ``i``'s time fixed.

        For each candidate time of task ``i``, every other task's times are
        restricted to those compatible with it (see :mod:`._bound`).
        """
        vt, ht = tables
        tasks = [i, *rest]
        allowed: dict[int, tuple[IntArray, BoolArray] | None] = {}
        for j in rest:
            tc = self.tcomp.get((i, j))
            cols = np.flatnonzero(tmask[j])
            allowed[j] = None if tc is None else (cols, tc[t_idx][:, cols])

        def rows_of(table: dict[int, FloatArray], by_time: bool) -> dict[int, FloatArray]:
            # table[j]: (X, T) when by_time (vehicles), else (T, X) (headings).
            out: dict[int, FloatArray] = {}
            for j in tasks:
                tab = table[j] if by_time else table[j].T
                if j == i:
                    out[j] = tab[:, t_idx].T
                    continue
                al = allowed[j]
                if al is None:
                    out[j] = np.broadcast_to(tab.min(axis=1)[None], (len(t_idx), tab.shape[0]))
                else:
                    out[j] = allowed_min(tab[:, al[0]], al[1])
            return out

        best = self._match_batch(tasks, rows_of(vt, True), self.differ)
        if ht:
            best = np.maximum(
                best, self._match_batch(tasks, rows_of(ht, False), self.heading_clash)
            )
        return best

    @staticmethod
    def _match_batch(
        tasks: list[int], rows: dict[int, FloatArray], clash: list[list[bool]]
    ) -> FloatArray:
        clique = greedy_clique(tasks, clash)
        total = np.zeros(next(iter(rows.values())).shape[0])
        for j in tasks:
            if j not in clique:
                total = total + rows[j].min(axis=1)
        return total + batched_matching(np.stack([rows[j] for j in clique], axis=1))

    def _node_suffix(
        self,
        i: int,
        rest: list[int],
        tmask: list[BoolArray],
        t_idx: IntArray,
        h_idx: IntArray,
        vt: dict[int, FloatArray],
        used: int,
    ) -> FloatArray:
        """``(R, len(t_idx), len(h_idx))``: :class:`SuffixTable` again, on this node's domains.

        ``vt`` holds each task's cheapest bid per ``(vehicle, time)`` inside
        its domain (headings and times compatible with the assigned tasks,
        their vehicles banned); ``used`` is the assigned tasks' vehicle bits.
        The free tracked vehicles are renumbered, so the table shrinks by
        half with every assigned task.
        """
        bit = self.suffix_bit
        free = np.flatnonzero((bit >= 0) & ((used >> np.maximum(bit, 0)) & 1 == 0))
        other = np.setdiff1d(np.arange(len(bit)), free)
        fbit = np.full(len(bit), -1, dtype=np.intp)
        fbit[free] = np.arange(len(free))
        per_vt: dict[int, FloatArray] = {i: np.zeros((len(free), len(t_idx)))}
        pooled: dict[int, FloatArray | None] = {i: None}
        chain: list[tuple[int, BoolArray | None]] = [(i, None)]
        prev_cols = t_idx
        for j in rest:
            cols = np.flatnonzero(tmask[j])
            per_vt[j] = vt[j][free][:, cols]
            pooled[j] = vt[j][other][:, cols].min(axis=0) if len(other) else None
            comp = self.chain_comp.get(j)
            chain.append((j, None if comp is None else comp[prev_cols][:, cols]))
            prev_cols = cols
        n = len(self.group.tasks)
        dummy = np.zeros((len(free), 1))
        table = SuffixTable(
            [per_vt.get(j, dummy) for j in range(n)],
            chain,
            self.suffix_clique,
            len(free),
            [pooled.get(j) for j in range(n)],
        ).table[i]  # (len(t_idx), 2 ** F)
        sets = np.zeros((1, len(t_idx), 1), dtype=np.intp)
        if i in self.suffix_clique:
            fb = fbit[self.vtables.compact[i][:, t_idx][:, :, h_idx]]
            sets = np.where(fb >= 0, 1 << np.maximum(fb, 0), 0)
        out: FloatArray = table[np.arange(len(t_idx))[None, :, None], sets]
        return np.broadcast_to(out, (self.cost[i].shape[0], len(t_idx), len(h_idx)))

    def _sources(self, names: tuple[str, ...]) -> list[FloatArray]:
        """Per task, the named cost arrays (``cost``, ``mcost``, ``ccost``) stacked ``(S, T, H, R)``.

        Cached until the prices change (:meth:`_price` clears ``_stacks``), so
        every node gathers its domains from all sources in one indexing step;
        the bidders of a point are contiguous (the lookahead reduces over them
        first).
        """
        got = self._stacks.get(names)
        if got is None:
            lists = [getattr(self, n) for n in names]
            got = [
                np.ascontiguousarray(np.stack([src[j] for src in lists]).transpose(0, 2, 3, 1))
                for j in range(len(self.cost))
            ]
            self._stacks[names] = got
        return got

    def _domains(
        self,
        rest: list[int],
        tmask: list[BoolArray],
        hmask: list[BoolArray],
        banned: list[list[int]],
        stacks: list[FloatArray],
    ) -> dict[int, Domain]:
        """Per task of ``rest``: its domain's times and headings, and every stacked
        source's bids there ``(S, a, b, R)`` (``inf`` on a banned vehicle), with
        their vehicles ``(a, b, R)``; ``None`` for an empty domain.
        """
        out: dict[int, Domain] = {}
        for j in rest:
            tj = np.flatnonzero(tmask[j])
            hj = np.flatnonzero(hmask[j])
            if len(tj) == 0 or len(hj) == 0:
                out[j] = Domain(tj, hj, None, None)
                continue
            ts, hs = _outer(tj, hj)
            lab = self.vlast[j][ts, hs]
            sub = stacks[j][:, ts, hs]
            if banned[j]:
                bad = lab == banned[j][0]
                for g in banned[j][1:]:
                    bad |= lab == g
                sub = np.where(bad[None], np.inf, sub)
            out[j] = Domain(tj, hj, sub, lab)
        return out

    def _chain_look(
        self,
        i: int,
        rest: list[int],
        dom: dict[int, Domain],
        src: int,
        t_idx: IntArray,
    ) -> FloatArray:
        """``(len(t_idx),)``: per candidate time of task ``i``, the cheapest time-consistent
        completion of ``rest`` on source ``src`` of ``dom`` (priced) costs, keeping only
        the time offsets between consecutive tasks of the search order and each
        task's times compatible with ``i``'s (a dynamic programme along that
        chain; headings and vehicles relaxed, their prices stand in).
        """
        n_b = len(t_idx)
        g: FloatArray | None = None  # (B, T of the next task's domain)
        g_task = -1
        total = np.zeros(n_b)
        for j in reversed(rest):
            d = dom[j]
            cols = d.times
            if len(cols) == 0:
                return np.full(n_b, np.inf)
            # No heading left (no cost block): every time costs inf.
            best = np.full(len(cols), np.inf) if d.cost is None else d.cost[src].min(axis=(1, 2))
            val = np.broadcast_to(best[None, :], (n_b, len(cols)))
            tc = self.tcomp.get((i, j))
            if tc is not None:
                val = np.where(tc[t_idx][:, cols], val, np.inf)
            if g is not None:
                link = self.tcomp.get((j, g_task))
                if link is None:
                    total = total + g.min(axis=1)
                else:
                    ncols = dom[g_task].times
                    cont = np.where(link[cols][:, ncols][None], g[:, None, :], np.inf)
                    val = val + cont.min(axis=2)
            g, g_task = val, j
        if g is not None:
            total = total + g.min(axis=1)
        return total

    def _lookahead(
        self,
        i: int,
        rest: list[int],
        dom: dict[int, Domain],
        n_src: int,
        t_idx: IntArray,
        h_idx: IntArray,
        vcand: IntArray,
    ) -> FloatArray:
        """``(S, R, len(t_idx), len(h_idx))``: per source of ``dom`` and candidate of
        task ``i``, the sum over ``rest`` of each task's cheapest bid (inside its
        domain, on a vehicle not banned by the assigned tasks) compatible with
        the candidate's time and heading and -- when the two must differ -- on
        a vehicle other than the candidate's vehicle ``vcand``.

        With one task left this is its exact best completion.  Vehicle
        awareness uses the classic "best and best with another label" pair:
        per point the two cheapest bidders (distinct vehicles by
        construction), reduced over compatible headings then times keeping
        the minimum, its vehicle, and the minimum over other vehicles.  All
        sources go through each step together (one array operation each).
        """
        total = np.zeros((n_src, *vcand.shape))
        for j in rest:
            d = dom[j]
            if d.cost is None or d.vehicles is None:
                total += np.inf
                continue
            masked = d.cost  # (S, a, b, R): only task j's domain matters
            arg = np.argmin(masked, axis=3)  # (S, a, b)
            b1 = masked.min(axis=3)
            n_a, n_b = arg.shape[1:]
            lab = d.vehicles[np.arange(n_a)[:, None], np.arange(n_b)[None, :], arg]
            if masked.shape[3] > 1:
                b2 = np.partition(masked, 1, axis=3)[..., 1]
            else:
                b2 = np.full_like(b1, np.inf)
            hc = self.hcomp.get((i, j))
            tc = self.tcomp.get((i, j))
            hcomp = None if hc is None else hc[h_idx][:, d.headings]
            tcomp = None if tc is None else tc[t_idx][:, d.times]
            # The minimum over compatible (time, heading) pairs is the same in
            # either order; reduce first the axis whose result is smaller
            # (fewer rows for the second reduction).
            if len(t_idx) < len(d.times):
                m1, l1, m2 = _reduce_last(
                    b1.transpose(0, 2, 1), lab.transpose(0, 2, 1), b2.transpose(0, 2, 1),
                    tcomp, len(t_idx),
                )  # fmt: skip  # (S, b, nt)
                m1, l1, m2 = (x.transpose(0, 2, 1) for x in (m1, l1, m2))  # (S, nt, b)
                m1, l1, m2 = _reduce_last(m1, l1, m2, hcomp, len(h_idx))  # (S, nt, nh)
            else:
                m1, l1, m2 = _reduce_last(b1, lab, b2, hcomp, len(h_idx))  # (S, a, nh)
                m1, l1, m2 = _reduce_last(
                    m1.transpose(0, 2, 1), l1.transpose(0, 2, 1), m2.transpose(0, 2, 1),
                    tcomp, len(t_idx),
                )  # fmt: skip
                m1, l1, m2 = (x.transpose(0, 2, 1) for x in (m1, l1, m2))  # (S, nt, nh)
            if self.differ[i][j]:
                total += np.where(vcand[None] == l1[:, None], m2[:, None], m1[:, None])
            else:
                total += m1[:, None]
        return total


class Domain(NamedTuple):
    """One open task's domain at a node (see :meth:`NodeBounds._domains`)."""

    times: IntArray
    headings: IntArray
    cost: FloatArray | None
    """``(S, len(times), len(headings), R)``, or ``None`` when the domain is empty."""
    vehicles: IntArray | None
    """``(len(times), len(headings), R)``: group-wide vehicle of each bid."""


def _outer(rows: IntArray, cols: IntArray) -> tuple[IntArray | slice, IntArray | slice]:
    """Indices selecting the block ``rows x cols`` of two adjacent axes.

    A run of consecutive indices becomes a slice (a view, no gather).
    """
    r: IntArray | slice = rows
    c: IntArray | slice = cols
    if int(rows[-1]) - int(rows[0]) + 1 == len(rows):
        r = slice(int(rows[0]), int(rows[-1]) + 1)
    if int(cols[-1]) - int(cols[0]) + 1 == len(cols):
        c = slice(int(cols[0]), int(cols[-1]) + 1)
    if not isinstance(r, slice) and not isinstance(c, slice):
        r = rows[:, None]
    return r, c


def _reduce_last(
    b1: FloatArray,
    lab: IntArray,
    b2: FloatArray,
    comp: BoolArray | None,
    n_out: int,
) -> tuple[FloatArray, IntArray, FloatArray]:
    """Reduce the last axis of a (best, its vehicle, best other vehicle) triple.

    With ``comp`` (``(n_out, n)`` compatibility of task ``i``'s values with
    task ``j``'s ``n`` values on that axis), the result's last axis has
    ``n_out`` entries, each reducing over the compatible ones only; without
    it, one reduction broadcast to ``n_out``.  Minima do not depend on the
    order they are taken in, so the values are those of any other order;
    of equally cheap vehicles any may be kept as the best one (the best
    other vehicle then costs as much).
    """
    if comp is None:
        a = np.argmin(b1, axis=-1)[..., None]
        m1 = np.take_along_axis(b1, a, axis=-1)
        l1 = np.take_along_axis(lab, a, axis=-1)
        m2 = np.where(lab == l1, b2, b1).min(axis=-1, keepdims=True)
        shape = (*m1.shape[:-1], n_out)
        return np.broadcast_to(m1, shape), np.broadcast_to(l1, shape), np.broadcast_to(m2, shape)
    runs = _runs(comp)
    if runs is not None:
        return _reduce_runs((b1, lab, b2), *runs)
    c1 = np.where(comp, b1[..., None, :], np.inf)  # (..., n_out, n)
    a = np.argmin(c1, axis=-1)[..., None]
    m1 = np.take_along_axis(c1, a, axis=-1)[..., 0]
    lab4 = lab[..., None, :]
    l1 = np.take_along_axis(lab4, a, axis=-1)
    alt = np.where(lab4 == l1, b2[..., None, :], b1[..., None, :])
    m2 = np.where(comp, alt, np.inf).min(axis=-1)
    return m1, l1[..., 0], m2


_A = TypeVar("_A", FloatArray, IntArray)

Triple = tuple[FloatArray, IntArray, FloatArray]
"""(best, its vehicle, best on another vehicle), elementwise."""


def _merge(a: Triple, b: Triple) -> Triple:
    """The triple of the union of two sets from theirs (exact; overlaps are harmless)."""
    am1, al1, am2 = a
    bm1, bl1, bm2 = b
    take_a = am1 <= bm1
    m1 = np.where(take_a, am1, bm1)
    l1 = np.where(take_a, al1, bl1)
    # Each side's best on a vehicle other than the union's best one.
    m2 = np.minimum(np.where(al1 == l1, am2, am1), np.where(bl1 == l1, bm2, bm1))
    return m1, l1, m2


def _runs(comp: BoolArray) -> tuple[IntArray, IntArray] | None:
    """Per row of ``comp`` ``(n_out, n)``: the start and length of its run of allowed
    values, read circularly (a heading separation allows all but an arc); ``None``
    when some row is no single run.
    """
    n = comp.shape[1]
    count = comp.sum(axis=1)
    lo = np.argmax(comp, axis=1)
    hi = n - 1 - np.argmax(comp[:, ::-1], axis=1)
    linear = (count > 0) & (hi - lo + 1 == count)
    if linear.all():
        return lo, count
    gap = ~comp
    glo = np.argmax(gap, axis=1)
    ghi = n - 1 - np.argmax(gap[:, ::-1], axis=1)
    circular = (count > 0) & (count < n) & (ghi - glo + 1 == n - count)
    if not (linear | circular | (count == 0)).all():
        return None
    start = np.where(linear, lo, np.where(circular, (ghi + 1) % n, 0))
    return start.astype(np.intp), count.astype(np.intp)


def _reduce_runs(leaf: Triple, start: IntArray, count: IntArray) -> Triple:
    """:func:`_reduce_last` over runs of the last axis, by a sparse table of merged triples.

    ``log2(run)`` merges of the whole axis and one per output, instead of
    one masked pass over every (output, value) pair.  The table is built with
    the run axis first, so each level merges two contiguous blocks (strided
    views of the last axis made every merge several times slower).
    """
    n = leaf[0].shape[-1]
    twice = bool((start + count > n).any())  # circular runs: read the axis twice over

    lead = (leaf[0].ndim - 1, *range(leaf[0].ndim - 1))  # the run axis first
    back = (*range(1, leaf[0].ndim), 0)

    def first(x: _A) -> _A:
        x = x.transpose(lead)
        return np.concatenate([x, x[: n - 1]], axis=0) if twice else np.ascontiguousarray(x)

    empty = count == 0
    span = np.maximum(count, 1)
    k = np.floor(np.log2(span)).astype(np.intp)
    levels: list[Triple] = [(first(leaf[0]), first(leaf[1]), first(leaf[2]))]
    for lev in range(1, int(k.max()) + 1):
        w = 1 << (lev - 1)
        m1, l1, m2 = levels[-1]
        levels.append(_merge((m1[:-w], l1[:-w], m2[:-w]), (m1[w:], l1[w:], m2[w:])))
    if int(k.min()) == int(k.max()):
        tab = levels[int(k[0])]
        second = start + span - (1 << int(k[0]))
        out = _merge(
            (tab[0][start], tab[1][start], tab[2][start]),
            (tab[0][second], tab[1][second], tab[2][second]),
        )
    else:
        shape = (len(start), *levels[0][0].shape[1:])
        out = (np.empty(shape), np.empty(shape, dtype=np.intp), np.empty(shape))
        for lev in np.unique(k):
            sel = np.flatnonzero(k == lev)
            tab = levels[int(lev)]
            a_at = start[sel]
            b_at = a_at + span[sel] - (1 << int(lev))
            part = _merge(
                (tab[0][a_at], tab[1][a_at], tab[2][a_at]),
                (tab[0][b_at], tab[1][b_at], tab[2][b_at]),
            )
            out[0][sel], out[1][sel], out[2][sel] = part
    m1, l1, m2 = out[0].transpose(back), out[1].transpose(back), out[2].transpose(back)
    if bool(empty.any()):
        m1 = np.where(empty, np.inf, m1)
        m2 = np.where(empty, np.inf, m2)
    return m1, l1, m2
