"""Vehicle kinds as data (``data/vehicles.toml``): kinematics, consumables, payload.

A kind is what is the same for every vehicle of a type; a vehicle's changing
condition (where it is, fuel left, payload left) is its
:class:`~collabtask.vehicles.VehicleState`.  New kinds need no code change:
add a ``[[kind]]`` table naming one of the registered estimators.
Reading the file (and checking the estimator names against the registry)
is :mod:`._catalog`'s, so this module depends on nothing of the package.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import msgspec

__all__ = ["VehicleKind", "VehicleKindError"]


class VehicleKindError(ValueError):
    """A vehicle-kind file is missing, malformed or names an unknown estimator."""


class VehicleKind(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """Static properties of one kind of vehicle (units: m, s, deg, fuel units)."""

    name: str
    """Registry name, e.g. ``"ucav"``."""
    estimator: str
    """Name of its cost estimator in :data:`collabtask.vehicles.ESTIMATORS`."""
    max_speed: float
    """Fastest speed, m/s (> 0)."""
    description: str = ""
    capabilities: frozenset[str] = frozenset()
    """What it can do; a task needing anything else gets no bid."""
    min_speed: float = 0.0
    """Slowest forward speed, m/s; > 0 for aircraft that cannot stop."""
    min_turn_radius: float = 0.0
    """Minimum turn radius, m (fixed wing)."""
    turn_rate: float = 0.0
    """Turn-in-place rate, deg/s (rotorcraft, ground); 0 = instant."""
    approach_distance: float = 0.0
    """Straight run-in before the target on the approach heading, m (rotorcraft)."""
    detour_factor: float = 1.0
    """Route length over straight-line distance (ground vehicles, >= 1)."""
    fuel_capacity: float = math.inf
    """Full tank or battery, fuel units."""
    fuel_reserve: float = 0.0
    """Fuel that must remain after a task (the way home)."""
    burn_rate: float = 0.0
    """Fuel units per second while moving."""
    burn_idle: float = 0.0
    """Fuel units per second while waiting (loiter, hover or idle)."""
    payload: Mapping[str, float] = msgspec.field(default_factory=dict)
    """Default load-out: consumable name -> amount."""

    def __post_init__(self) -> None:
        problems = []
        if not (self.max_speed > 0 and math.isfinite(self.max_speed)):
            problems.append("max_speed must be a finite number > 0")
        if not 0 <= self.min_speed <= self.max_speed:
            problems.append("min_speed must be in [0, max_speed]")
        for field in ("min_turn_radius", "turn_rate", "approach_distance", "fuel_reserve"):
            v = getattr(self, field)
            if not (v >= 0 and math.isfinite(v)):
                problems.append(f"{field} must be a finite number >= 0")
        for field in ("burn_rate", "burn_idle"):
            v = getattr(self, field)
            if not (v >= 0 and math.isfinite(v)):
                problems.append(f"{field} must be a finite number >= 0")
        if not self.detour_factor >= 1:
            problems.append("detour_factor must be >= 1")
        if not self.fuel_capacity >= self.fuel_reserve:
            problems.append("fuel_capacity must be >= fuel_reserve")
        if self.burn_idle > self.burn_rate:
            # Waiting must never be cheaper per second in fuel than moving
            # less, or cost would fall with delay (paper Figure 6 rises).
            problems.append("burn_idle must be <= burn_rate")
        if any(not (v >= 0) for v in self.payload.values()):
            problems.append("payload amounts must be >= 0")
        if problems:
            raise ValueError(f"vehicle kind {self.name!r}: " + "; ".join(problems))

    def replace(self, **changes: Any) -> VehicleKind:
        """A copy with some fields changed, validated like a file entry.

        For per-vehicle overrides (a scenario's ``speed``, ``capabilities``):
        ``kind.replace(max_speed=30.0, capabilities={"sensor"})``.
        """
        fields = msgspec.structs.asdict(self)
        unknown = sorted(set(changes) - set(fields))
        if unknown:
            raise VehicleKindError(f"vehicle kind {self.name!r}: unknown fields {unknown}")
        fields.update(changes)
        try:
            return msgspec.convert(fields, VehicleKind, strict=False)
        except (msgspec.ValidationError, ValueError) as exc:
            raise VehicleKindError(f"vehicle kind {self.name!r}: {exc}") from None
