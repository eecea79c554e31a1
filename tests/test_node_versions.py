"""Knowledge that must spread: modified requests, newer group epochs, completions.

Each test pins one rule of the node's merge (``collabtask.protocol._node``
docstring, docs/protocol.md "Newer knowledge answers older"); the Hypothesis
machines of ``test_stateful_team.py`` found the bugs these rules fix.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import msgspec

from _harness import Net
from collabtask.protocol import (
    PROTOCOL_VERSION,
    Alert,
    Envelope,
    LeadAcknowledged,
    NodeConfig,
    TaskAssigned,
    TaskReleased,
    TaskRequest,
    encode,
)
from collabtask.protocol._admission import PERFORMED_AHEAD
from collabtask.protocol._node import VERSION_SHIFT
from collabtask.protocol._wire import Complete, Modify, Solicitation, Status
from collabtask.vehicles import PAPER_TARGET, paper_vehicles

PAPER = paper_vehicles()
CFG = NodeConfig(t_peer=8.0)
FAR = (PAPER_TARGET[0] + 3000.0, PAPER_TARGET[1])
"""A target far enough away that the first award lies well in the future."""


def team(**net_kw: object) -> Net:
    net = Net(**net_kw)  # type: ignore[arg-type]
    for vid, s in PAPER.items():
        net.vehicle(vid, s.x, s.y, s.heading, config=CFG)
    net.console("op", config=CFG)
    return net


def assignee(net: Net, task: str) -> str:
    holders = [
        nid for _, nid, ev in net.events if isinstance(ev, TaskAssigned) and ev.task_id == task
    ]
    assert holders, f"{task} never assigned"
    return holders[-1]


def test_an_assignee_stops_as_soon_as_it_hears_its_target_moved() -> None:
    net = team()
    gid = net.inject("op", "verify", FAR)
    net.run_until(3)
    holder = assignee(net, f"{gid}/0")
    moved = (FAR[0] - 1500.0, FAR[1] + 800.0)
    net.call("op", lambda n, now: n.modify(gid, TaskRequest("verify", moved), now))
    net.run_until(net.now + 0.05)  # one network delay: the Modify, nothing after it
    released = [ev for _, nid, ev in net.events if nid == holder and isinstance(ev, TaskReleased)]
    assert [ev.reason for ev in released] == ["modified"]
    net.run_until(200)
    assert net.executions() == {f"{gid}/0": 1}
    last = [ev for _, _, ev in net.events if isinstance(ev, TaskAssigned)][-1]
    assert last.task.location == moved


def test_an_assignee_keeps_a_task_the_new_version_asks_for_unchanged() -> None:
    net = team()
    gid = net.inject("op", "verify", FAR)
    net.run_until(3)
    holder = assignee(net, f"{gid}/0")
    # Same target, new parameters: the executable task (kind, place, role) is the same.
    same = TaskRequest("verify", FAR, {"priority": 2.0})
    net.call("op", lambda n, now: n.modify(gid, same, now))
    net.run_until(net.now + 0.05)
    assert not [ev for _, nid, ev in net.events if nid == holder and isinstance(ev, TaskReleased)]
    net.run_until(200)
    assert net.executions() == {f"{gid}/0": 1}


def test_a_modification_is_led_even_when_its_only_claimer_is_lost() -> None:
    net = team()
    gid = net.inject("op", "verify", FAR)
    net.run_until(3)
    moved = (FAR[0] - 1500.0, FAR[1] + 800.0)
    net.call("op", lambda n, now: n.modify(gid, TaskRequest("verify", moved), now))
    claimer = None
    while claimer is None and net.now < 10:
        net.run_until(net.now + 0.005)
        claims = [
            s.sender
            for s in net.sent
            if s.kind == "ClaimLead" and s.body.epoch >= 1 << VERSION_SHIFT
        ]
        claimer = claims[0] if claims else None
    assert claimer is not None
    net.kill(claimer)  # everyone heard its claim, the injector acknowledged it; it never leads
    net.run_until(200)
    assert net.executions() == {f"{gid}/0": 1}
    ((_, who, _),) = net.executed
    assert who != claimer
    last = [ev for _, nid, ev in net.events if nid == who and isinstance(ev, TaskAssigned)][-1]
    assert last.task.location == moved
    assert any(
        isinstance(ev, Alert) and ev.kind == "overdue" and "not led" in ev.detail
        for _, _, ev in net.events
    )


def _stale_report(net: Net, record: object, receivers: tuple[str, ...]) -> list[Any]:
    """Deliver a status report carrying ``record`` from a node that missed everything since."""
    data = encode(Envelope(PROTOCOL_VERSION, "ghost", 1, net.now, Status(record, -1, 0.0)))  # type: ignore[arg-type]
    before = len(net.sent)
    for nid in receivers:
        net.nodes[nid].receive(data, net.now)
        net._pump(nid)
    net.run_until(net.now + 1.0)
    return [s for s in net.sent[before:] if s.kind in ("Modify", "Status")]


def test_a_sender_behind_a_led_modification_is_told_the_new_record() -> None:
    net = team()
    gid = net.inject("op", "verify", FAR)
    net.run_until(3)
    old = net.nodes["op"].known_groups()[0]
    moved = (FAR[0] - 1500.0, FAR[1] + 800.0)
    net.call("op", lambda n, now: n.modify(gid, TaskRequest("verify", moved), now))
    net.run_until(10)
    assert {r.request.version for r in net.nodes["doug2"].known_groups()} == {1}
    answers = _stale_report(net, old, ("doug2", "doug3", "doug4", "op"))
    # One answer, the newer record (its version and epoch); not a Modify as well.
    assert [s.kind for s in answers] == ["Status"], [(s.sender, s.kind) for s in answers]
    assert answers[0].body.record.request.version == 1
    assert answers[0].body.record.epoch >= 1 << VERSION_SHIFT


def test_a_sender_behind_a_modification_not_yet_led_is_told_the_modify() -> None:
    # Nobody leads version 1 yet (its claims and solicitations are lost for a while).
    net = team(drop=lambda kind, s, d, t: kind in ("ClaimLead", "Solicitation") and t > 3.0)
    gid = net.inject("op", "verify", FAR)
    net.run_until(3)
    old = net.nodes["op"].known_groups()[0]
    moved = (FAR[0] - 1500.0, FAR[1] + 800.0)
    net.call("op", lambda n, now: n.modify(gid, TaskRequest("verify", moved), now))
    net.run_until(3.5)
    answers = _stale_report(net, old, ("doug2", "doug3", "doug4"))
    answers = [s for s in answers if s.sender != "op"]  # (op itself still offers version 1)
    assert [s.kind for s in answers] == ["Modify"], [(s.sender, s.kind) for s in answers]
    assert answers[0].body.request.version == 1
    net.drop = None
    net.run_until(200)
    assert net.executions() == {f"{gid}/0": 1}


def test_an_injector_cut_off_before_any_claim_stops_offering_once_a_record_shows_it_led() -> None:
    # The injector hears nothing from the team until t=20: no claim, no acknowledgement.
    net = team(drop=lambda kind, s, d, t: d == "op" and t < 20.0)
    gid = net.inject("op", "verify", FAR)
    net.run_until(60)
    offers = [s.time for s in net.sent if s.kind == "TaskOffer"]
    assert offers and max(offers) < 21.0  # it stopped at the first record it heard
    assert any(
        isinstance(ev, LeadAcknowledged) and ev.group == gid
        for _, nid, ev in net.events
        if nid == "op"
    )
    net.run_until(200)
    assert net.executions() == {f"{gid}/0": 1}


def test_a_record_at_an_older_group_epoch_is_answered_with_the_newer_record() -> None:
    # The lead never awards (its awards are lost), then is lost: a peer re-offers the
    # group at epoch 1 and the task is performed there.
    def drop(kind: str, s: str, d: str, t: float) -> bool:
        return kind == "Award" and t < 5.0

    net = team(drop=drop)
    gid = net.inject("op", "verify", PAPER_TARGET)
    net.run_until(1.0)
    (lead,) = {s.sender for s in net.sent if s.kind == "Solicitation"}
    net.kill(lead)
    net.run_until(150)
    assert net.executions() == {f"{gid}/0": 1}
    witness = next(n for n in ("doug2", "doug3", "doug4") if n != lead)
    (rec,) = net.nodes[witness].known_groups()
    assert rec.epoch >= 1 and all(s.done for s in rec.slots)
    # A fresh node, handed the task by the injector, solicits it again at epoch 0.
    fresh = msgspec.structs.replace(
        rec,
        epoch=0,
        lead=lead,
        slots=tuple(
            msgspec.structs.replace(s, assignee="", values={}, done=False) for s in rec.slots
        ),
    )
    data = encode(
        Envelope(
            PROTOCOL_VERSION, lead, 10**6, net.now, Solicitation(fresh, (0,), 0, net.now + 1.0)
        )
    )
    before = len(net.sent)
    net.nodes[witness].receive(data, net.now)
    net._pump(witness)
    net.run_until(net.now + 1.0)
    told = [s for s in net.sent[before:] if s.kind == "Status" and s.sender == witness]
    assert told and told[0].body.record.epoch == rec.epoch
    assert all(s.done for s in told[0].body.record.slots)


def test_a_completion_at_another_versions_epoch_does_not_mark_our_task_done() -> None:
    net = team()
    gid = net.inject("op", "verify", FAR)
    net.run_until(3)
    holder = assignee(net, f"{gid}/0")
    node = net.nodes[holder]
    # Task 0 of version 1 (which this node has not heard of) was performed: not ours.
    other = Complete(gid, 1 << VERSION_SHIFT, 0, 0, "someone", 0.0)
    node.receive(encode(Envelope(PROTOCOL_VERSION, "someone", 1, net.now, other)), net.now)
    net._pump(holder)
    assert node.stats["stale.other_version"] == 1
    assert [c.task_id for c in node.assigned()] == [f"{gid}/0"]
    net.run_until(200)
    assert net.executions() == {f"{gid}/0": 1}
    assert net.executed[0][1] == holder


def test_a_snapshot_keeps_a_modification_not_yet_led() -> None:
    net = team(drop=lambda kind, s, d, t: kind in ("ClaimLead", "Solicitation") and t > 3.0)
    gid = net.inject("op", "verify", FAR)
    net.run_until(3)
    moved = (FAR[0] - 1500.0, FAR[1] + 800.0)
    net.call("op", lambda n, now: n.modify(gid, TaskRequest("verify", moved), now))
    net.run_until(3.5)
    snap = net.nodes["doug3"].snapshot()
    s = PAPER["doug3"]
    reborn = net.vehicle("doug3", s.x, s.y, s.heading, config=CFG)
    reborn.restore(snap, net.now)
    (rec,) = reborn.known_groups()
    assert rec.request.version == 0  # the record is the version its tasks belong to
    assert reborn._groups[gid].latest().version == 1  # and the newer one is remembered
    net.drop = None
    net.run_until(200)
    assert net.executions() == {f"{gid}/0": 1}
    last = [ev for _, _, ev in net.events if isinstance(ev, TaskAssigned)][-1]
    assert last.task.location == moved


SIX = ((0.0, 0.0, 0.0), (3000.0, 500.0, 90.0), (-2500.0, 1500.0, 180.0), (1000.0, -3000.0, 270.0))
"""Start poses of a four-vehicle team, a few km apart."""


def _four(cut: set[str], seed: int) -> Net:
    net = Net(seed=seed, delay=0.02, drop=lambda k, s, d, t: (s in cut) != (d in cut))
    for i, (x, y, h) in enumerate(SIX, 1):
        net.vehicle(f"v{i}", x, y, h, config=NodeConfig(t_peer=12.0))
    net.console("op", config=NodeConfig(t_peer=12.0))
    return net


def test_a_vehicle_cut_off_during_a_modification_does_not_lead_it_again() -> None:
    # Found in review: the cut-off old assignee, told the Modify before it heard the
    # new record, opened its own claim, led the version again at the same epoch and
    # the task changed hands.  Adopting the newer record now ends that claim.
    for seed in range(4):
        cut: set[str] = set()
        net = _four(cut, seed)
        gid = net.inject("op", "verify", (6000.0, 6000.0))
        net.run_until(4.0)
        stale = assignee(net, f"{gid}/0")
        cut.add(stale)
        t0 = net.now
        moved = TaskRequest("verify", (-6000, -5000))
        net.call("op", lambda n, now, g=gid, r=moved: n.modify(g, r, now))
        net.run_until(t0 + 6.0)
        (lead,) = {s.sender for s in net.sent if s.kind == "Solicitation" and s.time > t0}
        holder = assignee(net, f"{gid}/0")
        (awarded,) = [
            ev.values["time"]
            for _, nid, ev in net.events
            if isinstance(ev, TaskAssigned) and ev.task_id == f"{gid}/0" and nid == holder
        ][-1:]
        net.kill("op")
        cut.clear()
        newest = net.nodes[lead]._groups[gid].latest()
        told = Modify(gid, newest)
        net.nodes[stale].receive(
            encode(Envelope(PROTOCOL_VERSION, "v9", 1, net.now, told)), net.now
        )
        net._pump(stale)
        before = len(net.sent)
        net.run_until(net.now + 200)
        kinds = [s.kind for s in net.sent[before:]]
        assert "Solicitation" not in kinds and "Award" not in kinds, (seed, kinds)
        assert [(who, t) for _, who, t in net.executed] == [(holder, awarded)], seed


def test_a_console_cut_off_after_its_modify_learns_the_task_was_done() -> None:
    # Found in review: the console's Modify went out, then it was cut off; the new
    # version was led and performed and its lead lost.  The console kept repeating
    # the Modify for ever.  Those who know the version now answer with its record.
    cut: set[str] = set()
    net = _four(cut, 0)
    gid = net.inject("op", "verify", (6000.0, 6000.0))
    net.run_until(4.0)
    net.call("op", lambda n, now: n.modify(gid, TaskRequest("verify", (-1000, -500)), now))
    net.run_until(net.now + 0.03)  # the Modify is out; nothing after it reaches op
    cut.add("op")
    net.run_until(60.0)
    for lead in {s.sender for s in net.sent if s.kind == "Solicitation" and s.time > 4.0}:
        net.kill(lead)
    cut.clear()
    before = len(net.sent)
    net.run_until(660.0)
    from_op = [s.kind for s in net.sent[before:] if s.sender == "op"]
    assert from_op.count("Modify") <= 2, from_op
    g = net.nodes["op"]._groups[gid]
    assert g.pending is None and g.done()
    assert len(net.executed) == 1


def _first_complete_lost() -> Callable[[str, str, str, float], bool]:
    """A drop rule: every copy of the first Complete sent is lost."""
    first: list[float] = []

    def drop(kind: str, s: str, d: str, t: float) -> bool:
        if kind != "Complete":
            return False
        if not first:
            first.append(t)
        return t == first[0]

    return drop


def test_a_completion_every_copy_of_which_was_lost_is_asked_for_while_its_sender_lives() -> None:
    # Found by the 10,000-seed soak (seed 2828): every copy of v3's Complete was lost,
    # and v3 was lost 15 s later, before any peer's t_peer ran out; the task was done
    # again.  A completion is due at the awarded time: peers now ask t_status after it.
    cfg = NodeConfig(t_peer=20.0)
    net = Net(drop=_first_complete_lost())
    for vid, s in PAPER.items():
        net.vehicle(vid, s.x, s.y, s.heading, config=cfg)
    net.console("op", config=cfg)
    gid = net.inject("op", "verify", FAR)
    net.run_until(3)
    holder = assignee(net, f"{gid}/0")
    ((_, _, ev),) = [
        (t, n, e) for t, n, e in net.events if n == holder and isinstance(e, TaskAssigned)
    ]
    when = ev.values["time"]
    net.run_until(when + 10.0)
    net.kill(holder)  # lost before t_peer after its last status report
    net.run_until(when + 200.0)
    assert net.executions() == {f"{gid}/0": 1}
    challenges = [s for s in net.sent if s.kind == "Challenge"]
    assert challenges and min(s.time for s in challenges) <= when + 5.0 + 1.0 + 1e-6


def test_one_peer_asks_for_a_missing_completion_the_others_hear_it() -> None:
    # From a review: with the performer gone, every peer asked (15 of 16 nodes).
    cfg = NodeConfig(t_peer=20.0)
    net = Net(drop=_first_complete_lost())
    for k in range(8):
        net.vehicle(f"u{k}", 1000.0 * k - 3500.0, -3000.0, 90.0, config=cfg)
    net.console("op", config=cfg)
    gid = net.inject("op", "verify", (0.0, 2000.0))
    net.run_until(3)
    holder = assignee(net, f"{gid}/0")
    ((_, _, ev),) = [
        (t, n, e) for t, n, e in net.events if n == holder and isinstance(e, TaskAssigned)
    ]
    when = ev.values["time"]
    net.run_until(when + 0.5)
    net.kill(holder)  # gone before anyone can ask
    net.run_until(when + 12.0)
    asks = [s for s in net.sent if s.kind == "Challenge" and not s.body.claim and s.time > when]
    assert 1 <= len(asks) <= 3, [(s.sender, round(s.time, 2)) for s in asks]


def _forge(net: Net, to: str, sender: str, body: Any) -> None:
    """Deliver ``body`` to node ``to`` as an unsigned datagram from ``sender``, now."""
    net.nodes[to].receive(encode(Envelope(PROTOCOL_VERSION, sender, 10**6, net.now, body)), net.now)
    net._pump(to)


def _awarded(net: Net, gid: str) -> tuple[str, Any]:
    """The holder of task 0 and its record (the award far ahead of now)."""
    holder = assignee(net, f"{gid}/0")
    (rec,) = net.nodes[holder].known_groups()
    assert (
        rec.slots[0].assignee == holder
        and rec.slots[0].values["time"] > net.now + PERFORMED_AHEAD + 5
    )
    return holder, rec


def test_a_completion_reported_long_before_its_awarded_time_is_a_forgery() -> None:
    # Soak seed 3993 (open team): a spoofer replayed a captured award as a completion
    # report 44 s before its time (more than PERFORMED_AHEAD); the team believed it and the part was never flown.
    net = team()
    gid = net.inject("op", "verify", FAR)
    net.run_until(3)
    holder, rec = _awarded(net, gid)
    s = rec.slots[0]
    peer = next(v for v in PAPER if v != holder)
    forged = Complete(gid, rec.epoch, 0, s.epoch, holder, s.values["time"], s.values["heading"])
    _forge(net, peer, holder, forged)
    assert net.nodes[peer].stats["drop.implausible"] == 1
    done = Status(
        msgspec.structs.replace(rec, slots=(msgspec.structs.replace(s, done=True),)), -1, 0
    )
    _forge(net, peer, "someone", done)
    assert net.nodes[peer].stats["drop.implausible"] == 2
    (known,) = net.nodes[peer].known_groups()
    assert not known.slots[0].done
    net.run_until(200)
    assert net.executions() == {f"{gid}/0": 1}
    assert net.executed[0][1] == holder


def test_an_assignee_does_not_believe_a_report_that_it_performed_a_part_it_has_not_begun() -> None:
    # The same forgery at a plausible time can still fool the others; the assignee
    # knows better, keeps the part and flies it.
    net = team()
    gid = net.inject("op", "verify", FAR)
    net.run_until(3)
    holder, rec = _awarded(net, gid)
    s = rec.slots[0]
    _forge(net, holder, "someone", Complete(gid, rec.epoch, 0, s.epoch, holder, net.now))
    done = msgspec.structs.replace(s, done=True, values={**s.values, "time": net.now})
    _forge(net, holder, "someone", Status(msgspec.structs.replace(rec, slots=(done,)), -1, 0))
    assert net.nodes[holder].stats["drop.implausible"] == 2
    assert [c.task_id for c in net.nodes[holder].assigned()] == [f"{gid}/0"]
    net.run_until(200)
    assert net.executions() == {f"{gid}/0": 1}
    assert net.executed[0][1] == holder
