"""The virtual clock: time order, tie order, and refusal to go backwards."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from collabtask.sim import ClockError, VirtualClock


def test_callbacks_run_in_time_order_then_scheduling_order() -> None:
    clock = VirtualClock()
    seen: list[tuple[float, str]] = []

    def note(label: str, _: object) -> None:
        seen.append((clock.now, label))

    clock.call_at(2.0, note, "late")
    clock.call_at(1.0, note, "first-at-1")
    clock.call_at(1.0, note, "second-at-1")
    clock.call_later(0.5, note, "soon")
    clock.run_until(10.0)
    assert seen == [(0.5, "soon"), (1.0, "first-at-1"), (1.0, "second-at-1"), (2.0, "late")]
    assert clock.now == 10.0
    assert clock.processed == 4


def test_callbacks_may_schedule_more_and_later_ones_wait() -> None:
    clock = VirtualClock()
    seen: list[float] = []

    def tick(_: object, __: object) -> None:
        seen.append(clock.now)
        clock.call_later(1.0, tick)

    clock.call_at(0.0, tick)
    clock.run_until(3.5)
    assert seen == [0.0, 1.0, 2.0, 3.0]
    assert len(clock) == 1
    assert clock.next_time() == 4.0


def test_scheduling_in_the_past_is_refused() -> None:
    clock = VirtualClock(start=5.0)
    with pytest.raises(ClockError, match=r"already at 5\.0"):
        clock.call_at(4.999, lambda a, b: None)
    with pytest.raises(ClockError):
        clock.call_later(-1.0, lambda a, b: None)
    with pytest.raises(ClockError):
        clock.call_at(math.nan, lambda a, b: None)
    with pytest.raises(ClockError):
        clock.call_at(math.inf, lambda a, b: None)


def test_the_clock_refuses_to_go_backwards() -> None:
    clock = VirtualClock()
    clock.run_until(3.0)
    with pytest.raises(ClockError):
        clock.run_until(2.0)
    with pytest.raises(ClockError):
        clock.advance_to(1.0)
    assert clock.now == 3.0


def test_advance_to_cannot_skip_scheduled_callbacks() -> None:
    clock = VirtualClock()
    clock.call_at(2.0, lambda a, b: None)
    clock.advance_to(1.5)
    assert clock.now == 1.5
    with pytest.raises(ClockError, match=r"scheduled at 2\.0"):
        clock.advance_to(2.5)


def test_start_time_must_be_finite() -> None:
    with pytest.raises(ClockError):
        VirtualClock(start=math.inf)


def _replay(batched: bool, plan: list[tuple[float, list[float]]]) -> list[tuple[float, str]]:
    """Run ``plan`` -- (send time, copy delays) per broadcast, each copy's callback
    sending the next broadcast -- with call_each or with one call_at per copy."""
    clock = VirtualClock()
    seen: list[tuple[float, str]] = []
    pending = list(enumerate(plan))

    def copy(label: str, _: object) -> None:
        seen.append((clock.now, label))
        if pending and label.endswith(":0"):
            k, (gap, delays) = pending.pop(0)
            send(k, clock.now + gap, delays)

    def send(k: int, at: float, delays: list[float]) -> None:
        def go(_: object, __: object) -> None:
            times = [clock.now + d for d in delays]
            labels = [f"{k}:{i}" for i in range(len(delays))]
            if batched:
                clock.call_each(times, copy, labels)
            else:
                for t, label in zip(times, labels, strict=True):
                    clock.call_at(t, copy, label)
            clock.call_at(clock.now + delays[0] if delays else clock.now, copy, f"{k}:x")

        clock.call_at(at, go)

    for _ in range(3):
        if pending:
            k, (gap, delays) = pending.pop(0)
            send(k, gap, delays)
    clock.run_until(1e6)
    return seen


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from([0.0, 0.01, 0.5, 1.0]),
            st.lists(st.sampled_from([0.0, 0.02, 0.05, 0.07, 0.1]), max_size=12),
        ),
        min_size=1,
        max_size=30,
    )
)
def test_a_batch_of_copies_runs_exactly_as_one_call_at_per_copy_would(
    plan: list[tuple[float, list[float]]],
) -> None:
    # Equal times (ties broken by scheduling order) and callbacks that schedule more
    # while batches are half delivered: the order must be the same, copy for copy.
    assert _replay(True, plan) == _replay(False, plan)


def test_call_each_counts_its_copies_and_refuses_the_past() -> None:
    clock = VirtualClock(start=1.0)
    seen: list[str] = []
    clock.call_each([3.0, 2.0, 2.0], lambda a, b: seen.append(f"{a}{b}"), ["x", "y", "z"], "!")
    assert len(clock) == 3 and clock.next_time() == 2.0
    clock.run_until(2.5)
    assert seen == ["y!", "z!"] and len(clock) == 1 and clock.processed == 2
    clock.run_until(5.0)
    assert seen == ["y!", "z!", "x!"] and len(clock) == 0
    clock.call_each([], lambda a, b: None, [])
    for bad in ([4.0, 6.0], [6.0, math.nan], [6.0, math.inf]):
        with pytest.raises(ClockError):
            clock.call_each(bad, lambda a, b: None, [1, 2])
    assert len(clock) == 0
