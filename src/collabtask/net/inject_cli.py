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
import signal
import sys
from collections.abc import Mapping

__all__ = ["configure", "run"]

PROG = "collabtask inject"


def configure(p: argparse.ArgumentParser) -> None:
    from ._options import add_origin_arg, add_security_args, add_transport_args

    p.add_argument("template", help="task template or single task kind (e.g. three-phase)")
    p.add_argument(
        "--at",
        required=True,
        metavar="X,Y | geo:LAT,LON[,ALT]",
        help="target: metres east and north, or (with --origin) a WGS84 position",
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
    from collabtask.protocol import Event, LeadAcknowledged, Node, NodeConfig, TaskRequest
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

    origin = parse_origin(args.origin)
    at = parse_target(args.at, origin)
    timeout = _seconds(args.timeout, "--timeout")
    linger = _seconds(args.linger, "--linger")
    library = TaskLibrary.default()
    if args.template not in library:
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
    setup_logging(node_id, args.verbose - 1)

    clock = MissionClock(epoch)
    # A fresh random stream: its boot tag keeps task ids unique across consoles and runs.
    node = Node(
        node_id,
        NodeConfig(can_lead=False, origin=origin),
        library=library,
        rng=random.Random(),
        authenticator=authenticator,
    )
    acked: asyncio.Future[object] = asyncio.get_running_loop().create_future()
    group = ""

    def on_event(ev: Event) -> None:
        if isinstance(ev, LeadAcknowledged) and ev.group == group and not acked.done():
            acked.set_result(ev.lead)

    runtime = NodeRuntime(node, transport, clock, on_event=on_event)
    heard = _Heard(node_id)
    runtime.taps.append(heard)
    loop = asyncio.get_running_loop()
    interrupted = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, interrupted.set)
    try:
        await runtime.start()
        try:
            request = (
                TaskRequest(args.template, at, params)
                if isinstance(at, tuple)
                else TaskRequest.at(args.template, at, params)
            )
            group = node.inject(request, clock.now())
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        runtime.pump()
        stop: asyncio.Future[object] = asyncio.ensure_future(interrupted.wait())
        done, _ = await asyncio.wait(
            {acked, stop}, timeout=timeout, return_when=asyncio.FIRST_COMPLETED
        )
        stop.cancel()
        if acked not in done:
            if interrupted.is_set():
                why = "interrupted"
            else:
                hint = heard.diagnosis(node.stats, authenticated=authenticator is not None)
                why = f"no vehicle claimed it within {timeout:g} s{hint}"
            print(f"{PROG}: error: task {group} not acknowledged: {why}", file=sys.stderr)
            return 1
        lead = str(acked.result())
        print(group)
        print(f"{group}: led by {lead}", file=sys.stderr)
        if linger > 0:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(interrupted.wait(), linger)
        return 0
    finally:
        await runtime.close()
