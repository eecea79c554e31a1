"""``collabtask sim SCENARIO [--seed N] [--json]``: run a scenario file in the simulator."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from collabtask._output import table_console
from collabtask.argtypes import geo_point, seed
from collabtask.geo import GeoPoint, format_bearing, format_geo

__all__ = ["configure", "run"]


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scenario", metavar="SCENARIO", help="scenario file (TOML, see docs/scenarios.md)"
    )
    parser.add_argument(
        "--seed", type=seed, default=None, help="random seed (default: the scenario's seed)"
    )
    parser.add_argument(
        "--json", action="store_true", help="print one JSON object instead of tables"
    )
    parser.add_argument(
        "--events", action="store_true", help="include the event log (JSON) or print it (tables)"
    )
    parser.add_argument(
        "--tasks",
        metavar="PATH",
        action="append",
        default=[],
        help="extra task-language file or folder of *.toml (kinds, templates); repeatable",
    )
    add_export_args(parser)


def add_export_args(parser: argparse.ArgumentParser) -> None:
    """``--export-plan DIR`` and ``--origin`` (``sim`` and ``demo``; docs/missions.md)."""
    parser.add_argument(
        "--export-plan",
        type=Path,
        metavar="DIR",
        help="write the awarded plan: one QGroundControl .plan per vehicle and plan.geojson",
    )
    parser.add_argument(
        "--origin",
        type=geo_point,
        metavar="LAT,LON[,ALT]",
        help="the WGS84 point the scenario's local (0, 0) stands for (needed by --export-plan)",
    )


def run(args: argparse.Namespace) -> int:
    from collabtask.sim import ScenarioError, load_scenario
    from collabtask.tasks import TaskLanguageError, TaskLibrary

    from ._export import NO_ORIGIN, export_plan, scenario_origin
    from ._run import simulation

    try:
        library = TaskLibrary.default().extended(*args.tasks) if args.tasks else None
    except TaskLanguageError as exc:
        print(f"collabtask sim: error: --tasks: {exc}", file=sys.stderr)
        return 2
    try:
        scenario = load_scenario(args.scenario, library=library)
        origin = args.origin or scenario_origin(scenario)
        if args.export_plan is not None and origin is None:
            print(f"collabtask sim: error: {NO_ORIGIN}", file=sys.stderr)
            return 2
        sim = simulation(scenario, args.seed, library=library, log_events=True)
        report = sim.run()
    except ScenarioError as exc:
        print(f"collabtask sim: error: {exc}", file=sys.stderr)
        return 2
    if args.export_plan is not None and origin is not None:
        try:
            written = export_plan(sim, report, args.export_plan, origin)
        except OSError as exc:
            print(
                f"collabtask sim: error: --export-plan {args.export_plan}: {exc}", file=sys.stderr
            )
            return 2
        print("plan written: " + ", ".join(str(p) for p in written), file=sys.stderr)
    summary = report.summary(events=args.events)
    if scenario.origin is not None:
        o = scenario.origin
        summary["origin"] = {"lat": o.lat, "lon": o.lon, "alt": o.alt}
    if args.json:
        print(json.dumps(summary, allow_nan=False, default=_finite))
        return 0
    _print_tables(summary, events=args.events)
    return 0


def _finite(value: Any) -> Any:  # pragma: no cover - msgspec builtins are JSON-ready
    return str(value)


def _print_tables(summary: dict[str, Any], *, events: bool) -> None:
    from rich.table import Table

    console = table_console()
    console.width = max(console.width, 100)  # keep headers whole when piped
    tasks = summary["tasks"]
    speedup = summary["speedup"]
    console.print(
        f"[bold]{summary['scenario']}[/bold]  seed {summary['seed']}  "
        f"sim {summary['sim_time']:g} s in {summary['wall_time']:.3f} s wall"
        + (f"  ({speedup:,.0f}x real time)" if speedup else "")
    )
    if "origin" in summary:
        o = summary["origin"]
        console.print(
            f"origin {format_geo(GeoPoint(o['lat'], o['lon'], o['alt']))}: "
            "positions are metres east and north of it"
        )

    t = Table(title="Tasks (executable)")
    for col in ("injected", "completed", "lost", "given_up", "duplicated", "retracted"):
        t.add_column(col, justify="right")
    t.add_row(
        *(
            str(tasks[c])
            for c in ("injected", "completed", "lost", "given_up", "duplicated", "retracted")
        )
    )
    console.print(t)

    m = Table(title="Messages")
    m.add_column("type")
    m.add_column("count", justify="right")
    m.add_column("bytes", justify="right")
    for kind, count in summary["messages"].items():
        m.add_row(kind, str(count), str(summary["bytes"].get(kind, 0)))
    m.add_row(
        "[bold]total[/bold]",
        str(sum(summary["messages"].values())),
        str(sum(summary["bytes"].values())),
    )
    console.print(m)
    c = summary["copies"]
    console.print(
        "copies: " + ", ".join(f"{k} {v}" for k, v in c.items()),
    )

    if summary["arrivals"]:
        a = Table(title="Executions")
        cols = ("task", "vehicle", "assigned time", "time", "assigned bearing", "bearing")
        for col in cols:
            a.add_column(col, justify="right" if col != "task" else "left")
        for r in summary["arrivals"]:
            a.add_row(
                r["task"],
                r["vehicle"],
                _num(r["assigned_time"]),
                _num(r["actual_time"]),
                _bearing(r["assigned_bearing"]),
                _bearing(r["actual_bearing"]),
            )
        console.print(a)
        console.print(
            "bearings: true, clockwise from north (JSON *_heading: the paper's, CCW from east)"
        )
    lost = [
        (rec["label"], part)
        for rec in summary["composites"]
        for part in rec["parts"]
        if part not in rec["executed"] and rec["retracted_at"] is None
    ]
    if lost:
        console.print("[red]lost:[/red] " + ", ".join(f"{part} ({label})" for label, part in lost))
    else:
        console.print("[green]no task lost[/green]")
    coupling = summary["coupling"]
    broken = [(rec["label"], v) for rec in summary["composites"] for v in rec["violations"]]
    for label, v in broken:
        why = f" (unavoidable: {v['unavoidable']})" if v["unavoidable"] else ""
        console.print(f"[red]coupling broken:[/red] {label}: {v['detail']}{why}")
    if coupling["checked"] and not broken:
        console.print(f"[green]coupling kept[/green] in {coupling['checked']} composite(s)")
    if summary["node_stats"]:
        console.print(
            "node stats: " + ", ".join(f"{k} {v}" for k, v in summary["node_stats"].items())
        )
    if events:
        e = Table(title="Event log")
        for col in ("time", "node", "what", "task", "detail"):
            e.add_column(col)
        for time, node, what, task, detail in summary.get("events", []):
            e.add_row(f"{time:.3f}", node, what, task, detail)
        console.print(e)


def _num(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f}"


def _bearing(v: float | None) -> str:
    return "-" if v is None else format_bearing(v)
