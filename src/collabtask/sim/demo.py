"""``collabtask demo [--json] [--out DIR] [--seed N]``: the paper's three-phase mission, flown.

The scenario is the paper's Section 4 (Figures 3-7): three UCAVs (doug2 lower
left, doug3 upper left, doug4 right of the target,
:func:`collabtask.vehicles.paper_vehicles`) and one operator console that
injects the ``three-phase`` template (verify, act, assess) at
:data:`collabtask.vehicles.PAPER_TARGET`.  Everything below is read from the
simulated radio traffic (a tap on the simulator decodes every datagram) and
from the ground-truth report, never from inside a node:

* the **solicitation** (Figure 3): each executable task's kind, location and
  requested constraint axes;
* each vehicle's **bid**: per task, its best cost and the time of that best
  cost for every approach bearing (Figures 4-6 reduced over time);
* the **assignment** (the lead's award): vehicle, time, bearing, cost per task;
* the **timeline**: each crossing's actual time and bearing against the award
  (Figure 7; the paper's vehicles were 1-2 s early).

Tables show true bearings (``°T``, clockwise from north); the JSON keeps the
paper's headings (degrees counter-clockwise from +x) under ``heading`` keys
and adds ``bearing`` keys beside them.

Figures go to ``--out`` (default ``out/demo``): ``map.png`` (tracks,
corridors, target) and ``cost-<task>-<vehicle>.png`` (the winning bids).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from collabtask._output import table_console
from collabtask.argtypes import seed
from collabtask.geo import format_bearing, true_bearing

if TYPE_CHECKING:
    from collabtask.costs import Axis, CostFunction

    from ._engine import Simulation
    from ._report import Report
    from ._scenario import Scenario

__all__ = ["DemoResult", "configure", "demo_scenario", "run", "run_demo"]

DURATION = 60.0
"""Mission seconds simulated: the last crossing is near t = 25 s; then egress."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object instead")
    parser.add_argument(
        "--out", type=Path, default=Path("out/demo"), help="figure folder (default: out/demo)"
    )
    parser.add_argument("--seed", type=seed, default=1, help="random seed (default: 1)")
    parser.add_argument("--no-figures", action="store_true", help="do not write figures")
    from .cli import add_export_args

    add_export_args(parser)


def demo_scenario(seed: int = 1) -> Scenario:
    """The paper's scenario as a :class:`~collabtask.sim.Scenario` (perfect radio, 10 ms delay)."""
    from collabtask.execution import Vehicle
    from collabtask.vehicles import PAPER_TARGET, paper_vehicles

    from ._scenario import Injection, Network, Operator, Scenario

    vehicles = tuple(
        Vehicle(id=name, kind="ucav", at=(s.x, s.y, s.heading))
        for name, s in paper_vehicles().items()
    )
    return Scenario(
        name="demo",
        description="The paper's three-phase mission: three UCAVs, one target",
        duration=DURATION,
        seed=seed,
        network=Network(loss=0.0, delay=0.01, jitter=0.005),
        vehicles=vehicles,
        operators=(Operator(id="console"),),
        injections=(
            Injection(
                time=0.0,
                operator="console",
                template="three-phase",
                at=PAPER_TARGET,
                name="strike",
            ),
        ),
    )


@dataclass
class SolicitedTask:
    """One executable task as the solicitation names it (Figure 3)."""

    task: str
    kind: str
    location: tuple[float, float]
    axes: tuple[Axis, ...]


@dataclass
class BidRecord:
    """One vehicle's decoded cost function for one task."""

    task: str
    vehicle: str
    time: float
    """When it was sent."""
    cost: CostFunction


@dataclass
class DemoResult:
    """Everything the demo shows."""

    report: Report
    sim: Simulation
    solicited: list[SolicitedTask] = field(default_factory=list)
    bids: list[BidRecord] = field(default_factory=list)
    assignment: list[dict[str, Any]] = field(default_factory=list)
    arrivals: list[dict[str, Any]] = field(default_factory=list)


class _Tap:
    """Decodes every datagram: solicitations, bids and awards, by task id."""

    def __init__(self) -> None:
        self.tasks: dict[str, SolicitedTask] = {}
        self.bids: dict[tuple[str, str], BidRecord] = {}
        self.award: dict[str, tuple[str, dict[str, float], float]] = {}

    def __call__(self, now: float, sender: str, dest: str | None, data: bytes) -> None:
        from collabtask.costs import Axis, CostEncodingError, decode_cost
        from collabtask.protocol import Award, Bid, Solicitation, WireError, WireGeo, decode

        try:
            body = decode(data).body
        except WireError:  # pragma: no cover - the simulator only carries valid datagrams
            return
        if isinstance(body, Solicitation | Award):
            record = body.record
            for i, t in enumerate(record.tasks):
                tid = f"{record.group}/{i}"
                if tid not in self.tasks and not isinstance(t.x, WireGeo):  # no origin here
                    axes = tuple(Axis(a.name, a.start, a.step, a.count, a.periodic) for a in t.axes)
                    self.tasks[tid] = SolicitedTask(tid, t.kind, (t.x, t.y), axes)
        if isinstance(body, Award):
            for item in body.items:
                tid = f"{body.record.group}/{item.index}"
                self.award[tid] = (item.vehicle, dict(item.values), item.cost)
        elif isinstance(body, Bid):
            for c in body.costs:
                tid = f"{body.group}/{c.index}"
                task = self.tasks.get(tid)
                if task is None:
                    continue
                try:
                    cf = decode_cost(task.axes, c.data, c.encoding)
                except CostEncodingError:  # pragma: no cover - nodes send what they can decode
                    continue
                self.bids[(tid, sender)] = BidRecord(tid, sender, now, cf)


def run_demo(seed: int = 1) -> DemoResult:
    """Simulate the paper's mission and collect what the demo prints."""
    from ._engine import Simulation

    tap = _Tap()
    sim = Simulation(demo_scenario(seed), seed, tap=tap, source="demo")
    report = sim.run()
    kinds = {tid: t.kind for tid, t in tap.tasks.items()}
    result = DemoResult(report=report, sim=sim)
    result.solicited = sorted(tap.tasks.values(), key=lambda t: t.task)
    result.bids = sorted(tap.bids.values(), key=lambda b: (b.task, b.vehicle))
    for tid in sorted(tap.award):
        vehicle, values, cost = tap.award[tid]
        result.assignment.append(
            {
                "task": tid,
                "kind": kinds.get(tid, ""),
                "vehicle": vehicle,
                "time": values.get("time"),
                "heading": values.get("heading"),
                "bearing": _true(values.get("heading")),
                "cost": cost,
            }
        )
    for a in report.arrivals:
        result.arrivals.append(
            {
                "task": a.task,
                "vehicle": a.vehicle,
                "assigned_time": a.assigned_time,
                "actual_time": a.actual_time,
                "assigned_heading": a.assigned_heading,
                "actual_heading": a.actual_heading,
                "assigned_bearing": _true(a.assigned_heading),
                "actual_bearing": _true(a.actual_heading),
            }
        )
    return result


def _true(heading: float | None) -> float | None:
    """A paper heading (degrees CCW from +x) as a true bearing (clockwise from north)."""
    return None if heading is None else true_bearing(heading)


def heading_error(assigned: float | None, actual: float | None) -> float | None:
    """Signed smallest difference actual - assigned, degrees in (-180, 180]."""
    if assigned is None or actual is None:
        return None
    d = (actual - assigned) % 360.0
    return d - 360.0 if d > 180.0 else d


def run(args: argparse.Namespace) -> int:
    from ._export import NO_ORIGIN, export_plan

    if args.export_plan is not None and args.origin is None:
        print(f"collabtask demo: error: {NO_ORIGIN}", file=sys.stderr)
        return 2
    result = run_demo(args.seed)
    if args.export_plan is not None:
        try:
            written = export_plan(result.sim, result.report, args.export_plan, args.origin)
        except OSError as exc:
            print(
                f"collabtask demo: error: --export-plan {args.export_plan}: {exc}", file=sys.stderr
            )
            return 2
        print("plan written: " + ", ".join(str(p) for p in written), file=sys.stderr)
    figures: list[str] = []
    if not args.no_figures:
        try:
            figures = [str(p) for p in write_figures(result, args.out)]
        except OSError as exc:
            print(
                f"collabtask demo: error: cannot write figures to {args.out}: {exc}",
                file=sys.stderr,
            )
            return 2
    report = result.report
    if args.json:
        out = {
            "assignment": result.assignment,
            "arrivals": result.arrivals,
            "seed": report.seed,
            "messages": report.messages,
            "bytes": report.bytes,
            "tasks": {
                k: getattr(report.tasks, k)
                for k in ("injected", "completed", "lost", "duplicated", "retracted")
            },
            "sim_time": report.sim_time,
            "wall_time": report.wall_time,
            "figures": figures,
        }
        print(json.dumps(out, allow_nan=False))
        return 0
    _print(result, figures)
    return 0


def _print(result: DemoResult, figures: list[str]) -> None:
    from rich.table import Table

    console = table_console()
    console.width = max(console.width, 100)
    report = result.report
    console.print(
        f"[bold]The paper's three-phase mission[/bold]  seed {report.seed}  "
        f"sim {report.sim_time:g} s in {report.wall_time:.3f} s wall"
    )
    s = Table(title="Solicitation (paper Figure 3)")
    for col in ("task", "kind", "location (m)", "requested axes"):
        s.add_column(col)
    for t in result.solicited:
        axes = ", ".join(
            f"{a.name} {a.start:g}..{a.start + a.step * (a.count - 1):g} step {a.step:g}"
            for a in t.axes
        )
        s.add_row(t.task, t.kind, f"({t.location[0]:.0f}, {t.location[1]:.0f})", axes)
    console.print(s)

    for task in result.solicited:
        bids = [b for b in result.bids if b.task == task.task]
        if not bids:
            continue
        headings = _headings(task.axes)
        b = Table(
            title=f"Bids for {task.task} ({task.kind}): best cost @ time, per approach bearing"
        )
        b.add_column("vehicle")
        for h in headings:
            b.add_column(format_bearing(true_bearing(h)), justify="right")
        for bid in bids:
            cells = []
            for cost, when in _per_heading(bid.cost):
                cells.append("-" if not math.isfinite(cost) else f"{cost:.0f} @ {when:g}")
            b.add_row(bid.vehicle, *cells)
        console.print(b)

    a = Table(title="Assignment (the lead's award)")
    for col in ("task", "kind", "vehicle", "time (s)", "bearing", "cost"):
        a.add_column(col, justify="left" if col in ("task", "kind", "vehicle") else "right")
    for row in result.assignment:
        a.add_row(
            row["task"],
            row["kind"],
            row["vehicle"],
            _num(row["time"]),
            "-" if row["bearing"] is None else format_bearing(row["bearing"]),
            _num(row["cost"], 1),
        )
    console.print(a)

    tl = Table(title="Execution timeline (paper Figure 7)")
    for col in (
        "task",
        "vehicle",
        "assigned t",
        "actual t",
        "error t",
        "assigned °T",
        "actual °T",
        "error °",
    ):
        tl.add_column(col, justify="left" if col in ("task", "vehicle") else "right")
    for row in sorted(result.arrivals, key=lambda r: r["actual_time"]):
        dt = None if row["assigned_time"] is None else row["actual_time"] - row["assigned_time"]
        # A bearing turns the other way from a paper heading: its error is the opposite.
        dh = heading_error(row["assigned_bearing"], row["actual_bearing"])
        tl.add_row(
            row["task"],
            row["vehicle"],
            _num(row["assigned_time"]),
            _num(row["actual_time"]),
            "-" if dt is None else f"{dt:+.3f}",
            _num(row["assigned_bearing"], 1),
            _num(row["actual_bearing"], 1),
            "-" if dh is None else f"{dh:+.2f}",
        )
    console.print(tl)
    console.print(
        "bearings: true, degrees clockwise from north (°T); the JSON's heading keys keep "
        "the paper's convention, degrees counter-clockwise from +x (east)"
    )
    c = report.tasks
    verdict = "[green]no task lost[/green]" if c.lost == 0 else f"[red]{c.lost} lost[/red]"
    console.print(
        f"tasks: {c.injected} injected, {c.completed} completed, {verdict}, "
        f"{c.duplicated} duplicated; {report.total_messages} messages, "
        f"{sum(report.bytes.values())} bytes"
    )
    if figures:
        console.print("figures: " + ", ".join(figures))


def _headings(axes: tuple[Axis, ...]) -> list[float]:
    for a in axes:
        if a.name == "heading":
            return [float(v) for v in a.values()]
    return [math.nan]


def _per_heading(cf: CostFunction) -> list[tuple[float, float]]:
    """(best cost, its time) per heading sample."""
    import numpy as np

    names = cf.axis_names
    values = np.asarray(cf.values, dtype=np.float64)
    times = cf.axis("time").values() if "time" in names else np.zeros(1)
    if "heading" in names:
        values = np.moveaxis(values, names.index("heading"), -1)
    else:
        values = values[..., None]
    values = values.reshape(-1, values.shape[-1])  # (time, heading)
    out = []
    for j in range(values.shape[1]):
        col = values[:, j]
        k = int(np.argmin(col))
        out.append((float(col[k]), float(times[k]) if math.isfinite(col[k]) else math.nan))
    return out


def _num(v: float | None, digits: int = 2) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def write_figures(result: DemoResult, out: Path) -> list[Path]:
    """Write ``map.png`` and one cost figure per winning bid into ``out`` (created)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from collabtask.execution import FlightExecutor

    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    sim = result.sim
    fig, ax = plt.subplots(figsize=(7, 6))
    labels: list[str] = []
    for vid, _, ex in sim.vehicle_executors:
        if not isinstance(ex, FlightExecutor):
            continue
        pts = ex.track_until(sim.scenario.duration)
        xs = np.array([p.x for p in pts])
        ys = np.array([p.y for p in pts])
        (line,) = ax.plot(xs, ys, lw=1.2, label=vid)
        ax.plot(xs[0], ys[0], "o", color=line.get_color())
        for task_id, when, x, y, _h in ex.crossings:
            ax.annotate(
                f"{vid}: task {task_id.rpartition('/')[2]} at t={when:.1f}",
                (x, y),
                xytext=(8, -12 * len(labels) - 8),
                textcoords="offset points",
                fontsize=7,
            )
            labels.append(task_id)
    for row in result.assignment:
        task = next((t for t in result.solicited if t.task == row["task"]), None)
        if task is None or row["heading"] is None:
            continue
        h = math.radians(row["heading"])
        tx, ty = task.location
        length = 1500.0
        ax.plot(
            [tx - length * math.cos(h), tx + length * math.cos(h)],
            [ty - length * math.sin(h), ty + length * math.sin(h)],
            ls="--",
            color="grey",
            lw=0.8,
        )
    for t in result.solicited:
        ax.plot(*t.location, marker="X", color="red", ms=10)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Tracks, approach corridors (dashed) and target")
    ax.legend(loc="best", fontsize=8)
    path = out / "map.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    paths.append(path)

    for row in result.assignment:
        bid = next(
            (b for b in result.bids if b.task == row["task"] and b.vehicle == row["vehicle"]),
            None,
        )
        if bid is None or "time" not in bid.cost.axis_names or "heading" not in bid.cost.axis_names:
            continue
        cf = bid.cost
        values = np.asarray(cf.values, dtype=np.float64)
        if cf.axis_names.index("time") != 0:
            values = values.T
        masked = np.ma.masked_invalid(np.where(np.isfinite(values), values, np.nan))
        times = cf.axis("time").values()
        heads = cf.axis("heading").values()
        fig, ax = plt.subplots(figsize=(6, 4))
        mesh = ax.pcolormesh(heads, times, masked, shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label="cost")
        if row["time"] is not None and row["heading"] is not None:
            ax.plot(row["heading"], row["time"], "r*", ms=12, label="awarded")
            ax.legend(loc="upper right", fontsize=8)
        ax.set_xlabel("approach heading (deg, the paper's: counter-clockwise from +x)")
        ax.set_ylabel("performance time (s)")
        ax.set_title(f"{row['vehicle']}'s bid for {row['task']} ({row['kind']})")
        name = f"cost-{row['task'].rpartition('/')[2]}-{row['vehicle']}.png"
        path = out / name
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        paths.append(path)
    return paths
