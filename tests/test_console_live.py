"""The console bound to a live team: ``collabtask node`` processes and ``collabtask console``.

Everything runs on loopback: vehicles and console are subprocesses of this
test, UDP multicast pinned to 127.0.0.1 with a random group and port, Zenoh on
explicit ``tcp/127.0.0.1`` endpoints with scouting off, and the console's web
server on a free 127.0.0.1 port.  The operator's actions go through the
console's HTTP API, and what the console saw is read back from ``/api/state``
-- the same frames the page draws.
"""

from __future__ import annotations

import asyncio
import json
import os
import random
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from collabtask.console import ConsoleError, Traffic, open_live_binding
from collabtask.net import positions
from collabtask.protocol import TaskRequest, decode
from test_console_browser import browser  # noqa: F401  (the fixture)

FAST = [
    "--executor", "static", "--time-horizon", "40", "--time-step", "1",
    "--t-status", "1", "--t-peer", "3", "--t-challenge", "0.5",
]  # fmt: skip
"""The net tests' short grid and timers; the static executor performs at the awarded time."""

VEHICLES = 4
MISSION_TIMEOUT = 45.0


def _free_tcp_ports(n: int) -> list[int]:
    """``n`` distinct TCP ports free on 127.0.0.1 right now (checked by binding)."""
    socks = []
    try:
        for _ in range(n):
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            s.bind(("127.0.0.1", 0))
            socks.append(s)
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


class LiveTeam:
    """Vehicle processes plus one console process, all stopped by :meth:`stop`."""

    def __init__(
        self,
        tmp: Path,
        transport: str,
        *,
        telemetry: bool = True,
        auth: bool = False,
        geo: tuple[list[str], str] | None = None,
    ) -> None:
        self.tmp = tmp
        self.telemetry = telemetry
        self.geo = geo
        """Per vehicle its ``--at=geo:..`` position and ``--origin``, and the console's."""
        self.auth: dict[str, list[str]] = {}
        """Per member: ``--identity``/``--roster`` options (empty: ``--insecure``)."""
        if auth:
            from collabtask.net.team_cli import make_keys

            members = [*(f"v{i}" for i in range(VEHICLES)), "console"]
            roster = make_keys(tmp / "keys", members, "live")
            self.auth = {
                m: ["--identity", str(tmp / "keys" / f"{m}.key"), "--roster", str(roster)]
                for m in members
            }
        self.epoch = repr(time.time())
        self.procs: list[subprocess.Popen[bytes]] = []
        self.killed: list[subprocess.Popen[bytes]] = []
        """Processes the test killed on purpose (their exit is no failure)."""
        self.logs: list[Path] = []
        ports = _free_tcp_ports(VEHICLES + 2)
        self.web_port = ports[0]
        if transport == "udp":
            group = f"239.255.{random.randint(1, 254)}.9"
            udp_port = str(random.randint(20000, 60000))
            self.vehicle_net = ["--transport", "udp", "--group", group, "--port", udp_port]
            self.console_net = ["--transport", "udp", "--group", group, "--udp-port", udp_port]
            self.endpoints: list[str] = []
        else:
            team = f"c{os.getpid()}x{ports[1]}"
            self.endpoints = [f"tcp/127.0.0.1:{p}" for p in ports[1:]]
            self.vehicle_net = ["--transport", "zenoh", "--team", team]
            self.console_net = list(self.vehicle_net)

    def _spawn(self, name: str, argv: list[str]) -> None:
        log = self.tmp / f"{name}.log"
        self.logs.append(log)
        with log.open("wb") as f:
            self.procs.append(subprocess.Popen(argv, stderr=f, stdout=subprocess.DEVNULL))

    def start(self) -> None:
        poses = positions(VEHICLES, (0.0, 0.0), 1000.0)
        for i, (x, y, h) in enumerate(poses):
            argv = [sys.executable, "-m", "collabtask", "node", "--id", f"v{i}"]
            if self.geo is None:
                argv += ["--kind", "ucav", f"--at={x},{y},{h}", "--epoch", self.epoch]
            else:
                at, origin = self.geo[0][i].split(" ")
                argv += ["--kind", "ucav", f"--at={at}", "--bearing", "0", f"--origin={origin}"]
                argv += ["--epoch", self.epoch]
            argv += [*self.vehicle_net, *FAST, "--seed", str(i)]
            argv += self.auth.get(f"v{i}", ["--insecure"])
            if not self.telemetry:
                argv += ["--telemetry", "0"]
            if self.endpoints:
                others = [e for j, e in enumerate(self.endpoints[:VEHICLES]) if j != i]
                argv += ["--listen", self.endpoints[i], "--connect", ",".join(others)]
            self._spawn(f"v{i}", argv)
        argv = [sys.executable, "-m", "collabtask", "console", *self.console_net]
        argv += ["--port", str(self.web_port), "--epoch", self.epoch, "--id", "console"]
        argv += self.auth.get("console", ["--insecure"])
        if self.geo is not None:
            argv += [f"--origin={self.geo[1]}"]
        if self.endpoints:
            argv += ["--listen", self.endpoints[VEHICLES]]
            argv += ["--connect", ",".join(self.endpoints[:VEHICLES])]
        self._spawn("console", argv)
        self.wait(
            lambda: all(f"[v{i}] INFO v{i}: ucav at" in self.log(f"v{i}") for i in range(VEHICLES)),
            20.0,
            "the vehicles to start",
        )
        self.wait(self._serving, 20.0, "the console to serve")

    def log(self, name: str) -> str:
        path = self.tmp / f"{name}.log"
        return path.read_text() if path.exists() else ""

    def _serving(self) -> bool:
        try:
            self.get("/api/state")
        except (OSError, urllib.error.URLError):
            return False
        return True

    def url(self, path: str) -> str:
        return f"http://127.0.0.1:{self.web_port}{path}"

    def get(self, path: str) -> Any:
        with urllib.request.urlopen(self.url(path), timeout=5) as r:
            return json.loads(r.read())

    def post(self, path: str, body: dict[str, Any]) -> tuple[int, Any]:
        req = urllib.request.Request(
            self.url(path),
            data=json.dumps(body).encode(),
            headers={"Content-Type": "application/json"},
            method="POST",
        )
        try:
            with urllib.request.urlopen(req, timeout=5) as r:
                return r.status, json.loads(r.read())
        except urllib.error.HTTPError as exc:
            return exc.code, json.loads(exc.read())

    def inject(self, body: dict[str, Any]) -> str:
        """Inject through the console once its network is open; the group id."""
        status, answer = self.post("/api/inject", body)
        opening = time.monotonic() + 30.0  # a loaded machine may take a while to open
        while status == 409 and time.monotonic() < opening:
            time.sleep(0.2)
            status, answer = self.post("/api/inject", body)
        assert status == 200, answer
        return str(answer["group"])

    def wait(self, pred: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not pred():
            for p in self.procs:
                if p.poll() is not None and p not in self.killed:
                    raise AssertionError(f"a process exited ({p.args}); logs:\n{self.tail()}")
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out waiting for {what}; logs:\n{self.tail()}")
            time.sleep(0.2)

    def tail(self) -> str:
        return "\n".join(f"--- {p.name}\n{p.read_text()[-2000:]}" for p in self.logs if p.exists())

    def stop(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in self.procs:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:  # pragma: no cover - a hung process
                p.kill()
                p.wait()


@pytest.fixture
def live_team(tmp_path: Path) -> Iterator[Callable[..., LiveTeam]]:
    teams: list[LiveTeam] = []

    def make(
        transport: str,
        telemetry: bool = True,
        auth: bool = False,
        geo: tuple[list[str], str] | None = None,
    ) -> LiveTeam:
        team = LiveTeam(tmp_path, transport, telemetry=telemetry, auth=auth, geo=geo)
        teams.append(team)
        return team

    yield make
    for team in teams:
        team.stop()


def _mission_through_the_console(team: LiveTeam) -> None:
    team.start()
    state = team.get("/api/state")
    assert state["clock"]["controllable"] is False  # live time: no pause, no speed
    status, body = team.post("/api/control", {"paused": True})
    assert status == 400 and "wall clock" in body["error"]

    inject = {"template": "three-phase", "x": 0.0, "y": 0.0}
    status, body = team.post("/api/inject", inject)
    opening = time.monotonic() + 30.0  # a loaded machine may take a while to open Zenoh
    while status == 409 and "not open yet" in body.get("error", "") and time.monotonic() < opening:
        time.sleep(0.2)
        status, body = team.post("/api/inject", inject)
    assert status == 200, body
    group = body["group"]
    assert group.startswith("console#")

    seen: set[str] = set()
    final: dict[str, Any] = {}

    def done() -> bool:
        nonlocal final
        frame = team.get("/api/state")
        seen.update(row["type"] for row in frame["timeline"])
        task = next((t for t in frame["tasks"] if t["group"] == group), None)
        if task is None or task["state"] != "done":
            return False
        final = frame
        return True

    team.wait(done, MISSION_TIMEOUT, f"task {group} done in the console")
    task = next(t for t in final["tasks"] if t["group"] == group)
    parts = task["tasks"]
    assert [p["state"] for p in parts] == ["done", "done", "done"]
    assignees = [p["assignee"] for p in parts]
    assert len(set(assignees)) == 3 and set(assignees) <= {f"v{i}" for i in range(VEHICLES)}
    # The whole negotiation is on the timeline, directed bids and awards included.
    assert {"TaskOffer", "Solicitation", "Bid", "Award", "Status", "Complete"} <= seen, seen
    drawn = {v["id"]: v for v in final["vehicles"]}
    if team.telemetry:
        # Every vehicle is drawn where its telemetry says: the static executor keeps
        # each at its start pose, and telemetry is no timeline row.
        poses = positions(VEHICLES, (0.0, 0.0), 1000.0)
        assert sorted(drawn) == [f"v{i}" for i in range(VEHICLES)]
        for i, (x, y, h) in enumerate(poses):
            v = drawn[f"v{i}"]
            assert v["kind"] == "ucav" and v["alive"] and not v["modelled"]
            assert abs(v["x"] - x) <= 0.1 and abs(v["y"] - y) <= 0.1
            assert abs((v["heading"] - h + 180) % 360 - 180) <= 0.1
            # Its telemetry says how many datagrams its node accepted (and refused).
            assert v["accepted"] > 0 and isinstance(v["refused"], int), v
        assert "Telemetry" not in seen
    else:
        # No telemetry: the assignees are drawn at the targets they performed (what
        # their reports imply).
        for p in parts:
            v = drawn[p["assignee"]]
            assert v["alive"] and v["modelled"] and v["kind"] == "unknown"
            assert [v["x"], v["y"]] in [list(pt) for pt in v["trail"]]


@pytest.mark.slow
def test_console_over_udp_sees_a_live_team_assign_and_complete_an_injected_task(
    live_team: Callable[..., LiveTeam],
) -> None:
    # Authenticated, as the commands are by default: the console signs and checks too.
    _mission_through_the_console(live_team("udp", auth=True))


@pytest.mark.slow
def test_console_over_zenoh_sees_a_live_team_assign_and_complete_an_injected_task(
    live_team: Callable[..., LiveTeam],
) -> None:
    pytest.importorskip("zenoh")
    _mission_through_the_console(live_team("zenoh", telemetry=False))


def test_live_binding_refuses_commands_before_its_network_is_open() -> None:
    b = open_live_binding("udp", console_id="console", port=random.randint(20000, 60000))
    assert b.controllable is False and b.paused is False and b.speed == 1.0
    with pytest.raises(ConsoleError, match="not open yet"):
        b.inject(TaskRequest("three-phase", (0.0, 0.0), {}))
    with pytest.raises(ConsoleError, match="wall clock"):
        b.control(speed=2.0)
    b.control(paused=False)  # asking for what a live team already does is fine


@pytest.mark.parametrize(
    ("transport", "options", "message"),
    [
        ("udp", {"port": "http"}, "--udp-port: expected an integer"),
        ("udp", {"port": 70000}, "--udp-port: expected 1..65535"),
        ("udp", {"group": "10.0.0.1"}, "multicast"),
        ("udp", {"epoch": "yesterday"}, "--epoch"),
        ("zenoh", {"team": "a/b"}, "team"),
        ("zenoh", {"zenoh_mode": "client"}, "client mode needs --connect"),
        ("pigeon", {}, "unknown transport"),
    ],
)
def test_bad_live_options_raise_a_console_error_naming_them(
    transport: str, options: dict[str, Any], message: str
) -> None:
    with pytest.raises(ConsoleError, match=message):
        open_live_binding(transport, console_id="console", **options)


def test_live_binding_hears_its_own_inject_once_and_cannot_draw_silent_vehicles() -> None:
    port = random.randint(20000, 60000)
    group_addr = f"239.255.{random.randint(1, 254)}.11"

    async def scenario() -> tuple[list[Traffic], int, str]:
        b = open_live_binding("udp", console_id="console", group=group_addr, port=port)
        runner = asyncio.create_task(b.run())
        while not b.running:
            await asyncio.sleep(0.01)
        gid = b.inject(TaskRequest("three-phase", (100.0, 0.0), {}))
        await asyncio.sleep(0.3)  # the multicast loop brings our own offer back
        traffic, _ = b.drain()
        vehicles = len(b.vehicles())
        runner.cancel()
        with pytest.raises(asyncio.CancelledError):
            await runner
        return traffic, vehicles, gid

    traffic, vehicles, gid = asyncio.run(scenario())
    assert traffic and {t.kind for t in traffic} == {"TaskOffer"}
    assert {t.sender for t in traffic} == {"console"}
    # Recorded as sent and heard again through the multicast loop: once per envelope.
    envelopes = [(e.sender, e.seq) for e in (decode(t.data) for t in traffic)]
    assert len(set(envelopes)) == len(envelopes)
    assert gid.startswith("console#")
    assert vehicles == 0  # nobody reported anything: no position is implied


@pytest.mark.slow
def test_console_over_udp_shows_the_reoffer_when_an_assignee_is_killed(
    live_team: Callable[..., LiveTeam],
    browser: Any,  # noqa: F811  (the fixture imported above)
) -> None:
    team = live_team("udp")
    team.start()
    group = team.inject({"template": "three-phase", "x": 0.0, "y": 0.0, "request_id": "kill-test"})
    parts: list[dict[str, Any]] = []

    def assigned() -> bool:
        nonlocal parts
        task = next((t for t in team.get("/api/state")["tasks"] if t["group"] == group), None)
        parts = task["tasks"] if task else []
        return bool(parts) and all(p["state"] == "assigned" for p in parts)

    team.wait(assigned, MISSION_TIMEOUT, f"every part of {group} assigned")
    last = max(parts, key=lambda p: p["time"])  # the part flown last: time to re-offer it
    victim = last["assignee"]
    proc = team.procs[int(victim[1:])]
    team.killed.append(proc)
    proc.send_signal(signal.SIGKILL)
    alerts: list[dict[str, Any]] = []

    def reoffered() -> bool:
        nonlocal alerts
        alerts = team.get("/api/state")["alerts"]
        return any(a["kind"] == "reoffer" and a["group"] == group for a in alerts)

    team.wait(reoffered, MISSION_TIMEOUT, f"a re-offer of {group} after {victim} was killed")
    reoffer = next(a for a in alerts if a["kind"] == "reoffer" and a["group"] == group)
    assert reoffer["mission"].startswith("three-phase #") and reoffer["role"] in (
        "verify",
        "act",
        "assess",
    )
    # Where the re-award relaxed a constraint, the relaxed alert says so.
    frame = team.get("/api/state")
    task = next(t for t in frame["tasks"] if t["group"] == group)
    if any(p["relaxed"] for p in task["tasks"]):
        assert any(a["kind"] == "relaxed" and a["group"] == group for a in frame["alerts"])
    # The page shows it too.
    page = browser.new_page(viewport={"width": 1280, "height": 720})
    page.goto(team.url("/"))
    page.wait_for_selector("#conn.up")
    page.wait_for_selector(f".alert[data-kind='reoffer'][data-group='{group}']")
    if any(p["relaxed"] for p in task["tasks"]):
        page.wait_for_selector(f".alert[data-kind='relaxed'][data-group='{group}']")
    page.close()


@pytest.mark.slow
def test_a_geographic_team_with_an_origin_each_flies_a_target_given_in_latitude_and_longitude(
    live_team: Callable[..., LiveTeam],
    browser: Any,  # noqa: F811  (the fixture imported above)
) -> None:
    """Four vehicles placed in WGS84, each declaring another origin, and a console with
    a fifth: the console injects a target by latitude/longitude, every part is flown
    there, and the console draws each vehicle and the target where they are on the
    Earth (docs/geography.md: the wire carries WGS84 for a geographic team)."""
    from collabtask.geo import GeoPoint

    target = GeoPoint(46.0100, 7.0100, 0.0)
    starts = [(46.0190, 7.0100), (46.0100, 7.0230), (46.0010, 7.0100), (46.0100, 6.9970)]
    origins = ["46,7", "46.02,7.02", "45.99,7.0", "46.01,6.99"]
    geo = (
        [f"geo:{lat},{lon} {o}" for (lat, lon), o in zip(starts, origins, strict=True)],
        "46.005,7.005",
    )
    team = live_team("udp", geo=geo)
    team.start()
    group = team.inject({"template": "three-phase", "lat": target.lat, "lon": target.lon})
    final: dict[str, Any] = {}

    def done() -> bool:
        nonlocal final
        frame = team.get("/api/state")
        task = next((t for t in frame["tasks"] if t["group"] == group), None)
        if task is None or task["state"] != "done":
            return False
        final = frame
        return True

    team.wait(done, MISSION_TIMEOUT, f"task {group} done in the console")
    origin = team.get("/api/config")["origin"]
    assert origin["declared"] is True and (origin["lat"], origin["lon"]) == (46.005, 7.005)
    task = next(t for t in final["tasks"] if t["group"] == group)
    assert abs(task["lat"] - target.lat) < 1e-6 and abs(task["lon"] - target.lon) < 1e-6
    assert len({p["assignee"] for p in task["tasks"]}) == 3
    # Each vehicle is drawn where it said it is, though each counts metres from its own
    # origin and the console from a fifth: telemetry travels as WGS84.
    drawn = {v["id"]: v for v in final["vehicles"]}
    for i, (lat, lon) in enumerate(starts):
        v = drawn[f"v{i}"]
        assert abs(v["lat"] - lat) < 1e-6 and abs(v["lon"] - lon) < 1e-6, v
    # Every part was performed, at the target: the console's parts sit on it.
    for p in task["tasks"]:
        assert f"performed {group}/" in team.log(p["assignee"])
        assert abs(p["lat"] - target.lat) < 1e-6 and abs(p["lon"] - target.lon) < 1e-6
    page = browser.new_page(viewport={"width": 1280, "height": 720})
    page.goto(team.url("/"))
    page.wait_for_selector("#conn.up")
    page.wait_for_selector(f"[data-group='{group}']")
    page.close()
