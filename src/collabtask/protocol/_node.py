"""The sans-IO Collaborative Tasking Module node.

Theory of operation
-------------------
One :class:`Node` runs on every vehicle and every operator console (paper
Figure 2: "each vehicle and operator console has an identical instance of the
CTM").  It never reads a clock, opens a socket or draws global randomness:
time arrives as ``now`` with every input, randomness comes from the injected
``random.Random``, and output is pulled (``messages_to_send``,
``next_event``, ``get_timer``), as in aioquic.

Knowledge.  Each node keeps, per composite task ("group"), the operator's
request, its decomposition into executable tasks and their coupling
constraints, and one *slot* per executable task: its epoch, assignee, awarded
constraint values and whether it is done.  Every Solicitation, Award, Status
and Challenge carries the sender's whole record of the group, and records are
merged by a rule every node applies identically:

* a higher *group epoch* supersedes everything (the group was re-solicited:
  modification, or its lead lost before awarding);
* within a group epoch, a higher *task epoch* supersedes a slot (the task was
  re-offered after an unanswered challenge);
* two assignees at the same epochs are resolved to the smaller vehicle id.
  This is the paper's partition recovery (Claim 2) made deterministic: every
  node that hears both reports reaches the same verdict, broadcasts a
  challenge carrying it, and the loser releases the task.

Newer knowledge answers older: a node hearing a record at an older group
epoch, or of an older version of a modified request, answers with its own
record or the Modify (one node, after a random moment), so a sender that was
cut off or restarted without memory cannot award again what is already done.

Roles (paper Figure 1; tables in ``_state.py``).  The *injector* broadcasts a
TaskOffer until some vehicle claims the lead, then acknowledges that claim.
The *lead* decomposes the request, solicits bids until ``reply_by``, solves the
assignment over the bids (``collabtask.assign``), broadcasts the award and
collects acknowledgements; a declined (or unanswered) award goes to the next
best bidder by re-solving over the bids already in hand.  A *bidder* answers a
solicitation with its cost functions and retransmits until acknowledged.  The
*assignee* broadcasts a status report every ``t_status`` (phase-jittered),
answers challenges at once, and broadcasts Complete just before execution.
Every other node is a *peer monitor*: after ``t_peer`` without a report it
challenges, and if the challenge goes unanswered it claims the lead at the
next epoch and re-offers the task, with the constraint values of its already
assigned siblings held fixed so that the coupled mission still holds.
"""

from __future__ import annotations

import heapq
import logging
import math
import random
from collections import Counter, deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import msgspec
import numpy as np

from collabtask.assign import Bid as AssignBid
from collabtask.assign import Problem, Solution, solve
from collabtask.costs import Axis, CostFunction, decode_cost, encode_cost, encoded_size
from collabtask.tasks import (
    Bidder,
    Commitment,
    Constraint,
    Decomposition,
    DistinctVehicles,
    ExecutableTask,
    GridSpec,
    HeadingSeparation,
    Placement,
    TaskLibrary,
    TimeOffset,
    TimeWindow,
    coupling_violations,
    reoffer_constraints,
)

from . import _admission as adm
from . import _state as st
from ._auth import Authenticator
from ._events import (
    Alert,
    Event,
    Executing,
    ExecutionFailed,
    LeadAcknowledged,
    LinkRestored,
    Report,
    TaskAssigned,
    TaskCompleted,
    TaskReleased,
    TaskRequest,
    VehicleFix,
    VehicleSeen,
)
from ._wire import (
    MAX_DATAGRAM,
    PROTOCOL_VERSION,
    Award,
    AwardAck,
    AwardItem,
    Bid,
    BidAck,
    Challenge,
    ClaimLead,
    Complete,
    Envelope,
    GroupRecord,
    LeadAck,
    Message,
    Modify,
    Retract,
    Solicitation,
    Status,
    TaskOffer,
    Telemetry,
    WireConstraint,
    WireCost,
    WireError,
    WireRelaxation,
    WireRequest,
    WireSlot,
    WireTask,
    axes_from_wire,
    compact,
    compact_map,
    constraint_from_wire,
    constraint_to_wire,
    datagram_tally,
    decode,
    encode,
    plan_order,
    task_from_wire,
    task_to_wire,
)

__all__ = [
    "BID_FALLBACK",
    "BROADCAST",
    "GridTooLarge",
    "Node",
    "NodeConfig",
    "Outgoing",
    "RemoteProtocolError",
    "bid_sample_limit",
    "check_grid",
]

log = logging.getLogger("collabtask.protocol")

BROADCAST: None = None
"""``Outgoing.dest`` of a message for every node."""

MAX_GROUP_TASKS = 16
GATE_ASKS = 3
"""Asks for a coupled part's missing report before giving one's own part back."""
COMPLETION_ASKS = 3
"""Asks for a completion report nobody heard, before waiting for t_peer."""
MAX_UNCONFIRMED_RETRACTS = 1024
"""Retractions awaiting a second witness (unauthenticated teams) a node remembers."""
MAX_PLAN_JUMP = 64
"""How many re-plans ahead of ours a record's plan may be (each takes a lost part)."""
_TIMER_SLACK = 16
"""Stale timer entries tolerated beyond as many as there are live timers."""
SEQ_BLOCK = 4096
"""A snapshot records the sequence number rounded up to a multiple of this."""
SEQ_SKIP = 100_000
"""How far past the snapshot's sequence number a restored node resumes (replay
protection: beyond anything its crashed self can have sent after saving; a
journal saves within a block, so this leaves ~95,000 messages of slack)."""
VERSION_SHIFT = 16
"""Version v of a request is led at group epochs >= v << VERSION_SHIFT."""
MAX_VERSION = 2**31 >> VERSION_SHIFT
"""Modifications of one task beyond this would overflow the wire's 31-bit epochs."""


BID_FALLBACK: tuple[str, ...] = ("pwl16", "grid8")
"""Encodings a bidder tries, in order, for a cost function its configured encoding cannot
fit in one datagram (docs/protocol.md, "Large bids").  ``grid8`` comes last: its size is
fixed by the grid, so every grid :func:`check_grid` accepts fits in it."""
_SIZING_ENCODING = "grid8"
_LONGEST_NAME = "x" * 64


def _bid_budget(node_id: str, group: str, auth_overhead: int) -> int:
    """Bytes one Bid datagram leaves for its cost functions (envelope and header excluded)."""
    overhead = len(
        encode(
            Envelope(
                PROTOCOL_VERSION,
                node_id,
                2**31,
                1e6,
                Bid(group, 2**31, 2**31, (), 255, 255),
                _LONGEST_NAME,
            )
        )
    )
    if auth_overhead:
        overhead += auth_overhead + 2
    return MAX_DATAGRAM - overhead - 8


def _cost_bytes(encoding: str, data_len: int) -> int:
    """What one cost function takes in a Bid: its samples and its WireCost framing."""
    return data_len + len(encoding) + 8


def bid_sample_limit(auth_overhead: int = 0) -> int:
    """The most samples a cost function can have and be sure to fit one Bid datagram.

    Sized for the longest node id and group name the wire allows, in the
    fallback encoding of fixed size (``grid8``, one byte a sample); with
    authentication, ``auth_overhead`` is the tag's size (64 for Ed25519).
    """
    room = _bid_budget(_LONGEST_NAME, _LONGEST_NAME, auth_overhead)
    header = encoded_size(_SIZING_ENCODING, 0)
    assert header is not None
    return room - _cost_bytes(_SIZING_ENCODING, header)


class GridTooLarge(ValueError):
    """A bid grid some task would need cost functions too large for any datagram on."""

    def __init__(self, samples: int, limit: int, template: str, shape: tuple[int, ...]) -> None:
        dims = " x ".join(str(n) for n in shape)
        super().__init__(
            f"the bid grid gives {template!r} cost functions of {dims} = {samples} samples, "
            f"over the {limit} one datagram holds; use a coarser time or heading step "
            "or a shorter horizon"
        )
        self.samples = samples
        self.limit = limit
        self.template = template
        self.shape = shape


def _check_tasks(tasks: Sequence[ExecutableTask], template: str, limit: int) -> None:
    for t in tasks:
        shape = tuple(a.count for a in t.axes)
        n = math.prod(shape)
        if n > limit:
            raise GridTooLarge(n, limit, template, shape)


def check_grid(grid: GridSpec, library: TaskLibrary, *, auth_overhead: int = 0) -> None:
    """Raise :class:`GridTooLarge` if a task of ``library`` decomposes, on ``grid``, into
    cost functions no bid could carry (template horizons included); else return.

    Adapters call it where a grid is configured, to refuse it there with an error
    naming their option; a node refuses such a request too when it is injected.
    """
    limit = bid_sample_limit(auth_overhead)
    for name in library.templates:
        try:
            dec = library.decompose(name, (0.0, 0.0), now=0.0, grid=grid)
        except ValueError:
            continue  # not about sizes: injecting it reports what is wrong
        _check_tasks(dec.tasks, name, limit)


class RemoteProtocolError(ValueError):
    """A peer sent something well-formed on the wire but meaningless; ``reason`` is its counter."""

    def __init__(self, reason: str, detail: str = "") -> None:
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


@dataclass(frozen=True, slots=True)
class Outgoing:
    """One datagram to transmit.

    ``dest`` is ``None`` for a broadcast, else a node id -- possibly this
    node's own (a lead bidding on its own solicitation): adapters deliver
    such messages back to the node like any other, and they count as traffic,
    as they do in the paper's Claim 3.
    """

    dest: str | None
    data: bytes
    kind: str
    """Message type name (``"Bid"``, ``"Status"`` ...), for accounting."""


@dataclass(frozen=True, slots=True)
class NodeConfig:
    """Protocol timing and policy.  Seconds throughout."""

    t_status: float = 5.0
    """Period of an assignee's status reports (Claim 3's t_status)."""
    status_jitter: float = 0.5
    """Each report is sent up to this many seconds either side of its slot (Claim 1:
    randomised so reports do not synchronise with periodic outages)."""
    t_peer: float | None = None
    """Override every task kind's t_peer (None: use the task's own)."""
    t_bid: float = 1.0
    """How long a lead collects bids (reply_by = solicitation time + t_bid)."""
    t_retry: float = 0.4
    """Retransmission interval for offers, claims, bids and awards."""
    award_tries: int = 6
    """Award transmissions before an unacknowledged award counts as declined."""
    claim_tries: int = 4
    """Claim transmissions waiting for the injector's acknowledgement."""
    t_claim_backoff: float = 0.3
    """Upper bound of the random delay before answering an offer with a claim."""
    t_claim: float = 0.8
    """How long a re-offer claim stands unopposed before the claimer leads."""
    t_challenge: float = 1.5
    """How long a challenger waits for an answer before challenging again."""
    challenge_tries: int = 3
    """Unanswered challenges before the challenger claims the lead."""
    t_resolicit: float = 5.0
    """Back-off before soliciting again when no assignment was feasible (doubles, to 60 s)."""
    t_monitor_spread: float = 1.0
    """Peers challenge up to this much later than t_peer (a per-node offset), so that
    usually one peer challenges and the others hear it and hold back."""
    grid: GridSpec = field(default_factory=GridSpec)
    """The constraint grid leads request cost functions on."""
    solver: str = "exact"
    """Assigner strategy (``collabtask.assign.SOLVERS``)."""
    encoding: str = "grid16"
    """Cost-function encoding for bids (``collabtask.costs.ENCODINGS``)."""
    can_lead: bool | None = None
    """Whether this node claims leads (default: only nodes with a bidder, i.e. vehicles)."""
    t_telemetry: float | None = None
    """Least interval between telemetry broadcasts of the executor's fixes (None: none;
    consoles draw vehicles from them, no protocol decision uses them)."""
    # Admission (docs/security.md, "Admission"; protocol/_admission.py).
    sender_rate: float = 20.0
    """Datagrams per second one sender may sustain at this node (a token bucket; 0: no
    limit).  Honest nodes send well under 1 per second on average, a few in a burst."""
    sender_burst: float = 100.0
    """Datagrams one sender may send at once before ``sender_rate`` applies."""
    max_senders: int = 256
    """Senders whose buckets are tracked; beyond, newcomers share one bucket."""
    max_groups_per_issuer: int = 64
    """Open (not done, not retracted) groups of one issuer a node takes on (0: no cap)."""
    max_groups_per_sender: int = 128
    """Open groups a node takes on first learnt from one sender (0: no cap).  Above the
    per-issuer cap: one honest peer may teach a late joiner the groups of many issuers."""
    max_open_groups: int = 1024
    """Open groups a node holds in all (0: no cap)."""
    area: tuple[float, float, float, float] | None = (-1e6, -1e6, 1e6, 1e6)
    """Operating area ``(xmin, ymin, xmax, ymax)`` in metres: targets outside are refused
    (None: anywhere)."""
    max_task_seconds: float = 3600.0
    """Longest ``t_peer``, duration or deadline a task may ask for."""


# --------------------------------------------------------------------------
# Internal state


@dataclass
class _Slot:
    epoch: int = 0
    assignee: str = ""
    values: dict[str, float] = field(default_factory=dict)
    done: bool = False
    lead: str = ""
    last_heard: float = 0.0
    peer: st.Peer = st.Peer.MONITORING
    mine: st.Assignee | None = None
    """Set while this node is (or was) the assignee at the current epoch."""
    accepted_at: float = 0.0
    status_k: int = 0
    asked_for: tuple[int, float] | None = None
    completion_asks: int = 0
    """How many asks for ``asked_for``'s completion report this node made or heard."""
    """(epoch, awarded time) whose missing completion report has been asked for, by
    this node or by a peer it heard."""
    relaxed: tuple[WireRelaxation, ...] = ()
    """Coupling constraints the award breaks because no assignment could keep them."""
    heard_from: float = -math.inf
    """When the assignee itself was last heard about this task (its status or completion)."""
    gate_asks: tuple[int, str, int, float] = (0, "", 0, math.inf)
    """The coupling gate's asks after this task's assignee: (epoch, assignee) of the
    award asked about, how many asks, when the first was sent."""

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
        )

    def take(self, ws: WireSlot) -> None:
        """Take the assignment a record gives this slot."""
        self.epoch, self.assignee, self.values = ws.epoch, ws.assignee, dict(ws.values)
        self.lead, self.relaxed = ws.lead, ws.relaxed


@dataclass
class _Group:
    id: str
    request: WireRequest
    epoch: int = 0
    lead: str = ""
    tasks: list[WireTask] = field(default_factory=list)
    constraints: tuple[WireConstraint, ...] = ()
    slots: list[_Slot] = field(default_factory=list)
    lead_heard: float = 0.0
    """Last activity about a not yet decomposed group (re-arms the peer monitor)."""
    lead_answered: float = -math.inf
    """When its lead itself was last heard from (only this answers a challenge)."""
    challenged_at: float = -math.inf
    pending: WireRequest | None = None
    """A newer version of the request (a modification) not yet decomposed; ``request``
    stays the version ``tasks`` and ``slots`` belong to, so records stay consistent."""
    pending_heard: float = 0.0
    """Last sign that someone leads ``pending`` (its claim, the injector's answer)."""
    history: dict[tuple[str, float, float, str], str] = field(default_factory=dict)
    """Executable tasks of earlier versions known performed: (kind, x, y, role) -> by whom."""
    plan: int = 0
    planner: str = ""
    """The plan the slots belong to and its author (``GroupRecord.plan``)."""

    def performed(self) -> dict[tuple[str, float, float, str], str]:
        """Every executable task of any version this node knows was performed, and by whom."""
        done = dict(self.history)
        for t, s in zip(self.tasks, self.slots, strict=False):
            if s.done:
                done[_signature(t)] = s.assignee
        return done

    def latest(self) -> WireRequest:
        """The newest version of the request this node knows."""
        return self.pending if self.pending is not None else self.request

    def record(self) -> GroupRecord:
        return GroupRecord(
            group=self.id,
            request=self.request,
            epoch=self.epoch,
            lead=self.lead,
            tasks=tuple(self.tasks),
            constraints=self.constraints,
            slots=tuple(s.wire(i) for i, s in enumerate(self.slots)),
            plan=self.plan,
            planner=self.planner,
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


@dataclass
class _Claim:
    group: str
    index: int
    """-1 for the whole group."""
    epoch: int
    kind: str
    """``offer`` (answering a TaskOffer or Modify; the injector acknowledges) or ``reoffer``."""
    whole: bool = False
    """Re-offer the rest of the mission with the part (the coupling gate gave it back)."""
    tries: int = 0
    competitors: set[str] = field(default_factory=set)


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


@dataclass
class _BidState:
    key: tuple[str, int, int, str]
    lead: str
    parts: list[Bid]
    acked: set[int]
    reply_by: float
    state: st.Bidder = st.Bidder.BIDDING


def _angdist(a: float, b: float) -> float:
    d = abs(a - b) % 360.0
    return min(d, 360.0 - d)


# --------------------------------------------------------------------------


class Node:
    """One CTM instance (vehicle or console).  See the module docstring."""

    def __init__(
        self,
        node_id: str,
        config: NodeConfig | None = None,
        *,
        bidder: Bidder | None = None,
        library: TaskLibrary | None = None,
        rng: random.Random | None = None,
        authenticator: Authenticator | None = None,
    ) -> None:
        if not node_id or len(node_id) > 64:
            raise ValueError("node id must be 1..64 characters")
        self.id = node_id
        self.config = config or NodeConfig()
        self.bidder = bidder
        self.library = library if library is not None else TaskLibrary.default()
        self.rng = rng if rng is not None else random.Random(0)
        self.authenticator = authenticator
        self.can_lead = (
            self.config.can_lead if self.config.can_lead is not None else bidder is not None
        )
        self.stats: Counter[str] = Counter()
        self._seq = 0
        self._out: list[Outgoing] = []
        self._events: deque[Event] = deque()
        self._timers: dict[tuple[Any, ...], float] = {}
        self._heap: list[tuple[float, int, tuple[Any, ...]]] = []
        self._tseq = 0
        self._groups: dict[str, _Group] = {}
        self._tombstones: set[str] = set()
        self._retract_answered: dict[str, float] = {}
        self._retract_witnesses: dict[str, set[str]] = {}
        """Unauthenticated relays of a retraction not yet believed: group -> senders."""
        self._injected: dict[str, _Injector] = {}
        self._claims: dict[tuple[str, int], _Claim] = {}
        self._rounds: dict[int, _Round] = {}
        self._round_of: dict[tuple[str, int], int] = {}
        self._rid = 0
        self._bids: dict[tuple[str, int, int, str], _BidState] = {}
        self._award_answers: dict[tuple[str, int, int, int], bool] = {}
        self._answered: dict[tuple[str, int], float] = {}
        self._sent_costs: dict[
            tuple[str, int, int], tuple[CostFunction, frozenset[str], float]
        ] = {}
        """(group, group epoch, index) -> the cost function bid, the commitments then, when."""
        self._n_injected = 0
        self._boot = self.rng.getrandbits(16)
        self._monitor_offset = self.rng.uniform(0.0, self.config.t_monitor_spread)
        self._resolicits: Counter[tuple[str, tuple[int, ...]]] = Counter()
        self._telemetry_sent = -math.inf
        self._now = 0.0
        self._init_admission()
        self._auth_overhead = authenticator.overhead if authenticator is not None else 0
        self._sample_limit = bid_sample_limit(self._auth_overhead)

    # ------------------------------------------------------------------
    # Public API: inputs

    def inject(self, request: TaskRequest, now: float) -> str:
        """Figure 1a: transmit a new task; returns its (composite) task id."""
        self._now = now
        self._check_request(request, now)
        self._n_injected += 1
        group = f"{self.id}#{self._boot:04x}.{self._n_injected}"
        wreq = WireRequest(
            template=request.template,
            x=compact(float(request.location[0])),
            y=compact(float(request.location[1])),
            params=compact_map(request.params),
            version=0,
            issuer=self.id,
        )
        inj = _Injector(group, wreq, interval=self.config.t_retry)
        self._injected[group] = inj
        self._schedule_monitor(self._groups.setdefault(group, _Group(group, wreq, lead_heard=now)))
        self._send(TaskOffer(group, wreq))
        self._set_timer(("offer", group), now + inj.interval)
        return group

    def retract(self, group: str, now: float) -> None:
        """Withdraw a task at any stage (offered, being bid, assigned, about to execute)."""
        self._now = now
        group = group.split("/")[0]
        inj = self._injected.get(group)
        if inj is not None and inj.state is not st.Injector.RETRACTED:
            inj.state = st.advance(st.INJECTOR, inj.state, "retract")
        self._apply_retract(group)
        self._send(Retract(group))
        # Repeat a few times: a retraction must reach the assignee even over lossy links;
        # afterwards every node holding the tombstone answers stale reports with it.
        self._set_timer(("retract", group, 1), now + self.config.t_retry)

    def modify(self, group: str, request: TaskRequest, now: float) -> None:
        """Change a task underway: the group is re-offered at a new version (and group epoch)."""
        self._now = now
        group = group.split("/")[0]
        if group in self._tombstones:
            raise st.LocalProtocolError(f"task {group} was retracted")
        self._check_request(request, now)
        g = self._groups.get(group)
        old = g.latest() if g else None
        version = (old.version if old else 0) + 1
        if version >= MAX_VERSION:
            raise st.LocalProtocolError(
                f"task {group} was modified {MAX_VERSION - 1} times already"
            )
        wreq = WireRequest(
            template=request.template,
            x=compact(float(request.location[0])),
            y=compact(float(request.location[1])),
            params=compact_map(request.params),
            version=version,
            issuer=old.issuer if old else self.id,
        )
        inj = self._injected.get(group)
        if inj is None:
            inj = _Injector(group, wreq)
            self._injected[group] = inj
        else:
            inj.state = st.advance(st.INJECTOR, inj.state, "modify")
        inj.request, inj.modify, inj.interval, inj.lead = wreq, True, self.config.t_retry, ""
        if g is None:
            g = self._groups[group] = _Group(group, wreq, lead_heard=now)
        self._learn_version(g, wreq, now)
        self._send(Modify(group, wreq))
        self._set_timer(("offer", group), now + inj.interval)

    def _check_request(self, request: TaskRequest, now: float) -> None:
        """Refuse, before anything is sent, a request no lead could decompose."""
        if request.template not in self.library:
            raise st.LocalProtocolError(f"unknown template or task kind {request.template!r}")
        x, y = request.location
        if not (math.isfinite(x) and math.isfinite(y)):
            raise st.LocalProtocolError(f"target location must be finite, got {request.location}")
        wreq = WireRequest(request.template, x, y, dict(request.params))
        problem = adm.request_problem(wreq, self.config.area, self.config.max_task_seconds)
        if problem is not None:
            raise st.LocalProtocolError(f"{request.template}: {problem[1]}")
        try:
            dec = self.library.decompose(
                request.template, (x, y), now=now, grid=self.config.grid, params=request.params
            )
            _check_tasks(dec.tasks, request.template, self._sample_limit)
        except GridTooLarge as exc:
            raise st.LocalProtocolError(str(exc)) from None
        except ValueError as exc:
            raise st.LocalProtocolError(f"{request.template}: {exc}") from None

    def _check_remote_request(self, request: WireRequest, now: float) -> None:
        """An offered request no lead could decompose is refused, not claimed."""
        if request.version >= MAX_VERSION:
            raise RemoteProtocolError("bad_request", f"version {request.version}")
        problem = adm.request_problem(request, self.config.area, self.config.max_task_seconds)
        if problem is not None:
            raise RemoteProtocolError(*problem)
        try:
            self._check_request(
                TaskRequest(request.template, (request.x, request.y), request.params), now
            )
        except st.LocalProtocolError as exc:
            raise RemoteProtocolError("bad_request", str(exc)) from None

    # ------------------------------------------------------------------
    # Admission (protocol/_admission.py): fair shares, bounded groups, plausible fields

    def _init_admission(self) -> None:
        c = self.config
        self._limiter = (
            adm.SenderLimiter(c.sender_rate, max(c.sender_burst, 1.0), max(c.max_senders, 1))
            if c.sender_rate > 0
            else None
        )
        self._ledger = adm.GroupLedger(
            c.max_groups_per_issuer, c.max_groups_per_sender, c.max_open_groups
        )
        self._from: str | None = None
        """Sender of the datagram being handled (None outside ``receive``: our own doing)."""
        self._solicitors: dict[str, set[str]] = {}
        """Group -> every node heard soliciting bids for it: the only ones that award it."""
        grid = c.grid
        reach = max(
            [grid.time_horizon, *(t.horizon or 0.0 for t in self.library.templates.values())]
        )
        # A lead's time axis covers its horizon from its own now, moved at most as far
        # again by a coupling window with assigned siblings; a minute of slack for skew.
        self._reach = 2 * reach + grid.lead_time + 2 * grid.time_step + 60.0

    def _check_origin(self, group: str, request: WireRequest) -> None:
        """A group id its issuer cannot have made, or an implausible request: a forgery."""
        if not adm.issuer_matches(group, request.issuer):
            raise RemoteProtocolError("bad_issuer", f"{group!r} issued by {request.issuer!r}")
        problem = adm.request_problem(request, self.config.area, self.config.max_task_seconds)
        if problem is not None:
            raise RemoteProtocolError(*problem)

    def _admit(self, group: str, request: WireRequest) -> None:
        """Take on a group this node does not hold yet, unless its issuer or sender has too many.

        A group in our own name and boot that we never injected is a forgery or a
        bit-flip of one of ours: we are the one node that knows, so we retract it
        for everyone (and answer its later records with the tombstone).
        """
        if (
            self._from is not None
            and request.issuer == self.id
            and group not in self._injected
            and group.startswith(f"{self.id}#{self._boot:04x}.")
        ):
            self._apply_retract(group)
            self._retract_answered[group] = self._now
            self._send(Retract(group))
            raise RemoteProtocolError("disowned", group)
        over = self._ledger.admit(group, request.issuer, self._from, self._is_open)
        if over is not None:
            raise RemoteProtocolError("too_many_groups", over)

    def _is_open(self, group: str) -> bool:
        g = self._groups.get(group)
        return g is not None and group not in self._tombstones and not g.done()

    def _check_award(self, m: Award, sender: str) -> None:
        """Refuse an award of values nobody can have solicited (e.g. ``time=1e15``).

        The sender must have solicited the group; every item must be plausible (a
        time the grid can reach, a heading on the circle); ours must also lie inside
        the axes of the cost function we bid.
        """
        if sender == self.id:
            return
        if sender not in self._solicitors.get(m.record.group, ()):
            # Only a lead awards, and a lead solicits first.  A node that missed the
            # solicitation learns the assignment from the assignee's status reports, as
            # if the award had been lost; the winner cannot have missed it (it bid).
            raise RemoteProtocolError("unsolicited_award", f"from {sender!r}, not heard soliciting")
        latest = self._now + self._reach
        for item in m.items:
            if item.index >= len(m.record.tasks):
                raise RemoteProtocolError("bad_award", f"index {item.index}")
            problem = adm.slot_problem(item.values, latest)
            if problem is not None:
                raise RemoteProtocolError("bad_award", problem[1])
            sent = self._sent_costs.get((m.record.group, m.record.epoch, item.index))
            if item.vehicle == self.id and sent is not None:
                why = adm.award_problem(item.values, sent[0].axes)
                if why is not None:
                    raise RemoteProtocolError("bad_award", f"task {item.index}: {why}")

    def receive(self, data: bytes, now: float) -> None:
        """Handle one datagram from the network.  Never raises: bad input is counted and dropped.

        Exactly one counter rises per datagram: ``drop.<reason>`` (malformed, or
        well-formed nonsense), ``reject.<reason>`` (authentication), ``ignored.<why>``
        (not for this node), ``error.internal`` (a bug of this node, see
        :meth:`_internal_error`) or ``recv.<Message>`` (handled).
        """
        self._now = now
        try:
            self._receive(data, now)
        except Exception as exc:  # outside the handlers: decoding, authentication
            self._internal_error("receive", exc)

    def _receive(self, data: bytes, now: float) -> None:
        try:
            env = decode(data)
        except WireError as exc:
            self.stats[f"drop.{exc.reason}"] += 1
            log.debug("%s: dropped datagram: %s", self.id, exc)
            return
        if self.authenticator is not None:
            # No size check here: what was signed is re-encoded exactly, whatever its size.
            unsigned = msgspec.msgpack.encode(msgspec.structs.replace(env, auth=b""))
            why = self.authenticator.verify(
                env.sender, env.seq, env.sent_at, unsigned, env.auth, now
            )
            if why is not None:
                self.stats[f"reject.{why}"] += 1
                log.debug("%s: rejected datagram from %r: %s", self.id, env.sender, why)
                return
        if env.dest and env.dest != self.id:
            self.stats["ignored.not_for_me"] += 1
            return
        if env.sender == self.id and not env.dest:
            self.stats["ignored.own_broadcast"] += 1
            return
        if self._limiter is not None and not self._limiter.allow(env.sender, now):
            self.stats["drop.rate_limited"] += 1
            return
        self._from = env.sender
        try:
            self._dispatch(env.body, env.sender, now)
        except RemoteProtocolError as exc:
            self.stats[f"drop.{exc.reason}"] += 1
            log.debug(
                "%s: dropped %s from %s: %s", self.id, type(env.body).__name__, env.sender, exc
            )
        except (ValueError, KeyError, IndexError, OverflowError, ZeroDivisionError) as exc:
            # Well-typed but nonsensical content that slipped past the checks above
            # (a constraint naming a missing task, an axis too short...).  Counted apart
            # from the reasons above so that tests can insist it stays at zero.
            self.stats["drop.semantic"] += 1
            log.warning(
                "%s: rejected %s from %s: %r", self.id, type(env.body).__name__, env.sender, exc
            )
        except Exception as exc:
            self._internal_error(f"{type(env.body).__name__} from {env.sender}", exc)
        else:
            self.stats[f"recv.{type(env.body).__name__}"] += 1
        finally:
            self._from = None

    def report(self, event: Report, now: float) -> None:
        """Input from the executor: performing a task, failing it, the link is back, a fix."""
        self._now = now
        if isinstance(event, VehicleFix):
            self._telemetry(event, now)
            return
        if isinstance(event, LinkRestored):
            for g in self._groups.values():
                for i, s in enumerate(g.slots):
                    if s.mine is st.Assignee.ASSIGNED:
                        self._send(Status(g.record(), i, s.values.get("time", 0.0)))
            return
        gid, idx = self._split_task_id(event.task_id)
        grp = self._groups.get(gid)
        if grp is None or idx >= len(grp.slots) or grp.slots[idx].mine is not st.Assignee.ASSIGNED:
            self.stats["report.stale"] += 1
            return
        g = grp
        s = g.slots[idx]
        if isinstance(event, Executing):
            s.mine = st.advance(st.ASSIGNEE, st.Assignee.ASSIGNED, "executing")
            s.done = True
            self._cancel_timer(("status", gid, idx))
            self._send(
                Complete(
                    gid,
                    g.epoch,
                    idx,
                    s.epoch,
                    self.id,
                    float(s.values.get("time", now)),
                    s.values.get("heading"),
                )
            )
            self._events.append(TaskCompleted(event.task_id, self.id, now))
        else:  # ExecutionFailed: give the task back to the team, not to the floor
            assert isinstance(event, ExecutionFailed)
            self._release(g, idx, "failed")
            self._start_claim(g, idx, "reoffer", now, settle=0.0)

    def handle_timer(self, now: float) -> None:
        """Fire every timer due at or before ``now``.  Never raises (see :meth:`_internal_error`)."""
        self._now = now
        while self._heap and self._heap[0][0] <= now:
            when, _, key = heapq.heappop(self._heap)
            if self._timers.get(key) != when:
                continue  # re-armed or cancelled
            del self._timers[key]
            handler = getattr(self, f"_on_timer_{key[0]}")
            try:
                handler(now, *key[1:])
            except Exception as exc:
                self._internal_error(f"timer {key[0]}", exc)
        self._compact_timers()

    def _internal_error(self, where: str, exc: Exception) -> None:
        """A bug of this node (a guard disagreeing with a state table, say), not of its input.

        Raising it would reach the adapter, which cannot mend it: a runtime would
        skip its pump, a timer loop would die, and the vehicle would fall silent.
        It is counted (``error.internal``, which tests insist stays at zero) and
        logged with its traceback; the node carries on with its other duties.
        Misuse of the public commands (``inject``, ``retract``, ``modify``) still
        raises :class:`LocalProtocolError` to its caller, as h11 does.
        """
        self.stats["error.internal"] += 1
        log.warning("%s: internal error in %s: %r", self.id, where, exc, exc_info=exc)

    # ------------------------------------------------------------------
    # Public API: outputs

    def get_timer(self) -> float | None:
        """Absolute time at which :meth:`handle_timer` wants to be called, if any."""
        while self._heap and self._timers.get(self._heap[0][2]) != self._heap[0][0]:
            heapq.heappop(self._heap)
        return self._heap[0][0] if self._heap else None

    def messages_to_send(self) -> list[Outgoing]:
        out, self._out = self._out, []
        return out

    def next_event(self) -> Event | None:
        return self._events.popleft() if self._events else None

    # ------------------------------------------------------------------
    # Persistence (journals)

    def snapshot(self) -> bytes:
        """This node's durable duties, to be restored after a crash.

        It keeps what must survive a restart: every group it knows (the tasks it
        monitors), which tasks it is assigned and which it has already performed,
        the tasks it injected, the retracted ones, and its sequence counter.
        Rounds in progress are not kept: a lead that restarts mid-round is
        challenged and its task re-offered like any lost lead's.
        """
        groups = []
        for g in self._groups.values():
            mine = tuple(i for i, sl in enumerate(g.slots) if sl.mine is st.Assignee.ASSIGNED)
            done = tuple(i for i, sl in enumerate(g.slots) if sl.mine is st.Assignee.EXECUTED)
            groups.append(_SavedGroup(g.record(), mine, done, g.pending))
        injected = tuple(
            _SavedInjection(i.group, i.request, i.state.value, i.lead)
            for i in self._injected.values()
        )
        snap = _Snapshot(
            self.id,
            # Rounded up to a block, so that sending does not change the snapshot (a
            # journal rewrites it only when duties change); restore skips far ahead.
            -(-self._seq // SEQ_BLOCK) * SEQ_BLOCK,
            self._n_injected,
            self._boot,
            tuple(groups),
            tuple(sorted(self._tombstones)),
            injected,
        )
        return msgspec.msgpack.encode(snap)

    def restore(self, data: bytes, now: float) -> None:
        """Resume from :meth:`snapshot` (on a freshly built node with the same id).

        Assigned tasks are handed to the executor again as ``TaskAssigned``
        events and announced at once with a status report, so peers that were
        about to challenge hear from us; tasks already performed are never
        handed out again.
        """
        self._now = now
        try:
            snap = msgspec.msgpack.decode(data, type=_Snapshot)
        except msgspec.MsgspecError as exc:
            raise ValueError(f"not a node snapshot: {exc}") from None
        if snap.node != self.id:
            raise ValueError(f"snapshot is of node {snap.node!r}, not {self.id!r}")
        # Sequence numbers must keep increasing across the restart (replay protection):
        # skip ahead of anything the crashed incarnation may have sent after the snapshot.
        self._seq = max(self._seq, snap.seq + SEQ_SKIP)
        self._n_injected = max(self._n_injected, snap.injected_count)
        self._boot = snap.boot
        self._tombstones |= set(snap.tombstones)
        for inj in snap.injected:
            self._injected[inj.group] = _Injector(
                inj.group,
                inj.request,
                st.Injector(inj.state),
                inj.lead,
                interval=self.config.t_retry,
            )
            if inj.state == st.Injector.OFFERING.value:
                self._set_timer(("offer", inj.group), now)
        for sg in snap.groups:
            g = self._merge(sg.record, now, answer=False)
            if g is None:
                continue
            if sg.pending is not None and sg.pending.version > g.latest().version:
                # Known modified, not yet led when we crashed: the monitor sees to it.
                self._learn_version(g, sg.pending, now)
            if not g.slots:
                continue
            for i in sg.done:
                if i < len(g.slots):
                    g.slots[i].done = True
                    g.slots[i].mine = st.Assignee.EXECUTED
            for i in sg.mine:
                if i >= len(g.slots) or g.slots[i].done or g.slots[i].assignee != self.id:
                    continue
                sl = g.slots[i]
                sl.mine = st.Assignee.ASSIGNED
                sl.accepted_at, sl.status_k = now, 0
                task = task_from_wire(g.tasks[i])
                self._events.append(TaskAssigned(f"{g.id}/{i}", task, dict(sl.values), sl.epoch))
                self._send(Status(g.record(), i, sl.values.get("time", 0.0)))
                self._schedule_status(g, i, now)
                self._schedule_gate(g, i)
            self._schedule_monitor(g)

    def _telemetry(self, fix: VehicleFix, now: float) -> None:
        period = self.config.t_telemetry
        if period is None or now - self._telemetry_sent < period - 1e-9:
            return
        numbers = [fix.x, fix.y, fix.heading, fix.speed]
        numbers += [v for v in (fix.fuel, fix.capacity) if v is not None]
        if not all(math.isfinite(v) for v in numbers):
            raise ValueError(f"VehicleFix must be finite, got {fix}")
        self._telemetry_sent = now
        pending = sum(
            1 for g in self._groups.values() for s in g.slots if s.mine is st.Assignee.ASSIGNED
        )
        accepted, refused, refusal = datagram_tally(self.stats)
        self._send(
            Telemetry(
                fix.kind[:64],
                compact(round(fix.x, 1)),
                compact(round(fix.y, 1)),
                compact(round(fix.heading % 360.0, 1)),
                compact(round(max(fix.speed, 0.0), 2)),
                None if fix.fuel is None else compact(round(max(fix.fuel, 0.0), 3)),
                None if fix.capacity is None else compact(fix.capacity),
                min(pending, 255),
                accepted,
                refused,
                refusal,
            )
        )

    # ------------------------------------------------------------------
    # Introspection (consoles, tests)

    def known_groups(self) -> list[GroupRecord]:
        """This node's current knowledge of every group, as records."""
        return [g.record() for g in self._groups.values()]

    def assigned(self) -> list[Commitment]:
        """Tasks this vehicle is assigned and has not yet performed."""
        return self._commitments()

    # ------------------------------------------------------------------
    # Sending and timers

    def _send(self, body: Message, dest: str | None = None) -> None:
        self._seq += 1
        env = Envelope(PROTOCOL_VERSION, self.id, self._seq, self._now, body, dest or "")
        kind = type(body).__name__
        data = encode(env)
        if self.authenticator is not None:
            data = encode(msgspec.structs.replace(env, auth=self.authenticator.sign(data)))
        self._out.append(Outgoing(dest, data, kind))
        self.stats[f"sent.{kind}"] += 1

    # Timers.  ``_timers`` maps each armed key to its due time; ``_heap`` holds
    # (due, arming sequence, key) entries, some stale: a key re-armed at another time
    # or cancelled leaves its old entry behind, skipped when it surfaces.  An entry is
    # live if its key is armed at its time; several live entries of one key (armed at
    # t1, t2, t1 again) fire once: the first deletes the key.  Two rules bound the heap
    # by the live timers: re-arming a key at the time it already has pushes nothing
    # (status reports re-arm the peer monitor at an unchanged deadline), and once the
    # entries exceed twice the timers by more than a slack, the heap is rebuilt from
    # each key's earliest live entry -- the one that would have fired, so compaction
    # never changes which timer fires when.

    def _set_timer(self, key: tuple[Any, ...], when: float) -> None:
        if self._timers.get(key) == when:
            return  # already armed then: its entry is in the heap
        self._timers[key] = when
        self._tseq += 1
        heapq.heappush(self._heap, (when, self._tseq, key))
        self._compact_timers()

    def _cancel_timer(self, key: tuple[Any, ...]) -> None:
        if self._timers.pop(key, None) is not None:
            self._compact_timers()

    def _compact_timers(self) -> None:
        if len(self._heap) <= 2 * len(self._timers) + _TIMER_SLACK:
            return
        first: dict[tuple[Any, ...], tuple[float, int, tuple[Any, ...]]] = {}
        for entry in self._heap:
            when, n, key = entry
            if self._timers.get(key) == when and (key not in first or n < first[key][1]):
                first[key] = entry
        self._heap = list(first.values())
        heapq.heapify(self._heap)

    def _jitter(self, spread: float) -> float:
        return self.rng.uniform(-spread, spread) if spread > 0 else 0.0

    # ------------------------------------------------------------------
    # Helpers

    @staticmethod
    def _split_task_id(task_id: str) -> tuple[str, int]:
        gid, _, idx = task_id.rpartition("/")
        if not gid or not idx.isdigit():
            raise st.LocalProtocolError(f"not an executable task id: {task_id!r}")
        return gid, int(idx)

    def _t_peer(self, g: _Group, idx: int) -> float:
        if self.config.t_peer is not None:
            return self.config.t_peer
        if 0 <= idx < len(g.tasks):
            return g.tasks[idx].t_peer
        return max((t.t_peer for t in g.tasks), default=30.0)

    def _challenge_grace(self) -> float:
        """How long a challenge and the claim that may follow take to play out."""
        c = self.config
        return c.t_challenge * c.challenge_tries + c.t_claim + c.t_monitor_spread + 1.0

    def _default_t_peer(self) -> float:
        return self.config.t_peer if self.config.t_peer is not None else 30.0

    def _commitments(self, exclude: tuple[str, int] | None = None) -> list[Commitment]:
        out = []
        for g in self._groups.values():
            for i, s in enumerate(g.slots):
                if s.mine is st.Assignee.ASSIGNED and (g.id, i) != exclude:
                    out.append(
                        Commitment(f"{g.id}/{i}", task_from_wire(g.tasks[i]), dict(s.values))
                    )
        return out

    def _release(self, g: _Group, idx: int, reason: str) -> None:
        s = g.slots[idx]
        if s.mine is st.Assignee.ASSIGNED:
            s.mine = st.advance(
                st.ASSIGNEE,
                s.mine,
                reason
                if reason in ("retracted", "superseded", "displaced", "failed", "modified")
                else "superseded",
            )
            self._cancel_timer(("status", g.id, idx))
            self._events.append(TaskReleased(f"{g.id}/{idx}", reason))
        if s.assignee == self.id and reason != "executed":
            s.assignee = ""
            s.values = {}

    def _schedule_monitor(self, g: _Group) -> None:
        """Arm the peer monitor at the earliest moment a report becomes overdue."""
        if g.id in self._tombstones:
            return
        deadlines = []
        if not g.slots:
            deadlines.append(g.lead_heard + self._default_t_peer() + self._monitor_offset)
        elif g.pending is not None:
            # Modified: the old version's tasks are superseded; watch for a lead of the new.
            self._set_timer(
                ("monitor", g.id), g.pending_heard + self._default_t_peer() + self._monitor_offset
            )
            return
        for i, s in enumerate(g.slots):
            if s.done or s.mine is st.Assignee.ASSIGNED:
                continue
            if self._owns(g, i):
                continue
            deadlines.append(self._deadline(g, i))
        if deadlines:
            self._set_timer(("monitor", g.id), min(deadlines))
        else:
            self._cancel_timer(("monitor", g.id))

    def _deadline(self, g: _Group, idx: int) -> float:
        """When task ``idx``'s reports are overdue (Figure 1e), for this node."""
        s = g.slots[idx]
        due = s.last_heard + self._t_peer(g, idx) + self._monitor_offset
        ask = self._completion_due(s)
        return due if ask is None else min(due, ask)

    def _completion_due(self, s: _Slot) -> float | None:
        """When to ask for a completion report nobody heard, if it comes to that.

        The report is due when the vehicle crosses the target at its awarded
        time.  If nothing was heard of the task since that time, ``t_status``
        later this node asks (a challenge that claims nothing), up to
        ``COMPLETION_ASKS`` times ``t_challenge`` apart, an ask it hears from a
        peer counting as its own: the performer, if still around, repeats its
        report.  So a report every
        copy of which was lost is not left until the performer may be gone
        (``t_peer`` after its last status report).  Only the asking is early:
        an unanswered ask leads to a claim no sooner than ``t_peer`` allows,
        so tasks that expect silence (a long ``t_peer``) keep it.  No message
        in a loss-free run.
        """
        when = s.values.get("time") if s.assignee else None
        if when is None or s.last_heard >= when:
            return None
        asked = s.completion_asks if s.asked_for == (s.epoch, when) else 0
        if asked >= COMPLETION_ASKS:
            return None
        return when + self.config.t_status + self._monitor_offset + asked * self.config.t_challenge

    def _owns(self, g: _Group, idx: int) -> bool:
        """Whether this node is *doing* what the slot's record says it is responsible for.

        A restarted node finds itself named as assignee or lead in its peers'
        records, but without the award accepted or the round in hand it owns
        nothing: it must monitor the task like any peer, not answer for it.
        """
        s = g.slots[idx]
        if s.assignee:
            return s.assignee == self.id and s.mine is st.Assignee.ASSIGNED
        if (s.lead or g.lead) != self.id:
            return False
        rid = self._round_of.get((g.id, idx))
        r = self._rounds.get(rid) if rid is not None else None
        return r is not None and r.state not in (st.Lead.DONE, st.Lead.ABANDONED)

    def _responsible(self, g: _Group, idx: int) -> str:
        s = g.slots[idx]
        return s.assignee or s.lead or g.lead

    def _heard(self, g: _Group, idx: int, now: float) -> None:
        s = g.slots[idx]
        s.last_heard = now
        if s.peer in (st.Peer.CHALLENGING, st.Peer.CLAIMING):
            s.peer = st.advance(st.PEER, s.peer, "status_heard")
            claim = self._claims.get((g.id, idx))
            if claim is not None and claim.kind == "reoffer":
                self._drop_claim(claim)

    # ------------------------------------------------------------------
    # Dispatch

    def _dispatch(self, body: Message, sender: str, now: float) -> None:
        wrong = adm.role_problem(body, sender)
        if wrong is not None:
            raise RemoteProtocolError("wrong_role", wrong)
        handler = getattr(self, f"_on_{type(body).__name__}")
        handler(body, sender, now)

    def _answer_tombstone(self, group: str, now: float) -> bool:
        """If ``group`` was retracted, tell the sender (rate-limited) and return True."""
        base = group.split("/")[0]
        if base not in self._tombstones:
            return False
        last = self._retract_answered.get(base, -math.inf)
        if now - last >= self.config.t_retry:
            self._retract_answered[base] = now
            self._send(Retract(base))
        self.stats["answered.retracted"] += 1
        return True

    # ---- knowledge merge --------------------------------------------

    def _validate(self, rec: GroupRecord) -> None:
        try:
            self._check_record(rec)
        except ValueError as exc:
            if isinstance(exc, RemoteProtocolError):
                raise
            raise RemoteProtocolError("bad_record", str(exc)) from None
        if rec.group not in self._groups:
            self._admit(rec.group, rec.request)

    def _check_record(self, rec: GroupRecord) -> None:
        n = len(rec.tasks)
        if n > MAX_GROUP_TASKS:
            raise RemoteProtocolError("bad_record", f"{n} tasks")
        if not (math.isfinite(rec.request.x) and math.isfinite(rec.request.y)):
            raise RemoteProtocolError("bad_record", "non-finite target location")
        if not all(math.isfinite(v) for v in rec.request.params.values()):
            raise RemoteProtocolError("bad_record", "non-finite parameter")
        self._check_origin(rec.group, rec.request)
        latest = self._now + self._reach
        known = self._groups.get(rec.group)
        # Status reports repeat the same tasks and constraints every few seconds: what
        # equals what we already hold was checked when it first arrived.
        same = known is not None and tuple(known.tasks) == rec.tasks
        if not (same and known is not None and known.constraints == rec.constraints):
            for c in rec.constraints:
                constraint_from_wire(c, n)
        seen = set()
        for s in rec.slots:
            if s.index >= n or s.index in seen:
                raise RemoteProtocolError("bad_record", f"slot index {s.index}")
            if not all(math.isfinite(v) for v in s.values.values()):
                raise RemoteProtocolError("bad_record", "non-finite constraint value")
            problem = adm.slot_problem(s.values, latest)
            if problem is not None:
                raise RemoteProtocolError(*problem)
            seen.add(s.index)
        if not same:
            for t in rec.tasks:
                task_from_wire(t)
                problem = adm.task_problem(
                    t, self.config.area, self.config.max_task_seconds, latest
                )
                if problem is not None:
                    raise RemoteProtocolError(*problem)

    def _merge(self, rec: GroupRecord, now: float, *, answer: bool = True) -> _Group | None:
        """Merge a peer's record of a group into ours (see the module docstring).

        Versions of the request spread with the records, both ways: a record of a
        newer version than any we know teaches it to us (as its Modify would), and
        a sender behind our newest version is told (``answer``: the Modify again).
        """
        g = self._merge_epochs(rec, now)
        if g is None:
            return None
        latest = g.latest()
        if rec.request.version > latest.version:
            self._check_remote_request(rec.request, now)
            self._learn_version(g, rec.request, now)
            self._offer_claim(g, now)
        elif rec.request.version < latest.version and answer and g.pending is not None:
            # (Without a pending version our record is of the newer version, at a
            # newer group epoch: the stale sender was answered with it above.)
            self._answer_version(g, now)
        self._injector_learns(g)
        return g

    def _injector_learns(self, g: _Group) -> None:
        """An injector still offering stops once any record shows its version led.

        Its acknowledgement answers a claim; but a lead may have claimed while the
        injector was cut off and be lost since, and then only records tell it.
        """
        inj = self._injected.get(g.id)
        if (
            inj is not None
            and inj.state is st.Injector.OFFERING
            and g.request.version == inj.request.version
            and (g.slots or g.lead)
        ):
            inj.state = st.advance(st.INJECTOR, inj.state, "claim_received")
            inj.lead = g.lead
            self._cancel_timer(("offer", g.id))
            self._events.append(LeadAcknowledged(g.id, g.lead))

    def _merge_epochs(self, rec: GroupRecord, now: float) -> _Group | None:
        if self._answer_tombstone(rec.group, now):
            return None
        self._validate(rec)
        g = self._groups.get(rec.group)
        if g is None or (not g.slots and rec.tasks) or rec.epoch > g.epoch:
            if g is not None and g.slots:
                for i, s in enumerate(g.slots):
                    if s.mine is st.Assignee.ASSIGNED:
                        new = next((x for x in rec.slots if x.index == i), None)
                        if new is None or new.assignee != self.id:
                            self._release(g, i, "superseded")
                self._abandon_rounds(g.id, below=rec.epoch)
            claim = self._claims.get((rec.group, -1))
            if claim is not None and claim.epoch <= rec.epoch:
                self._drop_claim(claim)  # someone already leads at (or past) our epoch
            old_mine = {i: s for i, s in enumerate(g.slots)} if g is not None else {}
            g2 = _Group(
                rec.group, rec.request, rec.epoch, rec.lead, list(rec.tasks), rec.constraints
            )
            g2.plan, g2.planner = rec.plan, rec.planner
            if g is not None:
                g2.history = g.performed()
                if g.latest().version > rec.request.version:
                    g2.pending, g2.pending_heard = g.latest(), g.pending_heard or now
            g2.slots = [_Slot(last_heard=now) for _ in rec.tasks]
            for ws in rec.slots:
                s = g2.slots[ws.index]
                s.take(ws)
                s.done = ws.done
                prev = old_mine.get(ws.index)
                if ws.done and not (prev is not None and prev.done):
                    self._learnt_done(g2, ws, now)
                if (
                    prev is not None
                    and prev.mine is st.Assignee.ASSIGNED
                    and ws.assignee == self.id
                    and g is not None
                    and g.epoch == rec.epoch
                ):
                    s.mine = prev.mine
            g2.lead_heard = now
            self._groups[rec.group] = g2
            self._carry_performed(g2, now)
            self._schedule_monitor(g2)
            return g2
        if rec.epoch < g.epoch:
            # The sender missed a re-offer or modification of the whole group (it was
            # cut off, or restarted and was handed the task by an injector that was):
            # tell it, or it may award again what the newer epoch already did.
            self.stats["stale.group_epoch"] += 1
            self._answer_record(g, now)
            return g
        if rec.lead and not g.lead:
            g.lead = rec.lead
        order = plan_order((rec.plan, rec.planner), (g.plan, g.planner)) if rec.tasks else 0
        if order > 0 and rec.plan > g.plan + MAX_PLAN_JUMP:
            # A plan far ahead of ours (each re-plan takes a lost part): a forgery or a
            # bit-flip, which taken whole would discard the team's real plan.
            raise RemoteProtocolError("implausible", f"plan {rec.plan} by {rec.planner!r}")
        if (
            order > 0
            and self.authenticator is None
            and self._from not in (rec.planner, *(ws.assignee for ws in rec.slots))
        ):
            # Without keys a record's names cost nothing: a newer plan is taken from its
            # planner or one of its assignees (their own reports carry it after a heal),
            # not from any relay -- a flipped count in a relayed copy would otherwise
            # discard the team's real plan.  Only what it says was performed is taken.
            self.stats["plan.not_from_its_makers"] += 1
            self._learn_performed(g, rec)
            order = -2
        if order > 0:
            self._adopt_plan(g, rec, now)
        elif order == -1:
            # A plan that lost (the sender was cut off while the group was re-planned, or
            # two leads re-planned it at once): none of its assignments are taken, only
            # what it knows was performed; the sender is told of the plan that won.
            self.stats["stale.plan"] += 1
            self._learn_performed(g, rec)
            self._answer_record(g, now)
        for ws in rec.slots if order == 0 else ():
            s = g.slots[ws.index]
            if s.done:
                continue
            if ws.done:
                s.done = True
                self._learnt_done(g, ws, now)
                if s.mine is st.Assignee.ASSIGNED:
                    self._release(g, ws.index, "superseded")
                continue
            if ws.epoch > s.epoch:
                if s.mine is st.Assignee.ASSIGNED and ws.assignee != self.id:
                    self._release(g, ws.index, "superseded")
                s.take(ws)
                g.tasks[ws.index] = rec.tasks[ws.index]
                s.last_heard = now
            elif ws.epoch == s.epoch:
                if (
                    ws.assignee
                    and s.assignee
                    and ws.assignee != s.assignee
                    and self.authenticator is None
                    and self._from not in (ws.assignee, rec.planner, s.assignee)
                ):
                    # Without keys, a relayed copy naming another assignee at our epoch is
                    # as likely a flipped name as news: only the vehicles concerned and
                    # the planner are believed.
                    self.stats["plan.not_from_its_makers"] += 1
                elif ws.assignee and s.assignee and ws.assignee != s.assignee:
                    # Two assignees for one task (partition recovery, Claim 2).
                    winner = min(ws.assignee, s.assignee)
                    self.stats["duplicate.resolved"] += 1
                    self._events.append(
                        Alert(
                            "duplicate",
                            g.id,
                            ws.index,
                            f"{s.assignee} and {ws.assignee}: {winner} keeps it",
                        )
                    )
                    if winner != s.assignee:
                        if s.mine is st.Assignee.ASSIGNED:
                            self._release(g, ws.index, "superseded")
                        s.assignee, s.values = ws.assignee, dict(ws.values)
                        s.relaxed = ws.relaxed
                elif ws.assignee and not s.assignee:
                    s.assignee, s.values, s.relaxed = ws.assignee, dict(ws.values), ws.relaxed
                    s.last_heard = now
                if ws.lead and not s.lead:
                    s.lead = ws.lead
            elif ws.assignee and ws.assignee != s.assignee:
                # The sender believes in an older assignment (it was cut off while the
                # task was re-offered).  Whoever is responsible now tells it.
                self.stats["stale.slot_epoch"] += 1
                if self._owns(g, ws.index):
                    self._throttled_status(g, ws.index, now)
        for ws in rec.slots:
            if g.slots[ws.index].done and not ws.done:
                # The sender thinks a completed task is pending (it missed the report).
                self._answer_done(g, ws.index, now)
        self._schedule_monitor(g)
        return g

    def _adopt_plan(self, g: _Group, rec: GroupRecord, now: float) -> None:
        """Take a newer plan of the group whole: its assignments replace ours, slot by slot.

        Whole plans, never a mixture (docs/protocol.md): each plan is made by one
        lead around the assignments it held fixed, so keeping parts of two plans
        breaks the coupling that either one kept.  What either side knows was
        performed stays performed.  Rounds this node leads for the group belong
        to the plan that lost and are abandoned; an assignment of ours the new
        plan does not give us, with the same values, is released.
        """
        given = {ws.index: ws for ws in rec.slots}
        discarded = False
        for i, s in enumerate(g.slots):
            ws = given.get(i, WireSlot(i, 0))
            if s.done:
                continue  # performed is performed, whatever the plan
            same = ws.assignee == s.assignee and dict(ws.values) == s.values
            if s.assignee and not same and ws.epoch <= s.epoch:
                discarded = True  # our plan had this part differently, and no older
            if s.mine is st.Assignee.ASSIGNED and not (same and ws.assignee == self.id):
                self._release(g, i, "superseded")
            s.take(ws)
            s.done = ws.done
            if ws.done:
                self._learnt_done(g, ws, now)
            g.tasks[i] = rec.tasks[i]
            s.last_heard = now
        if discarded:
            self.stats["plan.discarded"] += 1
            self._events.append(
                Alert(
                    "duplicate",
                    g.id,
                    -1,
                    f"two plans met: {rec.planner}'s plan {rec.plan} kept whole over "
                    f"{g.planner or 'an unled'} plan {g.plan}",
                )
            )
        g.plan, g.planner = rec.plan, rec.planner
        self.stats["plan.adopted"] += 1
        for r in list(self._rounds.values()):
            if r.group == g.id and r.state not in (st.Lead.DONE, st.Lead.ABANDONED):
                r.state = st.advance(st.LEAD, r.state, "superseded")
                self._forget_round(r)

    def _learn_performed(self, g: _Group, rec: GroupRecord) -> None:
        """Take from a record of a plan that lost only which of its parts were performed."""
        for ws in rec.slots:
            s = g.slots[ws.index]
            if ws.done and not s.done:
                if s.mine is st.Assignee.ASSIGNED:
                    self._release(g, ws.index, "superseded")
                s.take(ws)
                s.done = True
                self._learnt_done(g, ws, self._now)

    def _learnt_done(self, g: _Group, ws: WireSlot, now: float) -> None:
        """Say so when a record teaches this node that a part was performed."""
        self._events.append(
            TaskCompleted(f"{g.id}/{ws.index}", ws.assignee, float(ws.values.get("time", now)))
        )

    def _carry_performed(self, g: _Group, now: float) -> None:
        """Mark done the tasks of a new version identical to ones already performed.

        A modification replaces the task, but an executable task identical (kind,
        place, role) to one performed under an earlier version is not done again.
        A node that knows of it says so (a completion report under the new epoch),
        so that a lead that never heard of it -- one restarted without memory --
        learns it before awarding.
        """
        for i, t in enumerate(g.tasks):
            by = g.history.get(_signature(t))
            s = g.slots[i]
            if by is None or s.done:
                continue
            if s.mine is st.Assignee.ASSIGNED:
                self._release(g, i, "superseded")
            s.done, s.assignee, s.values = True, by or self.id, {}
            self._answer_done(g, i, now)

    def _abandon_rounds(self, group: str, below: int) -> None:
        for r in list(self._rounds.values()):
            if (
                r.group == group
                and r.gepoch < below
                and r.state not in (st.Lead.DONE, st.Lead.ABANDONED)
            ):
                r.state = st.advance(st.LEAD, r.state, "superseded")
                self._forget_round(r)
        for _key, c in list(self._claims.items()):
            if c.group == group and c.kind == "reoffer":
                self._drop_claim(c)

    # ---- injection: Figure 1a/1b -------------------------------------

    def _on_TaskOffer(self, m: TaskOffer, sender: str, now: float) -> None:
        if self._answer_tombstone(m.group, now):
            return
        self._check_origin(m.group, m.request)
        if sender != m.request.issuer:
            # Only the injector offers (inject, _on_timer_offer): anyone else's offer
            # is a replay or forgery under another id.
            raise RemoteProtocolError("bad_issuer", f"offer of {m.group!r} from {sender!r}")
        self._check_remote_request(m.request, now)
        g = self._groups.get(m.group)
        if g is None:
            self._admit(m.group, m.request)
            g = self._groups[m.group] = _Group(m.group, m.request, lead_heard=now)
            self._schedule_monitor(g)
        elif g.lead or g.slots:
            # Already led: the injector missed our part of the handshake.  The lead
            # (only) repeats its claim so the injector can acknowledge it.
            if g.lead == self.id:
                self._send(ClaimLead(m.group, g.epoch, -1, g.record()))
            return
        self._offer_claim(g, now)

    def _on_Modify(self, m: Modify, sender: str, now: float) -> None:
        if self._answer_tombstone(m.group, now):
            return
        self._check_origin(m.group, m.request)
        self._check_remote_request(m.request, now)
        g = self._groups.get(m.group)
        if g is None:
            self._admit(m.group, m.request)
            g = self._groups[m.group] = _Group(m.group, m.request, lead_heard=now)
            self._offer_claim(g, now)
            return
        if m.request.version <= g.latest().version:
            if m.request.version == g.latest().version:
                self._cancel_timer(("answer_version", g.id))  # someone else told them
                if g.pending is None and g.slots and g.lead != self.id:
                    # Already decomposed and led: the sender (a console whose Modify
                    # went out before it was cut off) learns how far it got.
                    self._answer_record(g, now)
            # Already known.  If this node leads the new version, repeat the claim.
            led = g.request.version == m.request.version and g.lead == self.id
            if led and self._claims.get((g.id, -1)) is None:
                self._send(ClaimLead(m.group, g.epoch, -1, g.record()))
            return
        self._learn_version(g, m.request, now)
        self._offer_claim(g, now)

    def _learn_version(self, g: _Group, request: WireRequest, now: float) -> None:
        """A modification: stop any round of the old version; keep it until the new one is led.

        An assignee of the old version stops at once unless the new version asks
        for the very same task (kind, place, role): a vehicle does not fly to a
        target the operator has moved.  The same task is kept, and if performed
        before the new version is led, counts for it.
        """
        if g.slots:
            g.pending, g.pending_heard = request, now
            mine = [i for i, sl in enumerate(g.slots) if sl.mine is st.Assignee.ASSIGNED]
            if mine:
                wanted = self._signatures(request, now)
                for i in mine:
                    if wanted is not None and _signature(g.tasks[i]) not in wanted:
                        self._release(g, i, "modified")
        else:
            g.request = request
            g.lead_heard = now
        g.lead = ""
        self._abandon_rounds(g.id, below=2**31)
        self._schedule_monitor(g)

    def _decompose(self, request: WireRequest, now: float) -> Decomposition:
        """Decompose a request as a lead would (raises ``ValueError`` if it cannot)."""
        return self.library.decompose(
            request.template,
            (request.x, request.y),
            now=now,
            grid=self.config.grid,
            params=request.params,
        )

    def _signatures(
        self, request: WireRequest, now: float
    ) -> set[tuple[str, float, float, str]] | None:
        """The executable tasks a request decomposes into (None: it cannot be decomposed)."""
        try:
            dec = self._decompose(request, now)
        except ValueError:
            return None
        return {_signature(task_to_wire(t)) for t in dec.tasks}

    def _answer_version(self, g: _Group, now: float) -> None:
        """Someone reports an older version of a modified task: repeat the Modify.

        As with completion reports, one node answers: each waits a random moment
        and stays silent if it hears the same Modify first.
        """
        key = ("answer_version", g.id)
        if key not in self._timers:
            delay = self.rng.uniform(0.05, self.config.t_claim_backoff + 0.05)
            self._set_timer(key, now + delay)

    def _on_timer_answer_version(self, now: float, group: str) -> None:
        g = self._groups.get(group)
        if g is None or group in self._tombstones:
            return
        last = self._answered.get((group, -2), -math.inf)
        if now - last < self.config.t_retry:
            return
        self._answered[(group, -2)] = now
        self.stats["answered.version"] += 1
        self._send(Modify(group, g.latest()))

    def _offer_claim(self, g: _Group, now: float) -> None:
        latest = g.latest()
        if not self.can_lead or (latest.template not in self.library):
            return
        key = (g.id, -1)
        if key in self._claims:
            return
        # Each version of the request owns its own range of group epochs, so a node that
        # never heard the old version's epochs still leads the new one above all of them.
        epoch = max(g.epoch + 1 if g.slots else g.epoch, latest.version << VERSION_SHIFT)
        self._claims[key] = _Claim(g.id, -1, epoch, "offer")
        # Back off a random moment so that usually one vehicle answers (Claim 3 counts one).
        self._set_timer(("claim", g.id, -1), now + self.rng.uniform(0, self.config.t_claim_backoff))

    def _on_ClaimLead(self, m: ClaimLead, sender: str, now: float) -> None:
        if self._answer_tombstone(m.group, now):
            return
        g = self._groups.get(m.group)
        if m.record is not None:
            # A claimer of a newer version than its record (it learnt a Modify) is not
            # behind: do not answer its record with the Modify.
            newer = g is not None and m.epoch >= g.latest().version << VERSION_SHIFT
            g = self._merge(m.record, now, answer=not newer)
            if g is None:
                return
        if g is None:
            raise RemoteProtocolError("unknown_group")
        if g.pending is not None and m.index < 0 and m.epoch >= g.pending.version << VERSION_SHIFT:
            g.pending_heard = now  # someone is taking the newer version on
        inj = self._injected.get(m.group)
        current = inj is not None and m.epoch >= inj.request.version << VERSION_SHIFT
        if m.index < 0 and inj is not None and current and inj.state is not st.Injector.RETRACTED:
            # Figure 1a: acknowledge the first claimer (of the current version: a late
            # claim of the request before a modification does not answer the
            # modification); repeat the same answer to later claimers.
            if inj.state is st.Injector.OFFERING:
                inj.state = st.advance(st.INJECTOR, inj.state, "claim_received")
                inj.lead = sender
                self._cancel_timer(("offer", m.group))
                self._events.append(LeadAcknowledged(m.group, sender))
            self._send(LeadAck(m.group, inj.lead))
        claim = self._claims.get((m.group, m.index))
        if claim is not None and sender != self.id and m.epoch >= claim.epoch:
            if claim.kind == "offer" and claim.tries == 0:
                self._drop_claim(claim)  # someone answered first: stay a peer
            else:
                claim.competitors.add(sender)
        if m.index < 0:
            g.lead_heard = now
            if sender == g.lead:
                g.lead_answered = now
        elif m.index < len(g.slots):
            s = g.slots[m.index]
            s.last_heard = now  # a claim in progress: do not pile on with our own challenge
            if s.mine is st.Assignee.ASSIGNED and m.epoch > s.epoch:
                # We are alive and assigned: object at once with a status report.
                self._send(Status(g.record(), m.index, s.values.get("time", 0.0)))
            self._schedule_monitor(g)

    def _on_LeadAck(self, m: LeadAck, sender: str, now: float) -> None:
        if self._answer_tombstone(m.group, now):
            return
        g = self._groups.get(m.group)
        if g is None:
            return
        claim = self._claims.get((m.group, -1))
        g.lead_heard = now
        if g.pending is not None:
            g.pending_heard = now
        if claim is not None and claim.kind == "offer":
            self._drop_claim(claim)
            if m.lead == self.id:
                self._lead_group(g, claim.epoch, now)
            else:
                g.lead = m.lead
        elif m.lead == self.id and g.lead != self.id and self.can_lead:
            # The injector's word is final, even if we had given up our claim.
            self._lead_group(g, g.epoch + 1 if g.slots else g.epoch, now)
        elif m.lead != self.id and not g.slots:
            g.lead = m.lead
        self._schedule_monitor(g)

    def _on_timer_offer(self, now: float, group: str) -> None:
        inj = self._injected.get(group)
        if inj is None or inj.state is not st.Injector.OFFERING:
            return
        g = self._groups.get(group)
        if inj.modify:
            self._send(Modify(group, inj.request))
        else:
            self._send(TaskOffer(group, inj.request))
        if g is not None:
            g.lead_heard = now
        inj.interval = min(inj.interval * 1.5, 5.0)
        self._set_timer(("offer", group), now + inj.interval)

    def _on_timer_retract(self, now: float, group: str, n: int) -> None:
        self._send(Retract(group))
        if n < 3:
            self._set_timer(("retract", group, n + 1), now + self.config.t_retry * (2**n))

    def _drop_claim(self, claim: _Claim) -> None:
        self._claims.pop((claim.group, claim.index), None)
        self._cancel_timer(("claim", claim.group, claim.index))
        g = self._groups.get(claim.group)
        if g is not None:
            if 0 <= claim.index < len(g.slots):
                s = g.slots[claim.index]
                if s.peer is st.Peer.CLAIMING:
                    s.peer = st.advance(st.PEER, s.peer, "claim_lost")
            self._schedule_monitor(g)

    def _start_claim(
        self,
        g: _Group,
        idx: int,
        kind: str,
        now: float,
        settle: float | None = None,
        *,
        whole: bool = False,
    ) -> None:
        """Claim the lead of a task (idx >= 0) or group (idx < 0) to re-offer it."""
        if not self.can_lead:
            return
        key = (g.id, idx)
        if key in self._claims:
            return
        if idx >= 0:
            epoch = g.slots[idx].epoch + 1
        else:
            # A group re-offer leads the newest version known, in that version's epochs.
            epoch = max(g.epoch + 1, g.latest().version << VERSION_SHIFT)
        claim = _Claim(g.id, idx, epoch, kind, whole)
        self._claims[key] = claim
        self._send(ClaimLead(g.id, epoch, idx, g.record()))
        claim.tries = 1
        if idx >= 0:
            g.slots[idx].peer = st.advance(st.PEER, g.slots[idx].peer, "claim_started")
        self._events.append(
            Alert("claim", g.id, idx, f"{self.id} claims the lead at epoch {epoch}")
        )
        self._set_timer(
            ("claim", g.id, idx), now + (self.config.t_claim if settle is None else settle)
        )

    def _on_timer_claim(self, now: float, group: str, idx: int) -> None:
        claim = self._claims.get((group, idx))
        g = self._groups.get(group)
        if claim is None or g is None or group in self._tombstones:
            return
        if claim.kind == "offer" and claim.tries < self.config.claim_tries:
            # The injector acknowledges one claimer: keep asking until it answers.
            claim.tries += 1
            self._send(ClaimLead(group, claim.epoch, -1, g.record()))
            self._set_timer(("claim", group, -1), now + self.config.t_retry * claim.tries)
            return
        if claim.kind == "reoffer" and claim.competitors and min(claim.competitors) < self.id:
            # Simultaneous re-offer claims: the smaller id leads.
            self._drop_claim(claim)
            return
        if claim.kind == "offer":
            # The injector has gone silent before acknowledging anyone: lead anyway
            # rather than let the task fall on the floor (Claim 1), even if others
            # claimed too -- they may have given up on hearing an acknowledgement we
            # missed.  Two leads of one round resolve to the smaller id when their
            # solicitations meet.
            self._drop_claim(claim)
            self._lead_group(g, claim.epoch, now)
            return
        if idx < 0:
            self._drop_claim(claim)
            self._events.append(Alert("reoffer", group, -1, f"{self.id} re-offers the group"))
            self._lead_group(g, claim.epoch, now)
        else:
            s = g.slots[idx]
            if s.done or s.epoch >= claim.epoch:
                self._drop_claim(claim)  # overtaken while we waited
                return
            self._claims.pop((group, idx), None)
            if s.mine is st.Assignee.ASSIGNED:
                self._release(g, idx, "superseded")
            s.peer = st.advance(st.PEER, s.peer, "claim_confirmed")
            s.epoch, s.assignee, s.values, s.lead = claim.epoch, "", {}, self.id
            s.relaxed = ()
            s.last_heard = now
            # A re-offer is a new plan of the group: the siblings it holds fixed and the
            # part it re-awards, by this node (docs/protocol.md, whole plans).
            g.plan, g.planner = g.plan + 1, self.id
            self._events.append(
                Alert("reoffer", group, idx, f"{self.id} re-offers at epoch {s.epoch}")
            )
            if claim.whole:
                indices = self._replannable(g, (idx,), now)
                self._solicit(g, indices, self._replan(g, indices, now), now)
            else:
                self._solicit(g, (idx,), s.epoch, now)

    # ---- leading: Figure 1c -----------------------------------------

    def _lead_group(self, g: _Group, epoch: int, now: float) -> None:
        """Decompose the (newest) request and solicit every executable task not yet done."""
        request = g.latest()
        epoch = max(epoch, request.version << VERSION_SHIFT)
        try:
            dec = self._decompose(request, now)
        except ValueError as exc:  # TaskLanguageError: unknown template, bad parameters
            self.stats["lead.decompose_failed"] += 1
            log.warning("%s: cannot decompose %s: %s", self.id, g.id, exc)
            return
        # A modification replaces the task: what the new version asks for is done again,
        # except an executable task identical (kind, place, role) to one already performed.
        performed = g.performed()
        for i, s in enumerate(g.slots):
            if s.mine is st.Assignee.ASSIGNED:
                self._release(g, i, "superseded")
        self._abandon_rounds(g.id, below=epoch + 1)
        g.epoch, g.lead, g.request, g.pending = epoch, self.id, request, None
        g.plan, g.planner = 0, self.id
        g.history = performed
        g.tasks = [task_to_wire(t) for t in dec.tasks]
        g.constraints = tuple(constraint_to_wire(c) for c in dec.constraints)
        g.slots = [_Slot(last_heard=now) for _ in g.tasks]
        self._carry_performed(g, now)
        todo = tuple(i for i, s in enumerate(g.slots) if not s.done)
        if todo:
            self._solicit(g, todo, 0, now)

    def _solicit(
        self, g: _Group, indices: tuple[int, ...], epoch: int, now: float, *, relax: int = 0
    ) -> None:
        """Open a round for ``indices`` (docs/protocol.md, re-offers that keep the coupling).

        Assigned siblings stay fixed and each task's time axis is cut to the
        window they leave it.  When a window is already empty or past, no bid
        could help: the round takes in the siblings not yet flown, so the rest
        of the mission moves later as a whole, as a lead planning it afresh
        would; only when nothing is left to move is the coupling relaxed, and
        then never so far as to invert the template's order.
        """
        # Parts open in the plan (re-offered by a lead whose round lapsed, or assigned
        # to a vehicle the coupling gate found silent) are planned with these: their
        # coupling goes through no fixed value, so only a joint round can keep it.
        wider = self._with_open_siblings(g, indices)
        if wider != indices:
            indices, epoch = wider, self._replan(g, wider, now)
        while True:
            fixed = self._fixed_siblings(g, indices)
            windows = self._windows(g, indices, fixed, relax)
            hopeless = [
                i
                for i, (lo, hi, _) in windows.items()
                if self._reoffer_axes(g, i, lo, hi, now) is None
            ]
            if not hopeless:
                break
            step = self._escalate(g, indices, relax, now)
            if step is None:
                break
            indices, relax = step
            epoch = self._replan(g, indices, now)
        tasks: dict[int, ExecutableTask] = {}
        for i in indices:
            task = task_from_wire(g.tasks[i])
            lo, hi, _ = windows[i]
            stale = any(a.name == "time" and a.stop < now for a in task.axes)
            if fixed or epoch > 0 or stale:
                axes = self._reoffer_axes(g, i, lo, hi, now)
                if axes is not None:
                    task = _with_axes(task, axes)
                    g.tasks[i] = task_to_wire(task)
            tasks[i] = task
        self._rid += 1
        r = _Round(self._rid, g.id, g.epoch, epoch, indices, tasks, now + self.config.t_bid)
        r.relaxed = relax
        self._rounds[r.rid] = r
        for i in indices:
            self._round_of[(g.id, i)] = r.rid
            g.slots[i].last_heard = now
        if hopeless:
            # Even the relaxed windows are past: the order cannot be kept any more.
            r.state = st.advance(st.LEAD, r.state, "no_feasible_assignment")
            names = ", ".join(g.tasks[i].name or f"part {i + 1}" for i in hopeless)
            why = (
                "the parts already flown leave no time in the template's order"
                if fixed
                else "its time window has passed"
            )
            self._events.append(Alert("infeasible", g.id, hopeless[0], f"{names}: {why}"))
            self._set_timer(("resolicit", r.rid), now + self._backoff(g.id, indices))
            return
        sol = Solicitation(g.record(), indices, epoch, r.reply_by)
        self._send(sol)
        self._set_timer(("reply_by", r.rid), r.reply_by)
        self._set_timer(("echo", r.rid), now + self.config.t_bid / 2)
        self._set_timer(("lead_status", r.rid), now + self.config.t_status)
        # The lead is one of the team: it bids on its own solicitation like everyone else.
        self._bid_on(sol, self.id, now)

    def _fixed_siblings(self, g: _Group, indices: tuple[int, ...]) -> dict[int, _Slot]:
        return {
            i: s
            for i, s in enumerate(g.slots)
            if i not in indices and (s.assignee or s.done) and s.values
        }

    def _coupling(self, g: _Group) -> list[Constraint]:
        n = len(g.tasks)
        return [constraint_from_wire(wc, n) for wc in g.constraints]

    def _windows(
        self, g: _Group, indices: Sequence[int], fixed: Mapping[int, _Slot], relax: int
    ) -> dict[int, tuple[float, float, tuple[tuple[float, float], ...]]]:
        """Per task of a round: the time window and heading exclusions its fixed siblings leave.

        One implementation for leads and for tools: :func:`collabtask.tasks.reoffer_constraints`;
        relaxed rounds keep only the bounds that order the tasks.
        """
        coupling = self._coupling(g)
        assigned = {j: s.values for j, s in fixed.items()}
        return {
            i: reoffer_constraints(coupling, assigned, i, order_only=relax >= 1) for i in indices
        }

    def _escalate(
        self, g: _Group, indices: tuple[int, ...], relax: int, now: float
    ) -> tuple[tuple[int, ...], int] | None:
        """The next rung of the re-offer ladder after a round that cannot succeed, if any.

        First re-plan with the siblings not yet flown (nothing relaxed); then
        relax the time offsets to their order; then also the heading separations
        and distinct vehicles.  Nothing to hold fixed: nothing to relax.
        """
        if not self._fixed_siblings(g, indices):
            return None
        wider = self._replannable(g, indices, now)
        if relax == 0 and wider != indices:
            return wider, 0
        if relax < 2:
            return indices, relax + 1
        return None

    def _with_open_siblings(self, g: _Group, indices: tuple[int, ...]) -> tuple[int, ...]:
        """``indices`` and every part of the group not performed and held by nobody alive."""
        return tuple(
            i
            for i, s in enumerate(g.slots)
            if i in indices or not (s.done or (s.assignee and not self._presumed_lost(g, i)))
        )

    def _replannable(self, g: _Group, indices: tuple[int, ...], now: float) -> tuple[int, ...]:
        """``indices`` and every sibling that can still be moved: not performed, not crossing now.

        A sibling a few seconds from its crossing is moved too: flying it alone would
        break the coupling for good, and its vehicle can still pass without acting.
        """
        soon = now + self.config.t_retry
        return tuple(
            i
            for i, s in enumerate(g.slots)
            if i in indices
            or (not s.done and (s.values.get("time", math.inf) > soon or self._presumed_lost(g, i)))
        )

    def _replan(self, g: _Group, indices: tuple[int, ...], now: float) -> int:
        """Take every task of ``indices`` back for one new round of this node's; its epoch."""
        epoch = max(g.slots[i].epoch for i in indices) + 1
        for i in indices:
            s = g.slots[i]
            if s.mine is st.Assignee.ASSIGNED:
                self._release(g, i, "superseded")
            s.epoch, s.lead, s.assignee, s.values, s.relaxed = epoch, self.id, "", {}, ()
            s.last_heard = now
            rid = self._round_of.get((g.id, i))
            old = self._rounds.get(rid) if rid is not None else None
            if old is not None and old.state not in (st.Lead.DONE, st.Lead.ABANDONED):
                old.state = st.advance(st.LEAD, old.state, "superseded")
                self._forget_round(old)
        return epoch

    def _reoffer_axes(
        self, g: _Group, i: int, lo: float, hi: float, now: float
    ) -> tuple[Axis, ...] | None:
        """Task ``i``'s axes for a round from ``now``, its time cut to ``[lo, hi]``; None if past.

        A narrow window is sampled finely (at least five samples); an open or
        long one on the grid's lattice, at most the grid's horizon long, so that
        every bid still fits the grid a datagram can carry.
        """
        grid = self.config.grid
        start = max(now + grid.lead_time, lo)
        if hi < start - 1e-9:
            return None
        out = []
        for a in axes_from_wire(g.tasks[i].axes):
            if a.name != "time":
                out.append(a)
            elif hi - start < 1e-9:
                out.append(Axis("time", start, 1.0, 1))
            elif hi - start <= 4 * grid.time_step:
                out.append(Axis.time(start, hi, min(grid.time_step, (hi - start) / 4)))
            else:
                first = math.ceil(start / grid.time_step - 1e-9) * grid.time_step
                out.append(Axis.time(first, min(hi, first + grid.time_horizon), grid.time_step))
        return tuple(out)

    def _on_timer_echo(self, now: float, rid: int) -> None:
        """Halfway to reply-by, repeat a solicitation too few vehicles have answered.

        A coupled round needs a bid per task from distinct vehicles; one broadcast
        lost to a few of them would leave it infeasible and back off for many
        seconds.  Vehicles that already bid ignore the copy; no message when every
        task can already be had (so none in a loss-free run of a big enough team).
        """
        r = self._rounds.get(rid)
        g = self._groups.get(r.group) if r is not None else None
        if r is None or g is None or r.state is not st.Lead.SOLICITING:
            return
        if len(r.bids) >= len(r.indices):
            return
        self.stats["solicit.repeated"] += 1
        self._send(Solicitation(g.record(), r.indices, r.epoch, r.reply_by))

    def _on_timer_lead_status(self, now: float, rid: int) -> None:
        r = self._rounds.get(rid)
        if r is None or r.state in (st.Lead.DONE, st.Lead.ABANDONED):
            return
        g = self._groups.get(r.group)
        if g is None:
            return
        self._send(Status(g.record(), -1, 0.0))
        self._set_timer(
            ("lead_status", rid),
            now + self.config.t_status + self._jitter(self.config.status_jitter),
        )

    def _on_Bid(self, m: Bid, sender: str, now: float) -> None:
        if self._answer_tombstone(m.group, now):
            return
        rid = None
        for wc in m.costs:
            rid = self._round_of.get((m.group, wc.index))
            if rid is not None:
                break
        r = self._rounds.get(rid) if rid is not None else None
        if r is None or r.gepoch != m.group_epoch or r.epoch != m.epoch:
            raise RemoteProtocolError("unknown_round")
        # Acknowledge even late bids, so the bidder stops retransmitting.
        self._send(BidAck(m.group, m.group_epoch, m.epoch, m.part), dest=sender)
        if r.state is not st.Lead.SOLICITING or now > r.reply_by + 1e-9:
            self.stats["bid.late"] += 1
            return
        got = r.bids.setdefault(sender, {})
        for wc in m.costs:
            task = r.tasks.get(wc.index)
            if task is None:
                raise RemoteProtocolError("bad_bid", f"task {wc.index} was not solicited")
            try:
                cf = decode_cost(task.axes, wc.data, wc.encoding)
            except ValueError as exc:
                raise RemoteProtocolError("bad_cost", str(exc)) from None
            got[wc.index] = cf

    def _on_timer_reply_by(self, now: float, rid: int) -> None:
        r = self._rounds.get(rid)
        g = self._groups.get(r.group) if r is not None else None
        if r is None or g is None or r.state is not st.Lead.SOLICITING:
            return
        if g.epoch != r.gepoch or all(g.slots[i].done for i in r.indices):
            r.state = st.advance(st.LEAD, r.state, "superseded")
            self._forget_round(r)
            return
        sol = self._assign(g, r)
        if not sol.feasible:
            r.state = st.advance(st.LEAD, r.state, "no_feasible_assignment")
            step = self._escalate(g, r.indices, r.relaxed, now)
            if step is not None:
                # Nobody can make the window the assigned siblings leave, and it is a
                # few seconds wide: waiting to retry would only let it pass.  Re-plan
                # with the siblings not yet flown; failing that, relax (docs/protocol.md).
                self._resolicit(g, r, now, indices=step[0], relax=step[1])
                return
            self._events.append(Alert("infeasible", g.id, r.indices[0], sol.reason or ""))
            self._set_timer(("resolicit", rid), now + self._backoff(g.id, r.indices))
            return
        r.state = st.advance(st.LEAD, r.state, "reply_by_passed")
        self._award(g, r, sol, now)

    def _assign(self, g: _Group, r: _Round, hold: set[int] | None = None) -> Solution:
        """Solve the round's assignment problem over the bids in hand.

        Tasks in ``hold`` keep their current award and constrain the others
        exactly as already-assigned siblings do.  A relaxed round (``_Round.relaxed``)
        keeps the order its fixed siblings impose but not the offsets' far
        bounds, and at the second level no longer keeps them off the fixed
        siblings' headings and vehicles either.
        """
        fixed = self._fixed_siblings(g, r.indices)
        for i in hold or ():
            item = r.items[i]
            fixed[i] = _Slot(assignee=item.vehicle, values=dict(item.values))
        for i in r.indices:
            if g.slots[i].done:  # completed meanwhile (a late completion report)
                fixed[i] = g.slots[i]
        open_idx = [i for i in r.indices if i not in fixed]
        local = {gi: k for k, gi in enumerate(open_idx)}
        windows = self._windows(g, open_idx, fixed, r.relaxed)
        constraints: list[Constraint] = []
        banned: dict[int, set[str]] = {i: set() for i in open_idx}
        for c in self._coupling(g):
            if isinstance(c, TimeOffset):
                if c.first in local and c.second in local:
                    constraints.append(TimeOffset(local[c.first], local[c.second], c.lo, c.hi))
            elif isinstance(c, HeadingSeparation):
                if c.first in local and c.second in local:
                    constraints.append(
                        HeadingSeparation(local[c.first], local[c.second], c.min_deg)
                    )
            elif isinstance(c, DistinctVehicles):
                inside = tuple(local[t] for t in c.tasks if t in local)
                if len(inside) > 1:
                    constraints.append(DistinctVehicles(inside))
                if r.relaxed < 2:
                    taken = {fixed[t].assignee for t in c.tasks if t in fixed and fixed[t].assignee}
                    for t in c.tasks:
                        if t in local:
                            banned[t] |= taken
        for i, (lo, hi, _) in windows.items():
            if lo > hi + 1e-9:
                # The fixed siblings leave no time at all for this task: no assignment.
                name = g.tasks[i].name or f"part {i + 1}"
                why = f"{name}: the parts held fixed leave no time between {lo:g} and {hi:g} s"
                return Solution(False, (), math.inf, why, self.config.solver)
            if math.isfinite(lo) or math.isfinite(hi):
                constraints.append(TimeWindow(local[i], lo, hi))
        bids = []
        for vehicle in sorted(r.bids):
            for i, cf in r.bids[vehicle].items():
                if i not in local or (vehicle, i) in r.excluded or vehicle in banned[i]:
                    continue
                exclusions = windows[i][2] if r.relaxed < 2 else ()
                if exclusions:
                    cf = _mask_headings(cf, exclusions)
                bids.append(AssignBid(vehicle, local[i], cf))
        sol = solve(
            Problem(len(open_idx), tuple(bids), tuple(constraints)), solver=self.config.solver
        )
        if not sol.feasible:
            return sol
        # Map back to group indices.
        return Solution(
            True,
            tuple(
                type(a)(open_idx[a.task], a.vehicle, a.values, a.cost)  # Assignment
                for a in sol.assignments
            ),
            sol.total_cost,
            None,
            sol.solver,
        )

    def _award(self, g: _Group, r: _Round, sol: Solution, now: float) -> None:
        new_items = []
        for a in sol.assignments:
            if a.task in r.items:
                continue  # held fixed while re-solving around a decline
            item = AwardItem(
                a.task,
                a.vehicle,
                compact_map(a.values),
                compact(float(a.cost)),
                r.next_epoch.get(a.task, r.epoch),
            )
            r.items[a.task] = item
            new_items.append(item)
            s = g.slots[a.task]
            s.assignee, s.values, s.epoch = a.vehicle, dict(item.values), item.epoch
            s.last_heard = now
        self._note_relaxations(g, r, [it.index for it in new_items])
        r.award_tries = 1
        award = Award(g.record(), r.epoch, tuple(new_items))
        self._send(award)
        self._on_Award(award, self.id, now)  # our own share of the award, if any
        self._set_timer(("award", r.rid), now + self.config.t_retry)

    def _note_relaxations(self, g: _Group, r: _Round, awarded: Sequence[int]) -> None:
        """Record on each new award which coupling constraints it breaks, and say so.

        Only a relaxed round may break any; one that is not relaxed and still
        does is a fault of this node's (counted and logged, and still recorded,
        so that what is flown is never silently off the template).
        """
        found = coupling_violations(
            self._coupling(g),
            {
                i: Placement(s.assignee, s.values)
                for i, s in enumerate(g.slots)
                if (s.assignee or s.done) and s.values
            },
            names=[t.name for t in g.tasks],
        )
        for i in awarded:
            mine = [v for v in found if i in v.tasks]
            by: dict[int, float] = {}
            for v in mine:
                by[v.constraint] = by.get(v.constraint, 0.0) + v.by
            g.slots[i].relaxed = tuple(
                WireRelaxation(k, compact(round(x, 3))) for k, x in sorted(by.items())
            )
            if not mine:
                continue
            if not r.relaxed:
                self.stats["plan.breach"] += 1
                log.warning("%s: award of %s/%d breaks its coupling: %s", self.id, g.id, i, mine)
            words = "; ".join(v.detail for v in mine)
            self._events.append(
                Alert("relaxed", g.id, i, f"{words} (no vehicle could keep the coupling)")
            )

    def _on_timer_award(self, now: float, rid: int) -> None:
        r = self._rounds.get(rid)
        g = self._groups.get(r.group) if r is not None else None
        if r is None or g is None or r.state is not st.Lead.AWARDING:
            return
        pending = [it for i, it in r.items.items() if i not in r.accepted]
        if not pending:
            return
        if r.award_tries >= self.config.award_tries:
            # No answer: treat as declined and give the task to the next best bidder.
            self._declined(g, r, [(it.index, it.vehicle) for it in pending], now)
            return
        r.award_tries += 1
        self._send(Award(g.record(), r.epoch, tuple(pending)))
        self._set_timer(("award", rid), now + self.config.t_retry)

    def _on_AwardAck(self, m: AwardAck, sender: str, now: float) -> None:
        if self._answer_tombstone(m.group, now):
            return
        rid = self._round_of.get((m.group, m.index))
        r = self._rounds.get(rid) if rid is not None else None
        g = self._groups.get(m.group)
        if r is None or g is None or r.gepoch != m.group_epoch:
            raise RemoteProtocolError("unknown_round")
        item = r.items.get(m.index)
        if (
            item is None
            or item.vehicle != sender
            or item.epoch != m.epoch
            or r.state is not st.Lead.AWARDING
        ):
            raise RemoteProtocolError("unexpected_ack")
        if m.index in r.accepted:
            return
        if m.accept:
            r.accepted.add(m.index)
            if all(i in r.accepted or g.slots[i].done for i in r.indices):
                r.state = st.advance(st.LEAD, r.state, "all_awards_accepted")
                self._forget_round(r)
        else:
            self._declined(g, r, [(m.index, sender)], now)

    def _declined(self, g: _Group, r: _Round, declined: list[tuple[int, str]], now: float) -> None:
        """Awards declined or unanswered: next best bidders from the bids in hand (no new round)."""
        for index, vehicle in declined:
            r.excluded.add((vehicle, index))
            old = r.items.pop(index, None)
            if old is not None:
                r.next_epoch[index] = old.epoch + 1
            s = g.slots[index]
            s.epoch = max(s.epoch, r.next_epoch.get(index, s.epoch))
            if s.assignee == vehicle:
                s.assignee, s.values = "", {}
        index = declined[0][0]
        r.state = st.advance(st.LEAD, r.state, "award_declined")
        # First try to move only the declined task, holding every other award fixed;
        # failing that, re-solve every task not yet accepted.
        sol = self._assign(g, r, hold=set(r.items))
        if not sol.feasible and len(r.items) > len(r.accepted):
            for i in [i for i in r.items if i not in r.accepted]:
                r.next_epoch[i] = r.items.pop(i).epoch + 1
                g.slots[i].epoch = r.next_epoch[i]
            sol = self._assign(g, r, hold=set(r.accepted))
        if not sol.feasible:
            r.state = st.advance(st.LEAD, r.state, "no_feasible_assignment")
            if r.accepted and len(r.indices) > 1:
                # The parts already accepted were planned with the one nobody can take
                # now: flown alone they would break the coupling.  Re-plan them all.
                self._resolicit(g, r, now, indices=r.indices, relax=r.relaxed)
                return
            self._events.append(Alert("infeasible", g.id, index, sol.reason or ""))
            # Tell the peers the award is void, so nobody monitors the decliner.
            self._send(Status(g.record(), -1, 0.0))
            self._set_timer(("resolicit", r.rid), now + self._backoff(g.id, r.indices))
            return
        self._award(g, r, sol, now)

    def _on_timer_resolicit(self, now: float, rid: int) -> None:
        r = self._rounds.get(rid)
        g = self._groups.get(r.group) if r is not None else None
        if r is None or g is None or r.state is not st.Lead.WAITING or g.id in self._tombstones:
            return
        self._resolicit(g, r, now)

    def _resolicit(
        self,
        g: _Group,
        r: _Round,
        now: float,
        *,
        indices: tuple[int, ...] | None = None,
        relax: int = 0,
    ) -> None:
        """A new round (next epoch) for the tasks of a round that found no assignment.

        ``indices`` widens it to siblings held fixed so far (a re-plan of the rest
        of the mission); their assignees are released by the new round's record.
        """
        r.state = st.advance(st.LEAD, r.state, "resolicit")
        self._forget_round(r)
        self._rounds.pop(r.rid, None)
        # A retry keeps the awards already accepted; a re-plan (``indices``) takes them back.
        todo = tuple(
            i
            for i in (r.indices if indices is None else indices)
            if not g.slots[i].done and (indices is not None or i not in r.accepted)
        )
        if not todo:
            return
        self._solicit(g, todo, self._replan(g, todo, now), now, relax=relax)

    def _backoff(self, group: str, indices: tuple[int, ...]) -> float:
        n = self._resolicits[(group, indices)]
        self._resolicits[(group, indices)] += 1
        return float(min(self.config.t_resolicit * 2.0**n, 60.0))

    def _forget_round(self, r: _Round) -> None:
        self._cancel_timer(("reply_by", r.rid))
        self._cancel_timer(("echo", r.rid))
        self._cancel_timer(("award", r.rid))
        self._cancel_timer(("lead_status", r.rid))
        if r.state in (st.Lead.DONE, st.Lead.ABANDONED):
            self._rounds.pop(r.rid, None)
            for i in r.indices:
                if self._round_of.get((r.group, i)) == r.rid:
                    del self._round_of[(r.group, i)]

    # ---- bidding: Figure 1d -----------------------------------------

    def _on_Solicitation(self, m: Solicitation, sender: str, now: float) -> None:
        g = self._merge(m.record, now)
        if g is None:
            return
        self._solicitors.setdefault(g.id, set()).add(sender)
        if m.record.epoch < g.epoch or (m.record.plan, m.record.planner) != (g.plan, g.planner):
            return  # a round of a plan that lost: its lead was told
        for i in m.indices:
            if i >= len(g.slots):
                raise RemoteProtocolError("bad_solicitation", f"index {i}")
            s = g.slots[i]
            s.last_heard = now
            if m.epoch > 0 and s.epoch <= m.epoch:
                s.lead = sender
        # Competing leads of one round: the smaller id keeps it.
        for i in m.indices:
            rid = self._round_of.get((g.id, i))
            r = self._rounds.get(rid) if rid is not None else None
            if (
                r is not None
                and r.gepoch == m.record.epoch
                and r.epoch == m.epoch
                and sender < self.id
                and r.state not in (st.Lead.DONE, st.Lead.ABANDONED)
            ):
                r.state = st.advance(st.LEAD, r.state, "superseded")
                self._forget_round(r)
        if m.epoch == 0 and not any(g.slots[i].lead for i in m.indices):
            g.lead = sender
        self._schedule_monitor(g)
        self._bid_on(m, sender, now)

    def _bid_on(self, m: Solicitation, lead: str, now: float) -> None:
        if self.bidder is None:
            return
        key = (m.record.group, m.record.epoch, m.epoch, lead)
        if key in self._bids or now > m.reply_by:
            return
        g = self._groups[m.record.group]
        commitments = self._commitments()
        budget = _bid_budget(self.id, m.record.group, self._auth_overhead)
        costs: list[WireCost] = []
        for i in m.indices:
            if g.slots[i].done:
                continue
            task = task_from_wire(g.tasks[i])
            if any(c.task_id == f"{g.id}/{i}" for c in commitments):
                continue
            if self._too_large(task, budget):
                continue
            cf = self.bidder.cost(task, now=now, commitments=commitments)
            if cf is None or not cf.feasible():
                continue
            wc = self._encode_bid_cost(i, cf, budget)
            if wc is None:
                continue
            self._sent_costs[(g.id, g.epoch, i)] = (
                cf,
                frozenset(c.task_id for c in commitments),
                now,
            )
            costs.append(wc)
        if not costs:
            self.stats["bid.none"] += 1
            return
        parts = self._split_bid(m.record.group, m.record.epoch, m.epoch, costs, budget)
        bs = _BidState(key, lead, parts, set(), m.reply_by)
        self._bids[key] = bs
        for p in parts:
            self._send(p, dest=lead)
        self._set_timer(("bid", *key), now + self.config.t_retry)

    def _too_large(self, task: ExecutableTask, budget: int) -> bool:
        """A solicited grid whose cost function would not fit even in ``grid8``.

        No honest lead asks for one (:func:`check_grid` refuses such grids where
        they are configured); declining before estimating spares the work, and a
        hostile solicitation of a huge grid costs nothing.
        """
        n = math.prod(a.count for a in task.axes)
        fixed = encoded_size(_SIZING_ENCODING, n)
        assert fixed is not None
        if _cost_bytes(_SIZING_ENCODING, fixed) <= budget:
            return False
        self.stats["bid.too_large"] += 1
        log.debug(
            "%s: declined to bid on %s: %d samples cannot fit one datagram", self.id, task.kind, n
        )
        return True

    def _encode_bid_cost(self, index: int, cf: CostFunction, budget: int) -> WireCost | None:
        """The cost function in the configured encoding if it fits one datagram, else in
        the first of :data:`BID_FALLBACK` that does (docs/protocol.md, "Large bids")."""
        for name in dict.fromkeys((self.config.encoding, *BID_FALLBACK)):
            size = encoded_size(name, cf.values.size)
            if size is not None and _cost_bytes(name, size) > budget:
                continue  # known too large without encoding it
            data = encode_cost(cf, name)
            if _cost_bytes(name, len(data)) <= budget:
                if name != self.config.encoding:
                    self.stats[f"bid.fallback.{name}"] += 1
                return WireCost(index, name, data)
        self.stats["bid.too_large"] += 1  # (unreachable after _too_large: grid8 fits)
        return None

    def _split_bid(
        self, group: str, gepoch: int, epoch: int, costs: list[WireCost], budget: int
    ) -> list[Bid]:
        """Pack cost functions, each of which fits ``budget``, into as few datagrams as fit
        (docs/protocol.md: large bids)."""
        chunks: list[list[WireCost]] = [[]]
        size = 0
        for c in costs:
            need = _cost_bytes(c.encoding, len(c.data))
            if chunks[-1] and size + need > budget:
                chunks.append([])
                size = 0
            chunks[-1].append(c)
            size += need
        n = len(chunks)
        return [Bid(group, gepoch, epoch, tuple(ch), k, n) for k, ch in enumerate(chunks)]

    def _on_timer_bid(self, now: float, group: str, gepoch: int, epoch: int, lead: str) -> None:
        bs = self._bids.get((group, gepoch, epoch, lead))
        if bs is None or bs.state is not st.Bidder.BIDDING:
            return
        if now > bs.reply_by:
            bs.state = st.advance(st.BIDDER, bs.state, "reply_by_passed")
            return
        for p in bs.parts:
            if p.part not in bs.acked:
                self._send(p, dest=lead)
        self._set_timer(("bid", group, gepoch, epoch, lead), now + self.config.t_retry)

    def _on_BidAck(self, m: BidAck, sender: str, now: float) -> None:
        bs = self._bids.get((m.group, m.group_epoch, m.epoch, sender))
        if bs is None:
            raise RemoteProtocolError("unknown_bid")
        bs.acked.add(m.part)
        if bs.state is st.Bidder.BIDDING and len(bs.acked) >= len(bs.parts):
            bs.state = st.advance(st.BIDDER, bs.state, "bid_acknowledged")
            self._cancel_timer(("bid", m.group, m.group_epoch, m.epoch, sender))

    # ---- award ---------------------------------------------------------

    def _on_Award(self, m: Award, sender: str, now: float) -> None:
        self._check_award(m, sender)
        g = self._merge(m.record, now) if sender != self.id else self._groups.get(m.record.group)
        if g is None or m.record.epoch < g.epoch:
            return
        if (m.record.plan, m.record.planner) != (g.plan, g.planner):
            # An award of a plan that lost to a newer one (the merge told its lead).
            self.stats["stale.award"] += 1
            return
        for item in m.items:
            if item.index >= len(g.slots):
                raise RemoteProtocolError("bad_award", f"index {item.index}")
            if not all(math.isfinite(v) for v in item.values.values()):
                raise RemoteProtocolError("bad_award", "non-finite constraint value")
        for key, bs in self._bids.items():
            if (
                key[0] == g.id
                and key[1] == m.record.epoch
                and key[2] == m.epoch
                and bs.state is not st.Bidder.CLOSED
            ):
                bs.state = st.advance(st.BIDDER, bs.state, "award_seen")
                self._cancel_timer(("bid", *key))
        for item in m.items:
            s = g.slots[item.index]
            if s.done or item.epoch < s.epoch:
                continue
            s.last_heard = now
            if item.vehicle != self.id:
                if s.mine is st.Assignee.ASSIGNED:
                    self._release(g, item.index, "superseded")
                s.epoch, s.assignee, s.values = item.epoch, item.vehicle, dict(item.values)
                s.lead = sender if m.epoch > 0 else s.lead
                continue
            answer_key = (g.id, g.epoch, item.epoch, item.index)
            if answer_key in self._award_answers:
                accept = self._award_answers[answer_key]
            elif g.pending is not None and _signature(g.tasks[item.index]) not in (
                self._signatures(g.pending, now) or ()
            ):
                # An award of the old version of a task since moved: not worth flying.
                accept = self._award_answers[answer_key] = False
            else:
                accept = self._accept(g, item, sender, now)
                self._award_answers[answer_key] = accept
            self._send(AwardAck(g.id, g.epoch, item.epoch, item.index, accept), dest=sender)
        self._schedule_monitor(g)

    def _accept(self, g: _Group, item: AwardItem, lead: str, now: float) -> bool:
        """Decide on our award: still feasible?  Then queue it (and displace what it bumps).

        If nothing was added to our pending tasks since we bid, and the award
        comes within ``2 * t_bid`` of the bid, the bid we sent still stands and
        is honoured; otherwise the cost is estimated afresh (a vehicle that
        cannot stop has flown on meanwhile: an award re-given from bids in hand
        after a decline, or retransmitted over a lossy link, may come late).
        """
        epoch = item.epoch
        s = g.slots[item.index]
        sent = self._sent_costs.get((g.id, g.epoch, item.index))
        if sent is None:
            # We never bid on this task at this group epoch: nothing we said makes the
            # award ours (a forgery, or a bid from before a restart without memory).
            self.stats["award.unbid"] += 1
            if s.assignee == self.id:
                s.assignee, s.values = "", {}
            return False
        task = task_from_wire(g.tasks[item.index])
        commitments = self._commitments(exclude=(g.id, item.index))
        mine = frozenset(c.task_id for c in commitments)
        cf: CostFunction | None
        if sent is not None and sent[1] == mine and now - sent[2] <= 2 * self.config.t_bid:
            cf = sent[0]
        elif self.bidder is not None:
            cf = self.bidder.cost(task, now=now, commitments=commitments)
        else:
            cf = None
        idx = {}
        if cf is not None:
            idx = {
                a.name: a.nearest_index(item.values[a.name])
                for a in cf.axes
                if a.name in item.values
            }
        if cf is None or len(idx) != len(cf.axes) or not math.isfinite(cf.sample(idx)):
            self.stats["award.declined"] += 1
            if s.assignee == self.id:
                s.assignee, s.values = "", {}
            return False
        assert self.bidder is not None
        s.epoch, s.assignee, s.values = epoch, self.id, dict(item.values)
        s.mine = st.Assignee.ASSIGNED
        s.accepted_at = now
        s.status_k = 0
        if epoch > 0:
            s.lead = lead
        task_id = f"{g.id}/{item.index}"
        self._events.append(TaskAssigned(task_id, task, dict(item.values), epoch))
        self._schedule_status(g, item.index, now)
        self._schedule_gate(g, item.index)
        # A higher-priority award displaces lower-priority pending tasks: re-offer them.
        for other in self.bidder.displaced(task, item.values, commitments=commitments):
            og, oi = self._split_task_id(other)
            gg = self._groups.get(og)
            if gg is not None and oi < len(gg.slots) and gg.slots[oi].mine is st.Assignee.ASSIGNED:
                self._release(gg, oi, "displaced")
                self._start_claim(gg, oi, "reoffer", now, settle=0.0)
        return True

    # ---- assignee: status reports -----------------------------------

    def _schedule_status(self, g: _Group, idx: int, now: float) -> None:
        s = g.slots[idx]
        s.status_k += 1
        base = s.accepted_at + s.status_k * self.config.t_status
        spread = min(self.config.status_jitter, 0.45 * self.config.t_status)
        self._set_timer(("status", g.id, idx), max(now, base + self._jitter(spread)))

    def _on_timer_status(self, now: float, group: str, idx: int) -> None:
        g = self._groups.get(group)
        if g is None or idx >= len(g.slots):
            return
        s = g.slots[idx]
        if s.mine is not st.Assignee.ASSIGNED:
            return
        s.mine = st.advance(st.ASSIGNEE, s.mine, "status_due")
        self._send(Status(g.record(), idx, s.values.get("time", 0.0)))
        self._schedule_status(g, idx, now)

    # ---- assignee: the coupling gate ---------------------------------

    def _coupled(self, g: _Group, idx: int) -> tuple[list[int], list[int]]:
        """The parts tied to ``idx`` through time offsets (directly or through other parts):
        those the template puts before it (offsets with ``lo >= 0`` leading to it), and the rest."""
        links: dict[int, set[int]] = {}
        earlier: dict[int, set[int]] = {}
        for c in self._coupling(g):
            if isinstance(c, TimeOffset) and c.first != c.second:
                links.setdefault(c.first, set()).add(c.second)
                links.setdefault(c.second, set()).add(c.first)
                if c.lo >= 0:
                    earlier.setdefault(c.second, set()).add(c.first)

        def reach(edges: dict[int, set[int]]) -> set[int]:
            seen, todo = {idx}, [idx]
            while todo:
                for j in edges.get(todo.pop(), ()):
                    if j not in seen:
                        seen.add(j)
                        todo.append(j)
            return seen - {idx}

        before = reach(earlier)
        return sorted(before), sorted(reach(links) - before)

    def _schedule_gate(self, g: _Group, idx: int) -> None:
        """Before crossing, make sure the coupled parts did not fall away (docs/protocol.md).

        Verify before act before assess: an assignee does not act on a target
        whose verification nobody saw happen, nor verify one whose action will
        not follow.  Of the parts tied to its own by time offsets, one due
        earlier whose completion report has not come by its time, or one due
        later not heard from for two status periods, is asked after, three times (a challenge that claims nothing: a performer still
        around answers at once, and so does any peer that knows it done; no
        message in a loss-free run).  Just before its own crossing the assignee
        gives its part back if none of the asks was answered, or a predecessor
        has no assignee, so that the rest of the mission is re-planned as a
        whole instead of flown out of order or half.
        """
        mine = g.slots[idx].values.get("time")
        before, after = self._coupled(g, idx)
        if mine is None or not (before or after):
            return
        times = [t for j in before if (t := g.slots[j].values.get("time")) is not None]
        last = max(times) if times else mine - GATE_ASKS - 2.0
        gap = max(mine - last, 0.0)
        for phase in range(GATE_ASKS + 1):
            self._set_timer(("gate", g.id, idx, phase), last + gap * (phase + 1) / (GATE_ASKS + 2))

    def _on_timer_gate(self, now: float, group: str, idx: int, phase: int) -> None:
        g = self._groups.get(group)
        if g is None or idx >= len(g.slots) or g.slots[idx].mine is not st.Assignee.ASSIGNED:
            return
        before, after = self._coupled(g, idx)
        before = [j for j in before if not g.slots[j].done]
        after = [j for j in after if not g.slots[j].done]
        if phase < GATE_ASKS:
            quiet = 2 * self.config.t_status + self.config.status_jitter
            for j in before + after:
                sj = g.slots[j]
                due = sj.values.get("time")
                asks, first = sj.asks()
                if not sj.assignee or due is None or sj.heard_from >= first:
                    continue
                if (j in before and now >= due) or now - sj.last_heard > quiet:
                    if j in before:
                        _note_ask(sj)
                    sj.gate_asks = (sj.epoch, sj.assignee, asks + 1, min(first, now))
                    self.stats["asked.coupled"] += 1
                    self._send(Challenge(g.record(), j, claim=False))
            return
        # An unassigned part (being re-offered) cannot be counted on either: a re-offer
        # around this part may yet move the whole mission, and a release missed now
        # would fly this part out of order.
        fallen = [j for j in before + after if not g.slots[j].assignee]
        fallen += [j for j in before + after if self._presumed_lost(g, j)]
        if not fallen:
            return
        self.stats["gate.given_back"] += 1
        names = ", ".join(g.tasks[j].name or f"part {j + 1}" for j in sorted(set(fallen)))
        self._events.append(
            Alert(
                "given_back",
                g.id,
                idx,
                f"{self.id} gives back {g.tasks[idx].name or idx}: no sign of {names} "
                "(asked three times)",
            )
        )
        self._release(g, idx, "failed")
        self._start_claim(g, idx, "reoffer", now, settle=0.0, whole=True)

    def _presumed_lost(self, g: _Group, j: int) -> bool:
        """Task ``j``'s assignee was asked after it in vain (the gate's asks)."""
        s = g.slots[j]
        asks, first = s.asks()
        return not s.done and asks >= GATE_ASKS and s.heard_from < first

    def _on_Status(self, m: Status, sender: str, now: float) -> None:
        self._cancel_timer(("answer_record", m.record.group))  # someone else answered
        g = self._merge(m.record, now)
        if g is None or m.record.epoch < g.epoch:
            return
        if m.index < 0:
            for i, s in enumerate(g.slots):
                if not s.assignee and self._responsible(g, i) == sender:
                    self._heard(g, i, now)
            g.lead_heard = now
            if sender == g.lead or sender == m.record.lead:
                g.lead_answered = now
        elif m.index < len(g.slots):
            s = g.slots[m.index]
            ws = next((x for x in m.record.slots if x.index == m.index), None)
            if ws is not None and ws.epoch < s.epoch:
                return  # a stale assignee; the merge has already challenged it
            if sender == s.assignee or s.done:
                self._heard(g, m.index, now)
                if sender == s.assignee:
                    s.heard_from = now
        self._schedule_monitor(g)

    # ---- peer monitoring: Figure 1e ---------------------------------

    def _on_timer_monitor(self, now: float, group: str) -> None:
        g = self._groups.get(group)
        if g is None or group in self._tombstones or g.done():
            return
        if not g.slots:
            if now - g.lead_heard >= self._default_t_peer() + self._monitor_offset - 1e-9:
                self._challenge(g, -1, now)
            self._schedule_monitor(g)
            return
        if g.pending is not None:
            if now - g.pending_heard >= self._default_t_peer() + self._monitor_offset - 1e-9:
                self._pending_unled(g, now)
            self._schedule_monitor(g)
            return
        watched = [
            i
            for i, s in enumerate(g.slots)
            if not s.done and s.mine is not st.Assignee.ASSIGNED and not self._owns(g, i)
        ]
        for i in watched:
            s = g.slots[i]
            ask = self._completion_due(s)
            if ask is not None and now >= ask - 1e-9:
                _note_ask(s)
                self.stats["asked.completion"] += 1
                self._send(Challenge(g.record(), i, claim=False))
        overdue = [
            i
            for i in watched
            if now - g.slots[i].last_heard >= self._t_peer(g, i) + self._monitor_offset - 1e-9
        ]
        if overdue:
            pending = [i for i, s in enumerate(g.slots) if not s.done]
            never_awarded = all(not g.slots[i].assignee and not g.slots[i].lead for i in pending)
            if never_awarded and set(pending) <= set(overdue):
                self._challenge(g, -1, now)
            else:
                for i in overdue:
                    self._challenge(g, i, now)
        self._schedule_monitor(g)

    def _pending_unled(self, g: _Group, now: float) -> None:
        """A modification nobody has led for t_peer (its claimer was lost, say).

        A vehicle claims the group's re-offer at the new version; a console,
        which cannot lead, repeats the Modify so that vehicles learn it.
        """
        assert g.pending is not None
        g.pending_heard = now
        self._events.append(
            Alert("overdue", g.id, -1, f"version {g.pending.version} not led for t_peer")
        )
        if self.can_lead:
            self._start_claim(g, -1, "reoffer", now)
        else:
            self._send(Modify(g.id, g.pending))

    def _challenge(self, g: _Group, idx: int, now: float, attempt: int = 1) -> None:
        if not self.can_lead:
            # A console cannot claim the lead after an unanswered challenge.  Its
            # challenge still spreads the record (a vehicle that never heard of the task
            # learns it: Claim 1's proof), marked so that vehicles do not hold back.
            self._send(Challenge(g.record(), idx, claim=False))
            self._events.append(Alert("overdue", g.id, idx, "no status report for t_peer"))
            for i in range(len(g.slots)) if idx < 0 else (idx,):
                g.slots[i].last_heard = now
            g.lead_heard = now
            return
        self.stats["challenges"] += 1
        self._send(Challenge(g.record(), idx))
        if attempt == 1:
            self._events.append(Alert("challenge", g.id, idx, f"{self.id} challenges"))
        targets = range(len(g.slots)) if idx < 0 else (idx,)
        for i in targets:
            s = g.slots[i]
            s.last_heard = now  # re-arm: challenge again after another t_peer if need be
            if s.peer is st.Peer.CLOSED and not s.done:
                # We led its re-offer earlier; now it is someone's again, and overdue.
                s.peer = st.advance(st.PEER, s.peer, "reassigned")
            if s.peer is st.Peer.MONITORING:
                s.peer = st.advance(st.PEER, s.peer, "t_peer_passed")
        g.lead_heard = now
        g.challenged_at = now
        self._set_timer(("challenge", g.id, idx, attempt), now + self.config.t_challenge)

    def _on_timer_challenge(self, now: float, group: str, idx: int, attempt: int) -> None:
        g = self._groups.get(group)
        if g is None or group in self._tombstones or g.done() or g.pending is not None:
            return  # (modified meanwhile: the new version is led, not the old re-offered)
        if idx >= 0:
            s = g.slots[idx]
            if s.done or s.peer is not st.Peer.CHALLENGING:
                return
        elif g.lead_answered > g.challenged_at or (
            g.slots and all(s.peer is not st.Peer.CHALLENGING for s in g.slots if not s.done)
        ):
            return  # answered
        if attempt < self.config.challenge_tries:
            # Over a lossy link one unanswered challenge proves little: ask again.
            self._challenge(g, idx, now, attempt + 1)
            return
        if idx >= 0:
            s.peer = st.advance(st.PEER, s.peer, "challenge_unanswered")
        self._start_claim(g, idx, "reoffer", now)

    def _on_Challenge(self, m: Challenge, sender: str, now: float) -> None:
        g = self._merge(m.record, now)
        if g is None:
            return
        if g.slots and not m.record.tasks:
            # The challenger never learnt the decomposition (it missed the solicitation,
            # the award and every report): a completion report means nothing to it, the
            # whole record does.  One node answers, the others hear it and hold back.
            self._answer_record(g, now)
            self._schedule_monitor(g)
            return
        if not m.claim and 0 <= m.index < len(g.slots):
            # Someone asked for this task's completion report: no need to ask too.
            asked = g.slots[m.index]
            if "time" in asked.values:
                _note_ask(asked)
        targets = (
            range(len(g.slots)) if m.index < 0 else (m.index,) if m.index < len(g.slots) else ()
        )
        for i in targets:
            s = g.slots[i]
            if s.done:
                self._answer_done(g, i, now)
                continue
            if s.mine is st.Assignee.ASSIGNED:
                s.mine = st.advance(st.ASSIGNEE, s.mine, "challenged")
                self._send(Status(g.record(), i, s.values.get("time", 0.0)))
            elif self._owns(g, i):
                self._send(Status(g.record(), -1, 0.0))
            elif m.claim:
                # Someone else is already challenging: hold back while its challenge
                # and claim run their course, then challenge ourselves if nothing came
                # of it.
                hold = self._challenge_grace() - self._t_peer(g, i)
                s.last_heard = max(s.last_heard, now + hold)
        if m.index < 0 and not g.slots:
            if g.lead == self.id and (g.id, -1) in self._claims:
                self._send(Status(g.record(), -1, 0.0))
            if m.claim:
                hold = self._challenge_grace() - self._default_t_peer()
                g.lead_heard = max(g.lead_heard, now + hold)
        self._schedule_monitor(g)

    # ---- completion, retraction ---------------------------------------

    def _on_Complete(self, m: Complete, sender: str, now: float) -> None:
        if self._answer_tombstone(m.group, now):
            return
        g = self._groups.get(m.group)
        if g is None or m.group_epoch < g.epoch or m.index >= len(g.slots):
            return
        if m.group_epoch >> VERSION_SHIFT != g.epoch >> VERSION_SHIFT:
            # About another version's decomposition, which we have not learnt: its task
            # m.index is not our task m.index.  That record reaches us by other means.
            self.stats["stale.other_version"] += 1
            return
        s = g.slots[m.index]
        self._cancel_timer(("answer_done", g.id, m.index))
        s.heard_from = now
        if s.done:
            return
        if s.mine is st.Assignee.ASSIGNED and m.vehicle != self.id:
            self._release(g, m.index, "superseded")
        outside = m.vehicle != s.assignee
        if outside:
            # Performed by a vehicle this plan did not give the part to (one that missed
            # its release): the record says what was done, not what was planned.
            s.values = {"time": float(m.time)}
            if m.heading is not None and math.isfinite(m.heading):
                s.values["heading"] = float(m.heading) % 360.0
        s.done = True
        s.assignee = m.vehicle
        if s.peer is not st.Peer.CLOSED:
            s.peer = st.advance(st.PEER, s.peer, "completed")
        self._events.append(TaskCompleted(f"{g.id}/{m.index}", m.vehicle, m.time))
        if outside and g.planner == self.id:
            self._replan_around_performed(g, now)
        self._schedule_monitor(g)

    def _replan_around_performed(self, g: _Group, now: float) -> None:
        """A part was performed outside the plan: re-plan what it leaves out of coupling.

        The planner re-solicits every part not yet performed whose award now breaks
        a constraint with the performed one (the re-offer ladder keeps the order and
        records any relaxation), instead of flying a mixture of two plans.
        """
        found = coupling_violations(
            self._coupling(g),
            {
                i: Placement(x.assignee, x.values)
                for i, x in enumerate(g.slots)
                if (x.assignee or x.done) and x.values
            },
        )
        broken = {i for v in found for i in v.tasks if not g.slots[i].done}
        if not broken:
            return
        self.stats["plan.performed_outside"] += 1
        indices = self._replannable(g, tuple(sorted(broken)), now)
        self._solicit(g, indices, self._replan(g, indices, now), now)

    def _answer_done(self, g: _Group, idx: int, now: float) -> None:
        """Someone thinks a completed task is pending: repeat its completion report.

        The assignee answers at once; any other node that knows waits a random
        moment and stays silent if someone answers first (one answer, not V).
        """
        key = ("answer_done", g.id, idx)
        if key in self._timers:
            return
        s = g.slots[idx]
        delay = (
            0.0
            if s.assignee == self.id
            else self.rng.uniform(0.05, self.config.t_claim_backoff + 0.05)
        )
        self._set_timer(key, now + delay)

    def _on_timer_answer_done(self, now: float, group: str, idx: int) -> None:
        g = self._groups.get(group)
        if g is None or not g.slots[idx].done:
            return
        s = g.slots[idx]
        last = self._answered.get((group, idx), -math.inf)
        if now - last < self.config.t_retry:
            return
        self._answered[(group, idx)] = now
        vehicle = s.assignee or self.id
        self._send(
            Complete(
                g.id,
                g.epoch,
                idx,
                s.epoch,
                vehicle,
                float(s.values.get("time", 0.0)),
                s.values.get("heading"),
            )
        )

    def _answer_record(self, g: _Group, now: float) -> None:
        key = ("answer_record", g.id)
        if key in self._timers:
            return
        delay = (
            0.0 if g.lead == self.id else self.rng.uniform(0.05, self.config.t_claim_backoff + 0.05)
        )
        self._set_timer(key, now + delay)

    def _on_timer_answer_record(self, now: float, group: str) -> None:
        g = self._groups.get(group)
        if g is not None and group not in self._tombstones:
            self._throttled_status(g, -1, now)

    def _throttled_status(self, g: _Group, idx: int, now: float) -> None:
        last = self._answered.get((g.id, idx), -math.inf)
        if now - last < self.config.t_retry:
            return
        self._answered[(g.id, idx)] = now
        if idx < 0 or g.slots[idx].assignee != self.id:
            self._send(Status(g.record(), -1, 0.0))
        else:
            self._send(Status(g.record(), idx, g.slots[idx].values.get("time", 0.0)))

    def _on_Telemetry(self, m: Telemetry, sender: str, now: float) -> None:
        numbers = [m.x, m.y, m.heading, m.speed]
        numbers += [v for v in (m.fuel, m.capacity) if v is not None]
        if not all(math.isfinite(v) for v in numbers):
            raise RemoteProtocolError("bad_telemetry", "non-finite value")
        if m.speed < 0 or (m.fuel is not None and m.fuel < 0):
            raise RemoteProtocolError("bad_telemetry", "negative speed or fuel")
        if m.capacity is not None and not m.capacity > 0:
            raise RemoteProtocolError("bad_telemetry", "capacity must be > 0")
        if sender == self.id:
            return
        self._events.append(
            VehicleSeen(
                sender,
                m.kind,
                float(m.x),
                float(m.y),
                float(m.heading) % 360.0,
                float(m.speed),
                None if m.fuel is None else float(m.fuel),
                None if m.capacity is None else float(m.capacity),
                m.tasks,
                now,
                m.accepted,
                m.refused,
                m.refusal,
            )
        )

    def _on_Retract(self, m: Retract, sender: str, now: float) -> None:
        if m.group in self._tombstones:
            return
        issuer = m.group.partition("#")[0]
        if self.authenticator is None and sender != issuer:
            # Unauthenticated, anyone can claim any id: a retraction is believed from its
            # issuer, or relayed by two different nodes (every node holding the tombstone
            # answers a report of the task with it), never from one sender alone.
            if len(self._retract_witnesses) >= MAX_UNCONFIRMED_RETRACTS:
                self._retract_witnesses.clear()  # a flood of them: start counting afresh
            heard = self._retract_witnesses.setdefault(m.group, set())
            heard.add(sender)
            if len(heard) < 2:
                self.stats["retract.unconfirmed"] += 1
                return
        self._retract_witnesses.pop(m.group, None)
        self._apply_retract(m.group)

    def _apply_retract(self, group: str) -> None:
        self._tombstones.add(group)
        g = self._groups.get(group)
        if g is not None:
            for i in range(len(g.slots)):
                self._release(g, i, "retracted")
            self._cancel_timer(("monitor", group))
        for r in list(self._rounds.values()):
            if r.group == group and r.state not in (st.Lead.DONE, st.Lead.ABANDONED):
                r.state = st.advance(st.LEAD, r.state, "superseded")
                self._forget_round(r)
        for c in list(self._claims.values()):
            if c.group == group:
                self._drop_claim(c)
        inj = self._injected.get(group)
        if inj is not None:
            self._cancel_timer(("offer", group))


class _SavedGroup(msgspec.Struct, array_like=True, frozen=True):
    record: GroupRecord
    mine: tuple[int, ...]
    done: tuple[int, ...]
    pending: WireRequest | None = None
    """A newer version known but not yet led (journals written before it lack it)."""


class _SavedInjection(msgspec.Struct, array_like=True, frozen=True):
    group: str
    request: WireRequest
    state: str
    lead: str


class _Snapshot(msgspec.Struct, array_like=True, frozen=True):
    node: str
    seq: int
    injected_count: int
    boot: int
    groups: tuple[_SavedGroup, ...]
    tombstones: tuple[str, ...]
    injected: tuple[_SavedInjection, ...]


def _note_ask(s: _Slot) -> None:
    """Count one ask (ours or a peer's) for the completion report of ``s``'s current award."""
    key = (s.epoch, s.values.get("time", 0.0))
    if s.asked_for != key:
        s.asked_for, s.completion_asks = key, 0
    s.completion_asks += 1


def _signature(task: WireTask) -> tuple[str, float, float, str]:
    return (task.kind, float(task.x), float(task.y), task.name)


def _with_axes(task: ExecutableTask, axes: tuple[Axis, ...]) -> ExecutableTask:
    return ExecutableTask(
        kind=task.kind,
        location=task.location,
        axes=axes,
        capabilities=task.capabilities,
        consumes=task.consumes,
        priority=task.priority,
        t_peer=task.t_peer,
        duration=task.duration,
        name=task.name,
    )


def _mask_headings(cf: CostFunction, exclusions: Sequence[tuple[float, float]]) -> CostFunction:
    """Make headings closer than the minimum separation to a fixed sibling's infeasible."""
    try:
        k = cf.axis_index("heading")
    except KeyError:
        return cf
    headings = cf.axes[k].values()
    bad = np.zeros(headings.shape, dtype=bool)
    for h, sep in exclusions:
        bad |= np.array([_angdist(x, h) < sep - 1e-9 for x in headings])
    shape = [1] * cf.values.ndim
    shape[k] = len(headings)
    vals = np.where(bad.reshape(shape), np.inf, cf.values)
    return CostFunction(cf.axes, vals)
