"""The Execution Subsystem (paper Figure 2): what flies a vehicle under its node.

One interface, :class:`VehicleExecutor` -- a vehicle *body*: its pose, speed
and fuel now, accepting or dropping a commitment, and reporting progress and
the crossing through its :class:`ExecutorHost` as the protocol's events for
``node.report(...)``.  The simulator (``collabtask.sim``) and the real-network
runtime (``collabtask node``) both build bodies from a :class:`Vehicle`
specification through :data:`EXECUTORS` / :func:`executor_factory`:

* :class:`FlightExecutor` -- closed-form flight and the paper's time-aware
  controller, its per-kind behaviour in flight models (:data:`FLIGHT_MODELS`:
  :class:`FixedWingFlight`, :class:`RotorcraftFlight`, :class:`GroundFlight`);
* :class:`StaticExecutor` -- performs at the awarded time, by fiat.

Layering: above ``protocol``, ``vehicles``, ``tasks`` and ``costs``; below
``sim`` and ``net``, and imports neither.  See ``docs/simulator.md``.
"""

from ._body import BodyReport, Crossing, ExecutorFactory, ExecutorHost, GiveBack, VehicleExecutor
from ._distance import DistanceDelayBidder
from ._fixed_wing import FixedWingFlight, FlyableBidder
from ._flight import FLIGHT_MODELS, REACTION, TICK, FlightExecutor, Mode, flight_model
from ._model import Correction, FlightModel, Job
from ._motion import Motion
from ._plan import Plan, Segment, TrackPoint
from ._registry import EXECUTORS, executor_factory
from ._rotorcraft import GroundFlight, RotorcraftFlight
from ._static import StaticExecutor
from ._vehicle import SIMPLE_KIND, Vehicle, default_bidder, known_kinds, vehicle_kind_of

__all__ = [
    "EXECUTORS",
    "FLIGHT_MODELS",
    "REACTION",
    "SIMPLE_KIND",
    "TICK",
    "BodyReport",
    "Correction",
    "Crossing",
    "DistanceDelayBidder",
    "ExecutorFactory",
    "ExecutorHost",
    "FixedWingFlight",
    "FlightExecutor",
    "FlightModel",
    "FlyableBidder",
    "GiveBack",
    "GroundFlight",
    "Job",
    "Mode",
    "Motion",
    "Plan",
    "RotorcraftFlight",
    "Segment",
    "StaticExecutor",
    "TrackPoint",
    "Vehicle",
    "VehicleExecutor",
    "default_bidder",
    "executor_factory",
    "flight_model",
    "known_kinds",
    "vehicle_kind_of",
]
