"""Knowledge that must spread: modified requests, newer group epochs, completions.

Each test pins one rule of the node's merge (``collabtask.protocol._node``
docstring, docs/protocol.md "Newer knowledge answers older"); the Hypothesis
machines of ``test_stateful_team.py`` found the bugs these rules fix.
"""

from __future__ import annotations

import msgspec

from _harness import Net
from collabtask.protocol import (
    PROTOCOL_VERSION,
    Alert,
    Envelope,
    NodeConfig,
    TaskAssigned,
    TaskReleased,
    TaskRequest,
    encode,
)
from collabtask.protocol._node import VERSION_SHIFT
from collabtask.protocol._wire import Complete, Solicitation, Status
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


def test_a_sender_behind_a_modification_is_told_the_new_version() -> None:
    net = team()
    gid = net.inject("op", "verify", FAR)
    net.run_until(3)
    old = net.nodes["op"].known_groups()[0]
    moved = (FAR[0] - 1500.0, FAR[1] + 800.0)
    net.call("op", lambda n, now: n.modify(gid, TaskRequest("verify", moved), now))
    net.run_until(10)
    assert {r.request.version for r in net.nodes["doug2"].known_groups()} == {1}
    # A node that missed the modification reports the old version.
    stale = Status(old, -1, 0.0)
    data = encode(Envelope(PROTOCOL_VERSION, "ghost", 1, net.now, stale))
    before = len(net.sent)
    for nid in ("doug2", "doug3", "doug4", "op"):
        net.nodes[nid].receive(data, net.now)
        net._pump(nid)
    net.run_until(net.now + 1.0)
    answers = [s for s in net.sent[before:] if s.kind == "Modify"]
    assert len(answers) == 1, [(s.sender, s.time) for s in answers]
    assert answers[0].body.request.version == 1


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
