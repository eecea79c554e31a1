"""Task kinds, composite templates and coupling constraints (the tasking language)."""

from ._model import (
    Bidder,
    Commitment,
    Constraint,
    DistinctVehicles,
    ExecutableTask,
    HeadingSeparation,
    TaskKind,
    TimeOffset,
    TimeWindow,
)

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
