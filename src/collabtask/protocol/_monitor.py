"""The peer monitor: status reports, challenges, completion asks, answers."""

from __future__ import annotations

import math

from . import _admission as adm
from . import _state as st
from ._assignee import AssigneeRole
from ._claim import ClaimRole
from ._context import COMPLETION_ASKS, VERSION_SHIFT, Context, RemoteProtocolError
from ._events import (
    Alert,
    TaskCompleted,
)
from ._knowledge import _Group, _note_ask, _Slot
from ._lead import LeadRole
from ._wire import (
    Challenge,
    Complete,
    Modify,
    Status,
)


class MonitorRole:
    """Watch every task this node does not own: challenge, ask for completions, answer."""

    def __init__(
        self, ctx: Context, *, assignee: AssigneeRole, lead: LeadRole, claim: ClaimRole
    ) -> None:
        self.ctx = ctx
        self.assignee = assignee
        self.lead = lead
        self.claim = claim

    def schedule_monitor(self, g: _Group) -> None:
        """Arm the peer monitor at the earliest moment a report becomes overdue."""
        if g.id in self.ctx.tombstones:
            return
        deadlines = []
        if not g.slots:
            deadlines.append(g.lead_heard + self.ctx.default_t_peer() + self.ctx.monitor_offset)
        elif g.pending is not None:
            # Modified: the old version's tasks are superseded; watch for a lead of the new.
            self.ctx.set_timer(
                ("monitor", g.id),
                g.pending_heard + self.ctx.default_t_peer() + self.ctx.monitor_offset,
            )
            return
        for i, s in enumerate(g.slots):
            if s.done or s.mine is st.Assignee.ASSIGNED:
                continue
            if self.owns(g, i):
                continue
            deadlines.append(self.deadline(g, i))
        if deadlines:
            self.ctx.set_timer(("monitor", g.id), min(deadlines))
        else:
            self.ctx.cancel_timer(("monitor", g.id))

    def deadline(self, g: _Group, idx: int) -> float:
        """When task ``idx``'s reports are overdue (Figure 1e), for this node."""
        s = g.slots[idx]
        due = s.last_heard + self.ctx.t_peer(g, idx) + self.ctx.monitor_offset
        ask = self.completion_due(s)
        return due if ask is None else min(due, ask)

    def completion_due(self, s: _Slot) -> float | None:
        """When to ask for a completion report nobody heard, if it comes to that.

        The report is due when the vehicle crosses the target at its awarded
        time.  If nothing was heard of the task since that time, ``t_status``
        later this node asks (a challenge that claims nothing), up to
        ``COMPLETION_ASKS`` times ``t_challenge`` apart, an ask it hears from a
        peer counting as its own: the performer, if still around, repeats its
        report.  So a report every
        copy of which was lost is not left until the performer may be gone
        (``t_peer`` after its last status report).  Only the asking is early:
        an unanswered ask leads to a claim no sooner than ``t_peer`` allows,
        so tasks that expect silence (a long ``t_peer``) keep it.  No message
        in a loss-free run.
        """
        when = s.values.get("time") if s.assignee else None
        if when is None or s.last_heard >= when:
            return None
        asked = s.completion_asks if s.asked_for == (s.epoch, when) else 0
        if asked >= COMPLETION_ASKS:
            return None
        return (
            when
            + self.ctx.config.t_status
            + self.ctx.monitor_offset
            + asked * self.ctx.config.t_challenge
        )

    def owns(self, g: _Group, idx: int) -> bool:
        """Whether this node is *doing* what the slot's record says it is responsible for.

        A restarted node finds itself named as assignee or lead in its peers'
        records, but without the award accepted or the round in hand it owns
        nothing: it must monitor the task like any peer, not answer for it.
        """
        s = g.slots[idx]
        if s.assignee:
            return s.assignee == self.ctx.id and s.mine is st.Assignee.ASSIGNED
        if (s.lead or g.lead) != self.ctx.id:
            return False
        rid = self.ctx.round_of.get((g.id, idx))
        r = self.ctx.rounds.get(rid) if rid is not None else None
        return r is not None and r.state not in (st.Lead.DONE, st.Lead.ABANDONED)

    def responsible(self, g: _Group, idx: int) -> str:
        s = g.slots[idx]
        return s.assignee or s.lead or g.lead

    def heard(self, g: _Group, idx: int, now: float) -> None:
        s = g.slots[idx]
        s.last_heard = now
        if s.peer in (st.Peer.CHALLENGING, st.Peer.CLAIMING):
            s.peer_move("status_heard")
            claim = self.ctx.claims.get((g.id, idx))
            if claim is not None and claim.kind is st.ClaimKind.REOFFER:
                self.claim.drop_claim(claim)

    def on_Status(self, m: Status, sender: str, now: float) -> None:
        self.ctx.cancel_timer(("answer_record", m.record.group))  # someone else answered
        g = self.ctx.ports.merge(m.record, now)
        if g is None or m.record.epoch < g.epoch:
            return
        if m.index < 0:
            for i, s in enumerate(g.slots):
                if not s.assignee and self.responsible(g, i) == sender:
                    self.heard(g, i, now)
            answered = sender == g.lead or sender == m.record.lead
            g.watch_lead("lead_answered" if answered else "activity_heard", now)
        elif m.index < len(g.slots):
            s = g.slots[m.index]
            ws = next((x for x in m.record.slots if x.index == m.index), None)
            if ws is not None and ws.epoch < s.epoch:
                return  # a stale assignee; the merge has already challenged it
            if sender == s.assignee or s.done:
                self.heard(g, m.index, now)
                if sender == s.assignee:
                    s.heard_from = now
        self.schedule_monitor(g)

    def on_timer_monitor(self, now: float, group: str) -> None:
        g = self.ctx.groups.get(group)
        if g is None or group in self.ctx.tombstones or g.done():
            return
        if not g.slots:
            if now - g.lead_heard >= self.ctx.default_t_peer() + self.ctx.monitor_offset - 1e-9:
                self.challenge(g, -1, now)
            self.schedule_monitor(g)
            return
        if g.pending is not None:
            if now - g.pending_heard >= self.ctx.default_t_peer() + self.ctx.monitor_offset - 1e-9:
                self.pending_unled(g, now)
            self.schedule_monitor(g)
            return
        watched = [
            i
            for i, s in enumerate(g.slots)
            if not s.done and s.mine is not st.Assignee.ASSIGNED and not self.owns(g, i)
        ]
        for i in watched:
            s = g.slots[i]
            ask = self.completion_due(s)
            if ask is not None and now >= ask - 1e-9:
                _note_ask(s)
                self.ctx.stats["asked.completion"] += 1
                self.ctx.send(Challenge(g.record(), i, claim=False))
        overdue = [
            i
            for i in watched
            if now - g.slots[i].last_heard >= self.ctx.t_peer(g, i) + self.ctx.monitor_offset - 1e-9
        ]
        if overdue:
            pending = [i for i, s in enumerate(g.slots) if not s.done]
            never_awarded = all(not g.slots[i].assignee and not g.slots[i].lead for i in pending)
            if never_awarded and set(pending) <= set(overdue):
                self.challenge(g, -1, now)
            else:
                for i in overdue:
                    self.challenge(g, i, now)
        self.schedule_monitor(g)

    def pending_unled(self, g: _Group, now: float) -> None:
        """A modification nobody has led for t_peer (its claimer was lost, say).

        A vehicle claims the group's re-offer at the new version; a console,
        which cannot lead, repeats the Modify so that vehicles learn it.
        """
        assert g.pending is not None
        g.pending_heard = now
        self.ctx.events.append(
            Alert("overdue", g.id, -1, f"version {g.pending.version} not led for t_peer")
        )
        if self.ctx.can_lead:
            self.claim.start_claim(g, -1, st.ClaimKind.REOFFER, now)
        else:
            self.ctx.send(Modify(g.id, g.sealed(g.pending)))

    def challenge(self, g: _Group, idx: int, now: float, attempt: int = 1) -> None:
        if not self.ctx.can_lead:
            # A console cannot claim the lead after an unanswered challenge.  Its
            # challenge still spreads the record (a vehicle that never heard of the task
            # learns it: Claim 1's proof), marked so that vehicles do not hold back.
            self.ctx.send(Challenge(g.record(), idx, claim=False))
            self.ctx.events.append(Alert("overdue", g.id, idx, "no status report for t_peer"))
            for i in range(len(g.slots)) if idx < 0 else (idx,):
                g.slots[i].last_heard = now
            g.watch_lead("activity_heard", now)
            return
        self.ctx.stats["challenges"] += 1
        self.ctx.send(Challenge(g.record(), idx))
        if attempt == 1:
            self.ctx.events.append(Alert("challenge", g.id, idx, f"{self.ctx.id} challenges"))
        targets = range(len(g.slots)) if idx < 0 else (idx,)
        for i in targets:
            s = g.slots[i]
            s.last_heard = now  # re-arm: challenge again after another t_peer if need be
            if s.peer is st.Peer.CLOSED and not s.done:
                # We led its re-offer earlier; now it is someone's again, and overdue.
                s.peer_move("reassigned")
            if s.peer is st.Peer.MONITORING:
                s.peer_move("t_peer_passed")
        g.watch_lead("challenged", now)
        self.ctx.set_timer(("challenge", g.id, idx, attempt), now + self.ctx.config.t_challenge)

    def on_timer_challenge(self, now: float, group: str, idx: int, attempt: int) -> None:
        g = self.ctx.groups.get(group)
        if g is None or group in self.ctx.tombstones or g.done() or g.pending is not None:
            return  # (modified meanwhile: the new version is led, not the old re-offered)
        if idx >= 0:
            s = g.slots[idx]
            if s.done or s.peer is not st.Peer.CHALLENGING:
                return
        elif g.watch is st.LeadWatch.ANSWERED or (
            g.slots and all(s.peer is not st.Peer.CHALLENGING for s in g.slots if not s.done)
        ):
            return  # answered
        if attempt < self.ctx.config.challenge_tries:
            # Over a lossy link one unanswered challenge proves little: ask again.
            self.challenge(g, idx, now, attempt + 1)
            return
        if idx >= 0:
            s.peer_move("challenge_unanswered")
        self.claim.start_claim(g, idx, st.ClaimKind.REOFFER, now)

    def on_Challenge(self, m: Challenge, sender: str, now: float) -> None:
        g = self.ctx.ports.merge(m.record, now)
        if g is None:
            return
        if g.slots and not m.record.tasks:
            # The challenger never learnt the decomposition (it missed the solicitation,
            # the award and every report): a completion report means nothing to it, the
            # whole record does.  One node answers, the others hear it and hold back.
            self.answer_record(g, now)
            self.schedule_monitor(g)
            return
        if not m.claim and 0 <= m.index < len(g.slots):
            # Someone asked for this task's completion report: no need to ask too.
            asked = g.slots[m.index]
            if "time" in asked.values:
                _note_ask(asked)
        targets = (
            range(len(g.slots)) if m.index < 0 else (m.index,) if m.index < len(g.slots) else ()
        )
        for i in targets:
            s = g.slots[i]
            if s.done:
                self.answer_done(g, i, now)
                continue
            if s.mine is st.Assignee.ASSIGNED:
                s.assignee_move("challenged")
                self.ctx.send(Status(g.record(), i, s.values.get("time", 0.0)))
            elif self.owns(g, i):
                self.ctx.send(Status(g.record(), -1, 0.0))
            elif m.claim:
                # Someone else is already challenging: hold back while its challenge
                # and claim run their course, then challenge ourselves if nothing came
                # of it.
                hold = self.ctx.challenge_grace() - self.ctx.t_peer(g, i)
                s.last_heard = max(s.last_heard, now + hold)
        if m.index < 0 and not g.slots:
            if g.lead == self.ctx.id and (g.id, -1) in self.ctx.claims:
                self.ctx.send(Status(g.record(), -1, 0.0))
            if m.claim:
                hold = self.ctx.challenge_grace() - self.ctx.default_t_peer()
                g.watch_lead("claim_heard", now + hold)
        self.schedule_monitor(g)

    def on_Complete(self, m: Complete, sender: str, now: float) -> None:
        problem = adm.performed_problem(m.time, now)
        if problem is not None:
            raise RemoteProtocolError(*problem)
        if self.ctx.answer_tombstone(m.group, now):
            return
        g = self.ctx.groups.get(m.group)
        if g is None or m.group_epoch < g.epoch or m.index >= len(g.slots):
            return
        if m.group_epoch >> VERSION_SHIFT != g.epoch >> VERSION_SHIFT:
            # About another version's decomposition, which we have not learnt: its task
            # m.index is not our task m.index.  That record reaches us by other means.
            self.ctx.stats["stale.other_version"] += 1
            return
        s = g.slots[m.index]
        if m.vehicle == self.ctx.id and s.mine is st.Assignee.ASSIGNED:
            # It says we performed the part, and we have not begun it: a forgery.
            raise RemoteProtocolError("implausible", "our own part reported performed")
        self.ctx.cancel_timer(("answer_done", g.id, m.index))
        s.heard_from = now
        if s.failed:
            # Given up, and yet performed (a vehicle that flew it after all): performed
            # wins, and the report says what was flown.
            s.failed, s.done, s.assignee, s.values = "", False, "", {}
        if s.done:
            if "time" not in s.values and m.vehicle == s.assignee:
                s.values = _flown(m)  # learnt done from a record that did not say how
            return
        if s.mine is st.Assignee.ASSIGNED and m.vehicle != self.ctx.id:
            self.assignee.release(g, m.index, "superseded")
        outside = m.vehicle != s.assignee
        if outside or "time" not in s.values:
            # Performed by a vehicle this plan did not give the part to (one that missed
            # its release), or by one whose award we never learnt: the report says what
            # was done, not what was planned.
            s.values = _flown(m)
        s.done = True
        s.assignee = m.vehicle
        if s.peer is not st.Peer.CLOSED:
            s.peer_move("completed")
        self.ctx.events.append(TaskCompleted(f"{g.id}/{m.index}", m.vehicle, m.time))
        if outside and g.planner == self.ctx.id:
            self.lead.replan_around_performed(g, now)
        self.schedule_monitor(g)

    def answer_done(self, g: _Group, idx: int, now: float) -> None:
        """Someone thinks a completed task is pending: repeat its completion report.

        The assignee answers at once; any other node that knows waits a random
        moment and stays silent if someone answers first (one answer, not V).
        """
        key = ("answer_done", g.id, idx)
        if key in self.ctx.timers:
            return
        s = g.slots[idx]
        delay = 0.0 if s.assignee == self.ctx.id else self.ctx.answer_delay()
        self.ctx.set_timer(key, now + delay)

    def on_timer_answer_done(self, now: float, group: str, idx: int) -> None:
        g = self.ctx.groups.get(group)
        if g is None or not g.slots[idx].done:
            return
        s = g.slots[idx]
        if s.failed:
            self.throttled_status(g, -1, now)  # given up: the record says so and why
            return
        last = self.ctx.answered.get((group, idx), -math.inf)
        if now - last < self.ctx.config.t_retry:
            return
        self.ctx.answered[(group, idx)] = now
        self.ctx.send(g.completion(idx, s.assignee or self.ctx.id, 0.0))

    def answer_record(self, g: _Group, now: float) -> None:
        key = ("answer_record", g.id)
        if key in self.ctx.timers:
            return
        delay = 0.0 if g.lead == self.ctx.id else self.ctx.answer_delay()
        self.ctx.set_timer(key, now + delay)

    def on_timer_answer_record(self, now: float, group: str) -> None:
        g = self.ctx.groups.get(group)
        if g is not None and group not in self.ctx.tombstones:
            self.throttled_status(g, -1, now)

    def throttled_status(self, g: _Group, idx: int, now: float) -> None:
        last = self.ctx.answered.get((g.id, idx), -math.inf)
        if now - last < self.ctx.config.t_retry:
            return
        self.ctx.answered[(g.id, idx)] = now
        if idx < 0 or g.slots[idx].assignee != self.ctx.id:
            self.ctx.send(Status(g.record(), -1, 0.0))
        else:
            self.ctx.send(Status(g.record(), idx, g.slots[idx].values.get("time", 0.0)))


def _flown(m: Complete) -> dict[str, float]:
    """The values a completion report says were flown: its time, and heading if it has one."""
    values = {"time": float(m.time)}
    if m.heading is not None and math.isfinite(m.heading):
        values["heading"] = float(m.heading) % 360.0
    return values
