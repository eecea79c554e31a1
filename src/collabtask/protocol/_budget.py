"""How big a bid may be: one datagram's budget for cost functions (docs/protocol.md, "Large bids")."""

from __future__ import annotations

import math
from collections.abc import Sequence

from collabtask.costs import encoded_size
from collabtask.tasks import (
    ExecutableTask,
    GridSpec,
    TaskLibrary,
)

from ._wire import (
    MAX_DATAGRAM,
    PROTOCOL_VERSION,
    Bid,
    Envelope,
    encode,
)

BID_FALLBACK: tuple[str, ...] = ("pwl16", "grid8")
"""Encodings a bidder tries, in order, for a cost function its configured encoding cannot
fit in one datagram (docs/protocol.md, "Large bids").  ``grid8`` comes last: its size is
fixed by the grid, so every grid :func:`check_grid` accepts fits in it."""
_SIZING_ENCODING = "grid8"
_LONGEST_NAME = "x" * 64


def _bid_budget(node_id: str, group: str, auth_overhead: int) -> int:
    """Bytes one Bid datagram leaves for its cost functions (envelope and header excluded)."""
    overhead = len(
        encode(
            Envelope(
                PROTOCOL_VERSION,
                node_id,
                2**31,
                1e6,
                Bid(group, 2**31, 2**31, (), 255, 255),
                _LONGEST_NAME,
            )
        )
    )
    if auth_overhead:
        overhead += auth_overhead + 2
    return MAX_DATAGRAM - overhead - 8


def _cost_bytes(encoding: str, data_len: int) -> int:
    """What one cost function takes in a Bid: its samples and its WireCost framing."""
    return data_len + len(encoding) + 8


def bid_sample_limit(auth_overhead: int = 0) -> int:
    """The most samples a cost function can have and be sure to fit one Bid datagram.

    Sized for the longest node id and group name the wire allows, in the
    fallback encoding of fixed size (``grid8``, one byte a sample); with
    authentication, ``auth_overhead`` is the tag's size (64 for Ed25519).
    """
    room = _bid_budget(_LONGEST_NAME, _LONGEST_NAME, auth_overhead)
    header = encoded_size(_SIZING_ENCODING, 0)
    assert header is not None
    return room - _cost_bytes(_SIZING_ENCODING, header)


class GridTooLarge(ValueError):
    """A bid grid some task would need cost functions too large for any datagram on."""

    def __init__(self, samples: int, limit: int, template: str, shape: tuple[int, ...]) -> None:
        dims = " x ".join(str(n) for n in shape)
        super().__init__(
            f"the bid grid gives {template!r} cost functions of {dims} = {samples} samples, "
            f"over the {limit} one datagram holds; use a coarser time or heading step "
            "or a shorter horizon"
        )
        self.samples = samples
        self.limit = limit
        self.template = template
        self.shape = shape


def _check_tasks(tasks: Sequence[ExecutableTask], template: str, limit: int) -> None:
    for t in tasks:
        shape = tuple(a.count for a in t.axes)
        n = math.prod(shape)
        if n > limit:
            raise GridTooLarge(n, limit, template, shape)


def check_grid(grid: GridSpec, library: TaskLibrary, *, auth_overhead: int = 0) -> None:
    """Raise :class:`GridTooLarge` if a task of ``library`` decomposes, on ``grid``, into
    cost functions no bid could carry (template horizons included); else return.

    Adapters call it where a grid is configured, to refuse it there with an error
    naming their option; a node refuses such a request too when it is injected.
    """
    limit = bid_sample_limit(auth_overhead)
    for name in library.templates:
        try:
            dec = library.decompose(name, (0.0, 0.0), now=0.0, grid=grid)
        except ValueError:
            continue  # not about sizes: injecting it reports what is wrong
        _check_tasks(dec.tasks, name, limit)
