"""Mission files injected into teams, and plans exported from runs and read back.

The examples in ``examples/`` are injected two ways: into the simulator (the
team performs every part of every mission, at the file's positions), and by
``collabtask inject --from`` itself into an in-process team on a memory bus
(its output names every mission, the team knows each at the right place,
and a file that cannot be injected whole sends nothing at all).
"""

from __future__ import annotations

import asyncio
import json
import math
import random
from pathlib import Path
from typing import Any

import pytest

from collabtask.cli import build_parser, main
from collabtask.execution import StaticExecutor, Vehicle
from collabtask.geo import Frame, GeoPoint
from collabtask.missions import DEFAULT_RUN_IN, MissionBatch, read_missions
from collabtask.net import (
    MemoryBus,
    MissionClock,
    NodeRuntime,
    RealTimeHost,
    UsageError,
    fail,
    inject_cli,
)
from collabtask.protocol import GroupRecord, Node, NodeConfig, WireGeo
from collabtask.sim import Injection, Operator, Scenario, Simulation
from collabtask.tasks import GridSpec
from test_missions import assert_valid_geojson

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
ORIGIN = GeoPoint(39.76, -121.62, 300.0)
FRAME = Frame(ORIGIN)
PAYLOAD = {"retardant": 4.0, "payload": 2.0}
POSES = [(-1500.0, -1500.0, 45.0), (1500.0, -1500.0, 135.0), (1500.0, 1500.0, 225.0),
         (-1500.0, 1500.0, 315.0), (0.0, -2000.0, 90.0)]  # fmt: skip


def _local(p: GeoPoint) -> tuple[float, float]:
    e, n, _ = FRAME.to_local(p)
    return e, n


def _scenario(batch: MissionBatch) -> Scenario:
    return Scenario(
        name="from-file",
        duration=400.0,
        vehicles=tuple(
            Vehicle(id=f"v{i}", kind="simple", at=pose, speed=40.0, payload=PAYLOAD)
            for i, pose in enumerate(POSES)
        ),
        operators=(Operator(id="console"),),
        injections=tuple(
            Injection(
                time=60.0 * i,
                operator="console",
                template=m.template,
                at=_local(m.at),
                params=dict(m.params),
                name=m.name,
            )
            for i, m in enumerate(batch.missions)
        ),
    )


@pytest.mark.parametrize("example", ["firms-hotspots.csv", "missions.geojson"])
def test_every_mission_of_an_example_file_is_performed_by_a_simulated_team(example: str) -> None:
    batch = read_missions(EXAMPLES / example)
    assert len(batch.missions) >= 3
    sim = Simulation(_scenario(batch))
    report = sim.run()
    assert (report.tasks.lost, report.tasks.duplicated) == (0, 0)
    assert report.tasks.completed == report.tasks.injected > len(batch.missions)
    console = sim.node("console")
    assert isinstance(console, Node)
    known = {r.group: r for r in console.known_groups()}
    for m, record in zip(batch.missions, report.composites, strict=True):
        assert record.label == m.name and record.template == m.template
        assert set(record.executed) == set(record.parts)
        rec = known[record.id]
        e, n = _local(m.at)
        assert math.hypot(rec.request.x - e, rec.request.y - n) < 1e-3
        assert dict(rec.request.params) == dict(m.params)


# --------------------------------------------------------------------------- inject --from

# The team declares the origin inject is given: targets travel as WGS84 (docs/geography.md).
TEAM = NodeConfig(
    grid=GridSpec(time_horizon=40.0, time_step=1.0), t_bid=0.3, t_status=1.0, origin=ORIGIN
)


class _Team:
    """Vehicle nodes on a memory bus in this event loop, with inject's transport on it too."""

    def __init__(self, n: int) -> None:
        self.bus = MemoryBus()
        self.clock = MissionClock()
        self.runtimes: list[NodeRuntime] = []
        for i in range(n):
            host = RealTimeHost(self.clock, f"v{i}")
            x, y, h = POSES[i]
            ex = StaticExecutor(
                Vehicle(id=f"v{i}", kind="simple", at=(x, y, h), payload=PAYLOAD), host
            )
            node = Node(f"v{i}", TEAM, bidder=ex.bidder, rng=random.Random(i))
            self.runtimes.append(
                NodeRuntime(node, self.bus.attach(), self.clock, executor=ex, host=host)
            )

    def groups(self) -> dict[str, GroupRecord]:
        out: dict[str, GroupRecord] = {}
        for rt in self.runtimes:
            for rec in rt.node.known_groups():
                out.setdefault(rec.group, rec)
        return out


def _inject(
    monkeypatch: pytest.MonkeyPatch, argv: list[str], vehicles: int = 5
) -> tuple[int, dict[str, GroupRecord], int]:
    """Run ``collabtask inject ARGV`` against an in-process team: exit code, groups, datagrams."""
    team = _Team(vehicles)
    monkeypatch.setattr(
        "collabtask.net._options.transport_from_args", lambda args, node_id: team.bus.attach()
    )
    args = build_parser().parse_args(
        ["inject", *argv, "--insecure", "--linger", "0", "--epoch", repr(team.clock.epoch)]
    )

    async def scenario() -> int:
        for rt in team.runtimes:
            await rt.start()
        try:
            return await inject_cli._main(args)
        except UsageError as exc:  # as inject_cli.run reports it
            return fail(inject_cli.PROG, exc)
        finally:
            for rt in team.runtimes:
                await rt.close()

    code = asyncio.run(scenario())
    return code, team.groups(), team.bus.sent


@pytest.mark.parametrize("example", ["firms-hotspots.csv", "missions.geojson"])
def test_inject_from_an_example_file_hands_every_mission_to_the_team_one_after_another(
    example: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    path = str(EXAMPLES / example)
    origin = f"{ORIGIN.lat},{ORIGIN.lon},{ORIGIN.alt}"
    code, groups, _ = _inject(monkeypatch, ["--from", path, "--origin", origin, "--timeout", "10"])
    out, err = capsys.readouterr()
    assert code == 0, err
    batch = read_missions(path)
    ids = out.split()
    assert len(ids) == len(batch.missions)
    for group, m in zip(ids, batch.missions, strict=True):
        assert f"{group}: {m.source} ({m.name}): led by v" in err
        rec = groups[group]
        assert rec.request.template == m.template
        assert isinstance(rec.request.x, WireGeo)  # the file's own latitude and longitude
        assert (rec.request.x.lat, rec.request.x.lon) == (m.at.lat, m.at.lon)
    if example.endswith(".csv"):
        assert f"warning: {path}:7: expected 14 fields as in the header, got 9: row skipped" in err
        assert "2 row(s) below --min-confidence nominal left out (lines 4, 6)" in err


def test_a_file_of_only_bad_rows_sends_nothing_and_exits_2(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "fires.csv"
    lines = (EXAMPLES / "firms-hotspots.csv").read_text().splitlines()
    bad.write_text("\n".join([lines[0], lines[6], lines[1].replace("2136", "9999")]) + "\n")
    code, groups, sent = _inject(monkeypatch, ["--from", str(bad), "--origin", "39.76,-121.62"])
    err = capsys.readouterr().err
    assert (code, groups, sent) == (2, {}, 0)
    assert f"{bad}: no valid mission, nothing to inject: 2 bad row(s)" in err
    assert f"{bad}:2: expected 14 fields" in err and f"{bad}:3: acq_time" in err


def test_missions_the_team_would_refuse_are_skipped_before_anything_is_sent(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    doc = json.loads((EXAMPLES / "missions.geojson").read_text())
    far = json.loads(json.dumps(doc["features"][0]))
    far["geometry"]["coordinates"] = [-100.0, 20.0]  # thousands of km outside the area
    long = json.loads(json.dumps(doc["features"][2]))
    long["properties"]["params"] = {"deadline": 7200}  # over the team's max task seconds
    path = tmp_path / "m.geojson"
    path.write_text(json.dumps({"type": "FeatureCollection", "features": [far, long]}))
    code, groups, sent = _inject(monkeypatch, ["--from", str(path), "--origin", "39.76,-121.62"])
    err = capsys.readouterr().err
    assert (code, groups, sent) == (2, {}, 0)
    assert (f"{path}:features[0]: " in err and "out_of_area" in err) or "target (" in err
    assert f"warning: {path}:features[1]: survey: params.deadline = 7200 s, over 3600" in err
    assert "every mission was refused; nothing injected" in err
    # One refused among good ones: the good ones go, the refused one is named.
    path.write_text(
        json.dumps({"type": "FeatureCollection", "features": [far, doc["features"][2]]})
    )
    code, groups, _ = _inject(monkeypatch, ["--from", str(path), "--origin", "39.76,-121.62"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert len(out.split()) == 1 and {r.request.template for r in groups.values()} == {"survey"}
    assert f"warning: {path}:features[0]: " in err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--from", "examples/missions.geojson"], "--origin LAT,LON[,ALT] is required"),
        (["--from", "nope.geojson", "--origin", "1,2"], "nope.geojson: no such file"),
        (["three-phase"], "expected a TEMPLATE and --at X,Y, or --from FILE"),
        (["three-phase", "--at", "2000000,0"], "three-phase: target (2e+06, 0)"),
        (["--from", "f.csv", "--at", "1,2", "--origin", "1,2"], "--at and --from"),
        (
            ["--from", "examples/firms-hotspots.csv", "--origin", "1,2", "--min-confidence", "x"],
            "min_confidence: expected a confidence class",
        ),
    ],
)
def test_bad_inject_from_options_give_one_error_line_and_exit_2(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["inject", *argv, "--insecure", "--timeout", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("collabtask inject: error: ") and message in err[-1], err


# --------------------------------------------------------------------------- exports


def _on_plane(frame: Frame, lat: float, lon: float) -> tuple[float, float]:
    """Local (east, north) of a latitude/longitude on the frame's tangent plane (up = 0).

    A plan holds no ellipsoidal height; the legs' points lie on the plane, so
    the height is found where the frame says up is 0.
    """
    alt = frame.origin.alt
    for _ in range(3):
        e, n, u = frame.to_local(GeoPoint(lat, lon, alt))
        alt -= u
    return e, n


def _plan_points(plan: dict[str, Any], frame: Frame = FRAME) -> list[tuple[float, float]]:
    """The NAV_WAYPOINTs of a plan as local metres about the frame's origin."""
    return [
        _on_plane(frame, item["params"][4], item["params"][5])
        for item in plan["mission"]["items"]
        if item["command"] == 16
    ]


def _expected_points(x: float, y: float, heading: float) -> list[tuple[float, float]]:
    c, s = math.cos(math.radians(heading)), math.sin(math.radians(heading))
    r = DEFAULT_RUN_IN
    return [(x - r * c, y - r * s), (x, y), (x + r * c, y + r * s)]


def _close(a: list[tuple[float, float]], b: list[tuple[float, float]]) -> bool:
    return len(a) == len(b) and all(
        math.hypot(p[0] - q[0], p[1] - q[1]) < 1e-3 for p, q in zip(a, b, strict=True)
    )


def test_sim_export_plan_writes_a_plan_per_vehicle_that_reads_back_to_the_awards(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    origin = f"{ORIGIN.lat},{ORIGIN.lon},{ORIGIN.alt}"
    argv = ["sim", str(EXAMPLES / "three-phase.toml"), "--json"]
    assert main([*argv, "--export-plan", str(tmp_path), "--origin", origin]) == 0
    out, err = capsys.readouterr()
    summary = json.loads(out)  # --json stays one JSON object; the files go to stderr
    assert f"plan written: {tmp_path / 'doug2.plan'}" in err
    target = (3180.0, 2790.0)  # examples/three-phase.toml's inject[0].at
    arrivals = {a["vehicle"]: a for a in summary["arrivals"]}
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "doug2.plan", "doug3.plan", "doug4.plan", "plan.geojson",
    ]  # fmt: skip
    for vehicle, a in arrivals.items():
        plan = json.loads((tmp_path / f"{vehicle}.plan").read_text())
        assert plan["fileType"] == "Plan" and plan["version"] == 1
        assert plan["mission"]["vehicleType"] == 1  # ucav: a fixed wing
        home = plan["mission"]["plannedHomePosition"]
        start = {"doug2": (1080.0, 690.0), "doug3": (1000.0, 5000.0), "doug4": (5300.0, 2800.0)}
        e, n = _on_plane(FRAME, home[0], home[1])
        assert math.hypot(e - start[vehicle][0], n - start[vehicle][1]) < 1e-3
        assert _close(_plan_points(plan), _expected_points(*target, a["assigned_heading"]))
    geo = json.loads((tmp_path / "plan.geojson").read_text())
    assert_valid_geojson(geo)
    targets = [f for f in geo["features"] if f["properties"]["element"] == "target"]
    assert {f["properties"]["vehicle"]: f["properties"]["time"] for f in targets} == {
        v: a["assigned_time"] for v, a in arrivals.items()
    }
    assert {f["properties"]["mission"] for f in targets} == {"strike"}


def test_demo_export_plan_needs_an_origin_and_then_writes_the_three_plans(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["demo", "--no-figures", "--json", "--export-plan", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--export-plan: the scenario gives positions in local metres and no origin" in err
    assert not any(tmp_path.iterdir())
    argv = ["demo", "--no-figures", "--json", "--export-plan", str(tmp_path)]
    assert main([*argv, "--origin=-35.36,149.16"]) == 0
    demo = json.loads(capsys.readouterr().out)
    from collabtask.vehicles import PAPER_TARGET

    frame = Frame(GeoPoint(-35.36, 149.16))
    for row in demo["assignment"]:
        plan = json.loads((tmp_path / f"{row['vehicle']}.plan").read_text())
        assert _close(_plan_points(plan, frame), _expected_points(*PAPER_TARGET, row["heading"]))
