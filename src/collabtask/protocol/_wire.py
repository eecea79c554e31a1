"""The Collaborative Tasking Protocol's messages and their binary codec.

Theory of operation
-------------------
Every message is a frozen, typed ``msgspec.Struct`` encoded as a MessagePack
array (``array_like``: field names never travel) and tagged with a small
integer, inside an :class:`Envelope` that carries the protocol version, the
sender, a per-sender sequence number, the send time and an authentication
tag.  Typed decoding *is* validation: a datagram that does not match the
schema raises :class:`WireError` with msgspec's description of where it went
wrong (``Expected `int`, got `str` - at `$[4][2]```).

Knowledge about a task travels as a :class:`GroupRecord`: the composite task
(the operator's request, its decomposition into executable tasks and their
coupling constraints) together with what the sender knows of each executable
task's assignment.  Status reports and challenges carry it, which is what lets
a vehicle that joins late start a peer monitor from any one of them (the
paper's Claim 1 proof requires exactly this of both messages).

Positions travel in one of two forms (docs/geography.md, "The wire"): a
team that declares no origin sends plane metres, ``x`` and ``y``, exactly
as it always has; a team with an origin sends each target's WGS84 position
(:class:`WireGeo`, in ``x``; ``y`` is then 0), which every node converts
into its own local frame where the record becomes domain types
(:class:`collabtask.protocol._places.Places`).  Records stay in this form, so
they are the same bytes on every node whatever origin it declared.

Every encoded datagram must fit :data:`MAX_DATAGRAM` bytes (one UDP datagram
on any path with a 1,280-byte IPv6 minimum MTU).  Bids larger than that are
split by the bidder into several ``Bid`` parts (see ``docs/protocol.md``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Annotated, Final

import msgspec
from msgspec import Meta, Struct

from collabtask.costs import Axis
from collabtask.tasks import (
    Constraint,
    DistinctVehicles,
    ExecutableTask,
    HeadingSeparation,
    TimeOffset,
    TimeWindow,
)

__all__ = [
    "MAX_DATAGRAM",
    "PROTOCOL_VERSION",
    "Award",
    "AwardAck",
    "AwardItem",
    "Bid",
    "BidAck",
    "Challenge",
    "ClaimLead",
    "Complete",
    "Envelope",
    "GroupRecord",
    "LeadAck",
    "Message",
    "Modify",
    "Retract",
    "Solicitation",
    "Status",
    "TaskOffer",
    "Telemetry",
    "WireAxis",
    "WireConstraint",
    "WireCost",
    "WireError",
    "WireGeo",
    "WireRelaxation",
    "WireRequest",
    "WireSlot",
    "WireTask",
    "axes_from_wire",
    "compact",
    "compact_map",
    "constraint_from_wire",
    "constraint_to_wire",
    "datagram_tally",
    "decode",
    "encode",
    "plan_order",
    "task_from_wire",
    "task_to_wire",
]

PROTOCOL_VERSION: Final = 1
MAX_DATAGRAM: Final = 1200

Name = Annotated[str, Meta(min_length=1, max_length=64)]
"""Node and task identifiers on the wire."""
Short = Annotated[str, Meta(max_length=64)]
Seal = Annotated[bytes, Meta(max_length=32)]
Count = Annotated[int, Meta(ge=0, le=2**31)]
Index = Annotated[int, Meta(ge=0, le=255)]
Epoch = Annotated[int, Meta(ge=0, le=2**31)]
Seconds = Annotated[float, Meta(ge=0.0, le=1e6)]
Num = int | float
"""A number that travels as an int when it is whole (see :func:`compact`): decoding keeps
the int, so a record relayed by a peer stays as small as its author made it."""
PosNum = Annotated[int, Meta(gt=0)] | Annotated[float, Meta(gt=0.0)]
Duration = Annotated[int, Meta(ge=0, le=10**6)] | Annotated[float, Meta(ge=0.0, le=1e6)]
PeerTimeout = Annotated[int, Meta(gt=0, le=10**6)] | Annotated[float, Meta(gt=0.0, le=1e6)]


Latitude = Annotated[float, Meta(ge=-90.0, le=90.0)]
Longitude = Annotated[float, Meta(ge=-180.0, le=180.0)]
Altitude = (
    Annotated[int, Meta(ge=-100_000, le=10_000_000)] | Annotated[float, Meta(ge=-1e5, le=1e7)]
)


class WireGeo(Struct, array_like=True, frozen=True):
    """A WGS84 position: how a team with an origin sends a target (docs/geography.md).

    Latitude and longitude travel as float64 (9 bytes each: a float32 would be
    a metre off at longitude 180); typed decoding refuses values off the globe,
    NaN and infinities.
    """

    lat: Latitude
    """Degrees north."""
    lon: Longitude
    """Degrees east."""
    alt: Altitude = 0
    """Metres above the WGS84 ellipsoid (an int when whole)."""


Place = Num | WireGeo
"""A target's ``x`` on the wire: plane metres (with ``y``), or a :class:`WireGeo` (``y`` 0)."""


class WireError(ValueError):
    """A datagram could not be decoded; ``reason`` is a short counter key."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


# --------------------------------------------------------------------------
# Building blocks


class WireAxis(Struct, array_like=True, frozen=True):
    """A regularly sampled constraint axis (see :class:`collabtask.costs.Axis`)."""

    name: Name
    start: Num
    step: PosNum
    count: Annotated[int, Meta(ge=1, le=4096)]
    periodic: bool


class WireTask(Struct, array_like=True, frozen=True):
    """An executable task as solicited (paper Figure 3: kind, location, requested axes)."""

    kind: Name
    """Task kind name from the task library, e.g. ``"verify"``."""
    x: Place
    """Target x (metres east), or the target's WGS84 position in a team with an origin."""
    y: Num
    """Target y (metres north); 0 when ``x`` is a :class:`WireGeo`."""
    axes: tuple[WireAxis, ...]
    """Constraint axes the lead requests cost functions over."""
    capabilities: tuple[Name, ...] = ()
    """Capabilities a bidder must have."""
    consumes: dict[Name, Num] = {}
    """Payload used by performing the task."""
    priority: Annotated[int, Meta(ge=-(2**31), le=2**31 - 1)] = 0
    """Higher-priority tasks may displace lower ones on a vehicle."""
    t_peer: PeerTimeout = 30
    """Seconds a peer waits for a status report before challenging (Claim 2)."""
    duration: Duration = 0
    """Seconds the vehicle stays busy after the performance time."""
    name: Short = ""
    """The task's role in its composite, e.g. ``"verify"``."""


class WireRequest(Struct, array_like=True, frozen=True):
    """What an operator asked for: a template (or task kind) at a location."""

    template: Name
    x: Place
    """Target x (metres east), or the target's WGS84 position in a team with an origin."""
    y: Num
    """Target y (metres north); 0 when ``x`` is a :class:`WireGeo`."""
    params: dict[Name, Num] = {}
    version: Count = 0
    """Raised by every modification of the task."""
    issuer: Short = ""
    """The node that injected the task."""
    seal: Seal = b""
    """The issuer's commitment to a secret that only its retraction reveals
    (:func:`~collabtask.protocol._admission.seal_of`): without authentication a
    retraction is believed only with the secret.  Every version of a task keeps
    the seal of the first; empty in requests of nodes before it."""


class WireConstraint(Struct, array_like=True, frozen=True):
    """A coupling constraint: ``kind`` 0 time offset, 1 heading separation, 2 distinct, 3 window."""

    kind: Annotated[int, Meta(ge=0, le=3)]
    tasks: tuple[Index, ...]
    lo: Num = 0
    hi: Num = 0


class WireRelaxation(Struct, array_like=True, frozen=True):
    """One coupling constraint an award breaks, because no assignment could keep it."""

    constraint: Index
    """Index into the record's ``constraints``."""
    by: Num
    """How far the award lies outside the constraint: seconds for a time offset or
    window, degrees for a heading separation, 1 for a vehicle given two roles."""


class WireSlot(Struct, array_like=True, frozen=True):
    """What the sender knows of one executable task's assignment."""

    index: Index
    epoch: Epoch
    """Incremented at every single-task re-offer; compared after the group epoch."""
    assignee: Short = ""
    """Assigned vehicle, empty if unassigned."""
    values: dict[Name, Num] = {}
    """Awarded constraint values (``time``, ``heading``, ...)."""
    done: bool = False
    """Closed: reported complete, or given up by a lead when ``failed`` says why."""
    lead: Short = ""
    """Lead of the current single-task re-offer, if any."""
    relaxed: tuple[WireRelaxation, ...] = ()
    """Coupling constraints this award was allowed to break, and by how much: set by a
    lead that found no assignment honouring them (docs/protocol.md, re-offers)."""
    failed: Short = ""
    """Why the team gave the part up (with ``done``): no plan can fly it any more --
    its deadline passed, or the parts already flown leave it no time in the template's
    order.  Never re-offered; a completion report heard later still wins."""


class GroupRecord(Struct, array_like=True, frozen=True):
    """A composite task and the sender's knowledge of it: enough to start a peer monitor."""

    group: Name
    """Composite task id, e.g. ``"op1#3"``; executable task ids are ``"op1#3/0"`` ..."""
    request: WireRequest
    epoch: Epoch
    """Group epoch: raised whenever the whole group is re-solicited (modification, lead lost)."""
    lead: Short
    tasks: tuple[WireTask, ...]
    constraints: tuple[WireConstraint, ...] = ()
    slots: tuple[WireSlot, ...] = ()
    plan: Epoch = 0
    """Which plan the slots' assignments belong to, counted within the group epoch: every
    lead that re-plans part of the group (a re-offer) raises it.  With ``planner`` it
    orders whole plans, so that a record never mixes two (docs/protocol.md)."""
    planner: Short = ""
    """Who made that plan (empty: nobody has solicited the group yet)."""


class WireCost(Struct, array_like=True, frozen=True):
    """One cost function of a bid: samples over the solicited task's axes."""

    index: Index
    """Which solicited task."""
    encoding: Short
    """Name in :data:`collabtask.costs.ENCODINGS`."""
    data: bytes


class AwardItem(Struct, array_like=True, frozen=True):
    """One task's award: who performs it, with which constraint values."""

    index: Index
    vehicle: Name
    values: dict[Name, Num]
    cost: Num
    epoch: Epoch = 0
    """The task epoch of this award; a re-award after a decline raises it so that
    every node can tell the newer award from the declined one."""


# --------------------------------------------------------------------------
# Messages (tags are stable wire identifiers: never reuse one)


class TaskOffer(Struct, tag=1, array_like=True, frozen=True):
    """User -> all: a new task (Figure 1a).  Retransmitted until a claim is seen."""

    group: Name
    request: WireRequest


class ClaimLead(Struct, tag=2, array_like=True, frozen=True):
    """Vehicle -> all: claim the lead of a group (``index`` < 0) or of one task's re-offer."""

    group: Name
    epoch: Epoch
    """The epoch the claimer will solicit at (group epoch, or the task's epoch)."""
    index: Annotated[int, Meta(ge=-1, le=255)] = -1
    record: GroupRecord | None = None
    """The claimer's knowledge (absent in the answer to a fresh TaskOffer)."""


class LeadAck(Struct, tag=3, array_like=True, frozen=True):
    """User -> all: the injector confirms which claimer leads its task (Figure 1a/b)."""

    group: Name
    lead: Name


class Solicitation(Struct, tag=4, array_like=True, frozen=True):
    """Lead -> all: request bids on some executable tasks of a group (Figure 1c, Figure 3)."""

    record: GroupRecord
    indices: tuple[Index, ...]
    """The executable tasks being solicited."""
    epoch: Epoch
    """Task epoch of a single re-offer (0 for a group round)."""
    reply_by: Seconds
    """Bids after this mission time are ignored."""


class Bid(Struct, tag=5, array_like=True, frozen=True):
    """Bidder -> lead: cost functions, one per solicited task it can do (Figure 1d)."""

    group: Name
    group_epoch: Epoch
    epoch: Epoch
    costs: tuple[WireCost, ...]
    part: Index = 0
    parts: Annotated[int, Meta(ge=1, le=255)] = 1


class BidAck(Struct, tag=6, array_like=True, frozen=True):
    """Lead -> bidder: bid received."""

    group: Name
    group_epoch: Epoch
    epoch: Epoch
    part: Index = 0


class Award(Struct, tag=7, array_like=True, frozen=True):
    """Lead -> all: the chosen vehicle and constraint values for each task (broadcast so peers learn it)."""

    record: GroupRecord
    epoch: Epoch
    items: tuple[AwardItem, ...]


class AwardAck(Struct, tag=8, array_like=True, frozen=True):
    """Winner -> lead: accept, or decline when the award is no longer feasible."""

    group: Name
    group_epoch: Epoch
    epoch: Epoch
    """The award item's epoch."""
    index: Index
    accept: bool


class Status(Struct, tag=9, array_like=True, frozen=True):
    """Assignee (or lead, before award) -> all: every ``t_status``; carries the whole group record."""

    record: GroupRecord
    index: Annotated[int, Meta(ge=-1, le=255)]
    """The task reported on; -1 for a lead's report on a group still being assigned."""
    eta: Num = 0
    """Estimated (assigned) performance time."""


class Challenge(Struct, tag=10, array_like=True, frozen=True):
    """Peer -> all: status missed for ``t_peer``, or two assignees seen for one task."""

    record: GroupRecord
    index: Annotated[int, Meta(ge=-1, le=255)]
    """Challenged task; -1 challenges the group's lead."""
    claim: bool = True
    """Whether the challenger will claim the lead if unanswered (a console will not:
    its challenge only spreads the record, and must not hold the vehicles back)."""


class Complete(Struct, tag=11, array_like=True, frozen=True):
    """Assignee -> all: the task is being performed now (sent just before execution)."""

    group: Name
    group_epoch: Epoch
    index: Index
    epoch: Epoch
    vehicle: Name
    time: Num
    heading: Num | None = None
    """The awarded approach heading, if the task has one: a node whose plan gave the part
    to another vehicle still learns what was flown (older nodes omit it)."""


class Retract(Struct, tag=12, array_like=True, frozen=True):
    """Issuer -> all, relayed by any holder of the tombstone: withdraw a task at any stage."""

    group: Name
    proof: Seal = b""
    """The secret the request's seal commits to (its issuer's retraction, passed on
    verbatim by every relay); or, with ``copy_of``, the half-way key that shows
    the sealed request is a copy of another group's (the issuer disowning a forgery)."""
    copy_of: Short = ""
    """For a disowning retraction: the genuine group whose seal the forgery copied."""


class Modify(Struct, tag=13, array_like=True, frozen=True):
    """Issuer -> all: change a task underway; the group is re-offered at a new version."""

    group: Name
    request: WireRequest


MAX_TALLY = 2**32 - 1
"""Largest datagram count telemetry carries (a count past it is sent as this)."""
REFUSAL_LENGTH = 22
"""Longest refusal reason telemetry carries (the node's longest, ``reject.unknown_signer``, is 21)."""


class Telemetry(Struct, tag=14, array_like=True, frozen=True):
    """Vehicle -> all: where it is and what it has left (for consoles; not in the paper).

    The paper's status report says nothing of position, so an operator console
    could only guess where vehicles are.  A vehicle whose node has a
    ``t_telemetry`` broadcasts its pose at most that often.  No protocol
    decision depends on it: peers still judge liveness by status reports.

    ``accepted``, ``refused`` and ``refusal`` (:func:`datagram_tally`) let a
    console show a vehicle refusing an operator's unsigned messages, or a
    forger's.  They came later: a datagram without them decodes with their
    defaults, and an older node ignores them.  They cost 3 bytes while all is
    well (a ucav's 74-byte telemetry becomes 77) and at most 33 (counts past
    65,535 take 5 bytes each, the longest reason 23): 107 bytes.
    """

    kind: Short
    x: Place
    """Metres east, or the vehicle's WGS84 position in a team with an origin."""
    y: Num
    """Metres north; 0 when ``x`` is a :class:`WireGeo`."""
    heading: Num
    """Degrees, 0 = +x, counter-clockwise (the paper's convention); in a team with an
    origin, about true north at the vehicle (``math_heading`` of its true bearing)."""
    speed: Num = 0
    """Metres per second."""
    fuel: Num | None = None
    """Fuel or battery left, in its kind's unit (None: no fuel model)."""
    capacity: Num | None = None
    """Full tank, same unit (None: unknown)."""
    tasks: Annotated[int, Meta(ge=0, le=255)] = 0
    """Executable tasks it is assigned and has not yet performed."""
    accepted: Annotated[int, Meta(ge=0, le=MAX_TALLY)] = 0
    """Datagrams it has accepted since it started (its ``recv.*`` counters)."""
    refused: Annotated[int, Meta(ge=0, le=MAX_TALLY)] = 0
    """Datagrams it has refused since it started (``drop.*`` and ``reject.*``)."""
    refusal: Annotated[str, Meta(max_length=REFUSAL_LENGTH)] = ""
    """Its most frequent refusal reason, e.g. ``reject.unsigned`` (``""``: none yet)."""


def datagram_tally(stats: Mapping[str, int]) -> tuple[int, int, str]:
    """``(accepted, refused, top refusal)`` from a node's counters, as telemetry carries them.

    Accepted: ``recv.*`` (decoded, authentic, handled).  Refused: ``drop.*``
    (undecodable or nonsensical) and ``reject.*`` (failed authentication);
    ``ignored.*`` (someone else's, or our own echo) is neither.  The top
    reason is the largest refused counter, ties broken by name.
    """
    accepted = sum(v for k, v in stats.items() if k.startswith("recv."))
    refusals = {k: v for k, v in stats.items() if v > 0 and k.startswith(("drop.", "reject."))}
    top = min(refusals, key=lambda k: (-refusals[k], k)) if refusals else ""
    refused = sum(refusals.values())
    return min(accepted, MAX_TALLY), min(refused, MAX_TALLY), top[:REFUSAL_LENGTH]


Message = (
    TaskOffer
    | ClaimLead
    | LeadAck
    | Solicitation
    | Bid
    | BidAck
    | Award
    | AwardAck
    | Status
    | Challenge
    | Complete
    | Retract
    | Modify
    | Telemetry
)


class Envelope(Struct, array_like=True, frozen=True):
    """What travels in one datagram."""

    version: int
    """Protocol version (:data:`PROTOCOL_VERSION`)."""
    sender: Name
    seq: Count
    """Per-sender sequence number, strictly increasing."""
    sent_at: float
    """Sender's mission clock at transmission."""
    body: Message
    dest: Short = ""
    """Addressee of a unicast message; empty for a broadcast.  Receivers drop what is not theirs."""
    auth: bytes = b""
    """Authentication tag over the other fields (filled by the security layer)."""


_encoder = msgspec.msgpack.Encoder()
_decoder = msgspec.msgpack.Decoder(Envelope)


def encode(envelope: Envelope) -> bytes:
    """Encode an envelope; raises ``ValueError`` if it would not fit one datagram."""
    data = _encoder.encode(envelope)
    if len(data) > MAX_DATAGRAM:
        raise ValueError(
            f"{type(envelope.body).__name__} encodes to {len(data)} bytes, over {MAX_DATAGRAM}"
        )
    return data


def decode(data: bytes) -> Envelope:
    """Decode and validate one datagram.  Raises :class:`WireError` (never anything else)."""
    if len(data) > MAX_DATAGRAM:
        raise WireError("oversize", f"{len(data)} bytes")
    try:
        env = _decoder.decode(data)
    except msgspec.ValidationError as exc:
        raise WireError("invalid", str(exc)) from None
    except msgspec.DecodeError as exc:
        raise WireError("malformed", str(exc)) from None
    except Exception as exc:  # defensive: msgspec should raise only the above
        raise WireError("malformed", repr(exc)) from None
    if env.version != PROTOCOL_VERSION:
        raise WireError("version", f"protocol version {env.version}, expected {PROTOCOL_VERSION}")
    if not math.isfinite(env.sent_at):
        raise WireError("invalid", "sent_at is not finite")
    return env


# --------------------------------------------------------------------------
# Conversions between wire structs and the pure layers' types


def plan_order(a: tuple[int, str], b: tuple[int, str]) -> int:
    """1 if plan ``a`` (count, planner) supersedes ``b``, -1 if ``b`` supersedes ``a``, 0 if equal.

    Plans (``GroupRecord.plan``, ``planner``) are compared within one group
    epoch: the higher count wins; at equal counts a plan beats no plan, and of
    two planners the smaller id wins (as competing leads of one round do), so
    every node -- and every console -- that sees both reaches the same verdict.
    """
    if a == b:
        return 0
    if a[0] != b[0]:
        return 1 if a[0] > b[0] else -1
    if not a[1] or not b[1]:
        return 1 if a[1] else -1
    return 1 if a[1] < b[1] else -1


def compact(v: float) -> float:
    """``v`` as an int when it is integral, so that it encodes in 1-5 bytes, not 9.

    Constraint values on the paper's grid (times every 5 s, headings every 45
    degrees), coordinates and timeouts are usually whole numbers; MessagePack
    encodes a small int in one byte and decoding accepts an int for a float
    field.  This keeps a four-task group record inside one datagram.
    """
    if isinstance(v, int):
        return v
    if math.isfinite(v) and v.is_integer() and abs(v) < 2**53:
        return int(v)
    return v


def compact_map(m: Mapping[str, float]) -> dict[str, float]:
    return {k: compact(float(v)) for k, v in m.items()}


def axes_from_wire(axes: tuple[WireAxis, ...]) -> tuple[Axis, ...]:
    """Axes from the wire; raises ``ValueError`` on nonsense values."""
    return tuple(Axis(a.name, a.start, a.step, a.count, a.periodic) for a in axes)


def task_to_wire(task: ExecutableTask, place: tuple[Place, Num] | None = None) -> WireTask:
    """``task`` as solicited; ``place`` is its position's wire form (default: plane metres)."""
    x, y = task.location
    px, py = place if place is not None else (compact(float(x)), compact(float(y)))
    return WireTask(
        kind=task.kind,
        x=px,
        y=py,
        axes=tuple(
            WireAxis(a.name, compact(a.start), compact(a.step), a.count, a.periodic)
            for a in task.axes
        ),
        capabilities=tuple(sorted(task.capabilities)),
        consumes=compact_map(task.consumes),
        priority=task.priority,
        t_peer=compact(task.t_peer),
        duration=compact(task.duration),
        name=task.name,
    )


def task_from_wire(task: WireTask, location: tuple[float, float] | None = None) -> ExecutableTask:
    """Executable task from the wire; raises ``ValueError`` on nonsense values.

    ``location`` is the task's plane position when the wire carries a
    :class:`WireGeo` (the node's frame converts it); metres are taken as they are.
    """
    if location is None:
        if isinstance(task.x, WireGeo):
            raise ValueError("geographic position, but no frame to convert it")
        location = (task.x, task.y)
    numbers = (*location, task.t_peer, task.duration, *task.consumes.values())
    for v in (*numbers, *(a.start for a in task.axes), *(a.step for a in task.axes)):
        if not math.isfinite(v):
            raise ValueError("non-finite number in task")
    return ExecutableTask(
        kind=task.kind,
        location=location,
        axes=axes_from_wire(task.axes),
        capabilities=frozenset(task.capabilities),
        consumes=dict(task.consumes),
        priority=task.priority,
        t_peer=task.t_peer,
        duration=task.duration,
        name=task.name,
    )


def constraint_to_wire(c: Constraint) -> WireConstraint:
    if isinstance(c, TimeOffset):
        return WireConstraint(0, (c.first, c.second), compact(c.lo), compact(c.hi))
    if isinstance(c, HeadingSeparation):
        return WireConstraint(1, (c.first, c.second), compact(c.min_deg), 0)
    if isinstance(c, DistinctVehicles):
        return WireConstraint(2, tuple(c.tasks), 0, 0)
    return WireConstraint(3, (c.task,), compact(c.lo), compact(c.hi))


def constraint_from_wire(c: WireConstraint, n_tasks: int) -> Constraint:
    """Constraint from the wire; raises ``ValueError`` on bad arity, indices or numbers."""
    if any(i >= n_tasks for i in c.tasks):
        raise ValueError("constraint names a task outside the group")
    if c.kind == 2:
        return DistinctVehicles(tuple(c.tasks))
    if math.isnan(c.lo) or math.isnan(c.hi):
        raise ValueError("NaN bound in constraint")
    if c.kind == 3:
        if len(c.tasks) != 1:
            raise ValueError("time window takes one task")
        return TimeWindow(c.tasks[0], c.lo, c.hi)
    if len(c.tasks) != 2:
        raise ValueError("pairwise constraint takes two tasks")
    if c.kind == 0:
        if c.lo > c.hi:
            raise ValueError("time offset lo > hi")
        return TimeOffset(c.tasks[0], c.tasks[1], c.lo, c.hi)
    return HeadingSeparation(c.tasks[0], c.tasks[1], c.lo)
