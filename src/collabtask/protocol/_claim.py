"""Claiming the lead: offers, claims, acknowledgements.

Theory of operation: the offer back-off
---------------------------------------
Figure 1a: the injector acknowledges *one* claimer, and Claim 3 counts one
claim per task.  Every vehicle that hears an offer is a candidate lead; each
waits before claiming and stays a peer if it hears a claim first.  A uniform
wait does not scale: the candidates whose waits fall within one radio delay of
the earliest all claim, about ``V x delay / window`` of them (6.6 claims per
task at 100 vehicles with a 0.3 s window, about 40 at 1,000).

So the wait is the candidate's *rank*, not only jitter.  Each candidate draws
its place ``u`` in (0, 1] from a hash of the group, the epoch and its id --
one order of the candidates that any node can recompute -- and waits
``W x max(0, 1 + ln(u) / ln(R))``, with ``R = 4 x claim_team`` ranks and
``W = t_claim_spacing x ln(R)``: a truncated exponential spread (as in
scalable multicast feedback).  In a team of ``V <= claim_team`` the earliest
waits about ``t_claim_spacing x ln(R / V)`` and the next ones follow
``t_claim_spacing`` apart on average whatever ``V`` is, so a spacing of at
least one radio delay holds about one candidate in it, from 3 vehicles to
``claim_team``; and with four ranks per vehicle rarely two wait zero.  The
price is the first claim's latency when ``claim_team`` overstates the team
(0.3 s when it is the team, about 0.9 s for 5 vehicles under the default of
100), which is why a node that knows its team says so.  Claims that cross
anyway are settled as before: the injector acknowledges the first it hears and
repeats that answer to later claimers.
"""

from __future__ import annotations

import hashlib

from . import _problem as pb
from . import _state as st
from ._assignee import AssigneeRole
from ._context import VERSION_SHIFT, Context, RemoteProtocolError, ranked_wait
from ._events import (
    Alert,
    LeadAcknowledged,
)
from ._knowledge import _Claim, _Group
from ._lead import LeadRole
from ._wire import (
    ClaimLead,
    LeadAck,
    Status,
)


class ClaimRole:
    """Claim the lead of an offered group or of a silent task; the CLAIM table decides."""

    def __init__(self, ctx: Context, *, assignee: AssigneeRole, lead: LeadRole) -> None:
        self.ctx = ctx
        self.assignee = assignee
        self.lead = lead

    def offer_claim(self, g: _Group, now: float) -> None:
        latest = g.latest()
        if not self.ctx.can_lead or (latest.template not in self.ctx.library):
            return
        key = (g.id, -1)
        if key in self.ctx.claims:
            return
        # Each version of the request owns its own range of group epochs, so a node that
        # never heard the old version's epochs still leads the new one above all of them.
        epoch = max(g.epoch + 1 if g.slots else g.epoch, latest.version << VERSION_SHIFT)
        self.ctx.claims[key] = _Claim(g.id, -1, epoch, st.ClaimKind.OFFER)
        # Back off by rank so that usually one vehicle answers (Claim 3 counts one).
        wait = offer_backoff(
            self.ctx.claim_window(), self.ctx.claim_ranks(), g.id, epoch, self.ctx.id
        )
        self.ctx.set_timer(("claim", g.id, -1), now + wait)

    def on_ClaimLead(self, m: ClaimLead, sender: str, now: float) -> None:
        if self.ctx.answer_tombstone(m.group, now):
            return
        g = self.ctx.groups.get(m.group)
        if m.record is not None:
            # A claimer of a newer version than its record (it learnt a Modify) is not
            # behind: do not answer its record with the Modify.
            newer = g is not None and m.epoch >= g.latest().version << VERSION_SHIFT
            g = self.ctx.ports.merge(m.record, now, answer=not newer)
            if g is None:
                return
        if g is None:
            raise RemoteProtocolError("unknown_group")
        if g.pending is not None and m.index < 0 and m.epoch >= g.pending.version << VERSION_SHIFT:
            g.pending_heard = now  # someone is taking the newer version on
        inj = self.ctx.injected.get(m.group)
        current = inj is not None and m.epoch >= inj.request.version << VERSION_SHIFT
        if m.index < 0 and inj is not None and current and inj.state is not st.Injector.RETRACTED:
            # Figure 1a: acknowledge the first claimer (of the current version: a late
            # claim of the request before a modification does not answer the
            # modification); repeat the same answer to later claimers.
            if inj.state is st.Injector.OFFERING:
                inj.move("claim_received")
                inj.lead = sender
                self.ctx.cancel_timer(("offer", m.group))
                self.ctx.events.append(LeadAcknowledged(m.group, sender))
            self.ctx.send(LeadAck(m.group, inj.lead))
        claim = self.ctx.claims.get((m.group, m.index))
        if claim is not None and sender != self.ctx.id and m.epoch >= claim.epoch:
            if claim.kind is st.ClaimKind.OFFER and claim.tries == 0:
                self.drop_claim(claim)  # someone answered first: stay a peer
            else:
                claim.competitors.add(sender)
        if m.index < 0:
            g.watch_lead("lead_answered" if sender == g.lead else "activity_heard", now)
        elif m.index < len(g.slots):
            s = g.slots[m.index]
            s.last_heard = now  # a claim in progress: do not pile on with our own challenge
            if s.mine is st.Assignee.ASSIGNED and m.epoch > s.epoch:
                # We are alive and assigned: object at once with a status report.
                self.ctx.send(Status(g.record(), m.index, s.values.get("time", 0.0)))
            self.ctx.ports.schedule_monitor(g)

    def on_LeadAck(self, m: LeadAck, sender: str, now: float) -> None:
        if self.ctx.answer_tombstone(m.group, now):
            return
        g = self.ctx.groups.get(m.group)
        if g is None:
            return
        claim = self.ctx.claims.get((m.group, -1))
        g.watch_lead("activity_heard", now)
        if g.pending is not None:
            g.pending_heard = now
        if claim is not None and claim.kind is st.ClaimKind.OFFER:
            claim.move("acknowledged" if m.lead == self.ctx.id else "outranked")
            self.drop_claim(claim)
            if m.lead == self.ctx.id:
                self.lead.lead_group(g, claim.epoch, now)
            else:
                g.lead = m.lead
        elif m.lead == self.ctx.id and g.lead != self.ctx.id and self.ctx.can_lead:
            # The injector's word is final, even if we had given up our claim.
            self.lead.lead_group(g, g.epoch + 1 if g.slots else g.epoch, now)
        elif m.lead != self.ctx.id and not g.slots:
            g.lead = m.lead
        self.ctx.ports.schedule_monitor(g)

    def drop_claim(self, claim: _Claim) -> None:
        if claim.state is st.Claim.CLAIMING:
            claim.move("withdrawn")
        self.ctx.claims.pop((claim.group, claim.index), None)
        self.ctx.cancel_timer(("claim", claim.group, claim.index))
        g = self.ctx.groups.get(claim.group)
        if g is not None:
            if 0 <= claim.index < len(g.slots):
                s = g.slots[claim.index]
                if s.peer is st.Peer.CLAIMING:
                    s.peer_move("claim_lost")
            self.ctx.ports.schedule_monitor(g)

    def start_claim(
        self,
        g: _Group,
        idx: int,
        kind: st.ClaimKind,
        now: float,
        settle: float | None = None,
        *,
        whole: bool = False,
    ) -> None:
        """Claim the lead of a task (idx >= 0) or group (idx < 0) to re-offer it."""
        if not self.ctx.can_lead:
            return
        key = (g.id, idx)
        if key in self.ctx.claims:
            return
        if idx >= 0:
            epoch = g.slots[idx].epoch + 1
        else:
            # A group re-offer leads the newest version known, in that version's epochs.
            epoch = max(g.epoch + 1, g.latest().version << VERSION_SHIFT)
        claim = _Claim(g.id, idx, epoch, kind, whole)
        self.ctx.claims[key] = claim
        self.ctx.send(ClaimLead(g.id, epoch, idx, g.record()))
        claim.tries = 1
        if idx >= 0:
            g.slots[idx].peer_move("claim_started")
        self.ctx.events.append(
            Alert("claim", g.id, idx, f"{self.ctx.id} claims the lead at epoch {epoch}")
        )
        self.ctx.set_timer(
            ("claim", g.id, idx), now + (self.ctx.config.t_claim if settle is None else settle)
        )

    def on_timer_claim(self, now: float, group: str, idx: int) -> None:
        claim = self.ctx.claims.get((group, idx))
        g = self.ctx.groups.get(group)
        if claim is None or g is None or group in self.ctx.tombstones:
            return
        outranked = bool(claim.competitors) and min(claim.competitors) < self.ctx.id
        event = st.CLAIM_TIMEOUT[(claim.kind, claim.tries < self.ctx.config.claim_tries, outranked)]
        if event == "uncontested" and idx >= 0:
            s = g.slots[idx]
            if s.done or s.epoch >= claim.epoch:
                event = "overtaken"  # overtaken while we waited
        claim.move(event)
        if event == "unacknowledged":
            # The injector acknowledges one claimer: keep asking until it answers.
            claim.tries += 1
            self.ctx.send(ClaimLead(group, claim.epoch, -1, g.record()))
            self.ctx.set_timer(("claim", group, -1), now + self.ctx.config.t_retry * claim.tries)
            return
        if event in ("outranked", "overtaken"):
            # Simultaneous re-offer claims: the smaller id leads.
            self.drop_claim(claim)
            return
        if event == "injector_silent":
            # The injector has gone silent before acknowledging anyone: lead anyway
            # rather than let the task fall on the floor (Claim 1), even if others
            # claimed too -- they may have given up on hearing an acknowledgement we
            # missed.  Two leads of one round resolve to the smaller id when their
            # solicitations meet.
            self.drop_claim(claim)
            self.lead.lead_group(g, claim.epoch, now)
            return
        if idx < 0:
            self.drop_claim(claim)
            self.ctx.events.append(
                Alert("reoffer", group, -1, f"{self.ctx.id} re-offers the group")
            )
            self.lead.lead_group(g, claim.epoch, now)
        else:
            s = g.slots[idx]
            self.ctx.claims.pop((group, idx), None)
            if s.mine is st.Assignee.ASSIGNED:
                self.assignee.release(g, idx, "superseded")
            s.peer_move("claim_confirmed")
            s.epoch, s.assignee, s.values, s.lead = claim.epoch, "", {}, self.ctx.id
            s.relaxed = ()
            s.last_heard = now
            # A re-offer is a new plan of the group: the siblings it holds fixed and the
            # part it re-awards, by this node (docs/protocol.md, whole plans).
            g.plan, g.planner = g.plan + 1, self.ctx.id
            self.ctx.events.append(
                Alert("reoffer", group, idx, f"{self.ctx.id} re-offers at epoch {s.epoch}")
            )
            if claim.whole:
                indices = pb.replannable(self.ctx.config, g, (idx,), now)
                self.lead.solicit(g, indices, self.lead.replan(g, indices, now), now)
            else:
                self.lead.solicit(g, (idx,), s.epoch, now)


def claim_rank(group: str, epoch: int, node: str) -> float:
    """The candidate's place in (0, 1] among the candidate leads of an offer (a hash)."""
    digest = hashlib.blake2b(f"{group}\x00{epoch}\x00{node}".encode(), digest_size=8).digest()
    return (int.from_bytes(digest, "big") + 1) / 2.0**64


def offer_backoff(window: float, team: int, group: str, epoch: int, node: str) -> float:
    """Seconds ``node`` waits before claiming the offer (module docstring)."""
    return ranked_wait(window, team, claim_rank(group, epoch, node))
