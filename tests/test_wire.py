"""The wire format: one table of messages run both ways, truncated and corrupted variants,
and a node counting every bad datagram by reason."""

from __future__ import annotations

import random

import msgspec
import pytest

from _harness import Net
from collabtask.costs import Axis, CostFunction, encode_cost
from collabtask.protocol import (
    MAX_DATAGRAM,
    PROTOCOL_VERSION,
    Award,
    AwardAck,
    Bid,
    BidAck,
    Challenge,
    ClaimLead,
    Complete,
    Envelope,
    GroupRecord,
    LeadAck,
    Modify,
    Node,
    Retract,
    Solicitation,
    Status,
    TaskOffer,
    Telemetry,
    WireError,
    decode,
    encode,
)
from collabtask.protocol._wire import (
    AwardItem,
    WireAxis,
    WireConstraint,
    WireCost,
    WireRequest,
    WireSlot,
    WireTask,
)
from collabtask.vehicles import PAPER_TARGET, paper_vehicles

AXES = (WireAxis("time", 0, 5, 21, False), WireAxis("heading", 0, 45, 8, True))
TASK = WireTask("verify", 3180, 2790, AXES, ("sensor",), {}, 2, 30, 0, "verify")
REQUEST = WireRequest("three-phase", 3180, 2790, {"priority": 2}, 0, "op")
RECORD = GroupRecord(
    group="op#1.1",
    request=REQUEST,
    epoch=0,
    lead="doug4",
    tasks=(TASK, TASK, TASK),
    constraints=(WireConstraint(0, (0, 1), 4, 6), WireConstraint(1, (0, 1), 90, 0)),
    slots=(WireSlot(0, 0, "doug4", {"time": 15, "heading": 180}),),
)
GRID = CostFunction(
    tuple(Axis(a.name, a.start, a.step, a.count, a.periodic) for a in AXES),
    [[float(t + h) for h in range(8)] for t in range(21)],
)
COST = WireCost(0, "grid16", encode_cost(GRID))

CASES = [
    TaskOffer("op#1.1", REQUEST),
    ClaimLead("op#1.1", 0, -1, None),
    ClaimLead("op#1.1", 1, 0, RECORD),
    LeadAck("op#1.1", "doug4"),
    Solicitation(RECORD, (0, 1, 2), 0, 1.0),
    Bid("op#1.1", 0, 0, (COST, COST, COST)),
    BidAck("op#1.1", 0, 0, 0),
    Award(RECORD, 0, (AwardItem(0, "doug4", {"time": 15, "heading": 180}, 29.4, 0),)),
    AwardAck("op#1.1", 0, 0, 0, True),
    Status(RECORD, 0, 15),
    Challenge(RECORD, 0),
    Challenge(RECORD, -1, claim=False),
    Complete("op#1.1", 0, 0, 0, "doug4", 15),
    Retract("op#1.1"),
    Modify("op#1.1", REQUEST),
    Telemetry("ucav", 1234.6, -50, 10, 180, 812.346, 1000, 1),
    Telemetry("ucav", 0, 0, 0, 0, None, None, 0, 70000, 3, "reject.unknown_signer"),
]


def _envelope(body: object) -> Envelope:
    return Envelope(PROTOCOL_VERSION, "doug2", 7, 12.5, body, "")  # type: ignore[arg-type]


@pytest.mark.parametrize("body", CASES, ids=lambda b: type(b).__name__)
def test_every_message_round_trips_and_fits_one_datagram(body: object) -> None:
    env = _envelope(body)
    data = encode(env)
    assert len(data) <= MAX_DATAGRAM
    assert decode(data) == env


@pytest.mark.parametrize("body", CASES, ids=lambda b: type(b).__name__)
def test_every_truncation_is_a_wire_error(body: object) -> None:
    data = encode(_envelope(body))
    for n in range(len(data)):
        with pytest.raises(WireError) as info:
            decode(data[:n])
        assert info.value.reason in {"malformed", "invalid"}


@pytest.mark.parametrize("body", CASES, ids=lambda b: type(b).__name__)
def test_corrupted_bytes_decode_or_raise_only_wire_error(body: object) -> None:
    data = bytearray(encode(_envelope(body)))
    rng = random.Random(len(data))
    reasons: set[str] = set()
    for _ in range(300):
        bad = bytearray(data)
        for _ in range(rng.randint(1, 4)):
            bad[rng.randrange(len(bad))] = rng.randrange(256)
        try:
            decode(bytes(bad))  # any exception but WireError fails the test
        except WireError as exc:
            reasons.add(exc.reason)
    assert reasons and reasons <= {"malformed", "invalid", "version", "oversize"}


def test_the_papers_grid_encodes_in_336_bytes() -> None:
    assert len(COST.data) == 21 * 8 * 2 == 336


def test_wrong_version_oversize_and_garbage_are_refused_with_reasons() -> None:
    env = msgspec.structs.replace(_envelope(Retract("g")), version=99)
    with pytest.raises(WireError, match="version"):
        decode(encode(env))
    with pytest.raises(WireError) as info:
        decode(b"\x00" * (MAX_DATAGRAM + 1))
    assert info.value.reason == "oversize"
    with pytest.raises(WireError) as info:
        decode(b"\xc1")
    assert info.value.reason == "malformed"


def test_encoding_refuses_a_message_over_one_datagram() -> None:
    big = Bid("g", 0, 0, tuple(WireCost(i, "grid16", b"x" * 336) for i in range(4)))
    with pytest.raises(ValueError, match="over 1200"):
        encode(_envelope(big))


def _traffic() -> list[bytes]:
    """Real datagrams of a three-phase mission, to mutate."""
    net = Net()
    for vid, s in paper_vehicles().items():
        net.vehicle(vid, s.x, s.y, s.heading)
    net.console("op")
    net.inject("op", "three-phase", PAPER_TARGET)
    net.run_until(40)
    return [encode(_envelope(s.body)) for s in net.sent]


def test_ten_thousand_mutated_datagrams_are_each_counted_and_none_escapes() -> None:
    corpus = _traffic()
    rng = random.Random(2003)
    node = Node("doug2")
    n = 10_000
    for i in range(n):
        data = bytearray(rng.choice(corpus))
        op = rng.randrange(4)
        if op == 0:
            data = data[: rng.randrange(len(data))]
        elif op == 1:
            for _ in range(rng.randint(1, 8)):
                data[rng.randrange(len(data))] = rng.randrange(256)
        elif op == 2:
            pos = rng.randrange(len(data))
            data[pos:pos] = rng.randbytes(rng.randint(1, 16))
        else:
            data = bytearray(rng.randbytes(rng.randint(0, 64)))
        node.receive(bytes(data), 10.0 + i * 0.01)
        if i % 100 == 0:
            node.handle_timer(10.0 + i * 0.01)
            node.messages_to_send()
    counted = sum(
        v for k, v in node.stats.items() if k.startswith(("drop.", "reject.", "ignored.", "recv."))
    )
    assert counted == n
    reasons = {k for k in node.stats if k.startswith("drop.")}
    assert {"drop.malformed", "drop.invalid"} <= reasons
    # Everything refused was refused by a named check, not by tripping over it.
    assert node.stats["drop.semantic"] == 0
