"""The Execution Subsystem seam (paper Figure 2) for simulated vehicles.

A :class:`VehicleExecutor` stands for one vehicle's body: it owns the
vehicle's physical state, supplies the node's cost estimator (a
:class:`collabtask.tasks.Bidder` that may read that state), hears the node's
``TaskAssigned`` / ``TaskReleased`` events and, when the vehicle actually
crosses a target, calls :meth:`ExecutorHost.perform` — which reports
``Executing`` to the node and records the ground-truth execution the
simulator's report counts.

The simulator hands each executor an :class:`ExecutorHost`: the clock
(``now``, ``call_at``) bound to that vehicle's incarnation, so callbacks of a
lost vehicle silently never run.  A kinematic executor (fixed-wing Dubins
flight, issue 5) plugs in through :data:`EXECUTORS` by vehicle kind: it
schedules its own control ticks with ``call_at`` and calls ``perform`` with
the heading it actually flew; nothing in the simulator core changes.

:class:`StaticExecutor` is the simple executor: the vehicle "executes" at the
assigned time on the assigned heading if it is still alive and the task was
not released in between.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Callable, Mapping
from typing import Protocol

from collabtask.tasks import Bidder, ExecutableTask
from collabtask.vehicles import VehicleBidder, VehicleKind, VehicleState, load_vehicle_kinds

from ._bidder import DistanceDelayBidder
from ._scenario import Vehicle

__all__ = [
    "EXECUTORS",
    "SIMPLE_KIND",
    "ExecutorFactory",
    "ExecutorHost",
    "StaticExecutor",
    "VehicleExecutor",
    "default_bidder",
    "known_kinds",
    "vehicle_kind_of",
]


class ExecutorHost(Protocol):
    """What the simulator offers one vehicle's executor (bound to one incarnation)."""

    @property
    def now(self) -> float:
        """Current mission time."""
        ...

    @property
    def vehicle_id(self) -> str: ...

    def call_at(self, when: float, fn: Callable[[float], None]) -> None:
        """Call ``fn(now)`` at ``when`` (clamped to now) unless the vehicle is lost first."""
        ...

    def perform(self, task_id: str, *, heading: float | None = None) -> None:
        """The vehicle performs ``task_id`` now: report ``Executing`` and record it."""
        ...

    def fail(self, task_id: str, reason: str) -> None:
        """The vehicle cannot perform ``task_id`` as assigned: report ``ExecutionFailed``.

        The node gives the task back to the team (a re-offer) instead of the
        vehicle crossing late or never.
        """
        ...


class VehicleExecutor(Protocol):
    """One simulated vehicle's execution subsystem."""

    @property
    def bidder(self) -> Bidder | None:
        """The cost estimator its node bids with (``None``: it never bids)."""
        ...

    def assigned(self, task_id: str, task: ExecutableTask, values: Mapping[str, float]) -> None:
        """The node was awarded ``task_id`` with constraint ``values`` (may repeat: re-award)."""
        ...

    def released(self, task_id: str, reason: str) -> None:
        """The node no longer holds ``task_id`` (retracted, displaced, resolved to another)."""
        ...

    def stop(self) -> None:
        """The vehicle is lost: forget everything (the host drops its callbacks anyway)."""
        ...


ExecutorFactory = Callable[[Vehicle, ExecutorHost], VehicleExecutor]
"""Builds the executor of one vehicle incarnation from its scenario entry and host."""

SIMPLE_KIND = "simple"
"""Vehicle kind that bids with the stand-in :class:`DistanceDelayBidder` (no kinematics)."""


@functools.cache
def _packaged_kinds() -> Mapping[str, VehicleKind]:
    return load_vehicle_kinds()


def known_kinds() -> frozenset[str]:
    """Vehicle kind names a scenario may use: the packaged kinds plus ``"simple"``."""
    return frozenset(_packaged_kinds()) | {SIMPLE_KIND}


def vehicle_kind_of(vehicle: Vehicle) -> VehicleKind | None:
    """The packaged kind of ``vehicle`` with its scenario overrides; ``None`` for ``"simple"``.

    ``speed`` overrides the kind's ``max_speed`` (lowering ``min_speed`` if
    needed) and ``capabilities`` its capabilities.
    """
    if vehicle.kind == SIMPLE_KIND:
        return None
    kind = _packaged_kinds()[vehicle.kind]
    changes: dict[str, object] = {}
    if vehicle.capabilities is not None:
        changes["capabilities"] = frozenset(vehicle.capabilities)
    if vehicle.speed is not None:
        changes["max_speed"] = vehicle.speed
        changes["min_speed"] = min(kind.min_speed, vehicle.speed)
    return kind.replace(**changes) if changes else kind


def default_bidder(
    vehicle: Vehicle,
    clock: Callable[[], float],
    *,
    state: Callable[[], VehicleState] | None = None,
) -> Bidder:
    """The cost estimator of a vehicle.

    Packaged kinds bid with :class:`collabtask.vehicles.VehicleBidder` (its
    estimator: Dubins paths for fixed wings...) from ``state()`` -- the live
    simulated state (pose, fuel, payload at ``now``) when a kinematic
    executor supplies it; without ``state`` from the start pose, the
    scenario's fuel and payload overriding the kind's full load.  Kind
    ``"simple"`` bids with :class:`DistanceDelayBidder`.  ``clock`` gives the
    mission time a bid is computed at.
    """
    x, y, heading = vehicle.at
    kind = vehicle_kind_of(vehicle)
    if kind is None:
        caps = frozenset(vehicle.capabilities) if vehicle.capabilities is not None else None
        return DistanceDelayBidder(
            x=x,
            y=y,
            heading=heading,
            speed=vehicle.speed or 25.0,
            capabilities=caps,
            payload=vehicle.payload or None,
        )
    if state is None:
        full = VehicleState.full(kind, x, y, heading)
        fuel = full.fuel if vehicle.fuel is None else vehicle.fuel
        payload = dict(full.payload) if not vehicle.payload else dict(vehicle.payload)

        def state() -> VehicleState:
            return VehicleState(x, y, heading, fuel, payload, time=clock())

    return VehicleBidder(kind, state)


class StaticExecutor:
    """Performs each assigned task at its assigned time, if still held and alive."""

    def __init__(self, vehicle: Vehicle, host: ExecutorHost) -> None:
        self._vehicle = vehicle
        self._host = host
        self._bidder = default_bidder(vehicle, lambda: host.now)
        self._tokens = itertools.count(1)
        self._pending: dict[str, int] = {}
        """Task id -> token of its scheduled performance (a re-award bumps it)."""

    @property
    def bidder(self) -> Bidder | None:
        return self._bidder

    def assigned(self, task_id: str, task: ExecutableTask, values: Mapping[str, float]) -> None:
        token = next(self._tokens)
        self._pending[task_id] = token
        when = values.get("time", self._host.now)
        heading = values.get("heading")

        def perform(now: float) -> None:
            if self._pending.get(task_id) == token:
                del self._pending[task_id]
                self._host.perform(task_id, heading=heading)

        self._host.call_at(when, perform)

    def released(self, task_id: str, reason: str) -> None:
        self._pending.pop(task_id, None)

    def stop(self) -> None:
        self._pending.clear()

    @property
    def pending(self) -> tuple[str, ...]:
        """Task ids it will perform, in award order."""
        return tuple(self._pending)


EXECUTORS: dict[str, ExecutorFactory] = {}
"""Executor factories by vehicle kind, overriding the default.

Kinds not listed get the default: :class:`StaticExecutor` for ``"simple"``,
:class:`collabtask.sim.FlightExecutor` (kinematics and the time-aware
controller) for every packaged kind.
"""
