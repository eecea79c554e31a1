"""collabtask soak: random fault schedules, summary, failing scenarios written reproducibly."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from collabtask import cli
from collabtask.sim import load_scenario, run
from collabtask.sim.soak import (
    HostileRate,
    SeedResult,
    hostile_rate,
    kind_cannot,
    run_seed,
    scenario_toml,
    soak_scenario,
)
from collabtask.tasks import TaskLibrary

DATA = Path(__file__).parent / "data"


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
    hostile = soak_scenario(7, hostile=3.0, auth=True)
    path = tmp_path / "hostile.toml"
    path.write_text(scenario_toml(hostile))
    assert load_scenario(path) == hostile


def test_run_seed_matches_a_direct_run() -> None:
    result = run_seed(3, 0.3, 5, "verify")
    report = run(soak_scenario(3, vehicles=5, template="verify"), 3, log_events=False)
    assert (result.injected, result.lost, result.duplicated) == (
        report.tasks.injected,
        report.tasks.lost,
        report.tasks.duplicated,
    )
    assert not result.failed
    # A bare task kind has no coupling to break.
    assert report.coupling.checked == 0 and result.violated == 0


def test_run_seed_counts_the_coupling_of_the_default_template() -> None:
    for seed in (0, 1):
        result = run_seed(seed, 0.3, 6, "three-phase")
        report = run(soak_scenario(seed), seed, log_events=False)
        assert report.coupling.checked >= 1
        assert (result.violated, result.violated_unavoidable, result.crossing_violated) == (
            report.coupling.violated,
            report.coupling.violated_unavoidable,
            report.coupling.crossing_violated,
        )
        avoidable = [v.kind for c in report.composites for v in c.violations if not v.unavoidable]
        assert sum(result.violations.values()) == len(avoidable)


def test_an_avoidably_violated_composite_fails_its_seed() -> None:
    assert SeedResult(seed=0, violated=1).failed
    assert not SeedResult(seed=0, violated=2, violated_unavoidable=2).failed
    assert SeedResult(seed=0, violated=2, violated_unavoidable=1).failed
    assert not SeedResult(seed=0, crossing_violated=3).failed  # timing error is not a failure


def test_soak_faults_are_the_ones_that_break_coupling() -> None:
    import math

    for seed in range(30):
        scenario = soak_scenario(seed)
        assert len(scenario.vehicles) >= 6
        assert {i.template for i in scenario.injections} == {"three-phase"}
        first = min(i.time for i in scenario.injections)
        # Everyone on one ring, 45-65 s of flight out at 40 m/s: any spare can stand in.
        for v in scenario.vehicles:
            assert 1800.0 - 1e-6 <= math.hypot(v.at[0], v.at[1]) <= 2600.0 + 1e-6
        losses = [f.time for f in scenario.faults if f.type == "lost"]
        if losses:
            assert 8.0 <= min(losses) - first <= 25.0 + 1e-3
        for p in scenario.network.partitions:
            assert 8.0 <= p.end - p.start <= 30.0 + 1e-3
    assert sum(bool(soak_scenario(s).network.partitions) for s in range(30)) >= 5


SUMMARY_KEYS = {
    "runs",
    "template",
    "injected",
    "completed",
    "retracted",
    "withdrawn",
    "lost",
    "given_up",
    "duplicated",
    "duplicated_unavoidable",
    "violated",
    "violated_unavoidable",
    "violations",
    "crossing_violated",
    "relaxed_alerts",
    "given_back",
    "hostile",
    "failures",
    "seconds",
}


def test_soak_json_summary_of_an_uncoupled_task(capsys: pytest.CaptureFixture[str]) -> None:
    code = cli.main(
        [
            "soak",
            "--seeds",
            "12",
            "--jobs",
            "1",
            "--json",
            "--template",
            "verify",
            "--vehicles",
            "5",
        ]
    )
    out = json.loads(capsys.readouterr().out)
    assert set(out) == SUMMARY_KEYS
    assert out["runs"] == 12 and out["injected"] >= 12 and out["template"] == "verify"
    # Every part is accounted for: flown, retracted before it flew, given up, or lost.
    assert out["injected"] == (out["completed"] + out["withdrawn"] + out["given_up"] + out["lost"])
    assert out["withdrawn"] <= out["retracted"]
    assert 0 <= out["given_back"] <= out["injected"] * 3
    assert (out["violated"], out["violated_unavoidable"], out["violations"]) == (0, 0, {})
    assert out["hostile"] is None
    assert out["failures"] == [] and code == 0


def test_soak_json_summary_counts_the_coupling(capsys: pytest.CaptureFixture[str]) -> None:
    code = cli.main(["soak", "--seeds", "4", "--jobs", "1", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert set(out) == SUMMARY_KEYS and out["template"] == "three-phase"
    # The same seeds run one by one: the summary is their sum, failures exactly theirs.
    results = [run_seed(s, 0.3, 6, "three-phase") for s in range(4)]
    assert out["violated"] == sum(r.violated for r in results)
    assert out["violated_unavoidable"] == sum(r.violated_unavoidable for r in results)
    assert 0 <= out["violated_unavoidable"] <= out["violated"] <= out["injected"] // 3
    assert not any(r.failed for r in results)
    assert out["failures"] == [] and code == 0


def test_a_failing_seed_is_listed_and_makes_the_exit_code_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Seed 2 with --loss 1 draws 90% loss per copy: no task gets through (a real failure,
    # not a stub), and the soak must say so in its summary, its files and its exit code.
    argv = ["soak", "--seeds", "1", "--first", "2", "--loss", "1", "--jobs", "1", "--json"]
    code = cli.main([*argv, "--save-failures", str(tmp_path)])
    out = json.loads(capsys.readouterr().out)
    assert out["lost"] > 0 and out["failures"] == [2]
    assert code == 1
    saved = load_scenario(tmp_path / "soak-2.toml")
    assert saved == soak_scenario(2, loss=1.0)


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
    with pytest.raises(SystemExit):
        cli.main(["soak", "--hostile", "fast"])
    assert "--hostile: expected datagrams/s" in capsys.readouterr().err


def test_soak_refuses_a_kind_that_can_never_perform_its_template(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # Rotorcraft carry retardant, not the three-phase act's payload: every seed would
    # count its whole mission lost, and the figure would say nothing about the protocol.
    assert cli.main(["soak", "--seeds", "1", "--kind", "rotorcraft"]) == 2
    err = capsys.readouterr().err
    assert "--kind: a rotorcraft cannot perform three-phase's 'act': it lacks payload" in err
    assert (
        cli.main(["soak", "--seeds", "1", "--kind", "ucav", "--template", "wildfire-hotspot"]) == 2
    )
    assert "'drop': it lacks retardant" in capsys.readouterr().err
    library = TaskLibrary.default()
    assert kind_cannot(library, "wildfire-hotspot", "rotorcraft") is None
    assert kind_cannot(library, "three-phase", "ground") is None
    assert kind_cannot(library, "three-phase", "simple") is None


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
    assert out["lost"] == 0 and out["duplicated"] == out["duplicated_unavoidable"]
    assert out["given_back"] <= out["injected"] // 10
    # The coupling holds too where it can (issue 11: measured here, fixed in the protocol).
    assert out["violated"] == out["violated_unavoidable"]
    assert out["failures"] == [] and code == 0


def test_soak_seed_2828_a_completion_nobody_heard_is_not_redone() -> None:
    # The 10,000-seed campaign at dffe567 failed this seed: every copy of a Complete
    # was lost and its performer lost before any peer asked (docs/soak.md).  The soak
    # draws other faults since issue 11, so the scenario is kept as it was drawn.
    report = run(load_scenario(DATA / "soak-2828.toml"), 2828, log_events=False)
    assert (report.tasks.injected, report.tasks.retracted) == (2, 1)
    assert report.tasks.duplicated == 0 and report.tasks.lost == 0
    assert report.node_stats.get("drop.semantic", 0) == 0


def _kept_or_declared(name: str, seed: int) -> None:
    report = run(load_scenario(DATA / f"{name}.toml"), seed, log_events=False)
    assert report.tasks.lost == 0 and report.tasks.duplicated == 0
    broken = [
        (c.label, v.detail) for c in report.composites for v in c.violations if not v.unavoidable
    ]
    assert broken == [], broken


def test_soak_seed_3234_a_part_learnt_performed_from_a_record_is_held_fixed() -> None:
    # Authenticated team, hostile 1x: a peer learnt "verify performed" from a record
    # and kept it done but without its time and heading; re-offering act and assess, it
    # planned as if verify had never flown -- act 90 s after it, 45 deg from its
    # heading, by verify's own vehicle -- and declared no relaxation.
    _kept_or_declared("soak-3234", 3234)


def test_soak_seed_1473_a_predecessor_answered_for_but_not_performed_stops_its_successor() -> None:
    # Open team (no keys), hostile 1x: a spoofer answering for verify's lost vehicle
    # kept it "alive", act flew before verify, and verify could never be flown in order
    # again.  The coupling gate asks after a part due earlier until its completion
    # report comes: a sign of life past its time is not a crossing.
    _kept_or_declared("soak-1473", 1473)


def test_soak_seed_651_a_new_lead_of_the_whole_group_keeps_what_was_flown() -> None:
    # Open team, hostile 1x: a peer that took the lead of the whole group carried the
    # parts already performed as done but without their values, and gave assess to
    # act's own vehicle 35 s after act -- no relaxation declared.
    _kept_or_declared("soak-651", 651)


def test_soak_seed_7976_a_value_that_names_no_axis_does_not_blind_the_coupling_gate() -> None:
    # Open team, hostile 1x (the 10,000-seed campaign at 9bce02f): a mutated award put
    # act at "vime" = 80; assess's gate found no time for act, and assess flew first.
    report = run(load_scenario(DATA / "soak-7976.toml"), 7976, log_events=False)
    assert report.tasks.given_up == 0 and report.tasks.lost == 0
    assert report.node_stats.get("drop.bad_award", 0) > 0
    _kept_or_declared("soak-7976", 7976)


def test_soak_ground_seed_20_a_vehicle_parked_near_its_target_leaves_in_time() -> None:
    # `soak --kind ground`, seed 20: v6, re-planned 7.7 m short of act's target, waited
    # there too long to accelerate and gave act back -- then, leading its re-offer, won
    # it again and again (relaxed by 5 s more each time) until the mission's end.  Since
    # ground vehicles drive through a run-in (be2d4ff) the scenario no longer reaches
    # that stall whatever the wait rule; tests/test_flight.py pins the rule itself.
    report = run(load_scenario(DATA / "soak-ground-20.toml"), 20, log_events=False)
    assert (report.tasks.injected, report.tasks.completed, report.tasks.lost) == (9, 9, 0)
    # Nothing had to be relaxed (the loop relaxed act's offset by 5 s more each round).
    assert report.coupling.relaxed_alerts == 0 and report.coupling.violated == 0


def test_soak_inspection_seed_5_a_lost_first_view_is_flown_relaxed_not_given_up() -> None:
    # `soak --template multi-angle-inspection`, seed 5: view-1's vehicle was lost 2 s
    # before the four views crossed; relaxed, view-1 kept "within 2 s" of the three
    # flown (it is the first of those offsets) and was given up.
    report = run(load_scenario(DATA / "soak-inspect-5.toml"), 5, log_events=False)
    assert report.tasks.given_up == 0 and report.tasks.lost == 0
    assert report.coupling.violated == report.coupling.violated_unavoidable == 1
    assert report.coupling.relaxed_alerts >= 1  # declared, in the record


def test_hostile_rate_is_per_second_or_a_multiple_of_the_team() -> None:
    assert hostile_rate("5") == HostileRate(5.0, False, "5")
    assert hostile_rate("1x") == HostileRate(1.0, True, "1x")
    assert hostile_rate("1x").resolve(7.5) == 7.5  # 1x: as much again as the team sends
    assert hostile_rate("2.5").resolve(7.5) == 2.5
    for bad in ("x", "0", "-1x", "fast", "nanx"):
        with pytest.raises(Exception, match="expected"):
            hostile_rate(bad)


def test_soak_hostile_scenario_has_outsiders_and_auth() -> None:
    scenario = soak_scenario(4, hostile=10.0, auth=True)
    assert scenario.security.auth
    assert [(h.type, h.rate, h.member) for h in scenario.hostiles] == [
        ("spoofer", 5.0, True),
        ("malformed", 5.0, False),
    ]
    team = {v.id for v in scenario.vehicles}
    assert scenario.hostiles[0].impersonate in team
    assert not {h.id for h in scenario.hostiles} & team
    # The same seed without attackers is the same team and the same faults.
    clean = soak_scenario(4)
    assert (clean.vehicles, clean.faults, clean.network) == (
        scenario.vehicles,
        scenario.faults,
        scenario.network,
    )


def test_soak_hostile_doubles_the_traffic(capsys: pytest.CaptureFixture[str]) -> None:
    cli.main(["soak", "--seeds", "2", "--jobs", "1", "--json", "--hostile", "1x"])
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert "WITHOUT authentication" not in captured.err
    h = out["hostile"]
    assert set(h) == {"rate", "auth", "sent", "team_sent", "share", "got_through"}
    assert h["rate"] == "1x" and h["auth"] is True
    assert 0.4 <= h["share"] <= 0.6  # as many datagrams as the team's own
    assert h["share"] == round(h["sent"] / (h["sent"] + h["team_sent"]), 4)
    assert out["lost"] == 0


def test_soak_hostile_insecure_team(capsys: pytest.CaptureFixture[str]) -> None:
    cli.main(["soak", "--seeds", "1", "--jobs", "1", "--json", "--hostile", "4", "--insecure"])
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert "WITHOUT authentication" in captured.err
    assert out["hostile"]["auth"] is False and out["hostile"]["rate"] == "4"
    assert out["hostile"]["sent"] > 0


def test_soak_help_shows_the_defaults(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        cli.main(["soak", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for default in (
        "(default three-phase)",
        "(default 6",
        "(default 0.3)",
        "(default 100)",
        "(default 2)",
        "1x doubles it",
        "--insecure",
    ):
        assert default in text, default


def test_a_duplicate_across_a_lasting_partition_is_unavoidable() -> None:
    from types import SimpleNamespace

    from collabtask.sim import Execution, LogEntry, Network, Partition
    from collabtask.sim.soak import _unavoidable

    def scenario(end: float) -> SimpleNamespace:
        split = Partition(start=5.0, end=end, groups=(("v1", "op1"), ("v2",)))
        return SimpleNamespace(network=Network(partitions=(split,)))

    report = SimpleNamespace(
        events=[
            LogEntry(2.0, "v1", "assigned", "op1#1/0", ""),
            LogEntry(20.0, "v2", "assigned", "op1#1/0", ""),
        ],
        executions=[
            Execution(task="op1#1/0", vehicle="v1", time=60.0, incarnation=1),
            Execution(task="op1#1/0", vehicle="v2", time=61.0, incarnation=1),
        ],
    )
    assert _unavoidable(scenario(58.0), report, 5.0) == 1  # healed within t_status
    assert _unavoidable(scenario(50.0), report, 5.0) == 0  # 10 s to resolve it


def test_a_duplicate_after_a_performer_lost_before_anyone_learnt_of_it_is_unavoidable() -> None:
    from types import SimpleNamespace

    from collabtask.sim import Execution, Fault, LogEntry, Network
    from collabtask.sim.soak import _unavoidable

    def report(witness: bool) -> SimpleNamespace:
        events = [
            LogEntry(2.0, "v1", "assigned", "op1#1/0", ""),
            LogEntry(60.0, "v1", "TaskCompleted", "op1#1/0", ""),
            LogEntry(100.0, "v2", "assigned", "op1#1/0", ""),
        ]
        if witness:
            events.insert(2, LogEntry(60.1, "v3", "TaskCompleted", "op1#1/0", ""))
        return SimpleNamespace(
            events=events,
            executions=[
                Execution(task="op1#1/0", vehicle="v1", time=60.0, incarnation=1),
                Execution(task="op1#1/0", vehicle="v2", time=130.0, incarnation=1),
            ],
        )

    lost = SimpleNamespace(network=Network(), faults=(Fault(type="lost", vehicle="v1", time=64.0),))
    alive = SimpleNamespace(network=Network(), faults=())
    assert _unavoidable(lost, report(witness=False), 5.0) == 1  # nobody left who knew
    assert _unavoidable(lost, report(witness=True), 5.0) == 0  # v3 knew: should have said
    assert _unavoidable(alive, report(witness=False), 5.0) == 0  # v1 could have answered


def test_a_team_too_small_for_its_template_is_refused_in_one_line_that_says_why(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code = cli.main(["soak", "--seeds", "1", "--vehicles", "2", "--template", "three-phase"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1, err
    assert "three-phase" in err and "at least 3" in err and "got 2" in err


def test_soak_seed_3993_a_part_reported_performed_before_its_time_is_not_believed() -> None:
    # Open team, hostile 1x: a spoofer replayed a captured award as the completion
    # report of act, 44 s before its time and just before act's vehicle was lost; the
    # team took act as flown and it never was (a lost part).
    # (The hostile traffic is drawn from the captured datagrams, so a change of the
    # wire -- the seals of 6058 below -- redraws it: the forged report itself is
    # test_node_versions' test_a_completion_reported_long_before_its_awarded_time_...)
    _kept_or_declared("soak-3993", 3993)


def test_soak_seed_4711_a_record_whose_tasks_are_not_its_templates_is_refused() -> None:
    # Open team, hostile 1x: a mutated record made assess need "s%nsor"; its lead's
    # higher epoch made that every node's plan, nobody could bid on assess again, and
    # the mission was lost.  Each node decomposes the request itself and compares.
    report = run(load_scenario(DATA / "soak-4711.toml"), 4711, log_events=False)
    assert report.node_stats.get("drop.bad_record", 0) > 0
    _kept_or_declared("soak-4711", 4711)


@pytest.mark.parametrize("seed", [6058, 6197])
def test_soak_seeds_6058_6197_no_mutated_copy_retracts_a_mission_its_operator_kept(
    seed: int,
) -> None:
    # Open team, hostile 1x: a spoofer's Retract under one member's id and an
    # outsider's mutated copy under another's made two witnesses, and a whole
    # mission was withdrawn (3 parts lost at 593409e).  A sealed task's retraction needs its secret.
    report = run(load_scenario(DATA / f"soak-{seed}.toml"), seed, log_events=False)
    assert report.node_stats.get("drop.unproven_retract", 0) > 0
    _kept_or_declared(f"soak-{seed}", seed)
