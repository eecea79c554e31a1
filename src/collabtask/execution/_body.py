"""The vehicle body: what a node needs from the vehicle it runs on (paper Figure 2).

Theory of operation
-------------------
The paper's Execution Subsystem sits under the CTM node: the node wins a
task, the body flies it.  One interface, :class:`VehicleExecutor`, is all a
node's adapter (the simulator's engine, ``collabtask node``'s runtime) knows
of a body, whatever flies it -- the closed-form simulated flight
(:class:`~collabtask.execution.FlightExecutor`), a body that performs by fiat
(:class:`~collabtask.execution.StaticExecutor`), or an autopilot:

* **now** -- :attr:`~VehicleExecutor.state` (pose, fuel and payload at the
  current mission time), :attr:`~VehicleExecutor.speed`, and
  :meth:`~VehicleExecutor.fix`, the same as the protocol's
  :class:`~collabtask.protocol.VehicleFix` telemetry event.  Its
  :attr:`~VehicleExecutor.bidder` prices every bid from the pose the body
  reports, never from a pose the adapter keeps.
* **commitments** -- :meth:`~VehicleExecutor.assigned` accepts an award
  (``TaskAssigned``), :meth:`~VehicleExecutor.released` drops one the node
  withdrew (``TaskReleased``), :meth:`~VehicleExecutor.stop` forgets all.
* **progress** -- the body advances itself on the adapter's clock through
  its :class:`ExecutorHost` (``call_at``: called back at ``now``), and
  reports what happened there with :meth:`ExecutorHost.report`: a
  :class:`Crossing` when the vehicle crosses a target (time, position, the
  heading it flew), or a :class:`GiveBack` when it cannot fly an award as
  assigned.  Each carries the protocol event the adapter passes to
  ``node.report(...)`` (``Executing``, ``ExecutionFailed``).

The host is bound to one incarnation of the vehicle: callbacks and reports
of a lost vehicle are dropped by the host, so a body need not know it died.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Protocol

from collabtask.protocol import Executing, ExecutionFailed, VehicleFix
from collabtask.tasks import Bidder, ExecutableTask
from collabtask.vehicles import VehicleState

from ._vehicle import Vehicle

__all__ = [
    "BodyReport",
    "Crossing",
    "ExecutorFactory",
    "ExecutorHost",
    "GiveBack",
    "VehicleExecutor",
]


@dataclass(frozen=True, slots=True)
class Crossing:
    """The vehicle crossed the target of ``task_id``: it performed the task."""

    task_id: str
    time: float
    """Mission time of the crossing (s)."""
    x: float
    """Where it crossed (m)."""
    y: float
    heading: float | None
    """The heading it crossed on (degrees, 0 = +x, counter-clockwise); ``None``: not known."""

    @property
    def event(self) -> Executing:
        """What the node is told (``node.report``): it broadcasts the completion."""
        return Executing(self.task_id)


@dataclass(frozen=True, slots=True)
class GiveBack:
    """The vehicle cannot perform ``task_id`` as assigned: the team should re-offer it."""

    task_id: str
    time: float
    reason: str

    @property
    def event(self) -> ExecutionFailed:
        """What the node is told (``node.report``): it gives the task back."""
        return ExecutionFailed(self.task_id, self.reason)


BodyReport = Crossing | GiveBack
"""What a body reports through :meth:`ExecutorHost.report`."""


class ExecutorHost(Protocol):
    """What the adapter offers one vehicle's body (bound to one incarnation)."""

    @property
    def now(self) -> float:
        """Current mission time."""
        ...

    @property
    def vehicle_id(self) -> str: ...

    def call_at(self, when: float, fn: Callable[[float], None]) -> None:
        """Call ``fn(now)`` at ``when`` (clamped to now) unless the vehicle is lost first."""
        ...

    def report(self, report: BodyReport) -> None:
        """The body performed a task (:class:`Crossing`) or gives one back (:class:`GiveBack`).

        The adapter tells the node (``node.report(report.event, now)``) and
        records what it keeps of executions.
        """
        ...


class VehicleExecutor(Protocol):
    """One vehicle's body: the execution subsystem under its node (see the module doc)."""

    @property
    def bidder(self) -> Bidder | None:
        """The cost estimator its node bids with (``None``: it never bids).

        It prices from :attr:`state` (or the state the body will be in when an
        award can reach it), never from a pose kept elsewhere.
        """
        ...

    @property
    def state(self) -> VehicleState:
        """Where the vehicle is now (pose, fuel, payload at the host's ``now``)."""
        ...

    @property
    def speed(self) -> float:
        """Its speed now (m/s)."""
        ...

    def fix(self) -> VehicleFix:
        """Its pose, speed and fuel now as telemetry, for ``node.report(...)``."""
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
"""Builds the body of one vehicle incarnation from its specification and host."""
