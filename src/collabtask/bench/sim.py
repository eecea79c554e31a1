"""``collabtask bench sim``: simulator speed-up over real time by team size.

For teams of 10, 100 and 1,000 vehicles (fixed-wing by default) on a radio
with 5% loss and 20-70 ms delay, one operator injects a single-vehicle task
every ``--interval`` seconds at a random point of a 4 x 4 km area, and the
simulator runs the real protocol nodes for a fixed mission time.  Reported
per team: wall time, speed-up (mission seconds per wall second), messages
transmitted and copies delivered per wall second, and the task outcome.

The fault campaigns of the security work run tens of thousands of seeds, so
the target is at least 1,000x real time at 10 vehicles.
"""

from __future__ import annotations

import argparse
import json
import random
from typing import Any

from collabtask.argtypes import positive

__all__ = ["bench_scenario", "configure", "run"]

TEAMS = (10, 100, 1000)
DURATION = {10: 600.0, 100: 200.0, 1000: 40.0}
"""Mission seconds simulated per team size (a big team costs more per second)."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--quick", action="store_true", help="simulate a fifth of the mission time (smoke run)"
    )
    parser.add_argument(
        "--teams",
        type=_teams,
        default=TEAMS,
        help="comma-separated team sizes (default: 10,100,1000)",
    )
    parser.add_argument(
        "--kind",
        default="fixed-wing",
        help="vehicle kind ('simple' = distance-and-delay bidder, no kinematics)",
    )
    parser.add_argument(
        "--interval", type=positive, default=10.0, help="seconds between injected tasks"
    )
    parser.add_argument("--seed", type=int, default=1)


def _teams(text: str) -> tuple[int, ...]:
    try:
        sizes = tuple(int(p) for p in text.split(",") if p.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected sizes like 10,100, got {text!r}") from None
    if not sizes or min(sizes) < 1:
        raise argparse.ArgumentTypeError(f"team sizes must be >= 1, got {text!r}")
    return sizes


def bench_scenario(
    vehicles: int,
    duration: float,
    *,
    interval: float = 10.0,
    kind: str = "fixed-wing",
    seed: int = 1,
) -> Any:
    """The benchmark's scenario: ``vehicles`` on a mildly lossy radio, a task every ``interval``."""
    from collabtask.sim import Injection, Network, Operator, Scenario, Vehicle

    rng = random.Random(f"bench-sim:{vehicles}:{seed}")
    team = tuple(
        Vehicle(
            id=f"v{i}",
            kind=kind,
            at=(rng.uniform(-3000, 3000), rng.uniform(-3000, 3000), float(rng.randrange(360))),
        )
        for i in range(vehicles)
    )
    n_tasks = int((duration - 1.0) // interval) + 1
    injections = tuple(
        Injection(
            name=f"t{k}",
            time=1.0 + k * interval,
            operator="ops",
            template="verify",
            at=(rng.uniform(-2000, 2000), rng.uniform(-2000, 2000)),
        )
        for k in range(n_tasks)
        # Leave the last minute for the final tasks to be performed.
        if 1.0 + k * interval < max(duration - 60.0, duration / 2)
    )
    return Scenario(
        name=f"bench-{vehicles}",
        duration=duration,
        seed=seed,
        network=Network(loss=0.05, delay=0.02, jitter=0.05),
        vehicles=team,
        operators=(Operator(id="ops"),),
        injections=injections,
    )


def run(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.progress import Progress
    from rich.table import Table

    from collabtask.sim import ScenarioError
    from collabtask.sim import run as simulate

    console = Console(stderr=True)
    rows: list[dict[str, Any]] = []
    with Progress(console=console, transient=True) as progress:
        job = progress.add_task("simulating", total=len(args.teams))
        for v in args.teams:
            duration = DURATION.get(v, max(20.0, 6000.0 / v))
            if args.quick:
                duration /= 5
            progress.update(job, description=f"{v} vehicles, {duration:g} s")
            try:
                scenario = bench_scenario(
                    v, duration, interval=args.interval, kind=args.kind, seed=args.seed
                )
                report = simulate(scenario, args.seed, log_events=False)
            except ScenarioError as exc:
                console.print(f"collabtask bench sim: error: {exc}")
                return 2
            wall = report.wall_time
            rows.append(
                {
                    "vehicles": v,
                    "sim_time": report.sim_time,
                    "wall_time": wall,
                    "speedup": report.sim_time / wall if wall > 0 else None,
                    "messages": report.total_messages,
                    "messages_per_s": report.total_messages / wall if wall > 0 else None,
                    "copies_delivered": report.copies.delivered,
                    "copies_per_s": report.copies.delivered / wall if wall > 0 else None,
                    "callbacks": report.callbacks,
                    "tasks": {
                        "injected": report.tasks.injected,
                        "completed": report.tasks.completed,
                        "lost": report.tasks.lost,
                        "duplicated": report.tasks.duplicated,
                    },
                }
            )
            progress.advance(job)
    if args.json:
        print(json.dumps({"kind": args.kind, "interval": args.interval, "teams": rows}))
        return 0
    table = Table(title=f"Simulator speed ({args.kind}, a task every {args.interval:g} s)")
    for col in (
        "vehicles",
        "mission s",
        "wall s",
        "speed-up",
        "messages",
        "msg/s",
        "copies/s",
        "tasks done/injected",
    ):
        table.add_column(col, justify="right")
    for r in rows:
        table.add_row(
            str(r["vehicles"]),
            f"{r['sim_time']:g}",
            f"{r['wall_time']:.2f}",
            f"{r['speedup']:,.0f}x" if r["speedup"] else "-",
            f"{r['messages']:,}",
            f"{r['messages_per_s']:,.0f}" if r["messages_per_s"] else "-",
            f"{r['copies_per_s']:,.0f}" if r["copies_per_s"] else "-",
            f"{r['tasks']['completed']}/{r['tasks']['injected']}",
        )
    out = Console()
    out.width = max(out.width, 110)  # keep headers whole when piped
    out.print(table)
    return 0
