"""What the running nodes' records say at the end of a run (the engine's ground truth
comes from executions; these are what the team *declared*: relaxations, the lead of an
award, parts given up)."""

from __future__ import annotations

from collections.abc import Iterable

from ._report import Relaxation

__all__ = ["award_record", "given_up_parts"]


def given_up_parts(nodes: Iterable[object]) -> set[str]:
    """Parts a node's record says the team gave up (``WireSlot.failed``)."""
    out: set[str] = set()
    for node in nodes:
        known = getattr(node, "known_groups", None)
        if known is None:
            continue
        for rec in known():
            out.update(f"{rec.group}/{s.index}" for s in rec.slots if s.done and s.failed)
    return out


def award_record(node: object, task_id: str, epoch: int) -> tuple[str, tuple[Relaxation, ...]]:
    """The lead and declared relaxations of ``node``'s record of the award it just took."""
    known = getattr(node, "known_groups", None)
    if known is None:
        return "", ()
    group, _, tail = task_id.rpartition("/")
    for rec in known():
        if rec.group != group:
            continue
        for s in rec.slots:
            if str(s.index) == tail and s.epoch == epoch:
                relaxed = tuple(
                    Relaxation(constraint=r.constraint, by=float(r.by)) for r in s.relaxed
                )
                return s.lead or rec.lead, relaxed
        return rec.lead, ()
    return "", ()
