"""Bids that cannot win: the lead's ceiling, the bidders' floors, and claims nearest first.

A single task's solicitation names what the lead's own bid would cost as the
award; a bidder whose cost floor (straight line, top speed) already exceeds it
does not bid.  The award must be the one every bid would have given.
"""

from __future__ import annotations

import math
import random

import msgspec
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from _harness import Net
from collabtask.costs import Axis, CostFunction, decode_cost, encode_cost
from collabtask.protocol import NodeConfig, Solicitation, TaskAssigned
from collabtask.protocol._claim import claim_place, claim_rank, offer_backoff
from collabtask.protocol._wire import task_from_wire
from collabtask.tasks import Commitment, TaskLibrary
from collabtask.vehicles import Preferences, VehicleBidder, VehicleState, vehicle_kind

KINDS = ("ucav", "fixed-wing", "rotorcraft", "ground")


def _task(x: float, y: float, now: float, kind: str = "verify") -> object:
    dec = TaskLibrary.default().decompose(kind, (x, y), now=now)
    return dec.tasks[0]


@settings(max_examples=150, deadline=None)
@given(
    kind=st.sampled_from(KINDS),
    pose=st.tuples(st.floats(-4000, 4000), st.floats(-4000, 4000), st.floats(0, 359.9)),
    target=st.tuples(st.floats(-3000, 3000), st.floats(-3000, 3000)),
    now=st.floats(0.0, 50.0),
    pending=st.integers(0, 2),
    weights=st.tuples(st.floats(0.0, 3.0), st.floats(0.0, 10.0), st.floats(0.0, 2.0)),
    seed=st.integers(0, 10_000),
)
def test_no_sample_of_a_bid_is_below_its_floor_nor_any_arrival_before_its_floor(
    kind: str,
    pose: tuple[float, float, float],
    target: tuple[float, float],
    now: float,
    pending: int,
    weights: tuple[float, float, float],
    seed: int,
) -> None:
    k = vehicle_kind(kind)
    state = VehicleState.full(k, *pose, time=now)
    prefs = Preferences(fuel_weight=weights[0], distance_weight=weights[1], wait_weight=weights[2])
    bidder = VehicleBidder(k, lambda: state, preferences=prefs)
    rng = random.Random(seed)
    commitments = []
    for n in range(pending):
        t = _task(rng.uniform(-2000, 2000), rng.uniform(-2000, 2000), now)
        values = {"time": now + 40.0 * (n + 1), "heading": float(rng.randrange(0, 360, 45))}
        commitments.append(Commitment(f"c/{n}", t, values))  # type: ignore[arg-type]
    task = _task(*target, now)
    cf = bidder.cost(task, now=now, commitments=commitments)  # type: ignore[arg-type]
    floor = bidder.cost_floor(task, now=now, commitments=commitments)  # type: ignore[arg-type]
    if cf is None:
        assert floor is None
        return
    assert floor is not None and floor >= 0.0
    finite = cf.values[np.isfinite(cf.values)]
    if finite.size:
        assert floor <= float(finite.min()) * (1 + 1e-12) + 1e-9
    arrival = bidder.arrival_floor(task, now=now, commitments=commitments)  # type: ignore[arg-type]
    heads = np.arange(0.0, 360.0, 45.0)
    earliest = bidder.earliest_arrival(task, heads, now=now, commitments=commitments)  # type: ignore[arg-type]
    assert arrival is not None and arrival <= float(earliest.min()) + 1e-9


@settings(max_examples=200, deadline=None)
@given(
    values=st.lists(st.one_of(st.floats(0.0, 1e6), st.just(math.inf)), min_size=4, max_size=4),
    encoding=st.sampled_from(["grid16", "grid8"]),
)
def test_a_decoded_bid_is_never_below_the_margin_bidders_allow_for(
    values: list[float], encoding: str
) -> None:
    # BidderRole.cannot_win compares min(floor, 65504) x (1 - 2**-10) - 1e-6 with
    # the ceiling: that must be below what the lead decodes.
    axes = (Axis("time", 0.0, 1.0, 2), Axis("heading", 0.0, 90.0, 2, periodic=True))
    cf = CostFunction(axes, np.array(values).reshape(2, 2))
    if not cf.feasible():
        return
    got = decode_cost(axes, encode_cost(cf, encoding), encoding)
    true_min = float(cf.values[np.isfinite(cf.values)].min())
    assert float(got.values.min()) >= min(true_min, 65504.0) * (1.0 - 2.0**-10) - 1e-6


def _spread_team(seed: int, n: int) -> tuple[Net, dict[str, VehicleState]]:
    rng = random.Random(seed)
    net = Net(seed=seed)
    states = {}
    cfg = NodeConfig(claim_team=n)
    for i in range(n):
        vid = f"v{i:02d}"
        x, y, h = rng.uniform(-4000, 4000), rng.uniform(-4000, 4000), float(rng.randrange(360))
        net.vehicle(vid, x, y, h, config=cfg)
        states[vid] = VehicleState.full(vehicle_kind("ucav"), x, y, h)
    net.console("op")
    return net, states


def test_the_award_is_the_one_every_bid_would_have_given() -> None:
    quiet = [_award_against_every_bid(seed) for seed in range(8)]
    # 28 of the 120 that do not lead keep quiet here: a ucav turns wide, so even a
    # lead near the target often bids dear.
    assert sum(quiet) >= 15


def _award_against_every_bid(seed: int) -> int:
    """One team: the award checked against every vehicle's bid; how many kept quiet."""
    net, states = _spread_team(seed, 16)
    rng = random.Random(100 + seed)
    target = (rng.uniform(-1500, 1500), rng.uniform(-1500, 1500))
    gid = net.inject("op", "verify", target)
    net.run_until(5)
    (sol,) = [s for s in net.sent if s.kind == "Solicitation"]
    assert isinstance(sol.body, Solicitation)
    assert sol.body.ceiling is not None  # a single task, bid at once: the lead names it
    task = task_from_wire(sol.body.record.tasks[0])
    bidders = {s.sender for s in net.sent if s.kind == "Bid"}
    assert sol.sender in bidders
    # Every vehicle's bid, priced offline as it would have gone out (static vehicles).
    cheapest: dict[str, float] = {}
    for vid, state in states.items():
        cf = VehicleBidder(vehicle_kind("ucav"), lambda s=state: s).cost(
            task, now=sol.time, commitments=[]
        )
        if cf is not None and cf.feasible():
            wire = decode_cost(task.axes, encode_cost(cf, "grid16"), "grid16")
            cheapest[vid] = float(wire.values.min())
    best = min(cheapest.values())
    assert sol.body.ceiling >= best
    for vid in states.keys() - bidders:
        assert cheapest.get(vid, math.inf) > sol.body.ceiling  # only losers kept quiet
    awarded = [
        (nid, ev)
        for _, nid, ev in net.events
        if isinstance(ev, TaskAssigned) and ev.task_id == f"{gid}/0"
    ]
    assert len(awarded) == 1
    winner = awarded[0][0]
    assert cheapest[winner] == pytest.approx(best, rel=1e-12)
    return len(states) - len(bidders)


def test_a_lead_whose_own_bid_is_declined_asks_everyone_again_at_once() -> None:
    # Seed 1's lead wins its own round (the probe shows it).  Made to decline its
    # award, it has no bid in hand at or below the ceiling it named, and the
    # vehicles that kept quiet might be cheaper than the bids it has: it
    # re-opens the round with no ceiling at once instead of backing off.
    def team() -> tuple[Net, tuple[float, float]]:
        net, _ = _spread_team(1, 16)
        rng = random.Random(101)
        return net, (rng.uniform(-1500, 1500), rng.uniform(-1500, 1500))

    probe, target = team()
    probe.inject("op", "verify", target)
    probe.run_until(5)
    (first,) = [s for s in probe.sent if s.kind == "Solicitation"]
    lead = first.sender
    assert [nid for _, nid, ev in probe.events if isinstance(ev, TaskAssigned)] == [lead]

    from collabtask.protocol import _assignee

    accept = _assignee.AssigneeRole.accept

    def refuse_own(self: _assignee.AssigneeRole, *a: object, **k: object) -> bool:
        return False if self.ctx.id == lead else accept(self, *a, **k)  # type: ignore[arg-type]

    net, target = team()
    _assignee.AssigneeRole.accept = refuse_own  # type: ignore[method-assign]
    try:
        gid = net.inject("op", "verify", target)
        net.run_until(60)
    finally:
        _assignee.AssigneeRole.accept = accept  # type: ignore[method-assign]
    sols = [s for s in net.sent if s.kind == "Solicitation"]
    assert isinstance(sols[0].body, Solicitation) and sols[0].body.ceiling is not None
    assert net.stat("solicit.reopened") >= 1
    reopened = [s for s in sols[1:] if isinstance(s.body, Solicitation) and s.body.ceiling is None]
    assert reopened and reopened[0].time - sols[0].time < 2.0  # at once, no back-off
    done = [v for t, v, _ in net.executed if t == f"{gid}/0"]
    assert len(done) == 1 and done[0] != lead


def test_a_node_that_cannot_tell_its_nearness_keeps_its_hashed_rank() -> None:
    assert claim_place(0.3, None, 400) == 0.3
    waits = [offer_backoff(1.0, 1000, "op#0001.0", 0, f"v{i}") for i in range(2000)]
    same = [offer_backoff(1.0, 1000, "op#0001.0", 0, f"v{i}", None) for i in range(2000)]
    assert waits == same


def test_over_an_evenly_spread_team_claims_spread_as_the_hash_alone_spread_them() -> None:
    rng = np.random.default_rng(1)
    n = 20_000
    near = rng.random(n)
    ranked = np.array([offer_backoff(1.0, 1000, "op#7.0", 0, f"v{i}") for i in range(n)])
    placed = np.array(
        [offer_backoff(1.0, 1000, "op#7.0", 0, f"v{i}", float(near[i])) for i in range(n)]
    )
    assert 5 <= int((placed == 0.0).sum()) <= 40  # as many claim at once as before
    for q in (0.01, 0.1, 0.5, 0.9):
        assert np.quantile(placed, q) == pytest.approx(np.quantile(ranked, q), abs=0.03)


def test_the_nearest_candidates_claim_first_and_parked_ones_do_not_all_at_once() -> None:
    rng = np.random.default_rng(2)
    first_share, at_once = [], []
    for offer in range(300):
        group = f"op#{offer:04d}.0"
        near = rng.random(100)
        waits = [offer_backoff(1.0, 100, group, 0, f"v{i}", float(near[i])) for i in range(100)]
        first = int(np.argmin(waits))
        first_share.append(float((near < near[first]).mean()))
        parked = [offer_backoff(1.0, 100, group, 0, f"v{i}", 0.0) for i in range(20)]
        at_once.append(sum(1 for w in parked if w == 0.0))
    # The first claimer is among the nearest (with the hash alone, half the team
    # would be nearer on average): measured, a median of 0.12 and a mean of 0.23.
    assert float(np.median(first_share)) < 0.2
    assert float(np.mean(first_share)) < 0.3
    # Twenty vehicles at the target: about as many claim at once as the hash alone allows.
    assert float(np.mean(at_once)) <= 1.0
    assert claim_rank("g", 0, "v1") == claim_rank("g", 0, "v1")


def test_a_hostile_ceiling_cannot_lose_a_task() -> None:
    # A mutated solicitation naming a ceiling of 0 silences every bidder but the
    # lead, whose own bid it still has (and whose own ceiling is the honest
    # one): the task is awarded, at no more than that, and flown once.
    net, _ = _spread_team(4, 8)
    rng = random.Random(104)
    target = (rng.uniform(-1500, 1500), rng.uniform(-1500, 1500))
    from collabtask.protocol import _lead

    honest = _lead.Solicitation

    def forged(*a: object) -> Solicitation:
        sol = honest(*a)  # type: ignore[arg-type]
        return sol if sol.ceiling is None else msgspec.structs.replace(sol, ceiling=0.0)

    _lead.Solicitation = forged  # type: ignore[assignment,misc]
    try:
        gid = net.inject("op", "verify", target)
        net.run_until(150)
    finally:
        _lead.Solicitation = honest  # type: ignore[misc]
    sols = [s for s in net.sent if s.kind == "Solicitation"]
    assert sols and all(isinstance(s.body, Solicitation) for s in sols)
    assert {s.sender for s in net.sent if s.kind == "Bid"} == {sols[0].sender}
    done = [v for t, v, _ in net.executed if t == f"{gid}/0"]
    assert done == [sols[0].sender]
