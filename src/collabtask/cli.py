"""The ``collabtask`` command line.

Each subcommand lives in the package that owns it, as a module exposing
``configure(parser)`` (add arguments) and ``run(args) -> int`` (exit code).
This file only routes; it decides nothing.  Modules import their heavy
dependencies inside ``run`` so that ``collabtask --help`` stays fast.

What every command shares is here: ``--version``; every ``--help`` shows the
defaults; an error is one line (``collabtask CMD: error: ...``, exit 2 for
usage, 1 at run time), never a traceback unless ``--debug``; output into a
closed pipe (``collabtask demo --json | head``) ends quietly.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys
from collections.abc import Sequence
from types import ModuleType
from typing import Any, NoReturn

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
    "ros2": ("collabtask.ros2.cli", "bridge a live team to a ROS 2 graph and Open-RMF"),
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


class _Formatter(argparse.HelpFormatter):
    """Shows an option's default unless its help already says it."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        default = action.default
        if (
            "default" in text.lower()
            or default in (None, False, argparse.SUPPRESS)
            or not action.option_strings
            or (isinstance(default, list | tuple) and not default)
        ):
            return action.help
        return f"{text} (default: %(default)s)"


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("collabtask")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        return "unknown (not installed)"


class _Parser(argparse.ArgumentParser):
    """A usage mistake is one line that names it and where to look (exit 2), not the
    usage block (``--help`` shows that)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        # ``--at -100,0`` is a value, as ``--at -100`` is: argparse takes only plain
        # numbers for negative values and read "-100,0" as an unknown option.
        self._negative_number_matcher = re.compile(r"^-\.?\d[\d.,eE+-]*$")

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (--help lists the options)\n")


def _add_group(
    sub: argparse._SubParsersAction[_Parser],
    table: dict[str, tuple[str, str]],
) -> None:
    for name, (module, help_text) in table.items():
        mod = _load(module)
        if mod is None:
            continue
        p = sub.add_parser(name, help=help_text, description=help_text, formatter_class=_Formatter)
        mod.configure(p)
        p.set_defaults(_run=mod.run)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="collabtask",
        description="Collaborative tasking of tightly constrained multi-robot missions.",
        formatter_class=_Formatter,
    )
    parser.add_argument("--version", action="version", version=f"collabtask {_version()}")
    parser.add_argument(
        "--debug", action="store_true", help="show the traceback of an unexpected error"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    _add_group(sub, COMMANDS)
    plot = sub.add_parser("plot", help="write figures", description="write figures")
    _add_group(plot.add_subparsers(dest="plot", metavar="FIGURE", required=True), PLOTS)
    bench = sub.add_parser("bench", help="run a benchmark and print figures")
    _add_group(bench.add_subparsers(dest="bench", metavar="BENCHMARK", required=True), BENCHES)
    return parser


def _innermost(
    parser: argparse.ArgumentParser, args: argparse.Namespace
) -> argparse.ArgumentParser:
    """The (sub)command parser that ``args`` were parsed by, the deepest one chosen."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            chosen = getattr(args, action.dest, None)
            if isinstance(chosen, str) and chosen in action.choices:
                return _innermost(action.choices[chosen], args)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:  # said by the command they were given to, not by `collabtask`
        _innermost(parser, args).error(f"unrecognized arguments: {' '.join(extra)}")
    run = getattr(args, "_run", None)
    if run is None:
        parser.print_help()
        return 2
    name = " ".join(str(v) for k in ("command", "plot", "bench") if (v := getattr(args, k, None)))
    try:
        code: int = run(args)
        sys.stdout.flush()
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (``| head``): nothing left to say, and nothing to say it to.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141  # as a shell reports a process ended by SIGPIPE
    except Exception as exc:
        if args.debug:
            raise
        print(
            f"collabtask {name}: error: {type(exc).__name__}: {exc} "
            "(an unexpected error: --debug shows where; please report it)",
            file=sys.stderr,
        )
        return 1
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
