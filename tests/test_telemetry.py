"""Telemetry: vehicles tell consoles where they are (not part of the paper's protocol).

The node broadcasts the executor's fixes at most every ``t_telemetry``; peers
turn them into ``VehicleSeen`` events; the live console draws vehicles from
them and shows a vehicle lost when its telemetry stops.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import pytest

from _harness import Net
from collabtask.net import console_binding
from collabtask.net._node_cli import _fix_source
from collabtask.protocol import (
    PROTOCOL_VERSION,
    Envelope,
    NodeConfig,
    Telemetry,
    VehicleFix,
    VehicleSeen,
    encode,
)
from collabtask.sim import Vehicle
from collabtask.sim._flight import FlightExecutor

FIX = VehicleFix("ucav", 1234.56, -50.0, 370.0, 180.0, 812.3456, 1000.0)


def _pair(config: NodeConfig) -> Net:
    net = Net()
    net.vehicle("v1", 0.0, 0.0, 0.0, config=config)
    net.console("op", config=config)
    return net


def _seen(net: Net) -> list[tuple[str, VehicleSeen]]:
    return [(nid, ev) for _, nid, ev in net.events if isinstance(ev, VehicleSeen)]


def test_no_telemetry_is_sent_unless_the_node_has_a_period() -> None:
    net = _pair(NodeConfig())
    net.call("v1", lambda n, now: n.report(FIX, now))
    net.run_until(1.0)
    assert net.counts()["Telemetry"] == 0 and not _seen(net)


def test_fixes_are_broadcast_at_most_once_per_period_and_seen_by_peers() -> None:
    net = _pair(NodeConfig(t_telemetry=2.0))
    for t in (0.0, 0.5, 1.9, 2.0, 3.0, 4.5):
        net.run_until(t)
        net.call("v1", lambda n, now: n.report(FIX, now))
    net.run_until(5.0)
    sent = [s for s in net.sent if s.kind == "Telemetry"]
    assert [s.time for s in sent] == [0.0, 2.0, 4.5]
    assert max(s.size for s in sent) <= 80
    seen = _seen(net)
    assert [nid for nid, _ in seen] == ["op", "op", "op"]  # not the sender itself
    ev = seen[0][1]
    assert (ev.vehicle, ev.kind, ev.x, ev.y, ev.heading) == ("v1", "ucav", 1234.6, -50.0, 10.0)
    assert (ev.speed, ev.fuel, ev.capacity, ev.tasks) == (180.0, 812.346, 1000.0, 0)
    assert ev.time == pytest.approx(net.delay)


def test_telemetry_counts_the_tasks_a_vehicle_holds() -> None:
    net = _pair(NodeConfig(t_telemetry=1.0))
    net.inject("op", "verify", (3000.0, 0.0))
    net.run_until(3.0)
    net.call("v1", lambda n, now: n.report(FIX, now))
    net.run_until(3.1)
    assert _seen(net)[-1][1].tasks == 1


def test_a_non_finite_fix_is_refused_locally() -> None:
    net = _pair(NodeConfig(t_telemetry=1.0))
    with pytest.raises(ValueError, match="finite"):
        net.nodes["v1"].report(VehicleFix("ucav", math.nan, 0.0, 0.0), 0.0)


@pytest.mark.parametrize(
    ("body", "reason"),
    [
        (Telemetry("ucav", math.inf, 0, 0), "bad_telemetry"),
        (Telemetry("ucav", 0, 0, math.nan), "bad_telemetry"),
        (Telemetry("ucav", 0, 0, 0, -1), "bad_telemetry"),
        (Telemetry("ucav", 0, 0, 0, 1, -5), "bad_telemetry"),
        (Telemetry("ucav", 0, 0, 0, 1, 5, 0), "bad_telemetry"),
    ],
)
def test_nonsense_telemetry_from_the_network_is_dropped_and_counted(
    body: Telemetry, reason: str
) -> None:
    net = _pair(NodeConfig(t_telemetry=1.0))
    data = encode(Envelope(PROTOCOL_VERSION, "liar", 1, 0.0, body))
    net.nodes["op"].receive(data, 0.0)
    assert net.nodes["op"].stats[f"drop.{reason}"] == 1
    assert net.nodes["op"].stats["drop.semantic"] == 0
    assert not _seen(net) and net.nodes["op"].next_event() is None


class _Host:
    def __init__(self) -> None:
        self.now = 0.0
        self.vehicle_id = "f1"

    def call_at(self, when: float, fn: Callable[[float], None]) -> None:
        pass

    def perform(self, task_id: str, *, heading: float | None = None) -> None:
        pass

    def fail(self, task_id: str, reason: str) -> None:
        pass


def test_a_flying_executor_reports_where_it_has_flown_and_the_fuel_it_burnt() -> None:
    host = _Host()
    executor = FlightExecutor(Vehicle(id="f1", kind="ucav", at=(0.0, 0.0, 90.0)), host)
    fix: Callable[[], VehicleFix] = _fix_source(executor, "ucav", (0.0, 0.0, 90.0))
    first = fix()
    assert (first.x, first.y, first.heading) == (0.0, 0.0, 90.0)
    assert first.speed > 0  # a fixed wing starts en route
    host.now = 10.0
    later = fix()
    assert later.y == pytest.approx(first.speed * 10.0, rel=1e-6)  # held its course north
    assert later.capacity is not None and later.fuel is not None
    assert first.fuel is not None and later.fuel < first.fuel <= later.capacity


def test_a_static_executor_reports_its_start_pose() -> None:
    fix: Callable[[], VehicleFix] = _fix_source(object(), "simple", (5.0, 6.0, 7.0))
    assert fix() == VehicleFix("simple", 5.0, 6.0, 7.0)


def _live() -> Any:
    return console_binding("udp", node_id="console", port=40000)


def test_the_live_console_draws_a_vehicle_where_its_telemetry_says_until_it_goes_quiet() -> None:
    b = _live()
    now = b.clock.now()
    for k in range(5):
        t = now - 8.0 + 2.0 * k  # fixes every 2 s, the latest at now
        b._event(VehicleSeen("v9", "uav", 100.0 * k, 0.0, 0.0, 50.0, 20.0 - k, 40.0, 1, t))
    (v,) = b.vehicles()
    assert (v.id, v.kind, v.x, v.y, v.fuel, v.fuel_capacity) == (
        "v9",
        "uav",
        400.0,
        0.0,
        16.0,
        40.0,
    )
    assert v.alive and not v.modelled
    assert v.trail == tuple((100.0 * k, 0.0) for k in range(5))
    assert b.drain() == ([], [])  # positions are not events on the page's log
    # Quiet for more than three of its intervals: shown lost where it was last seen.
    b._fixes["v9"].latest = VehicleSeen("v9", "uav", 400.0, 0.0, 0.0, 50.0, 16.0, 40.0, 1, now - 7)
    (v,) = b.vehicles()
    assert not v.alive and (v.x, v.y) == (400.0, 0.0)
