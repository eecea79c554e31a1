"""``collabtask bench net``: injection-to-award latency and one node's throughput on loopback.

Latency.  Five ucav runtimes and one console run in this process, one event
loop, each with its **own real transport** (its own multicast sockets on
127.0.0.1, or its own zenoh session on ``tcp/127.0.0.1`` endpoints), default
protocol timing (``t_bid`` = 1 s collection window, the paper's 21 x 8 grid).
The console injects the three-phase task; the figure is the time from
``inject`` until the lead has received the accepting ``AwardAck`` of all
three parts (observed as each datagram reaches its addressee).  A fresh team
per run; median, min and max over ``--runs``.

Throughput.  Every datagram one vehicle received during the first UDP run is
recorded with its arrival time, then replayed into fresh nodes: the figure is
datagrams per second through ``Node.receive`` plus ``messages_to_send``
(decode, authenticate when a roster is given, handle, encode the answers).
It is measured twice: unauthenticated, and with Ed25519 signatures (a run
whose members all hold identities of one roster).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import random
import statistics
import sys
import time
from typing import TYPE_CHECKING, Any

from collabtask._output import table_console

if TYPE_CHECKING:
    from collabtask.protocol import Identity, Roster

__all__ = ["configure", "run"]


DEFAULT_TRANSPORTS = "udp,zenoh"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--runs", default="5", help="missions per transport (default 5)")
    parser.add_argument(
        "--transports",
        default=DEFAULT_TRANSPORTS,
        help="comma-separated: udp, zenoh (default both; zenoh is skipped if not installed)",
    )
    parser.add_argument(
        "--t-bid", default="1.0", help="the lead's bid collection window (s, default 1.0)"
    )


def _zenoh_installed() -> bool:
    try:
        import zenoh  # noqa: F401
    except ImportError:
        return False
    return True


def run(args: argparse.Namespace) -> int:
    from collabtask.net import UsageError, fail, parse_floats

    try:
        runs = int(parse_floats(args.runs, 1, "--runs", "N")[0])
        if runs < 1:
            raise UsageError(f"--runs: expected an integer >= 1, got {args.runs!r}")
        t_bid = parse_floats(args.t_bid, 1, "--t-bid", "SECONDS")[0]
        if not t_bid > 0:
            raise UsageError(f"--t-bid: expected seconds > 0, got {args.t_bid!r}")
        transports = [t.strip() for t in args.transports.split(",") if t.strip()]
        bad = [t for t in transports if t not in ("udp", "zenoh")]
        if bad or not transports:
            raise UsageError(f"--transports: expected udp and/or zenoh, got {args.transports!r}")
        skipped = {}
        if "zenoh" in transports and not _zenoh_installed():
            why = "eclipse-zenoh is not installed (pip install 'collabtask[zenoh]')"
            if args.transports != DEFAULT_TRANSPORTS:
                raise UsageError(f"--transports: zenoh: {why}")
            transports.remove("zenoh")  # the default asks for both: measure what is there
            skipped["zenoh"] = why
            print(f"collabtask bench net: zenoh skipped: {why}", file=sys.stderr)
    except UsageError as exc:
        return fail("collabtask bench net", exc)
    result = asyncio.run(_bench(runs, transports, t_bid))
    result["skipped"] = skipped
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        _table(result)
    return 0


def _table(result: dict[str, Any]) -> None:
    from rich.table import Table

    t = Table(
        title="injection -> last award acknowledged "
        f"(three-phase, 5 vehicles, loopback, t_bid {result['t_bid']:g} s)"
    )
    for col in ("transport", "runs", "median s", "min s", "max s"):
        t.add_column(col, justify="right")
    for name, r in result["latency"].items():
        t.add_row(name, str(r["runs"]), f"{r['median']:.3f}", f"{r['min']:.3f}", f"{r['max']:.3f}")
    u = Table(title="one node: receive + handle + encode, replayed mission traffic")
    for col in ("authentication / traffic", "datagrams", "datagrams/s", "us/datagram"):
        u.add_column(col, justify="right")
    for name, parts in result["throughput"].items():
        for part, r in parts.items():
            u.add_row(
                f"{name} / {part}",
                f"{r['datagrams']:.0f}",
                f"{r['per_second']:,.0f}",
                f"{r['us_each']:.1f}",
            )
    c = table_console()
    c.print(t)
    c.print(u)


_IDS = ("v0", "v1", "v2", "v3", "v4")
Traffic = list[tuple[float, bytes]]
"""(mission time received, datagram) pairs."""
STATUS_BURST = 300
"""Status reports generated per assignee for the throughput replay."""
REPLAY_SECONDS = 0.3
"""CPU seconds each throughput figure is measured over (at least)."""
STATUS_TARGET = {"none": 20_000, "ed25519": 8_000}
"""Status reports per CPU second one node should take (issue 14), by authentication."""


async def _bench(runs: int, transports: list[str], t_bid: float) -> dict[str, Any]:
    """Latency per transport, then throughput from one plain and one signed run."""
    latency: dict[str, Any] = {}
    plain: tuple[Traffic, Traffic] | None = None
    for name in transports:
        samples = []
        for r in range(runs):
            lat, heard, statuses = await _mission(name, r, auth=False, t_bid=t_bid)
            samples.append(lat)
            if plain is None and name == "udp":
                plain = (heard, statuses)
        latency[name] = {
            "runs": runs,
            "median": statistics.median(samples),
            "min": min(samples),
            "max": max(samples),
            "samples": samples,
        }
    if plain is None:
        _, heard, statuses = await _mission("udp", 0, auth=False, t_bid=t_bid)
        plain = (heard, statuses)
    _, sheard, sstatuses = await _mission("udp", 0, auth=True, t_bid=t_bid)
    return {
        "latency": latency,
        "throughput": {
            "none": _replay(*plain, auth=False),
            "ed25519": _replay(sheard, sstatuses, auth=True),
        },
        "t_bid": t_bid,
        "setup": "5 ucav + 1 console in one process, each its own transport on 127.0.0.1",
    }


def _roster() -> tuple[Roster, dict[str, Identity]]:
    from collabtask.protocol import Identity, Roster

    ids = {n: Identity.from_seed(n, f"bench-{n}") for n in (*_IDS, "op")}
    return Roster.of("bench", ids.values()), ids


async def _mission(
    transport: str, run: int, *, auth: bool, t_bid: float
) -> tuple[float, Traffic, Traffic]:
    """One three-phase injection: seconds to the last accepting AwardAck, the datagrams
    v1 received, and a burst of the other assignees' status reports."""
    from collabtask.net import (
        MissionClock,
        NodeRuntime,
        RealTimeHost,
        UdpConfig,
        UdpMulticast,
        ZenohConfig,
        ZenohTransport,
        positions,
    )
    from collabtask.protocol import (
        AwardAck,
        Ed25519Authenticator,
        LinkRestored,
        Node,
        NodeConfig,
        TaskRequest,
        decode,
    )
    from collabtask.sim import StaticExecutor, Vehicle

    rng = random.Random(f"{transport}:{run}:{time.time()}")
    port = rng.randint(20000, 60000)
    names = [*_IDS, "op"]
    endpoints = [f"tcp/127.0.0.1:{port + i}" for i in range(len(names))]
    team = f"bench{port}"
    roster, ids = _roster()

    def make_transport(i: int, name: str) -> Any:
        if transport == "udp":
            return UdpMulticast(UdpConfig(group="239.255.77.9", port=port))
        others = tuple(e for j, e in enumerate(endpoints) if j != i)
        return ZenohTransport(name, ZenohConfig(team=team, listen=(endpoints[i],), connect=others))

    clock = MissionClock()
    acks: dict[int, float] = {}
    heard: list[tuple[float, bytes]] = []
    runtimes: list[NodeRuntime] = []
    for i, (name, pose) in enumerate(
        zip(names, [*positions(5, (0.0, 0.0), 1500.0), (0.0, 0.0, 0.0)], strict=True)
    ):
        authn = Ed25519Authenticator(ids[name], roster) if auth else None
        if name == "op":
            node = Node(name, NodeConfig(can_lead=False), rng=random.Random(), authenticator=authn)
            rt = NodeRuntime(node, make_transport(i, name), clock)
        else:
            host = RealTimeHost(clock, name)
            ex = StaticExecutor(Vehicle(id=name, kind="ucav", at=pose), host)
            node = Node(
                name,
                NodeConfig(t_bid=t_bid, claim_team=len(_IDS)),  # the team is known
                bidder=ex.bidder,
                rng=random.Random(name),
                authenticator=authn,
            )
            rt = NodeRuntime(node, make_transport(i, name), clock, executor=ex, host=host)

        def tap(data: bytes, *, _rt: NodeRuntime = rt) -> None:
            now = time.perf_counter()
            if _rt.node.id == "v1":
                heard.append((_rt.clock.now(), data))
            try:
                env = decode(data)
            except ValueError:
                env = None
            body = env.body if env is not None and env.dest == _rt.node.id else None
            if isinstance(body, AwardAck) and body.accept:
                acks.setdefault(body.index, now)

        rt.taps.append(tap)
        runtimes.append(rt)
    await asyncio.gather(*(rt.start() for rt in runtimes))
    await asyncio.sleep(0.5 if transport == "zenoh" else 0.05)  # let zenoh sessions link up
    console = runtimes[-1]
    t0 = time.perf_counter()
    console.node.inject(TaskRequest("three-phase", (0.0, 0.0)), clock.now())
    console.pump()
    deadline = t0 + 30.0
    while len(acks) < 3 and time.perf_counter() < deadline:
        await asyncio.sleep(0.005)
    latency = max(acks.values()) - t0 if len(acks) == 3 else float("nan")
    # The steady state of Claim 3: each assignee's periodic status reports.  Generate a
    # burst of them (LinkRestored re-sends the latest report of every assigned task)
    # without transmitting, for the throughput replay.
    statuses: list[tuple[float, bytes]] = []
    for rt in runtimes[:-1]:
        if rt.node.id == "v1" or not rt.node.assigned():
            continue
        for _ in range(STATUS_BURST):
            now = clock.now()
            rt.node.report(LinkRestored(), now)
            statuses += [(now, o.data) for o in rt.node.messages_to_send()]
    for rt in runtimes:
        await rt.close()
    return latency, heard, statuses


def _replay(mission: Traffic, statuses: Traffic, *, auth: bool) -> dict[str, dict[str, float]]:
    """Feed recorded datagrams into fresh ``v1`` nodes: datagrams per second of CPU.

    ``mission``: everything v1 heard from injection to the last award (bids are
    computed here: the expensive messages).  ``status``: the assignees' status
    reports, replayed after the mission traffic (the steady state).
    """
    from collabtask.net import positions
    from collabtask.protocol import Ed25519Authenticator, Node, NodeConfig
    from collabtask.sim import Vehicle, default_bidder

    roster, ids = _roster()
    pose = positions(5, (0.0, 0.0), 1500.0)[1]
    clock_now = [0.0]

    def feed(node: Node, traffic: Traffic) -> float:
        # CPU seconds of this process: what the node costs, not what else the
        # machine is doing meanwhile.
        t = time.process_time()
        for now, data in traffic:
            clock_now[0] = now
            node.receive(data, now)
            node.messages_to_send()
            while node.next_event() is not None:
                pass
        return time.process_time() - t

    def fresh() -> Node:
        bidder = default_bidder(Vehicle(id="v1", kind="ucav", at=pose), lambda: clock_now[0])
        authn = Ed25519Authenticator(ids["v1"], roster) if auth else None
        return Node("v1", NodeConfig(), bidder=bidder, rng=random.Random(1), authenticator=authn)

    spent = {"mission": 0.0, "status": 0.0}
    repeats = {"mission": 0, "status": 0}
    # Each part is repeated on fresh nodes until it has run for REPLAY_SECONDS of CPU;
    # status reports go to a node that has heard the mission first (untimed).
    while spent["mission"] < REPLAY_SECONDS and repeats["mission"] < 200:
        spent["mission"] += feed(fresh(), mission)
        repeats["mission"] += 1
    while spent["status"] < REPLAY_SECONDS and repeats["status"] < 200:
        node = fresh()
        feed(node, mission)
        spent["status"] += feed(node, statuses)
        repeats["status"] += 1
    out = {}
    for part, traffic in (("mission", mission), ("status", statuses)):
        n = len(traffic) * repeats[part]
        rate = n / spent[part] if spent[part] else 0.0
        out[part] = {
            "datagrams": float(len(traffic)),
            "per_second": rate,
            "us_each": 1e6 * spent[part] / n if n else 0.0,
        }
        if part == "status":
            target = STATUS_TARGET["ed25519" if auth else "none"]
            out[part] |= {"target_per_second": float(target), "meets": rate >= target}
    return out
