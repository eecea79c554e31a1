"""Command-line options shared by ``collabtask node``, ``inject``, ``team`` and ``bench net``.

Real-network commands authenticate by default (docs/security.md, "Secure by
default"): :func:`authenticate` wants ``--identity`` and ``--roster``, or an
explicit ``--insecure``, which it announces with one warning line.

Values are parsed in ``run`` (not by argparse ``type=``) so that a bad value
gives exactly one line, ``collabtask node: error: --at: ...``, and exit 2.

Positions (docs/geography.md): ``--origin LAT,LON[,ALT]`` declares the
team's origin; ``--at`` takes plane metres ``X,Y`` (a vehicle's
``X,Y,HEADING``, the paper's heading) or, with an origin, the geographic
form ``geo:LAT,LON[,ALT]`` (a vehicle's with ``--bearing``, its true
heading).  The prefix, not the size of the numbers, tells them apart.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import random
import sys
from collections.abc import Sequence

from collabtask import argtypes
from collabtask.argtypes import geo_point
from collabtask.geo import Frame, GeoPoint, parse_geo
from collabtask.protocol import (
    SIGNATURE_BYTES,
    Authenticator,
    GridTooLarge,
    NodeConfig,
    check_grid,
)
from collabtask.tasks import GridSpec, TaskLanguageError, TaskLibrary

from ._transport import (
    DEFAULT_GROUP,
    DEFAULT_PORT,
    Transport,
    TransportError,
    TransportUnavailable,
    UdpConfig,
    UdpMulticast,
    ZenohConfig,
    ZenohTransport,
    endpoints,
)

__all__ = [
    "INSECURE_WARNING",
    "UsageError",
    "add_node_config_args",
    "add_origin_arg",
    "add_security_args",
    "add_transport_args",
    "authenticate",
    "authenticator_from_args",
    "fail",
    "identity_id",
    "no_keys_message",
    "node_config",
    "parse_floats",
    "parse_origin",
    "parse_pose",
    "parse_target",
    "setup_logging",
    "transport_from_args",
]


class UsageError(ValueError):
    """A bad command-line value; the message names the option."""


def fail(prog: str, exc: Exception) -> int:
    """Print one error line for ``prog``; the exit code: 1 if the network refused at run
    time (:class:`TransportUnavailable`), else 2 (a usage mistake)."""
    print(f"{prog}: error: {exc}", file=sys.stderr)
    return 1 if isinstance(exc, TransportUnavailable) else 2


def parse_floats(text: str, n: int, option: str, names: str) -> tuple[float, ...]:
    """``"1,2,3"`` -> (1.0, 2.0, 3.0), exactly ``n`` finite numbers, else UsageError."""
    parts = [p.strip() for p in text.split(",")]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise UsageError(f"{option}: expected {names} (numbers), got {text!r}") from None
    if len(values) != n:
        raise UsageError(f"{option}: expected {n} numbers {names}, got {len(values)} in {text!r}")
    if not all(math.isfinite(v) for v in values):
        raise UsageError(f"{option}: numbers must be finite, got {text!r}")
    return values


def add_origin_arg(p: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """``--origin LAT,LON[,ALT]``: the team's declared origin (docs/geography.md)."""
    p.add_argument(
        "--origin",
        metavar="LAT,LON[,ALT]",
        help="the team's origin (WGS84 degrees, metres): targets travel as latitude/longitude "
        "and geo:LAT,LON positions are accepted; every node of a team declares one, or none. "
        "Write --origin=-33.9,151.2 (or geo:-33.9,151.2) when the latitude is negative",
    )


def parse_origin(text: str | None) -> GeoPoint | None:
    """``--origin``'s value (``LAT,LON[,ALT]``, a ``geo:`` prefix allowed), or None if not given."""
    if text is None:
        return None
    try:
        return geo_point(text)
    except argparse.ArgumentTypeError as exc:
        raise UsageError(f"--origin: {exc}") from None


def _geo_message(exc: ValueError, text: str, form: str) -> str:
    msg = str(exc)
    if msg.startswith(("latitude", "longitude", "altitude")):
        return f"{msg} in {text!r}"
    return f"expected {form} (degrees, degrees, metres), got {text!r}"


def _geo(text: str, option: str) -> GeoPoint | None:
    try:
        return parse_geo(text)
    except ValueError as exc:
        raise UsageError(f"{option}: {_geo_message(exc, text, 'geo:LAT,LON[,ALT]')}") from None


def _needs_origin(option: str) -> UsageError:
    return UsageError(
        f"{option}: a geo: position needs the team's origin: pass --origin LAT,LON[,ALT] "
        "(without one, positions are X,Y metres)"
    )


def parse_target(
    text: str, origin: GeoPoint | None, option: str = "--at"
) -> tuple[float, float] | GeoPoint:
    """A target: ``X,Y`` plane metres, or ``geo:LAT,LON[,ALT]`` (which needs ``origin``)."""
    point = _geo(text, option)
    if point is None:
        x, y = parse_floats(text, 2, option, "X,Y (metres) or geo:LAT,LON[,ALT]")
        return x, y
    if origin is None:
        raise _needs_origin(option)
    return point


def parse_pose(
    text: str, bearing: str | None, origin: GeoPoint | None
) -> tuple[tuple[float, float, float], GeoPoint | None]:
    """A vehicle's start pose in the plane, and its WGS84 position if given so.

    ``X,Y,HEADING`` (metres, the paper's heading: degrees counter-clockwise
    from east), or ``geo:LAT,LON[,ALT]`` with ``bearing`` (``--bearing``,
    degrees clockwise from true north), which needs ``origin``.
    """
    point = _geo(text, "--at")
    if point is None:
        if bearing is not None:
            raise UsageError(
                "--bearing goes with --at geo:LAT,LON[,ALT]; X,Y,HEADING gives its own heading"
            )
        x, y, h = parse_floats(text, 3, "--at", "X,Y,HEADING")
        return (x, y, h), None
    if origin is None:
        raise _needs_origin("--at")
    if bearing is None:
        raise UsageError("--at geo:LAT,LON[,ALT] needs --bearing DEGREES (true, from north)")
    b = parse_floats(bearing, 1, "--bearing", "DEGREES")[0]
    if not 0.0 <= b < 360.0:
        raise UsageError(
            f"--bearing: expected degrees in [0, 360) from true north, got {bearing!r}"
        )
    frame = Frame(origin)
    x, y = frame.to_plane(point)
    return (x, y, frame.grid_heading(x, y, b)), point


def add_transport_args(p: argparse.ArgumentParser) -> None:
    """Transport selection and its settings."""
    g = p.add_argument_group("network")
    g.add_argument("--transport", choices=("udp", "zenoh"), default="udp", help="default: udp")
    g.add_argument(
        "--group", default=DEFAULT_GROUP, help=f"udp multicast group (default {DEFAULT_GROUP})"
    )
    g.add_argument(
        "--port",
        type=argtypes.port,
        default=DEFAULT_PORT,
        help=f"udp port (default {DEFAULT_PORT})",
    )
    g.add_argument(
        "--interface",
        default="127.0.0.1",
        help="udp: IPv4 address of the interface to multicast on (default 127.0.0.1, loopback)",
    )
    g.add_argument("--ttl", default="1", help="udp multicast TTL (default 1: this link only)")
    g.add_argument("--team", default="default", help="zenoh key namespace collabtask/<team>/**")
    g.add_argument("--zenoh-mode", choices=("peer", "client"), default="peer")
    g.add_argument(
        "--listen",
        action="append",
        metavar="ENDPOINT",
        help="zenoh listen endpoint(s), e.g. tcp/127.0.0.1:7447",
    )
    g.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help="zenoh peer/router endpoint(s) to connect to",
    )
    g.add_argument(
        "--scout",
        metavar="IFACE",
        help="zenoh: multicast scouting on this interface (e.g. lo); default off",
    )
    g.add_argument(
        "--epoch",
        help="team epoch, a UNIX time: mission time = seconds since it (default: the journal's, else now)",
    )


def _int(text: str, option: str, lo: int, hi: int) -> int:
    try:
        v = int(text)
    except ValueError:
        raise UsageError(f"{option}: expected an integer, got {text!r}") from None
    if not lo <= v <= hi:
        raise UsageError(f"{option}: expected {lo}..{hi}, got {v}")
    return v


def parse_epoch(args: argparse.Namespace) -> float | None:
    if args.epoch is None:
        return None
    try:
        e = float(args.epoch)
    except ValueError:
        raise UsageError(f"--epoch: expected a UNIX time in seconds, got {args.epoch!r}") from None
    if not math.isfinite(e) or e < 0:
        raise UsageError(f"--epoch: expected a UNIX time in seconds, got {args.epoch!r}")
    return e


def transport_from_args(args: argparse.Namespace, node_id: str) -> Transport:
    """Build the transport the options describe (raises UsageError on a bad value)."""
    try:
        if args.transport == "udp":
            return UdpMulticast(
                UdpConfig(
                    group=args.group,
                    port=args.port,
                    interface=args.interface,
                    ttl=_int(args.ttl, "--ttl", 0, 255),
                )
            )
        return ZenohTransport(
            node_id,
            ZenohConfig(
                team=args.team,
                mode=args.zenoh_mode,
                listen=endpoints(args.listen),
                connect=endpoints(args.connect),
                scouting_interface=args.scout,
            ),
        )
    except TransportError as exc:
        raise UsageError(str(exc)) from None


def add_security_args(
    p: argparse.ArgumentParser | argparse._ArgumentGroup,
    *,
    member: str = "this node",
    insecure_help: str = (
        "run without authentication: send unsigned, accept anything (trusted networks only)"
    ),
) -> None:
    """Ed25519 message authentication, on by default (``collabtask keys`` makes the files).

    Given a parser, the options get their own group; given a group (the
    console's "live team" options), they join it.  ``member`` and
    ``insecure_help`` word the help for the command (``the console``).
    """
    g = (
        p.add_argument_group("authentication (required unless --insecure)")
        if isinstance(p, argparse.ArgumentParser)
        else p
    )
    g.add_argument("--identity", metavar="PATH", help=f"{member}'s identity key file (ID.key)")
    g.add_argument("--roster", metavar="PATH", help="the team roster (members' public keys)")
    g.add_argument("--insecure", action="store_true", help=insecure_help)


INSECURE_WARNING = "warning: --insecure: messages are neither signed nor checked"
"""Printed (after the program's name) by every command started with ``--insecure``."""


def no_keys_message(node_id: str) -> str:
    """The one-line error for a real-network command started with neither keys nor --insecure."""
    return (
        "messages are authenticated by default: pass --identity ID.key --roster roster.toml "
        f"(make them with `collabtask keys gen --id {node_id} --out keys/` and "
        "`collabtask keys roster --team NAME keys/*.pub --out roster.toml`), "
        "or --insecure to run without authentication"
    )


def identity_id(path: str) -> str:
    """The node id an identity key file belongs to (raises UsageError naming the file)."""
    from collabtask.protocol import KeyFileError, load_identity

    try:
        return load_identity(path).node_id
    except (KeyFileError, OSError) as exc:
        raise UsageError(str(exc)) from None


def authenticate(
    node_id: str, *, identity: str | None, roster: str | None, insecure: bool, prog: str
) -> Authenticator | None:
    """Secure by default: an Ed25519 authenticator from the key files, or None with ``insecure``.

    ``insecure`` prints :data:`INSECURE_WARNING` on stderr; neither keys nor
    ``insecure``, or half of the key pair, or keys that do not belong to
    ``node_id``, raise UsageError with one line that says what to do.
    """
    if insecure:
        if identity is not None or roster is not None:
            raise UsageError("--insecure contradicts --identity/--roster (choose one)")
        print(f"{prog}: {INSECURE_WARNING}", file=sys.stderr)
        return None
    if identity is None and roster is None:
        raise UsageError(no_keys_message(node_id))
    if identity is None or roster is None:
        raise UsageError("--identity and --roster go together (authenticate, or --insecure)")
    from collabtask.protocol import (
        Ed25519Authenticator,
        KeyFileError,
        RosterError,
        load_identity,
        load_roster,
    )

    try:
        ident = load_identity(identity)
        members = load_roster(roster)
    except (KeyFileError, RosterError, OSError) as exc:
        raise UsageError(str(exc)) from None
    if ident.node_id != node_id:
        raise UsageError(
            f"--identity: {identity} is the key of {ident.node_id!r}, not of {node_id!r} "
            f"(pass --id {ident.node_id}, or the key file made for {node_id!r})"
        )
    if members.members.get(node_id) != ident.public_key:
        raise UsageError(f"--roster: {roster} does not list {node_id!r} with this identity's key")
    return Ed25519Authenticator(ident, members)


def authenticator_from_args(
    args: argparse.Namespace, node_id: str, prog: str
) -> Authenticator | None:
    """:func:`authenticate` with the ``--identity``/``--roster``/``--insecure`` options."""
    return authenticate(
        node_id, identity=args.identity, roster=args.roster, insecure=args.insecure, prog=prog
    )


def add_node_config_args(p: argparse.ArgumentParser) -> None:
    """Protocol timing and the bid grid (short values make a quick demo)."""
    g = p.add_argument_group("protocol")
    g.add_argument("--time-horizon", help="seconds the bid grid's time axis covers (default 100)")
    g.add_argument("--time-step", help="seconds between time samples (default 5)")
    g.add_argument("--heading-step", help="degrees between heading samples (default 45)")
    g.add_argument("--lead-time", help="seconds after now before the first time sample (default 0)")
    g.add_argument(
        "--t-peer", help="override every task's t_peer (s): how long peers wait for a report"
    )
    g.add_argument("--t-status", help="assignee status report period (s, default 5)")
    g.add_argument("--t-bid", help="how long a lead collects bids (s, default 1)")
    g.add_argument(
        "--t-challenge", help="how long a challenger waits for an answer (s, default 1.5)"
    )
    g.add_argument("--seed", help="seed of the node's random stream (default: random)")
    add_origin_arg(g)


def _pos(value: str | None, option: str, *, allow_zero: bool = False) -> float | None:
    if value is None:
        return None
    try:
        v = float(value)
    except ValueError:
        raise UsageError(f"{option}: expected a number, got {value!r}") from None
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise UsageError(f"{option}: expected a number > 0, got {value!r}")
    return v


def node_config(args: argparse.Namespace, **extra: object) -> NodeConfig:
    """NodeConfig from the protocol options (defaults where not given)."""
    grid = GridSpec()
    gchanges: dict[str, float] = {}
    for opt, name, zero in (
        ("time_horizon", "time_horizon", False),
        ("time_step", "time_step", False),
        ("heading_step", "heading_step", False),
        ("lead_time", "lead_time", True),
    ):
        v = _pos(getattr(args, opt), "--" + opt.replace("_", "-"), allow_zero=zero)
        if v is not None:
            gchanges[name] = v
    try:
        grid = dataclasses.replace(grid, **gchanges)
    except TaskLanguageError as exc:
        raise UsageError(str(exc)) from None
    # A grid no bid fits would leave every task unassigned: refuse it here, not in flight.
    # Teams authenticate unless started --insecure: size for the signature then.
    signed = not getattr(args, "insecure", False)
    try:
        check_grid(grid, TaskLibrary.default(), auth_overhead=SIGNATURE_BYTES if signed else 0)
    except GridTooLarge as exc:
        given = [f"--{k.replace('_', '-')}" for k in gchanges if k != "lead_time"]
        raise UsageError(f"{'/'.join(given) or '--time-horizon'}: {exc}") from None
    changes: dict[str, object] = {
        "grid": grid,
        "origin": parse_origin(getattr(args, "origin", None)),
        **extra,
    }
    for opt in ("t_peer", "t_status", "t_bid", "t_challenge"):
        v = _pos(getattr(args, opt), "--" + opt.replace("_", "-"))
        if v is not None:
            changes[opt] = v
    return dataclasses.replace(NodeConfig(), **changes)  # type: ignore[arg-type]


def node_rng(args: argparse.Namespace) -> random.Random:
    if args.seed is None:
        return random.Random()
    return random.Random(_int(args.seed, "--seed", 0, 2**63))


def config_argv(args: argparse.Namespace) -> list[str]:
    """The protocol options as given, to pass on to child processes."""
    out: list[str] = []
    if getattr(args, "origin", None) is not None:
        out.append(f"--origin={args.origin}")  # "=": a southern latitude starts with "-"
    for opt in (
        "time_horizon",
        "time_step",
        "heading_step",
        "lead_time",
        "t_peer",
        "t_status",
        "t_bid",
        "t_challenge",
    ):
        v = getattr(args, opt, None)
        if v is not None:
            out += ["--" + opt.replace("_", "-"), str(v)]
    return out


class _NodeIdFilter(logging.Filter):
    def __init__(self, node_id: str) -> None:
        super().__init__()
        self.node_id = node_id

    def filter(self, record: logging.LogRecord) -> bool:
        record.node = self.node_id
        return True


def setup_logging(node_id: str, verbosity: int = 0) -> None:
    """Log to stderr, every line tagged with the node id."""
    handler = logging.StreamHandler(sys.stderr)
    handler.addFilter(_NodeIdFilter(node_id))
    handler.setFormatter(
        logging.Formatter(
            "%(asctime)s.%(msecs)03d [%(node)s] %(levelname)s %(message)s", "%H:%M:%S"
        )
    )
    root = logging.getLogger("collabtask")
    root.handlers[:] = [handler]
    root.setLevel(
        logging.DEBUG if verbosity > 1 else logging.INFO if verbosity >= 0 else logging.WARNING
    )
    root.propagate = False


def split_csv(values: Sequence[str] | None) -> list[str]:
    return list(endpoints(values))
