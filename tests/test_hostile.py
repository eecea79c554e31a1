"""Hostile peers in the simulator: spoofers and replayers get nothing through authentication."""

from __future__ import annotations

import random

import msgspec
import pytest

from collabtask.protocol import Node, decode
from collabtask.sim import ScenarioError, load_scenario, parse_scenario, run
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
