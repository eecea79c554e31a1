"""The bidder: answer a solicitation with cost functions."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from typing import overload

from collabtask.costs import CostFunction, encode_cost, encoded_size
from collabtask.tasks import (
    Commitment,
    ExecutableTask,
)

from . import _state as st
from ._budget import _SIZING_ENCODING, BID_FALLBACK, _bid_budget, _cost_bytes
from ._context import Context, RemoteProtocolError, log
from ._knowledge import _BidState
from ._lead import LeadRole
from ._merge import Knowledge
from ._monitor import MonitorRole
from ._wire import (
    Bid,
    BidAck,
    Solicitation,
    WireCost,
)


class _Pending(Sequence[Commitment]):
    """This node's pending tasks, listed on first use."""

    def __init__(self, load: Callable[[], list[Commitment]]) -> None:
        self._load = load
        self._items: list[Commitment] | None = None

    def _list(self) -> list[Commitment]:
        if self._items is None:
            self._items = self._load()
        return self._items

    @overload
    def __getitem__(self, index: int) -> Commitment: ...
    @overload
    def __getitem__(self, index: slice) -> Sequence[Commitment]: ...
    def __getitem__(self, index: int | slice) -> Commitment | Sequence[Commitment]:
        return self._list()[index]

    def __len__(self) -> int:
        return len(self._list())

    def __iter__(self) -> Iterator[Commitment]:
        return iter(self._list())


class BidderRole:
    """Answer solicitations with cost functions, one datagram at a time, until acknowledged."""

    def __init__(
        self, ctx: Context, *, lead: LeadRole, monitor: MonitorRole, knowledge: Knowledge
    ) -> None:
        self.ctx = ctx
        self.lead = lead
        self.monitor = monitor
        self.knowledge = knowledge
        self.deferred: dict[tuple[str, int, int, str], Solicitation] = {}
        """Solicitations to bid on later (``bid_due`` timers), by bid key."""

    def on_Solicitation(self, m: Solicitation, sender: str, now: float) -> None:
        g = self.knowledge.merge(m.record, now)
        if g is None:
            return
        self.ctx.solicitors.setdefault(g.id, set()).add(sender)
        if m.record.epoch < g.epoch or (m.record.plan, m.record.planner) != (g.plan, g.planner):
            return  # a round of a plan that lost: its lead was told
        for i in m.indices:
            if i >= len(g.slots):
                raise RemoteProtocolError("bad_solicitation", f"index {i}")
            s = g.slots[i]
            s.last_heard = now
            if m.epoch > 0 and s.epoch <= m.epoch:
                s.lead = sender
        # Competing leads of one round: the smaller id keeps it.
        for i in m.indices:
            rid = self.ctx.round_of.get((g.id, i))
            r = self.ctx.rounds.get(rid) if rid is not None else None
            if (
                r is not None
                and r.gepoch == m.record.epoch
                and r.epoch == m.epoch
                and sender < self.ctx.id
                and r.state not in (st.Lead.DONE, st.Lead.ABANDONED)
            ):
                r.move("superseded")
                self.lead.forget_round(r)
        if m.epoch == 0 and not any(g.slots[i].lead for i in m.indices):
            g.lead = sender
        self.monitor.schedule_monitor(g)
        self.bid_on(m, sender, now)

    def bid_on(self, m: Solicitation, lead: str, now: float) -> None:
        """Bid on ``m`` now, or -- when its lead gave more than ``t_bid`` to reply (a round
        closing in the order of its window, docs/cbba.md) and none of its tasks can
        start before the close -- ``t_bid`` before it closes, so that the bid counts
        the tasks this vehicle wins meanwhile in rounds closing first."""
        if self.ctx.bidder is None:
            return
        key = (m.record.group, m.record.epoch, m.epoch, lead)
        if key in self.ctx.bids or key in self.deferred or now > m.reply_by:
            return
        due = m.reply_by - self.ctx.config.t_bid
        if due > now + 1e-9 and self.starts_after(m, m.reply_by):
            self.deferred[key] = m
            self.ctx.set_timer(("bid_due", *key), due)
            return
        self.bid_now(m, lead, now)

    def starts_after(self, m: Solicitation, when: float) -> bool:
        """Whether no solicited task can be performed before ``when`` (its earliest time
        sample is later): a bid then loses nothing by waiting, and gains what this
        vehicle wins meanwhile."""
        g = self.ctx.groups.get(m.record.group)
        if g is None:
            return False
        starts = [
            a.start
            for i in m.indices
            if i < len(g.tasks)
            for a in g.tasks[i].axes
            if a.name == "time"
        ]
        return bool(starts) and min(starts) >= when

    def on_timer_bid_due(self, now: float, group: str, gepoch: int, epoch: int, lead: str) -> None:
        m = self.deferred.pop((group, gepoch, epoch, lead), None)
        g = self.ctx.groups.get(group)
        if m is None or g is None or g.epoch != gepoch:
            return  # the group moved on (a re-plan, a retraction): that round is gone
        self.bid_now(m, lead, now)

    def bid_now(self, m: Solicitation, lead: str, now: float) -> None:
        key = (m.record.group, m.record.epoch, m.epoch, lead)
        if self.ctx.bidder is None or key in self.ctx.bids or now > m.reply_by:
            return
        g = self.ctx.groups[m.record.group]
        # Listed only if the estimator asks: one that cannot do the task says so first.
        commitments = _Pending(self.ctx.commitments)
        budget = _bid_budget(self.ctx.id, m.record.group, self.ctx.auth_overhead)
        costs: list[WireCost] = []
        for i in m.indices:
            if g.slots[i].done:
                continue
            task = g.tasks[i]
            if g.slots[i].mine is st.Assignee.ASSIGNED:
                continue  # ours already (one of our commitments)
            if self.too_large(task, budget):
                continue
            cf = self.ctx.bidder.cost(task, now=now, commitments=commitments)
            if cf is None or not cf.feasible():
                continue
            wc = self.encode_bid_cost(i, cf, budget)
            if wc is None:
                continue
            self.ctx.sent_costs[(g.id, g.epoch, i)] = (
                cf,
                frozenset(c.task_id for c in commitments),
                now,
            )
            costs.append(wc)
        if not costs:
            self.ctx.stats["bid.none"] += 1
            return
        parts = self.split_bid(m.record.group, m.record.epoch, m.epoch, costs, budget)
        bs = _BidState(key, lead, parts, set(), m.reply_by)
        self.ctx.bids[key] = bs
        for p in parts:
            self.ctx.send(p, dest=lead)
        self.ctx.set_timer(("bid", *key), now + self.ctx.config.t_retry)

    def too_large(self, task: ExecutableTask, budget: int) -> bool:
        """A solicited grid whose cost function would not fit even in ``grid8``.

        No honest lead asks for one (:func:`check_grid` refuses such grids where
        they are configured); declining before estimating spares the work, and a
        hostile solicitation of a huge grid costs nothing.
        """
        n = math.prod(a.count for a in task.axes)
        fixed = encoded_size(_SIZING_ENCODING, n)
        assert fixed is not None
        if _cost_bytes(_SIZING_ENCODING, fixed) <= budget:
            return False
        self.ctx.stats["bid.too_large"] += 1
        log.debug(
            "%s: declined to bid on %s: %d samples cannot fit one datagram",
            self.ctx.id,
            task.kind,
            n,
        )
        return True

    def encode_bid_cost(self, index: int, cf: CostFunction, budget: int) -> WireCost | None:
        """The cost function in the configured encoding if it fits one datagram, else in
        the first of :data:`BID_FALLBACK` that does (docs/protocol.md, "Large bids")."""
        for name in dict.fromkeys((self.ctx.config.encoding, *BID_FALLBACK)):
            size = encoded_size(name, cf.values.size)
            if size is not None and _cost_bytes(name, size) > budget:
                continue  # known too large without encoding it
            data = encode_cost(cf, name)
            if _cost_bytes(name, len(data)) <= budget:
                if name != self.ctx.config.encoding:
                    self.ctx.stats[f"bid.fallback.{name}"] += 1
                return WireCost(index, name, data)
        self.ctx.stats["bid.too_large"] += 1  # (unreachable after _too_large: grid8 fits)
        return None

    def split_bid(
        self, group: str, gepoch: int, epoch: int, costs: list[WireCost], budget: int
    ) -> list[Bid]:
        """Pack cost functions, each of which fits ``budget``, into as few datagrams as fit
        (docs/protocol.md: large bids)."""
        chunks: list[list[WireCost]] = [[]]
        size = 0
        for c in costs:
            need = _cost_bytes(c.encoding, len(c.data))
            if chunks[-1] and size + need > budget:
                chunks.append([])
                size = 0
            chunks[-1].append(c)
            size += need
        n = len(chunks)
        return [Bid(group, gepoch, epoch, tuple(ch), k, n) for k, ch in enumerate(chunks)]

    def on_timer_bid(self, now: float, group: str, gepoch: int, epoch: int, lead: str) -> None:
        bs = self.ctx.bids.get((group, gepoch, epoch, lead))
        if bs is None or bs.state is not st.Bidder.BIDDING:
            return
        if now > bs.reply_by:
            bs.move("reply_by_passed")
            return
        for p in bs.parts:
            if p.part not in bs.acked:
                self.ctx.send(p, dest=lead)
        self.ctx.set_timer(("bid", group, gepoch, epoch, lead), now + self.ctx.config.t_retry)

    def on_BidAck(self, m: BidAck, sender: str, now: float) -> None:
        bs = self.ctx.bids.get((m.group, m.group_epoch, m.epoch, sender))
        if bs is None:
            raise RemoteProtocolError("unknown_bid")
        bs.acked.add(m.part)
        if bs.state is st.Bidder.BIDDING and len(bs.acked) >= len(bs.parts):
            bs.move("bid_acknowledged")
            self.ctx.cancel_timer(("bid", m.group, m.group_epoch, m.epoch, sender))
