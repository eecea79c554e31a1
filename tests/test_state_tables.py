"""The protocol's state tables, h11-style: reachable rows, final terminals, refused moves."""

from __future__ import annotations

from collections import deque
from enum import Enum

import pytest

from collabtask.protocol import LocalProtocolError
from collabtask.protocol import _state as st
from collabtask.protocol._knowledge import _BidState, _Claim, _Group, _Injector, _Round, _Slot
from collabtask.protocol._wire import WireRequest

INITIAL: dict[str, Enum] = {
    "injector": st.Injector.OFFERING,
    "lead": st.Lead.SOLICITING,
    "bidder": st.Bidder.BIDDING,
    "assignee": st.Assignee.UNASSIGNED,
    "peer": st.Peer.MONITORING,
    "claim": st.Claim.CLAIMING,
    "lead_watch": st.LeadWatch.SILENT,
}
TERMINAL: dict[str, set[Enum]] = {
    "injector": {st.Injector.RETRACTED},
    "lead": {st.Lead.DONE, st.Lead.ABANDONED},
    "bidder": {st.Bidder.CLOSED},
    "assignee": {st.Assignee.EXECUTED},
    "peer": set(),
    "claim": {st.Claim.LEADING, st.Claim.DROPPED},
    "lead_watch": set(),
}


def _reachable(role: str) -> set[Enum]:
    table = st.ROLES[role]
    seen = {INITIAL[role]}
    todo = deque(seen)
    while todo:
        state = todo.popleft()
        for (src, _), dst in table.items():
            if src is state and dst not in seen:
                seen.add(dst)
                todo.append(dst)
    return seen


def test_every_role_has_an_initial_and_terminal_entry() -> None:
    assert set(INITIAL) == set(st.ROLES) == set(TERMINAL)


@pytest.mark.parametrize("role", sorted(st.ROLES))
def test_every_row_and_every_state_is_reachable_from_the_initial_state(role: str) -> None:
    reach = _reachable(role)
    table = st.ROLES[role]
    assert {src for src, _ in table} <= reach, "a row no run can take (a dead row)"
    assert reach == set(type(INITIAL[role])), "a state no run can enter"


@pytest.mark.parametrize("role", sorted(st.ROLES))
def test_terminal_states_are_final(role: str) -> None:
    table = st.ROLES[role]
    for state in TERMINAL[role]:
        assert not [ev for src, ev in table if src is state], state
    # and every state with no way out is declared terminal
    for state in type(INITIAL[role]):
        if not [ev for src, ev in table if src is state]:
            assert state in TERMINAL[role]


@pytest.mark.parametrize("role", sorted(st.ROLES))
def test_moves_the_table_does_not_list_are_refused(role: str) -> None:
    table = st.ROLES[role]
    events = {ev for _, ev in table} | {"no_such_event"}
    for state in type(INITIAL[role]):
        for ev in events:
            if (state, ev) in table:
                assert st.advance(table, state, ev) is table[(state, ev)]
            else:
                with pytest.raises(LocalProtocolError, match=ev):
                    st.advance(table, state, ev)


def test_the_claim_timer_means_one_claim_event_for_every_case() -> None:
    cases = {(k, left, beaten) for k in st.ClaimKind for left in (0, 1) for beaten in (0, 1)}
    assert {(k, int(a), int(b)) for k, a, b in st.CLAIM_TIMEOUT} == cases
    for event in st.CLAIM_TIMEOUT.values():
        assert (st.Claim.CLAIMING, event) in st.CLAIM
    # an offer claim retries while it has tries left, whoever else claimed
    assert st.CLAIM_TIMEOUT[(st.ClaimKind.OFFER, True, True)] == "unacknowledged"
    # a re-offer claim yields to a smaller id
    assert st.CLAIM_TIMEOUT[(st.ClaimKind.REOFFER, True, True)] == "outranked"


def test_no_round_claims_the_lead_any_more() -> None:
    assert "CLAIMING" not in st.Lead.__members__


def _request() -> WireRequest:
    return WireRequest("verify", 0.0, 0.0, {})


def test_each_record_moves_only_through_its_table() -> None:
    slot = _Slot()
    assert slot.mine is st.Assignee.UNASSIGNED
    slot.assignee_move("awarded")
    slot.assignee_move("status_due")
    slot.assignee_move("executing")
    assert slot.mine is st.Assignee.EXECUTED
    with pytest.raises(LocalProtocolError):
        slot.assignee_move("awarded")  # performed stays performed
    slot.peer_move("t_peer_passed")
    assert slot.peer is st.Peer.CHALLENGING
    with pytest.raises(LocalProtocolError):
        slot.peer_move("reassigned")

    inj = _Injector("g", _request())
    inj.move("claim_received")
    inj.move("retract")
    with pytest.raises(LocalProtocolError):
        inj.move("modify")

    claim = _Claim("g", -1, 0, st.ClaimKind.OFFER)
    claim.move("unacknowledged")
    claim.move("acknowledged")
    with pytest.raises(LocalProtocolError):
        claim.move("withdrawn")

    r = _Round(1, "g", 0, 0, (0,), {}, 1.0)
    r.move("reply_by_passed")
    r.move("all_awards_accepted")
    with pytest.raises(LocalProtocolError):
        r.move("resolicit")

    bs = _BidState(("g", 0, 0, "v"), "v", [], set(), 1.0)
    bs.move("award_seen")
    with pytest.raises(LocalProtocolError):
        bs.move("bid_acknowledged")


def test_release_refuses_a_reason_the_table_does_not_know() -> None:
    slot = _Slot()
    slot.assignee_move("awarded")
    with pytest.raises(LocalProtocolError):
        slot.assignee_move("lost_interest")
    assert slot.mine is st.Assignee.ASSIGNED


def test_the_lead_watch_counts_only_the_leads_own_answer_after_the_challenge() -> None:
    g = _Group("g", _request(), lead_heard=0.0)
    g.watch_lead("challenged", 5.0)
    assert (g.watch, g.lead_heard, g.challenged_at) == (st.LeadWatch.CHALLENGED, 5.0, 5.0)
    g.watch_lead("lead_answered", 5.0)  # at the very moment of the challenge: not its answer
    assert g.watch is st.LeadWatch.CHALLENGED
    g.watch_lead("claim_heard", 3.0)  # a claim's hold never moves the deadline earlier
    assert g.lead_heard == 5.0
    g.watch_lead("lead_answered", 6.0)
    assert g.watch is st.LeadWatch.ANSWERED
    with pytest.raises(LocalProtocolError):
        g.watch_lead("lead_lost", 7.0)
