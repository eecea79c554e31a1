"""The node's seam for message authentication (filled by the security layer).

A node given an :class:`Authenticator` signs every envelope it sends and
verifies every envelope it receives before looking at its body.  The tag
covers the envelope encoded with an empty ``auth`` field; msgspec's encoding
is deterministic, so the receiver re-encodes the decoded envelope the same way
to check it.  Without an authenticator the ``auth`` field stays empty and
nothing is checked: that is an explicit choice of whoever builds the node
(``collabtask`` commands say so when they make it), never a silent default
of a deployment.
"""

from __future__ import annotations

from typing import Protocol

__all__ = ["Authenticator"]


class Authenticator(Protocol):
    """Signs outgoing and verifies incoming envelopes for one node."""

    @property
    def overhead(self) -> int:
        """Bytes the tag adds to every datagram."""
        ...

    def sign(self, unsigned: bytes) -> bytes:
        """The tag for an envelope encoded with an empty ``auth`` field."""
        ...

    def verify(
        self, sender: str, seq: int, sent_at: float, unsigned: bytes, tag: bytes, now: float
    ) -> str | None:
        """``None`` if the envelope is authentic and fresh, else a short reason for the counters
        (``unknown_signer``, ``bad_signature``, ``replay``, ``stale``, ``revoked`` ...)."""
        ...
