"""Vehicle kinds and cost estimators: the Cost Estimator of the paper's Figure 2.

``VehicleBidder`` implements :class:`collabtask.tasks.Bidder`; estimators are
strategies chosen by name from :data:`ESTIMATORS`; kinds are data
(``collabtask/data/vehicles.toml``).  See ``docs/vehicles.md``.
"""

from ._bidder import Preferences, VehicleBidder, VehicleState
from ._catalog import load_vehicle_kinds, vehicle_kind
from ._dubins import (
    WORDS,
    DubinsPath,
    dubins_lengths,
    dubins_lengths_from,
    dubins_path,
    sample_path,
)
from ._estimators import (
    ESTIMATORS,
    Approach,
    CostEstimator,
    FixedWingEstimator,
    GroundEstimator,
    Pose,
    RotorcraftEstimator,
    get_estimator,
)
from ._kinds import VehicleKind, VehicleKindError
from ._paper import PAPER_MAP_UNIT, PAPER_TARGET, paper_axes, paper_task, paper_vehicles

__all__ = [
    "ESTIMATORS",
    "PAPER_MAP_UNIT",
    "PAPER_TARGET",
    "WORDS",
    "Approach",
    "CostEstimator",
    "DubinsPath",
    "FixedWingEstimator",
    "GroundEstimator",
    "Pose",
    "Preferences",
    "RotorcraftEstimator",
    "VehicleBidder",
    "VehicleKind",
    "VehicleKindError",
    "VehicleState",
    "dubins_lengths",
    "dubins_lengths_from",
    "dubins_path",
    "get_estimator",
    "load_vehicle_kinds",
    "paper_axes",
    "paper_task",
    "paper_vehicles",
    "sample_path",
    "vehicle_kind",
]
