"""Cost-function wire encodings: grid16, the adaptive pwl16 and the compact grid8."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from collabtask.costs import (
    ENCODINGS,
    GRID8_STEPS,
    PWL16_ABS_ERROR,
    PWL16_REL_ERROR,
    Axis,
    CostEncodingError,
    CostFunction,
    decode_cost,
    encode_cost,
    encoded_size,
)
from collabtask.vehicles import VehicleBidder, VehicleState, load_vehicle_kinds, paper_task


@st.composite
def grids(draw: st.DrawFn) -> CostFunction:
    n_axes = draw(st.integers(0, 3))
    axes: list[Axis] = []
    for i in range(n_axes):
        if draw(st.booleans()):
            axes.append(Axis(f"h{i}", 0.0, 45.0, draw(st.integers(1, 9)), periodic=True))
        else:
            axes.append(Axis(f"t{i}", 0.0, 5.0, draw(st.integers(1, 140))))
    shape = tuple(a.count for a in axes)
    smooth = draw(st.booleans())
    if smooth and shape:
        base = draw(st.floats(0, 1e4))
        slope = draw(st.floats(0, 50))
        vals = base + slope * np.indices(shape).sum(axis=0).astype(float)
        holes = draw(hnp.arrays(np.bool_, shape))
        vals = np.where(holes, np.inf, vals)
    else:
        vals = draw(
            hnp.arrays(
                np.float64,
                shape,
                elements=st.one_of(st.floats(0, 6e4), st.just(math.inf)),
            )
        )
    return CostFunction(tuple(axes), vals)


def _estimator_outputs(n: int, seed: int) -> list[CostFunction]:
    """Real estimator output: random vehicles of every kind and random targets."""
    kinds = load_vehicle_kinds()
    rng = np.random.default_rng(seed)
    out = []
    names = sorted(kinds)
    for i in range(n):
        kind = kinds[names[i % len(names)]]
        reach = 100.0 * kind.max_speed * 0.6
        state = VehicleState.full(kind, *rng.uniform(-reach, reach, 2), float(rng.uniform(0, 360)))
        task = paper_task()
        target = tuple(rng.uniform(-reach / 2, reach / 2, 2))
        task = type(task)(
            kind=task.kind, location=target, axes=task.axes, capabilities=task.capabilities
        )  # type: ignore[arg-type]
        cf = VehicleBidder(kind, lambda s=state: s).cost(task, now=0.0, commitments=[])
        assert cf is not None
        out.append(cf)
    return out


@settings(max_examples=150, deadline=None)
@given(grids())
def test_pwl16_round_trip_within_stated_bound_and_infeasible_exact(cf: CostFunction) -> None:
    data = encode_cost(cf, "pwl16")
    back = decode_cost(cf.axes, data, "pwl16")
    inf = np.isinf(cf.values)
    assert np.array_equal(np.isinf(back.values), inf)
    if (~inf).any():
        bound = max(PWL16_REL_ERROR * float(cf.values[~inf].max()), PWL16_ABS_ERROR)
        assert np.abs(back.values[~inf] - cf.values[~inf]).max() <= bound


@settings(max_examples=100, deadline=None)
@given(grids())
def test_grid16_round_trip_within_half_precision(cf: CostFunction) -> None:
    back = decode_cost(cf.axes, encode_cost(cf, "grid16"), "grid16")
    inf = np.isinf(cf.values)
    assert np.array_equal(np.isinf(back.values), inf)
    err = np.abs(back.values[~inf] - cf.values[~inf])
    assert (err <= np.maximum(2.0**-11 * cf.values[~inf], 2.0**-24)).all()


def test_grid16_paper_grid_is_336_bytes() -> None:
    cf = CostFunction.constant(paper_task().axes, 40.0)
    assert len(encode_cost(cf, "grid16")) == 336


def test_pwl16_is_smaller_than_grid16_on_estimator_output() -> None:
    ratios = []
    for cf in _estimator_outputs(60, seed=3):
        ratios.append(len(encode_cost(cf, "pwl16")) / len(encode_cost(cf, "grid16")))
    assert max(ratios) < 1.0
    assert float(np.median(ratios)) < 0.5


def test_pwl16_keeps_an_all_infeasible_function_tiny() -> None:
    cf = CostFunction.infeasible(paper_task().axes)
    data = encode_cost(cf, "pwl16")
    assert len(data) == 5 + 8  # header + one infeasible run per heading line
    assert not decode_cost(cf.axes, data, "pwl16").feasible()


@settings(max_examples=200, deadline=None)
@given(grids(), st.data())
def test_pwl16_rejects_truncated_or_corrupted_bytes_cleanly(
    cf: CostFunction, data: st.DataObject
) -> None:
    blob = bytearray(encode_cost(cf, "pwl16"))
    cut = data.draw(st.integers(0, len(blob) - 1))
    with pytest.raises(CostEncodingError):
        decode_cost(cf.axes, bytes(blob[:cut]), "pwl16")
    with pytest.raises(CostEncodingError, match="trailing"):
        decode_cost(cf.axes, bytes(blob) + b"\x00", "pwl16")
    # Flipping any byte either still decodes to a valid cost function or is rejected.
    i = data.draw(st.integers(0, len(blob) - 1))
    blob[i] ^= data.draw(st.integers(1, 255))
    try:
        out = decode_cost(cf.axes, bytes(blob), "pwl16")
    except CostEncodingError:
        return
    assert out.shape == cf.shape


def test_unknown_encoding_is_reported() -> None:
    cf = CostFunction.constant(paper_task().axes, 1.0)
    assert set(ENCODINGS) >= {"grid16", "pwl16"}
    with pytest.raises(ValueError, match="unknown cost encoding"):
        encode_cost(cf, "zip")
    with pytest.raises(CostEncodingError, match="unknown cost encoding"):
        decode_cost(cf.axes, b"", "zip")


@settings(max_examples=150, deadline=None)
@given(grids())
def test_grid8_round_trip_within_half_a_step_of_the_feasible_range(cf: CostFunction) -> None:
    data = encode_cost(cf, "grid8")
    assert len(data) == encoded_size("grid8", cf.values.size) == 8 + cf.values.size
    back = decode_cost(cf.axes, data, "grid8")
    inf = np.isinf(cf.values)
    assert np.array_equal(np.isinf(back.values), inf)
    if (~inf).any():
        lo, hi = float(cf.values[~inf].min()), float(cf.values[~inf].max())
        # Half a step of the range between the stored bounds: float32s around lo and hi.
        lo32, hi32 = np.float32(lo), np.float32(hi)
        lo32 = lo32 if float(lo32) <= lo else np.nextafter(lo32, np.float32(-np.inf))
        hi32 = hi32 if float(hi32) >= hi else np.nextafter(hi32, np.float32(np.inf))
        bound = (float(hi32) - float(lo32)) / (2 * GRID8_STEPS) * (1 + 1e-12)
        assert np.abs(back.values[~inf] - cf.values[~inf]).max() <= bound
        assert back.values[~inf].min() >= 0.0


def test_grid8_is_half_of_grid16_on_a_fine_grid() -> None:
    axes = (Axis("time", 0.0, 1.0, 101), Axis.heading(45.0))
    cf = _estimator_outputs(1, seed=5)[0]
    fine = CostFunction(axes, np.linspace(20.0, 400.0, 808).reshape(101, 8))
    assert len(encode_cost(fine, "grid16")) == 1616
    assert len(encode_cost(fine, "grid8")) == 816
    assert encoded_size("grid16", 808) == 1616
    assert encoded_size("pwl16", 808) is None
    assert len(encode_cost(cf, "grid8")) == 8 + 168


@settings(max_examples=150, deadline=None)
@given(grids(), st.data())
def test_grid8_rejects_truncated_or_corrupted_bytes_cleanly(
    cf: CostFunction, data: st.DataObject
) -> None:
    blob = bytearray(encode_cost(cf, "grid8"))
    cut = data.draw(st.integers(0, len(blob) - 1))
    with pytest.raises(CostEncodingError, match="expected"):
        decode_cost(cf.axes, bytes(blob[:cut]), "grid8")
    with pytest.raises(CostEncodingError, match="expected"):
        decode_cost(cf.axes, bytes(blob) + b"\x00", "grid8")
    i = data.draw(st.integers(0, len(blob) - 1))
    blob[i] ^= data.draw(st.integers(1, 255))
    try:
        out = decode_cost(cf.axes, bytes(blob), "grid8")
    except CostEncodingError:
        return
    assert out.shape == cf.shape
    assert (out.values >= 0).all()


@pytest.mark.parametrize(("lo", "hi"), [(-1.0, 2.0), (3.0, 2.0), (math.nan, 1.0), (0.0, math.inf)])
def test_grid8_refuses_bad_bounds(lo: float, hi: float) -> None:
    import struct

    axes = (Axis("time", 0.0, 1.0, 3),)
    with pytest.raises(CostEncodingError, match="bad bounds"):
        decode_cost(axes, struct.pack("<ff", lo, hi) + bytes(3), "grid8")
