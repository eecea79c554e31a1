"""Task kinds, composite templates and coupling constraints (the tasking language).

Kinds and templates are data (``collabtask/data/tasks/*.toml``; see
``docs/tasks.md``), so a new kind of task needs no code change (paper
Section 6).  A task lead turns an injected task into executable tasks and
coupling constraints with :meth:`TaskLibrary.decompose`.
"""

from ._coupling import Placed, Placement, Violation, coupling_violations, heading_gap
from ._errors import TaskLanguageError
from ._library import AXIS_NAMES, PARAMS, Decomposition, GridSpec, Role, TaskLibrary, Template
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
from ._reoffer import mask_headings, reoffer_axes, reoffer_constraints

__all__ = [
    "AXIS_NAMES",
    "PARAMS",
    "Bidder",
    "Commitment",
    "Constraint",
    "Decomposition",
    "DistinctVehicles",
    "ExecutableTask",
    "GridSpec",
    "HeadingSeparation",
    "Placed",
    "Placement",
    "Role",
    "TaskKind",
    "TaskLanguageError",
    "TaskLibrary",
    "Template",
    "TimeOffset",
    "TimeWindow",
    "Violation",
    "coupling_violations",
    "heading_gap",
    "mask_headings",
    "reoffer_axes",
    "reoffer_constraints",
]
