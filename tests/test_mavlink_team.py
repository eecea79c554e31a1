"""MAVLink vehicles with real flight dynamics: JSBSim aircraft under ``collabtask node``.

Each aircraft is a JSBSim ``c172x`` behind the test endpoint
(``tests/_mavsim.py``, ArduPlane's guided-mode behaviour the executor relies
on), each flown by its own ``collabtask node --executor mavlink`` process
over UDP on loopback.  Real time: each test flies about a minute and a half
(slow; in the suite).  After a run the logs and tracks are kept in
``$TMPDIR/collabtask-mavlink-last/<test>/``; ``COLLABTASK_MAV_DEBUG=1`` logs
every control period's guidance too.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.importorskip("jsbsim")
pytest.importorskip("pymavlink")

from _mavteam import MavTeam

TIME_OK = 1.5
HEADING_OK = 15.0


@pytest.fixture
def teams(tmp_path: Path, request: pytest.FixtureRequest) -> Iterator[list[MavTeam]]:
    made: list[MavTeam] = []
    yield made
    for t in made:
        t.stop()
    # The logs and tracks of the last run of each test, for a post-mortem.
    keep = Path(tempfile.gettempdir()) / "collabtask-mavlink-last" / request.node.name
    shutil.rmtree(keep, ignore_errors=True)
    shutil.copytree(tmp_path, keep, ignore=shutil.ignore_patterns("*.db*"))


def _report(team: MavTeam, group: str) -> None:
    """Print each part's crossing (pytest -s shows it; a failure shows it too)."""
    for c in sorted(team.crossings(), key=lambda c: c.time):
        if c.task.startswith(group):
            print(
                f"{c.task} by {c.vehicle}: crossed t={c.time:.2f} (assigned {c.assigned:.2f}, "
                f"{c.time_error:+.2f} s) heading {c.heading:.0f} (assigned "
                f"{c.assigned_heading:.0f}, {c.heading_error:.0f} deg off), {c.off:.0f} m off"
            )


@pytest.mark.slow
def test_three_jsbsim_aircraft_fly_the_three_phase_mission_on_time(
    teams: list[MavTeam], tmp_path: Path
) -> None:
    # v2 keeps its trim airspeed whatever DO_CHANGE_SPEED asks (acknowledged, ignored);
    # v1's autopilot refuses its first SET_MESSAGE_INTERVAL (a NACK the operator must
    # see; the executor falls back on REQUEST_DATA_STREAM).
    team = MavTeam(tmp_path, 3, ignore_speed=(2,), old_params=(0,))
    teams.append(team)
    team.hook("nack 1 MAV_CMD_SET_MESSAGE_INTERVAL 1")
    team.start()
    group = team.inject()
    parts = {f"{group}/{i}" for i in range(3)}
    team.wait(lambda: parts <= set(team.executed()), 150.0, "every part to be performed")
    done = team.executed()
    assert all(len(done[p]) == 1 for p in parts), done
    assert len({done[p][0] for p in parts}) == 3, done  # three different aircraft
    _report(team, group)
    crossed = {c.task: c for c in team.crossings() if c.task in parts}
    assert set(crossed) == parts
    for p in parts:
        c = crossed[p]
        assert [c.vehicle] == done[p]
        assert abs(c.time_error) <= TIME_OK, c
        assert c.heading_error <= HEADING_OK, c
    # The refused command is an error in v1's log and a counter in its stats line.
    log = team.log("v1")
    assert "ERROR v1: mavlink: autopilot refused MAV_CMD_SET_MESSAGE_INTERVAL: DENIED" in log
    assert "using REQUEST_DATA_STREAM" in log
    assert "nacked 1 MAV_CMD_SET_MESSAGE_INTERVAL" in team.log("sim")
    team.stop()
    assert "mavlink.nack.MAV_CMD_SET_MESSAGE_INTERVAL=1" in team.log("v1")


@pytest.mark.slow
def test_a_lost_link_and_a_mode_change_each_give_the_task_back_and_a_peer_completes_it(
    teams: list[MavTeam], tmp_path: Path
) -> None:
    team = MavTeam(tmp_path, 5)
    teams.append(team)
    team.start()
    group = team.inject()
    act, assess = f"{group}/1", f"{group}/2"
    team.wait(
        lambda: team.assigned(act) is not None and team.assigned(assess) is not None,
        30.0,
        "the awards",
    )
    # A person takes the assessor over (LOITER); then the act's aircraft goes silent.
    switched = team.assigned(assess)
    assert switched is not None
    team.hook(f"mode {switched[1:]} LOITER")
    # Whichever it notices first: the HEARTBEAT's mode, or the next DO_REPOSITION
    # refused (ArduPlane accepts it in GUIDED only).
    gave_back = (
        f"cannot perform {assess}: autopilot switched out of GUIDED to LOITER",
        f"cannot perform {assess}: autopilot refused MAV_CMD_DO_REPOSITION: FAILED",
    )
    team.wait(lambda: any(g in team.log(switched) for g in gave_back), 15.0, "the mode's give-back")
    cut = team.assigned(act)
    assert cut is not None and cut != switched
    team.hook(f"cut {cut[1:]}")
    lost = f"cannot perform {act}: link lost: no HEARTBEAT for 3 s"
    team.wait(lambda: lost in team.log(cut), 15.0, "the lost link's give-back")
    parts = {f"{group}/{i}" for i in range(3)}
    team.wait(lambda: parts <= set(team.executed()), 180.0, "every part to be performed")
    done = team.executed()
    _report(team, group)
    assert all(len(done[p]) == 1 for p in parts), done
    # Each given-back part was performed by a peer, and only once.
    assert done[act] != [cut] and done[assess] != [switched], done
    # Each re-offered part was flown by a peer: crossed at the time and on the heading it
    # was awarded.
    crossed = {c.task: c for c in team.crossings() if c.task in parts}
    for p in (act, assess):
        c = crossed[p]
        assert [c.vehicle] == done[p]
        assert abs(c.time_error) <= TIME_OK, c
        assert c.heading_error <= HEADING_OK, c
