"""Scenarios in latitude/longitude (docs/scenarios.md, "Positions"): twins and errors."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path
from typing import Any

import pytest

from collabtask._compat import tomllib
from collabtask.cli import main
from collabtask.geo import Frame, GeoPoint
from collabtask.sim import ScenarioError, load_scenario, parse_scenario, run

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _geographic_twin(data: dict[str, Any], origin: GeoPoint) -> dict[str, Any]:
    """``data`` with every position given in WGS84 about ``origin`` instead of metres."""
    frame = Frame(origin)
    twin = dict(data, origin={"lat": origin.lat, "lon": origin.lon, "alt": origin.alt})

    def geo(x: float, y: float) -> dict[str, float]:
        p = frame.from_plane(x, y)
        return {"lat": p.lat, "lon": p.lon}

    twin["vehicle"] = [
        {**v, "at": {**geo(*v["at"][:2]), "bearing": frame.bearing_at(*v["at"])}}
        for v in data["vehicle"]
    ]
    for section in ("inject", "modify"):
        twin[section] = [
            {**a, "at": geo(*a["at"])} if "at" in a else a for a in data.get(section, [])
        ]
    return twin


def _outcome(summary: dict[str, Any]) -> tuple[Any, ...]:
    arrivals = sorted(
        (a["task"], a["vehicle"], a["actual_time"], a["actual_heading"])
        for a in summary["arrivals"]
    )
    return summary["tasks"], [a[:2] for a in arrivals], arrivals


@pytest.mark.parametrize(
    ("example", "origin"),
    [
        ("three-phase.toml", GeoPoint(38.5, -122.5, 100.0)),
        ("lossy-ten.toml", GeoPoint(-33.9, 151.2, 40.0)),
        ("retract-modify.toml", GeoPoint(64.1, -21.9, 0.0)),
        ("partition.toml", GeoPoint(0.0, 179.99, 0.0)),  # across the antimeridian
    ],
)
def test_a_scenario_in_latitude_longitude_runs_as_its_metre_twin(
    example: str, origin: GeoPoint
) -> None:
    data = tomllib.loads((EXAMPLES / example).read_text())
    metres = run(parse_scenario(data), log_events=False).summary()
    degrees = run(parse_scenario(_geographic_twin(data, origin)), log_events=False).summary()
    tasks_m, who_m, arrivals_m = _outcome(metres)
    tasks_d, who_d, arrivals_d = _outcome(degrees)
    assert tasks_d == tasks_m
    assert who_d == who_m
    for (_, _, tm, hm), (_, _, td, hd) in zip(arrivals_m, arrivals_d, strict=True):
        assert abs(td - tm) < 1e-3
        assert abs((hd - hm + 180.0) % 360.0 - 180.0) < 1e-3
    # The geographic twin's nodes sent WGS84 and never refused one another's.
    assert degrees["node_stats"].get("drop.frame_mismatch", 0) == 0
    assert degrees["bytes"]["TaskOffer"] > metres["bytes"]["TaskOffer"]


def test_the_geographic_example_runs_as_the_papers_mission(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["sim", str(EXAMPLES / "three-phase-geo.toml"), "--json"]) == 0
    geo = json.loads(capsys.readouterr().out)
    assert main(["sim", str(EXAMPLES / "three-phase.toml"), "--json"]) == 0
    metres = json.loads(capsys.readouterr().out)
    assert geo["origin"] == {"lat": 38.5, "lon": -122.5, "alt": 100.0}
    assert "origin" not in metres
    assert _outcome(geo)[:2] == _outcome(metres)[:2]
    for a in geo["arrivals"]:
        # Bearings beside the paper's headings: 0 paper (east) is 090 true.
        assert a["actual_bearing"] == pytest.approx((90.0 - a["actual_heading"]) % 360.0)


def test_sim_tables_show_true_bearings(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", str(EXAMPLES / "three-phase-geo.toml")]) == 0
    out = capsys.readouterr().out
    assert "origin geo:38.500000,-122.500000,100" in out
    assert "assigned bearing" in out and "270°T" in out
    assert "the paper's, CCW from east" in out


def test_vehicle_bearings_become_plane_headings() -> None:
    scenario = load_scenario(EXAMPLES / "three-phase-geo.toml")
    metres = load_scenario(EXAMPLES / "three-phase.toml")
    for g, m in zip(scenario.vehicles, metres.vehicles, strict=True):
        assert g.at[0] == pytest.approx(m.at[0], abs=0.02)  # 7 decimals: about a centimetre
        assert g.at[1] == pytest.approx(m.at[1], abs=0.02)
        assert abs((g.at[2] - m.at[2] + 180.0) % 360.0 - 180.0) < 0.05


BASE = """
duration = 60.0
origin = { lat = 45.0, lon = 7.0 }
[[vehicle]]
id = "v1"
at = { lat = 45.01, lon = 7.01, bearing = 90 }
[[operator]]
id = "op"
[[inject]]
time = 1.0
operator = "op"
template = "verify"
at = { lat = 45.02, lon = 7.0 }
"""


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (
            "origin = { lat = 45.0, lon = 7.0 }\n",
            "",
            "vehicle[0].at: a geographic position needs the scenario's origin",
        ),
        ("lat = 45.0, lon = 7.0 }", "lat = 95.0, lon = 7.0 }", "origin.lat: expected a latitude"),
        ("origin = { lat = 45.0, lon = 7.0 }", "origin = [45.0, 7.0]", "origin: expected a table"),
        (
            "lat = 45.02, lon = 7.0",
            "lat = 45.02, lon = 190.0",
            "inject[0].at.lon: expected a longitude",
        ),
        ("lat = 45.02, lon = 7.0", "lat = 45.02", "inject[0].at.lon: missing required field"),
        ("lat = 45.02, lon = 7.0", "lat = 45.02, lng = 7.0", "inject[0].at.lng: unknown field"),
        ("lat = 45.02, lon = 7.0", "lat = '45N', lon = 7.0", "inject[0].at.lat: expected a number"),
        (", bearing = 90", "", "vehicle[0].at.bearing: missing required field"),
        ("bearing = 90", "bearing = 360", "vehicle[0].at.bearing: expected a true bearing"),
        ("bearing = 90", "bearing = 90, heading = 0", "vehicle[0].at.heading: unknown field"),
        (
            "[[operator]]",
            "[config]\norigin = 3\n[[operator]]",
            "config.origin: the origin is the scenario's top-level table",
        ),
    ],
)
def test_bad_geographic_positions_name_the_field(
    tmp_path: Path, old: str, new: str, message: str
) -> None:
    assert old in BASE
    path = tmp_path / "bad.toml"
    path.write_text(textwrap.dedent(BASE.replace(old, new, 1)))
    with pytest.raises(ScenarioError) as err:
        run(load_scenario(path))
    # [config] is read when the run starts (``<scenario>``); positions as the file is.
    source = "<scenario>" if message.startswith("config.") else str(path)
    assert str(err.value).startswith(f"{source}: {message}"), err.value


def test_metre_positions_about_an_origin_still_work() -> None:
    data = tomllib.loads(BASE)
    data["inject"][0]["at"] = [0.0, 2000.0]
    report = run(parse_scenario(data), log_events=False)
    assert report.tasks.completed == 1 and report.tasks.lost == 0
