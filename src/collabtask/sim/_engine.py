"""The simulation engine: many CTM nodes, one virtual clock, one fake radio.

Theory of operation
-------------------
The engine is an *adapter* in the sense of DESIGN.md: it feeds nodes input
(``inject`` / ``retract`` / ``modify`` for consoles, ``receive`` for
datagrams, ``report`` for the executor, ``handle_timer``), drains their
output (``messages_to_send``, ``next_event``) and re-arms their timers
(``get_timer``).  It decides nothing about the protocol.

Every node sits in a *slot* named by its id.  A slot's node may be lost (the
slot goes dead: its pending timer and executor callbacks are discarded by an
incarnation check, and datagrams arriving while it is dead are dropped) and
restarted (a **new** :class:`~collabtask.protocol.Node` with the same id and
fresh state, as a rebooted vehicle would be).  Late joiners simply start
late.

After any input to a node the engine *pumps* it: transmits every outgoing
datagram through the :class:`NetworkModel` (a broadcast becomes one copy per
other running node, each lost or delayed independently; partitions are
judged at send time), hands every event to the vehicle's executor, and
schedules ``handle_timer`` at ``get_timer()``.  Timer callbacks carry the
time they were armed for; a re-armed or fired timer makes older callbacks
stale (lazy deletion, so the heap needs no removal).

Determinism: one ``random.Random(seed)`` draws a base from which every
node's ``rng`` (per id and incarnation) and the network's are derived by
string seeding, so adding a vehicle does not perturb the others' streams.
Nothing reads the wall clock except the ``wall_time`` measurement.

Ground truth: an execution is recorded when the executor performs a task
(:meth:`ExecutorHost.perform`).  The report counts completed, duplicated
and lost executable tasks from those records, never from what nodes claim,
and judges every composite's flown plan -- the award each first execution
flew -- against its coupling (:mod:`._coupling`).  Nodes are read only for
what they *declared* of an award (its lead, and the constraints it says it
relaxed), never to decide whether the coupling held.
"""

from __future__ import annotations

import bisect
import dataclasses
import random
import time
from collections.abc import Callable, Mapping
from functools import partial
from typing import Any, Protocol, TypeVar

import msgspec

from collabtask.execution import (
    EXECUTORS,
    BodyReport,
    Crossing,
    ExecutorFactory,
    GiveBack,
    Vehicle,
    VehicleExecutor,
    executor_factory,
)
from collabtask.protocol import (
    SIGNATURE_BYTES,
    Alert,
    DatagramMemo,
    LinkRestored,
    LocalProtocolError,
    Node,
    NodeConfig,
    Outgoing,
    TaskAssigned,
    TaskReleased,
    TaskRequest,
)
from collabtask.tasks import Bidder, TaskLibrary

from ._clock import VirtualClock
from ._collector import rare_collections
from ._config import node_config
from ._coupling import judge_composite
from ._network import DROP_LOSS, NetworkModel
from ._records import award_record, given_up_parts
from ._report import (
    Arrival,
    CompositeRecord,
    CopyCounts,
    CouplingCounts,
    Execution,
    LogEntry,
    Relaxation,
    Report,
    TaskCounts,
)
from ._scenario import Scenario, validate_scenario

T = TypeVar("T")

__all__ = ["NodeFactory", "NodeLike", "Simulation", "SimulationError", "Tap"]

Tap = Callable[[float, str, "str | None", bytes], None]
"""Traffic tap: ``tap(now, sender, dest, data)`` for every datagram transmitted
(``dest`` ``None`` for a broadcast), before the radio loses or delays copies."""


class SimulationError(RuntimeError):
    """The simulation cannot continue (e.g. a node asks for its timer at ``now`` forever)."""


class NodeLike(Protocol):
    """The part of :class:`collabtask.protocol.Node` the simulator drives."""

    def inject(self, request: TaskRequest, now: float) -> str: ...
    def retract(self, task_id: str, now: float) -> None: ...
    def modify(self, task_id: str, request: TaskRequest, now: float) -> None: ...
    def receive(self, data: bytes, now: float) -> None: ...
    def report(self, event: Any, now: float) -> None: ...
    def handle_timer(self, now: float) -> None: ...
    def get_timer(self) -> float | None: ...
    def messages_to_send(self) -> list[Outgoing]: ...
    def next_event(self) -> Any: ...
    @property
    def stats(self) -> Mapping[str, int]: ...


class NodeFactory(Protocol):
    """Builds a node; :class:`collabtask.protocol.Node` itself is one."""

    def __call__(
        self,
        node_id: str,
        config: NodeConfig,
        *,
        bidder: Bidder | None,
        library: TaskLibrary | None,
        rng: random.Random,
    ) -> NodeLike: ...


# A node asking to be woken at `now` this many times in a row is spinning.
_MAX_SPINS = 10_000


class _Slot:
    """One node id: its current instance (if running) and bookkeeping."""

    __slots__ = (
        "assigned",
        "executor",
        "host",
        "id",
        "incarnation",
        "node",
        "spins",
        "timer_at",
        "vehicle",
    )

    def __init__(self, node_id: str, vehicle: Vehicle | None) -> None:
        self.id = node_id
        self.vehicle = vehicle
        """Its scenario entry; ``None`` for an operator console."""
        self.node: NodeLike | None = None
        self.incarnation = 0
        self.timer_at: float | None = None
        self.executor: VehicleExecutor | None = None
        self.host: _Host | None = None
        self.assigned: dict[str, _Award] = {}
        """Task id -> its latest award to this incarnation."""
        self.spins = 0


@dataclasses.dataclass(frozen=True, slots=True)
class _Award:
    """What the engine keeps of the award a vehicle holds (for :class:`Arrival`)."""

    values: Mapping[str, float]
    at: float
    epoch: int
    lead: str
    relaxed: tuple[Relaxation, ...]


class _Host:
    """The :class:`ExecutorHost` of one vehicle incarnation."""

    __slots__ = ("_incarnation", "_sim", "_slot")

    def __init__(self, sim: Simulation, slot: _Slot) -> None:
        self._sim = sim
        self._slot = slot
        self._incarnation = slot.incarnation

    @property
    def now(self) -> float:
        return self._sim.clock.now

    @property
    def vehicle_id(self) -> str:
        return self._slot.id

    @property
    def alive(self) -> bool:
        return self._slot.node is not None and self._slot.incarnation == self._incarnation

    def call_at(self, when: float, fn: Callable[[float], None]) -> None:
        clock = self._sim.clock
        clock.call_at(max(when, clock.now), self._sim._executor_callback, self, fn)

    def report(self, report: BodyReport) -> None:
        if not self.alive:
            return
        if isinstance(report, Crossing):
            self._sim._perform(self._slot, report)
        else:
            self._sim._fail(self._slot, report)


class Simulation:
    """One run of one scenario with one seed; call :meth:`run` once."""

    def __init__(
        self,
        scenario: Scenario,
        seed: int | None = None,
        *,
        node_factory: NodeFactory | None = None,
        executors: Mapping[str, ExecutorFactory] | None = None,
        library: TaskLibrary | None = None,
        log_events: bool = True,
        source: str = "<scenario>",
        tap: Tap | None = None,
    ) -> None:
        self.library = library if library is not None else TaskLibrary.default()
        validate_scenario(scenario, source=source, library=self.library)
        self.scenario = scenario
        self.seed = scenario.seed if seed is None else int(seed)
        self.config = node_config(
            scenario.config,
            source=source,
            library=self.library,
            auth_overhead=SIGNATURE_BYTES if scenario.security.auth else 0,
            origin=scenario.origin,
        )
        if "claim_team" not in scenario.config:
            # The simulator knows its team: the claim back-off spreads over it (an
            # upper bound: late joiners and restarts included).
            team = max(len(scenario.vehicles), 2)
            self.config = dataclasses.replace(self.config, claim_team=team)
        self._datagrams = DatagramMemo()
        """Every node decodes through it: a broadcast is decoded once for all receivers."""
        self._default_node: Callable[..., NodeLike] = partial(Node, memo=self._datagrams)
        """The default node factory (it takes an ``authenticator`` too)."""
        self._node_factory: NodeFactory = node_factory or self._default_node
        self._executors = dict(EXECUTORS if executors is None else executors)
        self._log_events = log_events
        self._tap = tap

        self.clock = VirtualClock()
        master = random.Random(self.seed)
        self._base = master.getrandbits(64)
        self.network = NetworkModel(scenario.network, random.Random(f"{self._base}:network"))

        self._slots: dict[str, _Slot] = {}
        for v in scenario.vehicles:
            self._slots[v.id] = _Slot(v.id, v)
        for o in scenario.operators:
            self._slots[o.id] = _Slot(o.id, None)
        self._running: list[_Slot] = []
        """Slots with a running node, in scenario order (broadcast fan-out order)."""
        self._order = {node_id: i for i, node_id in enumerate(self._slots)}

        self.messages: dict[str, int] = {}
        self.bytes: dict[str, int] = {}
        self.copies = CopyCounts()
        self.executions: list[Execution] = []
        self.given_back = 0
        """Assignments executors gave back (ExecutionFailed)."""
        self.arrivals: list[Arrival] = []
        self.events: list[LogEntry] = []
        self._node_stats: dict[str, int] = {}
        self._composites: dict[str, CompositeRecord] = {}
        """Scenario label -> record (the composite id is in the record)."""
        self._requests: dict[str, tuple[TaskRequest, float]] = {}
        """Composite id -> its latest request and when it was made (the coupling to judge)."""
        self._relaxed_alerts = 0
        self._by_id: dict[str, CompositeRecord] = {}
        self.vehicle_executors: list[tuple[str, int, VehicleExecutor]] = []
        """Every executor built: ``(vehicle id, incarnation, executor)`` (tracks, figures)."""
        self._ran = False

    # ------------------------------------------------------------------ log

    def _log(self, node: str, what: str, task: str = "", detail: str = "") -> None:
        if self._log_events:
            self.events.append(LogEntry(self.clock.now, node, what, task, detail))

    # ------------------------------------------------------------------ schedule

    def _schedule(self) -> None:
        s = self.scenario
        call_at = self.clock.call_at
        for slot in self._slots.values():
            start = slot.vehicle.start if slot.vehicle is not None else self._operator_start(slot)
            call_at(start, self._start, slot, None)
        for f in s.faults:
            call_at(
                f.time, self._lose if f.type == "lost" else self._restart, self._slots[f.vehicle]
            )
        for i in range(len(s.injections)):
            call_at(s.injections[i].time, self._inject, i)
        for r in s.retractions:
            call_at(r.time, self._retract, r)
        for m in s.modifications:
            call_at(m.time, self._modify, m)
        for p in s.network.partitions:
            call_at(p.start, self._partition_edge, "partition", p.groups)
            if p.end <= s.duration:
                call_at(p.end, self._partition_edge, "heal", p.groups)

    def _operator_start(self, slot: _Slot) -> float:
        for o in self.scenario.operators:
            if o.id == slot.id:
                return o.start
        return 0.0  # pragma: no cover - every slot comes from the scenario

    # ------------------------------------------------------------------ lifecycle

    def _start(self, slot: _Slot, _: object) -> None:
        if slot.node is not None:
            return
        slot.incarnation += 1
        slot.timer_at = None
        slot.spins = 0
        slot.assigned = {}
        rng = random.Random(f"{self._base}:{slot.id}:{slot.incarnation}")
        bidder: Bidder | None = None
        if slot.vehicle is not None:
            slot.host = _Host(self, slot)
            factory = executor_factory(slot.vehicle, self._executors)
            slot.executor = factory(slot.vehicle, slot.host)
            self.vehicle_executors.append((slot.id, slot.incarnation, slot.executor))
            bidder = slot.executor.bidder
        slot.node = self._node_factory(
            slot.id, self.config, bidder=bidder, library=self.library, rng=rng
        )
        bisect.insort(self._running, slot, key=lambda s: self._order[s.id])
        self._log(slot.id, "start", detail=f"incarnation {slot.incarnation}")
        self._pump(slot)

    def _lose(self, slot: _Slot, _: object = None) -> None:
        node = slot.node
        if node is None:
            return
        for k, v in node.stats.items():
            self._node_stats[k] = self._node_stats.get(k, 0) + v
        if slot.executor is not None:
            slot.executor.stop()
        slot.node = None
        slot.executor = None
        slot.host = None
        slot.timer_at = None
        self._running.remove(slot)
        self._log(slot.id, "lost")

    def _restart(self, slot: _Slot, _: object) -> None:
        self._lose(slot)
        self._start(slot, None)

    def _partition_edge(self, what: str, groups: object) -> None:
        self._log("network", what, detail=repr(groups))
        if what == "heal":
            # The radios "cognizantly fail" (paper Claim 1): tell every node the
            # link is back so it retransmits its latest status reports.
            for slot in list(self._running):
                node = slot.node
                if node is not None:
                    node.report(LinkRestored(), self.clock.now)
                    self._pump(slot)

    # ------------------------------------------------------------------ operators

    def _inject(self, index: int, _: object) -> None:
        inj = self.scenario.injections[index]
        label = self.scenario.label(index)
        slot = self._slots[inj.operator]
        if slot.node is None:
            self._log(inj.operator, "inject-skipped", detail=f"{label}: operator not running")
            return
        now = self.clock.now
        request = TaskRequest(template=inj.template, location=inj.at, params=dict(inj.params))
        cid = slot.node.inject(request, now)
        record = CompositeRecord(
            id=cid,
            label=label,
            template=inj.template,
            operator=inj.operator,
            injected_at=now,
            parts=[f"{cid}/{i}" for i in range(self._size(inj.template))],
            executed={},
        )
        self._composites[label] = record
        self._by_id[cid] = record
        self._requests[cid] = (request, now)
        self._log(inj.operator, "inject", cid, f"{label}: {inj.template} at {inj.at}")
        self._pump(slot)

    def _size(self, template: str) -> int:
        """Executable tasks a template decomposes into (a bare task kind is one)."""
        if template in self.library.templates:
            return len(self.library.template(template).roles)
        return 1

    def _retract(self, action: Any, _: object) -> None:
        record = self._composites.get(action.task)
        slot = self._slots[action.operator]
        if record is None or slot.node is None:
            self._log(action.operator, "retract-skipped", detail=action.task)
            return
        try:
            slot.node.retract(record.id, self.clock.now)
        except LocalProtocolError as exc:
            # An operator restarted without its journal cannot prove its old tasks.
            self._log(action.operator, "retract-refused", record.id, str(exc))
            return
        record.retracted_at = self.clock.now
        self._log(action.operator, "retract", record.id, action.task)
        self._pump(slot)

    def _modify(self, action: Any, _: object) -> None:
        record = self._composites.get(action.task)
        slot = self._slots[action.operator]
        if record is None or slot.node is None:
            self._log(action.operator, "modify-skipped", detail=action.task)
            return
        inj = next(
            i
            for k, i in enumerate(self.scenario.injections)
            if self.scenario.label(k) == action.task
        )
        template = action.template or inj.template
        request = TaskRequest(
            template=template,
            location=action.at if action.at is not None else inj.at,
            params=dict(action.params if action.params is not None else inj.params),
        )
        slot.node.modify(record.id, request, self.clock.now)
        record.modified_at.append(self.clock.now)
        self._requests[record.id] = (request, self.clock.now)
        record.template = template
        record.parts = [f"{record.id}/{i}" for i in range(self._size(template))]
        self._log(action.operator, "modify", record.id, action.task)
        self._pump(slot)

    # ------------------------------------------------------------------ node I/O

    def _pump(self, slot: _Slot) -> None:
        """Drain a node's output and re-arm its timer (after every input)."""
        node = slot.node
        if node is None:
            return
        while True:
            out = node.messages_to_send()
            for o in out:
                self._transmit(slot, o)
            ev = node.next_event()
            if ev is None:
                break
            self._on_event(slot, ev)
            if slot.node is not node:  # pragma: no cover - executors cannot kill nodes
                return
        when = node.get_timer()
        if when is None:
            slot.timer_at = None
            return
        now = self.clock.now
        if when <= now:
            when = now
            slot.spins += 1
            if slot.spins > _MAX_SPINS:
                raise SimulationError(
                    f"node {slot.id!r} asked for its timer at t={now} {_MAX_SPINS} times in a row"
                )
        else:
            slot.spins = 0
        if when != slot.timer_at:
            slot.timer_at = when
            self.clock.call_at(when, self._timer, slot, (slot.incarnation, when))

    def _timer(self, slot: _Slot, armed: tuple[int, float]) -> None:
        node = slot.node
        if node is None or slot.incarnation != armed[0] or slot.timer_at != armed[1]:
            return  # stale: re-armed, fired already, or the node was lost
        slot.timer_at = None
        node.handle_timer(self.clock.now)
        self._pump(slot)

    def _transmit(self, sender: _Slot, out: Outgoing) -> None:
        kind = out.kind
        data = out.data
        self.messages[kind] = self.messages.get(kind, 0) + 1
        self.bytes[kind] = self.bytes.get(kind, 0) + len(data)
        now = self.clock.now
        if self._tap is not None:
            self._tap(now, sender.id, out.dest, data)
        transit = self.network.transit
        call_at = self.clock.call_at
        deliver = self._deliver
        copies = self.copies
        src = sender.id
        if out.dest is None:
            receivers = [s for s in self._running if s is not sender]
        else:
            dest = self._slots.get(out.dest)
            if dest is None:
                copies.unknown += 1
                return
            if dest is sender:
                # Loopback (a lead bidding on its own solicitation): no radio
                # involved, so no loss or delay; still after this input.
                call_at(now, deliver, dest, data)
                return
            receivers = [dest]
        times: list[float] = []
        targets: list[_Slot] = []
        for r in receivers:
            fate = transit(src, r.id, now)
            if type(fate) is float:
                times.append(now + fate)
                targets.append(r)
            elif fate == DROP_LOSS:
                copies.loss += 1
            else:
                copies.partition += 1
        # One batch for all the copies: delivered in the order one call_at each would give.
        self.clock.call_each(times, deliver, targets, data)

    def _deliver(self, slot: _Slot, data: bytes) -> None:
        node = slot.node
        if node is None:
            self.copies.dead += 1
            return
        self.copies.delivered += 1
        node.receive(data, self.clock.now)
        self._pump(slot)

    # ------------------------------------------------------------------ executor

    def _on_event(self, slot: _Slot, ev: object) -> None:
        if isinstance(ev, TaskAssigned):
            lead, relaxed = award_record(slot.node, ev.task_id, ev.epoch)
            slot.assigned[ev.task_id] = _Award(ev.values, self.clock.now, ev.epoch, lead, relaxed)
            self._note_part(ev.task_id)
            self._log(slot.id, "assigned", ev.task_id, _values(ev.values))
            if slot.executor is not None:
                slot.executor.assigned(ev.task_id, ev.task, ev.values)
        elif isinstance(ev, TaskReleased):
            slot.assigned.pop(ev.task_id, None)
            self._log(slot.id, "released", ev.task_id, ev.reason)
            if slot.executor is not None:
                slot.executor.released(ev.task_id, ev.reason)
        else:
            if isinstance(ev, Alert) and ev.kind == "relaxed":
                self._relaxed_alerts += 1
            if not self._log_events:
                return
            task = getattr(ev, "task_id", None) or getattr(ev, "group", "")
            self._log(slot.id, type(ev).__name__, str(task), _detail(ev))

    def _executor_callback(self, host: _Host, fn: Callable[[float], None]) -> None:
        if host.alive:
            fn(self.clock.now)

    def _perform(self, slot: _Slot, crossing: Crossing) -> None:
        node = slot.node
        assert node is not None
        now = self.clock.now
        task_id, heading = crossing.task_id, crossing.heading
        node.report(crossing.event, now)
        self.executions.append(
            Execution(task=task_id, vehicle=slot.id, time=now, incarnation=slot.incarnation)
        )
        award = slot.assigned.pop(task_id, None)
        values = award.values if award is not None else {}
        self.arrivals.append(
            Arrival(
                task=task_id,
                vehicle=slot.id,
                assigned_time=values.get("time"),
                actual_time=now,
                assigned_heading=values.get("heading"),
                actual_heading=heading,
                awarded_at=None if award is None else award.at,
                epoch=None if award is None else award.epoch,
                lead="" if award is None else award.lead,
                relaxed=() if award is None else award.relaxed,
            )
        )
        self._note_part(task_id)
        record = self._by_id.get(task_id.rpartition("/")[0])
        if record is not None:
            record.executed.setdefault(task_id, []).append(slot.id)
        self._log(slot.id, "executed", task_id)
        self._pump(slot)

    def _fail(self, slot: _Slot, give_back: GiveBack) -> None:
        node = slot.node
        assert node is not None
        slot.assigned.pop(give_back.task_id, None)
        self.given_back += 1
        node.report(give_back.event, self.clock.now)
        self._log(slot.id, "execution failed", give_back.task_id, give_back.reason)
        self._pump(slot)

    def _note_part(self, task_id: str) -> None:
        record = self._by_id.get(task_id.rpartition("/")[0])
        if record is not None and task_id not in record.parts:
            record.parts.append(task_id)

    # ------------------------------------------------------------------ run

    # ------------------------------------------------------------------ stepwise use

    def start(self) -> None:
        """Schedule the scenario and run time 0 (for stepwise use: consoles, notebooks)."""
        if self._ran:
            raise SimulationError("a Simulation runs once; build a new one")
        self._ran = True
        self._schedule()
        self.clock.run_until(0.0)

    def advance_to(self, until: float) -> None:
        """Run the virtual clock up to ``until`` (after :meth:`start`)."""
        if not self._ran:
            raise SimulationError("call start() first")
        self.clock.run_until(until)

    def node(self, node_id: str) -> NodeLike | None:
        """The running node of ``node_id`` (``None`` while it is down or not started)."""
        slot = self._slots.get(node_id)
        return slot.node if slot is not None else None

    def executor(self, vehicle_id: str) -> VehicleExecutor | None:
        """The current executor of ``vehicle_id``, if any."""
        slot = self._slots.get(vehicle_id)
        return slot.executor if slot is not None else None

    def operate(self, node_id: str, command: Callable[[NodeLike, float], T]) -> T:
        """Run ``command(node, now)`` on a running node and send what it queued.

        This is how an operator outside the scenario (a console) injects,
        retracts or modifies: the engine still does all the delivering.
        """
        slot = self._slots.get(node_id)
        if slot is None or slot.node is None:
            raise SimulationError(f"node {node_id!r} is not running")
        result = command(slot.node, self.clock.now)
        self._pump(slot)
        return result

    def run(self) -> Report:
        """Run to the scenario's end and return the report."""
        wall0 = time.perf_counter()
        with rare_collections():
            self.start()
            self.clock.run_until(self.scenario.duration)
        wall = time.perf_counter() - wall0
        for slot in self._running:
            assert slot.node is not None
            for k, v in slot.node.stats.items():
                self._node_stats[k] = self._node_stats.get(k, 0) + v
        coupling = self._judge_coupling()
        return Report(
            scenario=self.scenario.name,
            seed=self.seed,
            sim_time=self.scenario.duration,
            wall_time=wall,
            messages=dict(sorted(self.messages.items())),
            bytes=dict(sorted(self.bytes.items())),
            copies=self.copies,
            tasks=self._count_tasks(),
            composites=list(self._composites.values()),
            executions=self.executions,
            arrivals=self.arrivals,
            node_stats=dict(sorted(self._node_stats.items())),
            callbacks=self.clock.processed,
            coupling=coupling,
            given_back=self.given_back,
            events=self.events,
        )

    def _judge_coupling(self) -> CouplingCounts:
        """Judge every composite's flown plan (``_coupling``), after the last word on relaxations."""
        self._learn_relaxations()
        counts = CouplingCounts(relaxed_alerts=self._relaxed_alerts)
        grace = self.config.t_status
        partitions = self.scenario.network.partitions
        for record in self._composites.values():
            request, at = self._requests[record.id]
            try:
                dec = self.library.decompose(
                    request.template,
                    request.location,
                    now=at,
                    grid=self.config.grid,
                    params=request.params,
                )
            except ValueError:  # pragma: no cover - validated before injection
                continue
            names = [t.name for t in dec.tasks]
            judge_composite(
                record, dec.constraints, names, self.arrivals, partitions, grace, counts
            )
        return counts

    def _learn_relaxations(self) -> None:
        """Add what running nodes know at the end of the awards that were flown.

        A lead may fill a slot's ``relaxed`` after the assignee took the award
        (a record it gossips later); any node's record of the *same* award --
        same task epoch, assignee and values -- counts.
        """
        wanted: dict[tuple[str, int], int] = {}
        for k, a in enumerate(self.arrivals):
            group, _, tail = a.task.rpartition("/")
            if tail.isdigit():
                wanted.setdefault((group, int(tail)), k)
        if not wanted:
            return
        for slot in self._running:
            known = getattr(slot.node, "known_groups", None)
            if known is None:
                continue
            for rec in known():
                for s in rec.slots:
                    at = wanted.get((rec.group, s.index))
                    if at is None or not s.relaxed:
                        continue
                    a = self.arrivals[at]
                    if (
                        s.epoch == a.epoch
                        and s.assignee == a.vehicle
                        and s.values.get("time") == a.assigned_time
                        and s.values.get("heading") == a.assigned_heading
                    ):
                        extra = tuple(
                            Relaxation(constraint=r.constraint, by=float(r.by)) for r in s.relaxed
                        )
                        merged = tuple(dict.fromkeys(a.relaxed + extra))
                        self.arrivals[at] = msgspec.structs.replace(a, relaxed=merged)

    def _count_tasks(self) -> TaskCounts:
        counts = TaskCounts()
        runs: dict[str, int] = {}
        for e in self.executions:
            runs[e.task] = runs.get(e.task, 0) + 1
        given_up = given_up_parts(slot.node for slot in self._running)
        for record in self._composites.values():
            retracted = record.retracted_at is not None
            for part in record.parts:
                counts.injected += 1
                n = runs.get(part, 0)
                if retracted:
                    counts.retracted += 1
                if n >= 1:
                    counts.completed += 1
                if n >= 2:
                    counts.duplicated += 1
                if n == 0 and not retracted:
                    if part in given_up:
                        counts.given_up += 1
                    else:
                        counts.lost += 1
        return counts


def _values(values: Mapping[str, float]) -> str:
    return " ".join(f"{k}={v:g}" for k, v in values.items())


def _detail(ev: object) -> str:
    raw: Any = getattr(ev, "__dataclass_fields__", None) or getattr(ev, "__struct_fields__", ())
    fields: tuple[str, ...] = tuple(raw)
    return " ".join(f"{f}={getattr(ev, f)!r}" for f in fields if f not in ("task_id", "group"))
