"""Hypothesis stateful tests of a team: real nodes, a virtual clock, faults chosen by Hypothesis.

A :class:`TeamMachine` drives real :class:`collabtask.protocol.Node` objects --
vehicles bidding with :class:`collabtask.vehicles.VehicleBidder` on static
states and one console ``op`` -- over the hand-driven network of
``tests/_harness.py``.  Hypothesis picks a sequence of rules: vehicles join,
are lost, restart with no memory; the loss rate changes, a partition starts
or heals; time advances; the console injects single tasks and the paper's
three-phase mission, retracts and modifies them.

Invariants checked after every step:

* no exception escapes any node call (a rule would fail);
* ``drop.semantic`` stays 0 on every node ever created: honest traffic is
  never rejected as nonsense;
* an executable task (at one version: its location) is performed more than
  once only by two vehicles a partition separated from before the later of
  their awards until (within ``t_status`` of) the earlier performance -- the
  caveat of the paper's Claim 2, as ``collabtask soak`` counts it.

At the end (``teardown``) the network heals, the loss stops, lost vehicles
come back (fresh) until at least four are alive, and the team runs long
enough for every injected, not retracted task to be performed at its latest
version (paper Section 2: tasks are never dropped while a vehicle can do
them).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import (
    RuleBasedStateMachine,
    initialize,
    invariant,
    precondition,
    rule,
)

from _harness import Net
from collabtask.protocol import (
    Node,
    NodeConfig,
    TaskAssigned,
    TaskCompleted,
    TaskReleased,
    TaskRequest,
)

# Short peer timeouts keep the interesting recoveries (challenge, claim,
# re-offer) inside a few dozen simulated seconds.
CONFIG = NodeConfig(t_peer=12.0)
GRACE = CONFIG.t_status
"""How long after a partition heals its two sides may still not have heard each other."""
MAX_VEHICLES = 6
SPOTS = (
    (0.0, 0.0, 0.0),
    (3000.0, 500.0, 90.0),
    (-2500.0, 1500.0, 180.0),
    (1000.0, -3000.0, 270.0),
    (-1500.0, -2000.0, 45.0),
    (2500.0, 2500.0, 225.0),
)
"""Start positions (x, y, heading) of v1..v6: a few km apart, every target within reach."""
TARGETS = ((1500.0, 1000.0), (-1000.0, -500.0), (500.0, 2500.0), (-2000.0, 2000.0))
SINGLE = ("verify", "act", "assess", "survey", "goto")
SIZES = {"three-phase": 3}


@dataclass
class Partition:
    start: float
    side: frozenset[str]
    end: float = float("inf")

    def separates(self, a: str, b: str) -> bool:
        return (a in self.side) != (b in self.side)


@dataclass(frozen=True)
class Run:
    """One performance: ``vehicle`` performed ``task`` at ``location`` at ``time``."""

    task: str
    location: tuple[float, float]
    vehicle: str
    time: float
    assigned: float
    """Since when this vehicle (this incarnation) held, without a release, the assignment
    of this task at this location that it performed."""
    incarnation: int


class TeamNet(Net):
    """The harness network, also remembering what each performance was assigned (location, time)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.assignment: dict[tuple[str, str], TaskAssigned] = {}
        self.held_since: dict[tuple[str, str, tuple[float, float]], float] = {}
        """(task, node@incarnation, location) -> start of the assignment it holds now."""
        self.runs: list[Run] = []
        self.every_node: list[Node] = []
        self.incarnation: dict[str, int] = {}
        self.ended: dict[tuple[str, int], float] = {}
        """(node, incarnation) -> when it was lost or replaced by a fresh restart."""
        self.learned: dict[tuple[str, str, float], list[tuple[str, int, float]]] = defaultdict(list)
        """(task id, vehicle, performance time) -> (node, incarnation, when) of every node
        that learned of that performance."""

    def add(self, node: Node) -> Node:
        self.every_node.append(node)
        if node.id in self.incarnation:
            key = (node.id, self.incarnation[node.id])
            self.ended.setdefault(key, self.now)
        self.incarnation[node.id] = self.incarnation.get(node.id, -1) + 1
        return super().add(node)

    def kill(self, node_id: str) -> None:
        self.ended.setdefault((node_id, self.incarnation[node_id]), self.now)
        super().kill(node_id)

    def _pump(self, nid: str) -> None:
        seen = len(self.events)
        super()._pump(nid)
        for t, who, ev in self.events[seen:]:
            if isinstance(ev, TaskAssigned):
                self.assignment[(who, ev.task_id)] = ev
                key = (ev.task_id, f"{who}@{self.incarnation[who]}", ev.task.location)
                self.held_since.setdefault(key, t)
            elif isinstance(ev, TaskReleased):
                holder = f"{who}@{self.incarnation[who]}"
                for key in [k for k in self.held_since if k[:2] == (ev.task_id, holder)]:
                    del self.held_since[key]
            elif isinstance(ev, TaskCompleted):
                performance = (ev.task_id, ev.vehicle, float(ev.time))
                self.learned[performance].append((who, self.incarnation[who], t))

    def _execute(self, nid: str, task_id: str, t: float) -> None:
        done = len(self.executed)
        super()._execute(nid, task_id, t)
        if len(self.executed) > done:
            loc = self.assignment[(nid, task_id)].task.location
            inc = self.incarnation[nid]
            since = self.held_since[(task_id, f"{nid}@{inc}", loc)]
            self.runs.append(Run(task_id, loc, nid, t, since, inc))


class TeamMachine(RuleBasedStateMachine):
    """A console and up to six UCAVs under faults Hypothesis chooses (module docstring)."""

    def __init__(self) -> None:
        super().__init__()
        self.net = TeamNet(delay=0.02, drop=self._drop)
        self.partitions: list[Partition] = []
        self.groups: dict[str, tuple[str, tuple[float, float]]] = {}
        """Injected, not retracted group -> (template, latest location)."""
        self.retracted: set[str] = set()
        self.lost: set[str] = set()

    # ---- the network's drop predicate: an open partition cuts its two sides apart

    def _drop(self, kind: str, sender: str, dest: str, t: float) -> bool:
        p = self.partitions[-1] if self.partitions else None
        return p is not None and p.end == float("inf") and p.separates(sender, dest)

    def _vehicles(self) -> list[str]:
        return sorted(n for n in self.net.nodes if n != "op")

    def _alive(self) -> list[str]:
        return [v for v in self._vehicles() if v in self.net.alive]

    def _spawn(self, vid: str) -> None:
        x, y, h = SPOTS[int(vid[1:]) - 1]
        self.net.vehicle(vid, x, y, h, config=CONFIG)
        self.lost.discard(vid)

    # ---- rules

    @initialize(n=st.integers(min_value=2, max_value=4), seed=st.integers(0, 2**16))
    def team(self, n: int, seed: int) -> None:
        self.net.rng.seed(seed)
        for i in range(1, n + 1):
            self._spawn(f"v{i}")
        self.net.console("op", config=CONFIG)

    @precondition(lambda self: len(self.net.nodes) - 1 < MAX_VEHICLES)
    @rule()
    def join(self) -> None:
        self._spawn(f"v{len(self.net.nodes)}")  # op is one of the nodes: next free index

    @precondition(lambda self: bool(self._alive()))
    @rule(i=st.integers(min_value=0))
    def lose(self, i: int) -> None:
        alive = self._alive()
        vid = alive[i % len(alive)]
        self.net.kill(vid)
        self.lost.add(vid)

    @rule(i=st.integers(min_value=0))
    def restart_fresh(self, i: int) -> None:
        """A vehicle (lost or not) comes back as a new node with no memory, same id."""
        vehicles = self._vehicles()
        self._spawn(vehicles[i % len(vehicles)])

    @rule(loss=st.sampled_from((0.0, 0.1, 0.2, 0.3)))
    def set_loss(self, loss: float) -> None:
        self.net.loss = loss

    @precondition(lambda self: not self.partitions or self.partitions[-1].end < float("inf"))
    @rule(mask=st.integers(min_value=1, max_value=2**7 - 2))
    def partition_starts(self, mask: int) -> None:
        names = ["op", *self._vehicles()]
        side = frozenset(n for k, n in enumerate(names) if mask >> k & 1)
        self.partitions.append(Partition(self.net.now, side))

    @precondition(lambda self: bool(self.partitions) and self.partitions[-1].end == float("inf"))
    @rule()
    def partition_heals(self) -> None:
        self.partitions[-1].end = self.net.now

    @rule(dt=st.sampled_from((0.5, 2.0, 5.0, 15.0, 40.0)))
    def advance(self, dt: float) -> None:
        self.net.run_until(self.net.now + dt)

    def _inject(self, template: str, where: tuple[float, float]) -> None:
        gid = self.net.inject("op", template, where)
        self.groups[gid] = (template, where)

    @precondition(lambda self: len(self.groups) + len(self.retracted) < 8)
    @rule(template=st.sampled_from(SINGLE), where=st.sampled_from(TARGETS))
    def inject_single(self, template: str, where: tuple[float, float]) -> None:
        self._inject(template, where)

    # Retract only with two or more tasks pending, so that most runs end with work to check.
    @precondition(lambda self: len(self.groups) >= 2)
    @rule(i=st.integers(min_value=0))
    def retract(self, i: int) -> None:
        gid = sorted(self.groups)[i % len(self.groups)]
        self.net.call("op", lambda n, now: n.retract(gid, now))
        del self.groups[gid]
        self.retracted.add(gid)

    # ---- invariants

    @invariant()
    def honest_traffic_is_never_rejected_as_nonsense(self) -> None:
        for node in self.net.every_node:
            assert node.stats["drop.semantic"] == 0, (node.id, dict(node.stats))

    @invariant()
    def no_node_ever_hits_an_internal_error(self) -> None:
        for node in self.net.every_node:
            assert node.stats["error.internal"] == 0, (node.id, dict(node.stats))

    @invariant()
    def a_task_is_performed_twice_only_across_a_partition(self) -> None:
        by_task: dict[tuple[str, tuple[float, float]], list[Run]] = defaultdict(list)
        for r in self.net.runs:
            by_task[(r.task, r.location)].append(r)
        for runs in by_task.values():
            for k, a in enumerate(runs):
                for b in runs[k + 1 :]:
                    assert self._unavoidable(a, b), (
                        f"duplicate not explained by a partition: {a} {b}"
                    )

    def assert_invariants(self) -> None:
        """Every invariant above, as Hypothesis checks them after each step."""
        self.honest_traffic_is_never_rejected_as_nonsense()
        self.no_node_ever_hits_an_internal_error()
        self.a_task_is_performed_twice_only_across_a_partition()

    def _unavoidable(self, a: Run, b: Run) -> bool:
        """Whether the second performance could not have been prevented (``a`` is the earlier).

        Either a partition separated the two performers from before the later
        award until (within ``GRACE``, inclusive, of) the earlier performance
        (Claim 2's caveat), or the earlier
        performer was lost or restarted with no memory before the later award
        and no node that had learned of its performance by then outlived it to
        say so (the only witnesses are gone: a lost vehicle's work is redone).
        Nodes that learn of the task only from the later performance are no
        witnesses of the earlier one.
        """
        net = self.net
        end = net.ended.get((a.vehicle, a.incarnation), float("inf"))
        if end <= b.assigned and not any(
            (n, k) != (a.vehicle, a.incarnation)
            and learned_at <= b.assigned
            and net.ended.get((n, k), float("inf")) > b.assigned
            for n, k, learned_at in net.learned[(a.task, a.vehicle, float(a.time))]
        ):
            return True
        if a.vehicle == b.vehicle:
            return False
        later_award = max(a.assigned, b.assigned)
        first_run = min(a.time, b.time)
        return any(
            start <= later_award and end + GRACE >= first_run
            for start, end in self._cut_off(a.vehicle, b.vehicle)
        )

    def _cut_off(self, a: str, b: str) -> list[tuple[float, float]]:
        """The spans during which partitions kept ``a`` and ``b`` apart.

        Partitions that separate them are joined when the next starts within
        ``GRACE`` of the previous one's end: two sides need a status report
        to resynchronise, and in a shorter gap (the machine can heal and cut
        at the same instant) none need have got through.
        """
        spans: list[tuple[float, float]] = []
        for p in sorted(self.partitions, key=lambda p: p.start):
            if not p.separates(a, b):
                continue
            if spans and p.start < spans[-1][1] + GRACE:
                spans[-1] = (spans[-1][0], max(spans[-1][1], p.end))
            else:
                spans.append((p.start, p.end))
        return spans

    def teardown(self) -> None:
        """Heal, stop the loss, bring the team back to four vehicles, and check nothing was lost."""
        if not self.net.nodes:  # initialize never ran (Hypothesis gave up early)
            return
        if self.partitions and self.partitions[-1].end == float("inf"):
            self.partitions[-1].end = self.net.now
        self.net.loss = 0.0
        for vid in sorted(self.lost):
            if len(self._alive()) >= 4:
                break
            self._spawn(vid)
        while len(self._alive()) < 4:
            self._spawn(f"v{len(self.net.nodes)}")
        self.net.run_until(self.net.now + 400.0)
        self.assert_invariants()
        performed = {(r.task, r.location) for r in self.net.runs}
        missing = [
            f"{gid}/{i} at {where}"
            for gid, (template, where) in sorted(self.groups.items())
            for i in range(SIZES.get(template, 1))
            if (f"{gid}/{i}", where) not in performed
        ]
        assert not missing, f"injected, not retracted, never performed: {missing}"


class ModifyingTeamMachine(TeamMachine):
    """The same team and faults; the console also modifies (moves) tasks underway."""

    @precondition(lambda self: bool(self.groups))
    @rule(i=st.integers(min_value=0), where=st.sampled_from(TARGETS))
    def modify(self, i: int, where: tuple[float, float]) -> None:
        gid = sorted(self.groups)[i % len(self.groups)]
        template, old = self.groups[gid]
        if where == old:  # a modification moves the task (a new version at a new place)
            where = (old[0] + 700.0, old[1] - 400.0)
        self.net.call("op", lambda n, now: n.modify(gid, TaskRequest(template, where), now))
        self.groups[gid] = (template, where)


class ThreePhaseTeamMachine(ModifyingTeamMachine):
    """The same team and faults, also injecting the paper's coupled three-phase mission."""

    @precondition(lambda self: len(self.groups) + len(self.retracted) < 8)
    @rule(where=st.sampled_from(TARGETS))
    def inject_three_phase(self, where: tuple[float, float]) -> None:
        self._inject("three-phase", where)


SETTINGS = settings(
    max_examples=35,
    stateful_step_count=40,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
TeamMachine.TestCase.settings = SETTINGS
ModifyingTeamMachine.TestCase.settings = SETTINGS
ThreePhaseTeamMachine.TestCase.settings = SETTINGS
test_team_with_single_tasks_under_random_faults = TeamMachine.TestCase
test_team_with_modified_tasks_under_random_faults = ModifyingTeamMachine.TestCase
test_team_with_three_phase_missions_under_random_faults = ThreePhaseTeamMachine.TestCase


# ---- protocol bugs the machines found, replayed step by step (deterministic).
# Strict: once the protocol is fixed these pass and the marks must go.


def _replay(steps: str, *, n: int = 2, seed: int = 7498) -> ThreePhaseTeamMachine:
    machine = ThreePhaseTeamMachine()
    machine.team(n=n, seed=seed)
    for line in steps.split(";"):
        name, _, arg = line.strip().partition(" ")
        kwargs = eval(f"dict({arg})")
        getattr(machine, name)(**kwargs)
        # A replay is a test only if it checks what the machine's run checked.
        machine.assert_invariants()
    machine.teardown()
    return machine


_PREFIX = (
    "restart_fresh i=175; join; join; advance dt=0.5; advance dt=15.0; set_loss loss=0.3;"
    "advance dt=0.5; lose i=7688421; advance dt=0.5; advance dt=0.5;"
    "inject_three_phase where=(1500.0, 1000.0); join"
)


def test_replay_a_modify_during_a_round_is_performed_only_at_the_new_location() -> None:
    # Found by the machine above: a Modify reached the leading v1 mid-round while v6
    # claimed the new version; both led at group epoch 0 and v1 flew one role at the
    # old target.  Each version now leads in its own epoch range and a Modify ends
    # the old version's round.
    _replay(
        _PREFIX + "; partition_starts mask=2; inject_three_phase where=(500.0, 2500.0);"
        "partition_heals; advance dt=0.5; join; retract i=3; advance dt=0.5; set_loss loss=0.0;"
        "inject_three_phase where=(500.0, 2500.0); modify i=0, where=(-1000.0, -500.0)"
    )


def test_replay_a_task_whose_every_witness_is_lost_is_performed_again_only_when_no_witness_is_left() -> (
    None
):
    # Found in CI: v4 assessed op#..2 at t=45 while a partition kept the news from op;
    # v1, v2 and v4 (all who knew) were lost at t=82, the fresh team re-offered the
    # task from op's record and v4 performed it again at t=150 -- the unavoidable
    # case (no witness left), which the machine's oracle once refused because op and
    # the fresh vehicles learned of the *second* performance.  Since the coupling
    # gate, no part of a three-phase mission is flown while its coupled parts are cut
    # off and silent: nothing is performed before the losses, and the fresh team
    # performs every part exactly once, after them.
    machine = _replay(
        "partition_starts mask=87; inject_three_phase where=(1500.0, 1000.0); advance dt=0.5;"
        "restart_fresh i=45356; inject_three_phase where=(1500.0, 1000.0); advance dt=0.5;"
        "lose i=3251280; advance dt=40.0; restart_fresh i=718;"
        "inject_three_phase where=(500.0, 2500.0); partition_heals;"
        "inject_three_phase where=(1500.0, 1000.0); restart_fresh i=19852; advance dt=0.5;"
        "lose i=26; partition_starts mask=1; advance dt=0.5; partition_heals;"
        "partition_starts mask=86; advance dt=40.0; lose i=2001; lose i=306; lose i=3478;"
        "advance dt=5.0; partition_heals; advance dt=0.5; advance dt=0.5; advance dt=0.5",
        n=4,
        seed=14708,
    )
    # With ranked claims (issue 14) the missions run earlier: v2 flies op#..4/0 at
    # t=80, its coupled parts assigned, and is lost at 82 with every vehicle that
    # could have heard it -- the unavoidable case again, which the machine's oracle
    # accepts.  So: every task is performed, and one is performed again only when its
    # performer was lost within t_status of performing it, before the re-award.
    by_task: dict[str, list[Run]] = {}
    for r in machine.net.runs:
        by_task.setdefault(r.task, []).append(r)
    assert len(by_task) == 12
    for task, rs in by_task.items():
        first, *again = sorted(rs, key=lambda r: r.time)
        assert len(again) <= 1, task
        if again:
            ended = machine.net.ended[(first.vehicle, first.incarnation)]
            assert first.time < ended <= first.time + 5.0 < again[0].assigned, task


def test_replay_a_modification_known_only_to_the_lost_and_the_console_is_still_led() -> None:
    # Found by the machine: op's Modify reached only v2 and v5, both lost before leading it;
    # the team went on with the old version and op (acknowledged, silent) never said more.
    # A version nobody is seen leading for t_peer is now claimed (a console repeats it).
    _replay(
        "partition_starts mask=82; inject_three_phase where=(1500.0, 1000.0); "
        "inject_three_phase where=(-1000.0, -500.0); "
        "inject_single template='act', where=(-2000.0, 2000.0); "
        "modify i=66, where=(-2000.0, 2000.0); join; set_loss loss=0.3; lose i=103; "
        "advance dt=2.0; set_loss loss=0.3; "
        "inject_three_phase where=(-1000.0, -500.0); "
        "lose i=4_320_865_268_987_581_693_952; join; set_loss loss=0.2; "
        "advance dt=2.0; set_loss loss=0.1; partition_heals; "
        "inject_three_phase where=(1500.0, 1000.0); partition_starts mask=65; "
        "lose i=4324455; inject_single template='verify', where=(-1000.0, -500.0); "
        "modify i=7038349, where=(-2000.0, 2000.0); partition_heals; advance dt=0.5; "
        "partition_starts mask=1; partition_heals; partition_starts mask=1; "
        "restart_fresh i=5198203; lose i=218; restart_fresh i=193; partition_heals; "
        "inject_single template='act', where=(-2000.0, 2000.0); "
        "partition_starts mask=51; restart_fresh i=16740; restart_fresh i=321; "
        "lose i=43_496_012_077; lose i=1847",
        n=4,
        seed=270,
    )


def test_replay_a_completion_at_a_newer_versions_epoch_is_not_applied_to_ours() -> None:
    # Found by the machine: a Complete for version 2's task 0 (carried over as done) marked
    # version 1's different task 0 done at a node that had not heard of version 2, and
    # version 3, asking for that task again, was never performed.
    _replay(
        "advance dt=0.5; restart_fresh i=212229; "
        "inject_single template='survey', where=(-1000.0, -500.0); "
        "restart_fresh i=4_611_686_018_427_387_903; advance dt=5.0; "
        "inject_single template='verify', where=(-1000.0, -500.0); "
        "inject_single template='goto', where=(500.0, 2500.0); "
        "inject_three_phase where=(1500.0, 1000.0); join; "
        "modify i=204, where=(-1000.0, -500.0); advance dt=2.0; restart_fresh i=16325; "
        "inject_single template='assess', where=(-2000.0, 2000.0); advance dt=40.0; "
        "modify i=102519221, where=(-1000.0, -500.0); "
        "modify i=334, where=(1500.0, 1000.0); "
        "inject_single template='verify', where=(-2000.0, 2000.0); retract i=875; "
        "retract i=4300415; join; advance dt=2.0; "
        "inject_single template='goto', where=(1500.0, 1000.0); retract i=65466897; "
        "modify i=180, where=(-1000.0, -500.0); restart_fresh i=3640; advance dt=2.0; "
        "inject_three_phase where=(-2000.0, 2000.0); advance dt=0.5; advance dt=15.0; "
        "modify i=432, where=(-2000.0, 2000.0); "
        "modify i=38419778, where=(-1000.0, -500.0); "
        "modify i=4_545_314_123, where=(-2000.0, 2000.0); advance dt=40.0; "
        "retract i=1222193; restart_fresh i=2; restart_fresh i=240; "
        "restart_fresh i=101654; modify i=20236, where=(-1000.0, -500.0); "
        "restart_fresh i=313375",
        n=4,
        seed=744,
    )


def test_replay_a_fresh_lead_at_an_old_epoch_learns_the_task_was_done() -> None:
    # Found by the machine: op, cut off since its TaskOffer, acknowledged a fresh vehicle
    # that solicited the task at epoch 0 although the team had performed it at epoch 1;
    # the witnesses ignored the stale record.  They now answer it with theirs.
    _replay(
        "set_loss loss=0.3; inject_three_phase where=(500.0, 2500.0); "
        "restart_fresh i=158999; advance dt=0.5; lose i=175456; restart_fresh i=1172; "
        "advance dt=0.5; lose i=5140; "
        "inject_single template='verify', where=(-1000.0, -500.0); "
        "inject_single template='goto', where=(-1000.0, -500.0); "
        "inject_single template='act', where=(-2000.0, 2000.0); "
        "partition_starts mask=106; set_loss loss=0.0; "
        "restart_fresh i=95_355_289_650_981; partition_heals; join; "
        "inject_single template='act', where=(-2000.0, 2000.0); "
        "inject_three_phase where=(-1000.0, -500.0); set_loss loss=0.2; "
        "partition_starts mask=113; join; restart_fresh i=368; join; advance dt=0.5; "
        "set_loss loss=0.0; lose i=17106910; inject_three_phase where=(500.0, 2500.0); "
        "modify i=1935, where=(1500.0, 1000.0); modify i=3286, where=(1500.0, 1000.0); "
        "inject_three_phase where=(1500.0, 1000.0); advance dt=40.0; join; "
        "lose i=6557; restart_fresh i=62_902_501_811; lose i=814; "
        "restart_fresh i=616675047; lose i=713844; set_loss loss=0.3; lose i=1322726",
        n=2,
        seed=2733,
    )


def test_replay_a_duplicate_across_a_partition_counts_from_the_award_acted_on() -> None:
    # Found by the machine (an oracle bug): v5 released op#..6/1 at t=20, was awarded it
    # again at t=71 while a partition cut it off from v4, and both performed it.  The
    # oracle compared the partition with v5's first award, not the one it acted on.
    _replay(
        "inject_three_phase where=(-1000.0, -500.0); advance dt=15.0; "
        "inject_single template='act', where=(-2000.0, 2000.0); join; "
        "inject_three_phase where=(1500.0, 1000.0); restart_fresh i=3003980; "
        "partition_starts mask=90; modify i=590, where=(1500.0, 1000.0); "
        "partition_heals; restart_fresh i=5842182; "
        "inject_three_phase where=(-1000.0, -500.0); "
        "inject_single template='verify', where=(-1000.0, -500.0); set_loss loss=0.1; "
        "inject_three_phase where=(-2000.0, 2000.0); retract i=65535; join; "
        "inject_single template='act', where=(1500.0, 1000.0); restart_fresh i=743; "
        "partition_starts mask=53; lose i=251166; "
        "modify i=976, where=(-2000.0, 2000.0); "
        "modify i=71266, where=(-1000.0, -500.0); partition_heals; advance dt=40.0; "
        "partition_starts mask=97; retract i=1455; retract i=15735; "
        "inject_single template='survey', where=(1500.0, 1000.0); advance dt=2.0; "
        "advance dt=40.0",
        n=4,
        seed=6932,
    )


def test_replay_partitions_back_to_back_keep_two_sides_apart() -> None:
    # Found by the single-task machine (an oracle bug): v2 was cut off from 5 s to 20 s
    # and again from the same instant on, led and flew its own copy; the oracle took
    # the two partitions apart and called the duplicate avoidable.
    machine = _replay(
        "inject_single template='assess', where=(500.0, 2500.0); advance dt=5.0; "
        "inject_single template='assess', where=(-2000.0, 2000.0); "
        "inject_single template='assess', where=(1500.0, 1000.0); "
        "inject_single template='act', where=(1500.0, 1000.0); "
        "partition_starts mask=36; advance dt=15.0; partition_heals; "
        "partition_starts mask=99; "
        "inject_single template='goto', where=(500.0, 2500.0); "
        "inject_single template='act', where=(-1000.0, -500.0); "
        "inject_single template='assess', where=(-1000.0, -500.0); partition_heals; "
        "inject_single template='goto', where=(-2000.0, 2000.0); "
        "partition_starts mask=107; advance dt=15.0; advance dt=40.0",
        n=3,
        seed=30,
    )
    runs = [r for r in machine.net.runs if r.task.endswith(".2/0")]
    assert len(runs) == 2 and machine._cut_off(runs[0].vehicle, runs[1].vehicle)
