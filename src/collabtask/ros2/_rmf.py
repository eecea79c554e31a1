"""Open-RMF: a task request read into a collabtask mission, and priced by a dry-run auction.

Theory of operation
-------------------
An RMF dispatcher publishes a ``BidNotice`` whose ``request`` is the task
request as JSON: ``{"category": ..., "description": {...},
"unix_millis_earliest_start_time"?: ...}``.  :func:`mission_from_request`
turns it into the console's injection body or refuses it with the reason:

* the ``category`` names a collabtask template: the table
  :data:`DEFAULT_CATEGORIES` (RMF's ``patrol`` of one place is a ``survey``)
  amended by ``collabtask ros2 --rmf-category CATEGORY=TEMPLATE``, and any
  template or task kind of the team's library under its own name
  (``three-phase``, ``wildfire-hotspot``, ``inspect``...);
* the place is ``description.place`` or the only entry of
  ``description.places`` (a patrol of one round): a ``"geo:LAT,LON"`` string,
  a ``{"lat", "lon"}`` object, or the name of a place in the
  ``--rmf-places`` file.  RMF names places on its navigation graph; a
  collabtask team has none, so a name must be mapped to where it is;
* ``description.params`` are collabtask task parameters (``deadline``...),
  and an earliest start time in the future becomes ``not_before``.

:func:`dry_run` prices the mission as the team itself would, without telling
the team: the library decomposes it on the team's grid, every vehicle whose
telemetry has been heard bids with its own kind's cost estimator
(:class:`collabtask.vehicles.VehicleBidder`) from where it last reported
being, and the team's assigner solves the round.  The proposal's cost is the
solution's total cost; its finish time is the latest awarded time plus that
part's duration.  What each vehicle already holds is not priced in (the
bridge does not know the vehicles' pending tasks as the vehicles do), so a
busy team's real award may come later than proposed.

This module does no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from collabtask.assign import Bid, Problem, solve
from collabtask.geo import GeoPoint, parse_geo
from collabtask.protocol import VehicleSeen
from collabtask.tasks import GridSpec, TaskLanguageError, TaskLibrary
from collabtask.vehicles import VehicleBidder, VehicleState, vehicle_kind

from ._commands import Refusal

__all__ = [
    "DEFAULT_CATEGORIES",
    "Proposal",
    "dry_run",
    "mission_from_request",
]

DEFAULT_CATEGORIES: Mapping[str, str] = {"patrol": "survey"}
"""RMF task categories that map to a collabtask template by default."""


@dataclass(frozen=True, slots=True)
class Proposal:
    """A dry-run auction's outcome."""

    vehicles: tuple[str, ...]
    """The winners, by part."""
    cost: float
    finish: float
    """Mission seconds when the last part is done."""


def _place(value: object, places: Mapping[str, GeoPoint]) -> GeoPoint:
    if isinstance(value, str):
        try:
            geo = parse_geo(value)
        except ValueError as exc:
            raise Refusal("rmf", f"place {value!r}: {exc}") from None
        if geo is not None:
            return geo
        if value in places:
            return places[value]
        known = ", ".join(sorted(places)) or "none: pass --rmf-places FILE"
        raise Refusal(
            "rmf", f"place {value!r}: not a geo:LAT,LON position nor a known place ({known})"
        )
    if isinstance(value, dict) and "lat" in value and "lon" in value:
        lat, lon = value["lat"], value["lon"]
        if isinstance(lat, int | float) and isinstance(lon, int | float):
            try:
                return GeoPoint(float(lat), float(lon))
            except ValueError as exc:
                raise Refusal("rmf", f"place: {exc}") from None
    raise Refusal(
        "rmf", f"place: expected geo:LAT,LON, {{lat, lon}} or a place name, got {value!r}"
    )


def mission_from_request(
    request: str | Mapping[str, Any],
    *,
    library: TaskLibrary,
    categories: Mapping[str, str],
    places: Mapping[str, GeoPoint],
    now_unix: float,
) -> dict[str, Any]:
    """The console injection body (``template``, ``lat``, ``lon``, ``params``) of an RMF request."""
    import json

    if isinstance(request, str):
        try:
            req = json.loads(request)
        except ValueError as exc:
            raise Refusal("json", f"request: malformed JSON: {exc}") from None
    else:
        req = dict(request)
    if not isinstance(req, dict):
        raise Refusal("json", "request: expected a JSON object")
    category = req.get("category")
    if not isinstance(category, str) or not category:
        raise Refusal("rmf", "request.category: expected a task category")
    template = categories.get(category, category if category in library else None)
    if template is None:
        mapped = ", ".join(f"{k}={v}" for k, v in sorted(categories.items()))
        raise Refusal(
            "template",
            f"request.category {category!r}: no collabtask template (mapped: {mapped}; "
            f"or name one of: {', '.join(library.names)})",
        )
    desc = req.get("description", {})
    if not isinstance(desc, dict):
        raise Refusal("rmf", "request.description: expected an object")
    if "place" in desc:
        where = desc["place"]
    else:
        seq = desc.get("places")
        if not isinstance(seq, list) or len(seq) != 1:
            raise Refusal(
                "rmf",
                "request.description: expected one place (place, or places with one entry): "
                "a collabtask mission has one target",
            )
        where = seq[0]
        rounds = desc.get("rounds", 1)
        if rounds != 1:
            raise Refusal("rmf", f"request.description.rounds: only 1 is supported, got {rounds!r}")
    geo = _place(where, places)
    params = desc.get("params", {})
    if not isinstance(params, dict):
        raise Refusal("params", "params: expected an object of numbers")
    params = dict(params)
    start = req.get("unix_millis_earliest_start_time")
    if start is not None:
        if not isinstance(start, int | float) or not math.isfinite(start):
            raise Refusal("rmf", "request.unix_millis_earliest_start_time: expected a number")
        wait = float(start) / 1000.0 - now_unix
        if wait > 0 and "not_before" not in params:
            params["not_before"] = round(wait, 3)
    return {"template": template, "lat": geo.lat, "lon": geo.lon, "params": params}


def _constant(state: VehicleState) -> Callable[[], VehicleState]:
    return lambda: state


def dry_run(
    *,
    library: TaskLibrary,
    template: str,
    location: tuple[float, float],
    params: Mapping[str, float],
    now: float,
    grid: GridSpec,
    vehicles: Sequence[VehicleSeen],
    solver: str = "exact",
) -> Proposal:
    """Price a mission by the team's own cost functions and assigner (module docstring)."""
    try:
        dec = library.decompose(template, location, now=now, grid=grid, params=params)
    except TaskLanguageError as exc:
        raise Refusal("params", f"params: {exc}") from None
    if not vehicles:
        raise Refusal("rmf", "no vehicle has reported telemetry yet: nothing to price with")
    bids: list[Bid] = []
    for v in vehicles:
        try:
            kind = vehicle_kind(v.kind)
        except KeyError:
            continue  # a kind this installation does not know: it cannot be priced here
        full = VehicleState.full(kind, v.x, v.y, v.heading, time=v.time)
        state = (
            full
            if v.fuel is None
            else VehicleState(v.x, v.y, v.heading, max(v.fuel, 0.0), full.payload, v.time)
        )
        bidder = VehicleBidder(kind, _constant(state))
        for i, task in enumerate(dec.tasks):
            cf = bidder.cost(task, now=now, commitments=())
            if cf is not None:
                bids.append(Bid(v.vehicle, i, cf))
    sol = solve(Problem(len(dec.tasks), tuple(bids), dec.constraints), solver=solver)
    if not sol.feasible:
        raise Refusal("rmf", f"the team cannot do it: {sol.reason or 'no feasible assignment'}")
    finish = max(
        float(a.values.get("time", now)) + dec.tasks[a.task].duration for a in sol.assignments
    )
    return Proposal(tuple(a.vehicle for a in sol.assignments), float(sol.total_cost), finish)
