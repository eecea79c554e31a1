"""The flown three-phase demo, the example scenarios, and templates added as data."""

from __future__ import annotations

import itertools
import json
import textwrap
from pathlib import Path

import pytest

from collabtask.cli import main
from collabtask.sim import FlightExecutor, load_scenario, run
from collabtask.sim.demo import heading_error, run_demo

EXAMPLES = sorted((Path(__file__).resolve().parent.parent / "examples").glob("*.toml"))


@pytest.fixture(scope="module")
def demo():  # type: ignore[no-untyped-def]
    return run_demo(1)


def test_demo_vehicles_cross_within_half_a_second_and_five_degrees(demo) -> None:  # type: ignore[no-untyped-def]
    assert len(demo.arrivals) == 3
    for a in demo.arrivals:
        assert abs(a["actual_time"] - a["assigned_time"]) <= 0.5
        err = heading_error(a["assigned_heading"], a["actual_heading"])
        assert err is not None and abs(err) <= 5.0


def test_demo_spacing_headings_and_distinct_vehicles_satisfy_three_phase(demo) -> None:  # type: ignore[no-untyped-def]
    by_task = {a["task"]: a for a in demo.arrivals}
    order = [by_task[t] for t in sorted(by_task)]  # verify, act, assess
    for first, second in itertools.pairwise(order):
        assert 4.0 - 1e-6 <= second["actual_time"] - first["actual_time"] <= 6.0 + 1e-6
    heads = [a["actual_heading"] for a in order]
    for i in range(3):
        for j in range(i + 1, 3):
            assert abs(heading_error(heads[i], heads[j]) or 0.0) >= 90.0 - 1e-6
    assert len({a["vehicle"] for a in order}) == 3
    assert demo.report.tasks.lost == 0


def test_demo_decodes_solicitation_bids_and_award_from_traffic(demo) -> None:  # type: ignore[no-untyped-def]
    assert [t.kind for t in demo.solicited] == ["verify", "act", "assess"]
    assert {b.vehicle for b in demo.bids} == {"doug2", "doug3", "doug4"}
    assert [r["vehicle"] for r in demo.assignment] == [
        a["vehicle"] for a in sorted(demo.arrivals, key=lambda a: a["task"])
    ]


def test_the_table_beside_the_paper_in_docs_demo_md_is_what_the_demo_flies(demo) -> None:  # type: ignore[no-untyped-def]
    doc = (Path(__file__).resolve().parent.parent / "docs" / "demo.md").read_text("utf-8")
    rows = [
        [c.strip() for c in line.strip("|").split("|")]
        for line in doc[doc.index("## Beside the paper") :].splitlines()
        if line.startswith("| ") and not line.startswith("| part")
    ]
    assert [r[0].split()[0] for r in rows] == ["verify", "act", "assess"]
    by_kind = {r["kind"]: r for r in demo.assignment}
    crossed = {a["task"]: a for a in demo.arrivals}
    for row in rows:
        award = by_kind[row[0].split()[0]]
        vehicle, time, approach, when = row[5:9]
        assert vehicle == award["vehicle"] and time == f"{award['time']:g} s"
        assert approach == f"{award['bearing']:03.0f}°T ({award['heading']:g})"
        arrival = crossed[award["task"]]
        assert when == "on time" and abs(arrival["actual_time"] - arrival["assigned_time"]) < 0.5


def test_demo_cli_json_and_figures(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "figs"
    assert main(["demo", "--json", "--out", str(out)]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in (
        "assignment",
        "arrivals",
        "seed",
        "messages",
        "bytes",
        "tasks",
        "sim_time",
        "wall_time",
    ):
        assert key in data
    assert {"task", "kind", "vehicle", "time", "heading", "cost"} <= set(data["assignment"][0])
    assert (out / "map.png").stat().st_size > 0
    assert len(list(out.glob("cost-*.png"))) == 3


def test_flight_executor_spends_fuel_and_payload(demo) -> None:  # type: ignore[no-untyped-def]
    flown = [ex for _, _, ex in demo.sim.vehicle_executors if isinstance(ex, FlightExecutor)]
    assert len(flown) == 3
    for ex in flown:
        assert ex.state.fuel < ex.kind.fuel_capacity
        assert len(ex.track) > 10
    act = next(ex for ex in flown if any(c[0].endswith("/1") for c in ex.crossings))
    assert act.payload["payload"] == act.kind.payload["payload"] - 1


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs_to_completion_with_no_lost_task(path: Path) -> None:
    report = run(load_scenario(path))
    assert report.tasks.injected > 0
    assert report.tasks.lost == 0
    assert report.tasks.duplicated == 0
    assert report.tasks.completed + report.tasks.retracted >= report.tasks.injected


def test_lost_assignee_scenario_completes_its_coupled_task_on_time() -> None:
    path = next(p for p in EXAMPLES if p.stem == "lost-assignee")
    report = run(load_scenario(path))
    lost = {"w5"}
    by_task = {a.task: a for a in report.arrivals}
    assert len(by_task) == 3 and not lost & {a.vehicle for a in report.arrivals}
    times = [by_task[t].actual_time for t in sorted(by_task)]
    assert 4.0 - 1e-6 <= times[1] - times[0] <= 6.0 + 1e-6
    assert 4.0 - 1e-6 <= times[2] - times[1] <= 6.0 + 1e-6


def test_template_added_as_data_is_usable_from_collabtask_sim(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lib = tmp_path / "tasks"
    lib.mkdir()
    (lib / "pair.toml").write_text(
        textwrap.dedent(
            """
            [templates.crossing-pair]
            description = "two vehicles cross a point 10 to 20 s apart"
            roles = [{ name = "a", kind = "verify" }, { name = "b", kind = "verify" }]
            coupling = [
                { type = "offset", first = "a", second = "b", lo = 10.0, hi = 20.0 },
                { type = "distinct" },
            ]
            """
        )
    )
    scenario = tmp_path / "pair.toml"
    scenario.write_text(
        textwrap.dedent(
            """
            name = "pair"
            duration = 200.0
            [[vehicle]]
            id = "a"
            kind = "fixed-wing"
            at = [-1500.0, 0.0, 0.0]
            [[vehicle]]
            id = "b"
            kind = "fixed-wing"
            at = [1500.0, 0.0, 180.0]
            [[operator]]
            id = "ops"
            [[inject]]
            time = 1.0
            operator = "ops"
            template = "crossing-pair"
            at = [0.0, 0.0]
            """
        )
    )
    assert main(["sim", str(scenario), "--json"]) == 2  # unknown without the folder
    capsys.readouterr()
    assert main(["sim", str(scenario), "--json", "--tasks", str(lib)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["tasks"]["injected"] == 2 and data["tasks"]["completed"] == 2
    t = sorted(a["actual_time"] for a in data["arrivals"])
    assert 10.0 - 0.5 <= t[1] - t[0] <= 20.0 + 0.5
