"""Real processes on loopback: vehicle teams over UDP multicast and Zenoh.

Every vehicle is a ``collabtask node`` subprocess on 127.0.0.1 (multicast
pinned to ``lo``, Zenoh on explicit ``tcp/127.0.0.1`` endpoints with scouting
off); the ground truth of what was performed is each vehicle's journal
(``executed`` table), never what nodes log.  Ports are drawn at random per
test.  Missions use a short bid grid and targets ~1 km from 150 m/s
vehicles, so one completes in about 15 s of wall time.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

import msgspec
import pytest

from collabtask.cli import main
from collabtask.net import positions
from collabtask.protocol import GroupRecord
from collabtask.protocol._node import _Snapshot
from collabtask.protocol._wire import constraint_from_wire
from collabtask.tasks import Placement, coupling_violations

FAST = [
    "--executor", "static", "--time-horizon", "40", "--time-step", "1",
    "--t-status", "1", "--t-peer", "3", "--t-challenge", "0.5",
]  # fmt: skip
"""Short grid and timers: a quick mission, a quick challenge of a silent assignee.
The static executor performs exactly at the awarded time: these tests check the
protocol over real networks, not a flight controller's accuracy."""

FLYING = ["--executor", "flight", "--time-horizon", "60", *FAST[4:]]
"""Real-time kinematics (the simulator's flight controller) with the fast timers; the
vehicles start 3 km out so that a fixed wing can lose the time the coupled schedule
asks of it by slowing down (closer in, only a 47 s orbit would do)."""

MISSION_TIMEOUT = 45.0


def _free_tcp_base(n: int) -> int:
    """A port p such that p .. p+n-1 are free on 127.0.0.1 (checked by binding)."""
    for _ in range(50):
        base = random.randint(20000, 60000 - n)
        socks = []
        try:
            for i in range(n):
                s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
                socks.append(s)
                s.bind(("127.0.0.1", base + i))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError("no free port range")  # pragma: no cover


class Team:
    """N ``collabtask node`` processes of one team, their journals and logs."""

    def __init__(
        self,
        tmp: Path,
        transport: str,
        size: int = 5,
        extra: list[str] | None = None,
        auth: bool = False,
        radius: float = 1000.0,
        routers: int = 0,
    ):
        self.tmp = tmp
        self.transport = transport
        self.size = size
        self.extra = list(extra if extra is not None else FAST)
        self.epoch = repr(time.time())
        self.procs: dict[int, subprocess.Popen[bytes]] = {}
        self.poses = positions(size, (0.0, 0.0), radius)
        if transport == "udp":
            # 239.255.x.y on lo only; a random group byte and port per test.
            self.net = ["--transport", "udp", "--group", f"239.255.{random.randint(1, 254)}.7"]
            self.net += ["--port", str(random.randint(20000, 60000))]
            self.endpoints: list[str] = []
        else:
            base = _free_tcp_base(max(size, routers))
            self.endpoints = [f"tcp/127.0.0.1:{base + i}" for i in range(size)]
            self.net = ["--transport", "zenoh", "--team", f"t{os.getpid()}x{base}"]
        self.routers = self.endpoints[:routers]
        """Router endpoints: members are clients of ``routers[i % len(routers)]``."""
        self.logs: list[Path] = []
        self.auth: dict[str, list[str]] = {}
        self.prefix: dict[str, list[str]] = {}
        """Per member ("v0".., "op"): command prefix, e.g. ``ip netns exec NS``."""
        self.interface: dict[str, str] = {}
        """Per member: the udp interface address (default 127.0.0.1)."""
        if auth:
            keys = tmp / "keys"
            members = [*(f"v{i}" for i in range(size)), "op"]
            for m in members:
                assert main(["keys", "gen", "--id", m, "--out", str(keys)]) == 0
            roster = str(tmp / "roster.toml")
            pubs = [str(keys / f"{m}.pub") for m in members]
            assert main(["keys", "roster", "--team", "t", "--out", roster, *pubs]) == 0
            self.auth = {
                m: ["--identity", str(keys / f"{m}.key"), "--roster", roster] for m in members
            }

    def _iface(self, member: str) -> list[str]:
        return ["--interface", self.interface[member]] if member in self.interface else []

    def journal(self, i: int) -> Path:
        return self.tmp / f"v{i}.db"

    def argv(self, i: int) -> list[str]:
        x, y, h = self.poses[i]
        argv = [*self.prefix.get(f"v{i}", []), sys.executable, "-m", "collabtask", "node"]
        argv += ["--id", f"v{i}", "--kind", "ucav", *self._iface(f"v{i}")]
        argv += [f"--at={x},{y},{h}", "--journal", str(self.journal(i)), "--epoch", self.epoch]
        argv += [*self.net, *self.extra, "--seed", str(i), *self.auth.get(f"v{i}", ["--insecure"])]
        if self.routers:
            argv += ["--zenoh-mode", "client", "--connect", self.routers[i % len(self.routers)]]
        elif self.endpoints:
            others = [e for j, e in enumerate(self.endpoints) if j != i]
            argv += ["--listen", self.endpoints[i], "--connect", ",".join(others)]
        return argv

    def start_routers(self) -> None:
        """One ``collabtask router`` per router endpoint, each connected to the first."""
        for k, ep in enumerate(self.routers):
            argv = [sys.executable, "-m", "collabtask", "router", "--listen", ep]
            if k:
                argv += ["--connect", self.routers[0]]
            log = self.tmp / f"router{k}.log"
            self.logs.append(log)
            with log.open("wb") as f:
                self.procs[100 + k] = subprocess.Popen(argv, stderr=f, stdout=subprocess.DEVNULL)
        self.wait(
            lambda: all(
                "listening on" in (self.tmp / f"router{k}.log").read_text()
                for k in range(len(self.routers))
            ),
            20.0,
            "routers to start",
        )

    def start(self, i: int) -> None:
        log = self.tmp / f"v{i}.{len(self.logs)}.log"
        self.logs.append(log)
        with log.open("wb") as f:
            self.procs[i] = subprocess.Popen(self.argv(i), stderr=f, stdout=subprocess.DEVNULL)

    def start_all(self) -> None:
        for i in range(self.size):
            self.start(i)
        # Every node logs its start line once its transport is open.
        self.wait(lambda: all(self.started(i) for i in range(self.size)), 20.0, "nodes to start")

    def started(self, i: int) -> bool:
        return any(f"[v{i}] INFO v{i}: ucav at" in p.read_text() for p in self.logs if p.exists())

    def inject(
        self, *extra: str, timeout: float = 15.0, client: bool = False
    ) -> subprocess.CompletedProcess[str]:
        argv = [*self.prefix.get("op", []), sys.executable, "-m", "collabtask", "inject"]
        argv += ["three-phase", "--at=0,0", *self._iface("op")]
        argv += [*self.net, "--epoch", self.epoch, "--timeout", str(timeout), *extra]
        if "--identity" not in extra:
            argv.append("--insecure")
        if self.routers:
            argv += ["--zenoh-mode", "client", "--connect", self.routers[-1]]
        elif self.endpoints and client:
            # Client mode: the console attaches to one vehicle, which routes for it.
            argv += ["--zenoh-mode", "client", "--connect", self.endpoints[0]]
        elif self.endpoints:
            argv += ["--connect", ",".join(self.endpoints)]
        return subprocess.run(argv, capture_output=True, text=True, timeout=timeout + 30)

    def _rows(self, i: int, sql: str) -> list[tuple[object, ...]]:
        path = self.journal(i)
        if not path.exists():
            return []
        try:
            db = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=2.0)
            try:
                return list(db.execute(sql))
            finally:
                db.close()
        except sqlite3.OperationalError:
            return []  # not created yet

    def executed(self) -> dict[str, list[str]]:
        """Task id -> vehicles whose journal says they performed it."""
        out: dict[str, list[str]] = {}
        for i in range(self.size):
            for (task,) in self._rows(i, "SELECT task_id FROM executed"):
                out.setdefault(str(task), []).append(f"v{i}")
        return out

    def assignee(self, task_id: str) -> int | None:
        for i in range(self.size):
            rows = self._rows(
                i, "SELECT role FROM tasks WHERE task_id = ?".replace("?", repr(task_id))
            )
            if rows and rows[0][0] == "assigned":
                return i
        return None

    def wait(self, pred: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not pred():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out waiting for {what}; logs:\n{self.tail()}")
            time.sleep(0.2)

    def tail(self) -> str:
        return "\n".join(p.read_text()[-3000:] for p in self.logs if p.exists())

    def kill(self, i: int, sig: int = signal.SIGKILL) -> int:
        p = self.procs[i]
        p.send_signal(sig)
        return p.wait(timeout=15)

    def stop(self) -> dict[int, int | None]:
        codes: dict[int, int | None] = {}
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for i, p in self.procs.items():
            try:
                codes[i] = p.wait(timeout=15)
            except subprocess.TimeoutExpired:  # pragma: no cover - diagnosed by the caller
                p.kill()
                p.wait()
                codes[i] = None
        return codes


@pytest.fixture
def team_factory(tmp_path: Path) -> Iterator[Callable[..., Team]]:
    teams: list[Team] = []

    def make(transport: str, **kw: object) -> Team:
        t = Team(tmp_path, transport, **kw)  # type: ignore[arg-type]
        teams.append(t)
        return t

    yield make
    for t in teams:
        t.stop()


def _mission(team: Team, *, client: bool = False) -> str:
    team.start_all()
    res = team.inject(client=client)
    assert res.returncode == 0, res.stderr
    group = res.stdout.strip()
    assert group.startswith("op-") and "#" in group
    return group


def _parts(group: str) -> set[str]:
    return {f"{group}/{i}" for i in range(3)}


def _complete(team: Team, group: str) -> bool:
    return _parts(group) <= set(team.executed())


def _record(team: Team, group: str, alive: Iterable[int]) -> GroupRecord:
    """The newest record of ``group`` in the journal snapshots of the ``alive`` vehicles."""
    best: GroupRecord | None = None
    for i in alive:
        for (data,) in team._rows(i, "SELECT data FROM snapshot"):
            snap = msgspec.msgpack.decode(bytes(data), type=_Snapshot)  # type: ignore[arg-type]
            for sg in snap.groups:
                rec = sg.record
                if rec.group == group and (
                    best is None or (rec.epoch, rec.plan) > (best.epoch, best.plan)
                ):
                    best = rec
    assert best is not None, f"no journal knows {group}"
    return best


def _coupling_kept_or_declared(rec: GroupRecord) -> None:
    """The plan flown keeps the template's coupling, or the award that breaks it says so, in order."""
    constraints = [constraint_from_wire(c, len(rec.tasks)) for c in rec.constraints]
    plan = {s.index: Placement(s.assignee, s.values) for s in rec.slots if s.done and s.values}
    assert len(plan) == len(rec.tasks), rec.slots
    declared = {(s.index, r.constraint) for s in rec.slots for r in s.relaxed}
    for v in coupling_violations(constraints, plan):
        assert any((i, v.constraint) in declared for i in v.tasks), (v.detail, rec.slots)
    times = [plan[i].values["time"] for i in sorted(plan)]
    assert times == sorted(times), times  # verify, act, assess: never out of order


@pytest.mark.slow
@pytest.mark.parametrize("transport", ["udp", "zenoh"])
def test_five_vehicle_processes_complete_the_three_phase_mission(
    team_factory: Callable[..., Team], transport: str
) -> None:
    if transport == "zenoh":
        pytest.importorskip("zenoh")
    flying = transport == "udp"
    team = (
        team_factory(transport, extra=FLYING, radius=3000.0) if flying else team_factory(transport)
    )
    # Over udp the vehicles fly (real-time kinematics); over zenoh the console is a client of one vehicle (the router role of a
    # multi-network team), the vehicles peers of each other.
    group = _mission(team, client=transport == "zenoh")
    team.wait(lambda: _complete(team, group), MISSION_TIMEOUT, "three executions")
    done = team.executed()
    assert set(done) == _parts(group)
    # Each part performed once, by three different vehicles (the distinct constraint).
    assert all(len(v) == 1 for v in done.values()), done
    assert len({v[0] for v in done.values()}) == 3
    codes = team.stop()
    assert codes == dict.fromkeys(range(5), 0), team.tail()  # SIGTERM stops cleanly


@pytest.mark.slow
def test_a_killed_assignee_is_challenged_and_its_task_reoffered_and_done(
    team_factory: Callable[..., Team],
) -> None:
    team = team_factory("udp")
    group = _mission(team)
    last = f"{group}/2"  # assess: performed last, so the most time to re-offer it
    team.wait(lambda: team.assignee(last) is not None, 15.0, "the award")
    victim = team.assignee(last)
    assert victim is not None
    assert team.kill(victim) == -signal.SIGKILL
    team.wait(lambda: _complete(team, group), MISSION_TIMEOUT, "the re-offered task")
    done = team.executed()
    assert all(len(v) == 1 for v in done.values()), done
    assert done[last] != [f"v{victim}"]
    logs = team.tail()
    # Its loss is noticed by a peer's challenge, or by a coupled sibling's gate.
    assert "alert reoffer" in logs
    assert "alert challenge" in logs or "alert given_back" in logs
    # The re-awarded part keeps the 4-6 s offsets with its siblings (or, if nothing
    # could, says which constraint it breaks and by how much -- never out of order).
    team.wait(
        lambda: all(
            s.done for s in _record(team, group, [i for i in range(5) if i != victim]).slots
        ),
        30.0,
        "the journals to record the completions",
    )
    _coupling_kept_or_declared(_record(team, group, [i for i in range(5) if i != victim]))


@pytest.mark.slow
def test_a_killed_and_restarted_node_resumes_from_its_journal(
    team_factory: Callable[..., Team],
) -> None:
    team = team_factory("udp")
    group = _mission(team)
    last = f"{group}/2"
    team.wait(lambda: team.assignee(last) is not None, 15.0, "the award")
    victim = team.assignee(last)
    assert victim is not None
    assert team.kill(victim) == -signal.SIGKILL
    team.start(victim)  # same id, same journal
    team.wait(lambda: _complete(team, group), MISSION_TIMEOUT, "the mission")
    done = team.executed()
    assert all(len(v) == 1 for v in done.values()), done
    # The restarted node did its own task: nobody had to take it over.
    assert done[last] == [f"v{victim}"]
    assert "resumed from journal" in team.logs[-1].read_text()


def test_inject_with_no_team_times_out_with_exit_1(capsys: pytest.CaptureFixture[str]) -> None:
    port = str(random.randint(20000, 60000))
    argv = ["inject", "three-phase", "--at=0,0", "--port", port, "--timeout", "0.5", "--insecure"]
    code = main(argv)
    assert code == 1
    err = capsys.readouterr().err
    assert "not acknowledged: no vehicle claimed it within 0.5 s" in err


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["node", "--id", "a", "--at", "1,2,3", "--time-horizon", "1000"], "--time-horizon"),
        (
            ["node", "--id", "a", "--at", "1,2,3", "--time-horizon", "200", "--time-step", "1"],
            "--time-horizon/--time-step",
        ),
        (["team", "--size", "2", "--heading-step", "1"], "--heading-step"),
    ],
)
def test_a_grid_no_bid_could_fit_is_refused_naming_the_option(
    argv: list[str], option: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith(f"collabtask {argv[0]}: error: {option}: the bid grid gives ")
    assert "one datagram holds" in err


def test_the_finest_grids_that_fit_are_accepted() -> None:
    # 101 x 8 = 808 samples fit in grid8 (the compact fallback), signed or not; the
    # largest that fits is 117 x 8 = 936 of the 938 allowed unsigned, 109 x 8 signed.
    from collabtask.net._options import add_node_config_args, add_security_args, node_config

    p = argparse.ArgumentParser()
    add_node_config_args(p)
    add_security_args(p)
    config = node_config(p.parse_args(["--time-horizon", "100", "--time-step", "1"]))
    assert (config.grid.time_horizon, config.grid.time_step) == (100.0, 1.0)
    insecure = ["--insecure", "--time-step", "1", "--time-horizon"]
    node_config(p.parse_args([*insecure, "116"]))
    with pytest.raises(
        ValueError, match=r"--time-horizon/--time-step: .* 118 x 8 = 944 samples, over the 938"
    ):
        node_config(p.parse_args([*insecure, "117"]))
    # Signed (the default): 64 bytes of signature leave room for 872 samples.
    node_config(p.parse_args(["--time-horizon", "108", "--time-step", "1"]))
    with pytest.raises(ValueError, match=r"110 x 8 = 880 samples, over the 872"):
        node_config(p.parse_args(["--time-horizon", "109", "--time-step", "1"]))


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["node", "--id", "a", "--at", "1,2"], "--at: expected 3 numbers X,Y,HEADING, got 2"),
        (["node", "--id", "a", "--at", "1,2,x"], "--at: expected X,Y,HEADING (numbers)"),
        (["node", "--id", "a", "--at", "1,2,3", "--kind", "blimp"], "--kind: unknown vehicle kind"),
        (
            ["node", "--id", "a", "--at", "1,2,3", "--port", "0"],
            "--port: expected a port number in 1..65535, got '0'",
        ),
        (["node", "--id", "a", "--at", "1,2,3", "--group", "10.0.0.1"], "not a multicast address"),
        (
            ["node", "--id", "a", "--at", "1,2,3", "--time-step", "-1"],
            "--time-step: expected a number > 0",
        ),
        (["node", "--id", "a/b", "--at", "1,2,3", "--transport", "zenoh"], "zenoh: node id"),
        (["inject", "nonsense", "--at", "1,2"], "unknown template or task kind 'nonsense'"),
        (
            ["inject", "three-phase", "--at", "1,2", "--timeout", "soon"],
            "--timeout: expected SECONDS",
        ),
        (["team", "--size", "0"], "--size: expected an integer 1..64"),
        (
            ["node", "--id", "a", "--at", "1,2,3", "--stats-every", "-1"],
            "--stats-every: expected a number >= 0",
        ),
        (["node", "--id", "a", "--at", "1,2,3", "--identity", "k"], "--identity and --roster go"),
        (
            ["inject", "verify", "--at", "1,2", "--identity", "/nonexistent.key", "--roster", "r"],
            "/nonexistent.key",
        ),
        (
            ["node", "--id", "a", "--at", "1,2,3", "--insecure", "--roster", "r"],
            "--insecure contradicts --identity/--roster",
        ),
    ],
)
def test_bad_values_give_one_error_line_and_exit_2(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    try:
        code = main(argv)
    except SystemExit as stop:  # refused by the option's type, while parsing
        code = int(stop.code or 0)
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert message in err
    assert err.startswith(f"collabtask {argv[0]}: error: ")


@pytest.mark.parametrize(
    "argv",
    [
        ["node", "--id", "v1", "--at", "1,2,3"],
        ["inject", "three-phase", "--at", "1,2"],
        ["console", "--transport", "udp"],
        ["console", "--transport", "zenoh"],
    ],
)
def test_real_network_commands_without_keys_or_insecure_exit_2_saying_how_to_get_keys(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith(f"collabtask {argv[0]}: error: messages are authenticated by default")
    assert "--identity ID.key --roster roster.toml" in err
    assert "collabtask keys gen --id " in err and "collabtask keys roster" in err
    assert err.endswith("or --insecure to run without authentication")


def test_insecure_prints_one_warning_line_before_anything_else(
    capsys: pytest.CaptureFixture[str],
) -> None:
    port = str(random.randint(20000, 60000))
    argv = ["inject", "three-phase", "--at=0,0", "--port", port, "--timeout", "0", "--insecure"]
    assert main(argv) == 1
    err = capsys.readouterr().err.splitlines()
    assert (
        err[0] == "collabtask inject: warning: --insecure: messages are neither signed nor checked"
    )
    assert sum("warning" in line for line in err) == 1


def test_inject_takes_its_node_id_from_its_identity_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    keys = tmp_path / "keys"
    assert main(["keys", "gen", "--id", "op7", "--out", str(keys)]) == 0
    roster = str(tmp_path / "roster.toml")
    assert main(["keys", "roster", "--team", "t", str(keys / "op7.pub"), "--out", roster]) == 0
    capsys.readouterr()
    port = str(random.randint(20000, 60000))
    argv = ["inject", "three-phase", "--at=0,0", "--port", port, "--timeout", "0"]
    assert main([*argv, "--identity", str(keys / "op7.key"), "--roster", roster]) == 1
    err = capsys.readouterr().err
    assert "error: task op7#" in err and "not acknowledged" in err
    assert "warning" not in err


def test_a_journal_of_another_node_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from collabtask.net import Journal

    Journal.open(tmp_path / "j.db", "other").close()
    argv = ["node", "--id", "me", "--at", "1,2,3", "--journal", str(tmp_path / "j.db")]
    assert main([*argv, "--insecure"]) == 2
    assert "journal of node 'other', not 'me'" in capsys.readouterr().err


def test_team_positions_are_spread_on_a_circle_facing_the_centre() -> None:
    poses = positions(4, (100.0, 0.0), 1000.0)
    assert poses == [
        (1100.0, 0.0, 180.0),
        (100.0, 1000.0, 270.0),
        (-900.0, 0.0, 0.0),
        (100.0, -1000.0, 90.0),
    ]


def test_bench_net_json_gives_latency_and_throughput(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    assert (
        main(["bench", "net", "--json", "--runs", "1", "--transports", "udp", "--t-bid", "0.2"])
        == 0
    )
    result = json.loads(capsys.readouterr().out)
    udp = result["latency"]["udp"]
    assert udp["runs"] == 1 and udp["median"] == udp["samples"][0]
    # The lead collects bids for t_bid before it awards: latency cannot be shorter.
    assert udp["median"] >= 0.2
    for auth in ("none", "ed25519"):
        for part in ("mission", "status"):
            r = result["throughput"][auth][part]
            assert r["datagrams"] > 0 and r["per_second"] > 0
        status = result["throughput"][auth]["status"]
        assert status["target_per_second"] == {"none": 20_000, "ed25519": 8_000}[auth]
        assert status["meets"] == (status["per_second"] >= status["target_per_second"])


def test_bench_net_without_zenoh_measures_udp_and_says_zenoh_was_skipped(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import json

    # Issue 16: after an install without the zenoh extra, `bench net` died with a
    # 35-line TransportError and threw away the UDP results.
    monkeypatch.setitem(sys.modules, "zenoh", None)  # import zenoh -> ImportError
    assert main(["bench", "net", "--json", "--runs", "1", "--t-bid", "0.2"]) == 0
    out = capsys.readouterr()
    result = json.loads(out.out)
    assert list(result["latency"]) == ["udp"] and "zenoh" in result["skipped"]
    assert out.err.strip() == (
        "collabtask bench net: zenoh skipped: eclipse-zenoh is not installed "
        "(pip install 'collabtask[zenoh]')"
    )
    assert main(["bench", "net", "--transports", "zenoh"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--transports: zenoh: eclipse-zenoh is not installed" in err


def test_a_zenoh_connect_to_nothing_says_nothing_listens_there_in_one_line() -> None:
    pytest.importorskip("zenoh")
    with socket.create_server(("127.0.0.1", 0)) as s:
        port = s.getsockname()[1]  # free once closed: nothing listens there
    argv = ["inject", "three-phase", "--at=0,0", "--insecure", "--transport", "zenoh"]
    argv += ["--zenoh-mode", "client", "--connect", f"tcp/127.0.0.1:{port}", "--timeout", "3"]
    done = subprocess.run(
        [sys.executable, "-m", "collabtask", *argv],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 1  # the command was right, the network refused: run time
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("collabtask inject: error: zenoh: cannot open session: ")
    assert f"tcp/127.0.0.1:{port}" in last and "nothing listening there" in last
    assert ".rs:" not in done.stderr and "Traceback" not in done.stderr


def test_an_endpoint_port_out_of_range_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("zenoh")
    assert main(["router", "--listen", "tcp/127.0.0.1:70000"]) == 2
    err = capsys.readouterr().err
    assert err == (
        "collabtask router: error: zenoh: endpoint 'tcp/127.0.0.1:70000': "
        "port '70000' is not in 1..65535\n"
    )


def test_bench_net_bad_transport_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "net", "--transports", "carrier-pigeon"]) == 2
    assert "--transports: expected udp and/or zenoh" in capsys.readouterr().err


@pytest.mark.slow
def test_an_authenticated_team_ignores_an_unsigned_inject_and_awards_a_signed_one(
    team_factory: Callable[..., Team],
) -> None:
    team = team_factory("udp", auth=True)
    team.start_all()
    unsigned = team.inject(timeout=3.0)
    assert unsigned.returncode == 1
    assert "no vehicle claimed it" in unsigned.stderr
    # It heard the team's signed telemetry, so it names authentication as the cause.
    assert "the team authenticates (signed datagrams from v" in unsigned.stderr
    assert "pass --identity and --roster instead of --insecure" in unsigned.stderr
    signed = team.inject("--id", "op", *team.auth["op"])
    assert signed.returncode == 0, signed.stderr
    group = signed.stdout.strip()
    # Signed bids, awards and acknowledgements: every part finds its assignee.
    parts = sorted(_parts(group))
    team.wait(lambda: all(team.assignee(p) is not None for p in parts), 20.0, "three awards")
    assert len({team.assignee(p) for p in parts}) == 3
    assert "NOT authenticated" not in team.tail()
    assert team.stop() == dict.fromkeys(range(5), 0)
    # Every vehicle refused the unsigned offer of a stranger (checked in that order), and
    # says so in its exit counters.
    exits = [_stats(p.read_text())[-1] for p in team.logs]
    assert all(s.get("reject.unknown_signer", 0) >= 1 for s in exits), exits
    assert all(s["recv.TaskOffer"] >= 1 and s["sent.Telemetry"] >= 1 for s in exits), exits


def _stats(log: str) -> list[dict[str, int]]:
    """Every ``<id>: stats k=v ...`` line of a node's log, parsed."""
    out = []
    for line in log.splitlines():
        _, sep, rest = line.partition(": stats ")
        if sep:
            pairs = [item.split("=") for item in rest.split() if item != "(none)"]
            out.append({k: int(v) for k, v in pairs})
    return out


def test_a_node_logs_its_counters_every_stats_every_seconds_and_once_on_exit(
    tmp_path: Path,
) -> None:
    port = str(random.randint(20000, 60000))
    argv = [sys.executable, "-m", "collabtask", "node", "--id", "s1", "--at=0,0,0"]
    argv += ["--port", port, "--insecure", "--executor", "static"]
    argv += ["--telemetry", "0.2", "--stats-every", "0.5"]
    log = tmp_path / "s1.log"
    with log.open("wb") as f:
        proc = subprocess.Popen(argv, stderr=f, stdout=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 20
        while len(_stats(log.read_text())) < 3:
            assert time.monotonic() < deadline, log.read_text()
            assert proc.poll() is None, log.read_text()
            time.sleep(0.1)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=15) == 0
    finally:
        if proc.poll() is None:  # pragma: no cover - diagnosed above
            proc.kill()
            proc.wait()
    text = log.read_text()
    reports = _stats(text)
    assert len(reports) >= 4  # three periodic, one on exit
    lines = [line.split(": stats ")[1] for line in text.splitlines() if ": stats " in line]
    for line in lines:
        keys = [item.split("=")[0] for item in line.split()]
        assert keys == sorted(keys)  # one compact line, reasons sorted
        assert all(not item.endswith("=0") for item in line.split())  # zeros left out
    # Its own telemetry comes back through the multicast loop and is ignored, not refused.
    sent = [r["sent.Telemetry"] for r in reports]
    assert sent == sorted(sent) and sent[-1] > sent[0]
    assert reports[-1]["ignored.own_broadcast"] >= 1
    assert not any(k.startswith(("drop.", "reject.")) for k in reports[-1])
    # The exit report comes after the periodic ones, before the last word.
    assert text.rindex(": stats ") < text.index("s1: stopped")


def test_a_stats_every_of_zero_reports_only_on_exit(tmp_path: Path) -> None:
    port = str(random.randint(20000, 60000))
    argv = [sys.executable, "-m", "collabtask", "node", "--id", "s2", "--at=0,0,0"]
    argv += ["--port", port, "--insecure", "--executor", "static", "--stats-every", "0"]
    log = tmp_path / "s2.log"
    with log.open("wb") as f:
        proc = subprocess.Popen(argv, stderr=f, stdout=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 20
        while "mission t=" not in log.read_text():
            assert time.monotonic() < deadline, log.read_text()
            time.sleep(0.1)
        time.sleep(1.0)
        assert _stats(log.read_text()) == []
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=15) == 0
    finally:
        if proc.poll() is None:  # pragma: no cover - diagnosed above
            proc.kill()
            proc.wait()
    assert len(_stats(log.read_text())) == 1


def _sh(*argv: str) -> None:
    subprocess.run(argv, check=True, capture_output=True, timeout=10)


@pytest.fixture
def namespaces() -> Iterator[Callable[[list[str]], dict[str, str]]]:
    """Build one network namespace per member, joined by veth pairs to a bridge in a
    namespace of its own; members get 10.77.0.x addresses that exist only inside them."""
    import shutil

    if os.geteuid() != 0 or not shutil.which("ip") or not shutil.which("nft"):
        pytest.skip("needs root, ip (iproute2) and nft (nftables)")
    tag = f"ct{os.getpid() % 100000}"
    made: list[str] = []
    try:
        _sh("ip", "netns", "add", f"{tag}br")
    except (subprocess.CalledProcessError, OSError) as exc:
        pytest.skip(f"cannot create network namespaces here: {exc}")
    made.append(f"{tag}br")

    def build(members: list[str]) -> dict[str, str]:
        br = f"{tag}br"
        inbr = ["ip", "netns", "exec", br]
        _sh(*inbr, "ip", "link", "add", "br0", "type", "bridge", "mcast_snooping", "0")
        _sh(*inbr, "ip", "link", "set", "br0", "up")
        addrs = {}
        for k, m in enumerate(members):
            ns = f"{tag}{m}"
            _sh("ip", "netns", "add", ns)
            made.append(ns)
            inns = ["ip", "netns", "exec", ns]
            # Create the pair inside the member's namespace, move one end to the bridge's.
            _sh(*inns, "ip", "link", "add", "eth0", "type", "veth", "peer", "name", f"p{k}")
            _sh(*inns, "ip", "link", "set", f"p{k}", "netns", br)
            _sh(*inbr, "ip", "link", "set", f"p{k}", "master", "br0", "up")
            addr = f"10.77.0.{k + 1}"
            _sh(*inns, "ip", "addr", "add", f"{addr}/24", "dev", "eth0")
            _sh(*inns, "ip", "link", "set", "eth0", "up")
            _sh(*inns, "ip", "link", "set", "lo", "up")
            addrs[m] = addr
        return addrs

    yield build
    for ns in reversed(made):
        subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=10)


@pytest.mark.slow
def test_the_mission_completes_across_network_namespaces_with_packet_loss(
    team_factory: Callable[..., Team], namespaces: Callable[[list[str]], dict[str, str]]
) -> None:
    team = team_factory("udp", extra=[*FAST[:-6], "--t-status", "1", "--t-peer", "5"])
    members = [*(f"v{i}" for i in range(team.size)), "op"]
    addrs = namespaces(members)
    port = team.net[team.net.index("--port") + 1]
    tag = f"ct{os.getpid() % 100000}"
    for m in members:
        ns = f"{tag}{m}"
        team.prefix[m] = ["ip", "netns", "exec", ns]
        team.interface[m] = addrs[m]
        # 20% of the team's datagrams arriving at each member are dropped, independently.
        _sh("ip", "netns", "exec", ns, "nft", "add", "table", "inet", "lossy")
        _sh(
            "ip", "netns", "exec", ns, "nft", "add", "chain", "inet", "lossy", "in",
            "{ type filter hook input priority 0 ; }",
        )  # fmt: skip
        _sh(
            "ip", "netns", "exec", ns, "nft", "add", "rule", "inet", "lossy", "in",
            "udp", "dport", port, "numgen", "random", "mod", "100", "<", "20", "counter", "drop",
        )  # fmt: skip
    group = _mission(team)
    team.wait(lambda: _complete(team, group), 60.0, "three executions over lossy links")
    done = team.executed()
    assert set(done) == _parts(group)
    assert all(len(v) == 1 for v in done.values()), done
    dropped = 0
    for m in members:
        out = subprocess.run(
            [*team.prefix[m], "nft", "list", "chain", "inet", "lossy", "in"],
            capture_output=True, text=True, check=True, timeout=10,
        ).stdout  # fmt: skip
        dropped += int(out.split("counter packets ")[1].split()[0])
    assert dropped > 0  # the loss was real


@pytest.mark.parametrize("insecure", [False, True])
def test_team_starts_its_vehicles_and_ctrl_c_stops_them_cleanly(
    tmp_path: Path, insecure: bool
) -> None:
    port = str(random.randint(20000, 60000))
    argv = [sys.executable, "-m", "collabtask", "team", "--size", "2", "--port", port]
    argv += ["--journal-dir", str(tmp_path), "--executor", "static"]
    argv += ["--insecure"] if insecure else []
    log = tmp_path / "team.log"
    with log.open("wb") as f:
        proc = subprocess.Popen(argv, stderr=f, stdout=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 20
        while log.read_text().count("transport udp, mission t=") < 2:
            assert time.monotonic() < deadline, log.read_text()
            assert proc.poll() is None, log.read_text()
            time.sleep(0.1)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:  # pragma: no cover - diagnosed above
            proc.kill()
            proc.wait()
    text = log.read_text()
    assert "inject a task with:" in text and "collabtask inject three-phase" in text
    assert "v0: stopped" in text and "v1: stopped" in text
    assert sorted(p.name for p in tmp_path.glob("v*.db")) == ["v0.db", "v1.db"]
    if insecure:
        # Today's behaviour: no keys, every vehicle warns once, the commands say --insecure.
        assert not (tmp_path / "keys").exists()
        assert text.count("warning: --insecure: messages are neither signed nor checked") == 3
        assert _printed(text, "inject a task with:")[-1] == "--insecure"
        assert text.count(", insecure") == 2
    else:
        keys = sorted(p.name for p in (tmp_path / "keys").iterdir())
        assert keys == ["console.key", "op.key", "roster.toml", "v0.key", "v1.key"]
        assert "warning" not in text
        assert text.count(", authenticated") == 2
        inject = _printed(text, "inject a task with:")
        assert inject[-4:] == [
            "--identity", str(tmp_path / "keys" / "op.key"),
            "--roster", str(tmp_path / "keys" / "roster.toml"),
        ]  # fmt: skip
        console = _printed(text, "watch it with:")
        assert console[:4] == ["collabtask", "console", "--transport", "udp"]
        assert console[-3] == str(tmp_path / "keys" / "console.key")


def test_team_keys_are_kept_across_restarts_and_a_misnamed_key_is_refused(tmp_path: Path) -> None:
    from collabtask.net.team_cli import make_keys
    from collabtask.protocol import KeyFileError, load_identity, load_roster

    roster = make_keys(tmp_path / "keys", ["v0", "op"], "local")
    first = load_identity(tmp_path / "keys" / "v0.key").public_key
    assert (tmp_path / "keys" / "v0.key").stat().st_mode & 0o777 == 0o600
    again = make_keys(tmp_path / "keys", ["v0", "v1", "op"], "local")
    assert again == roster
    members = load_roster(again).members
    assert set(members) == {"v0", "v1", "op"} and members["v0"] == first
    (tmp_path / "keys" / "v1.key").rename(tmp_path / "keys" / "v2.key")
    with pytest.raises(KeyFileError, match="'v1''s key, expected 'v2''s"):
        make_keys(tmp_path / "keys", ["v2"], "local")


def _printed(log: str, heading: str) -> list[str]:
    """The command line ``collabtask team`` printed under ``heading``, split into words."""
    import shlex

    lines = log.splitlines()
    at = next(i for i, line in enumerate(lines) if line.endswith(heading))
    return shlex.split(lines[at + 1])


def _run_printed(words: list[str], *extra: str) -> subprocess.CompletedProcess[str]:
    assert words[0] == "collabtask"
    argv = [sys.executable, "-m", *words, *extra]
    return subprocess.run(argv, capture_output=True, text=True, timeout=60)


@pytest.mark.slow
def test_a_team_authenticates_by_default_and_flies_the_mission_injected_as_it_printed(
    tmp_path: Path,
) -> None:
    port = str(random.randint(20000, 60000))
    group = f"239.255.{random.randint(1, 254)}.5"
    argv = [sys.executable, "-m", "collabtask", "team", "--size", "4", "--port", port]
    argv += ["--group", group, "--radius", "1000", "--journal-dir", str(tmp_path), *FAST]
    log = tmp_path / "team.log"
    with log.open("wb") as f:
        proc = subprocess.Popen(argv, stderr=f, stdout=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 20
        while log.read_text().count("mission t=") < 4:
            assert time.monotonic() < deadline, log.read_text()
            assert proc.poll() is None, log.read_text()
            time.sleep(0.1)
        inject = _printed(log.read_text(), "inject a task with:")
        # The same task unsigned, under a member's id: the vehicles refuse it, and
        # inject says why.
        cut = inject.index("--identity")
        unsigned = _run_printed(inject[:cut], "--insecure", "--id", "op", "--timeout", "3")
        assert unsigned.returncode == 1, unsigned.stderr
        assert "the team authenticates" in unsigned.stderr
        signed = _run_printed(inject, "--timeout", "15")
        assert signed.returncode == 0, signed.stderr
        group_id = signed.stdout.strip()
        assert group_id.startswith("op#")

        def executed() -> set[str]:
            done: set[str] = set()
            for db in tmp_path.glob("v*.db"):
                con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=2.0)
                try:
                    done |= {str(r[0]) for r in con.execute("SELECT task_id FROM executed")}
                except sqlite3.OperationalError:
                    pass
                finally:
                    con.close()
            return done

        deadline = time.monotonic() + MISSION_TIMEOUT
        while not _parts(group_id) <= executed():
            assert time.monotonic() < deadline, log.read_text()[-4000:]
            time.sleep(0.3)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:  # pragma: no cover - diagnosed above
            proc.kill()
            proc.wait()
    exits = _stats(log.read_text())
    assert len(exits) == 4, log.read_text()[-4000:]
    assert all(s.get("reject.unsigned", 0) >= 1 for s in exits), exits
    assert sum(s.get("recv.Award", 0) for s in exits) >= 3, exits


@pytest.mark.slow
def test_a_team_split_across_two_routed_networks_completes_the_mission(
    team_factory: Callable[..., Team],
) -> None:
    # Two networks, each with its own router; the routers connect.  Every vehicle and
    # the operator is a Zenoh client of its network's router (v0, v2, v4 of the first,
    # v1, v3 and the operator of the second): no member talks to another directly.
    pytest.importorskip("zenoh")
    team = team_factory("zenoh", routers=2)
    team.start_routers()
    group = _mission(team)
    team.wait(lambda: _complete(team, group), MISSION_TIMEOUT, "three executions")
    done = team.executed()
    assert set(done) == _parts(group) and all(len(v) == 1 for v in done.values())
    # Members of both networks took part in the negotiation and the execution.
    logs = {
        i: "".join(p.read_text() for p in team.logs if p.name.startswith(f"v{i}."))
        for i in range(5)
    }
    assert all("assigned" in logs[i] or "completed by" in logs[i] for i in range(5))
    codes = team.stop()
    assert all(c == 0 for c in codes.values()), codes


def test_a_team_whose_vehicles_fail_to_start_leaves_no_temporary_directory(tmp_path: Path) -> None:
    pytest.importorskip("zenoh")
    # Issue 16: `team` left /tmp/collabtask-team-* behind, even when its vehicles failed.
    with socket.create_server(("127.0.0.1", 0)) as taken:  # the vehicle's Zenoh port
        port = taken.getsockname()[1]
        argv = ["team", "--size", "1", "--insecure", "--transport", "zenoh"]
        done = subprocess.run(
            [sys.executable, "-m", "collabtask", *argv, "--zenoh-port-base", str(port)],
            env={**os.environ, "TMPDIR": str(tmp_path)},
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert done.returncode == 1, done.stderr
    assert "vehicles v0 exited with errors" in done.stderr
    assert f"journals in {tmp_path}/collabtask-team-" in done.stderr
    assert list(tmp_path.iterdir()) == []
