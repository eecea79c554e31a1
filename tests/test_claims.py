"""The paper's Claims 1 and 2 as invariants over many random fault schedules.

Claim 1 (task completion): with message loss up to 30 %, random delay, and
vehicles lost under the paper's conditions (at least one able vehicle
survives; losses spaced at least t_sync apart), every injected task is
completed exactly once.  Claim 2 (task duplication): a partition that heals
before execution leaves one executor.  A partition lasting through execution
is the paper's unavoidable case; it must be reported as a duplicate, not
hidden.  ``collabtask soak`` runs the same check over many more seeds.
"""

from __future__ import annotations

import pytest

from collabtask.sim import random_fault_scenario, run

SEEDS = range(500)


def _check(seed: int, **kw: object) -> str | None:
    scenario = random_fault_scenario(seed, **kw)  # type: ignore[arg-type]
    report = run(scenario, seed, log_events=False)
    t = report.tasks
    if report.node_stats.get("drop.semantic", 0):
        return f"seed {seed}: honest traffic rejected as nonsense"
    if report.node_stats.get("error.internal", 0):
        return f"seed {seed}: a node counted an internal error"
    if t.lost or t.duplicated or t.completed != t.injected:
        return f"seed {seed} {kw}: {t}"
    return None


@pytest.mark.parametrize("template", ["verify", "three-phase"])
def test_claim1_every_task_completed_exactly_once_under_loss_delay_and_vehicle_loss(
    template: str,
) -> None:
    failures = [
        f
        for seed in SEEDS
        if (f := _check(seed, template=template, tasks=1 + seed % 2)) is not None
    ]
    assert failures == []


def test_claim1_holds_with_vehicles_restarting_with_fresh_state() -> None:
    failures = [f for seed in range(150) if (f := _check(seed, restart=True)) is not None]
    assert failures == []


@pytest.mark.parametrize("template", ["verify", "three-phase"])
def test_claim2_a_partition_that_heals_before_execution_leaves_one_executor(template: str) -> None:
    failures = [
        f
        for seed in range(300)
        if (f := _check(seed, template=template, partition="heals")) is not None
    ]
    assert failures == []


def test_claim2_a_partition_lasting_through_execution_is_reported_as_a_duplicate() -> None:
    duplicated_runs = 0
    for seed in range(60):
        scenario = random_fault_scenario(seed, partition="lasts", lost=0)
        report = run(scenario, seed, log_events=False)
        executions: dict[str, set[str]] = {}
        for e in report.executions:
            executions.setdefault(e.task, set()).add(e.vehicle)
        # The report's duplicate count is exactly what the executions show.
        assert report.tasks.duplicated == sum(1 for v in executions.values() if len(v) > 1)
        duplicated_runs += report.tasks.duplicated > 0
    # Both sides of a lasting partition perform the task in most runs: visible, not hidden.
    assert duplicated_runs >= 30
