"""The coupling checker on hand-made plans of the three-phase mission."""

from __future__ import annotations

import pytest

from collabtask.tasks import (
    DistinctVehicles,
    HeadingSeparation,
    Placement,
    TaskLibrary,
    TimeOffset,
    TimeWindow,
    coupling_violations,
    heading_gap,
)

DEC = TaskLibrary.default().decompose("three-phase", (0.0, 0.0), now=0.0)
NAMES = [t.name for t in DEC.tasks]


def _plan(*rows: tuple[str, float, float]) -> dict[int, Placement]:
    return {i: Placement(v, {"time": t, "heading": h}) for i, (v, t, h) in enumerate(rows)}


def _check(*rows: tuple[str, float, float]) -> list[str]:
    return [v.detail for v in coupling_violations(DEC.constraints, _plan(*rows), names=NAMES)]


def test_the_papers_plan_keeps_the_coupling() -> None:
    # Section 4's solution: crossings 5 s apart on headings 180, 45 and 270.
    assert _check(("doug4", 15.0, 180.0), ("doug2", 20.0, 45.0), ("doug3", 25.0, 270.0)) == []


def test_the_template_decomposes_into_what_the_checks_name() -> None:
    assert NAMES == ["verify", "act", "assess"]
    assert DEC.constraints == (
        TimeOffset(0, 1, 4.0, 6.0),
        TimeOffset(1, 2, 4.0, 6.0),
        HeadingSeparation(0, 1, 90.0),
        HeadingSeparation(0, 2, 90.0),
        HeadingSeparation(1, 2, 90.0),
        DistinctVehicles((0, 1, 2)),
    )


def test_assess_before_act_breaks_the_second_offset() -> None:
    found = coupling_violations(
        DEC.constraints,
        _plan(("a", 15.0, 180.0), ("b", 20.0, 45.0), ("c", 12.0, 270.0)),
        names=NAMES,
    )
    assert [(v.constraint, v.tasks, v.by, v.kind) for v in found] == [(1, (1, 2), 12.0, "offset")]
    assert found[0].detail == "offset act->assess: -8 s (wanted 4..6)"


def test_equal_seconds_break_both_offsets() -> None:
    assert _check(("a", 20.0, 180.0), ("b", 20.0, 45.0), ("c", 20.0, 270.0)) == [
        "offset verify->act: 0 s (wanted 4..6)",
        "offset act->assess: 0 s (wanted 4..6)",
    ]


def test_a_late_act_is_measured_in_seconds_outside_the_window() -> None:
    found = coupling_violations(
        DEC.constraints, _plan(("a", 15.0, 180.0), ("b", 26.0, 45.0), ("c", 31.0, 270.0))
    )
    assert [(v.detail, v.by) for v in found] == [("offset 0->1: 11 s (wanted 4..6)", 5.0)]


def test_same_heading_breaks_the_separation() -> None:
    found = coupling_violations(
        DEC.constraints,
        _plan(("a", 15.0, 45.0), ("b", 20.0, 45.0), ("c", 25.0, 270.0)),
        names=NAMES,
    )
    assert [(v.constraint, v.by, v.detail) for v in found] == [
        (2, 90.0, "headings verify/act: 45 and 45 are 0 deg apart (wanted >= 90)")
    ]


def test_headings_are_judged_on_the_circle() -> None:
    assert heading_gap(350.0, 10.0) == pytest.approx(20.0)
    assert heading_gap(0.0, 180.0) == 180.0
    # 315 and 45 are 90 apart across north: allowed; 300 and 30 are 90 apart too.
    assert _check(("a", 15.0, 315.0), ("b", 20.0, 45.0), ("c", 25.0, 135.0)) == []
    assert _check(("a", 15.0, 350.0), ("b", 20.0, 80.0), ("c", 25.0, 170.0)) == []
    assert _check(("a", 15.0, 350.0), ("b", 20.0, 79.0), ("c", 25.0, 170.0)) == [
        "headings verify/act: 350 and 79 are 89 deg apart (wanted >= 90)"
    ]


def test_one_vehicle_with_two_roles_breaks_distinct() -> None:
    found = coupling_violations(
        DEC.constraints,
        _plan(("v1", 15.0, 180.0), ("v2", 20.0, 45.0), ("v1", 25.0, 270.0)),
        names=NAMES,
    )
    assert [(v.constraint, v.tasks, v.by, v.detail) for v in found] == [
        (5, (0, 2), 1.0, "distinct: v1 has verify and assess")
    ]


def test_a_partial_plan_is_judged_on_what_it_states() -> None:
    # The assess was never performed: only verify->act and their headings count.
    plan = _plan(("a", 15.0, 180.0), ("b", 28.0, 170.0))
    assert [v.detail for v in coupling_violations(DEC.constraints, plan, names=NAMES)] == [
        "offset verify->act: 13 s (wanted 4..6)",
        "headings verify/act: 180 and 170 are 10 deg apart (wanted >= 90)",
    ]
    no_heading = {0: Placement("a", {"time": 15.0}), 1: Placement("b", {"time": 20.0})}
    assert coupling_violations(DEC.constraints, no_heading) == []


def test_time_windows_are_absolute() -> None:
    window = (TimeWindow(0, 10.0, 40.0),)
    assert coupling_violations(window, {0: Placement("a", {"time": 40.0})}) == []
    found = coupling_violations(window, {0: Placement("a", {"time": 52.5})}, names=["verify"])
    assert [(v.by, v.detail) for v in found] == [(12.5, "window verify: at 52.5 s (wanted 10..40)")]


def test_the_tolerance_absorbs_float_noise_only() -> None:
    plan = _plan(("a", 15.0, 180.0), ("b", 21.0 + 1e-9, 45.0), ("c", 26.0, 270.0))
    assert coupling_violations(DEC.constraints, plan) == []
    plan = _plan(("a", 15.0, 180.0), ("b", 21.01, 45.0), ("c", 26.0, 270.0))
    assert len(coupling_violations(DEC.constraints, plan)) == 1
