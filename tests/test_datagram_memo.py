"""A datagram memo decodes each datagram once for every node that shares it, and changes nothing."""

from __future__ import annotations

import msgspec
import pytest

from collabtask.bench.sim import bench_scenario
from collabtask.protocol import (
    PROTOCOL_VERSION,
    DatagramMemo,
    Envelope,
    Node,
    Retract,
    WireError,
    encode,
)
from collabtask.sim import Simulation, run


def _datagram(seq: int) -> bytes:
    return encode(Envelope(PROTOCOL_VERSION, "v1", seq, 0.0, Retract(f"g{seq}")))


def test_a_datagram_is_decoded_once_and_every_receiver_gets_the_same_frozen_envelope() -> None:
    memo = DatagramMemo()
    data = _datagram(1)
    first = memo.decode(data)
    assert memo.decode(bytes(data)) is first  # equal bytes, another object: still one decode
    assert memo.unsigned(data, first) is memo.unsigned(data, first)
    with pytest.raises(AttributeError):
        first.seq = 2  # type: ignore[misc]
    assert len(memo) == 1


def test_malformed_datagrams_are_refused_at_every_receiver_and_not_kept() -> None:
    memo = DatagramMemo()
    for _ in range(3):
        with pytest.raises(WireError):
            memo.decode(b"\x95garbage")
    assert len(memo) == 0
    nodes = [Node(f"v{i}", memo=memo) for i in (2, 3, 4)]
    for n in nodes:
        n.receive(b"\x95garbage", 0.0)
        n.receive(_datagram(7), 0.0)
    assert all(n.stats["drop.invalid"] == 1 for n in nodes)
    assert [n.stats["recv.Retract"] for n in nodes] == [1, 1, 1]


def test_the_memo_is_bounded() -> None:
    memo = DatagramMemo(size=8)
    for seq in range(1, 100):
        memo.decode(_datagram(seq))
        assert len(memo) <= 8
    with pytest.raises(ValueError, match="size"):
        DatagramMemo(size=1)


def test_a_simulation_decoding_through_the_memo_reports_what_decoding_per_node_does() -> None:
    scenario = bench_scenario(30, 60.0)
    shared = run(scenario, 3)
    alone = Simulation(scenario, 3, node_factory=Node).run()  # each node decodes its own
    a, b = msgspec.to_builtins(shared), msgspec.to_builtins(alone)
    a.pop("wall_time"), b.pop("wall_time")
    assert a == b
