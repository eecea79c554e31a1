"""The exact search's bounds against direct computations, and exact against brute force."""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import collabtask.assign._exact as exact_module
from collabtask.assign import SOLVERS, Bid, Exact, Problem, solve, violations
from collabtask.assign._bound import SuffixTable, batched_matching
from collabtask.bench.assign import make_problem
from collabtask.costs import Axis, CostFunction
from collabtask.tasks import DistinctVehicles, HeadingSeparation, TimeOffset
from test_assign import _random_problem, _same_cost


def test_batched_matching_equals_enumeration() -> None:
    rng = np.random.default_rng(5)
    for _ in range(300):
        m, n_u, n_b = int(rng.integers(1, 5)), int(rng.integers(1, 7)), int(rng.integers(1, 4))
        rows = rng.uniform(0.0, 10.0, (n_b, m, n_u))
        if rng.random() < 0.5:
            rows = np.round(rows)  # ties
        rows[rng.random(rows.shape) < 0.3] = np.inf
        got = batched_matching(rows)
        for b in range(n_b):
            costs = [
                math.fsum(rows[b, j, p[j]] for j in range(m))
                for p in itertools.permutations(range(n_u), m)
            ]
            want = min(costs, default=math.inf)
            assert got[b] == pytest.approx(want) or got[b] == want == math.inf


def _suffix_by_definition(
    per_vt: list[np.ndarray],
    chain: list[tuple[int, np.ndarray | None]],
    clique: set[int],
    n_v: int,
) -> dict[int, np.ndarray]:
    """The table's recursion written out point by point (no views, no range minima)."""
    n_s = 1 << n_v
    last = chain[-1][0]
    after = np.zeros((per_vt[last].shape[1], n_s))
    out = {last: after}
    for pos in range(len(chain) - 2, -1, -1):
        j = chain[pos][0]
        nj, comp = chain[pos + 1]
        inner = np.full(after.shape, np.inf)
        for t in range(after.shape[0]):
            for s in range(n_s):
                for v in range(n_v):
                    if nj in clique and s >> v & 1:
                        continue
                    s2 = s | (1 << v) if nj in clique else s
                    inner[t, s] = min(inner[t, s], per_vt[nj][v, t] + after[t, s2])
        here = np.full((per_vt[j].shape[1], n_s), np.inf)
        for t in range(here.shape[0]):
            ok = np.ones(after.shape[0], dtype=bool) if comp is None else comp[t]
            if ok.any():
                here[t] = inner[ok].min(axis=0)
        out[j] = here
        after = here
    return out


def test_suffix_table_equals_its_definition() -> None:
    rng = np.random.default_rng(7)
    for _ in range(60):
        n_v, n = int(rng.integers(1, 5)), int(rng.integers(2, 5))
        n_t = [int(rng.integers(1, 7)) for _ in range(n)]
        per_vt = [
            np.where(rng.random((n_v, t)) < 0.3, np.inf, rng.uniform(0.0, 5.0, (n_v, t)))
            for t in n_t
        ]
        order = [int(x) for x in rng.permutation(n)]
        chain: list[tuple[int, np.ndarray | None]] = []
        for p, j in enumerate(order):
            if p == 0 or rng.random() < 0.2:
                chain.append((j, None))
                continue
            ta, tb = np.arange(n_t[order[p - 1]])[:, None], np.arange(n_t[j])[None, :]
            # Intervals (the sparse-table path) and arbitrary sets (the fallback).
            comp = (
                np.abs(ta - tb) <= 1 if rng.random() < 0.5 else rng.random((ta.size, tb.size)) < 0.6
            )
            chain.append((j, comp))
        clique = {j for j in range(n) if rng.random() < 0.7}
        got = SuffixTable(per_vt, chain, clique, n_v).table
        want = _suffix_by_definition(per_vt, chain, clique, n_v)
        for j in want:
            assert np.array_equal(got[j], want[j]), j


def _team_problem(seed: int) -> Problem:
    """Larger teams on tiny grids: bidder reduction and every bound, at an oracle-checkable size."""
    rng = np.random.default_rng(seed)
    k = int(rng.integers(2, 4))
    n_v = int(rng.integers(2, 40))
    n_t, n_h = int(rng.integers(1, 4)), int(rng.choice([1, 2, 4]))
    axes = (Axis("time", 0.0, 5.0, n_t), Axis("heading", 0.0, 360.0 / n_h, n_h, periodic=True))
    bids = []
    for v in range(n_v):
        for task in range(k):
            c = rng.uniform(0.0, 20.0, (n_t, n_h))
            if rng.random() < 0.3:
                c = np.round(c)
            c[rng.random(c.shape) < 0.3] = np.inf
            bids.append(Bid(f"v{v:02d}", task, CostFunction(axes, c)))
    cons: list[object] = []
    for t in range(k - 1):
        lo = 5.0 * int(rng.integers(-1, 2))
        cons.append(TimeOffset(t, t + 1, lo, lo + 5.0 * int(rng.integers(0, 2))))
    if n_h > 1 and rng.random() < 0.5:
        cons += [HeadingSeparation(a, b, 90.0) for a in range(k) for b in range(a + 1, k)]
    cons.append(DistinctVehicles(tuple(range(k))))
    return Problem(k, tuple(bids), tuple(cons))  # type: ignore[arg-type]


@contextmanager
def _mode(mode: str) -> Iterator[None]:
    """``eager``: no probe, so prices, the subset tables and both passes on every group."""
    saved = exact_module.PROBE_NODES
    if mode == "eager":
        exact_module.PROBE_NODES = 0
    try:
        yield
    finally:
        exact_module.PROBE_NODES = saved


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 100_000),
    family=st.sampled_from(["random", "team"]),
    mode=st.sampled_from(["default", "eager"]),
)
def test_exact_equals_brute_force_on_random_instances(seed: int, family: str, mode: str) -> None:
    problem = _random_problem(seed) if family == "random" else _team_problem(seed)
    with _mode(mode):
        exact = solve(problem, solver="exact")
    oracle = solve(problem, solver="brute-force")
    assert _same_cost(exact, oracle), (exact.total_cost, oracle.total_cost)
    if exact.feasible:
        assert violations(problem, exact) == []
        assert math.isclose(exact.total_cost, math.fsum(a.cost for a in exact.assignments))
    else:
        assert exact.assignments == () and exact.total_cost == math.inf and exact.reason


def test_offset_windows_with_a_small_team_no_longer_take_thousands_of_nodes() -> None:
    # k = 6, V = 10, 101 x 36, offset windows, seed 3: 4,786 nodes (26 s) with
    # the matching and decoupled prices alone; the subset tables and the chained
    # prices close the gap those left (3 % at the root).  Both passes count.
    solver = SOLVERS["exact"]
    assert isinstance(solver, Exact)
    sol = solver.solve(make_problem(3, 10, 6, "101x36", "window"))
    assert sol.feasible and violations(make_problem(3, 10, 6, "101x36", "window"), sol) == []
    assert sol.total_cost == pytest.approx(169.1195846950074, rel=1e-12)
    assert solver.nodes < 400


def _plan(problem: Problem) -> list[tuple[int, str, dict[str, float], float]]:
    return [(a.task, a.vehicle, dict(a.values), a.cost) for a in solve(problem).assignments]


def _coarse_costs(seed: int, v: int, k: int, cons: str, quantum: float) -> Problem:
    """A benchmark instance with costs rounded to ``quantum``: many equally cheap plans."""
    p = make_problem(seed, v, k, "21x8", cons)
    bids = tuple(
        Bid(
            b.vehicle,
            b.task,
            CostFunction(b.cost.axes, np.round(b.cost.values / quantum) * quantum),
        )
        for b in p.bids
    )
    return Problem(p.n_tasks, bids, p.constraints)


@pytest.mark.parametrize("probe", [0, 3])
def test_of_equally_cheap_plans_the_same_one_is_returned_as_without_the_new_bounds(
    probe: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The bounds that only prune, and the cost pass ordered by them, must not
    # change WHICH optimal plan comes back (the protocol's awards, and so the
    # simulator's outcomes, depend on it).  Without them the search is the
    # earlier single pass.  With rounded costs, the cost pass alone returns
    # another optimal plan on about a third of these (the ordering pass is
    # what brings the same one back).
    monkeypatch.setattr(exact_module, "PROBE_NODES", probe)
    problems = [_random_problem(s) for s in range(100)]
    problems += [
        _coarse_costs(s, v, k, cons, q)
        for s in range(1, 25)
        for v, k, cons, q in ((5, 4, "window", 5.0), (6, 3, "exact", 5.0), (8, 4, "exact", 10.0))
    ]
    new = [_plan(p) for p in problems]
    monkeypatch.setattr(exact_module._Search, "_more_bounds", lambda self, *a: None)
    old = [_plan(p) for p in problems]
    assert new == old
    assert sum(1 for p in new if p) >= 50


def test_the_hard_offset_window_seed_takes_tens_of_nodes_not_hundreds() -> None:
    # k = 6, V = 10, 101 x 36, offset windows, seed 8: 643 nodes (2.0 s on an
    # idle machine) with the heading-free subset table, whose relaxation is
    # 0.45 % under the optimum there (206.68 against 207.62).  The same table on
    # costs plus the decoupled dual's heading prices is 0.11 % under it, and
    # the cost and ordering passes prune on it.  Both passes count.
    problem = make_problem(8, 10, 6, "101x36", "window")
    solver = SOLVERS["exact"]
    assert isinstance(solver, Exact)
    sol = solver.solve(problem)
    assert sol.feasible and violations(problem, sol) == []
    assert sol.total_cost == pytest.approx(207.61681982034517, rel=1e-12)
    assert solver.nodes < 150


def _heading_priced_root_bound(search: exact_module._Search) -> float:
    """The root bound of the heading-priced subset table, written out for the first task."""
    assert search.hsuffix is not None
    i = search.order[0]
    bits = search.suffix_bit[search.vtables.compact[i]]
    sets = np.where(bits >= 0, 1 << np.maximum(bits, 0), 0) if i in search.suffix_clique else 0
    t = np.arange(search.cost[i].shape[1])[None, :, None]
    after = search.hsuffix.table[i][t, sets]
    own = search.hprice[i][None, None, :]
    return float(np.min(search.cost[i] + own + after)) - search.hconstant


def test_the_heading_priced_subset_table_never_exceeds_the_optimum(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # Any heading prices >= 0 give a lower bound (docs/assign.md, point 5):
    # checked at the root against brute force, where every group is priced.
    searches: list[exact_module._Search] = []
    run = exact_module._Search.run

    def keep(self: exact_module._Search) -> object:
        searches.append(self)
        return run(self)

    monkeypatch.setattr(exact_module._Search, "run", keep)
    checked = 0
    for seed in range(1, 31):
        k, v = 2 + seed % 2 + (seed % 5 == 0), 3 + seed % 4
        problem = make_problem(seed, v, k, "21x8", "window" if seed % 2 else "exact")
        searches.clear()
        with _mode("eager"):
            exact = solve(problem, solver="exact")
        oracle = solve(problem, solver="brute-force")
        assert _same_cost(exact, oracle)
        for s in searches:
            if s.hsuffix is not None:
                bound = _heading_priced_root_bound(s)
                assert bound <= oracle.total_cost + 1e-9 * max(1.0, abs(oracle.total_cost))
                checked += 1
    assert checked >= 15
