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
* :class:`StaticExecutor` -- performs at the awarded time, by fiat;
* :class:`MavlinkExecutor` -- a real or SITL autopilot over MAVLink 2, its timed
  approach closed on the ETA it observes (:class:`EtaController`; docs/autopilot.md).

Layering: above ``protocol``, ``vehicles``, ``tasks`` and ``costs``; below
``sim`` and ``net``, and imports neither.  See ``docs/simulator.md``.
"""

from ._body import BodyReport, Crossing, ExecutorFactory, ExecutorHost, GiveBack, VehicleExecutor
from ._distance import DistanceDelayBidder
from ._fixed_wing import FixedWingFlight, FlyableBidder
from ._flight import FLIGHT_MODELS, REACTION, TICK, FlightExecutor, Mode, flight_model
from ._mavlink import MavlinkConfig, MavlinkExecutor, MavlinkPort
from ._mavlink_eta import EtaConfig, EtaController, EtaFix, Guidance, Phase
from ._mavlink_io import MavlinkUnavailable, PymavlinkPort, mavlink_factory
from ._mavlink_link import AutopilotLink, CommandResult, LinkConfig, Outgoing, Telemetry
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
    "AutopilotLink",
    "BodyReport",
    "CommandResult",
    "Correction",
    "Crossing",
    "DistanceDelayBidder",
    "EtaConfig",
    "EtaController",
    "EtaFix",
    "ExecutorFactory",
    "ExecutorHost",
    "FixedWingFlight",
    "FlightExecutor",
    "FlightModel",
    "FlyableBidder",
    "GiveBack",
    "GroundFlight",
    "Guidance",
    "Job",
    "LinkConfig",
    "MavlinkConfig",
    "MavlinkExecutor",
    "MavlinkPort",
    "MavlinkUnavailable",
    "Mode",
    "Motion",
    "Outgoing",
    "Phase",
    "Plan",
    "PymavlinkPort",
    "RotorcraftFlight",
    "Segment",
    "StaticExecutor",
    "Telemetry",
    "TrackPoint",
    "Vehicle",
    "VehicleExecutor",
    "default_bidder",
    "executor_factory",
    "flight_model",
    "known_kinds",
    "mavlink_factory",
    "vehicle_kind_of",
]
