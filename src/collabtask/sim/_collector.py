"""The cycle collector, run rarely while a whole scenario runs (``Simulation.run``)."""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["RARE_COLLECTIONS", "rare_collections"]

RARE_COLLECTIONS = 50_000
"""Allocations between the youngest generation's collections during a run (Python's: 700)."""


@contextmanager
def rare_collections() -> Iterator[None]:
    """Python's cycle collector, run rarely while a whole scenario runs.

    A run allocates millions of short-lived objects (datagrams, records,
    arrays) and frees nearly all of them by reference counting; the collector,
    at its default threshold of 700 allocations, kept walking every live node
    of a large team for nothing (none collected: 8% of a 1,000-vehicle run).
    Only the schedule of collections changes, so a run's report does not.
    The threshold is process-wide: it is restored on the way out.
    """
    before = gc.get_threshold()
    gc.set_threshold(RARE_COLLECTIONS, *before[1:])
    try:
        yield
    finally:
        gc.set_threshold(*before)
