"""Flight models: how one kind of vehicle flies to a crossing (the per-kind strategies).

Theory of operation
-------------------
:class:`~collabtask.execution.FlightExecutor` is one time-aware controller
for every kind (paper Section 4); what differs by kind is in a
:class:`FlightModel`, chosen from the kind's kinematics the way
:mod:`collabtask.vehicles` chooses a cost estimator by name:

* how it plans the way to a crossing (:meth:`FlightModel.plan`) and what
  it does when its flight drifts off the plan's time (:meth:`~FlightModel.check`),
* the speed it commands (:meth:`~FlightModel.command`),
* how it idles (:meth:`~FlightModel.idle`) and egresses after a crossing
  (:meth:`~FlightModel.egress`),
* which bids it can fly (:meth:`~FlightModel.bidder`).

A model holds no motion state: it reads and sets the executor's
:class:`~._motion.Motion`.  The models are in :mod:`._fixed_wing` (Dubins
paths stretched in time, it never stops) and :mod:`._rotorcraft`
(rotorcraft and ground vehicles: turn in place, fly straight, wait).
"""

from __future__ import annotations

import enum
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np
import numpy.typing as npt

from collabtask.costs import FloatArray
from collabtask.tasks import Bidder, ExecutableTask
from collabtask.vehicles import VehicleKind

from ._motion import Motion
from ._plan import Plan, Segment

__all__ = [
    "CORRIDOR_MIN",
    "CORRIDOR_TIME",
    "DRIFT_OK",
    "LATE_OK",
    "Correction",
    "FlightModel",
    "FlyableBody",
    "Job",
]

CORRIDOR_TIME = 10.0
"""Egress straight along the crossing heading: this many seconds of flight ..."""
CORRIDOR_MIN = 500.0
"""... and at least this many metres (fixed wings: at least two turn radii)."""
LATE_OK = 0.3
"""A plan predicted more than this many seconds late or early is reported as a failure."""
DRIFT_OK = 1.0
"""Time error (s) a re-plan during the approach flies rather than give the task back."""


@dataclass(slots=True)
class Job:
    """One award the vehicle holds: what to cross, when and on which heading."""

    task_id: str
    task: ExecutableTask
    time: float | None
    heading: float | None
    """Degrees, or ``None``: any."""


class Correction(enum.Enum):
    """What a control tick does about the time its plan predicts."""

    NONE = "none"
    """On time (or speed alone can fix it): fly on."""
    REPLAN = "replan"
    """Drifted out of what speed can fix: plan again from here."""
    GIVE_UP = "give up"
    """It cannot make the time any more: give the task back."""


class FlyableBody(Protocol):
    """What a model's bidder asks of the body it bids for."""

    @property
    def vmin(self) -> float: ...

    def note_chained_bid(self) -> None:
        """A bid went out chained behind the pending tasks (its award may come soon)."""
        ...

    def flyable(
        self,
        target: tuple[float, float],
        times: FloatArray,
        headings: FloatArray,
        ask: npt.NDArray[np.bool_] | None = None,
        after: tuple[tuple[float, float, float], float] | None = None,
    ) -> npt.NDArray[np.bool_]:
        """Which (time, heading) crossings of ``target`` it can fly (see the fixed wing)."""
        ...


class FlightModel(ABC):
    """How one family of vehicles flies to a crossing (see the module doc).

    ``reaction``: seconds between a bid and the award it may win, as the
    bids assume (:data:`collabtask.execution.REACTION`).
    """

    name: ClassVar[str]
    rests: ClassVar[bool]
    """Whether it stops (hovers, parks) at the end of an egress; a fixed wing flies on."""

    def __init__(self, kind: VehicleKind, *, reaction: float) -> None:
        self.kind = kind
        self.reaction = reaction
        self.radius = kind.min_turn_radius

    vmax: float
    """Fastest speed along its path (m/s)."""
    vmin: float
    """Slowest speed while moving (m/s): > 0 for a vehicle that cannot stop."""
    accel: float
    """Acceleration limit (m/s^2)."""

    @property
    @abstractmethod
    def start_speed(self) -> float:
        """Its speed when it joins the mission."""

    def bidder(self, estimator: Bidder, body: FlyableBody) -> Bidder:
        """The bidder its node uses: ``estimator``, less what this kind cannot fly."""
        return estimator

    @abstractmethod
    def idle(self, motion: Motion, now: float) -> None:
        """Set ``motion`` to what it does with nothing to do."""

    @abstractmethod
    def plan(self, motion: Motion, job: Job, now: float) -> tuple[Plan, float]:
        """The plan to ``job``'s crossing from ``motion``, and its predicted time error (s; > 0 late)."""

    @abstractmethod
    def check(
        self,
        motion: Motion,
        job: Job,
        now: float,
        *,
        metres: float,
        left: float,
        tick: float,
    ) -> Correction:
        """At a control tick: ``metres`` to fly in ``left`` seconds."""

    def command(
        self, motion: Motion, plan: Plan, *, metres: float, left: float, tick: float
    ) -> float:
        """The speed it aims for with ``metres`` to fly in ``left`` seconds (next tick in ``tick``)."""
        return metres / left if left > 1e-9 else math.inf

    @abstractmethod
    def egress(
        self, motion: Motion, job: Job, *, chained: bool
    ) -> tuple[list[Segment], float, float]:
        """After crossing ``job``'s target: segments, speed and how long (s) it egresses.

        ``chained``: the next task's bid started from here after this task's
        duration (a pending task, or a recent bid chained behind its tasks).
        """

    def flyable(
        self,
        motion: Motion,
        t0: float,
        target: tuple[float, float],
        times: FloatArray,
        headings: FloatArray,
        ask: npt.NDArray[np.bool_] | None = None,
        after: tuple[tuple[float, float, float], float] | None = None,
    ) -> npt.NDArray[np.bool_]:
        """Which (time, heading) crossings of ``target`` it can fly from ``motion`` at ``t0``.

        Every crossing its estimator calls feasible, unless the model says
        otherwise (a fixed wing's planner cannot fly some).
        """
        return np.ones((len(times), len(headings)), dtype=bool)

    @abstractmethod
    def goal_heading(self, start: tuple[float, float, float], job: Job) -> float:
        """The heading (radians) it crosses ``job``'s target on, planning from ``start``."""

    @staticmethod
    def corridor(speed: float, duration: float, radius: float) -> float:
        """The egress length (m) at ``speed`` after a task of ``duration`` s."""
        length = max(CORRIDOR_TIME * speed, CORRIDOR_MIN, 2 * radius)
        return max(length, speed * duration)
