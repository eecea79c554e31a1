"""The sans-IO Collaborative Tasking Module node: a facade over its roles.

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
constraint values and whether it is done (``_knowledge.py``).  Every
Solicitation, Award, Status and Challenge carries the sender's whole record of
the group, and records are merged by rules every node applies identically
(``_merge.py``):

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

Roles (paper Figure 1; tables in ``_state.py``), one module each, all sharing
one :class:`~._context.Context` (configuration, knowledge, outbox, events,
timers).  The *injector* (``_injector.py``) broadcasts a TaskOffer until some
vehicle claims the lead (``_claim.py``), then acknowledges that claim.  The
*lead* (``_lead.py``) decomposes the request, solicits bids until
``reply_by``, solves the assignment over the bids (``_problem.py``, over
``collabtask.assign``), broadcasts the award and collects acknowledgements; a
declined (or unanswered) award goes to the next best bidder by re-solving over
the bids already in hand.  A *bidder* (``_bidder.py``) answers a solicitation
with its cost functions and retransmits until acknowledged.  The *assignee*
(``_assignee.py``) broadcasts a status report every ``t_status``
(phase-jittered), answers challenges at once, and broadcasts Complete just
before execution.  Every other node is a *peer monitor* (``_monitor.py``):
after ``t_peer`` without a report it challenges, and if the challenge goes
unanswered it claims the lead at the next epoch and re-offers the task, with
the constraint values of its already assigned siblings held fixed so that the
coupled mission still holds.  ``_persistence.py`` keeps a node's duties across
a restart.

The roles form a stack: each imports only the ones below it (context, problem,
telemetry, assignee, lead, claim, monitor, injector, merge, bidder,
persistence).  The few calls a lower role makes into a higher one go through
the narrow :class:`~._context.Ports` protocol, wired here.  This facade owns
the context and the roles, and dispatches: each wire message type and each
timer kind has its handler named in one table (:data:`MESSAGE_HANDLERS`,
:data:`TIMER_HANDLERS`).
"""

from __future__ import annotations

import heapq
import random
from collections import Counter
from collections.abc import Callable, Mapping
from functools import partial
from typing import Any, ClassVar

from collabtask.tasks import Bidder, Commitment, TaskLibrary

from . import _admission as adm
from . import _state as st
from ._assignee import AssigneeRole
from ._auth import Authenticator
from ._bidder import BidderRole
from ._budget import BID_FALLBACK, GridTooLarge, bid_sample_limit, check_grid
from ._claim import ClaimRole
from ._context import (
    BROADCAST,
    SEQ_BLOCK,
    UNSIGNED_MAX_AGE,
    VERSION_SHIFT,
    Context,
    NodeConfig,
    Outgoing,
    RemoteProtocolError,
    log,
)
from ._events import (
    Event,
    Executing,
    ExecutionFailed,
    LinkRestored,
    Report,
    TaskRequest,
    VehicleFix,
)
from ._injector import InjectorRole
from ._knowledge import _Claim, _Group
from ._lead import LeadRole
from ._memo import DatagramMemo, unsigned_encoding
from ._merge import Knowledge
from ._monitor import MonitorRole
from ._persistence import Persistence, _Snapshot
from ._telemetry import TelemetryRole
from ._wire import (
    Award,
    AwardAck,
    Bid,
    BidAck,
    Challenge,
    ClaimLead,
    Complete,
    GroupRecord,
    LeadAck,
    Message,
    Modify,
    Num,
    Place,
    Retract,
    Solicitation,
    Status,
    TaskOffer,
    Telemetry,
    WireError,
    WireRequest,
    decode,
)

__all__ = [
    "BID_FALLBACK",
    "BROADCAST",
    "MESSAGE_HANDLERS",
    "SEQ_BLOCK",
    "TIMER_HANDLERS",
    "VERSION_SHIFT",
    "GridTooLarge",
    "Node",
    "NodeConfig",
    "Outgoing",
    "RemoteProtocolError",
    "_Snapshot",
    "bid_sample_limit",
    "check_grid",
]

MESSAGE_HANDLERS: dict[type[Message], tuple[type[Any], Callable[..., None]]] = {
    TaskOffer: (InjectorRole, InjectorRole.on_TaskOffer),
    Modify: (InjectorRole, InjectorRole.on_Modify),
    Retract: (InjectorRole, InjectorRole.on_Retract),
    ClaimLead: (ClaimRole, ClaimRole.on_ClaimLead),
    LeadAck: (ClaimRole, ClaimRole.on_LeadAck),
    Solicitation: (BidderRole, BidderRole.on_Solicitation),
    BidAck: (BidderRole, BidderRole.on_BidAck),
    Bid: (LeadRole, LeadRole.on_Bid),
    AwardAck: (LeadRole, LeadRole.on_AwardAck),
    Award: (AssigneeRole, AssigneeRole.on_Award),
    Status: (MonitorRole, MonitorRole.on_Status),
    Challenge: (MonitorRole, MonitorRole.on_Challenge),
    Complete: (MonitorRole, MonitorRole.on_Complete),
    Telemetry: (TelemetryRole, TelemetryRole.on_Telemetry),
}
"""Each wire message type -> (role, handler): where a reader finds what a message does.

The Node builds its dispatch table from the same rows, with the handlers bound
; a test checks every message type has a row.
"""

TIMER_HANDLERS: dict[str, tuple[type[Any], Callable[..., None]]] = {
    "offer": (InjectorRole, InjectorRole.on_timer_offer),
    "retract": (InjectorRole, InjectorRole.on_timer_retract),
    "answer_version": (Knowledge, Knowledge.on_timer_answer_version),
    "claim": (ClaimRole, ClaimRole.on_timer_claim),
    "echo": (LeadRole, LeadRole.on_timer_echo),
    "lead_status": (LeadRole, LeadRole.on_timer_lead_status),
    "reply_by": (LeadRole, LeadRole.on_timer_reply_by),
    "award": (LeadRole, LeadRole.on_timer_award),
    "resolicit": (LeadRole, LeadRole.on_timer_resolicit),
    "bid": (BidderRole, BidderRole.on_timer_bid),
    "bid_due": (BidderRole, BidderRole.on_timer_bid_due),
    "status": (AssigneeRole, AssigneeRole.on_timer_status),
    "gate": (AssigneeRole, AssigneeRole.on_timer_gate),
    "monitor": (MonitorRole, MonitorRole.on_timer_monitor),
    "challenge": (MonitorRole, MonitorRole.on_timer_challenge),
    "answer_done": (MonitorRole, MonitorRole.on_timer_answer_done),
    "answer_record": (MonitorRole, MonitorRole.on_timer_answer_record),
}
"""Each timer kind (``key[0]`` of an armed timer) -> (role, handler)."""

MessageHandler = Callable[[Any, str, float], None]
TimerHandler = Callable[..., None]


class _Ports:
    """The upward calls of :class:`~._context.Ports`, each to the role that does it."""

    def __init__(
        self,
        *,
        monitor: MonitorRole,
        injector: InjectorRole,
        claim: ClaimRole,
        knowledge: Knowledge,
        bidding: BidderRole,
    ) -> None:
        self._monitor = monitor
        self._injector = injector
        self._claim = claim
        self._knowledge = knowledge
        self._bidding = bidding

    def answer_done(self, g: _Group, idx: int, now: float) -> None:
        self._monitor.answer_done(g, idx, now)

    def apply_retract(self, group: str, retract: Retract | None = None) -> None:
        self._injector.apply_retract(group, retract)

    def bid_on(self, m: Solicitation, lead: str, now: float) -> None:
        self._bidding.bid_on(m, lead, now)

    def drop_claim(self, claim: _Claim) -> None:
        self._claim.drop_claim(claim)

    def learn_version(self, g: _Group, request: WireRequest, now: float) -> None:
        self._knowledge.learn_version(g, request, now)

    def merge(self, rec: GroupRecord, now: float, *, answer: bool = True) -> _Group | None:
        return self._knowledge.merge(rec, now, answer=answer)

    def schedule_monitor(self, g: _Group) -> None:
        self._monitor.schedule_monitor(g)

    def start_claim(
        self,
        g: _Group,
        idx: int,
        kind: st.ClaimKind,
        now: float,
        settle: float | None = None,
        *,
        whole: bool = False,
    ) -> None:
        self._claim.start_claim(g, idx, kind, now, settle, whole=whole)


class Node:
    """One CTM instance (vehicle or console).  See the module docstring."""

    HANDLER_OVERRIDES: ClassVar[Mapping[type[Message] | str, Callable[..., None]]] = {}
    """For a subclass (a test double): handlers that replace a message type's, or
    handle a timer kind (a string), each called as ``fn(node, *args)``.  Named
    here, explicitly, like the tables they amend."""

    def __init__(
        self,
        node_id: str,
        config: NodeConfig | None = None,
        *,
        bidder: Bidder | None = None,
        library: TaskLibrary | None = None,
        rng: random.Random | None = None,
        authenticator: Authenticator | None = None,
        memo: DatagramMemo | None = None,
        secret: bytes | None = None,
    ) -> None:
        self._memo = memo
        """Decoded datagrams shared with the other nodes of this process (``_memo.py``)."""
        ctx = self._ctx = Context(
            node_id,
            config,
            bidder=bidder,
            library=library,
            rng=rng,
            authenticator=authenticator,
            secret=secret,
        )
        self._telemetry = TelemetryRole(ctx)
        self._assignee = AssigneeRole(ctx)
        self._lead = LeadRole(ctx, assignee=self._assignee)
        self._claim = ClaimRole(ctx, assignee=self._assignee, lead=self._lead)
        self._monitor = MonitorRole(
            ctx, assignee=self._assignee, lead=self._lead, claim=self._claim
        )
        self._injector = InjectorRole(
            ctx, assignee=self._assignee, lead=self._lead, claim=self._claim, monitor=self._monitor
        )
        self._knowledge = Knowledge(
            ctx,
            assignee=self._assignee,
            lead=self._lead,
            claim=self._claim,
            monitor=self._monitor,
            injector=self._injector,
        )
        self._bidding = BidderRole(
            ctx, lead=self._lead, monitor=self._monitor, knowledge=self._knowledge
        )
        self._persistence = Persistence(
            ctx, assignee=self._assignee, monitor=self._monitor, knowledge=self._knowledge
        )
        ctx.ports = _Ports(
            monitor=self._monitor,
            injector=self._injector,
            claim=self._claim,
            knowledge=self._knowledge,
            bidding=self._bidding,
        )
        self._on_message = self._message_table()
        self._on_timer = self._timer_table()

    def _message_table(self) -> dict[type[Message], MessageHandler]:
        roles = self._role_objects()
        table: dict[type[Message], MessageHandler] = {
            kind: partial(fn, roles[role]) for kind, (role, fn) in MESSAGE_HANDLERS.items()
        }
        for kind, fn in self.HANDLER_OVERRIDES.items():
            if not isinstance(kind, str):
                table[kind] = partial(fn, self)
        return table

    def _timer_table(self) -> dict[str, TimerHandler]:
        roles = self._role_objects()
        table: dict[str, TimerHandler] = {
            kind: partial(fn, roles[role]) for kind, (role, fn) in TIMER_HANDLERS.items()
        }
        for kind, fn in self.HANDLER_OVERRIDES.items():
            if isinstance(kind, str):
                table[kind] = partial(fn, self)
        return table

    def _role_objects(self) -> dict[type[Any], object]:
        return {
            InjectorRole: self._injector,
            ClaimRole: self._claim,
            LeadRole: self._lead,
            BidderRole: self._bidding,
            AssigneeRole: self._assignee,
            MonitorRole: self._monitor,
            Knowledge: self._knowledge,
            TelemetryRole: self._telemetry,
        }

    # ------------------------------------------------------------------
    # The node's identity and collaborators (shared with every role)

    @property
    def id(self) -> str:
        return self._ctx.id

    @property
    def config(self) -> NodeConfig:
        return self._ctx.config

    @config.setter
    def config(self, value: NodeConfig) -> None:
        self._ctx.config = value

    @property
    def bidder(self) -> Bidder | None:
        return self._ctx.bidder

    @bidder.setter
    def bidder(self, bidder: Bidder | None) -> None:
        self._ctx.bidder = bidder

    @property
    def library(self) -> TaskLibrary:
        return self._ctx.library

    @library.setter
    def library(self, value: TaskLibrary) -> None:
        self._ctx.library = value

    @property
    def rng(self) -> random.Random:
        return self._ctx.rng

    @rng.setter
    def rng(self, value: random.Random) -> None:
        self._ctx.rng = value

    @property
    def authenticator(self) -> Authenticator | None:
        return self._ctx.authenticator

    @authenticator.setter
    def authenticator(self, value: Authenticator | None) -> None:
        self._ctx.authenticator = value

    @property
    def can_lead(self) -> bool:
        return self._ctx.can_lead

    @can_lead.setter
    def can_lead(self, value: bool) -> None:
        self._ctx.can_lead = value

    @property
    def stats(self) -> Counter[str]:
        return self._ctx.stats

    @stats.setter
    def stats(self, value: Counter[str]) -> None:
        self._ctx.stats = value

    # ------------------------------------------------------------------
    # Public API: inputs

    def inject(self, request: TaskRequest, now: float) -> str:
        """Figure 1a: transmit a new task; returns its (composite) task id."""
        return self._injector.inject(request, now)

    def retract(self, group: str, now: float) -> None:
        """Withdraw a task at any stage (offered, being bid, assigned, about to execute)."""
        self._injector.retract(group, now)

    def modify(self, group: str, request: TaskRequest, now: float) -> None:
        """Change a task underway: the group is re-offered at a new version (and group epoch)."""
        self._injector.modify(group, request, now)

    def receive(self, data: bytes, now: float) -> None:
        """Handle one datagram from the network.  Never raises: bad input is counted and dropped.

        Exactly one counter rises per datagram: ``drop.<reason>`` (malformed, or
        well-formed nonsense), ``reject.<reason>`` (authentication), ``ignored.<why>``
        (not for this node), ``error.internal`` (a bug of this node, see
        :meth:`~._context.Context.internal_error`: a state table refusing a move
        its guard allowed among them) or ``recv.<Message>`` (handled).
        """
        self._ctx.now = now
        try:
            self._receive(data, now)
        except Exception as exc:  # outside the handlers: decoding, authentication
            self._ctx.internal_error("receive", exc)

    def _receive(self, data: bytes, now: float) -> None:
        ctx = self._ctx
        memo = self._memo
        try:
            env = decode(data) if memo is None else memo.decode(data)
        except WireError as exc:
            ctx.stats[f"drop.{exc.reason}"] += 1
            log.debug("%s: dropped datagram: %s", ctx.id, exc)
            return
        if ctx.authenticator is not None:
            # No size check here: what was signed is re-encoded exactly, whatever its size.
            unsigned = unsigned_encoding(env) if memo is None else memo.unsigned(data, env)
            why = ctx.authenticator.verify(
                env.sender, env.seq, env.sent_at, unsigned, env.auth, now
            )
            if why is not None:
                ctx.stats[f"reject.{why}"] += 1
                log.debug("%s: rejected datagram from %r: %s", ctx.id, env.sender, why)
                return
        if env.dest and env.dest != ctx.id:
            ctx.stats["ignored.not_for_me"] += 1
            return
        if env.sender == ctx.id and not env.dest:
            ctx.stats["ignored.own_broadcast"] += 1
            return
        if ctx.limiter is not None and not ctx.limiter.allow(env.sender, now):
            ctx.stats["drop.rate_limited"] += 1
            return
        if ctx.authenticator is None and not abs(now - env.sent_at) <= UNSIGNED_MAX_AGE:
            ctx.stats["drop.stale"] += 1
            log.debug("%s: dropped a datagram sent at %s by %r", ctx.id, env.sent_at, env.sender)
            return
        ctx.datagram_from = env.sender
        try:
            self._dispatch(env.body, env.sender, now)
        except RemoteProtocolError as exc:
            ctx.stats[f"drop.{exc.reason}"] += 1
            log.debug(
                "%s: dropped %s from %s: %s", ctx.id, type(env.body).__name__, env.sender, exc
            )
        except (ValueError, KeyError, IndexError, OverflowError, ZeroDivisionError) as exc:
            # Well-typed but nonsensical content that slipped past the checks above
            # (a constraint naming a missing task, an axis too short...).  Counted apart
            # from the reasons above so that tests can insist it stays at zero.
            ctx.stats["drop.semantic"] += 1
            log.warning(
                "%s: rejected %s from %s: %r", ctx.id, type(env.body).__name__, env.sender, exc
            )
        except Exception as exc:  # LocalProtocolError among them: a bug of ours
            ctx.internal_error(f"{type(env.body).__name__} from {env.sender}", exc)
        else:
            ctx.stats[f"recv.{type(env.body).__name__}"] += 1
        finally:
            ctx.datagram_from = None

    def _dispatch(self, body: Message, sender: str, now: float) -> None:
        wrong = adm.role_problem(body, sender)
        if wrong is not None:
            raise RemoteProtocolError("wrong_role", wrong)
        self._on_message[type(body)](body, sender, now)

    def report(self, event: Report, now: float) -> None:
        """Input from the executor: performing a task, failing it, the link is back, a fix."""
        ctx = self._ctx
        ctx.now = now
        if isinstance(event, VehicleFix):
            self._telemetry.telemetry(event, now)
            return
        if isinstance(event, LinkRestored):
            self._assignee.announce_all()
            return
        gid, idx = ctx.split_task_id(event.task_id)
        g = ctx.groups.get(gid)
        if g is None or idx >= len(g.slots) or not self._assignee.holds(g, idx):
            ctx.stats["report.stale"] += 1
            return
        if isinstance(event, Executing):
            self._assignee.executing(g, idx, event.task_id, now)
        else:  # ExecutionFailed: give the task back to the team, not to the floor
            assert isinstance(event, ExecutionFailed)
            self._assignee.release(g, idx, "failed")
            self._claim.start_claim(g, idx, st.ClaimKind.REOFFER, now, settle=0.0)

    def handle_timer(self, now: float) -> None:
        """Fire every timer due at or before ``now``.  Never raises (see ``internal_error``)."""
        ctx = self._ctx
        ctx.now = now
        while ctx.heap and ctx.heap[0][0] <= now:
            when, _, key = heapq.heappop(ctx.heap)
            if ctx.timers.get(key) != when:
                continue  # re-armed or cancelled
            del ctx.timers[key]
            try:
                self._on_timer[key[0]](now, *key[1:])
            except Exception as exc:  # LocalProtocolError among them: a bug of ours
                ctx.internal_error(f"timer {key[0]}", exc)
        ctx.compact_timers()

    # ------------------------------------------------------------------
    # Public API: outputs

    def get_timer(self) -> float | None:
        """Absolute time at which :meth:`handle_timer` wants to be called, if any."""
        ctx = self._ctx
        while ctx.heap and ctx.timers.get(ctx.heap[0][2]) != ctx.heap[0][0]:
            heapq.heappop(ctx.heap)
        return ctx.heap[0][0] if ctx.heap else None

    def messages_to_send(self) -> list[Outgoing]:
        out, self._ctx.out = self._ctx.out, []
        return out

    def next_event(self) -> Event | None:
        return self._ctx.events.popleft() if self._ctx.events else None

    # ------------------------------------------------------------------
    # Persistence (journals)

    def snapshot(self) -> bytes:
        """This node's durable duties, to be restored after a crash (see ``_persistence.py``)."""
        return self._persistence.snapshot()

    def restore(self, data: bytes, now: float) -> None:
        """Resume from :meth:`snapshot` (on a freshly built node with the same id)."""
        self._persistence.restore(data, now)

    # ------------------------------------------------------------------
    # Introspection (consoles, tests)

    def known_groups(self) -> list[GroupRecord]:
        """This node's current knowledge of every group, as records."""
        return [g.record() for g in self._ctx.groups.values()]

    def plane_position(self, x: Place, y: Num) -> tuple[float, float]:
        """A record's target (``x``, ``y`` of a request or task) in this node's plane.

        Metres as they are; a :class:`WireGeo` through this node's frame
        (docs/geography.md).  Raises ``ValueError`` for a position not in this
        node's form (the node itself never keeps one: it drops such records).
        """
        return self._ctx.places.xy(x, y)

    def assigned(self) -> list[Commitment]:
        """Tasks this vehicle is assigned and has not yet performed."""
        return self._ctx.commitments()

    # The shared context's outbox, timers and knowledge, under the names tests use.

    def _send(self, body: Message, dest: str | None = None) -> None:
        self._ctx.send(body, dest)

    def _set_timer(self, key: tuple[Any, ...], when: float) -> None:
        self._ctx.set_timer(key, when)

    def _cancel_timer(self, key: tuple[Any, ...]) -> None:
        self._ctx.cancel_timer(key)

    @property
    def _heap(self) -> list[tuple[float, int, tuple[Any, ...]]]:
        return self._ctx.heap

    @property
    def _timers(self) -> dict[tuple[Any, ...], float]:
        return self._ctx.timers

    @property
    def _seq(self) -> int:
        return self._ctx.seq

    @_seq.setter
    def _seq(self, seq: int) -> None:
        self._ctx.seq = seq

    @property
    def _groups(self) -> dict[str, _Group]:
        return self._ctx.groups

    @property
    def _tombstones(self) -> set[str]:
        return self._ctx.tombstones

    @property
    def _limiter(self) -> adm.SenderLimiter | None:
        return self._ctx.limiter
