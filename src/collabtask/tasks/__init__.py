"""Task kinds, composite templates and coupling constraints (the tasking language)."""

from ._model import (
    Constraint,
    DistinctVehicles,
    ExecutableTask,
    HeadingSeparation,
    TaskKind,
    TimeOffset,
    TimeWindow,
)

__all__ = [
    "Constraint",
    "DistinctVehicles",
    "ExecutableTask",
    "HeadingSeparation",
    "TaskKind",
    "TimeOffset",
    "TimeWindow",
]
