"""Positions on the command line: ``--origin``, ``--at`` in metres or ``geo:``, ``--bearing``."""

from __future__ import annotations

from pathlib import Path

import pytest

from collabtask.cli import main
from collabtask.geo import Frame, GeoPoint, format_geo
from collabtask.net._options import UsageError, parse_origin, parse_pose, parse_target

ORIGIN = "45.0,7.0,300"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["inject", "verify", "--at", "geo:45.01,7.01"],
            "--at: a geo: position needs the team's origin: pass --origin LAT,LON[,ALT]",
        ),
        (
            ["inject", "verify", "--at", "geo:95,7", "--origin", ORIGIN],
            "--at: latitude must be in [-90, 90] degrees, got 95.0 in 'geo:95,7'",
        ),
        (
            ["inject", "verify", "--at", "geo:45,7,1,2", "--origin", ORIGIN],
            "--at: expected geo:LAT,LON[,ALT] (degrees, degrees, metres), got 'geo:45,7,1,2'",
        ),
        (
            ["inject", "verify", "--at", "45.1N,7E", "--origin", ORIGIN],
            "--at: expected X,Y (metres) or geo:LAT,LON[,ALT] (numbers), got '45.1N,7E'",
        ),
        (
            ["inject", "verify", "--at", "1,2,3"],
            "--at: expected 2 numbers X,Y (metres) or geo:LAT,LON[,ALT], got 3",
        ),
        (
            ["inject", "verify", "--at", "1,2", "--origin", "45"],
            "--origin: expected LAT,LON[,ALT] (degrees, degrees, metres), got '45'",
        ),
        (
            ["inject", "verify", "--at", "1,2", "--origin", "45,200"],
            "--origin: longitude must be in [-180, 180] degrees, got 200.0 in '45,200'",
        ),
        (
            ["node", "--id", "a", "--at", "geo:45,7", "--origin", ORIGIN],
            "--at geo:LAT,LON[,ALT] needs --bearing DEGREES",
        ),
        (
            ["node", "--id", "a", "--at", "geo:45,7", "--bearing", "90"],
            "--at: a geo: position needs the team's origin",
        ),
        (
            ["node", "--id", "a", "--at", "1,2,3", "--bearing", "90"],
            "--bearing goes with --at geo:LAT,LON[,ALT]",
        ),
        (
            ["node", "--id", "a", "--at", "geo:45,7", "--origin", ORIGIN, "--bearing", "360"],
            "--bearing: expected degrees in [0, 360) from true north, got '360'",
        ),
        (
            ["node", "--id", "a", "--at", "1,2", "--origin", ORIGIN],
            "--at: expected 3 numbers X,Y,HEADING",
        ),
        (["team", "--center", "geo:45,7"], "--center: a geo: position needs the team's origin"),
        (["team", "--origin", "north"], "--origin: expected LAT,LON[,ALT]"),
    ],
)
def test_bad_positions_give_one_error_line_and_exit_2(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith(f"collabtask {argv[0]}: error: {message}"), err


def test_metres_and_degrees_are_told_apart_by_the_prefix_not_the_numbers() -> None:
    origin = parse_origin(ORIGIN)
    assert origin == GeoPoint(45.0, 7.0, 300.0)
    assert parse_origin("geo:45,7") == GeoPoint(45.0, 7.0)
    assert parse_origin(None) is None
    # Small numbers are still metres: 45,7 is never a latitude.
    assert parse_target("45,7", origin) == (45.0, 7.0)
    assert parse_target("geo:45,7", origin) == GeoPoint(45.0, 7.0)
    with pytest.raises(UsageError, match="needs the team's origin"):
        parse_target("geo:45,7", None)


def test_a_geographic_pose_is_placed_in_the_origins_plane() -> None:
    origin = GeoPoint(45.0, 7.0, 300.0)
    frame = Frame(origin)
    (x, y, heading), point = parse_pose("geo:45.1,7.1,900", "45", origin)
    assert point == GeoPoint(45.1, 7.1, 900.0)
    assert (x, y) == pytest.approx(frame.to_plane(point))
    assert frame.bearing_at(x, y, heading) == pytest.approx(45.0, abs=1e-6)
    # The metre form is the paper's pose, unchanged, with or without an origin.
    assert parse_pose("1080,690,45", None, origin) == ((1080.0, 690.0, 45.0), None)
    assert parse_pose("1080,690,45", None, None) == ((1080.0, 690.0, 45.0), None)


@pytest.mark.slow
def test_vehicle_processes_with_different_origins_fly_a_target_given_in_degrees(
    tmp_path: Path,
) -> None:
    """Real processes over loopback UDP: each vehicle and the operator declare their own
    origin, positions are typed as geo:, and the mission is flown once per part."""
    from test_net import MISSION_TIMEOUT, Team, _complete, _parts

    o1 = GeoPoint(-33.9, 151.2, 40.0)
    frame = Frame(o1)
    origins = [o1, frame.from_plane(20_000.0, 5_000.0), frame.from_plane(-8_000.0, -25_000.0)]
    team = Team(tmp_path, "udp", size=3)

    def argv(i: int) -> list[str]:
        x, y, h = team.poses[i]
        here = frame.from_plane(x, y)
        out = Team.argv(team, i)
        at = next(k for k, a in enumerate(out) if a.startswith("--at="))
        bearing = frame.bearing_at(x, y, h) % 360.0
        out[at : at + 1] = [f"--at={format_geo(here, digits=8)}", f"--bearing={bearing:.4f}"]
        o = origins[i]
        return [*out, f"--origin={o.lat!r},{o.lon!r},{o.alt!r}"]

    team.argv = argv  # type: ignore[method-assign]
    try:
        team.start_all()
        assert "bearing" in team.logs[0].read_text()  # the start line reads WGS84 and °T
        target = format_geo(frame.from_plane(0.0, 0.0), digits=8)
        console = frame.from_plane(0.0, -40_000.0)
        res = team.inject(f"--at={target}", f"--origin=geo:{console.lat!r},{console.lon!r}")
        # The inject line's own --at=0,0 is overridden by the later, geographic one.
        assert res.returncode == 0, res.stderr
        group = res.stdout.strip()
        team.wait(lambda: _complete(team, group), MISSION_TIMEOUT, "three executions")
        done = team.executed()
        assert set(done) == _parts(group)
        assert all(len(v) == 1 for v in done.values()), done
    finally:
        codes = team.stop()
    assert codes == dict.fromkeys(range(3), 0), team.tail()
