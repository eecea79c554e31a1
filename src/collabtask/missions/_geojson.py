"""GeoJSON mission files: a FeatureCollection of Points, one task each.

RFC 7946 GeoJSON is longitude first: a feature's ``geometry`` is
``{"type": "Point", "coordinates": [lon, lat]}`` or ``[lon, lat, alt]``
(degrees, metres above the WGS84 ellipsoid).  Its ``properties`` say what
to do there:

* ``template`` -- the task template or single task kind (required unless
  the caller gives a default);
* ``name`` -- a label (default: the feature's ``id``, else its index);
* ``params`` -- an object of template parameters; a parameter may also
  stand directly among the properties (``"deadline": 300``), but not both
  ways at once.

Any other property is ignored (map tools add styling ones such as
``marker-color``), except one spelt like a parameter, which is refused as a
probable typo.  A ``crs`` member other than WGS84 longitude/latitude is
refused for the whole file.

Pure: parses text it is given, reads no file and no clock.
"""

from __future__ import annotations

import difflib
import json
import math
from collections.abc import Mapping
from typing import Any

from collabtask.geo import GeoPoint

from ._model import MissionFileError, MissionRequest

__all__ = ["parse_geojson"]

_WGS84_CRS = {
    "urn:ogc:def:crs:ogc:1.3:crs84",
    "urn:ogc:def:crs:epsg::4326",
    "epsg:4326",
}
_RESERVED = frozenset({"template", "name", "params"})


def _describe(v: object) -> str:
    if isinstance(v, bool):
        return "a boolean"
    if v is None:
        return "null"
    if isinstance(v, int | float):
        return f"the number {v!r}"
    if isinstance(v, str):
        return f"the string {v!r}"
    if isinstance(v, list):
        return "an array"
    return "an object"


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def parse_geojson(
    text: str,
    *,
    path: str,
    param_names: frozenset[str],
    template: str | None = None,
    params: Mapping[str, float] | None = None,
) -> tuple[list[tuple[MissionRequest, int]], list[MissionFileError]]:
    """The missions of a GeoJSON document (each with its feature index) and its bad features.

    ``param_names`` are the parameters the task library knows (a property of
    that name is a parameter); ``template`` and ``params`` are defaults a
    feature's own properties override.  Raises :class:`MissionFileError` for
    a problem of the whole document.
    """
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise MissionFileError(path, f"not JSON: {exc.msg}", line=exc.lineno) from None
    if not isinstance(doc, dict):
        raise MissionFileError(path, f"expected a GeoJSON object, got {_describe(doc)}")
    crs = doc.get("crs")
    if crs is not None:
        name = crs.get("properties", {}).get("name") if isinstance(crs, dict) else None
        if not isinstance(name, str) or name.lower() not in _WGS84_CRS:
            raise MissionFileError(
                path, f"crs: only WGS84 longitude/latitude (CRS84) is accepted, got {name!r}"
            )
    kind = doc.get("type")
    if kind == "Feature":
        features: list[Any] = [doc]
    elif kind == "FeatureCollection":
        raw = doc.get("features")
        if not isinstance(raw, list):
            raise MissionFileError(path, f"features: expected an array, got {_describe(raw)}")
        features = raw
    else:
        raise MissionFileError(
            path, f"type: expected 'FeatureCollection' or 'Feature', got {_describe(kind)}"
        )
    if not features:
        raise MissionFileError(path, "features: empty, expected at least one Point feature")
    missions: list[tuple[MissionRequest, int]] = []
    bad: list[MissionFileError] = []
    for i, feature in enumerate(features):
        try:
            missions.append((_feature(feature, i, path, param_names, template, params or {}), i))
        except MissionFileError as exc:
            bad.append(exc)
    return missions, bad


def _feature(
    f: object,
    i: int,
    path: str,
    param_names: frozenset[str],
    default_template: str | None,
    default_params: Mapping[str, float],
) -> MissionRequest:
    def error(message: str) -> MissionFileError:
        return MissionFileError(path, message, feature=i)

    if not isinstance(f, dict) or f.get("type") != "Feature":
        raise error(f"expected a Feature object, got {_describe(f)}")
    geometry = f.get("geometry")
    if not isinstance(geometry, dict) or geometry.get("type") != "Point":
        got = geometry.get("type") if isinstance(geometry, dict) else geometry
        raise error(f"geometry: expected a Point, got {_describe(got)}")
    coords = geometry.get("coordinates")
    if not (
        isinstance(coords, list) and len(coords) in (2, 3) and all(_is_number(c) for c in coords)
    ):
        raise error(
            "geometry.coordinates: expected [longitude, latitude] or "
            f"[longitude, latitude, altitude] (finite numbers), got {json.dumps(coords)}"
        )
    lon, lat = float(coords[0]), float(coords[1])
    alt = float(coords[2]) if len(coords) == 3 else 0.0
    if not -180.0 <= lon <= 180.0:
        raise error(f"geometry.coordinates[0]: expected a longitude -180..180, got {lon:g}")
    if not -90.0 <= lat <= 90.0:
        raise error(f"geometry.coordinates[1]: expected a latitude -90..90, got {lat:g}")
    props = f.get("properties")
    if props is None:
        props = {}
    if not isinstance(props, dict):
        raise error(f"properties: expected an object, got {_describe(props)}")

    template = props.get("template", default_template)
    if template is None:
        raise error("properties.template: missing (name the task template, e.g. three-phase)")
    if not isinstance(template, str) or not template:
        raise error(f"properties.template: expected a template name, got {_describe(template)}")

    params = dict(default_params)
    given = props.get("params", {})
    if not isinstance(given, dict):
        raise error(f"properties.params: expected an object, got {_describe(given)}")
    for key, value in given.items():
        if not _is_number(value):
            raise error(f"properties.params.{key}: expected a number, got {_describe(value)}")
        params[key] = float(value)
    for key, value in props.items():
        if key in _RESERVED:
            continue
        if key in param_names:
            if key in given:
                raise error(f"properties.{key}: given both here and in properties.params")
            if not _is_number(value):
                raise error(f"properties.{key}: expected a number, got {_describe(value)}")
            params[key] = float(value)
        elif close := difflib.get_close_matches(key, sorted(param_names), n=1, cutoff=0.8):
            raise error(f"properties.{key}: unknown parameter (did you mean {close[0]!r}?)")

    name = props.get("name", f.get("id", f"feature {i}"))
    if not isinstance(name, str | int) or isinstance(name, bool):
        raise error(f"properties.name: expected a string, got {_describe(name)}")
    return MissionRequest(
        template=template,
        at=GeoPoint(lat, lon, alt),
        params=params,
        name=str(name),
        source=f"{path}:features[{i}]",
    )
