"""``collabtask bench sim``: simulator speed-up over real time, and claims per task, by team size.

For teams of 10, 100 and 1,000 vehicles (fixed-wing by default) on a radio
with 5% loss and 20-70 ms delay, one operator injects a single-vehicle task
every ``--interval`` seconds at a random point of a 4 x 4 km area, and the
simulator runs the real protocol nodes for a fixed mission time.  Reported
per team: wall and CPU time, speed-up (mission seconds per second, wall and
CPU), messages transmitted and copies delivered per wall second, the task
outcome, and ClaimLeads per task.  The same mission is then run on a
loss-free radio for the claims per task of Claim 3's injection handshake
(usually one: ``protocol/_claim.py``), with no loss to blur them.

The fault campaigns run thousands of seeds, so the targets (issue 14) are at
least 1,000x real time at 10 vehicles, 300x at 100 and 40x at 1,000, and at
most 2 loss-free claims per task on average; ``--json`` says which are met.
"""

from __future__ import annotations

import argparse
import json
import random
import time
from typing import Any

from collabtask._output import table_console
from collabtask.argtypes import positive

__all__ = ["bench_scenario", "configure", "run"]

TEAMS = (10, 100, 1000)
DURATION = {10: 600.0, 100: 200.0, 1000: 40.0}
"""Mission seconds simulated per team size (a big team costs more per second)."""
SPEEDUP_TARGET = {10: 1000.0, 100: 300.0, 1000: 40.0}
"""Real-time factor each team size should reach (issue 14)."""
CLAIMS_TARGET = 2.0
"""Loss-free ClaimLeads per task, at most, on average."""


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

    from collabtask.sim import ScenarioError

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
                rows.append(_team(v, duration, args))
            except ScenarioError as exc:
                console.print(f"collabtask bench sim: error: {exc}")
                return 2
            progress.advance(job)
    if args.json:
        print(json.dumps({"kind": args.kind, "interval": args.interval, "teams": rows}))
        return 0
    _table(rows, args)
    return 0


def _team(v: int, duration: float, args: argparse.Namespace) -> dict[str, Any]:
    """One team size: the lossy run for speed, the loss-free run for claims."""
    import msgspec

    from collabtask.sim import run as simulate

    scenario = bench_scenario(v, duration, interval=args.interval, kind=args.kind, seed=args.seed)
    cpu0 = time.process_time()
    report = simulate(scenario, args.seed, log_events=False)
    cpu = time.process_time() - cpu0
    quiet = msgspec.structs.replace(
        scenario, network=msgspec.structs.replace(scenario.network, loss=0.0)
    )
    clean = simulate(quiet, args.seed, log_events=False)
    wall = report.wall_time
    target = SPEEDUP_TARGET.get(v)
    speedup = report.sim_time / wall if wall > 0 else None
    claims = _per_task(clean.messages.get("ClaimLead", 0), clean.tasks.injected)
    return {
        "vehicles": v,
        "sim_time": report.sim_time,
        "wall_time": wall,
        "speedup": speedup,
        "cpu_time": cpu,
        "cpu_speedup": report.sim_time / cpu if cpu > 0 else None,
        "target_speedup": target,
        "meets_speedup": None if target is None or speedup is None else speedup >= target,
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
        "claims_per_task": _per_task(report.messages.get("ClaimLead", 0), report.tasks.injected),
        "loss_free": {
            "claims_per_task": claims,
            "lead_acks_per_task": _per_task(clean.messages.get("LeadAck", 0), clean.tasks.injected),
            "offers_per_task": _per_task(clean.messages.get("TaskOffer", 0), clean.tasks.injected),
            "tasks": clean.tasks.injected,
            "meets_claims": None if claims is None else claims <= CLAIMS_TARGET,
        },
    }


def _per_task(count: int, tasks: int) -> float | None:
    return count / tasks if tasks else None


def _table(rows: list[dict[str, Any]], args: argparse.Namespace) -> None:
    from rich.table import Table

    table = Table(title=f"Simulator speed ({args.kind}, a task every {args.interval:g} s)")
    for col in (
        "vehicles",
        "mission s",
        "wall s",
        "speed-up",
        "CPU speed-up",
        "target",
        "msg/s",
        "copies/s",
        "tasks done/injected",
        "claims/task",
        "loss-free claims/task",
    ):
        table.add_column(col, justify="right")

    def num(x: float | None, fmt: str) -> str:
        return "-" if x is None else format(x, fmt)

    for r in rows:
        target = r["target_speedup"]
        table.add_row(
            str(r["vehicles"]),
            f"{r['sim_time']:g}",
            f"{r['wall_time']:.2f}",
            num(r["speedup"], ",.0f") + "x",
            num(r["cpu_speedup"], ",.0f") + "x",
            "-" if target is None else f"{target:,.0f}x",
            num(r["messages_per_s"], ",.0f"),
            num(r["copies_per_s"], ",.0f"),
            f"{r['tasks']['completed']}/{r['tasks']['injected']}",
            num(r["claims_per_task"], ".2f"),
            num(r["loss_free"]["claims_per_task"], ".2f"),
        )
    out = table_console()
    out.width = max(out.width, 140)  # keep headers whole when piped
    out.print(table)
