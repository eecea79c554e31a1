"""The vehicle body interface: both executors satisfy it, accept, give back and report crossings."""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable

import numpy as np
import pytest

from collabtask.costs import Axis
from collabtask.execution import (
    EXECUTORS,
    FLIGHT_MODELS,
    BodyReport,
    Crossing,
    ExecutorHost,
    FixedWingFlight,
    FlightExecutor,
    GiveBack,
    GroundFlight,
    Mode,
    RotorcraftFlight,
    StaticExecutor,
    Vehicle,
    VehicleExecutor,
    executor_factory,
    flight_model,
)
from collabtask.protocol import Executing, ExecutionFailed, VehicleFix
from collabtask.tasks import ExecutableTask
from collabtask.vehicles import ESTIMATORS, VehicleBidder, vehicle_kind


class Host:
    """A virtual clock that keeps every report of its body (no node, no simulator)."""

    def __init__(self, vehicle_id: str = "v") -> None:
        self.now = 0.0
        self.vehicle_id = vehicle_id
        self._heap: list[tuple[float, int, Callable[[float], None]]] = []
        self._seq = itertools.count()
        self.reports: list[BodyReport] = []

    def call_at(self, when: float, fn: Callable[[float], None]) -> None:
        heapq.heappush(self._heap, (max(when, self.now), next(self._seq), fn))

    def report(self, report: BodyReport) -> None:
        self.reports.append(report)

    def run_until(self, until: float) -> None:
        while self._heap and self._heap[0][0] <= until:
            when, _, fn = heapq.heappop(self._heap)
            self.now = when
            fn(when)
        self.now = max(self.now, until)


def _task(at: tuple[float, float] = (0.0, 0.0), duration: float = 0.0) -> ExecutableTask:
    axes = (Axis("time", 0.0, 2.5, 80), Axis.heading(30.0))
    return ExecutableTask(
        kind="verify",
        location=at,
        axes=axes,
        capabilities=frozenset({"sensor"}),
        duration=duration,
    )


def _members(protocol: type) -> list[str]:
    return sorted(n for n in vars(protocol) if not n.startswith("_"))


def _body(ex: VehicleExecutor) -> VehicleExecutor:  # mypy checks the structural match
    return ex


@pytest.mark.parametrize(
    "make",
    [
        lambda h: StaticExecutor(Vehicle(id="v", kind="simple", at=(0.0, 0.0, 0.0)), h),
        lambda h: StaticExecutor(Vehicle(id="v", kind="rotorcraft", at=(0.0, 0.0, 0.0)), h),
        lambda h: FlightExecutor(Vehicle(id="v", kind="ucav", at=(0.0, 0.0, 0.0)), h),
        lambda h: FlightExecutor(Vehicle(id="v", kind="ground", at=(0.0, 0.0, 0.0)), h),
    ],
    ids=["static-simple", "static-rotorcraft", "flight-ucav", "flight-ground"],
)
def test_both_executors_have_every_member_of_the_body_interface(
    make: Callable[[ExecutorHost], VehicleExecutor],
) -> None:
    host = Host()
    ex = _body(make(host))
    members = _members(VehicleExecutor)
    assert members == ["assigned", "bidder", "fix", "released", "speed", "state", "stop"]
    assert [m for m in members if not hasattr(ex, m)] == []
    assert [m for m in members if not hasattr(object(), m)] == members  # the check can fail
    fix = ex.fix()
    assert isinstance(fix, VehicleFix)
    state = ex.state
    assert (fix.x, fix.y, fix.heading) == (state.x, state.y, state.heading)
    assert state.time == host.now
    assert fix.speed == ex.speed


def test_the_host_interface_is_the_clock_and_one_report() -> None:
    assert _members(ExecutorHost) == ["call_at", "now", "report", "vehicle_id"]


def test_a_static_body_crosses_at_the_awarded_time_and_reports_the_protocol_event() -> None:
    host = Host()
    ex = StaticExecutor(Vehicle(id="v", kind="simple", at=(10.0, 20.0, 30.0)), host)
    ex.assigned("g/0", _task((500.0, -40.0)), {"time": 12.5, "heading": 90.0})
    host.run_until(12.0)
    assert host.reports == [] and ex.pending == ("g/0",)
    host.run_until(20.0)
    assert host.reports == [Crossing("g/0", 12.5, 500.0, -40.0, 90.0)]
    (crossing,) = host.reports
    assert crossing.event == Executing("g/0")
    assert ex.pending == ()


def test_a_static_body_flies_the_latest_award_and_never_a_released_one() -> None:
    host = Host()
    ex = StaticExecutor(Vehicle(id="v", kind="simple", at=(0.0, 0.0, 0.0)), host)
    ex.assigned("a", _task(), {"time": 5.0, "heading": 0.0})
    ex.assigned("a", _task(), {"time": 8.0, "heading": 45.0})  # a re-award moves it
    ex.assigned("b", _task(), {"time": 6.0})
    ex.released("b", "superseded")
    host.run_until(30.0)
    assert host.reports == [Crossing("a", 8.0, 0.0, 0.0, 45.0)]


def test_a_static_body_of_a_packaged_kind_bids_from_the_state_it_reports() -> None:
    host = Host()
    ex = StaticExecutor(
        Vehicle(id="v", kind="rotorcraft", at=(3000.0, 0.0, 180.0), fuel=50.0), host
    )
    host.now = 40.0
    state = ex.state
    assert (state.x, state.y, state.heading, state.fuel, state.time) == (
        3000.0,
        0.0,
        180.0,
        50.0,
        40.0,
    )
    assert isinstance(ex.bidder, VehicleBidder)
    direct = VehicleBidder(vehicle_kind("rotorcraft"), lambda: state)
    task = _task()
    headings = np.array([0.0, 90.0, 180.0])
    assert np.array_equal(
        ex.bidder.earliest_arrival(task, headings, now=40.0, commitments=()),
        direct.earliest_arrival(task, headings, now=40.0, commitments=()),
    )


def test_a_flying_body_bids_from_where_it_reports_it_will_be() -> None:
    host = Host()
    ex = FlightExecutor(Vehicle(id="v", kind="ucav", at=(0.0, 0.0, 90.0)), host)
    host.run_until(20.0)  # it held its course north, then began to loiter
    bid_state = ex.bid_state
    assert bid_state.y > 1000.0  # it moved: a bid from the start pose would be wrong
    bidder = ex.bidder
    assert bidder is not None
    direct = VehicleBidder(vehicle_kind("ucav"), lambda: bid_state)
    task = _task((8000.0, 8000.0))
    headings = np.arange(0.0, 360.0, 30.0)
    assert np.array_equal(
        bidder.earliest_arrival(task, headings, now=20.0, commitments=()),
        direct.earliest_arrival(task, headings, now=20.0, commitments=()),
    )


def test_a_flying_body_goes_idle_approach_egress_idle_and_reports_its_own_crossing() -> None:
    host = Host()
    ex = FlightExecutor(Vehicle(id="v", kind="rotorcraft", at=(-1000.0, 0.0, 0.0)), host)
    assert ex.mode is Mode.IDLE
    ex.assigned("g/1", _task(), {"time": 60.0, "heading": 0.0})
    assert ex.mode is Mode.APPROACH
    host.run_until(60.5)
    (crossing,) = host.reports
    assert isinstance(crossing, Crossing)
    assert crossing.task_id == "g/1" and abs(crossing.time - 60.0) <= 0.5
    assert math.hypot(crossing.x, crossing.y) < 1e-6  # over the target
    assert crossing.heading is not None and abs((crossing.heading + 180.0) % 360.0 - 180.0) < 1.0
    assert crossing.event == Executing("g/1")
    assert ex.crossings == [("g/1", crossing.time, crossing.x, crossing.y, crossing.heading)]
    assert ex.mode is Mode.EGRESS
    host.run_until(200.0)
    assert ex.mode is Mode.IDLE
    assert ex.speed == 0.0  # a rotorcraft rests once its egress ends


def test_a_flying_body_gives_back_an_award_it_cannot_fly_in_time() -> None:
    host = Host()
    ex = FlightExecutor(Vehicle(id="v", kind="ucav", at=(5000.0, 0.0, 0.0)), host)
    ex.assigned("g/0", _task(), {"time": 5.0, "heading": 0.0})  # 5 km in 5 s
    host.run_until(60.0)
    (give_back,) = host.reports
    assert isinstance(give_back, GiveBack)
    assert give_back.task_id == "g/0" and give_back.time == 0.0
    assert give_back.event == ExecutionFailed("g/0", give_back.reason)
    assert "late" in give_back.reason
    assert ex.mode is Mode.IDLE


def test_a_flying_body_drops_a_released_award_mid_approach() -> None:
    host = Host()
    ex = FlightExecutor(Vehicle(id="v", kind="rotorcraft", at=(-1000.0, 0.0, 0.0)), host)
    ex.assigned("g/0", _task(), {"time": 60.0, "heading": 0.0})
    host.run_until(30.0)
    moved = ex.state.x
    assert ex.mode is Mode.APPROACH
    ex.released("g/0", "retracted")
    assert ex.mode is Mode.IDLE
    host.run_until(120.0)
    assert host.reports == []
    assert ex.state.x == moved  # it stopped where it was


def test_each_kind_flies_the_model_named_like_its_estimator() -> None:
    expected = {
        "ucav": FixedWingFlight,
        "fixed-wing": FixedWingFlight,
        "rotorcraft": RotorcraftFlight,
        "ground": GroundFlight,
    }
    for name, model in expected.items():
        kind = vehicle_kind(name)
        assert type(flight_model(kind)) is model
        assert model.name == kind.estimator
    assert set(FLIGHT_MODELS) == set(ESTIMATORS)


def test_the_registry_picks_the_default_body_unless_a_kind_is_registered() -> None:
    simple = Vehicle(id="s", kind="simple", at=(0.0, 0.0, 0.0))
    ucav = Vehicle(id="u", kind="ucav", at=(0.0, 0.0, 0.0))
    assert EXECUTORS == {}
    assert executor_factory(simple) is StaticExecutor
    assert executor_factory(ucav) is FlightExecutor
    assert executor_factory(ucav, {"ucav": StaticExecutor}) is StaticExecutor
    assert executor_factory(simple, {"ucav": StaticExecutor}) is StaticExecutor
