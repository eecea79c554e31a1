"""Ed25519 message authentication: identities, team rosters and the node's authenticator.

Theory of operation
-------------------
The paper's team talks over broadcast UDP (Section 2), where anyone with a
radio can transmit.  Every node therefore holds its own Ed25519 *identity*
key, and the team shares a *roster*: the members' ids with their public keys,
plus a list of revoked keys.  :class:`Ed25519Authenticator` fills the node's
:class:`~collabtask.protocol.Authenticator` seam: the node signs the envelope
encoded with an empty ``auth`` field and puts the 64-byte signature in it; a
receiver re-encodes the decoded envelope the same way and checks, in order:

1. the sender is a roster member (``unknown_signer``);
2. the member's key is not revoked (``revoked``);
3. the tag is a valid signature by that key over the whole envelope --
   sender, sequence number, send time, body, addressee (``unsigned`` if the
   tag is empty, ``bad_signature`` otherwise: forgeries and any alteration in
   transit land here);
4. the send time is within ``window`` seconds of the receiver's clock
   (``stale``: old captured traffic, or a badly skewed clock);
5. the (sequence number, send time) pair has not been accepted before, and
   the sequence number is not far behind the highest seen from that sender
   within one incarnation (``replay``).

Replay state is updated only after the signature checks, so a forger cannot
poison it.  Per sender it keeps the highest sequence number and its send time,
plus every accepted (seq, sent_at) pair still inside the freshness window, so
memory is bounded by rate x window (and by ``max_tracked``).  Sequence numbers
must increase; a reordering radio may deliver up to ``reorder`` of them late,
which are accepted once each (the sliding window of DTLS, RFC 6347 Section
4.1.2.6).  A node that restarts starts its sequence numbers again at 1 (the
node's counter lives in memory): a sequence number far *behind* the highest
seen but with a send time *later* than that highest one's can only come from
a genuine new incarnation (a replayer cannot produce a new send time without
the key), so it starts a new incarnation instead of being rejected.

Wire cost: the signature adds exactly 64 bytes to every datagram (the empty
``auth`` field already costs its 2-byte MessagePack ``bin 8`` header).
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import heapq
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from cryptography.hazmat.primitives.asymmetric.ed25519 import (
    Ed25519PrivateKey,
    Ed25519PublicKey,
)
from cryptography.hazmat.primitives.serialization import Encoding, PublicFormat
from nacl.bindings import crypto_sign_open
from nacl.exceptions import CryptoError

from collabtask._compat import tomllib

__all__ = [
    "SIGNATURE_BYTES",
    "Ed25519Authenticator",
    "Identity",
    "KeyFileError",
    "Roster",
    "RosterError",
    "SignatureMemo",
    "decode_key",
    "encode_key",
    "load_identity",
    "load_public_key_file",
    "load_roster",
]

SIGNATURE_BYTES = 64
"""An Ed25519 signature; also what a signed datagram grows by."""

_KEY_BYTES = 32


class RosterError(ValueError):
    """A roster file or its content is malformed; the message names the file and field."""


class KeyFileError(ValueError):
    """A key file is missing or malformed; the message names the file and field."""


def encode_key(raw: bytes) -> str:
    """A 32-byte key as standard base64 (44 characters), the roster's spelling."""
    return base64.b64encode(raw).decode("ascii")


def decode_key(text: str) -> bytes:
    """A 32-byte key from base64 (44 characters) or hex (64 digits); ``ValueError`` otherwise."""
    text = text.strip()
    try:
        if len(text) == 2 * _KEY_BYTES:
            raw = bytes.fromhex(text)
        else:
            raw = base64.b64decode(text, validate=True)
    except (ValueError, binascii.Error):
        raise ValueError("expected a 32-byte key in base64 or hex") from None
    if len(raw) != _KEY_BYTES:
        raise ValueError(f"expected a 32-byte key in base64 or hex, got {len(raw)} bytes")
    return raw


def _public_bytes(key: Ed25519PublicKey) -> bytes:
    return key.public_bytes(Encoding.Raw, PublicFormat.Raw)


@dataclass(frozen=True)
class Identity:
    """One node's id and its Ed25519 private key."""

    node_id: str
    private_key: Ed25519PrivateKey = field(repr=False)

    @classmethod
    def generate(cls, node_id: str) -> Identity:
        """A fresh random identity (from the operating system's CSPRNG)."""
        return cls(node_id, Ed25519PrivateKey.generate())

    @classmethod
    def from_seed(cls, node_id: str, seed: bytes | str) -> Identity:
        """A deterministic identity (simulations only: anyone who knows the seed has the key)."""
        material = seed.encode() if isinstance(seed, str) else seed
        secret = hashlib.sha256(b"collabtask-identity\0" + material + b"\0" + node_id.encode())
        return cls(node_id, Ed25519PrivateKey.from_private_bytes(secret.digest()))

    @property
    def public_key(self) -> bytes:
        """The raw 32-byte public key."""
        return _public_bytes(self.private_key.public_key())

    def private_bytes(self) -> bytes:
        """The raw 32-byte private key (handle with care)."""
        return self.private_key.private_bytes_raw()

    def to_toml(self) -> str:
        """The private key file's content (see docs/security.md)."""
        return (
            "# collabtask identity key: keep secret (mode 0600)\n"
            f'id = "{_toml_escape(self.node_id)}"\n'
            f'private_key = "{encode_key(self.private_bytes())}"\n'
            f'public_key = "{encode_key(self.public_key)}"\n'
        )


def _toml_escape(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')


def _read_toml(path: Path, error: type[ValueError]) -> dict[str, object]:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise error(f"{path}: not UTF-8 text") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML: {exc}") from None


def _node_id(source: str, where: str, value: object, error: type[ValueError]) -> str:
    if not isinstance(value, str) or not 1 <= len(value) <= 64:
        raise error(f"{source}: {where}: expected a node id of 1..64 characters, got {value!r}")
    return value


def _key_field(source: str, where: str, value: object, error: type[ValueError]) -> bytes:
    if not isinstance(value, str):
        raise error(f"{source}: {where}: expected a key string (base64 or hex), got {value!r}")
    try:
        return decode_key(value)
    except ValueError as exc:
        raise error(f"{source}: {where}: {exc}") from None


def load_identity(path: str | Path) -> Identity:
    """Read a private key file written by ``collabtask keys gen`` (:func:`collabtask.net.save_identity`)."""
    p = Path(path)
    data = _read_toml(p, KeyFileError)
    src = str(p)
    node_id = _node_id(src, "id", data.get("id"), KeyFileError)
    if "private_key" not in data:
        raise KeyFileError(f"{src}: private_key: missing (is this a public key file?)")
    raw = _key_field(src, "private_key", data["private_key"], KeyFileError)
    ident = Identity(node_id, Ed25519PrivateKey.from_private_bytes(raw))
    if "public_key" in data:
        stated = _key_field(src, "public_key", data["public_key"], KeyFileError)
        if stated != ident.public_key:
            raise KeyFileError(f"{src}: public_key: does not match private_key")
    return ident


def load_public_key_file(path: str | Path) -> tuple[str, bytes]:
    """``(id, public key)`` from a key file (private or public: only those two fields are read)."""
    p = Path(path)
    data = _read_toml(p, KeyFileError)
    src = str(p)
    node_id = _node_id(src, "id", data.get("id"), KeyFileError)
    if "public_key" in data:
        return node_id, _key_field(src, "public_key", data["public_key"], KeyFileError)
    if "private_key" in data:
        return node_id, load_identity(p).public_key
    raise KeyFileError(f"{src}: public_key: missing")


@dataclass(frozen=True)
class Roster:
    """A team: member ids with their public keys, and revoked keys.

    A revoked key is refused even if a member entry still lists it, so an
    operator revokes a compromised vehicle by adding one line and
    redistributing the file.
    """

    team: str
    members: Mapping[str, bytes]
    revoked: frozenset[bytes] = frozenset()

    def __post_init__(self) -> None:
        for node_id, key in self.members.items():
            if len(key) != _KEY_BYTES:
                raise RosterError(f"member {node_id!r}: public key must be 32 bytes")

    @classmethod
    def of(cls, team: str, identities: Iterable[Identity], revoked: Iterable[bytes] = ()) -> Roster:
        """The roster of some identities (tests, simulations)."""
        return cls(team, {i.node_id: i.public_key for i in identities}, frozenset(revoked))

    def revoke(self, *keys: bytes) -> Roster:
        """This roster with ``keys`` added to the revoked list."""
        return Roster(self.team, self.members, self.revoked | frozenset(keys))

    def to_toml(self) -> str:
        """The roster file's content (the format of docs/security.md)."""
        lines = [
            "# collabtask team roster (public keys only; safe to distribute)",
            f'team = "{_toml_escape(self.team)}"',
            "revoked = [" + ", ".join(f'"{encode_key(k)}"' for k in sorted(self.revoked)) + "]",
        ]
        for node_id in sorted(self.members):
            lines += [
                "",
                "[[member]]",
                f'id = "{_toml_escape(node_id)}"',
                f'public_key = "{encode_key(self.members[node_id])}"',
            ]
        return "\n".join(lines) + "\n"


def load_roster(path: str | Path) -> Roster:
    """Read a roster file; :class:`RosterError` names the file and the field on bad input."""
    p = Path(path)
    return parse_roster(_read_toml(p, RosterError), source=str(p))


def parse_roster(data: Mapping[str, object], *, source: str = "<roster>") -> Roster:
    """A roster from parsed TOML (see :func:`load_roster`)."""
    known = {"team", "member", "revoked"}
    for key in data:
        if key not in known:
            raise RosterError(f"{source}: {key}: unknown field (known: member, revoked, team)")
    team = data.get("team")
    if not isinstance(team, str) or not team:
        raise RosterError(f"{source}: team: expected a non-empty string, got {team!r}")
    raw_members = data.get("member", [])
    if not isinstance(raw_members, list):
        raise RosterError(f"{source}: member: expected [[member]] tables")
    members: dict[str, bytes] = {}
    for i, entry in enumerate(raw_members):
        where = f"member[{i}]"
        if not isinstance(entry, dict):
            raise RosterError(f"{source}: {where}: expected a table with id and public_key")
        for key in entry:
            if key not in ("id", "public_key"):
                raise RosterError(f"{source}: {where}.{key}: unknown field (known: id, public_key)")
        node_id = _node_id(source, f"{where}.id", entry.get("id"), RosterError)
        if node_id in members:
            raise RosterError(f"{source}: {where}.id: duplicate member {node_id!r}")
        members[node_id] = _key_field(
            source, f"{where}.public_key", entry.get("public_key"), RosterError
        )
    raw_revoked = data.get("revoked", [])
    if not isinstance(raw_revoked, list):
        raise RosterError(f"{source}: revoked: expected a list of public keys")
    revoked = frozenset(
        _key_field(source, f"revoked[{i}]", k, RosterError) for i, k in enumerate(raw_revoked)
    )
    return Roster(team, members, revoked)


# --------------------------------------------------------------------------- authenticator


class SignatureMemo:
    """Signature checks already made, shared by the authenticators of one process.

    Whether a tag is a valid Ed25519 signature of an envelope by a key is a pure
    function of the three; the freshness and replay checks that follow are not,
    and stay with each node.  The simulator runs a whole team in one process, so
    a broadcast would otherwise be checked once per receiver: with a memo it is
    checked once.  Bounded: past ``size`` entries the oldest half is forgotten
    (a forgotten check is simply made again).
    """

    __slots__ = ("_seen", "size")

    def __init__(self, size: int = 4096) -> None:
        if size < 2:
            raise ValueError(f"size must be >= 2, got {size}")
        self.size = size
        self._seen: dict[tuple[bytes, bytes, bytes], bool] = {}

    def __len__(self) -> int:
        return len(self._seen)

    def check(self, raw: bytes, tag: bytes, unsigned: bytes) -> bool:
        """Whether ``tag`` signs ``unsigned`` under the public key ``raw``."""
        entry = (raw, tag, unsigned)
        ok = self._seen.get(entry)
        if ok is None:
            ok = _valid(raw, tag, unsigned)
            seen = self._seen
            if len(seen) >= self.size:
                for old in list(seen)[: self.size // 2]:
                    del seen[old]
            seen[entry] = ok
        return ok


def _valid(raw: bytes, tag: bytes, unsigned: bytes) -> bool:
    """Whether ``tag`` is an Ed25519 signature of ``unsigned`` by the public key ``raw``.

    Checked by libsodium (PyNaCl): twice as fast as OpenSSL's check through
    ``cryptography`` on these machines (47 against 96-101 us of CPU a call), and
    a signature check is most of what a signed datagram costs a node.  Keys are
    made, stored and used to sign with ``cryptography``; both follow RFC 8032,
    libsodium rejecting non-canonical encodings and small-order keys outright.
    """
    try:
        crypto_sign_open(tag + unsigned, raw)
    except (CryptoError, ValueError, TypeError):
        return False
    return True


class _PeerWindow:
    """Replay state for one sender (see the module docstring, step 5)."""

    __slots__ = ("expiry", "highest", "highest_at", "seen")

    def __init__(self) -> None:
        self.highest = 0
        self.highest_at = -float("inf")
        self.seen: set[tuple[int, float]] = set()
        self.expiry: list[tuple[float, int]] = []


class Ed25519Authenticator:
    """The node's :class:`~collabtask.protocol.Authenticator` for Ed25519 and a roster.

    ``window`` is the freshness window (seconds either side of the receiver's
    clock); ``reorder`` how many sequence numbers behind the highest seen are
    still accepted (once each) from a radio that reorders; ``max_tracked``
    bounds the remembered (seq, sent_at) pairs per sender; ``memo``, shared by
    the authenticators of one process, makes each signature check once.
    """

    overhead = SIGNATURE_BYTES

    def __init__(
        self,
        identity: Identity,
        roster: Roster,
        *,
        window: float = 30.0,
        reorder: int = 64,
        max_tracked: int = 8192,
        memo: SignatureMemo | None = None,
    ) -> None:
        if not window > 0:
            raise ValueError(f"window must be > 0 seconds, got {window}")
        if reorder < 0 or max_tracked < 1:
            raise ValueError("reorder must be >= 0 and max_tracked >= 1")
        self.identity = identity
        self.roster = roster
        self.window = float(window)
        self.reorder = int(reorder)
        self.max_tracked = int(max_tracked)
        self.memo = memo
        self._peers: dict[str, _PeerWindow] = {}

    def sign(self, unsigned: bytes) -> bytes:
        """The 64-byte Ed25519 signature of the envelope encoded with an empty ``auth``."""
        return self.identity.private_key.sign(unsigned)

    def verify(
        self, sender: str, seq: int, sent_at: float, unsigned: bytes, tag: bytes, now: float
    ) -> str | None:
        """``None`` if authentic, fresh and new; else the reason (module docstring, steps 1-5)."""
        raw = self.roster.members.get(sender)
        if raw is None:
            return "unknown_signer"
        if raw in self.roster.revoked:
            return "revoked"
        if not tag:
            return "unsigned"
        if len(tag) != SIGNATURE_BYTES:
            return "bad_signature"
        memo = self.memo
        if not (_valid(raw, tag, unsigned) if memo is None else memo.check(raw, tag, unsigned)):
            return "bad_signature"
        if not abs(now - sent_at) <= self.window:
            return "stale"
        return self._check_replay(sender, seq, sent_at, now)

    def _check_replay(self, sender: str, seq: int, sent_at: float, now: float) -> str | None:
        w = self._peers.get(sender)
        if w is None:
            w = self._peers[sender] = _PeerWindow()
        horizon = now - self.window
        while w.expiry and (w.expiry[0][0] < horizon or len(w.expiry) > self.max_tracked):
            at, s = heapq.heappop(w.expiry)
            w.seen.discard((s, at))
        pair = (seq, sent_at)
        if pair in w.seen:
            return "replay"
        if seq > w.highest:
            w.highest, w.highest_at = seq, sent_at
        elif seq + self.reorder < w.highest:
            if sent_at <= w.highest_at:
                return "replay"
            # Far behind in sequence but later in time: the sender restarted.
            w.highest, w.highest_at = seq, sent_at
        w.seen.add(pair)
        heapq.heappush(w.expiry, (sent_at, seq))
        return None
