"""The task lead: rounds, solicitation, collection, award, decline, the re-offer ladder."""

from __future__ import annotations

from collections.abc import Sequence

from collabtask.assign import Solution
from collabtask.costs import decode_cost
from collabtask.tasks import (
    ExecutableTask,
    Placement,
    coupling_violations,
)

from . import _problem as pb
from . import _state as st
from ._assignee import AssigneeRole
from ._context import VERSION_SHIFT, Context, RemoteProtocolError, log
from ._events import (
    Alert,
)
from ._knowledge import _Group, _Round, _signature, _Slot
from ._problem import _with_axes
from ._wire import (
    Award,
    AwardAck,
    AwardItem,
    Bid,
    BidAck,
    Solicitation,
    Status,
    WireRelaxation,
    compact,
    compact_map,
)


class LeadRole:
    """Lead rounds: solicit, collect bids, award, take declines, climb the re-offer ladder."""

    def __init__(self, ctx: Context, *, assignee: AssigneeRole) -> None:
        self.ctx = ctx
        self.assignee = assignee

    def carry_performed(self, g: _Group, now: float) -> None:
        """Mark done the tasks of a new version identical to ones already performed.

        A modification replaces the task, but an executable task identical (kind,
        place, role) to one performed under an earlier version is not done again.
        A node that knows of it says so (a completion report under the new epoch),
        so that a lead that never heard of it -- one restarted without memory --
        learns it before awarding.
        """
        for i, t in enumerate(g.tasks):
            flown = g.history.get(_signature(t))
            s = g.slots[i]
            if flown is None or s.done:
                continue
            if s.mine is st.Assignee.ASSIGNED:
                self.assignee.release(g, i, "superseded")
            # What was flown travels on: the parts still ahead are planned around it.
            by, values = flown
            s.done, s.assignee, s.values = True, by or self.ctx.id, dict(values)
            self.ctx.ports.answer_done(g, i, now)

    def abandon_rounds(self, group: str, below: int) -> None:
        for r in list(self.ctx.rounds.values()):
            if (
                r.group == group
                and r.gepoch < below
                and r.state not in (st.Lead.DONE, st.Lead.ABANDONED)
            ):
                r.move("superseded")
                self.forget_round(r)
        for _key, c in list(self.ctx.claims.items()):
            if c.group == group and c.kind is st.ClaimKind.REOFFER:
                self.ctx.ports.drop_claim(c)

    def lead_group(self, g: _Group, epoch: int, now: float) -> None:
        """Decompose the (newest) request and solicit every executable task not yet done."""
        request = g.latest()
        epoch = max(epoch, request.version << VERSION_SHIFT)
        try:
            dec = self.ctx.decompose(request, now)
        except ValueError as exc:  # TaskLanguageError: unknown template, bad parameters
            self.ctx.stats["lead.decompose_failed"] += 1
            log.warning("%s: cannot decompose %s: %s", self.ctx.id, g.id, exc)
            return
        # A modification replaces the task: what the new version asks for is done again,
        # except an executable task identical (kind, place, role) to one already performed.
        performed = g.performed()
        for i, s in enumerate(g.slots):
            if s.mine is st.Assignee.ASSIGNED:
                self.assignee.release(g, i, "superseded")
        self.abandon_rounds(g.id, below=epoch + 1)
        g.epoch, g.lead, g.request, g.pending = epoch, self.ctx.id, request, None
        g.plan, g.planner = 0, self.ctx.id
        g.history = performed
        g.tasks = list(dec.tasks)
        g.constraints = tuple(dec.constraints)
        g.slots = [_Slot(last_heard=now) for _ in g.tasks]
        self.carry_performed(g, now)
        todo = tuple(i for i, s in enumerate(g.slots) if not s.done)
        if todo:
            self.solicit(g, todo, 0, now)

    def solicit(
        self, g: _Group, indices: tuple[int, ...], epoch: int, now: float, *, relax: int = 0
    ) -> None:
        """Open a round for ``indices`` (docs/protocol.md, re-offers that keep the coupling).

        Assigned siblings stay fixed and each task's time axis is cut to the
        window they leave it.  When a window is already empty or past, no bid
        could help: the round takes in the siblings not yet flown, so the rest
        of the mission moves later as a whole, as a lead planning it afresh
        would; only when nothing is left to move is the coupling relaxed, and
        then never so far as to invert the template's order.
        """
        # Parts open in the plan (re-offered by a lead whose round lapsed, or assigned
        # to a vehicle the coupling gate found silent) are planned with these: their
        # coupling goes through no fixed value, so only a joint round can keep it.
        wider = pb.with_open_siblings(g, indices)
        if wider != indices:
            indices, epoch = wider, self.replan(g, wider, now)
        while True:
            fixed = pb.fixed_siblings(g, indices)
            windows = pb.round_windows(g, indices, fixed, relax)
            hopeless = [
                i
                for i, (lo, hi, _) in windows.items()
                if pb.round_axes(self.ctx.config, g, i, lo, hi, now) is None
            ]
            if not hopeless:
                break
            step = pb.escalate(self.ctx.config, g, indices, relax, now)
            if step is None:
                break
            indices, relax = step
            epoch = self.replan(g, indices, now)
        why = (
            "the parts already flown leave no time in the template's order"
            if fixed
            else "its time window has passed"
        )
        if hopeless and all(s.done for s in fixed.values()):
            # Even the most relaxed windows are past, nothing is left to move, and what
            # holds them is performed (or there is nothing but their deadline): no plan
            # can fly these parts any more, now or later.  Give them up, say why, and
            # fly what remains of the mission in its order.
            self.give_up(g, hopeless, why)
            indices = tuple(i for i in indices if i not in hopeless)
            if not indices:
                return
            hopeless = []
        tasks: dict[int, ExecutableTask] = {}
        for i in indices:
            task = g.tasks[i]
            lo, hi, _ = windows[i]
            stale = any(a.name == "time" and a.stop < now for a in task.axes)
            if fixed or epoch > 0 or stale or pb.windowed(lo, hi):
                axes = pb.round_axes(self.ctx.config, g, i, lo, hi, now)
                if axes is not None:
                    task = _with_axes(task, axes)
                    g.tasks[i] = task
            tasks[i] = task
        self.ctx.rid += 1
        close = pb.reply_by(self.ctx.config, windows, fixed, now)
        r = _Round(self.ctx.rid, g.id, g.epoch, epoch, indices, tasks, close)
        r.relaxed = relax
        self.ctx.rounds[r.rid] = r
        for i in indices:
            self.ctx.round_of[(g.id, i)] = r.rid
            g.slots[i].last_heard = now
        if hopeless:
            # Held by a sibling about to cross (it may yet be given back): wait and see.
            r.move("no_feasible_assignment")
            names = ", ".join(g.tasks[i].name or f"part {i + 1}" for i in hopeless)
            why = "the parts held fixed leave no time in the template's order"
            self.ctx.events.append(Alert("infeasible", g.id, hopeless[0], f"{names}: {why}"))
            self.ctx.set_timer(("resolicit", r.rid), now + self.backoff(g.id, indices))
            return
        sol = Solicitation(g.record(), indices, epoch, r.reply_by)
        self.ctx.send(sol)
        self.ctx.set_timer(("reply_by", r.rid), r.reply_by)
        self.ctx.set_timer(("echo", r.rid), r.reply_by - self.ctx.config.t_bid / 2)
        self.ctx.set_timer(("lead_status", r.rid), now + self.ctx.config.t_status)
        # The lead is one of the team: it bids on its own solicitation like everyone else.
        self.ctx.ports.bid_on(sol, self.ctx.id, now)

    def give_up(self, g: _Group, parts: Sequence[int], why: str) -> None:
        """Close ``parts`` as failed: never re-offered, announced with the reason.

        The record carries it (``WireSlot.failed``), so every node and console
        sees the same outcome; a completion report heard later still wins.
        """
        for i in parts:
            s = g.slots[i]
            if s.mine is st.Assignee.ASSIGNED:
                self.assignee.release(g, i, "failed")
            s.assignee, s.values, s.relaxed, s.lead = "", {}, (), self.ctx.id
            s.done, s.failed = True, why
            self.ctx.stats["lead.gave_up"] += 1
        names = ", ".join(g.tasks[i].name or f"part {i + 1}" for i in parts)
        self.ctx.events.append(
            Alert("failed", g.id, parts[0], f"{names}: {why}; given up, not re-offered")
        )
        self.ctx.send(Status(g.record(), -1, 0.0))

    def replan(self, g: _Group, indices: tuple[int, ...], now: float) -> int:
        """Take every task of ``indices`` back for one new round of this node's; its epoch."""
        epoch = max(g.slots[i].epoch for i in indices) + 1
        for i in indices:
            s = g.slots[i]
            if s.mine is st.Assignee.ASSIGNED:
                self.assignee.release(g, i, "superseded")
            s.epoch, s.lead, s.assignee, s.values, s.relaxed = epoch, self.ctx.id, "", {}, ()
            s.last_heard = now
            rid = self.ctx.round_of.get((g.id, i))
            old = self.ctx.rounds.get(rid) if rid is not None else None
            if old is not None and old.state not in (st.Lead.DONE, st.Lead.ABANDONED):
                old.move("superseded")
                self.forget_round(old)
        return epoch

    def on_timer_echo(self, now: float, rid: int) -> None:
        """Halfway to reply-by, repeat a solicitation too few vehicles have answered.

        A coupled round needs a bid per task from distinct vehicles; one broadcast
        lost to a few of them would leave it infeasible and back off for many
        seconds.  Vehicles that already bid ignore the copy; no message when every
        task can already be had (so none in a loss-free run of a big enough team).
        """
        r = self.ctx.rounds.get(rid)
        g = self.ctx.groups.get(r.group) if r is not None else None
        if r is None or g is None or r.state is not st.Lead.SOLICITING:
            return
        if len(r.bids) >= len(r.indices):
            return
        self.ctx.stats["solicit.repeated"] += 1
        self.ctx.send(Solicitation(g.record(), r.indices, r.epoch, r.reply_by))

    def on_timer_lead_status(self, now: float, rid: int) -> None:
        r = self.ctx.rounds.get(rid)
        if r is None or r.state in (st.Lead.DONE, st.Lead.ABANDONED):
            return
        g = self.ctx.groups.get(r.group)
        if g is None:
            return
        self.ctx.send(Status(g.record(), -1, 0.0))
        self.ctx.set_timer(
            ("lead_status", rid),
            now + self.ctx.config.t_status + self.ctx.jitter(self.ctx.config.status_jitter),
        )

    def on_Bid(self, m: Bid, sender: str, now: float) -> None:
        if self.ctx.answer_tombstone(m.group, now):
            return
        rid = None
        for wc in m.costs:
            rid = self.ctx.round_of.get((m.group, wc.index))
            if rid is not None:
                break
        r = self.ctx.rounds.get(rid) if rid is not None else None
        if r is None or r.gepoch != m.group_epoch or r.epoch != m.epoch:
            raise RemoteProtocolError("unknown_round")
        # Acknowledge even late bids, so the bidder stops retransmitting.
        self.ctx.send(BidAck(m.group, m.group_epoch, m.epoch, m.part), dest=sender)
        if r.state is not st.Lead.SOLICITING or now > r.reply_by + 1e-9:
            self.ctx.stats["bid.late"] += 1
            return
        got = r.bids.setdefault(sender, {})
        for wc in m.costs:
            task = r.tasks.get(wc.index)
            if task is None:
                raise RemoteProtocolError("bad_bid", f"task {wc.index} was not solicited")
            try:
                cf = decode_cost(task.axes, wc.data, wc.encoding)
            except ValueError as exc:
                raise RemoteProtocolError("bad_cost", str(exc)) from None
            got[wc.index] = cf

    def on_timer_reply_by(self, now: float, rid: int) -> None:
        r = self.ctx.rounds.get(rid)
        g = self.ctx.groups.get(r.group) if r is not None else None
        if r is None or g is None or r.state is not st.Lead.SOLICITING:
            return
        if g.epoch != r.gepoch or all(g.slots[i].done for i in r.indices):
            r.move("superseded")
            self.forget_round(r)
            return
        sol = pb.assign(self.ctx.config, g, r, others=self.ctx.groups.values())
        if not sol.feasible:
            r.move("no_feasible_assignment")
            step = pb.escalate(self.ctx.config, g, r.indices, r.relaxed, now)
            if step is not None:
                # Nobody can make the window the assigned siblings leave, and it is a
                # few seconds wide: waiting to retry would only let it pass.  Re-plan
                # with the siblings not yet flown; failing that, relax (docs/protocol.md).
                self.resolicit(g, r, now, indices=step[0], relax=step[1])
                return
            self.ctx.events.append(Alert("infeasible", g.id, r.indices[0], sol.reason or ""))
            self.ctx.set_timer(("resolicit", rid), now + self.backoff(g.id, r.indices))
            return
        r.move("reply_by_passed")
        self.award(g, r, sol, now)

    def award(self, g: _Group, r: _Round, sol: Solution, now: float) -> None:
        new_items = []
        for a in sol.assignments:
            if a.task in r.items:
                continue  # held fixed while re-solving around a decline
            item = AwardItem(
                a.task,
                a.vehicle,
                compact_map(a.values),
                compact(float(a.cost)),
                r.next_epoch.get(a.task, r.epoch),
            )
            r.items[a.task] = item
            new_items.append(item)
            s = g.slots[a.task]
            s.assignee, s.values, s.epoch = a.vehicle, dict(item.values), item.epoch
            s.last_heard = now
        self.note_relaxations(g, r, [it.index for it in new_items])
        r.award_tries = 1
        award = Award(g.record(), r.epoch, tuple(new_items))
        self.ctx.send(award)
        self.assignee.on_Award(award, self.ctx.id, now)  # our own share of the award, if any
        self.ctx.set_timer(("award", r.rid), now + self.ctx.config.t_retry)

    def note_relaxations(self, g: _Group, r: _Round, awarded: Sequence[int]) -> None:
        """Record on each new award which coupling constraints it breaks, and say so.

        Only a relaxed round may break any; one that is not relaxed and still
        does is a fault of this node's (counted and logged, and still recorded,
        so that what is flown is never silently off the template).
        """
        found = coupling_violations(
            list(g.constraints),
            {
                i: Placement(s.assignee, s.values)
                for i, s in enumerate(g.slots)
                if (s.assignee or s.done) and s.values
            },
            names=[t.name for t in g.tasks],
        )
        for i in awarded:
            mine = [v for v in found if i in v.tasks]
            by: dict[int, float] = {}
            for v in mine:
                by[v.constraint] = by.get(v.constraint, 0.0) + v.by
            g.slots[i].relaxed = tuple(
                WireRelaxation(k, compact(round(x, 3))) for k, x in sorted(by.items())
            )
            if not mine:
                continue
            if not r.relaxed:
                self.ctx.stats["plan.breach"] += 1
                log.warning(
                    "%s: award of %s/%d breaks its coupling: %s", self.ctx.id, g.id, i, mine
                )
            words = "; ".join(v.detail for v in mine)
            self.ctx.events.append(
                Alert("relaxed", g.id, i, f"{words} (no vehicle could keep the coupling)")
            )

    def on_timer_award(self, now: float, rid: int) -> None:
        r = self.ctx.rounds.get(rid)
        g = self.ctx.groups.get(r.group) if r is not None else None
        if r is None or g is None or r.state is not st.Lead.AWARDING:
            return
        pending = [it for i, it in r.items.items() if i not in r.accepted]
        if not pending:
            return
        if r.award_tries >= self.ctx.config.award_tries:
            # No answer: treat as declined and give the task to the next best bidder.
            self.declined(g, r, [(it.index, it.vehicle) for it in pending], now)
            return
        r.award_tries += 1
        self.ctx.send(Award(g.record(), r.epoch, tuple(pending)))
        self.ctx.set_timer(("award", rid), now + self.ctx.config.t_retry)

    def on_AwardAck(self, m: AwardAck, sender: str, now: float) -> None:
        if self.ctx.answer_tombstone(m.group, now):
            return
        rid = self.ctx.round_of.get((m.group, m.index))
        r = self.ctx.rounds.get(rid) if rid is not None else None
        g = self.ctx.groups.get(m.group)
        if r is None or g is None or r.gepoch != m.group_epoch:
            raise RemoteProtocolError("unknown_round")
        item = r.items.get(m.index)
        if (
            item is None
            or item.vehicle != sender
            or item.epoch != m.epoch
            or r.state is not st.Lead.AWARDING
        ):
            raise RemoteProtocolError("unexpected_ack")
        if m.index in r.accepted:
            return
        if m.accept:
            r.accepted.add(m.index)
            if all(i in r.accepted or g.slots[i].done for i in r.indices):
                r.move("all_awards_accepted")
                self.forget_round(r)
        else:
            self.declined(g, r, [(m.index, sender)], now)

    def declined(self, g: _Group, r: _Round, declined: list[tuple[int, str]], now: float) -> None:
        """Awards declined or unanswered: next best bidders from the bids in hand (no new round)."""
        for index, vehicle in declined:
            r.excluded.add((vehicle, index))
            old = r.items.pop(index, None)
            if old is not None:
                r.next_epoch[index] = old.epoch + 1
            s = g.slots[index]
            s.epoch = max(s.epoch, r.next_epoch.get(index, s.epoch))
            if s.assignee == vehicle:
                s.assignee, s.values = "", {}
        index = declined[0][0]
        r.move("award_declined")
        # First try to move only the declined task, holding every other award fixed;
        # failing that, re-solve every task not yet accepted.
        sol = pb.assign(self.ctx.config, g, r, hold=set(r.items), others=self.ctx.groups.values())
        if not sol.feasible and len(r.items) > len(r.accepted):
            for i in [i for i in r.items if i not in r.accepted]:
                r.next_epoch[i] = r.items.pop(i).epoch + 1
                g.slots[i].epoch = r.next_epoch[i]
            sol = pb.assign(
                self.ctx.config, g, r, hold=set(r.accepted), others=self.ctx.groups.values()
            )
        if not sol.feasible:
            r.move("no_feasible_assignment")
            if r.accepted and len(r.indices) > 1:
                # The parts already accepted were planned with the one nobody can take
                # now: flown alone they would break the coupling.  Re-plan them all.
                self.resolicit(g, r, now, indices=r.indices, relax=r.relaxed)
                return
            self.ctx.events.append(Alert("infeasible", g.id, index, sol.reason or ""))
            # Tell the peers the award is void, so nobody monitors the decliner.
            self.ctx.send(Status(g.record(), -1, 0.0))
            self.ctx.set_timer(("resolicit", r.rid), now + self.backoff(g.id, r.indices))
            return
        self.award(g, r, sol, now)

    def on_timer_resolicit(self, now: float, rid: int) -> None:
        r = self.ctx.rounds.get(rid)
        g = self.ctx.groups.get(r.group) if r is not None else None
        if r is None or g is None or r.state is not st.Lead.WAITING or g.id in self.ctx.tombstones:
            return
        self.resolicit(g, r, now)

    def resolicit(
        self,
        g: _Group,
        r: _Round,
        now: float,
        *,
        indices: tuple[int, ...] | None = None,
        relax: int = 0,
    ) -> None:
        """A new round (next epoch) for the tasks of a round that found no assignment.

        ``indices`` widens it to siblings held fixed so far (a re-plan of the rest
        of the mission); their assignees are released by the new round's record.
        """
        r.move("resolicit")
        self.forget_round(r)
        self.ctx.rounds.pop(r.rid, None)
        # A retry keeps the awards already accepted; a re-plan (``indices``) takes them back.
        todo = tuple(
            i
            for i in (r.indices if indices is None else indices)
            if not g.slots[i].done and (indices is not None or i not in r.accepted)
        )
        if not todo:
            return
        self.solicit(g, todo, self.replan(g, todo, now), now, relax=relax)

    def backoff(self, group: str, indices: tuple[int, ...]) -> float:
        n = self.ctx.resolicits[(group, indices)]
        self.ctx.resolicits[(group, indices)] += 1
        return float(min(self.ctx.config.t_resolicit * 2.0**n, 60.0))

    def forget_round(self, r: _Round) -> None:
        self.ctx.cancel_timer(("reply_by", r.rid))
        self.ctx.cancel_timer(("echo", r.rid))
        self.ctx.cancel_timer(("award", r.rid))
        self.ctx.cancel_timer(("lead_status", r.rid))
        if r.state in (st.Lead.DONE, st.Lead.ABANDONED):
            self.ctx.rounds.pop(r.rid, None)
            for i in r.indices:
                if self.ctx.round_of.get((r.group, i)) == r.rid:
                    del self.ctx.round_of[(r.group, i)]

    def replan_around_performed(self, g: _Group, now: float) -> None:
        """A part was performed outside the plan: re-plan what it leaves out of coupling.

        The planner re-solicits every part not yet performed whose award now breaks
        a constraint with the performed one (the re-offer ladder keeps the order and
        records any relaxation), instead of flying a mixture of two plans.
        """
        found = coupling_violations(
            list(g.constraints),
            {
                i: Placement(x.assignee, x.values)
                for i, x in enumerate(g.slots)
                if (x.assignee or x.done) and x.values
            },
        )
        broken = {i for v in found for i in v.tasks if not g.slots[i].done}
        if not broken:
            return
        self.ctx.stats["plan.performed_outside"] += 1
        indices = pb.replannable(self.ctx.config, g, tuple(sorted(broken)), now)
        self.solicit(g, indices, self.replan(g, indices, now), now)
