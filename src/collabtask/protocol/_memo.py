"""Datagrams decoded once for every node of one process that receives them.

Theory of operation
-------------------
A broadcast reaches every node, and each node decodes it (msgspec, typed:
decoding is validation) and, in an authenticated team, re-encodes it with an
empty ``auth`` field to check the signature.  Both are pure functions of the
bytes.  The simulator runs a whole team in one process, so a broadcast to
``V`` nodes would be decoded ``V`` times; a :class:`DatagramMemo` shared by
the nodes (``Node(..., memo=...)``) decodes it once.

Sharing the decoded envelope is safe because wire structs are frozen and the
roles copy what they keep out of a message (``dict(ws.values)``: domain types
inside, wire types at the edge), so no node can change what another reads.
Only successful decodes are kept: a malformed datagram raises its
:class:`~._wire.WireError` at every receiver, as it would without the memo.
Bounded: past ``size`` datagrams the oldest half is forgotten (a forgotten
datagram is simply decoded again).
"""

from __future__ import annotations

import msgspec

from ._wire import Envelope, decode

__all__ = ["DatagramMemo"]


class DatagramMemo:
    """Decoded envelopes (and their unsigned encodings) by datagram, for nodes sharing a process."""

    __slots__ = ("_seen", "size")

    def __init__(self, size: int = 4096) -> None:
        if size < 2:
            raise ValueError(f"size must be >= 2, got {size}")
        self.size = size
        self._seen: dict[bytes, list[object]] = {}

    def __len__(self) -> int:
        return len(self._seen)

    def decode(self, data: bytes) -> Envelope:
        """``decode(data)``, once per datagram (raises :class:`~._wire.WireError` likewise)."""
        hit = self._seen.get(data)
        if hit is not None:
            env = hit[0]
            assert isinstance(env, Envelope)
            return env
        env = decode(data)
        seen = self._seen
        if len(seen) >= self.size:
            for old in list(seen)[: self.size // 2]:
                del seen[old]
        seen[data] = [env, None]
        return env

    def unsigned(self, data: bytes, env: Envelope) -> bytes:
        """The envelope of ``data`` encoded with an empty ``auth``: what its signature signs."""
        hit = self._seen.get(data)
        if hit is not None and hit[0] is env and isinstance(hit[1], bytes):
            return hit[1]
        raw = unsigned_encoding(env)
        if hit is not None and hit[0] is env:
            hit[1] = raw
        return raw


def unsigned_encoding(env: Envelope) -> bytes:
    """``env`` encoded with an empty ``auth`` field (no size check: what was signed, exactly)."""
    return msgspec.msgpack.encode(msgspec.structs.replace(env, auth=b""))
