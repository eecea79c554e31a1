"""Telemetry: vehicles tell consoles where they are (not part of the paper's protocol).

The node broadcasts the executor's fixes at most every ``t_telemetry``; peers
turn them into ``VehicleSeen`` events; the live console draws vehicles from
them and shows a vehicle lost when its telemetry stops.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import msgspec
import pytest

from _harness import Net
from collabtask.console import open_live_binding
from collabtask.execution import BodyReport, FlightExecutor, StaticExecutor, Vehicle
from collabtask.protocol import (
    PROTOCOL_VERSION,
    Envelope,
    NodeConfig,
    Telemetry,
    VehicleFix,
    VehicleSeen,
    WireError,
    datagram_tally,
    decode,
    encode,
)
from collabtask.protocol._wire import MAX_TALLY, REFUSAL_LENGTH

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

    def report(self, report: BodyReport) -> None:
        pass


def test_a_flying_executor_reports_where_it_has_flown_and_the_fuel_it_burnt() -> None:
    host = _Host()
    executor = FlightExecutor(Vehicle(id="f1", kind="ucav", at=(0.0, 0.0, 90.0)), host)
    fix: Callable[[], VehicleFix] = executor.fix
    first = fix()
    assert (first.x, first.y, first.heading) == (0.0, 0.0, 90.0)
    assert first.speed > 0  # a fixed wing starts en route
    host.now = 10.0
    later = fix()
    assert later.y == pytest.approx(first.speed * 10.0, rel=1e-6)  # held its course north
    assert later.capacity is not None and later.fuel is not None
    assert first.fuel is not None and later.fuel < first.fuel <= later.capacity


def test_a_static_executor_reports_its_start_pose() -> None:
    host = _Host()
    executor = StaticExecutor(Vehicle(id="s1", kind="simple", at=(5.0, 6.0, 7.0)), host)
    assert executor.fix() == VehicleFix("simple", 5.0, 6.0, 7.0)
    host.now = 30.0
    assert executor.fix() == VehicleFix("simple", 5.0, 6.0, 7.0)


def _live() -> Any:
    return open_live_binding("udp", console_id="console", port=40000)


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


# ---- the datagram tally: what a vehicle's node accepted and refused, for consoles


def test_the_tally_counts_received_as_accepted_and_drops_and_rejects_as_refused() -> None:
    stats = {
        "recv.Bid": 4,
        "recv.Status": 3,
        "sent.Telemetry": 9,
        "ignored.not_for_me": 50,  # someone else's: neither
        "ignored.own_broadcast": 7,
        "drop.malformed": 2,
        "reject.unsigned": 2,  # a tie: broken by name
        "reject.stale": 1,
        "drop.invalid": 0,
    }
    assert datagram_tally(stats) == (7, 5, "drop.malformed")
    assert datagram_tally({"reject.unsigned": 3, "drop.malformed": 2}) == (0, 5, "reject.unsigned")
    assert datagram_tally({}) == (0, 0, "")
    # Bounded: a count saturates, a reason is cut to what the wire carries.
    assert datagram_tally({"recv.Bid": 2**40, f"drop.{'x' * 40}": 1}) == (
        MAX_TALLY,
        1,
        f"drop.{'x' * 40}"[:REFUSAL_LENGTH],
    )


def test_telemetry_carries_the_senders_tally_to_the_console() -> None:
    net = _pair(NodeConfig(t_telemetry=1.0))
    v1 = net.nodes["v1"]
    v1.receive(b"\xc1 not msgpack", 0.0)  # drop.malformed
    v1.receive(b"\xc1 again", 0.0)
    v1.receive(encode(Envelope(PROTOCOL_VERSION, "op", 1, 0.0, Telemetry("ucav", 0, 0, 0))), 0.0)
    net.call("v1", lambda n, now: n.report(FIX, now))
    net.run_until(0.5)
    (ev,) = [ev for nid, ev in _seen(net) if ev.vehicle == "v1"]
    assert (ev.accepted, ev.refused, ev.refusal) == (1, 2, "drop.malformed")
    assert (ev.accepted, ev.refused, ev.refusal) == datagram_tally(v1.stats)


def test_telemetry_with_its_tally_at_its_largest_stays_under_110_bytes() -> None:
    net = _pair(NodeConfig(t_telemetry=1.0))
    v1 = net.nodes["v1"]
    reason = "drop." + "x" * 40
    v1.stats["recv.Status"] = v1.stats[reason] = 2**40
    net.call("v1", lambda n, now: n.report(FIX, now))
    net.run_until(0.5)
    (sent,) = [s for s in net.sent if s.kind == "Telemetry"]
    assert (sent.body.accepted, sent.body.refused, sent.body.refusal) == (
        MAX_TALLY,
        MAX_TALLY,
        reason[:REFUSAL_LENGTH],
    )
    assert sent.size < 110, sent.size
    env = Envelope(PROTOCOL_VERSION, "v1", 1, 0.0, Telemetry("ucav", 0, 0, 0, refusal="r" * 23))
    with pytest.raises(WireError, match=r"length <= 22 - at `\$\[4\]\[11\]`"):
        decode(encode(env))


class _OlderTelemetry(msgspec.Struct, tag=14, array_like=True, frozen=True):
    """Telemetry as nodes sent it before the tally (the same tag, eight fields)."""

    kind: str
    x: float
    y: float
    heading: float
    speed: float = 0
    fuel: float | None = None
    capacity: float | None = None
    tasks: int = 0


class _OlderEnvelope(msgspec.Struct, array_like=True, frozen=True):
    version: int
    sender: str
    seq: int
    sent_at: float
    body: _OlderTelemetry
    dest: str = ""
    auth: bytes = b""


def test_telemetry_without_the_tally_still_decodes_and_an_older_node_reads_the_new() -> None:
    old = _OlderEnvelope(PROTOCOL_VERSION, "v1", 3, 4.0, _OlderTelemetry("ucav", 1, 2, 3, 4))
    env = decode(msgspec.msgpack.encode(old))
    assert isinstance(env.body, Telemetry)
    assert env.body == Telemetry("ucav", 1, 2, 3, 4)  # accepted 0, refused 0, refusal ""
    new = Envelope(
        PROTOCOL_VERSION,
        "v1",
        3,
        4.0,
        Telemetry("ucav", 1, 2, 3, 4, None, None, 1, 9, 2, "reject.unsigned"),
    )
    back = msgspec.msgpack.decode(encode(new), type=_OlderEnvelope)
    assert back.body == _OlderTelemetry("ucav", 1, 2, 3, 4, None, None, 1)


def test_the_live_console_shows_each_vehicles_tally_from_its_telemetry() -> None:
    from collabtask.console import World

    b = _live()
    now = b.clock.now()
    b._event(
        VehicleSeen("v9", "uav", 0.0, 0.0, 0.0, 50.0, None, None, 0, now, 120, 7, "reject.unsigned")
    )
    b._event(VehicleSeen("v8", "uav", 9.0, 0.0, 0.0, 50.0, None, None, 0, now))  # an older node
    views = {v.id: v for v in b.vehicles()}
    assert (views["v9"].accepted, views["v9"].refused, views["v9"].refusal) == (
        120,
        7,
        "reject.unsigned",
    )
    assert (views["v8"].accepted, views["v8"].refused, views["v8"].refusal) == (0, 0, "")
    frame = World("console").snapshot(now=now, vehicles=b.vehicles())
    shown = {v["id"]: v for v in frame["vehicles"]}
    assert {k: shown["v9"][k] for k in ("accepted", "refused", "refusal")} == {
        "accepted": 120,
        "refused": 7,
        "refusal": "reject.unsigned",
    }


def test_a_vehicle_drawn_from_reports_alone_has_no_tally() -> None:
    from collabtask.console import VehicleView, World

    view = VehicleView("v1", "unknown", 0.0, 0.0, 0.0, None, None, True, (), "", True)
    (shown,) = World("console").snapshot(now=0.0, vehicles=[view])["vehicles"]
    assert (shown["accepted"], shown["refused"], shown["refusal"]) == (None, None, "")
