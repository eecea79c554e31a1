"""A live team with a ``collabtask ros2`` bridge, for tests/test_ros2*.py.

Vehicles are ``collabtask node`` processes (static executor: each performs at
its awarded time, telemetry every second) on UDP multicast pinned to
127.0.0.1 with a random group and port; the bridge is a ``collabtask ros2``
process on the same team and on ROS 2 domain :data:`DOMAIN` with discovery on
localhost only.  The test process itself reads and writes the graph through
Cyclone DDS (:class:`GraphClient`), with the bridge's own message types.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from collabtask.geo import GeoPoint
from collabtask.net import positions

ROOT = Path(__file__).resolve().parents[1]

DOMAIN = 73
"""The tests' fixed ROS 2 domain id (no other test on this machine uses it)."""

ORIGIN = GeoPoint(45.5, 7.25, 300.0)
"""The team's declared origin."""

VEHICLES = 3
FAST = [
    "--time-horizon", "40", "--time-step", "1",
    "--t-status", "1", "--t-peer", "3", "--t-challenge", "0.5",
]  # fmt: skip
"""Short grid and timers (the net tests'); shared by the bridge so its dry runs price alike."""


def ros_env() -> dict[str, str]:
    """The environment of a ROS 2 process of the tests: fixed domain, localhost only."""
    env = dict(os.environ)
    env.update(
        ROS_DOMAIN_ID=str(DOMAIN),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        PYTHONPATH=str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", ""),
    )
    for name in (
        "CYCLONEDDS_URI",
        "ROS_STATIC_PEERS",
        "RMW_IMPLEMENTATION",
        "FASTDDS_DEFAULT_PROFILES_FILE",
    ):
        env.pop(name, None)  # stock settings: nothing from the developer's shell
    return env


class Ros2Team:
    """Vehicle processes and one bridge, all stopped by :meth:`stop`."""

    def __init__(self, tmp: Path, *, extra: list[str] | None = None, auth: bool = False) -> None:
        self.tmp = tmp
        self.extra = extra or []
        self.auth: dict[str, list[str]] = {}
        """Per member: ``--identity``/``--roster`` options (empty: ``--insecure``)."""
        if auth:
            from collabtask.net.team_cli import make_keys

            members = [*(f"v{i}" for i in range(VEHICLES)), "ros2"]
            roster = make_keys(tmp / "keys", members, "ros2test")
            self.auth = {
                m: ["--identity", str(tmp / "keys" / f"{m}.key"), "--roster", str(roster)]
                for m in members
            }
        self.epoch = repr(time.time())
        group = f"239.255.{random.randint(1, 254)}.17"
        port = str(random.randint(20000, 60000))
        self.net = ["--transport", "udp", "--group", group, "--port", port]
        self.group, self.port = group, int(port)
        self.procs: list[subprocess.Popen[bytes]] = []
        self.logs: list[Path] = []
        self.poses = positions(VEHICLES, (0.0, 0.0), 300.0)

    def spawn(self, name: str, argv: list[str]) -> subprocess.Popen[bytes]:
        log = self.tmp / f"{name}.log"
        self.logs.append(log)
        with log.open("wb") as f:
            p = subprocess.Popen(argv, stderr=f, stdout=f, env=ros_env())
        self.procs.append(p)
        return p

    def start(self) -> None:
        common = [
            "--epoch",
            self.epoch,
            *self.net,
            *FAST,
            f"--origin={ORIGIN.lat},{ORIGIN.lon},{ORIGIN.alt}",
        ]
        for i, (x, y, h) in enumerate(self.poses):
            argv = [sys.executable, "-m", "collabtask", "node", "--id", f"v{i}"]
            argv += ["--kind", "ucav", f"--at={x},{y},{h}", "--telemetry", "1"]
            argv += ["--executor", "static"]
            argv += [*common, "--seed", str(i), *self.auth.get(f"v{i}", ["--insecure"])]
            self.spawn(f"v{i}", argv)
        # With keys, the bridge's id is its identity file's (no --id).
        who = self.auth.get("ros2", ["--id", "ros2", "--insecure"])
        argv = [sys.executable, "-m", "collabtask", "ros2", *common, *who]
        argv += ["--ros-domain-id", str(DOMAIN), "--ros-discovery", "localhost"]
        argv += ["--state-period", "0.5", *self.extra]
        self.spawn("ros2", argv)
        self.wait(lambda: "on the team as ros2" in self.log("ros2"), 30.0, "the bridge to join")

    def log(self, name: str) -> str:
        path = self.tmp / f"{name}.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def wait(self, pred: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not pred():
            for p in self.procs:
                if p.poll() is not None and "_ros2_probe" not in " ".join(map(str, p.args)):
                    raise AssertionError(f"a process exited ({p.args}); logs:\n{self.tail()}")
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out waiting for {what}; logs:\n{self.tail()}")
            time.sleep(0.1)

    def tail(self) -> str:
        return "\n".join(
            f"--- {p.name}\n{p.read_text(errors='replace')[-2500:]}"
            for p in self.logs
            if p.exists()
        )

    def stop(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in self.procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:  # pragma: no cover - a hung process
                p.kill()
                p.wait()


class GraphClient:
    """The test process's own view of the graph: Cyclone DDS with the bridge's types."""

    def __init__(self) -> None:
        from collabtask.ros2 import Graph, GraphConfig

        self.graph = Graph(GraphConfig(DOMAIN, "localhost"))
        self._readers: dict[str, Any] = {}
        self._writers: dict[str, Any] = {}

    def reader(self, topic: str, data_type: type[Any], qos: Any = None) -> Any:
        if topic not in self._readers:
            args = (topic, data_type) if qos is None else (topic, data_type, qos)
            self._readers[topic] = self.graph.reader(*args)
        return self._readers[topic]

    def writer(self, topic: str, data_type: type[Any]) -> Any:
        if topic not in self._writers:
            self._writers[topic] = self.graph.writer(topic, data_type)
        return self._writers[topic]

    def matched(self, topic: str) -> bool:
        """Whether a writer of ours on ``topic`` has a matched reader (the bridge's)."""
        w = self._writers[topic]
        return len(w.get_matched_subscriptions()) > 0

    def latest(self, reader: Any) -> Any:
        samples = reader.take(64)
        return samples[-1] if samples else None
