"""Tests of the task assigner: exact against the brute-force oracle, the checker, validation."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from collabtask.assign import (
    SOLVERS,
    Bid,
    Problem,
    Solution,
    Solver,
    solve,
    violations,
)
from collabtask.costs import Axis, CostFunction
from collabtask.tasks import DistinctVehicles, HeadingSeparation, TimeOffset, TimeWindow


def _random_problem(seed: int) -> Problem:
    """A small random instance: varied V, k, grids, windows, separations, infeasible cells."""
    rng = np.random.default_rng(seed)
    k = int(rng.integers(1, 5))
    n_v = int(rng.integers(1, 6))
    n_t = int(rng.integers(1, 7))
    n_h = int(rng.choice([1, 2, 3, 4, 8]))
    step = float(rng.choice([2.5, 5.0]))
    extra = rng.random() < 0.15  # an axis no constraint refers to
    axes: tuple[Axis, ...] = (
        Axis("time", 0.0, step, n_t),
        Axis("heading", 0.0, 360.0 / n_h, n_h, periodic=True),
    )
    if extra:
        axes = (*axes, Axis("altitude", 100.0, 50.0, 2))
    shape = tuple(a.count for a in axes)
    p_inf = float(rng.choice([0.0, 0.3, 0.6, 0.95]))
    bids = []
    for task in range(k):
        for v in range(n_v):
            if rng.random() < 0.15:
                continue  # not every vehicle bids for every task
            c = rng.uniform(0.0, 10.0, shape)
            if rng.random() < 0.2:
                c = np.round(c)  # ties
            c[rng.random(shape) < p_inf] = np.inf
            bids.append(Bid(f"v{v}", task, CostFunction(axes, c)))
    cons: list[object] = []
    for t in range(k - 1):
        if rng.random() < 0.8:
            lo = step * int(rng.integers(-1, 3))
            hi = lo + step * int(rng.integers(0, 3)) * float(rng.choice([1.0, 0.5]))
            a, b = (t, t + 1) if rng.random() < 0.8 else (t + 1, t)
            cons.append(TimeOffset(a, b, lo, hi))
    if k >= 3 and rng.random() < 0.2:
        cons.append(TimeOffset(0, k - 1, 0.0, 2 * step))  # closes a cycle of offsets
    for a in range(k):
        for b in range(a + 1, k):
            if rng.random() < 0.5:
                cons.append(HeadingSeparation(a, b, float(rng.choice([0.0, 45.0, 90.0, 135.0]))))
    if k > 1 and rng.random() < 0.7:
        members = [t for t in range(k) if rng.random() < 0.8]
        cons.append(DistinctVehicles(tuple(members) if len(members) > 1 else tuple(range(k))))
    if rng.random() < 0.3:
        cons.append(TimeWindow(int(rng.integers(0, k)), step, 3 * step))
    perm = rng.permutation(len(bids))
    return Problem(k, tuple(bids[i] for i in perm), tuple(cons))  # type: ignore[arg-type]


def _same_cost(a: Solution, b: Solution) -> bool:
    if a.feasible != b.feasible:
        return False
    return not a.feasible or math.isclose(a.total_cost, b.total_cost, rel_tol=1e-9, abs_tol=1e-9)


@pytest.mark.parametrize("chunk", range(8))
def test_exact_matches_brute_force_and_satisfies_constraints(chunk: int) -> None:
    feasible = 0
    for seed in range(chunk * 50, chunk * 50 + 50):
        problem = _random_problem(seed)
        exact = solve(problem, solver="exact")
        oracle = solve(problem, solver="brute-force")
        assert _same_cost(exact, oracle), (seed, exact, oracle)
        if exact.feasible:
            feasible += 1
            assert violations(problem, exact) == [], seed
            assert violations(problem, oracle) == [], seed
            assert len(exact.assignments) == problem.n_tasks
            assert math.isclose(exact.total_cost, math.fsum(a.cost for a in exact.assignments))
        else:
            assert exact.assignments == ()
            assert exact.total_cost == math.inf
            assert exact.reason
    # The generator must exercise both outcomes, or the comparison proves little.
    assert 5 <= feasible <= 45


def _grid() -> tuple[Axis, Axis]:
    return (Axis.time(0.0, 20.0, 5.0), Axis.heading(90.0))


def _bid(vehicle: str, task: int, values: list[list[float]]) -> Bid:
    return Bid(vehicle, task, CostFunction(_grid(), np.array(values, dtype=float)))


def _flat(cost: float) -> list[list[float]]:
    return [[cost] * 4 for _ in range(5)]


def _paper_problem(seed: int = 3, n_vehicles: int = 6) -> Problem:
    rng = np.random.default_rng(seed)
    axes = (Axis.time(0.0, 100.0, 5.0), Axis.heading(45.0))
    bids = tuple(
        Bid(f"doug{v}", t, CostFunction(axes, rng.uniform(1.0, 10.0, (21, 8))))
        for v in range(n_vehicles)
        for t in range(3)
    )
    cons = (
        TimeOffset(0, 1, 5.0, 5.0),
        TimeOffset(1, 2, 5.0, 5.0),
        HeadingSeparation(0, 1, 45.0),
        HeadingSeparation(1, 2, 45.0),
        HeadingSeparation(0, 2, 45.0),
        DistinctVehicles((0, 1, 2)),
    )
    return Problem(3, bids, cons)


def test_paper_three_phase_case_meets_offsets_headings_and_distinct_vehicles() -> None:
    problem = _paper_problem()
    sol = solve(problem)
    assert sol.feasible and sol.solver == "exact"
    a0, a1, a2 = sol.assignments
    assert a1.values["time"] - a0.values["time"] == pytest.approx(5.0)
    assert a2.values["time"] - a1.values["time"] == pytest.approx(5.0)
    assert len({a0.vehicle, a1.vehicle, a2.vehicle}) == 3
    assert violations(problem, sol) == []
    assert math.isclose(sol.total_cost, solve(problem, solver="brute-force").total_cost)


@pytest.mark.parametrize("solver", sorted(SOLVERS))
def test_solution_does_not_depend_on_bid_order(solver: str) -> None:
    problem = _paper_problem(seed=5, n_vehicles=4)
    reference = solve(problem, solver=solver)
    shuffled = list(problem.bids)
    for seed in range(3):
        random.Random(seed).shuffle(shuffled)
        again = solve(Problem(problem.n_tasks, tuple(shuffled), problem.constraints), solver=solver)
        assert again == reference


def test_ties_go_to_lowest_vehicle_id_then_earliest_time() -> None:
    bids = (_bid("b", 0, _flat(1.0)), _bid("a", 0, _flat(1.0)), _bid("c", 0, _flat(1.0)))
    for name in SOLVERS:
        (a,) = solve(Problem(1, bids), solver=name).assignments
        assert (a.vehicle, a.values["time"], a.values["heading"]) == ("a", 0.0, 0.0), name


def test_task_without_bids_makes_problem_infeasible_naming_it() -> None:
    sol = solve(Problem(2, (_bid("a", 0, _flat(1.0)),)))
    assert not sol.feasible and sol.total_cost == math.inf and sol.assignments == ()
    assert sol.reason is not None and "task 1" in sol.reason


def test_task_with_only_infeasible_bids_is_named() -> None:
    bids = (_bid("a", 0, _flat(1.0)), _bid("a", 1, _flat(math.inf)), _bid("b", 1, _flat(math.inf)))
    for name in SOLVERS:
        sol = solve(Problem(2, bids), solver=name)
        assert not sol.feasible
        assert sol.reason is not None and "task 1" in sol.reason


def test_time_window_excluding_every_feasible_point_is_reported() -> None:
    cost = _flat(1.0)
    cost[0] = [math.inf] * 4  # feasible only from t = 5 on
    sol = solve(Problem(1, (_bid("a", 0, cost),), (TimeWindow(0, 0.0, 2.0),)))
    assert not sol.feasible and sol.reason is not None and "task 0" in sol.reason


def test_unmeetable_distinct_vehicles_is_named_in_reason() -> None:
    bids = (_bid("a", 0, _flat(1.0)), _bid("a", 1, _flat(1.0)))
    sol = solve(Problem(2, bids, (DistinctVehicles((0, 1)),)))
    assert not sol.feasible
    assert sol.reason is not None and "DistinctVehicles" in sol.reason


def test_unmeetable_time_offset_is_named_in_reason() -> None:
    bids = (_bid("a", 0, _flat(1.0)), _bid("b", 1, _flat(1.0)))
    sol = solve(Problem(2, bids, (TimeOffset(0, 1, 30.0, 40.0),)))
    assert not sol.feasible
    assert sol.reason is not None and "TimeOffset" in sol.reason


def test_offset_window_between_grid_points_uses_epsilon_and_bounds() -> None:
    # 5 s grid, window 4..6 s: only the 5 s pair is consistent, even with rounding.
    cost_a = _flat(5.0)
    cost_a[0] = [0.0] * 4
    bids = (_bid("a", 0, cost_a), _bid("b", 1, _flat(1.0)))
    sol = solve(Problem(2, bids, (TimeOffset(0, 1, 4.0, 6.0),)))
    a0, a1 = sol.assignments
    assert (a0.values["time"], a1.values["time"]) == (0.0, 5.0)


def test_heading_separation_wraps_around_north() -> None:
    # Cheapest headings 0 and 270 are 90 deg apart across 360: allowed at 90, not at 91.
    ca, cb = _flat(5.0), _flat(5.0)
    for row in ca:
        row[0] = 0.0
    for row in cb:
        row[3] = 0.0
    bids = (_bid("a", 0, ca), _bid("b", 1, cb))
    ok = solve(Problem(2, bids, (HeadingSeparation(0, 1, 90.0),)))
    assert ok.total_cost == 0.0
    tight = solve(Problem(2, bids, (HeadingSeparation(0, 1, 91.0),)))
    assert tight.total_cost == 5.0
    assert violations(Problem(2, bids, (HeadingSeparation(0, 1, 91.0),)), ok) != []


def test_unrelated_tasks_are_solved_independently() -> None:
    rng = np.random.default_rng(7)
    bids = tuple(
        Bid(f"v{v}", t, CostFunction(_grid(), rng.uniform(0.0, 10.0, (5, 4))))
        for v in range(5)
        for t in range(40)
    )
    sol = solve(Problem(40, bids))
    assert sol.feasible
    for a in sol.assignments:
        assert a.cost == min(b.cost.min() for b in bids if b.task == a.task)


def test_greedy_breaks_couplings_that_exact_respects() -> None:
    # Vehicle "a" is cheapest for both tasks; they must differ and be 5 s apart.
    bids = (
        _bid("a", 0, _flat(1.0)),
        _bid("a", 1, _flat(1.0)),
        _bid("b", 0, _flat(3.0)),
        _bid("b", 1, _flat(2.0)),
    )
    problem = Problem(2, bids, (DistinctVehicles((0, 1)), TimeOffset(0, 1, 5.0, 5.0)))
    greedy = solve(problem, solver="greedy")
    assert not greedy.feasible and len(greedy.assignments) == 2
    assert violations(problem, greedy)
    assert greedy.reason is not None and "DistinctVehicles" in greedy.reason
    exact = solve(problem)
    assert exact.feasible and exact.total_cost == 3.0 and violations(problem, exact) == []


def test_greedy_equals_exact_without_couplings() -> None:
    problem = _random_problem(11)
    uncoupled = Problem(problem.n_tasks, problem.bids)
    assert _same_cost(solve(uncoupled, solver="greedy"), solve(uncoupled, solver="exact"))


def test_violations_reports_unknown_vehicle_and_missing_task() -> None:
    problem = Problem(2, (_bid("a", 0, _flat(1.0)), _bid("a", 1, _flat(1.0))))
    good = solve(problem)
    assert violations(problem, good) == []
    bogus = Solution(
        feasible=True,
        assignments=(
            type(good.assignments[0])(
                task=0, vehicle="zz", values={"time": 0.0, "heading": 0.0}, cost=1.0
            ),
        ),
        total_cost=1.0,
        reason=None,
        solver="test",
    )
    found = violations(problem, bogus)
    assert any("did not bid" in v for v in found) and any(
        "task 1 is not assigned" in v for v in found
    )


def test_empty_problem_is_feasible_with_zero_cost() -> None:
    for name in SOLVERS:
        sol = solve(Problem(0, ()), solver=name)
        assert sol.feasible and sol.total_cost == 0.0 and sol.assignments == ()


def test_unknown_solver_names_known_ones() -> None:
    with pytest.raises(ValueError, match=r"brute-force.*exact.*greedy"):
        solve(Problem(0, ()), solver="simplex")


def test_solvers_are_registered_strategies() -> None:
    assert {"exact", "brute-force", "greedy"} <= set(SOLVERS)
    assert all(isinstance(s, Solver) and s.name == n for n, s in SOLVERS.items())


def test_bids_with_different_axes_for_one_task_are_rejected() -> None:
    other = Bid("b", 0, CostFunction((Axis.time(0.0, 10.0, 5.0),), [1.0, 2.0, 3.0]))
    with pytest.raises(ValueError, match="share the task's axes"):
        solve(Problem(1, (_bid("a", 0, _flat(1.0)), other)))


@pytest.mark.parametrize(
    ("n_tasks", "constraint", "match"),
    [
        (2, TimeOffset(0, 2, 0.0, 1.0), "second 2"),
        (2, TimeOffset(0, 0, 0.0, 1.0), "itself"),
        (2, TimeOffset(0, 1, 2.0, 1.0), "lo <= hi"),
        (2, HeadingSeparation(0, -1, 10.0), "second -1"),
        (2, HeadingSeparation(0, 1, -5.0), "min_deg"),
        (2, DistinctVehicles((0, 0)), "repeated"),
        (2, DistinctVehicles((0, 3)), "task 3"),
        (2, TimeWindow(4, 0.0, 1.0), "task 4"),
    ],
)
def test_bad_constraints_are_rejected(n_tasks: int, constraint: object, match: str) -> None:
    bids = (_bid("a", 0, _flat(1.0)), _bid("a", 1, _flat(1.0)))
    with pytest.raises(ValueError, match=match):
        solve(Problem(n_tasks, bids, (constraint,)))  # type: ignore[arg-type]


def test_constraint_on_missing_axis_is_rejected() -> None:
    timeless = Bid("a", 1, CostFunction((Axis.heading(90.0),), [1.0, 2.0, 3.0, 4.0]))
    with pytest.raises(ValueError, match="no 'time' axis"):
        solve(Problem(2, (_bid("a", 0, _flat(1.0)), timeless), (TimeOffset(0, 1, 0.0, 5.0),)))


def test_duplicate_and_out_of_range_bids_are_rejected() -> None:
    with pytest.raises(ValueError, match="more than once"):
        solve(Problem(1, (_bid("a", 0, _flat(1.0)), _bid("a", 0, _flat(2.0)))))
    with pytest.raises(ValueError, match="task 3"):
        solve(Problem(1, (_bid("a", 3, _flat(1.0)),)))


def test_unconstrained_extra_axis_values_are_reported() -> None:
    axes = (Axis.time(0.0, 5.0, 5.0), Axis("altitude", 100.0, 100.0, 3))
    values = np.array([[3.0, 1.0, 2.0], [4.0, 5.0, 6.0]])
    (a,) = solve(Problem(1, (Bid("a", 0, CostFunction(axes, values)),))).assignments
    assert dict(a.values) == {"time": 0.0, "altitude": 200.0} and a.cost == 1.0


def _fine_small_team_problem(seed: int) -> Problem:
    """The slow shapes at an oracle-checkable size: few vehicles, many headings, k 3-4,
    offset chains (exact and windows), pairwise heading separations, distinct vehicles."""
    rng = np.random.default_rng(1000 + seed)
    k = int(rng.integers(3, 5))  # k = 6 at this grid is beyond the oracle's reach
    n_v = int(rng.integers(k, k + 2))
    n_t = int(rng.integers(3, 6))
    n_h = 12
    axes = (Axis("time", 0.0, 1.0, n_t), Axis("heading", 0.0, 360.0 / n_h, n_h, periodic=True))
    heads = axes[1].values()[None, :]
    bids = []
    for v in range(n_v):
        bearing = rng.uniform(0.0, 360.0)
        for task in range(k):
            smooth = 5.0 * (1.0 - np.cos(np.radians(heads - bearing - 40.0 * task)))
            c = rng.uniform(1.0, 3.0) + smooth + 0.1 * np.arange(n_t)[:, None]
            c = c + rng.uniform(0.0, 0.05, c.shape)
            c[rng.random(c.shape) < 0.1] = np.inf
            bids.append(Bid(f"v{v}", task, CostFunction(axes, c)))
    window = rng.random() < 0.5
    cons: list[object] = [
        TimeOffset(t, t + 1, 0.0, 1.0) if window else TimeOffset(t, t + 1, 0.0, 0.0)
        for t in range(k - 1)
    ]
    sep = float(rng.choice([300.0 / k, 360.0 / k]))  # tight packing: headings compete
    cons += [HeadingSeparation(a, b, sep) for a in range(k) for b in range(a + 1, k)]
    cons.append(DistinctVehicles(tuple(range(k))))
    return Problem(k, tuple(bids), tuple(cons))  # type: ignore[arg-type]


@pytest.mark.parametrize("chunk", range(2))
def test_exact_matches_brute_force_on_small_teams_with_many_headings(chunk: int) -> None:
    feasible = 0
    for seed in range(chunk * 12, chunk * 12 + 12):
        problem = _fine_small_team_problem(seed)
        exact = solve(problem, solver="exact")
        oracle = solve(problem, solver="brute-force")
        assert _same_cost(exact, oracle), (seed, exact.total_cost, oracle.total_cost)
        if exact.feasible:
            feasible += 1
            assert violations(problem, exact) == [], seed
    assert feasible >= 3


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_refine_never_violates_and_never_raises_interpolated_cost(seed: int) -> None:
    problem = _random_problem(seed)
    plain = solve(problem)
    refined = solve(problem, refine=True)
    assert refined.feasible == plain.feasible
    if not plain.feasible:
        return
    assert violations(problem, refined) == []
    bids = {(b.task, b.vehicle): b.cost for b in problem.bids}
    start = math.fsum(
        bids[(a.task, a.vehicle)].interpolate(dict(a.values)) for a in plain.assignments
    )
    assert refined.total_cost <= start + 1e-9 * max(1.0, abs(start))
    for a, b in zip(plain.assignments, refined.assignments, strict=True):
        assert a.vehicle == b.vehicle
        assert b.cost == pytest.approx(bids[(b.task, b.vehicle)].interpolate(dict(b.values)))


def test_refine_moves_an_offset_between_samples_when_that_is_cheaper() -> None:
    # On a 5 s grid a 0..2.5 s offset forces equal times; between samples the
    # second task can start 2.5 s later, where it is cheaper.
    axes = (Axis.time(0.0, 20.0, 5.0),)
    times = axes[0].values()
    bids = (
        Bid("a", 0, CostFunction(axes, 50.0 + times)),
        Bid("b", 1, CostFunction(axes, 50.0 - 2.0 * times)),
    )
    problem = Problem(2, bids, (TimeOffset(0, 1, 0.0, 2.5),))
    plain = solve(problem)
    refined = solve(problem, refine=True)
    assert plain.total_cost == pytest.approx(80.0)
    assert refined.total_cost == pytest.approx(77.5)
    t0, t1 = (a.values["time"] for a in refined.assignments)
    assert t1 - t0 == pytest.approx(2.5) and violations(problem, refined) == []
