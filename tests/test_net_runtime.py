"""Runtime pieces in process: the mission clock, transport configs, real loopback transports."""

from __future__ import annotations

import asyncio
import random
import socket
import time

import pytest

from collabtask.net import (
    MemoryBus,
    MissionClock,
    TransportError,
    UdpConfig,
    UdpMulticast,
    ZenohConfig,
    ZenohTransport,
    endpoints,
)


def test_mission_time_counts_from_the_epoch_and_maps_to_loop_time() -> None:
    clock = MissionClock(time.time() - 100.0)
    assert 99.0 < clock.now() < 200.0
    # loop_time is the monotonic instant of a mission time: a fixed offset.
    assert clock.loop_time(clock.now()) == pytest.approx(time.monotonic(), abs=0.5)
    assert clock.loop_time(150.0) - clock.loop_time(140.0) == pytest.approx(10.0)


def test_a_clock_without_epoch_starts_at_zero() -> None:
    clock = MissionClock()
    assert 0.0 <= clock.now() < 1.0
    assert clock.epoch == pytest.approx(time.time(), abs=1.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"group": "10.1.2.3"}, "not a multicast address"),
        ({"group": "nonsense"}, "not an IPv4 address"),
        ({"interface": "eth0"}, "not an IPv4 address"),
        ({"port": 70000}, "outside 1..65535"),
        ({"ttl": 300}, "outside 0..255"),
    ],
)
def test_bad_udp_settings_name_what_is_wrong(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(TransportError, match=message):
        UdpConfig(**kwargs)  # type: ignore[arg-type]


def test_zenoh_keys_are_per_team_and_per_addressee() -> None:
    c = ZenohConfig(team="blue")
    assert c.key(None) == "collabtask/blue/all"
    assert c.key("v3") == "collabtask/blue/to/v3"
    with pytest.raises(TransportError, match="team 'a/b'"):
        ZenohConfig(team="a/b")
    with pytest.raises(TransportError, match="client mode needs --connect"):
        ZenohConfig(mode="client")
    with pytest.raises(TransportError, match=r"not like tcp/127\.0\.0\.1:7447"):
        ZenohConfig(listen=("127.0.0.1:7447",))
    with pytest.raises(TransportError, match="node id 'x#1'"):
        ZenohTransport("x#1")


def test_endpoint_options_may_repeat_and_hold_commas() -> None:
    assert endpoints(["tcp/a:1,tcp/b:2", " tcp/c:3 "]) == ("tcp/a:1", "tcp/b:2", "tcp/c:3")
    assert endpoints(None) == ()


async def _collect(got: list[bytes], n: int) -> None:
    while len(got) < n:
        await asyncio.sleep(0.01)


def test_udp_multicast_on_loopback_reaches_every_member_and_the_sender() -> None:
    async def scenario() -> None:
        cfg = UdpConfig(
            group=f"239.255.{random.randint(1, 254)}.9", port=random.randint(20000, 60000)
        )
        a, b = UdpMulticast(cfg), UdpMulticast(cfg)
        got_a: list[bytes] = []
        got_b: list[bytes] = []
        await a.start(got_a.append)
        await b.start(got_b.append)
        a.send(b"hello", None)
        a.send(b"for b", "b")  # multicast ignores the addressee: nodes filter
        await asyncio.wait_for(asyncio.gather(_collect(got_a, 2), _collect(got_b, 2)), 5.0)
        assert got_b == [b"hello", b"for b"]
        assert got_a == got_b  # loop on: the sender hears itself (its node drops it)
        await a.close()
        await b.close()

    asyncio.run(scenario())


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_zenoh_delivers_broadcasts_to_all_and_directed_messages_to_their_addressee() -> None:
    pytest.importorskip("zenoh")

    async def scenario() -> None:
        ports = [_free_port() for _ in range(3)]
        eps = [f"tcp/127.0.0.1:{p}" for p in ports]
        team = f"unit{ports[0]}"
        names = ["a", "b", "c"]
        ts = [
            ZenohTransport(
                n,
                ZenohConfig(
                    team=team, listen=(eps[i],), connect=tuple(e for e in eps if e != eps[i])
                ),
            )
            for i, n in enumerate(names)
        ]
        got: dict[str, list[bytes]] = {n: [] for n in names}
        for n, t in zip(names, ts, strict=True):
            await t.start(got[n].append)
        await asyncio.sleep(0.5)  # sessions link up
        ts[0].send(b"all", None)
        ts[0].send(b"to-b", "b")
        await asyncio.wait_for(_collect(got["b"], 2), 5.0)
        await asyncio.wait_for(_collect(got["c"], 1), 5.0)
        await asyncio.sleep(0.2)
        # Zenoh orders samples per key expression, not across the broadcast and the
        # directed key, and the protocol relies on no such order.
        assert sorted(got["b"]) == [b"all", b"to-b"]
        assert got["c"] == [b"all"]  # the directed message is not routed to c
        for t in ts:
            await t.close()

    asyncio.run(scenario())


def test_the_memory_bus_delivers_every_send_to_every_member() -> None:
    async def scenario() -> None:
        bus = MemoryBus()
        a, b = bus.attach(), bus.attach()
        got_a: list[bytes] = []
        got_b: list[bytes] = []
        await a.start(got_a.append)
        await b.start(got_b.append)
        b.send(b"x", None)
        await asyncio.sleep(0)
        assert got_a == got_b == [b"x"]
        await a.close()
        b.send(b"y", None)
        await asyncio.sleep(0)
        assert got_a == [b"x"] and got_b == [b"x", b"y"]

    asyncio.run(scenario())
