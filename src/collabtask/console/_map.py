"""Where the console's map is on the Earth, and where targets may go.

Theory of operation
-------------------
The protocol, the simulator and the console's world all work in local
metres, x east and y north (ENU) about a team origin.  The page draws on a
geographic map (Leaflet, WGS84 latitude/longitude), so the server converts
every position it sends with a :class:`collabtask.geo.Frame` about that
origin, and converts the operator's clicks back (:meth:`MapFrame.to_local`).
The origin is the scenario's or team's when it declares one, else
``collabtask console --origin LAT,LON[,ALT]``, else :data:`DEFAULT_ORIGIN`
(documented in docs/console.md); nothing else changes when scenarios gain
origins.

Bearings shown to the operator are true bearings (degrees clockwise from true
north at the point itself, ``°T``): :meth:`MapFrame.bearing` turns the
paper's plane heading (degrees counter-clockwise from +x) into one.

The operating area bounds what the operator can inject: the team's
``NodeConfig.area`` rectangle (the scenario's ``config.area``; the protocol
refuses targets outside it anyway), narrowed by ``--area`` (a GeoJSON polygon
file, or ``SOUTH,WEST,NORTH,EAST`` in degrees).  :meth:`MapFrame.refusal`
says in words why a point is outside, or returns ``""``.

This module does no I/O; :func:`area_from_text` parses what the CLI read.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pymap3d

from collabtask.geo import Frame, GeoPoint
from collabtask.protocol import WireGeo

__all__ = [
    "DEFAULT_ORIGIN",
    "MapFrame",
    "area_from_text",
    "origin_of",
]

DEFAULT_ORIGIN = GeoPoint(37.0, -120.0, 0.0)
"""Where a team that declares no origin is drawn (local (0, 0)): a fixed, documented
point, so that two consoles of one origin-less team draw the same map."""

Point = tuple[float, float]


def area_from_text(text: str, source: str, frame: Frame) -> list[Point]:
    """An operating area polygon in local metres from ``--area``'s value.

    ``text`` is either ``SOUTH,WEST,NORTH,EAST`` (degrees) or the contents of a
    GeoJSON file (``source`` names it) holding a Polygon (its outer ring), as a
    geometry, a Feature or the first polygon of a FeatureCollection.
    """
    stripped = text.strip()
    if not stripped.startswith("{"):
        parts = [p.strip() for p in stripped.split(",")]
        try:
            s, w, n, e = (float(p) for p in parts)
        except ValueError:
            raise ValueError(
                f"--area: expected SOUTH,WEST,NORTH,EAST in degrees or a GeoJSON file, got {text!r}"
            ) from None
        if not (-90 <= s < n <= 90 and -180 <= w < e <= 180):
            raise ValueError(f"--area: expected SOUTH < NORTH and WEST < EAST, got {text!r}")
        ring: list[list[float]] = [[w, s], [e, s], [e, n], [w, n]]
    else:
        try:
            data = json.loads(stripped)
        except ValueError as exc:
            raise ValueError(f"{source}: not JSON: {exc}") from None
        ring = _outer_ring(data, source)
    try:
        pts = [frame.to_local(GeoPoint(float(lat), float(lon))) for lon, lat, *_ in ring]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{source}: bad coordinate in the area polygon: {exc}") from None
    if len(pts) < 3:
        raise ValueError(f"{source}: the area polygon needs at least 3 corners")
    return [(round(x, 3), round(y, 3)) for x, y, _ in pts]


def _outer_ring(data: Any, source: str) -> list[list[float]]:
    geom = data
    if isinstance(geom, dict) and geom.get("type") == "FeatureCollection":
        feats = [f for f in geom.get("features") or () if isinstance(f, dict)]
        polys = [
            f["geometry"]
            for f in feats
            if isinstance(f.get("geometry"), dict)
            and f["geometry"].get("type") in ("Polygon", "MultiPolygon")
        ]
        if not polys:
            raise ValueError(f"{source}: no Polygon feature in the collection")
        geom = polys[0]
    if isinstance(geom, dict) and geom.get("type") == "Feature":
        geom = geom.get("geometry")
    if not isinstance(geom, dict) or geom.get("type") not in ("Polygon", "MultiPolygon"):
        raise ValueError(f"{source}: expected a GeoJSON Polygon (geometry, Feature or collection)")
    coords = geom.get("coordinates")
    if geom["type"] == "MultiPolygon":
        coords = coords[0] if isinstance(coords, list) and coords else None
    if not (isinstance(coords, list) and coords and isinstance(coords[0], list)):
        raise ValueError(f"{source}: the polygon has no coordinates")
    ring = coords[0]
    if not all(isinstance(c, list) and len(c) >= 2 for c in ring):
        raise ValueError(f"{source}: expected [lon, lat] pairs in the polygon")
    if len(ring) > 1 and ring[0] == ring[-1]:
        ring = ring[:-1]
    return ring


def _inside(x: float, y: float, poly: Sequence[Point]) -> bool:
    """Ray casting: is (x, y) inside the polygon ``poly`` (edges included)?"""
    inside = False
    n = len(poly)
    for i in range(n):
        x1, y1 = poly[i]
        x2, y2 = poly[(i + 1) % n]
        if (y1 > y) != (y2 > y):
            cross = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
            if x == cross:
                return True
            if x < cross:
                inside = not inside
    return inside


@dataclass(frozen=True, slots=True)
class MapFrame:
    """The console's geographic frame and operating area (module docstring)."""

    origin: GeoPoint
    team_area: tuple[float, float, float, float] | None
    """The team's rectangle ``(xmin, ymin, xmax, ymax)`` (``NodeConfig.area``), if any."""
    area: tuple[Point, ...] = ()
    """``--area``'s polygon in local metres (empty: the team's rectangle alone)."""
    origin_declared: bool = False
    """Whether the origin came from the scenario, team or ``--origin`` (not the default)."""

    @property
    def frame(self) -> Frame:
        return Frame(self.origin)

    def latlon(self, points: Iterable[Point]) -> list[list[float]]:
        """Local (x, y) metres as ``[lat, lon]`` pairs (one vectorised conversion)."""
        pts = list(points)
        if not pts:
            return []
        arr = np.asarray(pts, dtype=float).reshape(-1, 2)
        o = self.origin
        lat, lon, _ = pymap3d.enu2geodetic(
            arr[:, 0], arr[:, 1], np.zeros(len(arr)), o.lat, o.lon, o.alt
        )
        lon = (np.asarray(lon) + 180.0) % 360.0 - 180.0
        return [
            [round(float(a), 7), round(float(b), 7)]
            for a, b in zip(np.atleast_1d(lat), lon, strict=True)
        ]

    def plane(self, x: float | WireGeo, y: float) -> Point:
        """A record's position in the page's plane: metres as they are, a team's WGS84
        target (``WireGeo``) through the frame (the team's own origin is this one)."""
        if isinstance(x, WireGeo):
            return self.frame.to_plane(GeoPoint(x.lat, x.lon, float(x.alt)))
        return float(x), float(y)

    def to_local(self, lat: float, lon: float) -> Point:
        """A WGS84 position as local (x, y) metres; ``ValueError`` for an impossible one."""
        e, n, _ = self.frame.to_local(GeoPoint(lat, lon, self.origin.alt))
        return e, n

    def bearing(self, x: float, y: float, heading: float) -> float:
        """The true bearing at local (x, y) of the paper's plane ``heading``."""
        if not (math.isfinite(x) and math.isfinite(y) and abs(x) < 1e7 and abs(y) < 1e7):
            return (90.0 - heading) % 360.0
        return round(self.frame.bearing_at(x, y, heading), 1)

    def polygon(self) -> list[Point]:
        """The operating area as a local polygon (``--area``'s, else the team's rectangle)."""
        if self.area:
            return list(self.area)
        if self.team_area is None:
            return []
        x0, y0, x1, y1 = self.team_area
        return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]

    def refusal(self, x: float, y: float) -> str:
        """Why local (x, y) is no place for a target, or ``""`` when it is inside the area."""
        if not (math.isfinite(x) and math.isfinite(y)):
            return f"({x!r}, {y!r}) is not a position"
        if self.team_area is not None:
            x0, y0, x1, y1 = self.team_area
            if not (x0 <= x <= x1 and y0 <= y <= y1):
                return (
                    f"({x:.6g}, {y:.6g}) m is outside the team's operating area "
                    f"x {x0:g}..{x1:g} m, y {y0:g}..{y1:g} m (NodeConfig.area)"
                )
        if self.area and not _inside(x, y, self.area):
            return f"({x:.6g}, {y:.6g}) m is outside the operating area (--area)"
        return ""

    def config(self) -> dict[str, Any]:
        """What the page needs to draw the map: origin and operating area in lat/lon."""
        poly = self.polygon()
        o = self.origin
        return {
            "origin": {"lat": o.lat, "lon": o.lon, "alt": o.alt, "declared": self.origin_declared},
            "area": self.latlon(poly),
        }

    def annotate(self, frame: dict[str, Any]) -> dict[str, Any]:
        """Add WGS84 positions and true bearings to a world frame (in place; returns it).

        Vehicles gain ``lat``, ``lon``, ``bearing`` and ``track`` (their trail in
        ``[lat, lon]``); groups ``lat``/``lon``; parts ``lat``/``lon`` and
        ``bearing`` (the awarded approach, ``null`` before an award).  The local
        ``x``/``y`` stay for scripts and tests.
        """
        points: list[Point] = []
        for v in frame["vehicles"]:
            points.append((v["x"], v["y"]))
            points.extend((p[0], p[1]) for p in v["trail"])
        for g in frame["tasks"]:
            points.append((g["x"], g["y"]))
            points.extend((p["x"], p["y"]) for p in g["tasks"])
        ll = iter(self.latlon(points))
        for v in frame["vehicles"]:
            v["lat"], v["lon"] = next(ll)
            v["track"] = [next(ll) for _ in v["trail"]]
            v["bearing"] = self.bearing(v["x"], v["y"], v["heading"])
        for g in frame["tasks"]:
            g["lat"], g["lon"] = next(ll)
            for p in g["tasks"]:
                p["lat"], p["lon"] = next(ll)
                h = p.get("heading")
                p["bearing"] = None if h is None else self.bearing(p["x"], p["y"], h)
        return frame


def origin_of(source: object) -> GeoPoint | None:
    """A declared origin from a scenario or binding (an ``origin`` attribute), if any.

    Accepts a :class:`GeoPoint`, anything with ``lat``/``lon`` (and ``alt``), or
    a ``[lat, lon(, alt)]`` sequence, so the console reads an origin however a
    scenario comes to declare it.
    """
    o = getattr(source, "origin", None)
    if o is None:
        return None
    if isinstance(o, GeoPoint):
        return o
    lat, lon = getattr(o, "lat", None), getattr(o, "lon", None)
    try:
        if lat is not None and lon is not None:
            return GeoPoint(float(lat), float(lon), float(getattr(o, "alt", 0.0) or 0.0))
        if isinstance(o, list | tuple) and len(o) in (2, 3):
            return GeoPoint(*(float(v) for v in o))
    except (TypeError, ValueError):
        return None
    return None
