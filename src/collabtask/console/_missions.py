"""Missions from files and the awarded plan to files, through :mod:`collabtask.missions`.

``POST /api/import`` takes ``{"filename", "text", "template"?}`` -- a file the
operator dropped on the map (a GeoJSON of hotspots or targets, a NASA FIRMS
CSV) -- and injects one mission per item that
:func:`collabtask.missions.parse_missions` finds, each checked like a click
(operating area, template, parameters); it answers ``{"groups": [...],
"refused": [{"item", "error"}], "skipped": [...], "filtered": N}`` (rows the
file itself got wrong, by line; FIRMS rows below the confidence floor).

``GET /api/export?format=plan|geojson`` writes the awarded plan of every
mission not retracted, from the team's records
(:func:`collabtask.missions.legs_from_records`: the target, the approach and
exit points on the awarded bearing, the time over target), with
:func:`~collabtask.missions.plan_to_qgc` (a QGroundControl ``.plan``) or
:func:`~collabtask.missions.plan_to_geojson`.

``MissingPackage`` stays for builds that leave :mod:`collabtask.missions`
out: the web layer answers 501 and ``/api/config``'s ``missions`` is false.
"""

from __future__ import annotations

import importlib
import json
from collections.abc import Mapping
from types import ModuleType
from typing import Any, Protocol

from ._binding import BadRequest, ConsoleError
from ._map import MapFrame
from ._words import mission_label


class Console(Protocol):
    """What mission files need of the console: its map, binding and world, an inject."""

    map: MapFrame
    binding: Any
    world: Any

    def inject(self, body: Mapping[str, Any]) -> str: ...


__all__ = ["MissingPackage", "MissionFiles"]


class MissingPackage(ConsoleError):
    """This build has no :mod:`collabtask.missions` (the web layer answers 501)."""


_MAX_TEXT = 20_000_000
"""Largest file the page may send (characters)."""


def _module() -> ModuleType | None:
    try:
        return importlib.import_module("collabtask.missions")
    except ImportError:  # pragma: no cover - a build without the missions package
        return None


class MissionFiles:
    """The console's mission import and plan export (module docstring)."""

    def __init__(self, console: Console) -> None:
        self.console = console

    def available(self) -> bool:
        return _module() is not None

    def _need(self) -> ModuleType:
        mod = _module()
        if mod is None:  # pragma: no cover - a build without the missions package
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
            batch = mod.parse_missions(
                text,
                filename=filename,
                template=template or None,
                library=getattr(self.console.binding, "library", None),
            )
        except ValueError as exc:  # MissionFileError: the file as a whole
            raise BadRequest(str(exc)) from None
        groups: list[str] = []
        refused: list[dict[str, Any]] = []
        for i, m in enumerate(batch.missions, 1):
            req: dict[str, Any] = {"template": m.template, "lat": m.at.lat, "lon": m.at.lon}
            if m.params:
                req["params"] = dict(m.params)
            try:
                groups.append(self.console.inject(req))
            except (ValueError, LookupError, ConsoleError) as exc:
                refused.append({"item": i, "source": m.source, "error": str(exc)})
        return {
            "groups": groups,
            "refused": refused,
            "skipped": [str(e) for e in batch.skipped],
            "filtered": len(batch.filtered),
        }

    def vehicles(self) -> list[str]:
        """The vehicles with a leg in the awarded plan (one ``.plan`` each)."""
        return sorted({leg.vehicle for leg in self._legs()})

    def _legs(self) -> list[Any]:
        mod = self._need()
        c = self.console
        records = list(c.binding.groups())
        legs: list[Any] = mod.legs_from_records(
            records,
            c.map.frame,
            names={r.group: mission_label(r.group, r.request.template) for r in records},
            exclude={r.group for r in records if c.world.retracted(r.group)},
        )
        return legs

    def export(self, fmt: str, vehicle: str | None = None) -> tuple[str, str, str]:
        """``(file name, media type, text)`` of the awarded plan as ``fmt``.

        A QGroundControl ``.plan`` is one vehicle's mission: ``vehicle`` names it
        (needed when the plan has several; :meth:`vehicles` lists them).
        """
        if fmt not in ("plan", "geojson"):
            raise BadRequest("format: expected plan (QGroundControl) or geojson")
        mod = self._need()
        legs = self._legs()
        if fmt == "plan":
            names = sorted({leg.vehicle for leg in legs})
            if vehicle is None and len(names) == 1:
                vehicle = names[0]
            if vehicle not in names:
                raise BadRequest(
                    f"vehicle: a .plan is one vehicle's; choose one of {', '.join(names) or 'none'}"
                )
            out = mod.plan_to_qgc([leg for leg in legs if leg.vehicle == vehicle])
            name, media = f"collabtask-{vehicle}.plan", "application/json"
        else:
            out = mod.plan_to_geojson(legs, epoch=getattr(self.console.binding, "epoch", None))
            name, media = "collabtask-plan.geojson", "application/geo+json"
        return name, media, json.dumps(out, indent=1)
