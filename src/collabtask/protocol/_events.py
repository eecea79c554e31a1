"""Inputs from the executor and events the node hands to it (and to consoles).

Events are pulled with :meth:`Node.next_event`; executor reports are pushed
with :meth:`Node.report`.  Both are plain frozen dataclasses.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from collabtask.geo import GeoPoint
from collabtask.tasks import ExecutableTask

__all__ = [
    "Alert",
    "Event",
    "Executing",
    "ExecutionFailed",
    "LeadAcknowledged",
    "LinkRestored",
    "Report",
    "TaskAssigned",
    "TaskCompleted",
    "TaskReleased",
    "TaskRequest",
    "VehicleFix",
    "VehicleSeen",
]


@dataclass(frozen=True, slots=True)
class TaskRequest:
    """What an operator injects: a template (or a single task kind) at a target location."""

    template: str
    location: tuple[float, float]
    """Plane metres (x east, y north); a node whose team declares an origin takes them as
    about that origin (docs/geography.md)."""
    params: Mapping[str, float] = field(default_factory=dict)
    geo: GeoPoint | None = None
    """The target in WGS84, as the operator gave it (``location`` is then not read): a node
    with an origin places it with its frame and sends it as it is; one without refuses it."""

    @classmethod
    def at(
        cls, template: str, point: GeoPoint, params: Mapping[str, float] | None = None
    ) -> TaskRequest:
        """A request for ``template`` at the WGS84 position ``point``."""
        return cls(template, (math.nan, math.nan), dict(params or {}), point)


# ---- events (node -> executor / console)


@dataclass(frozen=True, slots=True)
class TaskAssigned:
    """This vehicle won ``task_id`` and must perform it at ``values`` (e.g. time, heading)."""

    task_id: str
    task: ExecutableTask
    values: Mapping[str, float]
    epoch: int


@dataclass(frozen=True, slots=True)
class TaskReleased:
    """This vehicle must no longer perform ``task_id`` (retracted, superseded, displaced...)."""

    task_id: str
    reason: str


@dataclass(frozen=True, slots=True)
class LeadAcknowledged:
    """Injector side: a vehicle's claim to lead our task was acknowledged (Figure 1a done)."""

    group: str
    lead: str


@dataclass(frozen=True, slots=True)
class TaskCompleted:
    """Some vehicle reported completing ``task_id``."""

    task_id: str
    vehicle: str
    time: float


@dataclass(frozen=True, slots=True)
class Alert:
    """Something an operator should see: a challenge, a claim, a re-offer, a conflict."""

    kind: str
    """``challenge``, ``claim``, ``reoffer``, ``duplicate``, ``infeasible``, ``relaxed``,
    ``given_back``, ``failed`` (a part the team gave up, and why), ``overdue`` (a console
    noticed missing status reports)."""
    group: str
    index: int
    detail: str = ""


@dataclass(frozen=True, slots=True)
class VehicleSeen:
    """A vehicle's telemetry arrived: where it was at mission time ``time`` (received)."""

    vehicle: str
    kind: str
    x: float
    y: float
    heading: float
    speed: float
    fuel: float | None
    capacity: float | None
    tasks: int
    time: float
    accepted: int = 0
    """Datagrams the vehicle has accepted since it started (0 from an older node)."""
    refused: int = 0
    """Datagrams it has refused: undecodable, nonsensical or failing authentication."""
    refusal: str = ""
    """Its most frequent refusal reason, e.g. ``reject.unsigned`` (``""``: none)."""


Event = TaskAssigned | TaskReleased | LeadAcknowledged | TaskCompleted | Alert | VehicleSeen


# ---- reports (executor -> node)


@dataclass(frozen=True, slots=True)
class Executing:
    """The executor is performing ``task_id`` now: the node broadcasts the completion report."""

    task_id: str


@dataclass(frozen=True, slots=True)
class ExecutionFailed:
    """The executor cannot perform ``task_id``: the node re-offers it."""

    task_id: str
    reason: str = ""


@dataclass(frozen=True, slots=True)
class LinkRestored:
    """The link came back after an outage: retransmit the latest status reports (Claim 1)."""


@dataclass(frozen=True, slots=True)
class VehicleFix:
    """Where this vehicle is now: broadcast as telemetry if the node has ``t_telemetry``.

    The executor may report as often as it likes; the node sends at most one
    telemetry message per ``t_telemetry``.
    """

    kind: str
    x: float
    y: float
    heading: float
    speed: float = 0.0
    fuel: float | None = None
    capacity: float | None = None


Report = Executing | ExecutionFailed | LinkRestored | VehicleFix
