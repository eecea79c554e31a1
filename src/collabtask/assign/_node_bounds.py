"""The exact search's lower bounds at one node of its tree (see ``_exact``).

Given the tasks still open and each one's remaining domain, these bound from
below what any completion can cost: the cheapest bid per (vehicle, time) and
per (time, heading) (``_tables``), a matching of distinct vehicles over them,
the same per fixed time of the branching task (``_time_bound``), the exact
heading-free completion table (``_node_suffix``), and the time chain's
lookahead (``_chain_look``), combined by ``_lookahead``.  They read the
search's prepared tables (declared below) and change none of them.
"""

from __future__ import annotations

import math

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

__all__ = ["NodeBounds", "Tables"]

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
            for g in banned[j]:
                dom = dom & (self.vgrp[j] != g)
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

    def _chain_look(
        self,
        i: int,
        rest: list[int],
        masked: dict[int, FloatArray],
        tmask: list[BoolArray],
        t_idx: IntArray,
    ) -> FloatArray:
        """``(len(t_idx),)``: per candidate time of task ``i``, the cheapest time-consistent
        completion of ``rest`` on ``masked`` (priced) costs, keeping only the
        time offsets between consecutive tasks of the search order and each
        task's times compatible with ``i``'s (a dynamic programme along that
        chain; headings and vehicles relaxed, their prices stand in).
        """
        n_b = len(t_idx)
        g: FloatArray | None = None  # (B, T of the next task's domain)
        g_task = -1
        total = np.zeros(n_b)
        for j in reversed(rest):
            cols = np.flatnonzero(tmask[j])
            if len(cols) == 0:
                return np.full(n_b, np.inf)
            val = np.broadcast_to(masked[j].min(axis=(0, 2))[cols][None, :], (n_b, len(cols)))
            tc = self.tcomp.get((i, j))
            if tc is not None:
                val = np.where(tc[t_idx][:, cols], val, np.inf)
            if g is not None:
                link = self.tcomp.get((j, g_task))
                if link is None:
                    total = total + g.min(axis=1)
                else:
                    ncols = np.flatnonzero(tmask[g_task])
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
        masked_all: dict[int, FloatArray],
        tmask: list[BoolArray],
        hmask: list[BoolArray],
        t_idx: IntArray,
        h_idx: IntArray,
        vcand: IntArray,
    ) -> FloatArray:
        """``(R, len(t_idx), len(h_idx))``: for each candidate of task ``i``, the sum
        over ``rest`` of each task's cheapest bid (``masked_all``: costs inside
        its domain, on a vehicle not banned by the assigned tasks) compatible
        with the candidate's time and heading and -- when the two must
        differ -- on a vehicle other than the candidate's vehicle ``vcand``.

        With one task left this is its exact best completion.  Vehicle
        awareness uses the classic "best and best with another label" pair:
        per point the two cheapest bidders (distinct vehicles by
        construction), reduced over compatible headings then times keeping
        the minimum, its vehicle, and the minimum over other vehicles.
        """
        total = np.zeros(vcand.shape)
        for j in rest:
            # Only task j's domain matters: every bid outside it is inf.
            tj = np.flatnonzero(tmask[j])
            hj = np.flatnonzero(hmask[j])
            if len(tj) == 0 or len(hj) == 0:
                total += np.inf
                continue
            masked = masked_all[j][:, tj][:, :, hj]  # (R, tj, hj)
            arg = np.argmin(masked, axis=0)
            b1 = np.take_along_axis(masked, arg[None], axis=0)[0]
            lab = np.take_along_axis(self.vgrp[j][:, tj][:, :, hj], arg[None], axis=0)[0]
            if masked.shape[0] > 1:
                b2 = np.partition(masked, 1, axis=0)[1]
            else:
                b2 = np.full_like(b1, np.inf)
            hc = self.hcomp.get((i, j))
            tc = self.tcomp.get((i, j))
            m1, l1, m2 = self._reduce(b1, lab, b2, None if hc is None else hc[:, hj], h_idx, axis=1)
            m1, l1, m2 = self._reduce(m1, l1, m2, None if tc is None else tc[:, tj], t_idx, axis=0)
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
