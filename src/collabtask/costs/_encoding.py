"""Wire encodings of cost functions.

The axes of a bid's cost function are the ones the task lead requested in its
solicitation, so only the samples travel.  ``grid16`` is the paper's encoding
(Section 3: 21 time samples x 8 heading samples x 2 bytes = 336 bytes): every
sample as an IEEE-754 half-precision float, little-endian, in C order.
Half floats represent ``inf`` exactly, so infeasible points survive the trip
unchanged; finite costs come back within a relative error of 2**-11 (about
0.05%) for costs in [6.1e-5, 65504]; finite costs above 65504 are clamped to
65504 (still feasible, never turned into ``inf``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ._function import Axis, CostFunction

__all__ = ["ENCODINGS", "CostEncodingError", "decode_cost", "encode_cost"]

HALF_MAX = float(np.finfo(np.float16).max)


class CostEncodingError(ValueError):
    """Raised when encoded cost-function bytes cannot be decoded."""


def _encode_grid16(cost: CostFunction) -> bytes:
    vals = np.where(np.isinf(cost.values), np.inf, np.minimum(cost.values, HALF_MAX))
    return vals.astype("<f2").tobytes()


def _decode_grid16(axes: tuple[Axis, ...], data: bytes) -> CostFunction:
    shape = tuple(a.count for a in axes)
    n = int(np.prod(shape)) if shape else 1
    if len(data) != 2 * n:
        raise CostEncodingError(
            f"grid16: expected {2 * n} bytes for shape {shape}, got {len(data)}"
        )
    arr = np.frombuffer(data, dtype="<f2").astype(np.float64).reshape(shape)
    if np.isnan(arr).any():
        raise CostEncodingError("grid16: NaN sample")
    if (arr < 0).any():
        raise CostEncodingError("grid16: negative sample")
    return CostFunction(axes, arr)


Encoder = Callable[[CostFunction], bytes]
Decoder = Callable[[tuple[Axis, ...], bytes], CostFunction]

ENCODINGS: dict[str, tuple[Encoder, Decoder]] = {
    "grid16": (_encode_grid16, _decode_grid16),
}
"""Registry of cost-function encodings by name: (encode, decode)."""


def encode_cost(cost: CostFunction, encoding: str = "grid16") -> bytes:
    """Encode ``cost``'s samples with the named encoding."""
    try:
        enc, _ = ENCODINGS[encoding]
    except KeyError:
        raise ValueError(
            f"unknown cost encoding {encoding!r}; known: {sorted(ENCODINGS)}"
        ) from None
    return enc(cost)


def decode_cost(axes: tuple[Axis, ...], data: bytes, encoding: str = "grid16") -> CostFunction:
    """Decode samples over ``axes``; raises :class:`CostEncodingError` on bad input."""
    try:
        _, dec = ENCODINGS[encoding]
    except KeyError:
        raise CostEncodingError(f"unknown cost encoding {encoding!r}") from None
    return dec(tuple(axes), data)
