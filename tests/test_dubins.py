"""Dubins shortest paths, checked against an independent numerical search."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from collabtask.vehicles import WORDS, DubinsPath, dubins_lengths, dubins_path, sample_path
from collabtask.vehicles._dubins import _shortest, _words

TWO_PI = 2.0 * math.pi


def _center(x: float, y: float, th: float, d: int, r: float) -> tuple[float, float]:
    """Centre of the turning circle of direction ``d`` (+1 left, -1 right) at a pose."""
    return x - d * r * math.sin(th), y + d * r * math.cos(th)


def _roots(f: np.ndarray, a: np.ndarray, fn: object) -> list[float]:
    """Refine every sign change of ``f`` sampled at ``a`` by bisection on ``fn``."""
    out = []
    for i in np.nonzero(np.sign(f[:-1]) != np.sign(f[1:]))[0]:
        lo, hi = float(a[i]), float(a[i + 1])
        flo = fn(lo)  # type: ignore[operator]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            fm = fn(mid)  # type: ignore[operator]
            if (fm > 0) == (flo > 0):
                lo, flo = mid, fm
            else:
                hi = mid
        out.append(0.5 * (lo + hi))
    return out


def brute_force_length(
    start: tuple[float, float, float], goal: tuple[float, float, float], r: float
) -> float:
    """Shortest arc-straight-arc or arc-arc-arc path by a search over the first arc.

    Independent of the closed-form words: for every first-arc angle on a fine
    grid it completes the path geometrically (a straight tangent to the goal
    circle, or a middle circle tangent to both) and finds exact completions
    by bisection on the residual.  Dubins' theorem says the optimum is in
    this family, so its minimum must equal the closed form's.
    """
    x0, y0, th0 = start
    xg, yg, thg = goal
    a_grid = np.linspace(0.0, TWO_PI, 7201)
    best = math.inf
    for d1 in (1, -1):
        c1 = _center(x0, y0, th0, d1, r)

        def after_arc(a: float, d1: int = d1, c1: tuple[float, float] = c1) -> tuple[float, ...]:
            psi = th0 + d1 * a
            return c1[0] + d1 * r * math.sin(psi), c1[1] - d1 * r * math.cos(psi), psi

        # CSC: d1, straight, d2.
        for d2 in (1, -1):
            c2 = _center(xg, yg, thg, d2, r)

            def resid(a: float, d2: int = d2, c2: tuple[float, float] = c2) -> float:
                px, py, psi = after_arc(a)
                qx = c2[0] + d2 * r * math.sin(psi)
                qy = c2[1] - d2 * r * math.cos(psi)
                return math.cos(psi) * (qy - py) - math.sin(psi) * (qx - px)

            f = np.array([resid(a) for a in a_grid])
            for a in _roots(f, a_grid, resid):
                px, py, psi = after_arc(a)
                qx = c2[0] + d2 * r * math.sin(psi)
                qy = c2[1] - d2 * r * math.cos(psi)
                s = math.cos(psi) * (qx - px) + math.sin(psi) * (qy - py)
                if s < -1e-9:
                    continue
                b = (d2 * (thg - psi)) % TWO_PI
                best = min(best, r * (a % TWO_PI) + max(s, 0.0) + r * b)
        # CCC: d1, -d1, d1.
        c2 = _center(xg, yg, thg, d1, r)

        def resid_ccc(a: float, d1: int = d1, c2: tuple[float, float] = c2) -> float:
            px, py, psi = after_arc(a)
            cm = _center(px, py, psi, -d1, r)
            return math.hypot(cm[0] - c2[0], cm[1] - c2[1]) - 2.0 * r

        f = np.array([resid_ccc(a) for a in a_grid])
        for a in _roots(f, a_grid, resid_ccc):
            px, py, psi = after_arc(a)
            cm = _center(px, py, psi, -d1, r)
            mx, my = 0.5 * (cm[0] + c2[0]), 0.5 * (cm[1] + c2[1])
            # Heading phi at the tangent point m of the middle circle (direction -d1).
            phi = math.atan2(-(mx - cm[0]) * d1, (my - cm[1]) * d1)
            b = (-d1 * (phi - psi)) % TWO_PI
            c = (d1 * (thg - phi)) % TWO_PI
            best = min(best, r * ((a % TWO_PI) + b + c))
    return best


def _integrate(
    start: tuple[float, float, float], path: DubinsPath, n: int = 4000
) -> tuple[float, ...]:
    """Midpoint integration of the path's curvature, independent of sample_path."""
    x, y, th = start
    for letter, seg in zip(path.word, path.segments, strict=True):
        k = {"L": 1.0 / path.radius, "R": -1.0 / path.radius, "S": 0.0}[letter]
        ds = seg / n
        for _ in range(n):
            mid = th + 0.5 * k * ds
            x += ds * math.cos(mid)
            y += ds * math.sin(mid)
            th += k * ds
    return x, y, th


def _random_poses(seed: int, n: int) -> list[tuple[tuple[float, ...], tuple[float, ...], float]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        r = float(rng.uniform(0.5, 3.0))
        s = (float(rng.uniform(-6, 6)), float(rng.uniform(-6, 6)), float(rng.uniform(0, TWO_PI)))
        g = (float(rng.uniform(-6, 6)), float(rng.uniform(-6, 6)), float(rng.uniform(0, TWO_PI)))
        out.append((s, g, r))
    return out


@pytest.mark.parametrize("case", range(40))
def test_dubins_length_matches_brute_force_search(case: int) -> None:
    start, goal, r = _random_poses(1234 + case, 1)[0]
    path = dubins_path(start, goal, r)  # type: ignore[arg-type]
    brute = brute_force_length(start, goal, r)  # type: ignore[arg-type]
    assert path.length == pytest.approx(brute, rel=1e-6, abs=1e-6)


def test_dubins_path_integrates_to_the_goal_pose() -> None:
    for start, goal, r in _random_poses(99, 60):
        path = dubins_path(start, goal, r)  # type: ignore[arg-type]
        x, y, th = _integrate(start, path)  # type: ignore[arg-type]
        assert math.hypot(x - goal[0], y - goal[1]) < 1e-4 * r
        assert abs((th - goal[2] + math.pi) % TWO_PI - math.pi) < 1e-6
        end = sample_path(start, path, 0.05 * r)[-1]  # type: ignore[arg-type]
        assert math.hypot(end[0] - goal[0], end[1] - goal[1]) < 1e-6 * r


def test_dubins_path_is_never_shorter_than_the_straight_line() -> None:
    for start, goal, r in _random_poses(7, 300):
        length = dubins_path(start, goal, r).length  # type: ignore[arg-type]
        assert length >= math.hypot(goal[0] - start[0], goal[1] - start[1]) - 1e-9


def test_dubins_lengths_vectorised_matches_scalar_paths() -> None:
    start, goal_xy, r = (0.0, 0.0, 0.3), (4.0, -2.0), 1.2
    thetas = np.linspace(0, TWO_PI, 17)
    vec = dubins_lengths(start, goal_xy, thetas, r)
    for th, v in zip(thetas, vec, strict=True):
        assert v == pytest.approx(dubins_path(start, (*goal_xy, float(th)), r).length)


def test_dubins_straight_ahead_is_the_distance() -> None:
    assert dubins_path((0, 0, 0), (10, 0, 0), 1.0).length == pytest.approx(10.0)
    assert dubins_path((0, 0, 0), (10, 0, 0), 1.0).word in ("LSL", "RSR")


def test_dubins_u_turn_is_half_a_circle_each_way() -> None:
    # Reversing direction onto a parallel line 2r away: a half circle.
    path = dubins_path((0, 0, 0), (0, 2, math.pi), 1.0)
    assert path.length == pytest.approx(math.pi)


def test_every_word_is_chosen_somewhere() -> None:
    seen = {dubins_path(s, g, r).word for s, g, r in _random_poses(5, 3000)}  # type: ignore[arg-type]
    assert seen == set(WORDS)


def test_dubins_rejects_bad_radius() -> None:
    with pytest.raises(ValueError, match="radius"):
        dubins_path((0, 0, 0), (1, 1, 0), 0.0)


@settings(max_examples=300, deadline=None)
@given(
    st.floats(0.0, 2 * math.pi),
    st.lists(st.floats(0.0, 2 * math.pi), min_size=1, max_size=40),
    st.one_of(st.just(0.0), st.floats(1e-9, 1.0), st.floats(1.0, 4.0), st.floats(4.0, 1e4)),
)
def test_shortest_lengths_are_bitwise_the_minimum_over_the_words(
    alpha: float, betas: list[float], d: float
) -> None:
    # Bids take only the shortest length: the same arithmetic, not merely close to it
    # (a bid, and so a whole simulation, must not change by a rounding).
    beta = np.asarray(betas)
    a, dd = np.full_like(beta, alpha), np.full_like(beta, d)
    t, p, q = _words(a, beta, dd)
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN column, if any
        want = np.nanmin(t + p + q, axis=0)
    got = _shortest(a, beta, dd)
    assert np.array_equal(got, want, equal_nan=True)  # exact equality, not approx
