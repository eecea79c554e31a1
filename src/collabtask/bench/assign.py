"""``collabtask bench assign``: solve time and cost of each assigner strategy over a sweep.

The sweep crosses team size V (3 .. 1000), coupled group size k (1, 3, 6:
a chain of time offsets, pairwise heading separation, distinct vehicles),
the paper's 21 x 8 grid and a fine 101 x 36 grid, and exact 5 s offsets
against 3..8 s offset windows.  Bids are seeded random but shaped like real
ones (paper Figure 4): infeasible before a vehicle's earliest arrival, which
depends on the approach heading, and rising with the time spent waiting
after it.  ``brute-force`` runs only within a budget of pairings and is
skipped (marked) beyond it; ``greedy`` is checked with :func:`violations`.
Every ``exact`` row reports the median and the worst instance's seconds and
search nodes, and whether it equalled brute force on every instance brute
force finished.  On the fine grid each row has seeds 1-8 (the issue's
measurements); elsewhere 3 seeds.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from collabtask._output import table_console

if TYPE_CHECKING:
    from collabtask.assign import Problem

__all__ = ["configure", "make_problem", "run"]

GRIDS: dict[str, tuple[int, int]] = {"21x8": (21, 8), "101x36": (101, 36)}
VEHICLES = (3, 10, 30, 100, 300, 1000)
GROUPS = (1, 3, 6)
CONSTRAINTS = ("exact", "window")
BRUTE_FORCE_PAIRS = 300_000_000
"""Pairings brute force may check per instance before it is skipped (its time budget binds first)."""
BRUTE_FORCE_SECONDS = 3.0
"""Wall seconds brute force may take per solve before it is marked over budget."""
EXACT_SECONDS = 3.0
"""Wall seconds ``exact``'s search may take per solve before the row is marked over budget."""
QUICK_SECONDS = 1.0
"""``exact``'s budget under ``--quick``."""
QUICK_BRUTE_FORCE_SECONDS = 0.5
"""Brute force's budget under ``--quick``."""
FINE_SEEDS = 8
"""Instances per fine-grid row (seeds ``--seed`` .. ``--seed + 7``); other rows have 3."""
TARGETS: tuple[tuple[str, int, int, str, float], ...] = (
    ("paper case", 10, 3, "21x8", 0.005),
    ("k = 3, V = 1000", 1000, 3, "21x8", 0.030),
    ("k = 6, V = 100, fine grid", 100, 6, "101x36", 1.0),
)
"""The issue's targets on the median: (name, V, k, grid, seconds), for both kinds of offsets."""
FINE_TARGET = 1.0
"""Seconds every instance of every fine-grid row (k <= 6, any V) must stay below."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print results as JSON")
    parser.add_argument("--quick", action="store_true", help="a short sweep (under 20 s)")
    parser.add_argument(
        "--out", default="out/bench-assign", help="directory for the plot (default: %(default)s)"
    )
    parser.add_argument("--seed", type=int, default=1, help="random seed (default: %(default)s)")
    parser.add_argument(
        "--against",
        metavar="DIR",
        default=None,
        help="instead of the sweep: time exact side by side with the checkout in DIR (its "
        "src/ on the path of a second process) on the sweep's instances, and check that "
        "both return the same plans in the same number of search nodes",
    )


def make_problem(
    seed: int, vehicles: int, tasks: int, grid: str = "21x8", constraints: str = "exact"
) -> Problem:
    """A realistic random problem: ``tasks`` coupled tasks, ``vehicles`` bidders on ``grid``.

    Each vehicle has an earliest arrival (5..70 s) that grows by up to 15 s
    for approach headings away from its bearing to the target, a cost rate
    for the effort to get there and a smaller one for loitering after it.
    """
    import numpy as np

    from collabtask.assign import Bid, Problem
    from collabtask.costs import Axis, CostFunction
    from collabtask.tasks import Constraint, DistinctVehicles, HeadingSeparation, TimeOffset

    n_t, n_h = GRIDS[grid]
    rng = np.random.default_rng(seed)
    axes = (
        Axis("time", 0.0, 100.0 / (n_t - 1), n_t),
        Axis("heading", 0.0, 360.0 / n_h, n_h, periodic=True),
    )
    times = axes[0].values()[:, None]
    heads = axes[1].values()[None, :]
    bids: list[Bid] = []
    for v in range(vehicles):
        base = rng.uniform(5.0, 70.0)
        bearing = rng.uniform(0.0, 360.0)
        rate = rng.uniform(0.5, 2.0)
        wait = rng.uniform(0.05, 0.3)
        for task in range(tasks):
            early = (
                base
                + 3.0 * task * rng.random()
                + 7.5 * (1.0 - np.cos(np.radians(heads - bearing - 40.0 * task)))
            )
            cost = rate * early + wait * (times - early)
            bids.append(
                Bid(f"v{v:04d}", task, CostFunction(axes, np.where(times < early, np.inf, cost)))
            )
    cons: list[Constraint] = []
    for t in range(tasks - 1):
        cons.append(
            TimeOffset(t, t + 1, 3.0, 8.0)
            if constraints == "window"
            else TimeOffset(t, t + 1, 5.0, 5.0)
        )
    for a in range(tasks):
        for b in range(a + 1, tasks):
            cons.append(HeadingSeparation(a, b, 180.0 / tasks))
    if tasks > 1:
        cons.append(DistinctVehicles(tuple(range(tasks))))
    return Problem(tasks, tuple(bids), tuple(cons))


@dataclass
class _Row:
    solver: str
    vehicles: int
    tasks: int
    grid: str
    constraints: str
    seconds: float | None
    cost: float | None
    optimal: bool | None
    skipped: bool = False
    over_budget: int = 0
    """Instances whose solve ran out of its time budget (``seconds`` is then null)."""
    instances: int = 0
    violates: float | None = None
    cost_ratio: float | None = None
    nominal_ratio: float | None = None
    """Greedy: mean of its nominal cost over exact's, on every instance exact solved."""
    speedup_vs_brute_force: float | None = None
    max_seconds: float | None = None
    """The slowest instance's median time (exact: null when any ran out of budget)."""
    nodes: int | None = None
    """Exact: median search nodes over the instances it finished."""
    max_nodes: int | None = None
    """Exact: the most search nodes any instance took."""
    brute_force_checked: int = 0
    """Exact: instances on which brute force finished and was compared."""
    matches_brute_force: bool | None = None
    """Exact: equal cost to brute force on every compared instance (null: none compared)."""
    cpu_seconds: float | None = None
    """Exact: median over instances of each one's median CPU seconds (null: any over budget)."""
    max_cpu_seconds: float | None = None
    """Exact: the slowest instance's median CPU seconds (null when any ran out of budget)."""

    def as_json(self) -> dict[str, Any]:
        out = dict(self.__dict__)
        for key in (
            "cost", "seconds", "cost_ratio", "nominal_ratio", "max_seconds",
            "cpu_seconds", "max_cpu_seconds",
        ):  # fmt: skip
            if isinstance(out[key], float) and not math.isfinite(out[key]):
                out[key] = None
        return out


def _timed(fn: Any, budget: float = 0.3, max_runs: int = 5) -> tuple[float, Any, float]:
    """Median wall and CPU time of ``fn()`` over up to ``max_runs`` runs (fewer when slow).

    Returns ``(wall, result, cpu)``.  CPU time (this process's) is reported
    beside wall time because the machines this runs on are often shared: wall
    time then includes waiting for a core.
    """
    times: list[float] = []
    cpus: list[float] = []
    result = None
    spent = 0.0
    while len(times) < max_runs and (spent < budget or len(times) < 1):
        c0 = time.process_time()
        t0 = time.perf_counter()
        result = fn()
        dt = time.perf_counter() - t0
        cpus.append(time.process_time() - c0)
        times.append(dt)
        spent += dt
    return statistics.median(times), result, statistics.median(cpus)


def _shapes(quick: bool) -> list[tuple[int, str, str, int]]:
    """The sweep's rows: ``(k, grid, offsets, V)``."""
    vehicles = (3, 10, 100, 1000) if quick else VEHICLES
    return [
        (k, grid, cons, v)
        for k in GROUPS
        for grid in GRIDS
        for cons in (CONSTRAINTS if k > 1 else ("exact",))
        for v in vehicles
        if not (quick and grid == "101x36" and v > 100)
    ]


def _seeds(k: int, grid: str, quick: bool) -> int:
    """Instances per row: 2 under ``--quick``, 8 on the fine grid with ``k > 1``, else 3."""
    if quick:
        return 2
    return FINE_SEEDS if grid == "101x36" and k > 1 else 3


def _sweep(args: argparse.Namespace) -> list[_Row]:
    from rich.progress import Progress

    from collabtask.assign import SOLVERS, BruteForce, BudgetExceeded, Exact, violations

    quick = bool(args.quick)
    budget = QUICK_SECONDS if quick else EXACT_SECONDS
    bf_budget = QUICK_BRUTE_FORCE_SECONDS if quick else BRUTE_FORCE_SECONDS
    # Repeats per instance: fewer under --quick (the median is over instances too).
    repeat: dict[str, Any] = {"budget": 0.1, "max_runs": 3} if quick else {}
    configs = _shapes(quick)
    rows: list[_Row] = []
    # Brute force grows with V: once over budget for a shape, larger V are skipped.
    bf_dead: set[tuple[int, str, str]] = set()
    with Progress(transient=True, disable=bool(args.json) or not sys.stderr.isatty()) as bar:
        job = bar.add_task("bench assign", total=len(configs))
        for k, grid, cons, v in configs:
            bar.update(job, description=f"k={k} V={v} {grid} {cons}")
            count = _seeds(k, grid, quick)
            problems = [make_problem(args.seed + i, v, k, grid, cons) for i in range(count)]
            exact_t: list[float] = []
            exact_n: list[int] = []
            exact_cpu: list[float] = []
            compared = 0
            greedy_t: list[float] = []
            bf_t: list[float] = []
            exact_c: list[float] = []
            greedy_c: list[float] = []
            bf_c: list[float] = []
            ratios: list[float] = []
            nominal_ratios: list[float] = []
            broken, ex_over, bf_over = 0, 0, 0
            bf_ok = (k, grid, cons) not in bf_dead
            exact = Exact(max_seconds=budget)
            for prob in problems:
                ex = None
                try:
                    if quick and ex_over:
                        # The row is over budget already; --quick does not confirm it.
                        raise BudgetExceeded("skipped after an earlier instance")
                    dt, ex, cpu = _timed(lambda prob=prob, exact=exact: exact.solve(prob), **repeat)
                except BudgetExceeded:
                    ex_over += 1
                else:
                    exact_t.append(dt)
                    exact_cpu.append(cpu)
                    exact_c.append(ex.total_cost)
                    exact_n.append(exact.nodes)
                dt, gr, _ = _timed(lambda prob=prob: SOLVERS["greedy"].solve(prob), **repeat)
                greedy_t.append(dt)
                nominal = math.fsum(a.cost for a in gr.assignments)
                greedy_c.append(nominal)
                if ex is not None and ex.feasible and ex.total_cost > 0:
                    nominal_ratios.append(nominal / ex.total_cost)
                if violations(prob, gr) or not gr.feasible:
                    broken += 1
                elif ex is not None and ex.feasible:
                    ratios.append(nominal / ex.total_cost if ex.total_cost > 0 else 1.0)
                if bf_ok and not (quick and bf_t):
                    # --quick times brute force on the first instance only.
                    brute = BruteForce(max_pairs=BRUTE_FORCE_PAIRS, max_seconds=bf_budget)
                    try:
                        dt, bf, _ = _timed(
                            lambda prob=prob, brute=brute: brute.solve(prob),
                            **{"max_runs": 3, **repeat},
                        )
                    except BudgetExceeded:
                        bf_ok = False
                        bf_over += 1
                        bf_dead.add((k, grid, cons))
                    else:
                        bf_t.append(dt)
                        bf_c.append(bf.total_cost)
                        if ex is not None:
                            compared += 1
                            if not math.isclose(bf.total_cost, ex.total_cost, rel_tol=1e-9):
                                raise AssertionError(
                                    f"exact != brute force at k={k} V={v} {grid} {cons}"
                                )
            n = len(problems)
            if ex_over:
                exact_row = _Row("exact", v, k, grid, cons, None, None, None, over_budget=ex_over)
            else:
                ex_med = statistics.median(exact_t)
                exact_row = _Row("exact", v, k, grid, cons, ex_med, statistics.fmean(exact_c), True)
            exact_row.instances = n
            if exact_t:
                exact_row.nodes = int(statistics.median(exact_n))
                exact_row.max_nodes = max(exact_n)
                exact_row.max_seconds = None if ex_over else max(exact_t)
                if not ex_over:
                    exact_row.cpu_seconds = statistics.median(exact_cpu)
                    exact_row.max_cpu_seconds = max(exact_cpu)
            exact_row.brute_force_checked = compared
            exact_row.matches_brute_force = True if compared else None
            rows.append(exact_row)
            if bf_ok and bf_t:
                bf_med = statistics.median(bf_t)
                if exact_row.seconds is not None:
                    exact_row.speedup_vs_brute_force = bf_med / exact_row.seconds
                rows.append(
                    _Row("brute-force", v, k, grid, cons, bf_med, statistics.fmean(bf_c), True)
                )
            else:
                rows.append(
                    _Row(
                        "brute-force", v, k, grid, cons, None, None, None,
                        skipped=not bf_over, over_budget=bf_over,
                    )
                )  # fmt: skip
            rows[-1].instances = n
            rows.append(
                _Row(
                    "greedy",
                    v,
                    k,
                    grid,
                    cons,
                    statistics.median(greedy_t),
                    statistics.fmean(greedy_c),
                    None
                    if ex_over and not broken
                    else broken == 0 and all(math.isclose(r, 1.0) for r in ratios),
                    violates=broken / n,
                    cost_ratio=statistics.fmean(ratios) if ratios else None,
                    nominal_ratio=statistics.fmean(nominal_ratios) if nominal_ratios else None,
                    instances=n,
                )
            )
            bar.advance(job)
    return rows


def _plot(rows: list[_Row], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(len(GROUPS), len(GRIDS), figsize=(11, 11), squeeze=False)
    colors = {"exact": "tab:blue", "brute-force": "tab:red", "greedy": "tab:green"}
    for r, k in enumerate(GROUPS):
        for c, grid in enumerate(GRIDS):
            ax = axs[r][c]
            for solver, color in colors.items():
                for cons, style in (("exact", "-"), ("window", "--")):
                    pts = [
                        (x.vehicles, x.seconds)
                        for x in rows
                        if x.solver == solver
                        and x.tasks == k
                        and x.grid == grid
                        and x.constraints == cons
                        and x.seconds is not None
                    ]
                    if pts:
                        xs, ys = zip(*pts, strict=True)
                        ax.plot(
                            xs,
                            ys,
                            style,
                            marker="o",
                            color=color,
                            label=f"{solver} ({cons} offsets)",
                        )
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_title(f"k = {k} tasks, grid {grid}")
            ax.set_xlabel("vehicles V")
            ax.set_ylabel("solve time (s)")
            ax.grid(True, which="both", alpha=0.3)
    # One legend for the figure, from the panel with the most series (k = 1 has
    # no offset windows, so its own legend would miss half of them).
    handles, labels = max(
        (ax.get_legend_handles_labels() for ax in axs.flat), key=lambda h: len(h[1])
    )
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8)
    fig.suptitle("collabtask assigner: solve time against team size (dashed: offset windows)")
    fig.tight_layout(rect=(0.0, 0.05, 1.0, 1.0))
    path = out / "assign-time.png"
    fig.savefig(path, dpi=75)  # small enough to commit (< 200 KB)
    plt.close(fig)
    return path


def _fmt_ms(row: _Row) -> str:
    if row.over_budget:
        return f"over budget ({row.over_budget}/{row.instances})"
    return "skipped" if row.seconds is None else f"{row.seconds * 1e3:.2f}"


def _fmt_cost(cost: float | None) -> str:
    if cost is None:
        return ""
    return f"{cost:.2f}" if math.isfinite(cost) else "infeasible"


def _summary(rows: list[_Row], quick: bool) -> list[str]:
    """The issue's headline figures: targets, ratio to brute force, greedy's record."""
    lines: list[str] = []
    index = {(r.solver, r.vehicles, r.tasks, r.grid, r.constraints): r for r in rows}
    for name, v, k, grid, limit in TARGETS:
        for cons in CONSTRAINTS:
            r = index.get(("exact", v, k, grid, cons))
            if r is None:
                continue
            if r.seconds is None:
                verdict = f"over the {_budget(quick)} s budget: NOT met"
            else:
                ok = "met" if r.seconds < limit else "NOT met"
                verdict = f"{r.seconds * 1e3:.1f} ms (target < {limit * 1e3:.0f} ms): {ok}"
            lines.append(f"target {name} ({grid}, {cons} offsets): {verdict}")
            if r.cpu_seconds is not None:
                ok = "met" if r.cpu_seconds < limit else "NOT met"
                lines.append(
                    f"target {name} ({grid}, {cons} offsets), CPU time: "
                    f"{r.cpu_seconds * 1e3:.1f} ms (target < {limit * 1e3:.0f} ms): {ok}"
                )
    fine = [r for r in rows if r.solver == "exact" and r.grid == "101x36" and 1 < r.tasks <= 6]
    if fine:
        slow = [r for r in fine if r.max_seconds is None or r.max_seconds >= FINE_TARGET]
        worst = max(fine, key=lambda r: math.inf if r.max_seconds is None else r.max_seconds)
        what = "over budget" if worst.max_seconds is None else f"{worst.max_seconds:.3f} s"
        lines.append(
            f"target k <= 6 on 101x36 below {FINE_TARGET:g} s on every instance at every V: "
            + ("met" if not slow else f"NOT met ({len(slow)} rows)")
            + f"; slowest: k = {worst.tasks}, V = {worst.vehicles}, {worst.constraints} offsets, "
            + what
        )
        if all(r.cpu_seconds is not None or r.over_budget for r in fine):
            cpu_slow = [
                r for r in fine if r.max_cpu_seconds is None or r.max_cpu_seconds >= FINE_TARGET
            ]
            cpu_worst = max(
                fine, key=lambda r: math.inf if r.max_cpu_seconds is None else r.max_cpu_seconds
            )
            cpu_what = (
                "over budget"
                if cpu_worst.max_cpu_seconds is None
                else f"{cpu_worst.max_cpu_seconds:.3f} s"
            )
            lines.append(
                f"target k <= 6 on 101x36 below {FINE_TARGET:g} s on every instance at every V, "
                "CPU time: "
                + ("met" if not cpu_slow else f"NOT met ({len(cpu_slow)} rows)")
                + f"; slowest: k = {cpu_worst.tasks}, V = {cpu_worst.vehicles}, "
                + f"{cpu_worst.constraints} offsets, {cpu_what}"
            )
    exact_rows = [r for r in rows if r.solver == "exact"]
    over = sum(1 for r in exact_rows if r.over_budget)
    compared = sum(r.brute_force_checked for r in exact_rows)
    lines.append(f"exact rows over budget: {over} of {len(exact_rows)}")
    lines.append(f"exact equal to brute force on all {compared} instances brute force finished")
    shapes = sorted({(r.tasks, r.grid, r.constraints) for r in rows if r.tasks > 1})
    for k, grid, cons in shapes:
        done = [
            r
            for r in rows
            if r.solver == "exact"
            and (r.tasks, r.grid, r.constraints) == (k, grid, cons)
            and r.speedup_vs_brute_force is not None
        ]
        if done:
            top = max(done, key=lambda r: r.vehicles)
            lines.append(
                f"k = {k}, {grid}, {cons} offsets: brute force finishes up to V = {top.vehicles};"
                f" there exact is {top.speedup_vs_brute_force:.3g}x faster"
            )
        else:
            lines.append(f"k = {k}, {grid}, {cons} offsets: brute force finishes at no V")
    coupled = [r for r in rows if r.solver == "greedy" and r.tasks > 1]
    if coupled:
        total = sum(r.instances for r in coupled)
        broken = sum(round((r.violates or 0.0) * r.instances) for r in coupled)
        ratios = [r.cost_ratio for r in coupled if r.cost_ratio is not None]
        lines.append(
            f"greedy on coupled instances: {broken}/{total} ({broken / total:.0%}) break a "
            "constraint; cost ratio to exact where it does not: "
            + (f"mean {statistics.fmean(ratios):.3f}, max {max(ratios):.3f}" if ratios else "n/a")
        )
        nominal = [r.nominal_ratio for r in coupled if r.nominal_ratio is not None]
        if nominal:
            lines.append(
                "greedy's nominal cost / exact's on coupled instances (below 1 only by breaking "
                f"constraints): mean {statistics.fmean(nominal):.3f}, "
                f"range {min(nominal):.3f}-{max(nominal):.3f}"
            )
    return lines


def _budget(quick: bool) -> float:
    return QUICK_SECONDS if quick else EXACT_SECONDS


_WORKER = r"""
import hashlib, json, statistics, sys, time
from collabtask.assign import Exact
from collabtask.bench.assign import make_problem
for line in sys.stdin:
    problem = make_problem(*json.loads(line))
    walls, cpus = [], []
    while len(walls) < 5 and (sum(walls) < 0.3 or not walls):
        solver = Exact()
        c0, w0 = time.process_time(), time.perf_counter()
        sol = solver.solve(problem)
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    plan = repr((sol.feasible, sol.total_cost, sol.reason, [
        (a.task, a.vehicle, sorted(a.values.items()), a.cost) for a in sol.assignments]))
    print(json.dumps({"wall": statistics.median(walls), "cpu": statistics.median(cpus),
                      "nodes": solver.nodes, "plan": hashlib.sha256(plan.encode()).hexdigest()}),
          flush=True)
"""
"""One side of :func:`_against`: only ``make_problem`` and ``Exact``, which every version has."""


def _against(args: argparse.Namespace) -> int:
    """Exact on this code and on the checkout ``args.against``, side by side (see ``--against``).

    Two worker processes get the same instances alternately (which one goes
    first alternates too), so both see the same machine moment; each times an
    instance as the median of up to 5 solves (fewer once 0.3 s is spent), wall
    and CPU, and reports its search nodes and a hash of the plan.  Exit 1 when
    any plan differs (the node counts are reported: a new bound changes them).
    """
    import os
    import subprocess

    other = Path(args.against) / "src"
    if not (other / "collabtask" / "assign").is_dir():
        print(
            f"bench assign: --against {args.against}: no src/collabtask/assign there",
            file=sys.stderr,
        )
        return 2
    here = Path(__file__).resolve().parents[2]
    sides = {"base": other.resolve(), "this": here}
    workers = {
        name: subprocess.Popen(
            [sys.executable, "-c", _WORKER],
            env={**os.environ, "PYTHONPATH": str(src)},
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        for name, src in sides.items()
    }
    out: list[dict[str, Any]] = []
    differ = 0
    turn = 0
    try:
        for k, grid, cons, v in _shapes(bool(args.quick)):
            got: dict[str, list[dict[str, Any]]] = {"base": [], "this": []}
            for i in range(_seeds(k, grid, bool(args.quick))):
                order = ["base", "this"] if turn % 2 == 0 else ["this", "base"]
                turn += 1
                for name in order:
                    w = workers[name]
                    assert w.stdin is not None and w.stdout is not None
                    w.stdin.write(json.dumps([args.seed + i, v, k, grid, cons]) + "\n")
                    w.stdin.flush()
                    reply = w.stdout.readline()
                    if not reply:
                        raise RuntimeError(f"the {name} worker ({sides[name]}) stopped")
                    got[name].append(json.loads(reply))
            pairs = list(zip(got["base"], got["this"], strict=True))
            same = sum(a["plan"] == b["plan"] for a, b in pairs)
            same_nodes = sum(a["plan"] == b["plan"] and a["nodes"] == b["nodes"] for a, b in pairs)
            differ += len(pairs) - same
            row: dict[str, Any] = {"vehicles": v, "tasks": k, "grid": grid, "constraints": cons}
            row |= {"instances": len(pairs), "same_plan": same, "identical": same_nodes}
            row |= {
                "nodes": statistics.median(r["nodes"] for r in got["this"]),
                "max_nodes": max(r["nodes"] for r in got["this"]),
                "base_nodes": statistics.median(r["nodes"] for r in got["base"]),
                "base_max_nodes": max(r["nodes"] for r in got["base"]),
            }
            for name, prefix in (("base", "base_"), ("this", "")):
                for key, field in (("cpu", "cpu_seconds"), ("wall", "seconds")):
                    vals = [r[key] for r in got[name]]
                    row[prefix + field] = statistics.median(vals)
                    row[prefix + "max_" + field] = max(vals)
            row["cpu_ratio"] = row["base_cpu_seconds"] / max(row["cpu_seconds"], 1e-12)
            out.append(row)
            if not args.json:
                print(
                    f"k={k} {grid} {cons} V={v}: same plan {same}/{row['instances']}"
                    f" (and nodes {same_nodes}); nodes max base {row['base_max_nodes']}"
                    f", this {row['max_nodes']}; CPU ms "
                    f"base {row['base_cpu_seconds'] * 1e3:.1f} (max {row['base_max_cpu_seconds'] * 1e3:.1f})"
                    f", this {row['cpu_seconds'] * 1e3:.1f} (max {row['max_cpu_seconds'] * 1e3:.1f})"
                    f", {row['cpu_ratio']:.2f}x; wall ms base {row['base_seconds'] * 1e3:.1f}"
                    f", this {row['seconds'] * 1e3:.1f}",
                    flush=True,
                )
    except RuntimeError as exc:
        print(f"bench assign --against: {exc}", file=sys.stderr)
        return 2
    finally:
        for w in workers.values():
            if w.stdin is not None:
                w.stdin.close()
            w.wait()
            if w.stdout is not None:
                w.stdout.close()
    if args.json:
        print(json.dumps(out, indent=1))
    total = sum(r["instances"] for r in out)
    print(
        f"bench assign --against: {total - differ} of {total} instances the same plan"
        f" ({sum(r['identical'] for r in out)} with the same search nodes too)",
        file=sys.stderr,
    )
    return 1 if differ else 0


def run(args: argparse.Namespace) -> int:
    if args.against is not None:
        return _against(args)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"bench assign: cannot create --out directory {out}: {exc.strerror}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    rows = _sweep(args)
    plot = _plot(rows, out)
    if args.json:
        print(json.dumps([r.as_json() for r in rows], indent=1))
        return 0
    from rich.table import Table

    table = Table(title="bench assign (median ms per solve; cost = mean total cost)")
    for col in (
        "k",
        "grid",
        "offsets",
        "V",
        "exact ms",
        "brute ms",
        "speed-up",
        "greedy ms",
        "greedy violates",
        "greedy cost ratio",
        "cost",
    ):
        table.add_column(col, justify="right")
    index = {(r.solver, r.vehicles, r.tasks, r.grid, r.constraints): r for r in rows}
    for r in rows:
        if r.solver != "exact":
            continue
        key = (r.vehicles, r.tasks, r.grid, r.constraints)
        # Concatenated, not unpacked in the subscript: mypy reads that as 3.11 syntax.
        bf, gr = index[("brute-force",) + key], index[("greedy",) + key]  # noqa: RUF005
        table.add_row(
            str(r.tasks), r.grid, r.constraints, str(r.vehicles),
            _fmt_ms(r), _fmt_ms(bf),
            "" if r.speedup_vs_brute_force is None else f"{r.speedup_vs_brute_force:.3g}x",
            _fmt_ms(gr),
            f"{gr.violates:.0%}" if gr.violates is not None else "",
            "" if gr.cost_ratio is None else f"{gr.cost_ratio:.3f}",
            _fmt_cost(r.cost),
        )  # fmt: skip
    # Wide enough for every column when printing to a pipe or file.
    console = table_console()
    console.print(table)
    for line in _summary(rows, bool(args.quick)):
        console.print(line)
    console.print(f"plot: {plot}   total {time.perf_counter() - t0:.1f} s")
    return 0
