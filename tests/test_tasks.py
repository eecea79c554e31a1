"""The shipped task library, decomposition and re-offer constraints."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import pytest

from collabtask.costs import Axis
from collabtask.tasks import (
    Constraint,
    Decomposition,
    DistinctVehicles,
    GridSpec,
    HeadingSeparation,
    TaskLanguageError,
    TaskLibrary,
    TimeOffset,
    TimeWindow,
    reoffer_constraints,
)

TARGET = (31.8, 27.9)  # the paper's Figure 3 target


def _heading_distance(a: float, b: float) -> float:
    d = abs(a - b) % 360.0
    return min(d, 360.0 - d)


def _satisfied(
    constraints: Sequence[Constraint],
    values: Sequence[Mapping[str, float]],
    vehicles: Sequence[str],
) -> bool:
    """An independent reading of the constraint semantics, for checking decompositions."""
    for c in constraints:
        if isinstance(c, TimeOffset):
            gap = values[c.second]["time"] - values[c.first]["time"]
            if not c.lo <= gap <= c.hi:
                return False
        elif isinstance(c, HeadingSeparation):
            if (
                _heading_distance(values[c.first]["heading"], values[c.second]["heading"])
                < c.min_deg
            ):
                return False
        elif isinstance(c, DistinctVehicles):
            if len({vehicles[i] for i in c.tasks}) != len(c.tasks):
                return False
        elif not c.lo <= values[c.task]["time"] <= c.hi:
            return False
    return True


# -- the shipped library ---------------------------------------------------


def test_default_library_ships_the_required_kinds_and_templates() -> None:
    lib = TaskLibrary.default()
    for kind in ("verify", "act", "assess", "inspect", "relay-leg", "survey", "goto"):
        assert kind in lib.kinds
    for template in ("three-phase", "wildfire-hotspot", "multi-angle-inspection", "relay"):
        assert template in lib.templates
    assert all(lib.kinds[n].description for n in lib.kinds)
    assert all(lib.templates[n].description for n in lib.templates)


def test_default_library_is_loaded_once() -> None:
    assert TaskLibrary.default() is TaskLibrary.default()


def test_library_mappings_are_read_only() -> None:
    lib = TaskLibrary.default()
    with pytest.raises(TypeError):
        lib.kinds["x"] = lib.kind("verify")  # type: ignore[index]
    with pytest.raises(TypeError):
        lib.templates["x"] = lib.template("relay")  # type: ignore[index]


def test_act_consumes_payload_and_drop_consumes_retardant() -> None:
    lib = TaskLibrary.default()
    assert dict(lib.kind("act").consumes) == {"payload": 1.0}
    assert dict(lib.kind("drop-retardant").consumes) == {"retardant": 1.0}
    assert "retardant" in lib.kind("drop-retardant").capabilities


def test_survey_and_goto_need_no_capability_and_take_no_heading() -> None:
    lib = TaskLibrary.default()
    for name in ("survey", "goto"):
        assert lib.kind(name).capabilities == frozenset()
        assert lib.kind(name).axes == ("time",)


def test_contains_is_true_for_templates_and_kinds_only() -> None:
    lib = TaskLibrary.default()
    assert "three-phase" in lib
    assert "verify" in lib
    assert "bogus" not in lib
    assert set(lib.names) == set(lib.templates) | set(lib.kinds)
    assert list(lib) == list(lib.names)


def test_unknown_names_raise_task_language_error_listing_known_ones() -> None:
    lib = TaskLibrary.default()
    with pytest.raises(TaskLanguageError, match=r'unknown task "bogus".*three-phase'):
        lib.template("bogus")
    with pytest.raises(TaskLanguageError, match=r'unknown task kind "bogus".*verify'):
        lib.kind("bogus")
    with pytest.raises(TaskLanguageError, match='unknown task "bogus"'):
        lib.decompose("bogus", TARGET, now=0.0)


def test_sources_name_the_shipped_files() -> None:
    lib = TaskLibrary.default()
    assert {Path(s).name for s in lib.sources} == {"kinds.toml", "templates.toml"}
    assert Path(lib.template("three-phase").source).name == "templates.toml"
    assert Path(lib.template("verify").source).name == "kinds.toml"


# -- decomposition -----------------------------------------------------------


def test_three_phase_decomposes_into_three_tasks_on_the_papers_grid() -> None:
    d = TaskLibrary.default().decompose("three-phase", TARGET, now=0.0)
    assert isinstance(d, Decomposition)
    assert d.template == "three-phase"
    assert [t.name for t in d.tasks] == ["verify", "act", "assess"]
    assert [t.kind for t in d.tasks] == ["verify", "act", "assess"]
    for task in d.tasks:
        assert task.location == TARGET
        time, heading = task.axes
        assert time == Axis("time", 0.0, 5.0, 21)
        assert heading == Axis("heading", 0.0, 45.0, 8, periodic=True)
        assert math.prod(a.count for a in task.axes) == 21 * 8  # the paper's 336-byte bid
    assert d.tasks[1].consumes == {"payload": 1.0}
    assert d.tasks[0].capabilities == frozenset({"sensor"})
    assert d.constraints == (
        TimeOffset(0, 1, 4.0, 6.0),
        TimeOffset(1, 2, 4.0, 6.0),
        HeadingSeparation(0, 1, 90.0),
        HeadingSeparation(0, 2, 90.0),
        HeadingSeparation(1, 2, 90.0),
        DistinctVehicles((0, 1, 2)),
    )
    assert d.index("assess") == 2


def test_three_phase_accepts_the_papers_solution_and_rejects_near_misses() -> None:
    d = TaskLibrary.default().decompose("three-phase", TARGET, now=0.0)
    paper = [{"time": 15.0, "heading": 180.0}, {"time": 20.0, "heading": 45.0},
             {"time": 25.0, "heading": 270.0}]  # fmt: skip
    assert _satisfied(d.constraints, paper, ["doug4", "doug2", "doug3"])
    assert not _satisfied(d.constraints, paper, ["doug4", "doug4", "doug3"])
    too_close = [dict(v) for v in paper]
    too_close[2]["heading"] = 135.0  # only 45 degrees from the verifier's 180
    assert not _satisfied(d.constraints, too_close, ["a", "b", "c"])
    too_late = [dict(v) for v in paper]
    too_late[2]["time"] = 30.0
    assert not _satisfied(d.constraints, too_late, ["a", "b", "c"])


def test_wildfire_hotspot_has_the_three_phase_structure_with_civilian_roles() -> None:
    lib = TaskLibrary.default()
    fire = lib.decompose("wildfire-hotspot", TARGET, now=0.0)
    strike = lib.decompose("three-phase", TARGET, now=0.0)
    assert [t.name for t in fire.tasks] == ["verify", "drop", "assess"]
    assert fire.tasks[1].consumes == {"retardant": 1.0}
    assert fire.constraints == strike.constraints


def test_multi_angle_inspection_is_four_simultaneous_views_90_degrees_apart() -> None:
    d = TaskLibrary.default().decompose("multi-angle-inspection", TARGET, now=0.0)
    assert len(d.tasks) == 4
    offsets = [c for c in d.constraints if isinstance(c, TimeOffset)]
    separations = [c for c in d.constraints if isinstance(c, HeadingSeparation)]
    assert {(c.first, c.second) for c in offsets} == {
        (a, b) for a in range(4) for b in range(a + 1, 4)
    }
    assert all((c.lo, c.hi) == (-2.0, 2.0) for c in offsets)
    assert len(separations) == 6 and all(c.min_deg == 90.0 for c in separations)
    assert DistinctVehicles((0, 1, 2, 3)) in d.constraints
    views = [{"time": 30.0, "heading": h} for h in (45.0, 135.0, 225.0, 315.0)]
    assert _satisfied(d.constraints, views, ["a", "b", "c", "d"])


def test_relay_is_two_legs_20_to_60_seconds_apart() -> None:
    d = TaskLibrary.default().decompose("relay", TARGET, now=0.0)
    assert [t.name for t in d.tasks] == ["first-leg", "second-leg"]
    assert d.constraints == (TimeOffset(0, 1, 20.0, 60.0), DistinctVehicles((0, 1)))


def test_a_kind_decomposes_as_a_single_task_without_constraints() -> None:
    d = TaskLibrary.default().decompose("goto", (5.0, -3.0), now=0.0)
    (task,) = d.tasks
    assert (task.kind, task.name, task.location) == ("goto", "goto", (5.0, -3.0))
    assert [a.name for a in task.axes] == ["time"]
    assert d.constraints == ()


def test_time_axis_is_absolute_and_rounded_up_onto_the_step_lattice() -> None:
    lib = TaskLibrary.default()
    time = lib.decompose("verify", TARGET, now=1003.2).tasks[0].axes[0]
    assert (time.start, time.step, time.count) == (1005.0, 5.0, 21)
    exact = lib.decompose("verify", TARGET, now=1015.0).tasks[0].axes[0]
    assert exact.start == 1015.0
    lead = lib.decompose("verify", TARGET, now=10.0, grid=GridSpec(lead_time=7.0))
    assert lead.tasks[0].axes[0].start == 20.0


def test_custom_grid_sets_step_horizon_and_heading_samples() -> None:
    grid = GridSpec(time_horizon=60.0, time_step=2.0, heading_step=30.0)
    task = TaskLibrary.default().decompose("inspect", TARGET, now=0.0, grid=grid).tasks[0]
    time, heading = task.axes
    assert (time.start, time.step, time.count, time.stop) == (0.0, 2.0, 31, 60.0)
    assert (heading.step, heading.count, heading.periodic) == (30.0, 12, True)


def test_horizon_not_a_multiple_of_the_step_is_rounded_up_to_cover_it() -> None:
    grid = GridSpec(time_horizon=52.0, time_step=5.0)
    time = TaskLibrary.default().decompose("goto", TARGET, now=0.0, grid=grid).tasks[0].axes[0]
    assert time.stop == 55.0


def test_template_horizon_longer_than_the_grid_extends_the_time_axis(tmp_path: Path) -> None:
    (tmp_path / "long.toml").write_text(
        """
[templates.long-relay]
horizon = 150
roles = [{ name = "a", kind = "relay-leg" }, { name = "b", kind = "relay-leg" }]
coupling = [{ type = "offset", first = "a", second = "b", lo = 100, hi = 140 }]
""",
        encoding="utf-8",
    )
    lib = TaskLibrary.default().extended(tmp_path)
    time = lib.decompose("long-relay", TARGET, now=0.0).tasks[0].axes[0]
    assert (time.start, time.count, time.stop) == (0.0, 31, 150.0)
    wider = lib.decompose("long-relay", TARGET, now=0.0, grid=GridSpec(time_horizon=200.0))
    assert wider.tasks[0].axes[0].stop == 200.0


def test_template_deadline_and_windows_become_absolute_time_windows(tmp_path: Path) -> None:
    (tmp_path / "w.toml").write_text(
        """
[templates.timed]
deadline = 80
roles = [{ name = "look", kind = "inspect" }, { name = "go", kind = "goto" }]
coupling = [{ type = "window", roles = ["look"], lo = 10, hi = 40 }]
""",
        encoding="utf-8",
    )
    d = TaskLibrary.default().extended(tmp_path).decompose("timed", TARGET, now=500.0)
    assert d.constraints == (
        TimeWindow(0, 510.0, 540.0),
        TimeWindow(0, 500.0, 580.0),
        TimeWindow(1, 500.0, 580.0),
    )


def test_params_override_priority_t_peer_duration_and_add_a_deadline() -> None:
    lib = TaskLibrary.default()
    d = lib.decompose(
        "relay",
        TARGET,
        now=100.0,
        params={"priority": 9, "t_peer": 120.0, "duration": 3.0, "deadline": 90.0},
    )
    assert all(t.priority == 9 and t.t_peer == 120.0 and t.duration == 3.0 for t in d.tasks)
    assert d.constraints[-2:] == (TimeWindow(0, 100.0, 190.0), TimeWindow(1, 100.0, 190.0))
    plain = lib.decompose("relay", TARGET, now=100.0)
    assert all(t.priority == lib.kind("relay-leg").priority for t in plain.tasks)
    assert all(t.duration == lib.kind("relay-leg").duration for t in plain.tasks)


def test_role_and_template_overrides_apply_in_order(tmp_path: Path) -> None:
    (tmp_path / "o.toml").write_text(
        """
[templates.mixed]
priority = 7
roles = [
  { name = "a", kind = "verify" },
  { name = "b", kind = "verify", priority = 2, t_peer = 90, duration = 4 },
]
""",
        encoding="utf-8",
    )
    a, b = TaskLibrary.default().extended(tmp_path).decompose("mixed", TARGET, now=0.0).tasks
    assert (a.priority, a.t_peer, a.duration) == (7, 30.0, 0.0)
    assert (b.priority, b.t_peer, b.duration) == (2, 90.0, 4.0)


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"speed": 1.0}, 'params: unknown parameter "speed"'),
        (
            {"priority": 1.5},
            "params.priority: expected an integer between -2147483647 and 2147483647, got 1.5",
        ),
        (
            {"priority": 1e30},
            "params.priority: expected an integer between -2147483647 and 2147483647, got 1e+30",
        ),
        ({"t_peer": 0.0}, "params.t_peer: expected a finite number > 0, got 0.0"),
        ({"deadline": math.inf}, "params.deadline: expected a finite number > 0, got inf"),
        ({"duration": -1.0}, "params.duration: expected a finite number >= 0, got -1.0"),
    ],
)
def test_bad_params_are_rejected_by_name(params: dict[str, float], message: str) -> None:
    with pytest.raises(TaskLanguageError, match=re.escape(message)):
        TaskLibrary.default().decompose("relay", TARGET, now=0.0, params=params)


def test_bad_location_and_now_are_rejected() -> None:
    lib = TaskLibrary.default()
    with pytest.raises(TaskLanguageError, match="location: expected two finite numbers"):
        lib.decompose("goto", (math.nan, 0.0), now=0.0)
    with pytest.raises(TaskLanguageError, match="now: expected a finite number"):
        lib.decompose("goto", TARGET, now=math.inf)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"time_step": 0.0}, "time_step"),
        ({"time_horizon": -1.0}, "time_horizon"),
        ({"heading_step": 50.0}, "heading_step"),
        ({"heading_step": math.nan}, "heading_step"),
        ({"lead_time": -0.5}, "lead_time"),
    ],
)
def test_grid_spec_rejects_bad_values(kwargs: dict[str, float], field: str) -> None:
    with pytest.raises(TaskLanguageError, match=f"grid {field}: expected"):
        GridSpec(**kwargs)


# -- data, not code: new templates and overrides -------------------------------


def test_new_composite_template_in_a_directory_decomposes_with_no_code_change(
    tmp_path: Path,
) -> None:
    (tmp_path / "pincer.toml").write_text(
        """
[templates.pincer]
description = "Two vehicles verify from opposite sides at once, then one acts"
roles = [
  { name = "left", kind = "verify" },
  { name = "right", kind = "verify" },
  { name = "strike", kind = "act" },
]
coupling = [
  { type = "simultaneous", roles = ["left", "right"], within = 1 },
  { type = "offset", first = "left", second = "strike", lo = 10, hi = 20 },
  { type = "heading-separation", roles = ["left", "right"], min_deg = 180 },
  { type = "distinct", roles = ["left", "right"] },
]
""",
        encoding="utf-8",
    )
    lib = TaskLibrary.default().extended(tmp_path)
    assert "pincer" in lib and "three-phase" in lib
    d = lib.decompose("pincer", TARGET, now=0.0)
    assert [t.kind for t in d.tasks] == ["verify", "verify", "act"]
    assert d.constraints == (
        TimeOffset(0, 1, -1.0, 1.0),
        TimeOffset(0, 2, 10.0, 20.0),
        HeadingSeparation(0, 1, 180.0),
        DistinctVehicles((0, 1)),
    )
    assert "pincer" not in TaskLibrary.default()  # the shipped library is untouched


def test_a_later_file_overrides_a_kind_and_templates_follow(tmp_path: Path) -> None:
    (tmp_path / "slow.toml").write_text(
        '[kinds.verify]\ncapabilities = ["camera"]\nt_peer = 300\n', encoding="utf-8"
    )
    lib = TaskLibrary.default().extended(tmp_path / "slow.toml")
    assert lib.kind("verify").t_peer == 300.0
    verify = lib.decompose("three-phase", TARGET, now=0.0).tasks[0]
    assert (verify.t_peer, verify.capabilities) == (300.0, frozenset({"camera"}))


def test_an_override_that_breaks_a_shipped_template_is_reported(tmp_path: Path) -> None:
    (tmp_path / "flat.toml").write_text('[kinds.act]\naxes = ["time"]\n', encoding="utf-8")
    with pytest.raises(TaskLanguageError) as info:
        TaskLibrary.default().extended(tmp_path)
    assert any(
        'template "three-phase" coupling[2].roles[1]: role "act" has kind "act"' in p
        and "templates.toml" in p
        for p in info.value.problems
    )


def test_load_of_a_directory_reads_its_toml_files_in_name_order(tmp_path: Path) -> None:
    (tmp_path / "b.toml").write_text("[kinds.x]\npriority = 2\n", encoding="utf-8")
    (tmp_path / "a.toml").write_text("[kinds.x]\npriority = 1\n", encoding="utf-8")
    (tmp_path / "notes.txt").write_text("not toml", encoding="utf-8")
    lib = TaskLibrary.load(tmp_path)
    assert lib.kind("x").priority == 2
    assert [Path(s).name for s in lib.sources] == ["a.toml", "b.toml"]


def test_direct_construction_checks_template_kinds() -> None:
    lib = TaskLibrary.default()
    with pytest.raises(TaskLanguageError, match='unknown kind "act"'):
        TaskLibrary({"verify": lib.kind("verify")}, {"three-phase": lib.template("three-phase")})


# -- re-offer -----------------------------------------------------------------


def _three_phase() -> tuple[Constraint, ...]:
    return TaskLibrary.default().decompose("three-phase", TARGET, now=0.0).constraints


def test_reoffer_of_lost_act_is_pinned_between_its_fixed_siblings() -> None:
    lo, hi, exclusions = reoffer_constraints(
        _three_phase(),
        {0: {"time": 15.0, "heading": 180.0}, 2: {"time": 25.0, "heading": 270.0}},
        1,
    )
    assert (lo, hi) == (19.0, 21.0)
    assert exclusions == ((180.0, 90.0), (270.0, 90.0))


def test_reoffer_of_first_task_uses_offsets_backwards() -> None:
    lo, hi, exclusions = reoffer_constraints(_three_phase(), {1: {"time": 20.0}}, 0)
    assert (lo, hi) == (14.0, 16.0)
    assert exclusions == ()  # the sibling reported no heading


def test_a_relaxed_reoffer_keeps_only_the_bounds_that_order_the_tasks() -> None:
    three = _three_phase()
    # The act still comes at least 4 s after the verify, however late; before the assess.
    assert reoffer_constraints(three, {0: {"time": 15.0}}, 1, order_only=True)[:2] == (
        19.0,
        math.inf,
    )
    assert reoffer_constraints(three, {2: {"time": 25.0}}, 1, order_only=True)[:2] == (
        -math.inf,
        21.0,
    )
    # A reversed offset (the second comes 4-6 s *before* the first) orders them too.
    back = (TimeOffset(0, 1, -6.0, -4.0),)
    assert reoffer_constraints(back, {0: {"time": 30.0}}, 1, order_only=True)[:2] == (
        -math.inf,
        26.0,
    )
    assert reoffer_constraints(back, {1: {"time": 30.0}}, 0, order_only=True)[:2] == (
        34.0,
        math.inf,
    )


def test_a_relaxed_view_of_a_simultaneous_inspection_is_unbounded_whichever_it_is() -> None:
    # Soak (multi-angle-inspection, seed 5): view-1's vehicle was lost 2 s before the
    # four views crossed together.  view-1 is the *first* of each of its offsets
    # (-2..2 s), so the relaxed round kept "at most 2 s after" the flown views -- past
    # -- and the part was given up; a lost view-4 (the second) would have been re-flown.
    c = TaskLibrary.default().decompose("multi-angle-inspection", TARGET, now=0.0).constraints
    flown = {j: {"time": 95.0, "heading": 90.0 * j} for j in range(4)}
    for lost in range(4):
        fixed = {j: v for j, v in flown.items() if j != lost}
        assert reoffer_constraints(c, fixed, lost)[:2] == (93.0, 97.0)
        lo, hi, exclusions = reoffer_constraints(c, fixed, lost, order_only=True)
        assert (lo, hi) == (-math.inf, math.inf)
        assert len(exclusions) == 3  # order_only relaxes times; headings are the next rung


def test_reoffer_without_fixed_siblings_is_unconstrained() -> None:
    assert reoffer_constraints(_three_phase(), {}, 1) == (-math.inf, math.inf, ())


def test_reoffer_intersects_time_windows_and_can_come_out_empty() -> None:
    constraints = (TimeOffset(0, 1, 20.0, 60.0), TimeWindow(1, 0.0, 50.0))
    assert reoffer_constraints(constraints, {0: {"time": 10.0}}, 1)[:2] == (30.0, 50.0)
    lo, hi, _ = reoffer_constraints(constraints, {0: {"time": 45.0}}, 1)
    assert lo > hi  # 65..105 after the sibling, but the window ends at 50


def test_reoffer_ignores_constraints_not_involving_the_task() -> None:
    constraints = (
        TimeOffset(0, 2, 1.0, 2.0),
        HeadingSeparation(0, 2, 90.0),
        TimeWindow(0, 0.0, 5.0),
        DistinctVehicles((0, 1, 2)),
    )
    assigned = {0: {"time": 1.0, "heading": 0.0}, 2: {"time": 2.5, "heading": 90.0}}
    assert reoffer_constraints(constraints, assigned, 1) == (-math.inf, math.inf, ())


def test_the_documented_example_template_loads_and_decomposes(tmp_path: Path) -> None:
    """docs/tasks.md's "Adding a template" example stays valid."""
    doc = (Path(__file__).resolve().parent.parent / "docs" / "tasks.md").read_text("utf-8")
    section = doc.split("## Adding a template with no code change", 1)[1]
    example = section.split("```toml\n", 1)[1].split("```", 1)[0]
    (tmp_path / "pincer.toml").write_text(example, encoding="utf-8")
    d = TaskLibrary.default().extended(tmp_path).decompose("pincer", (0.0, 0.0), now=0.0)
    assert (len(d.tasks), len(d.constraints)) == (3, 4)
