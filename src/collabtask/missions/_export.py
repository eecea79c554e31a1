"""Exports of the awarded plan: a QGroundControl ``.plan`` per vehicle, and GeoJSON.

QGroundControl plan files (docs.qgroundcontrol.com, "Plan File Format") are
JSON: ``fileType`` ``"Plan"``, ``version`` 1, ``groundStation``, a
``mission`` object (``version`` 2, ``firmwareType`` a MAV_AUTOPILOT value,
``vehicleType`` a MAV_TYPE value, ``cruiseSpeed``, ``hoverSpeed``,
``globalPlanAltitudeMode``, ``plannedHomePosition`` ``[lat, lon, alt]`` and
``items``), a ``geoFence`` (``version`` 2, ``circles``, ``polygons``) and
``rallyPoints`` (``version`` 2, ``points``).  Each leg becomes
``SimpleItem``\\ s:

* ``MAV_CMD_DO_CHANGE_SPEED`` (178, frame 2 ``MAV_FRAME_MISSION``) when the
  leg's speed differs from the last one set: param1 speed type (0 airspeed
  for a fixed wing, 1 ground speed otherwise, as QGroundControl writes it),
  param2 the speed (m/s), param3 -1 (throttle unchanged);
* ``MAV_CMD_NAV_WAYPOINT`` (16, frame 3 ``MAV_FRAME_GLOBAL_RELATIVE_ALT``,
  ``AltitudeMode`` 1, relative to home) at the approach point, the target
  and the exit point: params ``[0, 0, 0, null, lat, lon, altitude]`` (no
  hold, default acceptance radius, pass through, yaw unchanged -- QGC
  writes NaN as ``null``).

A plan carries no time: a ``.plan`` is the route; the times over target are
in the GeoJSON export, and in the award the executor flies.

GeoJSON (RFC 7946, longitude first) holds, per leg, the target as a Point
and the corridor (approach, target, exit) as a LineString, and per vehicle
its whole route as a LineString, each with vehicle, mission, role, kind,
time and true bearing as properties.  A line crossing the antimeridian is
cut there into a MultiLineString (RFC 7946 section 3.1.9).

Pure: builds dicts; the caller writes them (``json.dumps``).
"""

from __future__ import annotations

import datetime as dt
import itertools
import math
from collections.abc import Iterable, Sequence
from typing import Any

from collabtask.geo import GeoPoint, format_bearing

from ._model import PlannedLeg

__all__ = [
    "DEFAULT_ALTITUDE",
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
    "plan_to_geojson",
    "plan_to_qgc",
]

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_FRAME_MISSION = 2
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_AUTOPILOT_GENERIC = 0
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_TYPE_GENERIC = 0
MAV_TYPE_FIXED_WING = 1
MAV_TYPE_QUADROTOR = 2
MAV_TYPE_GROUND_ROVER = 10
_ALTITUDE_MODE_RELATIVE = 1
"""QGroundControl's AltitudeModeRelative (MAV_FRAME_GLOBAL_RELATIVE_ALT)."""

DEFAULT_ALTITUDE = 120.0
"""Metres above home the waypoints are flown at unless the caller says otherwise."""


def plan_to_qgc(
    legs: Sequence[PlannedLeg],
    *,
    home: GeoPoint | None = None,
    altitude: float = DEFAULT_ALTITUDE,
    vehicle_type: int = MAV_TYPE_FIXED_WING,
    firmware_type: int = MAV_AUTOPILOT_ARDUPILOTMEGA,
    cruise_speed: float | None = None,
    hover_speed: float | None = None,
    fence: Sequence[GeoPoint] = (),
) -> dict[str, Any]:
    """One vehicle's legs as a QGroundControl plan (a JSON-ready dict).

    Legs are flown in time order.  ``home`` is the planned home position
    (default: the first waypoint), written with its ``alt`` as given;
    ``altitude`` is metres above home for every waypoint; ``fence`` an
    inclusion polygon (written clockwise, as QGC wants).  ValueError if
    ``legs`` is empty or holds several vehicles.
    """
    if not legs:
        raise ValueError("plan_to_qgc: no legs (a plan needs at least one mission item)")
    vehicles = sorted({leg.vehicle for leg in legs})
    if len(vehicles) > 1:
        raise ValueError(f"plan_to_qgc: one vehicle per plan, got legs of {', '.join(vehicles)}")
    if not math.isfinite(altitude):
        raise ValueError(f"plan_to_qgc: altitude must be finite, got {altitude!r}")
    ordered = sorted(legs, key=lambda leg: (leg.time, leg.task))
    fixed_wing = vehicle_type == MAV_TYPE_FIXED_WING
    speed_type = 0 if fixed_wing else 1  # airspeed, else ground speed (as QGC writes it)
    items: list[dict[str, Any]] = []
    speed: float | None = None
    for leg in ordered:
        if leg.speed is not None and leg.speed != speed:
            speed = leg.speed
            items.append(_item(MAV_CMD_DO_CHANGE_SPEED, [speed_type, speed, -1, 0, 0, 0, 0], items))
        for point in _waypoints(leg):
            items.append(_waypoint(point, altitude, items))
    first_speed = next((leg.speed for leg in ordered if leg.speed is not None), None)
    start = home if home is not None else _waypoints(ordered[0])[0]
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "mission": {
            "version": 2,
            "firmwareType": firmware_type,
            "vehicleType": vehicle_type,
            "cruiseSpeed": cruise_speed or first_speed or 15.0,
            "hoverSpeed": hover_speed or (None if fixed_wing else first_speed) or 5.0,
            "globalPlanAltitudeMode": _ALTITUDE_MODE_RELATIVE,
            "plannedHomePosition": [start.lat, start.lon, start.alt],
            "items": items,
        },
        "geoFence": {
            "version": 2,
            "circles": [],
            "polygons": (
                [{"version": 1, "inclusion": True, "polygon": _clockwise(fence)}] if fence else []
            ),
        },
        "rallyPoints": {"version": 2, "points": []},
    }


def _waypoints(leg: PlannedLeg) -> list[GeoPoint]:
    return [p for p in (leg.approach, leg.target, leg.exit) if p is not None]


def _item(command: int, params: list[Any], items: Sequence[object]) -> dict[str, Any]:
    return {
        "type": "SimpleItem",
        "autoContinue": True,
        "command": command,
        "doJumpId": len(items) + 1,
        "frame": MAV_FRAME_MISSION,
        "params": params,
    }


def _waypoint(p: GeoPoint, altitude: float, items: Sequence[object]) -> dict[str, Any]:
    return {
        "type": "SimpleItem",
        "AMSLAltAboveTerrain": None,
        "Altitude": altitude,
        "AltitudeMode": _ALTITUDE_MODE_RELATIVE,
        "autoContinue": True,
        "command": MAV_CMD_NAV_WAYPOINT,
        "doJumpId": len(items) + 1,
        "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT,
        "params": [0, 0, 0, None, p.lat, p.lon, altitude],
    }


def _clockwise(points: Sequence[GeoPoint]) -> list[list[float]]:
    # Shoelace over (lon, lat): positive is counter-clockwise seen from above.
    area = sum(
        a.lon * b.lat - b.lon * a.lat for a, b in zip(points, [*points[1:], points[0]], strict=True)
    )
    ordered = list(reversed(points)) if area > 0 else list(points)
    return [[p.lat, p.lon] for p in ordered]


# --------------------------------------------------------------------------- GeoJSON


def plan_to_geojson(legs: Iterable[PlannedLeg], *, epoch: float | None = None) -> dict[str, Any]:
    """The legs of any number of vehicles as one GeoJSON FeatureCollection.

    ``epoch`` (UNIX seconds of mission time 0), when given, adds each
    time over target as UTC ISO 8601 (``time_utc``).
    """
    ordered = sorted(legs, key=lambda leg: (leg.vehicle, leg.time, leg.task))
    features: list[dict[str, Any]] = []
    routes: dict[str, list[GeoPoint]] = {}
    for leg in ordered:
        props = _properties(leg, epoch)
        features.append(_feature(_point(leg.target), {"element": "target", **props}))
        corridor = _waypoints(leg)
        if len(corridor) > 1:
            features.append(_feature(_line(corridor), {"element": "corridor", **props}))
        routes.setdefault(leg.vehicle, []).extend(corridor)
    for vehicle, points in routes.items():
        if len(points) > 1:
            n = sum(1 for leg in ordered if leg.vehicle == vehicle)
            features.append(
                _feature(_line(points), {"element": "route", "vehicle": vehicle, "legs": n})
            )
    return {"type": "FeatureCollection", "features": features}


def _properties(leg: PlannedLeg, epoch: float | None) -> dict[str, Any]:
    b = leg.bearing_deg_true
    props: dict[str, Any] = {
        "vehicle": leg.vehicle,
        "mission": leg.mission,
        "role": leg.role,
        "kind": leg.kind,
        "task": leg.task,
        "time": leg.time,
        "bearing_deg_true": b,
        "bearing": format_bearing(b) if b is not None else None,
        "speed": leg.speed,
        "done": leg.done,
    }
    if epoch is not None:
        when = dt.datetime.fromtimestamp(epoch + leg.time, tz=dt.timezone.utc)
        props["time_utc"] = when.isoformat(timespec="milliseconds").replace("+00:00", "Z")
    return props


def _feature(geometry: dict[str, Any], properties: dict[str, Any]) -> dict[str, Any]:
    return {"type": "Feature", "geometry": geometry, "properties": properties}


def _point(p: GeoPoint) -> dict[str, Any]:
    return {"type": "Point", "coordinates": [p.lon, p.lat]}


def _line(points: Sequence[GeoPoint]) -> dict[str, Any]:
    """A LineString, or a MultiLineString cut at the antimeridian."""
    parts: list[list[list[float]]] = [[[points[0].lon, points[0].lat]]]
    for a, b in itertools.pairwise(points):
        step = b.lon - a.lon
        if abs(step) > 180.0:
            # The short way crosses +-180: unwrap b, find the latitude at the cut.
            side = 180.0 if step < 0 else -180.0
            b_lon = b.lon + (360.0 if step < 0 else -360.0)
            f = (side - a.lon) / (b_lon - a.lon)
            lat = a.lat + f * (b.lat - a.lat)
            parts[-1].append([side, lat])
            parts.append([[-side, lat]])
        parts[-1].append([b.lon, b.lat])
    if len(parts) == 1:
        return {"type": "LineString", "coordinates": parts[0]}
    return {"type": "MultiLineString", "coordinates": parts}
