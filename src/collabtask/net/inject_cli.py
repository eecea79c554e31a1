"""``collabtask inject``: hand a task to a live team and exit.

The operator's console is a CTM node of its own (paper Figure 2).  It offers
the task until a vehicle claims the lead, acknowledges that claim (Figure 1a)
and, once the ``LeadAcknowledged`` event arrives, prints the task id and
exits: the team carries on without it.  It lingers ``--linger`` seconds after
the acknowledgement to answer a claim retransmitted because our
acknowledgement was lost.  Exit 1 if no vehicle claims within ``--timeout``;
the error then names authentication when what it heard points to it (an
unsigned inject hearing a signed team, or every datagram refused).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import os
import random
import secrets
import signal
import sys
from collections.abc import Mapping
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from collabtask.geo import GeoPoint
    from collabtask.protocol import TaskRequest
    from collabtask.tasks import TaskLibrary

__all__ = ["configure", "run"]

PROG = "collabtask inject"


def configure(p: argparse.ArgumentParser) -> None:
    from ._options import add_origin_arg, add_security_args, add_transport_args

    p.add_argument(
        "template",
        nargs="?",
        help="task template or single task kind (e.g. three-phase); with --from, the "
        "template of FIRMS rows (default wildfire-hotspot) and of features naming none",
    )
    p.add_argument(
        "--at",
        metavar="X,Y | geo:LAT,LON[,ALT]",
        help="target: metres east and north, or (with --origin) a WGS84 position; or --from FILE",
    )
    add_origin_arg(p)
    p.add_argument(
        "--param", action="append", default=[], metavar="NAME=VALUE", help="template parameter"
    )
    p.add_argument(
        "--timeout", default="10", help="seconds to wait for a lead's claim (default 10)"
    )
    p.add_argument(
        "--linger", default="1", help="seconds to stay after the acknowledgement (default 1)"
    )
    p.add_argument("--id", help="console node id (default: the --identity file's, else op-<pid>)")
    p.add_argument("-v", "--verbose", action="count", default=0)
    _configure_files(p)
    add_transport_args(p)
    add_security_args(p)


def run(args: argparse.Namespace) -> int:
    from ._options import UsageError, fail
    from ._transport import TransportError

    try:
        return asyncio.run(_main(args))
    except (UsageError, TransportError) as exc:
        return fail(PROG, exc)


def _seconds(text: str, option: str) -> float:
    from ._options import UsageError, parse_floats

    v = parse_floats(text, 1, option, "SECONDS")[0]
    if v < 0:
        raise UsageError(f"{option}: expected seconds >= 0, got {text!r}")
    return v


class _Heard:
    """What inject's radio heard from others: enough to say why nobody claimed the task.

    An unsigned offer is refused by an authenticated team (``reject.unsigned``
    on every vehicle) and a signed one by a team whose roster lacks us
    (``reject.unknown_signer``); both look like silence from here, but the
    team's own datagrams tell the cases apart: signed ones an unauthenticated
    inject cannot match, or ones our authenticator refused.
    """

    def __init__(self, node_id: str) -> None:
        self.node_id = node_id
        self.signed: set[str] = set()
        """Senders whose datagrams carried an authentication tag."""
        self.unsigned: set[str] = set()

    def __call__(self, data: bytes) -> None:
        from collabtask.protocol import WireError, decode

        try:
            env = decode(data)
        except WireError:
            return
        if env.sender != self.node_id:
            (self.signed if env.auth else self.unsigned).add(env.sender)

    def diagnosis(self, stats: Mapping[str, int], *, authenticated: bool) -> str:
        """A clause naming authentication as the likely cause, or "" if nothing points to it."""
        if not authenticated:
            if not self.signed:
                return ""
            senders = ", ".join(sorted(self.signed)[:3])
            return (
                f"; the team authenticates (signed datagrams from {senders}) and its vehicles "
                "refuse unsigned ones: pass --identity and --roster instead of --insecure"
            )
        refused = {k: v for k, v in stats.items() if k.startswith("reject.") and v}
        if not refused or any(v for k, v in stats.items() if k.startswith("recv.")):
            return ""
        top = max(refused, key=lambda k: refused[k])
        if top == "reject.unsigned":
            return (
                "; the team does not sign its messages (every datagram heard was "
                "reject.unsigned): it runs --insecure"
            )
        return (
            f"; every datagram heard from the team was refused ({top}): check that its "
            f"roster lists {self.node_id!r} with this key and that this is its roster"
        )


async def _main(args: argparse.Namespace) -> int:
    from collabtask.protocol import (
        Event,
        LeadAcknowledged,
        LocalProtocolError,
        Node,
        NodeConfig,
        TaskRequest,
    )
    from collabtask.tasks import TaskLibrary

    from ._options import (
        UsageError,
        authenticator_from_args,
        identity_id,
        parse_epoch,
        parse_floats,
        parse_origin,
        parse_target,
        setup_logging,
        transport_from_args,
    )
    from ._runtime import MissionClock, NodeRuntime

    if args.from_file is None and (args.template is None or args.at is None):
        raise UsageError("expected a TEMPLATE and --at X,Y, or --from FILE")
    if args.from_file is not None and args.at is not None:
        raise UsageError("--at and --from: give one target, or a file of them, not both")
    origin = parse_origin(args.origin)
    at = parse_target(args.at, origin) if args.from_file is None else (0.0, 0.0)
    timeout = _seconds(args.timeout, "--timeout")
    linger = _seconds(args.linger, "--linger")
    library = TaskLibrary.default()
    if args.template is not None and args.template not in library:
        known = ", ".join(sorted(library.templates))
        raise UsageError(f"unknown template or task kind {args.template!r} (templates: {known})")
    params: dict[str, float] = {}
    for item in args.param:
        name, eq, value = item.partition("=")
        if not eq or not name:
            raise UsageError(f"--param: expected NAME=VALUE, got {item!r}")
        params[name] = parse_floats(value, 1, f"--param {name}", "VALUE")[0]
    if args.id:
        node_id = args.id
    elif args.identity is not None and not args.insecure:
        node_id = identity_id(args.identity)  # who the key says we are
    else:
        node_id = f"op-{os.getpid()}"
    epoch = parse_epoch(args)
    transport = transport_from_args(args, node_id)
    authenticator = authenticator_from_args(args, node_id, PROG)
    # After the --insecure warning, the first line of output (docs/security.md).
    if args.from_file is not None:
        requests = _file_requests(args, library, params, origin)
    elif isinstance(at, tuple):
        requests = [(TaskRequest(args.template, at, params), "", "")]
    else:
        requests = [(TaskRequest.at(args.template, at, params), "", "")]
    setup_logging(node_id, args.verbose - 1)

    clock = MissionClock(epoch)
    # A fresh random stream: its boot tag keeps task ids unique across consoles and runs.
    node = Node(
        node_id,
        NodeConfig(can_lead=False, origin=origin),
        library=library,
        rng=random.Random(),
        authenticator=authenticator,
        secret=secrets.token_bytes(32),
    )
    if args.from_file is not None:
        requests = _admitted(requests, library, clock.now(), origin)  # before the first goes out
    acks: dict[str, asyncio.Future[str]] = {}

    def on_event(ev: Event) -> None:
        if isinstance(ev, LeadAcknowledged):
            fut = acks.get(ev.group)
            if fut is not None and not fut.done():
                fut.set_result(ev.lead)

    runtime = NodeRuntime(node, transport, clock, on_event=on_event)
    heard = _Heard(node_id)
    runtime.taps.append(heard)
    loop = asyncio.get_running_loop()
    interrupted = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, interrupted.set)
    stop: asyncio.Future[object] = asyncio.ensure_future(interrupted.wait())
    try:
        await runtime.start()
        for n, (request, source, name) in enumerate(requests):
            try:
                group = node.inject(request, clock.now())
            except (ValueError, LocalProtocolError) as exc:  # refused before anything is sent
                raise UsageError(f"{source}: {exc}" if source else str(exc)) from None
            acked = acks[group] = loop.create_future()
            runtime.pump()
            done, _ = await asyncio.wait(
                {acked, stop}, timeout=timeout, return_when=asyncio.FIRST_COMPLETED
            )
            if acked not in done:
                if interrupted.is_set():
                    why = "interrupted"
                else:
                    hint = heard.diagnosis(node.stats, authenticated=authenticator is not None)
                    why = f"no vehicle claimed it within {timeout:g} s{hint}"
                what = f"task {group}" + (f" ({source})" if source else "")
                print(f"{PROG}: error: {what} not acknowledged: {why}", file=sys.stderr)
                if len(requests) > 1:
                    rest = ", ".join(src for _, src, _ in requests[n + 1 :]) or "none"
                    print(
                        f"{PROG}: error: {n} of {len(requests)} injected; not sent: {rest}",
                        file=sys.stderr,
                    )
                return 1
            lead = str(acked.result())
            print(group, flush=True)
            about = f"{source} ({name}): " if source else ""
            print(f"{group}: {about}led by {lead}", file=sys.stderr)
        if linger > 0:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(interrupted.wait(), linger)
        return 0
    finally:
        stop.cancel()
        await runtime.close()


# --- mission files (--from; docs/missions.md) ---


def _configure_files(p: argparse.ArgumentParser) -> None:
    from collabtask.missions import DEFAULT_MIN_CONFIDENCE

    g = p.add_argument_group("mission files (docs/missions.md)")
    g.add_argument(
        "--from",
        dest="from_file",
        metavar="FILE",
        help="inject every mission of a GeoJSON (.geojson) or NASA FIRMS active-fire CSV "
        "(.csv) file, one after another; the whole file is checked first",
    )
    g.add_argument(
        "--min-confidence",
        default=DEFAULT_MIN_CONFIDENCE,
        metavar="CLASS|PERCENT",
        help="FIRMS rows below this confidence are left out: low, nominal, high (l/n/h) or a "
        f"MODIS percentage 0-100 (default {DEFAULT_MIN_CONFIDENCE})",
    )


def _file_requests(
    args: argparse.Namespace,
    library: TaskLibrary,
    params: Mapping[str, float],
    origin: GeoPoint | None,
) -> list[tuple[TaskRequest, str, str]]:
    """The file's missions as task requests at their WGS84 targets, or UsageError.

    The team declares the same ``--origin``: its nodes place each target in
    their own plane (docs/geography.md).
    """
    from collabtask.missions import MissionFileError, read_missions
    from collabtask.protocol import TaskRequest

    from ._options import UsageError

    if origin is None:
        raise UsageError(
            "--from: --origin LAT,LON[,ALT] is required: the file's targets are "
            "latitude/longitude, which a team places about its declared origin"
        )
    try:
        batch = read_missions(
            args.from_file,
            min_confidence=args.min_confidence,
            library=library,
            template=args.template,
            params=params,
        )
    except MissionFileError as exc:
        raise UsageError(str(exc)) from None
    for err in batch.skipped:
        print(f"{PROG}: warning: {err}: row skipped", file=sys.stderr)
    if batch.filtered:
        where = ", ".join(f.source.rpartition(":")[2] for f in batch.filtered)
        print(
            f"{PROG}: {len(batch.filtered)} row(s) below --min-confidence "
            f"{args.min_confidence} left out (lines {where})",
            file=sys.stderr,
        )
    if not batch.missions:
        raise UsageError(f"--from {args.from_file}: no mission left to inject")
    out = [
        (TaskRequest.at(m.template, m.at, dict(m.params)), m.source, m.name) for m in batch.missions
    ]
    print(
        f"{PROG}: {len(out)} mission(s) from {args.from_file} "
        f"({len(batch.skipped)} bad row(s) skipped)",
        file=sys.stderr,
    )
    return out


def _admitted(
    requests: list[tuple[TaskRequest, str, str]],
    library: TaskLibrary,
    now: float,
    origin: GeoPoint | None,
) -> list[tuple[TaskRequest, str, str]]:
    """The requests a node would send, each refused one reported and skipped like a bad row.

    A scratch console node runs the very check ``Node.inject`` makes (the
    operating area, parameter bounds, the grid a bid must fit); it sends
    nothing: no runtime drains it.  UsageError if none is left.
    """
    from collabtask.protocol import LocalProtocolError, Node, NodeConfig

    from ._options import UsageError

    scratch = Node(
        "check", NodeConfig(can_lead=False, origin=origin), library=library, rng=random.Random(0)
    )
    kept = []
    for item in requests:
        try:
            scratch.inject(item[0], now)
        except (ValueError, LocalProtocolError) as exc:
            print(f"{PROG}: warning: {item[1]}: {exc}: row skipped", file=sys.stderr)
            continue
        kept.append(item)
    if not kept:
        raise UsageError("--from: every mission was refused; nothing injected")
    return kept
