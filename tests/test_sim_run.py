"""The simulator driving the real protocol node: examples end to end, determinism, generators."""

from __future__ import annotations

import itertools
import json
import subprocess
import sys
from pathlib import Path

import pytest

from collabtask.cli import main
from collabtask.sim import (
    Injection,
    Network,
    Operator,
    Scenario,
    ScenarioError,
    Vehicle,
    load_scenario,
    random_fault_scenario,
    run,
    validate_scenario,
)

EXAMPLES = Path(__file__).parent.parent / "examples"


def _strip(summary: dict[str, object]) -> dict[str, object]:
    summary = dict(summary)
    summary.pop("wall_time")
    summary.pop("speedup")
    return summary


def test_same_seed_gives_an_identical_report() -> None:
    scenario = load_scenario(EXAMPLES / "lossy-ten.toml")
    a = run(scenario, 11).summary(events=True)
    b = run(scenario, 11).summary(events=True)
    assert _strip(a) == _strip(b)


def test_different_seeds_interleave_messages_differently() -> None:
    scenario = load_scenario(EXAMPLES / "lossy-ten.toml")
    logs = {json.dumps(run(scenario, seed).summary(events=True)["events"]) for seed in (1, 2, 3)}
    assert len(logs) == 3


def test_the_three_phase_example_completes_each_part_once() -> None:
    report = run(load_scenario(EXAMPLES / "three-phase.toml"))
    assert report.tasks.injected == 3
    assert report.tasks.completed == 3
    assert report.tasks.lost == report.tasks.duplicated == 0
    assert len({e.vehicle for e in report.executions}) == 3
    assert report.messages["Solicitation"] == 1
    assert report.messages["Bid"] == 3


def test_a_loss_free_single_task_run_has_the_claim3_bidding_shape() -> None:
    v = 5
    scenario = Scenario(
        duration=150.0,
        network=Network(delay=0.01),
        vehicles=tuple(
            Vehicle(id=f"v{i}", at=(400.0 * i - 1000.0, -800.0, 90.0)) for i in range(v)
        ),
        operators=(Operator(id="op"),),
        injections=(Injection(time=1.0, operator="op", template="verify", at=(0.0, 0.0)),),
    )
    report = run(scenario, 1)
    m = report.messages
    assert (m["Solicitation"], m["Bid"], m["BidAck"], m["Award"], m["AwardAck"]) == (1, v, v, 1, 1)
    assert m["Complete"] == 1
    assert report.tasks.completed == 1


@pytest.mark.parametrize("partition", ["none", "heals", "lasts"])
def test_random_fault_scenarios_are_valid_deterministic_and_keep_survivors(
    partition: str,
) -> None:
    for seed in range(40):
        s = random_fault_scenario(
            seed,
            vehicles=6,
            template="three-phase",
            partition=partition,  # type: ignore[arg-type]
            restart=seed % 2 == 0,
        )
        validate_scenario(s)
        assert s == random_fault_scenario(
            seed,
            vehicles=6,
            template="three-phase",
            partition=partition,  # type: ignore[arg-type]
            restart=seed % 2 == 0,
        )
        assert s.network.loss <= 0.3
        lost = {f.vehicle for f in s.faults if f.type == "lost"}
        assert len(s.vehicles) - len(lost) >= 3
        times = sorted(f.time for f in s.faults if f.type == "lost")
        assert all(b - a >= 45.0 for a, b in itertools.pairwise(times))
        if partition == "heals" and s.network.partitions:
            assert s.network.partitions[0].end <= max(i.time for i in s.injections) + 10.0


def test_random_fault_scenarios_run() -> None:
    for seed in range(3):
        report = run(random_fault_scenario(seed, vehicles=4), seed)
        assert report.tasks.injected == 1
        assert report.sim_time == 400.0


def test_cli_json_prints_one_object_with_the_required_fields(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code = main(["sim", str(EXAMPLES / "three-phase.toml"), "--seed", "4", "--json"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["seed"] == 4
    for key in ("messages", "bytes", "tasks", "sim_time", "wall_time"):
        assert key in out
    assert set(out["tasks"]) >= {"injected", "completed", "lost", "duplicated", "retracted"}
    assert out["bytes"]["Bid"] > 0


def test_cli_tables_summarise_a_run(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", str(EXAMPLES / "three-phase.toml")]) == 0
    out = capsys.readouterr().out
    assert "Solicitation" in out and "injected" in out


def test_cli_bad_file_is_one_line_and_exit_code_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("duration = 10\n[[vehicle]]\nid = 'a'\nat = [1, 2]\n")
    assert main(["sim", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert (
        err == f"collabtask sim: error: {bad}: vehicle[0].at: expected an array of length 3, got 2"
    )
    assert main(["sim", str(tmp_path / "missing.toml")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_cli_bad_seed_is_a_usage_error() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "collabtask", "sim", "x.toml", "--seed", "abc"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert "expected an integer seed" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_bad_config_override_names_the_field() -> None:
    scenario = Scenario(duration=10.0, config={"t_status": "often"})
    with pytest.raises(ScenarioError, match=r"config\.t_status: expected a number"):
        run(scenario)
    with pytest.raises(ScenarioError, match=r"config\.t_nope: unknown NodeConfig field"):
        run(Scenario(duration=10.0, config={"t_nope": 1.0}))


def test_a_team_on_a_100_by_1_s_time_grid_assigns_and_completes_the_three_phase_task() -> None:
    # 101 x 8 samples are 1,616 bytes in grid16, over a datagram: every bid falls back
    # to a compact encoding the lead decodes onto the solicited axes (issue 11 item 3).
    import msgspec

    base = load_scenario(EXAMPLES / "three-phase.toml")
    scenario = msgspec.structs.replace(
        base, config={**base.config, "time_horizon": 100, "time_step": 1}
    )
    report = run(scenario)
    assert report.tasks.injected == 3
    assert report.tasks.completed == 3
    assert report.tasks.lost == report.tasks.duplicated == 0
    assert len({e.vehicle for e in report.executions}) == 3
    stats = report.node_stats
    assert stats.get("bid.fallback.pwl16", 0) + stats.get("bid.fallback.grid8", 0) >= 3
    for bad in ("bid.too_large", "error.internal", "drop.semantic", "drop.bad_cost"):
        assert stats.get(bad, 0) == 0, (bad, stats)


def test_a_scenario_grid_no_bid_could_fit_is_refused_naming_the_key() -> None:
    import msgspec

    base = load_scenario(EXAMPLES / "three-phase.toml")
    scenario = msgspec.structs.replace(base, config={"time_horizon": 1000, "time_step": 1})
    with pytest.raises(ScenarioError, match=r"config.time_horizon, config.time_step: .*1001 x 8"):
        run(scenario)
