"""The simulator's one virtual clock: an event heap that never runs backwards.

Every action of a simulation — a datagram arriving, a node timer, an
executor performing a task, an operator injecting — is a callback scheduled
at an absolute mission time.  Callbacks at equal times run in the order they
were scheduled (a sequence number breaks ties), which with a seeded network
makes every run reproducible.  Like trio's ``MockClock``, the clock refuses
to go backwards: scheduling in the past or advancing to an earlier time is a
:class:`ClockError`, since it would mean an adapter handed a node an earlier
``now`` than one it has already seen.

The loop is deliberately bare (a ``heapq`` of ``(time, seq, fn, a, b)``
tuples, callbacks taking two positional arguments) because the fault
campaigns run it for tens of thousands of seeds.

A broadcast schedules one delivery per receiver at once: :meth:`call_each`
gives them consecutive sequence numbers (as that many :meth:`call_at` would)
but keeps only the earliest waiting in the heap, as a *batch* entry
``(time, seq, None, batch, index)``; when it runs, the batch's next copy
takes its place in one heap operation.  The heap merges the batches' sorted
runs, so callbacks run in exactly the (time, seq) order of one entry each,
with a heap the size of the pending transmissions, not of their copies.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from typing import Any

__all__ = ["Callback", "ClockError", "VirtualClock"]

Callback = Callable[[Any, Any], None]
"""A scheduled action: called as ``fn(a, b)`` with the two arguments given at scheduling."""


class ClockError(RuntimeError):
    """The virtual clock was asked to go backwards (or to a non-finite time)."""


class VirtualClock:
    """A discrete-event clock: ``call_at`` schedules, ``run_until`` executes in time order."""

    __slots__ = ("_heap", "_now", "_seq", "processed")

    def __init__(self, start: float = 0.0) -> None:
        if not math.isfinite(start):
            raise ClockError(f"start time must be finite, got {start}")
        self._now = float(start)
        self._seq = 0
        self._heap: list[tuple[float, int, Callback | None, Any, Any]] = []
        """(time, seq, fn, a, b) entries; fn None: a batch (module docstring)."""
        self.processed = 0
        """Number of callbacks run so far."""

    @property
    def now(self) -> float:
        """The current mission time (s)."""
        return self._now

    def __len__(self) -> int:
        """Number of scheduled (not yet run) callbacks."""
        return sum(1 if e[2] is not None else len(e[3][0]) - e[4] for e in self._heap)

    def call_at(self, when: float, fn: Callback, a: Any = None, b: Any = None) -> None:
        """Schedule ``fn(a, b)`` at absolute time ``when`` (>= now)."""
        if not when >= self._now:  # also rejects NaN
            raise ClockError(f"cannot schedule at {when!r}: the clock is already at {self._now!r}")
        if when == math.inf:
            raise ClockError("cannot schedule at infinity")
        self._seq += 1
        heapq.heappush(self._heap, (when, self._seq, fn, a, b))

    def call_each(self, when: list[float], fn: Callback, items: list[Any], b: Any = None) -> None:
        """Schedule ``fn(items[i], b)`` at ``when[i]`` for every ``i``, in that scheduling order.

        The same as ``call_at(when[i], fn, items[i], b)`` for each ``i`` in turn,
        with one heap entry at a time (module docstring).
        """
        n = len(when)
        if n == 0:
            return
        if not (min(when) >= self._now and math.isfinite(sum(when))):
            for t in when:  # find the culprit: raises as call_at would
                if not t >= self._now or t == math.inf:
                    self.call_at(t, fn)
        seq = self._seq
        self._seq = seq + n
        if n == 1:
            heapq.heappush(self._heap, (when[0], seq + 1, fn, items[0], b))
            return
        order = sorted(range(n), key=when.__getitem__)  # stable: ties keep their seq order
        batch = (
            [when[i] for i in order],
            [seq + 1 + i for i in order],
            [items[i] for i in order],
            fn,
            b,
        )
        heapq.heappush(self._heap, (batch[0][0], batch[1][0], None, batch, 0))

    def call_later(self, delay: float, fn: Callback, a: Any = None, b: Any = None) -> None:
        """Schedule ``fn(a, b)`` ``delay`` (>= 0) seconds from now."""
        self.call_at(self._now + delay, fn, a, b)

    def advance_to(self, when: float) -> None:
        """Move the clock to ``when`` without running anything scheduled before it."""
        if not when >= self._now:
            raise ClockError(f"cannot move the clock back from {self._now!r} to {when!r}")
        if self._heap and self._heap[0][0] < when:
            raise ClockError(
                f"cannot skip to {when!r}: a callback is scheduled at {self._heap[0][0]!r}"
            )
        self._now = float(when)

    def next_time(self) -> float | None:
        """Time of the earliest scheduled callback, or ``None`` when nothing is scheduled."""
        return self._heap[0][0] if self._heap else None

    def run_until(self, end: float) -> None:
        """Run every callback scheduled at or before ``end`` in (time, scheduling) order.

        Callbacks may schedule more callbacks.  Afterwards the clock reads
        ``end`` (later callbacks stay scheduled).
        """
        if not end >= self._now:
            raise ClockError(f"cannot run back from {self._now!r} to {end!r}")
        heap = self._heap
        pop = heapq.heappop
        replace = heapq.heapreplace
        n = 0
        try:
            while heap and heap[0][0] <= end:
                when, _, fn, a, b = heap[0]
                if fn is None:  # a batch: run copy b, put the next one in its place
                    times, seqs, items, fn, arg = a
                    k = b + 1
                    if k < len(times):
                        replace(heap, (times[k], seqs[k], None, a, k))
                    else:
                        pop(heap)
                    self._now = when
                    fn(items[b], arg)
                else:
                    pop(heap)
                    self._now = when
                    fn(a, b)
                n += 1
        finally:
            self.processed += n
        self._now = float(end)
