"""Missions from files and the awarded plan to files, through :mod:`collabtask.missions`.

``POST /api/import`` takes ``{"filename", "text", "template"?}`` -- a file the
operator dropped on the map (a GeoJSON of hotspots or targets, a FIRMS CSV)
-- and injects one mission per item that
``collabtask.missions.parse_missions(text, filename=...)`` finds, each
checked like a click (operating area, template, parameters); it answers
``{"groups": [...], "refused": [{"item", "error"}]}``.

``GET /api/export?format=plan|geojson`` writes the awarded plan -- every
assigned or performed part as a leg: vehicle, mission, role, position, time
over target and true bearing -- with ``collabtask.missions.plan_to_qgc``
(a QGroundControl ``.plan``) or ``plan_to_geojson``.

Both need :mod:`collabtask.missions`; without it they answer 501 saying so,
and ``/api/config``'s ``missions`` is false (the page then hides the drop
hint and the export buttons).
"""

from __future__ import annotations

import dataclasses
import importlib
import json
from collections.abc import Mapping
from types import ModuleType
from typing import Any, Protocol

from ._binding import BadRequest, ConsoleError
from ._map import MapFrame


class Console(Protocol):
    """What mission files need of the console: its map, a snapshot, an inject."""

    map: MapFrame

    def snapshot(self, since_timeline: int = 0) -> dict[str, Any]: ...

    def inject(self, body: Mapping[str, Any]) -> str: ...


__all__ = ["MissingPackage", "MissionFiles"]


class MissingPackage(ConsoleError):
    """This build has no :mod:`collabtask.missions` (the web layer answers 501)."""


_MAX_TEXT = 20_000_000
"""Largest file the page may send (characters)."""

_LEG_ALIASES = {
    "vehicle": ("vehicle", "vehicle_id"),
    "lat": ("lat", "latitude"),
    "lon": ("lon", "lng", "longitude"),
    "alt": ("alt", "altitude"),
    "time": ("time", "eta", "time_over_target"),
    "bearing": ("bearing", "true_bearing", "heading"),
    "role": ("role", "name"),
    "mission": ("mission", "group"),
    "task_id": ("task_id", "task", "id"),
    "utc": ("utc", "unix_time"),
}


def _module() -> ModuleType | None:
    try:
        return importlib.import_module("collabtask.missions")
    except ImportError:
        return None


class MissionFiles:
    """The console's mission import and plan export (module docstring)."""

    def __init__(self, console: Console) -> None:
        self.console = console

    def available(self) -> bool:
        return _module() is not None

    def _need(self) -> ModuleType:
        mod = _module()
        if mod is None:
            raise MissingPackage(
                "mission files need collabtask.missions, which this build does not have"
            )
        return mod

    def load(self, body: dict[str, Any]) -> dict[str, Any]:
        filename, text = body.get("filename"), body.get("text")
        if not (isinstance(filename, str) and filename):
            raise BadRequest("filename: expected the dropped file's name")
        if not isinstance(text, str) or len(text) > _MAX_TEXT:
            raise BadRequest(f"text: expected the file's contents (at most {_MAX_TEXT} characters)")
        template = body.get("template")
        if template is not None and not isinstance(template, str):
            raise BadRequest("template: expected a template name")
        mod = self._need()
        try:
            missions = list(mod.parse_missions(text, filename=filename))
        except ValueError as exc:
            raise BadRequest(f"{filename}: {exc}") from None
        groups: list[str] = []
        refused: list[dict[str, Any]] = []
        for i, m in enumerate(missions, 1):
            try:
                groups.append(self.console.inject(self._request(m, template)))
            except (ValueError, LookupError, ConsoleError) as exc:
                refused.append({"item": i, "error": str(exc)})
        return {"groups": groups, "refused": refused}

    @staticmethod
    def _request(m: Any, template: str | None) -> dict[str, Any]:
        where = getattr(m, "location", None) or getattr(m, "point", None) or m
        lat, lon = getattr(where, "lat", None), getattr(where, "lon", None)
        req: dict[str, Any] = {
            "template": template or getattr(m, "template", None) or "",
            "lat": lat,
            "lon": lon,
        }
        params = getattr(m, "params", None)
        if params:
            req["params"] = dict(params)
        return req

    def legs(self) -> list[dict[str, Any]]:
        """Every awarded part of every live mission, in time order."""
        c = self.console
        frame = c.snapshot()
        epoch = frame["clock"].get("epoch")
        out = []
        for g in frame["tasks"]:
            if g["state"] == "retracted":
                continue
            for p in g["tasks"]:
                if not p["assignee"] or p["time"] is None:
                    continue
                out.append(
                    {
                        "vehicle": p["assignee"],
                        "mission": g["mission"],
                        "group": g["group"],
                        "role": p["name"],
                        "task_id": p["id"],
                        "lat": p["lat"],
                        "lon": p["lon"],
                        "alt": c.map.origin.alt,
                        "time": p["time"],
                        "bearing": p["bearing"],
                        "utc": None if epoch is None else epoch + p["time"],
                        "state": p["state"],
                    }
                )
        return sorted(out, key=lambda leg: (leg["time"], leg["vehicle"]))

    def export(self, fmt: str) -> tuple[str, str, str]:
        """``(file name, media type, text)`` of the awarded plan as ``fmt``."""
        if fmt not in ("plan", "geojson"):
            raise BadRequest("format: expected plan (QGroundControl) or geojson")
        mod = self._need()
        legs = [_planned_leg(mod, leg) for leg in self.legs()]
        if fmt == "plan":
            out = mod.plan_to_qgc(legs)
            name, media = "collabtask.plan", "application/json"
        else:
            out = mod.plan_to_geojson(legs)
            name, media = "collabtask-plan.geojson", "application/geo+json"
        return name, media, out if isinstance(out, str) else json.dumps(out, indent=1)


def _planned_leg(mod: ModuleType, leg: dict[str, Any]) -> Any:
    """A ``collabtask.missions.PlannedLeg`` from one leg, field by field (by name)."""
    cls: Any = mod.PlannedLeg
    if not isinstance(cls, type) or not dataclasses.is_dataclass(cls):
        return cls(**leg)
    kwargs = {}
    for f in dataclasses.fields(cls):
        for key, names in _LEG_ALIASES.items():
            if f.name in names and leg.get(key) is not None:
                kwargs[f.name] = leg[key]
                break
    make: Any = cls
    return make(**kwargs)
