"""The geographic frame: WGS84 positions for people, local east-north-up metres for arithmetic.

Theory of operation
-------------------
A person (an operator, a scenario file, an autopilot) gives and reads
positions as WGS84 latitude, longitude (degrees) and altitude (metres above
the ellipsoid).  The protocol, the cost functions and the assigner do their
arithmetic in metres on a plane: a *local tangent frame* about a declared
team origin, x east, y north, z up (ENU).  :class:`Frame` converts between
the two through pymap3d (WGS84 ellipsoid), exactly and both ways.

Headings.  Inside the plane, headings keep the paper's convention: degrees
counter-clockwise from +x (east), which :func:`true_bearing` turns into what
an aviator reads, a *true bearing* -- degrees clockwise from true north,
labelled ``°T`` (:func:`format_bearing`).  In a tangent frame grid north
and true north agree at the origin; they part by the meridian convergence
away from it (under 0.01 degree per kilometre at mid latitudes), which
:meth:`Frame.bearing_at` accounts for where a bearing must be true at the
target itself (an autopilot's approach).

The plane.  The planner is two-dimensional, and a point's east-north
coordinates in a full ENU frame move with its altitude (the up axis is
vertical only at the origin: 500 m of altitude 50 km out shifts them ~4 m).
So the plane positions the protocol reasons over are :meth:`Frame.to_plane`
-- east and north of the point *at the origin's altitude* -- a function of
latitude and longitude alone; :meth:`Frame.from_plane` inverts it.  A
vehicle above a target and the target are then at the same plane position,
whatever their altitudes.

Positions a person types.  :func:`parse_geo` reads the geographic form
``geo:LAT,LON[,ALT]`` (RFC 5870's ``geo`` URI, WGS84, degrees and metres);
anything else is metres.  The prefix keeps the two apart: ``45,7`` is never
a latitude.

This module is pure: no clock, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pymap3d

__all__ = [
    "GEO_PREFIX",
    "Frame",
    "GeoPoint",
    "format_bearing",
    "format_geo",
    "math_heading",
    "parse_geo",
    "true_bearing",
]

GEO_PREFIX = "geo:"
"""What marks a typed position as WGS84 (RFC 5870): ``geo:LAT,LON[,ALT]``."""


@dataclass(frozen=True, slots=True)
class GeoPoint:
    """A WGS84 position."""

    lat: float
    """Latitude (degrees north, -90..90)."""
    lon: float
    """Longitude (degrees east, -180..180)."""
    alt: float = 0.0
    """Altitude above the WGS84 ellipsoid (m)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lat) and -90.0 <= self.lat <= 90.0):
            raise ValueError(f"latitude must be in [-90, 90] degrees, got {self.lat!r}")
        if not (math.isfinite(self.lon) and -180.0 <= self.lon <= 180.0):
            raise ValueError(f"longitude must be in [-180, 180] degrees, got {self.lon!r}")
        if not math.isfinite(self.alt):
            raise ValueError(f"altitude must be finite, got {self.alt!r}")


@dataclass(frozen=True, slots=True)
class Frame:
    """A local east-north-up frame about ``origin`` (x east, y north, z up, metres)."""

    origin: GeoPoint

    def to_local(self, point: GeoPoint) -> tuple[float, float, float]:
        """``point`` as (east, north, up) metres about the origin."""
        o = self.origin
        e, n, u = pymap3d.geodetic2enu(point.lat, point.lon, point.alt, o.lat, o.lon, o.alt)
        return float(e), float(n), float(u)

    def to_geo(self, east: float, north: float, up: float = 0.0) -> GeoPoint:
        """The WGS84 position of local (east, north, up) metres."""
        o = self.origin
        lat, lon, alt = pymap3d.enu2geodetic(east, north, up, o.lat, o.lon, o.alt)
        return GeoPoint(float(lat), _wrap_lon(float(lon)), float(alt))

    def to_plane(self, point: GeoPoint) -> tuple[float, float]:
        """``point``'s plane position: (east, north) metres of its latitude and longitude
        at the origin's altitude (see the module docstring, "The plane")."""
        o = self.origin
        e, n, _ = pymap3d.geodetic2enu(point.lat, point.lon, o.alt, o.lat, o.lon, o.alt)
        return float(e), float(n)

    def from_plane(self, east: float, north: float, alt: float | None = None) -> GeoPoint:
        """The WGS84 position at plane position (east, north) (:meth:`to_plane` inverted).

        ``alt`` is the altitude the point is given (default: the origin's); it
        does not move the plane position.
        """
        o = self.origin
        # The plane point lies on the surface at the origin's altitude, which curves
        # away below the tangent plane: find the up that lands on it (Newton, dh/du ~ 1).
        up = 0.0
        for _ in range(4):
            lat, lon, h = pymap3d.enu2geodetic(east, north, up, o.lat, o.lon, o.alt)
            miss = float(h) - o.alt
            if abs(miss) < 1e-9:
                break
            up -= miss
        return GeoPoint(float(lat), _wrap_lon(float(lon)), o.alt if alt is None else alt)

    def grid_heading(self, east: float, north: float, bearing: float) -> float:
        """The plane heading (paper convention) of a track on true ``bearing`` at (east, north).

        Inverts :meth:`bearing_at`: the two differ by the meridian convergence
        at the point (and, far out, by the plane's slight non-conformality).
        """
        convergence = self.bearing_at(east, north, 90.0)  # grid north's true bearing
        heading = math_heading(bearing - convergence)
        # Away from the origin the plane is not conformal to the millidegree: refine.
        for _ in range(2):
            miss = (self.bearing_at(east, north, heading) - bearing + 180.0) % 360.0 - 180.0
            heading = (heading + miss) % 360.0
        return heading

    def bearing_at(self, east: float, north: float, heading: float) -> float:
        """The true bearing at plane position (east, north) of a plane ``heading`` (paper convention).

        Grid north of the frame and true north at a point part by the
        meridian convergence; this returns the bearing a compass at that
        point would read for a track along ``heading`` in the plane
        (:meth:`to_plane`).
        """
        here = self.from_plane(east, north)
        step = 1.0  # metre along the heading, far below any curvature effect
        rad = math.radians(heading)
        ahead = self.from_plane(east + step * math.cos(rad), north + step * math.sin(rad))
        # The step as seen in the tangent frame at the point itself.
        e, n, _ = Frame(here).to_local(ahead)
        return math.degrees(math.atan2(e, n)) % 360.0


def true_bearing(heading: float) -> float:
    """A plane heading (paper: degrees counter-clockwise from +x/east) as a true bearing.

    True bearings are degrees clockwise from north, in [0, 360).
    """
    return (90.0 - heading) % 360.0


def math_heading(bearing: float) -> float:
    """A true bearing (degrees clockwise from north) as the paper's plane heading, in [0, 360)."""
    return (90.0 - bearing) % 360.0


def format_bearing(bearing: float) -> str:
    """A true bearing as a person reads it: ``'045°T'`` (rounded to the degree, 360 -> 000)."""
    return f"{round(bearing) % 360:03d}°T"


def parse_geo(text: str) -> GeoPoint | None:
    """``"geo:LAT,LON[,ALT]"`` as a :class:`GeoPoint`; None if ``text`` is not in that form.

    Raises ``ValueError`` naming what is wrong when the prefix is there but the
    rest is not two or three finite numbers in range.
    """
    body = text.strip()
    if body[: len(GEO_PREFIX)].lower() != GEO_PREFIX:
        return None
    body = body[len(GEO_PREFIX) :].split(";", 1)[0]  # RFC 5870 parameters: not used
    parts = [p.strip() for p in body.split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ValueError(
            f"expected geo:LAT,LON[,ALT] (degrees, degrees, metres), got {text!r}"
        ) from None
    if len(values) not in (2, 3):
        raise ValueError(
            f"expected geo:LAT,LON[,ALT]: 2 or 3 numbers, got {len(values)} in {text!r}"
        )
    return GeoPoint(*values)


def format_geo(point: GeoPoint, *, digits: int = 6) -> str:
    """``point`` as ``'geo:45.500000,-122.600000,30'`` (what :func:`parse_geo` reads back).

    Six decimals of a degree are 0.11 m of latitude; the altitude is kept to the millimetre.
    """
    alt = f",{point.alt:.3f}".rstrip("0").rstrip(".") if point.alt else ""  # to the mm
    return f"{GEO_PREFIX}{point.lat:.{digits}f},{point.lon:.{digits}f}{alt}"


def _wrap_lon(lon: float) -> float:
    return (lon + 180.0) % 360.0 - 180.0 if not -180.0 <= lon <= 180.0 else lon
