"""The simulation engine driven with a tiny fake node (the real node is tested in test_claims).

The fake speaks a toy protocol in plain text so the tests can check what the
engine does — fan-out, loss, timers, faults, execution records, accounting —
independently of the real protocol's behaviour.
"""

from __future__ import annotations

import random
from collections.abc import Mapping
from typing import Any, ClassVar

import pytest

from collabtask.protocol import (
    Executing,
    LinkRestored,
    NodeConfig,
    Outgoing,
    TaskAssigned,
    TaskReleased,
    TaskRequest,
)
from collabtask.sim import (
    Fault,
    Injection,
    Network,
    Operator,
    Partition,
    Retraction,
    Scenario,
    Simulation,
    SimulationError,
    Vehicle,
    run,
)
from collabtask.tasks import Bidder, TaskLibrary

LIB = TaskLibrary.default()


class FakeNode:
    """Operator: inject broadcasts ``Offer``; the first ``Bid`` to arrive gets an ``Award``.

    Vehicle: answers an offer with a ``Bid`` after a random wait (a timer),
    on ``Award`` emits ``TaskAssigned`` for ``now + 10`` and broadcasts a
    ``Status`` every 2 s until it performs; ``Executing`` broadcasts
    ``Complete``.  ``award_all`` makes the operator award every bidder (to
    provoke duplicates); ``Retract`` releases.
    """

    instances: ClassVar[list[FakeNode]] = []
    award_all: ClassVar[bool] = False

    def __init__(
        self,
        node_id: str,
        config: NodeConfig,
        *,
        bidder: Bidder | None,
        library: TaskLibrary | None,
        rng: random.Random,
    ) -> None:
        self.id = node_id
        self.bidder = bidder
        self.rng = rng
        self.out: list[Outgoing] = []
        self.events: list[Any] = []
        self.timers: list[tuple[float, str, str]] = []
        self.awarded: set[str] = set()
        self.holding: dict[str, float] = {}
        self.count = 0
        self.received = 0
        self.reports: list[Any] = []
        FakeNode.instances.append(self)

    def _send(self, kind: str, task: str, dest: str | None = None) -> None:
        self.out.append(Outgoing(dest=dest, data=f"{kind}|{self.id}|{task}".encode(), kind=kind))

    def inject(self, request: TaskRequest, now: float) -> str:
        self.count += 1
        cid = f"{self.id}#{self.count}"
        self._send("Offer", f"{cid}/0")
        return cid

    def retract(self, task_id: str, now: float) -> None:
        self._send("Retract", f"{task_id}/0")

    def modify(self, task_id: str, request: TaskRequest, now: float) -> None:
        self._send("Modify", f"{task_id}/0")

    def receive(self, data: bytes, now: float) -> None:
        self.received += 1
        kind, sender, task = data.decode().split("|")
        if kind == "Offer" and self.bidder is not None:
            self.timers.append((now + self.rng.uniform(0.0, 1.0), "bid", f"{sender}|{task}"))
        elif kind == "Bid" and (task not in self.awarded or self.award_all):
            self.awarded.add(task)
            self._send("Award", task, dest=sender)
        elif kind == "Award":
            when = now + 10.0
            self.holding[task] = when
            t = LIB.decompose("verify", (0.0, 0.0), now=now).tasks[0]
            self.events.append(TaskAssigned(task, t, {"time": when, "heading": 90.0}, 1))
            self.timers.append((now + 2.0, "status", task))
        elif kind == "Retract" and task in self.holding:
            del self.holding[task]
            self.events.append(TaskReleased(task, "retracted"))

    def report(self, event: Any, now: float) -> None:
        self.reports.append(event)
        if isinstance(event, Executing):
            self.holding.pop(event.task_id, None)
            self._send("Complete", event.task_id)

    def handle_timer(self, now: float) -> None:
        due = [t for t in self.timers if t[0] <= now]
        self.timers = [t for t in self.timers if t[0] > now]
        for _, what, arg in due:
            if what == "bid":
                sender, task = arg.split("|")
                self._send("Bid", task, dest=sender)
            elif what == "status" and arg in self.holding:
                self._send("Status", arg)
                self.timers.append((now + 2.0, "status", arg))

    def get_timer(self) -> float | None:
        return min((t[0] for t in self.timers), default=None)

    def messages_to_send(self) -> list[Outgoing]:
        out, self.out = self.out, []
        return out

    def next_event(self) -> Any:
        return self.events.pop(0) if self.events else None

    @property
    def stats(self) -> Mapping[str, int]:
        return {"received": self.received}


@pytest.fixture(autouse=True)
def _reset_fake() -> None:
    FakeNode.instances = []
    FakeNode.award_all = False


def _scenario(**changes: Any) -> Scenario:
    base: dict[str, Any] = {
        "name": "fake",
        "duration": 60.0,
        "network": Network(delay=0.01),
        "vehicles": tuple(
            Vehicle(id=f"v{i}", kind="simple", at=(100.0 * i, 0.0, 0.0)) for i in range(1, 4)
        ),
        "operators": (Operator(id="op"),),
        "injections": (
            Injection(name="t", time=1.0, operator="op", template="verify", at=(0.0, 0.0)),
        ),
    }
    base.update(changes)
    return Scenario(**base)


def _run(scenario: Scenario, seed: int = 1) -> Any:
    return run(scenario, seed, node_factory=FakeNode)


def test_a_loss_free_run_counts_messages_bytes_and_one_execution() -> None:
    report = _run(_scenario())
    assert report.messages["Offer"] == 1
    assert report.messages["Bid"] == 3
    assert report.messages["Award"] == 1
    assert report.messages["Complete"] == 1
    # Assigned at ~1.5 s for t+10; status every 2 s strictly before then: 4 reports.
    assert report.messages["Status"] == 4
    assert report.bytes["Offer"] == len(b"Offer|op|op#1/0")
    assert report.tasks.injected == 1
    assert report.tasks.completed == 1
    assert report.tasks.lost == report.tasks.duplicated == report.tasks.retracted == 0
    (execution,) = report.executions
    assert execution.task == "op#1/0"
    (arrival,) = report.arrivals
    assert arrival.actual_time == arrival.assigned_time
    assert arrival.actual_heading == arrival.assigned_heading == 90.0
    # Every copy is accounted for: 1 offer and 6 status/complete broadcasts to 3 others,
    # 4 unicasts.
    broadcasts = report.messages["Offer"] + report.messages["Status"] + report.messages["Complete"]
    assert report.copies.delivered == 3 * broadcasts + 4


def test_broadcast_copies_are_lost_independently_at_the_configured_rate() -> None:
    vehicles = tuple(Vehicle(id=f"v{i}", kind="simple", at=(0.0, 0.0, 0.0)) for i in range(40))
    scenario = _scenario(vehicles=vehicles, network=Network(loss=0.25), duration=5.0)
    report = _run(scenario, seed=3)
    total = report.copies.delivered + report.copies.loss
    assert total > 40
    assert 0.1 < report.copies.loss / total < 0.4


def test_same_seed_same_report_and_different_seeds_interleave_differently() -> None:
    scenario = _scenario(network=Network(loss=0.2, delay=0.01, jitter=0.5))
    a, b = _run(scenario, 5), _run(scenario, 5)
    a_dict, b_dict = a.summary(events=True), b.summary(events=True)
    a_dict.pop("wall_time"), b_dict.pop("wall_time")
    a_dict.pop("speedup"), b_dict.pop("speedup")
    assert a_dict == b_dict
    logs = {
        tuple(map(tuple, _run(scenario, seed).summary(events=True)["events"])) for seed in range(6)
    }
    assert len(logs) > 1


def test_a_vehicle_lost_before_its_performance_time_never_executes() -> None:
    # v1 is always awarded when it bids first; lose every vehicle after the award instead.
    faults = tuple(Fault(type="lost", vehicle=f"v{i}", time=5.0) for i in range(1, 4))
    report = _run(_scenario(faults=faults))
    assert report.executions == []
    assert report.tasks.lost == 1
    assert report.tasks.completed == 0
    assert report.messages.get("Complete", 0) == 0
    # Its status timer died with it: no status after t=5.
    assert report.messages["Status"] <= 2


def test_a_restart_builds_a_fresh_node_with_the_same_id() -> None:
    report = _run(_scenario(faults=(Fault(type="restart", vehicle="v2", time=30.0),)))
    v2 = [n for n in FakeNode.instances if n.id == "v2"]
    assert len(v2) == 2
    assert v2[0] is not v2[1]
    assert v2[1].received == 0 or v2[1].received < v2[0].received
    starts = [e for e in report.events if e.node == "v2" and e.what == "start"]
    assert [e.detail for e in starts] == ["incarnation 1", "incarnation 2"]


def test_a_late_joiner_hears_only_what_is_sent_after_it_starts() -> None:
    vehicles = (
        Vehicle(id="early", kind="simple", at=(0.0, 0.0, 0.0)),
        Vehicle(id="late", kind="simple", at=(0.0, 0.0, 0.0), start=6.0),
    )
    report = _run(_scenario(vehicles=vehicles))
    late = next(n for n in FakeNode.instances if n.id == "late")
    # It missed the offer (only the early vehicle bid) but hears later status reports.
    assert report.messages["Bid"] == 1
    assert late.received > 0
    assert [e.vehicle for e in report.executions] == ["early"]


def test_two_executions_of_one_task_are_reported_as_a_duplicate() -> None:
    FakeNode.award_all = True
    report = _run(_scenario())
    assert len(report.executions) == 3
    assert {e.vehicle for e in report.executions} == {"v1", "v2", "v3"}
    assert report.tasks.completed == 1
    assert report.tasks.duplicated == 1
    (record,) = report.composites
    assert sorted(record.executed["op#1/0"]) == ["v1", "v2", "v3"]


def test_a_retracted_task_is_released_and_counted_retracted_not_lost() -> None:
    report = _run(_scenario(retractions=(Retraction(time=4.0, operator="op", task="t"),)))
    assert report.executions == []
    assert report.tasks.retracted == 1
    assert report.tasks.lost == 0
    assert any(e.what == "released" for e in report.events)


def test_a_partition_blocks_messages_and_its_healing_reports_link_restored() -> None:
    part = Partition(start=0.0, end=30.0, groups=(("op",), ("v1", "v2", "v3")))
    report = _run(_scenario(network=Network(partitions=(part,))))
    assert report.copies.partition == 3  # the offer to the three vehicles
    assert report.executions == []
    assert report.tasks.lost == 1
    assert all(any(isinstance(r, LinkRestored) for r in n.reports) for n in FakeNode.instances)


def test_an_injection_by_a_lost_operator_is_skipped_and_logged() -> None:
    report = _run(_scenario(faults=(Fault(type="lost", vehicle="op", time=0.5),)))
    assert report.tasks.injected == 0
    assert any(e.what == "inject-skipped" for e in report.events)


def test_a_node_asking_for_its_timer_now_forever_is_an_error() -> None:
    class Spinner(FakeNode):
        def get_timer(self) -> float | None:
            return 0.0

    with pytest.raises(SimulationError, match="times in a row"):
        run(_scenario(), 1, node_factory=Spinner)


def test_a_simulation_runs_once() -> None:
    sim = Simulation(_scenario(), 1, node_factory=FakeNode)
    sim.run()
    with pytest.raises(SimulationError):
        sim.run()


def test_unknown_config_fields_are_scenario_errors() -> None:
    from collabtask.sim import ScenarioError

    with pytest.raises(ScenarioError, match="config"):
        _run(_scenario(config={"no_such_setting": 3}))


def test_a_run_collects_cycles_rarely_and_gives_the_threshold_back() -> None:
    import gc

    from collabtask.sim import _collector

    seen: list[tuple[int, ...]] = []

    class Watching(FakeNode):
        def handle_timer(self, now: float) -> None:
            seen.append(gc.get_threshold())
            super().handle_timer(now)

    before = gc.get_threshold()
    run(_scenario(), 1, node_factory=Watching)
    assert gc.get_threshold() == before
    assert seen and all(t[0] == _collector.RARE_COLLECTIONS for t in seen)
    assert seen[0][1:] == before[1:]
