"""The deterministic simulator: many CTM nodes on one virtual clock and a fake lossy network.

See ``docs/simulator.md`` for the model and ``docs/scenarios.md`` for the
scenario file format.  The vehicles' bodies (the flight and static executors,
the executor registry, the :class:`Vehicle` specification) are
:mod:`collabtask.execution`'s, re-exported here for scenarios built in code.
"""

from collabtask.execution import (
    EXECUTORS,
    SIMPLE_KIND,
    TICK,
    DistanceDelayBidder,
    ExecutorFactory,
    ExecutorHost,
    FlightExecutor,
    Segment,
    StaticExecutor,
    TrackPoint,
    Vehicle,
    VehicleExecutor,
    default_bidder,
    known_kinds,
    vehicle_kind_of,
)

from ._clock import Callback, ClockError, VirtualClock
from ._engine import NodeFactory, NodeLike, Simulation, SimulationError, Tap
from ._network import NetworkModel
from ._random import random_fault_scenario
from ._report import (
    Arrival,
    CompositeRecord,
    CopyCounts,
    CouplingCounts,
    CouplingViolation,
    Execution,
    LogEntry,
    Relaxation,
    Report,
    TaskCounts,
)
from ._run import run
from ._scenario import (
    Fault,
    Injection,
    Modification,
    Network,
    Operator,
    Partition,
    Retraction,
    Scenario,
    ScenarioError,
    load_scenario,
    parse_scenario,
    validate_scenario,
)

__all__ = [
    "EXECUTORS",
    "SIMPLE_KIND",
    "TICK",
    "Arrival",
    "Callback",
    "ClockError",
    "CompositeRecord",
    "CopyCounts",
    "CouplingCounts",
    "CouplingViolation",
    "DistanceDelayBidder",
    "Execution",
    "ExecutorFactory",
    "ExecutorHost",
    "Fault",
    "FlightExecutor",
    "Injection",
    "LogEntry",
    "Modification",
    "Network",
    "NetworkModel",
    "NodeFactory",
    "NodeLike",
    "Operator",
    "Partition",
    "Relaxation",
    "Report",
    "Retraction",
    "Scenario",
    "ScenarioError",
    "Segment",
    "Simulation",
    "SimulationError",
    "StaticExecutor",
    "Tap",
    "TaskCounts",
    "TrackPoint",
    "Vehicle",
    "VehicleExecutor",
    "VirtualClock",
    "default_bidder",
    "known_kinds",
    "load_scenario",
    "parse_scenario",
    "random_fault_scenario",
    "run",
    "validate_scenario",
    "vehicle_kind_of",
]
