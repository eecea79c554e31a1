"""The deterministic simulator: many CTM nodes on one virtual clock and a fake lossy network.

See ``docs/simulator.md`` for the model and ``docs/scenarios.md`` for the
scenario file format.
"""

from ._bidder import DistanceDelayBidder
from ._clock import Callback, ClockError, VirtualClock
from ._network import NetworkModel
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
    Vehicle,
    load_scenario,
    parse_scenario,
    validate_scenario,
)

__all__ = [
    "Callback",
    "ClockError",
    "DistanceDelayBidder",
    "Fault",
    "Injection",
    "Modification",
    "Network",
    "NetworkModel",
    "Operator",
    "Partition",
    "Retraction",
    "Scenario",
    "ScenarioError",
    "Vehicle",
    "VirtualClock",
    "load_scenario",
    "parse_scenario",
    "validate_scenario",
]
