"""Mission files in (GeoJSON, NASA FIRMS CSV) and plans out (QGroundControl .plan, GeoJSON)."""

from __future__ import annotations

import ast
import json
import math
from pathlib import Path

import pytest

import collabtask.missions as missions_pkg
from collabtask.geo import Frame, GeoPoint
from collabtask.missions import (
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_NAV_WAYPOINT,
    MAV_TYPE_QUADROTOR,
    Confidence,
    MissionFileError,
    PlannedLeg,
    confidence_threshold,
    legs_from_records,
    parse_missions,
    plan_to_geojson,
    plan_to_qgc,
    read_missions,
)
from collabtask.protocol import GroupRecord, WireSlot
from collabtask.protocol._wire import WireRequest, WireTask

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

VIIRS_HEADER = (
    "latitude,longitude,bright_ti4,scan,track,acq_date,acq_time,satellite,instrument,"
    "confidence,version,bright_ti5,frp,daynight"
)
MODIS_HEADER = (
    "latitude,longitude,brightness,scan,track,acq_date,acq_time,satellite,instrument,"
    "confidence,version,bright_t31,frp,daynight"
)


def _viirs(*rows: str) -> str:
    return "\n".join([VIIRS_HEADER, *rows]) + "\n"


def _row(lat: str = "39.7", lon: str = "-121.6", conf: str = "h", **kw: str) -> str:
    v = {"date": "2026-08-14", "time": "2136", "frp": "12.5"} | kw
    return f"{lat},{lon},350.1,0.4,0.37,{v['date']},{v['time']},N,VIIRS,{conf},2.0NRT,300.2,{v['frp']},D"


# --------------------------------------------------------------------------- FIRMS


def test_the_firms_example_gives_its_good_rows_and_names_the_bad_and_the_filtered_by_line() -> None:
    batch = read_missions(EXAMPLES / "firms-hotspots.csv")
    path = str(EXAMPLES / "firms-hotspots.csv")
    assert batch.format == "firms"
    assert [m.source for m in batch.missions] == [f"{path}:{n}" for n in (2, 3, 5, 8)]
    assert {m.template for m in batch.missions} == {"wildfire-hotspot"}
    assert batch.missions[0].at == GeoPoint(39.76712, -121.61143)
    assert [(e.line, e.message) for e in batch.skipped] == [
        (7, "expected 14 fields as in the header, got 9")
    ]
    assert [f.source for f in batch.filtered] == [f"{path}:4", f"{path}:6"]
    assert "2026-08-14 21:36Z" in batch.missions[0].name


def test_the_confidence_threshold_keeps_classes_and_modis_percentages_as_documented() -> None:
    text = _viirs(_row(conf="l"), _row(conf="n"), _row(conf="h"))
    lines = {
        level: [
            m.source for m in parse_missions(text, filename="f.csv", min_confidence=level).missions
        ]
        for level in ("low", "n", "high", 50)
    }
    assert lines["low"] == ["f.csv:2", "f.csv:3", "f.csv:4"]
    assert lines["n"] == ["f.csv:3", "f.csv:4"]
    assert lines["high"] == ["f.csv:4"]
    assert lines[50] == ["f.csv:3", "f.csv:4"]  # 50 % is nominal: VIIRS n and h pass
    modis = "\n".join(
        [MODIS_HEADER]
        + [
            f"39.7,-121.6,320.5,1.0,1.0,2026-08-14,0942,T,MODIS,{c},6.1NRT,295.0,8.1,D"
            for c in (12, 30, 79, 80)
        ]
    )
    kept = lambda level: [  # noqa: E731
        m.source for m in parse_missions(modis, filename="m.csv", min_confidence=level).missions
    ]
    assert kept("nominal") == ["m.csv:3", "m.csv:4", "m.csv:5"]  # 30..79 nominal, 80+ high
    assert kept("high") == ["m.csv:5"]
    assert kept(75) == ["m.csv:4", "m.csv:5"]  # a percentage compares percentages
    assert confidence_threshold("H") == Confidence(2)
    with pytest.raises(ValueError, match="percentage 0-100"):
        confidence_threshold("maybe")


@pytest.mark.parametrize(
    ("row", "message"),
    [
        (_row(lat="91.2"), "latitude: expected -90..90 degrees, got '91.2'"),
        (_row(lon="abc"), "longitude: expected a number, got 'abc'"),
        (_row(date="14/08/2026"), "acq_date: expected a date YYYY-MM-DD, got '14/08/2026'"),
        (_row(date="2026-02-30"), "acq_date: expected a date YYYY-MM-DD, got '2026-02-30'"),
        (_row(time="2460"), "acq_time: expected a UTC time HHMM (e.g. 0942), got '2460'"),
        (_row(conf="x"), "confidence: expected a percentage 0-100 (MODIS) or l, n, h (VIIRS)"),
        (_row(frp="-3"), "frp: expected a fire radiative power >= 0 (MW), got '-3'"),
        ("39.7,-121.6,350", "expected 14 fields as in the header, got 3"),
    ],
)
def test_a_bad_firms_row_is_skipped_and_named_by_its_line(row: str, message: str) -> None:
    text = _viirs(_row(), "", row, _row())  # line 3 is blank: line numbers count it
    batch = parse_missions(text, filename="fires.csv")
    assert [m.source for m in batch.missions] == ["fires.csv:2", "fires.csv:5"]
    (err,) = batch.skipped
    assert err.line == 4 and err.path == "fires.csv" and message in err.message
    assert str(err).startswith("fires.csv:4: ")


def test_a_firms_file_of_only_bad_rows_fails_whole_listing_them() -> None:
    text = _viirs(_row(lat="x"), _row(conf="?"))
    with pytest.raises(MissionFileError) as info:
        parse_missions(text, filename="fires.csv")
    msg = str(info.value)
    assert msg.startswith("fires.csv: no valid mission, nothing to inject: 2 bad row(s)")
    assert "fires.csv:2: latitude" in msg and "fires.csv:3: confidence" in msg


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "empty file: expected a FIRMS CSV header row"),
        ("lat,lon\n1,2\n", "fires.csv:1: not a FIRMS active-fire CSV: missing column(s) latitude"),
        (VIIRS_HEADER + "\n", "no data rows after the header"),
        (b"\xff\xfe".decode("latin-1"), "missing column(s)"),
    ],
)
def test_a_file_that_is_not_firms_is_refused_whole(text: str, message: str) -> None:
    with pytest.raises(MissionFileError, match=message.replace("(", r"\(").replace(")", r"\)")):
        parse_missions(text, filename="fires.csv")


def test_firms_columns_are_found_by_name_in_any_order_and_extra_ones_ignored() -> None:
    text = "confidence,acq_time,acq_date,longitude,latitude,type\nh,5,2026-01-02,150.1,-33.9,0\n"
    (m,) = parse_missions(text, filename="au.csv").missions
    assert m.at == GeoPoint(-33.9, 150.1) and "00:05Z" in m.name


def test_firms_rows_take_the_template_and_params_asked() -> None:
    batch = parse_missions(
        _viirs(_row()), filename="f.csv", template="survey", params={"deadline": 90}
    )
    (m,) = batch.missions
    assert (m.template, dict(m.params)) == ("survey", {"deadline": 90})
    with pytest.raises(MissionFileError, match="unknown template or task kind 'nope'"):
        parse_missions(_viirs(_row()), filename="f.csv", template="nope")


# --------------------------------------------------------------------------- GeoJSON


def test_the_geojson_example_gives_every_feature_with_its_template_and_params() -> None:
    batch = read_missions(EXAMPLES / "missions.geojson")
    assert batch.format == "geojson" and not batch.skipped
    got = [(m.template, dict(m.params), m.name) for m in batch.missions]
    assert got == [
        ("wildfire-hotspot", {"priority": 7.0}, "spot fire on the ridge road"),
        ("multi-angle-inspection", {"deadline": 300.0}, "relay tower, damage check"),
        ("survey", {"duration": 15.0}, "creek crossing, look for stranded hikers"),
    ]
    # Longitude first (RFC 7946), altitude third.
    assert batch.missions[2].at == GeoPoint(39.77120, -121.60395, 412.0)


def _collection(*features: object) -> str:
    return json.dumps({"type": "FeatureCollection", "features": list(features)})


def _point(lon: float = -121.6, lat: float = 39.7, **props: object) -> dict[str, object]:
    return {
        "type": "Feature",
        "geometry": {"type": "Point", "coordinates": [lon, lat]},
        "properties": {"template": "survey", **props},
    }


@pytest.mark.parametrize(
    ("feature", "message"),
    [
        (_point(template="nope"), "unknown template or task kind 'nope'"),
        (_point(params={"deadline": -5}), "params.deadline: expected a finite number > 0"),
        (_point(params={"speed": 3}), 'unknown parameter "speed"'),
        (_point(params={"deadline": "soon"}), "properties.params.deadline: expected a number"),
        (_point(dedline=30), "properties.dedline: unknown parameter (did you mean 'deadline'?)"),
        (_point(deadline=30, params={"deadline": 40}), "given both here and in properties.params"),
        (_point(lat=95.0), "geometry.coordinates[1]: expected a latitude -90..90, got 95"),
        (_point(lon=-190.0), "geometry.coordinates[0]: expected a longitude -180..180"),
        (
            {"type": "Feature", "geometry": {"type": "LineString", "coordinates": []}},
            "geometry: expected a Point, got the string 'LineString'",
        ),
        (
            {"type": "Feature", "geometry": {"type": "Point", "coordinates": [1]}},
            "geometry.coordinates: expected [longitude, latitude]",
        ),
        (
            {"type": "Feature", "geometry": {"type": "Point", "coordinates": [1, 2]}},
            "template: missing",
        ),
        ("junk", "expected a Feature object, got the string 'junk'"),
    ],
)
def test_a_bad_feature_is_skipped_and_named_by_its_index(feature: object, message: str) -> None:
    batch = parse_missions(_collection(_point(), feature, _point()), filename="m.geojson")
    assert [m.source for m in batch.missions] == ["m.geojson:features[0]", "m.geojson:features[2]"]
    (err,) = batch.skipped
    assert err.feature == 1 and err.line is None and message in err.message, err.message
    assert str(err).startswith("m.geojson:features[1]: ")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("{not json", r"m.geojson:1: not JSON"),
        ("[1, 2]", "expected a GeoJSON object, got an array"),
        ('{"type": "Topology"}', "type: expected 'FeatureCollection' or 'Feature'"),
        ('{"type": "FeatureCollection", "features": []}', "features: empty"),
        (
            '{"type": "FeatureCollection", "features": [], '
            '"crs": {"type": "name", "properties": {"name": "EPSG:3857"}}}',
            "crs: only WGS84",
        ),
        (
            _collection(_point(template="nope")),
            "no valid mission, nothing to inject: 1 bad feature",
        ),
    ],
)
def test_a_document_that_is_not_a_mission_collection_is_refused_whole(
    text: str, message: str
) -> None:
    with pytest.raises(MissionFileError, match=message):
        parse_missions(text, filename="m.geojson")


def test_the_format_follows_the_suffix_else_the_content_and_bytes_are_accepted() -> None:
    doc = _collection(_point())
    assert parse_missions(doc.encode(), filename="upload").format == "geojson"
    assert parse_missions("\ufeff" + _viirs(_row()), filename="upload").format == "firms"
    with pytest.raises(MissionFileError, match="not UTF-8"):
        parse_missions(b"\xff\xfe\x00", filename="x.csv")


def test_reading_a_missing_file_names_it(tmp_path: Path) -> None:
    with pytest.raises(MissionFileError, match=r"nope\.csv: no such file"):
        read_missions(tmp_path / "nope.csv")
    with pytest.raises(MissionFileError, match="is a directory"):
        read_missions(tmp_path)


def test_the_parsers_read_no_clock_and_open_nothing() -> None:
    banned = {"time", "socket", "asyncio", "threading", "random", "urllib", "subprocess"}
    for path in Path(missions_pkg.__file__).parent.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
                if isinstance(node, ast.ImportFrom)
                else []
            )
            assert not {n.split(".")[0] for n in names} & banned, (path.name, names)
        # The one file read is read_missions' own.
        reads = "read_bytes" in path.read_text() or "open(" in path.read_text()
        assert not reads or path.name == "_read.py", path.name


# --------------------------------------------------------------------------- exports

ORIGIN = GeoPoint(39.76, -121.62, 150.0)
FRAME = Frame(ORIGIN)


def _record(
    group: str, slots: list[WireSlot], xy: tuple[float, float] = (800.0, -300.0)
) -> GroupRecord:
    tasks = tuple(
        WireTask(kind=k, x=xy[0], y=xy[1], axes=(), name=n)
        for k, n in (("verify", "verify"), ("drop-retardant", "drop"), ("assess", "assess"))
    )
    return GroupRecord(
        group=group,
        request=WireRequest("wildfire-hotspot", xy[0], xy[1]),
        epoch=0,
        lead="a",
        tasks=tasks,
        slots=tuple(slots),
    )


def _legs() -> list[PlannedLeg]:
    rec = _record(
        "op#1.1",
        [
            WireSlot(0, 0, "a", {"time": 20.0, "heading": 90.0}, done=True),
            WireSlot(1, 0, "b", {"time": 25.0, "heading": 180.0}),
            WireSlot(2, 0, "a", {"time": 30.0, "heading": 0.0}),
        ],
    )
    other = _record(
        "op#1.2", [WireSlot(0, 0, "a", {"time": 10.0, "heading": 270.0})], (-500.0, 0.0)
    )
    return legs_from_records([rec, other], FRAME, run_in=400.0, speeds={"a": 30.0, "b": 22.0})


def test_legs_place_each_award_on_the_earth_with_its_true_bearing_and_approach() -> None:
    legs = _legs()
    assert [(leg.vehicle, leg.task, leg.time) for leg in legs] == [
        ("a", "op#1.2/0", 10.0),
        ("a", "op#1.1/0", 20.0),
        ("a", "op#1.1/2", 30.0),
        ("b", "op#1.1/1", 25.0),
    ]
    first = legs[1]
    assert (first.role, first.kind, first.done, first.speed) == ("verify", "verify", True, 30.0)
    e, n, _ = FRAME.to_local(first.target)
    assert math.hypot(e - 800.0, n + 300.0) < 1e-3
    # Paper heading 90 (north, +y) is a true bearing near 000; approach 400 m south of it.
    assert first.bearing_deg_true is not None
    assert min(first.bearing_deg_true, 360 - first.bearing_deg_true) < 0.1
    assert first.approach is not None and first.exit is not None
    ae, an, _ = FRAME.to_local(first.approach)
    assert math.hypot(ae - 800.0, an + 700.0) < 1e-3
    assert legs[3].bearing_deg_true == pytest.approx(FRAME.bearing_at(800.0, -300.0, 180.0))


def test_records_of_one_group_from_several_nodes_merge_to_the_newest_award() -> None:
    stale = _record("g", [WireSlot(0, 0, "a", {"time": 20.0, "heading": 0.0})])
    newer = _record("g", [WireSlot(0, 1, "c", {"time": 40.0, "heading": 90.0})])
    legs = legs_from_records([stale, newer], FRAME)
    assert [(leg.vehicle, leg.time) for leg in legs] == [("c", 40.0)]
    # A newer re-offer not yet awarded supersedes c's award: no leg until one is made.
    reoffered = _record("g", [WireSlot(0, 2, "", {})])
    assert legs_from_records([stale, newer, reoffered], FRAME) == []
    assert legs_from_records([stale], FRAME, exclude={"g"}) == []


def _read_back(plan: dict[str, object]) -> dict[str, object]:
    return json.loads(json.dumps(plan, allow_nan=False))  # what a file holds


def test_a_qgc_plan_has_the_documented_fields_and_its_waypoints_are_the_legs() -> None:
    legs = [leg for leg in _legs() if leg.vehicle == "a"]
    home = GeoPoint(39.75, -121.63, 210.0)
    fence = [FRAME.to_geo(x, y) for x, y in ((-2e3, -2e3), (2e3, -2e3), (2e3, 2e3), (-2e3, 2e3))]
    plan = _read_back(plan_to_qgc(legs, home=home, altitude=90.0, fence=fence))
    assert (plan["fileType"], plan["version"], plan["groundStation"]) == (
        "Plan",
        1,
        "QGroundControl",
    )
    mission = plan["mission"]
    assert isinstance(mission, dict)
    assert (mission["version"], mission["firmwareType"], mission["vehicleType"]) == (2, 3, 1)
    assert mission["plannedHomePosition"] == [39.75, -121.63, 210.0]
    items = mission["items"]
    assert [i["doJumpId"] for i in items] == list(range(1, len(items) + 1))
    assert {i["type"] for i in items} == {"SimpleItem"}
    speed, *waypoints = items
    assert (speed["command"], speed["params"][:3]) == (MAV_CMD_DO_CHANGE_SPEED, [0, 30.0, -1])
    assert {w["command"] for w in waypoints} == {MAV_CMD_NAV_WAYPOINT}
    assert {(w["frame"], w["AltitudeMode"], w["Altitude"]) for w in waypoints} == {(3, 1, 90.0)}
    assert all(len(w["params"]) == 7 and w["params"][6] == 90.0 for w in waypoints)
    expected = [p for leg in legs for p in (leg.approach, leg.target, leg.exit)]
    assert len(waypoints) == len(expected) == 9
    for w, p in zip(waypoints, expected, strict=True):
        assert p is not None
        lat, lon = w["params"][4], w["params"][5]
        e, n, _ = FRAME.to_local(GeoPoint(lat, lon, p.alt))
        pe, pn, _ = FRAME.to_local(p)
        assert math.hypot(e - pe, n - pn) < 1e-3
    (polygon,) = plan["geoFence"]["polygons"]
    assert polygon["inclusion"] is True and len(polygon["polygon"]) == 4
    pts = polygon["polygon"]  # [lat, lon] pairs, clockwise seen from above
    area = sum(a[1] * b[0] - b[1] * a[0] for a, b in zip(pts, pts[1:] + pts[:1], strict=True))
    assert area < 0
    assert plan["geoFence"]["version"] == 2 and plan["geoFence"]["circles"] == []
    assert plan["rallyPoints"] == {"version": 2, "points": []}


def test_a_multirotor_plan_sets_ground_speed_and_one_plan_is_one_vehicle() -> None:
    legs = [leg for leg in _legs() if leg.vehicle == "b"]
    plan = plan_to_qgc(legs, vehicle_type=MAV_TYPE_QUADROTOR)
    assert plan["mission"]["items"][0]["params"][:2] == [1, 22.0]
    assert plan["mission"]["hoverSpeed"] == 22.0
    assert plan["mission"]["plannedHomePosition"][:2] == [
        legs[0].approach.lat,
        legs[0].approach.lon,
    ]  # type: ignore[union-attr]
    with pytest.raises(ValueError, match="one vehicle per plan, got legs of a, b"):
        plan_to_qgc(_legs())
    with pytest.raises(ValueError, match="no legs"):
        plan_to_qgc([])


def assert_valid_geojson(doc: object) -> None:
    """RFC 7946's rules for what the export writes: features of points and lines, lon first."""

    def position(p: object) -> None:
        assert isinstance(p, list) and len(p) in (2, 3), p
        assert all(isinstance(v, float | int) and math.isfinite(v) for v in p), p
        assert -180.0 <= p[0] <= 180.0 and -90.0 <= p[1] <= 90.0, p

    def line(coords: object) -> None:
        assert isinstance(coords, list) and len(coords) >= 2, coords
        for p in coords:
            position(p)

    assert isinstance(doc, dict) and doc["type"] == "FeatureCollection"
    assert isinstance(doc["features"], list)
    for f in doc["features"]:
        assert f["type"] == "Feature" and isinstance(f["properties"], dict)
        g = f["geometry"]
        {"Point": position, "LineString": line, "MultiLineString": lambda c: [line(x) for x in c]}[
            g["type"]
        ](g["coordinates"])


def test_the_geojson_export_has_targets_corridors_and_routes_with_times_and_bearings() -> None:
    legs = _legs()
    doc = _read_back(plan_to_geojson(legs, epoch=1_786_000_000.0))
    assert_valid_geojson(doc)
    assert doc["type"] == "FeatureCollection"
    features = doc["features"]
    assert isinstance(features, list)
    by = lambda what: [f for f in features if f["properties"]["element"] == what]  # noqa: E731
    targets, corridors, routes = by("target"), by("corridor"), by("route")
    assert len(targets) == len(corridors) == 4 and len(routes) == 2
    for f, leg in zip(targets, legs, strict=True):
        assert f["geometry"] == {"type": "Point", "coordinates": [leg.target.lon, leg.target.lat]}
        p = f["properties"]
        assert (p["vehicle"], p["task"], p["time"], p["role"]) == (
            leg.vehicle, leg.task, leg.time, leg.role,
        )  # fmt: skip
        assert p["bearing_deg_true"] == leg.bearing_deg_true and p["bearing"].endswith("°T")
        assert p["time_utc"].endswith("Z")
    c = corridors[1]
    assert c["geometry"]["type"] == "LineString" and len(c["geometry"]["coordinates"]) == 3
    (lon0, lat0), (lon1, lat1) = c["geometry"]["coordinates"][:2]
    # The corridor runs along the bearing: approach -> target heads that way.
    e0, n0, _ = FRAME.to_local(GeoPoint(lat0, lon0))
    e1, n1, _ = FRAME.to_local(GeoPoint(lat1, lon1))
    along = math.degrees(math.atan2(e1 - e0, n1 - n0)) % 360
    assert abs((along - legs[1].bearing_deg_true + 180) % 360 - 180) < 0.1  # type: ignore[operator]
    assert {r["properties"]["vehicle"]: r["properties"]["legs"] for r in routes} == {"a": 3, "b": 1}


def test_a_corridor_across_the_antimeridian_is_cut_there() -> None:
    frame = Frame(GeoPoint(-17.0, 179.999))
    (leg,) = legs_from_records(
        [_record("g", [WireSlot(0, 0, "a", {"time": 5.0, "heading": 0.0})], (0.0, 0.0))],
        frame,
        run_in=1000.0,
    )
    doc = plan_to_geojson([leg])
    assert_valid_geojson(doc)
    (corridor,) = [f for f in doc["features"] if f["properties"]["element"] == "corridor"]
    geometry = corridor["geometry"]
    assert geometry["type"] == "MultiLineString"
    first, second = geometry["coordinates"]
    assert first[-1][0] == 180.0 and second[0][0] == -180.0
    assert first[-1][1] == pytest.approx(second[0][1])
    assert all(-180.0 <= x <= 180.0 for part in geometry["coordinates"] for x, _ in part)
