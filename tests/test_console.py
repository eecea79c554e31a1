"""The operator console without a browser: binding, world, HTTP API and websocket feed."""

from __future__ import annotations

import argparse
import asyncio
import json
import re
from typing import Any

import pytest
from starlette.testclient import TestClient

from collabtask.cli import main
from collabtask.console import (
    DEFAULT_PORT,
    ConsoleError,
    SimBinding,
    Traffic,
    World,
    create_app,
    open_live_binding,
    static_dir,
)
from collabtask.console import cli as console_cli
from collabtask.protocol import TaskRequest
from collabtask.sim import parse_scenario

TARGET = (3180.0, 2790.0)


def team(**extra: Any) -> dict[str, Any]:
    """Three UCAVs of the paper's mission, nothing injected."""
    data: dict[str, Any] = {
        "name": "console-test",
        "duration": 200.0,
        "seed": 3,
        "network": {"loss": 0.0, "delay": 0.01},
        "vehicle": [
            {"id": "doug2", "kind": "ucav", "at": [1080.0, 690.0, 45.0]},
            {"id": "doug3", "kind": "ucav", "at": [1000.0, 5000.0, 0.0]},
            {"id": "doug4", "kind": "ucav", "at": [5300.0, 2800.0, 180.0]},
        ],
    }
    data.update(extra)
    return data


def binding(**extra: Any) -> SimBinding:
    return SimBinding(parse_scenario(team(**extra)), paused=True)


def client(b: SimBinding) -> TestClient:
    return TestClient(create_app(b, push_interval=0.01, drive=False))


def test_sim_binding_adds_the_console_operator_and_sees_the_vehicles() -> None:
    b = binding()
    assert [o.id for o in b.sim.scenario.operators] == ["console"]
    views = b.vehicles()
    assert sorted(v.id for v in views) == ["doug2", "doug3", "doug4"]
    assert all(v.alive for v in views)


def test_console_id_may_not_be_a_vehicle() -> None:
    with pytest.raises(ConsoleError, match="vehicle"):
        SimBinding(parse_scenario(team()), console_id="doug2")


def test_injected_three_phase_task_is_assigned_then_done() -> None:
    b = binding()
    with client(b) as c:
        r = c.post("/api/inject", json={"template": "three-phase", "x": TARGET[0], "y": TARGET[1]})
        assert r.status_code == 200
        group = r.json()["group"]
        assert group.startswith("console#")
        c.post("/api/control", json={"step": 3.0})
        state = c.get("/api/state").json()
        (g,) = state["tasks"]
        assert g["group"] == group and g["ours"]
        assert [p["state"] for p in g["tasks"]] == ["assigned"] * 3
        assert len({p["assignee"] for p in g["tasks"]}) == 3
        last = max(p["time"] for p in g["tasks"])
        c.post("/api/control", json={"step": last - state["now"] + 1.0})
        (g,) = c.get("/api/state").json()["tasks"]
        assert [p["state"] for p in g["tasks"]] == ["done"] * 3
        types = {row["type"] for row in c.get("/api/state").json()["timeline"]}
        assert {"TaskOffer", "ClaimLead", "Solicitation", "Bid", "Award", "Complete"} <= types


def test_retract_marks_every_part_retracted() -> None:
    b = binding()
    with client(b) as c:
        group = c.post(
            "/api/inject", json={"template": "three-phase", "x": 3000, "y": 2800}
        ).json()["group"]
        c.post("/api/control", json={"step": 3.0})
        assert c.post("/api/retract", json={"group": group}).status_code == 200
        c.post("/api/control", json={"step": 60.0})
        (g,) = c.get("/api/state").json()["tasks"]
        assert g["state"] == "retracted"
        assert {p["state"] for p in g["tasks"]} == {"retracted"}
        assert b.sim.executions == []  # retracted before any crossing: nobody performed it


def test_modify_moves_the_target_and_reoffers() -> None:
    b = binding()
    with client(b) as c:
        group = c.post("/api/inject", json={"template": "verify", "x": 3000, "y": 2800}).json()[
            "group"
        ]
        c.post("/api/control", json={"step": 3.0})
        r = c.post("/api/modify", json={"group": group, "x": 2000.0})
        assert r.status_code == 200
        c.post("/api/control", json={"step": 3.0})
        (g,) = c.get("/api/state").json()["tasks"]
        assert (g["x"], g["y"], g["version"]) == (2000.0, 2800.0, 1)
        assert g["tasks"][0]["state"] == "assigned"


def test_costs_endpoint_returns_each_bidders_surface_and_the_award() -> None:
    b = binding()
    with client(b) as c:
        group = c.post(
            "/api/inject", json={"template": "three-phase", "x": 3180, "y": 2790}
        ).json()["group"]
        c.post("/api/control", json={"step": 3.0})
        r = c.get("/api/costs", params={"task": f"{group}/1"})
        assert r.status_code == 200
        costs = r.json()
        assert sorted(costs["bidders"]) == ["doug2", "doug3", "doug4"]
        names = [a["name"] for a in costs["axes"]]
        assert names == ["time", "heading"]
        grid = costs["bidders"]["doug2"]
        assert len(grid) == costs["axes"][0]["count"]
        assert len(grid[0]) == costs["axes"][1]["count"]
        award = costs["award"]
        assert award["vehicle"] in costs["bidders"]
        assert set(award["values"]) == {"time", "heading"}
        assert c.get("/api/costs", params={"task": f"{group}/7"}).status_code == 404
        assert c.get("/api/costs", params={"task": "nonsense"}).status_code == 400


@pytest.mark.parametrize(
    ("path", "body", "status", "needle"),
    [
        ("/api/inject", {"template": "nope", "x": 0, "y": 0}, 400, "template"),
        ("/api/inject", {"template": "verify", "x": "a", "y": 0}, 400, "x:"),
        (
            "/api/inject",
            {"template": "verify", "x": 0, "y": 0, "params": {"k": None}},
            400,
            "params.k",
        ),
        ("/api/inject", [1, 2], 400, "body"),
        ("/api/retract", {"group": "nobody#1"}, 404, "unknown task"),
        ("/api/retract", {}, 400, "group"),
        ("/api/modify", {"group": "nobody#1"}, 404, "unknown task"),
        ("/api/control", {"speed": 1000}, 400, "speed"),
        ("/api/control", {"paused": "yes"}, 400, "paused"),
        ("/api/control", {"step": -1}, 400, "step"),
    ],
)
def test_bad_requests_get_an_error_naming_the_field(
    path: str, body: Any, status: int, needle: str
) -> None:
    with client(binding()) as c:
        r = c.post(path, json=body)
        assert r.status_code == status
        assert needle in r.json()["error"]


def test_control_pauses_and_sets_speed() -> None:
    b = binding()
    with client(b) as c:
        r = c.post("/api/control", json={"paused": False, "speed": 5})
        clock = r.json()
        assert isinstance(clock.pop("epoch"), float)  # UNIX time of mission time 0
        assert clock == {
            "paused": False,
            "speed": 5.0,
            "controllable": True,
            "title": "console-test",
            "node": "console",
        }
        assert (b.paused, b.speed) == (False, 5.0)


def test_websocket_pushes_world_frames_with_incremental_timeline() -> None:
    b = binding()
    with client(b) as c, c.websocket_connect("/ws") as ws:
        first = ws.receive_json()
        assert first["type"] == "world"
        assert {v["id"] for v in first["vehicles"]} == {"doug2", "doug3", "doug4"}
        assert first["timeline"] == []
        c.post("/api/inject", json={"template": "three-phase", "x": 3180, "y": 2790})
        c.post("/api/control", json={"step": 3.0})
        seen: list[int] = []
        for _ in range(20):
            frame = ws.receive_json()
            seen.extend(row["seq"] for row in frame["timeline"])
            if frame["tasks"] and frame["tasks"][0]["state"] == "assigned":
                break
        assert seen == sorted(set(seen))  # each row once, in order
        assert seen[0] == 1
        assert frame["tasks"][0]["state"] == "assigned"


def test_page_and_assets_are_served() -> None:
    with client(binding()) as c:
        page = c.get("/")
        assert page.status_code == 200 and "console.js" in page.text
        for asset in ("console.js", "console.css"):
            r = c.get(f"/static/{asset}")
            assert r.status_code == 200 and len(r.text) > 1000
        # no CDN: every script, style sheet and image comes from this server
        assert not re.search(r"""(src|href)=["']?(https?:)?//""", page.text)
    assert (static_dir() / "index.html").is_file()


def test_templates_lists_three_phase_with_its_roles() -> None:
    with client(binding()) as c:
        d = c.get("/api/templates").json()
    by_name = {t["name"]: t for t in d["templates"]}
    assert [r["name"] for r in by_name["three-phase"]["roles"]] == ["verify", "act", "assess"]
    assert "Challenge" in d["message_types"] and "retracted" in d["task_states"]


def lossy_team() -> dict[str, Any]:
    """Five UCAVs far from the target, 15% loss, a short t_peer: status reports matter."""
    return team(
        network={"loss": 0.15, "delay": 0.02, "jitter": 0.02},
        config={"t_peer": 6.0},
        vehicle=[
            {"id": f"u{i}", "kind": "ucav", "at": [x, y, h]}
            for i, (x, y, h) in enumerate(
                [
                    (-3000.0, 0.0, 0.0),
                    (3000.0, 500.0, 180.0),
                    (0.0, 4000.0, 270.0),
                    (0.0, -4000.0, 90.0),
                    (-2500.0, 3000.0, 315.0),
                ]
            )
        ],
        operator=[{"id": "console"}],
        inject=[
            {
                "name": "t",
                "time": 1.0,
                "operator": "console",
                "template": "three-phase",
                "at": [0.0, 0.0],
            }
        ],
    )


def lost_assignee_scenario() -> tuple[dict[str, Any], str]:
    """The lossy team with a fault that loses the vehicle awarded the task's second role."""
    probe = SimBinding(parse_scenario(lossy_team()), paused=True)
    probe.advance(4.0)
    (rec,) = probe.groups()
    victim = next(s.assignee for s in rec.slots if s.index == 1)
    data = lossy_team()
    data["fault"] = [{"type": "lost", "vehicle": victim, "time": 5.0}]
    return data, victim


def test_world_shows_challenge_and_reoffer_when_an_assignee_is_lost() -> None:
    data, victim = lost_assignee_scenario()
    b = SimBinding(parse_scenario(data), paused=True)
    with client(b) as c:
        c.post("/api/control", json={"step": 40.0})
        state = c.get("/api/state").json()
    kinds = {a["kind"] for a in state["alerts"]}
    assert {"challenge", "reoffer"} <= kinds
    challenges = [a for a in state["alerts"] if a["kind"] == "challenge"]
    assert any(victim in a["detail"] for a in challenges)
    # Alerts name the mission and the role (never an index), and the lost vehicle.
    assert all(a["mission"].startswith("three-phase #") for a in challenges)
    assert {a["role"] for a in challenges} <= {"verify", "act", "assess"}
    lost = [a for a in state["alerts"] if a["kind"] == "lost"]
    assert [a["node"] for a in lost] == [victim] and lost[0]["severity"] == "critical"
    (g,) = state["tasks"]
    assert g["tasks"][1]["assignee"] not in ("", victim)
    assert next(v for v in state["vehicles"] if v["id"] == victim)["alive"] is False


def test_world_counts_undecodable_datagrams_and_keeps_going() -> None:
    w = World("console")
    w.ingest([Traffic(1.0, "x", None, b"\x00garbage", "Bid")], [], [], 1.0)
    assert sum(w.stats.values()) == 1
    assert list(w.timeline) == []


def test_binding_run_advances_mission_time_while_unpaused() -> None:
    b = SimBinding(parse_scenario(team()), speed=20.0, tick=0.01)

    async def go() -> None:
        task = asyncio.create_task(b.run())
        while b.now < 0.5:
            await asyncio.sleep(0.01)
        b.control(paused=True)
        await asyncio.sleep(0.05)
        frozen = b.now
        await asyncio.sleep(0.05)
        assert b.now == frozen
        task.cancel()

    asyncio.run(go())
    assert b.now >= 0.5


def test_inject_through_the_binding_returns_the_group() -> None:
    b = binding()
    group = b.inject(TaskRequest("verify", (100.0, 200.0)))
    assert [r.group for r in b.groups()] == [group]


def test_unknown_live_transport_fails_clearly() -> None:
    with pytest.raises(ConsoleError, match="unknown transport"):
        open_live_binding("carrier-pigeon")


def test_cli_reports_a_bad_scenario_in_one_line(tmp_path: Any, capsys: Any) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("duration = -1\n")
    assert main(["console", "--scenario", str(bad)]) == 2
    assert "bad.toml" in capsys.readouterr().err


def test_cli_defaults_to_loopback_on_the_documented_port() -> None:
    p = argparse.ArgumentParser()
    console_cli.configure(p)
    args = p.parse_args(["--scenario", "x.toml"])
    assert (args.host, args.port) == ("127.0.0.1", DEFAULT_PORT)
    with pytest.raises(SystemExit):
        p.parse_args(["--scenario", "x.toml", "--port", "70000"])


def test_config_gives_the_map_origin_area_and_task_parameters() -> None:
    with client(binding()) as c:
        cfg = c.get("/api/config").json()
    assert cfg["origin"]["declared"] is False  # the documented default origin
    assert len(cfg["area"]) == 4 and cfg["tiles"] is None and cfg["overlays"] == []
    assert {"priority", "deadline"} <= {p["name"] for p in cfg["params"]}


def test_frames_carry_wgs84_positions_and_true_bearings() -> None:
    from collabtask.console._map import DEFAULT_ORIGIN
    from collabtask.geo import Frame, true_bearing

    b = binding()
    with client(b) as c:
        c.post("/api/inject", json={"template": "three-phase", "x": TARGET[0], "y": TARGET[1]})
        c.post("/api/control", json={"step": 3.0})
        state = c.get("/api/state").json()
    want = Frame(DEFAULT_ORIGIN).to_geo(*TARGET)
    (g,) = state["tasks"]
    assert abs(g["lat"] - want.lat) < 1e-6 and abs(g["lon"] - want.lon) < 1e-6
    for p in g["tasks"]:
        # True bearings at the target: the paper's heading turned clockwise from north.
        assert abs((p["bearing"] - true_bearing(p["heading"]) + 180) % 360 - 180) < 0.1
    v = state["vehicles"][0]
    assert len(v["track"]) == len(v["trail"]) and -90 <= v["lat"] <= 90


def test_inject_by_lat_lon_lands_where_the_frame_says() -> None:
    b = binding()
    with client(b) as c:
        lat, lon = c.app.state.console.map.latlon([TARGET])[0]  # type: ignore[attr-defined]
        r = c.post("/api/inject", json={"template": "verify", "lat": lat, "lon": lon})
        assert r.status_code == 200, r.json()
    (rec,) = b.groups()
    assert abs(rec.request.x - TARGET[0]) < 0.01 and abs(rec.request.y - TARGET[1]) < 0.01


@pytest.mark.parametrize(
    ("body", "needle"),
    [
        ({"x": 1e12, "y": 0.0}, "outside the team's operating area"),
        ({"x": 500000.0, "y": 4500000.0}, "outside the team's operating area"),
        ({"lat": 10.0, "lon": 10.0}, "outside"),
        ({"lat": 95.0, "lon": 10.0}, "lat/lon: latitude"),
        ({"x": "far", "y": 0.0}, "x: expected a finite number"),
    ],
)
def test_targets_outside_the_operating_area_are_refused_with_the_reason(
    body: dict[str, Any], needle: str
) -> None:
    b = binding()
    with client(b) as c:
        r = c.post("/api/inject", json={"template": "three-phase", **body})
        assert r.status_code == 400 and needle in r.json()["error"], r.json()
    assert b.groups() == []


def test_area_option_narrows_the_operating_area() -> None:
    from collabtask.console import MapOptions
    from collabtask.console._map import DEFAULT_ORIGIN, area_from_text
    from collabtask.geo import Frame

    frame = Frame(DEFAULT_ORIGIN)
    corner = frame.to_geo(5000.0, 5000.0)
    box = f"{DEFAULT_ORIGIN.lat},{DEFAULT_ORIGIN.lon},{corner.lat},{corner.lon}"
    area = area_from_text(box, "--area", frame)
    geojson = json.dumps(
        {
            "type": "Feature",
            "geometry": {
                "type": "Polygon",
                "coordinates": [[[lon, lat] for lat, lon in _ring(frame)]],
            },
        }
    )
    assert len(area_from_text(geojson, "area.geojson", frame)) == 4
    b = binding()
    app = create_app(b, push_interval=0.01, drive=False, options=MapOptions(area=area))
    with TestClient(app) as c:
        assert (
            c.post("/api/inject", json={"template": "verify", "x": 100, "y": 100}).status_code
            == 200
        )
        r = c.post("/api/inject", json={"template": "verify", "x": 6000, "y": 100})
        assert r.status_code == 400 and "(--area)" in r.json()["error"]
    for bad in ("1,2,3", "10,0,5,1", '{"type": "Point", "coordinates": [0, 0]}'):
        with pytest.raises(ValueError, match="area"):
            area_from_text(bad, "area", frame)


def _ring(frame: Any) -> list[tuple[float, float]]:
    pts = [frame.to_geo(x, y) for x, y in ((0, 0), (5000, 0), (5000, 5000), (0, 5000), (0, 0))]
    return [(p.lat, p.lon) for p in pts]


def test_a_repeated_request_id_is_one_command() -> None:
    b = binding()
    with client(b) as c:
        body = {"template": "verify", "x": 100, "y": 100, "request_id": "click-1"}
        first = c.post("/api/inject", json=body).json()
        assert c.post("/api/inject", json=body).json() == first
        assert len(b.groups()) == 1
        assert c.post("/api/inject", json={**body, "request_id": "click-2"}).json() != first
        assert c.post("/api/inject", json={**body, "request_id": 7}).status_code == 400
        group = first["group"]
        for _ in range(2):  # retracting twice is retracting once, with or without an id
            assert c.post("/api/retract", json={"group": group}).status_code == 200
        bad = {**body, "request_id": "click-3", "params": {"speed": 3}}
        assert c.post("/api/inject", json=bad).status_code == 400


def test_alerts_merge_repeats_and_can_be_acknowledged() -> None:
    data, _ = lost_assignee_scenario()
    b = SimBinding(parse_scenario(data), paused=True)
    with client(b) as c:
        c.post("/api/control", json={"step": 40.0})
        alerts = c.get("/api/state").json()["alerts"]
        assert len({a["id"] for a in alerts}) == len(alerts)  # one row per thing, merged
        assert all(a["count"] >= 1 and a["first"] <= a["last"] for a in alerts)
        assert not any(a["kind"] == "claim" for a in alerts)  # routine: the timeline's
        one = alerts[0]["id"]
        assert c.post("/api/ack", json={"alerts": [one]}).json() == {"acknowledged": 1}
        acked = {a["id"]: a["acked"] for a in c.get("/api/state").json()["alerts"]}
        assert acked[one] and not all(acked.values())
        assert c.post("/api/ack", json={}).json()["acknowledged"] == len(acked) - 1
        assert c.post("/api/ack", json={"alerts": "all"}).status_code == 400


def test_a_part_the_team_gave_up_is_shown_failed_with_its_reason() -> None:
    import msgspec

    from collabtask.protocol import WireSlot

    class GivenUpSlot(WireSlot, array_like=True, frozen=True):
        failed: str = ""

    b = binding()
    b.inject(TaskRequest("three-phase", TARGET, {}))
    b.advance(3.0)
    (rec,) = b.groups()
    slots = tuple(
        GivenUpSlot(s.index, s.epoch, "", {}, False, s.lead, (), failed="deadline passed")
        if s.index == 1
        else s
        for s in rec.slots
    )
    w = World("console")
    w.ingest([], [], [msgspec.structs.replace(rec, slots=slots)], 10.0)
    (g,) = w.tasks(10.0)
    act = g["tasks"][1]
    assert act["state"] == "failed" and act["failed"] == "deadline passed" and act["given_up"]
    (alert,) = [a for a in w.alerts.listing() if a["kind"] == "failed"]
    assert alert["role"] == "act" and "deadline passed" in alert["detail"]
    assert alert["severity"] == "critical"


def test_cli_map_options_are_checked(tmp_path: Any, capsys: Any) -> None:
    scenario = tmp_path / "s.toml"
    scenario.write_text('duration = 10\n[[vehicle]]\nid = "a"\nkind = "ucav"\nat = [0, 0, 0]\n')
    p = argparse.ArgumentParser()
    console_cli.configure(p)
    args = p.parse_args(["--scenario", "x.toml", "--origin", "37.5,-122.25,10"])
    assert (args.origin.lat, args.origin.lon, args.origin.alt) == (37.5, -122.25, 10.0)
    for bad in (["--origin", "37"], ["--origin", "95,0"], ["--tiles", "https://x/tile.png"]):
        with pytest.raises(SystemExit):
            p.parse_args(["--scenario", "x.toml", *bad])
    assert main(["console", "--scenario", str(scenario), "--area", "1,2,3"]) == 2
    assert "--area" in capsys.readouterr().err
    assert main(["console", "--scenario", str(scenario), "--overlay", "missing.geojson"]) == 2
    assert "--overlay missing.geojson" in capsys.readouterr().err


FIRMS_HEADER = (
    "latitude,longitude,brightness,scan,track,acq_date,acq_time,satellite,confidence,"
    "version,bright_t31,frp,daynight"
)


def firms_csv(*points: tuple[float, float]) -> str:
    """A NASA FIRMS (MODIS) file with one high-confidence row per point."""
    rows = [
        f"{lat},{lon},330.1,1.0,1.0,2026-12-15,0930,Terra,85,6.1NRT,290.0,12.5,D"
        for lat, lon in points
    ]
    return "\n".join([FIRMS_HEADER, *rows]) + "\n"


def test_dropped_files_make_missions_and_the_plan_exports_through_collabtask_missions() -> None:
    b = binding()
    with client(b) as c:
        assert c.get("/api/config").json()["missions"] is True
        lat, lon = c.app.state.console.map.latlon([TARGET])[0]  # type: ignore[attr-defined]
        text = firms_csv((lat, lon), (10.0, 10.0))
        r = c.post(
            "/api/import", json={"filename": "fires.csv", "text": text, "template": "three-phase"}
        )
        assert r.status_code == 200, r.json()
        got = r.json()
        assert len(got["groups"]) == 1 and got["refused"][0]["item"] == 2
        assert "outside" in got["refused"][0]["error"]
        assert got["refused"][0]["source"] == "fires.csv:3"
        r = c.post("/api/import", json={"filename": "fires.kml", "text": "x"})
        assert r.status_code == 400 and "fires.kml" in r.json()["error"]
        c.post("/api/control", json={"step": 3.0})
        vehicles = c.get("/api/export", params={"format": "plan-vehicles"}).json()["vehicles"]
        assert len(vehicles) == 3
        r = c.get("/api/export", params={"format": "plan"})
        assert r.status_code == 400 and all(v in r.json()["error"] for v in vehicles)
        for v in vehicles:
            r = c.get("/api/export", params={"format": "plan", "vehicle": v})
            assert (
                r.status_code == 200 and f"collabtask-{v}.plan" in r.headers["content-disposition"]
            )
            plan = r.json()
            assert plan["fileType"] == "Plan"
            items = plan["mission"]["items"]
            # The target is a waypoint of the vehicle's mission, at the dropped position.
            assert any(
                it.get("command") == 16
                and abs(it["params"][4] - lat) < 1e-6
                and abs(it["params"][5] - lon) < 1e-6
                for it in items
            ), items
        geo = c.get("/api/export", params={"format": "geojson"}).json()
        targets = [f for f in geo["features"] if f["properties"]["element"] == "target"]
        assert {f["properties"]["role"] for f in targets} == {"verify", "act", "assess"}


def test_the_operators_own_modification_and_a_late_vehicle_raise_no_alert() -> None:
    b = SimBinding(
        parse_scenario(
            team(
                vehicle=[
                    {"id": "doug2", "kind": "ucav", "at": [1080.0, 690.0, 45.0]},
                    {"id": "late", "kind": "ucav", "at": [1000.0, 5000.0, 0.0], "start": 30.0},
                ]
            )
        ),
        paused=True,
    )
    with client(b) as c:
        group = c.post("/api/inject", json={"template": "verify", "x": 3000, "y": 2800}).json()[
            "group"
        ]
        c.post("/api/control", json={"step": 3.0})
        assert c.post("/api/modify", json={"group": group, "x": 2000.0}).status_code == 200
        c.post("/api/control", json={"step": 3.0})
        state = c.get("/api/state").json()
    assert next(v for v in state["vehicles"] if v["id"] == "late")["alive"] is False
    assert state["alerts"] == [], state["alerts"]
    assert any(r["type"] == "Solicitation" and r["group"] == group for r in state["timeline"])
