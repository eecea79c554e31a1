"""The static body: it performs each award at its time, by fiat, and never moves."""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping

from collabtask.protocol import VehicleFix
from collabtask.tasks import Bidder, ExecutableTask
from collabtask.vehicles import VehicleState

from ._body import Crossing, ExecutorHost
from ._vehicle import Vehicle, default_bidder, vehicle_kind_of

__all__ = ["StaticExecutor"]


class StaticExecutor:
    """Performs each assigned task at its assigned time, if still held and alive.

    The vehicle "crosses" the target at the assigned time on the assigned
    heading if it is still alive and the task was not released in between;
    it stays at its start pose and bids from there.  Implements
    :class:`collabtask.execution.VehicleExecutor`.  ``bidder`` replaces the
    kind's default estimator (:func:`default_bidder`).
    """

    def __init__(
        self, vehicle: Vehicle, host: ExecutorHost, *, bidder: Bidder | None = None
    ) -> None:
        self._vehicle = vehicle
        self._host = host
        kind = vehicle_kind_of(vehicle)
        x, y, heading = vehicle.at
        if kind is None:
            fuel = math.inf if vehicle.fuel is None else float(vehicle.fuel)
            payload = dict(vehicle.payload)
        else:
            full = VehicleState.full(kind, x, y, heading)
            fuel = full.fuel if vehicle.fuel is None else vehicle.fuel
            payload = dict(full.payload) if not vehicle.payload else dict(vehicle.payload)
        self._fuel = fuel
        self._payload = payload
        self._bidder = bidder or default_bidder(vehicle, lambda: host.now, state=lambda: self.state)
        self._tokens = itertools.count(1)
        self._pending: dict[str, int] = {}
        """Task id -> token of its scheduled performance (a re-award bumps it)."""

    @property
    def bidder(self) -> Bidder | None:
        return self._bidder

    @property
    def state(self) -> VehicleState:
        """Its start pose, fuel and payload, at the host's ``now``."""
        x, y, heading = self._vehicle.at
        return VehicleState(x, y, heading, self._fuel, self._payload, time=self._host.now)

    @property
    def speed(self) -> float:
        return 0.0

    def fix(self) -> VehicleFix:
        x, y, heading = self._vehicle.at
        return VehicleFix(self._vehicle.kind, x, y, heading)

    def assigned(self, task_id: str, task: ExecutableTask, values: Mapping[str, float]) -> None:
        token = next(self._tokens)
        self._pending[task_id] = token
        when = values.get("time", self._host.now)
        heading = values.get("heading")
        x, y = task.location

        def perform(now: float) -> None:
            if self._pending.get(task_id) == token:
                del self._pending[task_id]
                self._host.report(Crossing(task_id, now, x, y, heading))

        self._host.call_at(when, perform)

    def released(self, task_id: str, reason: str) -> None:
        self._pending.pop(task_id, None)

    def stop(self) -> None:
        self._pending.clear()

    @property
    def pending(self) -> tuple[str, ...]:
        """Task ids it will perform, in award order."""
        return tuple(self._pending)
