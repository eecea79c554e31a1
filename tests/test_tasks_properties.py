"""Property tests: decomposition grids and re-offer windows for arbitrary inputs."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from collabtask.tasks import (
    DistinctVehicles,
    GridSpec,
    HeadingSeparation,
    TaskLibrary,
    TimeOffset,
    reoffer_constraints,
)

LIB = TaskLibrary.default()
TARGET = (31.8, 27.9)

grids = st.builds(
    GridSpec,
    time_horizon=st.floats(0.0, 600.0),
    time_step=st.sampled_from([0.5, 1.0, 2.0, 2.5, 5.0, 10.0, 30.0]),
    heading_step=st.sampled_from([15.0, 30.0, 45.0, 60.0, 90.0, 120.0, 180.0, 360.0]),
    lead_time=st.floats(0.0, 120.0),
)
nows = st.floats(-1e4, 1e6, allow_nan=False)


@settings(max_examples=150, deadline=None)
@given(name=st.sampled_from(LIB.names), now=nows, grid=grids)
def test_time_axis_starts_on_the_lattice_after_now_and_covers_the_horizon(
    name: str, now: float, grid: GridSpec
) -> None:
    d = LIB.decompose(name, TARGET, now=now, grid=grid)
    template = LIB.template(name)
    horizon = max(grid.time_horizon, template.horizon or 0.0)
    origin = now + grid.lead_time
    for task in d.tasks:
        time = task.axes[0]
        assert time.name == "time" and not time.periodic
        assert time.step == grid.time_step
        # decompose tolerates 1e-9 of a step when rounding up (so 15.0 stays 15.0).
        tol = 1e-9 * grid.time_step + 1e-12 * abs(origin)
        assert origin - tol <= time.start < origin + grid.time_step + tol
        k = time.start / grid.time_step
        assert abs(k - round(k)) < 1e-6
        assert time.stop - time.start >= horizon - 1e-6
        assert time.stop - time.start < horizon + grid.time_step + 1e-6
    # Every task of one solicitation is sampled on the same instants.
    assert len({t.axes[0] for t in d.tasks}) == 1


@settings(max_examples=100, deadline=None)
@given(name=st.sampled_from(LIB.names), grid=grids)
def test_heading_axis_exactly_when_the_kind_takes_headings(name: str, grid: GridSpec) -> None:
    d = LIB.decompose(name, TARGET, now=0.0, grid=grid)
    for task in d.tasks:
        kind = LIB.kind(task.kind)
        assert tuple(a.name for a in task.axes) == kind.axes
        for axis in task.axes[1:]:
            assert axis.periodic and axis.start == 0.0
            assert math.isclose(axis.step * axis.count, 360.0)
            assert axis.step == grid.heading_step


@settings(max_examples=100, deadline=None)
@given(name=st.sampled_from(LIB.names), now=nows)
def test_constraints_refer_to_tasks_of_the_decomposition(name: str, now: float) -> None:
    d = LIB.decompose(name, TARGET, now=now)
    n = len(d.tasks)
    assert n == len(LIB.template(name).roles)
    for c in d.constraints:
        if isinstance(c, TimeOffset | HeadingSeparation):
            assert 0 <= c.first < n and 0 <= c.second < n and c.first != c.second
        elif isinstance(c, DistinctVehicles):
            assert all(0 <= i < n for i in c.tasks)
        else:
            assert 0 <= c.task < n and c.lo <= c.hi


@settings(max_examples=200, deadline=None)
@given(
    t_verify=st.floats(0.0, 1000.0),
    gap=st.floats(-20.0, 20.0),
    t_try=st.floats(-100.0, 1100.0),
)
def test_reoffer_window_is_exactly_the_times_consistent_with_fixed_siblings(
    t_verify: float, gap: float, t_try: float
) -> None:
    """A time is inside the re-offer window iff every offset with a fixed sibling holds."""
    constraints = LIB.decompose("three-phase", TARGET, now=0.0).constraints
    t_assess = t_verify + 10.0 + gap
    assigned = {0: {"time": t_verify}, 2: {"time": t_assess}}
    lo, hi, _ = reoffer_constraints(constraints, assigned, 1)
    times = {0: t_verify, 1: t_try, 2: t_assess}
    ok = all(
        c.lo - 1e-9 <= times[c.second] - times[c.first] <= c.hi + 1e-9
        for c in constraints
        if isinstance(c, TimeOffset)
    )
    inside = lo - 1e-9 <= t_try <= hi + 1e-9
    strictly_outside = t_try < lo - 1e-6 or t_try > hi + 1e-6
    assert not (inside and not ok)
    assert not (strictly_outside and ok)
