"""A tiny hand-driven network for protocol unit tests.

Unlike the simulator (``collabtask.sim``), this harness lets a test drop or
hold individual messages by type, sender and receiver, and inspect every
datagram decoded.  Vehicles are static and "execute" at their assigned time
(a static executor), which is all the protocol needs.
"""

from __future__ import annotations

import heapq
import random
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from collabtask.protocol import (
    Executing,
    Node,
    NodeConfig,
    TaskAssigned,
    TaskReleased,
    TaskRequest,
    decode,
)
from collabtask.tasks import TaskLibrary
from collabtask.vehicles import VehicleBidder, VehicleState, vehicle_kind

Drop = Callable[[str, str, str, float], bool]
"""(kind, sender, receiver, time) -> drop this copy?"""


@dataclass
class Sent:
    time: float
    sender: str
    dest: str | None
    kind: str
    size: int
    body: Any


@dataclass
class Net:
    seed: int = 0
    loss: float = 0.0
    delay: float = 0.01
    drop: Drop | None = None
    nodes: dict[str, Node] = field(default_factory=dict)
    alive: set[str] = field(default_factory=set)
    sent: list[Sent] = field(default_factory=list)
    executed: list[tuple[str, str, float]] = field(default_factory=list)
    events: list[tuple[float, str, Any]] = field(default_factory=list)
    now: float = 0.0

    def __post_init__(self) -> None:
        self.rng = random.Random(self.seed)
        self._q: list[tuple[float, int, Callable[[float], None]]] = []
        self._n = 0
        self._pending: dict[str, dict[str, float]] = {}

    # ---- building

    def vehicle(
        self,
        node_id: str,
        x: float,
        y: float,
        heading: float = 0.0,
        *,
        kind: str = "ucav",
        config: NodeConfig | None = None,
        library: TaskLibrary | None = None,
    ) -> Node:
        k = vehicle_kind(kind)
        state = VehicleState.full(k, x, y, heading)
        node = Node(
            node_id,
            config or NodeConfig(),
            bidder=VehicleBidder(k, lambda: state),
            library=library,
            rng=random.Random(self.rng.random()),
        )
        return self.add(node)

    def console(self, node_id: str = "op", config: NodeConfig | None = None) -> Node:
        return self.add(Node(node_id, config or NodeConfig(), rng=random.Random(self.rng.random())))

    def add(self, node: Node) -> Node:
        self.nodes[node.id] = node
        self.alive.add(node.id)
        self._pending[node.id] = {}
        self._pump(node.id)
        return node

    def kill(self, node_id: str) -> None:
        self.alive.discard(node_id)

    # ---- driving

    def at(self, t: float, fn: Callable[[float], None]) -> None:
        self._n += 1
        heapq.heappush(self._q, (t, self._n, fn))

    def inject(
        self, node_id: str, template: str, location: tuple[float, float], **params: float
    ) -> str:
        gid = self.nodes[node_id].inject(TaskRequest(template, location, params), self.now)
        self._pump(node_id)
        return gid

    def call(self, node_id: str, fn: Callable[[Node, float], object]) -> None:
        """Run ``fn(node, now)`` on a node now and send what it queued."""
        fn(self.nodes[node_id], self.now)
        self._pump(node_id)

    def run_until(self, t_end: float) -> None:
        while self._q and self._q[0][0] <= t_end:
            t, _, fn = heapq.heappop(self._q)
            self.now = t
            fn(t)
        self.now = t_end

    # ---- internals

    def _pump(self, nid: str) -> None:
        node = self.nodes[nid]
        now = self.now
        for out in node.messages_to_send():
            body = decode(out.data).body
            self.sent.append(Sent(now, nid, out.dest, out.kind, len(out.data), body))
            targets = [out.dest] if out.dest else [k for k in self.nodes if k != nid]
            for dst in targets:
                if dst != nid:
                    if self.loss and self.rng.random() < self.loss:
                        continue
                    if self.drop is not None and self.drop(out.kind, nid, dst, now):
                        continue
                self.at(now + self.delay, lambda t, d=dst, data=out.data: self._deliver(d, data, t))
        while (ev := node.next_event()) is not None:
            self.events.append((now, nid, ev))
            if isinstance(ev, TaskAssigned):
                self._pending[nid][ev.task_id] = ev.values["time"]
                self.at(ev.values["time"], lambda t, n=nid, e=ev: self._execute(n, e.task_id, t))
            elif isinstance(ev, TaskReleased):
                self._pending[nid].pop(ev.task_id, None)
        when = node.get_timer()
        if when is not None:
            self.at(max(when, now), lambda t, n=nid, w=when: self._timer(n, w, t))

    def _deliver(self, nid: str, data: bytes, t: float) -> None:
        if nid in self.alive:
            self.nodes[nid].receive(data, t)
            self._pump(nid)

    def _timer(self, nid: str, when: float, t: float) -> None:
        node = self.nodes[nid]
        if nid in self.alive and node.get_timer() == when:
            node.handle_timer(t)
            self._pump(nid)

    def _execute(self, nid: str, task_id: str, t: float) -> None:
        if nid not in self.alive or self._pending[nid].get(task_id) != t:
            return
        del self._pending[nid][task_id]
        self.nodes[nid].report(Executing(task_id), t)
        self.executed.append((task_id, nid, t))
        self._pump(nid)

    # ---- queries

    def counts(self) -> Counter[str]:
        return Counter(s.kind for s in self.sent)

    def executions(self) -> Counter[str]:
        return Counter(task for task, _, _ in self.executed)

    def stat(self, name: str) -> int:
        return sum(n.stats.get(name, 0) for n in self.nodes.values())
