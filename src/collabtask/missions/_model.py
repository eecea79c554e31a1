"""The value types of mission files: a mission asked for, a file's problems, a planned leg."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from collabtask.geo import GeoPoint

__all__ = [
    "FilteredRow",
    "MissionBatch",
    "MissionFileError",
    "MissionRequest",
    "PlannedLeg",
]


@dataclass(frozen=True, slots=True)
class MissionRequest:
    """One task an operator's file asks the team for, at a WGS84 position.

    The caller places it in the team's local frame
    (:meth:`collabtask.geo.Frame.to_local`) to make a
    :class:`collabtask.protocol.TaskRequest`.
    """

    template: str
    """Task template or single task kind of the task library (e.g. ``wildfire-hotspot``)."""
    at: GeoPoint
    """The target."""
    params: Mapping[str, float]
    """Template parameters (keys of :data:`collabtask.tasks.PARAMS`), read-only."""
    name: str
    """A person's name for it (the file's, or one made from the row)."""
    source: str
    """Where in the file it came from: ``fires.csv:17`` or ``missions.geojson:features[2]``."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", MappingProxyType(dict(self.params)))


class MissionFileError(ValueError):
    """A mission file, or one row or feature of it, that cannot become a task.

    ``path`` names the file; ``line`` the line of a CSV row (from 1), or
    ``feature`` the index of a GeoJSON feature (from 0); both ``None`` for a
    problem of the whole file.  ``str()`` is one line naming all three.
    """

    def __init__(
        self, path: str, message: str, *, line: int | None = None, feature: int | None = None
    ) -> None:
        self.path = path
        self.line = line
        self.feature = feature
        self.message = message
        super().__init__(f"{self.where}: {message}")

    @property
    def where(self) -> str:
        """``fires.csv:17``, ``missions.geojson:features[2]`` or just the path."""
        if self.line is not None:
            return f"{self.path}:{self.line}"
        if self.feature is not None:
            return f"{self.path}:features[{self.feature}]"
        return self.path


@dataclass(frozen=True, slots=True)
class FilteredRow:
    """A well-formed row left out on purpose (a FIRMS detection below the confidence asked)."""

    source: str
    """``fires.csv:5``."""
    reason: str
    """E.g. ``"confidence 23 (low) below nominal"``."""


@dataclass(frozen=True, slots=True)
class MissionBatch:
    """Everything a mission file asks for, checked whole before anything is injected."""

    path: str
    format: str
    """``"geojson"`` or ``"firms"``."""
    missions: tuple[MissionRequest, ...]
    """The valid missions, in file order."""
    skipped: tuple[MissionFileError, ...] = ()
    """Bad rows or features, each naming its line or index: reported, never injected."""
    filtered: tuple[FilteredRow, ...] = ()
    """Good rows left out by a filter (FIRMS confidence)."""


@dataclass(frozen=True, slots=True)
class PlannedLeg:
    """One executable task of the awarded plan, as one vehicle is to fly it.

    Positions are WGS84; ``bearing_deg_true`` is a true bearing (degrees
    clockwise from north, at the target), never the paper's plane heading.
    """

    vehicle: str
    mission: str
    """The composite task it belongs to (its label, else its id)."""
    role: str
    """Its role in the composite (``verify``, ``drop``, ...)."""
    target: GeoPoint
    time: float
    """Awarded time over target (mission seconds)."""
    bearing_deg_true: float | None
    """Awarded approach bearing; ``None`` for a kind that takes no heading."""
    approach: GeoPoint | None
    """A point upstream of the target on the bearing: fly it, then the target, to cross on it."""
    speed: float | None
    """Planned ground speed (m/s), if known."""
    exit: GeoPoint | None = None
    """A point downstream on the bearing, so that the track stays straight over the target."""
    task: str = ""
    """The executable task id (``console#00a1.1/2``)."""
    kind: str = ""
    """Its task kind (``verify``, ``drop-retardant``, ...)."""
    done: bool = False
    """Reported performed already."""
