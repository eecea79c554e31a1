"""Chaining many tasks: the simple bidder's schedule, stale bids, windowed rounds, windows."""

from __future__ import annotations

import math

import numpy as np
import pytest

from collabtask.costs import Axis, CostFunction
from collabtask.execution import DistanceDelayBidder
from collabtask.protocol import NodeConfig
from collabtask.protocol._knowledge import _Group, _Slot
from collabtask.protocol._problem import busy_times, mask_busy, reply_by
from collabtask.protocol._wire import WireRequest
from collabtask.tasks import Commitment, ExecutableTask, TaskLanguageError, TaskLibrary, TimeWindow


def _task(
    at: tuple[float, float], *, duration: float = 0.0, priority: int = 0, step: float = 1.0
) -> ExecutableTask:
    return ExecutableTask(
        kind="survey",
        location=at,
        axes=(Axis("time", 0.0, step, int(100 / step) + 1),),
        duration=duration,
        priority=priority,
    )


def _bidder(**kw: float) -> DistanceDelayBidder:
    # Straight lines at 10 m/s from the origin; waiting is free.
    args: dict[str, float] = {"turn_radius": 0.0, "wait_cost": 0.0, "min_gap": 0.0}
    args.update(kw)
    return DistanceDelayBidder(x=0.0, y=0.0, heading=0.0, speed=10.0, **args)  # type: ignore[arg-type]


def _feasible_times(cf: CostFunction) -> list[float]:
    return [float(t) for t, v in zip(cf.axes[0].values(), cf.values, strict=True) if np.isfinite(v)]


def test_a_new_task_fits_before_between_and_after_pending_tasks_with_time_to_fly_between() -> None:
    bidder = _bidder()
    # Pending: at (100, 0) at t = 40 for 10 s, then at (300, 0) at t = 80.
    pending = [
        Commitment("g1/0", _task((100.0, 0.0), duration=10.0), {"time": 40.0}),
        Commitment("g2/0", _task((300.0, 0.0)), {"time": 80.0}),
    ]
    new = _task((200.0, 0.0), duration=5.0)
    cf = bidder.cost(new, now=0.0, commitments=pending)
    assert cf is not None
    times = _feasible_times(cf)
    # Before the first: reach (200, 0) by 20 s, perform 5 s, fly 10 s back by 40.
    assert min(times) == 20.0 and 25.0 in times and 26.0 not in times
    # Between: leave (100, 0) at 50, arrive at 60; leave at t + 5, reach (300, 0) by 80.
    assert 59.0 not in times and {60.0, 65.0} <= set(times) and 66.0 not in times
    # After the last: from (300, 0) at 80 it is 10 s back.
    assert 89.0 not in times and 90.0 in times and 100.0 in times


def test_a_pending_task_of_lower_priority_is_not_chained_through_but_named_as_displaced() -> None:
    bidder = _bidder()
    low = Commitment("g1/0", _task((0.0, 0.0), duration=30.0, priority=0), {"time": 10.0})
    urgent = _task((0.0, 0.0), priority=5)
    cf = bidder.cost(urgent, now=0.0, commitments=[low])
    assert cf is not None and 20.0 in _feasible_times(cf)
    assert bidder.displaced(urgent, {"time": 20.0}, commitments=[low]) == ["g1/0"]
    assert bidder.displaced(urgent, {"time": 60.0}, commitments=[low]) == []
    same = _task((0.0, 0.0), priority=0)
    cf_same = bidder.cost(same, now=0.0, commitments=[low])
    assert cf_same is not None and 20.0 not in _feasible_times(cf_same)


def test_a_detour_on_the_way_costs_less_than_a_trip_out_and_back() -> None:
    bidder = _bidder()
    pending = [
        Commitment("g1/0", _task((0.0, 0.0)), {"time": 0.0}),
        Commitment("g2/0", _task((200.0, 0.0)), {"time": 90.0}),
    ]
    on_the_way = bidder.cost(_task((100.0, 0.0)), now=0.0, commitments=pending)
    out_of_it = bidder.cost(_task((0.0, 100.0)), now=0.0, commitments=pending)
    assert on_the_way is not None and out_of_it is not None
    at = {"time": 50.0}
    assert on_the_way.interpolate(at) == pytest.approx(0.0)  # 10 s + 10 s replace 20 s
    assert out_of_it.interpolate(at) == pytest.approx(10.0 + math.hypot(200, 100) / 10 - 20.0)


def test_urgency_makes_an_earlier_time_cheaper_and_ready_at_holds_the_start() -> None:
    bidder = _bidder(time_cost=3.0, ready_at=10.0)
    cf = bidder.cost(_task((100.0, 0.0)), now=0.0, commitments=[])
    assert cf is not None
    assert min(_feasible_times(cf)) == 20.0  # it leaves at 10 s, 10 s away
    assert cf.interpolate({"time": 30.0}) - cf.interpolate({"time": 20.0}) == pytest.approx(30.0)


def test_a_bidder_refuses_negative_or_infinite_weights() -> None:
    with pytest.raises(ValueError, match="time_cost"):
        _bidder(time_cost=-1.0)
    with pytest.raises(ValueError, match="turn_radius"):
        _bidder(turn_radius=math.inf)


def _group(gid: str, task: ExecutableTask, assignee: str, time: float) -> _Group:
    g = _Group(gid, WireRequest("survey", 0.0, 0.0))
    g.tasks = [task]
    g.slots = [_Slot(assignee=assignee, values={"time": time})]
    return g


def test_a_lead_strikes_from_a_stale_bid_the_times_its_bidder_won_since() -> None:
    axes = (Axis("time", 0.0, 5.0, 21),)
    task = ExecutableTask(kind="survey", location=(0.0, 0.0), axes=axes, duration=10.0)
    other = ExecutableTask(kind="survey", location=(5.0, 0.0), axes=axes, duration=20.0)
    won = _group("ops#1", other, "v1", 40.0)
    busy = busy_times([won, _group("ops#2", task, "v1", 90.0)], exclude="ops#2")
    assert busy == {"v1": [(40.0, 60.0, 0)]}
    cf = mask_busy(CostFunction(axes, np.ones(21)), task, busy["v1"])
    struck = [t for t, v in zip(axes[0].values(), cf.values, strict=True) if not np.isfinite(v)]
    assert struck == [30.0, 35.0, 40.0, 45.0, 50.0, 55.0, 60.0]  # [t, t + 10] meets [40, 60]
    # A commitment of lower priority may be displaced: it strikes nothing.
    urgent = ExecutableTask(kind="survey", location=(0.0, 0.0), axes=axes, priority=3)
    assert np.isfinite(mask_busy(CostFunction(axes, np.ones(21)), urgent, busy["v1"]).values).all()


def test_first_rounds_of_windowed_tasks_close_in_the_order_their_windows_open() -> None:
    config = NodeConfig()
    soon = {0: (5.0, 20.0, ())}
    later = {0: (105.0, 120.0, ())}
    assert reply_by(config, {0: (-math.inf, math.inf, ())}, {}, 0.0) == config.t_bid
    a, b = reply_by(config, soon, {}, 0.0), reply_by(config, later, {}, 0.0)
    assert config.t_bid < a < b
    assert b - a == pytest.approx(100.0 * config.t_bid_stagger)
    far = reply_by(config, {0: (1e5, 2e5, ())}, {}, 0.0)
    assert far == config.t_bid + config.t_bid_stagger_max
    # A re-offer with siblings held fixed keeps the plain reply window.
    assert reply_by(config, later, {1: _Slot(assignee="v2")}, 0.0) == config.t_bid


def test_not_before_and_deadline_give_every_task_a_window_after_injection() -> None:
    lib = TaskLibrary.default()
    dec = lib.decompose("survey", (0.0, 0.0), now=10.0, params={"not_before": 30, "deadline": 45})
    assert dec.constraints == (TimeWindow(0, 40.0, 55.0),)
    dec = lib.decompose("survey", (0.0, 0.0), now=10.0, params={"not_before": 30})
    assert dec.constraints == (TimeWindow(0, 40.0, math.inf),)
    with pytest.raises(TaskLanguageError, match="not_before"):
        lib.decompose("survey", (0.0, 0.0), now=0.0, params={"not_before": 50, "deadline": 40})
    with pytest.raises(TaskLanguageError, match="not_before"):
        lib.decompose("survey", (0.0, 0.0), now=0.0, params={"not_before": -1})
