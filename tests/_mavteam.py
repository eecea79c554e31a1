"""A team of ``collabtask node --executor mavlink`` processes flying JSBSim aircraft.

One :mod:`_mavsim` process serves every aircraft (each on its own UDP port,
pushed to the node listening there); each node is its own process on UDP
multicast pinned to loopback.  What was performed is read from the nodes'
journals; what each aircraft crossed, when and on what heading, from the
line the MAVLink body logs for each crossing.
"""

from __future__ import annotations

import os
import random
import re
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).parent
ORIGIN = "47.0,8.0,400"
STARTS = [
    (1500.0, 0.0, 270.0),
    (-750.0, 1300.0, 150.0),
    (-750.0, -1300.0, 30.0),
    (0.0, 1800.0, 180.0),
    (0.0, -1800.0, 0.0),
]
"""Local start (x, y, true bearing) of each aircraft: about 1.5 km from the target."""
GRID = [
    "--time-horizon", "150", "--time-step", "2", "--heading-step", "30",
    "--t-status", "1", "--t-peer", "3", "--t-challenge", "0.5",
]  # fmt: skip
MAV = [
    "--kind", "fixed-wing", "--executor", "mavlink", "--origin", ORIGIN,
    "--mav-turn-radius", "150",
]  # fmt: skip
"""The c172x turns on ~130 m at 45 degrees of bank: the approach assumes a little wider.
Its speeds (range, cruise, lag) the body reads from the autopilot's parameters."""

CROSSED = re.compile(
    r"\[(?P<v>v\d+)\] INFO (?P=v): mavlink: crossed (?P<task>\S+) at t=(?P<t>[-\d.]+) "
    r"\(assigned (?P<at>[-\d.]+), [^)]*\) at \((?P<x>[-\d]+), (?P<y>[-\d]+)\), (?P<off>[\d.]+) m "
    r"off, heading (?P<h>\d+) \(assigned (?P<ah>\d+)\)"
)


def _free_udp_ports(n: int) -> list[int]:
    """``n`` loopback UDP ports nothing is bound to now (the system picks them)."""
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(n)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [int(s.getsockname()[1]) for s in socks]
    finally:
        for s in socks:
            s.close()


@dataclass(frozen=True)
class Crossing:
    vehicle: str
    task: str
    time: float
    assigned: float
    heading: float
    assigned_heading: float
    off: float

    @property
    def time_error(self) -> float:
        return self.time - self.assigned

    @property
    def heading_error(self) -> float:
        return abs((self.heading - self.assigned_heading + 180.0) % 360.0 - 180.0)


class MavTeam:
    """``size`` aircraft under their nodes, and the simulator's hooks."""

    def __init__(
        self,
        tmp: Path,
        size: int,
        *,
        ignore_speed: tuple[int, ...] = (),
        old_params: tuple[int, ...] = (),
    ) -> None:
        self.tmp = tmp
        self.size = size
        self.epoch = repr(time.time())
        self.ports = _free_udp_ports(size)
        self.net = ["--transport", "udp", "--group", f"239.255.{random.randint(1, 254)}.11"]
        self.net += ["--port", str(random.randint(20000, 29999)), "--interface", "127.0.0.1"]
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.logs: dict[str, Path] = {}
        starts = ";".join(f"{x},{y},{b}" for x, y, b in STARTS[:size])
        argv = [sys.executable, str(HERE / "_mavsim.py"), "--origin", ORIGIN]
        argv += ["--ports", ",".join(map(str, self.ports)), "--starts", starts]
        argv += ["--ignore-speed", ",".join(map(str, ignore_speed)), "--duration", "400"]
        argv += ["--old-params", ",".join(map(str, old_params))]
        argv += ["--track", str(tmp / "track.csv")]
        self.logs["sim"] = tmp / "sim.log"
        with self.logs["sim"].open("wb") as f:
            self.sim = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=f, stderr=f, cwd=tmp)

    def journal(self, i: int) -> Path:
        return self.tmp / f"v{i}.db"

    def start(self) -> None:
        for i in range(self.size):
            argv = [sys.executable, "-m", "collabtask", "node", "--id", f"v{i}", *MAV]
            argv += ["--mavlink", f"udpin:127.0.0.1:{self.ports[i]}", "--at", "0,0,0"]
            argv += ["--journal", str(self.journal(i)), "--epoch", self.epoch, *self.net]
            argv += [*GRID, "--insecure", "--seed", str(i), "--telemetry", "0"]
            if os.environ.get("COLLABTASK_MAV_DEBUG"):
                argv += ["-vv"]
            log = self.tmp / f"v{i}.log"
            self.logs[f"v{i}"] = log
            with log.open("wb") as f:
                self.procs[f"v{i}"] = subprocess.Popen(argv, stderr=f, stdout=subprocess.DEVNULL)
        self.wait(
            lambda: all("mavlink: link up" in self.log(f"v{i}") for i in range(self.size)),
            30.0,
            "every node to hear its autopilot",
        )
        time.sleep(2.0)  # streams flowing: every node has a position to bid from

    def hook(self, line: str) -> None:
        """One of the simulator's test hooks (``cut 1``, ``mode 2 LOITER``, ...)."""
        assert self.sim.stdin is not None
        self.sim.stdin.write((line + "\n").encode())
        self.sim.stdin.flush()

    def inject(self) -> str:
        argv = [sys.executable, "-m", "collabtask", "inject", "three-phase", "--at=0,0"]
        argv += ["--origin", ORIGIN]  # the team declares it: targets travel as WGS84
        argv += [*self.net, "--epoch", self.epoch, "--timeout", "20", "--insecure"]
        res = subprocess.run(argv, capture_output=True, text=True, timeout=60)
        assert res.returncode == 0, res.stderr
        return res.stdout.strip()

    def log(self, member: str) -> str:
        path = self.logs.get(member)
        return path.read_text(errors="replace") if path and path.exists() else ""

    def tail(self) -> str:
        return "\n".join(f"--- {m}\n{self.log(m)[-4000:]}" for m in self.logs)

    def executed(self) -> dict[str, list[str]]:
        """Task id -> vehicles whose journal says they performed it."""
        out: dict[str, list[str]] = {}
        for i in range(self.size):
            path = self.journal(i)
            if not path.exists():
                continue
            try:
                db = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=2.0)
                try:
                    rows = list(db.execute("SELECT task_id FROM executed"))
                finally:
                    db.close()
            except sqlite3.OperationalError:
                continue
            for (task,) in rows:
                out.setdefault(str(task), []).append(f"v{i}")
        return out

    def assigned(self, task: str) -> str | None:
        """The vehicle whose log shows the latest award of ``task``."""
        best: tuple[str, str] | None = None
        for i in range(self.size):
            for line in self.log(f"v{i}").splitlines():
                if f"v{i}: assigned {task} " in line:
                    stamp = line.split()[0]
                    if best is None or stamp > best[0]:
                        best = (stamp, f"v{i}")
        return None if best is None else best[1]

    def crossings(self) -> list[Crossing]:
        out = []
        for i in range(self.size):
            for m in CROSSED.finditer(self.log(f"v{i}")):
                nums = [float(m[k]) for k in ("t", "at", "h", "ah", "off")]
                out.append(Crossing(m["v"], m["task"], *nums))
        return out

    def wait(self, pred: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not pred():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out waiting for {what}; logs:\n{self.tail()}")
            if self.sim.poll() is not None:
                raise AssertionError(f"the simulator exited; logs:\n{self.tail()}")
            time.sleep(0.25)

    def stop(self) -> None:
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in self.procs.values():
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:  # pragma: no cover - diagnosed by the caller
                p.kill()
                p.wait()
        if self.sim.poll() is None:
            try:
                self.hook("quit")
                self.sim.wait(timeout=10)
            except (OSError, subprocess.TimeoutExpired):  # pragma: no cover
                self.sim.kill()
                self.sim.wait()
        if self.sim.stdin is not None and not self.sim.stdin.closed:
            self.sim.stdin.close()
