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

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, CostFunction):
            return NotImplemented
        return self._axes == other._axes and bool(np.array_equal(self._values, other._values))

    def __hash__(self) -> int:
        return hash((self._axes, self._values.tobytes()))

    def __repr__(self) -> str:
        dims = " x ".join(f"{a.name}[{a.count}]" for a in self._axes)
        return f"CostFunction({dims}, min={self.min():.3g})"
