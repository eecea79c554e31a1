"""The node journal: its tables, and in-process runtimes that crash and resume from it."""

from __future__ import annotations

import asyncio
import random
import sqlite3
from collections.abc import Mapping
from pathlib import Path

import pytest

from collabtask.net import Journal, JournalError, MemoryBus, MissionClock, NodeRuntime, RealTimeHost
from collabtask.protocol import Event, LeadAcknowledged, Node, NodeConfig, TaskAssigned, TaskRequest
from collabtask.sim import StaticExecutor, Vehicle
from collabtask.tasks import ExecutableTask, GridSpec

CONFIG = NodeConfig(grid=GridSpec(time_horizon=12.0, time_step=1.0), t_bid=0.3, t_status=1.0)
"""A short grid: a single verify task ~2 s away is done within ~4 s of wall time."""


def test_a_new_journal_is_wal_and_owned_by_its_node(tmp_path: Path) -> None:
    j = Journal.open(tmp_path / "a.db", "v1")
    j.set_meta("epoch", "12.5")
    j.close()
    db = sqlite3.connect(tmp_path / "a.db")
    assert db.execute("PRAGMA journal_mode").fetchone() == ("wal",)
    db.close()
    j = Journal.open(tmp_path / "a.db", "v1")
    assert j.meta("node") == "v1"
    assert j.meta("epoch") == "12.5"
    assert j.load_snapshot() is None
    j.close()
    with pytest.raises(JournalError, match="journal of node 'v1', not 'v2'"):
        Journal.open(tmp_path / "a.db", "v2")


def test_a_file_that_is_not_sqlite_is_refused_with_its_path(tmp_path: Path) -> None:
    bad = tmp_path / "bad.db"
    bad.write_bytes(b"this is not a database" * 100)
    with pytest.raises(JournalError, match=r"bad\.db: not a usable journal"):
        Journal.open(bad, "v1")


def test_an_execution_is_recorded_once(tmp_path: Path) -> None:
    j = Journal.open(tmp_path / "a.db", "v1")
    assert j.mark_executed("op#1/0", 10.0)
    assert not j.mark_executed("op#1/0", 11.0)
    assert j.executed() == {"op#1/0": 10.0}
    j.close()


def test_a_saved_snapshot_is_loaded_and_its_duties_listed(tmp_path: Path) -> None:
    node = Node("v1", CONFIG)
    node.inject(TaskRequest("three-phase", (0.0, 0.0)), 0.0)
    j = Journal.open(tmp_path / "a.db", "v1")
    j.save_snapshot(node.snapshot(), node.known_groups(), "v1")
    j.save_snapshot(node.snapshot(), node.known_groups(), "v1")  # replaced, not appended
    assert j.load_snapshot() == node.snapshot()
    # Not yet decomposed: one row for the whole group, monitored (nobody leads it yet).
    ((task, role, assignee, lead, _epoch, done),) = j.tasks()
    assert task.endswith("/*") and role == "monitor" and (assignee, lead, done) == ("", "", 0)
    j.close()


class _Recorder:
    """A StaticExecutor that remembers what it was asked to do."""

    def __init__(self, vehicle: Vehicle, host: RealTimeHost) -> None:
        self.inner = StaticExecutor(vehicle, host)
        self.assigned_ids: list[str] = []

    @property
    def bidder(self) -> object:
        return self.inner.bidder

    def assigned(self, task_id: str, task: ExecutableTask, values: Mapping[str, float]) -> None:
        self.assigned_ids.append(task_id)
        self.inner.assigned(task_id, task, values)

    def released(self, task_id: str, reason: str) -> None:
        self.inner.released(task_id, reason)

    def stop(self) -> None:
        self.inner.stop()


def _vehicle_runtime(
    name: str, at: tuple[float, float, float], bus: MemoryBus, clock: MissionClock, journal: Journal
) -> tuple[NodeRuntime, _Recorder]:
    host = RealTimeHost(clock, name)
    ex = _Recorder(Vehicle(id=name, kind="simple", at=at), host)
    node = Node(name, CONFIG, bidder=ex.bidder, rng=random.Random(name))  # type: ignore[arg-type]
    return NodeRuntime(node, bus.attach(), clock, executor=ex, host=host, journal=journal), ex


async def _until(pred: object, timeout: float) -> None:
    loop = asyncio.get_running_loop()
    end = loop.time() + timeout
    while not pred():  # type: ignore[operator]
        assert loop.time() < end, "timed out"
        await asyncio.sleep(0.05)


def test_a_node_restored_after_performing_but_before_its_snapshot_does_not_perform_again(
    tmp_path: Path,
) -> None:
    """Crash between the ``executed`` commit and the next snapshot: the journal wins."""

    async def scenario() -> None:
        bus = MemoryBus()
        clock = MissionClock()
        poses = {"a": (60.0, 0.0, 180.0), "b": (0.0, 80.0, 270.0)}
        journals = {n: Journal.open(tmp_path / f"{n}.db", n) for n in poses}
        runtimes = {n: _vehicle_runtime(n, p, bus, clock, journals[n]) for n, p in poses.items()}
        at_award: dict[str, bytes] = {}

        def keep(name: str) -> object:
            def on_event(ev: Event) -> None:
                if isinstance(ev, TaskAssigned):
                    at_award[name] = runtimes[name][0].node.snapshot()

            return on_event

        for n, (rt, _) in runtimes.items():
            rt.listeners.append(keep(n))  # type: ignore[arg-type]
            await rt.start()
        console = NodeRuntime(
            Node("op", NodeConfig(can_lead=False)), bus.attach(), clock, on_event=None
        )
        await console.start()
        group = console.node.inject(TaskRequest("verify", (0.0, 0.0)), clock.now())
        console.pump()
        task = f"{group}/0"
        await _until(lambda: any(task in rt.executed for rt, _ in runtimes.values()), 15.0)
        (who,) = [n for n, (rt, _) in runtimes.items() if task in rt.executed]
        for rt, _ in runtimes.values():
            await rt.close()
        await console.close()

        # The crash: the journal holds the execution but only the award-time snapshot.
        j = Journal.open(tmp_path / f"{who}.db", who)
        j.save_snapshot(at_award[who])
        rt, ex = _vehicle_runtime(who, poses[who], MemoryBus(), clock, j)
        await rt.start()
        await asyncio.sleep(0.1)
        assert ex.assigned_ids == []  # handed back by restore, but not to the executor
        assert rt.node.assigned() == []
        assert rt.node.stats["sent.Complete"] >= 1
        await rt.close()
        check = Journal.open(tmp_path / f"{who}.db", who)
        assert list(check.executed()) == [task]
        check.close()

    asyncio.run(scenario())


def test_a_restored_assignee_gets_its_task_back_from_the_journal(tmp_path: Path) -> None:
    """Crash after the award: the restarted node's executor is handed the task again."""

    async def scenario() -> None:
        bus = MemoryBus()
        clock = MissionClock()
        j = Journal.open(tmp_path / "a.db", "a")
        rt, ex = _vehicle_runtime("a", (60.0, 0.0, 180.0), bus, clock, j)
        await rt.start()
        console = NodeRuntime(Node("op", NodeConfig(can_lead=False)), bus.attach(), clock)
        acked: list[str] = []
        console.listeners.append(
            lambda ev: acked.append(ev.lead) if isinstance(ev, LeadAcknowledged) else None
        )
        await console.start()
        group = console.node.inject(TaskRequest("verify", (0.0, 0.0)), clock.now())
        console.pump()
        await _until(lambda: ex.assigned_ids == [f"{group}/0"], 10.0)
        assert acked == ["a"]
        # SIGKILL stand-in: drop the runtime without close() (no last snapshot).
        rt.host.stop()
        await rt.transport.close()
        rt.journal = None
        j2 = Journal.open(tmp_path / "a.db", "a")
        rt2, ex2 = _vehicle_runtime("a", (60.0, 0.0, 180.0), bus, clock, j2)
        await rt2.start()
        assert ex2.assigned_ids == [f"{group}/0"]
        await _until(lambda: f"{group}/0" in rt2.executed, 10.0)
        await rt2.close()
        await console.close()
        j.close()

    asyncio.run(scenario())


def test_duties_name_the_role_of_each_task() -> None:
    from collabtask.net import duties
    from collabtask.protocol import GroupRecord
    from collabtask.protocol._wire import WireRequest, WireSlot

    req = WireRequest(template="three-phase", x=0.0, y=0.0, params={}, version=0, issuer="op")
    slots = (
        WireSlot(0, 0, "me", {}, False, "lead1"),
        WireSlot(1, 0, "other", {}, False, "me"),
        WireSlot(2, 0, "other", {}, True, "lead1"),
        WireSlot(3, 0, "x", {}, False, ""),
    )
    rec = GroupRecord("g", req, 0, "lead1", (), (), slots)
    roles = [(r[0], r[1]) for r in duties("me", [rec])]
    assert roles == [("g/0", "assigned"), ("g/1", "lead"), ("g/2", "done"), ("g/3", "monitor")]


def test_a_node_whose_journal_snapshot_is_corrupt_refuses_to_start(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from collabtask.cli import main

    j = Journal.open(tmp_path / "me.db", "me")
    j.save_snapshot(b"\x93garbage")
    j.close()
    port = str(random.randint(20000, 60000))
    argv = ["node", "--id", "me", "--at", "0,0,0", "--port", port, "--insecure"]
    assert main([*argv, "--journal", str(tmp_path / "me.db")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("collabtask node: error: ")
    assert "me.db: cannot resume: not a node snapshot" in err[-1]
