"""Everything that affects the protocol's state machines lives here.

The paper's Figure 1 draws five state transition diagrams; each becomes one
table below, mapping ``(state, event) -> next state``, and claiming the lead a
sixth (:data:`CLAIM`, with :data:`CLAIM_TIMEOUT` saying what the claim timer
means for each kind of claim).  This file does not know which node it runs on
or what the messages contain: a role module decides which event happened and
moves its record (``_knowledge.py``: ``move``, ``assignee_move``,
``peer_move``), the one entry point that calls :func:`advance`, which raises
:class:`LocalProtocolError` for a move the table does not allow (inside
``receive`` and ``handle_timer`` the node counts it as an internal error).  The
docs' state diagrams (``docs/protocol.md``) are generated from these tables by
:func:`mermaid`.

Rules:

* A role's state only ever changes through its record's entry point, and that
  only through :func:`advance`.
* Terminal states have no outgoing transitions.
* Events are named after what happened, in the paper's vocabulary.
"""

from __future__ import annotations

from enum import Enum
from typing import TypeVar

__all__ = [
    "ASSIGNEE",
    "BIDDER",
    "CLAIM",
    "CLAIM_TIMEOUT",
    "INJECTOR",
    "LEAD",
    "LEAD_WATCH",
    "PEER",
    "ROLES",
    "Assignee",
    "Bidder",
    "Claim",
    "ClaimKind",
    "Injector",
    "Lead",
    "LeadWatch",
    "LocalProtocolError",
    "Peer",
    "advance",
    "mermaid",
]


class LocalProtocolError(RuntimeError):
    """The local caller asked for a move the protocol does not allow."""


class Injector(Enum):
    """Figure 1a: the user transmits a task and acknowledges one vehicle's claim."""

    OFFERING = "offering"
    ACKNOWLEDGED = "acknowledged"
    RETRACTED = "retracted"


class Lead(Enum):
    """Figure 1b/1c: solicit, collect bids, award, collect acknowledgements (one round).

    Claiming the lead comes before a round exists: it is the :class:`Claim` table."""

    SOLICITING = "soliciting"
    AWARDING = "awarding"
    WAITING = "waiting"
    """No feasible assignment yet: re-solicit after a back-off."""
    DONE = "done"
    ABANDONED = "abandoned"


class Bidder(Enum):
    """Figure 1d: bid, then watch for the award."""

    BIDDING = "bidding"
    ACKNOWLEDGED = "acknowledged"
    CLOSED = "closed"


class Assignee(Enum):
    """The winner: queue the task, report status every t_status, report completion."""

    UNASSIGNED = "unassigned"
    """Not this node's task (yet): where every slot starts."""
    ASSIGNED = "assigned"
    EXECUTED = "executed"
    RELEASED = "released"


class ClaimKind(Enum):
    """Why a node claims the lead: what ends its claim (the :data:`CLAIM` table)."""

    OFFER = "offer"
    """Answering a TaskOffer or Modify: the injector acknowledges one claimer."""
    REOFFER = "reoffer"
    """Re-offering a task or group whose lead or assignee fell silent: the smaller id wins."""


class Claim(Enum):
    """A claim of the lead (Figure 1b's first step, before any round)."""

    CLAIMING = "claiming"
    LEADING = "leading"
    """Won: the round (a :class:`Lead` table) begins."""
    DROPPED = "dropped"


class LeadWatch(Enum):
    """A peer's watch over a group's lead (Figure 1e for a group not yet decomposed)."""

    SILENT = "silent"
    """Neither challenged nor answered since the group was (re)learnt."""
    CHALLENGED = "challenged"
    """This node challenged the lead; no answer from the lead itself since."""
    ANSWERED = "answered"
    """The lead itself was heard after the last challenge: the challenge is answered."""


class Peer(Enum):
    """Figure 1e: monitor status reports, challenge, claim the lead when unanswered."""

    MONITORING = "monitoring"
    CHALLENGING = "challenging"
    CLAIMING = "claiming"
    CLOSED = "closed"
    """Completed, or handed over to a re-offer this node leads."""


INJECTOR: dict[tuple[Injector, str], Injector] = {
    (Injector.OFFERING, "claim_received"): Injector.ACKNOWLEDGED,
    (Injector.OFFERING, "retract"): Injector.RETRACTED,
    (Injector.ACKNOWLEDGED, "claim_received"): Injector.ACKNOWLEDGED,
    (Injector.ACKNOWLEDGED, "modify"): Injector.OFFERING,
    (Injector.ACKNOWLEDGED, "retract"): Injector.RETRACTED,
    (Injector.OFFERING, "modify"): Injector.OFFERING,
}

LEAD: dict[tuple[Lead, str], Lead] = {
    (Lead.SOLICITING, "reply_by_passed"): Lead.AWARDING,
    (Lead.SOLICITING, "no_feasible_assignment"): Lead.WAITING,
    (Lead.AWARDING, "award_declined"): Lead.AWARDING,
    (Lead.AWARDING, "all_awards_accepted"): Lead.DONE,
    (Lead.AWARDING, "no_feasible_assignment"): Lead.WAITING,
    (Lead.WAITING, "resolicit"): Lead.SOLICITING,
    (Lead.SOLICITING, "superseded"): Lead.ABANDONED,
    (Lead.AWARDING, "superseded"): Lead.ABANDONED,
    (Lead.WAITING, "superseded"): Lead.ABANDONED,
}

BIDDER: dict[tuple[Bidder, str], Bidder] = {
    (Bidder.BIDDING, "bid_acknowledged"): Bidder.ACKNOWLEDGED,
    (Bidder.BIDDING, "reply_by_passed"): Bidder.CLOSED,
    (Bidder.BIDDING, "award_seen"): Bidder.CLOSED,
    (Bidder.ACKNOWLEDGED, "award_seen"): Bidder.CLOSED,
    (Bidder.ACKNOWLEDGED, "reply_by_passed"): Bidder.CLOSED,
}

ASSIGNEE: dict[tuple[Assignee, str], Assignee] = {
    (Assignee.UNASSIGNED, "awarded"): Assignee.ASSIGNED,
    (Assignee.RELEASED, "awarded"): Assignee.ASSIGNED,
    (Assignee.ASSIGNED, "awarded"): Assignee.ASSIGNED,
    (Assignee.UNASSIGNED, "kept"): Assignee.ASSIGNED,
    (Assignee.UNASSIGNED, "restored"): Assignee.ASSIGNED,
    (Assignee.UNASSIGNED, "restored_executed"): Assignee.EXECUTED,
    (Assignee.ASSIGNED, "status_due"): Assignee.ASSIGNED,
    (Assignee.ASSIGNED, "challenged"): Assignee.ASSIGNED,
    (Assignee.ASSIGNED, "executing"): Assignee.EXECUTED,
    (Assignee.ASSIGNED, "retracted"): Assignee.RELEASED,
    (Assignee.ASSIGNED, "superseded"): Assignee.RELEASED,
    (Assignee.ASSIGNED, "displaced"): Assignee.RELEASED,
    (Assignee.ASSIGNED, "failed"): Assignee.RELEASED,
    (Assignee.ASSIGNED, "modified"): Assignee.RELEASED,
}

CLAIM: dict[tuple[Claim, str], Claim] = {
    (Claim.CLAIMING, "unacknowledged"): Claim.CLAIMING,
    (Claim.CLAIMING, "acknowledged"): Claim.LEADING,
    (Claim.CLAIMING, "injector_silent"): Claim.LEADING,
    (Claim.CLAIMING, "uncontested"): Claim.LEADING,
    (Claim.CLAIMING, "outranked"): Claim.DROPPED,
    (Claim.CLAIMING, "overtaken"): Claim.DROPPED,
    (Claim.CLAIMING, "withdrawn"): Claim.DROPPED,
}

CLAIM_TIMEOUT: dict[tuple[ClaimKind, bool, bool], str] = {
    # (kind, tries left, a smaller competitor heard) -> the claim timer's event
    (ClaimKind.OFFER, True, False): "unacknowledged",
    (ClaimKind.OFFER, True, True): "unacknowledged",
    (ClaimKind.OFFER, False, False): "injector_silent",
    (ClaimKind.OFFER, False, True): "injector_silent",
    (ClaimKind.REOFFER, True, True): "outranked",
    (ClaimKind.REOFFER, False, True): "outranked",
    (ClaimKind.REOFFER, True, False): "uncontested",
    (ClaimKind.REOFFER, False, False): "uncontested",
}
"""What the claim timer means: an offer claim retries until the injector answers, then
leads anyway (Claim 1: no task falls on the floor); a re-offer claim yields to a smaller
id that claimed too, else leads."""

LEAD_WATCH: dict[tuple[LeadWatch, str], LeadWatch] = {
    (LeadWatch.SILENT, "activity_heard"): LeadWatch.SILENT,
    (LeadWatch.CHALLENGED, "activity_heard"): LeadWatch.CHALLENGED,
    (LeadWatch.ANSWERED, "activity_heard"): LeadWatch.ANSWERED,
    (LeadWatch.SILENT, "claim_heard"): LeadWatch.SILENT,
    (LeadWatch.CHALLENGED, "claim_heard"): LeadWatch.CHALLENGED,
    (LeadWatch.ANSWERED, "claim_heard"): LeadWatch.ANSWERED,
    (LeadWatch.SILENT, "lead_answered"): LeadWatch.ANSWERED,
    (LeadWatch.CHALLENGED, "lead_answered"): LeadWatch.ANSWERED,
    (LeadWatch.ANSWERED, "lead_answered"): LeadWatch.ANSWERED,
    (LeadWatch.SILENT, "challenged"): LeadWatch.CHALLENGED,
    (LeadWatch.CHALLENGED, "challenged"): LeadWatch.CHALLENGED,
    (LeadWatch.ANSWERED, "challenged"): LeadWatch.CHALLENGED,
}

PEER: dict[tuple[Peer, str], Peer] = {
    (Peer.MONITORING, "status_heard"): Peer.MONITORING,
    (Peer.MONITORING, "t_peer_passed"): Peer.CHALLENGING,
    (Peer.CHALLENGING, "status_heard"): Peer.MONITORING,
    (Peer.CHALLENGING, "challenge_unanswered"): Peer.CLAIMING,
    (Peer.CLAIMING, "status_heard"): Peer.MONITORING,
    (Peer.CLAIMING, "claim_lost"): Peer.MONITORING,
    (Peer.CLAIMING, "claim_confirmed"): Peer.CLOSED,
    (Peer.MONITORING, "completed"): Peer.CLOSED,
    (Peer.CHALLENGING, "completed"): Peer.CLOSED,
    (Peer.CLAIMING, "completed"): Peer.CLOSED,
    (Peer.CLOSED, "reassigned"): Peer.MONITORING,
    (Peer.MONITORING, "claim_started"): Peer.CLAIMING,
    (Peer.CHALLENGING, "claim_started"): Peer.CLAIMING,
    (Peer.CLAIMING, "claim_started"): Peer.CLAIMING,
    (Peer.CLOSED, "claim_started"): Peer.CLAIMING,
}

ROLES: dict[str, dict[tuple[Enum, str], Enum]] = {
    "injector": INJECTOR,  # type: ignore[dict-item]
    "lead": LEAD,  # type: ignore[dict-item]
    "bidder": BIDDER,  # type: ignore[dict-item]
    "assignee": ASSIGNEE,  # type: ignore[dict-item]
    "peer": PEER,  # type: ignore[dict-item]
    "claim": CLAIM,  # type: ignore[dict-item]
    "lead_watch": LEAD_WATCH,  # type: ignore[dict-item]
}


S = TypeVar("S", bound=Enum)


def advance(table: dict[tuple[S, str], S], state: S, event: str) -> S:
    """The state after ``event`` in ``state``; :class:`LocalProtocolError` if not allowed."""
    try:
        return table[(state, event)]
    except KeyError:
        raise LocalProtocolError(f"{event!r} is not allowed in state {state.name}") from None


def mermaid(role: str) -> str:
    """A Mermaid state diagram of one role's table (used to generate the docs)."""
    table = ROLES[role]
    lines = ["stateDiagram-v2"]
    for (src, event), dst in table.items():
        lines.append(f"    {src.name} --> {dst.name}: {event}")
    return "\n".join(lines)
