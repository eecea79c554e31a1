"""The node's knowledge is in domain types; the wire form is only its encoding.

A group's tasks and constraints are converted from the wire once, where a
record enters, and back only where a record is built.  Re-sending what an
honest node sent must encode exactly as it came, so the round trip
``task_to_wire(task_from_wire(w)) == w`` must hold byte for byte for every wire
task an honest node produces (``w = task_to_wire(t)``), and so must the
signature that identifies a task across versions of a request.
"""

from __future__ import annotations

import msgspec
from hypothesis import given, settings
from hypothesis import strategies as hs

from _harness import Net
from collabtask.costs import Axis
from collabtask.protocol import GroupRecord, Status, WireConstraint, decode, encode
from collabtask.protocol._knowledge import _Group, _signature
from collabtask.protocol._wire import (
    WireAxis,
    WireRequest,
    WireTask,
    constraint_from_wire,
    constraint_to_wire,
    task_from_wire,
    task_to_wire,
)
from collabtask.tasks import (
    DistinctVehicles,
    ExecutableTask,
    HeadingSeparation,
    TaskLibrary,
    TimeOffset,
    TimeWindow,
)
from collabtask.vehicles import PAPER_TARGET, paper_vehicles

_names = hs.text(hs.characters(min_codepoint=33, max_codepoint=0x2FF), min_size=1, max_size=12)
# Whole numbers as floats and as ints, halves, and arbitrary finite floats.
_numbers = hs.one_of(
    hs.integers(-(10**6), 10**6),
    hs.integers(-(10**6), 10**6).map(float),
    hs.integers(-(10**6), 10**6).map(lambda v: v / 2),
    hs.floats(-1e7, 1e7, allow_nan=False, allow_infinity=False),
)
_positive = hs.one_of(
    hs.integers(1, 10**5), hs.floats(1e-3, 1e5, allow_nan=False, allow_infinity=False)
)
_axes = hs.builds(Axis, _names, _numbers, _positive, hs.integers(1, 50), hs.booleans())
_tasks = hs.builds(
    ExecutableTask,
    kind=_names,
    location=hs.tuples(_numbers, _numbers),
    axes=hs.lists(_axes, max_size=3).map(tuple),
    capabilities=hs.frozensets(_names, max_size=4),
    consumes=hs.dictionaries(_names, _numbers, max_size=3),
    priority=hs.integers(-(2**31), 2**31 - 1),
    t_peer=_positive,
    duration=hs.one_of(hs.just(0), _positive),
    name=hs.one_of(hs.just(""), _names),
)
_bytes = msgspec.msgpack.encode


def _as_received(w: WireTask) -> WireTask:
    """``w`` as a peer decodes it from a datagram (ints stay ints, floats floats)."""
    return msgspec.msgpack.decode(_bytes(w), type=WireTask)


def _check_round_trip(t: ExecutableTask) -> None:
    w = task_to_wire(t)
    received = _as_received(w)
    again = task_to_wire(task_from_wire(received))
    assert again == w
    assert _bytes(again) == _bytes(w)
    assert task_from_wire(received) == t
    assert _signature(task_from_wire(received)) == (w.kind, float(w.x), float(w.y), w.name)
    assert _signature(t) == _signature(task_from_wire(received))


@settings(max_examples=300, deadline=None)
@given(_tasks)
def test_generated_tasks_round_trip_byte_for_byte(t: ExecutableTask) -> None:
    _check_round_trip(t)


@settings(max_examples=60, deadline=None)
@given(
    hs.sampled_from(sorted(TaskLibrary.default().templates)),
    hs.tuples(_numbers, _numbers),
    hs.floats(0, 3600, allow_nan=False),
)
def test_template_tasks_and_constraints_round_trip(
    template: str, at: tuple[float, float], now: float
) -> None:
    dec = TaskLibrary.default().decompose(template, at, now=now)
    for t in dec.tasks:
        _check_round_trip(t)
    n = len(dec.tasks)
    for c in dec.constraints:
        wc = constraint_to_wire(c)
        received = msgspec.msgpack.decode(_bytes(wc), type=WireConstraint)
        back = constraint_from_wire(received, n)
        assert back == c
        assert _bytes(constraint_to_wire(back)) == _bytes(wc)


def test_every_constraint_kind_round_trips() -> None:
    for c in (
        TimeOffset(0, 1, 4.0, 6.5),
        HeadingSeparation(1, 0, 90.0),
        DistinctVehicles((0, 1, 2)),
        TimeWindow(2, 10.0, 1e9),
    ):
        wc = constraint_to_wire(c)
        assert constraint_from_wire(wc, 3) == c
        assert _bytes(constraint_to_wire(constraint_from_wire(wc, 3))) == _bytes(wc)


def _learn(g: _Group, tasks: tuple[WireTask, ...], constraints: tuple[WireConstraint, ...]) -> None:
    """What the merge does with a validated record's tasks and constraints."""
    n = len(tasks)
    domain = [task_from_wire(t) for t in tasks]
    g.learn(domain, tasks, [constraint_from_wire(c, n) for c in constraints], constraints)


def _group_record(tasks: tuple[WireTask, ...], constraints: tuple[WireConstraint, ...]) -> bytes:
    g = _Group("g1", WireRequest("three-phase", 0, 0))
    _learn(g, tasks, constraints)
    rec = g.record()
    assert isinstance(rec, GroupRecord)
    return _bytes(rec.tasks) + _bytes(rec.constraints)


def test_a_learnt_record_is_resent_as_it_came() -> None:
    dec = TaskLibrary.default().decompose("three-phase", (120.0, -40.5), now=3.0)
    tasks = tuple(task_to_wire(t) for t in dec.tasks)
    constraints = tuple(constraint_to_wire(c) for c in dec.constraints)
    assert _group_record(tasks, constraints) == _bytes(tasks) + _bytes(constraints)


def test_a_non_canonical_form_is_resent_verbatim_not_normalised() -> None:
    # A peer may send 5.0 for 5, capabilities out of order, a heading
    # separation with a stray upper bound: all decode, none is what
    # task_to_wire would write.  The node re-sends them as they came.
    odd = WireTask(
        "verify",
        5.0,
        -7,
        (WireAxis("time", 10.0, 5, 3, False),),
        capabilities=("z-cam", "a-ir"),
        consumes={"fuel": 2.0},
        t_peer=30.0,
    )
    stray = WireConstraint(1, (0, 0), 90, 12)
    canonical = task_to_wire(task_from_wire(odd))
    assert task_from_wire(canonical) == task_from_wire(odd)  # the same task ...
    assert canonical != odd  # ... in another form
    assert _bytes(constraint_to_wire(constraint_from_wire(stray, 1))) != _bytes(stray)
    assert _group_record((odd,), (stray,)) == _bytes((odd,)) + _bytes((stray,))


def test_a_changed_task_is_encoded_afresh() -> None:
    dec = TaskLibrary.default().decompose("relay", (0.0, 0.0), now=0.0)
    g = _Group("g1", WireRequest("relay", 0, 0))
    _learn(
        g,
        tuple(task_to_wire(t) for t in dec.tasks),
        tuple(constraint_to_wire(c) for c in dec.constraints),
    )
    moved = ExecutableTask(
        g.tasks[1].kind, (1.5, 2.0), g.tasks[1].axes, name=g.tasks[1].name, t_peer=12.0
    )
    g.tasks[1] = moved
    assert g.record().tasks[1] == task_to_wire(moved)
    assert g.record().tasks[0] == task_to_wire(dec.tasks[0])


def test_records_still_travel_in_one_datagram() -> None:
    from collabtask.protocol import PROTOCOL_VERSION, Envelope

    dec = TaskLibrary.default().decompose("multi-angle-inspection", (250.0, 75.0), now=0.0)
    g = _Group("g1", WireRequest("multi-angle-inspection", 250, 75))
    g.tasks, g.constraints = list(dec.tasks), tuple(dec.constraints)
    env = Envelope(PROTOCOL_VERSION, "v1", 1, 0.0, Status(g.record(), 0, 0.0))
    back = decode(encode(env))
    assert isinstance(back.body, Status)
    g2 = _Group("g1", back.body.record.request)
    _learn(g2, back.body.record.tasks, back.body.record.constraints)
    assert g2.tasks == list(dec.tasks)
    assert g2.constraints == tuple(dec.constraints)
    assert _bytes(g2.record()) == _bytes(back.body.record)


def _team_after_award() -> Net:
    net = Net()
    for vid, s in paper_vehicles().items():
        net.vehicle(vid, s.x, s.y, s.heading)
    net.console("op")
    net.inject("op", "three-phase", PAPER_TARGET)
    net.run_until(30.0)
    return net


def test_every_node_relays_the_leads_record_byte_for_byte() -> None:
    # Each node knows the group as domain types, converted from the records it
    # heard; the record each would send encodes exactly as the lead's does.
    net = _team_after_award()
    sent = [s.body for s in net.sent if s.kind == "Status" and isinstance(s.body, Status)]
    assert sent
    by_group = {s.record.group: s.record for s in sent}
    checked = 0
    for node in net.nodes.values():
        for gid, g in node._ctx.groups.items():
            if gid in by_group and g.slots and g.epoch == by_group[gid].epoch:
                assert _bytes(g.record().tasks) == _bytes(by_group[gid].tasks)
                assert _bytes(g.record().constraints) == _bytes(by_group[gid].constraints)
                checked += 1
    assert checked >= 3, checked
