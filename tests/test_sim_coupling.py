"""The simulator's coupling ground truth: violated composites and the unavoidable rules."""

from __future__ import annotations

import json
import random
from pathlib import Path

import msgspec
import pytest

from collabtask.cli import main
from collabtask.protocol import GroupRecord, Node, NodeConfig
from collabtask.protocol._wire import WireRelaxation  # not re-exported (yet) by protocol/
from collabtask.sim import (
    Arrival,
    CompositeRecord,
    CouplingCounts,
    Partition,
    Relaxation,
    load_scenario,
    run,
)
from collabtask.sim._coupling import judge_composite
from collabtask.tasks import Bidder, TaskLibrary

DATA = Path(__file__).parent / "data"
EXAMPLES = Path(__file__).parent.parent / "examples"
DEC = TaskLibrary.default().decompose("three-phase", (0.0, 0.0), now=0.0)
NAMES = [t.name for t in DEC.tasks]


def _record() -> CompositeRecord:
    return CompositeRecord(
        id="op1#1",
        label="strike",
        template="three-phase",
        operator="op1",
        injected_at=0.0,
        parts=["op1#1/0", "op1#1/1", "op1#1/2"],
        executed={},
    )


def _arrival(
    part: int,
    vehicle: str,
    time: float,
    heading: float,
    *,
    awarded_at: float = 1.0,
    lead: str = "v1",
    relaxed: tuple[Relaxation, ...] = (),
) -> Arrival:
    return Arrival(
        task=f"op1#1/{part}",
        vehicle=vehicle,
        assigned_time=time,
        actual_time=time + 0.25,  # the executor's error is not the protocol's
        assigned_heading=heading,
        actual_heading=heading,
        awarded_at=awarded_at,
        epoch=0,
        lead=lead,
        relaxed=relaxed,
    )


def _judge(
    arrivals: list[Arrival], partitions: tuple[Partition, ...] = ()
) -> tuple[CompositeRecord, CouplingCounts]:
    record, counts = _record(), CouplingCounts()
    judge_composite(record, DEC.constraints, NAMES, arrivals, partitions, 5.0, counts)
    return record, counts


PAPER = [
    _arrival(0, "v4", 15.0, 180.0),
    _arrival(1, "v2", 20.0, 45.0),
    _arrival(2, "v3", 25.0, 270.0),
]


def test_a_kept_plan_is_checked_and_not_violated() -> None:
    record, counts = _judge(PAPER)
    assert (counts.checked, counts.violated, counts.violated_unavoidable) == (1, 0, 0)
    assert record.violations == [] and not record.violated
    # The crossings were 0.25 s late each: offsets kept, so nothing there either.
    assert record.crossing_violations == []


def test_the_first_execution_of_each_part_is_the_plan() -> None:
    # A duplicate act (counted as a duplicate elsewhere) does not hide the first one's error.
    late = _arrival(1, "v2", 31.0, 45.0)
    again = _arrival(1, "v5", 20.0, 45.0)
    record, counts = _judge([PAPER[0], late, PAPER[2], again])
    assert counts.violated == 1 and counts.violated_unavoidable == 0
    assert [(v.kind, v.parts, v.by, v.unavoidable) for v in record.violations] == [
        ("offset", ("op1#1/0", "op1#1/1"), 10.0, ""),
        ("offset", ("op1#1/1", "op1#1/2"), 10.0, ""),
    ]
    assert record.violations[0].detail == "offset verify->act: 16 s (wanted 4..6)"


def test_a_declared_relaxation_makes_the_violation_unavoidable() -> None:
    declared = (Relaxation(constraint=0, by=10.0), Relaxation(constraint=1, by=10.0))
    late = _arrival(1, "v2", 31.0, 45.0, relaxed=declared)
    record, counts = _judge([PAPER[0], late, PAPER[2]])
    assert counts.violated == 1 and counts.violated_unavoidable == 1
    assert [v.unavoidable for v in record.violations] == ["relaxed", "relaxed"]
    assert record.violated_unavoidable


def test_a_relaxation_covers_only_its_constraint_and_its_size() -> None:
    # Declared 3 s outside verify->act, flown 10 s outside: the rest is the protocol's.
    short = (Relaxation(constraint=0, by=3.0), Relaxation(constraint=1, by=10.0))
    record, counts = _judge([PAPER[0], _arrival(1, "v2", 31.0, 45.0, relaxed=short), PAPER[2]])
    assert [v.unavoidable for v in record.violations] == ["", "relaxed"]
    assert counts.violated == 1 and counts.violated_unavoidable == 0
    # A relaxation of the headings does not excuse the offsets.
    other = (Relaxation(constraint=2, by=90.0),)
    record, _ = _judge([PAPER[0], _arrival(1, "v2", 31.0, 45.0, relaxed=other), PAPER[2]])
    assert [v.unavoidable for v in record.violations] == ["", ""]


def test_one_vehicle_two_roles_and_same_heading_are_violations() -> None:
    arrivals = [PAPER[0], _arrival(1, "v2", 20.0, 45.0), _arrival(2, "v4", 25.0, 45.0)]
    record, _ = _judge(arrivals)
    assert [v.detail for v in record.violations] == [
        "headings act/assess: 45 and 45 are 0 deg apart (wanted >= 90)",
        "distinct: v4 has verify and assess",
    ]


# A re-offer of the act made on the far side of a partition, by another lead.
SPLIT = (("v4", "v3", "v1", "op1"), ("v2", "v6"))


def _reoffered_act(lead: str = "v6", awarded_at: float = 12.0) -> list[Arrival]:
    act = _arrival(1, "v2", 31.0, 45.0, awarded_at=awarded_at, lead=lead)
    return [PAPER[0], act, PAPER[2]]


def test_a_partition_through_the_crossings_between_the_awards_makers_is_unavoidable() -> None:
    record, counts = _judge(_reoffered_act(), (Partition(start=10.0, end=40.0, groups=SPLIT),))
    assert [v.unavoidable for v in record.violations] == ["partition", "partition"]
    assert counts.violated_unavoidable == 1


def test_a_partition_that_heals_before_the_crossings_excuses_nothing() -> None:
    # Healed at 8 s: t_status (5 s) before the first crossing at 15.25 s, time to resolve.
    record, counts = _judge(_reoffered_act(), (Partition(start=2.0, end=10.0, groups=SPLIT),))
    assert [v.unavoidable for v in record.violations] == ["", ""]
    assert counts.violated == 1 and counts.violated_unavoidable == 0


def test_a_partition_that_starts_after_the_later_award_excuses_nothing() -> None:
    record, _ = _judge(_reoffered_act(), (Partition(start=13.0, end=40.0, groups=SPLIT),))
    assert [v.unavoidable for v in record.violations] == ["", ""]


def test_one_lead_that_made_both_awards_is_never_excused_by_a_partition() -> None:
    arrivals = _reoffered_act(lead="v1")
    record, _ = _judge(
        arrivals,
        (Partition(start=10.0, end=40.0, groups=(("v1", "v2"), ("v4", "v3")))),
    )
    assert [v.unavoidable for v in record.violations] == ["", ""]


def test_a_lead_on_the_same_side_as_the_other_parts_is_not_excused() -> None:
    same_side = (("v4", "v3", "v1", "v6"), ("v2",))
    record, _ = _judge(_reoffered_act(), (Partition(start=10.0, end=40.0, groups=same_side),))
    assert [v.unavoidable for v in record.violations] == ["", ""]


def test_sim_json_reports_a_known_violation() -> None:
    # doug2 (the act) is lost after the verify crossed: any act performed is late.
    scenario = DATA / "late-act.toml"
    report = run(load_scenario(scenario), log_events=False)
    assert report.tasks.lost == 0
    (record,) = report.composites
    assert record.violated and report.coupling.violated == 1
    verify_act = [v for v in record.violations if v.constraint == 0]
    assert len(verify_act) == 1 and verify_act[0].detail.startswith("offset verify->act: ")
    assert verify_act[0].by > 60.0


def test_sim_json_has_the_coupling_keys(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", str(DATA / "late-act.toml"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["coupling"]) == {
        "checked",
        "violated",
        "violated_unavoidable",
        "crossing_violated",
        "relaxed_alerts",
    }
    assert out["coupling"]["checked"] == 1 and out["coupling"]["violated"] == 1
    (composite,) = out["composites"]
    assert composite["violated"] is True
    details = [v["detail"] for v in composite["violations"]]
    assert any(d.startswith("offset verify->act: ") for d in details)
    assert all(set(a) >= {"awarded_at", "epoch", "lead", "relaxed"} for a in out["arrivals"])


def test_the_papers_strike_keeps_its_coupling() -> None:
    report = run(load_scenario(EXAMPLES / "three-phase.toml"), log_events=False)
    assert report.coupling == CouplingCounts(checked=1)
    assert all(a.lead == "doug2" and a.epoch == 0 for a in report.arrivals)


class _DeclaringNode(Node):
    """A node whose records say the act's re-offer broke verify->act and act->assess.

    Stands in for the protocol's own declaration (``WireSlot.relaxed``) so that
    the engine's reading of the nodes' knowledge is tested, not a copy of it.
    """

    def known_groups(self) -> list[GroupRecord]:
        out = []
        for rec in super().known_groups():
            slots = tuple(
                msgspec.structs.replace(
                    s, relaxed=(WireRelaxation(0, 1000.0), WireRelaxation(1, 1000.0))
                )
                if s.index == 1 and s.epoch > 0
                else s
                for s in rec.slots
            )
            out.append(msgspec.structs.replace(rec, slots=slots))
        return out


def _declaring(
    node_id: str,
    config: NodeConfig,
    *,
    bidder: Bidder | None,
    library: TaskLibrary | None,
    rng: random.Random,
) -> Node:
    return _DeclaringNode(node_id, config, bidder=bidder, library=library, rng=rng)


def test_a_relaxation_the_nodes_declare_is_read_from_their_records() -> None:
    report = run(load_scenario(DATA / "late-act.toml"), node_factory=_declaring, log_events=False)
    (record,) = report.composites
    act = next(a for a in report.arrivals if a.task.endswith("/1"))
    assert act.epoch is not None and act.epoch > 0
    assert set(act.relaxed) == {
        Relaxation(constraint=0, by=1000.0),
        Relaxation(constraint=1, by=1000.0),
    }
    # The verify crossed at 20 s, so verify->act must break; nothing else needs to:
    # the assess's assignee finds the act silent before its own crossing and gives the
    # assess back, so it is re-planned after the new act (docs/protocol.md, the gate).
    assert [(v.kind, v.unavoidable) for v in record.violations] == [("offset", "relaxed")]
    assert record.violations[0].detail.startswith("offset verify->act: ")
    assert report.coupling.violated == 1 and report.coupling.violated_unavoidable == 1


def test_sim_tables_name_the_broken_constraint(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", str(DATA / "late-act.toml")]) == 0
    text = capsys.readouterr().out
    assert "coupling broken: strike: offset verify->act: " in text
    assert main(["sim", str(EXAMPLES / "three-phase.toml")]) == 0
    assert "coupling kept in 1 composite(s)" in capsys.readouterr().out
