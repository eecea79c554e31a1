"""``collabtask console``: serve the web operator console.

``collabtask console --scenario examples/three-phase.toml`` runs the scenario
in real time (pause and speed from the page) and serves the console on
http://127.0.0.1:8765/.  ``--transport udp|zenoh`` binds to a live team
instead, authenticated like ``collabtask node`` (``--identity``/``--roster``,
or an explicit ``--insecure``).  The console listens on loopback unless ``--host`` says otherwise:
it accepts task injections from anyone who can reach it.

The map is geographic: ``--origin LAT,LON[,ALT]`` places local (0, 0) when
the scenario or team declares no origin, ``--area`` bounds where targets may
go, ``--tiles URL`` draws a tile source instead of the offline grid, and
``--overlay FILE`` draws GeoJSON (a fire perimeter...).
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING, Any

from collabtask import argtypes
from collabtask.argtypes import geo_point, seed

if TYPE_CHECKING:
    from collabtask.protocol import Authenticator

__all__ = ["DEFAULT_PORT", "configure", "run"]

DEFAULT_PORT = 8765


def _speed(text: str) -> float:
    try:
        speed = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not 0.1 <= speed <= 50:
        raise argparse.ArgumentTypeError(f"speed must be between 0.1 and 50, got {text}")
    return speed


def configure(parser: argparse.ArgumentParser) -> None:
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--scenario", metavar="FILE", help="run this scenario file in real time")
    src.add_argument(
        "--transport", choices=("udp", "zenoh"), help="bind to a live team over this transport"
    )
    parser.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (default 127.0.0.1; anything else exposes task injection)",
    )
    parser.add_argument(
        "--port",
        type=argtypes.port_or_any,
        default=DEFAULT_PORT,
        help=f"port (default {DEFAULT_PORT}; 0: any)",
    )
    parser.add_argument(
        "--id", help="the console's node id (default: the --identity file's, else console)"
    )
    parser.add_argument("--seed", type=seed, default=None, help="simulation seed")
    parser.add_argument(
        "--speed", type=_speed, default=1.0, help="mission seconds per wall second (default 1)"
    )
    parser.add_argument("--paused", action="store_true", help="start the simulation paused")
    _configure_map(parser)
    _configure_live(parser)


def _tiles(text: str) -> str:
    if not all(k in text for k in ("{z}", "{x}", "{y}")):
        raise argparse.ArgumentTypeError(
            f"expected a tile URL template with {{z}}, {{x}} and {{y}}, got {text!r}"
        )
    return text


def _configure_map(parser: argparse.ArgumentParser) -> None:
    from ._map import DEFAULT_ORIGIN

    g = parser.add_argument_group("map")
    g.add_argument(
        "--origin",
        type=geo_point,
        metavar="LAT,LON[,ALT]",
        help="a live team's declared origin (as its nodes' --origin: the team then sends "
        "WGS84 targets); with --scenario, where to draw local (0, 0) when the scenario "
        f"declares none (default {DEFAULT_ORIGIN.lat:g},{DEFAULT_ORIGIN.lon:g}, drawn as "
        "such). Write --origin=-33.9,151.2 when the latitude is negative",
    )
    g.add_argument(
        "--area",
        metavar="S,W,N,E|FILE",
        help="operating area: degrees SOUTH,WEST,NORTH,EAST or a GeoJSON polygon file "
        "(default: the team's NodeConfig.area); targets outside are refused",
    )
    g.add_argument(
        "--tiles",
        type=_tiles,
        metavar="URL",
        help="tile URL template, e.g. https://tile.openstreetmap.org/{z}/{x}/{y}.png "
        "(default: an offline grid drawn by the page, no network)",
    )
    g.add_argument("--tiles-attribution", default="", help="credit shown for --tiles")
    g.add_argument(
        "--overlay", action="append", metavar="FILE", help="draw this GeoJSON file (repeatable)"
    )


def _map_options(args: argparse.Namespace, binding: Any) -> Any:
    """The page's map from the options; ``ValueError`` names a bad file or value."""
    import json
    from pathlib import Path

    from collabtask.geo import Frame

    from ._app import MapOptions
    from ._map import DEFAULT_ORIGIN, area_from_text

    origin = getattr(binding, "origin", None) or args.origin or DEFAULT_ORIGIN
    area: list[tuple[float, float]] = []
    if args.area:
        path = Path(args.area)
        if path.is_file():
            try:
                text = path.read_text()
            except (OSError, UnicodeDecodeError) as exc:
                raise ValueError(f"--area: cannot read {path}: {exc}") from None
            area = area_from_text(text, str(path), Frame(origin))
        else:
            area = area_from_text(args.area, "--area", Frame(origin))
    overlays = []
    for name in args.overlay or ():
        try:
            overlays.append((Path(name).name, json.loads(Path(name).read_text())))
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise ValueError(f"--overlay {name}: {exc}") from None
    return MapOptions(
        origin=args.origin,
        area=area,
        tiles=args.tiles or "",
        attribution=args.tiles_attribution,
        overlays=overlays,
    )


def _configure_live(parser: argparse.ArgumentParser) -> None:
    """A live team's network, named as ``collabtask node``'s options (``--port`` is the web
    server's here, so the multicast port is ``--udp-port``)."""
    from collabtask.net import DEFAULT_GROUP, add_security_args
    from collabtask.net import DEFAULT_PORT as UDP_PORT

    g = parser.add_argument_group("live team (with --transport)")
    g.add_argument("--group", default=DEFAULT_GROUP, help=f"udp multicast group ({DEFAULT_GROUP})")
    g.add_argument(
        "--udp-port", type=argtypes.port, default=UDP_PORT, help=f"udp port (default {UDP_PORT})"
    )
    g.add_argument(
        "--interface", default="127.0.0.1", help="udp: IPv4 address of the interface (127.0.0.1)"
    )
    g.add_argument("--ttl", default="1", help="udp multicast TTL (default 1)")
    g.add_argument("--team", default="default", help="zenoh key namespace collabtask/<team>/**")
    g.add_argument("--zenoh-mode", choices=("peer", "client"), default="peer")
    g.add_argument("--listen", action="append", metavar="ENDPOINT", help="zenoh listen endpoint")
    g.add_argument(
        "--connect", action="append", metavar="ENDPOINT", help="zenoh peer/router to connect to"
    )
    g.add_argument("--scout", metavar="IFACE", help="zenoh multicast scouting interface")
    g.add_argument("--epoch", help="the team's epoch, a UNIX time (default: now)")
    add_security_args(
        g,
        member="the console",
        insecure_help="live team without authentication: send unsigned, accept anything",
    )


def _live_options(args: argparse.Namespace) -> dict[str, Any]:
    return {
        "group": args.group,
        "port": args.udp_port,
        "interface": args.interface,
        "ttl": args.ttl,
        "team": args.team,
        "zenoh_mode": args.zenoh_mode,
        "listen": args.listen,
        "connect": args.connect,
        "scout": args.scout,
        "epoch": args.epoch,
    }


def _live_identity(args: argparse.Namespace, prog: str) -> tuple[str, Authenticator | None]:
    """The console's node id and authenticator for a live team (secure by default).

    Raises ``ValueError`` (``collabtask.net.UsageError``) with one line that
    says how to get keys or to pass ``--insecure``.
    """
    from collabtask.net import authenticator_from_args, identity_id

    from ._binding import DEFAULT_CONSOLE_ID

    console_id: str = args.id or DEFAULT_CONSOLE_ID
    if args.id is None and args.identity is not None and not args.insecure:
        console_id = identity_id(args.identity)
    return console_id, authenticator_from_args(args, console_id, prog)


def run(args: argparse.Namespace) -> int:
    from collabtask.sim import ScenarioError, load_scenario

    from ._app import create_app
    from ._binding import DEFAULT_CONSOLE_ID, Binding, ConsoleError, SimBinding
    from ._live import open_live_binding

    prog = "collabtask console"
    try:
        binding: Binding
        if args.scenario is not None:
            scenario = load_scenario(args.scenario)
            binding = SimBinding(
                scenario,
                seed=args.seed,
                console_id=args.id or DEFAULT_CONSOLE_ID,
                speed=args.speed,
                paused=args.paused,
                source=args.scenario,
            )
        else:
            from collabtask.protocol import NodeConfig

            console_id, authenticator = _live_identity(args, prog)
            binding = open_live_binding(
                args.transport,
                console_id=console_id,
                authenticator=authenticator,
                # Declared like every member's (docs/geography.md): the team's origin.
                config=NodeConfig(can_lead=False, origin=args.origin),
                **_live_options(args),
            )
        options = _map_options(args, binding)
    except (ScenarioError, ConsoleError, ValueError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2

    import socket

    import uvicorn

    # Bind before saying where it serves: a port already taken is one line, exit 1,
    # not a "serving on" line followed by uvicorn's error (and --port 0 prints the
    # port it got).
    try:
        sock = socket.create_server((args.host, args.port))
    except OSError as exc:
        why = exc.strerror or str(exc)
        print(f"{prog}: error: cannot listen on {args.host}:{args.port}: {why}", file=sys.stderr)
        return 1
    app = create_app(binding, options=options)
    port = sock.getsockname()[1]
    print(f"{prog}: {binding.title} on http://{args.host}:{port}/", file=sys.stderr)
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning"))
    server.run(sockets=[sock])
    return 0
