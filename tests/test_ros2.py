"""``collabtask ros2`` between a live team and a ROS 2 graph, on loopback, domain 73.

An independent rclpy process (tests/_ros2_probe.py, from the PyPI wheels of the
``test`` extra) subscribes to the vehicles' fixes and poses and injects through
the ``std_msgs/String`` JSON form; the test process reads ``collabtask/state``
and the command results with the shipped ``collabtask_msgs`` types through
Cyclone DDS, and plays an Open-RMF dispatcher in tests/test_ros2_rmf.py.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("cyclonedds", reason="the ros2 extra (cyclonedds) is not installed")

from _ros2team import DOMAIN, ORIGIN, GraphClient, Ros2Team, ros_env
from collabtask.geo import Frame

PROBE = Path(__file__).with_name("_ros2_probe.py")


def _rclpy_available() -> str:
    """Why rclpy cannot run here ("" when it can), asked of a child process as the probe is."""
    r = subprocess.run(
        [sys.executable, "-c", "import rclpy, std_msgs.msg, sensor_msgs.msg, geometry_msgs.msg"],
        capture_output=True,
        text=True,
        env=ros_env(),
        timeout=60,
    )
    return "" if r.returncode == 0 else (r.stderr.strip().splitlines() or ["?"])[-1]


def _state(client: GraphClient, pred: Any, timeout: float, team: Ros2Team, what: str) -> Any:
    from collabtask.ros2._dds import STATE_QOS
    from collabtask.ros2._types import TeamState

    reader = client.reader("collabtask/state", TeamState, STATE_QOS)
    found: list[Any] = []

    def check() -> bool:
        s = client.latest(reader)
        if s is not None and pred(s):
            found.append(s)
            return True
        return False

    team.wait(check, timeout, what)
    return found[0]


@pytest.mark.slow
def test_rclpy_node_sees_fixes_and_poses_and_its_json_injection_is_performed(
    tmp_path: Path,
) -> None:
    why = _rclpy_available()
    if why:
        pytest.skip(f"rclpy from the PyPI wheels cannot run here: {why}")
    from collabtask.ros2._types import CommandResult, TaskCommand

    frame = Frame(ORIGIN)
    target = frame.from_plane(50.0, -40.0)
    far = frame.from_plane(3_000_000.0, 0.0)  # the team's area is +-1000 km
    good = {"template": "survey", "lat": target.lat, "lon": target.lon, "request_id": "good"}
    bad = [
        '{"template": "survey", "lat": 45.5,',  # malformed JSON
        json.dumps({"template": "no-such-thing", "lat": target.lat, "lon": target.lon}),
        json.dumps({"template": "survey", "lat": far.lat, "lon": far.lon, "request_id": "far"}),
    ]
    team = Ros2Team(tmp_path)
    client = GraphClient()
    results = client.reader("collabtask/command_result", CommandResult)
    try:
        team.start()
        vids = [f"v{i}" for i in range(len(team.poses))]
        probe = team.spawn(
            "probe", [sys.executable, str(PROBE), ",".join(vids), *bad, json.dumps(good)]
        )
        done = _state(
            client,
            lambda s: any(m.state == "done" for m in s.missions),
            45.0,
            team,
            "the injected survey to be performed",
        )
        probe.wait(timeout=30)
        lines = [json.loads(x) for x in team.log("probe").splitlines() if x.startswith("{")]

        # The shipped collabtask_msgs/TaskCommand: an injection, and one with a bad parameter.
        commands = client.writer("collabtask/command", TaskCommand)
        team.wait(lambda: client.matched("collabtask/command"), 10.0, "the command subscription")
        where = {"has_position": True, "latitude": target.lat, "longitude": target.lon}
        commands.write(
            TaskCommand(
                action=TaskCommand.INJECT, request_id="typed", template="survey",
                param_names=["deadline"], param_values=[30.0], **where,
            )
        )  # fmt: skip
        commands.write(
            TaskCommand(
                action=TaskCommand.INJECT, request_id="typed-bad", template="survey",
                param_names=["speed"], param_values=[3.0], **where,
            )
        )  # fmt: skip
        typed = _state(
            client,
            lambda s: len(s.missions) == 2 and s.refused == 4,
            20.0,
            team,
            "the typed command",
        )
    finally:
        team.stop()

    # Fixes: WGS84, where each vehicle's telemetry says it is (static: its start pose).
    for i, (x, y, h) in enumerate(team.poses):
        vid = f"v{i}"
        fixes = [m for m in lines if m.get("topic") == "fix" and m["vehicle"] == vid]
        poses = [m for m in lines if m.get("topic") == "pose" and m["vehicle"] == vid]
        assert fixes and poses, f"{vid}: no fix or pose reached the rclpy node:\n{team.tail()}"
        expect = frame.from_plane(x, y)
        f = fixes[-1]
        assert f["frame_id"] == vid and f["status"] == 0 and f["service"] == 1
        assert abs(f["lat"] - expect.lat) < 1e-6 and abs(f["lon"] - expect.lon) < 1e-6, f
        assert abs(f["stamp"] - time.time()) < 120  # the fix's own time, as UNIX time
        p = poses[-1]
        assert p["frame_id"] == "collabtask_enu"
        assert abs(p["x"] - x) < 0.5 and abs(p["y"] - y) < 0.5, (p, x, y)
        yaw = math.degrees(2 * math.atan2(p["qz"], p["qw"])) % 360.0
        assert abs((yaw - h + 180.0) % 360.0 - 180.0) < 0.5, (yaw, h)

    # The good injection was performed; nothing else reached the team.
    assert [m.template for m in done.missions] == ["survey"], done.missions
    mission = done.missions[0]
    assert mission.issuer == "ros2" and mission.group.startswith("ros2#")
    part = mission.parts[0]
    assert part.state == "done" and part.assignee in {"v0", "v1", "v2"} and part.has_time
    assert abs(part.latitude - target.lat) < 1e-6 and abs(part.longitude - target.lon) < 1e-6
    assert done.geographic and abs(done.origin_latitude - ORIGIN.lat) < 1e-9
    assert {v.id for v in done.vehicles} == {"v0", "v1", "v2"}

    # Each bad command: refused, counted by reason, answered with the error, logged.
    counts = dict(zip(done.refusal_reasons, done.refusal_counts, strict=True))
    assert counts == {"json": 1, "template": 1, "area": 1}, counts
    assert done.refused == 3
    answers = [r for r in results.take(64)]
    assert any(r.success and r.request_id == "good" for r in answers), answers
    errors = [r.error for r in answers if not r.success]
    assert any("malformed JSON" in e for e in errors), errors
    assert any("unknown 'no-such-thing'" in e for e in errors), errors
    assert any("outside the team's operating area" in e for e in errors), errors
    log = team.log("ros2")
    assert log.count("refused collabtask/command_json") == 3, log
    # The typed command: one more mission (with its deadline), one more refusal.
    assert sorted(m.template for m in typed.missions) == ["survey", "survey"]
    assert dict(zip(typed.refusal_reasons, typed.refusal_counts, strict=True))["params"] == 1
    assert any(r.request_id == "typed" and r.success for r in answers), answers
    assert "refused collabtask/command (params): params.speed: unknown parameter" in team.log(
        "ros2"
    )


def test_bridge_refuses_bad_options_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    from collabtask.cli import main

    for extra, words in (
        (["--ros-domain-id", "999"], "--ros-domain-id: expected 0..232"),
        (["--rmf-category", "patrol=nothing"], "unknown template 'nothing'"),
        (["--area", "45,7,46,8"], "--area: needs the team's --origin"),
        (["--rmf-places", "/nonexistent/places.json"], "--rmf-places /nonexistent/places.json"),
        (["--origin=95,7"], "--origin:"),
    ):
        assert main(["ros2", "--insecure", *extra]) == 2, extra
        err = capsys.readouterr().err
        assert words in err and "Traceback" not in err, (extra, err)
    with pytest.raises(SystemExit):
        main(["ros2", "--rmf-category", "patrol"])
    assert "expected CATEGORY=TEMPLATE" in capsys.readouterr().err
    assert DOMAIN == 73
