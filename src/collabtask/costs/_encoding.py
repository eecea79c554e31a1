"""Wire encodings of cost functions.

The axes of a bid's cost function are the ones the task lead requested in its
solicitation, so only the samples travel.  ``grid16`` is the paper's encoding
(Section 3: 21 time samples x 8 heading samples x 2 bytes = 336 bytes): every
sample as an IEEE-754 half-precision float, little-endian, in C order.
Half floats represent ``inf`` exactly, so infeasible points survive the trip
unchanged; finite costs come back within a relative error of 2**-11 (about
0.05%) for costs in [6.1e-5, 65504]; finite costs above 65504 are clamped to
65504 (still feasible, never turned into ``inf``).

``pwl16`` is the adaptive encoding the paper leaves to future work ("focus
the samples in areas where the slope is changing rapidly", Section 3): each
line of samples along the time axis is cut into runs of infeasible and
feasible points, and each feasible run is stored as a piecewise-linear curve
through as few knots as keep every sample within the error bound.  Where the
cost is a straight line (a vehicle waiting past its earliest arrival) two
knots replace the whole run; knots gather where the slope changes.
See :func:`_encode_pwl16` for the format and the bound.

``grid8`` is the compact fallback for grids too fine for ``grid16`` in one
datagram (docs/costs.md, "grid8"): every sample in one byte, quantised
linearly between the function's cheapest and dearest feasible costs, 255 for
infeasible.  Half the size of ``grid16`` and of a size fixed by the grid, so a
node can tell before computing anything whether a grid can fit
(:func:`encoded_size`).  See :func:`_encode_grid8` for the format and the bound.
"""

from __future__ import annotations

import itertools
import math
import struct
from collections.abc import Callable

import numpy as np

from ._function import Axis, CostFunction, FloatArray

__all__ = [
    "ENCODINGS",
    "GRID8_STEPS",
    "PWL16_ABS_ERROR",
    "PWL16_REL_ERROR",
    "CostEncodingError",
    "decode_cost",
    "encode_cost",
    "encoded_size",
]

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


# -- grid8: one byte per sample ---------------------------------------------

GRID8_STEPS = 254
"""Quantisation steps of ``grid8`` between its bounds (codes 0..254; 255 is infeasible)."""
_GRID8_INFEASIBLE = 255
_GRID8_HEADER = struct.calcsize("<ff")


def _f32_down(v: float) -> float:
    """The largest float32 <= ``v``."""
    f = np.float32(v)
    if float(f) > v:
        f = np.nextafter(f, np.float32(-np.inf))
    return float(f)


def _encode_grid8(cost: CostFunction) -> bytes:
    """Encode ``cost`` with one byte per sample (``grid8``).

    Format (little-endian): the bounds ``lo`` and ``hi`` as float32 (``lo``
    the largest float32 <= the cheapest feasible cost, ``hi`` the smallest
    float32 >= the dearest, clamped to float32's maximum), then one byte per
    sample in C order: 255 for infeasible, else a code ``c`` in 0..254 that
    decodes to ``lo + c * (hi - lo) / 254``.  An all-infeasible function has
    ``lo = hi = 0``.

    Guarantee: infeasible points decode as exactly ``inf``; feasible points
    stay feasible, non-negative, and within ``(hi - lo) / 508`` of their true
    value -- half a step, about 0.2% of the function's range of feasible
    costs.  Coarser than ``grid16`` near small costs, but the error is bounded
    by the range the lead compares bids over, not by the costs' magnitude.
    """
    vals = np.where(np.isinf(cost.values), np.inf, np.minimum(cost.values, _F32_MAX))
    finite = np.isfinite(vals)
    if finite.any():
        lo = _f32_down(float(vals[finite].min()))
        hi = _scale_for(float(vals[finite].max()))
    else:
        lo = hi = 0.0
    q = (hi - lo) / GRID8_STEPS
    codes = np.zeros(vals.shape, dtype=np.uint8)
    if q > 0:
        c = np.rint((np.where(finite, vals, lo) - lo) / q)
        codes = np.asarray(np.clip(c, 0, GRID8_STEPS), dtype=np.uint8).reshape(vals.shape)
    codes[~finite] = _GRID8_INFEASIBLE
    return struct.pack("<ff", lo, hi) + codes.tobytes()


def _decode_grid8(axes: tuple[Axis, ...], data: bytes) -> CostFunction:
    shape = tuple(a.count for a in axes)
    n = math.prod(shape)
    if len(data) != _GRID8_HEADER + n:
        raise CostEncodingError(
            f"grid8: expected {_GRID8_HEADER + n} bytes for shape {shape}, got {len(data)}"
        )
    lo, hi = struct.unpack_from("<ff", data, 0)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo <= hi):
        raise CostEncodingError(f"grid8: bad bounds {lo}, {hi}")
    codes = np.frombuffer(data, dtype=np.uint8, offset=_GRID8_HEADER).reshape(shape)
    vals = lo + codes.astype(np.float64) * ((hi - lo) / GRID8_STEPS)
    vals = np.where(codes == _GRID8_INFEASIBLE, np.inf, vals)
    return CostFunction(axes, vals)


# -- pwl16: bounded-error piecewise-linear runs -------------------------------

PWL16_VERSION = 1
PWL16_REL_ERROR = 2.0**-11
"""Error bound of ``pwl16`` as a fraction of the function's largest finite cost."""
PWL16_ABS_ERROR = 2.0**-30
"""Absolute error floor of ``pwl16`` (matters only for functions whose costs are all tiny)."""
# Smallest scale used, so that half a quantum (2**-14 / 65535 / 2) stays below
# PWL16_ABS_ERROR even when every cost is (nearly) zero.
_MIN_SCALE = 2.0**-14
_F32_MAX = float(np.finfo(np.float32).max)
_CODE_MAX = 65535
_RUN_MAX = 128


def _line_axis(axes: tuple[Axis, ...]) -> int:
    """The axis runs follow: the first non-periodic one (time), else the first."""
    for i, a in enumerate(axes):
        if not a.periodic:
            return i
    return 0


def _scale_for(vmax: float) -> float:
    """The smallest float32 >= ``vmax`` (so every code fits and decode sees the same scale)."""
    s32 = np.float32(vmax)
    if float(s32) < vmax:
        s32 = np.nextafter(s32, np.float32(np.inf))
    return float(s32)


def _fit_run(v: FloatArray, quantum: float, tol: float) -> tuple[list[int], list[int]]:
    """Greedy knots (indices) and their codes for one feasible run ``v``.

    From each knot, the segment is extended to the farthest sample such that
    the straight line between the two *decoded* knot values stays within
    ``tol`` of every sample between them -- checked with exactly the decoder's
    arithmetic, so the bound holds by construction.
    """
    n = len(v)
    codes = np.rint(v / quantum).astype(np.int64) if quantum > 0 else np.zeros(n, np.int64)
    codes = np.clip(codes, 0, _CODE_MAX)
    dec = codes.astype(np.float64) * quantum
    knots = [0]
    i = 0
    while i < n - 1:
        js = np.arange(i + 1, n)
        # dev[a, b]: error at sample i+b (b < a+1) of the segment i..js[a].
        k = np.arange(i, n)[None, :]
        frac = (k - i) / (js[:, None] - i)
        line = dec[i] + (dec[js][:, None] - dec[i]) * frac
        err = np.abs(line - v[None, i:])
        err = np.where(k <= js[:, None], err, 0.0)
        ok = err.max(axis=1) <= tol
        # Segments are only valid up to the first failure (greedy, contiguous).
        bad = np.nonzero(~ok)[0]
        last = js[bad[0] - 1] if bad.size and bad[0] > 0 else (js[-1] if not bad.size else i + 1)
        knots.append(int(last))
        i = int(last)
    return knots, [int(codes[j]) for j in knots]


def _encode_pwl16(cost: CostFunction) -> bytes:
    """Encode ``cost`` as piecewise-linear runs of 16-bit knots (``pwl16``).

    Guarantee: every finite sample decodes within ``max(2**-11 * M, 2**-30)``
    of its true value, where ``M`` is the largest finite cost of the function
    (``2**-11 * M`` is ``grid16``'s worst-case error at the function's
    maximum; the ``2**-30`` floor only matters when all costs are tiny); infeasible
    points decode as exactly ``inf``; feasible points stay feasible and
    non-negative.  Finite costs above float32's maximum are clamped to it.

    Format (little-endian): a version byte (1); the scale ``S`` as float32
    (the smallest float32 >= ``max(M, 2**-14)``).  Then, for
    every line of samples along the line axis (the first non-periodic axis;
    lines in C order of the remaining axes), runs covering the line: a run
    byte ``f << 7 | (length - 1)`` (``f`` = 1 for feasible, length <= 128);
    a feasible run of length 1 is one u16 code; a longer one is a byte ``m``
    (interior knots), ``m`` bytes of gaps between consecutive knots (the
    first knot is the run's first sample, the last its last) and ``m + 2``
    u16 codes.  A code ``c`` decodes to ``c * S / 65535``; samples between
    knots are interpolated linearly.
    """
    vals = np.where(np.isinf(cost.values), np.inf, np.minimum(cost.values, _F32_MAX))
    finite = np.isfinite(vals)
    vmax = float(vals[finite].max()) if finite.any() else 0.0
    scale = _scale_for(max(vmax, _MIN_SCALE))
    quantum = scale / _CODE_MAX
    tol = max(PWL16_REL_ERROR * vmax, PWL16_ABS_ERROR) * (1.0 - 1e-9)
    out = bytearray(struct.pack("<Bf", PWL16_VERSION, scale))
    d = _line_axis(cost.axes) if cost.axes else 0
    lines = np.moveaxis(vals, d, -1).reshape(-1, vals.shape[d]) if cost.axes else vals.reshape(1, 1)
    for line in lines:
        n = len(line)
        start = 0
        while start < n:
            feas = bool(np.isfinite(line[start]))
            stop = start + 1
            while stop < n and stop - start < _RUN_MAX and bool(np.isfinite(line[stop])) == feas:
                stop += 1
            length = stop - start
            out.append((feas << 7) | (length - 1))
            if feas:
                if length == 1:
                    code = round(line[start] / quantum) if quantum > 0 else 0
                    out += struct.pack("<H", min(max(code, 0), _CODE_MAX))
                else:
                    knots, codes = _fit_run(line[start:stop], quantum, tol)
                    out.append(len(knots) - 2)
                    out += bytes(knots[j + 1] - knots[j] for j in range(len(knots) - 2))
                    out += struct.pack(f"<{len(codes)}H", *codes)
            start = stop
    return bytes(out)


def _decode_pwl16(axes: tuple[Axis, ...], data: bytes) -> CostFunction:
    shape = tuple(a.count for a in axes)
    if len(data) < 5:
        raise CostEncodingError(f"pwl16: {len(data)} bytes is shorter than the 5-byte header")
    version, scale = struct.unpack_from("<Bf", data, 0)
    if version != PWL16_VERSION:
        raise CostEncodingError(f"pwl16: unknown version {version}")
    if not (math.isfinite(scale) and scale >= 0):
        raise CostEncodingError(f"pwl16: bad scale {scale}")
    quantum = float(scale) / _CODE_MAX
    d = _line_axis(axes) if axes else 0
    n = shape[d] if axes else 1
    n_lines = (math.prod(shape) // n) if axes else 1
    lines = np.empty((n_lines, n), dtype=np.float64)
    pos = 5

    def take(count: int, what: str) -> bytes:
        nonlocal pos
        if pos + count > len(data):
            raise CostEncodingError(f"pwl16: truncated in {what} at byte {pos}")
        chunk = data[pos : pos + count]
        pos += count
        return chunk

    for li in range(n_lines):
        i = 0
        while i < n:
            head = take(1, f"run header of line {li}")[0]
            length = (head & 0x7F) + 1
            if i + length > n:
                raise CostEncodingError(f"pwl16: run of {length} overflows line {li} of {n}")
            if not head >> 7:
                lines[li, i : i + length] = np.inf
            elif length == 1:
                (code,) = struct.unpack("<H", take(2, f"value of line {li}"))
                lines[li, i] = code * quantum
            else:
                m = take(1, f"knot count of line {li}")[0]
                gaps = take(m, f"knot gaps of line {li}")
                codes = struct.unpack(f"<{m + 2}H", take(2 * (m + 2), f"knots of line {li}"))
                knots = [0]
                for g in gaps:
                    knots.append(knots[-1] + g)
                knots.append(length - 1)
                if any(b <= a for a, b in itertools.pairwise(knots)):
                    raise CostEncodingError(f"pwl16: knots out of order in line {li}")
                dec = np.asarray(codes, dtype=np.float64) * quantum
                seg = lines[li, i : i + length]
                for (a, b), (va, vb) in zip(
                    itertools.pairwise(knots), itertools.pairwise(dec), strict=True
                ):
                    k = np.arange(a, b + 1)
                    seg[a : b + 1] = va + (vb - va) * ((k - a) / (b - a))
            i += length
    if pos != len(data):
        raise CostEncodingError(f"pwl16: {len(data) - pos} trailing bytes")
    if not axes:
        return CostFunction(axes, lines.reshape(()))
    moved = [s for j, s in enumerate(shape) if j != d] + [n]
    arr = np.moveaxis(lines.reshape(moved), -1, d)
    return CostFunction(axes, arr)


Encoder = Callable[[CostFunction], bytes]
Decoder = Callable[[tuple[Axis, ...], bytes], CostFunction]

ENCODINGS: dict[str, tuple[Encoder, Decoder]] = {
    "grid16": (_encode_grid16, _decode_grid16),
    "pwl16": (_encode_pwl16, _decode_pwl16),
    "grid8": (_encode_grid8, _decode_grid8),
}
"""Registry of cost-function encodings by name: (encode, decode)."""

_FIXED_SIZE: dict[str, Callable[[int], int]] = {
    "grid16": lambda n: 2 * n,
    "grid8": lambda n: _GRID8_HEADER + n,
}


def encoded_size(encoding: str, samples: int) -> int | None:
    """Bytes every cost function of ``samples`` samples takes in ``encoding``.

    ``None`` when the size depends on the values (``pwl16``).  Lets a node
    decide whether a grid can travel before computing a cost on it.
    """
    if encoding not in ENCODINGS:
        raise ValueError(f"unknown cost encoding {encoding!r}; known: {sorted(ENCODINGS)}")
    size = _FIXED_SIZE.get(encoding)
    return None if size is None else size(samples)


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
