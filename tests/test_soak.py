"""collabtask soak: random fault schedules, summary, failing scenarios written reproducibly."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from collabtask import cli
from collabtask.sim import load_scenario, run
from collabtask.sim._soak import run_seed, scenario_toml, soak_scenario


def test_soak_scenario_is_deterministic_and_varied() -> None:
    assert soak_scenario(5) == soak_scenario(5)
    kinds = {
        (bool(s.retractions), bool(s.network.partitions), len(s.vehicles))
        for s in map(soak_scenario, range(40))
    }
    assert len(kinds) >= 4


def test_scenario_toml_round_trips(tmp_path: Path) -> None:
    for seed in range(20):
        scenario = soak_scenario(seed)
        path = tmp_path / f"s{seed}.toml"
        path.write_text(scenario_toml(scenario))
        assert load_scenario(path) == scenario


def test_run_seed_matches_a_direct_run() -> None:
    result = run_seed(3, 0.3, 5, "verify")
    report = run(soak_scenario(3), 3, log_events=False)
    assert (result.injected, result.lost, result.duplicated) == (
        report.tasks.injected,
        report.tasks.lost,
        report.tasks.duplicated,
    )
    assert not result.failed


def test_soak_json_summary(capsys: pytest.CaptureFixture[str]) -> None:
    code = cli.main(["soak", "--seeds", "12", "--jobs", "1", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {
        "runs",
        "injected",
        "completed",
        "lost",
        "duplicated",
        "duplicated_unavoidable",
        "given_back",
        "failures",
    }
    assert out["runs"] == 12 and out["injected"] >= 12
    assert 0 <= out["given_back"] <= out["injected"] * 3
    assert code == (1 if out["failures"] else 0)


def test_soak_warns_it_runs_without_authentication(capsys: pytest.CaptureFixture[str]) -> None:
    cli.main(["soak", "--seeds", "1", "--jobs", "1", "--json"])
    assert "WITHOUT authentication" in capsys.readouterr().err


def test_soak_bad_arguments_are_clean(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["soak", "--seeds", "1", "--template", "nonsense"]) == 2
    assert "--template" in capsys.readouterr().err
    assert cli.main(["soak", "--seeds", "1", "--kind", "zeppelin"]) == 2
    assert "--kind: unknown vehicle kind 'zeppelin'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["soak", "--loss", "1.5"])


def test_soak_counts_what_executors_gave_back_for_a_team_of_another_kind(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # A team of UCAVs (600 m turns) on close targets: the executors give back what they
    # cannot fly, and the soak says how often (the protocol re-offers it: nothing lost).
    code = cli.main(
        [
            "soak",
            "--seeds",
            "6",
            "--jobs",
            "1",
            "--json",
            "--kind",
            "ucav",
            "--template",
            "three-phase",
        ]
    )
    out = json.loads(capsys.readouterr().out)
    assert out["lost"] == 0 and code == 0
    assert out["given_back"] <= out["injected"] // 10


def test_soak_seed_2828_a_completion_nobody_heard_is_not_redone() -> None:
    # The 10,000-seed campaign at dffe567 failed this seed: every copy of a Complete
    # was lost and its performer lost before any peer asked (docs/soak.md).
    from collabtask.sim._soak import run_seed

    result = run_seed(2828, 0.3, 5, "verify")
    assert not result.failed, result
    assert result.duplicated == 0 and result.lost == 0
