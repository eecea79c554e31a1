"""``collabtask router``: a Zenoh router for a team that spans networks.

Vehicles and consoles on different networks run in client mode
(``--zenoh-mode client --connect tcp/ROUTER:7447``) and reach each other
through routers; routers connect to each other with ``--connect``.  The
router forwards the team's broadcast key (``collabtask/<team>/all``) to every
subscriber and a directed message (``collabtask/<team>/to/<id>``) only
towards its addressee.  It is eclipse-zenoh's own router, opened from
Python, so a team needs nothing beyond ``pip install 'collabtask[zenoh]'``
(the stand-alone ``zenohd`` works the same).  It runs no CTM node: it
neither reads nor checks the messages it routes (authentication is end to
end, between the members).  SIGINT and SIGTERM stop it.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading
from typing import Any

__all__ = ["configure", "run"]

PROG = "collabtask router"

log = logging.getLogger("collabtask.net")

CLOSE_SECONDS = 5.0
"""How long a stopping router waits for Zenoh to close its links."""


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--listen",
        action="append",
        required=True,
        metavar="EP",
        help="endpoint(s) to accept clients and routers on, e.g. tcp/127.0.0.1:7447 "
        "(repeat or comma-separate)",
    )
    p.add_argument("--connect", action="append", metavar="EP", help="other routers to connect to")
    p.add_argument(
        "--scout",
        metavar="IFACE",
        help="enable multicast scouting on this interface (default: off)",
    )
    p.add_argument("-q", "--quiet", action="store_true")


def run(args: argparse.Namespace) -> int:
    from ._options import fail
    from ._transport import (
        TransportError,
        TransportUnavailable,
        check_endpoint,
        endpoints,
        zenoh_config,
        zenoh_reason,
    )

    try:
        listen, connect = endpoints(args.listen), endpoints(args.connect)
        for e in (*listen, *connect):
            check_endpoint(e)
        if not listen:
            raise TransportError("--listen: give at least one endpoint")
        conf = zenoh_config("router", listen, connect, args.scout)
        import zenoh

        try:
            session: Any = zenoh.open(conf)
        except zenoh.ZError as exc:
            raise TransportUnavailable(
                f"zenoh: cannot open the router: {zenoh_reason(exc)}"
            ) from None
    except TransportError as exc:
        return fail(PROG, exc)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    if not args.quiet:
        print(
            f"collabtask router {session.zid()} listening on {', '.join(listen)}"
            + (f", connected to {', '.join(connect)}" if connect else ""),
            file=sys.stderr,
            flush=True,
        )
    try:
        # Wake now and then: a signal may land on one of Zenoh's threads, and
        # Python runs its handler only when the main thread next wakes.
        while not stop.wait(0.5):
            pass
    finally:
        closed = _close_within(session, CLOSE_SECONDS)
    if not args.quiet:
        how = "stopped" if closed else f"stopped (zenoh had not closed after {CLOSE_SECONDS:g} s)"
        print(f"collabtask router: {how}", file=sys.stderr, flush=True)
    # A link to a router that went first can hold close() for its lease (10 s by
    # default), and Zenoh's runtime threads interpreter exit after it: a router
    # asked to stop must not hang on either, and it has nothing left to write.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


def _close_within(session: Any, seconds: float) -> bool:
    """Close the Zenoh session, waiting at most ``seconds``; whether it closed."""
    t = threading.Thread(target=session.close, name="zenoh-close", daemon=True)
    t.start()
    t.join(seconds)
    return not t.is_alive()
