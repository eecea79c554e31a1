"""What a node knows of each group: slots, groups and the records of what each role is doing."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import msgspec

from collabtask.costs import CostFunction
from collabtask.tasks import (
    Constraint,
    ExecutableTask,
)

from . import _state as st
from ._places import METRES, Places
from ._wire import (
    AwardItem,
    Bid,
    Complete,
    GroupRecord,
    WireConstraint,
    WireRelaxation,
    WireRequest,
    WireSlot,
    WireTask,
    compact_map,
    constraint_to_wire,
)


@dataclass
class _Slot:
    epoch: int = 0
    assignee: str = ""
    values: dict[str, float] = field(default_factory=dict)
    done: bool = False
    lead: str = ""
    last_heard: float = 0.0
    peer: st.Peer = st.Peer.MONITORING
    mine: st.Assignee = st.Assignee.UNASSIGNED
    """Set while this node is (or was) the assignee at the current epoch."""
    accepted_at: float = 0.0
    status_k: int = 0
    asked_for: tuple[int, float] | None = None
    completion_asks: int = 0
    """How many asks for ``asked_for``'s completion report this node made or heard."""
    """(epoch, awarded time) whose missing completion report has been asked for, by
    this node or by a peer it heard."""
    failed: str = ""
    """Why a lead gave the part up (``WireSlot.failed``); set only with ``done``."""
    relaxed: tuple[WireRelaxation, ...] = ()
    """Coupling constraints the award breaks because no assignment could keep them.

    Kept in the wire form the lead wrote: the node relays them and never reasons
    over them, so converting them would buy nothing and risk the bytes."""
    heard_from: float = -math.inf
    """When the assignee itself was last heard about this task (its status or completion)."""
    gate_asks: tuple[int, str, int, float] = (0, "", 0, math.inf)
    """The coupling gate's asks after this task's assignee: (epoch, assignee) of the
    award asked about, how many asks, when the first was sent."""

    def assignee_move(self, event: str) -> None:
        """This node's assignee state of the task, moved by ``event`` (the ASSIGNEE table)."""
        self.mine = st.advance(st.ASSIGNEE, self.mine, event)

    def peer_move(self, event: str) -> None:
        """This node's peer-monitor state of the task, moved by ``event`` (the PEER table)."""
        self.peer = st.advance(st.PEER, self.peer, event)

    def asks(self) -> tuple[int, float]:
        """The gate's asks about the current award: how many, and when the first went out."""
        epoch, assignee, n, first = self.gate_asks
        return (n, first) if (epoch, assignee) == (self.epoch, self.assignee) else (0, math.inf)

    def wire(self, index: int) -> WireSlot:
        return WireSlot(
            index,
            self.epoch,
            self.assignee,
            compact_map(self.values),
            self.done,
            self.lead,
            self.relaxed,
            self.failed,
        )

    def take(self, ws: WireSlot) -> None:
        """Take the assignment a record gives this slot."""
        self.epoch, self.assignee, self.values = ws.epoch, ws.assignee, dict(ws.values)
        self.lead, self.relaxed, self.failed = ws.lead, ws.relaxed, ws.failed

    def take_performed(self, ws: WireSlot) -> None:
        """A record says this part was closed (performed, or given up): learn it, keep it.

        The record's vehicle and values are what was flown; a record without values
        (an older sender's) leaves ours.  A re-offer that moves the parts still ahead
        holds exactly these fixed, so they must not be lost here: a done part without
        values would constrain nothing, and the rest would be planned as if it had
        never flown.
        """
        if ws.values or ws.failed or not self.values:
            self.take(ws)
        self.done = True

    def closed_news(self, ws: WireSlot) -> bool:
        """Whether a record's slot closes this part for us: it was open here, or given
        up here and the record says it was performed after all (performed wins)."""
        return ws.done and (not self.done or bool(self.failed and not ws.failed))


@dataclass
class _Group:
    id: str
    request: WireRequest
    epoch: int = 0
    lead: str = ""
    tasks: list[ExecutableTask] = field(default_factory=list)
    """The executable tasks ``request`` decomposes into, as the domain type."""
    constraints: tuple[Constraint, ...] = ()
    """Their coupling constraints, as the domain type."""
    slots: list[_Slot] = field(default_factory=list)
    lead_heard: float = 0.0
    """Last activity about a not yet decomposed group (re-arms the peer monitor)."""
    challenged_at: float = -math.inf
    watch: st.LeadWatch = st.LeadWatch.SILENT
    """Whether the lead itself answered our last challenge (the LEAD_WATCH table)."""
    pending: WireRequest | None = None
    """A newer version of the request (a modification) not yet decomposed; ``request``
    stays the version ``tasks`` and ``slots`` belong to, so records stay consistent."""
    pending_heard: float = 0.0
    """Last sign that someone leads ``pending`` (its claim, the injector's answer)."""
    history: dict[tuple[str, float, float, str], tuple[str, dict[str, float]]] = field(
        default_factory=dict
    )
    """Executable tasks of earlier versions known performed: (kind, x, y, role) -> by whom."""
    plan: int = 0
    planner: str = ""
    """The plan the slots belong to and its author (``GroupRecord.plan``)."""
    wire_tasks: dict[int, tuple[ExecutableTask, WireTask]] = field(
        default_factory=dict, repr=False, compare=False
    )
    """The wire form of each task: as it came in a record, or as first sent; valid
    while the task it belongs to (by identity) is still ``tasks[i]``."""
    wire_coupling: tuple[tuple[Constraint, ...], tuple[WireConstraint, ...]] | None = field(
        default=None, repr=False, compare=False
    )
    """The wire form of ``constraints`` (kept as ``wire_tasks`` is)."""
    places: Places = field(default=METRES, repr=False, compare=False)
    """The node's geography: how a task this node encodes afresh places its target."""
    seal: bytes = b""
    """The first retraction seal learnt for the group (``WireRequest.seal``), kept
    whatever later copies and versions say: a retraction must match this one."""

    def __post_init__(self) -> None:
        self.seal = self.seal or self.request.seal

    def learn_seal(self, request: WireRequest) -> None:
        """Keep the first seal; an unsealed start (a copy with the seal cut off, or an
        older issuer's) takes the first seal that comes."""
        if not self.seal:
            self.seal = request.seal

    def learn(
        self,
        tasks: Sequence[ExecutableTask],
        wire: Sequence[WireTask],
        constraints: Sequence[Constraint],
        wire_constraints: Sequence[WireConstraint],
    ) -> None:
        """Take a record's tasks and constraints, converted from its ``wire`` forms.

        The wire forms are kept and re-sent verbatim. For what an honest node
        sends that is exactly what :meth:`record` would encode again; a form
        that is not canonical (a hostile peer's ``5.0`` for ``5``, capabilities
        out of order) is re-sent as it came, not normalised, so that what the
        team relays does not depend on who relays it.
        """
        self.tasks = list(tasks)
        self.wire_tasks = {i: tw for i, tw in enumerate(zip(self.tasks, wire, strict=True))}
        self.constraints = tuple(constraints)
        self.wire_coupling = (self.constraints, tuple(wire_constraints))

    def learn_task(self, i: int, task: ExecutableTask, wire: WireTask) -> None:
        """Take task ``i`` from a record (as :meth:`learn` does)."""
        self.tasks[i] = task
        self.wire_tasks[i] = (task, wire)

    def wire_task(self, i: int) -> WireTask:
        """Task ``i`` as it goes on the wire (see :meth:`learn`)."""
        task = self.tasks[i]
        hit = self.wire_tasks.get(i)
        if hit is None or hit[0] is not task:
            hit = self.wire_tasks[i] = (task, self.places.task_to_wire(task, self.request))
        return hit[1]

    def record_tasks(self) -> tuple[WireTask, ...]:
        """Every task as it goes on the wire, in order."""
        return tuple(self.wire_task(i) for i in range(len(self.tasks)))

    def wire_constraints(self) -> tuple[WireConstraint, ...]:
        """The coupling constraints as they go on the wire (see :meth:`learn`)."""
        hit = self.wire_coupling
        if hit is None or hit[0] is not self.constraints:
            hit = self.wire_coupling = (
                self.constraints,
                tuple(constraint_to_wire(c) for c in self.constraints),
            )
        return hit[1]

    def watch_lead(self, event: str, now: float) -> None:
        """The watch over the group's lead, moved by ``event`` at ``now`` (LEAD_WATCH).

        ``lead_heard`` re-arms the peer monitor: any activity about the group
        sets it; a claim in progress (``claim_heard``) only ever moves it later.
        Only the lead itself answers a challenge, and not at the very moment of it.
        """
        if event == "lead_answered" and now <= self.challenged_at:
            event = "activity_heard"
        self.watch = st.advance(st.LEAD_WATCH, self.watch, event)
        self.lead_heard = max(self.lead_heard, now) if event == "claim_heard" else now
        if event == "challenged":
            self.challenged_at = now

    def performed(self) -> dict[tuple[str, float, float, str], tuple[str, dict[str, float]]]:
        """Every executable task of any version this node knows was performed: by whom,
        and with what values (its time and heading, which a new plan must hold fixed)."""
        done = dict(self.history)
        for t, s in zip(self.tasks, self.slots, strict=False):
            if s.done and not s.failed:
                done[_signature(t)] = (s.assignee, dict(s.values))
        return done

    def latest(self) -> WireRequest:
        """The newest version of the request this node knows."""
        return self.pending if self.pending is not None else self.request

    def sealed(self, request: WireRequest) -> WireRequest:
        """``request`` as this node relays it: with the group's first seal, whatever
        seal the copy that taught it carried."""
        if request.seal == self.seal:
            return request
        return msgspec.structs.replace(request, seal=self.seal)

    def record(self) -> GroupRecord:
        return GroupRecord(
            group=self.id,
            request=self.sealed(self.request),
            epoch=self.epoch,
            lead=self.lead,
            tasks=self.record_tasks(),
            constraints=self.wire_constraints(),
            slots=tuple(s.wire(i) for i, s in enumerate(self.slots)),
            plan=self.plan,
            planner=self.planner,
        )

    def completion(self, idx: int, vehicle: str, default_time: float) -> Complete:
        """The completion report of task ``idx`` by ``vehicle``, at its awarded time and
        heading (``default_time`` if it has no awarded time)."""
        s = self.slots[idx]
        return Complete(
            self.id,
            self.epoch,
            idx,
            s.epoch,
            vehicle,
            float(s.values.get("time", default_time)),
            s.values.get("heading"),
        )

    def done(self) -> bool:
        """Every executable task of the newest known version is performed."""
        return self.pending is None and bool(self.slots) and all(s.done for s in self.slots)


@dataclass
class _Injector:
    group: str
    request: WireRequest
    state: st.Injector = st.Injector.OFFERING
    lead: str = ""
    interval: float = 0.0
    modify: bool = False

    def move(self, event: str) -> None:
        """The injector state, moved by ``event`` (the INJECTOR table)."""
        self.state = st.advance(st.INJECTOR, self.state, event)


@dataclass
class _Claim:
    group: str
    index: int
    """-1 for the whole group."""
    epoch: int
    kind: st.ClaimKind
    whole: bool = False
    """Re-offer the rest of the mission with the part (the coupling gate gave it back)."""
    tries: int = 0
    competitors: set[str] = field(default_factory=set)
    state: st.Claim = st.Claim.CLAIMING

    def move(self, event: str) -> None:
        """The claim state, moved by ``event`` (the CLAIM table)."""
        self.state = st.advance(st.CLAIM, self.state, event)


@dataclass
class _Round:
    rid: int
    group: str
    gepoch: int
    epoch: int
    indices: tuple[int, ...]
    tasks: dict[int, ExecutableTask]
    reply_by: float
    state: st.Lead = st.Lead.SOLICITING
    bids: dict[str, dict[int, CostFunction]] = field(default_factory=dict)
    excluded: set[tuple[str, int]] = field(default_factory=set)
    items: dict[int, AwardItem] = field(default_factory=dict)
    accepted: set[int] = field(default_factory=set)
    award_tries: int = 0
    relaxed: int = 0
    """How far the coupling with already-assigned siblings is relaxed: 0 not at all,
    1 their time offsets (the window), 2 everything (also distinct vehicles and
    heading separation)."""
    next_epoch: dict[int, int] = field(default_factory=dict)
    """Task epoch of the next award of each index (raised by every decline)."""

    def move(self, event: str) -> None:
        """The round state, moved by ``event`` (the LEAD table)."""
        self.state = st.advance(st.LEAD, self.state, event)


@dataclass
class _BidState:
    key: tuple[str, int, int, str]
    lead: str
    parts: list[Bid]
    acked: set[int]
    reply_by: float
    state: st.Bidder = st.Bidder.BIDDING

    def move(self, event: str) -> None:
        """The bidder state, moved by ``event`` (the BIDDER table)."""
        self.state = st.advance(st.BIDDER, self.state, event)


def _note_ask(s: _Slot) -> None:
    """Count one ask (ours or a peer's) for the completion report of ``s``'s current award."""
    key = (s.epoch, s.values.get("time", 0.0))
    if s.asked_for != key:
        s.asked_for, s.completion_asks = key, 0
    s.completion_asks += 1


def _signature(task: ExecutableTask) -> tuple[str, float, float, str]:
    """What identifies an executable task across versions of a request: kind, place, role.

    ``+ 0.0`` makes ``-0.0`` ``0.0``, as the wire form (:func:`compact`) does.
    """
    x, y = task.location
    return (task.kind, float(x) + 0.0, float(y) + 0.0, task.name)
