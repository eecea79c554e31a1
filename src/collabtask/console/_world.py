"""The console's picture of the mission, built from what its radio hears.

Theory of operation
-------------------
:class:`World` ingests :class:`~collabtask.console.Traffic` (datagrams,
decoded with :func:`collabtask.protocol.decode`; undecodable ones are counted
and skipped, never raised) and node events, and answers JSON-ready
snapshots for the page:

* a **timeline** of protocol messages, one row per datagram, with a short
  summary in the paper's vocabulary (solicitation, bid, award, status,
  challenge, claim...);
* per executable task a **state** -- ``offered`` (injected, no lead yet),
  ``soliciting`` (a lead asked for bids), ``assigned`` (to whom, at what time
  and heading), ``executing`` (its completion was reported and it is within
  its duration), ``done``, ``failed`` (the lead found no feasible
  assignment) or ``retracted`` -- merged from the operator node's own
  knowledge (:meth:`collabtask.protocol.Node.known_groups`) and every group
  record the traffic carries (status reports, challenges, awards and
  solicitations all carry one: the paper's Claim 1 requires exactly that);
* **alerts** an operator must see (:class:`~._alerts.AlertBook`): what the
  team decided -- a part given up (the record slot's ``failed`` reason), no
  feasible plan, a relaxed coupling constraint, a re-offer (Figure 1e: a peer
  missing status reports challenges, claims the lead and re-offers) -- and
  what went wrong: a challenge of an unfinished part, a lost vehicle, a lost
  lead, a duplicate assignment.  Each names the mission and the role; routine
  steps (claims, bids, awards) stay in the timeline;
* per task, every bidder's latest **cost function**, decoded from its bid
  over the solicited axes, with the awarded point.

Records are compared like the protocol compares them: a higher request
version, then a higher group epoch, wins; within a group epoch each slot
keeps its highest task epoch.  The world never decides anything for the
protocol; it only draws it.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import msgspec

from collabtask.costs import decode_cost
from collabtask.protocol import (
    Alert,
    Award,
    AwardAck,
    Bid,
    BidAck,
    Challenge,
    ClaimLead,
    Complete,
    Event,
    GroupRecord,
    LeadAck,
    Modify,
    Retract,
    Solicitation,
    Status,
    TaskAssigned,
    TaskCompleted,
    TaskOffer,
    TaskReleased,
    Telemetry,
    WireError,
    WireGeo,
    WireSlot,
    axes_from_wire,
    decode,
    plan_order,
)

from ._alerts import AlertBook
from ._binding import Traffic
from ._motion import VehicleView
from ._words import mission_label, relaxation_words, role_name, values_words, where_words

__all__ = ["MESSAGE_TYPES", "TASK_STATES", "World"]

MESSAGE_TYPES = (
    "TaskOffer",
    "ClaimLead",
    "LeadAck",
    "Solicitation",
    "Bid",
    "BidAck",
    "Award",
    "AwardAck",
    "Status",
    "Challenge",
    "Complete",
    "Retract",
    "Modify",
)
_RECENT = 120.0
"""Mission seconds within which a challenge explains a re-offer."""

TASK_STATES = ("offered", "soliciting", "assigned", "executing", "done", "failed", "retracted")


@dataclass(slots=True)
class _Costs:
    """The bids heard for one executable task at its latest round."""

    round: tuple[int, int]
    axes: list[dict[str, Any]]
    bidders: dict[str, list[list[float | None]]] = field(default_factory=dict)


@dataclass(slots=True)
class _Task:
    """What the world knows of one group beyond its record."""

    record: GroupRecord
    injected_at: float
    solicited: dict[int, tuple[int, int]] = field(default_factory=dict)
    """Index -> (group epoch, task epoch) of the latest solicitation heard."""
    completed: dict[int, tuple[str, float]] = field(default_factory=dict)
    """Index -> (vehicle, time) of its completion report."""
    failed: dict[int, str] = field(default_factory=dict)
    challenged: dict[int, float] = field(default_factory=dict)
    retracted_at: float | None = None
    ours: bool = False


def _rank(r: GroupRecord) -> tuple[int, int]:
    return (r.request.version, r.epoch)


def _merge_slots(old: tuple[WireSlot, ...], new: tuple[WireSlot, ...]) -> tuple[WireSlot, ...]:
    by_index = {s.index: s for s in old}
    for s in new:
        cur = by_index.get(s.index)
        if cur is None or s.epoch > cur.epoch:
            by_index[s.index] = s
        elif s.epoch == cur.epoch:
            done = cur.done or s.done
            pick = s if (s.assignee and not cur.assignee) or (s.done and not cur.done) else cur
            by_index[s.index] = pick if pick.done == done else _with_done(pick)
    return tuple(by_index[i] for i in sorted(by_index))


def _with_done(s: WireSlot) -> WireSlot:
    return msgspec.structs.replace(s, done=True)


def _finite(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


class World:
    """Everything the page shows, accumulated from traffic and events."""

    def __init__(self, node_id: str, *, max_timeline: int = 3000) -> None:
        self.node_id = node_id
        self.timeline: deque[dict[str, Any]] = deque(maxlen=max_timeline)
        self.alerts = AlertBook()
        self.stats: Counter[str] = Counter()
        self._seq = 0
        self._lost: set[str] = set()
        self._tasks: dict[str, _Task] = {}
        self._costs: dict[tuple[str, int], _Costs] = {}
        self._awards: dict[tuple[str, int], dict[str, Any]] = {}
        self._ours: set[str] = set()
        self.plane: Callable[[float | WireGeo, float], tuple[float, float]] | None = None
        """Places a record's position in the page's plane (the console's map frame);
        ``None``: metres only, a WGS84 position is given as ``lat``/``lon``."""

    def _position(self, x: float | WireGeo, y: float) -> dict[str, float | None]:
        """A wire position for the page: plane metres as ``x``/``y`` (a team's WGS84 target
        through :attr:`plane`), or, with no plane, ``lat``/``lon`` and null ``x``/``y``."""
        if isinstance(x, WireGeo):
            if self.plane is None:
                return {"x": None, "y": None, "lat": x.lat, "lon": x.lon}
            px, py = self.plane(x, y)
            return {"x": px, "y": py}
        return {"x": x, "y": y}

    # ------------------------------------------------------------------ input

    def note_injected(self, group: str, now: float) -> None:
        """The operator node injected ``group`` (so the page can mark it as ours)."""
        t = self._tasks.get(group)
        if t is not None:
            t.ours = True
        else:
            self._ours.add(group)

    def retracted(self, group: str) -> bool:
        t = self._tasks.get(group)
        return t is not None and t.retracted_at is not None

    def note_retracted(self, group: str, now: float) -> None:
        t = self._tasks.get(group)
        if t is not None and t.retracted_at is None:
            t.retracted_at = now

    def ingest(
        self,
        traffic: Iterable[Traffic],
        events: Iterable[tuple[str, Event]],
        groups: Iterable[GroupRecord],
        now: float,
    ) -> None:
        """Take in what happened since the last call."""
        for t in traffic:
            self._datagram(t)
        for rec in groups:
            self._record(rec, now)
        for node, ev in events:
            self._event(node, ev, now)

    def _record(self, rec: GroupRecord, now: float) -> _Task:
        t = self._tasks.get(rec.group)
        if t is None:
            t = self._tasks[rec.group] = _Task(rec, injected_at=now)
            if rec.group in self._ours:
                t.ours = True
        else:
            self._merge(t, rec)
        self._decided(t, rec.group, now)
        return t

    def _merge(self, t: _Task, rec: GroupRecord) -> None:
        """Take a record heard for a known group, as the protocol compares records."""
        old = t.record
        plan = plan_order((rec.plan, rec.planner), (old.plan, old.planner)) if rec.tasks else 0
        if _rank(rec) > _rank(old):
            if rec.request.version > old.request.version:
                t.completed.clear()
                t.failed.clear()
            t.record = rec
        elif _rank(rec) == _rank(old) and plan > 0:
            # A newer plan is taken whole, as the vehicles take it (docs/protocol.md).
            t.record = msgspec.structs.replace(
                rec, slots=_merge_slots(rec.slots, tuple(s for s in old.slots if s.done))
            )
        elif _rank(rec) == _rank(old) and plan == 0:
            t.record = msgspec.structs.replace(
                old,
                lead=rec.lead or old.lead,
                tasks=old.tasks or rec.tasks,
                constraints=old.constraints or rec.constraints,
                slots=_merge_slots(old.slots, rec.slots),
            )

    def _decided(self, t: _Task, group: str, now: float) -> None:
        """Alerts for what the team decided, as the latest record carries it."""
        for s in t.record.slots:
            for r in s.relaxed:
                self._alert(
                    "relaxed",
                    group,
                    s.index,
                    now,
                    t.record.planner or t.record.lead,
                    "awarded although "
                    + relaxation_words(t.record, s.index, r.constraint, float(r.by)),
                    key=(s.epoch, s.assignee, r.constraint),
                )
            reason = _failed(s)
            if reason:
                self._alert(
                    "failed",
                    group,
                    s.index,
                    now,
                    t.record.planner or t.record.lead,
                    f"given up: {reason}",
                    key=(s.epoch, reason),
                )

    def _datagram(self, tr: Traffic) -> None:
        try:
            env = decode(tr.data)
        except WireError as exc:
            self.stats[f"undecodable.{exc.reason}"] += 1
            return
        body = env.body
        if isinstance(body, Telemetry):
            # Positions are drawn on the map (the binding's vehicles), not listed: a
            # timeline of negotiation would drown in them.
            self.stats["telemetry"] += 1
            return
        kind = type(body).__name__
        group, indices, summary = self._describe(body, env.sender, tr.time)
        self._seq += 1
        self.timeline.append(
            {
                "seq": self._seq,
                "t": round(tr.time, 3),
                "type": kind,
                "from": env.sender,
                "to": tr.dest or "all",
                "group": group,
                "indices": indices,
                "summary": summary,
                "bytes": len(tr.data),
            }
        )

    def _describe(self, body: Any, sender: str, now: float) -> tuple[str, list[int], str]:
        if isinstance(body, TaskOffer):
            r = body.request
            return body.group, [], f"offers {r.template} at {where_words(r.x, r.y)}"
        if isinstance(body, ClaimLead):
            # Routine: a lead claim is a timeline row.  A lost lead is an alert where
            # the vehicle is seen lost (snapshot), and a re-offer where it happens.
            if body.record is not None:
                self._record(body.record, now)
            if body.index >= 0:
                role = self._name_of(body.group, body.index)
                return body.group, [body.index], f"claims the re-offer of {role}"
            return body.group, [], f"claims the lead (epoch {body.epoch})"
        if isinstance(body, LeadAck):
            return body.group, [], f"acknowledges {body.lead} as lead"
        if isinstance(body, Solicitation):
            t = self._record(body.record, now)
            rnd = (body.record.epoch, body.epoch)
            for i in body.indices:
                t.solicited[i] = rnd
                t.failed.pop(i, None)
            if body.epoch > 0 or body.record.epoch > 0:
                for i in body.indices:
                    why = self._reoffer_reason(t, i, body.epoch > 0, now)
                    if why:
                        self._alert(
                            "reoffer",
                            body.record.group,
                            i,
                            now,
                            sender,
                            f"{sender} re-offers it: {why}",
                            key=rnd,
                        )
            return (
                body.record.group,
                list(body.indices),
                f"solicits bids on {self._names(t, body.indices)} until T+{body.reply_by:.0f} s",
            )
        if isinstance(body, Bid):
            idx = self._bid(body, sender)
            part = f" (part {body.part + 1}/{body.parts})" if body.parts > 1 else ""
            return body.group, idx, f"bids on {len(body.costs)} task(s){part}"
        if isinstance(body, BidAck):
            return body.group, [], "acknowledges the bid"
        if isinstance(body, Award):
            t = self._record(body.record, now)
            parts = []
            for item in body.items:
                self._awards[(body.record.group, item.index)] = {
                    "vehicle": item.vehicle,
                    "values": {k: float(v) for k, v in item.values.items()},
                    "cost": _finite(item.cost),
                }
                t.failed.pop(item.index, None)
                parts.append(
                    f"{self._name(t, item.index)}→{item.vehicle} {values_words(item.values)}"
                )
            return body.record.group, [i.index for i in body.items], "awards " + "; ".join(parts)
        if isinstance(body, AwardAck):
            word = "accepts" if body.accept else "declines"
            return (
                body.group,
                [body.index],
                f"{word} the award of {self._name_of(body.group, body.index)}",
            )
        if isinstance(body, Status):
            t = self._record(body.record, now)
            if body.index < 0:
                return body.record.group, [], "lead status: still assigning"
            return (
                body.record.group,
                [body.index],
                f"status: {self._name(t, body.index)} on track, T+{body.eta:.0f} s",
            )
        if isinstance(body, Challenge):
            t = self._record(body.record, now)
            t.challenged[body.index] = now
            what = "the lead" if body.index < 0 else self._name(t, body.index)
            slot = next((s for s in body.record.slots if s.index == body.index), None)
            who = f" (assignee {slot.assignee})" if slot is not None and slot.assignee else ""
            epoch = slot.epoch if slot is not None else body.record.epoch
            if self._unfinished(t, body.index):
                self._alert(
                    "challenge",
                    body.record.group,
                    body.index,
                    now,
                    sender,
                    f"{sender} challenges {what}{who}: status reports missed",
                    key=(body.record.epoch, epoch),
                    subject=slot.assignee if slot is not None else body.record.lead,
                )
            return (
                body.record.group,
                [max(body.index, 0)] if body.index >= 0 else [],
                f"challenges {what}{who}",
            )
        if isinstance(body, Complete):
            known = self._tasks.get(body.group)
            if known is not None:
                known.completed[body.index] = (body.vehicle, now)
            role = self._name_of(body.group, body.index)
            return body.group, [body.index], f"{role} performed by {body.vehicle}"
        if isinstance(body, Retract):
            self.note_retracted(body.group, now)
            return body.group, [], "retracts the task"
        if isinstance(body, Modify):
            r = body.request
            return (
                body.group,
                [],
                f"modifies: {r.template} at {where_words(r.x, r.y)}, version {r.version}",
            )
        return "", [], type(body).__name__  # pragma: no cover - every message is listed

    @staticmethod
    def _reoffer_reason(t: _Task, index: int, single: bool, now: float) -> str:
        """Why a part is solicited again, in words; ``""`` when it is the operator's own doing.

        A recent challenge of its assignee or of the lead explains it; a single-part
        re-offer without one was given back; a whole group solicited again without
        one is a modification (or a re-plan), which the timeline shows.
        """
        seen = [t.challenged[k] for k in (index, -1) if k in t.challenged]
        if seen and now - max(seen) <= _RECENT:
            return "its assignee or lead was challenged (status reports missed)"
        if single:
            return "it was given back"
        return ""

    def _unfinished(self, t: _Task, index: int) -> bool:
        """Whether a part (``-1``: any part) is still to be performed: a challenge matters."""
        if t.retracted_at is not None:
            return False
        slots = {s.index: s for s in t.record.slots}

        def open_(i: int) -> bool:
            s = slots.get(i)
            return i not in t.completed and not (s is not None and s.done)

        if index < 0:
            return any(open_(i) for i in range(len(t.record.tasks)))
        return open_(index)

    def _bid(self, body: Bid, sender: str) -> list[int]:
        t = self._tasks.get(body.group)
        if t is None:
            return [c.index for c in body.costs]
        rnd = (body.group_epoch, body.epoch)
        out = []
        for c in body.costs:
            out.append(c.index)
            if c.index >= len(t.record.tasks):
                continue
            axes = axes_from_wire(t.record.tasks[c.index].axes)
            try:
                cf = decode_cost(axes, c.data, c.encoding)
            except Exception:  # bad bytes from the network: count, never raise
                self.stats["undecodable.cost"] += 1
                continue
            key = (body.group, c.index)
            cur = self._costs.get(key)
            if cur is None or rnd > cur.round:
                cur = self._costs[key] = _Costs(
                    rnd,
                    [
                        {"name": a.name, "start": a.start, "step": a.step, "count": a.count}
                        for a in axes
                    ],
                )
                self._awards.pop(key, None)
            elif rnd < cur.round:
                continue
            values = cf.values.reshape(cf.values.shape[0], -1)
            cur.bidders[sender] = [[_finite(float(v)) for v in row] for row in values]
        return out

    def _event(self, node: str, ev: Event, now: float) -> None:
        if isinstance(ev, Alert) and ev.kind in ("infeasible", "duplicate", "relaxed"):
            t = self._tasks.get(ev.group)
            if ev.kind == "infeasible" and t is not None:
                t.failed[ev.index] = ev.detail or "no feasible assignment"
            words = {
                "infeasible": "no feasible assignment",
                "duplicate": "two vehicles hold it",
                "relaxed": "awarded with a relaxed constraint",
            }[ev.kind]
            self._alert(
                ev.kind,
                ev.group,
                ev.index,
                now,
                node,
                f"{node}: {words}" + (f" ({ev.detail})" if ev.detail else ""),
                key=ev.detail,
            )
        elif isinstance(ev, TaskCompleted):
            group, _, idx = ev.task_id.rpartition("/")
            t = self._tasks.get(group)
            if t is not None and idx.isdigit():
                t.completed.setdefault(int(idx), (ev.vehicle, ev.time))
        elif isinstance(ev, TaskAssigned | TaskReleased):
            pass  # the traffic (awards, status reports) says the same to every console

    def _alert(
        self,
        kind: str,
        group: str,
        index: int,
        now: float,
        node: str,
        detail: str,
        *,
        key: Any,
        subject: str = "",
    ) -> None:
        t = self._tasks.get(group)
        rec = t.record if t is not None else None
        template = rec.request.template if rec is not None else "mission"
        self.alerts.add(
            kind,
            group,
            index,
            now,
            node=node,
            mission=mission_label(group, template) if group else "",
            role=role_name(rec, index),
            detail=detail,
            key=key,
            subject=subject,
        )

    def ack(self, ids: list[str] | None = None) -> int:
        """Acknowledge alerts by id (``None``: every one)."""
        return self.alerts.ack(ids)

    @staticmethod
    def _name(t: _Task, index: int) -> str:
        return role_name(t.record, index)

    def _name_of(self, group: str, index: int) -> str:
        t = self._tasks.get(group)
        return role_name(t.record if t is not None else None, index)

    def _names(self, t: _Task, indices: Iterable[int]) -> str:
        return ", ".join(self._name(t, i) for i in indices)

    # ------------------------------------------------------------------ output

    def tasks(self, now: float, lost: frozenset[str] = frozenset()) -> list[dict[str, Any]]:
        """Every group with the state of each executable task (JSON-ready).

        ``lost`` names the vehicles seen lost: a lead among them is marked so.
        """
        out = []
        for gid, t in self._tasks.items():
            r = t.record
            slots = {s.index: s for s in r.slots}
            parts = []
            finished: list[float] = []
            for i, task in enumerate(r.tasks):
                s = slots.get(i)
                state = "offered"
                assignee = s.assignee if s is not None else ""
                values = {k: float(v) for k, v in (s.values if s is not None else {}).items()}
                given_up = _failed(s)
                failed = given_up or t.failed.get(i, "")
                if t.retracted_at is not None:
                    state = "retracted"
                    finished.append(t.retracted_at)
                elif i in t.completed or (s is not None and s.done):
                    done_at = t.completed[i][1] if i in t.completed else values.get("time", now)
                    if i in t.completed and not assignee:
                        assignee = t.completed[i][0]
                    state = "executing" if now < done_at + task.duration else "done"
                    finished.append(done_at + task.duration)
                elif given_up:
                    state = "failed"  # the team gave it up: final, whoever held it
                    finished.append(now)
                elif assignee:
                    state = "assigned"
                elif i in t.failed:
                    state = "failed"
                elif i in t.solicited:
                    state = "soliciting"
                parts.append(
                    {
                        "index": i,
                        "id": f"{gid}/{i}",
                        "name": task.name or task.kind,
                        "kind": task.kind,
                        **self._position(task.x, task.y),
                        "state": state,
                        "assignee": assignee,
                        "time": values.get("time"),
                        "heading": values.get("heading"),
                        "values": values,
                        "duration": task.duration,
                        "epoch": s.epoch if s is not None else 0,
                        "challenged": t.challenged.get(i),
                        "failed": failed,
                        "given_up": bool(given_up),
                        "relaxed": [
                            relaxation_words(r, i, x.constraint, float(x.by))
                            for x in (s.relaxed if s is not None else ())
                        ],
                    }
                )
            states = [str(p["state"]) for p in parts]
            final = bool(parts) and len(finished) == len(parts) and "executing" not in states
            out.append(
                {
                    "group": gid,
                    "mission": mission_label(gid, r.request.template),
                    "template": r.request.template,
                    **self._position(r.request.x, r.request.y),
                    "params": dict(r.request.params),
                    "version": r.request.version,
                    "issuer": r.request.issuer,
                    "ours": t.ours or r.request.issuer == self.node_id,
                    "lead": r.lead,
                    "lead_lost": bool(r.lead) and r.lead in lost,
                    "epoch": r.epoch,
                    "injected_at": round(t.injected_at, 3),
                    "retracted_at": t.retracted_at,
                    "finished_at": round(max(finished), 3) if final else None,
                    "state": _group_state(states),
                    "tasks": parts,
                }
            )
        return out

    def costs(self, group: str, index: int) -> dict[str, Any] | None:
        """Each bidder's cost function for one task with the awarded point, or ``None``."""
        c = self._costs.get((group, index))
        if c is None:
            return None
        award = self._awards.get((group, index))
        t = self._tasks.get(group)
        if award is None and t is not None:
            s = next((s for s in t.record.slots if s.index == index and s.assignee), None)
            if s is not None:
                award = {"vehicle": s.assignee, "values": dict(s.values), "cost": None}
        return {
            "group": group,
            "index": index,
            "name": self._name(t, index) if t is not None else str(index),
            "round": list(c.round),
            "axes": c.axes,
            "bidders": c.bidders,
            "award": award,
        }

    def cost_index(self) -> dict[str, list[str]]:
        """Task id -> bidders whose cost functions are known."""
        return {f"{g}/{i}": sorted(c.bidders) for (g, i), c in self._costs.items()}

    def _losses(self, vehicles: list[VehicleView], now: float) -> frozenset[str]:
        """Vehicles lost now; alert once per loss, naming what each held or led."""
        # A vehicle not started yet is not lost.
        lost = frozenset(v.id for v in vehicles if not v.alive and v.started)
        for vid in sorted(lost - self._lost):
            held = []
            for t in self._tasks.values():
                if t.retracted_at is not None:
                    continue
                label = mission_label(t.record.group, t.record.request.template)
                for s in t.record.slots:
                    if s.assignee == vid and self._unfinished(t, s.index):
                        held.append(f"{role_name(t.record, s.index)} of {label}")
                if t.record.lead == vid and self._unfinished(t, -1):
                    held.append(f"the lead of {label}")
                    self._alert(
                        "lead-lost",
                        t.record.group,
                        -1,
                        now,
                        vid,
                        f"the lead {vid} is lost; a peer must claim the lead",
                        key=(t.record.epoch, vid),
                    )
            what = ", ".join(held) if held else "nothing unfinished"
            self._alert(
                "lost", "", -1, now, vid, f"{vid} lost; it held {what}", key=vid, subject=vid
            )
        self._lost = set(lost)
        return lost

    def snapshot(
        self,
        *,
        now: float,
        vehicles: Iterable[VehicleView],
        since_timeline: int = 0,
        clock: Mapping[str, Any] | None = None,
    ) -> dict[str, Any]:
        """One websocket frame: the world, timeline rows newer than the cursor, every alert."""
        views = list(vehicles)
        lost = self._losses(views, now)
        return {
            "type": "world",
            "now": round(now, 3),
            "clock": dict(clock or {}),
            "vehicles": [_vehicle(v) for v in views],
            "tasks": self.tasks(now, lost),
            "timeline": [e for e in self.timeline if e["seq"] > since_timeline],
            "alerts": self.alerts.listing(),
            "costs": self.cost_index(),
        }


def _failed(slot: WireSlot | None) -> str:
    """Why the team gave this part up (the record slot's ``failed`` reason), or ``""``."""
    reason = getattr(slot, "failed", "") if slot is not None else ""
    return reason if isinstance(reason, str) else ""


def _group_state(states: list[str]) -> str:
    if not states:
        return "offered"
    for s in ("retracted", "failed"):
        if s in states:
            return s
    if all(s == "done" for s in states):
        return "done"
    for s in ("executing", "soliciting", "offered"):
        if s in states:
            return s
    return "assigned" if all(s in ("assigned", "done") for s in states) else states[0]


def _vehicle(v: VehicleView) -> dict[str, Any]:
    return {
        "id": v.id,
        "kind": v.kind,
        "x": round(v.x, 1),
        "y": round(v.y, 1),
        "heading": round(v.heading, 1),
        "fuel": None if v.fuel is None else round(v.fuel, 2),
        "fuel_capacity": v.fuel_capacity,
        "alive": v.alive,
        "trail": [list(p) for p in v.trail],
        "task": v.task,
        "modelled": v.modelled,
        "accepted": v.accepted,
        "refused": v.refused,
        "refusal": v.refusal,
    }
