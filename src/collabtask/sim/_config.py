"""A scenario's ``[config]`` table: the :class:`~collabtask.protocol.NodeConfig` of its nodes."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from collabtask.geo import GeoPoint
from collabtask.protocol import GridTooLarge, NodeConfig, check_grid
from collabtask.tasks import TaskLibrary

from ._scenario import ScenarioError

__all__ = ["GRID_KEYS", "node_config"]

GRID_KEYS = ("time_horizon", "time_step", "heading_step", "lead_time")
"""``[config]`` keys that set the bid grid (:class:`collabtask.tasks.GridSpec` fields)."""


def node_config(
    overrides: Mapping[str, float | int | bool | str | list[float]],
    *,
    source: str = "<scenario>",
    library: TaskLibrary | None = None,
    auth_overhead: int = 0,
    origin: GeoPoint | None = None,
) -> NodeConfig:
    """``NodeConfig()`` with a scenario's ``[config]`` overrides, checked field by field.

    The grid keys (:data:`GRID_KEYS`) set ``NodeConfig.grid``; a grid on which
    some template of ``library`` would need cost functions too large for one
    bid datagram is refused (:func:`collabtask.protocol.check_grid`).
    ``origin`` is the scenario's (``NodeConfig.origin``: targets travel as WGS84).
    """
    defaults = NodeConfig()
    known = {f.name: f for f in dataclasses.fields(defaults)}
    changes: dict[str, Any] = {} if origin is None else {"origin": origin}
    grid: dict[str, float] = {}
    for key, value in overrides.items():
        path = f"{source}: config.{key}"
        if key in GRID_KEYS:
            if (
                not isinstance(value, int | float)
                or isinstance(value, bool)
                or not math.isfinite(value)
                or value < 0
            ):
                raise ScenarioError(f"{path}: expected a number >= 0, got {value!r}")
            grid[key] = float(value)
            continue
        if key == "origin":
            raise ScenarioError(
                f"{path}: the origin is the scenario's top-level table, origin = {{ lat, lon, alt }}"
            )
        if key not in known:
            settable = ", ".join(
                k for k, v in known.items() if _scalar(getattr(defaults, k)) and k != "origin"
            )
            raise ScenarioError(
                f"{path}: unknown NodeConfig field (known: {settable}, {', '.join(GRID_KEYS)}, area)"
            )
        if key == "area":
            changes[key] = _area(value, path)
            continue
        if isinstance(value, list):
            raise ScenarioError(f"{path}: expected a single value, got {value!r}")
        current = getattr(defaults, key)
        if not _scalar(current):
            raise ScenarioError(f"{path}: cannot be set from a scenario file")
        number = isinstance(value, int | float) and not isinstance(value, bool)
        if isinstance(current, bool) or (current is None and isinstance(value, bool)):
            if not isinstance(value, bool):
                raise ScenarioError(f"{path}: expected true or false, got {value!r}")
        elif isinstance(current, int | float) or current is None:
            if not number or not math.isfinite(float(value)) or float(value) < 0:
                raise ScenarioError(f"{path}: expected a number >= 0, got {value!r}")
            if isinstance(current, int) and not float(value).is_integer():
                raise ScenarioError(f"{path}: expected an integer, got {value!r}")
            value = int(value) if isinstance(current, int) else float(value)
        elif isinstance(current, str) and not isinstance(value, str):
            raise ScenarioError(f"{path}: expected a string, got {value!r}")
        changes[key] = value
    if grid:
        try:
            changes["grid"] = dataclasses.replace(defaults.grid, **grid)
        except ValueError as exc:
            raise ScenarioError(f"{source}: config: {exc}") from None
    try:
        config = dataclasses.replace(defaults, **changes)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"{source}: config: {exc}") from None
    try:
        check_grid(
            config.grid,
            library if library is not None else TaskLibrary.default(),
            auth_overhead=auth_overhead,
        )
    except GridTooLarge as exc:
        keys = ", ".join(f"config.{k}" for k in GRID_KEYS if k in grid) or "config"
        raise ScenarioError(f"{source}: {keys}: {exc}") from None
    return config


def _area(value: object, path: str) -> tuple[float, float, float, float]:
    """An operating area ``[xmin, ymin, xmax, ymax]`` (metres) from a scenario file."""
    if not (
        isinstance(value, list)
        and len(value) == 4
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
        and all(math.isfinite(v) for v in value)
    ):
        raise ScenarioError(f"{path}: expected [xmin, ymin, xmax, ymax] in metres, got {value!r}")
    xmin, ymin, xmax, ymax = (float(v) for v in value)
    if not (xmin < xmax and ymin < ymax):
        raise ScenarioError(f"{path}: expected xmin < xmax and ymin < ymax, got {value!r}")
    return xmin, ymin, xmax, ymax


def _scalar(value: object) -> bool:
    return value is None or isinstance(value, bool | int | float | str)
