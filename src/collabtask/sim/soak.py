"""``collabtask soak``: many random fault schedules; counts lost, duplicated and decoupled tasks.

Theory of operation
-------------------
Each seed becomes one random scenario (:func:`soak_scenario`): the team and
network of :func:`~collabtask.sim.random_fault_scenario` (loss up to
``--loss``, delay, jitter, vehicles lost one at a time, maybe restarted, maybe
a partition) plus, drawn from the same seed, a late joiner and a
retraction.  The faults are drawn to test the *coupling* of the default
three-phase mission (issue 11): the team flies on a ring around the targets
(45-65 s of flight out, so any spare can stand in for an assignee), the
first vehicle is lost 8-25 s after the first injection (while awards are
pending), and a partition heals 8-30 s after it starts (long before the
crossings).  ``--hostile RATE`` adds attackers from outside the team: a
spoofer (forged messages under a member's id) and a malformed outsider
(mutated captured datagrams), splitting RATE datagrams/s between them, or
``Nx``: N times the team's own transmissions (measured by a first, clean run
of the same seed), so ``1x`` doubles the traffic on the radio.  The team is
authenticated under ``--hostile`` unless ``--insecure``.  Every run is
deterministic, so a failing seed is reproduced by ``collabtask sim FILE
--seed N`` on the scenario ``--save-failures`` writes.

A *duplicate* (an executable task performed more than once) is
*unavoidable* -- the caveat of the paper's Claim 2 -- when a partition
separated two of the vehicles that performed it from before the later of
their assignments until (within ``t_status`` of) the earlier performance:
the two sides could not hear each other in time to resolve the conflict.
A composite is *violated* when the plan it flew breaks its coupling, and
the violation *unavoidable* when an award declared it (``relaxed``) or a
partition kept the awards' makers apart until the crossings (the rules of
:mod:`collabtask.sim._coupling`, docs/simulator.md).  Every other
duplicate, every avoidably violated composite, every lost task (injected,
not retracted, never performed), every semantic drop (``drop.semantic``),
every internal error a node counted instead of raising (``error.internal``)
and every exception is a *failure* of that seed.
"""

from __future__ import annotations

import argparse
import json
import math
import random
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, NamedTuple

import msgspec

from collabtask._output import table_console
from collabtask.argtypes import positive_int, probability

from ._coupling import separated

__all__ = [
    "HostileRate",
    "SeedResult",
    "configure",
    "hostile_rate",
    "run",
    "run_seed",
    "scenario_toml",
    "soak_scenario",
]


class SeedResult(msgspec.Struct, kw_only=True):
    """The outcome of one seed."""

    seed: int
    injected: int = 0
    completed: int = 0
    retracted: int = 0
    """Parts withdrawn by their operator (flown or not: a retraction may come late)."""
    withdrawn: int = 0
    """Retracted parts never flown: ``injected = completed + withdrawn + given_up + lost``."""
    lost: int = 0
    given_up: int = 0
    """Parts never flown that the team gave up and announced (a deadline passed, or no
    time was left in the template's order): not lost, but a soak failure all the same."""
    duplicated: int = 0
    duplicated_unavoidable: int = 0
    given_back: int = 0
    semantic_drops: int = 0
    violated: int = 0
    """Composites whose flown plan breaks their coupling."""
    violated_unavoidable: int = 0
    crossing_violated: int = 0
    """Composites whose actual crossings break it (executor timing error included)."""
    relaxed_alerts: int = 0
    violations: dict[str, int] = {}
    """Avoidable violations by kind (``offset``, ``window``, ``headings``, ``distinct``)."""
    hostile_rate: float = 0.0
    """Datagrams/s the attackers were given (after resolving ``Nx``)."""
    hostile_sent: int = 0
    team_sent: int = 0
    hostile_got_through: int = 0
    internal_errors: int = 0
    error: str = ""

    @property
    def failed(self) -> bool:
        avoidable = self.duplicated - self.duplicated_unavoidable
        decoupled = self.violated - self.violated_unavoidable
        return bool(
            self.lost
            or self.given_up
            or avoidable
            or decoupled
            or self.semantic_drops
            or self.internal_errors
            or self.error
        )


class HostileRate(NamedTuple):
    """``--hostile``: datagrams per second, or a multiple of the team's own traffic."""

    value: float
    relative: bool
    text: str

    def resolve(self, team_per_second: float) -> float:
        """Datagrams/s for a team that transmits ``team_per_second``."""
        return self.value * team_per_second if self.relative else self.value


def hostile_rate(text: str) -> HostileRate:
    """``5`` (datagrams/s) or ``1x`` (as many as the team sends: doubles the traffic)."""
    raw = text.strip().lower()
    relative = raw.endswith("x")
    try:
        v = float(raw[:-1] if relative else raw)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected datagrams/s (e.g. 5) or a multiple of the team's traffic (e.g. 1x), got {text!r}"
        ) from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected a rate > 0, got {text!r}")
    return HostileRate(v, relative, text)


# The ring the soak team flies on, in seconds of flight at the kind's top speed:
# crossings come about a minute after injection, long after an early heal.
_RING_SECONDS = (45.0, 65.0)
_MAX_HOSTILE_RATE = 1000.0


def soak_scenario(
    seed: int,
    *,
    loss: float = 0.3,
    vehicles: int = 6,
    template: str = "three-phase",
    kind: str = "fixed-wing",
    hostile: float = 0.0,
    auth: bool = False,
) -> Any:
    """The random scenario of ``seed`` (see the module docstring).

    ``hostile`` is the attackers' total rate in datagrams/s (0: none); ``auth``
    authenticates the team (``[security] auth``).
    """
    from collabtask.sim import Injection, Retraction, Vehicle, random_fault_scenario

    from ._scenario import Hostile, Security

    ring = _ring(kind)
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
        ring=ring,
        lose_after=(8.0, 25.0),
        heal_after=(8.0, 30.0),
    )
    team = list(scenario.vehicles)
    if rng.random() < 0.5:  # a late joiner (reinforcement): an extra vehicle, never a survivor
        r = rng.uniform(*ring) if ring else rng.uniform(300.0, 2000.0)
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
    hostiles: tuple[Any, ...] = ()
    if hostile > 0:
        # Two outsiders share the rate: forged messages under a member's id, and
        # mutations of captured datagrams that no team key signs.
        each = round(min(hostile / 2, _MAX_HOSTILE_RATE), 4)
        impersonated = rng.choice(team).id
        hostiles = (
            Hostile(type="spoofer", id="x1", rate=each, impersonate=impersonated),
            Hostile(type="malformed", id="x2", rate=each, member=False),
        )
    return msgspec.structs.replace(
        scenario,
        name=f"soak-{seed}",
        vehicles=tuple(team),
        retractions=retractions,
        hostiles=hostiles,
        security=Security(auth=auth),
    )


def _ring(kind: str) -> tuple[float, float] | None:
    """The soak team's ring (metres) for vehicles of ``kind``; ``None`` for ``simple``."""
    from collabtask.vehicles import vehicle_kind

    try:
        speed = vehicle_kind(kind).max_speed
    except KeyError:
        return None
    return (round(_RING_SECONDS[0] * speed, 1), round(_RING_SECONDS[1] * speed, 1))


def _unavoidable(scenario: Any, report: Any, grace: float) -> int:
    """Duplicated tasks whose duplication was unavoidable: a partition, or no witness left
    (module docstring)."""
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
                if _no_witness(
                    scenario, report, task, (a, ta) if ta <= tb else (b, tb), later_assign
                ):
                    ok = True
                for p in scenario.network.partitions:
                    if not separated(p, a, b):
                        continue
                    if p.start <= later_assign and p.end + grace > first_run:
                        ok = True
        count += ok
    return count


def _no_witness(
    scenario: Any, report: Any, task: str, first: tuple[str, float], until: float
) -> bool:
    """The first performer was lost before any other node learnt of its performance.

    Every copy of its completion report was lost and it went down (before
    ``until``, the later assignment) before it could answer an ask: nobody is
    left who knows -- the paper's Claim 2 needs the assignee to get a word out
    -- so the task is rightly performed again.  A node that learns of a
    performance, by a report or a record, raises ``TaskCompleted``; the log keeps it.
    """
    vehicle, at = first
    faults = getattr(scenario, "faults", ())
    if not any(f.vehicle == vehicle and at <= f.time < until for f in faults):
        return False
    return not any(
        e.what == "TaskCompleted" and e.task == task and e.node != vehicle and at <= e.time < until
        for e in report.events
    )


def run_seed(
    seed: int,
    loss: float,
    vehicles: int,
    template: str,
    kind: str = "fixed-wing",
    hostile: HostileRate | None = None,
    auth: bool = False,
) -> SeedResult:
    """Run one seed; never raises (an exception is this seed's ``error``)."""
    from collabtask.sim import run as simulate

    try:
        common: dict[str, Any] = {
            "loss": loss,
            "vehicles": vehicles,
            "template": template,
            "kind": kind,
        }
        rate = 0.0
        if hostile is not None:
            rate = hostile.value
            if hostile.relative:  # the team's own traffic, from a clean run of this seed
                clean = soak_scenario(seed, **common, auth=auth)
                pilot = simulate(clean, seed, log_events=False)
                rate = hostile.resolve(pilot.total_messages / clean.duration)
        scenario = soak_scenario(seed, **common, hostile=rate, auth=auth)
        report = simulate(scenario, seed, log_events=False)
        counted = list(getattr(report, "hostiles", ()))
        kinds: dict[str, int] = {}
        for record in report.composites:
            for v in record.violations:
                if not v.unavoidable:
                    kinds[v.kind] = kinds.get(v.kind, 0) + 1
        result = SeedResult(
            seed=seed,
            injected=report.tasks.injected,
            completed=report.tasks.completed,
            retracted=report.tasks.retracted,
            withdrawn=report.tasks.injected
            - report.tasks.completed
            - report.tasks.lost
            - report.tasks.given_up,
            lost=report.tasks.lost,
            given_up=report.tasks.given_up,
            duplicated=report.tasks.duplicated,
            given_back=report.given_back,
            semantic_drops=report.node_stats.get("drop.semantic", 0),
            violated=report.coupling.violated,
            violated_unavoidable=report.coupling.violated_unavoidable,
            crossing_violated=report.coupling.crossing_violated,
            relaxed_alerts=report.coupling.relaxed_alerts,
            violations=kinds,
            hostile_rate=rate,
            hostile_sent=sum(h.attempted for h in counted),
            team_sent=report.total_messages,
            hostile_got_through=sum(h.got_through for h in counted),
            internal_errors=report.node_stats.get("error.internal", 0),
        )
        if report.tasks.duplicated:  # the event log tells when each copy was assigned
            detailed = simulate(scenario, seed, log_events=True)
            t_status = float(scenario.config.get("t_status", 5.0))
            result.duplicated_unavoidable = _unavoidable(scenario, detailed, t_status)
        return result
    except Exception as exc:  # a crash is a finding, reported with its seed
        return SeedResult(seed=seed, error=f"{type(exc).__name__}: {exc}")


def _run_seed_args(
    args: tuple[int, float, int, str, str, HostileRate | None, bool],
) -> SeedResult:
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


def kind_cannot(library: Any, template: str, kind: str) -> str | None:
    """Why a team of ``kind`` can never perform ``template``, if it cannot.

    The soak team is of one kind: a part needing a capability or a consumable
    the kind lacks is never assigned, and every seed would count its whole
    mission lost (``--kind rotorcraft`` carries retardant, not the payload of
    the three-phase mission's ``act``).  ``simple`` vehicles can do anything.
    """
    from collabtask.vehicles import vehicle_kind

    try:
        k = vehicle_kind(kind)
    except KeyError:
        return None  # "simple"
    for task in library.decompose(template, (0.0, 0.0), now=0.0).tasks:
        role = task.name or task.kind
        missing = sorted(set(task.capabilities) - set(k.capabilities))
        if missing:
            return (
                f"a {kind} cannot perform {template}'s {role!r}: it lacks "
                f"{', '.join(missing)} (it has {', '.join(sorted(k.capabilities)) or 'none'})"
            )
        short = sorted(item for item, n in task.consumes.items() if k.payload.get(item, 0.0) < n)
        if short:
            return (
                f"a {kind} cannot perform {template}'s {role!r}: it carries no {', '.join(short)}"
            )
    return None


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--seeds", type=positive_int, default=100, help="number of seeds (default 100)"
    )
    parser.add_argument("--first", type=int, default=0, help="first seed (default 0)")
    parser.add_argument(
        "--loss", type=probability, default=0.3, help="maximum i.i.d. loss per copy (default 0.3)"
    )
    parser.add_argument(
        "--vehicles",
        type=positive_int,
        default=6,
        help="team size (default 6: three assignees of a three-phase mission and three spares)",
    )
    parser.add_argument(
        "--template",
        default="three-phase",
        help="task template or kind to inject (default three-phase)",
    )
    parser.add_argument(
        "--kind", default="fixed-wing", help="vehicle kind of the team (default fixed-wing)"
    )
    parser.add_argument(
        "--hostile",
        metavar="RATE",
        type=hostile_rate,
        default=None,
        help="add outsiders sending forged and mutated traffic: RATE datagrams/s, or Nx for "
        "N times the team's own traffic (1x doubles it); default: none",
    )
    parser.add_argument(
        "--insecure",
        action="store_true",
        help="under --hostile, run the team without authentication "
        "(default: authenticated under --hostile; never authenticated without it)",
    )
    parser.add_argument("--jobs", type=positive_int, default=2, help="worker processes (default 2)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--save-failures",
        metavar="DIR",
        default=None,
        help="write failing scenarios as TOML (default: not written)",
    )


def _auth(args: argparse.Namespace) -> bool:
    return args.hostile is not None and not args.insecure


def _results(args: argparse.Namespace) -> Iterator[SeedResult]:
    work = [
        (s, args.loss, args.vehicles, args.template, args.kind, args.hostile, _auth(args))
        for s in range(args.first, args.first + args.seeds)
    ]
    if args.jobs == 1:
        yield from map(_run_seed_args, work)
        return
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        yield from pool.map(_run_seed_args, work, chunksize=8)


_SUMMED = (
    "injected",
    "completed",
    "retracted",
    "withdrawn",
    "lost",
    "given_up",
    "duplicated",
    "duplicated_unavoidable",
    "violated",
    "violated_unavoidable",
    "crossing_violated",
    "relaxed_alerts",
    "given_back",
    "hostile_sent",
    "team_sent",
    "hostile_got_through",
)


def run(args: argparse.Namespace) -> int:
    import time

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

    err = Console(stderr=True, soft_wrap=True)  # an error stays one line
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
    unable = kind_cannot(library, args.template, args.kind)
    if unable is not None:
        err.print(f"collabtask soak: error: --kind: {unable}")
        return 2
    try:
        random_fault_scenario(0, vehicles=args.vehicles, template=args.template)
    except ValueError as exc:
        err.print(f"collabtask soak: error: --vehicles: {exc}")
        return 2
    if not _auth(args):
        err.print(
            "[yellow]warning:[/] soak runs nodes WITHOUT authentication (authenticator=None): "
            + (
                "the outsiders' forgeries can be believed (--insecure)"
                if args.hostile is not None
                else "it measures the protocol's fault tolerance, not its security"
            )
        )
    wall0 = time.perf_counter()
    totals = SeedResult(seed=-1)
    kinds: dict[str, int] = {}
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
            for f in _SUMMED:
                setattr(totals, f, getattr(totals, f) + getattr(r, f))
            for k, n in r.violations.items():
                kinds[k] = kinds.get(k, 0) + n
            if r.failed:
                failures.append(r)
            progress.update(bar, advance=1, lost=totals.lost, fail=len(failures))
    seconds = time.perf_counter() - wall0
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
                hostile=r.hostile_rate,
                auth=_auth(args),
            )
            (out / f"soak-{r.seed}.toml").write_text(scenario_toml(sc), encoding="utf-8")
    hostile: dict[str, Any] | None = None
    if args.hostile is not None:
        sent = totals.hostile_sent + totals.team_sent
        hostile = {
            "rate": args.hostile.text,
            "auth": _auth(args),
            "sent": totals.hostile_sent,
            "team_sent": totals.team_sent,
            "share": round(totals.hostile_sent / sent, 4) if sent else 0.0,
            "got_through": totals.hostile_got_through,
        }
    summary = {
        "runs": args.seeds,
        "template": args.template,
        "injected": totals.injected,
        "completed": totals.completed,
        "retracted": totals.retracted,
        "withdrawn": totals.withdrawn,
        "lost": totals.lost,
        "given_up": totals.given_up,
        "duplicated": totals.duplicated,
        "duplicated_unavoidable": totals.duplicated_unavoidable,
        "violated": totals.violated,
        "violated_unavoidable": totals.violated_unavoidable,
        "violations": dict(sorted(kinds.items())),
        "crossing_violated": totals.crossing_violated,
        "relaxed_alerts": totals.relaxed_alerts,
        "given_back": totals.given_back,
        "hostile": hostile,
        "failures": [r.seed for r in failures],
        "seconds": round(seconds, 3),
    }
    if args.json:
        print(json.dumps(summary))
    else:
        _print_summary(summary, failures, args)
    return 1 if failures else 0


def _print_summary(
    summary: dict[str, Any], failures: Sequence[SeedResult], args: argparse.Namespace
) -> None:
    from rich.table import Table

    table = Table(title=f"soak: {args.seeds} seeds of {args.kind}, loss <= {args.loss}")
    table.add_column("measure")
    table.add_column("count", justify="right")
    for key in ("runs", *_SUMMED[: _SUMMED.index("duplicated_unavoidable") + 1]):
        table.add_row(key.replace("_", " "), str(summary[key]))
    table.add_row(
        "avoidable duplicates", str(summary["duplicated"] - summary["duplicated_unavoidable"])
    )
    table.add_row("composites violated (flown plan)", str(summary["violated"]))
    table.add_row("violated unavoidably", str(summary["violated_unavoidable"]))
    table.add_row("avoidably violated", str(summary["violated"] - summary["violated_unavoidable"]))
    for k, n in summary["violations"].items():
        table.add_row(f"  avoidable {k} violations", str(n))
    table.add_row("crossings violated (timing error included)", str(summary["crossing_violated"]))
    table.add_row("given back by executors (re-offered)", str(summary["given_back"]))
    if summary["hostile"] is not None:
        h = summary["hostile"]
        table.add_row(
            f"hostile share ({h['rate']}, {'auth' if h['auth'] else 'insecure'})",
            f"{h['share']:.1%}",
        )
        table.add_row("hostile copies believed", str(h["got_through"]))
    console = table_console()
    console.print(table)
    for r in failures[:50]:
        why = r.error or (
            f"lost {r.lost}, given up {r.given_up}, avoidable duplicates {r.duplicated - r.duplicated_unavoidable}, "
            f"avoidably violated {r.violated - r.violated_unavoidable}, "
            f"semantic drops {r.semantic_drops}, internal errors {r.internal_errors}"
        )
        console.print(f"failure: seed {r.seed}: {why}")
    if failures:
        hint = args.save_failures or "DIR"
        console.print(
            f"reproduce: collabtask soak ... --save-failures {hint}; collabtask sim {hint}/soak-SEED.toml --seed SEED"
        )
