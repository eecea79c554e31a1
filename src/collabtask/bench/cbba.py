"""``collabtask bench cbba``: collabtask on CBBA's own ground, beside CBBA's recorded results.

The instances are uncoupled allocation problems from CBBA-Python's generator
(``HelperLibrary.create_agents_and_tasks`` with ``config_example_01``): N
agents (quads and cars) and M single tasks (track: quads only; rescue: cars
only), each to be *started* inside a time window ``[start, end]`` and lasting
``duration``; an agent travels in straight lines at its nominal speed.  A task
started at ``t`` scores ``value * exp(-discount * (t - start))``; the team's
score is the sum over tasks started inside their windows.  Each instance file
carries CBBA's own result: its score, tasks started in window, the seconds it
took and its paths (docs/cbba.md; the shipped copies are in
``collabtask/data/bench/cbba``).

How collabtask runs one: in the simulator (the real nodes, solicitations,
bids, awards and acknowledgements over a loss-free radio), one vehicle of
kind ``"simple"`` per agent with the agent's capability, speed and position,
bidding with a :class:`~collabtask.execution.DistanceDelayBidder` that flies
straight (no turn radius) and chains each new task into the gaps of its
pending tasks.  One operator injects every task at mission time 0 with its
window and duration as parameters; the instance's clock starts ``--origin``
seconds of mission time later (CBBA, too, plans before its clock starts), and
no vehicle leaves its start before then.  The static body performs each task
at its awarded time.

Reported per instance: tasks started in their windows, CBBA's score objective
computed exactly as CBBA computes it on each vehicle's flown sequence (every
task started as soon as the vehicle can reach it after the previous one, not
before its window opens), the wall time from the start of the run until every
task had been awarded (``allocation_seconds``), the whole run's wall time,
and CBBA's recorded figures with the ratios.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import msgspec

from collabtask._output import table_console
from collabtask.protocol import NodeConfig as NodeConfigDefaults

if TYPE_CHECKING:
    from collabtask.execution import ExecutorHost, Vehicle
    from collabtask.sim import Report, Scenario
    from collabtask.tasks import ExecutableTask, TaskLibrary

__all__ = [
    "Agent",
    "CbbaResult",
    "Instance",
    "InstanceError",
    "Task",
    "bench_instance",
    "cbba_schedule",
    "configure",
    "load_instance",
    "load_instances",
    "run",
    "scenario_of",
    "shipped_instances",
]

ORIGIN = 5.0
"""Mission seconds after the injection at which the instance's clock starts (``--origin``)."""

TIME_COST = 10.0
"""Cost of each second a task starts later (CBBA's score falls with the start's delay;
its agents wait for free): with it, a vehicle on time beats a closer one late."""

_Finite = Annotated[float, msgspec.Meta(ge=-1e6, le=1e6)]
_Positive = Annotated[float, msgspec.Meta(gt=0.0, le=1e6)]
_NonNegative = Annotated[float, msgspec.Meta(ge=0.0, le=1e6)]


class InstanceError(ValueError):
    """An instance file that cannot be read: the message names the file and the field."""


class Agent(msgspec.Struct, frozen=True, kw_only=True):
    """One of CBBA's agents: type 0 is a quad (track tasks), 1 a car (rescue tasks)."""

    id: int
    x: _Finite
    y: _Finite
    z: _Finite = 0.0
    type: Literal[0, 1]
    speed: _Positive


class Task(msgspec.Struct, frozen=True, kw_only=True):
    """One of CBBA's tasks: started inside ``[start, end]``, lasting ``duration``."""

    id: int
    x: _Finite
    y: _Finite
    z: _Finite = 0.0
    type: Literal[0, 1]
    start: _NonNegative
    end: _NonNegative
    duration: _NonNegative
    value: _NonNegative
    discount: _NonNegative


class CbbaResult(msgspec.Struct, frozen=True, kw_only=True):
    """CBBA's own result on the instance, as recorded in the file."""

    score: float
    in_window: int
    assigned: int
    seconds_on_2_core_machine: _Positive
    paths: list[list[int]]
    start_times: list[list[float]]


class Instance(msgspec.Struct, frozen=True, kw_only=True):
    """One instance file (``cbba-{agents}x{tasks}-seed{seed}.json``)."""

    agent_list: list[Agent]
    task_list: list[Task]
    cbba: CbbaResult
    seed: int | None = None
    name: str = ""


_TYPES = ("track", "rescue")
"""Task kind (and the capability it needs) by CBBA type: 0 track (quads), 1 rescue (cars)."""


def load_instance(path: Path) -> Instance:
    """Read and check one instance file (:class:`InstanceError` names what and where)."""
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InstanceError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        inst = msgspec.json.decode(raw, type=Instance)
    except msgspec.ValidationError as exc:
        raise InstanceError(f"{path}: {exc}") from None
    except msgspec.DecodeError as exc:
        raise InstanceError(f"{path}: not JSON: {exc}") from None
    problems = _check(inst)
    if problems:
        raise InstanceError(f"{path}: " + "; ".join(problems))
    return msgspec.structs.replace(inst, name=path.stem)


def _check(inst: Instance) -> list[str]:
    problems = []
    if not inst.agent_list or not inst.task_list:
        problems.append("expected at least one agent and one task")
    for what, items in (("agent_list", inst.agent_list), ("task_list", inst.task_list)):
        ids = [it.id for it in items]
        if sorted(ids) != list(range(len(ids))):
            problems.append(f"{what}: ids must be 0..{len(ids) - 1}, got {ids[:8]}...")
    for t in inst.task_list:
        if t.end < t.start:
            problems.append(f"task_list[{t.id}]: end {t.end:g} is before start {t.start:g}")
    c = inst.cbba
    if len(c.paths) != len(inst.agent_list) or len(c.start_times) != len(inst.agent_list):
        problems.append("cbba: paths and start_times need one list per agent")
    else:
        for a, (p, s) in enumerate(zip(c.paths, c.start_times, strict=True)):
            if len(p) != len(s) or any(not 0 <= j < len(inst.task_list) for j in p):
                problems.append(f"cbba.paths[{a}]: task ids or start times do not match")
    return problems


def shipped_instances() -> list[Path]:
    """The instance files shipped with collabtask (``collabtask/data/bench/cbba``)."""
    root = resources.files("collabtask") / "data" / "bench" / "cbba"
    return sorted(Path(str(root)).glob("*.json"))


def load_instances(where: Path | None) -> list[Instance]:
    """Every ``*.json`` instance in the directory ``where`` (or that file), else the shipped ones."""
    if where is None:
        paths = shipped_instances()
    elif where.is_dir():
        paths = sorted(where.glob("*.json"))
        if not paths:
            raise InstanceError(f"{where}: no *.json instance files")
    elif where.is_file():
        paths = [where]
    else:
        raise InstanceError(f"{where}: no such file or directory")
    return [load_instance(p) for p in paths]


# ---------------------------------------------------------------------------
# CBBA's score, reproduced


def cbba_schedule(inst: Instance, paths: Sequence[Sequence[int]]) -> tuple[dict[int, float], float]:
    """Start time of every task of ``paths`` (one task sequence per agent) as CBBA sets it,
    and the score: CBBA's ``Scoring_CalcScore_Original`` model.

    Each agent leaves its start at 0; a task starts at its arrival (the previous
    task's start plus its duration, then straight at the agent's speed) or at its
    window's start if that is later; a start after the window's end earns nothing
    (and is not returned).  Score: ``value * exp(-discount * (t -
    start))`` summed over tasks started inside their windows.
    """
    starts: dict[int, float] = {}
    score = 0.0
    for agent, path in zip(inst.agent_list, paths, strict=True):
        x, y, free = agent.x, agent.y, 0.0
        for j in path:
            task = inst.task_list[j]
            arrive = free + math.hypot(task.x - x, task.y - y) / agent.speed
            t = max(arrive, task.start)
            if t <= task.end + 1e-9:
                starts[j] = t
                score += task.value * math.exp(-task.discount * (t - task.start))
            x, y, free = task.x, task.y, t + task.duration
    return starts, score


# ---------------------------------------------------------------------------
# The simulation


def _library() -> TaskLibrary:
    from collabtask.tasks import TaskLibrary

    kinds = resources.files("collabtask") / "data" / "bench" / "cbba" / "kinds.toml"
    return TaskLibrary.default().extended(Path(str(kinds)))


def scenario_of(inst: Instance, *, origin: float = ORIGIN, seed: int = 1) -> Scenario:
    """The simulator scenario of an instance: a vehicle per agent, a task per injection."""
    from collabtask.sim import Injection, Network, Operator, Scenario, Vehicle

    vehicles = tuple(
        Vehicle(
            id=f"a{a.id}",
            kind="simple",
            at=(a.x, a.y, 0.0),
            speed=a.speed,
            capabilities=(_TYPES[a.type],),
        )
        for a in inst.agent_list
    )
    injections = tuple(
        Injection(
            name=f"t{t.id}",
            time=0.0,
            operator="ops",
            template=_TYPES[t.type],
            at=(t.x, t.y),
            params={
                "duration": t.duration,
                "not_before": origin + t.start,
                "deadline": origin + t.end,
            },
        )
        for t in inst.task_list
    )
    last = max(t.end + t.duration for t in inst.task_list)
    m = len(inst.task_list)
    return Scenario(
        config=admission_for(m),
        name=inst.name or "cbba",
        duration=origin + last + 5.0,
        seed=seed,
        network=Network(loss=0.0, delay=0.0, jitter=0.0),
        vehicles=vehicles,
        operators=(Operator(id="ops"),),
        injections=injections,
    )


def admission_for(tasks: int) -> dict[str, float | int | bool | str | list[float]]:
    """Admission limits sized for one operator injecting ``tasks`` tasks at once.

    The defaults (docs/security.md, "Admission") suit an operator with a few
    dozen open tasks: 64 open groups per issuer, bursts of 100 datagrams per
    sender.  One batch of M tasks is M open groups of one issuer and M offers
    (each repeated until acknowledged) in the same instant.
    """
    d = NodeConfigDefaults()
    return {
        "max_groups_per_issuer": max(d.max_groups_per_issuer, tasks),
        "max_groups_per_sender": max(d.max_groups_per_sender, tasks),
        "max_open_groups": max(d.max_open_groups, 2 * tasks),
        "sender_burst": max(d.sender_burst, 4.0 * tasks),
    }


class _Clock:
    """Wall-clock moments of the run, noted by the bodies as awards reach them."""

    def __init__(self, tasks: int) -> None:
        self.tasks = tasks
        self.t0 = time.perf_counter()
        self.awarded: set[str] = set()
        self.all_awarded: float | None = None
        self.sim_all_awarded: float | None = None

    def award(self, task_id: str, now: float) -> None:
        self.awarded.add(task_id)
        if self.all_awarded is None and len(self.awarded) >= self.tasks:
            self.all_awarded = time.perf_counter() - self.t0
            self.sim_all_awarded = now


def _bodies(inst: Instance, origin: float, clock: _Clock) -> Any:
    """The executor factory: a static body bidding as a straight-line CBBA agent."""
    from collabtask.execution import DistanceDelayBidder, StaticExecutor

    class Body(StaticExecutor):
        def assigned(self, task_id: str, task: ExecutableTask, values: Mapping[str, float]) -> None:
            clock.award(task_id, self._host.now)
            super().assigned(task_id, task, values)

    def factory(vehicle: Vehicle, host: ExecutorHost) -> Body:
        x, y, heading = vehicle.at
        bidder = DistanceDelayBidder(
            x=x,
            y=y,
            heading=heading,
            speed=vehicle.speed or 1.0,
            turn_radius=0.0,
            wait_cost=0.0,
            time_cost=TIME_COST,
            min_gap=0.0,
            capabilities=frozenset(vehicle.capabilities or ()),
            ready_at=origin,
        )
        return Body(vehicle, host, bidder=bidder)

    return factory


def bench_instance(
    inst: Instance, *, origin: float = ORIGIN, seed: int = 1, repeat: int = 1
) -> dict[str, Any]:
    """Run one instance through the protocol in the simulator; the figures of one row.

    The run is deterministic, so ``repeat`` runs give the same outcome; the wall
    times reported are the medians over them.
    """
    from collabtask.sim import Simulation

    rows = []
    library = _library()
    for _ in range(max(1, repeat)):
        scenario = scenario_of(inst, origin=origin, seed=seed)
        clock = _Clock(len(inst.task_list))
        sim = Simulation(
            scenario,
            seed,
            library=library,
            executors={"simple": _bodies(inst, origin, clock)},
            log_events=False,
        )
        clock.t0 = time.perf_counter()
        report = sim.run()
        rows.append(_row(inst, report, clock, origin))
    row = rows[0]
    for key in ("allocation_seconds", "run_seconds"):
        values = [r[key] for r in rows]
        row[key] = None if None in values else statistics.median(values)
    row["repeats"] = len(rows)
    return _verdict(inst, row)


def _row(inst: Instance, report: Report, clock: _Clock, origin: float) -> dict[str, Any]:
    labels = {c.id: int(c.label[1:]) for c in report.composites}
    first: dict[int, tuple[float, str]] = {}
    for e in report.executions:
        j = labels[e.task.rpartition("/")[0]]
        if j not in first:
            first[j] = (e.time - origin, e.vehicle)
    paths: list[list[int]] = [[] for _ in inst.agent_list]
    for j, (_, v) in sorted(first.items(), key=lambda kv: kv[1][0]):
        paths[int(v[1:])].append(j)
    starts, score = cbba_schedule(inst, paths)
    flown = {j: t for j, (t, _) in first.items()}
    in_window = {
        j
        for j, t in starts.items()
        if inst.task_list[j].start - 1e-6 <= flown[j] <= inst.task_list[j].end + 1e-6
    }
    flown_score = sum(
        inst.task_list[j].value
        * math.exp(-inst.task_list[j].discount * (flown[j] - inst.task_list[j].start))
        for j in in_window
    )
    cbba_starts, cbba_score = cbba_schedule(inst, inst.cbba.paths)
    missed = sorted(set(cbba_starts) - in_window)
    c = inst.cbba
    alloc = clock.all_awarded
    return {
        "instance": inst.name,
        "agents": len(inst.agent_list),
        "tasks": len(inst.task_list),
        "tasks_in_window": len(in_window),
        "cbba_in_window": c.in_window,
        "score": score,
        "cbba_score": c.score,
        "score_ratio": score / c.score if c.score > 0 else None,
        "flown_score": flown_score,
        "allocation_seconds": alloc,
        "allocation_sim_seconds": clock.sim_all_awarded,
        "run_seconds": report.wall_time,
        "cbba_seconds": c.seconds_on_2_core_machine,
        "missed": missed,
        "executed": len(first),
        "duplicated": report.tasks.duplicated,
        "messages": report.total_messages,
        "cbba_score_recomputed": cbba_score,
    }


def _verdict(inst: Instance, row: dict[str, Any]) -> dict[str, Any]:
    """Ratios and ``meets_cbba``: every task CBBA starts in its window started in its
    window, at least CBBA's count and score, and allocation faster than CBBA."""
    c = inst.cbba
    alloc = row["allocation_seconds"]
    row["allocation_ratio"] = None if alloc is None else alloc / c.seconds_on_2_core_machine
    row["meets_cbba"] = bool(
        not row["missed"]
        and row["tasks_in_window"] >= c.in_window
        and row["score"] >= c.score - 1e-9
        and alloc is not None
        and alloc < c.seconds_on_2_core_machine
    )
    return row


# ---------------------------------------------------------------------------
# CLI


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--instances",
        type=Path,
        default=None,
        metavar="DIR",
        help="directory (or file) of instances in CBBA's format (default: the shipped ones)",
    )
    parser.add_argument("--json", action="store_true", help="print a JSON list, one per instance")
    parser.add_argument(
        "--origin",
        type=float,
        default=ORIGIN,
        help=f"mission seconds between injection and the instance's time 0 (default {ORIGIN:g})",
    )
    parser.add_argument(
        "--repeat",
        type=int,
        default=3,
        help="runs per instance; wall times are their medians (default 3)",
    )
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--figure", type=Path, default=None, help="write a PNG of the figures")


def run(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.progress import Progress

    console = Console(stderr=True)
    if not (math.isfinite(args.origin) and args.origin >= 0):
        print(
            f"collabtask bench cbba: error: --origin must be >= 0, got {args.origin}",
            file=sys.stderr,
        )
        return 2
    if args.repeat < 1:
        print(
            f"collabtask bench cbba: error: --repeat must be >= 1, got {args.repeat}",
            file=sys.stderr,
        )
        return 2
    try:
        instances = load_instances(args.instances)
    except InstanceError as exc:
        print(f"collabtask bench cbba: error: {exc}", file=sys.stderr)
        return 2
    rows: list[dict[str, Any]] = []
    with Progress(console=console, transient=True) as progress:
        job = progress.add_task("instances", total=len(instances))
        for inst in instances:
            progress.update(job, description=inst.name)
            rows.append(
                bench_instance(inst, origin=args.origin, seed=args.seed, repeat=args.repeat)
            )
            progress.advance(job)
    if args.figure is not None:
        _figure(rows, args.figure)
    if args.json:
        print(json.dumps(rows))
        return 0
    _table(rows)
    return 0


def _table(rows: list[dict[str, Any]]) -> None:
    from rich.table import Table

    table = Table(title="collabtask on CBBA's instances (through the protocol, simulated)")
    for col in (
        "instance",
        "in window",
        "score",
        "score / CBBA",
        "allocation s",
        "run s",
        "CBBA s",
        "alloc / CBBA",
        "meets",
    ):
        table.add_column(col, justify="right")
    for r in rows:
        alloc = r["allocation_seconds"]
        table.add_row(
            r["instance"],
            f"{r['tasks_in_window']}/{r['tasks']} (CBBA {r['cbba_in_window']})",
            f"{r['score']:.1f} (CBBA {r['cbba_score']:.1f})",
            f"{r['score_ratio']:.4f}" if r["score_ratio"] is not None else "-",
            "-" if alloc is None else f"{alloc:.3f}",
            f"{r['run_seconds']:.3f}",
            f"{r['cbba_seconds']:.3f}",
            "-" if r["allocation_ratio"] is None else f"{r['allocation_ratio']:.2f}",
            "yes" if r["meets_cbba"] else "no",
        )
    out = table_console()
    out.width = max(out.width, 120)
    out.print(table)


def _figure(rows: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [r["instance"].removeprefix("cbba-") for r in rows]
    xs = range(len(rows))
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    left.bar([x - 0.2 for x in xs], [r["score_ratio"] or 0 for r in rows], 0.4, label="collabtask")
    left.bar([x + 0.2 for x in xs], [1.0] * len(rows), 0.4, label="CBBA")
    left.set_ylabel("score / CBBA's")
    left.set_ylim(0.8, 1.02)
    right.bar(
        [x - 0.2 for x in xs],
        [r["allocation_seconds"] or 0 for r in rows],
        0.4,
        label="collabtask allocation",
    )
    right.bar([x + 0.2 for x in xs], [r["cbba_seconds"] for r in rows], 0.4, label="CBBA")
    right.set_yscale("log")
    right.set_ylabel("wall seconds")
    for ax in (left, right):
        ax.set_xticks(list(xs), names, rotation=30, ha="right")
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
