"""``collabtask ros2``: a team member without a bid that a ROS 2 graph (and Open-RMF) can see and task.

``collabtask ros2 --origin=45.5,7.2 --identity ros2.key --roster roster.toml``
joins the team over UDP multicast (``--transport zenoh`` for Zenoh) like the
console's live mode, and the ROS 2 graph of ``--ros-domain-id`` (default
``ROS_DOMAIN_ID``, else 0) through Cyclone DDS; no ROS installation is
needed (``pip install collabtask[ros2]``).  SIGINT and SIGTERM stop it
cleanly.  Topics, types, frames, QoS and the RMF mapping: docs/ros2.md.
"""

from __future__ import annotations

import argparse
import json
import secrets
import sys
from pathlib import Path
from typing import Any

from collabtask.argtypes import positive

__all__ = ["configure", "run"]


def _category(text: str) -> tuple[str, str]:
    name, sep, template = text.partition("=")
    if not sep or not name or not template:
        raise argparse.ArgumentTypeError(f"expected CATEGORY=TEMPLATE, got {text!r}")
    return name, template


def configure(parser: argparse.ArgumentParser) -> None:
    from collabtask.net import add_node_config_args, add_security_args, add_transport_args

    parser.add_argument(
        "--id", help="the bridge's node id (default: the --identity file's, else ros2)"
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging")
    add_transport_args(parser)
    add_node_config_args(parser)
    add_security_args(
        parser,
        member="the bridge",
        insecure_help="join the team without authentication: send unsigned, accept anything",
    )
    g = parser.add_argument_group("ROS 2 graph")
    g.add_argument(
        "--ros-domain-id", type=int, help="ROS 2 domain id 0..232 (default: ROS_DOMAIN_ID, else 0)"
    )
    g.add_argument(
        "--ros-discovery",
        choices=("localhost", "subnet"),
        help="discovery range (default: ROS_AUTOMATIC_DISCOVERY_RANGE, else subnet)",
    )
    g.add_argument(
        "--frame", default="collabtask_enu", help="name of the ENU frame about the team origin"
    )
    g.add_argument(
        "--state-period", type=positive, default=1.0, help="seconds between team states (default 1)"
    )
    g.add_argument(
        "--area",
        metavar="S,W,N,E|FILE",
        help="operating area: degrees SOUTH,WEST,NORTH,EAST or a GeoJSON polygon file "
        "(default: the team's NodeConfig.area); targets outside are refused",
    )
    r = parser.add_argument_group("Open-RMF")
    r.add_argument("--fleet", default="collabtask", help="the fleet name RMF knows the team by")
    r.add_argument(
        "--rmf-category",
        action="append",
        type=_category,
        metavar="CATEGORY=TEMPLATE",
        help="map an RMF task category to a template (repeatable; patrol=survey is built in)",
    )
    r.add_argument(
        "--rmf-places",
        metavar="FILE",
        help='JSON object of RMF place names -> "geo:LAT,LON" (or [lat, lon])',
    )


def _places(path: str | None) -> dict[str, Any]:
    from collabtask.geo import GeoPoint, parse_geo

    if path is None:
        return {}
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ValueError(f"--rmf-places {path}: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(f"--rmf-places {path}: expected a JSON object of name -> place")
    out: dict[str, GeoPoint] = {}
    for name, v in data.items():
        try:
            geo = parse_geo(v) if isinstance(v, str) else GeoPoint(*(float(x) for x in v))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"--rmf-places {path}: {name}: {exc}") from None
        if geo is None:
            raise ValueError(f'--rmf-places {path}: {name}: expected "geo:LAT,LON", got {v!r}')
        out[name] = geo
    return out


def run(args: argparse.Namespace) -> int:
    import asyncio
    import contextlib
    import random
    import signal

    from collabtask.net import (
        MissionClock,
        UsageError,
        authenticator_from_args,
        identity_id,
        node_config,
        node_rng,
        parse_epoch,
        setup_logging,
        transport_from_args,
    )

    prog = "collabtask ros2"
    try:
        from ._bridge import Bridge
        from ._dds import Graph, GraphConfig
        from ._rmf import DEFAULT_CATEGORIES
    except ModuleNotFoundError as exc:
        print(
            f"{prog}: error: {exc.name} is not installed: pip install 'collabtask[ros2]'",
            file=sys.stderr,
        )
        return 2
    from collabtask.console import LiveBinding, MapOptions, area_from_text
    from collabtask.geo import Frame
    from collabtask.protocol import Node
    from collabtask.tasks import TaskLibrary

    try:
        node_id: str = args.id or "ros2"
        if args.id is None and args.identity is not None and not args.insecure:
            node_id = identity_id(args.identity)
        authenticator = authenticator_from_args(args, node_id, prog)
        config = node_config(args, can_lead=False)
        env = GraphConfig.from_environment()
        graph_config = GraphConfig(
            env.domain_id if args.ros_domain_id is None else args.ros_domain_id,
            args.ros_discovery or env.discovery,
        )
        area: list[tuple[float, float]] = []
        if args.area:
            if config.origin is None:
                raise UsageError("--area: needs the team's --origin")
            p = Path(args.area)
            text = p.read_text() if p.is_file() else args.area
            area = area_from_text(text, str(p) if p.is_file() else "--area", Frame(config.origin))
        categories = {**DEFAULT_CATEGORIES, **dict(args.rmf_category or [])}
        library = TaskLibrary.default()
        for cat, template in categories.items():
            if template not in library:
                raise UsageError(f"--rmf-category {cat}={template}: unknown template {template!r}")
        places = _places(args.rmf_places)
        transport = transport_from_args(args, node_id)
        clock = MissionClock(parse_epoch(args))
    except (ValueError, OSError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    setup_logging(node_id, args.verbose)
    rng: random.Random = node_rng(args)
    node = Node(
        node_id,
        config,
        library=library,
        rng=rng,
        authenticator=authenticator,
        secret=secrets.token_bytes(32),
    )
    title = f"ros2 bridge, {args.transport}"
    binding = LiveBinding(node, transport, clock, library=library, title=title)
    try:
        graph = Graph(graph_config)
    except Exception as exc:  # the DDS library's own errors name no common base
        print(
            f"{prog}: error: cannot join ROS 2 domain {graph_config.domain_id}: {exc}",
            file=sys.stderr,
        )
        return 1
    bridge = Bridge(
        binding,
        graph,
        options=MapOptions(origin=config.origin, area=area),
        frame_id=args.frame,
        fleet=args.fleet,
        categories=categories,
        places=places,
        state_period=args.state_period,
    )
    from collabtask.console import ConsoleError

    async def serve() -> None:
        # SIGINT and SIGTERM stop it cleanly: the team's socket closed, the DDS entities gone.
        task = asyncio.ensure_future(bridge.run())
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, task.cancel)
        with contextlib.suppress(asyncio.CancelledError):
            await task

    try:
        asyncio.run(serve())
    except ConsoleError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 1
    return 0
