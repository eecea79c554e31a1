"""A node never crashes on any input: mutated datagrams of every message type (fast, in-suite).

The long coverage-guided campaigns live in ``fuzz/`` (``python3 fuzz/run.py``).
"""

from __future__ import annotations

import contextlib
import random

import msgspec
import pytest

from collabtask.protocol import (
    Ed25519Authenticator,
    Identity,
    Node,
    Roster,
    WireError,
    decode,
    encode,
)
from collabtask.sim._hostile import capture_corpus, mutate

_CORPUS, _NODES = capture_corpus()
_KINDS = sorted(_CORPUS)
_PER_KIND = 1000


def _fresh_node() -> Node:
    """The lead-and-assignee ``v1`` of a new capture run (nodes do not deep-copy)."""
    return capture_corpus()[1]["v1"]


def test_corpus_has_every_message_type() -> None:
    assert set(_KINDS) >= {
        "Award", "AwardAck", "Bid", "BidAck", "Challenge", "ClaimLead", "Complete",
        "LeadAck", "Modify", "Retract", "Solicitation", "Status", "TaskOffer",
    }  # fmt: skip


def test_fuzz_target_node_is_in_a_realistic_state() -> None:
    node = _NODES["v1"]
    assert node.known_groups() and node.assigned() and node.stats["sent.Solicitation"] > 0


def test_decode_raises_only_wire_error_on_mutated_datagrams() -> None:
    rng = random.Random(7)
    for kind in _KINDS:
        for _ in range(_PER_KIND):
            data = mutate(rng.choice(_CORPUS[kind]), rng)
            with contextlib.suppress(WireError):
                decode(data)


@pytest.mark.parametrize("kind", _KINDS)
def test_receive_never_raises_on_mutated_datagrams(kind: str) -> None:
    rng = random.Random(f"receive:{kind}")
    node = _fresh_node()
    now = 20.0
    for i in range(_PER_KIND):
        node.receive(mutate(rng.choice(_CORPUS[kind]), rng), now)
        node.messages_to_send()
        while node.next_event() is not None:
            pass
        if i % 50 == 0:
            now += 0.5
            node.handle_timer(now)
    refused = sum(v for k, v in node.stats.items() if k.startswith(("drop.", "reject.")))
    assert refused > 0
    # Every refusal comes from a named check (bad_record, invalid ...), none from
    # tripping over nonsense that slipped through.
    assert node.stats["drop.semantic"] == 0
    assert sum(node.stats[k] for k in node.stats if k.startswith("recv.")) > 0


def _insider_resigned(data: bytes, key: Identity, seq: int, now: float) -> bytes | None:
    try:
        env = decode(data)
        env = msgspec.structs.replace(env, sender=key.node_id, seq=seq, sent_at=now, auth=b"")
        unsigned = encode(env)
    except (WireError, ValueError):
        return None
    return encode(msgspec.structs.replace(env, auth=key.private_key.sign(unsigned)))


def test_authenticated_receive_never_raises_on_insider_mutations() -> None:
    me, insider = Identity.from_seed("v1", "fuzz"), Identity.from_seed("v2", "fuzz")
    roster = Roster.of("t", [me, insider])
    node = _fresh_node()
    node.authenticator = Ed25519Authenticator(me, roster)
    rng = random.Random(3)
    seq = 0
    for kind in _KINDS:
        for _ in range(200):
            seq += 1
            data = _insider_resigned(mutate(rng.choice(_CORPUS[kind]), rng), insider, seq, 20.0)
            node.receive(data if data is not None else b"\x00", 20.0)
    assert node.stats["recv.Status"] + node.stats["recv.Bid"] + node.stats["recv.Retract"] > 0
    assert not any(k.startswith("reject.") and k != "reject.replay" for k in node.stats)


def test_authenticated_receive_survives_datagrams_that_re_encode_larger() -> None:
    # Trailing default fields omitted and float32 numbers are valid MessagePack that
    # msgspec accepts, but re-encoding them canonically (to check the tag) can exceed
    # MAX_DATAGRAM.  Node.receive must drop such a datagram, not raise.
    import struct

    def pk(x: object) -> bytes:
        return msgspec.msgpack.encode(x)

    items = [pk(f"k{i}") + b"\xca" + struct.pack(">f", 1.0) for i in range(100)]
    params = b"\xde" + struct.pack(">H", len(items)) + b"".join(items)
    request = b"\x96" + pk("verify") + pk(0.0) + pk(0.0) + params + pk(0) + pk("op1")
    body = b"\x93" + pk(13) + pk("g") + request
    data = b"\x95" + pk(1) + pk("v2") + pk(1) + pk(0.0) + body
    me = Identity.from_seed("v1", "fuzz")
    node = Node("v1", authenticator=Ed25519Authenticator(me, Roster.of("t", [me])))
    node.receive(data, 0.0)  # must not raise
    assert node.stats["recv.Modify"] == 0
    assert sum(v for k, v in node.stats.items() if k.startswith("reject.")) == 1
