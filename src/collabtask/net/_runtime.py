"""The asyncio runtime: one sans-IO node on the wall clock and a real network.

Theory of operation
-------------------
The runtime is an adapter in the sense of DESIGN.md, the wall-clock twin of
the simulator's engine: after every input (a datagram, a timer, an executor
report) it *pumps* the node -- transmits what it queued, hands its events to
the executor and listeners, and re-arms its single timer (one
``loop.call_at``).  It decides nothing about the protocol.

Mission time.  Every node of a team must read the same clock, because awards
carry absolute performance times (paper Section 3: cost functions of time).
Mission time is ``time.monotonic()`` plus an offset fixed at start so that it
equals ``time.time() - epoch``; ``epoch`` is the team's UNIX start time,
given on the command line (``--epoch``), kept in the journal across restarts,
or "now" (mission time 0 at start) for a node on its own.  Monotonic after
start, so a wall-clock step does not fire timers early or late.

Self-addressed messages (a lead bidding on its own solicitation) are
delivered to the node on the next loop iteration and never sent.

Journal.  With a :class:`~collabtask.net.Journal`, the runtime restores the
node from the last snapshot at start, saves a snapshot (throttled) after
inputs that changed it and at once after an assignment, a release or an
execution, and writes each execution to the journal *before* telling the
node, so a crash between the two never leads to a second performance.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from collections.abc import Callable, Mapping

from collabtask.execution import BodyReport, Crossing, VehicleExecutor
from collabtask.protocol import (
    Alert,
    Event,
    Executing,
    ExecutionFailed,
    LeadAcknowledged,
    Node,
    TaskAssigned,
    TaskCompleted,
    TaskReleased,
    VehicleFix,
)

from ._journal import Journal, JournalError
from ._transport import Transport

__all__ = ["MissionClock", "NodeRuntime", "RealTimeHost"]

log = logging.getLogger("collabtask.net")


class MissionClock:
    """Mission time: monotonic seconds since the team's epoch (a UNIX time)."""

    def __init__(self, epoch: float | None = None) -> None:
        wall, mono = time.time(), time.monotonic()
        self.epoch = wall if epoch is None else float(epoch)
        self._offset = (wall - self.epoch) - mono

    def now(self) -> float:
        """Current mission time (s)."""
        return time.monotonic() + self._offset

    def loop_time(self, mission_time: float) -> float:
        """The ``loop.time()`` (monotonic) instant of a mission time."""
        return mission_time - self._offset


class RealTimeHost:
    """The :class:`collabtask.execution.ExecutorHost` of a vehicle flying on the wall clock.

    Built before the node (the executor supplies the node's bidder); the
    runtime binds the body's reports (:meth:`report`) to its
    :meth:`NodeRuntime.perform` and :meth:`NodeRuntime.fail` when it is
    constructed.
    """

    def __init__(self, clock: MissionClock, vehicle_id: str) -> None:
        self._clock = clock
        self._id = vehicle_id
        self._alive = True
        self._perform: Callable[[str, float | None], None] | None = None
        self._fail: Callable[[str, str], None] | None = None

    @property
    def now(self) -> float:
        return self._clock.now()

    @property
    def vehicle_id(self) -> str:
        return self._id

    def call_at(self, when: float, fn: Callable[[float], None]) -> None:
        loop = asyncio.get_running_loop()

        def fire() -> None:
            if self._alive:
                fn(self._clock.now())

        loop.call_at(max(self._clock.loop_time(when), loop.time()), fire)

    def report(self, report: BodyReport) -> None:
        """The body crossed a target, or cannot perform a task as assigned (a re-offer)."""
        if not self._alive:
            return
        if isinstance(report, Crossing):
            if self._perform is not None:
                self._perform(report.task_id, report.heading)
        elif self._fail is not None:
            self._fail(report.task_id, report.reason)

    def stop(self) -> None:
        """The vehicle stops: its pending callbacks never run."""
        self._alive = False


class NodeRuntime:
    """Drives one node: network in, network out, timer, executor, journal."""

    def __init__(
        self,
        node: Node,
        transport: Transport,
        clock: MissionClock,
        *,
        executor: VehicleExecutor | None = None,
        host: RealTimeHost | None = None,
        journal: Journal | None = None,
        snapshot_interval: float = 0.25,
        on_event: Callable[[Event], None] | None = None,
        fix: Callable[[], VehicleFix] | None = None,
    ) -> None:
        self.node = node
        self.transport = transport
        self.clock = clock
        self.journal = journal
        self.snapshot_interval = snapshot_interval
        self.listeners: list[Callable[[Event], None]] = [on_event] if on_event else []
        """Called with every event the node emits (after the executor)."""
        self.taps: list[Callable[[bytes], None]] = []
        """Called with every datagram delivered to the node, self-addressed ones included
        (benchmarks, traffic recorders)."""
        self.host = host if host is not None else RealTimeHost(clock, node.id)
        self.host._perform = self.perform
        self.host._fail = self.fail
        self.executor = executor
        """The vehicle's body (or None: a console)."""
        self._executed: dict[str, float] = journal.executed() if journal else {}
        self._timer: asyncio.TimerHandle | None = None
        self._timer_at: float | None = None
        self._save_handle: asyncio.TimerHandle | None = None
        self._last_save = -math.inf
        self._last_snapshot: bytes | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._closed = False
        self._fix = fix
        """Where the vehicle is now, reported every ``t_telemetry`` (None: a console)."""
        self._telemetry_handle: asyncio.TimerHandle | None = None
        self.received = 0
        self.sent = 0

    # ------------------------------------------------------------------ lifecycle

    async def start(self) -> None:
        """Restore from the journal (if any), open the network, pump once."""
        self._loop = asyncio.get_running_loop()
        if self.journal is not None:
            snap = self.journal.load_snapshot()
            if snap is not None:
                try:
                    self.node.restore(snap, self.clock.now())
                except ValueError as exc:
                    raise JournalError(f"{self.journal.path}: cannot resume: {exc}") from None
                log.info(
                    "%s: resumed from journal %s (%d tasks performed before)",
                    self.node.id,
                    self.journal.path,
                    len(self._executed),
                )
        await self.transport.start(self._on_datagram)
        self.pump()
        if self._fix is not None and self.node.config.t_telemetry is not None:
            self._on_telemetry()

    async def close(self) -> None:
        """Stop: cancel timers, save a last snapshot, close the network and the journal."""
        if self._closed:
            return
        self._closed = True
        for h in (self._timer, self._save_handle, self._telemetry_handle):
            if h is not None:
                h.cancel()
        self.host.stop()
        if self.executor is not None:
            self.executor.stop()
        if self.journal is not None:
            self._save()
        await self.transport.close()
        if self.journal is not None:
            self.journal.close()

    # ------------------------------------------------------------------ inputs

    def _on_datagram(self, data: bytes) -> None:
        if self._closed:
            return
        self.received += 1
        for tap in self.taps:
            tap(data)
        self.node.receive(data, self.clock.now())
        self.pump()

    def _on_timer(self) -> None:
        self._timer = None
        self._timer_at = None
        if self._closed:
            return
        self.node.handle_timer(self.clock.now())
        self.pump()

    def _on_telemetry(self) -> None:
        """Report the vehicle's fix (the node broadcasts it) and come back in t_telemetry."""
        self._telemetry_handle = None
        period = self.node.config.t_telemetry
        if self._closed or self._fix is None or period is None:
            return
        loop = self._loop or asyncio.get_running_loop()
        self._telemetry_handle = loop.call_later(period, self._on_telemetry)
        try:
            self.node.report(self._fix(), self.clock.now())
        except ValueError as exc:  # a bad fix from the executor: skip it, keep reporting
            log.warning("%s: telemetry skipped: %s", self.node.id, exc)
        self.pump()

    def perform(self, task_id: str, heading: float | None) -> None:
        """The vehicle crosses the target of ``task_id`` now (called by the executor)."""
        now = self.clock.now()
        if task_id in self._executed:
            log.warning("%s: not performing %s again", self.node.id, task_id)
            return
        if self.journal is not None:
            self.journal.mark_executed(task_id, now)  # before the node hears of it
        self._executed[task_id] = now
        log.info(
            "%s: performed %s at t=%.2f%s",
            self.node.id,
            task_id,
            now,
            "" if heading is None else f" heading {heading:.0f}",
        )
        self.node.report(Executing(task_id), now)
        self.pump(save_now=True)

    def fail(self, task_id: str, reason: str) -> None:
        """The executor gives ``task_id`` back (``ExecutionFailed``): the node re-offers it."""
        log.warning("%s: cannot perform %s: %s", self.node.id, task_id, reason)
        self.node.report(ExecutionFailed(task_id, reason), self.clock.now())
        self.pump()

    def _already_performed(self, task_id: str) -> None:
        if self._closed:
            return
        self.node.report(Executing(task_id), self.clock.now())
        self.pump(save_now=True)

    # ------------------------------------------------------------------ pump

    def pump(self, *, save_now: bool = False) -> None:
        """Drain the node's output and events and re-arm its timer (after every input)."""
        node = self.node
        loop = self._loop or asyncio.get_running_loop()
        while True:
            for out in node.messages_to_send():
                self.sent += 1
                if out.dest == node.id:
                    loop.call_soon(self._on_datagram, out.data)
                else:
                    self.transport.send(out.data, out.dest)
            ev = node.next_event()
            if ev is None:
                break
            save_now = self._on_event(ev) or save_now
        when = node.get_timer()
        if when != self._timer_at:
            if self._timer is not None:
                self._timer.cancel()
                self._timer = None
            self._timer_at = when
            if when is not None:
                self._timer = loop.call_at(self.clock.loop_time(when), self._on_timer)
        if self.journal is not None:
            self._schedule_save(save_now)

    def _on_event(self, ev: Event) -> bool:
        """Hand one event on; True if the journal should be written at once."""
        nid = self.node.id
        urgent = False
        if isinstance(ev, TaskAssigned):
            log.info("%s: assigned %s %s", nid, ev.task_id, _values(ev.values))
            urgent = True
            if ev.task_id in self._executed:
                # Restored from a snapshot older than our last execution: tell the
                # node it is done rather than performing it twice.
                log.info("%s: %s was performed before the restart", nid, ev.task_id)
                (self._loop or asyncio.get_running_loop()).call_soon(
                    self._already_performed, ev.task_id
                )
            elif self.executor is not None:
                self.executor.assigned(ev.task_id, ev.task, ev.values)
        elif isinstance(ev, TaskReleased):
            log.info("%s: released %s (%s)", nid, ev.task_id, ev.reason)
            urgent = True
            if self.executor is not None:
                self.executor.released(ev.task_id, ev.reason)
        elif isinstance(ev, LeadAcknowledged):
            log.info("%s: %s led by %s", nid, ev.group, ev.lead)
        elif isinstance(ev, TaskCompleted):
            log.info("%s: %s completed by %s", nid, ev.task_id, ev.vehicle)
        elif isinstance(ev, Alert):
            log.info("%s: alert %s %s/%d %s", nid, ev.kind, ev.group, ev.index, ev.detail)
        for listener in self.listeners:
            listener(ev)
        return urgent

    # ------------------------------------------------------------------ journal

    def _schedule_save(self, now: bool) -> None:
        if now:
            self._save()
            return
        if self._save_handle is not None:
            return
        loop = self._loop or asyncio.get_running_loop()
        delay = max(0.0, self._last_save + self.snapshot_interval - time.monotonic())
        self._save_handle = loop.call_later(delay, self._save)

    def _save(self) -> None:
        if self._save_handle is not None:
            self._save_handle.cancel()
            self._save_handle = None
        journal = self.journal
        if journal is None:
            return
        data = self.node.snapshot()
        self._last_save = time.monotonic()
        if data == self._last_snapshot:
            return
        journal.save_snapshot(data, self.node.known_groups(), self.node.id)
        self._last_snapshot = data

    @property
    def executed(self) -> Mapping[str, float]:
        """Tasks this vehicle performed (this run and, with a journal, before)."""
        return dict(self._executed)


def _values(values: Mapping[str, float]) -> str:
    return " ".join(f"{k}={v:g}" for k, v in values.items())
