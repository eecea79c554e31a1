"""``--export-plan DIR``: a finished run's awarded plan as a GCS would load it.

One QGroundControl ``.plan`` per vehicle with legs (``<vehicle>.plan``) and
one GeoJSON of every leg (``plan.geojson``), built by
:mod:`collabtask.missions` from what the running nodes know at the end of
the run (their group records: every award, performed or pending) and placed
on the Earth through the frame about ``origin``.  Scenario positions are
local metres; the origin says where (0, 0) is.  Retracted composites are
left out.  Each vehicle's plan starts from its scenario start position
(the planned home), flies at ``altitude`` metres above it and carries the
scenario's operating area (``config.area``) as an inclusion fence.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from collabtask.execution import Vehicle, vehicle_kind_of
from collabtask.geo import Frame, GeoPoint
from collabtask.missions import (
    DEFAULT_ALTITUDE,
    MAV_TYPE_FIXED_WING,
    MAV_TYPE_GENERIC,
    MAV_TYPE_GROUND_ROVER,
    MAV_TYPE_QUADROTOR,
    PlannedLeg,
    legs_from_records,
    plan_to_geojson,
    plan_to_qgc,
)

from ._engine import Simulation
from ._report import Report

__all__ = ["NO_ORIGIN", "export_plan", "plan_legs", "scenario_origin"]

NO_ORIGIN = (
    "--export-plan: the scenario gives positions in local metres and no origin; "
    "pass --origin LAT,LON[,ALT], the WGS84 point its (0, 0) stands for"
)
"""The error when a plan is asked of a scenario that is nowhere on the Earth."""

_MAV_TYPE = {
    "fixed-wing": MAV_TYPE_FIXED_WING,
    "rotorcraft": MAV_TYPE_QUADROTOR,
    "ground": MAV_TYPE_GROUND_ROVER,
}
"""MAV_TYPE by cost estimator name (what the vehicle kind flies like)."""

_UNSAFE = re.compile(r"[^A-Za-z0-9._-]")


def scenario_origin(scenario: object) -> GeoPoint | None:
    """The scenario's declared origin, if its format has one (``origin``)."""
    origin = getattr(scenario, "origin", None)
    if origin is None or isinstance(origin, GeoPoint):
        return origin
    return GeoPoint(*(float(v) for v in origin))


def plan_legs(sim: Simulation, report: Report, frame: Frame) -> list[PlannedLeg]:
    """Every award the running nodes know at the end of ``sim``, as legs."""
    records = []
    for node_id in [
        *(v.id for v in sim.scenario.vehicles),
        *(o.id for o in sim.scenario.operators),
    ]:
        known = getattr(sim.node(node_id), "known_groups", None)
        if known is not None:
            records += known()
    names = {c.id: c.label for c in report.composites}
    retracted = {c.id for c in report.composites if c.retracted_at is not None}
    speeds = {v.id: s for v in sim.scenario.vehicles if (s := _speed(v)) is not None}
    return legs_from_records(records, frame, speeds=speeds, names=names, exclude=retracted)


def export_plan(
    sim: Simulation,
    report: Report,
    out: Path,
    origin: GeoPoint,
    *,
    altitude: float = DEFAULT_ALTITUDE,
) -> list[Path]:
    """Write ``out/<vehicle>.plan`` per vehicle with legs and ``out/plan.geojson``."""
    frame = Frame(origin)
    legs = plan_legs(sim, report, frame)
    fence = _fence(sim.scenario.config.get("area"), frame)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for v in sim.scenario.vehicles:
        mine = [leg for leg in legs if leg.vehicle == v.id]
        if not mine:
            continue
        kind = vehicle_kind_of(v)
        plan = plan_to_qgc(
            mine,
            home=frame.to_geo(v.at[0], v.at[1]),
            altitude=altitude,
            vehicle_type=_MAV_TYPE.get(kind.estimator, MAV_TYPE_GENERIC)
            if kind
            else MAV_TYPE_GENERIC,
            fence=fence,
        )
        written.append(_write(out / f"{_UNSAFE.sub('_', v.id)}.plan", plan))
    written.append(_write(out / "plan.geojson", plan_to_geojson(legs)))
    return written


def _speed(v: Vehicle) -> float | None:
    if v.speed is not None:
        return v.speed
    kind = vehicle_kind_of(v)
    return kind.max_speed if kind is not None else None


def _fence(area: object, frame: Frame) -> list[GeoPoint]:
    if not (isinstance(area, list) and len(area) == 4):
        return []
    x0, y0, x1, y1 = (float(a) for a in area)
    return [frame.to_geo(x, y) for x, y in ((x0, y0), (x0, y1), (x1, y1), (x1, y0))]


def _write(path: Path, doc: dict[str, Any]) -> Path:
    path.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return path
