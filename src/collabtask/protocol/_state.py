"""Everything that affects the protocol's state machines lives here.

The paper's Figure 1 draws five state transition diagrams; each becomes one
table below, mapping ``(state, event) -> next state``.  This file does not
know which node it runs on or what the messages contain: the node
(``_node.py``) decides which event happened and calls :func:`advance`, which
raises :class:`LocalProtocolError` for a move the table does not allow.  The
docs' state diagrams (``docs/protocol.md``) are generated from these tables by
:func:`mermaid`.

Rules:

* A role's state only ever changes through :func:`advance`.
* Terminal states have no outgoing transitions.
* Events are named after what happened, in the paper's vocabulary.
"""

from __future__ import annotations

from enum import Enum
from typing import TypeVar

__all__ = [
    "ASSIGNEE",
    "BIDDER",
    "INJECTOR",
    "LEAD",
    "PEER",
    "ROLES",
    "Assignee",
    "Bidder",
    "Injector",
    "Lead",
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
    """Figure 1b/1c: claim the lead, solicit, collect bids, award, collect acknowledgements."""

    CLAIMING = "claiming"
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

    ASSIGNED = "assigned"
    EXECUTED = "executed"
    RELEASED = "released"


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
    (Lead.CLAIMING, "claim_confirmed"): Lead.SOLICITING,
    (Lead.CLAIMING, "claim_lost"): Lead.ABANDONED,
    (Lead.SOLICITING, "reply_by_passed"): Lead.AWARDING,
    (Lead.SOLICITING, "no_feasible_assignment"): Lead.WAITING,
    (Lead.AWARDING, "award_declined"): Lead.AWARDING,
    (Lead.AWARDING, "all_awards_accepted"): Lead.DONE,
    (Lead.AWARDING, "no_feasible_assignment"): Lead.WAITING,
    (Lead.WAITING, "resolicit"): Lead.SOLICITING,
    (Lead.SOLICITING, "superseded"): Lead.ABANDONED,
    (Lead.AWARDING, "superseded"): Lead.ABANDONED,
    (Lead.WAITING, "superseded"): Lead.ABANDONED,
    (Lead.CLAIMING, "superseded"): Lead.ABANDONED,
}

BIDDER: dict[tuple[Bidder, str], Bidder] = {
    (Bidder.BIDDING, "bid_acknowledged"): Bidder.ACKNOWLEDGED,
    (Bidder.BIDDING, "reply_by_passed"): Bidder.CLOSED,
    (Bidder.BIDDING, "award_seen"): Bidder.CLOSED,
    (Bidder.ACKNOWLEDGED, "award_seen"): Bidder.CLOSED,
    (Bidder.ACKNOWLEDGED, "reply_by_passed"): Bidder.CLOSED,
}

ASSIGNEE: dict[tuple[Assignee, str], Assignee] = {
    (Assignee.ASSIGNED, "status_due"): Assignee.ASSIGNED,
    (Assignee.ASSIGNED, "challenged"): Assignee.ASSIGNED,
    (Assignee.ASSIGNED, "executing"): Assignee.EXECUTED,
    (Assignee.ASSIGNED, "retracted"): Assignee.RELEASED,
    (Assignee.ASSIGNED, "superseded"): Assignee.RELEASED,
    (Assignee.ASSIGNED, "displaced"): Assignee.RELEASED,
    (Assignee.ASSIGNED, "failed"): Assignee.RELEASED,
    (Assignee.ASSIGNED, "modified"): Assignee.RELEASED,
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
