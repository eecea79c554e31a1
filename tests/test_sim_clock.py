"""The virtual clock: time order, tie order, and refusal to go backwards."""

from __future__ import annotations

import math

import pytest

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
