"""``collabtask node``: one vehicle, its own process, on a real network.

The vehicle's body is a :mod:`collabtask.execution` executor (flying its
kind's kinematics, :class:`~collabtask.execution.FlightExecutor`, or
:data:`collabtask.execution.EXECUTORS` by kind, else
:class:`~collabtask.execution.StaticExecutor`) driven on the wall clock, so a
team of processes flies the demo on one machine.  SIGINT and
SIGTERM stop it cleanly (last snapshot saved, sockets closed).
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import secrets
import signal
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from collabtask.geo import GeoPoint

__all__ = ["configure", "run", "stats_line"]

PROG = "collabtask node"


def configure(p: argparse.ArgumentParser) -> None:
    from ._mavlink_cli import add_mavlink_args
    from ._options import add_node_config_args, add_security_args, add_transport_args

    p.add_argument("--id", required=True, help="node id (unique in the team)")
    p.add_argument(
        "--kind", default="ucav", help="vehicle kind (packaged kinds or 'simple'; default ucav)"
    )
    p.add_argument(
        "--at",
        required=True,
        metavar="X,Y,HEADING | geo:LAT,LON[,ALT]",
        help="start pose: metres, metres and the paper's heading (degrees counter-clockwise "
        "from east); or, with --origin, a WGS84 position and --bearing",
    )
    p.add_argument(
        "--bearing",
        metavar="DEGREES",
        help="with --at geo:...: the start heading as a true bearing (clockwise from north)",
    )
    p.add_argument("--speed", help="cruise speed override (m/s)")
    p.add_argument(
        "--executor",
        choices=("auto", "flight", "static", "mavlink"),
        default="auto",
        help="flight: fly the kind's kinematics in real time; static: perform at the "
        "assigned time; mavlink: an autopilot flies it (--mavlink URL, docs/autopilot.md); "
        "auto (default): flight when available for the kind",
    )
    p.add_argument("--journal", metavar="PATH", help="SQLite journal: resume duties after a crash")
    p.add_argument(
        "--telemetry",
        default="2",
        metavar="SECONDS",
        help="broadcast position, heading, speed and fuel this often, for consoles "
        "(default 2; 0 turns it off)",
    )
    p.add_argument(
        "--stats-every",
        default="60",
        metavar="SECONDS",
        help="log the node's counters (received, sent, dropped and refused by reason) this "
        "often and once on exit (default 60; 0: only on exit)",
    )
    p.add_argument("-v", "--verbose", action="count", default=0)
    p.add_argument("-q", "--quiet", action="store_true")
    add_transport_args(p)
    add_security_args(p)
    add_node_config_args(p)
    add_mavlink_args(p)


def run(args: argparse.Namespace) -> int:
    from ._journal import JournalError
    from ._options import UsageError, fail
    from ._transport import TransportError

    try:
        return asyncio.run(_main(args))
    except (UsageError, JournalError, TransportError) as exc:
        return fail(PROG, exc)
    except KeyboardInterrupt:  # pragma: no cover - signal before the handler was installed
        return 130


def stats_line(node_id: str, stats: Mapping[str, int]) -> str:
    """One compact line of a node's counters: ``v1: stats recv.Bid=3 reject.unsigned=2``.

    Reasons sorted, zero counters left out, so that a ``grep`` of the log
    shows at once why datagrams were dropped or refused (docs/net.md).
    """
    items = " ".join(f"{k}={v}" for k, v in sorted(stats.items()) if v)
    return f"{node_id}: stats {items or '(none)'}"


async def _report_stats(node: Any, every: float) -> None:
    """Log :func:`stats_line` every ``every`` seconds until cancelled."""
    log = logging.getLogger("collabtask.net")
    while True:
        await asyncio.sleep(every)
        log.info("%s", stats_line(node.id, node.stats))


def _executor_factory(choice: str, vehicle: Any, args: argparse.Namespace | None = None) -> Any:
    """The body of ``--executor``: ``flight`` and ``auto`` fly a packaged kind's
    kinematics, ``static`` (and ``auto`` for kind ``"simple"``) performs by fiat,
    ``mavlink`` drives the autopilot at ``--mavlink``."""
    from collabtask.execution import SIMPLE_KIND, FlightExecutor, StaticExecutor, executor_factory

    from ._options import UsageError

    if choice == "mavlink":
        from ._mavlink_cli import mavlink_executor_factory

        assert args is not None
        if vehicle.kind == SIMPLE_KIND:
            raise UsageError(
                "--executor mavlink: needs a packaged --kind (fixed-wing, rotorcraft...)"
            )
        from ._options import parse_origin

        origin = parse_origin(args.origin)
        if origin is None:
            raise UsageError("--executor mavlink: needs --origin LAT,LON[,ALT] (the team's origin)")
        return mavlink_executor_factory(args, origin)
    if choice == "static":
        return StaticExecutor
    if vehicle.kind != SIMPLE_KIND:
        return FlightExecutor
    if choice == "flight":
        raise UsageError(f"--executor flight: not available for kind {vehicle.kind!r}")
    return executor_factory(vehicle)  # a body registered for "simple", else the static one


async def _main(args: argparse.Namespace) -> int:
    from collabtask.execution import Vehicle, known_kinds
    from collabtask.protocol import Node

    from ._journal import Journal
    from ._options import (
        UsageError,
        authenticator_from_args,
        node_config,
        node_rng,
        parse_epoch,
        parse_floats,
        parse_origin,
        parse_pose,
        setup_logging,
        transport_from_args,
    )
    from ._runtime import MissionClock, NodeRuntime, RealTimeHost

    node_id: str = args.id
    if not node_id or len(node_id) > 64:
        raise UsageError(f"--id: expected 1..64 characters, got {node_id!r}")
    at, geo_at = parse_pose(args.at, args.bearing, parse_origin(args.origin))
    kinds = known_kinds()
    if args.kind not in kinds:
        raise UsageError(
            f"--kind: unknown vehicle kind {args.kind!r} (known: {', '.join(sorted(kinds))})"
        )
    speed = None
    if args.speed is not None:
        speed = parse_floats(args.speed, 1, "--speed", "SPEED")[0]
        if speed <= 0:
            raise UsageError(f"--speed: expected a number > 0, got {args.speed!r}")
    telemetry = parse_floats(args.telemetry, 1, "--telemetry", "SECONDS")[0]
    if telemetry < 0:
        raise UsageError(f"--telemetry: expected a number >= 0, got {args.telemetry!r}")
    stats_every = parse_floats(args.stats_every, 1, "--stats-every", "SECONDS")[0]
    if stats_every < 0:
        raise UsageError(f"--stats-every: expected a number >= 0, got {args.stats_every!r}")
    config = node_config(args, t_telemetry=telemetry or None)
    rng = node_rng(args)
    epoch = parse_epoch(args)
    transport = transport_from_args(args, node_id)
    authenticator = authenticator_from_args(args, node_id, PROG)
    setup_logging(node_id, -1 if args.quiet else args.verbose)

    journal = None
    if args.journal is not None:
        journal = Journal.open(Path(args.journal), node_id)
        saved = journal.meta("epoch")
        if epoch is None and saved is not None:
            epoch = float(saved)
    clock = MissionClock(epoch)
    if journal is not None:
        journal.set_meta("epoch", repr(clock.epoch))
        journal.set_meta("kind", args.kind)

    vehicle = Vehicle(id=node_id, kind=args.kind, at=(at[0], at[1], at[2]), speed=speed)
    factory = _executor_factory(args.executor, vehicle, args)
    host = RealTimeHost(clock, node_id)
    # The executor's bidder is the node's cost estimator: build the executor first.
    try:
        executor = factory(vehicle, host)
    except (RuntimeError, ValueError) as exc:  # no pymavlink, a bad --mavlink or option
        raise UsageError(str(exc)) from None
    node = Node(
        node_id,
        config,
        bidder=executor.bidder,
        rng=rng,
        authenticator=authenticator,
        secret=secrets.token_bytes(32),  # unguessable even with --seed
    )
    body_stats = getattr(executor, "stats", None)
    if body_stats is not None:
        # The body's counters (MAVLink NACKs, give-backs) join the node's stats line.
        body_stats.update(node.stats)
        node.stats = body_stats
    runtime = NodeRuntime(
        node,
        transport,
        clock,
        executor=executor,
        host=host,
        journal=journal,
        fix=executor.fix,
    )

    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    log = logging.getLogger("collabtask.net")
    reporter: asyncio.Task[None] | None = None
    try:
        await runtime.start()

        log.info(
            "%s: %s at %s, transport %s, mission t=%.2f, %s",
            node_id,
            args.kind,
            _pose_text(at, geo_at, config.origin),
            args.transport,
            clock.now(),
            "insecure" if authenticator is None else "authenticated",
        )
        if stats_every > 0:
            reporter = asyncio.create_task(_report_stats(node, stats_every))
        await stop.wait()
    finally:
        if reporter is not None:
            reporter.cancel()
        await runtime.close()
        log.info("%s", stats_line(node.id, node.stats))
    print(f"{node_id}: stopped", file=sys.stderr)
    return 0


def _pose_text(
    at: tuple[float, float, float], geo: GeoPoint | None, origin: GeoPoint | None
) -> str:
    """The start pose as its operator reads it: WGS84 and a true bearing when there is an
    origin, plane metres otherwise; the paper's heading is named where it is shown."""
    from collabtask.geo import Frame, format_bearing, format_geo, true_bearing

    x, y, h = at
    metres = f"{round(x) + 0.0:.0f}, {round(y) + 0.0:.0f}"  # whole metres, never "-0"
    if origin is None:
        return f"({metres}) heading {format_bearing(true_bearing(h))} (paper {h:.0f}°)"
    frame = Frame(origin)
    point = geo if geo is not None else frame.from_plane(x, y)
    bearing = format_bearing(frame.bearing_at(x, y, h))
    return f"{format_geo(point)} ({metres} m) bearing {bearing}"
