"""A signature memo shared by authenticators checks each signature once, and changes no verdict."""

from __future__ import annotations

import pytest

from collabtask.protocol import Ed25519Authenticator, Identity, Roster, SignatureMemo, _security

V1 = Identity.from_seed("v1", "memo")
V2 = Identity.from_seed("v2", "memo")
V3 = Identity.from_seed("v3", "memo")
ROSTER = Roster.of("memo", [V1, V2, V3])


def test_receivers_sharing_a_memo_check_a_broadcast_once_and_each_applies_its_own_replay_window(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    checks: list[bytes] = []
    valid = _security._valid

    def counting(raw: bytes, tag: bytes, unsigned: bytes) -> bool:
        checks.append(raw)
        return valid(raw, tag, unsigned)

    monkeypatch.setattr(_security, "_valid", counting)
    memo = SignatureMemo()
    receivers = [Ed25519Authenticator(i, ROSTER, memo=memo) for i in (V2, V3)]
    data = b"an envelope encoded with an empty auth field"
    tag = V1.private_key.sign(data)
    assert [r.verify("v1", 1, 0.0, data, tag, 0.0) for r in receivers] == [None, None]
    assert checks == [ROSTER.members["v1"]]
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


def test_a_signature_made_with_cryptography_passes_libsodiums_check_and_no_flipped_bit_does() -> (
    None
):
    data = b"an envelope encoded with an empty auth field"
    tag = V1.private_key.sign(data)
    raw = ROSTER.members["v1"]
    assert _security._valid(raw, tag, data)
    for bit in range(len(tag) * 8):
        flipped = bytearray(tag)
        flipped[bit // 8] ^= 1 << (bit % 8)
        assert not _security._valid(raw, bytes(flipped), data), bit
    assert not _security._valid(raw, tag, data + b"!")
    assert not _security._valid(ROSTER.members["v2"], tag, data)
    assert not _security._valid(raw[:31], tag, data)  # a malformed key is no crash
