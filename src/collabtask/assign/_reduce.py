"""Search preparation for ``exact``: bidder reduction and implied time offsets.

See facts 1 and 2 of :mod:`._exact`'s theory of operation: only each point's
``d + 1`` cheapest bidders can be in an optimum when a task must differ from
``d`` others, and all-pairs shortest paths over the offsets give every pair
of tasks its tightest implied window.
"""

from __future__ import annotations

import math

import numpy as np

from collabtask.costs import FloatArray

from ._model import Group, IntArray

__all__ = ["implied_windows", "top_bidders"]


_BLOCK = 1 << 17
"""Bids per block of points :func:`top_bidders` makes contiguous at a time (1 MB)."""


def top_bidders(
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
        # Each point's bids made contiguous, (points, V): the selection runs on
        # the same sequence per point as along axis 0 (the same result), without
        # gathering each point's bids from V strided rows (most of `prepare`'s
        # time at V = 1000 on the fine grid).
        # In blocks of points, so the copy stays small (cache-sized, reused).
        bids = cost.reshape(n_v, -1)
        n_p = bids.shape[1]
        idx = np.empty((keep, n_p), dtype=np.intp)
        step = max(1, _BLOCK // n_v)
        for p0 in range(0, n_p, step):
            flat = np.ascontiguousarray(bids[:, p0 : p0 + step].T)
            part = np.argpartition(flat, keep - 1, axis=1)[:, :keep]
            part.sort(axis=1)  # ties at equal cost: lower vehicle index first
            sub = np.take_along_axis(flat, part, axis=1)
            idx[:, p0 : p0 + step] = np.take_along_axis(
                part, np.argsort(sub, axis=1, kind="stable"), axis=1
            ).T
        idx = idx.reshape(keep, *cost.shape[1:])
    idx = idx.astype(np.intp)
    return np.take_along_axis(cost, idx, axis=0), idx, vindex[idx]


def implied_windows(group: Group) -> dict[tuple[int, int], tuple[float, float]]:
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
