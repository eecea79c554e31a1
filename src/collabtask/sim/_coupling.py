"""Did the flown plan keep the coupling?  Ground truth over composites (issue 11, item 6).

Theory of operation
-------------------
A composite's *flown plan* is, for each of its executable tasks that was
performed, the **first** execution: the vehicle that performed it and the
values of the award it flew (awarded time and heading, never the actual
crossing -- an executor's timing error is not a protocol violation).  A part
performed twice is a duplicate, already counted; a part never performed is
lost or retracted, already counted, and constrains nothing.  The plan is
judged with :func:`collabtask.tasks.coupling_violations` against the
constraints of the composite's decomposition (``TaskLibrary.decompose`` of
its latest version at the time it was injected or last modified: time
windows from a deadline count from then, as the operator asked).

A violation is **unavoidable** when

* ``relaxed``: an award of one of its parts declared it -- a lead that found
  no assignment honouring the coupling may relax it and must say so, in the
  slot's ``relaxed`` field (``WireRelaxation``: this constraint, by at least
  this much); or
* ``partition``: for a violation between two parts, the later-awarded part's
  lead differs from the earlier part's lead and was cut off by a partition
  from both the earlier part's assignee and lead, from before that later
  award until (within ``t_status`` of) the first crossing -- it could not
  learn the award it had to honour, nor be told of the conflict in time
  (the duplicate rule of ``collabtask soak``, applied to the awards' makers).

A violation of one part alone (a time window) is unavoidable only when
relaxed.  A composite is ``violated`` when its plan breaks anything, and
``violated_unavoidable`` when every violation is unavoidable.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

from collabtask.tasks import Constraint, Placement, coupling_violations

from ._report import Arrival, CompositeRecord, CouplingCounts, CouplingViolation
from ._scenario import Partition

__all__ = ["first_executions", "judge_composite", "separated"]

# Relaxations are compared with the violation they excuse up to float noise.
_BY_TOLERANCE = 1e-6


def separated(p: Partition, a: str, b: str) -> bool:
    """Whether ``a`` and ``b`` are on different sides of ``p`` (an unlisted node has none)."""
    sides = {n: k for k, g in enumerate(p.groups) for n in g}
    return sides.get(a, -1) != sides.get(b, -1)


def first_executions(record: CompositeRecord, arrivals: Iterable[Arrival]) -> dict[int, Arrival]:
    """Part index -> the arrival of its first execution."""
    prefix = record.id + "/"
    first: dict[int, Arrival] = {}
    for a in arrivals:
        if not a.task.startswith(prefix):
            continue
        tail = a.task[len(prefix) :]
        if tail.isdigit():
            first.setdefault(int(tail), a)
    return first


def _plan(first: Mapping[int, Arrival], *, actual: bool) -> dict[int, Placement]:
    plan: dict[int, Placement] = {}
    for i, a in first.items():
        t, h = (
            (a.actual_time, a.actual_heading) if actual else (a.assigned_time, a.assigned_heading)
        )
        values = {k: v for k, v in (("time", t), ("heading", h)) if v is not None}
        plan[i] = Placement(a.vehicle, values)
    return plan


def judge_composite(
    record: CompositeRecord,
    constraints: Sequence[Constraint],
    names: Sequence[str],
    arrivals: Iterable[Arrival],
    partitions: Sequence[Partition],
    grace: float,
    counts: CouplingCounts,
) -> None:
    """Fill ``record``'s violation fields and add it to ``counts`` (module docstring)."""
    first = first_executions(record, arrivals)
    if not constraints or not first:
        return
    counts.checked += 1
    found: list[CouplingViolation] = []
    for v in coupling_violations(constraints, _plan(first, actual=False), names=names):
        parts = tuple(f"{record.id}/{t}" for t in v.tasks)
        runs = [first[t] for t in v.tasks]
        why = ""
        if any(
            r.constraint == v.constraint and r.by >= v.by - _BY_TOLERANCE
            for a in runs
            for r in a.relaxed
        ):
            why = "relaxed"
        elif len(runs) == 2 and _apart(runs[0], runs[1], partitions, grace):
            why = "partition"
        found.append(
            CouplingViolation(
                constraint=v.constraint,
                kind=v.kind,
                parts=parts,
                by=v.by,
                detail=v.detail,
                unavoidable=why,
            )
        )
    record.violations = found
    record.violated = bool(found)
    record.violated_unavoidable = bool(found) and all(f.unavoidable for f in found)
    counts.violated += record.violated
    counts.violated_unavoidable += record.violated_unavoidable
    record.crossing_violations = [
        CouplingViolation(
            constraint=v.constraint,
            kind=v.kind,
            parts=tuple(f"{record.id}/{t}" for t in v.tasks),
            by=v.by,
            detail=v.detail,
        )
        for v in coupling_violations(constraints, _plan(first, actual=True), names=names)
    ]
    counts.crossing_violated += bool(record.crossing_violations)


def _apart(a: Arrival, b: Arrival, partitions: Sequence[Partition], grace: float) -> bool:
    """The partition rule of the module docstring, trying either part as the later award."""
    first_crossing = min(a.actual_time, b.actual_time)
    for later, earlier in ((a, b), (b, a)):
        t_later = later.awarded_at if later.awarded_at is not None else later.actual_time
        t_earlier = earlier.awarded_at if earlier.awarded_at is not None else earlier.actual_time
        if t_later < t_earlier:
            continue
        maker = later.lead or later.vehicle
        other_lead = earlier.lead or earlier.vehicle
        if maker == other_lead:
            continue  # one lead made both awards: it knew the one it had to honour
        for p in partitions:
            if (
                p.start <= t_later
                and p.end + grace > first_crossing
                and separated(p, maker, earlier.vehicle)
                and separated(p, maker, other_lead)
            ):
                return True
    return False
