"""The vehicle's Cost Estimator as the protocol node sees it (paper Figure 2).

Theory of operation
-------------------
:class:`VehicleBidder` implements :class:`collabtask.tasks.Bidder`.  For a
solicited task it returns a :class:`~collabtask.costs.CostFunction` over
exactly ``task.axes`` (paper Section 3: cost over performance time and
approach heading), built from:

1. **Capabilities** -- a task needing a capability the kind lacks gets
   ``None``: no bid at all.
2. **Pending tasks** (``commitments``) -- the vehicle is free only after its
   last pending task: its time + duration, starting again from that target on
   the awarded heading.  Alternatively it may drop every commitment of
   strictly lower priority than the new task and pay
   ``Preferences.displacement_penalty`` for each; the bid is the pointwise
   cheaper of the two plans, and :meth:`VehicleBidder.displaced` tells the
   node which tasks an award at given values would displace.
3. **Effort** -- the estimator's shortest approach per heading gives the
   earliest arrival; fuel and distance for every later time (Figure 4's
   tower and surface).
4. **Waiting** -- ``wait_weight`` per second past the vehicle's earliest
   arrival over all headings of the grid (Figure 6: costs rise with delay).
5. **Consumables** -- a point is infeasible if it would leave less than the
   kind's fuel reserve; a task consuming more payload than is left (after
   pending tasks) is infeasible everywhere.
6. **Preferences** -- operator weights, forbidden headings and times, and a
   multiplier per task kind; replace :attr:`VehicleBidder.preferences` at any
   time and the next bid uses them.

Units: metres, seconds (absolute mission clock), degrees (0 = +x,
counter-clockwise, the direction of motion when crossing the target), fuel in
the kind's unit.  Cost is dimensionless "cost units".
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
import numpy.typing as npt

from collabtask.costs import Axis, CostFunction, FloatArray
from collabtask.tasks import Commitment, ExecutableTask

from ._estimators import Approach, CostEstimator, Pose, get_estimator
from ._kinds import VehicleKind

__all__ = ["Preferences", "VehicleBidder", "VehicleState"]

# Headings tried when a task has no heading axis: the vehicle picks its best.
_FREE_HEADINGS = np.arange(0.0, 360.0, 10.0)
# Arrival-time slack (s) so that an arrival exactly at a sample is feasible.
_TIME_EPS = 1e-6


def _frozen(m: Mapping[str, float] | None) -> Mapping[str, float]:
    return MappingProxyType({k: float(v) for k, v in (m or {}).items()})


@dataclass(frozen=True, slots=True)
class VehicleState:
    """Where a vehicle is and what it has left, at mission time ``time``."""

    x: float
    """Position east, metres."""
    y: float
    """Position north, metres."""
    heading: float
    """Direction of motion, degrees (0 = +x, counter-clockwise)."""
    fuel: float
    """Fuel or battery left, in the kind's fuel unit."""
    payload: Mapping[str, float] = field(default_factory=lambda: _frozen(None))
    """Consumables on board, e.g. ``{"bomb": 2}``."""
    time: float = 0.0
    """Mission time (s) the state refers to."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "payload", _frozen(self.payload))
        for name in ("x", "y", "heading", "time"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"VehicleState.{name} must be finite")
        if not self.fuel >= 0:
            raise ValueError(f"VehicleState.fuel must be >= 0, got {self.fuel}")

    @property
    def pose(self) -> Pose:
        return Pose(self.x, self.y, self.heading)

    @classmethod
    def full(
        cls, kind: VehicleKind, x: float, y: float, heading: float, time: float = 0.0
    ) -> VehicleState:
        """A vehicle of ``kind`` at a pose with a full tank and its default load-out."""
        fuel = kind.fuel_capacity if math.isfinite(kind.fuel_capacity) else 1e12
        return cls(x, y, heading, fuel, dict(kind.payload), time)


def _check_windows(name: str, windows: tuple[tuple[float, float], ...]) -> None:
    for w in windows:
        if len(w) != 2 or not all(math.isfinite(v) for v in w):
            raise ValueError(f"Preferences.{name}: each window must be two finite numbers")


@dataclass(frozen=True, slots=True)
class Preferences:
    """Operator preferences shaping a vehicle's bids (paper Section 1 and 6).

    Frozen: change them with ``bidder.preferences = dataclasses.replace(...)``
    or :meth:`VehicleBidder.update_preferences`.
    """

    fuel_weight: float = 1.0
    """Cost per fuel unit burned."""
    distance_weight: float = 5.0
    """Cost per kilometre travelled."""
    wait_weight: float = 1.0
    """Cost per second of delay past the earliest arrival on any heading (Figure 6)."""
    time_weight: float = 0.0
    """Cost per second from now to the performance time (urgency)."""
    kind_multiplier: Mapping[str, float] = field(default_factory=lambda: _frozen(None))
    """Cost multiplier per task kind name (> 1: prefer not to; < 1: eager)."""
    forbidden_headings: tuple[tuple[float, float], ...] = ()
    """Approach-heading windows ``(lo, hi)`` in degrees, counter-clockwise from lo, closed."""
    forbidden_times: tuple[tuple[float, float], ...] = ()
    """Absolute performance-time windows ``(lo, hi)`` in seconds, closed."""
    displacement_penalty: float = 100.0
    """Cost of displacing one lower-priority pending task."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind_multiplier", _frozen(self.kind_multiplier))
        object.__setattr__(
            self, "forbidden_headings", tuple(tuple(w) for w in self.forbidden_headings)
        )
        object.__setattr__(self, "forbidden_times", tuple(tuple(w) for w in self.forbidden_times))
        for name in (
            "fuel_weight",
            "distance_weight",
            "wait_weight",
            "time_weight",
            "displacement_penalty",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"Preferences.{name} must be a finite number >= 0, got {v}")
        for k, m in self.kind_multiplier.items():
            if not (math.isfinite(m) and m >= 0):
                raise ValueError(f"Preferences.kind_multiplier[{k!r}] must be finite and >= 0")
        _check_windows("forbidden_headings", self.forbidden_headings)
        _check_windows("forbidden_times", self.forbidden_times)


@dataclass(frozen=True, slots=True)
class _Ready:
    """When and where the vehicle is free to start a new task, and what it has left."""

    pose: Pose
    time: float
    fuel: float
    payload: Mapping[str, float]


def _in_heading_windows(
    h: FloatArray, windows: tuple[tuple[float, float], ...]
) -> npt.NDArray[np.bool_]:
    bad = np.zeros(np.shape(h), dtype=bool)
    for lo, hi in windows:
        span = (hi - lo) % 360.0
        if hi - lo >= 360.0:
            bad |= True
        else:
            bad |= ((h - lo) % 360.0) <= span + 1e-9
    return bad


class VehicleBidder:
    """A vehicle's cost estimator: implements :class:`collabtask.tasks.Bidder`.

    ``state`` is called on every bid so the bid reflects where the vehicle is
    now.  ``estimator`` overrides the kind's estimator name.
    """

    def __init__(
        self,
        kind: VehicleKind,
        state: Callable[[], VehicleState],
        *,
        estimator: str | None = None,
        preferences: Preferences | None = None,
    ) -> None:
        self._kind = kind
        self._state = state
        self._estimator: CostEstimator = get_estimator(estimator or kind.estimator)
        self._preferences = preferences or Preferences()

    @property
    def kind(self) -> VehicleKind:
        return self._kind

    @property
    def estimator(self) -> CostEstimator:
        return self._estimator

    @property
    def preferences(self) -> Preferences:
        """The operator's current preferences (assignable at runtime)."""
        return self._preferences

    @preferences.setter
    def preferences(self, prefs: Preferences) -> None:
        if not isinstance(prefs, Preferences):
            raise TypeError(f"expected Preferences, got {type(prefs).__name__}")
        self._preferences = prefs

    def update_preferences(self, **changes: object) -> Preferences:
        """Replace some preference fields (validated) and return the new preferences."""
        self._preferences = dataclasses.replace(self._preferences, **changes)  # type: ignore[arg-type]
        return self._preferences

    # -- Bidder protocol -----------------------------------------------------

    def can_perform(self, task: ExecutableTask) -> bool:
        """Whether the kind has every capability ``task`` needs."""
        return task.capabilities <= self._kind.capabilities

    def cost(
        self, task: ExecutableTask, *, now: float, commitments: Sequence[Commitment]
    ) -> CostFunction | None:
        """The cost function over ``task.axes`` (``None``: cannot do this kind of task)."""
        if not self.can_perform(task):
            return None
        best: CostFunction | None = None
        for cf, _ in self._options(task, now, commitments):
            best = cf if best is None else best.minimum(cf)
        return best

    def options(
        self, task: ExecutableTask, *, now: float, commitments: Sequence[Commitment]
    ) -> list[tuple[CostFunction, list[str]]]:
        """The ways to fit ``task`` in, each with the ids of the pending tasks it displaces.

        After every pending task (no ids), and, when some pending tasks have a
        lower priority, instead of those.  :meth:`cost` is their minimum.
        """
        if not self.can_perform(task):
            return []
        return self._options(task, now, commitments)

    def displaced(
        self,
        task: ExecutableTask,
        values: Mapping[str, float],
        *,
        commitments: Sequence[Commitment],
    ) -> list[str]:
        """Ids of pending tasks an award of ``task`` at ``values`` would displace.

        Empty when the vehicle can do it after its pending tasks at no more
        cost than by displacing (or when it cannot do it at all).
        """
        if not self.can_perform(task):
            return []
        now = self._state().time
        best_cost, best_ids = math.inf, list[str]()
        for cf, ids in self._options(task, now, commitments):
            point = {a.name: float(values.get(a.name, a.start)) for a in cf.axes}
            c = cf.interpolate(point)
            if c < best_cost:
                best_cost, best_ids = c, ids
        return best_ids

    def earliest_arrival(
        self,
        task: ExecutableTask,
        headings: Sequence[float],
        *,
        now: float,
        commitments: Sequence[Commitment] = (),
    ) -> FloatArray:
        """Earliest absolute time (s) the vehicle can cross the target on each heading.

        Only the plan that keeps every pending task is considered.
        """
        ready = self._ready(self._state(), now, commitments)
        app = self._approach(ready.pose, task.location, np.asarray(headings, dtype=np.float64))
        return np.asarray(ready.time + app.min_duration, dtype=np.float64)

    # -- internals ------------------------------------------------------------

    def _approach(self, pose: Pose, target: tuple[float, float], headings: FloatArray) -> Approach:
        return self._estimator.approach(
            kind=self._kind,
            start=pose,
            target=(float(target[0]), float(target[1])),
            headings=headings,
        )

    def _busy_fuel(self, duration: float) -> float:
        # While performing a task an aircraft that cannot stop keeps flying.
        rate = self._kind.burn_rate if self._kind.min_speed > 0 else self._kind.burn_idle
        return rate * max(duration, 0.0)

    def _ready(self, state: VehicleState, now: float, commitments: Sequence[Commitment]) -> _Ready:
        """Chain the pending tasks in time order from the current state."""
        pose, t, fuel = state.pose, max(now, state.time), state.fuel
        payload = dict(state.payload)
        order = sorted(commitments, key=lambda c: c.values.get("time", math.inf))
        for c in order:
            if "heading" in c.values:
                hs = np.asarray([float(c.values["heading"])])
            else:
                hs = _FREE_HEADINGS
            app = self._approach(pose, c.task.location, hs)
            k = int(np.argmin(app.min_duration))
            t_arr = float(c.values.get("time", t + app.min_duration[k]))
            dur = max(t_arr - t, float(app.min_duration[k]))
            f, _ = self._estimator.effort(kind=self._kind, approach=app, duration=np.asarray(dur))
            fuel -= float(np.ravel(f)[k]) + self._busy_fuel(c.task.duration)
            for item, amount in c.task.consumes.items():
                payload[item] = payload.get(item, 0.0) - amount
            x, y, h = float(c.task.location[0]), float(c.task.location[1]), float(hs[k])
            if self._kind.min_speed > 0:
                # It cannot stop: while performing, it flies on straight at min speed.
                run = self._kind.min_speed * c.task.duration
                x, y = x + run * math.cos(math.radians(h)), y + run * math.sin(math.radians(h))
            pose = Pose(x, y, h)
            t = max(t, t_arr) + c.task.duration
        return _Ready(pose, t, fuel, payload)

    def _options(
        self, task: ExecutableTask, now: float, commitments: Sequence[Commitment]
    ) -> list[tuple[CostFunction, list[str]]]:
        state = self._state()
        plans = [(list(commitments), list[str](), 0.0)]
        lower = [c for c in commitments if c.task.priority < task.priority]
        if lower:
            keep = [c for c in commitments if c.task.priority >= task.priority]
            ids = [c.task_id for c in lower]
            plans.append((keep, ids, self._preferences.displacement_penalty * len(ids)))
        out = []
        for keep, ids, penalty in plans:
            ready = self._ready(state, now, keep)
            cf = self._grid(task, ready, now)
            out.append((cf + penalty if penalty else cf, ids))
        return out

    def _grid(self, task: ExecutableTask, ready: _Ready, now: float) -> CostFunction:
        axes = tuple(task.axes)
        names = [a.name for a in axes]
        shape = tuple(a.count for a in axes)
        for item, amount in task.consumes.items():
            if ready.payload.get(item, 0.0) < amount - 1e-9:
                return CostFunction.infeasible(axes)
        t_axis: Axis | None = axes[names.index("time")] if "time" in names else None
        h_axis: Axis | None = axes[names.index("heading")] if "heading" in names else None
        headings = h_axis.values() if h_axis is not None else _FREE_HEADINGS
        prefs, kind = self._preferences, self._kind

        app = self._approach(ready.pose, task.location, headings)
        earliest = ready.time + app.min_duration  # (H,)
        times = t_axis.values()[:, None] if t_axis is not None else earliest[None, :]  # (T,1)|(1,H)
        feasible = times - earliest >= -_TIME_EPS  # (T, H)
        # Waiting is measured from the earliest arrival on any heading: at a
        # given time a shorter path that then waits must not look worse than a
        # longer path that arrives just in time (both burn the same time).
        delay = times - float(earliest.min())
        duration = np.maximum(times - ready.time, app.min_duration)
        fuel, distance = self._estimator.effort(kind=kind, approach=app, duration=duration)
        fuel_needed = fuel + self._busy_fuel(task.duration)
        feasible &= ready.fuel - fuel_needed >= kind.fuel_reserve - 1e-9
        cost = (
            prefs.fuel_weight * fuel
            + prefs.distance_weight * distance / 1000.0
            + prefs.wait_weight * np.maximum(delay, 0.0)
            + prefs.time_weight * np.maximum(times - now, 0.0)
        )
        if prefs.forbidden_times:
            bad_t = np.zeros(np.shape(times), dtype=bool)
            for lo, hi in prefs.forbidden_times:
                bad_t |= (times >= lo - 1e-9) & (times <= hi + 1e-9)
            feasible &= ~bad_t
        if prefs.forbidden_headings:
            feasible &= ~_in_heading_windows(headings, prefs.forbidden_headings)[None, :]
        cost = np.where(feasible, cost, np.inf) * prefs.kind_multiplier.get(task.kind, 1.0)
        cost = np.where(feasible, cost, np.inf)  # 0 * inf guard for a zero multiplier
        if h_axis is None:
            cost = cost.min(axis=1, keepdims=True)
        # cost is (T or 1, H or 1); lay it out in the task's axis order, constant
        # along any axis this estimator does not model.
        present = [n for n in names if n in ("time", "heading")]
        if present == ["heading", "time"]:
            cost = cost.T
        expand = [a.count if a.name in ("time", "heading") else 1 for a in axes]
        return CostFunction(axes, np.broadcast_to(cost.reshape(expand), shape))
