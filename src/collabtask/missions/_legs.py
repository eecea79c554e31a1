"""The awarded plan as legs: what each vehicle is to fly, in WGS84, from group records.

Every node keeps a :class:`collabtask.protocol.GroupRecord` per composite
task (``Node.known_groups()``): its executable tasks (kind, role, target in
the team's local metres) and, per task, the slot of the award (assignee,
awarded ``time`` and ``heading``).  A leg is one awarded slot placed on the
Earth through the team's :class:`collabtask.geo.Frame`, with an approach
point ``run_in`` metres upstream of the target on the awarded heading and an
exit point ``run_out`` metres downstream, so that an autopilot flying
approach, target, exit crosses the target on that heading.

Headings in records are the paper's (degrees counter-clockwise from +x,
east); a leg carries the true bearing at the target
(:meth:`collabtask.geo.Frame.bearing_at`).

Records of one group from several nodes (the simulator's whole team) are
merged: the highest group epoch wins, and within it each slot is taken from
the record with the newest plan, then the highest task epoch, then performed
over pending.

Pure: no clock, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Iterable, Mapping

from collabtask.geo import Frame, GeoPoint
from collabtask.protocol import GroupRecord, WireGeo, WireSlot

from ._model import PlannedLeg

__all__ = ["DEFAULT_RUN_IN", "legs_from_records"]

DEFAULT_RUN_IN = 500.0
"""Metres of straight run-in before the target on the awarded heading (and run-out after)."""


def legs_from_records(
    records: Iterable[GroupRecord],
    frame: Frame,
    *,
    run_in: float = DEFAULT_RUN_IN,
    run_out: float | None = None,
    speeds: Mapping[str, float] | None = None,
    names: Mapping[str, str] | None = None,
    exclude: Collection[str] = (),
) -> list[PlannedLeg]:
    """Every awarded task of ``records`` as a :class:`PlannedLeg`, by vehicle then time.

    ``speeds`` gives a vehicle's planned speed (m/s); ``names`` a composite
    id's label; groups in ``exclude`` (retracted ones) are left out.
    ``run_out`` defaults to ``run_in``.  Slots with no assignee or no
    awarded time are not legs.
    """
    if not (math.isfinite(run_in) and run_in >= 0):
        raise ValueError(f"run_in: expected metres >= 0, got {run_in!r}")
    out_m = run_in if run_out is None else run_out
    if not (math.isfinite(out_m) and out_m >= 0):
        raise ValueError(f"run_out: expected metres >= 0, got {run_out!r}")
    legs: list[PlannedLeg] = []
    for rec, slots in _merged(records):
        if rec.group in exclude:
            continue
        for index, slot in sorted(slots.items()):
            if not slot.assignee or "time" not in slot.values or index >= len(rec.tasks):
                continue
            task = rec.tasks[index]
            if isinstance(task.x, WireGeo):  # a team with an origin (docs/geography.md)
                target = GeoPoint(task.x.lat, task.x.lon, float(task.x.alt))
                x, y = frame.to_plane(target)
            else:
                x, y = float(task.x), float(task.y)
                target = frame.to_geo(x, y)
            heading = slot.values.get("heading")
            approach = exit_ = None
            bearing = None
            if heading is not None:
                rad = math.radians(heading)
                c, s = math.cos(rad), math.sin(rad)
                bearing = frame.bearing_at(x, y, heading)
                approach = frame.to_geo(x - run_in * c, y - run_in * s)
                exit_ = frame.to_geo(x + out_m * c, y + out_m * s)
            legs.append(
                PlannedLeg(
                    vehicle=slot.assignee,
                    mission=(names or {}).get(rec.group, rec.group),
                    role=task.name or task.kind,
                    target=target,
                    time=float(slot.values["time"]),
                    bearing_deg_true=bearing,
                    approach=approach,
                    speed=(speeds or {}).get(slot.assignee),
                    exit=exit_,
                    task=f"{rec.group}/{index}",
                    kind=task.kind,
                    done=slot.done,
                )
            )
    legs.sort(key=lambda leg: (leg.vehicle, leg.time, leg.task))
    return legs


def _merged(records: Iterable[GroupRecord]) -> list[tuple[GroupRecord, dict[int, WireSlot]]]:
    groups: dict[str, list[GroupRecord]] = {}
    for rec in records:
        groups.setdefault(rec.group, []).append(rec)
    merged = []
    for recs in groups.values():
        top = max(r.epoch for r in recs)
        current = [r for r in recs if r.epoch == top]
        base = max(current, key=lambda r: (r.plan, r.planner, len(r.tasks)))
        best: dict[int, tuple[tuple[int, int, bool, bool], WireSlot]] = {}
        for r in current:
            if r.tasks != base.tasks:
                continue  # another version of the request: not this plan's tasks
            for s in r.slots:
                key = (r.plan, s.epoch, s.done, bool(s.assignee))
                if s.index not in best or key > best[s.index][0]:
                    best[s.index] = (key, s)
        merged.append((base, {i: s for i, (_, s) in best.items()}))
    return merged
