"""Real networks: asyncio runtimes that drive the sans-IO node on the wall clock.

One process per vehicle or console, talking over UDP multicast or Zenoh, with
a SQLite journal that lets a killed node resume its duties.  See
``docs/net.md``.
"""

from ._journal import SCHEMA_VERSION, Journal, JournalError, duties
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

__all__ = [
    "DEFAULT_GROUP",
    "DEFAULT_PORT",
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
    "ZenohConfig",
    "ZenohTransport",
    "duties",
]
