"""Shortest Dubins paths: a forward-only vehicle with a minimum turn radius.

Theory of operation
-------------------
A fixed-wing aircraft cannot stop or turn tighter than its minimum radius
``r``.  Dubins (1957) proved that the shortest path between two poses for
such a vehicle is one of six words of at most three segments: an arc left
(``L``, counter-clockwise), an arc right (``R``, clockwise) or a straight
(``S``): LSL, RSR, LSR, RSL, RLR, LRL.  We evaluate all six in closed form
(the standard normalised formulation: translate and rotate so the goal lies
on the +x axis at distance ``d = D / r``, with start angle ``alpha`` and goal
angle ``beta``) and keep the shortest valid one.

Everything is vectorised with numpy over the goal heading, because the
estimator asks for the minimum arrival time at one target for every
approach heading of the bid grid (paper Figure 4's inner "tower" edge).

Angles in this module are radians and follow the mathematical convention
(0 = +x, counter-clockwise); the public estimator API uses degrees.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = [
    "WORDS",
    "DubinsPath",
    "dubins_lengths",
    "dubins_lengths_from",
    "dubins_path",
    "sample_path",
]

FloatArray = npt.NDArray[np.float64]

WORDS: tuple[str, ...] = ("LSL", "RSR", "LSR", "RSL", "RLR", "LRL")
"""The six Dubins words, in the order :func:`dubins_lengths` evaluates them."""

_TWO_PI = 2.0 * math.pi


def _mod2pi(x: FloatArray) -> FloatArray:
    return np.mod(x, _TWO_PI)


@dataclass(frozen=True, slots=True)
class DubinsPath:
    """One shortest path: a word and its three segment lengths in metres."""

    word: str
    """E.g. ``"LSR"``."""
    segments: tuple[float, float, float]
    """Length of each segment (arc length for L/R, metres)."""
    radius: float
    """Turn radius used (metres)."""

    @property
    def length(self) -> float:
        """Total path length in metres."""
        return float(sum(self.segments))


BoolArray = npt.NDArray[np.bool_]


def _each_word(
    alpha: FloatArray, beta: FloatArray, d: FloatArray
) -> Iterator[tuple[BoolArray, FloatArray, FloatArray, FloatArray]]:
    """``(valid, t, p, q)`` of each word in :data:`WORDS` order (normalised lengths)."""
    sa, sb = np.sin(alpha), np.sin(beta)
    ca, cb = np.cos(alpha), np.cos(beta)
    cab = np.cos(alpha - beta)
    dd, d2, cab2 = d * d, 2.0 * d, 2.0 * cab

    # LSL
    p2 = 2.0 + dd - cab2 + d2 * (sa - sb)
    tmp = np.arctan2(cb - ca, d + sa - sb)
    yield p2 >= 0, _mod2pi(-alpha + tmp), np.sqrt(np.maximum(p2, 0.0)), _mod2pi(beta - tmp)
    # RSR
    p2 = 2.0 + dd - cab2 + d2 * (sb - sa)
    tmp = np.arctan2(ca - cb, d - sa + sb)
    yield p2 >= 0, _mod2pi(alpha - tmp), np.sqrt(np.maximum(p2, 0.0)), _mod2pi(-beta + tmp)
    # LSR
    p2 = -2.0 + dd + cab2 + d2 * (sa + sb)
    p = np.sqrt(np.maximum(p2, 0.0))
    tmp = np.arctan2(-ca - cb, d + sa + sb) - np.arctan2(-2.0, p)
    yield p2 >= 0, _mod2pi(-alpha + tmp), p, _mod2pi(-beta + tmp)
    # RSL
    p2 = dd - 2.0 + cab2 - d2 * (sa + sb)
    p = np.sqrt(np.maximum(p2, 0.0))
    tmp = np.arctan2(ca + cb, d - sa - sb) - np.arctan2(2.0, p)
    yield p2 >= 0, _mod2pi(alpha - tmp), p, _mod2pi(beta - tmp)
    # RLR
    c = (6.0 - dd + cab2 + d2 * (sa - sb)) / 8.0
    p = _mod2pi(_TWO_PI - np.arccos(np.clip(c, -1.0, 1.0)))
    t = _mod2pi(alpha - np.arctan2(ca - cb, d - sa + sb) + p / 2.0)
    yield np.abs(c) <= 1.0, t, p, _mod2pi(alpha - beta - t + p)
    # LRL
    c = (6.0 - dd + cab2 + d2 * (sb - sa)) / 8.0
    p = _mod2pi(_TWO_PI - np.arccos(np.clip(c, -1.0, 1.0)))
    t = _mod2pi(-alpha - np.arctan2(ca - cb, d + sa - sb) + p / 2.0)
    yield np.abs(c) <= 1.0, t, p, _mod2pi(beta - alpha - t + p)


def _words(
    alpha: FloatArray, beta: FloatArray, d: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Normalised (t, p, q) for every word, shape ``(6, *alpha.shape)``; NaN if invalid."""
    nan = np.full_like(d, np.nan)
    words = list(_each_word(alpha, beta, d))
    return (
        np.stack([np.where(ok, t, nan) for ok, t, _, _ in words]),
        np.stack([np.where(ok, p, nan) for ok, _, p, _ in words]),
        np.stack([np.where(ok, q, nan) for ok, _, _, q in words]),
    )


def _shortest(alpha: FloatArray, beta: FloatArray, d: FloatArray) -> FloatArray:
    """Normalised length ``t + p + q`` of the shortest valid word (NaN if none).

    The words' own arithmetic (:func:`_each_word`), so every length is bitwise
    the one ``nanmin`` over :func:`_words` gives; only the per-word ``where``
    of each segment and the stacking are skipped.  Bids ask for it on every
    heading of every solicitation (a third of a large simulation's time went
    to :func:`_words`).
    """
    best = np.full_like(d, np.nan)
    for ok, t, p, q in _each_word(alpha, beta, d):
        np.fmin(best, np.where(ok, t + p + q, np.nan), out=best)
    return best


def _normalise(
    start: tuple[float, float, float],
    goal_xy: tuple[float, float],
    goal_theta: FloatArray,
    radius: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    x0, y0, th0 = start
    dx, dy = goal_xy[0] - x0, goal_xy[1] - y0
    d = math.hypot(dx, dy) / radius
    phi = math.atan2(dy, dx) if d > 0 else 0.0
    alpha = np.full_like(goal_theta, (th0 - phi) % _TWO_PI)
    beta = _mod2pi(goal_theta - phi)
    return alpha, beta, np.full_like(goal_theta, d)


def dubins_lengths(
    start: tuple[float, float, float],
    goal_xy: tuple[float, float],
    goal_theta: npt.ArrayLike,
    radius: float,
) -> FloatArray:
    """Shortest path length (metres) from pose ``start`` to each goal heading at ``goal_xy``.

    ``start`` is ``(x, y, theta)`` with ``theta`` in radians; ``goal_theta``
    is an array of goal headings (radians).  ``radius`` > 0 is the minimum
    turn radius.  Vectorised over ``goal_theta``.
    """
    if not radius > 0:
        raise ValueError(f"turn radius must be > 0, got {radius}")
    theta = np.asarray(goal_theta, dtype=np.float64)
    alpha, beta, d = _normalise(start, goal_xy, theta, radius)
    return np.asarray(_shortest(alpha, beta, d) * radius, dtype=np.float64)


def dubins_lengths_from(
    xs: FloatArray,
    ys: FloatArray,
    thetas: FloatArray,
    goal: tuple[float, float, float],
    radius: float,
) -> FloatArray:
    """Shortest path length (metres) from each start pose to one goal pose.

    The transpose of :func:`dubins_lengths`: vectorised over the *starts*
    ``(xs[i], ys[i], thetas[i])`` (radians) to ``goal`` ``(x, y, theta)``.  A
    planner sampling many first legs to one target pose asks this once.
    """
    dx, dy = goal[0] - xs, goal[1] - ys
    d = np.hypot(dx, dy) / radius
    phi = np.where(d > 0, np.arctan2(dy, dx), 0.0)
    alpha = np.mod(thetas - phi, _TWO_PI)
    beta = np.mod(goal[2] - phi, _TWO_PI)
    return np.asarray(_shortest(alpha, beta, d) * radius, dtype=np.float64)


def dubins_path(
    start: tuple[float, float, float],
    goal: tuple[float, float, float],
    radius: float,
) -> DubinsPath:
    """The shortest Dubins path from pose ``start`` to pose ``goal`` (radians)."""
    if not radius > 0:
        raise ValueError(f"turn radius must be > 0, got {radius}")
    theta = np.asarray([goal[2]], dtype=np.float64)
    alpha, beta, d = _normalise(start, (goal[0], goal[1]), theta, radius)
    t, p, q = _words(alpha, beta, d)
    total = (t + p + q)[:, 0]
    k = int(np.nanargmin(total))
    word = WORDS[k]
    # The middle segment of a CSC word is straight (already in normalised
    # length units); every other segment is an angle times the radius.
    segs = (float(t[k, 0]) * radius, float(p[k, 0]) * radius, float(q[k, 0]) * radius)
    return DubinsPath(word, segs, radius)


def sample_path(start: tuple[float, float, float], path: DubinsPath, step: float) -> FloatArray:
    """Poses ``(x, y, theta)`` every ``step`` metres along ``path`` (last pose included).

    Each arc is stepped exactly (closed form), so the samples lie on the path.
    """
    if not step > 0:
        raise ValueError(f"step must be > 0, got {step}")
    x, y, th = start
    r = path.radius
    out = [(x, y, th)]
    for letter, seg in zip(path.word, path.segments, strict=True):
        n = max(1, math.ceil(seg / step))
        ds = seg / n
        for _ in range(n):
            if letter == "S":
                x += ds * math.cos(th)
                y += ds * math.sin(th)
            else:
                sign = 1.0 if letter == "L" else -1.0
                dth = sign * ds / r
                # Exact chord of an arc of angle dth.
                x += r * sign * (math.sin(th + dth) - math.sin(th))
                y += r * sign * (-math.cos(th + dth) + math.cos(th))
                th += dth
            out.append((x, y, th))
    return np.asarray(out, dtype=np.float64)
