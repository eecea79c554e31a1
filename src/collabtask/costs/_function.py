"""Cost functions: a vehicle's cost to perform a task as a sampled function of constraints.

Theory of operation
-------------------
The paper's central idea (Section 3) is that a bid is not a number but a
multi-dimensional function of the task's constraint values: for the
three-phase mission, cost over (performance time, approach heading).  Here a
:class:`CostFunction` is a dense grid of samples over named, regularly spaced
:class:`Axis` objects.  ``inf`` marks infeasible points (the "central tower"
of the paper's Figure 4: times a vehicle cannot make).

Conventions used throughout collabtask:

* ``time`` axes are absolute mission-clock seconds (the protocol's ``now``).
* ``heading`` axes are degrees in the mathematical convention the paper's
  Figure 7 uses: 0 = moving in +x (right), 90 = +y (up), counter-clockwise;
  they are periodic with period 360.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["Axis", "CostFunction", "FloatArray"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Axis:
    """One regularly sampled constraint axis of a cost function."""

    name: str
    """Constraint name, e.g. ``"time"`` or ``"heading"``."""
    start: float
    """Value of the first sample."""
    step: float
    """Spacing between samples (> 0)."""
    count: int
    """Number of samples (>= 1)."""
    periodic: bool = False
    """Whether the axis wraps (headings: ``count * step`` is the period)."""

    def __post_init__(self) -> None:
        if not self.name:
            raise ValueError("axis name must not be empty")
        if self.count < 1:
            raise ValueError(f"axis {self.name!r}: count must be >= 1, got {self.count}")
        if not (math.isfinite(self.step) and self.step > 0):
            raise ValueError(
                f"axis {self.name!r}: step must be a finite number > 0, got {self.step}"
            )
        if not math.isfinite(self.start):
            raise ValueError(f"axis {self.name!r}: start must be finite, got {self.start}")

    @property
    def stop(self) -> float:
        """Value of the last sample."""
        return self.start + self.step * (self.count - 1)

    @property
    def period(self) -> float:
        """Period of a periodic axis (``count * step``)."""
        return self.step * self.count

    def values(self) -> FloatArray:
        """The sample values along this axis."""
        return self.start + self.step * np.arange(self.count, dtype=np.float64)

    def value(self, index: int) -> float:
        """The value of sample ``index``."""
        return self.start + self.step * index

    def nearest_index(self, value: float) -> int:
        """Index of the sample nearest ``value`` (wrapping on periodic axes, clamped otherwise)."""
        pos = (value - self.start) / self.step
        if self.periodic:
            return round(pos) % self.count
        return min(max(round(pos), 0), self.count - 1)

    @classmethod
    def time(cls, start: float, stop: float, step: float) -> Axis:
        """A time axis sampled every ``step`` seconds from ``start`` to ``stop`` inclusive."""
        count = math.floor((stop - start) / step + 1e-9) + 1
        return cls("time", start, step, count, periodic=False)

    @classmethod
    def heading(cls, step: float = 45.0, start: float = 0.0) -> Axis:
        """A periodic heading axis in degrees (``360 / step`` samples)."""
        count = round(360.0 / step)
        if not math.isclose(count * step, 360.0):
            raise ValueError(f"heading step {step} does not divide 360")
        return cls("heading", start, step, count, periodic=True)


class CostFunction:
    """A cost sampled on a regular grid over named axes; ``inf`` = infeasible.

    ``values`` has one dimension per axis, in axis order.  Instances are
    immutable: the array is copied on construction and marked read-only.
    """

    __slots__ = ("_axes", "_values")

    def __init__(self, axes: tuple[Axis, ...] | list[Axis], values: npt.ArrayLike) -> None:
        axes = tuple(axes)
        arr = np.array(values, dtype=np.float64)
        shape = tuple(a.count for a in axes)
        if arr.shape != shape:
            raise ValueError(f"values have shape {arr.shape}, axes need {shape}")
        names = [a.name for a in axes]
        if len(set(names)) != len(names):
            raise ValueError(f"axis names must be distinct, got {names}")
        if np.isnan(arr).any():
            raise ValueError("cost values must not be NaN (use inf for infeasible)")
        if (arr < 0).any():
            raise ValueError("cost values must be >= 0")
        arr.setflags(write=False)
        self._axes = axes
        self._values = arr

    @property
    def axes(self) -> tuple[Axis, ...]:
        return self._axes

    @property
    def values(self) -> FloatArray:
        return self._values

    @property
    def shape(self) -> tuple[int, ...]:
        return self._values.shape

    @property
    def axis_names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self._axes)

    def axis(self, name: str) -> Axis:
        """The axis called ``name`` (KeyError if absent)."""
        for a in self._axes:
            if a.name == name:
                return a
        raise KeyError(name)

    def axis_index(self, name: str) -> int:
        for i, a in enumerate(self._axes):
            if a.name == name:
                return i
        raise KeyError(name)

    def feasible(self) -> bool:
        """Whether any point is feasible."""
        return bool(np.isfinite(self._values).any())

    def min(self) -> float:
        """The minimum cost over all points (``inf`` when nothing is feasible)."""
        return float(self._values.min()) if self._values.size else math.inf

    def argmin(self) -> dict[str, float]:
        """Constraint values of the cheapest sample (first in C order on ties)."""
        flat = int(np.argmin(self._values))
        idx = np.unravel_index(flat, self.shape)
        return {a.name: a.value(int(i)) for a, i in zip(self._axes, idx, strict=True)}

    def sample(self, indices: Mapping[str, int]) -> float:
        """The stored sample at integer ``indices`` (one per axis)."""
        return float(self._values[tuple(indices[a.name] for a in self._axes)])

    def iter_points(self) -> Iterator[tuple[dict[str, float], float]]:
        """Every (constraint values, cost) pair of the grid, in C order."""
        for idx in np.ndindex(*self.shape):
            yield (
                {a.name: a.value(i) for a, i in zip(self._axes, idx, strict=True)},
                float(self._values[idx]),
            )

    # -- construction helpers -------------------------------------------------

    @classmethod
    def constant(cls, axes: tuple[Axis, ...] | list[Axis], value: float) -> CostFunction:
        """A cost function equal to ``value`` everywhere (``inf``: nothing feasible)."""
        axes = tuple(axes)
        return cls(axes, np.full(tuple(a.count for a in axes), float(value)))

    @classmethod
    def infeasible(cls, axes: tuple[Axis, ...] | list[Axis]) -> CostFunction:
        """A cost function with no feasible point (a bid that says "not now")."""
        return cls.constant(axes, math.inf)

    def feasible_mask(self) -> npt.NDArray[np.bool_]:
        """Boolean array, ``True`` where the point is feasible (finite cost)."""
        return np.isfinite(self._values)

    # -- interpolation --------------------------------------------------------

    def interpolate(self, point: Mapping[str, float]) -> float:
        """Multilinear interpolation of the cost at ``point`` (one value per axis).

        Periodic axes wrap (a heading of 350 deg lies between the samples at
        315 and 0).  On a non-periodic axis a value outside the sampled range
        (beyond a tolerance of 1e-9 steps) is infeasible: the bidder made no
        statement there.  If any neighbour with a non-zero weight is
        infeasible the result is ``inf``: the paper's cost surfaces are only
        trusted between feasible samples (Section 3).
        """
        missing = [a.name for a in self._axes if a.name not in point]
        if missing:
            raise KeyError(f"interpolate: no value for axes {missing}")
        arrays = {a.name: np.asarray([float(point[a.name])]) for a in self._axes}
        return float(self.interpolate_many(arrays)[0])

    def interpolate_many(self, points: Mapping[str, npt.ArrayLike]) -> FloatArray:
        """Vectorised :meth:`interpolate`: ``points`` maps each axis name to an array.

        The arrays are broadcast together; the result has their broadcast shape.
        """
        coords = np.broadcast_arrays(
            *[np.asarray(points[a.name], dtype=np.float64) for a in self._axes]
        )
        out_shape = coords[0].shape if coords else ()
        lo_idx: list[npt.NDArray[np.intp]] = []
        hi_idx: list[npt.NDArray[np.intp]] = []
        fracs: list[FloatArray] = []
        outside = np.zeros(out_shape, dtype=bool)
        for a, c in zip(self._axes, coords, strict=True):
            pos = (c - a.start) / a.step
            if a.periodic:
                pos = np.mod(pos, a.count)
                lo = np.floor(pos)
                frac = pos - lo
                lo_i = lo.astype(np.intp) % a.count
                hi_i = (lo_i + 1) % a.count
            else:
                tol = 1e-9
                outside |= (pos < -tol) | (pos > a.count - 1 + tol) | ~np.isfinite(pos)
                pos = np.clip(np.nan_to_num(pos), 0.0, a.count - 1)
                lo = np.minimum(np.floor(pos), max(a.count - 2, 0))
                frac = pos - lo
                lo_i = lo.astype(np.intp)
                hi_i = np.minimum(lo_i + 1, a.count - 1)
                if a.count == 1:
                    frac = np.zeros_like(frac)
            # Snap tiny fractions so a point on a sample ignores its neighbour.
            frac = np.where(frac < 1e-12, 0.0, np.where(frac > 1 - 1e-12, 1.0, frac))
            lo_idx.append(lo_i)
            hi_idx.append(hi_i)
            fracs.append(frac)
        total = np.zeros(out_shape, dtype=np.float64)
        for corner in range(1 << len(self._axes)):
            weight = np.ones(out_shape, dtype=np.float64)
            idx: list[npt.NDArray[np.intp]] = []
            for d in range(len(self._axes)):
                if corner >> d & 1:
                    weight = weight * fracs[d]
                    idx.append(hi_idx[d])
                else:
                    weight = weight * (1.0 - fracs[d])
                    idx.append(lo_idx[d])
            v = self._values[tuple(idx)] if idx else np.full(out_shape, self._values[()])
            # 0 * inf is NaN; a zero-weight corner must not contribute at all.
            total = total + weight * np.where(weight > 0, v, 0.0)
        return np.where(outside, np.inf, total)

    # -- reductions and slices (the paper's Figures 5 and 6) ------------------

    def min_over(self, *names: str) -> CostFunction:
        """Minimum over the named axes, which are removed (Figure 5: min cost per heading)."""
        if not names:
            raise ValueError("min_over needs at least one axis name")
        dims = tuple(sorted(self.axis_index(n) for n in names))
        axes = tuple(a for i, a in enumerate(self._axes) if i not in dims)
        return CostFunction(axes, np.min(self._values, axis=dims))

    def argmin_over(self, name: str) -> FloatArray:
        """For every point of the remaining axes, the value of ``name`` minimising the cost.

        Where nothing is feasible the result is NaN.
        """
        d = self.axis_index(name)
        a = self._axes[d]
        best = np.argmin(self._values, axis=d)
        vals = a.start + a.step * best.astype(np.float64)
        return np.where(np.isfinite(np.min(self._values, axis=d)), vals, np.nan)

    def slice(self, name: str, value: float) -> CostFunction:
        """The cost function at ``name = value`` with that axis removed (Figure 6).

        Between samples the slice is interpolated linearly (wrapping on a
        periodic axis); outside a non-periodic axis' range it is infeasible.
        """
        d = self.axis_index(name)
        a = self._axes[d]
        pos = (float(value) - a.start) / a.step
        rest = tuple(x for i, x in enumerate(self._axes) if i != d)
        if a.periodic:
            pos %= a.count
        elif pos < -1e-9 or pos > a.count - 1 + 1e-9:
            return CostFunction.infeasible(rest)
        else:
            pos = min(max(pos, 0.0), a.count - 1.0)
        lo = math.floor(pos)
        frac = pos - lo
        if frac < 1e-12 or a.count == 1:
            return CostFunction(rest, np.take(self._values, lo % a.count, axis=d))
        if frac > 1 - 1e-12:
            return CostFunction(rest, np.take(self._values, (lo + 1) % a.count, axis=d))
        v0 = np.take(self._values, lo % a.count, axis=d)
        v1 = np.take(self._values, (lo + 1) % a.count, axis=d)
        return CostFunction(rest, (1 - frac) * v0 + frac * v1)

    # -- arithmetic ----------------------------------------------------------

    def _check_same_axes(self, other: CostFunction) -> None:
        if other._axes != self._axes:
            raise ValueError(
                f"cost functions are over different axes: {self._axes} vs {other._axes}"
            )

    def __add__(self, other: CostFunction | float) -> CostFunction:
        """Pointwise sum with a scalar (>= -min cost) or a cost function on the same axes."""
        if isinstance(other, CostFunction):
            self._check_same_axes(other)
            return CostFunction(self._axes, self._values + other._values)
        if isinstance(other, int | float) and not isinstance(other, bool):
            return CostFunction(self._axes, self._values + float(other))
        return NotImplemented

    __radd__ = __add__

    def scale(self, factor: float) -> CostFunction:
        """Multiply every cost by ``factor`` (>= 0); infeasible stays infeasible."""
        factor = float(factor)
        if not (factor >= 0 and math.isfinite(factor)):
            raise ValueError(f"scale factor must be finite and >= 0, got {factor}")
        finite = np.isfinite(self._values)
        vals = np.where(finite, np.where(finite, self._values, 0.0) * factor, np.inf)
        return CostFunction(self._axes, vals)

    def __mul__(self, factor: float) -> CostFunction:
        if isinstance(factor, int | float) and not isinstance(factor, bool):
            return self.scale(factor)
        return NotImplemented

    __rmul__ = __mul__

    def minimum(self, other: CostFunction) -> CostFunction:
        """Pointwise minimum with a cost function on the same axes (the cheaper option)."""
        self._check_same_axes(other)
        return CostFunction(self._axes, np.minimum(self._values, other._values))

    def mask(self, keep: npt.ArrayLike) -> CostFunction:
        """Infeasible wherever ``keep`` (broadcastable to the grid) is false."""
        keep_arr = np.broadcast_to(np.asarray(keep, dtype=bool), self.shape)
        return CostFunction(self._axes, np.where(keep_arr, self._values, np.inf))

    def restrict(self, name: str, lo: float, hi: float) -> CostFunction:
        """Infeasible outside ``lo <= name <= hi``; the axes are unchanged.

        On a periodic axis the window runs counter-clockwise from ``lo`` to
        ``hi`` and may wrap (``restrict("heading", 300, 30)`` keeps 300..360
        and 0..30).  A time window (the TimeWindow constraint) is the common use.
        """
        d = self.axis_index(name)
        a = self._axes[d]
        v = a.values()
        eps = 1e-9 * a.step
        if a.periodic:
            span = (hi - lo) % a.period
            keep_1d = ((v - lo) % a.period) <= span + eps
            if math.isclose(hi - lo, a.period) or hi - lo > a.period:
                keep_1d = np.ones_like(v, dtype=bool)
        else:
            keep_1d = (v >= lo - eps) & (v <= hi + eps)
        shape = [1] * len(self._axes)
        shape[d] = a.count
        return self.mask(keep_1d.reshape(shape))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, CostFunction):
            return NotImplemented
        return self._axes == other._axes and bool(np.array_equal(self._values, other._values))

    def __hash__(self) -> int:
        return hash((self._axes, self._values.tobytes()))

    def __repr__(self) -> str:
        dims = " x ".join(f"{a.name}[{a.count}]" for a in self._axes)
        return f"CostFunction({dims}, min={self.min():.3g})"
