"""The ``collabtask`` command line.

Each subcommand lives in the package that owns it, as a module exposing
``configure(parser)`` (add arguments) and ``run(args) -> int`` (exit code).
This file only routes; it decides nothing.  Modules import their heavy
dependencies inside ``run`` so that ``collabtask --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from types import ModuleType

__all__ = ["main"]

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("collabtask.sim.demo", "fly the paper's three-phase mission and print what happened"),
    "sim": ("collabtask.sim.cli", "run a scenario file in the deterministic simulator"),
    "soak": ("collabtask.sim.soak", "run many random fault schedules and count lost tasks"),
    "node": ("collabtask.net.node_cli", "run one vehicle node on a real network"),
    "inject": ("collabtask.net.inject_cli", "inject a task into a live team and exit"),
    "team": ("collabtask.net.team_cli", "start a local team of vehicle processes"),
    "router": ("collabtask.net.router_cli", "route a Zenoh team across networks"),
    "console": ("collabtask.console.cli", "serve the web operator console"),
    "keys": ("collabtask.net.keys_cli", "generate identity keys and rosters"),
}

PLOTS: dict[str, tuple[str, str]] = {
    "costs": ("collabtask.plots.costs", "cost surfaces in the style of the paper's Figures 4-6"),
}

BENCHES: dict[str, tuple[str, str]] = {
    "sim": ("collabtask.bench.sim", "simulator speed-up over real time by team size"),
    "costs": ("collabtask.bench.costs", "cost-function computation time and encoding sizes"),
    "assign": ("collabtask.bench.assign", "assigner solve time and cost by solver"),
    "net": ("collabtask.bench.net", "injection-to-award latency and node throughput on loopback"),
    "cbba": ("collabtask.bench.cbba", "collabtask on CBBA's own instances, beside CBBA's results"),
}


def _load(module: str) -> ModuleType | None:
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        # Only a missing command module is tolerated (a package not installed,
        # e.g. an optional extra); a broken import inside it must surface.
        if exc.name is not None and module.startswith(exc.name):
            return None
        raise


def _add_group(
    sub: argparse._SubParsersAction[argparse.ArgumentParser],
    table: dict[str, tuple[str, str]],
) -> None:
    for name, (module, help_text) in table.items():
        mod = _load(module)
        if mod is None:
            continue
        p = sub.add_parser(name, help=help_text, description=help_text)
        mod.configure(p)
        p.set_defaults(_run=mod.run)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="collabtask",
        description="Collaborative tasking of tightly constrained multi-robot missions.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    _add_group(sub, COMMANDS)
    plot = sub.add_parser("plot", help="write figures", description="write figures")
    _add_group(plot.add_subparsers(dest="plot", metavar="FIGURE", required=True), PLOTS)
    bench = sub.add_parser("bench", help="run a benchmark and print figures")
    _add_group(bench.add_subparsers(dest="bench", metavar="BENCHMARK", required=True), BENCHES)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    run = getattr(args, "_run", None)
    if run is None:
        parser.print_help()
        return 2
    try:
        code: int = run(args)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
