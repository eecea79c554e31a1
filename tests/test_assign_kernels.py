"""The exact search's vectorised kernels against their definitions, written out point by point.

Every one of them must give the very same values as the straightforward
computation it replaces (the search's path, and so which of several equally
cheap plans it returns, depends on them), including ties, ``inf`` and rows of
compatibility that are no single run.
"""

from __future__ import annotations

import numpy as np
import pytest

import collabtask.assign._reduce as reduce_module
from collabtask.assign._bound import allowed_min
from collabtask.assign._node_bounds import _reduce_last, _runs
from collabtask.assign._reduce import top_bidders


def _compat(rng: np.random.Generator, n_out: int, n: int, kind: str) -> np.ndarray:
    rows = np.zeros((n_out, n), dtype=np.bool_)
    for r in range(n_out):
        if kind == "interval":
            lo = int(rng.integers(0, n))
            rows[r, lo : lo + int(rng.integers(0, n - lo + 1))] = True
        elif kind == "circular":
            start, length = int(rng.integers(0, n)), int(rng.integers(0, n + 1))
            rows[r, (start + np.arange(length)) % n] = True
        else:
            rows[r] = rng.random(n) < 0.5
    return rows


def _triples(rng: np.random.Generator, shape: tuple[int, ...], n_lab: int) -> tuple:
    """(best, its label, best on another label) of random points with ties and inf."""
    vals = rng.integers(0, 6, (*shape, 3)).astype(np.float64)
    vals[rng.random(vals.shape) < 0.2] = np.inf
    labs = np.stack([rng.permutation(n_lab)[:3] for _ in range(int(np.prod(shape)))])
    labs = labs.reshape(*shape, 3)
    order = np.argsort(vals, axis=-1, kind="stable")
    vals = np.take_along_axis(vals, order, axis=-1)
    labs = np.take_along_axis(labs, order, axis=-1)
    return vals[..., 0], labs[..., 0].astype(np.intp), vals[..., 1]


@pytest.mark.parametrize("kind", ["interval", "circular", "arbitrary"])
def test_reduce_over_runs_equals_the_definition(kind: str) -> None:
    rng = np.random.default_rng({"interval": 1, "circular": 2, "arbitrary": 3}[kind])
    n_lab = 4
    for _ in range(60):
        s, a = (int(x) for x in rng.integers(1, 5, 2))
        n = int(rng.integers(1, 14))
        n_out = int(rng.integers(1, 14))
        b1, lab, b2 = _triples(rng, (s, a, n), n_lab)
        comp = _compat(rng, n_out, n, kind)
        if kind != "arbitrary":
            assert _runs(comp) is not None
        m1, l1, m2 = _reduce_last(b1, lab, b2, comp, n_out)
        assert m1.shape == l1.shape == m2.shape == (s, a, n_out)
        for x in range(s):
            for y in range(a):
                for o in range(n_out):
                    ok = np.flatnonzero(comp[o])
                    best = min((b1[x, y, c] for c in ok), default=np.inf)
                    assert m1[x, y, o] == best
                    for v in range(n_lab):
                        # Best over the allowed values on a label other than v.
                        other = [b1[x, y, c] if lab[x, y, c] != v else b2[x, y, c] for c in ok]
                        want = min(other, default=np.inf)
                        got = m2[x, y, o] if l1[x, y, o] == v else m1[x, y, o]
                        assert got == want, (x, y, o, v)


def test_runs_reads_separations_circularly_and_refuses_two_runs() -> None:
    circ = np.array([[True, False, False, True, True]])
    start, count = _runs(circ)  # type: ignore[misc]
    assert (int(start[0]), int(count[0])) == (3, 3)
    assert _runs(np.array([[True, False, True, False, True]])) is None
    start, count = _runs(np.zeros((2, 4), dtype=np.bool_))  # type: ignore[misc]
    assert count.tolist() == [0, 0]


def test_allowed_min_equals_the_masked_minimum() -> None:
    rng = np.random.default_rng(7)
    for kind in ("interval", "arbitrary"):
        for _ in range(40):
            x, t, b = (int(v) for v in rng.integers(1, 12, 3))
            table = rng.integers(0, 5, (x, t)).astype(np.float64)
            table[rng.random(table.shape) < 0.2] = np.inf
            allowed = _compat(rng, b, t, kind)
            want = np.where(allowed[:, None, :], table[None], np.inf).min(axis=2)
            assert np.array_equal(allowed_min(table, allowed), want)


@pytest.mark.parametrize("block", [1 << 17, 64, 1])
def test_top_bidders_selects_as_a_partition_along_the_vehicles(
    block: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The same bidders, order and costs as ``argpartition`` along axis 0, ties and inf
    included, however many blocks of points the selection is made in."""
    monkeypatch.setattr(reduce_module, "_BLOCK", block)
    rng = np.random.default_rng(11)
    for _ in range(30):
        n_v, n_t, n_h = int(rng.integers(2, 60)), int(rng.integers(1, 9)), int(rng.integers(1, 6))
        cost = rng.integers(0, 4, (n_v, n_t, n_h)).astype(np.float64)
        cost[rng.random(cost.shape) < 0.4] = np.inf
        vindex = np.arange(n_v, dtype=np.intp) * 2
        keep = int(rng.integers(1, n_v))
        part = np.argpartition(cost, keep - 1, axis=0)[:keep]
        part.sort(axis=0)
        sub = np.take_along_axis(cost, part, axis=0)
        idx = np.take_along_axis(part, np.argsort(sub, axis=0, kind="stable"), axis=0)
        got_c, got_i, got_v = top_bidders(cost, keep, vindex)
        assert np.array_equal(got_i, idx)
        assert np.array_equal(got_c, np.take_along_axis(cost, idx, axis=0))
        assert np.array_equal(got_v, vindex[idx])
