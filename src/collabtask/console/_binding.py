"""What the console is bound to: a simulated team or a live one.

Theory of operation
-------------------
The console hosts its own operator node -- the same
:class:`collabtask.protocol.Node` as the vehicles, with no bidder (DESIGN.md:
"a console simply has no executor and no estimator"; the paper's Section 2:
every operator console runs an identical CTM instance).  A :class:`Binding`
owns that node and whatever drives it: the simulator's virtual clock, or a
network runtime on the wall clock.  The web layer only talks to the binding:

* commands: :meth:`Binding.inject`, :meth:`Binding.retract`,
  :meth:`Binding.modify` (the operator's Figure 1a actions) and
  :meth:`Binding.control` (pause / speed; a live team ignores both);
* observations, pulled: :meth:`Binding.drain` returns the datagrams the
  console's radio saw since the last call (:class:`Traffic`) and the events
  nodes raised; :meth:`Binding.groups` the operator node's knowledge of every
  task; :meth:`Binding.vehicles` where the vehicles are.

Like every adapter (DESIGN.md, "Adapters decide nothing about the
protocol") a binding feeds and drains nodes; it never decides anything.

:class:`SimBinding` runs a scenario's :class:`collabtask.sim.Simulation` on
the asyncio loop in real time: every tick it advances the virtual clock by
the wall time elapsed times the speed factor.  Every node the simulation
builds is wrapped by a tap that records the datagrams it sends, which stands
for a console radio hearing every transmission on the channel (a sniffer
with perfect reception: the simulated links may still drop the copies that
the *vehicles* should have received).

The live binding (``--transport udp|zenoh``) is
:class:`collabtask.console.LiveBinding`, an operator node driven by
:mod:`collabtask.net`'s runtime on the wall clock (``_live.py``).
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
import random
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

import msgspec

from collabtask.geo import GeoPoint
from collabtask.protocol import (
    Event,
    GroupRecord,
    Node,
    NodeConfig,
    Outgoing,
    TaskRequest,
    datagram_tally,
)
from collabtask.sim import Operator, Scenario, Simulation
from collabtask.tasks import Bidder, TaskLibrary

from ._map import origin_of
from ._motion import DisplayTrack, VehicleView

_R = TypeVar("_R")

__all__ = [
    "DEFAULT_CONSOLE_ID",
    "Binding",
    "ConsoleError",
    "SimBinding",
    "Traffic",
]

DEFAULT_CONSOLE_ID = "console"
"""Node id of the console's operator node unless told otherwise."""


class ConsoleError(RuntimeError):
    """The console cannot start or cannot do what it was asked (message says why)."""


class BadRequest(ValueError):
    """A request the page should not have sent; the message names the field."""


@dataclass(frozen=True, slots=True)
class Traffic:
    """One datagram the console's radio saw."""

    time: float
    """Mission time it was sent."""
    sender: str
    dest: str | None
    """Addressee node id, ``None`` for a broadcast."""
    data: bytes
    kind: str
    """Message type name (``"Bid"``...)."""


class Binding(Protocol):
    """The console's view of a team and its operator node (see the module docstring)."""

    node_id: str
    library: TaskLibrary
    title: str
    """What is bound, for the page header (scenario name, transport...)."""
    origin: GeoPoint | None
    """The team's declared WGS84 origin of local (0, 0), if it declares one."""
    area: tuple[float, float, float, float] | None
    """The team's operating area ``(xmin, ymin, xmax, ymax)`` metres (``NodeConfig.area``)."""
    epoch: float
    """UNIX time of mission time 0 (a simulation's: the wall time it was started)."""

    @property
    def now(self) -> float:
        """Current mission time (s)."""
        ...

    @property
    def paused(self) -> bool: ...

    @property
    def speed(self) -> float: ...

    @property
    def controllable(self) -> bool:
        """Whether pause and speed mean anything (a simulation: yes; a live team: no)."""
        ...

    def control(self, *, paused: bool | None = None, speed: float | None = None) -> None: ...

    def inject(self, request: TaskRequest) -> str:
        """Inject from the operator node; returns the group id."""
        ...

    def retract(self, group: str) -> None: ...

    def modify(self, group: str, request: TaskRequest) -> None: ...

    def groups(self) -> list[GroupRecord]:
        """The operator node's knowledge of every task."""
        ...

    def vehicles(self) -> list[VehicleView]: ...

    def drain(self) -> tuple[list[Traffic], list[tuple[str, Event]]]:
        """Datagrams seen and ``(node id, event)`` pairs raised since the last call."""
        ...

    async def run(self) -> None:
        """Drive the team until cancelled."""
        ...


# --------------------------------------------------------------------------
# Simulation binding


class _TappedNode:
    """A :class:`Node` whose outgoing datagrams and events are copied to the binding."""

    __slots__ = ("_binding", "_node", "id")

    def __init__(self, node: Node, binding: SimBinding) -> None:
        self._node = node
        self._binding = binding
        self.id = node.id

    @property
    def node(self) -> Node:
        return self._node

    def inject(self, request: TaskRequest, now: float) -> str:
        return self._node.inject(request, now)

    def retract(self, task_id: str, now: float) -> None:
        self._node.retract(task_id, now)

    def modify(self, task_id: str, request: TaskRequest, now: float) -> None:
        self._node.modify(task_id, request, now)

    def receive(self, data: bytes, now: float) -> None:
        self._node.receive(data, now)

    def report(self, event: Any, now: float) -> None:
        self._node.report(event, now)

    def handle_timer(self, now: float) -> None:
        self._node.handle_timer(now)

    def get_timer(self) -> float | None:
        return self._node.get_timer()

    def messages_to_send(self) -> list[Outgoing]:
        out = self._node.messages_to_send()
        if out:
            self._binding._heard(self.id, out)
        return out

    def next_event(self) -> Any:
        ev = self._node.next_event()
        if ev is not None:
            self._binding._events.append((self.id, ev))
        return ev

    @property
    def stats(self) -> Mapping[str, int]:
        return self._node.stats


class SimBinding:
    """A scenario run in real time on the asyncio loop, with pause and speed.

    ``console_id`` names the operator node the console injects from; it is
    added to the scenario's operators unless the scenario already has it (the
    shipped ``three-phase.toml`` names its operator ``console``).
    """

    controllable = True

    def __init__(
        self,
        scenario: Scenario,
        *,
        seed: int | None = None,
        console_id: str = DEFAULT_CONSOLE_ID,
        speed: float = 1.0,
        paused: bool = False,
        tick: float = 0.05,
        library: TaskLibrary | None = None,
        source: str = "<scenario>",
    ) -> None:
        if not (tick > 0 and math.isfinite(tick)):
            raise ConsoleError(f"tick must be a positive number of seconds, got {tick!r}")
        if console_id not in {o.id for o in scenario.operators}:
            if console_id in {v.id for v in scenario.vehicles}:
                raise ConsoleError(f"{source}: console id {console_id!r} is a vehicle's id")
            scenario = msgspec.structs.replace(
                scenario, operators=(*scenario.operators, Operator(id=console_id))
            )
        self.node_id = console_id
        self.title = scenario.name
        self.tick = tick
        self._traffic: list[Traffic] = []
        self._events: list[tuple[str, Event]] = []
        self._nodes: dict[str, _TappedNode] = {}
        self._speed = 1.0
        self._paused = paused
        self.control(speed=speed)
        self.sim = Simulation(
            scenario, seed, node_factory=self._make_node, library=library, source=source
        )
        self.library = self.sim.library
        self.origin = origin_of(scenario)
        self.area = self.sim.config.area
        self.epoch = time.time()
        self._tracks = {v.id: DisplayTrack(v) for v in scenario.vehicles}
        self.sim.start()

    # ---- node factory (the tap)

    def _make_node(
        self,
        node_id: str,
        config: NodeConfig,
        *,
        bidder: Bidder | None,
        library: TaskLibrary | None,
        rng: random.Random,
    ) -> _TappedNode:
        tapped = _TappedNode(Node(node_id, config, bidder=bidder, library=library, rng=rng), self)
        self._nodes[node_id] = tapped
        return tapped

    def _heard(self, sender: str, out: list[Outgoing]) -> None:
        now = self.sim.clock.now
        self._traffic.extend(Traffic(now, sender, o.dest, o.data, o.kind) for o in out)

    # ---- clock

    @property
    def now(self) -> float:
        return self.sim.clock.now

    @property
    def paused(self) -> bool:
        return self._paused

    @property
    def speed(self) -> float:
        return self._speed

    def control(self, *, paused: bool | None = None, speed: float | None = None) -> None:
        """Pause, resume, or scale mission time against wall time (0.1x to 50x)."""
        if speed is not None:
            if not (isinstance(speed, int | float) and 0.1 <= speed <= 50.0):
                raise ConsoleError(f"speed must be between 0.1 and 50, got {speed!r}")
            self._speed = float(speed)
        if paused is not None:
            self._paused = bool(paused)

    def advance(self, dt: float) -> None:
        """Run the simulation ``dt`` mission seconds further (regardless of pause)."""
        if dt > 0:
            self.sim.advance_to(self.sim.clock.now + dt)

    async def run(self) -> None:
        """Advance in small steps: ``tick`` wall seconds times the speed factor each."""
        last = time.monotonic()
        while True:
            await asyncio.sleep(self.tick)
            wall = time.monotonic()
            # Cap one step so a stalled loop (a breakpoint, a slow solve)
            # does not make mission time jump.
            elapsed = min(wall - last, 0.5)
            last = wall
            if not self._paused:
                self.advance(elapsed * self._speed)

    # ---- operator commands

    def _operate(self, command: Callable[[Node, float], _R]) -> _R:
        """Run an operator command on the console's node; the engine delivers its output."""

        def on_console(tapped: object, now: float) -> _R:
            assert isinstance(tapped, _TappedNode)
            return command(tapped.node, now)

        if self.sim.node(self.node_id) is None:
            raise ConsoleError(f"operator node {self.node_id!r} is not running yet")
        return self.sim.operate(self.node_id, on_console)

    def inject(self, request: TaskRequest) -> str:
        return self._operate(lambda node, now: node.inject(request, now))

    def retract(self, group: str) -> None:
        self._operate(lambda node, now: node.retract(group, now))

    def modify(self, group: str, request: TaskRequest) -> None:
        self._operate(lambda node, now: node.modify(group, request, now))

    # ---- observations

    def groups(self) -> list[GroupRecord]:
        tapped = self.sim.node(self.node_id)
        return tapped.node.known_groups() if isinstance(tapped, _TappedNode) else []

    def alive(self, vehicle_id: str) -> bool:
        return self.sim.node(vehicle_id) is not None

    def vehicles(self) -> list[VehicleView]:
        now = self.now
        views = []
        for vid, track in self._tracks.items():
            tapped = self.sim.node(vid)
            commitments = tapped.node.assigned() if isinstance(tapped, _TappedNode) else ()
            view = track.view(now, tapped is not None, self.sim.executor(vid), commitments)
            if isinstance(tapped, _TappedNode):
                # The simulated console sees every node: its counters need no telemetry.
                accepted, refused, refusal = datagram_tally(tapped.stats)
                view = dataclasses.replace(
                    view, accepted=accepted, refused=refused, refusal=refusal
                )
            views.append(view)
        return views

    def drain(self) -> tuple[list[Traffic], list[tuple[str, Event]]]:
        traffic, self._traffic = self._traffic, []
        events, self._events = self._events, []
        return traffic, events
