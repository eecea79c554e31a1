"""Inputs from the executor and events the node hands to it (and to consoles).

Events are pulled with :meth:`Node.next_event`; executor reports are pushed
with :meth:`Node.report`.  Both are plain frozen dataclasses.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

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
]


@dataclass(frozen=True, slots=True)
class TaskRequest:
    """What an operator injects: a template (or a single task kind) at a target location."""

    template: str
    location: tuple[float, float]
    params: Mapping[str, float] = field(default_factory=dict)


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
    ``overdue`` (a console noticed missing status reports)."""
    group: str
    index: int
    detail: str = ""


Event = TaskAssigned | TaskReleased | LeadAcknowledged | TaskCompleted | Alert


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


Report = Executing | ExecutionFailed | LinkRestored
