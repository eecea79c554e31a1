"""``collabtask bench cbba``: CBBA's instances, its score reproduced, a run through the protocol."""

from __future__ import annotations

import json
import math
import random
from pathlib import Path
from typing import Any

import pytest

from collabtask.bench import cbba
from collabtask.cli import main


def _instance(agents: int, tasks: int, seed: int, *, slack: float = 0.0) -> dict[str, Any]:
    """An instance by the rules of CBBA-Python's generator (config_example_01), its
    windows ``slack`` seconds longer, with a placeholder CBBA result: the most any
    allocation can score, in 100 s."""
    rng = random.Random(seed)
    agent_list = [
        {
            "id": i,
            "x": rng.uniform(-2, 2.5),
            "y": rng.uniform(-1.5, 5.5),
            "type": 0 if i / agents <= 0.5 else 1,
            "speed": 2.0,
        }
        for i in range(agents)
    ]
    task_list = []
    for j in range(tasks):
        kind = 0 if j / tasks <= 0.5 else 1
        duration = 15.0 if kind == 0 else 5.0
        start = rng.uniform(0, 135)
        task_list.append(
            {
                "id": j,
                "x": rng.uniform(-2, 2.5),
                "y": rng.uniform(-1.5, 5.5),
                "type": kind,
                "start": start,
                "end": start + duration + slack,
                "duration": duration,
                "value": 100.0,
                "discount": 0.1,
            }
        )
    result = {
        "score": 100.0 * tasks,
        "in_window": tasks,
        "assigned": tasks,
        "seconds_on_2_core_machine": 100.0,
        "paths": [[] for _ in agent_list],
        "start_times": [[] for _ in agent_list],
    }
    return {"seed": seed, "agent_list": agent_list, "task_list": task_list, "cbba": result}


def _write(tmp_path: Path, name: str, data: object) -> Path:
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(data))
    return path


def test_the_shipped_instances_are_the_six_and_cbbas_score_is_reproduced_from_its_paths() -> None:
    paths = cbba.shipped_instances()
    assert [p.stem for p in paths] == [
        f"cbba-{n}-seed{s}" for n in ("10x30", "50x100") for s in range(3)
    ]
    for path in paths:
        inst = cbba.load_instance(path)
        starts, score = cbba.cbba_schedule(inst, inst.cbba.paths)
        assert score == pytest.approx(inst.cbba.score, abs=1e-9)
        assert len(starts) == inst.cbba.in_window
        recorded = {
            j: t
            for p, ts in zip(inst.cbba.paths, inst.cbba.start_times, strict=True)
            for j, t in zip(p, ts, strict=True)
        }
        assert starts == pytest.approx(recorded)


def test_cbbas_schedule_waits_for_the_window_and_drops_a_start_after_it() -> None:
    inst = cbba.Instance(
        agent_list=[cbba.Agent(id=0, x=0.0, y=0.0, type=0, speed=2.0)],
        task_list=[
            cbba.Task(
                id=0, x=4.0, y=0.0, type=0, start=1.0, end=3.0, duration=5.0,
                value=100.0, discount=0.1,
            ),  # reached at 2 s: starts late
            cbba.Task(
                id=1, x=4.0, y=2.0, type=0, start=0.0, end=5.0, duration=1.0,
                value=50.0, discount=0.1,
            ),  # free at 7 s + 1 s of travel: after its window
            cbba.Task(
                id=2, x=4.0, y=0.0, type=0, start=20.0, end=30.0, duration=1.0,
                value=10.0, discount=0.5,
            ),  # from where the vehicle went for task 1
        ],
        cbba=cbba.CbbaResult(
            score=0.0, in_window=0, assigned=0, seconds_on_2_core_machine=1.0,
            paths=[[]], start_times=[[]],
        ),
    )  # fmt: skip
    starts, score = cbba.cbba_schedule(inst, [[0, 1, 2]])
    assert starts == pytest.approx({0: 2.0, 2: 20.0})
    assert score == pytest.approx(100 * math.exp(-0.1) + 10.0)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("{not json", "not JSON"),
        ('{"agent_list": [], "task_list": []}', "cbba"),
        ("BAD_END", "task_list[0]: end 1 is before start 2"),
        ("BAD_TYPE", "type"),
    ],
)
def test_a_bad_instance_file_is_a_clear_error_naming_the_file(
    tmp_path: Path, text: str, needle: str
) -> None:
    data = _instance(2, 2, 1)
    if text == "BAD_END":
        data["task_list"][0].update(start=2.0, end=1.0)
        text = json.dumps(data)
    elif text == "BAD_TYPE":
        data["agent_list"][0]["type"] = 7
        text = json.dumps(data)
    path = tmp_path / "broken.json"
    path.write_text(text)
    with pytest.raises(cbba.InstanceError) as err:
        cbba.load_instance(path)
    assert str(path) in str(err.value) and needle in str(err.value)


def test_the_cli_refuses_a_missing_directory_with_a_message(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["bench", "cbba", "--instances", str(tmp_path / "nowhere")]) == 2
    assert "no such file or directory" in capsys.readouterr().err
    assert main(["bench", "cbba", "--instances", str(tmp_path)]) == 2
    assert "no *.json instance files" in capsys.readouterr().err


def test_a_small_instance_runs_through_the_protocol_and_every_task_starts_in_its_window(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Windows a minute long: a single car can do every rescue task in its window.
    _write(tmp_path, "g-4x8", _instance(4, 8, 3, slack=60.0))
    assert main(["bench", "cbba", "--instances", str(tmp_path), "--json", "--repeat", "1"]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    for key in (
        "instance", "tasks_in_window", "cbba_in_window", "score", "cbba_score",
        "allocation_seconds", "run_seconds", "cbba_seconds", "meets_cbba",
    ):  # fmt: skip
        assert key in row
    assert row["instance"] == "g-4x8"
    assert row["tasks_in_window"] == row["executed"] == 8
    assert row["duplicated"] == 0
    assert row["allocation_seconds"] is not None
    assert row["allocation_seconds"] <= row["run_seconds"]
    # The score is CBBA's objective on the vehicles' flown sequences; the awarded
    # times themselves never start a task before its window opens.
    assert 0 < row["flown_score"] <= row["score"] + 1e-9 <= 800.0 + 1e-9


def test_on_cbbas_own_10x30_instances_collabtask_starts_every_task_cbba_does_and_scores_no_less() -> (
    None
):
    for path in cbba.shipped_instances()[:3]:
        inst = cbba.load_instance(path)
        row = cbba.bench_instance(inst)
        assert row["missed"] == [], path.stem
        assert row["tasks_in_window"] >= inst.cbba.in_window
        assert row["score"] >= inst.cbba.score - 1e-9, path.stem
        assert row["duplicated"] == 0


@pytest.mark.slow
def test_on_a_cbba_50x100_instance_collabtask_starts_every_task_cbba_does_and_scores_no_less() -> (
    None
):
    inst = cbba.load_instance(cbba.shipped_instances()[3])
    row = cbba.bench_instance(inst)
    assert row["missed"] == []
    assert row["tasks_in_window"] == 100
    assert row["score"] >= inst.cbba.score - 1e-9
