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
import signal
import sys
import threading
from typing import Any

__all__ = ["configure", "run"]

PROG = "collabtask router"

log = logging.getLogger("collabtask.net")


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
    from ._transport import TransportError, endpoints, zenoh_config

    try:
        listen, connect = endpoints(args.listen), endpoints(args.connect)
        for e in (*listen, *connect):
            if "/" not in e:
                raise TransportError(f"zenoh: endpoint {e!r} is not like tcp/127.0.0.1:7447")
        if not listen:
            raise TransportError("--listen: give at least one endpoint")
        conf = zenoh_config("router", listen, connect, args.scout)
        import zenoh

        try:
            session: Any = zenoh.open(conf)
        except zenoh.ZError as exc:
            raise TransportError(f"zenoh: cannot open the router: {exc}") from None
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
        stop.wait()
    finally:
        session.close()
    if not args.quiet:
        print("collabtask router: stopped", file=sys.stderr)
    return 0
