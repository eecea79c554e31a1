"""Lagrangian prices that let the exact search bound vehicles and headings jointly.

Theory of operation
-------------------
Two families of coupling constraints are what make the sample-point problem
hard on fine grids with small teams: *distinct vehicles* and *heading
separation*.  Both can be written as clique inequalities over the 0/1 choice
variables ``x[j, v, t, h]`` (task ``j`` done by ``v`` at ``(t, h)``):

* for a set ``D`` of tasks that must use pairwise different vehicles, and
  every vehicle ``u``: ``sum_{j in D} [v_j = u] <= 1``;
* for a set ``S`` of tasks pairwise separated by at least ``s`` degrees, and
  every heading arc ``W`` narrower than ``s``: at most one task of ``S`` has
  its heading in ``W`` (two headings inside such an arc are less than ``s``
  apart, so they may not both be used).

Pricing each inequality with a multiplier ``>= 0`` (vehicle prices
``lam``, arc prices ``mu``) and moving it into the objective gives, for any
prices, the modified cost ``c'_j(v, t, h) = c_j(v, t, h) + lam[v] +
sum_{W ∋ h} mu[W]`` and a constant ``C = sum(lam) + sum(mu)``.  For every
*feasible* assignment ``x`` each inequality holds, so
``sum c'(x) - C <= sum c(x)``.  Hence any lower bound on the modified
problem (over any relaxation of the feasible set) minus ``C`` is a lower
bound on the true optimum: the search in :mod:`._exact` may use ``c'`` in
all its bounds without losing optimality, whatever prices are chosen.
Prices only change how *tight* the bounds are.

Good prices come from a short subgradient ascent on the Lagrangian dual
``L(lam, mu) = min c' - C`` of the relaxation that keeps only a *chain of
time offsets* (each task's best priced bid per time, joined along the chain
by a dynamic programme; without a chain, each task on its own): a vehicle or
arc that several tasks want gets dearer, one nobody wants gets cheaper,
until the tasks' independent choices conflict less.  Keeping the times
coupled matters with offset windows: on k = 6, V = 10, 101 x 36, seed 2
(optimum 214.8) the decoupled dual reaches 209.3, the chained one 214.3.
This is the classic bound for assignment problems with side constraints; with it the bound "understands" that two tasks cannot both
take the same vehicle *and* that they cannot both take nearby headings,
which neither the vehicle matching nor the heading matching alone can.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from collabtask.costs import FloatArray
from collabtask.tasks import DistinctVehicles

from ._model import EPS, BoolArray, Group, IntArray

__all__ = ["Chain", "Prices", "chain_argmin", "heading_clique", "prices", "vehicle_cliques"]

ITERATIONS = 60
"""Subgradient steps (each one vectorised pass over the tasks' reduced bids)."""

Chain = Sequence[tuple[int, BoolArray | None]]
"""Tasks in order, each with its ``(T_prev, T_j)`` time compatibility with the previous
one, or ``None`` where a new, independent segment starts."""


def chain_argmin(mc: Sequence[FloatArray], chain: Chain) -> tuple[float, list[int]]:
    """The minimum of ``sum_j mc[j]`` over time-consistent choices along ``chain``.

    Returns the total and, per task, the flat index into ``mc[j]`` achieving
    it.  Every task must appear in ``chain`` exactly once.
    """
    items = list(chain)
    best_rh: dict[int, IntArray] = {}  # per task and time: flat (r, h) of its best bid
    unary: dict[int, FloatArray] = {}
    for j, _ in items:
        r, t, h = mc[j].shape
        per_t = np.moveaxis(mc[j], 1, 0).reshape(t, r * h)
        a = np.argmin(per_t, axis=1)
        best_rh[j] = a
        unary[j] = per_t[np.arange(t), a]
    # Backward: value[j][t] = unary + the best continuation coupled to j.
    value: dict[int, FloatArray] = {}
    follow: dict[int, IntArray] = {}  # follow[b][t_a]: b's best time after a at t_a
    total = 0.0
    for pos in range(len(items) - 1, -1, -1):
        j, comp = items[pos]
        val = unary[j]
        if pos + 1 < len(items) and items[pos + 1][1] is not None:
            nj, ncomp = items[pos + 1]
            assert ncomp is not None
            cand = np.where(ncomp, value[nj][None, :], np.inf)  # (T_j, T_next)
            follow[nj] = np.argmin(cand, axis=1)
            val = val + cand[np.arange(cand.shape[0]), follow[nj]]
        value[j] = val
        if comp is None:
            total += float(val.min())
    times: dict[int, int] = {}
    t_prev = 0
    for j, comp in items:
        t_prev = int(np.argmin(value[j])) if comp is None else int(follow[j][t_prev])
        times[j] = t_prev
    flats = []
    for j, m in enumerate(mc):
        r, t, h = m.shape
        rh = int(best_rh[j][times[j]])
        flats.append(int(np.ravel_multi_index((rh // h, times[j], rh % h), (r, t, h))))
    return total, flats


@dataclass(frozen=True)
class Prices:
    """Modified costs per task and the constant to subtract (see the module docstring)."""

    mcost: tuple[FloatArray, ...]
    """Per task, ``(R, T, H)``: reduced bids plus vehicle and heading prices."""
    constant: float
    """``sum(lam) + sum(mu)``: subtract from any bound computed on ``mcost``."""
    dual: float
    """The best dual value found: a lower bound on the group's optimum."""
    heading: tuple[FloatArray, ...] = ()
    """Per task, ``(H,)``: the heading prices alone (zeros off the heading clique)."""
    heading_constant: float = 0.0
    """``sum(mu)``: subtract from any bound computed on costs plus ``heading`` alone."""


def vehicle_cliques(group: Group) -> list[list[int]]:
    """Local task sets that must use pairwise different vehicles (one per constraint)."""
    local = {td.index: k for k, td in enumerate(group.tasks)}
    out: list[list[int]] = []
    for c in group.constraints:
        if isinstance(c, DistinctVehicles) and len(c.tasks) > 1:
            out.append(sorted(local[t] for t in c.tasks))
    return out


def heading_clique(group: Group) -> tuple[list[int], float]:
    """A set of tasks pairwise separated by at least ``s`` degrees, and ``s``.

    Greedy: start from the most separated pair and add every task separated
    from all members by at least that much.  Empty when there is no
    separation above the comparison tolerance.
    """
    n = len(group.tasks)
    sep = np.zeros((n, n))
    for a, b, d in group.separations:
        sep[a, b] = sep[b, a] = max(sep[a, b], d)
    if n < 2 or sep.max() <= 4 * EPS:
        return [], 0.0
    ia, ib = (int(x) for x in np.unravel_index(int(np.argmax(sep)), sep.shape))
    clique = [ia, ib]
    s = float(sep[ia, ib])
    for x in range(n):
        if x not in clique and all(sep[x, m] >= s for m in clique):
            clique.append(x)
    return sorted(clique), s


def _arc_membership(headings: FloatArray, starts: FloatArray, width: float) -> FloatArray:
    """``(H, W)`` 0/1: heading ``h`` lies in the closed arc ``[start, start + width]``."""
    d = (headings[:, None] - starts[None, :]) % 360.0
    return (d <= width).astype(np.float64)


def prices(
    group: Group,
    cost: list[FloatArray],
    vgrp: list[IntArray],
    upper: float | None,
    chain: Chain | None = None,
) -> Prices:
    """Subgradient ascent on the dual; ``upper`` (a known solution cost) sets the steps.

    With ``chain`` the relaxation keeps those time offsets (see the module
    docstring), otherwise every task is on its own.
    """
    n = len(group.tasks)
    n_veh = len(group.vehicles)
    vcl = vehicle_cliques(group)
    hcl, s = heading_clique(group)
    # Arcs start at every heading sample of the clique's tasks; a width a
    # little under ``s - EPS`` keeps any two of its headings conflicting
    # (their distance is below the ``s - EPS`` that the checker accepts).
    width = s - 4 * EPS
    if hcl:
        starts = np.unique(np.concatenate([group.tasks[j].headings for j in hcl]) % 360.0)
        member = {j: _arc_membership(group.tasks[j].headings, starts, width) for j in hcl}
    else:
        starts = np.zeros(0)
        member = {}
    lam = np.zeros((len(vcl), n_veh))
    mu = np.zeros(len(starts))
    in_v = [[c for c, members in enumerate(vcl) if j in members] for j in range(n)]

    def modified(lam: FloatArray, mu: FloatArray) -> list[FloatArray]:
        out = []
        for j in range(n):
            m = cost[j]
            if in_v[j]:
                m = m + lam[in_v[j]].sum(axis=0)[vgrp[j]]
            if j in member:
                m = m + (member[j] @ mu)[None, None, :]
            out.append(m)
        return out

    best_dual = -math.inf
    best = (lam.copy(), mu.copy())
    if not vcl and not hcl:
        mc = modified(lam, mu)
        low = math.fsum(float(m.min()) for m in mc) if chain is None else chain_argmin(mc, chain)[0]
        return Prices(tuple(mc), 0.0, low)
    theta = 1.0
    stall = 0
    for _ in range(ITERATIONS):
        mc = modified(lam, mu)
        if chain is None:
            flat = [int(np.argmin(m)) for m in mc]
            low = math.fsum(float(m.flat[f]) for m, f in zip(mc, flat, strict=True))
        else:
            low, flat = chain_argmin(mc, chain)
        if not math.isfinite(low):
            break
        dual = low - float(lam.sum()) - float(mu.sum())
        if dual > best_dual + 1e-12 * max(1.0, abs(dual)):
            best_dual, best, stall = dual, (lam.copy(), mu.copy()), 0
        else:
            stall += 1
            if stall >= 5:
                theta /= 2.0
                stall = 0
        # Subgradient: usage minus capacity for every priced inequality.
        g_lam = -np.ones_like(lam)
        g_mu = -np.ones_like(mu)
        for j in range(n):
            r, t, h = np.unravel_index(flat[j], mc[j].shape)
            for c in in_v[j]:
                g_lam[c, int(vgrp[j][r, t, h])] += 1.0
            if j in member:
                g_mu += member[j][h]
        # Directions that would push a zero price negative carry no information.
        g_lam = np.where((lam <= 0) & (g_lam < 0), 0.0, g_lam)
        g_mu = np.where((mu <= 0) & (g_mu < 0), 0.0, g_mu)
        norm = float((g_lam**2).sum() + (g_mu**2).sum())
        if norm == 0.0:
            break  # the decoupled choices are feasible for every priced inequality
        gap = (upper - dual) if upper is not None and upper > dual else 0.05 * abs(dual) + 1.0
        step = theta * gap / norm
        lam = np.maximum(0.0, lam + step * g_lam)
        mu = np.maximum(0.0, mu + step * g_mu)
        if theta < 1e-4:
            break
    lam, mu = best
    heading = tuple(member[j] @ mu if j in member else np.zeros(cost[j].shape[2]) for j in range(n))
    return Prices(
        tuple(modified(lam, mu)),
        float(lam.sum()) + float(mu.sum()),
        best_dual,
        heading,
        float(mu.sum()),
    )
