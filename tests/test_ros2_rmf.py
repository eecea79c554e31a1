"""The Open-RMF adapter of ``collabtask ros2``: bid notices, awards, removals, on loopback.

The test process plays the RMF dispatcher through Cyclone DDS with the
``rmf_task_msgs`` types on ``rmf_task/bid_notice``, ``rmf_task/bid_response``,
``rmf_task/dispatch_request`` and ``rmf_task/dispatch_ack``; a live team of
static vehicles does the work.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("cyclonedds", reason="the ros2 extra (cyclonedds) is not installed")

from _ros2team import ORIGIN, GraphClient, Ros2Team
from collabtask.geo import Frame


def _unix(t: Any) -> float:
    return float(t.sec) + float(t.nanosec) * 1e-9


@pytest.mark.slow
def test_rmf_bid_notice_award_and_remove(tmp_path: Path) -> None:
    from collabtask.ros2._dds import STATE_QOS
    from collabtask.ros2._types import (
        BidNotice,
        BidResponse,
        DispatchAck,
        DispatchCommand,
        TeamState,
    )

    frame = Frame(ORIGIN)
    here = frame.from_plane(-100.0, 80.0)
    later = frame.from_plane(120.0, 20.0)
    far = frame.from_plane(0.0, 3_000_000.0)
    places = tmp_path / "places.json"
    places.write_text(json.dumps({"dock": f"geo:{later.lat},{later.lon}"}))
    # Authenticated, as a team is by default: the bridge signs with its own identity.
    team = Ros2Team(tmp_path, extra=["--rmf-places", str(places), "--fleet", "wing"], auth=True)
    client = GraphClient()
    notices = client.writer("rmf_task/bid_notice", BidNotice)
    dispatch = client.writer("rmf_task/dispatch_request", DispatchCommand)
    responses = client.reader("rmf_task/bid_response", BidResponse)
    acks = client.reader("rmf_task/dispatch_ack", DispatchAck)
    state_r = client.reader("collabtask/state", TeamState, STATE_QOS)
    got: dict[str, Any] = {}
    acked: dict[int, Any] = {}
    latest: list[Any] = []

    def pump() -> None:
        for r in responses.take(64):
            got[r.task_id] = r
        for a in acks.take(64):
            acked[int(a.dispatch_id)] = a
        s = state_r.take(64)
        if s:
            latest[:] = [s[-1]]

    def wait(pred: Any, what: str, timeout: float = 20.0) -> None:
        def check() -> bool:
            pump()
            return bool(pred())

        team.wait(check, timeout, what)

    def notice(task_id: str, request: dict[str, Any] | str) -> None:
        text = request if isinstance(request, str) else json.dumps(request)
        notices.write(BidNotice(request=text, task_id=task_id))

    def patrol(where: Any, **more: Any) -> dict[str, Any]:
        return {"category": "patrol", "description": {"places": [where], "rounds": 1}, **more}

    try:
        team.start()
        wait(
            lambda: (
                client.matched("rmf_task/bid_notice")
                and client.matched("rmf_task/dispatch_request")
            ),
            "the bridge's RMF subscriptions",
        )
        # The dry run prices with every vehicle's telemetry: wait until all three are heard.
        wait(
            lambda: latest and sum(not v.modelled for v in latest[0].vehicles) == 3,
            "telemetry of every vehicle",
        )

        # A bid notice the team can do: a proposal priced by the vehicles' own cost functions.
        asked = time.time()
        notice("rmf-1", patrol(f"geo:{here.lat},{here.lon}"))
        # Requests the team cannot take: each answered with the error, no proposal.
        notice("bad-json", '{"category": "patrol", ')
        notice("bad-category", {"category": "delivery", "description": {}})
        notice("bad-place", patrol("nowhere"))
        notice("bad-area", patrol({"lat": far.lat, "lon": far.lon}))
        notice("bad-rounds", {**patrol("dock"), "description": {"places": ["dock"], "rounds": 3}})
        wait(lambda: len(got) == 6, "six bid responses")
        r1 = got["rmf-1"]
        assert r1.has_proposal and not r1.errors, r1
        p = r1.proposal
        assert p.fleet_name == "wing" and p.task_id == "rmf-1"
        assert p.expected_robot_name in {"v0", "v1", "v2"}
        assert 0 < p.new_cost < float("inf") and p.prev_cost == 0.0
        assert asked < _unix(p.finish_time) < asked + 60, (asked, p.finish_time)
        for tid, words in (
            ("bad-json", "malformed JSON"),
            ("bad-category", "'delivery': no collabtask template"),
            ("bad-place", "'nowhere': not a geo:LAT,LON position nor a known place (dock)"),
            ("bad-area", "outside the team's operating area"),
            ("bad-rounds", "rounds: only 1"),
        ):
            r = got[tid]
            assert not r.has_proposal and len(r.errors) == 1 and words in r.errors[0], (tid, r)

        # AWARD: the team performs it, as the dry run said it would.
        dispatch.write(DispatchCommand(fleet_name="wing", task_id="rmf-1", dispatch_id=11, type=1))
        dispatch.write(DispatchCommand(fleet_name="other", task_id="rmf-1", dispatch_id=12, type=1))
        dispatch.write(
            DispatchCommand(fleet_name="wing", task_id="bad-area", dispatch_id=13, type=1)
        )
        wait(lambda: 11 in acked and 13 in acked, "the awards' acknowledgements")
        assert acked[11].success and not acked[11].errors, acked[11]
        assert not acked[13].success and "no bid of ours" in acked[13].errors[0], acked[13]
        wait(
            lambda: any(m.state == "done" for m in latest[0].missions),
            "the awarded mission performed",
            40.0,
        )
        (m1,) = latest[0].missions
        part = m1.parts[0]
        assert part.assignee == p.expected_robot_name, (part, p)
        finish = _unix(part.time) + part.duration
        assert abs(finish - _unix(p.finish_time)) <= 2.0, (finish, p.finish_time)
        assert 12 not in acked  # another fleet's dispatch is not ours to answer

        # REMOVE: a mission awarded for later is retracted before it is flown.
        start_ms = int((time.time() + 30.0) * 1000)
        notice("rmf-2", patrol("dock", unix_millis_earliest_start_time=start_ms))
        wait(lambda: "rmf-2" in got, "the second bid response")
        assert got["rmf-2"].has_proposal, got["rmf-2"]
        assert _unix(got["rmf-2"].proposal.finish_time) >= start_ms / 1000 - 1.0
        dispatch.write(DispatchCommand(fleet_name="wing", task_id="rmf-2", dispatch_id=21, type=1))
        wait(lambda: 21 in acked, "the second award's acknowledgement")
        assert acked[21].success, acked[21]
        wait(
            lambda: (
                len(latest[0].missions) == 2
                and any(m.state == "assigned" for m in latest[0].missions)
            ),
            "the second mission assigned",
        )
        dispatch.write(DispatchCommand(fleet_name="wing", task_id="rmf-2", dispatch_id=22, type=2))
        dispatch.write(DispatchCommand(fleet_name="wing", task_id="rmf-9", dispatch_id=23, type=2))
        wait(lambda: 22 in acked and 23 in acked, "the removals' acknowledgements")
        assert acked[22].success, acked[22]
        assert not acked[23].success and "not awarded" in acked[23].errors[0], acked[23]
        wait(
            lambda: any(m.state == "retracted" for m in latest[0].missions),
            "the removed mission retracted",
        )
        final = latest[0]
    finally:
        team.stop()

    # Nothing refused reached the team; every refusal was counted by reason and logged.
    assert sorted(m.state for m in final.missions) == ["done", "retracted"]
    counts = dict(zip(final.refusal_reasons, final.refusal_counts, strict=True))
    assert counts == {"json": 1, "template": 1, "rmf": 4, "area": 1}, counts
    assert team.log("ros2").count("ros2: refused rmf_task/") == 7
    assert "insecure" not in team.log("ros2") and "authenticated" in team.log("v0"), team.log("v0")
