"""Scenario files: every example loads; bad files and values name file, field and expectation."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from collabtask.sim import (
    Fault,
    Injection,
    Network,
    Operator,
    Partition,
    Retraction,
    Scenario,
    ScenarioError,
    Vehicle,
    load_scenario,
    validate_scenario,
)

EXAMPLES = sorted((Path(__file__).parent.parent / "examples").glob("*.toml"))

MINIMAL = """
duration = 100
[[vehicle]]
id = "v1"
at = [0, 0, 0]
[[vehicle]]
id = "v2"
at = [10, 0, 90]
[[operator]]
id = "op"
[[inject]]
name = "t"
time = 1
operator = "op"
template = "verify"
at = [5, 5]
"""


def test_there_are_example_scenarios() -> None:
    names = {p.stem for p in EXAMPLES}
    assert {"three-phase", "lossy-ten", "partition"} <= names


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_every_example_scenario_loads(path: Path) -> None:
    scenario = load_scenario(path)
    assert scenario.duration > 0
    assert scenario.vehicles
    assert scenario.injections


def test_a_minimal_file_loads_with_defaults(tmp_path: Path) -> None:
    f = tmp_path / "ok.toml"
    f.write_text(MINIMAL)
    s = load_scenario(f)
    assert s.network == Network()
    assert [v.id for v in s.vehicles] == ["v1", "v2"]
    assert s.vehicles[1].at == (10.0, 0.0, 90.0)
    assert s.vehicles[0].kind == "fixed-wing"
    assert s.injections[0].at == (5.0, 5.0)
    assert s.label(0) == "t"


def test_partitions_are_read_from_the_network_table(tmp_path: Path) -> None:
    f = tmp_path / "p.toml"
    f.write_text(
        MINIMAL
        + """
[[network.partitions]]
start = 2
end = 4
groups = [["v1"], ["v2", "op"]]
"""
    )
    s = load_scenario(f)
    assert s.network.partitions == (Partition(start=2.0, end=4.0, groups=(("v1",), ("v2", "op"))),)


# (TOML appended to MINIMAL or replacing it, expected "field: message" fragment)
BAD_CASES: list[tuple[str, str, str]] = [
    (
        "short-at",
        MINIMAL.replace("at = [10, 0, 90]", "at = [10, 0]"),
        "vehicle[1].at: expected an array of length 3, got 2",
    ),
    ("loss>1", MINIMAL + "[network]\nloss = 1.5\n", "network.loss: expected a number <= 1.0"),
    ("loss<0", MINIMAL + "[network]\nloss = -0.1\n", "network.loss: expected a number >= 0.0"),
    ("neg-delay", MINIMAL + "[network]\ndelay = -1\n", "network.delay: expected a number >= 0.0"),
    ("unknown-top", MINIMAL + "colour = 'red'\n", "colour: unknown field"),
    (
        "unknown-nested",
        MINIMAL.replace('id = "v1"', 'id = "v1"\nwings = 2'),
        "vehicle[0].wings: unknown field",
    ),
    ("no-duration", MINIMAL.replace("duration = 100", ""), "duration: missing required field"),
    (
        "duration-str",
        MINIMAL.replace("duration = 100", "duration = 'long'"),
        "duration: expected a number, got a string",
    ),
    (
        "duration-zero",
        MINIMAL.replace("duration = 100", "duration = 0"),
        "duration: expected a number > 0",
    ),
    (
        "vehicle-table",
        "duration = 5\n[vehicle]\nid = 'x'\n",
        "vehicle: expected an array, got a table",
    ),
    ("missing-at", MINIMAL.replace("at = [0, 0, 0]", ""), "vehicle[0].at: missing required field"),
    ("dup-id", MINIMAL.replace('id = "v2"', 'id = "v1"'), "vehicle[1].id: duplicate id 'v1'"),
    (
        "dup-operator-id",
        MINIMAL.replace('id = "op"', 'id = "v2"'),
        "operator[0].id: duplicate id 'v2'",
    ),
    (
        "neg-start",
        MINIMAL.replace('id = "v2"', 'id = "v2"\nstart = -3'),
        "vehicle[1].start: expected a number >= 0.0",
    ),
    (
        "late-start",
        MINIMAL.replace('id = "v2"', 'id = "v2"\nstart = 500'),
        "vehicle[1].start: expected a time within the run",
    ),
    (
        "bad-kind",
        MINIMAL.replace('id = "v2"', 'id = "v2"\nkind = "submarine"'),
        "vehicle[1].kind: unknown vehicle kind 'submarine'",
    ),
    (
        "zero-speed",
        MINIMAL.replace('id = "v2"', 'id = "v2"\nspeed = 0'),
        "vehicle[1].speed: expected a number > 0.0",
    ),
    (
        "fault-unknown",
        MINIMAL + "[[fault]]\ntype = 'lost'\nvehicle = 'ghost'\ntime = 3\n",
        "fault[0].vehicle: unknown vehicle 'ghost'",
    ),
    (
        "fault-type",
        MINIMAL + "[[fault]]\ntype = 'explode'\nvehicle = 'v1'\ntime = 3\n",
        "fault[0].type: expected 'lost' or 'restart', got 'explode'",
    ),
    (
        "fault-neg-time",
        MINIMAL + "[[fault]]\ntype = 'lost'\nvehicle = 'v1'\ntime = -3\n",
        "fault[0].time: expected a number >= 0.0",
    ),
    (
        "fault-after-end",
        MINIMAL + "[[fault]]\ntype = 'lost'\nvehicle = 'v1'\ntime = 300\n",
        "fault[0].time: expected a time within the run",
    ),
    (
        "inject-operator",
        MINIMAL.replace('operator = "op"', 'operator = "nobody"'),
        "inject[0].operator: unknown operator 'nobody'",
    ),
    (
        "inject-vehicle-as-operator",
        MINIMAL.replace('operator = "op"', 'operator = "v1"'),
        "inject[0].operator: unknown operator 'v1'",
    ),
    (
        "inject-template",
        MINIMAL.replace('template = "verify"', 'template = "juggle"'),
        "inject[0].template: unknown template or task kind 'juggle'",
    ),
    (
        "inject-at",
        MINIMAL.replace("at = [5, 5]", "at = [5, 'x']"),
        "inject[0].at[1]: expected a number, got a string",
    ),
    (
        "inject-dup-name",
        MINIMAL
        + "[[inject]]\nname = 't'\ntime = 2\noperator = 'op'\ntemplate = 'verify'\nat = [0, 0]\n",
        "inject[1].name: duplicate task name 't'",
    ),
    (
        "retract-unknown",
        MINIMAL + "[[retract]]\ntime = 5\noperator = 'op'\ntask = 'nope'\n",
        "retract[0].task: unknown task 'nope'",
    ),
    (
        "retract-early",
        MINIMAL + "[[retract]]\ntime = 0.5\noperator = 'op'\ntask = 't'\n",
        "retract[0].time: expected a time after the injection",
    ),
    (
        "modify-unknown-op",
        MINIMAL + "[[modify]]\ntime = 5\noperator = 'zed'\ntask = 't'\n",
        "modify[0].operator: unknown operator 'zed'",
    ),
    (
        "modify-template",
        MINIMAL + "[[modify]]\ntime = 5\noperator = 'op'\ntask = 't'\ntemplate = 'nope'\n",
        "modify[0].template: unknown template",
    ),
    (
        "partition-order",
        MINIMAL + "[[network.partitions]]\nstart = 5\nend = 2\ngroups = [['v1']]\n",
        "network.partitions[0].end: expected a time after start",
    ),
    (
        "partition-node",
        MINIMAL + "[[network.partitions]]\nstart = 1\nend = 2\ngroups = [['v9']]\n",
        "network.partitions[0].groups[0]: unknown node 'v9'",
    ),
    (
        "partition-twice",
        MINIMAL + "[[network.partitions]]\nstart = 1\nend = 2\ngroups = [['v1'], ['v1']]\n",
        "network.partitions[0].groups[1]: node 'v1' is in more than one group",
    ),
    (
        "empty-id",
        MINIMAL.replace('id = "v1"', 'id = ""'),
        "vehicle[0].id: expected a string of length >= 1",
    ),
    (
        "params-type",
        MINIMAL.replace("at = [5, 5]", "at = [5, 5]\nparams = { t_peer = 'soon' }"),
        "inject[0].params: every value must match: expected a number, got a string",
    ),
]


@pytest.mark.parametrize(
    ("text", "expected"), [c[1:] for c in BAD_CASES], ids=[c[0] for c in BAD_CASES]
)
def test_bad_scenario_errors_name_the_file_and_the_field(
    tmp_path: Path, text: str, expected: str
) -> None:
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(f)
    message = str(info.value)
    assert message.startswith(f"{f}: "), message
    assert expected in message, message
    assert "\n" not in message


def test_invalid_toml_names_the_file(tmp_path: Path) -> None:
    f = tmp_path / "broken.toml"
    f.write_text("duration = = 3\n")
    with pytest.raises(ScenarioError, match=r"broken\.toml: invalid TOML"):
        load_scenario(f)


def test_a_missing_file_is_a_scenario_error(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="no such file"):
        load_scenario(tmp_path / "absent.toml")
    with pytest.raises(ScenarioError, match="is a directory"):
        load_scenario(tmp_path)


def test_scenario_error_is_a_value_error() -> None:
    assert issubclass(ScenarioError, ValueError)


def _built(**changes: object) -> Scenario:
    base: dict[str, object] = {
        "duration": 50.0,
        "vehicles": (Vehicle(id="a", at=(0.0, 0.0, 0.0)),),
        "operators": (Operator(id="op"),),
        "injections": (Injection(time=1.0, operator="op", template="verify", at=(1.0, 1.0)),),
    }
    base.update(changes)
    return Scenario(**base)  # type: ignore[arg-type]


def test_scenarios_built_in_code_get_the_same_checks() -> None:
    validate_scenario(_built())
    with pytest.raises(ScenarioError, match=r"<scenario>: network\.loss: expected a probability"):
        validate_scenario(_built(network=Network(loss=2.0)))
    with pytest.raises(ScenarioError, match=r"fault\[0\]\.vehicle: unknown vehicle 'b'"):
        validate_scenario(_built(faults=(Fault(type="lost", vehicle="b", time=1.0),)))
    with pytest.raises(ScenarioError, match=r"vehicle\[0\]\.at: expected finite numbers"):
        validate_scenario(_built(vehicles=(Vehicle(id="a", at=(math.nan, 0.0, 0.0)),)))
    with pytest.raises(ScenarioError, match=r"retract\[0\]\.task: unknown task"):
        validate_scenario(_built(retractions=(Retraction(time=2.0, operator="op", task="x"),)))
    with pytest.raises(ScenarioError, match=r"mine\.toml: duration"):
        validate_scenario(_built(duration=-1.0), source="mine.toml")


def test_unnamed_injections_are_labelled_by_index() -> None:
    s = _built()
    assert s.label(0) == "inject[0]"
    validate_scenario(_built(retractions=(Retraction(time=2.0, operator="op", task="inject[0]"),)))


def test_the_complete_example_of_docs_scenarios_md_runs(tmp_path: Path) -> None:
    # Issue 16: the example named vehicles it never defined ("unknown node 'doug3'").
    from collabtask.sim import run

    doc = (Path(__file__).parent.parent / "docs" / "scenarios.md").read_text(encoding="utf-8")
    start = doc.index("```toml", doc.index("## A complete example")) + len("```toml")
    path = tmp_path / "complete.toml"
    path.write_text(doc[start : doc.index("```", start)], encoding="utf-8")
    scenario = load_scenario(path)
    assert {v.id for v in scenario.vehicles} >= {"doug2", "doug3", "doug4"}
    assert scenario.network.partitions and scenario.faults
    assert scenario.retractions and scenario.modifications
    report = run(scenario, scenario.seed, log_events=False)
    assert report.tasks.lost == 0 and report.tasks.duplicated == 0
