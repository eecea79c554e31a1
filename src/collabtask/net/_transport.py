"""Datagram transports: UDP multicast and Zenoh behind one small interface.

A :class:`Transport` moves opaque protocol datagrams (encoded envelopes) among
the members of one team.  It never looks inside them: the node drops what is
not addressed to it and its own broadcasts (``Node.receive``), so a transport
may deliver a message to more members than its destination.  The runtime
delivers self-addressed messages (a lead bidding on its own solicitation)
locally and never hands them to a transport.

* :class:`UdpMulticast` is the paper's broadcast UDP (Section 2: one CTM per
  vehicle and console on a shared radio): one datagram per message to a
  multicast group.  On a loopback-only host the interface is pinned to
  127.0.0.1 with loop enabled and TTL 1 (measured in NOTES.md: without the pin
  the kernel routes 239.x out of the default interface).
* :class:`ZenohTransport` publishes on a key-expression namespace per team,
  ``collabtask/<team>/all`` for broadcasts and ``collabtask/<team>/to/<id>``
  for directed messages, so that routers forward a directed message only
  towards its destination.  Peer mode (explicit listen/connect endpoints,
  multicast scouting off unless asked) or client mode against a router.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import re
import socket
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

__all__ = [
    "DEFAULT_GROUP",
    "DEFAULT_PORT",
    "MemoryBus",
    "Transport",
    "TransportError",
    "UdpConfig",
    "UdpMulticast",
    "ZenohConfig",
    "ZenohTransport",
]

log = logging.getLogger("collabtask.net")

DEFAULT_GROUP = "239.255.77.1"
"""Organisation-local scope (RFC 2365): never routed off site."""
DEFAULT_PORT = 47701

Receiver = Callable[[bytes], None]
"""Called on the event loop thread with each datagram received."""


class TransportError(RuntimeError):
    """A transport could not be opened (bad address, port in use, zenoh missing...)."""


class TransportUnavailable(TransportError):
    """The network refused at run time (a port in use, nothing listening where told to
    connect): the command was right, the moment was not -- exit status 1, not 2."""


class Transport(Protocol):
    """What a runtime needs from a network."""

    async def start(self, receiver: Receiver) -> None:
        """Open the network; from now on call ``receiver`` with every datagram."""
        ...

    def send(self, data: bytes, dest: str | None) -> None:
        """Transmit one datagram (``dest`` None: every member).  Never blocks, may drop."""
        ...

    async def close(self) -> None:
        """Release sockets and sessions; no receiver call after it returns."""
        ...


# --------------------------------------------------------------------------- memory


class MemoryBus:
    """An in-process broadcast medium for tests and benchmarks: every member hears every send.

    ``MemoryBus()`` is the medium; :meth:`attach` gives one member's transport.
    Delivery is asynchronous (``call_soon``), like a datagram arriving later.
    """

    def __init__(self) -> None:
        self._members: list[_MemoryTransport] = []
        self.sent = 0

    def attach(self) -> Transport:
        t = _MemoryTransport(self)
        self._members.append(t)
        return t

    def _broadcast(self, data: bytes) -> None:
        self.sent += 1
        for m in self._members:
            m._arrive(data)


class _MemoryTransport:
    def __init__(self, bus: MemoryBus) -> None:
        self._bus = bus
        self._receiver: Receiver | None = None
        self._loop: asyncio.AbstractEventLoop | None = None

    async def start(self, receiver: Receiver) -> None:
        self._loop = asyncio.get_running_loop()
        self._receiver = receiver

    def send(self, data: bytes, dest: str | None) -> None:
        if self._receiver is not None:
            self._bus._broadcast(data)

    def _arrive(self, data: bytes) -> None:
        if self._receiver is not None and self._loop is not None:
            self._loop.call_soon(self._deliver, data)

    def _deliver(self, data: bytes) -> None:
        if self._receiver is not None:
            self._receiver(data)

    async def close(self) -> None:
        self._receiver = None


# --------------------------------------------------------------------------- UDP


@dataclass(frozen=True, slots=True)
class UdpConfig:
    """Where a team's multicast traffic goes."""

    group: str = DEFAULT_GROUP
    port: int = DEFAULT_PORT
    interface: str = "127.0.0.1"
    """IPv4 address of the interface to send and join on."""
    ttl: int = 1
    loop: bool = True
    """Deliver to members on this host too (needed for a team on one machine)."""

    def __post_init__(self) -> None:
        try:
            group = socket.inet_aton(self.group)
            socket.inet_aton(self.interface)
        except OSError:
            raise TransportError(
                f"udp: not an IPv4 address: group {self.group!r} / interface {self.interface!r}"
            ) from None
        if not 224 <= group[0] <= 239:
            raise TransportError(f"udp: group {self.group} is not a multicast address")
        if not 1 <= self.port <= 65535:
            raise TransportError(f"udp: port {self.port} outside 1..65535")
        if not 0 <= self.ttl <= 255:
            raise TransportError(f"udp: ttl {self.ttl} outside 0..255")


class _Proto(asyncio.DatagramProtocol):
    def __init__(self, receiver: Receiver | None) -> None:
        self.receiver = receiver

    def datagram_received(self, data: bytes, addr: tuple[str | Any, int]) -> None:
        if self.receiver is not None:
            self.receiver(data)

    def error_received(self, exc: Exception) -> None:  # pragma: no cover - ICMP noise
        log.debug("udp: %s", exc)


class UdpMulticast:
    """One multicast group: a receiving socket joined to it and a sending socket."""

    def __init__(self, config: UdpConfig | None = None) -> None:
        self.config = config or UdpConfig()
        self._tx: asyncio.DatagramTransport | None = None
        self._rx: asyncio.DatagramTransport | None = None
        self._rx_proto: _Proto | None = None
        self.sent = 0
        self.send_errors = 0

    def _sockets(self) -> tuple[socket.socket, socket.socket]:
        c = self.config
        iface = socket.inet_aton(c.interface)
        rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
        try:
            rx.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            if hasattr(socket, "SO_REUSEPORT"):
                rx.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
            rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
            rx.bind((c.group, c.port))
            rx.setsockopt(
                socket.IPPROTO_IP,
                socket.IP_ADD_MEMBERSHIP,
                struct.pack("4s4s", socket.inet_aton(c.group), iface),
            )
            rx.setblocking(False)
            tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, iface)
            tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, c.ttl)
            tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1 if c.loop else 0)
            tx.bind((c.interface, 0))
            tx.setblocking(False)
        except OSError as exc:
            rx.close()
            tx.close()
            raise TransportUnavailable(
                f"udp: cannot join {c.group}:{c.port} on {c.interface}: {exc.strerror or exc}"
            ) from None
        return rx, tx

    async def start(self, receiver: Receiver) -> None:
        loop = asyncio.get_running_loop()
        rx, tx = self._sockets()
        proto = self._rx_proto = _Proto(receiver)
        self._rx, _ = await loop.create_datagram_endpoint(lambda: proto, sock=rx)
        self._tx, _ = await loop.create_datagram_endpoint(lambda: _Proto(None), sock=tx)
        log.info(
            "udp multicast %s:%d on %s (ttl %d)",
            self.config.group,
            self.config.port,
            self.config.interface,
            self.config.ttl,
        )

    def send(self, data: bytes, dest: str | None) -> None:
        if self._tx is None:
            return
        try:
            self._tx.sendto(data, (self.config.group, self.config.port))
            self.sent += 1
        except OSError as exc:  # pragma: no cover - buffer full etc.: a lost datagram
            self.send_errors += 1
            log.debug("udp send: %s", exc)

    async def close(self) -> None:
        if self._rx_proto is not None:
            self._rx_proto.receiver = None
        for t in (self._rx, self._tx):
            if t is not None:
                t.close()
        self._rx = self._tx = None


# --------------------------------------------------------------------------- Zenoh

_SEGMENT = re.compile(r"^[A-Za-z0-9_.\-]+$")


@dataclass(frozen=True, slots=True)
class ZenohConfig:
    """A zenoh session for one team member."""

    team: str = "default"
    """Key-expression namespace: ``collabtask/<team>/...``."""
    mode: str = "peer"
    """``peer`` or ``client`` (``client`` needs ``connect`` endpoints of a router)."""
    listen: tuple[str, ...] = ()
    """Endpoints to listen on, e.g. ``tcp/127.0.0.1:7447``."""
    connect: tuple[str, ...] = ()
    """Endpoints of peers or routers to connect to."""
    scouting_interface: str | None = None
    """Enable multicast scouting on this interface (e.g. ``lo``); None: scouting off."""

    def __post_init__(self) -> None:
        if not _SEGMENT.match(self.team):
            raise TransportError(
                f"zenoh: team {self.team!r} must be letters, digits, '_', '.', '-'"
            )
        if self.mode not in ("peer", "client"):
            raise TransportError(f"zenoh: mode {self.mode!r} is not 'peer' or 'client'")
        if self.mode == "client" and not self.connect:
            raise TransportError("zenoh: client mode needs --connect endpoints of a router")
        for e in (*self.listen, *self.connect):
            check_endpoint(e)

    def key(self, dest: str | None) -> str:
        """The key a message for ``dest`` is published on."""
        return (
            f"collabtask/{self.team}/all" if dest is None else f"collabtask/{self.team}/to/{dest}"
        )


def zenoh_reason(exc: BaseException) -> str:
    """Zenoh's error without the Rust source locations it appends (`` at /.../x.rs:61.``)."""
    text = re.sub(r"\s+at \S+\.rs:\d+\.?", "", str(exc)).strip().rstrip(".")
    text = re.sub(r"Single\(([^)]*)\)", r"\1", text)
    if text.startswith("Unable to connect"):
        text += " (nothing listening there: start the router or peer first, or check --connect)"
    return text or type(exc).__name__


def zenoh_config(
    mode: str, listen: Sequence[str], connect: Sequence[str], scout: str | None
) -> Any:
    """A ``zenoh.Config`` for a session in ``mode`` (``peer``, ``client`` or ``router``)."""
    try:
        import zenoh
    except ModuleNotFoundError:
        raise TransportError(
            "zenoh: eclipse-zenoh is not installed (pip install 'collabtask[zenoh]')"
        ) from None
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    if scout is None:
        conf.insert_json5("scouting/multicast/enabled", "false")
    else:
        conf.insert_json5("scouting/multicast/enabled", "true")
        conf.insert_json5("scouting/multicast/interface", json.dumps(scout))
    if listen:
        conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    return conf


class ZenohTransport:
    """Publishes and subscribes on the team's key-expression namespace.

    ``overhear``, when given, also receives every message directed to
    another member (``collabtask/<team>/to/*``): a listener only, for an
    observer such as the operator console's timeline; those messages never
    reach the receiver, so the node still sees only what is addressed to it.
    """

    def __init__(
        self,
        node_id: str,
        config: ZenohConfig | None = None,
        *,
        overhear: Receiver | None = None,
    ) -> None:
        if not _SEGMENT.match(node_id):
            raise TransportError(
                f"zenoh: node id {node_id!r} must be letters, digits, '_', '.', '-'"
            )
        self.node_id = node_id
        self.config = config or ZenohConfig()
        self._session: Any = None
        self._subs: list[Any] = []
        self._pubs: dict[str | None, Any] = {}
        self._open = False
        self._overhear = overhear
        self.sent = 0

    def _zconfig(self) -> Any:
        c = self.config
        return zenoh_config(c.mode, c.listen, c.connect, c.scouting_interface)

    async def start(self, receiver: Receiver) -> None:
        loop = asyncio.get_running_loop()
        conf = self._zconfig()
        import zenoh

        try:
            # open() blocks (it may try its connect endpoints for a while): off the loop.
            self._session = await loop.run_in_executor(None, zenoh.open, conf)
        except zenoh.ZError as exc:
            raise TransportUnavailable(f"zenoh: cannot open session: {zenoh_reason(exc)}") from None
        self._open = True

        def on_sample(sample: Any) -> None:
            # Zenoh calls back on its own threads: hop onto the event loop.
            data = sample.payload.to_bytes()
            if self._open:
                # RuntimeError: the loop closed while zenoh was still delivering.
                with contextlib.suppress(RuntimeError):
                    loop.call_soon_threadsafe(self._deliver, receiver, data)

        for key in (self.config.key(None), self.config.key(self.node_id)):
            self._subs.append(self._session.declare_subscriber(key, on_sample))
        if self._overhear is not None:
            self._listen_to_others(loop, self._overhear)
        self._pubs[None] = self._session.declare_publisher(self.config.key(None))
        log.info(
            "zenoh %s on collabtask/%s (listen %s, connect %s)",
            self.config.mode,
            self.config.team,
            ",".join(self.config.listen) or "-",
            ",".join(self.config.connect) or "-",
        )

    def _listen_to_others(self, loop: asyncio.AbstractEventLoop, overhear: Receiver) -> None:
        own = self.config.key(self.node_id)

        def on_sample(sample: Any) -> None:
            if str(sample.key_expr) == own:
                return  # already delivered to the receiver by the ordinary subscriber
            data = sample.payload.to_bytes()
            if self._open:
                with contextlib.suppress(RuntimeError):  # the loop closed meanwhile
                    loop.call_soon_threadsafe(self._deliver, overhear, data)

        self._subs.append(
            self._session.declare_subscriber(f"collabtask/{self.config.team}/to/*", on_sample)
        )

    def _deliver(self, receiver: Receiver, data: bytes) -> None:
        if self._open:
            receiver(data)

    def send(self, data: bytes, dest: str | None) -> None:
        if not self._open:
            return
        pub = self._pubs.get(dest)
        if pub is None:
            pub = self._pubs[dest] = self._session.declare_publisher(self.config.key(dest))
        pub.put(data)
        self.sent += 1

    async def close(self) -> None:
        if not self._open:
            return
        self._open = False
        session, self._session = self._session, None
        subs, self._subs = self._subs, []
        pubs, self._pubs = list(self._pubs.values()), {}

        def shut() -> None:
            for x in (*subs, *pubs):
                x.undeclare()
            session.close()

        await asyncio.get_running_loop().run_in_executor(None, shut)


def check_endpoint(e: str) -> None:
    """Refuse an endpoint that is not ``proto/host:port`` with a port in 1..65535."""
    if "/" not in e:
        raise TransportError(f"zenoh: endpoint {e!r} is not like tcp/127.0.0.1:7447")
    port = e.rsplit(":", 1)[1] if ":" in e.split("/", 1)[1] else ""
    if port and not (port.isdigit() and 1 <= int(port) <= 65535):
        raise TransportError(f"zenoh: endpoint {e!r}: port {port!r} is not in 1..65535")


def endpoints(values: Sequence[str] | None) -> tuple[str, ...]:
    """Flatten repeated and comma-separated endpoint options."""
    out: list[str] = []
    for v in values or ():
        out.extend(p.strip() for p in v.split(",") if p.strip())
    return tuple(out)
