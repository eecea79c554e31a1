"""The geographic frame (``collabtask.geo``) against pyproj as the oracle.

pyproj's topocentric pipeline (geodetic -> geocentric -> local east-north-up
about an origin) is an implementation independent of pymap3d's; its
geodesic (``Geod``) gives true azimuths.  Properties are checked where a
frame is most easily wrong: 50 km out, across the antimeridian, at 85
degrees of latitude.
"""

from __future__ import annotations

import math

import pyproj
import pytest
from hypothesis import given
from hypothesis import strategies as st

from collabtask.geo import (
    Frame,
    GeoPoint,
    format_bearing,
    format_geo,
    math_heading,
    parse_geo,
    true_bearing,
)

MM = 1e-3
GEOD = pyproj.Geod(ellps="WGS84")


def topocentric(origin: GeoPoint) -> pyproj.Transformer:
    return pyproj.Transformer.from_pipeline(
        "+proj=pipeline +step +proj=cart +ellps=WGS84 "
        f"+step +proj=topocentric +ellps=WGS84 +lon_0={origin.lon!r} +lat_0={origin.lat!r} "
        f"+h_0={origin.alt!r}"
    )


def offset(origin: GeoPoint, azimuth: float, distance: float, dh: float = 0.0) -> GeoPoint:
    """The point ``distance`` metres from ``origin`` on geodesic ``azimuth`` (pyproj), ``dh`` up."""
    lon, lat, _ = GEOD.fwd(origin.lon, origin.lat, azimuth, distance)
    return GeoPoint(float(lat), float(lon), origin.alt + dh)


latitudes = st.floats(-85.0, 85.0)
longitudes = st.floats(-180.0, 180.0)
altitudes = st.floats(-100.0, 3000.0)
origins = st.builds(GeoPoint, latitudes, longitudes, altitudes)
# Origins next to the antimeridian, so that points 50 km out cross it.
antimeridian = st.builds(
    GeoPoint,
    latitudes,
    st.one_of(st.floats(179.4, 180.0), st.floats(-180.0, -179.4)),
    altitudes,
)
polar = st.builds(GeoPoint, st.one_of(st.floats(84.0, 85.0), st.floats(-85.0, -84.0)), longitudes)
azimuths = st.floats(0.0, 360.0, exclude_max=True)
distances = st.floats(0.0, 50_000.0)
climbs = st.floats(-500.0, 5000.0)


def _check_against_pyproj(origin: GeoPoint, az: float, d: float, dh: float) -> None:
    point = offset(origin, az, d, dh)
    e, n, u = Frame(origin).to_local(point)
    pe, pn, pu = topocentric(origin).transform(point.lon, point.lat, point.alt)
    assert abs(e - pe) < MM and abs(n - pn) < MM and abs(u - pu) < MM, (e, n, u, pe, pn, pu)


@given(origins, azimuths, distances, climbs)
def test_local_frame_agrees_with_pyproj_to_the_millimetre_50_km_out(
    origin: GeoPoint, az: float, d: float, dh: float
) -> None:
    _check_against_pyproj(origin, az, d, dh)


@given(antimeridian, azimuths, distances, climbs)
def test_local_frame_agrees_with_pyproj_across_the_antimeridian(
    origin: GeoPoint, az: float, d: float, dh: float
) -> None:
    _check_against_pyproj(origin, az, d, dh)


@given(polar, azimuths, distances, climbs)
def test_local_frame_agrees_with_pyproj_at_85_degrees(
    origin: GeoPoint, az: float, d: float, dh: float
) -> None:
    _check_against_pyproj(origin, az, d, dh)


@given(st.one_of(origins, antimeridian, polar), azimuths, distances, climbs)
def test_to_geo_inverts_to_local_to_the_millimetre(
    origin: GeoPoint, az: float, d: float, dh: float
) -> None:
    frame = Frame(origin)
    point = offset(origin, az, d, dh)
    back = frame.to_geo(*frame.to_local(point))
    _, _, apart = GEOD.inv(point.lon, point.lat, back.lon, back.lat)
    assert apart < MM and abs(back.alt - point.alt) < MM
    assert -180.0 <= back.lon <= 180.0


@given(st.one_of(origins, antimeridian, polar), azimuths, distances, climbs)
def test_the_plane_is_latitude_and_longitude_at_the_origins_altitude(
    origin: GeoPoint, az: float, d: float, dh: float
) -> None:
    frame = Frame(origin)
    point = offset(origin, az, d, dh)
    east, north = frame.to_plane(point)
    pe, pn, _ = topocentric(origin).transform(point.lon, point.lat, origin.alt)
    assert abs(east - pe) < MM and abs(north - pn) < MM
    # Altitude does not move a point in the plane; from_plane finds it again.
    level = GeoPoint(point.lat, point.lon, origin.alt)
    assert frame.to_plane(level) == pytest.approx((east, north), abs=1e-6)
    back = frame.from_plane(east, north, point.alt)
    _, _, apart = GEOD.inv(point.lon, point.lat, back.lon, back.lat)
    assert apart < MM and back.alt == point.alt


@given(st.floats(0.0, 360.0, exclude_max=True))
def test_true_bearing_and_math_heading_are_inverses(h: float) -> None:
    b = true_bearing(h)
    assert 0.0 <= b < 360.0
    back = math_heading(b)
    assert min(abs(back - h), 360.0 - abs(back - h)) < 1e-9


@pytest.mark.parametrize(
    ("heading", "bearing", "text"),
    [(0.0, 90.0, "090°T"), (90.0, 0.0, "000°T"), (180.0, 270.0, "270°T"), (270.0, 180.0, "180°T")],
)
def test_paper_headings_read_as_compass_bearings(heading: float, bearing: float, text: str) -> None:
    assert true_bearing(heading) == bearing
    assert format_bearing(true_bearing(heading)) == text


def test_format_bearing_wraps_north() -> None:
    assert format_bearing(359.7) == "000°T"
    assert format_bearing(0.4) == "000°T"


@given(st.one_of(origins, antimeridian, polar), azimuths, distances, azimuths)
def test_bearing_at_is_the_geodesic_azimuth_and_grid_heading_inverts_it(
    origin: GeoPoint, az: float, d: float, bearing: float
) -> None:
    frame = Frame(origin)
    east, north = frame.to_plane(offset(origin, az, d))
    heading = frame.grid_heading(east, north, bearing)
    assert abs((frame.bearing_at(east, north, heading) - bearing + 180.0) % 360.0 - 180.0) < 1e-6
    # The oracle: a short step along the plane heading has that true azimuth (pyproj).
    here = frame.from_plane(east, north)
    rad = math.radians(heading)
    ahead = frame.from_plane(east + 10.0 * math.cos(rad), north + 10.0 * math.sin(rad))
    azimuth, _, _ = GEOD.inv(here.lon, here.lat, ahead.lon, ahead.lat)
    assert abs((azimuth - bearing + 180.0) % 360.0 - 180.0) < 1e-3


@pytest.mark.parametrize(
    ("text", "point"),
    [
        ("geo:45.5,-122.6", GeoPoint(45.5, -122.6)),
        ("GEO:45.5,-122.6,30", GeoPoint(45.5, -122.6, 30.0)),
        (" geo:-33.9, 151.2 ;u=10", GeoPoint(-33.9, 151.2)),
        ("45.5,-122.6", None),
        ("1000,2000", None),
    ],
)
def test_parse_geo_reads_the_geo_form_and_leaves_metres_alone(
    text: str, point: GeoPoint | None
) -> None:
    assert parse_geo(text) == point


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("geo:95,0", "latitude must be in [-90, 90]"),
        ("geo:0,181", "longitude must be in [-180, 180]"),
        ("geo:1", "2 or 3 numbers, got 1"),
        ("geo:1,2,3,4", "2 or 3 numbers, got 4"),
        ("geo:north,2", "expected geo:LAT,LON[,ALT]"),
        ("geo:nan,2", "latitude must be in"),
        ("geo:1,2,inf", "altitude must be finite"),
    ],
)
def test_parse_geo_names_what_is_wrong(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_geo(text)


@given(origins)
def test_format_geo_reads_back(point: GeoPoint) -> None:
    back = parse_geo(format_geo(point, digits=9))
    assert back is not None
    assert back.lat == pytest.approx(point.lat, abs=1e-9)
    assert back.lon == pytest.approx(point.lon, abs=1e-9)
    assert back.alt == pytest.approx(point.alt, abs=1e-3)
