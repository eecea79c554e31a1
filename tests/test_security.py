"""Ed25519 authentication: spoofed, tampered, replayed, stale and revoked messages are refused."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import msgspec
import pytest

from collabtask import cli
from collabtask.net import save_identity
from collabtask.protocol import (
    MAX_DATAGRAM,
    PROTOCOL_VERSION,
    SIGNATURE_BYTES,
    Bid,
    Ed25519Authenticator,
    Envelope,
    Identity,
    KeyFileError,
    Node,
    NodeConfig,
    Retract,
    Roster,
    RosterError,
    TaskRequest,
    decode,
    decode_key,
    encode,
    encode_key,
    load_identity,
    load_roster,
)
from collabtask.protocol._security import parse_roster
from collabtask.protocol._wire import WireCost

V1 = Identity.from_seed("v1", "test")
V2 = Identity.from_seed("v2", "test")
OP = Identity.from_seed("op1", "test")
ROSTER = Roster.of("alpha", [V1, V2, OP])


def _auth(ident: Identity, roster: Roster = ROSTER, **kw: float) -> Ed25519Authenticator:
    return Ed25519Authenticator(ident, roster, **kw)  # type: ignore[arg-type]


def _signed(ident: Identity, body: object, seq: int, sent_at: float, sender: str = "") -> bytes:
    env = Envelope(PROTOCOL_VERSION, sender or ident.node_id, seq, sent_at, body)  # type: ignore[arg-type]
    return encode(msgspec.structs.replace(env, auth=ident.private_key.sign(encode(env))))


def _receiver() -> Node:
    # These tests send hundreds of datagrams a second from one sender to exercise the
    # authenticator: no per-sender rate limit (that is tested in test_hostile.py).
    return Node("v2", NodeConfig(sender_rate=0), authenticator=_auth(V2))


def _offer_datagram(now: float = 0.0) -> bytes:
    op = Node("op1", authenticator=_auth(OP))
    op.inject(TaskRequest("verify", (100.0, 0.0)), now)
    (out,) = op.messages_to_send()
    return out.data


def test_genuine_signed_message_is_accepted() -> None:
    node = _receiver()
    node.receive(_offer_datagram(), 0.1)
    assert node.stats["recv.TaskOffer"] == 1
    assert not any(k.startswith("reject.") for k in node.stats)


def test_spoofed_sender_without_the_key_is_rejected_as_bad_signature() -> None:
    intruder = Identity.from_seed("v1", "not-the-team")  # claims v1, has its own key
    node = _receiver()
    node.receive(_signed(intruder, Retract("op1#0001.1"), 1, 0.0), 0.0)
    assert node.stats["reject.bad_signature"] == 1
    assert node.stats["recv.Retract"] == 0


def test_unsigned_message_is_rejected_when_authentication_is_on() -> None:
    env = Envelope(PROTOCOL_VERSION, "v1", 1, 0.0, Retract("op1#0001.1"))
    node = _receiver()
    node.receive(encode(env), 0.0)
    assert node.stats["reject.unsigned"] == 1


def test_sender_outside_the_roster_is_rejected_as_unknown_signer() -> None:
    stranger = Identity.from_seed("x9", "test")
    node = _receiver()
    node.receive(_signed(stranger, Retract("op1#0001.1"), 1, 0.0), 0.0)
    assert node.stats["reject.unknown_signer"] == 1


def test_tampered_message_is_rejected_as_bad_signature() -> None:
    data = _offer_datagram()
    env = decode(data)
    # Move the target 1 km: a well-formed datagram with the original tag.
    body = env.body
    moved = msgspec.structs.replace(
        body,
        request=msgspec.structs.replace(body.request, x=1100.0),  # type: ignore[union-attr]
    )
    tampered = encode(msgspec.structs.replace(env, body=moved))
    node = _receiver()
    node.receive(tampered, 0.0)
    assert node.stats["reject.bad_signature"] == 1
    assert node.stats["recv.TaskOffer"] == 0


def test_every_single_byte_flip_of_a_signed_message_is_refused() -> None:
    data = _offer_datagram()
    node = _receiver()
    for i in range(len(data)):
        flipped = bytearray(data)
        flipped[i] ^= 0x01
        node.receive(bytes(flipped), 0.0)
    assert node.stats["recv.TaskOffer"] == 0
    assert sum(v for k, v in node.stats.items() if k.startswith(("reject.", "drop."))) == len(data)


def test_replayed_message_is_rejected_and_counted() -> None:
    data = _offer_datagram()
    node = _receiver()
    node.receive(data, 0.0)
    node.receive(data, 0.5)
    node.receive(data, 1.0)
    assert node.stats["recv.TaskOffer"] == 1
    assert node.stats["reject.replay"] == 2


def test_message_outside_the_freshness_window_is_rejected_as_stale() -> None:
    node = Node("v2", authenticator=_auth(V2, window=10.0))
    node.receive(_offer_datagram(now=0.0), 10.5)
    assert node.stats["reject.stale"] == 1


def test_sequence_number_far_behind_within_one_incarnation_is_a_replay() -> None:
    a = _auth(V2, reorder=4)
    ok = [_signed(V1, Retract("g"), seq, 1.0 + seq * 0.01) for seq in (1, 2, 10)]
    for d in ok:
        env = decode(d)
        unsigned = encode(msgspec.structs.replace(env, auth=b""))
        assert a.verify("v1", env.seq, env.sent_at, unsigned, env.auth, 2.0) is None
    # seq 3, sent before seq 10 (a replay captured earlier but never delivered here).
    late = decode(_signed(V1, Retract("g"), 3, 1.0))
    unsigned = encode(msgspec.structs.replace(late, auth=b""))
    assert a.verify("v1", 3, 1.0, unsigned, late.auth, 2.0) == "replay"


def test_reordered_messages_within_the_window_are_each_accepted_once() -> None:
    node = _receiver()
    datagrams = [_signed(V1, Retract(f"g{seq}"), seq, 0.0) for seq in range(1, 6)]
    for d in reversed(datagrams):
        node.receive(d, 0.1)
    for d in datagrams:
        node.receive(d, 0.2)
    assert node.stats["recv.Retract"] == 5
    assert node.stats["reject.replay"] == 5


def test_restarted_sender_is_accepted_as_a_new_incarnation() -> None:
    node = _receiver()
    for seq in range(1, 400):
        node.receive(_signed(V1, Retract("g"), seq, seq * 0.01), seq * 0.01)
    # The vehicle reboots: its sequence numbers start again at 1, later in time.
    node.receive(_signed(V1, Retract("g"), 1, 5.0), 5.0)
    node.receive(_signed(V1, Retract("g"), 2, 5.1), 5.1)
    assert node.stats["recv.Retract"] == 401
    assert not any(k.startswith("reject.") for k in node.stats)


def test_revoked_key_is_rejected_even_with_a_valid_signature() -> None:
    node = Node("v2", authenticator=_auth(V2, ROSTER.revoke(OP.public_key)))
    node.receive(_offer_datagram(), 0.0)
    assert node.stats["reject.revoked"] == 1
    assert node.stats["recv.TaskOffer"] == 0


def test_signature_adds_exactly_its_64_bytes() -> None:
    env = Envelope(PROTOCOL_VERSION, "v1", 7, 3.0, Retract("op1#0001.1"))
    signed = _signed(V1, Retract("op1#0001.1"), 7, 3.0)
    assert len(signed) - len(encode(env)) == SIGNATURE_BYTES == _auth(V1).overhead


def test_signed_three_task_grid16_bid_on_the_papers_grid_fits_one_datagram() -> None:
    # Paper Section 3: 21 time x 8 heading samples x 2 bytes = 336 bytes per task.
    costs = tuple(WireCost(i, "grid16", bytes(range(256)) + bytes(80)) for i in range(3))
    body = Bid("op1#ffff.12", 2**31, 2**31, costs, 0, 1)
    env = Envelope(PROTOCOL_VERSION, "v10", 2**31, 1e6, body, "v3")
    signed = encode(msgspec.structs.replace(env, auth=bytes(SIGNATURE_BYTES)))
    assert len(signed) <= MAX_DATAGRAM


def test_key_file_round_trip_and_mode(tmp_path: Path) -> None:
    ident = Identity.generate("v7")
    path = tmp_path / "v7.key"
    save_identity(ident, path)
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    again = load_identity(path)
    assert again.node_id == "v7" and again.public_key == ident.public_key
    with pytest.raises(FileExistsError):
        save_identity(ident, path)


def test_key_parsing_accepts_base64_and_hex() -> None:
    raw = V1.public_key
    assert decode_key(encode_key(raw)) == raw == decode_key(raw.hex())
    with pytest.raises(ValueError, match="32-byte"):
        decode_key("abc")


def test_roster_round_trip_with_revocations(tmp_path: Path) -> None:
    roster = ROSTER.revoke(V2.public_key)
    path = tmp_path / "roster.toml"
    path.write_text(roster.to_toml())
    loaded = load_roster(path)
    assert loaded == roster


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ('team = ""', "team"),
        ('team = "a"\n[[member]]\nid = "v1"\npublic_key = "zz"', "member[0].public_key"),
        ('team = "a"\n[[member]]\npublic_key = "zz"', "member[0].id"),
        ('team = "a"\nrevoked = ["nope"]', "revoked[0]"),
        ('team = "a"\ncolour = 1', "colour"),
        ('team = "a"\n[[member]]\nid = "v1"\nkey = "x"', "member[0].key"),
        ("team = ", "not valid TOML"),
    ],
)
def test_bad_roster_names_file_and_field(tmp_path: Path, text: str, field: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(RosterError) as info:
        load_roster(path)
    assert str(path) in str(info.value) and field in str(info.value)


def test_duplicate_roster_member_is_an_error() -> None:
    key = encode_key(V1.public_key)
    member = {"id": "v1", "public_key": key}
    with pytest.raises(RosterError, match=r"member\[1\]\.id: duplicate"):
        parse_roster({"team": "a", "member": [member, member]})


def test_missing_key_file_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(KeyFileError, match="cannot read"):
        load_identity(tmp_path / "absent.key")


def test_keys_cli_gen_and_roster(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["keys", "gen", "--id", "v1", "--out", str(tmp_path)]) == 0
    assert cli.main(["keys", "gen", "--id", "v2", "--out", str(tmp_path)]) == 0
    public = capsys.readouterr().out.split()
    assert stat.S_IMODE(os.stat(tmp_path / "v1.key").st_mode) == 0o600
    out = tmp_path / "roster.toml"
    argv = ["keys", "roster", "--team", "alpha", str(tmp_path / "v1.pub"), str(tmp_path / "v2.key")]
    assert cli.main([*argv, "--revoke", str(tmp_path / "v2.pub"), "--out", str(out)]) == 0
    roster = load_roster(out)
    assert set(roster.members) == {"v1", "v2"}
    assert [encode_key(roster.members[k]) for k in ("v1", "v2")] == public
    assert roster.revoked == {roster.members["v2"]}


def test_keys_cli_errors_are_clean(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["keys", "gen", "--id", "v1", "--out", str(tmp_path)]) == 0
    assert cli.main(["keys", "gen", "--id", "v1", "--out", str(tmp_path)]) == 2
    assert "exists" in capsys.readouterr().err
    bad = tmp_path / "bad.pub"
    bad.write_text('id = "v3"\npublic_key = "short"\n')
    out = str(tmp_path / "r.toml")
    assert cli.main(["keys", "roster", "--team", "t", str(bad), "--out", out]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "public_key" in err
    assert (
        cli.main(["keys", "roster", "--team", "t", str(bad), "--revoke", "zz", "--out", out]) == 2
    )
