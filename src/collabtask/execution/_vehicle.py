"""The vehicle specification: what a body is built from, and the kinds it may be.

A :class:`Vehicle` is plain data (a frozen :mod:`msgspec` struct): the
simulator's scenario files list them, ``collabtask node`` builds one from its
options.  :func:`vehicle_kind_of` resolves its kind (packaged kinds with the
vehicle's overrides) and :func:`default_bidder` the cost estimator it bids
with from the state its body reports.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from typing import Annotated

import msgspec

from collabtask.tasks import Bidder
from collabtask.vehicles import VehicleBidder, VehicleKind, VehicleState, load_vehicle_kinds

from ._distance import DistanceDelayBidder

__all__ = ["SIMPLE_KIND", "Vehicle", "default_bidder", "known_kinds", "vehicle_kind_of"]

_NonNegative = Annotated[float, msgspec.Meta(ge=0.0)]
_NodeId = Annotated[str, msgspec.Meta(min_length=1, max_length=64)]


class Vehicle(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """One vehicle: a CTM node with a cost estimator and an executor."""

    id: _NodeId
    kind: str = "fixed-wing"
    """Vehicle kind (chooses the estimator and the executor)."""
    at: tuple[float, float, float]
    """Start state: x (m), y (m), heading (degrees, 0 = +x, counter-clockwise)."""
    speed: Annotated[float, msgspec.Meta(gt=0.0)] | None = None
    """Cruise speed (m/s); ``None`` takes the kind's default."""
    fuel: _NonNegative | None = None
    """Fuel (arbitrary units); ``None`` = unlimited."""
    payload: dict[str, _NonNegative] = {}
    """Consumables on board, e.g. ``{retardant = 2}``."""
    capabilities: tuple[str, ...] | None = None
    """Capabilities; ``None`` takes the kind's default."""
    start: _NonNegative = 0.0
    """Mission time (s) the vehicle joins (late joiners, reinforcements)."""


SIMPLE_KIND = "simple"
"""Vehicle kind that bids with the stand-in :class:`DistanceDelayBidder` (no kinematics)."""


@functools.cache
def _packaged_kinds() -> Mapping[str, VehicleKind]:
    return load_vehicle_kinds()


def known_kinds() -> frozenset[str]:
    """Vehicle kind names a vehicle may have: the packaged kinds plus ``"simple"``."""
    return frozenset(_packaged_kinds()) | {SIMPLE_KIND}


def vehicle_kind_of(vehicle: Vehicle) -> VehicleKind | None:
    """The packaged kind of ``vehicle`` with its overrides; ``None`` for ``"simple"``.

    ``speed`` overrides the kind's ``max_speed`` (lowering ``min_speed`` if
    needed) and ``capabilities`` its capabilities.
    """
    if vehicle.kind == SIMPLE_KIND:
        return None
    kind = _packaged_kinds()[vehicle.kind]
    changes: dict[str, object] = {}
    if vehicle.capabilities is not None:
        changes["capabilities"] = frozenset(vehicle.capabilities)
    if vehicle.speed is not None:
        changes["max_speed"] = vehicle.speed
        changes["min_speed"] = min(kind.min_speed, vehicle.speed)
    return kind.replace(**changes) if changes else kind


def default_bidder(
    vehicle: Vehicle,
    clock: Callable[[], float],
    *,
    state: Callable[[], VehicleState] | None = None,
) -> Bidder:
    """The cost estimator of a vehicle, pricing every bid from ``state()``.

    ``state`` is the body's report of itself (:attr:`VehicleExecutor.state
    <collabtask.execution.VehicleExecutor.state>`: pose, fuel, payload and
    the mission time they hold at).  Packaged kinds bid with
    :class:`collabtask.vehicles.VehicleBidder` (its estimator: Dubins paths
    for fixed wings...) from it; without ``state``, from the start pose, the
    vehicle's fuel and payload overriding the kind's full load, at
    ``clock()``.  Kind ``"simple"`` bids with :class:`DistanceDelayBidder`
    from the start pose (it never moves).
    """
    x, y, heading = vehicle.at
    kind = vehicle_kind_of(vehicle)
    if kind is None:
        caps = frozenset(vehicle.capabilities) if vehicle.capabilities is not None else None
        return DistanceDelayBidder(
            x=x,
            y=y,
            heading=heading,
            speed=vehicle.speed or 25.0,
            capabilities=caps,
            payload=vehicle.payload or None,
        )
    if state is None:
        full = VehicleState.full(kind, x, y, heading)
        fuel = full.fuel if vehicle.fuel is None else vehicle.fuel
        payload = dict(full.payload) if not vehicle.payload else dict(vehicle.payload)

        def state() -> VehicleState:
            return VehicleState(x, y, heading, fuel, payload, time=clock())

    return VehicleBidder(kind, state)
