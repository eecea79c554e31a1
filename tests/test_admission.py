"""Admission control: fair shares per sender, bounded groups, plausible fields (issue 11)."""

from __future__ import annotations

import random

import msgspec
import pytest

from _harness import Net
from collabtask.protocol import (
    PROTOCOL_VERSION,
    Award,
    Challenge,
    Envelope,
    LeadAck,
    LocalProtocolError,
    Modify,
    Node,
    NodeConfig,
    Retract,
    Status,
    TaskAssigned,
    TaskOffer,
    TaskRequest,
    decode,
    encode,
)
from collabtask.protocol._admission import (
    GroupLedger,
    SenderLimiter,
    halfway,
    issuer_matches,
    retraction_problem,
    seal_of,
)
from collabtask.protocol._wire import AwardItem, WireRequest
from collabtask.vehicles import PAPER_TARGET, paper_vehicles

PAPER = paper_vehicles()


def _team() -> Net:
    net = Net()
    for vid, s in PAPER.items():
        net.vehicle(vid, s.x, s.y, s.heading)
    net.console("op")
    return net


def _datagram(sender: str, body: object, seq: int = 1, now: float = 0.0) -> bytes:
    return encode(Envelope(PROTOCOL_VERSION, sender, seq, now, body, ""))  # type: ignore[arg-type]


def _offer(group: str, issuer: str, x: float = 100.0, **params: float) -> TaskOffer:
    return TaskOffer(group, WireRequest("verify", x, 0.0, params, 0, issuer))


# ---------------------------------------------------------------- rate limiting


def test_one_sender_over_its_rate_is_limited_and_another_sender_is_not() -> None:
    node = Node("v9", NodeConfig(sender_rate=10.0, sender_burst=20.0))
    for seq in range(1, 101):
        node.receive(_datagram("evil", LeadAck("evil#0001.1", "x"), seq), 0.0)
    assert node.stats["drop.rate_limited"] == 80
    assert node.stats["recv.LeadAck"] == 20
    node.receive(_datagram("v1", LeadAck("v1#0001.1", "x")), 0.0)
    assert node.stats["recv.LeadAck"] == 21
    # The bucket refills from now: a second later, ten more get through.
    for seq in range(101, 121):
        node.receive(_datagram("evil", LeadAck("evil#0001.1", "x"), seq), 1.0)
    assert node.stats["recv.LeadAck"] == 31


def test_the_rate_limiters_memory_is_bounded_under_invented_sender_ids() -> None:
    node = Node("v9", NodeConfig(sender_rate=10.0, sender_burst=20.0, max_senders=64))
    for i in range(10_000):
        node.receive(_datagram(f"inv{i}", LeadAck("x#0001.1", "x")), 0.0)
    assert len(node._limiter or ()) <= 64
    # Newcomers beyond the table share one bucket: ids cost nothing, so they buy nothing.
    assert node.stats["recv.LeadAck"] <= 64 + 20
    assert node.stats["drop.rate_limited"] >= 10_000 - 64 - 20


def test_a_sender_whose_bucket_refilled_is_forgotten_first() -> None:
    limiter = SenderLimiter(rate=1.0, burst=2.0, capacity=2)
    assert limiter.allow("a", 0.0) and limiter.allow("b", 0.0)
    # Both busy: a newcomer gets the shared overflow bucket (still inside the bound).
    assert limiter.allow("c", 0.0)
    assert len(limiter) == 2
    # Later every bucket has refilled: newcomers take the idle ones' places.
    assert limiter.allow("d", 10.0) and limiter.allow("e", 10.0)
    assert len(limiter) == 2


# ---------------------------------------------------------------- groups


def test_a_group_id_must_be_its_issuers() -> None:
    assert issuer_matches("op1#2d29.1", "op1")
    assert issuer_matches("op1#2d29.12", "op1")
    for bad in ("oP1#2d29.1", "op1#2d29.1op1#2d29.1", "op1#2d2).1", "op1#2d29.", "op1", "#2d29.1"):
        assert not issuer_matches(bad, "op1"), bad
    assert not issuer_matches("op1#2d29.1", "")


def test_a_record_whose_group_id_does_not_match_its_issuer_is_dropped() -> None:
    net = _team()
    net.inject("op", "verify", PAPER_TARGET)
    net.run_until(8)
    sent = next(s for s in net.sent if s.kind == "Status" and s.body.index >= 0)
    status = sent.body
    forged = msgspec.structs.replace(status.record, group="oP#" + status.record.group[3:])
    node = net.nodes[next(v for v in PAPER if v != sent.sender)]
    node.receive(_datagram(sent.sender, Status(forged, status.index, status.eta), 10**6), net.now)
    assert node.stats["drop.bad_issuer"] == 1
    assert forged.group not in {r.group for r in node.known_groups()}


def test_an_offer_from_anyone_but_its_issuer_is_dropped() -> None:
    node = Node("v9", bidder=None)
    node.receive(_datagram("evil", _offer("op#0001.1", "op")), 0.0)
    assert node.stats["drop.bad_issuer"] == 1 and not node.known_groups()
    node.receive(_datagram("op", _offer("op#0001.1", "op")), 0.0)
    assert [r.group for r in node.known_groups()] == ["op#0001.1"]


def test_open_groups_per_issuer_are_capped_and_known_ones_keep_working() -> None:
    node = Node("v9", NodeConfig(max_groups_per_issuer=3))
    for n in range(1, 6):
        node.receive(_datagram("op", _offer(f"op#0001.{n}", "op"), n), 0.0)
    assert node.stats["drop.too_many_groups"] == 2
    assert len(node.known_groups()) == 3
    node.receive(_datagram("op", _offer("op#0001.1", "op"), 9), 0.0)  # a known group
    assert node.stats["recv.TaskOffer"] == 4
    node.receive(_datagram("op2", _offer("op2#0001.1", "op2")), 0.0)  # another issuer
    assert len(node.known_groups()) == 4
    # A retracted group no longer counts: the issuer may open another.
    node.retract("op#0001.2", 1.0)
    node.receive(_datagram("op", _offer("op#0001.6", "op"), 10), 1.0)
    assert "op#0001.6" in {r.group for r in node.known_groups()}


def test_groups_learnt_from_one_sender_are_capped() -> None:
    node = Node("v9", NodeConfig(max_groups_per_sender=2))
    net = _team()
    net.inject("op", "verify", PAPER_TARGET)
    net.run_until(8)
    status = next(s.body for s in net.sent if s.kind == "Status")
    for n in range(4):
        rec = msgspec.structs.replace(
            status.record,
            group=f"i{n}#0001.1",
            request=msgspec.structs.replace(status.record.request, issuer=f"i{n}"),
        )
        node.receive(_datagram("evil", Status(rec, -1, 0.0), n + 1), net.now)
    assert node.stats["drop.too_many_groups"] == 2
    assert len(node.known_groups()) == 2


def test_the_ledger_counts_only_open_groups() -> None:
    open_groups = {"a#0001.1", "a#0001.2"}
    ledger = GroupLedger(per_issuer=2, per_sender=0, total=0)
    assert ledger.admit("a#0001.1", "a", "s", open_groups.__contains__) is None
    assert ledger.admit("a#0001.2", "a", "s", open_groups.__contains__) is None
    assert ledger.admit("a#0001.3", "a", "s", open_groups.__contains__) is not None
    open_groups.discard("a#0001.1")  # done
    assert ledger.admit("a#0001.3", "a", "s", open_groups.__contains__) is None
    # What the node opens itself (sender None) is counted, never refused.
    assert ledger.admit("a#0001.4", "a", None, open_groups.__contains__) is None


def test_the_issuer_disowns_a_group_in_its_name_it_never_injected() -> None:
    net = _team()
    gid = net.inject("op", "verify", PAPER_TARGET)
    net.run_until(8)
    status = next(s.body for s in net.sent if s.kind == "Status")
    phantom = gid[:-1] + "7"  # our boot, a count we never used
    rec = msgspec.structs.replace(status.record, group=phantom)
    op = net.nodes["op"]
    op.receive(_datagram("evil", Status(rec, -1, 0.0)), net.now)
    assert op.stats["drop.disowned"] == 1
    retracts = [o for o in op.messages_to_send() if o.kind == "Retract"]
    assert [decode(o.data).body.group for o in retracts] == [phantom]  # type: ignore[union-attr]
    # Its own groups are not disowned.
    op.receive(_datagram("doug2", Status(status.record, -1, 0.0), 2), net.now)
    assert op.stats["drop.disowned"] == 1 and op.stats["recv.Status"] >= 1


# ---------------------------------------------------------------- plausible fields


def test_a_target_outside_the_operating_area_is_refused() -> None:
    node = Node("v9", NodeConfig(area=(-1000.0, -1000.0, 1000.0, 1000.0)))
    node.receive(_datagram("op", _offer("op#0001.1", "op", x=5000.0)), 0.0)
    assert node.stats["drop.out_of_area"] == 1 and not node.known_groups()
    with pytest.raises(LocalProtocolError, match="target"):
        node.inject(TaskRequest("verify", (5000.0, 0.0)), 0.0)
    # The default area is generous; None is anywhere.
    Node("op").inject(TaskRequest("verify", (9e5, -9e5)), 0.0)
    Node("op", NodeConfig(area=None)).inject(TaskRequest("verify", (5e6, 0.0)), 0.0)


def test_request_params_beyond_sane_limits_are_refused() -> None:
    node = Node("v9")
    node.receive(_datagram("op", _offer("op#0001.1", "op", duration=1e5)), 0.0)
    node.receive(_datagram("op", _offer("op#0001.2", "op", t_peer=1e6), 2), 0.0)
    assert node.stats["drop.bad_request"] == 2 and not node.known_groups()
    with pytest.raises(LocalProtocolError, match="duration"):
        node.inject(TaskRequest("verify", (0.0, 0.0), {"duration": 1e5}), 0.0)


def _awarded() -> tuple[Net, Award, str, str]:
    """A team that has awarded one verify task: the Award, its lead, a vehicle that lost it."""
    net = _team()
    net.inject("op", "verify", PAPER_TARGET)
    net.run_until(3)
    sent = next(s for s in net.sent if s.kind == "Award")
    award = sent.body
    winner = award.items[0].vehicle
    loser = next(v for v in PAPER if v not in (winner, sent.sender))
    return net, award, sent.sender, loser


def _forge(award: Award, vehicle: str, **values: float) -> Award:
    item = award.items[0]
    forged = AwardItem(item.index, vehicle, {**item.values, **values}, item.cost, item.epoch + 1)
    return Award(award.record, award.epoch, (forged,))


def test_an_award_from_a_node_never_heard_soliciting_is_dropped() -> None:
    net, award, _, loser = _awarded()
    node = net.nodes[loser]
    node.receive(_datagram("evil", _forge(award, "evil")), net.now)
    assert node.stats["drop.unsolicited_award"] == 1
    assert award.record.group in {r.group for r in node.known_groups()}
    assert {r.group: r for r in node.known_groups()}[award.record.group].slots[0].assignee != "evil"


def test_a_status_report_on_a_task_from_anyone_but_its_assignee_is_dropped() -> None:
    net = _team()
    net.inject("op", "verify", PAPER_TARGET)
    net.run_until(8)
    sent = next(s for s in net.sent if s.kind == "Status" and s.body.index >= 0)
    node = net.nodes["op"]
    node.receive(_datagram("evil", sent.body), net.now)
    renamed = msgspec.structs.replace(
        sent.body.record,
        slots=tuple(msgspec.structs.replace(x, assignee="doug0") for x in sent.body.record.slots),
    )
    node.receive(_datagram(sent.sender, Status(renamed, sent.body.index, 0.0), 10**6), net.now)
    assert node.stats["drop.wrong_role"] == 2
    assert {x.assignee for r in node.known_groups() for x in r.slots} == {sent.sender}


def test_a_forged_award_for_time_1e15_is_refused_and_no_status_is_sent_for_it() -> None:
    net, award, lead, loser = _awarded()
    forged = _forge(award, loser, time=1e15)
    sent_before = len(net.sent)
    for nid in net.nodes:
        if nid != lead:
            net.nodes[nid].receive(_datagram(lead, forged, 10**6), net.now)
            net.call(nid, lambda n, now: None)
    net.run_until(120)
    assert net.stat("drop.bad_award") == len(net.nodes) - 1
    gid = award.record.group
    assert not any(
        isinstance(ev, TaskAssigned) and nid == loser and ev.task_id.startswith(gid)
        for _, nid, ev in net.events
    )
    later = net.sent[sent_before:]
    assert not any(s.kind == "Status" and s.sender == loser for s in later)
    assert not any(s.kind == "AwardAck" and s.sender == loser for s in later)
    assert net.executions() == {f"{gid}/0": 1}


def test_an_award_outside_the_axes_a_vehicle_bid_on_is_refused() -> None:
    net, award, lead, loser = _awarded()
    node = net.nodes[loser]
    assert node.stats["bid.none"] == 0  # it did bid: it knows what it was asked
    times = next(a for a in award.record.tasks[0].axes if a.name == "time")
    late = times.start + times.step * times.count + 3.0  # inside the horizon, off the axis
    node.receive(_datagram(lead, _forge(award, loser, time=late), 10**6), net.now)
    assert node.stats["drop.bad_award"] == 1
    node.receive(_datagram(lead, _forge(award, loser, heading=400.0), 10**6 + 1), net.now)
    assert node.stats["drop.bad_award"] == 2
    assert not node.assigned()


def test_a_value_that_names_no_axis_of_its_task_is_refused_in_awards_and_records() -> None:
    # Soak seed 7976 without keys: a mutated award assigned act at "vime" = 80, so
    # assess's coupling gate found no time for act, never asked after it, and flew
    # assess before act (act then given up: no time left in the template's order).
    net, award, lead, loser = _awarded()
    item = award.items[0]
    stray = {("vime" if k == "time" else k): v for k, v in item.values.items()}
    forged = Award(award.record, award.epoch, (msgspec.structs.replace(item, values=stray),))
    node = net.nodes[loser]
    node.receive(_datagram(lead, forged, 10**6), net.now)
    assert node.stats["drop.bad_award"] == 1
    # The same value in a record's slot: a status report of the winner's.
    net.run_until(8)
    sent = next(s for s in net.sent if s.kind == "Status" and s.body.index >= 0)
    rec = sent.body.record
    slots = tuple(
        msgspec.structs.replace(
            x, values={("vime" if k == "time" else k): v for k, v in x.values.items()}
        )
        for x in rec.slots
    )
    late = Node("v9")
    late.receive(
        _datagram(
            sent.sender, Status(msgspec.structs.replace(rec, slots=slots), sent.body.index, 0.0), 1
        ),
        net.now,
    )
    assert late.stats["drop.implausible"] == 1 and not late.known_groups()
    late.receive(_datagram(sent.sender, sent.body, 2), net.now)
    assert late.stats["recv.Status"] == 1 and late.known_groups()


def test_an_award_a_vehicle_never_bid_on_is_declined() -> None:
    net, award, lead, loser = _awarded()
    # A vehicle that hears the solicitation only after its reply-by time cannot bid.
    s = PAPER[loser]
    late = net.vehicle("doug9", s.x, s.y, s.heading)
    solicitation = next(s.body for s in net.sent if s.kind == "Solicitation")
    late.receive(_datagram(lead, solicitation, 10**6), net.now)
    assert late.stats["bid.none"] == 0 and late.stats["recv.Solicitation"] == 1
    late.receive(_datagram(lead, _forge(award, "doug9"), 10**6 + 1), net.now)
    assert late.stats["award.unbid"] == 1 and not late.assigned()
    (ack,) = [decode(o.data).body for o in late.messages_to_send() if o.kind == "AwardAck"]
    assert ack.accept is False  # type: ignore[union-attr]


def test_a_scenario_sets_the_operating_area() -> None:
    from collabtask.sim import ScenarioError, parse_scenario
    from collabtask.sim._engine import node_config

    data = {"duration": 10.0, "config": {"area": [-500, -500.0, 500, 500]}}
    scenario = parse_scenario(data, source="t.toml")
    assert node_config(scenario.config).area == (-500.0, -500.0, 500.0, 500.0)
    for bad in ([1, 2, 3], [0, 0, -1, 1], [0, 0, 1, float("inf")], "everywhere"):
        with pytest.raises(ScenarioError, match=r"config\.area"):
            node_config({"area": bad})  # type: ignore[dict-item]
    with pytest.raises(ScenarioError, match=r"config\.t_status"):
        node_config({"t_status": [1.0]})


def test_a_solicitation_from_anyone_but_its_lead_is_dropped() -> None:
    net = _team()
    net.inject("op", "verify", PAPER_TARGET)
    net.run_until(1.5)  # the claim back-off and the solicitation
    sent = next(s for s in net.sent if s.kind == "Solicitation")
    late = Node("v9")
    late.receive(_datagram("evil", sent.body), net.now)
    assert late.stats["drop.wrong_role"] == 1 and not late.known_groups()
    late.receive(_datagram(sent.sender, sent.body), net.now)
    assert late.stats["recv.Solicitation"] == 1 and late.known_groups()


def test_without_auth_a_retraction_of_a_sealed_task_is_believed_only_with_its_secret() -> None:
    # Soak seeds 6058 and 6197 (--insecure): a spoofer's Retract under one member's
    # id and an outsider's mutated copy under another's made two witnesses, and a
    # whole mission was withdrawn that the operator never retracted.  Ids prove nothing
    # without authentication; the secret the request's seal commits to does.
    net = _team()
    gid = net.inject("op", "verify", PAPER_TARGET)
    net.run_until(8)
    v = net.nodes["doug3"]
    assert len(v.known_groups()[0].request.seal) == 16
    forged = [
        ("doug2", Retract(gid)),  # a member's id, no proof
        ("doug4", Retract(gid)),  # a second member: two witnesses once sufficed
        ("op", Retract(gid)),  # the issuer's own id: believed at once before
        ("op", Retract(gid, bytes(16))),  # a proof that is not the secret
        ("op", Retract(gid, bytes(16), gid)),  # a "copy" of itself
    ]
    for seq, (sender, body) in enumerate(forged, 900):
        v.receive(_datagram(sender, body, seq), net.now)
    assert v.stats["drop.unproven_retract"] == len(forged)
    assert gid not in v._tombstones and gid in {r.group for r in v.known_groups()}
    # The issuer's retraction carries the secret, and a relay of it (every holder of
    # the tombstone answers stale reports with it) proves itself from anyone.
    op = net.nodes["op"]
    op.retract(gid, net.now)
    genuine = next(decode(o.data).body for o in op.messages_to_send() if o.kind == "Retract")
    assert isinstance(genuine, Retract) and genuine.proof
    flip = bytes([genuine.proof[0] ^ 1]) + genuine.proof[1:]
    v.receive(_datagram("op", msgspec.structs.replace(genuine, proof=flip), 910), net.now)
    assert gid not in v._tombstones and v.stats["drop.unproven_retract"] == len(forged) + 1
    v.receive(_datagram("doug2", genuine, 911), net.now)
    assert gid in v._tombstones
    status = next(s.body for s in net.sent if s.kind == "Status")
    v.receive(_datagram("doug4", status, 912), net.now)
    answers = [decode(o.data).body for o in v.messages_to_send() if o.kind == "Retract"]
    assert answers and all(a == genuine for a in answers)


def test_without_auth_an_unsealed_task_is_retracted_by_its_issuer_or_two_relays_not_one() -> None:
    # A request of a node before seals carries none: the older rule still holds for it.
    v = Node("v9")
    v.receive(_datagram("old", _offer("old#0001.1", "old"), 1), 0.0)
    assert v.known_groups()[0].request.seal == b""
    v.receive(_datagram("doug2", Retract("old#0001.1"), 2), 0.0)
    v.receive(_datagram("doug2", Retract("old#0001.1"), 3), 0.0)
    assert v.stats["retract.unconfirmed"] == 2 and "old#0001.1" not in v._tombstones
    v.receive(_datagram("doug4", Retract("old#0001.1"), 4), 0.0)
    assert "old#0001.1" in v._tombstones
    w = Node("v8")
    w.receive(_datagram("old", _offer("old#0001.2", "old"), 5), 0.0)
    w.receive(_datagram("old", Retract("old#0001.2"), 6), 0.0)
    assert "old#0001.2" in w._tombstones


def test_a_task_keeps_its_first_seal_and_a_retraction_of_an_unknown_task_is_no_tombstone() -> None:
    net = _team()
    gid = net.inject("op", "verify", PAPER_TARGET)
    net.run_until(8)
    status = next(s.body for s in net.sent if s.kind == "Status")
    v = net.nodes["doug3"]
    # A copy resealed by someone who knows the secret of *their* seal: the copy is
    # merged as before seals, the seal stays the first one, their proof fails.
    theirs = bytes(range(16))
    resealed = msgspec.structs.replace(status.record.request, seal=seal_of(halfway(theirs), gid))
    record = msgspec.structs.replace(status.record, request=resealed)
    v.receive(_datagram("doug2", Status(record, -1, 0.0), 900), net.now)
    v.receive(_datagram("doug2", Retract(gid, theirs), 901), net.now)
    assert v.stats["drop.unproven_retract"] == 1 and gid not in v._tombstones
    # Without a proof, or a task to check it against, an id is no tombstone.
    late = Node("v9")
    late.receive(_datagram("op", Retract(gid), 1), net.now)
    late.receive(_datagram("op", Retract(gid, bytes(16)), 2), net.now)
    assert late.stats["retract.unknown"] == 2 and gid not in late._tombstones


def test_a_task_first_learnt_with_its_seal_cut_off_takes_the_first_seal_that_comes() -> None:
    net = _team()
    gid = net.inject("op", "verify", PAPER_TARGET)
    net.run_until(8)
    sent = next(s for s in net.sent if s.kind == "Status")
    status = sent.body
    cut = msgspec.structs.replace(status.record.request, seal=b"")
    late = Node("v9")
    late.receive(
        _datagram("doug2", Status(msgspec.structs.replace(status.record, request=cut), -1, 0.0), 1),
        net.now,
    )
    assert gid in {r.group for r in late.known_groups()}
    late.receive(_datagram(sent.sender, status, 2), net.now)  # the genuine record
    late.receive(_datagram("op", Retract(gid), 3), net.now)  # the issuer's id, no proof
    assert late.stats["drop.unproven_retract"] == 1 and gid not in late._tombstones
    op = net.nodes["op"]
    op.retract(gid, net.now)
    genuine = next(decode(o.data).body for o in op.messages_to_send() if o.kind == "Retract")
    late.receive(_datagram("doug4", genuine, 4), net.now)
    assert gid in late._tombstones


def test_a_disowned_copy_is_proven_a_copy_without_giving_away_the_genuine_secret() -> None:
    net = _team()
    gid = net.inject("op", "verify", PAPER_TARGET)
    net.run_until(8)
    status = next(s.body for s in net.sent if s.kind == "Status")
    phantom = gid[:-1] + "7"  # a bit-flipped group id, carrying the genuine seal
    op, v = net.nodes["op"], net.nodes["doug3"]
    copy = Status(msgspec.structs.replace(status.record, group=phantom), -1, 0.0)
    v.receive(_datagram("evil", copy, 900), net.now)
    assert phantom in {r.group for r in v.known_groups()}
    op.receive(_datagram("evil", copy, 901), net.now)
    disown = next(decode(o.data).body for o in op.messages_to_send() if o.kind == "Retract")
    assert isinstance(disown, Retract) and (disown.group, disown.copy_of) == (phantom, gid)
    v.receive(_datagram("op", disown, 902), net.now)
    assert phantom in v._tombstones
    # The half-way key it reveals retracts no genuine group.
    v.receive(_datagram("op", Retract(gid, disown.proof), 903), net.now)
    v.receive(_datagram("op", Retract(gid, disown.proof, phantom), 904), net.now)
    assert gid not in v._tombstones and v.stats["drop.unproven_retract"] == 2


def test_a_restarted_issuer_still_retracts_what_it_injected_with_proof() -> None:
    net = _team()
    gid = net.inject("op", "verify", PAPER_TARGET)
    net.run_until(8)
    snapshot = net.nodes["op"].snapshot()
    again = Node("op", NodeConfig(can_lead=False), rng=random.Random(99))
    again.restore(snapshot, net.now)
    again.retract(gid, net.now)
    retract = next(decode(o.data).body for o in again.messages_to_send() if o.kind == "Retract")
    v = net.nodes["doug3"]
    v.receive(_datagram("op", retract, 900), net.now)
    assert gid in v._tombstones and v.stats["drop.unproven_retract"] == 0


def _disowned_copy(net: Net, gid: str) -> Retract:
    """The issuer's disowning of a bit-flipped copy of ``gid`` (revealing its half-way key)."""
    status = next(s.body for s in net.sent if s.kind == "Status")
    copy = Status(msgspec.structs.replace(status.record, group=gid[:-1] + "7"), -1, 0.0)
    op = net.nodes["op"]
    op.receive(_datagram("evil", copy, 800), net.now)
    disown = next(decode(o.data).body for o in op.messages_to_send() if o.kind == "Retract")
    assert isinstance(disown, Retract) and disown.copy_of == gid
    return disown


def test_a_revealed_half_way_key_cannot_be_recut_into_a_proof_for_the_genuine_group() -> None:
    # A review found the seal hashed the half-way key and the group id end to end:
    # the key plus the id's first character, "copy of" the rest, sealed the same.
    net = _team()
    gid = net.inject("op", "verify", PAPER_TARGET)
    net.run_until(8)
    half = _disowned_copy(net, gid).proof
    v = net.nodes["doug3"]
    recut = [
        Retract(gid, half + gid[:1].encode(), gid[1:]),
        Retract(gid, half + b"\0", gid[:-1] + "9"),  # 17 bytes
        Retract(gid, half, "evil#0001.1"),  # a copy of another issuer's group
        Retract(gid, half, gid[:-1] + "8"),  # the key of the genuine group, not 8's
    ]
    for seq, forged in enumerate(recut, 900):
        v.receive(_datagram("op", forged, seq), net.now)
    assert gid not in v._tombstones and v.stats["drop.unproven_retract"] == len(recut)


def test_a_newer_plan_with_another_seal_leaves_the_first_seal_in_place() -> None:
    net = _team()
    gid = net.inject("op", "verify", PAPER_TARGET)
    net.run_until(8)
    sent = next(s for s in net.sent if s.kind == "Status")
    v = net.nodes["doug3"]
    genuine_seal = v._ctx.groups[gid].seal
    theirs = bytes(range(16))
    resealed = msgspec.structs.replace(sent.body.record.request, seal=seal_of(halfway(theirs), gid))
    newer = msgspec.structs.replace(
        sent.body.record, request=resealed, epoch=sent.body.record.epoch + 1
    )
    v.receive(_datagram(sent.sender, Status(newer, -1, 0.0), 900), net.now)
    assert v._ctx.groups[gid].epoch == newer.epoch  # taken, as before seals
    assert v._ctx.groups[gid].seal == genuine_seal
    assert v._ctx.groups[gid].record().request.seal == genuine_seal  # what it relays
    again = Node("doug3", rng=random.Random(7))
    again.restore(v.snapshot(), net.now)
    assert again._ctx.groups[gid].seal == genuine_seal
    v.receive(_datagram("evil", Retract(gid, theirs), 901), net.now)
    assert gid not in v._tombstones


def test_the_issuer_never_takes_for_its_own_task_an_id_a_forgery_used_first() -> None:
    net = _team()
    gid = net.inject("op", "verify", PAPER_TARGET)
    net.run_until(8)
    _disowned_copy(net, gid)  # the copy under count 7: tombstoned at the issuer
    op = net.nodes["op"]
    ids = [op.inject(TaskRequest("verify", PAPER_TARGET), net.now) for _ in range(8)]
    assert gid[:-1] + "7" not in ids and len(set(ids)) == 8


def test_without_keys_retracting_a_task_this_node_cannot_prove_is_an_error_not_a_split() -> None:
    net = _team()
    gid = net.inject("op", "verify", PAPER_TARGET)
    net.run_until(8)
    v = net.nodes["doug3"]
    with pytest.raises(LocalProtocolError, match=r"cannot retract .* without keys"):
        v.retract(gid, net.now)
    assert gid not in v._tombstones
    # The issuer restarted without its journal: a new key, no proof.
    fresh = Node("op", NodeConfig(can_lead=False), rng=random.Random(5))
    sent = next(s for s in net.sent if s.kind == "Status")
    fresh.receive(_datagram(sent.sender, sent.body, 1), net.now)
    assert gid in {r.group for r in fresh.known_groups()}
    with pytest.raises(LocalProtocolError, match="before a restart"):
        fresh.retract(gid, net.now)


def test_a_tombstone_learnt_without_proof_answers_with_the_proof_once_it_comes() -> None:
    v = Node("v9")
    v.receive(_datagram("old", _offer("old#0001.1", "old"), 1), 0.0)
    v._ctx.groups["old#0001.1"].seal = b""  # (unsealed: an older issuer)
    v.receive(_datagram("old", Retract("old#0001.1"), 2), 0.0)
    assert "old#0001.1" in v._tombstones
    secret = bytes(16)
    v._ctx.groups["old#0001.1"].seal = seal_of(halfway(secret), "old#0001.1")
    v.receive(_datagram("x", Retract("old#0001.1", bytes(range(16))), 3), 0.0)  # wrong
    assert not v._ctx.retractions["old#0001.1"].proof
    v.receive(_datagram("x", Retract("old#0001.1", secret), 4), 0.0)
    assert v._ctx.retractions["old#0001.1"].proof == secret


def test_nodes_built_without_a_random_source_get_different_retraction_keys() -> None:
    assert Node("a")._ctx.secret != Node("a")._ctx.secret
    assert (
        Node("a", rng=random.Random(3))._ctx.secret == Node("a", rng=random.Random(3))._ctx.secret
    )


def test_a_modification_relayed_from_a_copy_with_another_seal_carries_the_first_seal() -> None:
    # The second review: records relayed the first seal but Modify answers relayed
    # whatever seal the copy that taught the version had.
    net = _team()
    gid = net.inject("op", "verify", PAPER_TARGET)
    net.run_until(8)
    v = net.nodes["doug3"]
    g = v._ctx.groups[gid]
    theirs = bytes(range(16))
    newer = msgspec.structs.replace(
        g.request, version=g.request.version + 1, seal=seal_of(halfway(theirs), gid)
    )
    assert g.sealed(newer).seal == g.seal and g.sealed(g.request) is g.request
    v.receive(_datagram("op", Modify(gid, newer), 900), net.now)
    v.messages_to_send()
    stale = msgspec.structs.replace(g.record(), request=g.request)  # a sender behind
    v.receive(_datagram("doug2", Status(stale, -1, 0.0), 901), net.now)
    out = v.messages_to_send()
    while (t := v.get_timer()) is not None and t < net.now + 5.0:
        v.handle_timer(t)  # its answer: the newer version, after a random moment
        out += v.messages_to_send()
    modifies = [decode(o.data).body for o in out if o.kind == "Modify"]
    assert modifies and all(m.request.seal == g.seal for m in modifies)  # type: ignore[union-attr]


def test_an_issuer_whose_id_has_a_hash_sign_retracts_and_disowns_its_own_tasks() -> None:
    node = Node("ops#1", NodeConfig(can_lead=False))
    gid = node.inject(TaskRequest("verify", PAPER_TARGET), 0.0)
    assert gid.startswith("ops#1#")
    node.messages_to_send()
    v = Node("v9")
    v.receive(_datagram("ops#1", TaskOffer(gid, node._ctx.groups[gid].request), 1), 0.0)
    node.retract(gid, 1.0)
    retract = next(decode(o.data).body for o in node.messages_to_send() if o.kind == "Retract")
    v.receive(_datagram("x", retract, 2), 1.0)
    assert gid in v._tombstones
    # A disowning names a group of the same issuer and boot.
    assert retraction_problem(gid[:-1] + "7", bytes(16), gid, bytes(16)) == (
        "proof does not match the request's seal"
    )


def test_a_junk_proof_kept_from_an_unsealed_retraction_gives_way_to_a_proven_one() -> None:
    v = Node("v9")
    v.receive(_datagram("old", _offer("old#0001.1", "old"), 1), 0.0)
    v.receive(_datagram("old", Retract("old#0001.1", b"junk" * 4), 2), 0.0)  # unsealed: believed
    assert v._ctx.retractions["old#0001.1"].proof == b"junk" * 4
    secret = bytes(16)
    v._ctx.groups["old#0001.1"].seal = seal_of(halfway(secret), "old#0001.1")
    v.receive(_datagram("x", Retract("old#0001.1", secret), 3), 0.0)
    assert v._ctx.retractions["old#0001.1"].proof == secret


def test_a_record_whose_tasks_are_not_its_templates_decomposition_is_refused() -> None:
    net = _team()
    gid = net.inject("op", "three-phase", PAPER_TARGET)
    net.run_until(8)
    sent = next(s for s in net.sent if s.kind == "Status" and len(s.body.record.tasks) == 3)
    rec = sent.body.record
    late = Node("v9")
    for n, change in enumerate(
        [
            {"capabilities": ("s%nsor",)},  # soak seed 4711: a flipped capability
            {"kind": "act"},
            {"consumes": {"payload": 9.0}},
            {"priority": 99},
            {"axes": tuple(msgspec.structs.replace(a, name="vime") for a in rec.tasks[2].axes)},
        ]
    ):
        bad = list(rec.tasks)
        bad[2] = msgspec.structs.replace(bad[2], **change)
        late.receive(
            _datagram(
                sent.sender, Status(msgspec.structs.replace(rec, tasks=tuple(bad)), -1, 0.0), n + 1
            ),
            net.now,
        )
    assert late.stats["drop.bad_record"] == 5 and not late.known_groups()
    # A record before any lead decomposed the request has no tasks: nothing to compare
    # (soak seed 3036: claims and challenges of undecomposed missions were refused).
    bare = msgspec.structs.replace(rec, tasks=(), slots=(), constraints=())
    late.receive(_datagram("op", Challenge(bare, -1, claim=False), 8), net.now)
    assert late.stats["drop.bad_record"] == 5 and late.stats["recv.Challenge"] == 1
    late.receive(_datagram(sent.sender, Status(rec, -1, 0.0), 9), net.now)
    assert gid in {r.group for r in late.known_groups()}
