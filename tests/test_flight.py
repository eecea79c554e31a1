"""The flight executor crosses every target on a (time, heading) its own bid marked feasible."""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from collabtask.costs import Axis
from collabtask.execution import (
    TICK,
    BodyReport,
    Crossing,
    FlightExecutor,
    Mode,
    Vehicle,
    _fixed_wing,
)
from collabtask.execution._plan import Plan, Segment
from collabtask.tasks import ExecutableTask

T_BID = 1.0  # NodeConfig.t_bid: the award comes this long after the bid


class FakeHost:
    """A virtual clock and the executor's reports, without a node."""

    def __init__(self, vehicle_id: str = "v") -> None:
        self.now = 0.0
        self.vehicle_id = vehicle_id
        self._heap: list[tuple[float, int, Callable[[float], None]]] = []
        self._seq = itertools.count()
        self.performed: list[tuple[str, float, float | None]] = []
        self.failed: list[tuple[str, float, str]] = []

    def call_at(self, when: float, fn: Callable[[float], None]) -> None:
        heapq.heappush(self._heap, (max(when, self.now), next(self._seq), fn))

    def report(self, report: BodyReport) -> None:
        assert report.time == self.now
        if isinstance(report, Crossing):
            self.performed.append((report.task_id, report.time, report.heading))
        else:
            self.failed.append((report.task_id, report.time, report.reason))

    def run_until(self, until: float, stop: Callable[[], bool] = lambda: False) -> None:
        while self._heap and self._heap[0][0] <= until and not stop():
            when, _, fn = heapq.heappop(self._heap)
            self.now = when
            fn(when)
        self.now = max(self.now, until) if not stop() else self.now


def _angle(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


@st.composite
def missions(draw: st.DrawFn) -> tuple[str, tuple[float, float, float], float, float, float]:
    kind = draw(st.sampled_from(["ucav", "fixed-wing", "rotorcraft", "ground"]))
    dist = draw(st.floats(500.0, 6000.0))
    bearing = draw(st.floats(0.0, 360.0))
    heading = draw(st.floats(0.0, 359.99))
    idle = draw(st.floats(0.0, 30.0))  # how long it has been idle (holding, then loitering)
    u = draw(st.floats(0.0, 1.0))  # which feasible (time, heading) of its bid is awarded
    b = math.radians(bearing)
    return kind, (dist * math.cos(b), dist * math.sin(b), heading), idle, u, dist


@settings(max_examples=200, deadline=None)
@given(missions())
def test_flight_executor_meets_every_time_and_heading_its_bid_marks_feasible(
    mission: tuple[str, tuple[float, float, float], float, float, float],
) -> None:
    kind, at, idle, u, dist = mission
    host = FakeHost()
    ex = FlightExecutor(Vehicle(id="v", kind=kind, at=at), host)
    host.run_until(idle)
    now = host.now
    horizon = 4.0 * dist / ex.kind.max_speed + 60.0
    axes = (Axis("time", now, 2.5, math.ceil(horizon / 2.5)), Axis.heading(30.0))
    task = ExecutableTask(
        kind="verify", location=(0.0, 0.0), axes=axes, capabilities=frozenset({"sensor"})
    )
    bidder = ex.bidder
    assert bidder is not None
    cf = bidder.cost(task, now=now, commitments=())
    assert cf is not None
    idx = np.argwhere(cf.feasible_mask())
    assert len(idx) > 0  # within 6 km every kind has some feasible point
    i, j = idx[min(int(u * len(idx)), len(idx) - 1)]
    t_award, h_award = axes[0].value(int(i)), axes[1].value(int(j))
    host.run_until(now + T_BID)
    ex.assigned("task", task, {"time": t_award, "heading": h_award})
    host.run_until(t_award + 30.0, stop=lambda: bool(host.performed or host.failed))
    assert not host.failed, host.failed
    (task_id, when, heading), *_ = host.performed
    assert task_id == "task"
    assert abs(when - t_award) <= 0.5
    # Every kind crosses on its awarded heading (a ground vehicle through its run-in).
    assert heading is not None and _angle(heading, h_award) <= 5.0


def test_flight_executor_reports_execution_failed_for_an_impossible_time() -> None:
    host = FakeHost()
    ex = FlightExecutor(Vehicle(id="v", kind="ucav", at=(5000.0, 0.0, 0.0)), host)
    axes = (Axis("time", 0.0, 1.0, 10), Axis.heading(30.0))
    task = ExecutableTask(
        kind="verify", location=(0.0, 0.0), axes=axes, capabilities=frozenset({"sensor"})
    )
    ex.assigned("task", task, {"time": 5.0, "heading": 0.0})  # 5 km in 5 s: 1000 m/s
    host.run_until(60.0)
    assert [f[0] for f in host.failed] == ["task"]
    assert host.performed == []
    assert ex.mode is not Mode.APPROACH


def test_a_fixed_wing_does_not_bid_a_crossing_its_planner_cannot_fly() -> None:
    # Found by the property test above: a UCAV 500 m short of the target, heading at
    # it, bid crossing it on heading 180 at t=5 -- too far to arrive before, too close
    # to lose the time without a whole 600 m-radius loop.  Its bid now leaves it out.
    host = FakeHost()
    ex = FlightExecutor(Vehicle(id="v", kind="ucav", at=(500.0, 0.0, 176.0)), host)
    axes = (Axis("time", 0.0, 2.5, 38), Axis.heading(30.0))
    task = ExecutableTask(
        kind="verify", location=(0.0, 0.0), axes=axes, capabilities=frozenset({"sensor"})
    )
    assert ex.bidder is not None
    estimate = ex.bidder._estimator.cost(task, now=0.0, commitments=())  # type: ignore[attr-defined]
    bid = ex.bidder.cost(task, now=0.0, commitments=())
    assert estimate is not None and bid is not None
    point = {"time": 2, "heading": 6}  # t = 5 s, heading 180
    assert math.isfinite(estimate.sample(point)) and not math.isfinite(bid.sample(point))
    masked = np.isfinite(estimate.values) & ~np.isfinite(bid.values)
    assert masked.any() and not (np.isfinite(bid.values) & ~np.isfinite(estimate.values)).any()
    # Every crossing the bid keeps on heading 180 is flown on time.
    for i in np.flatnonzero(np.isfinite(bid.values[:, 6]))[:3]:
        h = FakeHost()
        e = FlightExecutor(Vehicle(id="v", kind="ucav", at=(500.0, 0.0, 176.0)), h)
        h.run_until(T_BID)
        t = axes[0].value(int(i))
        e.assigned("task", task, {"time": t, "heading": 180.0})
        h.run_until(t + 30.0, stop=lambda h=h: bool(h.performed or h.failed))
        assert not h.failed and abs(h.performed[0][1] - t) <= 0.5


def _ucav_holding_a_task() -> tuple[FakeHost, FlightExecutor, ExecutableTask, dict[str, float]]:
    host = FakeHost()
    ex = FlightExecutor(Vehicle(id="v", kind="ucav", at=(-8000.0, 0.0, 0.0)), host)
    host.run_until(1.0)
    axes = (Axis("time", 0.0, 5.0, 40), Axis.heading(45.0))
    a = ExecutableTask(
        kind="verify",
        location=(0.0, 0.0),
        axes=axes,
        capabilities=frozenset({"sensor"}),
        priority=1,
        duration=30.0,
    )
    values = {"time": 150.0, "heading": 0.0}
    ex.assigned("a", a, values)
    host.run_until(2.0)
    return host, ex, a, values


def test_a_fixed_wing_still_bids_to_displace_a_lower_priority_task() -> None:
    # Found in review: the planner's check started every bid after the pending tasks,
    # so the option of dropping a lower-priority one to go now was masked away.
    from collabtask.tasks import Commitment

    host, ex, a, values = _ucav_holding_a_task()
    axes = (Axis("time", 0.0, 5.0, 60), Axis.heading(45.0))
    b = ExecutableTask(
        kind="verify",
        location=(1500.0, 800.0),
        axes=axes,
        capabilities=frozenset({"sensor"}),
        priority=5,
    )
    pending = [Commitment("a", a, values)]
    assert ex.bidder is not None
    bid = ex.bidder.cost(b, now=host.now, commitments=pending)
    assert bid is not None
    point = {"time": 13, "heading": 0}  # t = 65 s: only by dropping task a
    assert math.isfinite(bid.sample(point))
    assert ex.bidder.displaced(b, {"time": 65.0, "heading": 0.0}, commitments=pending) == ["a"]


def test_a_fixed_wing_bid_behind_a_long_task_starts_where_it_will_have_flown() -> None:
    # Found in review: while performing a 20 s task a fixed wing flies on (at min
    # speed, straight), but its bid for the next task started at the target: arrivals
    # 8-10 s late.  The chained estimate now starts min_speed * duration further on.
    from collabtask.tasks import Commitment
    from collabtask.vehicles import VehicleBidder, VehicleState, vehicle_kind

    kind = vehicle_kind("ucav")
    a = ExecutableTask(
        kind="verify",
        location=(0.0, 0.0),
        axes=(Axis("time", 0.0, 5.0, 40), Axis.heading(45.0)),
        capabilities=frozenset({"sensor"}),
        duration=20.0,
    )
    pending = [Commitment("a", a, {"time": 60.0, "heading": 0.0})]
    state = VehicleState.full(kind, -6000.0, 0.0, 0.0)
    bidder = VehicleBidder(kind, lambda: state)
    headings = [0.0, 90.0, 180.0, 270.0]
    target = (-2000.0, -500.0)
    b = ExecutableTask(
        kind="verify",
        location=target,
        axes=(Axis("time", 0.0, 5.0, 40), Axis.heading(90.0)),
        capabilities=frozenset({"sensor"}),
    )
    chained = bidder.earliest_arrival(b, headings, now=0.0, commitments=pending)
    run = kind.min_speed * a.duration  # 1,600 m east of the target at t = 80 s
    after = VehicleBidder(kind, lambda: VehicleState.full(kind, run, 0.0, 0.0, time=80.0))
    direct = after.earliest_arrival(b, headings, now=80.0)
    assert np.allclose(chained, direct)


@settings(max_examples=60, deadline=None)
@given(
    st.sampled_from(["ucav", "fixed-wing"]),
    st.floats(50.0, 4000.0),
    st.floats(0.0, 360.0),
    st.floats(0.0, 359.99),
)
def test_a_far_fixed_wing_bids_the_same_without_planning_its_gaps(
    kind: str, dist: float, bearing: float, heading: float
) -> None:
    # From beyond the gaps' reach the planner's mask is skipped (no Dubins lengths):
    # the bid must be the one planning every heading gives, at every distance.
    b = math.radians(bearing)
    at = (dist * math.cos(b), dist * math.sin(b), heading)
    axes = (Axis("time", 0.0, 2.5, 60), Axis.heading(30.0))
    task = ExecutableTask(
        kind="verify", location=(0.0, 0.0), axes=axes, capabilities=frozenset({"sensor"})
    )

    def bid() -> np.ndarray:
        ex = FlightExecutor(Vehicle(id="v", kind=kind, at=at), FakeHost())
        assert ex.bidder is not None
        cf = ex.bidder.cost(task, now=0.0, commitments=())
        assert cf is not None
        return cf.values

    quick = bid()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(_fixed_wing, "_beyond_gaps", lambda *_: False)
        planned = bid()
    assert np.array_equal(quick, planned)


@pytest.mark.parametrize("kind", ["ground", "rotorcraft"])
def test_a_vehicle_that_waits_near_its_target_leaves_in_time_to_accelerate(kind: str) -> None:
    # Soak (ground team, seed 20): a ground vehicle re-planned 7.7 m short of its target
    # waited there until 7.7 m needed 0.6 of its top speed, then could not accelerate to
    # it in time and gave the part back -- every 5 s for 270 s, the mission never done.
    # Whenever it waits now, leaving a tick later at its acceleration limit still makes it.
    ex = FlightExecutor(Vehicle(id="v", kind=kind, at=(0.0, 0.0, 0.0)), FakeHost())
    model, motion = ex.model, ex.motion
    assert motion.speed == 0.0
    cruise = 0.6 * model.vmax
    waited = 0
    for metres in (1.0, 3.0, 7.7, 15.0, 40.0, 120.0):
        for left in np.arange(0.5, 40.0, 0.25):
            plan = Plan((0.0, 0.0, 0.0), [Segment("S", metres)])
            motion.plan = plan
            speed = model.command(motion, plan, metres=metres, left=float(left), tick=TICK)
            if speed == 0.0:
                waited += 1
                assert motion.reach(cruise, float(left) - TICK) > metres, (metres, left)
            elif motion.reach(model.vmax, float(left)) >= metres:
                assert speed == pytest.approx(metres / float(left))
    assert waited > 0  # it does still wait when it has the time


@pytest.mark.parametrize("kind", ["ground", "rotorcraft"])
@pytest.mark.parametrize("dist", [3.0, 7.7, 20.0, 60.0])
@pytest.mark.parametrize("lead", [2.0, 5.0, 12.0])
def test_a_vehicle_near_its_target_crosses_at_the_first_time_its_bid_offers(
    kind: str, dist: float, lead: float
) -> None:
    host = FakeHost()
    run_in = 50.0 if kind == "rotorcraft" else 0.0  # its straight run-in on the heading
    ex = FlightExecutor(Vehicle(id="v", kind=kind, at=(-dist - run_in, 0.0, 0.0)), host)
    host.run_until(1.0)
    axes = (Axis("time", 0.0, 0.5, 200), Axis.heading(30.0))
    task = ExecutableTask(
        kind="verify", location=(0.0, 0.0), axes=axes, capabilities=frozenset({"sensor"})
    )
    assert ex.bidder is not None
    cf = ex.bidder.cost(task, now=host.now, commitments=())
    assert cf is not None
    # The first crossing its bid offers on heading 0, ``lead`` s after the award or later.
    first = round((host.now + T_BID + lead) / 0.5)
    offered = [i for i in range(first, 200) if math.isfinite(cf.sample({"time": i, "heading": 0}))]
    assert offered, "its bid offers no crossing on heading 0"
    when = 0.5 * offered[0]
    host.run_until(host.now + T_BID)
    ex.assigned("task", task, {"time": when, "heading": 0.0})
    host.run_until(when + 30.0, stop=lambda: bool(host.performed or host.failed))
    assert not host.failed, host.failed
    assert abs(host.performed[0][1] - when) <= 0.5
