"""Real networks: asyncio runtimes that drive the sans-IO node on the wall clock.

One process per vehicle or console, talking over UDP multicast or Zenoh, with
a SQLite journal that lets a killed node resume its duties.  See
``docs/net.md``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ._journal import SCHEMA_VERSION, Journal, JournalError, duties
from ._options import INSECURE_WARNING, UsageError, authenticate, identity_id
from ._runtime import MissionClock, NodeRuntime, RealTimeHost
from ._transport import (
    DEFAULT_GROUP,
    DEFAULT_PORT,
    MemoryBus,
    Transport,
    TransportError,
    UdpConfig,
    UdpMulticast,
    ZenohConfig,
    ZenohTransport,
)

if TYPE_CHECKING:
    from ._console import LiveBinding


def console_binding(transport: str, *, node_id: str, **options: Any) -> LiveBinding:
    """The operator console's binding to a live team (``collabtask console --transport``).

    Imported on first use, so that ``collabtask.net`` does not pull in the
    web console's dependencies; see :func:`collabtask.net._console.console_binding`
    for the options.
    """
    from ._console import console_binding as make

    return make(transport, node_id=node_id, **options)


__all__ = [
    "DEFAULT_GROUP",
    "DEFAULT_PORT",
    "INSECURE_WARNING",
    "SCHEMA_VERSION",
    "Journal",
    "JournalError",
    "MemoryBus",
    "MissionClock",
    "NodeRuntime",
    "RealTimeHost",
    "Transport",
    "TransportError",
    "UdpConfig",
    "UdpMulticast",
    "UsageError",
    "ZenohConfig",
    "ZenohTransport",
    "authenticate",
    "console_binding",
    "duties",
    "identity_id",
]
