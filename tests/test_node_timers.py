"""The node's timer heap: bounded by the live timers, and every timer fires when due.

Issue 14 item 1: re-arming a timer at the time it already had pushed a duplicate
heap entry that compaction kept, so 600 status reports left 1,203 entries for 2
live timers.  Timers are private, so these tests drive ``_set_timer`` and
``_cancel_timer`` directly, with a probe handler to see what fires.
"""

from __future__ import annotations

import random
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

from hypothesis import given, settings
from hypothesis import strategies as st

from _harness import Net
from collabtask.protocol import Node, NodeConfig
from collabtask.vehicles import PAPER_TARGET, paper_vehicles

# Bound asserted throughout: the node promises at most 2 x live + 16 entries.
FACTOR, SLACK = 2, 16

SETTINGS = settings(max_examples=100, deadline=None, derandomize=True, database=None)


class ProbeNode(Node):
    """A node with one extra timer kind, ``probe``, that records when it fires."""

    def __init__(self) -> None:
        super().__init__("probe", NodeConfig(), rng=random.Random(0))
        self.fired: list[tuple[int, float]] = []

    def _probe(self, now: float, i: int) -> None:
        self.fired.append((i, now))

    HANDLER_OVERRIDES: ClassVar[Mapping[Any, Callable[..., None]]] = {"probe": _probe}


def bounded(node: Node) -> bool:
    return len(node._heap) <= FACTOR * len(node._timers) + SLACK


Op = tuple[str, int, float]
arm = st.tuples(st.just("arm"), st.integers(0, 5), st.sampled_from([0.0, 1.0, 7.0, 30.0]))
ops = st.lists(
    # Mostly arming: re-arms of a few keys at a few times, as the node's monitors do.
    st.one_of(
        arm,
        arm,
        arm,
        st.tuples(st.just("cancel"), st.integers(0, 5), st.just(0.0)),
        st.tuples(st.just("advance"), st.just(0), st.sampled_from([0.0, 0.25, 1.0, 3.0])),
    ),
    min_size=100,
    max_size=250,
)


@SETTINGS
@given(ops)
def test_timer_heap_stays_within_a_constant_factor_of_live_timers_and_fires_in_order(
    script: list[Op],
) -> None:
    node = ProbeNode()
    model: dict[int, float] = {}
    now = 0.0
    for op, i, x in script:
        if op == "arm":
            model[i] = now + x
            node._set_timer(("probe", i), now + x)
        elif op == "cancel":
            model.pop(i, None)
            node._cancel_timer(("probe", i))
        else:
            now += x
            due = {k: t for k, t in model.items() if t <= now}
            before = len(node.fired)
            node.handle_timer(now)
            fired = node.fired[before:]
            # Exactly the due timers fire, each once, at this call (the first at or
            # after its time), earliest due first.
            assert sorted(k for k, _ in fired) == sorted(due)
            assert [t for _, t in fired] == [now] * len(fired)
            times = [due[k] for k, _ in fired]
            assert times == sorted(times)
            for k in due:
                del model[k]
        assert bounded(node), (len(node._heap), len(node._timers))
        assert node.get_timer() == (min(model.values()) if model else None)
        assert bounded(node)


def test_rearming_a_timer_at_its_own_time_adds_no_heap_entry() -> None:
    node = ProbeNode()
    for _ in range(600):
        node._set_timer(("probe", 1), 10.0)
        node._set_timer(("probe", 2), 20.0)
    assert len(node._heap) == 2
    node.handle_timer(10.0)
    assert node.fired == [(1, 10.0)]


def test_status_reports_of_a_long_mission_leave_the_timer_heap_bounded() -> None:
    # The case of issue 14: peers re-arm their monitor at every status report, at a
    # deadline the completion ask (not the report) fixes.
    net = Net()
    for vid, s in paper_vehicles().items():
        net.vehicle(vid, s.x, s.y, s.heading, config=NodeConfig(t_status=0.1, status_jitter=0.01))
    net.console("op")
    net.inject("op", "three-phase", PAPER_TARGET)
    worst: dict[str, Any] = {}
    t = 0.0
    while t < 40.0:
        t += 0.5
        net.run_until(t)
        for n in net.nodes.values():
            worst[n.id] = max(worst.get(n.id, 0), len(n._heap) - FACTOR * len(n._timers))
    assert net.stat("recv.Status") > 600
    assert max(worst.values()) <= SLACK, worst
