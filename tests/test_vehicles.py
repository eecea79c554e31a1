"""Vehicle cost estimators: kinds, kinematics, consumables, pending tasks, preferences."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from collabtask.costs import Axis, CostFunction
from collabtask.tasks import Bidder, Commitment, ExecutableTask
from collabtask.vehicles import (
    ESTIMATORS,
    PAPER_TARGET,
    Preferences,
    VehicleBidder,
    VehicleKind,
    VehicleKindError,
    VehicleState,
    load_vehicle_kinds,
    paper_task,
    paper_vehicles,
    vehicle_kind,
)

KINDS = load_vehicle_kinds()
SCALE = {"ucav": 4000.0, "fixed-wing": 1500.0, "rotorcraft": 1000.0, "ground": 500.0}


def _bidder(
    kind: VehicleKind, state: VehicleState, prefs: Preferences | None = None
) -> VehicleBidder:
    return VehicleBidder(kind, lambda: state, preferences=prefs)


def _task(
    location: tuple[float, float],
    axes: tuple[Axis, ...],
    *,
    kind: str = "verify",
    capabilities: frozenset[str] = frozenset({"sensor"}),
    consumes: dict[str, float] | None = None,
    priority: int = 0,
    duration: float = 0.0,
) -> ExecutableTask:
    return ExecutableTask(
        kind=kind,
        location=location,
        axes=axes,
        capabilities=capabilities,
        consumes=consumes or {},
        priority=priority,
        duration=duration,
    )


@st.composite
def scenarios(draw: st.DrawFn) -> tuple[VehicleKind, VehicleState, ExecutableTask, float]:
    """A random vehicle of a random kind, a random target within its reach, a grid."""
    kind = KINDS[draw(st.sampled_from(sorted(KINDS)))]
    scale = SCALE[kind.name]
    now = draw(st.floats(0.0, 50.0))
    x = draw(st.floats(-scale, scale))
    y = draw(st.floats(-scale, scale))
    heading = draw(st.floats(0.0, 359.9))
    state = VehicleState.full(kind, x, y, heading, time=now)
    tx = draw(st.floats(-scale, scale))
    ty = draw(st.floats(-scale, scale))
    step = draw(st.sampled_from([1.0, 2.5, 5.0, 10.0]))
    horizon = 4.0 * scale / kind.max_speed
    t_axis = Axis("time", now, step, max(2, math.ceil(horizon / step)))
    h_axis = Axis.heading(draw(st.sampled_from([30.0, 45.0, 60.0, 90.0])))
    return kind, state, _task((tx, ty), (t_axis, h_axis)), now


def _first_feasible_time(cf: CostFunction) -> float:
    t = cf.axis("time").values()
    ok = cf.feasible_mask().any(axis=cf.axis_index("heading"))
    return float(t[ok][0]) if ok.any() else math.inf


def test_vehicle_bidder_satisfies_the_bidder_protocol() -> None:
    bidder: Bidder = _bidder(KINDS["ucav"], paper_vehicles()["doug2"])
    assert bidder.cost(paper_task(), now=0.0, commitments=[]) is not None


def test_packaged_kinds_cover_the_three_families_and_the_ucav() -> None:
    assert {"fixed-wing", "rotorcraft", "ground", "ucav"} <= set(KINDS)
    assert {k.estimator for k in KINDS.values()} == set(ESTIMATORS)
    assert vehicle_kind("ucav").min_turn_radius > 0
    assert KINDS["ground"].max_speed < KINDS["rotorcraft"].max_speed < KINDS["fixed-wing"].max_speed


@settings(max_examples=80, deadline=None)
@given(scenarios())
def test_no_point_before_earliest_arrival_is_feasible(
    sc: tuple[VehicleKind, VehicleState, ExecutableTask, float],
) -> None:
    kind, state, task, now = sc
    bidder = _bidder(kind, state)
    cf = bidder.cost(task, now=now, commitments=[])
    assert cf is not None
    headings = task.axes[1].values()
    earliest = bidder.earliest_arrival(task, headings, now=now)
    times = task.axes[0].values()
    before = times[:, None] < earliest[None, :] - 1e-6
    assert np.isinf(cf.values[before]).all()
    # With a full tank every sample at or after the earliest arrival is feasible.
    assert np.isfinite(cf.values[~before]).all()


@settings(max_examples=80, deadline=None)
@given(scenarios())
def test_earliest_arrival_never_beats_straight_line_at_max_speed(
    sc: tuple[VehicleKind, VehicleState, ExecutableTask, float],
) -> None:
    kind, state, task, now = sc
    earliest = _bidder(kind, state).earliest_arrival(task, np.arange(0, 360, 15.0), now=now)
    dist = math.hypot(task.location[0] - state.x, task.location[1] - state.y)
    assert (earliest >= now + dist / kind.max_speed - 1e-9).all()


@settings(max_examples=80, deadline=None)
@given(scenarios())
def test_cost_never_falls_with_delay_past_earliest_arrival(
    sc: tuple[VehicleKind, VehicleState, ExecutableTask, float],
) -> None:
    kind, state, task, now = sc
    cf = _bidder(kind, state).cost(task, now=now, commitments=[])
    assert cf is not None
    v = cf.values
    both = np.isfinite(v[1:]) & np.isfinite(v[:-1])
    rise = v[1:][both] - v[:-1][both]
    assert both.any()
    # Delay must cost something (waiting weight > 0): strictly rising.
    assert (rise > 0).all()


@settings(max_examples=60, deadline=None)
@given(scenarios(), st.floats(0.0, 1.0))
def test_too_little_fuel_leaves_no_feasible_point(
    sc: tuple[VehicleKind, VehicleState, ExecutableTask, float], frac: float
) -> None:
    kind, state, task, now = sc
    low = VehicleState(
        state.x, state.y, state.heading, kind.fuel_reserve * frac, state.payload, state.time
    )
    cf = _bidder(kind, low).cost(task, now=now, commitments=[])
    assert cf is not None
    assert not cf.feasible()


@settings(max_examples=60, deadline=None)
@given(scenarios(), st.floats(0.0, 0.99))
def test_too_little_payload_leaves_no_feasible_point(
    sc: tuple[VehicleKind, VehicleState, ExecutableTask, float], frac: float
) -> None:
    kind, state, task, now = sc
    item, amount = next(iter(kind.payload.items()))
    needy = _task(
        task.location, task.axes, kind="act", capabilities=frozenset(), consumes={item: amount}
    )
    ok = _bidder(kind, state).cost(needy, now=now, commitments=[])
    short = VehicleState(
        state.x, state.y, state.heading, state.fuel, {item: amount * frac}, state.time
    )
    cf = _bidder(kind, short).cost(needy, now=now, commitments=[])
    assert ok is not None and cf is not None
    assert ok.feasible()
    assert not cf.feasible()


@settings(max_examples=60, deadline=None)
@given(
    scenarios(),
    st.floats(0.0, 30.0),
    st.floats(0.0, 20.0),
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.0),
)
def test_pending_task_raises_earliest_feasible_time(
    sc: tuple[VehicleKind, VehicleState, ExecutableTask, float],
    slack: float,
    duration: float,
    fx: float,
    fy: float,
) -> None:
    kind, state, task, now = sc
    bidder = _bidder(kind, state)
    scale = SCALE[kind.name]
    where = (state.x + (fx - 0.5) * scale, state.y + (fy - 0.5) * scale)
    pending_task = _task(where, task.axes, priority=5, duration=duration)
    reach = float(bidder.earliest_arrival(pending_task, [90.0], now=now)[0])
    pending = Commitment("p1", pending_task, {"time": reach + slack, "heading": 90.0})
    free = bidder.cost(task, now=now, commitments=[])
    busy = bidder.cost(task, now=now, commitments=[pending])
    assert free is not None and busy is not None
    t_busy = _first_feasible_time(busy)
    assert t_busy >= reach + slack + duration - 1e-9
    assert t_busy >= _first_feasible_time(free)
    # Nothing is feasible while the vehicle is still busy.
    times = busy.axis("time").values()
    assert np.isinf(busy.values[times < reach + slack + duration - 1e-9]).all()


def test_lower_priority_pending_task_can_be_displaced_for_a_penalty() -> None:
    kind = KINDS["ucav"]
    state = paper_vehicles()["doug2"]
    bidder = _bidder(kind, state, Preferences(displacement_penalty=250.0))
    far = _task((20000.0, 20000.0), paper_task().axes, priority=1, duration=60.0)
    pending = Commitment("low", far, {"time": 90.0, "heading": 45.0})
    urgent = _task(PAPER_TARGET, paper_task().axes, priority=5)
    free = bidder.cost(urgent, now=0.0, commitments=[])
    busy = bidder.cost(urgent, now=0.0, commitments=[pending])
    assert free is not None and busy is not None
    # Keeping the pending task it could never make the grid; displacing it costs the penalty.
    assert busy.values[np.isfinite(free.values)] == pytest.approx(
        free.values[np.isfinite(free.values)] + 250.0
    )
    assert bidder.displaced(urgent, {"time": 25.0, "heading": 45.0}, commitments=[pending]) == [
        "low"
    ]
    # A pending task of equal or higher priority is never displaced.
    important = Commitment(
        "high", _task(far.location, far.axes, priority=5, duration=60.0), {"time": 90.0}
    )
    blocked = bidder.cost(urgent, now=0.0, commitments=[important])
    assert blocked is not None and not blocked.feasible()
    assert bidder.displaced(urgent, {"time": 25.0, "heading": 45.0}, commitments=[important]) == []


def test_nothing_is_displaced_when_the_vehicle_fits_it_in_afterwards() -> None:
    kind = KINDS["ucav"]
    bidder = _bidder(kind, paper_vehicles()["doug2"])
    soon = _task((3000.0, 1500.0), paper_task().axes, priority=0)
    pending = Commitment("early", soon, {"time": 15.0, "heading": 0.0})
    urgent = _task(PAPER_TARGET, paper_task().axes, priority=5)
    assert bidder.displaced(urgent, {"time": 60.0, "heading": 90.0}, commitments=[pending]) == []


def test_no_capability_means_no_bid() -> None:
    bidder = _bidder(KINDS["rotorcraft"], VehicleState.full(KINDS["rotorcraft"], 0, 0, 0))
    task = _task((100.0, 0.0), paper_task().axes, capabilities=frozenset({"payload"}))
    assert bidder.cost(task, now=0.0, commitments=[]) is None
    assert bidder.displaced(task, {"time": 10.0, "heading": 0.0}, commitments=[]) == []


def test_ground_vehicle_prices_the_heading_it_crosses_on() -> None:
    # It drives through a run-in on the awarded heading (soak, ground teams: crossing on
    # its bearing, whatever the award, broke the three-phase corridors on 241 of 300
    # missions).  Straight through, on its bearing to the target, is cheapest.
    kind = KINDS["ground"]
    assert kind.approach_distance > 0
    bidder = _bidder(kind, VehicleState.full(kind, 0.0, 0.0, 30.0))
    task = _task((400.0, -300.0), (Axis.time(0, 200, 5), Axis.heading(45)))
    cf = bidder.cost(task, now=0.0, commitments=[])
    assert cf is not None and cf.feasible()
    cheapest = cf.values.min(axis=0)  # per heading
    bearing = math.degrees(math.atan2(-300.0, 400.0)) % 360.0  # 323 degrees
    assert int(np.argmin(cheapest)) == round(bearing / 45) % 8  # 315: the nearest heading
    reverse = round(((bearing + 180.0) % 360.0) / 45) % 8
    assert cheapest[reverse] > cheapest.min()  # a reversal costs a detour and two turns
    # A kind with no run-in cannot keep a heading: every heading costs the same.
    flat = kind.replace(approach_distance=0.0)
    cf0 = _bidder(flat, VehicleState.full(flat, 0.0, 0.0, 30.0)).cost(task, now=0.0, commitments=[])
    assert cf0 is not None and (cf0.values == cf0.values[:, :1]).all()


def test_fixed_wing_prefers_headings_it_is_already_flying() -> None:
    # Paper Figure 5: doug2, lower left, is cheapest approaching at 45 degrees.
    bidder = _bidder(KINDS["ucav"], paper_vehicles()["doug2"])
    cf = bidder.cost(paper_task(), now=0.0, commitments=[])
    assert cf is not None
    per_heading = cf.min_over("time")
    assert per_heading.argmin() == {"heading": 45.0}


def test_paper_example_costs_and_earliest_arrivals() -> None:
    # Paper Section 4: doug4 at t=15 heading 180, doug2 t=20 heading 45 (cost 40,
    # rising to 50 at t=25), doug3 t=25 heading 270.
    task = paper_task()
    kind = KINDS["ucav"]
    vehicles = paper_vehicles()
    e = {
        v: _bidder(kind, s).earliest_arrival(task, [h], now=0.0)[0]
        for v, s, h in (
            ("doug2", vehicles["doug2"], 45.0),
            ("doug3", vehicles["doug3"], 270.0),
            ("doug4", vehicles["doug4"], 180.0),
        )
    }
    assert 15.0 < e["doug2"] <= 20.0
    assert 20.0 < e["doug3"] <= 25.0
    assert 10.0 < e["doug4"] <= 15.0
    cf = _bidder(kind, vehicles["doug2"]).cost(task, now=0.0, commitments=[])
    assert cf is not None
    assert cf.interpolate({"time": 20.0, "heading": 45.0}) == pytest.approx(40.0, abs=2.0)
    assert cf.interpolate({"time": 25.0, "heading": 45.0}) == pytest.approx(50.0, abs=2.0)


def test_preferences_change_the_next_bid() -> None:
    kind = KINDS["ucav"]
    bidder = _bidder(kind, paper_vehicles()["doug2"])
    task = paper_task()
    base = bidder.cost(task, now=0.0, commitments=[])
    bidder.update_preferences(forbidden_headings=((40.0, 50.0),), forbidden_times=((30.0, 40.0),))
    masked = bidder.cost(task, now=0.0, commitments=[])
    assert base is not None and masked is not None
    assert not masked.slice("heading", 45.0).feasible()
    assert np.isinf(masked.slice("time", 35.0).values).all()
    assert masked.slice("heading", 90.0).feasible()
    bidder.preferences = Preferences(kind_multiplier={"VerifyTarget": 2.0})
    doubled = bidder.cost(task, now=0.0, commitments=[])
    assert doubled == base.scale(2.0)
    with pytest.raises(ValueError, match="wait_weight"):
        bidder.update_preferences(wait_weight=-1.0)


def test_cost_follows_the_task_axis_order_and_extra_axes() -> None:
    kind = KINDS["ucav"]
    bidder = _bidder(kind, paper_vehicles()["doug2"])
    t, h = Axis.time(0, 100, 5), Axis.heading(45)
    extra = Axis("altitude", 100.0, 50.0, 3)
    th = bidder.cost(_task(PAPER_TARGET, (t, h)), now=0.0, commitments=[])
    ht = bidder.cost(_task(PAPER_TARGET, (h, extra, t)), now=0.0, commitments=[])
    assert th is not None and ht is not None
    assert ht.shape == (8, 3, 21)
    assert np.array_equal(ht.values[:, 1, :], th.values.T)
    only_time = bidder.cost(_task(PAPER_TARGET, (t,)), now=0.0, commitments=[])
    assert only_time is not None and only_time.axis_names == ("time",)
    assert _first_feasible_time(th) >= float(
        only_time.axis("time").values()[np.isfinite(only_time.values)][0]
    )


def test_kind_file_errors_name_the_file_and_the_field(tmp_path: Path) -> None:
    bad = tmp_path / "kinds.toml"
    bad.write_text('[[kind]]\nname = "x"\nestimator = "ground"\nmax_speed = "fast"\n')
    with pytest.raises(VehicleKindError, match=r"kinds\.toml.*max_speed"):
        load_vehicle_kinds(bad)
    bad.write_text('[[kind]]\nname = "x"\nestimator = "hovercraft"\nmax_speed = 3\n')
    with pytest.raises(VehicleKindError, match="unknown estimator 'hovercraft'"):
        load_vehicle_kinds(bad)
    bad.write_text('[[kind]]\nname = "x"\nestimator = "ground"\nmax_speed = -3\n')
    with pytest.raises(VehicleKindError, match="max_speed must be"):
        load_vehicle_kinds(bad)
    bad.write_text("[[kind]\n")
    with pytest.raises(VehicleKindError, match="invalid TOML"):
        load_vehicle_kinds(bad)
    with pytest.raises(VehicleKindError, match="cannot read"):
        load_vehicle_kinds(tmp_path / "missing.toml")
    with pytest.raises(KeyError, match="unknown vehicle kind"):
        vehicle_kind("zeppelin")


def test_kind_replace_validates_overrides() -> None:
    ucav = vehicle_kind("ucav")
    slow = ucav.replace(max_speed=100.0, capabilities={"sensor"})
    assert slow.max_speed == 100.0 and slow.capabilities == frozenset({"sensor"})
    assert slow.min_turn_radius == ucav.min_turn_radius
    with pytest.raises(VehicleKindError, match="min_speed"):
        ucav.replace(max_speed=50.0)  # below its min_speed of 80
    with pytest.raises(VehicleKindError, match="unknown fields"):
        ucav.replace(colour="grey")
