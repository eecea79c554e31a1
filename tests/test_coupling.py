"""Tightly coupled missions keep their coupling through partitions, lost assignees and re-offers.

Every case flies the paper's three-phase template (verify, act, assess by three
distinct vehicles, 4-6 s apart, headings pairwise >= 90 deg apart) in the
simulator and judges the plan that was *flown*: the awarded time and heading
of the first execution of each part.  A flown plan may break the template only
where the lead recorded a relaxation (constraint and amount) in the group
record -- and even then never the template's order.
"""

from __future__ import annotations

import math
import random

import msgspec
import pytest

from collabtask.protocol import plan_order
from collabtask.sim import run
from collabtask.sim._report import Report
from collabtask.sim._scenario import (
    Fault,
    Injection,
    Network,
    Operator,
    Partition,
    Scenario,
    Vehicle,
)
from collabtask.tasks import Placement, TaskLibrary, coupling_violations

CONFIG = {"t_status": 2.0, "t_peer": 6.0}


def _ring(rng: random.Random, ids: list[str], radius: float = 3000.0) -> list[Vehicle]:
    team = []
    for vid in ids:
        a = rng.uniform(0.0, 2 * math.pi)
        r = radius * rng.uniform(0.9, 1.1)
        team.append(
            Vehicle(
                id=vid,
                kind="fixed-wing",
                at=(
                    round(r * math.cos(a), 1),
                    round(r * math.sin(a), 1),
                    float(rng.randrange(360)),
                ),
            )
        )
    return team


def _scenario(name: str, team: list[Vehicle], **kw: object) -> Scenario:
    return Scenario(
        name=name,
        duration=260.0,
        config=dict(CONFIG),
        vehicles=tuple(team),
        operators=(Operator(id="op1"),),
        injections=(Injection(time=1.0, operator="op1", template="three-phase", at=(0.0, 0.0)),),
        **kw,  # type: ignore[arg-type]
    )


def _flown(report: Report) -> list[tuple[str, float, float]]:
    """(vehicle, awarded time, awarded heading) of the first execution of each part, in order."""
    first: dict[str, tuple[str, float, float]] = {}
    for a in report.arrivals:
        if a.task not in first:
            assert a.assigned_time is not None and a.assigned_heading is not None
            first[a.task] = (a.vehicle, float(a.assigned_time), float(a.assigned_heading))
    return [first[t] for t in sorted(first, key=lambda t: int(t.rpartition("/")[2]))]


def _coupling_breaches(report: Report) -> list[tuple[int, float]]:
    dec = TaskLibrary.default().decompose("three-phase", (0.0, 0.0), now=0.0)
    flown = _flown(report)
    assert len(flown) == 3, f"parts flown: {flown}"
    plan = {i: Placement(v, {"time": t, "heading": h}) for i, (v, t, h) in enumerate(flown)}
    return [(x.constraint, x.by) for x in coupling_violations(dec.constraints, plan)]


def _relaxed(report: Report) -> list[str]:
    return [e.detail for e in report.events if e.what == "Alert" and "'relaxed'" in e.detail]


def _whole(report: Report) -> None:
    assert report.tasks.lost == 0 and report.tasks.duplicated == 0, report.tasks
    assert report.tasks.completed == 3
    assert _coupling_breaches(report) == [], _flown(report)
    assert _relaxed(report) == []
    assert report.node_stats.get("plan.breach", 0) == 0


def test_plan_order_is_deterministic_and_antisymmetric() -> None:
    plans = [(0, ""), (0, "a"), (0, "b"), (1, ""), (1, "b"), (2, "a")]
    for a in plans:
        assert plan_order(a, a) == 0
        for b in plans:
            if a != b:
                assert plan_order(a, b) == -plan_order(b, a) != 0
    assert plan_order((1, "b"), (0, "a")) == 1  # more re-plans win
    assert plan_order((1, "a"), (1, "b")) == 1  # then the smaller planner
    assert plan_order((0, "z"), (0, "")) == 1  # any plan beats none


def _healed_partition(seed: int) -> Scenario:
    """Six fixed wings on a ring, split 3/3 just after the injection, healed 8-30 s later."""
    rng = random.Random(f"partition-{seed}")
    ids = [f"v{i}" for i in range(1, 7)]
    team = _ring(rng, ids)
    rng.shuffle(ids)
    cut = Partition(
        start=1.0 + rng.uniform(0.5, 3.0),
        end=1.0 + rng.uniform(8.0, 30.0),
        groups=((*ids[:3], "op1"), tuple(ids[3:])),
    )
    net = Network(loss=0.05 * (seed % 3), delay=0.02, jitter=0.01, partitions=(cut,))
    return _scenario("healed-partition", team, network=net)


@pytest.mark.parametrize("seed", range(1, 13))
def test_healed_partition_of_the_three_phase_mission_flies_one_whole_plan(seed: int) -> None:
    # Six fixed wings split 3/3 just after the injection, healed 8-30 s later, long
    # before the crossings (65-105 s): each side may have re-offered the parts whose
    # assignees it could not hear.  What is flown is one side's plan, whole.
    _whole(run(_healed_partition(seed), seed))


def test_healed_partitions_do_meet_two_plans() -> None:
    # The cases above are not vacuous: across them, two plans did meet and one lost whole.
    discarded = 0
    for seed in range(1, 13):
        report = run(_healed_partition(seed), seed, log_events=False)
        discarded += report.node_stats.get("plan.discarded", 0)
    assert discarded > 0


def _with_lost_assignee(seed: int, lose_at: float) -> tuple[Scenario, str]:
    """Three vehicles and three idle spares on one ring; one original assignee is lost."""
    rng = random.Random(f"lost-{seed}")
    base = _scenario("lost-assignee", _ring(rng, [f"v{i}" for i in range(1, 7)]))
    first = run(base, seed, log_events=False)
    victim = rng.choice(sorted({a.vehicle for a in first.arrivals}))
    fault = Fault(type="lost", vehicle=victim, time=lose_at)
    return msgspec.structs.replace(base, faults=(fault,)), victim


@pytest.mark.parametrize("seed", range(1, 11))
def test_reoffer_with_spare_vehicles_keeps_the_4_to_6_s_offsets(seed: int) -> None:
    scenario, victim = _with_lost_assignee(seed, lose_at=1.0 + 8.0 + 17.0 * (seed % 5) / 4)
    report = run(scenario, seed)
    _whole(report)
    assert victim not in {v for v, _, _ in _flown(report)}


def test_a_lost_part_no_spare_can_make_moves_the_rest_of_the_mission_later_as_a_whole() -> None:
    # Three fixed wings only, and the verifier lost 20 s in: nobody left can verify
    # 4-6 s before the act already awarded.  The lead re-plans act and assess with it,
    # later, rather than relax anything.
    rng = random.Random("whole")
    team = _ring(rng, ["v1", "v2", "v3", "v4"])
    base = _scenario("replan", team)
    first = run(base, 1, log_events=False)
    original = _flown(first)
    verifier = original[0][0]
    scenario = msgspec.structs.replace(
        base, faults=(Fault(type="lost", vehicle=verifier, time=20.0),)
    )
    report = run(scenario, 1)
    _whole(report)
    flown = _flown(report)
    assert flown[0][1] > original[0][1]  # the whole mission moved later...
    assert flown[1][1] > original[1][1] and flown[2][1] > original[2][1]
    released = {
        (e.node, e.task) for e in report.events if e.what == "released" and e.detail == "superseded"
    }
    assert any(node == original[1][0] for node, _ in released) or flown[1][0] != original[1][0]


def test_a_relaxed_award_says_which_constraint_and_by_how_much_and_keeps_the_order() -> None:
    # The act's vehicle is lost right after the verify flew: nothing can keep 4-6 s
    # any more.  The act is flown late -- after the verify, never before -- and the
    # relaxation travels in the group record with the constraint and the amount.
    rng = random.Random("relax")
    team = _ring(rng, ["v1", "v2", "v3", "v4", "v5"])
    base = _scenario("relax", team)
    first = run(base, 2, log_events=False)
    flown = _flown(first)
    actor, verify_at = flown[1][0], flown[0][1]
    scenario = msgspec.structs.replace(
        base, faults=(Fault(type="lost", vehicle=actor, time=verify_at + 0.5),)
    )
    report = run(scenario, 2)
    assert report.tasks.lost == 0 and report.tasks.duplicated == 0
    late = _flown(report)
    assert late[0][1] < late[1][1] < late[2][1]  # the template's order, kept
    found = _coupling_breaches(report)
    assert found and all(by > 0 for _, by in found)
    assert _relaxed(report)
    # Every node's record of the group names the breached constraints on the relaxed slot.
    from collabtask.sim._engine import Simulation

    sim = Simulation(scenario, 2)
    sim.start()
    sim.advance_to(scenario.duration)
    node = sim.node("op1")
    assert node is not None
    (record,) = node.known_groups()  # type: ignore[attr-defined]
    relaxed = {(r.constraint, r.by) for s in record.slots for r in s.relaxed}
    dec = TaskLibrary.default().decompose("three-phase", (0.0, 0.0), now=0.0)
    assert {k for k, _ in relaxed} <= set(range(len(dec.constraints)))
    assert {k for k, _ in found} <= {k for k, _ in relaxed}


def test_an_assignee_gives_its_part_back_when_the_part_before_it_falls_silent() -> None:
    # A long t_peer (radio-silence-like): no peer challenges the lost verifier before
    # the crossings.  The act's assignee asks after the missing verification and gives
    # its part back rather than act unverified; the rest is re-planned as a whole.
    rng = random.Random("gate")
    team = _ring(rng, ["v1", "v2", "v3", "v4", "v5"])
    base = msgspec.structs.replace(
        _scenario("gate", team), config={"t_status": 2.0, "t_peer": 120.0}
    )
    first = run(base, 3, log_events=False)
    flown = _flown(first)
    verifier, verify_at = flown[0][0], flown[0][1]
    scenario = msgspec.structs.replace(
        base, faults=(Fault(type="lost", vehicle=verifier, time=verify_at - 3.0),)
    )
    report = run(scenario, 3)
    _whole(report)
    assert report.node_stats.get("gate.given_back", 0) >= 1
    assert verifier not in {v for v, _, _ in _flown(report)}
