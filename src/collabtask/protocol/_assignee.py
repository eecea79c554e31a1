"""The assignee: award, status reports, release, the coupling gate."""

from __future__ import annotations

import math

from collabtask.costs import CostFunction

from . import _admission as adm
from . import _problem as pb
from . import _state as st
from ._context import GATE_ASKS, Context, RemoteProtocolError
from ._events import (
    Alert,
    TaskAssigned,
    TaskCompleted,
    TaskReleased,
)
from ._knowledge import _Group, _note_ask, _signature
from ._wire import (
    Award,
    AwardAck,
    AwardItem,
    Challenge,
    Status,
)


class AssigneeRole:
    """The winner of an award: accept it, report status, pass the coupling gate, release."""

    def __init__(self, ctx: Context) -> None:
        self.ctx = ctx

    def check_award(self, m: Award, sender: str) -> None:
        """Refuse an award of values nobody can have solicited (e.g. ``time=1e15``).

        The sender must have solicited the group; every item must be plausible (a
        time the grid can reach, a heading on the circle); ours must also lie inside
        the axes of the cost function we bid.
        """
        if sender == self.ctx.id:
            return
        if sender not in self.ctx.solicitors.get(m.record.group, ()):
            # Only a lead awards, and a lead solicits first.  A node that missed the
            # solicitation learns the assignment from the assignee's status reports, as
            # if the award had been lost; the winner cannot have missed it (it bid).
            raise RemoteProtocolError("unsolicited_award", f"from {sender!r}, not heard soliciting")
        latest = self.ctx.now + self.ctx.reach
        for item in m.items:
            if item.index >= len(m.record.tasks):
                raise RemoteProtocolError("bad_award", f"index {item.index}")
            axes = [a.name for a in m.record.tasks[item.index].axes]
            problem = adm.slot_problem(item.values, latest, axes=axes)
            if problem is not None:
                raise RemoteProtocolError("bad_award", problem[1])
            sent = self.ctx.sent_costs.get((m.record.group, m.record.epoch, item.index))
            if item.vehicle == self.ctx.id and sent is not None:
                why = adm.award_problem(item.values, sent[0].axes)
                if why is not None:
                    raise RemoteProtocolError("bad_award", f"task {item.index}: {why}")

    def release(self, g: _Group, idx: int, reason: str) -> None:
        s = g.slots[idx]
        if s.mine is st.Assignee.ASSIGNED:
            s.assignee_move(reason)  # an unknown reason is a bug: the table refuses it
            self.ctx.cancel_timer(("status", g.id, idx))
            self.ctx.events.append(TaskReleased(f"{g.id}/{idx}", reason))
        if s.assignee == self.ctx.id and reason != "executed":
            s.assignee = ""
            s.values = {}

    def holds(self, g: _Group, idx: int) -> bool:
        """Whether this vehicle is assigned task ``idx`` and has not performed it yet."""
        return g.slots[idx].mine is st.Assignee.ASSIGNED

    def announce_all(self) -> None:
        """The link is back: a status report for every task held, so no peer challenges."""
        for g in self.ctx.groups.values():
            for i, s in enumerate(g.slots):
                if s.mine is st.Assignee.ASSIGNED:
                    self.ctx.send(Status(g.record(), i, s.values.get("time", 0.0)))

    def executing(self, g: _Group, idx: int, task_id: str, now: float) -> None:
        """The vehicle is performing task ``idx``: report completion (just before, as the paper)."""
        s = g.slots[idx]
        s.assignee_move("executing")
        s.done = True
        self.ctx.cancel_timer(("status", g.id, idx))
        self.ctx.send(g.completion(idx, self.ctx.id, now))
        self.ctx.events.append(TaskCompleted(task_id, self.ctx.id, now))

    def on_Award(self, m: Award, sender: str, now: float) -> None:
        self.check_award(m, sender)
        g = (
            self.ctx.ports.merge(m.record, now)
            if sender != self.ctx.id
            else self.ctx.groups.get(m.record.group)
        )
        if g is None or m.record.epoch < g.epoch:
            return
        if (m.record.plan, m.record.planner) != (g.plan, g.planner):
            # An award of a plan that lost to a newer one (the merge told its lead).
            self.ctx.stats["stale.award"] += 1
            return
        for item in m.items:
            if item.index >= len(g.slots):
                raise RemoteProtocolError("bad_award", f"index {item.index}")
            if not all(math.isfinite(v) for v in item.values.values()):
                raise RemoteProtocolError("bad_award", "non-finite constraint value")
        for key, bs in self.ctx.bids.items():
            if (
                key[0] == g.id
                and key[1] == m.record.epoch
                and key[2] == m.epoch
                and bs.state is not st.Bidder.CLOSED
            ):
                bs.move("award_seen")
                self.ctx.cancel_timer(("bid", *key))
        for item in m.items:
            s = g.slots[item.index]
            if s.done or item.epoch < s.epoch:
                continue
            s.last_heard = now
            if item.vehicle != self.ctx.id:
                if s.mine is st.Assignee.ASSIGNED:
                    self.release(g, item.index, "superseded")
                s.epoch, s.assignee, s.values = item.epoch, item.vehicle, dict(item.values)
                s.lead = sender if m.epoch > 0 else s.lead
                continue
            answer_key = (g.id, g.epoch, item.epoch, item.index)
            if answer_key in self.ctx.award_answers:
                accept = self.ctx.award_answers[answer_key]
            elif g.pending is not None and _signature(g.tasks[item.index]) not in (
                self.ctx.signatures(g.pending, now) or ()
            ):
                # An award of the old version of a task since moved: not worth flying.
                accept = self.ctx.award_answers[answer_key] = False
            else:
                accept = self.accept(g, item, sender, now)
                self.ctx.award_answers[answer_key] = accept
            self.ctx.send(AwardAck(g.id, g.epoch, item.epoch, item.index, accept), dest=sender)
        self.ctx.ports.schedule_monitor(g)

    def accept(self, g: _Group, item: AwardItem, lead: str, now: float) -> bool:
        """Decide on our award: still feasible?  Then queue it (and displace what it bumps).

        If nothing was added to our pending tasks since we bid, and the award
        comes within ``2 * t_bid`` of the bid, the bid we sent still stands and
        is honoured; otherwise the cost is estimated afresh (a vehicle that
        cannot stop has flown on meanwhile: an award re-given from bids in hand
        after a decline, or retransmitted over a lossy link, may come late).
        """
        epoch = item.epoch
        s = g.slots[item.index]
        sent = self.ctx.sent_costs.get((g.id, g.epoch, item.index))
        if sent is None:
            # We never bid on this task at this group epoch: nothing we said makes the
            # award ours (a forgery, or a bid from before a restart without memory).
            self.ctx.stats["award.unbid"] += 1
            if s.assignee == self.ctx.id:
                s.assignee, s.values = "", {}
            return False
        task = g.tasks[item.index]
        commitments = self.ctx.commitments(exclude=(g.id, item.index))
        mine = frozenset(c.task_id for c in commitments)
        cf: CostFunction | None
        if sent is not None and sent[1] == mine and now - sent[2] <= 2 * self.ctx.config.t_bid:
            cf = sent[0]
        elif self.ctx.bidder is not None:
            cf = self.ctx.bidder.cost(task, now=now, commitments=commitments)
        else:
            cf = None
        idx = {}
        if cf is not None:
            idx = {
                a.name: a.nearest_index(item.values[a.name])
                for a in cf.axes
                if a.name in item.values
            }
        if cf is None or len(idx) != len(cf.axes) or not math.isfinite(cf.sample(idx)):
            self.ctx.stats["award.declined"] += 1
            if s.assignee == self.ctx.id:
                s.assignee, s.values = "", {}
            return False
        assert self.ctx.bidder is not None
        s.epoch, s.assignee, s.values = epoch, self.ctx.id, dict(item.values)
        s.assignee_move("awarded")
        s.accepted_at = now
        s.status_k = 0
        if epoch > 0:
            s.lead = lead
        task_id = f"{g.id}/{item.index}"
        self.ctx.events.append(TaskAssigned(task_id, task, dict(item.values), epoch))
        self.schedule_status(g, item.index, now)
        self.schedule_gate(g, item.index)
        # A higher-priority award displaces lower-priority pending tasks: re-offer them.
        for other in self.ctx.bidder.displaced(task, item.values, commitments=commitments):
            og, oi = self.ctx.split_task_id(other)
            gg = self.ctx.groups.get(og)
            if gg is not None and oi < len(gg.slots) and gg.slots[oi].mine is st.Assignee.ASSIGNED:
                self.release(gg, oi, "displaced")
                self.ctx.ports.start_claim(gg, oi, st.ClaimKind.REOFFER, now, settle=0.0)
        return True

    def schedule_status(self, g: _Group, idx: int, now: float) -> None:
        s = g.slots[idx]
        s.status_k += 1
        base = s.accepted_at + s.status_k * self.ctx.config.t_status
        spread = min(self.ctx.config.status_jitter, 0.45 * self.ctx.config.t_status)
        self.ctx.set_timer(("status", g.id, idx), max(now, base + self.ctx.jitter(spread)))

    def on_timer_status(self, now: float, group: str, idx: int) -> None:
        g = self.ctx.groups.get(group)
        if g is None or idx >= len(g.slots):
            return
        s = g.slots[idx]
        if s.mine is not st.Assignee.ASSIGNED:
            return
        s.assignee_move("status_due")
        self.ctx.send(Status(g.record(), idx, s.values.get("time", 0.0)))
        self.schedule_status(g, idx, now)

    def schedule_gate(self, g: _Group, idx: int) -> None:
        """Before crossing, make sure the coupled parts did not fall away (docs/protocol.md).

        Verify before act before assess: an assignee does not act on a target
        whose verification nobody saw happen, nor verify one whose action will
        not follow.  Of the parts tied to its own by time offsets, one due
        earlier whose completion report has not come by its time, or one due
        later not heard from for two status periods, is asked after, three times (a challenge that claims nothing: a performer still
        around answers at once, and so does any peer that knows it done; no
        message in a loss-free run).  Just before its own crossing the assignee
        gives its part back if none of the asks was answered, or a predecessor
        has no assignee, so that the rest of the mission is re-planned as a
        whole instead of flown out of order or half.
        """
        mine = g.slots[idx].values.get("time")
        before, after = pb.coupled(g, idx)
        if mine is None or not (before or after):
            return
        times = [t for j in before if (t := g.slots[j].values.get("time")) is not None]
        last = max(times) if times else mine - GATE_ASKS - 2.0
        gap = max(mine - last, 0.0)
        for phase in range(GATE_ASKS + 1):
            self.ctx.set_timer(
                ("gate", g.id, idx, phase), last + gap * (phase + 1) / (GATE_ASKS + 2)
            )

    def on_timer_gate(self, now: float, group: str, idx: int, phase: int) -> None:
        g = self.ctx.groups.get(group)
        if g is None or idx >= len(g.slots) or g.slots[idx].mine is not st.Assignee.ASSIGNED:
            return
        before, after = pb.coupled(g, idx)
        before = [j for j in before if not g.slots[j].done]
        after = [j for j in after if not g.slots[j].done]
        if phase < GATE_ASKS:
            quiet = 2 * self.ctx.config.t_status + self.ctx.config.status_jitter
            for j in before + after:
                sj = g.slots[j]
                due = sj.values.get("time")
                asks, first = sj.asks()
                if not sj.assignee or due is None:
                    continue
                # A part due before ours is asked after until its completion report
                # comes: a sign of life past its time is not a crossing (a vehicle that
                # missed it, or in an open team someone answering for a lost one).
                overdue = j in before and now >= due
                if not overdue and sj.heard_from >= first:
                    continue
                if overdue or now - sj.last_heard > quiet:
                    if j in before:
                        _note_ask(sj)
                    sj.gate_asks = (sj.epoch, sj.assignee, asks + 1, min(first, now))
                    self.ctx.stats["asked.coupled"] += 1
                    self.ctx.send(Challenge(g.record(), j, claim=False))
            return
        # An unassigned part (being re-offered) cannot be counted on either: a re-offer
        # around this part may yet move the whole mission, and a release missed now
        # would fly this part out of order.
        fallen = [j for j in before + after if not g.slots[j].assignee]
        fallen += [j for j in before + after if pb.fallen_away(g, j)]
        if not fallen:
            return
        self.ctx.stats["gate.given_back"] += 1
        names = ", ".join(g.tasks[j].name or f"part {j + 1}" for j in sorted(set(fallen)))
        self.ctx.events.append(
            Alert(
                "given_back",
                g.id,
                idx,
                f"{self.ctx.id} gives back {g.tasks[idx].name or idx}: no sign of {names} "
                "(asked three times)",
            )
        )
        self.release(g, idx, "failed")
        self.ctx.ports.start_claim(g, idx, st.ClaimKind.REOFFER, now, settle=0.0, whole=True)
