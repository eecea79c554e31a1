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

import statistics

import msgspec
import pytest

from collabtask.bench.sim import bench_scenario
from collabtask.protocol._claim import claim_rank, offer_backoff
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


# --------------------------------------------------------------------------- offer back-off


def test_offer_backoff_spreads_candidates_by_rank_within_the_window() -> None:
    waits = [offer_backoff(1.0, 1000, "op#0001.0", 0, f"v{i}") for i in range(20_000)]
    assert all(0.0 <= w <= 1.0 for w in waits)
    # About one candidate in `team` claims at once; the ranks are spread, not clumped.
    at_once = sum(1 for w in waits if w == 0.0)
    assert 5 <= at_once <= 40
    assert 0.5 < statistics.median(waits) < 1.0
    # The rank is a function of group, epoch and id only: any node can recompute it.
    assert claim_rank("g", 3, "v7") == claim_rank("g", 3, "v7") != claim_rank("g", 4, "v7")
    assert offer_backoff(0.0, 1000, "g", 0, "v1") == 0.0
    assert offer_backoff(1.0, 0, "g", 0, "v1") <= 1.0  # a degenerate team size is no error


@pytest.mark.parametrize("vehicles", [3, 10, 30, 100])
def test_a_loss_free_team_claims_each_offer_about_once_whatever_its_size(vehicles: int) -> None:
    # Uniform back-off claimed 1.5, 2.4, 4.9 and 8.0 times per task on this bench;
    # ranked back-off keeps it near one (issue 14: at most 2 on average).
    scenario = bench_scenario(vehicles, {3: 200.0, 10: 200.0, 30: 120.0, 100: 60.0}[vehicles])
    scenario = msgspec.structs.replace(
        scenario, network=msgspec.structs.replace(scenario.network, loss=0.0)
    )
    report = run(scenario, 1, log_events=False)
    offers = report.messages["TaskOffer"]
    assert offers == report.tasks.injected  # no offer had to be repeated
    assert report.messages["ClaimLead"] / offers <= 2.0
    assert report.messages["LeadAck"] <= report.messages["ClaimLead"]
