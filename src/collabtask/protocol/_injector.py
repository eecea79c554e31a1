"""The injector: offer, modify, retract."""

from __future__ import annotations

from . import _admission as adm
from . import _state as st
from ._assignee import AssigneeRole
from ._claim import ClaimRole
from ._context import MAX_UNCONFIRMED_RETRACTS, MAX_VERSION, Context, RemoteProtocolError
from ._events import (
    LeadAcknowledged,
    TaskRequest,
)
from ._knowledge import _Group, _Injector
from ._lead import LeadRole
from ._monitor import MonitorRole
from ._wire import (
    ClaimLead,
    Modify,
    Retract,
    TaskOffer,
    WireRequest,
    compact_map,
)


class InjectorRole:
    """Offer, modify and retract the tasks this node injects; honour others' retractions."""

    def __init__(
        self,
        ctx: Context,
        *,
        assignee: AssigneeRole,
        lead: LeadRole,
        claim: ClaimRole,
        monitor: MonitorRole,
    ) -> None:
        self.ctx = ctx
        self.assignee = assignee
        self.lead = lead
        self.claim = claim
        self.monitor = monitor

    def inject(self, request: TaskRequest, now: float) -> str:
        """Figure 1a: transmit a new task; returns its (composite) task id."""
        self.ctx.now = now
        self.ctx.check_request(request, now)
        self.ctx.n_injected += 1
        group = f"{self.ctx.id}#{self.ctx.boot:04x}.{self.ctx.n_injected}"
        while group in self.ctx.tombstones or group in self.ctx.groups:
            # A forgery under an id of ours still to come was disowned (tombstoned)
            # or is held: our task takes the next count, never the forger's id.
            self.ctx.n_injected += 1
            group = f"{self.ctx.id}#{self.ctx.boot:04x}.{self.ctx.n_injected}"
        x, y = self.ctx.wire_location(request)
        wreq = WireRequest(
            template=request.template,
            x=x,
            y=y,
            params=compact_map(request.params),
            version=0,
            issuer=self.ctx.id,
            seal=self.ctx.seal(group),
        )
        inj = _Injector(group, wreq, interval=self.ctx.config.t_retry)
        self.ctx.injected[group] = inj
        self.monitor.schedule_monitor(
            self.ctx.groups.setdefault(
                group, _Group(group, wreq, lead_heard=now, places=self.ctx.places)
            )
        )
        self.ctx.send(TaskOffer(group, wreq))
        # The first retransmission waits out the candidates' claim back-off too.
        self.ctx.set_timer(("offer", group), now + inj.interval + self.ctx.claim_window())
        return group

    def retract(self, group: str, now: float) -> None:
        """Withdraw a task at any stage (offered, being bid, assigned, about to execute)."""
        self.ctx.now = now
        group = group.split("/")[0]
        # Our own group's retraction carries the secret its seal commits to.
        mine = adm.issuer_matches(group, self.ctx.id)
        retract = self.ctx.retraction(group) if mine else Retract(group)
        g = self.ctx.groups.get(group)
        unproven = (
            self.ctx.authenticator is None
            and g is not None
            and bool(g.seal)
            and adm.retraction_problem(group, retract.proof, "", g.seal) is not None
        )
        if unproven:
            # Nobody would believe it: say so, rather than drop the task here only.
            raise st.LocalProtocolError(
                f"cannot retract {group} without keys: only its issuer can, with the"
                " secret of its seal (this node "
                + ("issued it before a restart without its journal" if mine else "did not")
                + "); run the team with keys (docs/security.md)"
            )
        inj = self.ctx.injected.get(group)
        if inj is not None and inj.state is not st.Injector.RETRACTED:
            inj.move("retract")
        self.apply_retract(group, retract)
        self.ctx.send(retract)
        # Repeat a few times: a retraction must reach the assignee even over lossy links;
        # afterwards every node holding the tombstone answers stale reports with it.
        self.ctx.set_timer(("retract", group, 1), now + self.ctx.config.t_retry)

    def modify(self, group: str, request: TaskRequest, now: float) -> None:
        """Change a task underway: the group is re-offered at a new version (and group epoch)."""
        self.ctx.now = now
        group = group.split("/")[0]
        if group in self.ctx.tombstones:
            raise st.LocalProtocolError(f"task {group} was retracted")
        self.ctx.check_request(request, now)
        g = self.ctx.groups.get(group)
        old = g.latest() if g else None
        mine = adm.issuer_matches(group, self.ctx.id)
        version = (old.version if old else 0) + 1
        if version >= MAX_VERSION:
            raise st.LocalProtocolError(
                f"task {group} was modified {MAX_VERSION - 1} times already"
            )
        x, y = self.ctx.wire_location(request)
        wreq = WireRequest(
            template=request.template,
            x=x,
            y=y,
            params=compact_map(request.params),
            version=version,
            issuer=old.issuer if old else self.ctx.id,
            # Every version keeps the first one's seal (receivers keep the first).
            seal=self.ctx.seal(group) if mine else (g.seal if g is not None else b""),
        )
        inj = self.ctx.injected.get(group)
        if inj is None:
            inj = _Injector(group, wreq)
            self.ctx.injected[group] = inj
        else:
            inj.move("modify")
        inj.request, inj.modify, inj.interval, inj.lead = wreq, True, self.ctx.config.t_retry, ""
        if g is None:
            g = self.ctx.groups[group] = _Group(group, wreq, lead_heard=now, places=self.ctx.places)
        self.ctx.ports.learn_version(g, wreq, now)
        self.ctx.send(Modify(group, wreq))
        self.ctx.set_timer(("offer", group), now + inj.interval + self.ctx.claim_window())

    def injector_learns(self, g: _Group) -> None:
        """An injector still offering stops once any record shows its version led.

        Its acknowledgement answers a claim; but a lead may have claimed while the
        injector was cut off and be lost since, and then only records tell it.
        """
        inj = self.ctx.injected.get(g.id)
        if (
            inj is not None
            and inj.state is st.Injector.OFFERING
            and g.request.version == inj.request.version
            and (g.slots or g.lead)
        ):
            inj.move("claim_received")
            inj.lead = g.lead
            self.ctx.cancel_timer(("offer", g.id))
            self.ctx.events.append(LeadAcknowledged(g.id, g.lead))

    def on_TaskOffer(self, m: TaskOffer, sender: str, now: float) -> None:
        if self.ctx.answer_tombstone(m.group, now):
            return
        self.ctx.check_origin(m.group, m.request)
        if sender != m.request.issuer:
            # Only the injector offers (inject, on_timer_offer): anyone else's offer
            # is a replay or forgery under another id.
            raise RemoteProtocolError("bad_issuer", f"offer of {m.group!r} from {sender!r}")
        self.ctx.check_remote_request(m.request, now)
        g = self.ctx.groups.get(m.group)
        if g is None:
            self.ctx.admit(m.group, m.request)
            g = self.ctx.groups[m.group] = _Group(
                m.group, m.request, lead_heard=now, places=self.ctx.places
            )
            self.monitor.schedule_monitor(g)
        elif g.lead or g.slots:
            # Already led: the injector missed our part of the handshake.  The lead
            # (only) repeats its claim so the injector can acknowledge it.
            if g.lead == self.ctx.id:
                self.ctx.send(ClaimLead(m.group, g.epoch, -1, g.record()))
            return
        self.claim.offer_claim(g, now)

    def on_Modify(self, m: Modify, sender: str, now: float) -> None:
        if self.ctx.answer_tombstone(m.group, now):
            return
        self.ctx.check_origin(m.group, m.request)
        self.ctx.check_remote_request(m.request, now)
        g = self.ctx.groups.get(m.group)
        if g is None:
            self.ctx.admit(m.group, m.request)
            g = self.ctx.groups[m.group] = _Group(
                m.group, m.request, lead_heard=now, places=self.ctx.places
            )
            self.claim.offer_claim(g, now)
            return
        if m.request.version <= g.latest().version:
            if m.request.version == g.latest().version:
                self.ctx.cancel_timer(("answer_version", g.id))  # someone else told them
                if g.pending is None and g.slots and g.lead != self.ctx.id:
                    # Already decomposed and led: the sender (a console whose Modify
                    # went out before it was cut off) learns how far it got.
                    self.monitor.answer_record(g, now)
            # Already known.  If this node leads the new version, repeat the claim.
            led = g.request.version == m.request.version and g.lead == self.ctx.id
            if led and self.ctx.claims.get((g.id, -1)) is None:
                self.ctx.send(ClaimLead(m.group, g.epoch, -1, g.record()))
            return
        self.ctx.ports.learn_version(g, m.request, now)
        self.claim.offer_claim(g, now)

    def on_timer_offer(self, now: float, group: str) -> None:
        inj = self.ctx.injected.get(group)
        if inj is None or inj.state is not st.Injector.OFFERING:
            return
        g = self.ctx.groups.get(group)
        if inj.modify:
            self.ctx.send(Modify(group, inj.request))
        else:
            self.ctx.send(TaskOffer(group, inj.request))
        if g is not None:
            g.watch_lead("activity_heard", now)
        inj.interval = min(inj.interval * 1.5, 5.0)
        self.ctx.set_timer(("offer", group), now + inj.interval)

    def on_timer_retract(self, now: float, group: str, n: int) -> None:
        self.ctx.send(self.ctx.retractions.get(group) or Retract(group))
        if n < 3:
            self.ctx.set_timer(("retract", group, n + 1), now + self.ctx.config.t_retry * (2**n))

    def on_Retract(self, m: Retract, sender: str, now: float) -> None:
        if m.group in self.ctx.tombstones:
            self.upgrade_retraction(m)
            return
        if self.ctx.authenticator is None:
            g = self.ctx.groups.get(m.group)
            if g is None:
                # Nothing to check a proof against, and an id proves nothing: no
                # tombstone.  Whoever later teaches us the task is answered with the
                # tombstone by its holders, proof and all.
                self.ctx.stats["retract.unknown"] += 1
                return
            if g.seal:
                # Unauthenticated, anyone can claim any id and mutate any datagram: a
                # retraction of a sealed task is believed from whoever relays it, but
                # only with the secret the issuer's seal commits to (docs/security.md).
                problem = adm.retraction_problem(m.group, m.proof, m.copy_of, g.seal)
                if problem is not None:
                    raise RemoteProtocolError("unproven_retract", f"{m.group!r}: {problem}")
            elif sender != m.group.rpartition("#")[0]:
                # An unsealed task (an older issuer's) is retracted by its issuer, or
                # when two different nodes relay it (every node holding the tombstone
                # answers a report of the task with it), never by one sender alone.
                if len(self.ctx.retract_witnesses) >= MAX_UNCONFIRMED_RETRACTS:
                    self.ctx.retract_witnesses.clear()  # a flood of them: start afresh
                heard = self.ctx.retract_witnesses.setdefault(m.group, set())
                heard.add(sender)
                if len(heard) < 2:
                    self.ctx.stats["retract.unconfirmed"] += 1
                    return
        self.ctx.retract_witnesses.pop(m.group, None)
        self.apply_retract(m.group, m)

    def upgrade_retraction(self, m: Retract) -> None:
        """Answer with a proven retraction once one comes, if ours proves nothing.

        (A task believed retracted the unsealed way may have come with any bytes
        as its proof; once its seal is known, only a proof that checks out is kept.)
        """
        g = self.ctx.groups.get(m.group)
        if not m.proof or g is None or not g.seal:
            return
        held = self.ctx.retractions.get(m.group)
        if (
            held is not None
            and adm.retraction_problem(m.group, held.proof, held.copy_of, g.seal) is None
        ):
            return
        if adm.retraction_problem(m.group, m.proof, m.copy_of, g.seal) is None:
            self.ctx.retractions[m.group] = m

    def apply_retract(self, group: str, retract: Retract | None = None) -> None:
        self.ctx.tombstones.add(group)
        if retract is not None and (retract.proof or group not in self.ctx.retractions):
            self.ctx.retractions[group] = retract
        g = self.ctx.groups.get(group)
        if g is not None:
            for i in range(len(g.slots)):
                self.assignee.release(g, i, "retracted")
            self.ctx.cancel_timer(("monitor", group))
        for r in list(self.ctx.rounds.values()):
            if r.group == group and r.state not in (st.Lead.DONE, st.Lead.ABANDONED):
                r.move("superseded")
                self.lead.forget_round(r)
        for c in list(self.ctx.claims.values()):
            if c.group == group:
                self.claim.drop_claim(c)
        inj = self.ctx.injected.get(group)
        if inj is not None:
            self.ctx.cancel_timer(("offer", group))
