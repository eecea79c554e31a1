"""The exact search's two bound modes and the benchmark budgets of ``exact`` and brute force."""

from __future__ import annotations

import math

import pytest

import collabtask.assign._exact as exact_module
from collabtask.assign import SOLVERS, BruteForce, BudgetExceeded, Exact, solve, violations
from collabtask.bench.assign import make_problem
from test_assign import _fine_small_team_problem, _random_problem, _same_cost


def test_priced_bounds_from_the_first_node_still_match_brute_force(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # With no unpriced probe every search prices at once and bounds by the
    # max of real and priced bounds; it must stay exact.
    monkeypatch.setattr(exact_module, "PROBE_NODES", 0)
    for seed in range(120):
        problem = _random_problem(seed)
        exact = solve(problem, solver="exact")
        assert _same_cost(exact, solve(problem, solver="brute-force")), seed
        if exact.feasible:
            assert violations(problem, exact) == [], seed


def test_searches_past_the_probe_match_brute_force() -> None:
    # Seeds of the fine small-team shape that the 40-node probe cannot
    # finish, so the priced restart (keeping the probe's incumbent) decides.
    restarted = 0
    solver = SOLVERS["exact"]
    assert isinstance(solver, Exact)
    for seed in range(24, 44):
        problem = _fine_small_team_problem(seed)
        exact = solver.solve(problem)
        restarted += solver.nodes > exact_module.PROBE_NODES
        assert _same_cost(exact, solve(problem, solver="brute-force")), seed
    assert restarted >= 3


def test_too_few_vehicles_for_distinct_tasks_is_proved_at_once() -> None:
    # 6 tasks that must use distinct vehicles, 3 vehicles: an infinite bound
    # prunes even before any incumbent exists (it once compared inf with NaN).
    solver = Exact()
    sol = solver.solve(make_problem(1, 3, 6, "101x36", "window"))
    assert not sol.feasible
    assert "DistinctVehicles" in (sol.reason or "")
    assert solver.nodes <= 1


def test_exact_node_budget_raises_and_unbudgeted_exact_finishes() -> None:
    problem = make_problem(3, 10, 6, "21x8", "window")
    with pytest.raises(BudgetExceeded, match="search nodes"):
        Exact(max_nodes=2).solve(problem)
    with pytest.raises(BudgetExceeded):
        Exact(max_seconds=0.0).solve(problem)
    assert SOLVERS["exact"].solve(problem).feasible


def test_brute_force_time_and_pair_budgets_raise() -> None:
    problem = make_problem(1, 10, 3, "21x8")
    with pytest.raises(BudgetExceeded, match=r" s$"):
        BruteForce(max_seconds=0.0).solve(problem)
    with pytest.raises(BudgetExceeded, match="pairings"):
        BruteForce(max_pairs=10).solve(problem)
    small = make_problem(1, 3, 3, "21x8")
    assert math.isclose(
        BruteForce(max_pairs=10**9, max_seconds=60.0).solve(small).total_cost,
        solve(small).total_cost,
    )
