"""What a simulation run reports: message and byte counts, task outcomes, records, log.

Headings keep the paper's convention (``*_heading``: degrees counter-clockwise
from +x, east); :meth:`Report.summary` adds each as a true bearing
(``*_bearing``: degrees clockwise from north, what a person reads as °T).
"""

from __future__ import annotations

from typing import Any

import msgspec

from collabtask.geo import true_bearing

__all__ = [
    "Arrival",
    "CompositeRecord",
    "CopyCounts",
    "CouplingCounts",
    "CouplingViolation",
    "Execution",
    "LogEntry",
    "Relaxation",
    "Report",
    "TaskCounts",
]


class TaskCounts(msgspec.Struct, kw_only=True):
    """Outcomes counted over executable tasks (``"<composite>/<index>"``).

    ``completed`` counts tasks executed at least once; ``duplicated`` those
    executed more than once (by more than one vehicle, or by one vehicle
    before and after a restart); ``lost`` those injected, not retracted and
    never executed by the end of the run with nobody saying so (the paper's "fall
    on the floor"); ``given_up`` those never executed that the team gave up and
    announced (``WireSlot.failed``: a deadline passed, or no time was left in the
    template's order).
    """

    injected: int = 0
    completed: int = 0
    lost: int = 0
    duplicated: int = 0
    retracted: int = 0
    given_up: int = 0


class CopyCounts(msgspec.Struct, kw_only=True):
    """The fate of every copy of every message (a broadcast makes one copy per receiver)."""

    delivered: int = 0
    loss: int = 0
    """Dropped by i.i.d. loss."""
    partition: int = 0
    """Blocked by an active partition."""
    dead: int = 0
    """Arrived at a node that was not running."""
    unknown: int = 0
    """Unicast to a node id that does not exist in the scenario."""


class Execution(msgspec.Struct, frozen=True, kw_only=True):
    """Ground truth: a vehicle performed an executable task (what the report counts)."""

    task: str
    vehicle: str
    time: float
    incarnation: int
    """How many times this vehicle had been (re)started, from 1."""


class Relaxation(msgspec.Struct, frozen=True, kw_only=True):
    """A coupling constraint an award said it breaks (``WireSlot.relaxed`` on the wire)."""

    constraint: int
    """Index into the composite's constraints (its decomposition's, in order)."""
    by: float
    """How far outside, as the lead declared it (s, degrees, or 1 for distinct)."""


class Arrival(msgspec.Struct, frozen=True, kw_only=True):
    """Timing of one execution against its award (the paper's Figure 7 timeline)."""

    task: str
    vehicle: str
    assigned_time: float | None
    actual_time: float
    assigned_heading: float | None
    """The awarded approach heading, the paper's convention (degrees CCW from +x/east)."""
    actual_heading: float | None
    """The heading it crossed on, same convention (summaries add both as true bearings)."""
    awarded_at: float | None = None
    """When the vehicle took the award it flew (its ``TaskAssigned``)."""
    epoch: int | None = None
    """Task epoch of that award."""
    lead: str = ""
    """The lead of that award as the assignee knew it (the re-offer's lead, else the
    group's); empty when the node cannot tell."""
    relaxed: tuple[Relaxation, ...] = ()
    """Coupling constraints that award declared it breaks: from the assignee's record at
    the award and every running node's record of the same award at the end of the run."""


class CouplingViolation(msgspec.Struct, frozen=True, kw_only=True):
    """One coupling constraint a composite's flown plan breaks (docs/simulator.md)."""

    constraint: int
    """Index into the composite's constraints."""
    kind: str
    """``offset``, ``window``, ``headings`` or ``distinct``."""
    parts: tuple[str, ...]
    """The executable tasks that break it together."""
    by: float
    """How far outside: seconds, degrees, or 1 for one vehicle with two roles."""
    detail: str
    """E.g. ``"offset verify->act: 11 s (wanted 4..6)"``."""
    unavoidable: str = ""
    """``"relaxed"`` (an award declared it), ``"partition"`` (the awards were made
    apart by a partition that lasted until the crossings), or ``""``: avoidable."""


class CouplingCounts(msgspec.Struct, kw_only=True):
    """Composites whose flown plan kept or broke their coupling (docs/simulator.md)."""

    checked: int = 0
    """Composites with coupling constraints and at least one part performed."""
    violated: int = 0
    """Composites whose flown plan (award values of each part's first execution)
    breaks at least one coupling constraint."""
    violated_unavoidable: int = 0
    """Violated composites every violation of which is unavoidable."""
    crossing_violated: int = 0
    """Composites whose *actual* crossings break a constraint (includes the executors'
    timing error; not a protocol measure)."""
    relaxed_alerts: int = 0
    """``Alert("relaxed")`` events the nodes raised (a lead relaxing a re-offer)."""


class CompositeRecord(msgspec.Struct, kw_only=True):
    """One injected (high-level) task and what became of its executable tasks."""

    id: str
    """Composite task id returned by the injecting node, e.g. ``"op1#1"``."""
    label: str
    """The scenario's name for it (``inject[i].name``)."""
    template: str
    operator: str
    injected_at: float
    parts: list[str]
    """Its executable task ids."""
    executed: dict[str, list[str]]
    """Executable task id -> vehicles that executed it, in order."""
    retracted_at: float | None = None
    modified_at: list[float] = []
    violated: bool = False
    """Its flown plan breaks a coupling constraint (``violations`` is not empty)."""
    violated_unavoidable: bool = False
    """``violated``, and every violation is unavoidable."""
    violations: list[CouplingViolation] = []
    """What its flown plan breaks: award values of the first execution of each part."""
    crossing_violations: list[CouplingViolation] = []
    """What its actual crossings break (timing error included; never classified)."""


class LogEntry(msgspec.Struct, frozen=True, array_like=True):
    """One line of the event log: ``[time, node, what, task, detail]``."""

    time: float
    node: str
    what: str
    task: str
    detail: str


class Report(msgspec.Struct, kw_only=True):
    """Everything ``run(scenario, seed)`` returns; ``summary()`` is the ``--json`` object."""

    scenario: str
    seed: int
    sim_time: float
    wall_time: float
    messages: dict[str, int]
    """Transmissions per message type (a broadcast counts once)."""
    bytes: dict[str, int]
    """Bytes transmitted per message type (one datagram per transmission)."""
    copies: CopyCounts
    tasks: TaskCounts
    composites: list[CompositeRecord]
    executions: list[Execution]
    arrivals: list[Arrival]
    node_stats: dict[str, int]
    """Sum over every node instance of :attr:`collabtask.protocol.Node.stats`."""
    callbacks: int
    """Simulator events processed (deliveries, timers, actions)."""
    coupling: CouplingCounts = msgspec.field(default_factory=CouplingCounts)
    """Coupling kept or broken, over composites (totals of the records' ``violated``)."""
    given_back: int = 0
    """Assignments an executor could not fly and gave back (``ExecutionFailed``; the
    node re-offers them)."""
    events: list[LogEntry] = []

    @property
    def total_messages(self) -> int:
        return sum(self.messages.values())

    def summary(self, *, events: bool = False) -> dict[str, Any]:
        """A JSON-ready dict; the event log only when ``events``."""
        out: dict[str, Any] = msgspec.to_builtins(self)
        if not events:
            out.pop("events", None)
        for row in out["arrivals"]:
            for key in ("assigned", "actual"):
                h = row[f"{key}_heading"]
                row[f"{key}_bearing"] = None if h is None else true_bearing(h)
        out["speedup"] = self.sim_time / self.wall_time if self.wall_time > 0 else None
        return out
