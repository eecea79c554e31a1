"""The task model: task kinds, executable tasks and coupling constraints.

A *task kind* says what a vehicle needs to perform a task (capabilities),
which constraint axes its cost functions take, what it consumes, how long a
peer may go without a status report (``t_peer``, paper Claim 2: long for
tasks that need a stealthy lead-in) and its priority.  An *executable task*
is one kind at one location with the grid over which bids are requested: the
unit the task lead solicits, awards and peers monitor.  *Coupling
constraints* tie executable tasks together (the three-phase mission's
offsets, heading separation and distinct vehicles); they are indices into the
list of tasks of one solicitation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Protocol

from collabtask.costs import Axis, CostFunction

__all__ = [
    "Bidder",
    "Commitment",
    "Constraint",
    "DistinctVehicles",
    "ExecutableTask",
    "HeadingSeparation",
    "TaskKind",
    "TimeOffset",
    "TimeWindow",
]


def _frozen_map(m: Mapping[str, float] | None) -> Mapping[str, float]:
    return MappingProxyType(dict(m or {}))


@dataclass(frozen=True, slots=True)
class TaskKind:
    """A kind of executable task, defined in data (``data/tasks.toml``)."""

    name: str
    capabilities: frozenset[str] = frozenset()
    """Capabilities a vehicle must have to bid."""
    axes: tuple[str, ...] = ("time", "heading")
    """Constraint axes its cost functions are requested over."""
    consumes: Mapping[str, float] = field(default_factory=lambda: _frozen_map(None))
    """Payload consumed by performing it, e.g. ``{"retardant": 1.0}``."""
    t_peer: float = 30.0
    """Seconds a peer waits without a status report before challenging."""
    priority: int = 0
    """Higher displaces lower on a vehicle."""
    duration: float = 0.0
    """Seconds the vehicle is busy after the performance time."""
    description: str = ""


@dataclass(frozen=True, slots=True)
class ExecutableTask:
    """One executable task as solicited: a kind at a location, with its grid."""

    kind: str
    location: tuple[float, float]
    """Target position (x, y) in metres."""
    axes: tuple[Axis, ...]
    """The grid the lead requests cost functions on (time axes are absolute)."""
    capabilities: frozenset[str] = frozenset()
    consumes: Mapping[str, float] = field(default_factory=lambda: _frozen_map(None))
    priority: int = 0
    t_peer: float = 30.0
    duration: float = 0.0
    name: str = ""
    """Role within its template (e.g. ``"verify"``)."""


@dataclass(frozen=True, slots=True)
class TimeOffset:
    """Task ``second`` is performed between ``lo`` and ``hi`` seconds after task ``first``."""

    first: int
    second: int
    lo: float
    hi: float


@dataclass(frozen=True, slots=True)
class HeadingSeparation:
    """Approach headings of tasks ``first`` and ``second`` differ by at least ``min_deg`` degrees."""

    first: int
    second: int
    min_deg: float


@dataclass(frozen=True, slots=True)
class DistinctVehicles:
    """The given tasks are performed by pairwise different vehicles."""

    tasks: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class TimeWindow:
    """Task ``task`` is performed at an absolute time in ``[lo, hi]``."""

    task: int
    lo: float
    hi: float


Constraint = TimeOffset | HeadingSeparation | DistinctVehicles | TimeWindow


@dataclass(frozen=True, slots=True)
class Commitment:
    """A task a vehicle is assigned and has not yet performed (its pending tasks)."""

    task_id: str
    task: ExecutableTask
    values: Mapping[str, float]
    """The awarded constraint values, e.g. ``{"time": 120.0, "heading": 45.0}``."""


class Bidder(Protocol):
    """What a node needs from its vehicle to bid: the Cost Estimator of the paper's Figure 2.

    Implementations live in :mod:`collabtask.vehicles`; the protocol node only
    calls these two methods and never looks inside.
    """

    def cost(
        self, task: ExecutableTask, *, now: float, commitments: Sequence[Commitment]
    ) -> CostFunction | None:
        """The cost function over ``task.axes``, or ``None`` if this vehicle cannot do the task."""
        ...

    def displaced(
        self,
        task: ExecutableTask,
        values: Mapping[str, float],
        *,
        commitments: Sequence[Commitment],
    ) -> list[str]:
        """Task ids of lower-priority commitments that accepting this award would displace."""
        ...
