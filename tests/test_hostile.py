"""Hostile peers in the simulator: spoofers and replayers get nothing through authentication."""

from __future__ import annotations

import functools
import random
from pathlib import Path

import msgspec
import pytest

from collabtask.protocol import Node, decode
from collabtask.sim import Injection, ScenarioError, load_scenario, parse_scenario, run
from collabtask.sim._hostile import HostileReport, mutate
from collabtask.sim._scenario import Hostile, Security

_BASE = load_scenario("examples/retract-modify.toml")
_ATTACKERS = (
    Hostile(type="spoofer", id="evil1", start=1.0, rate=1.0),
    Hostile(type="replayer", id="evil2", rate=2.0),
    Hostile(type="flooder", id="evil3", rate=2.0),
    Hostile(type="malformed", id="evil4", rate=2.0),
)


def _run(auth: bool) -> HostileReport:
    # No modification: without authentication a spoofed Retract makes the operator's
    # own later Modify a LocalProtocolError in the engine (reported to the lead).
    scenario = msgspec.structs.replace(
        _BASE,
        duration=120.0,
        modifications=(),
        security=Security(auth=auth),
        hostiles=_ATTACKERS,
    )
    report = run(scenario)
    assert isinstance(report, HostileReport)
    return report


def test_with_auth_spoofer_and_replayer_get_nothing_through_and_tasks_complete() -> None:
    report = _run(auth=True)
    by = {h.type: h for h in report.hostiles}
    assert by["spoofer"].delivered > 0 and by["spoofer"].got_through == 0
    assert by["spoofer"].refused == {"reject.bad_signature": by["spoofer"].delivered}
    assert by["replayer"].delivered > 0 and by["replayer"].got_through == 0
    assert by["replayer"].refused.get("reject.replay", 0) > 0
    assert report.tasks.lost == 0 and report.tasks.completed == 1
    assert report.node_stats.get("drop.semantic", 0) == 0


def test_without_auth_the_spoofer_is_believed() -> None:
    report = _run(auth=False)
    by = {h.type: h for h in report.hostiles}
    assert by["spoofer"].got_through > 0
    assert by["replayer"].got_through > 0


def test_hostile_run_is_deterministic() -> None:
    a, b = _run(auth=True), _run(auth=True)
    assert a.hostiles == b.hostiles and a.tasks == b.tasks


def test_security_switch_alone_signs_every_message() -> None:
    scenario = msgspec.structs.replace(_BASE, security=Security(auth=True))
    report = run(scenario)
    assert report.tasks.lost == 0
    assert not any(k.startswith("reject.") for k in report.node_stats)


def test_hostile_tables_parse_from_toml() -> None:
    data = {
        "duration": 10.0,
        "security": {"auth": True, "window": 5.0},
        "hostile": [{"type": "replayer", "id": "evil", "start": 1.0, "rate": 3.0}],
        "vehicle": [{"id": "v1", "at": [0.0, 0.0, 0.0]}],
    }
    scenario = parse_scenario(data, source="t.toml")
    assert scenario.security.window == 5.0
    assert scenario.hostiles[0].type == "replayer"


def test_bad_hostile_names_the_field() -> None:
    data = {"duration": 10.0, "hostile": [{"type": "jammer", "id": "x"}]}
    with pytest.raises(ScenarioError, match=r"hostile\[0\]\.type"):
        parse_scenario(data, source="t.toml")


def test_hostile_with_a_members_id_is_refused() -> None:
    scenario = msgspec.structs.replace(_BASE, hostiles=(Hostile(type="flooder", id="r1"),))
    with pytest.raises(ScenarioError, match=r"hostile\[0\]\.id"):
        run(scenario)


def test_mutate_changes_datagrams_and_node_survives_them() -> None:
    rng = random.Random(1)
    node = Node("v9")
    seed = Node("op1")
    from collabtask.protocol import TaskRequest

    seed.inject(TaskRequest("verify", (0.0, 0.0)), 0.0)
    (out,) = seed.messages_to_send()
    decode(out.data)
    changed = 0
    for _ in range(500):
        m = mutate(out.data, rng)
        changed += m != out.data
        node.receive(m, 0.0)
    assert changed > 450
    assert node.stats.get("drop.semantic", 0) == 0


# ---------------------------------------------------------------- floods (issue 11)

_STRIKE = load_scenario("examples/three-phase.toml")


@functools.cache
def _flood(auth: bool, rate: float, seed: int | None = None) -> HostileReport:
    """Issue 11's attack: one unkeyed sender re-sends bit-flipped captured datagrams at
    ``rate`` while a real three-phase mission is injected (a verify task first, so that
    there is traffic to capture)."""
    scenario = msgspec.structs.replace(
        _STRIKE,
        duration=130.0,
        injections=(
            Injection(time=0.0, operator="console", template="verify", at=(2000.0, 2000.0)),
            Injection(
                time=20.0, operator="console", template="three-phase", at=(3180.0, 2790.0),
                name="strike",
            ),
        ),
        security=Security(auth=auth),
        hostiles=(Hostile(type="mutator", id="evil", start=2.0, rate=rate),),
    )  # fmt: skip
    report = run(scenario, seed, log_events=False)
    assert isinstance(report, HostileReport)
    return report


def _strike_done_once_on_time(report: HostileReport) -> bool:
    strike = next(c for c in report.composites if c.label == "strike")
    once = sorted(strike.executed) == strike.parts and all(
        len(v) == 1 for v in strike.executed.values()
    )
    on_time = [a for a in report.arrivals if a.task in strike.parts]
    return (
        once
        and len(on_time) == 3
        and all(
            a.assigned_time is not None and abs(a.actual_time - a.assigned_time) < 0.5
            for a in on_time
        )
    )


def test_with_auth_a_flood_of_bit_flipped_datagrams_leaves_the_real_mission_on_time() -> None:
    report = _flood(auth=True, rate=200.0)
    (evil,) = report.hostiles
    assert evil.delivered > 90_000 and evil.accepted == 0
    assert _strike_done_once_on_time(report)
    assert report.phantom_groups == 0 and report.phantom_executions == 0


def test_without_auth_a_flood_of_bit_flipped_datagrams_opens_few_phantom_groups() -> None:
    report = _flood(auth=False, rate=400.0, seed=1)
    (evil,) = report.hostiles
    assert evil.delivered > 180_000
    # Over its share (20 a second at each receiver, after a burst of 100), the sender is
    # cut off (931 copies before records were checked against their templates, 453 since:
    # the team's own traffic, which the mutator copies, changed with the phantoms gone).
    assert evil.refused["drop.rate_limited"] > 300
    # Group ids must be their issuer's; an issuer disowns what it never injected.
    assert evil.refused["drop.bad_issuer"] > 0
    # A record's tasks must be what its request's template makes.
    assert evil.refused["drop.bad_record"] > 0
    # Measured here: 4 groups held (records with no tasks yet carry nothing to check
    # against the template), no task of one flown (before the template check: 9 held,
    # 4 flown; before admission: 104 held, 3 flown).
    assert report.phantom_groups <= 8
    assert report.phantom_executions == 0
    assert report.node_stats.get("drop.semantic", 0) == 0


def test_without_auth_the_real_mission_mostly_survives_a_flood_of_bit_flipped_datagrams() -> None:
    # Status reports only from the assignee, solicitations only from the lead, awards
    # only from a node heard soliciting: copies re-sent under the attacker's id are
    # refused.  Not every seed: without authentication anyone may claim a lead or
    # retract a task, and a mutated copy can (10 of seeds 1-11 flown on time; before
    # the role rules, at most one of seeds 1-4).
    reports = [_flood(auth=False, rate=400.0, seed=seed) for seed in (1, 2, 3, 4)]
    assert sum(_strike_done_once_on_time(r) for r in reports) >= 3
    assert all(r.hostiles[0].refused["drop.wrong_role"] > 0 for r in reports)


def test_honest_example_scenarios_never_rate_limit_or_refuse_a_group() -> None:
    for path in sorted(Path("examples").glob("*.toml")):
        stats = run(load_scenario(path), log_events=False).node_stats
        assert stats.get("drop.rate_limited", 0) == 0, path
        assert stats.get("drop.too_many_groups", 0) == 0, path
        assert stats.get("drop.bad_issuer", 0) == 0, path
        assert stats.get("drop.disowned", 0) == 0, path
