"""CostFunction: interpolation, reductions, slices and arithmetic."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from collabtask.costs import Axis, CostFunction


@st.composite
def cost_functions(draw: st.DrawFn, *, allow_inf: bool = True) -> CostFunction:
    """A random (time, heading) cost function with some infeasible points."""
    nt = draw(st.integers(2, 12))
    nh = draw(st.sampled_from([4, 8, 12]))
    t = Axis("time", draw(st.floats(0, 100)), draw(st.sampled_from([0.5, 1.0, 5.0])), nt)
    h = Axis.heading(360.0 / nh)
    elements = st.floats(0.0, 1000.0)
    if allow_inf:
        elements = st.one_of(elements, st.just(math.inf))
    vals = draw(hnp.arrays(np.float64, (nt, nh), elements=elements))
    return CostFunction((t, h), vals)


# Fractions of a step; interpolation snaps fractions within 1e-12 to the sample.
FRACTIONS = st.one_of(st.just(0.0), st.just(1.0), st.floats(1e-6, 1.0 - 1e-6))


def paper_like() -> CostFunction:
    t, h = Axis.time(0, 100, 5), Axis.heading(45)
    tt = t.values()[:, None]
    earliest = 20.0 + 5.0 * np.abs(np.arange(8) - 1)[None, :]
    vals = np.where(tt >= earliest, 40.0 + 2.0 * (tt - earliest), np.inf)
    return CostFunction((t, h), vals)


@settings(max_examples=60, deadline=None)
@given(cost_functions())
def test_interpolate_at_samples_returns_the_samples(cf: CostFunction) -> None:
    for idx in [(0, 0), (cf.shape[0] - 1, cf.shape[1] - 1), (cf.shape[0] // 2, 1)]:
        point = {a.name: a.value(i) for a, i in zip(cf.axes, idx, strict=True)}
        assert cf.interpolate(point) == cf.values[idx]


@settings(max_examples=60, deadline=None)
@given(cost_functions(), FRACTIONS, FRACTIONS)
def test_interpolate_between_samples_is_bounded_by_the_corners_or_infeasible(
    cf: CostFunction, ft: float, fh: float
) -> None:
    t, h = cf.axes
    i, j = cf.shape[0] // 2 - 1 if cf.shape[0] > 2 else 0, 1
    point = {"time": t.value(i) + ft * t.step, "heading": h.value(j) + fh * h.step}
    corners = cf.values[i : i + 2, j : j + 2]
    got = cf.interpolate(point)
    weights = np.outer([1 - ft, ft], [1 - fh, fh])
    if np.isinf(corners[weights > 0]).any():
        assert got == math.inf
    else:
        finite = corners[weights > 0]
        assert finite.min() - 1e-9 <= got <= finite.max() + 1e-9


@settings(max_examples=40, deadline=None)
@given(cost_functions(), st.floats(0, 359.9), st.integers(-3, 3))
def test_interpolate_wraps_periodic_axes(cf: CostFunction, heading: float, turns: int) -> None:
    t0 = cf.axes[0].start
    a = cf.interpolate({"time": t0, "heading": heading})
    b = cf.interpolate({"time": t0, "heading": heading + 360.0 * turns})
    assert a == pytest.approx(b) or (math.isinf(a) and math.isinf(b))


def test_interpolate_between_last_and_first_heading_mixes_them() -> None:
    t, h = Axis.time(0, 10, 5), Axis.heading(90)
    cf = CostFunction((t, h), [[0.0, 10.0, 20.0, 30.0]] * 3)
    # 315 deg is halfway between the 270 sample (30) and the 0/360 sample (0).
    assert cf.interpolate({"time": 0.0, "heading": 315.0}) == pytest.approx(15.0)
    assert cf.interpolate({"time": 2.5, "heading": 45.0}) == pytest.approx(5.0)


def test_interpolate_outside_a_non_periodic_axis_is_infeasible() -> None:
    cf = paper_like()
    assert cf.interpolate({"time": 101.0, "heading": 45.0}) == math.inf
    assert cf.interpolate({"time": -1.0, "heading": 45.0}) == math.inf
    with pytest.raises(KeyError, match="heading"):
        cf.interpolate({"time": 20.0})


def test_interpolate_next_to_an_infeasible_sample_is_infeasible() -> None:
    cf = paper_like()
    # heading 45 is feasible from t=20; 17.5 mixes the infeasible t=15 sample.
    assert cf.interpolate({"time": 17.5, "heading": 45.0}) == math.inf
    assert cf.interpolate({"time": 22.5, "heading": 45.0}) == pytest.approx(45.0)


@settings(max_examples=60, deadline=None)
@given(cost_functions())
def test_min_over_and_slice_match_numpy(cf: CostFunction) -> None:
    assert np.array_equal(cf.min_over("time").values, cf.values.min(axis=0))
    assert cf.min_over("time").axis_names == ("heading",)
    assert np.array_equal(cf.min_over("time", "heading").values, cf.values.min())
    h = cf.axis("heading")
    assert np.array_equal(cf.slice("heading", h.value(1)).values, cf.values[:, 1])
    assert np.array_equal(cf.slice("heading", h.value(1) + 360.0).values, cf.values[:, 1])


def test_slice_between_samples_interpolates_linearly() -> None:
    cf = paper_like()
    s = cf.slice("time", 42.5)
    assert s.axis_names == ("heading",)
    expected = 0.5 * (cf.values[8] + cf.values[9])
    assert np.allclose(s.values[np.isfinite(expected)], expected[np.isfinite(expected)])
    assert not cf.slice("time", 150.0).feasible()


def test_argmin_over_gives_the_best_heading_per_time() -> None:
    cf = paper_like()
    best = cf.argmin_over("heading")
    assert math.isnan(best[0])  # nothing feasible at t=0
    assert best[4] == 45.0  # t=20: only heading 45 is reachable


@settings(max_examples=60, deadline=None)
@given(cost_functions(), cost_functions(), st.floats(0, 100), st.floats(0, 10))
def test_arithmetic_keeps_infeasible_points_infeasible(
    a: CostFunction, b: CostFunction, k: float, f: float
) -> None:
    assert np.array_equal(np.isinf((a + k).values), np.isinf(a.values))
    assert np.array_equal(np.isinf((k + a).values), np.isinf(a.values))
    assert np.array_equal(np.isinf(a.scale(f).values), np.isinf(a.values))
    assert np.array_equal((a * 2.0).values, a.scale(2.0).values)
    assert np.allclose((a + k).values[np.isfinite(a.values)], a.values[np.isfinite(a.values)] + k)
    if a.axes == b.axes:
        s = a + b
        assert np.array_equal(np.isinf(s.values), np.isinf(a.values) | np.isinf(b.values))
        assert np.array_equal(a.minimum(b).values, np.minimum(a.values, b.values))
    else:
        with pytest.raises(ValueError, match="different axes"):
            _ = a + b


def test_scaling_by_zero_keeps_infeasible_points() -> None:
    cf = paper_like().scale(0.0)
    assert np.isinf(cf.values[0]).all()
    assert (cf.values[np.isfinite(cf.values)] == 0).all()
    with pytest.raises(ValueError, match="scale factor"):
        paper_like().scale(-1.0)


def test_mask_and_restrict() -> None:
    cf = paper_like()
    keep = np.ones(8, dtype=bool)
    keep[1] = False
    masked = cf.mask(keep[None, :])
    assert not masked.slice("heading", 45.0).feasible()
    assert np.array_equal(masked.values[:, 2:], cf.values[:, 2:])
    window = cf.restrict("time", 30.0, 50.0)
    times = cf.axis("time").values()
    assert np.isinf(window.values[(times < 30) | (times > 50)]).all()
    assert np.array_equal(
        window.values[(times >= 30) & (times <= 50)], cf.values[(times >= 30) & (times <= 50)]
    )
    wrap = cf.restrict("heading", 300.0, 50.0)  # keeps 315, 0, 45
    kept = np.isfinite(wrap.values).any(axis=0)
    assert list(np.nonzero(kept)[0]) == [0, 1, 7]


def test_constant_and_infeasible_constructors() -> None:
    axes = (Axis.time(0, 10, 5), Axis.heading(90))
    assert not CostFunction.infeasible(axes).feasible()
    c = CostFunction.constant(axes, 3.0)
    assert c.shape == (3, 4) and c.min() == 3.0
