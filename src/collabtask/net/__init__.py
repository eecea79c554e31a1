"""Real networks: asyncio runtimes that drive the sans-IO node on the wall clock.

One process per vehicle or console, talking over UDP multicast or Zenoh, with
a SQLite journal that lets a killed node resume its duties.  See
``docs/net.md``.
"""

from __future__ import annotations

from ._journal import SCHEMA_VERSION, Journal, JournalError, duties
from ._options import (
    INSECURE_WARNING,
    UsageError,
    add_node_config_args,
    add_security_args,
    add_transport_args,
    authenticate,
    authenticator_from_args,
    fail,
    identity_id,
    node_config,
    node_rng,
    parse_epoch,
    parse_floats,
    setup_logging,
    transport_from_args,
)
from ._runtime import MissionClock, NodeRuntime, RealTimeHost
from ._transport import (
    DEFAULT_GROUP,
    DEFAULT_PORT,
    MemoryBus,
    Receiver,
    Transport,
    TransportError,
    UdpConfig,
    UdpMulticast,
    ZenohConfig,
    ZenohTransport,
    endpoints,
)
from .keys_cli import save_identity
from .team_cli import positions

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
    "Receiver",
    "Transport",
    "TransportError",
    "UdpConfig",
    "UdpMulticast",
    "UsageError",
    "ZenohConfig",
    "ZenohTransport",
    "add_node_config_args",
    "add_security_args",
    "add_transport_args",
    "authenticate",
    "authenticator_from_args",
    "duties",
    "endpoints",
    "fail",
    "identity_id",
    "node_config",
    "node_rng",
    "parse_epoch",
    "parse_floats",
    "positions",
    "save_identity",
    "setup_logging",
    "transport_from_args",
]
