"""Mission files: what operators hand the team, and what the team hands back to a GCS.

In: :func:`read_missions` (a file) or :func:`parse_missions` (bytes or text
in memory) turn a GeoJSON FeatureCollection of Points or a NASA FIRMS
active-fire CSV into :class:`MissionRequest` s at WGS84 positions, checked
whole against the task library before anything is injected; bad rows are
:class:`MissionFileError` s naming their line or feature.

Out: :func:`legs_from_records` places the awarded plan (nodes' group
records) on the Earth as :class:`PlannedLeg` s; :func:`plan_to_qgc` makes a
QGroundControl ``.plan`` of one vehicle's legs and :func:`plan_to_geojson`
a GeoJSON of everyone's.

See ``docs/missions.md``.  Pure: the only I/O is :func:`read_missions`
reading the file it is given; no clock.
"""

from ._export import (
    DEFAULT_ALTITUDE,
    MAV_AUTOPILOT_ARDUPILOTMEGA,
    MAV_AUTOPILOT_GENERIC,
    MAV_AUTOPILOT_PX4,
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
    MAV_FRAME_MISSION,
    MAV_TYPE_FIXED_WING,
    MAV_TYPE_GENERIC,
    MAV_TYPE_GROUND_ROVER,
    MAV_TYPE_QUADROTOR,
    plan_to_geojson,
    plan_to_qgc,
)
from ._firms import (
    CONFIDENCE_CLASSES,
    FIRMS_TEMPLATE,
    REQUIRED_COLUMNS,
    Confidence,
    confidence_threshold,
)
from ._legs import DEFAULT_RUN_IN, legs_from_records
from ._model import FilteredRow, MissionBatch, MissionFileError, MissionRequest, PlannedLeg
from ._read import DEFAULT_MIN_CONFIDENCE, parse_missions, read_missions

__all__ = [
    "CONFIDENCE_CLASSES",
    "DEFAULT_ALTITUDE",
    "DEFAULT_MIN_CONFIDENCE",
    "DEFAULT_RUN_IN",
    "FIRMS_TEMPLATE",
    "MAV_AUTOPILOT_ARDUPILOTMEGA",
    "MAV_AUTOPILOT_GENERIC",
    "MAV_AUTOPILOT_PX4",
    "MAV_CMD_DO_CHANGE_SPEED",
    "MAV_CMD_NAV_WAYPOINT",
    "MAV_FRAME_GLOBAL_RELATIVE_ALT",
    "MAV_FRAME_MISSION",
    "MAV_TYPE_FIXED_WING",
    "MAV_TYPE_GENERIC",
    "MAV_TYPE_GROUND_ROVER",
    "MAV_TYPE_QUADROTOR",
    "REQUIRED_COLUMNS",
    "Confidence",
    "FilteredRow",
    "MissionBatch",
    "MissionFileError",
    "MissionRequest",
    "PlannedLeg",
    "confidence_threshold",
    "legs_from_records",
    "parse_missions",
    "plan_to_geojson",
    "plan_to_qgc",
    "read_missions",
]
