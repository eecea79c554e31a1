"""A signature memo shared by authenticators checks each signature once, and changes no verdict."""

from __future__ import annotations

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey

from collabtask.protocol import Ed25519Authenticator, Identity, Roster, SignatureMemo

V1 = Identity.from_seed("v1", "memo")
V2 = Identity.from_seed("v2", "memo")
V3 = Identity.from_seed("v3", "memo")
ROSTER = Roster.of("memo", [V1, V2, V3])


class _CountingKey:
    """An Ed25519 public key that counts its checks."""

    def __init__(self, key: Ed25519PublicKey) -> None:
        self.key = key
        self.checks = 0

    def verify(self, tag: bytes, data: bytes) -> None:
        self.checks += 1
        self.key.verify(tag, data)


def test_receivers_sharing_a_memo_check_a_broadcast_once_and_each_applies_its_own_replay_window() -> (
    None
):
    memo = SignatureMemo()
    receivers = [Ed25519Authenticator(i, ROSTER, memo=memo) for i in (V2, V3)]
    raw = ROSTER.members["v1"]
    counting = _CountingKey(Ed25519PublicKey.from_public_bytes(raw))
    for r in receivers:
        r._keys[raw] = counting  # type: ignore[assignment]
    data = b"an envelope encoded with an empty auth field"
    tag = V1.private_key.sign(data)
    assert [r.verify("v1", 1, 0.0, data, tag, 0.0) for r in receivers] == [None, None]
    assert counting.checks == 1
    # The memo answers only the signature question: a second copy is still a replay.
    assert [r.verify("v1", 1, 0.0, data, tag, 0.1) for r in receivers] == ["replay", "replay"]


def test_a_memoised_tag_does_not_sign_another_message_or_another_key() -> None:
    memo = SignatureMemo()
    auth = Ed25519Authenticator(V2, ROSTER, memo=memo)
    data = b"genuine"
    tag = V1.private_key.sign(data)
    assert auth.verify("v1", 1, 0.0, data, tag, 0.0) is None
    assert auth.verify("v1", 2, 0.0, b"tampered", tag, 0.0) == "bad_signature"
    assert auth.verify("v3", 3, 0.0, data, tag, 0.0) == "bad_signature"  # v3's key
    assert auth.verify("v1", 4, 0.0, data, bytes(64), 0.0) == "bad_signature"


def test_the_memo_is_bounded_and_forgets_the_oldest_checks() -> None:
    memo = SignatureMemo(size=8)
    auth = Ed25519Authenticator(V2, ROSTER, memo=memo)
    for n in range(50):
        data = f"message {n}".encode()
        assert auth.verify("v1", n + 1, 0.0, data, V1.private_key.sign(data), 0.0) is None
        assert len(memo) <= 8
    with pytest.raises(ValueError, match="size"):
        SignatureMemo(size=1)
