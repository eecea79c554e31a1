"""The one implementation of a re-offer's axes and heading masks (tasks and protocol share it)."""

from __future__ import annotations

import math

import numpy as np

from collabtask.costs import Axis, CostFunction
from collabtask.tasks import GridSpec, mask_headings, reoffer_axes


def test_reoffer_axes_cut_the_time_axis_to_the_window_and_keep_the_others() -> None:
    grid = GridSpec()
    heading = Axis("heading", 0.0, 90.0, 4)
    axes = (Axis.time(0.0, 100.0, grid.time_step), heading)
    narrow = reoffer_axes(axes, 50.0, 50.0 + 2 * grid.time_step, 0.0, grid)
    assert narrow is not None and narrow[1] == heading
    t = narrow[0]
    assert t.name == "time" and t.count >= 5
    assert math.isclose(t.values()[0], 50.0) and math.isclose(
        t.values()[-1], 50.0 + 2 * grid.time_step
    )
    point = reoffer_axes(axes, 40.0, 40.0, 0.0, grid)
    assert point is not None and point[0] == Axis("time", 40.0, 1.0, 1)
    wide = reoffer_axes(axes, 0.0, math.inf, 0.0, grid)
    assert wide is not None
    assert wide[0].values()[0] >= grid.lead_time - 1e-9
    assert wide[0].values()[-1] <= wide[0].values()[0] + grid.time_horizon + 1e-9


def test_reoffer_axes_refuse_a_window_already_past() -> None:
    grid = GridSpec()
    axes = (Axis.time(0.0, 100.0, grid.time_step),)
    assert reoffer_axes(axes, 0.0, 10.0, 30.0, grid) is None


def test_mask_headings_makes_only_the_headings_too_close_to_a_sibling_infeasible() -> None:
    headings = Axis("heading", 0.0, 90.0, 4)  # 0, 90, 180, 270
    cf = CostFunction((headings,), np.array([1.0, 2.0, 3.0, 4.0]))
    masked = mask_headings(cf, [(350.0, 45.0)])  # 0 is 10 degrees from 350
    assert list(masked.values) == [math.inf, 2.0, 3.0, 4.0]
    assert mask_headings(cf, []).values.tolist() == cf.values.tolist()
    times = CostFunction((Axis("time", 0.0, 1.0, 2),), np.array([1.0, 2.0]))
    assert mask_headings(times, [(0.0, 90.0)]) is times
