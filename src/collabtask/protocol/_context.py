"""The context every role of a node shares: configuration, knowledge, outbox, events, timers."""

from __future__ import annotations

import hashlib
import heapq
import logging
import math
import random
import secrets
from array import array
from collections import Counter, deque
from dataclasses import dataclass, field
from typing import Any, Protocol

import msgspec

from collabtask.costs import CostFunction
from collabtask.geo import Frame, GeoPoint
from collabtask.tasks import (
    Bidder,
    Commitment,
    Decomposition,
    GridSpec,
    TaskLibrary,
)

from . import _admission as adm
from . import _state as st
from ._auth import Authenticator
from ._budget import GridTooLarge, _check_tasks, bid_sample_limit
from ._events import (
    Event,
    TaskRequest,
)
from ._knowledge import _BidState, _Claim, _Group, _Injector, _Round, _signature
from ._places import METRES, PlaceMismatch, Places
from ._wire import (
    PROTOCOL_VERSION,
    Envelope,
    GroupRecord,
    Message,
    Num,
    Place,
    Retract,
    Solicitation,
    WireRequest,
    encode,
)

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
UNSIGNED_MAX_AGE = 30.0
"""Without an authenticator, how far a datagram's send time may be from our clock (s).

As the authenticator's freshness window: a team shares one mission clock and no
radio delays a datagram this long, so an unsigned one this old (or early) is a
stale capture sent again."""
CLAIM_HEADROOM = 4
"""The claim back-off spreads ranks over this many times ``claim_team`` candidates, so
that rarely two of a team wait zero (``ranked_wait``: one in that many does)."""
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


def ranked_wait(window: float, team: int, place: float) -> float:
    """How long a candidate at ``place`` in (0, 1] waits before answering for the team.

    ``window x max(0, 1 + ln(place) / ln(team))``: a truncated exponential spread,
    so that whatever the team's size up to ``team``, about one candidate answers
    within a radio delay of the first, and the rest hear it and stay silent
    (``_claim.py`` explains it for claims; answers to a peer that missed a
    record, a version or a completion use it too).  One candidate in ``team``
    answers at once.
    """
    if window <= 0:
        return 0.0
    return window * max(0.0, 1.0 + math.log(place) / math.log(max(team, 2)))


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
    t_bid_stagger: float = 0.1
    """Extra seconds of a first round's reply window per second its tasks' own time
    window opens after now (at most ``t_bid_stagger_max``): rounds of many tasks
    offered at once close in the order their windows open, and vehicles bid ``t_bid``
    before the close, so each bid and award counts what the more urgent rounds
    awarded (docs/cbba.md)."""
    t_bid_stagger_max: float = 30.0
    """Longest extra reply window ``t_bid_stagger`` gives a round."""
    t_retry: float = 0.4
    """Retransmission interval for offers, claims, bids and awards."""
    award_tries: int = 6
    """Award transmissions before an unacknowledged award counts as declined."""
    claim_tries: int = 4
    """Claim transmissions waiting for the injector's acknowledgement."""
    t_claim_spacing: float = 0.2
    """Mean gap (s) between consecutive candidates' claims of an offer, at least a radio
    delay: the candidates spread over ``t_claim_spacing x ln(claim_team)`` by rank
    (``_claim.py``), so that usually one claims.  Answers to what a peer missed (its
    record, a newer version, a completion) wait 0.05 s plus the same spread."""
    claim_team: int = 100
    """Vehicles that may answer one offer: the team's size, or an upper bound of it.
    Up to this many, about one claims each offer (1.2-1.4 on average); beyond, a few
    more.  It sets how long the first claim waits, ``t_claim_spacing x ln(4 x
    claim_team / V)`` in a team of V (0.3 s when it is the team's size), so a node
    that knows its team should say so: the simulator gives its scenario's size."""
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
    origin: GeoPoint | None = None
    """The team's declared origin (WGS84): the plane is the local east-north frame about it
    and targets travel as latitude/longitude (docs/geography.md).  None: the plane's
    metres travel as they are, as they always have; ``area`` is metres about it either way."""


# --------------------------------------------------------------------------
# Internal state


class Ports(Protocol):
    """Calls a lower role makes into a higher one; wired by the Node."""

    def answer_done(self, g: _Group, idx: int, now: float) -> None: ...

    def apply_retract(self, group: str, retract: Retract | None = None) -> None: ...

    def bid_on(self, m: Solicitation, lead: str, now: float) -> None: ...

    def drop_claim(self, claim: _Claim) -> None: ...

    def learn_version(self, g: _Group, request: WireRequest, now: float) -> None: ...

    def merge(self, rec: GroupRecord, now: float, *, answer: bool = True) -> _Group | None: ...

    def schedule_monitor(self, g: _Group) -> None: ...

    def start_claim(
        self,
        g: _Group,
        idx: int,
        kind: st.ClaimKind,
        now: float,
        settle: float | None = None,
        *,
        whole: bool = False,
    ) -> None: ...


class Context:
    """Everything the roles of one node share (see the module docstring)."""

    def __init__(
        self,
        node_id: str,
        config: NodeConfig | None = None,
        *,
        bidder: Bidder | None = None,
        library: TaskLibrary | None = None,
        rng: random.Random | None = None,
        authenticator: Authenticator | None = None,
        secret: bytes | None = None,
    ) -> None:
        self.ports: Ports
        """The roles above, wired by the Node."""
        if not node_id or len(node_id) > 64:
            raise ValueError("node id must be 1..64 characters")
        self.id = node_id
        self.config = config or NodeConfig()
        self.bidder = bidder
        self.library = library if library is not None else TaskLibrary.default()
        self.rng = rng if rng is not None else random.Random(0)
        if secret is not None and len(secret) < 16:
            raise ValueError("a node's retraction secret must be at least 16 bytes")
        self._secret = secret
        if secret is None and rng is None:
            # No random source given to derive it from: the default one is the same
            # for every node, so the key comes from the OS.
            self._secret = secrets.token_bytes(32)
        self.authenticator = authenticator
        self.can_lead = (
            self.config.can_lead if self.config.can_lead is not None else bidder is not None
        )
        self.stats: Counter[str] = Counter()
        self.seq = 0
        self.out: list[Outgoing] = []
        self.events: deque[Event] = deque()
        self.timers: dict[tuple[Any, ...], float] = {}
        self.heap: list[tuple[float, int, tuple[Any, ...]]] = []
        self.tseq = 0
        self.groups: dict[str, _Group] = {}
        self.tombstones: set[str] = set()
        self.retract_answered: dict[str, float] = {}
        self.retract_witnesses: dict[str, set[str]] = {}
        """Unauthenticated relays of a retraction not yet believed: group -> senders."""
        self.retractions: dict[str, Retract] = {}
        """The retraction believed for each tombstone, proof and all: what we answer with."""
        self.injected: dict[str, _Injector] = {}
        self.claims: dict[tuple[str, int], _Claim] = {}
        self.rounds: dict[int, _Round] = {}
        self.round_of: dict[tuple[str, int], int] = {}
        self.rid = 0
        self.bids: dict[tuple[str, int, int, str], _BidState] = {}
        self.award_answers: dict[tuple[str, int, int, int], bool] = {}
        self.answered: dict[tuple[str, int], float] = {}
        self.sent_costs: dict[tuple[str, int, int], tuple[CostFunction, frozenset[str], float]] = {}
        """(group, group epoch, index) -> the cost function bid, the commitments then, when."""
        self.n_injected = 0
        self.boot = self.rng.getrandbits(16)
        self.monitor_offset = self.rng.uniform(0.0, self.config.t_monitor_spread)
        self.resolicits: Counter[tuple[str, tuple[int, ...]]] = Counter()
        self.telemetry_sent = -math.inf
        self.now = 0.0
        self.init_admission()
        self.auth_overhead = authenticator.overhead if authenticator is not None else 0
        self.sample_limit = bid_sample_limit(self.auth_overhead)
        origin = self.config.origin
        self.places = METRES if origin is None else Places(Frame(origin))
        """How this node places wire positions in its plane (``protocol/_places.py``)."""

    def plane_location(self, request: TaskRequest) -> tuple[float, float]:
        """An operator's target in this node's plane (raises LocalProtocolError)."""
        if request.geo is not None:
            frame = self.places.frame
            if frame is None:
                raise st.LocalProtocolError(
                    "a geographic target needs the team's origin (NodeConfig.origin, --origin)"
                )
            return frame.to_plane(request.geo)
        x, y = request.location
        if not (math.isfinite(x) and math.isfinite(y)):
            raise st.LocalProtocolError(f"target location must be finite, got {request.location}")
        return float(x), float(y)

    def wire_location(self, request: TaskRequest) -> tuple[Place, Num]:
        """An operator's target as this node sends it (plane metres, or WGS84 with an origin)."""
        x, y = self.plane_location(request)
        return self.places.wire(x, y, geo=request.geo)

    def request_xy(self, request: WireRequest) -> tuple[float, float]:
        """Where a request's target lies in this node's plane (raises RemoteProtocolError)."""
        try:
            return self.places.request_xy(request)
        except PlaceMismatch as exc:
            raise RemoteProtocolError("frame_mismatch", str(exc)) from None
        except ValueError:
            raise RemoteProtocolError("bad_record", "non-finite target location") from None

    def check_request(self, request: TaskRequest, now: float) -> None:
        """Refuse, before anything is sent, a request no lead could decompose."""
        if request.template not in self.library:
            raise st.LocalProtocolError(f"unknown template or task kind {request.template!r}")
        x, y = self.plane_location(request)
        wreq = WireRequest(request.template, x, y, dict(request.params))
        problem = adm.request_problem(wreq, self.config.area, self.config.max_task_seconds)
        if problem is not None:
            raise st.LocalProtocolError(f"{request.template}: {problem[1]}")
        try:
            dec = self.library.decompose(
                request.template, (x, y), now=now, grid=self.config.grid, params=request.params
            )
            _check_tasks(dec.tasks, request.template, self.sample_limit)
        except GridTooLarge as exc:
            raise st.LocalProtocolError(str(exc)) from None
        except ValueError as exc:
            raise st.LocalProtocolError(f"{request.template}: {exc}") from None

    def check_remote_request(self, request: WireRequest, now: float) -> None:
        """An offered request no lead could decompose is refused, not claimed."""
        if request.version >= MAX_VERSION:
            raise RemoteProtocolError("bad_request", f"version {request.version}")
        at = self.request_xy(request)
        problem = adm.request_problem(request, self.config.area, self.config.max_task_seconds, at)
        if problem is not None:
            raise RemoteProtocolError(*problem)
        try:
            self.check_request(TaskRequest(request.template, at, request.params), now)
        except st.LocalProtocolError as exc:
            raise RemoteProtocolError("bad_request", str(exc)) from None

    def init_admission(self) -> None:
        c = self.config
        self.limiter = (
            adm.SenderLimiter(c.sender_rate, max(c.sender_burst, 1.0), max(c.max_senders, 1))
            if c.sender_rate > 0
            else None
        )
        self.ledger = adm.GroupLedger(
            c.max_groups_per_issuer, c.max_groups_per_sender, c.max_open_groups
        )
        self.datagram_from: str | None = None
        """Sender of the datagram being handled (None outside ``receive``: our own doing)."""
        self.solicitors: dict[str, set[str]] = {}
        """Group -> every node heard soliciting bids for it: the only ones that award it."""
        grid = c.grid
        reach = max(
            [grid.time_horizon, *(t.horizon or 0.0 for t in self.library.templates.values())]
        )
        # A lead's time axis covers its horizon from its own now, moved at most as far
        # again by a coupling window with assigned siblings; a minute of slack for skew.
        self.reach = 2 * reach + grid.lead_time + 2 * grid.time_step + 60.0

    def check_origin(self, group: str, request: WireRequest) -> None:
        """A group id its issuer cannot have made, or an implausible request: a forgery."""
        if not adm.issuer_matches(group, request.issuer):
            raise RemoteProtocolError("bad_issuer", f"{group!r} issued by {request.issuer!r}")
        at = self.request_xy(request)
        problem = adm.request_problem(request, self.config.area, self.config.max_task_seconds, at)
        if problem is not None:
            raise RemoteProtocolError(*problem)
        known = self.groups.get(group)
        if known is not None:
            # A task keeps its first seal through every version: another one (a copy
            # altered to make its retraction forgeable, or a flipped bit) is ignored,
            # the rest of the copy is judged on its merits as before seals.
            known.learn_seal(request)

    def admit(self, group: str, request: WireRequest) -> None:
        """Take on a group this node does not hold yet, unless its issuer or sender has too many.

        A group in our own name and boot that we never injected is a forgery or a
        bit-flip of one of ours: we are the one node that knows, so we retract it
        for everyone (and answer its later records with the tombstone).
        """
        if (
            self.datagram_from is not None
            and request.issuer == self.id
            and group not in self.injected
            and group.startswith(f"{self.id}#{self.boot:04x}.")
        ):
            retract = self.disowning(group, request)
            self.ports.apply_retract(group, retract)
            self.retract_answered[group] = self.now
            self.send(retract)
            raise RemoteProtocolError("disowned", group)
        over = self.ledger.admit(group, request.issuer, self.datagram_from, self.is_open)
        if over is not None:
            raise RemoteProtocolError("too_many_groups", over)

    @property
    def secret(self) -> bytes:
        """The key this node's retraction secrets derive from (``adm.retract_secret``).

        Unless given, derived (at first use) from the random source's state without
        drawing from it: a simulation stays as it was, and a source the OS seeded
        is unguessable (real runtimes pass their own from the OS).
        """
        if self._secret is None:
            state = array("Q", self.rng.getstate()[1]).tobytes()
            self._secret = hashlib.blake2b(state, digest_size=32).digest()
        return self._secret

    @secret.setter
    def secret(self, value: bytes) -> None:
        self._secret = value

    def seal(self, group: str) -> bytes:
        """The seal of a request this node issues for ``group``."""
        return adm.seal_of(adm.halfway(adm.retract_secret(self.secret, group)), group)

    def retraction(self, group: str) -> Retract:
        """Our retraction of a group we issued, with the secret its seal commits to."""
        return Retract(group, adm.retract_secret(self.secret, group))

    def disowning(self, group: str, request: WireRequest) -> Retract:
        """Our retraction of a forgery in our name, proving it a copy where we can.

        A bit-flipped copy of one of our requests carries the seal of the genuine
        group: the half-way key of that group shows the seal is not this group's,
        and does not let anyone retract the genuine one.  A request sealed by
        someone else cannot be disowned by proof (its retraction is then refused
        by an unauthenticated team, like any other unproven one).
        """
        for inj in self.injected.values():
            if request.seal and inj.request.seal == request.seal and inj.group != group:
                half = adm.halfway(adm.retract_secret(self.secret, inj.group))
                return Retract(group, half, inj.group)
        return Retract(group)

    def is_open(self, group: str) -> bool:
        g = self.groups.get(group)
        return g is not None and group not in self.tombstones and not g.done()

    def internal_error(self, where: str, exc: Exception) -> None:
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

    def send(self, body: Message, dest: str | None = None) -> None:
        self.seq += 1
        env = Envelope(PROTOCOL_VERSION, self.id, self.seq, self.now, body, dest or "")
        kind = type(body).__name__
        data = encode(env)
        if self.authenticator is not None:
            data = encode(msgspec.structs.replace(env, auth=self.authenticator.sign(data)))
        self.out.append(Outgoing(dest, data, kind))
        self.stats[f"sent.{kind}"] += 1

    # Timers.  ``timers`` maps each armed key to its due time; ``heap`` holds
    # (due, arming sequence, key) entries, some stale: a key re-armed at another time
    # or cancelled leaves its old entry behind, skipped when it surfaces.  An entry is
    # live if its key is armed at its time; several live entries of one key (armed at
    # t1, t2, t1 again) fire once: the first deletes the key.  Two rules bound the heap
    # by the live timers: re-arming a key at the time it already has pushes nothing
    # (status reports re-arm the peer monitor at an unchanged deadline), and once the
    # entries exceed twice the timers by more than a slack, the heap is rebuilt from
    # each key's earliest live entry -- the one that would have fired, so compaction
    # never changes which timer fires when.

    def set_timer(self, key: tuple[Any, ...], when: float) -> None:
        if self.timers.get(key) == when:
            return  # already armed then: its entry is in the heap
        self.timers[key] = when
        self.tseq += 1
        heapq.heappush(self.heap, (when, self.tseq, key))
        self.compact_timers()

    def cancel_timer(self, key: tuple[Any, ...]) -> None:
        if self.timers.pop(key, None) is not None:
            self.compact_timers()

    def compact_timers(self) -> None:
        if len(self.heap) <= 2 * len(self.timers) + _TIMER_SLACK:
            return
        first: dict[tuple[Any, ...], tuple[float, int, tuple[Any, ...]]] = {}
        for entry in self.heap:
            when, n, key = entry
            if self.timers.get(key) == when and (key not in first or n < first[key][1]):
                first[key] = entry
        self.heap = list(first.values())
        heapq.heapify(self.heap)

    def claim_ranks(self) -> int:
        """How many ranks the candidates of an offer spread over (``ranked_wait``'s team)."""
        return CLAIM_HEADROOM * max(self.config.claim_team, 1)

    def claim_window(self) -> float:
        """The longest wait of a candidate answering for the team (``ranked_wait``)."""
        return self.config.t_claim_spacing * math.log(self.claim_ranks())

    def answer_delay(self) -> float:
        """A random moment to wait before answering what a peer missed (one node answers)."""
        u = 1.0 - self.rng.random()
        return 0.05 + ranked_wait(self.claim_window(), self.claim_ranks(), u)

    def jitter(self, spread: float) -> float:
        return self.rng.uniform(-spread, spread) if spread > 0 else 0.0

    @staticmethod
    def split_task_id(task_id: str) -> tuple[str, int]:
        gid, _, idx = task_id.rpartition("/")
        if not gid or not idx.isdigit():
            raise st.LocalProtocolError(f"not an executable task id: {task_id!r}")
        return gid, int(idx)

    def t_peer(self, g: _Group, idx: int) -> float:
        if self.config.t_peer is not None:
            return self.config.t_peer
        if 0 <= idx < len(g.tasks):
            return g.tasks[idx].t_peer
        return max((t.t_peer for t in g.tasks), default=30.0)

    def challenge_grace(self) -> float:
        """How long a challenge and the claim that may follow take to play out."""
        c = self.config
        return c.t_challenge * c.challenge_tries + c.t_claim + c.t_monitor_spread + 1.0

    def default_t_peer(self) -> float:
        return self.config.t_peer if self.config.t_peer is not None else 30.0

    def commitments(self, exclude: tuple[str, int] | None = None) -> list[Commitment]:
        out = []
        for g in self.groups.values():
            for i, s in enumerate(g.slots):
                if s.mine is st.Assignee.ASSIGNED and (g.id, i) != exclude:
                    out.append(Commitment(f"{g.id}/{i}", g.tasks[i], dict(s.values)))
        return out

    def answer_tombstone(self, group: str, now: float) -> bool:
        """If ``group`` was retracted, tell the sender (rate-limited) and return True."""
        base = group.split("/")[0]
        if base not in self.tombstones:
            return False
        last = self.retract_answered.get(base, -math.inf)
        if now - last >= self.config.t_retry:
            self.retract_answered[base] = now
            self.send(self.retractions.get(base) or Retract(base))
        self.stats["answered.retracted"] += 1
        return True

    def decompose(self, request: WireRequest, now: float) -> Decomposition:
        """Decompose a request as a lead would (raises ``ValueError`` if it cannot)."""
        return self.library.decompose(
            request.template,
            self.places.request_xy(request),
            now=now,
            grid=self.config.grid,
            params=request.params,
        )

    def signatures(
        self, request: WireRequest, now: float
    ) -> set[tuple[str, float, float, str]] | None:
        """The executable tasks a request decomposes into (None: it cannot be decomposed)."""
        try:
            dec = self.decompose(request, now)
        except ValueError:
            return None
        return {_signature(t) for t in dec.tasks}
