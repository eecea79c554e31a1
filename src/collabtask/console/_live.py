"""The operator console bound to a live team: :func:`open_live_binding`.

Theory of operation
-------------------
``collabtask console --transport udp|zenoh`` hosts an operator node -- the
same :class:`collabtask.protocol.Node` as the vehicles, with no bidder and
``can_lead=False`` like ``collabtask inject`` (paper Section 2: every operator
console runs an identical CTM instance) -- driven by a :class:`NodeRuntime`
on the console server's own asyncio loop.  :meth:`LiveBinding.run` (the
coroutine the web app runs for its lifetime) opens the network and keeps the
runtime going until cancelled; commands before that fail with a clear
:class:`~collabtask.console.ConsoleError`.

What the console hears.  The timeline must show the whole negotiation, bids
and awards included, although most of it is addressed to someone else.  Every
datagram the console's socket delivers reaches :attr:`NodeRuntime.taps`
*before* the node drops what is not addressed to it, so:

* over UDP multicast every member receives every datagram (the paper's shared
  radio), and the tap sees the whole team's traffic, the console's own
  broadcasts included (multicast loop);
* over Zenoh directed messages travel on ``collabtask/<team>/to/<id>`` and are
  routed only towards their addressee, so the console also subscribes to
  ``collabtask/<team>/to/*`` as a listener only (:class:`ZenohTransport`'s
  ``overhear``): those samples go to the timeline, never to the node;
* what the console itself sends is recorded as it is sent (a transport need
  not echo it back).

Each datagram is recorded once, keyed by its envelope's sender, sequence
number and send time.

Where the vehicles are.  A vehicle whose node sends telemetry
(``collabtask node --telemetry``, every 2 s by default) is drawn where it
says it is, with its kind, heading, fuel, the datagrams its node accepted
and refused (and why, most often) and a trail of its recent fixes; it is
shown lost when its telemetry stops for three of its own intervals
(:data:`_STALE_PERIODS`).  The paper's status report carries no position (its
group record and an ETA), so a vehicle that sends no telemetry is drawn
only where the protocol implies it is: at the target of the last task it
reported performed (a ``Complete``, or a slot marked done in a record), or,
before that, at the target of its next commitment, with the awarded
heading; its trail joins the targets it performed (``modelled``).  Such a
vehicle that was never assigned anything is not drawn, and silence does not
tell it lost from idle: it is shown lost only when a task it held, not
performed, was re-awarded to another vehicle and it has said nothing since
(the challenge and re-offer of Figure 1e).  Live time cannot be paused or
sped up: :attr:`LiveBinding.controllable` is ``False`` and the page hides
those controls.
"""

from __future__ import annotations

import asyncio
import logging
import math
import random
import secrets
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from collabtask.geo import GeoPoint
from collabtask.net import (
    DEFAULT_GROUP,
    DEFAULT_PORT,
    MissionClock,
    NodeRuntime,
    Receiver,
    Transport,
    TransportError,
    UdpConfig,
    UdpMulticast,
    ZenohConfig,
    ZenohTransport,
    endpoints,
)
from collabtask.protocol import (
    Authenticator,
    Award,
    AwardAck,
    Bid,
    BidAck,
    Complete,
    Event,
    GroupRecord,
    Node,
    NodeConfig,
    Solicitation,
    Status,
    TaskRequest,
    VehicleSeen,
    WireError,
    decode,
)
from collabtask.tasks import TaskLibrary

from ._binding import DEFAULT_CONSOLE_ID, ConsoleError, Traffic
from ._motion import VehicleView

__all__ = ["TRANSPORTS", "LiveBinding", "open_live_binding"]

log = logging.getLogger("collabtask.net")

TRANSPORTS = ("udp", "zenoh")
"""The networks a live binding can join."""

_SEEN_MAX = 8192
"""Envelopes remembered for de-duplication (a few minutes of a busy team)."""

_VEHICLE_MESSAGES = (Bid, AwardAck, Status, Complete, Solicitation, Award, BidAck)
"""Message types only vehicles send (consoles never bid, lead, or perform)."""

_UNKNOWN_KIND = "unknown"
"""A live vehicle's kind when it sends no telemetry: nothing else on the wire says it."""

_TRAIL_FIXES = 300
"""Telemetry fixes kept per vehicle for its trail (10 minutes at the default 2 s)."""
_STALE_PERIODS = 3.0
"""A vehicle whose telemetry stops for this many of its own intervals is shown lost."""


class _RecordingTransport:
    """A transport that also hands every datagram it sends to ``on_send``."""

    def __init__(self, inner: Transport, on_send: Callable[[bytes], None]) -> None:
        self.inner = inner
        self._on_send = on_send

    async def start(self, receiver: Receiver) -> None:
        await self.inner.start(receiver)

    def send(self, data: bytes, dest: str | None) -> None:
        self._on_send(data)
        self.inner.send(data, dest)

    async def close(self) -> None:
        await self.inner.close()


@dataclass(slots=True)
class _Fixes:
    """A vehicle's telemetry: its latest fix and a trail of earlier ones."""

    latest: VehicleSeen
    interval: float = 2.0
    """Time between its last two fixes (its telemetry period, as heard)."""
    trail: list[tuple[float, float]] = field(default_factory=list)


@dataclass(slots=True)
class _Heard:
    """What the console knows of one vehicle beyond the group records."""

    last: float
    """Mission time of its latest datagram."""
    performed: dict[str, float] = field(default_factory=dict)
    """Task id -> mission time of its ``Complete``."""


class LiveBinding:
    """The console's :class:`~collabtask.console.Binding` to a live team (module docstring)."""

    controllable = False

    def __init__(
        self,
        node: Node,
        transport: Transport,
        clock: MissionClock,
        *,
        library: TaskLibrary,
        title: str,
    ) -> None:
        self.node_id = node.id
        self.library = library
        self.title = title
        self.node = node
        self.clock = clock
        self.origin: GeoPoint | None = node.config.origin
        """The team's declared origin, as this console declares it (``--origin``): a team
        with one sends WGS84 targets, which a console without one drops."""
        self.area = node.config.area
        self.epoch = clock.epoch
        self.runtime = NodeRuntime(node, _RecordingTransport(transport, self._heard), clock)
        self.runtime.taps.append(self._heard)
        self.runtime.listeners.append(self._event)
        self.failure = ""
        """Why the network could not be opened (empty while all is well)."""
        self._running = False
        self._traffic: list[Traffic] = []
        self._events: list[tuple[str, Event]] = []
        self._seen: OrderedDict[tuple[str, int, float], None] = OrderedDict()
        self._heard_from: dict[str, _Heard] = {}
        self._holders: dict[str, tuple[str, int, bool]] = {}
        """Task id -> (assignee, task epoch, done) in the latest record seen."""
        self._lost: dict[str, float] = {}
        """Vehicle -> mission time a task it held was re-awarded to another."""
        self._trails: dict[str, list[tuple[float, float, float]]] = {}
        self._fixes: dict[str, _Fixes] = {}

    # ---- what the radio hears

    def _heard(self, data: bytes) -> None:
        """Record one datagram (received, overheard or sent), once."""
        now = self.clock.now()
        try:
            env = decode(data)
        except WireError:
            # The world counts what it cannot decode; it decides nothing else.
            self._traffic.append(Traffic(now, "", None, data, "?"))
            return
        key = (env.sender, env.seq, env.sent_at)
        if key in self._seen:
            return
        self._seen[key] = None
        if len(self._seen) > _SEEN_MAX:
            self._seen.popitem(last=False)
        body = env.body
        self._traffic.append(Traffic(now, env.sender, env.dest or None, data, type(body).__name__))
        if isinstance(body, _VEHICLE_MESSAGES) and env.sender != self.node_id:
            heard = self._heard_from.setdefault(env.sender, _Heard(now))
            heard.last = now
            self._lost.pop(env.sender, None)
        if isinstance(body, Complete):
            heard = self._heard_from.setdefault(body.vehicle, _Heard(now))
            heard.performed.setdefault(f"{body.group}/{body.index}", body.time)

    def _event(self, ev: Event) -> None:
        if isinstance(ev, VehicleSeen):
            self._seen_at(ev)
            return  # positions go to the map, not to the event log
        self._events.append((self.node_id, ev))

    def _seen_at(self, ev: VehicleSeen) -> None:
        known = self._fixes.get(ev.vehicle)
        if known is None:
            known = self._fixes[ev.vehicle] = _Fixes(ev)
        else:
            gap = ev.time - known.latest.time
            if gap >= 0.5 * known.interval:
                # Its period as heard; a burst after a stall (or a duplicate) is not one.
                known.interval = gap
            known.latest = ev
        known.trail.append((round(ev.x, 1), round(ev.y, 1)))
        del known.trail[:-_TRAIL_FIXES]
        self._lost.pop(ev.vehicle, None)

    # ---- the clock (live time: no pause, no speed)

    @property
    def now(self) -> float:
        return self.clock.now()

    @property
    def paused(self) -> bool:
        return False

    @property
    def speed(self) -> float:
        return 1.0

    def control(self, *, paused: bool | None = None, speed: float | None = None) -> None:
        """Refuse to pause or change speed: a live team runs on the wall clock."""
        if paused or (speed is not None and speed != 1.0):
            raise ConsoleError("a live team runs on the wall clock: it cannot be paused or sped up")

    # ---- driving

    async def run(self) -> None:
        """Open the network and drive the operator node until cancelled."""
        try:
            await self.runtime.start()
        except TransportError as exc:
            self.failure = str(exc)
            self.title = f"{self.title} (network down: {exc})"
            log.error("%s: %s", self.node_id, exc)
            await asyncio.Event().wait()  # keep serving the page, which shows the title
        self._running = True
        try:
            await asyncio.Event().wait()
        finally:
            self._running = False
            await self.runtime.close()

    @property
    def running(self) -> bool:
        """True once the network is open and until the binding stops."""
        return self._running

    def _command(self, action: str, fn: Callable[[float], Any]) -> Any:
        if not self._running:
            why = self.failure or "the network is not open yet"
            raise ConsoleError(f"cannot {action}: {why}")
        result = fn(self.clock.now())
        self.runtime.pump()  # transmit at once, re-arm the retransmission timer
        return result

    def inject(self, request: TaskRequest) -> str:
        group: str = self._command("inject", lambda now: self.node.inject(request, now))
        return group

    def retract(self, group: str) -> None:
        self._command("retract", lambda now: self.node.retract(group, now))

    def modify(self, group: str, request: TaskRequest) -> None:
        self._command("modify", lambda now: self.node.modify(group, request, now))

    # ---- observations

    def groups(self) -> list[GroupRecord]:
        return self.node.known_groups()

    def drain(self) -> tuple[list[Traffic], list[tuple[str, Event]]]:
        traffic, self._traffic = self._traffic, []
        events, self._events = self._events, []
        return traffic, events

    def vehicles(self) -> list[VehicleView]:
        """Vehicles where their telemetry says, or their reports imply, they are (module docstring)."""
        now = self.clock.now()
        implied = {v.id: v for v in self._implied(now)}
        views = []
        for vid, f in sorted(self._fixes.items()):
            ev = f.latest
            stale = now - ev.time > _STALE_PERIODS * max(f.interval, 0.5)
            task = implied[vid].task if vid in implied else ""
            views.append(
                VehicleView(
                    id=vid,
                    kind=ev.kind or _UNKNOWN_KIND,
                    x=ev.x,
                    y=ev.y,
                    heading=ev.heading,
                    fuel=ev.fuel,
                    fuel_capacity=ev.capacity,
                    alive=not stale and vid not in self._lost,
                    trail=tuple(f.trail),
                    task=task,
                    modelled=False,
                    accepted=ev.accepted,
                    refused=ev.refused,
                    refusal=ev.refusal,
                )
            )
        views.extend(v for vid, v in sorted(implied.items()) if vid not in self._fixes)
        return views

    def _implied(self, now: float) -> list[VehicleView]:
        """Vehicles where the protocol implies they are (no telemetry needed)."""
        # (time, x, y, heading, done, task id) of every slot each vehicle holds.
        points: dict[str, list[tuple[float, float, float, float | None, bool, str]]] = {}
        for rec in self.node.known_groups():
            for slot in rec.slots:
                if not slot.assignee or slot.index >= len(rec.tasks):
                    continue
                task_id = f"{rec.group}/{slot.index}"
                self._note_holder(task_id, slot.assignee, slot.epoch, slot.done, now)
                task = rec.tasks[slot.index]
                heard = self._heard_from.get(slot.assignee)
                performed_at = heard.performed.get(task_id) if heard else None
                when = performed_at if performed_at is not None else slot.values.get("time", now)
                heading = slot.values.get("heading")
                x, y = self.node.plane_position(task.x, task.y)
                points.setdefault(slot.assignee, []).append(
                    (
                        float(when),
                        float(x),
                        float(y),
                        None if heading is None else float(heading),
                        slot.done or performed_at is not None,
                        task_id,
                    )
                )
        views = []
        for vid in sorted(points):
            pts = sorted(points[vid])
            done = [p for p in pts if p[4]]
            pending = [p for p in pts if not p[4]]
            at = done[-1] if done else pending[0]
            trail = tuple((round(p[1], 1), round(p[2], 1)) for p in done)
            views.append(
                VehicleView(
                    id=vid,
                    kind=_UNKNOWN_KIND,
                    x=at[1],
                    y=at[2],
                    heading=at[3] if at[3] is not None else 0.0,
                    fuel=None,
                    fuel_capacity=None,
                    alive=vid not in self._lost,
                    trail=trail,
                    task=pending[0][5] if pending else "",
                    modelled=True,
                )
            )
        return views

    def _note_holder(self, task_id: str, vid: str, epoch: int, done: bool, now: float) -> None:
        """Presume a vehicle lost when a task it held unperformed goes to another."""
        old = self._holders.get(task_id)
        if old is not None and epoch > old[1] and old[0] != vid and not old[2]:
            heard = self._heard_from.get(old[0])
            if heard is None or heard.last < now:
                self._lost.setdefault(old[0], now)
        if old is None or epoch >= old[1]:
            self._holders[task_id] = (vid, epoch, done)


def _int_option(value: object, name: str, lo: int, hi: int) -> int:
    try:
        v = int(str(value))
    except ValueError:
        raise ConsoleError(f"{name}: expected an integer, got {value!r}") from None
    if not lo <= v <= hi:
        raise ConsoleError(f"{name}: expected {lo}..{hi}, got {v}")
    return v


def _epoch_option(value: object) -> float | None:
    if value is None:
        return None
    try:
        e = float(str(value))
    except ValueError:
        raise ConsoleError(f"--epoch: expected a UNIX time in seconds, got {value!r}") from None
    if not math.isfinite(e) or e < 0:
        raise ConsoleError(f"--epoch: expected a UNIX time in seconds, got {value!r}")
    return e


def open_live_binding(
    transport: str,
    *,
    console_id: str = DEFAULT_CONSOLE_ID,
    group: str = DEFAULT_GROUP,
    port: int | str = DEFAULT_PORT,
    interface: str = "127.0.0.1",
    ttl: int | str = 1,
    team: str = "default",
    zenoh_mode: str = "peer",
    listen: Sequence[str] | None = None,
    connect: Sequence[str] | None = None,
    scout: str | None = None,
    epoch: float | str | None = None,
    config: NodeConfig | None = None,
    library: TaskLibrary | None = None,
    authenticator: Authenticator | None = None,
    rng: random.Random | None = None,
) -> LiveBinding:
    """A console binding to a live team over ``"udp"`` or ``"zenoh"`` (``--transport``).

    The options are ``collabtask node``'s (``collabtask node --help``):
    ``group``/``port``/``interface``/``ttl`` for UDP multicast,
    ``team``/``zenoh_mode``/``listen``/``connect``/``scout`` for Zenoh, and
    the team's ``epoch`` (UNIX time; default now), which every member must
    share because awards carry absolute times.  ``config`` defaults to
    ``NodeConfig(can_lead=False)``: a console never leads.  Nothing is
    opened until the binding's :meth:`~LiveBinding.run` coroutine runs on
    the server's loop.  Raises :class:`~collabtask.console.ConsoleError`
    naming the bad option.
    """
    if transport not in TRANSPORTS:
        raise ConsoleError(f"unknown transport {transport!r} (known: {', '.join(TRANSPORTS)})")
    node_id = console_id
    if not node_id or len(node_id) > 64:
        raise ConsoleError(f"--id: expected 1..64 characters, got {node_id!r}")
    clock = MissionClock(_epoch_option(epoch))
    library = library if library is not None else TaskLibrary.default()
    # A fresh random stream by default: its boot tag keeps task ids unique across runs.
    node = Node(
        node_id,
        config if config is not None else NodeConfig(can_lead=False),
        library=library,
        rng=rng if rng is not None else random.Random(),
        authenticator=authenticator,
        secret=secrets.token_bytes(32),
    )
    holder: list[LiveBinding] = []

    def overheard(data: bytes) -> None:
        holder[0]._heard(data)

    net: Transport
    try:
        if transport == "udp":
            cfg = UdpConfig(
                group=group,
                port=_int_option(port, "--udp-port", 1, 65535),
                interface=interface,
                ttl=_int_option(ttl, "--ttl", 0, 255),
            )
            net = UdpMulticast(cfg)
            title = f"live team, udp {cfg.group}:{cfg.port} on {cfg.interface}"
        else:
            zcfg = ZenohConfig(
                team=team,
                mode=zenoh_mode,
                listen=endpoints(listen),
                connect=endpoints(connect),
                scouting_interface=scout,
            )
            net = ZenohTransport(node_id, zcfg, overhear=overheard)
            title = f"live team, zenoh collabtask/{zcfg.team} ({zcfg.mode})"
    except TransportError as exc:
        raise ConsoleError(str(exc)) from None
    binding = LiveBinding(node, net, clock, library=library, title=title)
    holder.append(binding)
    return binding
