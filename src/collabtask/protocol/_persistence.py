"""Persistence: snapshot and restore of a node's durable duties."""

from __future__ import annotations

import msgspec

from . import _state as st
from ._assignee import AssigneeRole
from ._context import SEQ_BLOCK, SEQ_SKIP, Context
from ._events import (
    TaskAssigned,
)
from ._knowledge import _Injector
from ._merge import Knowledge
from ._monitor import MonitorRole
from ._wire import (
    GroupRecord,
    Retract,
    Status,
    WireRequest,
)


class _SavedGroup(msgspec.Struct, array_like=True, frozen=True):
    record: GroupRecord
    mine: tuple[int, ...]
    done: tuple[int, ...]
    pending: WireRequest | None = None
    """A newer version known but not yet led (journals written before it lack it)."""


class _SavedInjection(msgspec.Struct, array_like=True, frozen=True):
    group: str
    request: WireRequest
    state: str
    lead: str


class _Snapshot(msgspec.Struct, array_like=True, frozen=True):
    node: str
    seq: int
    injected_count: int
    boot: int
    groups: tuple[_SavedGroup, ...]
    tombstones: tuple[str, ...]
    injected: tuple[_SavedInjection, ...]
    secret: bytes = b""
    """The key of the node's retraction secrets (journals written before it lack it)."""
    retractions: tuple[Retract, ...] = ()
    """The retractions believed, with their proofs, to answer stale reports with."""


class Persistence:
    """Snapshot a node's durable duties and restore them after a restart."""

    def __init__(
        self, ctx: Context, *, assignee: AssigneeRole, monitor: MonitorRole, knowledge: Knowledge
    ) -> None:
        self.ctx = ctx
        self.assignee = assignee
        self.monitor = monitor
        self.knowledge = knowledge

    def snapshot(self) -> bytes:
        """This node's durable duties, to be restored after a crash.

        It keeps what must survive a restart: every group it knows (the tasks it
        monitors), which tasks it is assigned and which it has already performed,
        the tasks it injected, the retracted ones, and its sequence counter.
        Rounds in progress are not kept: a lead that restarts mid-round is
        challenged and its task re-offered like any lost lead's.
        """
        groups = []
        for g in self.ctx.groups.values():
            mine = tuple(i for i, sl in enumerate(g.slots) if sl.mine is st.Assignee.ASSIGNED)
            done = tuple(i for i, sl in enumerate(g.slots) if sl.mine is st.Assignee.EXECUTED)
            groups.append(_SavedGroup(g.record(), mine, done, g.pending))
        injected = tuple(
            _SavedInjection(i.group, i.request, i.state.value, i.lead)
            for i in self.ctx.injected.values()
        )
        snap = _Snapshot(
            self.ctx.id,
            # Rounded up to a block, so that sending does not change the snapshot (a
            # journal rewrites it only when duties change); restore skips far ahead.
            -(-self.ctx.seq // SEQ_BLOCK) * SEQ_BLOCK,
            self.ctx.n_injected,
            self.ctx.boot,
            tuple(groups),
            tuple(sorted(self.ctx.tombstones)),
            injected,
            self.ctx.secret,
            tuple(self.ctx.retractions[g] for g in sorted(self.ctx.retractions)),
        )
        return msgspec.msgpack.encode(snap)

    def restore(self, data: bytes, now: float) -> None:
        """Resume from :meth:`snapshot` (on a freshly built node with the same id).

        Assigned tasks are handed to the executor again as ``TaskAssigned``
        events and announced at once with a status report, so peers that were
        about to challenge hear from us; tasks already performed are never
        handed out again.
        """
        self.ctx.now = now
        try:
            snap = msgspec.msgpack.decode(data, type=_Snapshot)
        except msgspec.MsgspecError as exc:
            raise ValueError(f"not a node snapshot: {exc}") from None
        if snap.node != self.ctx.id:
            raise ValueError(f"snapshot is of node {snap.node!r}, not {self.ctx.id!r}")
        # Sequence numbers must keep increasing across the restart (replay protection):
        # skip ahead of anything the crashed incarnation may have sent after the snapshot.
        self.ctx.seq = max(self.ctx.seq, snap.seq + SEQ_SKIP)
        self.ctx.n_injected = max(self.ctx.n_injected, snap.injected_count)
        self.ctx.boot = snap.boot
        self.ctx.tombstones |= set(snap.tombstones)
        if snap.secret:
            self.ctx.secret = snap.secret  # to retract, after the restart, what we issued
        for r in snap.retractions:
            self.ctx.retractions.setdefault(r.group, r)
            self.ctx.tombstones.add(r.group)
        for inj in snap.injected:
            self.ctx.injected[inj.group] = _Injector(
                inj.group,
                inj.request,
                st.Injector(inj.state),
                inj.lead,
                interval=self.ctx.config.t_retry,
            )
            if inj.state == st.Injector.OFFERING.value:
                self.ctx.set_timer(("offer", inj.group), now)
        for sg in snap.groups:
            g = self.knowledge.merge(sg.record, now, answer=False)
            if g is None:
                continue
            if sg.pending is not None and sg.pending.version > g.latest().version:
                # Known modified, not yet led when we crashed: the monitor sees to it.
                self.knowledge.learn_version(g, sg.pending, now)
            if not g.slots:
                continue
            for i in sg.done:
                if i < len(g.slots):
                    g.slots[i].done = True
                    g.slots[i].assignee_move("restored_executed")
            for i in sg.mine:
                if i >= len(g.slots) or g.slots[i].done or g.slots[i].assignee != self.ctx.id:
                    continue
                sl = g.slots[i]
                sl.assignee_move("restored")
                sl.accepted_at, sl.status_k = now, 0
                task = g.tasks[i]
                self.ctx.events.append(TaskAssigned(f"{g.id}/{i}", task, dict(sl.values), sl.epoch))
                self.ctx.send(Status(g.record(), i, sl.values.get("time", 0.0)))
                self.assignee.schedule_status(g, i, now)
                self.assignee.schedule_gate(g, i)
            self.monitor.schedule_monitor(g)
