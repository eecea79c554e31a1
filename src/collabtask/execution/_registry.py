"""The executor registry: which body flies a vehicle of each kind."""

from __future__ import annotations

from collections.abc import Mapping

from ._body import ExecutorFactory
from ._flight import FlightExecutor
from ._static import StaticExecutor
from ._vehicle import SIMPLE_KIND, Vehicle

__all__ = ["EXECUTORS", "executor_factory"]

EXECUTORS: dict[str, ExecutorFactory] = {}
"""Executor factories by vehicle kind, overriding the default.

Kinds not listed get the default (:func:`executor_factory`):
:class:`StaticExecutor` for ``"simple"``, :class:`FlightExecutor`
(kinematics and the time-aware controller) for every packaged kind.
"""


def executor_factory(
    vehicle: Vehicle, registry: Mapping[str, ExecutorFactory] | None = None
) -> ExecutorFactory:
    """The factory of ``vehicle``'s body: ``registry`` (default :data:`EXECUTORS`) by
    kind, else kind ``"simple"`` performs on time by fiat and every packaged kind
    flies its kinematics."""
    chosen = (EXECUTORS if registry is None else registry).get(vehicle.kind)
    if chosen:
        return chosen
    return StaticExecutor if vehicle.kind == SIMPLE_KIND else FlightExecutor
