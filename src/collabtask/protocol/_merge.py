"""Merging records: the rules every node applies identically."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from collabtask.tasks import Constraint, ExecutableTask

from . import _admission as adm
from . import _state as st
from ._assignee import AssigneeRole
from ._claim import ClaimRole
from ._context import MAX_GROUP_TASKS, MAX_PLAN_JUMP, VERSION_SHIFT, Context, RemoteProtocolError
from ._events import (
    Alert,
    TaskCompleted,
)
from ._injector import InjectorRole
from ._knowledge import _Group, _signature, _Slot
from ._lead import LeadRole
from ._monitor import MonitorRole
from ._places import Places
from ._wire import (
    GroupRecord,
    Modify,
    WireRequest,
    WireSlot,
    constraint_from_wire,
    plan_order,
)


@dataclass
class _Incoming:
    """A record's tasks and constraints as domain types, each converted at most once.

    The record is the boundary: validation converts what it checks, and the
    merge rules that take tasks from the record take these conversions.
    """

    rec: GroupRecord
    places: Places
    tasks: dict[int, ExecutableTask] = field(default_factory=dict)
    coupling: tuple[Constraint, ...] | None = None

    def task(self, i: int) -> ExecutableTask:
        """Task ``i`` of the record; raises ``ValueError`` on nonsense values."""
        t = self.tasks.get(i)
        if t is None:
            t = self.tasks[i] = self.places.task_from_wire(self.rec.tasks[i])
        return t

    def all_tasks(self) -> list[ExecutableTask]:
        return [self.task(i) for i in range(len(self.rec.tasks))]

    def constraints(self) -> tuple[Constraint, ...]:
        """The record's constraints; raises ``ValueError`` on bad arity, indices or numbers."""
        if self.coupling is None:
            n = len(self.rec.tasks)
            self.coupling = tuple(constraint_from_wire(c, n) for c in self.rec.constraints)
        return self.coupling


class Knowledge:
    """Merge the records peers send into this node's knowledge, by rules every node shares."""

    def __init__(
        self,
        ctx: Context,
        *,
        assignee: AssigneeRole,
        lead: LeadRole,
        claim: ClaimRole,
        monitor: MonitorRole,
        injector: InjectorRole,
    ) -> None:
        self.ctx = ctx
        self.assignee = assignee
        self.lead = lead
        self.claim = claim
        self.monitor = monitor
        self.injector = injector
        self.entering: _Incoming | None = None
        """The record being merged, as domain types (see :meth:`incoming`)."""

    def incoming(self, rec: GroupRecord) -> _Incoming:
        """``rec`` as domain types, converted once however many rules read it."""
        if self.entering is None or self.entering.rec is not rec:
            self.entering = _Incoming(rec, self.ctx.places)
        return self.entering

    def validate(self, rec: GroupRecord) -> None:
        try:
            self.check_record(rec)
        except ValueError as exc:
            if isinstance(exc, RemoteProtocolError):
                raise
            raise RemoteProtocolError("bad_record", str(exc)) from None
        if rec.group not in self.ctx.groups:
            self.ctx.admit(rec.group, rec.request)

    def check_record(self, rec: GroupRecord) -> None:
        n = len(rec.tasks)
        if n > MAX_GROUP_TASKS:
            raise RemoteProtocolError("bad_record", f"{n} tasks")
        self.ctx.request_xy(rec.request)  # finite, and in this node's form (docs/geography.md)
        if not all(math.isfinite(v) for v in rec.request.params.values()):
            raise RemoteProtocolError("bad_record", "non-finite parameter")
        self.ctx.check_origin(rec.group, rec.request)
        latest = self.ctx.now + self.ctx.reach
        known = self.ctx.groups.get(rec.group)
        # Status reports repeat the same tasks and constraints every few seconds: what
        # equals what we already hold was checked when it first arrived.
        same = known is not None and known.record_tasks() == rec.tasks
        if not (same and known is not None and known.wire_constraints() == rec.constraints):
            inc = self.incoming(rec)
            problem = adm.coupling_problem(inc.all_tasks(), inc.constraints())
            if problem is not None:
                raise RemoteProtocolError(*problem)
        mine = None
        if known is not None and known.epoch >> VERSION_SHIFT == rec.epoch >> VERSION_SHIFT:
            mine = {i for i, sl in enumerate(known.slots) if sl.mine is st.Assignee.ASSIGNED}
        seen = set()
        for s in rec.slots:
            if s.index >= n or s.index in seen:
                raise RemoteProtocolError("bad_record", f"slot index {s.index}")
            if not all(math.isfinite(v) for v in s.values.values()):
                raise RemoteProtocolError("bad_record", "non-finite constraint value")
            done = s.done and not s.failed
            problem = adm.slot_problem(
                s.values,
                latest,
                performed_by=self.ctx.now if done else None,
                axes=[a.name for a in rec.tasks[s.index].axes],
            )
            if problem is not None:
                raise RemoteProtocolError(*problem)
            if done and s.assignee == self.ctx.id and mine is not None and s.index in mine:
                # It says we performed a part we hold and have not begun: a forgery.
                raise RemoteProtocolError("implausible", "our own part reported performed")
            seen.add(s.index)
        if not same:
            unlike = self.template_problem(rec)
            if unlike is not None:
                raise RemoteProtocolError("bad_record", unlike)
            for i, t in enumerate(rec.tasks):
                at = self.incoming(rec).task(i).location
                problem = adm.task_problem(
                    t, self.ctx.config.area, self.ctx.config.max_task_seconds, latest, at
                )
                if problem is not None:
                    raise RemoteProtocolError(*problem)

    def template_problem(self, rec: GroupRecord) -> str | None:
        """Why a record's tasks are not what its request's template makes, if they are not.

        Which tasks a template decomposes into -- their kinds, roles, capabilities,
        consumables, durations, priorities and the names of their axes -- follows
        from the request alone (the lead's clock sets only the axes' samples), so
        every node can check it.  A record
        with a flipped capability (soak seed 4711 without keys: ``assess`` needing
        ``s%nsor``, which no vehicle has) would otherwise become the plan of every
        node at a higher epoch, and the part could never be bid on again.  A
        template this node does not know is not checked here.
        """
        if not rec.tasks or rec.request.template not in self.ctx.library:
            return None  # (no tasks yet: a claim or challenge before any lead decomposed it)
        try:
            dec = self.ctx.decompose(rec.request, self.ctx.now)
        except ValueError:
            return None
        if len(dec.tasks) != len(rec.tasks):
            return f"{len(rec.tasks)} tasks, its template makes {len(dec.tasks)}"
        inc = self.incoming(rec)
        for i, want in enumerate(dec.tasks):
            got = inc.task(i)
            same = (
                got.kind == want.kind
                and got.name == want.name
                and [a.name for a in got.axes] == [a.name for a in want.axes]
                and got.capabilities == want.capabilities
                and got.priority == want.priority
                and math.isclose(got.duration, want.duration, abs_tol=1e-9)
                and set(got.consumes) == set(want.consumes)
                and all(
                    math.isclose(got.consumes[k], v, abs_tol=1e-9) for k, v in want.consumes.items()
                )
            )
            if not same:
                return f"task {i} ({got.name or got.kind}) is not its template's"
        return None

    def merge(self, rec: GroupRecord, now: float, *, answer: bool = True) -> _Group | None:
        """Merge a peer's record of a group into ours (see the module docstring).

        Versions of the request spread with the records, both ways: a record of a
        newer version than any we know teaches it to us (as its Modify would), and
        a sender behind our newest version is told (``answer``: the Modify again).
        """
        g = self.merge_epochs(rec, now)
        if g is None:
            return None
        latest = g.latest()
        if rec.request.version > latest.version:
            self.ctx.check_remote_request(rec.request, now)
            self.learn_version(g, rec.request, now)
            self.claim.offer_claim(g, now)
        elif rec.request.version < latest.version and answer and g.pending is not None:
            # (Without a pending version our record is of the newer version, at a
            # newer group epoch: the stale sender was answered with it above.)
            self.answer_version(g, now)
        self.injector.injector_learns(g)
        return g

    def merge_epochs(self, rec: GroupRecord, now: float) -> _Group | None:
        """Merge ``rec`` by its epochs and plan; each case is one rule below, in this order."""
        if self.ctx.answer_tombstone(rec.group, now):
            return None
        self.validate(rec)
        g = self.ctx.groups.get(rec.group)
        if g is None or (not g.slots and rec.tasks) or rec.epoch > g.epoch:
            return self.newer_group_epoch_wins(g, rec, now)
        if rec.epoch < g.epoch:
            return self.older_group_epoch_is_answered(g, now)
        if rec.lead and not g.lead:
            g.lead = rec.lead
        order = self.believed_plan_order(g, rec)
        if order > 0:
            self.adopt_plan(g, rec, now)
        elif order == -1:
            self.losing_plan_is_refused(g, rec, now)
        for ws in rec.slots if order == 0 else ():
            self.merge_slot(g, rec, ws, now)
        self.performed_stays_performed(g, rec, now)
        self.monitor.schedule_monitor(g)
        return g

    def newer_group_epoch_wins(self, g: _Group | None, rec: GroupRecord, now: float) -> _Group:
        """A higher group epoch (or the first record with tasks) supersedes everything.

        Our assignments it does not repeat exactly (us, at the same task epoch and
        values) are released, so that our executor hears of it, and our rounds
        below it abandoned; what we knew was performed, and the assignments of ours
        it repeats, are kept: we still fly them.
        """
        if g is not None and g.slots:
            for i, s in enumerate(g.slots):
                if s.mine is st.Assignee.ASSIGNED:
                    new = next((x for x in rec.slots if x.index == i), None)
                    if not _same_award(s, new, self.ctx.id):
                        self.assignee.release(g, i, "superseded")
            self.lead.abandon_rounds(g.id, below=rec.epoch)
        claim = self.ctx.claims.get((rec.group, -1))
        if claim is not None and claim.epoch <= rec.epoch:
            self.claim.drop_claim(claim)  # someone already leads at (or past) our epoch
        old_mine = {i: s for i, s in enumerate(g.slots)} if g is not None else {}
        g2 = _Group(
            rec.group,
            rec.request,
            rec.epoch,
            rec.lead,
            places=self.ctx.places,
            seal=g.seal if g is not None else b"",  # the first seal stays, whatever this says
        )
        inc = self.incoming(rec)
        g2.learn(inc.all_tasks(), rec.tasks, inc.constraints(), rec.constraints)
        g2.plan, g2.planner = rec.plan, rec.planner
        if g is not None:
            g2.history = g.performed()
            if g.latest().version > rec.request.version:
                g2.pending, g2.pending_heard = g.latest(), g.pending_heard or now
        g2.slots = [_Slot(last_heard=now) for _ in rec.tasks]
        for ws in rec.slots:
            s = g2.slots[ws.index]
            s.take(ws)
            s.done = ws.done
            prev = old_mine.get(ws.index)
            if ws.done and not ws.values and prev is not None and prev.done and prev.values:
                # A record that lost what was flown (an older sender's) keeps ours.
                s.assignee, s.values = prev.assignee, dict(prev.values)
            if ws.done and not (prev is not None and prev.done):
                self.learnt_done(g2, ws, now)
            if (
                prev is not None
                and prev.mine is st.Assignee.ASSIGNED
                and _same_award(prev, ws, self.ctx.id)
            ):
                s.assignee_move("kept")
                s.accepted_at, s.status_k = prev.accepted_at, prev.status_k
        g2.watch_lead("activity_heard", now)
        self.ctx.groups[rec.group] = g2
        self.lead.carry_performed(g2, now)
        self.monitor.schedule_monitor(g2)
        return g2

    def older_group_epoch_is_answered(self, g: _Group, now: float) -> _Group:
        """The sender missed a re-offer or modification of the whole group.

        It was cut off, or restarted and was handed the task by an injector that
        was: tell it, or it may award again what the newer epoch already did.
        """
        self.ctx.stats["stale.group_epoch"] += 1
        self.monitor.answer_record(g, now)
        return g

    def believed_plan_order(self, g: _Group, rec: GroupRecord) -> int:
        """Whose plan is newer (``plan_order``), as far as the record is believed.

        -2: a newer plan relayed without keys, of which only what was performed
        was taken.
        """
        order = plan_order((rec.plan, rec.planner), (g.plan, g.planner)) if rec.tasks else 0
        if order > 0 and rec.plan > g.plan + MAX_PLAN_JUMP:
            # A plan far ahead of ours (each re-plan takes a lost part): a forgery or a
            # bit-flip, which taken whole would discard the team's real plan.
            raise RemoteProtocolError("implausible", f"plan {rec.plan} by {rec.planner!r}")
        if (
            order > 0
            and self.ctx.authenticator is None
            and self.ctx.datagram_from not in (rec.planner, *(ws.assignee for ws in rec.slots))
        ):
            # Without keys a record's names cost nothing: a newer plan is taken from its
            # planner or one of its assignees (their own reports carry it after a heal),
            # not from any relay -- a flipped count in a relayed copy would otherwise
            # discard the team's real plan.  Only what it says was performed is taken.
            self.ctx.stats["plan.not_from_its_makers"] += 1
            self.learn_performed(g, rec)
            order = -2
        return order

    def losing_plan_is_refused(self, g: _Group, rec: GroupRecord, now: float) -> None:
        """A plan that lost: none of its assignments are taken, only what was performed.

        The sender was cut off while the group was re-planned, or two leads
        re-planned it at once; it is told of the plan that won.
        """
        self.ctx.stats["stale.plan"] += 1
        self.learn_performed(g, rec)
        self.monitor.answer_record(g, now)

    def merge_slot(self, g: _Group, rec: GroupRecord, ws: WireSlot, now: float) -> None:
        """One slot of a record of our own plan, by its task epoch."""
        s = g.slots[ws.index]
        if s.closed_news(ws):
            self.slot_was_performed(g, ws, now)
        elif s.done:
            return
        elif ws.epoch > s.epoch:
            self.newer_task_epoch_wins(g, rec, ws, now)
        elif ws.epoch == s.epoch:
            self.same_task_epoch(g, rec, ws, now)
        elif ws.assignee and ws.assignee != s.assignee:
            self.older_task_epoch_is_answered(g, ws, now)

    def slot_was_performed(self, g: _Group, ws: WireSlot, now: float) -> None:
        """Performed stays performed: learn it, and stop if it was ours."""
        s = g.slots[ws.index]
        s.take_performed(ws)
        self.learnt_done(g, ws, now)
        if s.mine is st.Assignee.ASSIGNED:
            self.assignee.release(g, ws.index, "superseded")

    def newer_task_epoch_wins(self, g: _Group, rec: GroupRecord, ws: WireSlot, now: float) -> None:
        """The task was re-offered (an unanswered challenge): the re-offer's slot replaces ours."""
        s = g.slots[ws.index]
        if s.mine is st.Assignee.ASSIGNED and ws.assignee != self.ctx.id:
            self.assignee.release(g, ws.index, "superseded")
        s.take(ws)
        g.learn_task(ws.index, self.incoming(rec).task(ws.index), rec.tasks[ws.index])
        s.last_heard = now

    def same_task_epoch(self, g: _Group, rec: GroupRecord, ws: WireSlot, now: float) -> None:
        """Same epochs: learn an assignee we lacked; two assignees are Claim 2's case."""
        s = g.slots[ws.index]
        if (
            ws.assignee
            and s.assignee
            and ws.assignee != s.assignee
            and self.ctx.authenticator is None
            and self.ctx.datagram_from not in (ws.assignee, rec.planner, s.assignee)
        ):
            # Without keys, a relayed copy naming another assignee at our epoch is
            # as likely a flipped name as news: only the vehicles concerned and
            # the planner are believed.
            self.ctx.stats["plan.not_from_its_makers"] += 1
        elif ws.assignee and s.assignee and ws.assignee != s.assignee:
            self.duplicate_assignment_after_a_partition(g, ws)
        elif ws.assignee and not s.assignee:
            s.assignee, s.values, s.relaxed = ws.assignee, dict(ws.values), ws.relaxed
            s.last_heard = now
        if ws.lead and not s.lead:
            s.lead = ws.lead

    def duplicate_assignment_after_a_partition(self, g: _Group, ws: WireSlot) -> None:
        """Two assignees for one task at the same epochs: the smaller id keeps it (Claim 2).

        Every node that hears both reports reaches the same verdict; the loser
        releases the task.
        """
        s = g.slots[ws.index]
        winner = min(ws.assignee, s.assignee)
        self.ctx.stats["duplicate.resolved"] += 1
        self.ctx.events.append(
            Alert(
                "duplicate",
                g.id,
                ws.index,
                f"{s.assignee} and {ws.assignee}: {winner} keeps it",
            )
        )
        if winner != s.assignee:
            if s.mine is st.Assignee.ASSIGNED:
                self.assignee.release(g, ws.index, "superseded")
            s.assignee, s.values = ws.assignee, dict(ws.values)
            s.relaxed = ws.relaxed

    def older_task_epoch_is_answered(self, g: _Group, ws: WireSlot, now: float) -> None:
        """The sender believes in an older assignment (it was cut off during a re-offer).

        Whoever is responsible now tells it.
        """
        self.ctx.stats["stale.slot_epoch"] += 1
        if self.monitor.owns(g, ws.index):
            self.monitor.throttled_status(g, ws.index, now)

    def performed_stays_performed(self, g: _Group, rec: GroupRecord, now: float) -> None:
        """A sender that thinks a completed task is pending (it missed the report) is told."""
        for ws in rec.slots:
            if g.slots[ws.index].done and not ws.done:
                self.monitor.answer_done(g, ws.index, now)

    def adopt_plan(self, g: _Group, rec: GroupRecord, now: float) -> None:
        """Take a newer plan of the group whole: its assignments replace ours, slot by slot.

        Whole plans, never a mixture (docs/protocol.md): each plan is made by one
        lead around the assignments it held fixed, so keeping parts of two plans
        breaks the coupling that either one kept.  What either side knows was
        performed stays performed.  Rounds this node leads for the group belong
        to the plan that lost and are abandoned; an assignment of ours the new
        plan does not give us, with the same values, is released.
        """
        given = {ws.index: ws for ws in rec.slots}
        discarded = False
        for i, s in enumerate(g.slots):
            ws = given.get(i, WireSlot(i, 0))
            if s.done and not s.closed_news(ws):
                continue  # performed is performed, whatever the plan
            same = ws.assignee == s.assignee and dict(ws.values) == s.values
            if s.assignee and not same and ws.epoch <= s.epoch:
                discarded = True  # our plan had this part differently, and no older
            if s.mine is st.Assignee.ASSIGNED and not (same and ws.assignee == self.ctx.id):
                self.assignee.release(g, i, "superseded")
            s.take(ws)
            s.done = ws.done
            if ws.done:
                self.learnt_done(g, ws, now)
            g.learn_task(i, self.incoming(rec).task(i), rec.tasks[i])
            s.last_heard = now
        if discarded:
            self.ctx.stats["plan.discarded"] += 1
            self.ctx.events.append(
                Alert(
                    "duplicate",
                    g.id,
                    -1,
                    f"two plans met: {rec.planner}'s plan {rec.plan} kept whole over "
                    f"{g.planner or 'an unled'} plan {g.plan}",
                )
            )
        g.plan, g.planner = rec.plan, rec.planner
        self.ctx.stats["plan.adopted"] += 1
        for r in list(self.ctx.rounds.values()):
            if r.group == g.id and r.state not in (st.Lead.DONE, st.Lead.ABANDONED):
                r.move("superseded")
                self.lead.forget_round(r)

    def learn_performed(self, g: _Group, rec: GroupRecord) -> None:
        """Take from a record of a plan that lost only which of its parts were performed."""
        for ws in rec.slots:
            s = g.slots[ws.index]
            if s.closed_news(ws):
                if s.mine is st.Assignee.ASSIGNED:
                    self.assignee.release(g, ws.index, "superseded")
                s.take_performed(ws)
                self.learnt_done(g, ws, self.ctx.now)

    def learnt_done(self, g: _Group, ws: WireSlot, now: float) -> None:
        """Say so when a record teaches this node that a part was performed (or given up)."""
        if ws.failed:
            name = g.tasks[ws.index].name if ws.index < len(g.tasks) else ""
            self.ctx.events.append(
                Alert("failed", g.id, ws.index, f"{name or f'part {ws.index + 1}'}: {ws.failed}")
            )
            return
        self.ctx.events.append(
            TaskCompleted(f"{g.id}/{ws.index}", ws.assignee, float(ws.values.get("time", now)))
        )

    def learn_version(self, g: _Group, request: WireRequest, now: float) -> None:
        """A modification: stop any round of the old version; keep it until the new one is led.

        An assignee of the old version stops at once unless the new version asks
        for the very same task (kind, place, role): a vehicle does not fly to a
        target the operator has moved.  The same task is kept, and if performed
        before the new version is led, counts for it.
        """
        if g.slots:
            g.pending, g.pending_heard = request, now
            mine = [i for i, sl in enumerate(g.slots) if sl.mine is st.Assignee.ASSIGNED]
            if mine:
                wanted = self.ctx.signatures(request, now)
                for i in mine:
                    if wanted is not None and _signature(g.tasks[i]) not in wanted:
                        self.assignee.release(g, i, "modified")
        else:
            g.request = request
            g.watch_lead("activity_heard", now)
        g.lead = ""
        self.lead.abandon_rounds(g.id, below=2**31)
        self.monitor.schedule_monitor(g)

    def answer_version(self, g: _Group, now: float) -> None:
        """Someone reports an older version of a modified task: repeat the Modify.

        As with completion reports, one node answers: each waits a random moment
        and stays silent if it hears the same Modify first.
        """
        key = ("answer_version", g.id)
        if key not in self.ctx.timers:
            delay = self.ctx.answer_delay()
            self.ctx.set_timer(key, now + delay)

    def on_timer_answer_version(self, now: float, group: str) -> None:
        g = self.ctx.groups.get(group)
        if g is None or group in self.ctx.tombstones:
            return
        last = self.ctx.answered.get((group, -2), -math.inf)
        if now - last < self.ctx.config.t_retry:
            return
        self.ctx.answered[(group, -2)] = now
        self.ctx.stats["answered.version"] += 1
        self.ctx.send(Modify(group, g.sealed(g.latest())))


def _same_award(s: _Slot, ws: WireSlot | None, me: str) -> bool:
    """Whether a record's slot repeats our award: us, at the same task epoch and values."""
    return ws is not None and ws.assignee == me and ws.epoch == s.epoch and ws.values == s.values
