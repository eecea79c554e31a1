"""The fake radio between simulated nodes: i.i.d. loss, delay with jitter, partitions.

Each *copy* of a message (one receiver of a broadcast, or the one receiver of
a unicast) is decided independently: blocked if a partition active at the
send time puts sender and receiver in different groups, else lost with
probability ``loss``, else delivered after ``delay + uniform(0, jitter)``
seconds.  Jitter may reorder copies, as a real radio with retries does.

Partitions are half-open intervals ``[start, end)`` of send time; a node
named in no group of a partition belongs to one implicit extra group with
every other unnamed node.  This is the paper's "periodic communications
failure" (Claim 1) and the partition of Claim 2.

All randomness comes from the ``random.Random`` handed in, so a run is a
function of its seed.
"""

from __future__ import annotations

import random
from collections.abc import Iterable

from ._scenario import Network, Partition

__all__ = ["DROP_LOSS", "DROP_PARTITION", "NetworkModel"]

DROP_LOSS = "loss"
DROP_PARTITION = "partition"

_UNNAMED = -1


class NetworkModel:
    """Decides the fate of each copy of a message; holds no queue (the clock does)."""

    __slots__ = ("_delay", "_jitter", "_loss", "_partitions", "_rng")

    def __init__(self, network: Network, rng: random.Random) -> None:
        self._loss = float(network.loss)
        self._delay = float(network.delay)
        self._jitter = float(network.jitter)
        self._rng = rng
        self._partitions: tuple[tuple[float, float, dict[str, int]], ...] = tuple(
            (p.start, p.end, _group_index(p)) for p in network.partitions
        )

    def separated(self, a: str, b: str, now: float) -> bool:
        """Whether a partition active at ``now`` puts ``a`` and ``b`` in different groups."""
        for start, end, groups in self._partitions:
            if start <= now < end and groups.get(a, _UNNAMED) != groups.get(b, _UNNAMED):
                return True
        return False

    def transit(self, sender: str, receiver: str, now: float) -> float | str:
        """The delay of one copy sent at ``now``, or the reason it is dropped."""
        if self._partitions and self.separated(sender, receiver, now):
            return DROP_PARTITION
        rng = self._rng
        if self._loss and rng.random() < self._loss:
            return DROP_LOSS
        if self._jitter:
            return self._delay + self._jitter * rng.random()
        return self._delay

    def partition_edges(self) -> Iterable[float]:
        """The times partitions start and heal (for event logs and figures)."""
        for start, end, _ in self._partitions:
            yield start
            yield end


def _group_index(p: Partition) -> dict[str, int]:
    return {node: g for g, group in enumerate(p.groups) for node in group}
