"""Admission control: what a node lets in from the network before it believes it.

Theory of operation
-------------------
The paper's radio is open (Section 2) and a node learns tasks from any message
that carries a group record (the proof of Claim 1 requires it of status reports
and challenges).  That is what a flood exploits: bit-flipped copies of genuine
datagrams decode as *new* groups (``oP1#2d29.1``), and every new group is
monitored, challenged, re-offered, bid on and flown.  Authentication stops
outsiders, not a compromised member, and many teams run without it.  So every
node, keyed or not, applies four rules, each refusal counted by reason in
``node.stats`` (docs/security.md, "Admission"):

1. *Fair share* (:class:`SenderLimiter`): a token bucket per envelope sender,
   refilled from ``now``, far above what any honest node sends (a lead of a
   16-task group, a bidder retransmitting).  Over it: ``drop.rate_limited``.
   The table of buckets is bounded: a sender whose bucket has refilled is
   indistinguishable from a new one and is forgotten first; when every tracked
   sender is busy, newcomers share one overflow bucket, so invented sender ids
   (easy without authentication) buy no more than one sender's share.
2. *Bounded groups* (:class:`GroupLedger`): a group id is
   ``f"{issuer}#{boot:04x}.{n}"`` (``Node.inject``), so a record whose group id
   is not its request's issuer followed by ``#``, four hex digits, ``.`` and a
   count is a forgery or a bit-flip (``drop.bad_issuer``); and an issuer that
   hears of a group under its own current boot that it never injected disowns
   it with a Retract (``drop.disowned``).  A node keeps open (not done, not
   retracted) at most ``max_groups_per_issuer`` groups of one issuer and
   ``max_groups_per_sender`` groups first learnt from one sender, and
   ``max_open_groups`` in all; a new group over a cap is refused
   (``drop.too_many_groups``), known groups keep working.  The caps are well
   above an honest team's load, so knowledge still spreads (Claim 1).
3. *Roles* (:func:`role_problem`): a status report on a task comes from its
   assignee, a solicitation from its lead, as the record itself says
   (``drop.wrong_role``); an award from a node heard soliciting
   (``drop.unsolicited_award``, checked by the node, which keeps that list).
4. *Plausible fields* (:func:`request_problem`, :func:`task_problem`,
   :func:`slot_problem`, :func:`award_problem`): coordinates inside the
   operating area (``drop.out_of_area``), task durations and ``t_peer`` and
   time axes within sane limits (``drop.implausible``), awarded values inside
   the axes that were solicited and no further ahead than the grid reaches
   (``drop.bad_award``), and no part performed at a time still ahead
   (:func:`performed_problem`, ``drop.implausible``: a captured award replayed
   as a completion report).

Everything here is pure: time comes in as ``now``, nothing is read or drawn.
"""

from __future__ import annotations

import hashlib
import hmac
import re
from collections import Counter, OrderedDict
from collections.abc import Callable, Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from collabtask.tasks import (
    Constraint,
    ExecutableTask,
    HeadingSeparation,
    TimeOffset,
    TimeWindow,
)

from ._wire import Message, Num, Place, Solicitation, Status, WireGeo, WireRequest, WireTask

__all__ = [
    "Area",
    "GroupLedger",
    "SenderLimiter",
    "award_problem",
    "halfway",
    "issuer_matches",
    "performed_problem",
    "request_problem",
    "retract_secret",
    "retraction_problem",
    "role_problem",
    "seal_of",
    "slot_problem",
    "task_problem",
]

Area = tuple[float, float, float, float]
"""An operating area ``(xmin, ymin, xmax, ymax)`` in metres."""

_OVERFLOW = "\x00overflow"
"""Key of the bucket shared by senders the full table has no room for (no node id
can be this: ids are printable)."""


def _tol(step: float) -> float:
    # Awarded values are sample points (or, after compaction, ints equal to them):
    # allow float noise, not a whole step.
    return 1e-6 * max(1.0, abs(step))


@dataclass
class SenderLimiter:
    """Token buckets keyed by sender, ``rate`` per second up to ``burst``, at most ``capacity`` tracked."""

    rate: float
    burst: float
    capacity: int = 256
    _buckets: OrderedDict[str, tuple[float, float]] = field(default_factory=OrderedDict)
    """sender -> (tokens, when last updated); least recently heard first."""

    def allow(self, sender: str, now: float) -> bool:
        """Charge one datagram from ``sender`` at ``now``; False if its bucket is empty."""
        key = sender
        entry = self._buckets.get(key)
        if entry is None:
            if len(self._buckets) >= self.capacity:
                oldest, (tokens, last) = next(iter(self._buckets.items()))
                if self._level(tokens, last, now) >= self.burst and oldest != _OVERFLOW:
                    del self._buckets[oldest]  # refilled: forgetting it loses nothing
                else:
                    key = _OVERFLOW
                    entry = self._buckets.get(key)
            if entry is None and key == _OVERFLOW and len(self._buckets) >= self.capacity:
                # Keep the overflow bucket inside the bound too.
                del self._buckets[next(iter(self._buckets))]
        tokens = self.burst if entry is None else self._level(*entry, now)
        ok = tokens >= 1.0
        self._buckets[key] = (tokens - 1.0 if ok else tokens, now)
        self._buckets.move_to_end(key)
        return ok

    def _level(self, tokens: float, last: float, now: float) -> float:
        return min(self.burst, tokens + max(0.0, now - last) * self.rate)

    def __len__(self) -> int:
        return len(self._buckets)


@dataclass
class GroupLedger:
    """Who opened each group a node holds open: its issuer and the sender it was first learnt from.

    A cap of 0 is no cap.  ``is_open(group)`` tells whether a group still counts
    (the node's own view: not done, not retracted); closed groups are pruned
    only when a cap is reached, so the common case costs two counter lookups.
    """

    per_issuer: int
    per_sender: int
    total: int
    _opened: dict[str, tuple[str, str | None]] = field(default_factory=dict)
    _by_issuer: Counter[str] = field(default_factory=Counter)
    _by_sender: Counter[str] = field(default_factory=Counter)

    def admit(
        self, group: str, issuer: str, sender: str | None, is_open: Callable[[str], bool]
    ) -> str | None:
        """Record a new group; or say which cap it is over (and record nothing).

        ``sender`` is None for what the node opens itself (its own injections,
        its journal): those are counted but never refused.
        """
        if group in self._opened:
            return None
        over = self._over(issuer, sender)
        if over is not None:
            self._prune(is_open)
            over = self._over(issuer, sender)
        if over is not None and sender is not None:
            return over
        self._opened[group] = (issuer, sender)
        self._by_issuer[issuer] += 1
        if sender is not None:
            self._by_sender[sender] += 1
        return None

    def _over(self, issuer: str, sender: str | None) -> str | None:
        if self.total and len(self._opened) >= self.total:
            return "open groups"
        if self.per_issuer and self._by_issuer[issuer] >= self.per_issuer:
            return f"groups of issuer {issuer!r}"
        if sender is not None and self.per_sender and self._by_sender[sender] >= self.per_sender:
            return f"groups learnt from {sender!r}"
        return None

    def _prune(self, is_open: Callable[[str], bool]) -> None:
        for group in [g for g in self._opened if not is_open(g)]:
            issuer, sender = self._opened.pop(group)
            self._by_issuer[issuer] -= 1
            if not self._by_issuer[issuer]:
                del self._by_issuer[issuer]
            if sender is not None:
                self._by_sender[sender] -= 1
                if not self._by_sender[sender]:
                    del self._by_sender[sender]

    def __len__(self) -> int:
        return len(self._opened)


_GROUP_ID = re.compile(r"#[0-9a-f]{4}\.[1-9][0-9]{0,9}")
"""What follows ``issuer`` in a group id: ``#``, the issuer's boot, ``.``, its count."""


def issuer_matches(group: str, issuer: str) -> bool:
    """Whether ``group`` is an id its request's ``issuer`` can have made.

    ``Node.inject`` makes ``f"{issuer}#{boot:04x}.{n}"`` and nothing else does,
    so a bit flipped anywhere but in a hex digit or a digit breaks it.
    """
    return (
        bool(issuer)
        and group.startswith(issuer)
        and _GROUP_ID.fullmatch(group, len(issuer)) is not None
    )


def _outside(x: float, y: float, area: Area | None) -> bool:
    if area is None:
        return False
    xmin, ymin, xmax, ymax = area
    return not (xmin <= x <= xmax and ymin <= y <= ymax)


_SECONDS_PARAMS = ("t_peer", "duration", "deadline", "not_before")


def _plane(x: Place, y: Num, at: tuple[float, float] | None) -> tuple[float, float] | None:
    """Where a wire position lies in the plane: ``at`` (the node's conversion) if given,
    the metres themselves, or None for a geographic position nobody converted."""
    if at is not None:
        return at
    if isinstance(x, WireGeo):
        return None
    return x, y


def request_problem(
    request: WireRequest,
    area: Area | None,
    max_seconds: float,
    at: tuple[float, float] | None = None,
) -> tuple[str, str] | None:
    """(reason, detail) if an operator's request is implausible, else None.

    ``at`` is the target in the node's plane (its frame's conversion of a
    geographic request; default: the request's metres).
    """
    xy = _plane(request.x, request.y, at)
    if xy is not None and _outside(*xy, area):
        return "out_of_area", f"target ({xy[0]:g}, {xy[1]:g})"
    for key in _SECONDS_PARAMS:
        v = request.params.get(key)
        if v is not None and not abs(v) <= max_seconds:
            return "bad_request", f"params.{key} = {v:g} s, over {max_seconds:g}"
    return None


def task_problem(
    task: WireTask,
    area: Area | None,
    max_seconds: float,
    latest: float,
    at: tuple[float, float] | None = None,
) -> tuple[str, str] | None:
    """(reason, detail) if an executable task as solicited is implausible, else None.

    ``latest`` is the furthest mission time a time axis may reach (now plus
    what any lead's grid can ask for); ``at`` the task's plane position, as
    for :func:`request_problem`.
    """
    xy = _plane(task.x, task.y, at)
    if xy is not None and _outside(*xy, area):
        return "out_of_area", f"task at ({xy[0]:g}, {xy[1]:g})"
    if not (task.t_peer <= max_seconds and task.duration <= max_seconds):
        return "implausible", f"t_peer {task.t_peer:g} s, duration {task.duration:g} s"
    for a in task.axes:
        stop = a.start + (a.count - 1) * a.step
        if a.name == "time" and not stop <= latest:
            return "implausible", f"time axis reaches {stop:g}, beyond {latest:g}"
        if a.name == "heading" and not (a.start >= 0.0 and stop < 360.0 + _tol(a.step)):
            return "implausible", f"heading axis {a.start:g}..{stop:g} off the circle"
    return None


PERFORMED_AHEAD = 10.0
"""How far ahead of the receiver's clock a performed part's time may be (s).  Its
performer reports it as the crossing begins, within its executor's timing error (a
second or two) of the awarded time, and a team shares one mission clock: a report
of a part performed at a time still well ahead is a forgery (a captured award
replayed as done), and believing it would leave the part unflown."""


def performed_problem(time: float, now: float) -> tuple[str, str] | None:
    """(reason, detail) if a part reported performed at ``time`` cannot be, at ``now``."""
    if not time <= now + PERFORMED_AHEAD:
        return "implausible", f"performed at {time:g}, {time - now:.1f} s from now"
    return None


SEAL_BYTES = 16
"""Length of a request's seal and of a retraction's proof (BLAKE2b digests)."""


def retract_secret(key: bytes, group: str) -> bytes:
    """The secret an issuer's retraction of ``group`` reveals: its own ``key``, hashed
    with the group id (so the issuer needs only the key to retract any of its groups,
    and one revealed secret withdraws one group)."""
    return hashlib.blake2b(
        group.encode(), key=key, digest_size=SEAL_BYTES, person=b"collabtask-rtr"
    ).digest()


def halfway(secret: bytes) -> bytes:
    """The half-way key between a retraction secret and its seal (a disowning proof)."""
    return hashlib.blake2b(secret, digest_size=SEAL_BYTES, person=b"collabtask-half").digest()


def seal_of(half: bytes, group: str) -> bytes:
    """The seal a request of ``group`` carries, from the half-way key of its secret.

    The group id is inside the hash, so a copy of a sealed request under another
    id (a bit-flipped group) carries a seal that is not its own, and its issuer can
    show so without giving away the secret of the genuine group.
    """
    return hashlib.blake2b(
        group.encode(), key=half, digest_size=SEAL_BYTES, person=b"collabtask-seal"
    ).digest()


def retraction_problem(group: str, proof: bytes, copy_of: str, seal: bytes) -> str | None:
    """Why a retraction of ``group`` does not prove itself against the request's ``seal``.

    A retraction reveals the secret: ``seal_of(halfway(proof), group) == seal``.  A
    disowning one names the genuine group the sealed request was copied from and
    reveals its half-way key: ``seal_of(proof, copy_of) == seal`` with ``copy_of``
    another group of the same issuer and boot (which stays safe: its retraction
    needs the secret itself).  Proofs are exactly :data:`SEAL_BYTES` long and the
    half-way key is the hash's key, not a prefix of its message, so no proof of
    one group can be re-cut into a proof of another.
    """
    if not proof:
        return "carries no proof"
    if len(proof) != SEAL_BYTES:
        return f"a proof of {len(proof)} bytes, not {SEAL_BYTES}"
    if copy_of:
        if copy_of == group:
            return "disowns a group as a copy of itself"
        if copy_of.rpartition(".")[0] != group.rpartition(".")[0] or not issuer_matches(
            copy_of, group.rpartition("#")[0]
        ):
            return "disowns a group as a copy of one its issuer did not make in the same boot"
        expected = seal_of(proof, copy_of)
    else:
        expected = seal_of(halfway(proof), group)
    if not hmac.compare_digest(expected, seal):
        return "proof does not match the request's seal"
    return None


def slot_problem(
    values: Mapping[str, float],
    latest: float,
    *,
    performed_by: float | None = None,
    axes: Collection[str] | None = None,
) -> tuple[str, str] | None:
    """(reason, detail) if constraint values in a record are implausible, else None.

    ``performed_by``: the slot says its part was performed, so its time cannot be
    later than :data:`PERFORMED_AHEAD` after this (the receiver's clock).
    ``axes``: the names of its task's axes; a value of any other name is no
    constraint value (soak seed 7976 without keys: a mutated record's act was
    assigned at ``vime = 80``, so no coupling gate found act's time, asked
    after it, or held assess back, and assess flew before act).
    """
    if axes is not None:
        stray = sorted(set(values) - set(axes))
        if stray:
            return "implausible", f"value {stray[0][:32]!r} names no axis of its task"
    t = values.get("time")
    if t is not None and not t <= latest:
        return "implausible", f"time {t:g} beyond {latest:g}"
    if t is not None and performed_by is not None:
        problem = performed_problem(t, performed_by)
        if problem is not None:
            return problem
    h = values.get("heading")
    if h is not None and not 0.0 <= h < 360.0:
        return "implausible", f"heading {h:g} off the circle"
    return None


class _AxisLike(Protocol):
    @property
    def name(self) -> str: ...
    @property
    def start(self) -> float: ...
    @property
    def step(self) -> float: ...
    @property
    def count(self) -> int: ...
    @property
    def periodic(self) -> bool: ...


def award_problem(values: Mapping[str, float], axes: Iterable[_AxisLike]) -> str | None:
    """Why awarded ``values`` cannot come from a cost function over ``axes``, else None.

    Every value must name one of the axes and lie inside it (a periodic axis:
    on the circle it samples).
    """
    by_name = {a.name: a for a in axes}
    for name, v in values.items():
        a = by_name.get(name)
        if a is None:
            return f"{name} is not a solicited axis"
        if a.periodic:
            lo, hi = a.start, a.start + a.count * a.step
            if not lo - _tol(a.step) <= v < hi:
                return f"{name} {v:g} off the axis {lo:g}..{hi:g}"
        else:
            lo, hi = a.start, a.start + (a.count - 1) * a.step
            if not lo - _tol(a.step) <= v <= hi + _tol(a.step):
                return f"{name} {v:g} outside the solicited {lo:g}..{hi:g}"
    return None


def role_problem(body: Message, sender: str) -> str | None:
    """Why ``sender`` cannot have sent ``body`` in its role (paper Figure 1), else None.

    A record names who does what, and only they say certain things: a status
    report on one task comes from that task's assignee (anyone may report on
    the group, index -1), and a solicitation from its lead, of the group
    (``record.lead``) or of every solicited task's re-offer (its slot's
    ``lead``) -- a lead sets both before it solicits.  A copy re-sent under
    another id, or with a name or an index flipped, is a forgery.  (Awards get
    no such rule: a lead that has not yet heard it lost a race of competing
    leads awards under the winner's name.)
    """
    if isinstance(body, Status) and body.index >= 0:
        slot = next((s for s in body.record.slots if s.index == body.index), None)
        if slot is None or slot.assignee != sender:
            return f"status report on task {body.index} not from its assignee"
    elif isinstance(body, Solicitation) and body.record.lead != sender:
        leads = {s.index: s.lead for s in body.record.slots}
        if not body.indices or any(leads.get(i) != sender for i in body.indices):
            return "solicitation not from the lead its record names"
    return None


def coupling_problem(
    tasks: Sequence[ExecutableTask], constraints: Sequence[Constraint]
) -> tuple[str, str] | None:
    """(reason, detail) if a constraint needs an axis its tasks do not have, else None.

    A lead's decomposition never makes one; a mutated record can (a heading
    separation over a task whose heading axis was renamed), and the assigner
    would refuse the round it reaches, at every award, for ever.
    """
    for ci, c in enumerate(constraints):
        parts: tuple[int, ...]
        if isinstance(c, HeadingSeparation):
            need, parts = "heading", (c.first, c.second)
        elif isinstance(c, TimeOffset):
            need, parts = "time", (c.first, c.second)
        elif isinstance(c, TimeWindow):
            need, parts = "time", (c.task,)
        else:
            continue
        for t in parts:
            if 0 <= t < len(tasks) and all(a.name != need for a in tasks[t].axes):
                return "bad_record", f"constraint {ci} needs a {need!r} axis on task {t}"
    return None
