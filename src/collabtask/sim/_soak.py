"""``collabtask soak``: many random fault schedules; counts lost and duplicated tasks.

Theory of operation
-------------------
Each seed becomes one random scenario (:func:`soak_scenario`): the team and
network of :func:`~collabtask.sim.random_fault_scenario` (loss up to
``--loss``, delay, jitter, vehicles lost one at a time, maybe restarted, maybe
a partition that heals) plus, drawn from the same seed, a late joiner and a
retraction.  Every run is deterministic, so a failing seed is reproduced by
``collabtask sim FILE --seed N`` on the scenario ``--save-failures`` writes.

A *duplicate* (an executable task performed more than once) is
*unavoidable* -- the caveat of the paper's Claim 2 -- when a partition
separated two of the vehicles that performed it from before the later of
their assignments until (within ``t_status`` of) the earlier performance:
the two sides could not hear each other in time to resolve the conflict.
Every other duplicate, every lost task (injected, not retracted, never
performed), every semantic drop (``drop.semantic``) and every exception is a
*failure* of that seed.
"""

from __future__ import annotations

import argparse
import json
import math
import random
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import msgspec

from collabtask._argtypes import positive_int, probability

__all__ = ["SeedResult", "configure", "run", "run_seed", "scenario_toml", "soak_scenario"]


class SeedResult(msgspec.Struct, kw_only=True):
    """The outcome of one seed."""

    seed: int
    injected: int = 0
    completed: int = 0
    lost: int = 0
    duplicated: int = 0
    duplicated_unavoidable: int = 0
    given_back: int = 0
    semantic_drops: int = 0
    error: str = ""

    @property
    def failed(self) -> bool:
        avoidable = self.duplicated - self.duplicated_unavoidable
        return bool(self.lost or avoidable or self.semantic_drops or self.error)


def soak_scenario(
    seed: int,
    *,
    loss: float = 0.3,
    vehicles: int = 5,
    template: str = "verify",
    kind: str = "fixed-wing",
) -> Any:
    """The random scenario of ``seed`` (see the module docstring)."""
    from collabtask.sim import Injection, Retraction, Vehicle, random_fault_scenario

    rng = random.Random(f"soak:{seed}")
    tasks = rng.randint(1, 3)
    scenario = random_fault_scenario(
        seed,
        vehicles=vehicles,
        template=template,
        tasks=tasks,
        max_loss=loss,
        restart=rng.random() < 0.5,
        partition=rng.choice(("none", "none", "heals")),
        duration=400.0,
        kind=kind,
    )
    team = list(scenario.vehicles)
    if rng.random() < 0.5:  # a late joiner (reinforcement): an extra vehicle, never a survivor
        r = rng.uniform(300.0, 2000.0)
        a = rng.uniform(0.0, 2 * math.pi)
        team.append(
            Vehicle(
                id=f"v{vehicles + 1}",
                kind=team[0].kind,
                at=(
                    round(r * math.cos(a), 1),
                    round(r * math.sin(a), 1),
                    float(rng.randrange(360)),
                ),
                start=round(rng.uniform(5.0, 60.0), 3),
            )
        )
    retractions: tuple[Retraction, ...] = ()
    injections: tuple[Injection, ...] = scenario.injections
    if tasks > 1 and rng.random() < 0.5:
        victim = rng.choice(injections)
        retractions = (
            Retraction(
                time=round(victim.time + rng.uniform(0.0, 30.0), 3),
                operator=victim.operator,
                task=victim.name,
            ),
        )
    return msgspec.structs.replace(
        scenario, name=f"soak-{seed}", vehicles=tuple(team), retractions=retractions
    )


def _unavoidable(scenario: Any, report: Any, grace: float) -> int:
    """Duplicated tasks whose duplication a partition made unavoidable (module docstring)."""
    assigned: dict[tuple[str, str], float] = {}
    for e in report.events:
        if e.what == "assigned":
            assigned.setdefault((e.task, e.node), e.time)
    performed: dict[str, list[tuple[str, float]]] = {}
    for x in report.executions:
        performed.setdefault(x.task, []).append((x.vehicle, x.time))
    count = 0
    for task, runs in performed.items():
        if len(runs) < 2:
            continue
        ok = False
        for i, (a, ta) in enumerate(runs):
            for b, tb in runs[i + 1 :]:
                if a == b:
                    continue
                later_assign = max(assigned.get((task, a), ta), assigned.get((task, b), tb))
                first_run = min(ta, tb)
                for p in scenario.network.partitions:
                    sides = {n: k for k, g in enumerate(p.groups) for n in g}
                    if sides.get(a, -1) == sides.get(b, -1):
                        continue
                    if p.start <= later_assign and p.end + grace > first_run:
                        ok = True
        count += ok
    return count


def run_seed(
    seed: int, loss: float, vehicles: int, template: str, kind: str = "fixed-wing"
) -> SeedResult:
    """Run one seed; never raises (an exception is this seed's ``error``)."""
    from collabtask.sim import run as simulate

    try:
        scenario = soak_scenario(seed, loss=loss, vehicles=vehicles, template=template, kind=kind)
        report = simulate(scenario, seed, log_events=False)
        result = SeedResult(
            seed=seed,
            injected=report.tasks.injected,
            completed=report.tasks.completed,
            lost=report.tasks.lost,
            duplicated=report.tasks.duplicated,
            given_back=report.given_back,
            semantic_drops=report.node_stats.get("drop.semantic", 0),
        )
        if report.tasks.duplicated:  # the event log tells when each copy was assigned
            detailed = simulate(scenario, seed, log_events=True)
            t_status = float(scenario.config.get("t_status", 5.0))
            result.duplicated_unavoidable = _unavoidable(scenario, detailed, t_status)
        return result
    except Exception as exc:  # a crash is a finding, reported with its seed
        return SeedResult(seed=seed, error=f"{type(exc).__name__}: {exc}")


def _run_seed_args(args: tuple[int, float, int, str, str]) -> SeedResult:
    return run_seed(*args)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        items = [f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items() if x is not None]
        return "{" + ", ".join(items) + "}"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def scenario_toml(scenario: Any) -> str:
    """A scenario file that :func:`collabtask.sim.load_scenario` reads back identically."""
    data: dict[str, Any] = msgspec.to_builtins(scenario)
    head: list[str] = []
    tail: list[str] = []
    for key, value in data.items():
        if isinstance(value, dict):
            tail += ["", f"[{key}]"] + [
                f"{json.dumps(k)} = {_toml_value(x)}" for k, x in value.items()
            ]
        elif isinstance(value, list) and value and all(isinstance(x, dict) for x in value):
            for item in value:
                tail += ["", f"[[{key}]]"]
                tail += [
                    f"{json.dumps(k)} = {_toml_value(x)}" for k, x in item.items() if x is not None
                ]
        elif value is not None:
            head.append(f"{key} = {_toml_value(value)}")
    return "\n".join(head + tail) + "\n"


# --------------------------------------------------------------------------- CLI


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", type=positive_int, default=100, help="number of seeds")
    parser.add_argument("--first", type=int, default=0, help="first seed (default 0)")
    parser.add_argument(
        "--loss", type=probability, default=0.3, help="maximum i.i.d. loss per copy"
    )
    parser.add_argument("--vehicles", type=positive_int, default=5, help="team size")
    parser.add_argument("--template", default="verify", help="task template or kind to inject")
    parser.add_argument(
        "--kind", default="fixed-wing", help="vehicle kind of the team (default fixed-wing)"
    )
    parser.add_argument("--jobs", type=positive_int, default=2, help="worker processes")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--save-failures", metavar="DIR", default=None, help="write failing scenarios as TOML"
    )


def _results(args: argparse.Namespace) -> Iterator[SeedResult]:
    work = [
        (s, args.loss, args.vehicles, args.template, args.kind)
        for s in range(args.first, args.first + args.seeds)
    ]
    if args.jobs == 1:
        yield from map(_run_seed_args, work)
        return
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        yield from pool.map(_run_seed_args, work, chunksize=8)


def run(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,
    )

    from collabtask.sim import random_fault_scenario
    from collabtask.tasks import TaskLibrary

    err = Console(stderr=True)
    library = TaskLibrary.default()
    if args.template not in library:
        err.print(
            f"collabtask soak: error: --template: unknown template or task kind {args.template!r}"
        )
        return 2
    from collabtask.sim import known_kinds

    if args.kind not in known_kinds():
        err.print(
            f"collabtask soak: error: --kind: unknown vehicle kind {args.kind!r} "
            f"(known: {', '.join(sorted(known_kinds()))})"
        )
        return 2
    try:
        random_fault_scenario(0, vehicles=args.vehicles, template=args.template)
    except ValueError as exc:
        err.print(f"collabtask soak: error: --vehicles: {exc}")
        return 2
    err.print(
        "[yellow]warning:[/] soak runs nodes WITHOUT authentication (authenticator=None): "
        "it measures the protocol's fault tolerance, not its security"
    )
    totals = SeedResult(seed=-1)
    failures: list[SeedResult] = []
    with Progress(
        TextColumn("soak"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("lost {task.fields[lost]} · failures {task.fields[fail]}"),
        TimeRemainingColumn(),
        console=err,
        disable=args.json and not err.is_terminal,
    ) as progress:
        bar = progress.add_task("soak", total=args.seeds, lost=0, fail=0)
        for r in _results(args):
            for f in (
                "injected",
                "completed",
                "lost",
                "duplicated",
                "duplicated_unavoidable",
                "given_back",
            ):
                setattr(totals, f, getattr(totals, f) + getattr(r, f))
            if r.failed:
                failures.append(r)
            progress.update(bar, advance=1, lost=totals.lost, fail=len(failures))
    if args.save_failures and failures:
        out = Path(args.save_failures)
        out.mkdir(parents=True, exist_ok=True)
        for r in failures:
            sc = soak_scenario(
                r.seed,
                loss=args.loss,
                vehicles=args.vehicles,
                template=args.template,
                kind=args.kind,
            )
            (out / f"soak-{r.seed}.toml").write_text(scenario_toml(sc), encoding="utf-8")
    summary = {
        "runs": args.seeds,
        "injected": totals.injected,
        "completed": totals.completed,
        "lost": totals.lost,
        "duplicated": totals.duplicated,
        "duplicated_unavoidable": totals.duplicated_unavoidable,
        "given_back": totals.given_back,
        "failures": [r.seed for r in failures],
    }
    if args.json:
        print(json.dumps(summary))
    else:
        _print_summary(summary, failures, args)
    return 1 if failures else 0


def _print_summary(
    summary: dict[str, Any], failures: Sequence[SeedResult], args: argparse.Namespace
) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"soak: {args.seeds} seeds of {args.kind}, loss <= {args.loss}")
    table.add_column("measure")
    table.add_column("count", justify="right")
    for key in ("runs", "injected", "completed", "lost", "duplicated", "duplicated_unavoidable"):
        table.add_row(key.replace("_", " "), str(summary[key]))
    table.add_row(
        "avoidable duplicates", str(summary["duplicated"] - summary["duplicated_unavoidable"])
    )
    table.add_row("given back by executors (re-offered)", str(summary["given_back"]))
    console = Console()
    console.print(table)
    for r in failures[:50]:
        why = r.error or (
            f"lost {r.lost}, avoidable duplicates {r.duplicated - r.duplicated_unavoidable}, "
            f"semantic drops {r.semantic_drops}"
        )
        console.print(f"failure: seed {r.seed}: {why}")
    if failures:
        hint = args.save_failures or "DIR"
        console.print(
            f"reproduce: collabtask soak ... --save-failures {hint}; collabtask sim {hint}/soak-SEED.toml --seed SEED"
        )
