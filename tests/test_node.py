"""The CTM node's roles, driven by hand over a small deterministic network."""

from __future__ import annotations

import math

import msgspec

from _harness import Net
from collabtask.protocol import (
    PROTOCOL_VERSION,
    Alert,
    Challenge,
    Envelope,
    LeadAcknowledged,
    NodeConfig,
    TaskAssigned,
    TaskCompleted,
    TaskReleased,
    TaskRequest,
    encode,
)
from collabtask.protocol._admission import PERFORMED_AHEAD
from collabtask.tasks import HeadingSeparation, TaskLibrary, TimeOffset
from collabtask.vehicles import PAPER_TARGET, paper_vehicles

PAPER = paper_vehicles()


def paper_team(**net_kw: object) -> Net:
    net = Net(**net_kw)  # type: ignore[arg-type]
    for vid, s in PAPER.items():
        net.vehicle(vid, s.x, s.y, s.heading)
    net.console("op")
    return net


def assignments(net: Net) -> dict[str, tuple[str, dict[str, float]]]:
    """task id -> (vehicle, values) of every TaskAssigned not later released."""
    out: dict[str, tuple[str, dict[str, float]]] = {}
    for _, nid, ev in net.events:
        if isinstance(ev, TaskAssigned):
            out[ev.task_id] = (nid, dict(ev.values))
        elif isinstance(ev, TaskReleased) and out.get(ev.task_id, ("",))[0] == nid:
            del out[ev.task_id]
    return out


def test_paper_three_phase_mission_assigns_distinct_vehicles_meeting_every_constraint() -> None:
    net = paper_team()
    gid = net.inject("op", "three-phase", PAPER_TARGET)
    net.run_until(120)
    done = net.executions()
    assert sorted(done) == [f"{gid}/0", f"{gid}/1", f"{gid}/2"]
    assert all(n == 1 for n in done.values())
    got = assignments(net)
    vehicles = {got[f"{gid}/{i}"][0] for i in range(3)}
    assert vehicles == {"doug2", "doug3", "doug4"}
    # The executed assignment meets the template's constraints.
    dec = TaskLibrary.default().decompose("three-phase", PAPER_TARGET, now=0.0)
    values = [got[f"{gid}/{i}"][1] for i in range(3)]
    for c in dec.constraints:
        if isinstance(c, TimeOffset):
            gap = values[c.second]["time"] - values[c.first]["time"]
            assert c.lo - 1e-9 <= gap <= c.hi + 1e-9
        elif isinstance(c, HeadingSeparation):
            d = abs(values[c.first]["heading"] - values[c.second]["heading"]) % 360
            assert min(d, 360 - d) >= c.min_deg - 1e-9
    # The paper's result: doug4 verifies first, doug2 acts, doug3 assesses last.
    assert got[f"{gid}/0"][0] == "doug4"
    assert got[f"{gid}/1"][0] == "doug2"
    assert got[f"{gid}/2"][0] == "doug3"
    assert net.stat("drop.semantic") == 0


def test_injector_is_acknowledged_once_and_may_go_silent() -> None:
    net = paper_team()
    gid = net.inject("op", "verify", PAPER_TARGET)
    net.run_until(2.0)
    acks = [ev for _, nid, ev in net.events if nid == "op" and isinstance(ev, LeadAcknowledged)]
    assert len(acks) == 1 and acks[0].group == gid
    net.kill("op")  # the operator goes silent: the team finishes without it
    net.run_until(100)
    assert net.executions() == {f"{gid}/0": 1}


def test_claim3_message_counts_are_exact_in_a_loss_free_run() -> None:
    for v in (3, 10, 30):
        cfg = NodeConfig(status_jitter=0.0, t_status=5.0)
        net = Net(seed=v)
        for i in range(v):
            angle = 2 * math.pi * i / v
            net.vehicle(
                f"v{i:02d}", 2000 * math.cos(angle), 2000 * math.sin(angle), 0.0, config=cfg
            )
        net.console("op", config=cfg)
        gid = net.inject("op", "verify", (0.0, 0.0))
        net.run_until(200)
        counts = net.counts()
        # The injection handshake, counted apart (Figure 1a/1b): one offer; usually one
        # claim (vehicles back off a random moment), each claim answered by the injector.
        assert counts["TaskOffer"] == 1
        assert counts["ClaimLead"] >= 1 and counts["LeadAck"] == counts["ClaimLead"]
        # Bidding: 2V + 3.
        assert counts["Solicitation"] == 1
        assert counts["Bid"] == v
        assert counts["BidAck"] == v
        assert counts["Award"] == 1
        assert counts["AwardAck"] == 1
        # Pending: t_dur / t_status status reports, from award acceptance to execution.
        (task, vehicle, t_exec) = net.executed[0]
        accepted = next(
            t for t, nid, ev in net.events if isinstance(ev, TaskAssigned) and nid == vehicle
        )
        expected = math.ceil((t_exec - accepted) / 5.0) - 1
        assert counts["Status"] == expected
        # Execution: one completion report.
        assert counts["Complete"] == 1
        assert task == f"{gid}/0"
        assert set(counts) == {
            "TaskOffer", "ClaimLead", "LeadAck", "Solicitation", "Bid", "BidAck",
            "Award", "AwardAck", "Status", "Complete",
        }  # fmt: skip


def test_bid_for_three_tasks_on_the_paper_grid_fits_one_datagram() -> None:
    net = paper_team()
    net.inject("op", "three-phase", PAPER_TARGET)
    net.run_until(5)
    bids = [s for s in net.sent if s.kind == "Bid"]
    assert bids and all(len(b.body.costs) == 3 and b.body.parts == 1 for b in bids)
    assert all(len(c.data) == 336 for b in bids for c in b.body.costs)
    assert max(b.size for b in bids) <= 1200


def test_retraction_before_any_claim_stops_the_offer() -> None:
    net = paper_team(drop=lambda kind, s, d, t: kind == "TaskOffer")
    gid = net.inject("op", "verify", PAPER_TARGET)
    net.run_until(1.0)
    net.call("op", lambda n, now: n.retract(gid, now))
    net.run_until(60)
    assert net.executions() == {}
    assert net.counts()["ClaimLead"] == 0


def test_retraction_while_bids_are_collected_cancels_the_round() -> None:
    net = paper_team()
    gid = net.inject("op", "verify", PAPER_TARGET)
    while not net.counts()["Solicitation"] and net.now < 2.0:  # the claim backs off first
        net.run_until(net.now + 0.05)
    assert net.counts()["Solicitation"] == 1  # out, and its reply-by t_bid away
    net.call("op", lambda n, now: n.retract(gid, now))
    net.run_until(100)
    assert net.executions() == {}
    assert net.counts()["Award"] == 0


def test_retraction_of_an_assigned_task_releases_its_assignee() -> None:
    net = paper_team()
    gid = net.inject("op", "three-phase", PAPER_TARGET)
    net.run_until(3)
    assert len(assignments(net)) == 3
    net.call("op", lambda n, now: n.retract(gid, now))
    net.run_until(100)
    assert net.executions() == {}
    released = [ev for _, _, ev in net.events if isinstance(ev, TaskReleased)]
    assert {ev.reason for ev in released} == {"retracted"} and len(released) == 3


def test_retraction_just_before_execution_still_prevents_it() -> None:
    net = paper_team()
    gid = net.inject("op", "verify", PAPER_TARGET)
    net.run_until(3)
    ((_task, (_vehicle, values)),) = assignments(net).items()
    net.run_until(values["time"] - 0.2)
    net.call("op", lambda n, now: n.retract(gid, now))
    net.run_until(100)
    assert net.executions() == {}


def test_retraction_reaches_an_assignee_that_missed_every_retract_broadcast() -> None:
    # The assignee misses the operator's retractions; the peers' tombstones answer its
    # next status report with the retraction.
    holder: dict[str, str] = {}

    def drop(kind: str, s: str, d: str, t: float) -> bool:
        return kind == "Retract" and s == "op" and d == holder.get("v")

    net = paper_team(drop=drop)
    gid = net.inject("op", "verify", PAPER_TARGET)
    net.run_until(3)
    ((_task, (vehicle, _values)),) = assignments(net).items()
    holder["v"] = vehicle
    net.call("op", lambda n, now: n.retract(gid, now))
    net.run_until(100)
    assert net.executions() == {}
    assert any(
        isinstance(ev, TaskReleased) and nid == vehicle and ev.reason == "retracted"
        for _, nid, ev in net.events
    )


def test_modification_underway_reassigns_at_the_new_location() -> None:
    net = paper_team()
    gid = net.inject("op", "verify", PAPER_TARGET)
    net.run_until(3)
    assert len(assignments(net)) == 1
    new_target = (PAPER_TARGET[0] + 800.0, PAPER_TARGET[1] - 600.0)
    net.call("op", lambda n, now: n.modify(gid, TaskRequest("verify", new_target), now))
    net.run_until(150)
    assert net.executions() == {f"{gid}/0": 1}
    final = [
        ev for _, _, ev in net.events if isinstance(ev, TaskAssigned) and ev.task_id == f"{gid}/0"
    ][-1]
    assert final.task.location == new_target


def test_late_joiner_learns_pending_task_from_status_reports() -> None:
    net = paper_team()
    gid = net.inject("op", "verify", PAPER_TARGET)
    net.run_until(3)
    late = net.vehicle("late", 0.0, 0.0, 0.0)
    assert late.known_groups() == []
    net.run_until(3 + 5.5 + 0.1)  # one t_status (with jitter) later
    groups = {r.group for r in late.known_groups()}
    assert gid in groups


def test_lost_assignee_is_challenged_and_its_task_reoffered_and_completed() -> None:
    cfg = NodeConfig(t_peer=8.0)
    net = Net()
    for vid, s in PAPER.items():
        net.vehicle(vid, s.x, s.y, s.heading, config=cfg)
    net.console("op", config=cfg)
    net.inject("op", "verify", PAPER_TARGET)
    net.run_until(2)
    ((task, (vehicle, _values)),) = assignments(net).items()
    net.kill(vehicle)
    net.run_until(200)
    assert net.executions() == {task: 1}
    ((_, executor, _),) = net.executed
    assert executor != vehicle
    kinds = {ev.kind for _, _, ev in net.events if isinstance(ev, Alert)}
    assert {"challenge", "claim", "reoffer"} <= kinds


def test_two_assignees_after_a_healed_partition_resolve_to_one() -> None:
    cfg = NodeConfig(t_peer=6.0)
    side_a = {"doug2", "op"}
    window = (1.5, 15.0)

    def drop(kind: str, s: str, d: str, t: float) -> bool:
        return window[0] <= t < window[1] and ((s in side_a) != (d in side_a))

    net = Net(drop=drop)
    for vid, s in PAPER.items():
        net.vehicle(vid, s.x, s.y, s.heading, config=cfg)
    net.console("op", config=cfg)
    gid = net.inject("op", "verify", (PAPER_TARGET[0] + 3000, PAPER_TARGET[1]))
    net.run_until(200)
    assert net.executions() == {f"{gid}/0": 1}


def test_a_partition_lasting_through_execution_is_visible_as_a_duplicate() -> None:
    cfg = NodeConfig(t_peer=6.0)
    side_a = {"doug2", "op"}

    def drop(kind: str, s: str, d: str, t: float) -> bool:
        return t >= 1.5 and ((s in side_a) != (d in side_a))

    net = Net(drop=drop)
    for vid, s in PAPER.items():
        net.vehicle(vid, s.x, s.y, s.heading, config=cfg)
    net.console("op", config=cfg)
    gid = net.inject("op", "verify", (PAPER_TARGET[0] + 3000, PAPER_TARGET[1]))
    net.run_until(200)
    # Both sides performed it: the paper's Claim 2 says this cannot be prevented,
    # and the execution record shows it rather than hiding it.
    assert net.executions() == {f"{gid}/0": 2}


def test_unanswered_award_goes_to_the_next_best_bidder_without_a_new_round() -> None:
    # Find who would win, then make that vehicle unable to answer its award (and, so
    # that its award really travels, unable to lead).
    probe = paper_team()
    probe.inject("op", "verify", PAPER_TARGET)
    probe.run_until(3)
    ((_, (winner, _)),) = assignments(probe).items()

    net = Net(drop=lambda kind, s, d, t: kind == "AwardAck" and s == winner)
    for vid, st in PAPER.items():
        net.vehicle(vid, st.x, st.y, st.heading, config=NodeConfig(can_lead=vid != winner))
    net.console("op")
    gid = net.inject("op", "verify", PAPER_TARGET)
    net.run_until(100)
    counts = net.counts()
    assert counts["Solicitation"] == 1
    assert counts["Award"] > NodeConfig().award_tries  # retransmissions, then the re-award
    executors = [v for task, v, _ in net.executed if task == f"{gid}/0" and v != winner]
    assert len(executors) == 1


def test_higher_priority_task_displaces_a_lower_one_which_is_reoffered_not_dropped() -> None:
    net = Net()
    net.vehicle("near", 0.0, 0.0, 0.0)
    net.vehicle("far", 0.0, -15000.0, 0.0)
    net.console("op")
    low = net.inject("op", "verify", (3000.0, 0.0), priority=0)
    net.run_until(3)
    assert assignments(net)[f"{low}/0"][0] == "near"
    # Urgent, close by, and only "near" can make its deadline: it must drop "low".
    high = net.inject("op", "verify", (3000.0, 600.0), priority=5, deadline=27)
    net.run_until(300)
    assert net.executions() == {f"{low}/0": 1, f"{high}/0": 1}
    by_task = {task: v for task, v, _ in net.executed}
    assert by_task[f"{high}/0"] == "near"
    assert any(
        isinstance(ev, TaskReleased) and ev.reason == "displaced" and ev.task_id == f"{low}/0"
        for _, _, ev in net.events
    )
    assert any(isinstance(ev, Alert) and ev.kind == "reoffer" for _, _, ev in net.events)


def test_per_task_t_peer_lets_a_stealthy_task_stay_quiet() -> None:
    # With a long t_peer for the task, dropping every status report triggers no challenge.
    net = paper_team(drop=lambda kind, s, d, t: kind == "Status")
    gid = net.inject("op", "verify", PAPER_TARGET, t_peer=500.0)
    net.run_until(100)
    assert net.executions() == {f"{gid}/0": 1}
    assert net.counts()["Challenge"] == 0


def test_link_restored_retransmits_the_latest_status_report_at_once() -> None:
    from collabtask.protocol import LinkRestored

    net = paper_team()
    net.inject("op", "verify", PAPER_TARGET)
    net.run_until(3)
    ((_, (vehicle, _)),) = assignments(net).items()
    before = net.counts()["Status"]
    net.call(vehicle, lambda n, now: n.report(LinkRestored(), now))
    assert net.counts()["Status"] == before + 1


def test_restarted_node_resumes_its_assignment_from_a_snapshot() -> None:
    cfg = NodeConfig(t_peer=20.0)
    net = Net()
    for vid, s in PAPER.items():
        net.vehicle(vid, s.x, s.y, s.heading, config=cfg)
    net.console("op", config=cfg)
    net.inject("op", "verify", (PAPER_TARGET[0] + 3000, PAPER_TARGET[1]))
    net.run_until(3)
    ((task, (vehicle, _values)),) = assignments(net).items()
    snap = net.nodes[vehicle].snapshot()
    net.kill(vehicle)
    net.run_until(6)
    s = PAPER[vehicle]
    reborn = net.vehicle(vehicle, s.x, s.y, s.heading, config=cfg)
    net.call(vehicle, lambda n, now: n.restore(snap, now))
    assert [c.task_id for c in reborn.assigned()] == [task]
    net.run_until(200)
    assert net.executions() == {task: 1}
    assert net.executed[0][1] == vehicle
    assert net.counts()["Challenge"] == 0


def test_bids_on_the_wire_are_the_vehicle_estimators_cost_functions() -> None:
    from collabtask.costs import decode_cost, encode_cost
    from collabtask.protocol import Bid, Solicitation
    from collabtask.protocol._wire import task_from_wire
    from collabtask.vehicles import VehicleBidder, vehicle_kind

    net = paper_team()
    net.inject("op", "three-phase", PAPER_TARGET)
    net.run_until(3)
    (sol,) = [s for s in net.sent if s.kind == "Solicitation"]
    assert isinstance(sol.body, Solicitation)
    tasks = [task_from_wire(t) for t in sol.body.record.tasks]
    bids = [s for s in net.sent if s.kind == "Bid"]
    assert {b.sender for b in bids} == set(PAPER)
    for b in bids:
        assert isinstance(b.body, Bid)
        state = PAPER[b.sender]
        estimator = VehicleBidder(vehicle_kind("ucav"), lambda s=state: s)
        for wc in b.body.costs:
            # computed when the solicitation arrived, which is when the bid went out
            expected = estimator.cost(tasks[wc.index], now=b.time, commitments=[])
            assert expected is not None
            assert wc.data == encode_cost(expected, wc.encoding)
            assert decode_cost(tasks[wc.index].axes, wc.data, wc.encoding).feasible()


def test_a_request_no_lead_could_decompose_is_refused_locally_and_from_the_network() -> None:
    import pytest

    from collabtask.protocol import PROTOCOL_VERSION, Envelope, LocalProtocolError, encode
    from collabtask.protocol._wire import TaskOffer, WireRequest

    net = paper_team()
    with pytest.raises(LocalProtocolError, match="priority"):
        net.inject("op", "verify", PAPER_TARGET, priority=1e30)  # would not fit 32 bits
    hostile = TaskOffer("x#0001.1", WireRequest("verify", 3180, 2790, {"priority": 1e30}, 0, "x"))
    data = encode(Envelope(PROTOCOL_VERSION, "x", 1, 0.0, hostile, ""))
    for node in net.nodes.values():
        node.receive(data, 0.0)  # must not raise, now or later
    for nid in list(net.nodes):
        net.call(nid, lambda n, now: None)
    net.run_until(30)
    assert net.stat("drop.bad_request") == len(net.nodes)
    assert net.counts()["ClaimLead"] == 0


def test_sending_alone_does_not_change_a_snapshot_and_a_restore_never_reuses_a_sequence() -> None:
    from collabtask.protocol._node import SEQ_BLOCK

    net = paper_team()
    net.inject("op", "verify", (PAPER_TARGET[0] + 3000, PAPER_TARGET[1]))
    net.run_until(3)
    ((_, (vehicle, _)),) = assignments(net).items()
    node = net.nodes[vehicle]
    before = node.snapshot()
    ((_, (_, values)),) = assignments(net).items()
    net.run_until(values["time"] - 1)  # status reports go out; the duties stay the same
    sent = [s.kind for s in net.sent if s.sender == vehicle and s.time > 3]
    assert sent.count("Status") >= 3 and node.snapshot() == before
    # A journal saves again once the sequence passes a block; a restore skips far past it.
    node._seq = SEQ_BLOCK + 1
    assert node.snapshot() != before
    s = PAPER[vehicle]
    reborn = net.vehicle(vehicle, s.x, s.y, s.heading)
    reborn.restore(node.snapshot(), net.now)
    assert reborn._seq > node._seq + 90_000


class _Counting:
    """A bidder proxy that records when it is asked for a cost."""

    def __init__(self, inner: object) -> None:
        self.inner = inner
        self.asked: list[float] = []

    def cost(self, task: object, *, now: float, commitments: object) -> object:
        self.asked.append(now)
        return self.inner.cost(task, now=now, commitments=commitments)  # type: ignore[attr-defined]

    def displaced(self, task: object, values: object, *, commitments: object) -> object:
        return self.inner.displaced(task, values, commitments=commitments)  # type: ignore[attr-defined]


def _award_timing(award_delay: float) -> tuple[list[float], float]:
    """When the winner's bidder was asked, and when the first award reached it.

    Awards sent before ``award_delay`` are lost; seeds are tried until the
    winner is not the lead (whose award to itself no link can lose).
    """
    for seed in range(40):
        net = Net(seed=seed, drop=lambda kind, s, d, t: kind == "Award" and t < award_delay)
        for vid, st in PAPER.items():
            net.vehicle(vid, st.x, st.y, st.heading)
        net.console("op")
        for node in net.nodes.values():
            if node.bidder is not None:
                node.bidder = _Counting(node.bidder)  # type: ignore[assignment]
        net.inject("op", "verify", (PAPER_TARGET[0] + 3000, PAPER_TARGET[1]))
        net.run_until(60)
        ((_, (winner, _)),) = assignments(net).items()
        (lead,) = {s.sender for s in net.sent if s.kind == "Solicitation"}
        if winner == lead:
            continue
        sent = min(s.time for s in net.sent if s.kind == "Award" and s.time >= award_delay)
        return net.nodes[winner].bidder.asked, sent + net.delay  # type: ignore[union-attr]
    raise AssertionError("every seed's winner led its own task")


def test_an_award_long_after_the_bid_is_estimated_afresh() -> None:
    asked, _ = _award_timing(0.0)
    assert len(asked) == 1  # on time: the bid it sent stands
    asked, arrived = _award_timing(2.9)  # the awards of the first tries are lost
    assert arrived > asked[0] + 2 * NodeConfig().t_bid
    # Asked again when the late award came (the static harness vehicle's estimate then
    # puts the awarded time out of reach: it declines, and wins a new round later).
    assert any(abs(t - arrived) < 1e-9 for t in asked[1:]), (asked, arrived)


def test_a_newer_group_epoch_that_keeps_our_award_leaves_us_flying_it() -> None:
    """A record at a newer group epoch (a peer's whole re-offer, or a relay of one) that
    still names us, at the same task epoch and values, is the award we are flying: the
    node keeps it, reports its crossing, and nobody flies it again.  (Until this was
    fixed the node forgot it silently; its executor flew on and the crossing it reported
    was dropped as stale, so the team re-offered a part already flown.)"""
    net = paper_team()
    gid = net.inject("op", "verify", PAPER_TARGET)
    net.run_until(5.0)
    [(task, (vid, values))] = assignments(net).items()
    node = net.nodes[vid]
    [record] = [r for r in node.known_groups() if r.group == gid]
    peer = next(n for n in net.nodes if n not in (vid, "op"))
    newer = msgspec.structs.replace(record, epoch=record.epoch + 1, lead=peer)
    data = encode(
        Envelope(PROTOCOL_VERSION, peer, 10**6, net.now, Challenge(newer, 0, claim=False))
    )
    net.call(vid, lambda n, now: n.receive(data, now))
    assert [c.task_id for c in node.assigned()] == [task]
    net.run_until(values["time"] + 60.0)
    assert net.executions() == {task: 1}
    assert net.stat("report.stale") == 0
    done = [nid for _, nid, ev in net.events if isinstance(ev, TaskCompleted) and nid == vid]
    assert done, "the assignee never recorded its own crossing"


def test_an_unsigned_datagram_sent_far_from_our_clock_is_dropped_as_a_stale_capture() -> None:
    """Without keys nothing proves when a datagram was sent, but a team shares one
    mission clock: a datagram stamped 70 s away from it (a capture sent again, or a
    forged stamp) is refused as ``drop.stale`` and changes nothing, while the same
    record stamped now is merged."""
    net = paper_team()
    gid = net.inject("op", "verify", PAPER_TARGET)
    net.run_until(5.0)
    [(_, (vid, _))] = assignments(net).items()
    node = net.nodes[vid]
    [record] = [r for r in node.known_groups() if r.group == gid]
    peer = next(n for n in net.nodes if n not in (vid, "op"))
    newer = msgspec.structs.replace(record, epoch=record.epoch + 1, lead=peer)
    body = Challenge(newer, 0, claim=False)
    for seq, sent_at in ((10**6, net.now - 70.0), (10**6 + 1, net.now + 70.0)):
        stale = encode(Envelope(PROTOCOL_VERSION, peer, seq, sent_at, body))
        net.call(vid, lambda n, now, d=stale: n.receive(d, now))
    assert node.stats["drop.stale"] == 2
    assert [r.epoch for r in node.known_groups() if r.group == gid] == [record.epoch]
    fresh = encode(Envelope(PROTOCOL_VERSION, peer, 10**6 + 2, net.now - 1.0, body))
    net.call(vid, lambda n, now: n.receive(fresh, now))
    assert node.stats["drop.stale"] == 2
    assert [r.epoch for r in node.known_groups() if r.group == gid] == [record.epoch + 1]


def test_a_part_learnt_as_performed_from_a_record_keeps_what_was_flown() -> None:
    """A node whose copy of a part was opened by a re-offer (no assignee, no values)
    then hears a record saying the part was performed learns who flew it and how: the
    part's time and heading are what a later re-offer of its siblings must hold fixed.
    (Until this was fixed it kept the part done but empty, and a lead re-offering the
    rest planned as if it had never flown: act 90 s after verify, on a heading 45 deg
    from it, by verify's own vehicle -- soak seed 3234, authenticated, hostile 1x.)"""
    net = paper_team()
    gid = net.inject("op", "three-phase", PAPER_TARGET)
    net.run_until(5.0)
    got = assignments(net)
    flier, flown = got[f"{gid}/0"]
    other = got[f"{gid}/2"][0]  # assess's vehicle: it monitors verify
    node = net.nodes[other]
    # Just before verify's crossing: a report of it performed is plausible from here on
    # (one much earlier is a forgery: test_node_versions.py).
    net.run_until(flown["time"] - PERFORMED_AHEAD / 2)
    [record] = [r for r in node.known_groups() if r.group == gid]
    lead = record.lead
    slots = list(record.slots)
    opened = msgspec.structs.replace(slots[0], epoch=slots[0].epoch + 1, assignee="", values={})
    reoffer = msgspec.structs.replace(
        record, epoch=record.epoch + 1, slots=(opened, *slots[1:]), plan=record.plan
    )
    done = msgspec.structs.replace(opened, assignee=flier, values=dict(flown), done=True)
    performed = msgspec.structs.replace(reoffer, slots=(done, *slots[1:]))
    for seq, rec in ((10**6, reoffer), (10**6 + 1, performed)):
        data = encode(
            Envelope(PROTOCOL_VERSION, lead, seq, net.now, Challenge(rec, 0, claim=False))
        )
        net.call(other, lambda n, now, d=data: n.receive(d, now))
    [now_known] = [r for r in node.known_groups() if r.group == gid]
    first = now_known.slots[0]
    assert first.done
    assert (first.assignee, dict(first.values)) == (flier, dict(flown))


def test_a_part_no_vehicle_can_fly_before_its_deadline_is_given_up_and_said_so() -> None:
    """A verify 40 km from every vehicle with a 60 s deadline: no bid is feasible, the
    lead re-offers while time is left, and once the deadline has passed it gives the
    part up -- an Alert naming the role and why, the record saying so to every node
    (``WireSlot.failed``) -- instead of re-offering it for ever."""
    net = paper_team()
    far = (PAPER_TARGET[0] + 40_000.0, PAPER_TARGET[1])
    gid = net.inject("op", "verify", far, deadline=60.0)
    net.run_until(400.0)
    assert net.executions() == {}
    failed = [(t, ev) for t, _, ev in net.events if isinstance(ev, Alert) and ev.kind == "failed"]
    assert failed, "the lead never gave the part up"
    first = min(t for t, _ in failed)
    assert first >= 60.0, "given up before its deadline passed"
    assert "verify" in failed[0][1].detail
    assert net.stat("lead.gave_up") == 1
    later = [
        ev
        for t, _, ev in net.events
        if t > first + 1.0 and isinstance(ev, Alert) and ev.kind in ("infeasible", "reoffer")
    ]
    assert later == [], later
    for nid in PAPER:
        [rec] = [r for r in net.nodes[nid].known_groups() if r.group == gid]
        assert rec.slots[0].done and rec.slots[0].failed, (nid, rec.slots[0])


def test_a_mission_with_a_time_window_is_flown_inside_it() -> None:
    """``not_before`` and ``deadline`` make a window every role must fall in: a verify
    injected at t=0 with the window [40, 70] s is flown inside it, not at the earliest."""
    net = paper_team()
    gid = net.inject("op", "verify", PAPER_TARGET, not_before=40.0, deadline=70.0)
    net.run_until(200.0)
    assert net.executions() == {f"{gid}/0": 1}
    [(_, values)] = assignments(net).values()
    assert 40.0 <= values["time"] <= 70.0


def test_an_infeasible_round_is_explained_with_roles_not_the_solvers_indices() -> None:
    """The solver numbers the round's open parts from 0; the operator's alert names the
    roles: a three-phase mission for a team of two says which coupling cannot be met."""
    net = Net()
    for vid in ("doug2", "doug3"):
        s = PAPER[vid]
        net.vehicle(vid, s.x, s.y, s.heading)
    net.console("op")
    net.inject("op", "three-phase", PAPER_TARGET)
    net.run_until(20.0)
    why = [
        ev.detail for _, _, ev in net.events if isinstance(ev, Alert) and ev.kind == "infeasible"
    ]
    assert why, "no infeasible alert"
    assert all("task " not in d and "tasks=" not in d for d in why), why
    assert any("distinct vehicles" in d for d in why), why


def test_a_record_whose_coupling_names_an_axis_its_task_lacks_is_dropped() -> None:
    """A mutated record (soak seed 274, insecure, hostile 1x): task 0's heading axis
    renamed, its heading separation kept.  Merged, every later round of the group
    failed inside the assigner; it is refused where it arrives (``drop.bad_record``)."""
    net = paper_team()
    gid = net.inject("op", "three-phase", PAPER_TARGET)
    net.run_until(5.0)
    [record] = [r for r in net.nodes["op"].known_groups() if r.group == gid]
    vid = next(v for v in PAPER if v != record.lead)  # hears the lead
    node = net.nodes[vid]
    task = record.tasks[0]
    axes = tuple(
        msgspec.structs.replace(a, name="headyng") if a.name == "heading" else a for a in task.axes
    )
    bad = msgspec.structs.replace(
        record,
        epoch=record.epoch + 1,
        tasks=(msgspec.structs.replace(task, axes=axes), *record.tasks[1:]),
    )
    before = node.stats["drop.bad_record"]
    data = encode(
        Envelope(PROTOCOL_VERSION, record.lead, 10**6, net.now, Challenge(bad, 0, claim=False))
    )
    net.call(vid, lambda n, now: n.receive(data, now))
    assert node.stats["drop.bad_record"] == before + 1
    assert [r.epoch for r in node.known_groups() if r.group == gid] == [record.epoch]
    assert node.stats["error.internal"] == 0
