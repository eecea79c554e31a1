"""Hostile peers and authentication in the simulator; the datagram mutator shared with fuzz/.

Theory of operation
-------------------
The paper's radio is open (Section 2: broadcast UDP): anyone in range hears
every message and may transmit.  A scenario's ``[[hostile]]`` entries put
attackers on that radio, and ``[security] auth = true`` gives every honest
node an Ed25519 identity (derived from the seed, in memory) and the team
roster, so that the attackers meet :class:`~collabtask.protocol.Ed25519Authenticator`:

``spoofer``
    holds no team key; claims to be ``impersonate`` and sends what would do
    the most harm if believed: retractions of the tasks it overhears, and
    overheard messages re-sent under the impersonated id.
``replayer``
    re-broadcasts genuine datagrams it captured, mostly recent ones (inside
    the freshness window, so the sequence-number check, not the clock, must
    stop them).
``flooder``
    a *keyed* roster member sending signed, well-formed junk (acks and
    completions for tasks that do not exist) at ``rate``.
``malformed``
    a keyed member sending mutated captured datagrams (structure-aware
    mutations re-signed with its key, and raw byte mutations).
``mutator``
    holds no key; re-sends captured genuine datagrams under its own id
    (fresh sequence number and send time), each one mutated (bit flips,
    structure-aware edits), at ``rate``: what a noisy or hostile radio makes
    of an unauthenticated team's traffic.  A flipped byte may land in the
    sender id too, so it also invents ids.

Every copy an attacker sends goes through the same radio (loss, delay,
partitions) and is counted: ``attempted`` transmissions, ``delivered``
copies, ``accepted`` copies -- those that passed decoding and
authentication (no ``drop.*`` or ``reject.*`` counter of the receiver rose) --
and the receivers' rejection reasons.  With authentication on, a spoofer's
and a replayer's ``accepted`` must be 0.  Attackers hear everything, even
across partitions (a worst case).  The report also counts what attackers
planted: ``phantom_groups``, the most groups any honest node holds at the end
that no operator injected, and ``phantom_executions``, executable tasks of
such groups that a vehicle performed.

:func:`mutate` is the mutator the fuzz harnesses (``fuzz/``) and the test
suite share: byte-level edits and structure-aware edits of the MessagePack
tree (extreme numbers, NaN, wrong types, truncated or duplicated arrays).
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping
from typing import Any

import msgspec

from collabtask.execution import Vehicle
from collabtask.protocol import (
    PROTOCOL_VERSION,
    AwardAck,
    BidAck,
    Complete,
    Ed25519Authenticator,
    Envelope,
    Identity,
    LeadAck,
    Message,
    Node,
    NodeConfig,
    Outgoing,
    Retract,
    Roster,
    SignatureMemo,
    decode,
    encode,
)
from collabtask.protocol import WireError as _WireError
from collabtask.tasks import Bidder, TaskLibrary

from ._engine import NodeFactory, NodeLike, Simulation
from ._report import Report
from ._scenario import (
    Hostile,
    Injection,
    Modification,
    Network,
    Operator,
    Retraction,
    Scenario,
    ScenarioError,
)

__all__ = [
    "HostileCounts",
    "HostileReport",
    "HostileSimulation",
    "capture_corpus",
    "mutate",
    "team_identities",
]

_REFUSED = ("drop.", "reject.")


class HostileCounts(msgspec.Struct, kw_only=True):
    """What one attacker attempted and what got through."""

    id: str
    type: str
    attempted: int = 0
    """Transmissions (each a broadcast)."""
    delivered: int = 0
    """Copies that reached a running node."""
    accepted: int = 0
    """Copies that passed decoding and authentication at the receiver."""
    relayed: int = 0
    """Accepted copies of genuine datagrams the receiver had *not* received before
    (a replay of a copy the radio lost: indistinguishable from a late retransmission,
    and harmless, since the receiver accepts each genuine datagram at most once)."""
    got_through: int = 0
    """Accepted copies that are not ``relayed``: forgeries believed, or a genuine
    datagram accepted a second time.  Must be 0 for spoofers and replayers with auth."""
    refused: dict[str, int] = {}
    """Receivers' drop/reject reasons for this attacker's copies."""


class HostileReport(Report, kw_only=True):
    """A :class:`Report` with the attackers' counts and the authentication switch."""

    auth: bool = False
    hostiles: list[HostileCounts] = msgspec.field(default_factory=list)
    phantom_groups: int = 0
    """The most groups one running node holds at the end that no operator injected."""
    phantom_executions: int = 0
    """Executions of tasks that belong to no injected task (planted by an attacker)."""


def team_identities(scenario: Scenario, seed: int) -> dict[str, Identity]:
    """Deterministic identities for every vehicle, operator and keyed attacker."""
    ids = [v.id for v in scenario.vehicles] + [o.id for o in scenario.operators]
    ids += [h.id for h in scenario.hostiles if h.type in ("flooder", "malformed") and h.member]
    return {i: Identity.from_seed(i, f"sim-team:{seed}") for i in ids}


class HostileSimulation(Simulation):
    """A :class:`Simulation` with attackers and, optionally, authenticated nodes."""

    def __init__(
        self,
        scenario: Scenario,
        seed: int | None = None,
        *,
        node_factory: NodeFactory | None = None,
        source: str = "<scenario>",
        **kwargs: Any,
    ) -> None:
        super().__init__(scenario, seed, node_factory=node_factory, source=source, **kwargs)
        _validate_hostiles(scenario, source)
        self.auth = scenario.security.auth
        self._identities = team_identities(scenario, self.seed)
        self._roster = Roster.of(scenario.name, self._identities.values())
        self._signatures = SignatureMemo()
        """Signature checks shared by every node: a broadcast is checked once, not per copy."""
        self._inner_factory: NodeFactory | None = node_factory
        if self.auth:
            self._node_factory = self._authenticated_node
        self._captured: list[tuple[float, bytes]] = []
        self._hostile_rng = random.Random(f"{self._base}:hostile")
        self.hostile_counts = [HostileCounts(id=h.id, type=h.type) for h in scenario.hostiles]
        self._hseq = [0 for _ in scenario.hostiles]
        self._spoof_key = Identity.from_seed("spoofer", f"outsider:{self.seed}")
        self._genuine: set[bytes] = set()
        """Every honest datagram transmitted."""
        self._heard: set[tuple[str, int, int]] = set()
        """(receiver, incarnation, hash of datagram) of every honest delivery."""

    def _authenticated_node(
        self,
        node_id: str,
        config: NodeConfig,
        *,
        bidder: Bidder | None,
        library: TaskLibrary | None,
        rng: random.Random,
    ) -> NodeLike:
        auth = Ed25519Authenticator(
            self._identities[node_id],
            self._roster,
            window=self.scenario.security.window,
            memo=self._signatures,
        )
        if self._inner_factory is None:
            return self._default_node(
                node_id, config, bidder=bidder, library=library, rng=rng, authenticator=auth
            )
        return self._inner_factory(node_id, config, bidder=bidder, library=library, rng=rng)

    # ------------------------------------------------------------------ schedule and radio

    def _schedule(self) -> None:
        super()._schedule()
        for i, h in enumerate(self.scenario.hostiles):
            if h.start < self.scenario.duration:
                self.clock.call_at(h.start, self._attack, i)

    def _transmit(self, sender: Any, out: Outgoing) -> None:
        # The attackers' ears: every honest datagram, before the radio decides its fate.
        self._captured.append((self.clock.now, out.data))
        self._genuine.add(out.data)
        if len(self._captured) > 4096:
            del self._captured[:1024]
        super()._transmit(sender, out)

    def _deliver(self, slot: Any, data: bytes) -> None:
        if slot.node is not None:
            self._heard.add((slot.id, slot.incarnation, hash(data)))
        super()._deliver(slot, data)

    def _attack(self, index: int, _: object = None) -> None:
        h = self.scenario.hostiles[index]
        now = self.clock.now
        end = self.scenario.duration if h.end is None else min(h.end, self.scenario.duration)
        if now >= end:
            return
        data = self._craft(index, h, now)
        if data is not None:
            self._broadcast(index, h.id, data)
        self.clock.call_at(now + 1.0 / h.rate, self._attack, index)

    def _broadcast(self, index: int, src: str, data: bytes) -> None:
        counts = self.hostile_counts[index]
        counts.attempted += 1
        now = self.clock.now
        for slot in list(self._running):
            fate = self.network.transit(src, slot.id, now)
            if type(fate) is float:
                self.clock.call_at(now + fate, self._hostile_deliver, slot, (data, index))

    def _hostile_deliver(self, slot: Any, payload: tuple[bytes, int]) -> None:
        data, index = payload
        node = slot.node
        if node is None:
            return
        counts = self.hostile_counts[index]
        counts.delivered += 1
        before = _refusals(node.stats)
        key = (slot.id, slot.incarnation, hash(data))
        genuine_first = key not in self._heard and data in self._genuine
        super()._deliver(slot, data)
        if genuine_first:
            self._heard.add(key)
        after = _refusals(node.stats)
        if after == before:
            counts.accepted += 1
            if genuine_first:
                counts.relayed += 1
            else:
                counts.got_through += 1
        for k, v in after.items():
            if v > before.get(k, 0):
                counts.refused[k] = counts.refused.get(k, 0) + v - before.get(k, 0)

    # ------------------------------------------------------------------ crafting

    def _craft(self, index: int, h: Hostile, now: float) -> bytes | None:
        rng = self._hostile_rng
        if h.type == "replayer":
            if not self._captured:
                return None
            recent = [d for t, d in self._captured if now - t <= 10.0] or [self._captured[-1][1]]
            return rng.choice(recent)
        if h.type == "spoofer":
            victim = h.impersonate or self.scenario.vehicles[0].id
            body = self._spoof_body(rng)
            if body is None:
                return None
            return self._envelope(index, victim, body, now, self._spoof_key)
        if h.type == "flooder":
            return self._envelope(index, h.id, _junk(rng), now, self._identities[h.id])
        if h.type == "mutator":
            return self._mutated(index, h.id, now, rng)
        # malformed
        base = rng.choice([d for _, d in self._captured[-256:]] or [b"\x95"])
        mutated = mutate(base, rng)
        if self.auth and h.member and rng.random() < 0.5:
            return _resign(mutated, h.id, self._next_seq(index), now, self._identities[h.id])
        return mutated

    def _mutated(self, index: int, sender: str, now: float, rng: random.Random) -> bytes | None:
        if not self._captured:
            return None
        recent = [d for _, d in self._captured[-256:]]
        for _ in range(4):  # a capture that no longer encodes under the new id: take another
            try:
                env = decode(rng.choice(recent))
                fresh = msgspec.structs.replace(
                    env, sender=sender, seq=self._next_seq(index), sent_at=now, auth=b""
                )
                return mutate(encode(fresh), rng)
            except (_WireError, ValueError):
                continue
        return None

    def _spoof_body(self, rng: random.Random) -> Message | None:
        if not self._captured:
            return None
        try:
            env = decode(rng.choice([d for _, d in self._captured[-256:]]))
        except _WireError:
            return None
        group = getattr(env.body, "group", None) or getattr(
            getattr(env.body, "record", None), "group", None
        )
        if isinstance(group, str) and rng.random() < 0.5:
            return Retract(group)
        return env.body

    def _next_seq(self, index: int) -> int:
        self._hseq[index] += 1
        return self._hseq[index]

    def _envelope(self, index: int, sender: str, body: Message, now: float, key: Identity) -> bytes:
        env = Envelope(PROTOCOL_VERSION, sender, self._next_seq(index), now, body)
        try:
            unsigned = encode(env)
        except ValueError:
            return b""
        return encode(msgspec.structs.replace(env, auth=key.private_key.sign(unsigned)))

    # ------------------------------------------------------------------ report

    def run(self) -> HostileReport:
        report = super().run()
        fields = {f: getattr(report, f) for f in report.__struct_fields__}
        injected = {c.id for c in report.composites}
        planted = 0
        for slot in self._running:
            known = getattr(slot.node, "known_groups", None)
            if known is not None:
                planted = max(planted, sum(r.group not in injected for r in known()))
        phantom_runs = sum(e.task.rpartition("/")[0] not in injected for e in report.executions)
        return HostileReport(
            **fields,
            auth=self.auth,
            hostiles=self.hostile_counts,
            phantom_groups=planted,
            phantom_executions=phantom_runs,
        )


def _refusals(stats: Mapping[str, int]) -> dict[str, int]:
    return {k: v for k, v in stats.items() if k.startswith(_REFUSED)}


def _validate_hostiles(scenario: Scenario, source: str) -> None:
    members = {v.id for v in scenario.vehicles} | {o.id for o in scenario.operators}
    seen: set[str] = set()
    for i, h in enumerate(scenario.hostiles):
        path = f"{source}: hostile[{i}]"
        if h.id in members or h.id in seen:
            raise ScenarioError(f"{path}.id: {h.id!r} is already a team member or attacker")
        seen.add(h.id)
        if h.impersonate and h.impersonate not in members:
            raise ScenarioError(f"{path}.impersonate: unknown member {h.impersonate!r}")
        if h.type == "spoofer" and not h.impersonate and not scenario.vehicles:
            raise ScenarioError(f"{path}.impersonate: needed when the scenario has no vehicle")
        if not h.member and h.type != "malformed":
            raise ScenarioError(f"{path}.member: only a malformed attacker can be an outsider")
        if h.end is not None and h.end < h.start:
            raise ScenarioError(f"{path}.end: before start ({h.end} < {h.start})")


def _junk(rng: random.Random) -> Message:
    group = f"flood#{rng.getrandbits(16):04x}.{rng.randrange(1 << 20)}"
    pick = rng.randrange(4)
    if pick == 0:
        return LeadAck(group, "nobody")
    if pick == 1:
        return BidAck(group, rng.randrange(8), rng.randrange(8), 0)
    if pick == 2:
        return AwardAck(group, 0, 0, rng.randrange(4), rng.random() < 0.5)
    return Complete(group, 0, rng.randrange(4), 0, "nobody", rng.uniform(0, 1e3))


def _resign(data: bytes, sender: str, seq: int, now: float, key: Identity) -> bytes:
    """A mutated datagram made authentic: what a compromised member can send."""
    try:
        env = decode(data)
        env = msgspec.structs.replace(env, sender=sender, seq=seq, sent_at=now, auth=b"")
        unsigned = encode(env)
    except (_WireError, ValueError):
        return data
    return encode(msgspec.structs.replace(env, auth=key.private_key.sign(unsigned)))


# --------------------------------------------------------------------------- mutation

_EXTREME: tuple[Any, ...] = (
    0,
    -1,
    1,
    255,
    256,
    -(2**63),
    2**64 - 1,
    2**31,
    math.nan,
    math.inf,
    -math.inf,
    -0.0,
    1e308,
    -1e-308,
    "",
    "x" * 64,
    "x" * 65,
    "/",
    "#",
    b"",
    b"\x00" * 8,
    None,
    True,
    False,
    [],
    {},
)


def mutate(data: bytes, rng: random.Random) -> bytes:
    """One random mutation of a datagram (structure-aware half of the time)."""
    if rng.random() < 0.5:
        try:
            tree = msgspec.msgpack.decode(data)
        except (msgspec.DecodeError, ValueError, RecursionError):
            tree = None
        if tree is not None:
            for _ in range(1 + rng.randrange(3)):
                tree = _mutate_tree(tree, rng, 0)
            try:
                return msgspec.msgpack.encode(tree)
            except (TypeError, ValueError, OverflowError):
                pass
    return _mutate_bytes(data, rng)


def _mutate_tree(node: Any, rng: random.Random, depth: int) -> Any:
    if isinstance(node, list) and node and depth < 12 and rng.random() < 0.85:
        i = rng.randrange(len(node))
        out = list(node)
        op = rng.random()
        if op < 0.75:
            out[i] = _mutate_tree(out[i], rng, depth + 1)
        elif op < 0.85:
            del out[i:]
        elif op < 0.95:
            out.insert(i, out[i])
        else:
            out.append(rng.choice(_EXTREME))
        return out
    if isinstance(node, dict) and node and depth < 12 and rng.random() < 0.85:
        out_d = dict(node)
        key = rng.choice(list(out_d))
        if rng.random() < 0.8:
            out_d[key] = _mutate_tree(out_d[key], rng, depth + 1)
        else:
            out_d[rng.choice(("time", "heading", "", "x" * 65))] = rng.choice(_EXTREME)
        return out_d
    if isinstance(node, bool) or node is None:
        return rng.choice(_EXTREME)
    if isinstance(node, int):
        return rng.choice((node + 1, node - 1, -node, node * 1000, *_EXTREME))
    if isinstance(node, float):
        return rng.choice((node * -1, node + 1e-9, node * 1e6, float(round(node, 0)), *_EXTREME))
    if isinstance(node, str):
        return rng.choice((node + node, node[:-1], node.upper(), *_EXTREME))
    if isinstance(node, bytes):
        if node and rng.random() < 0.7:
            b = bytearray(node)
            b[rng.randrange(len(b))] = rng.randrange(256)
            return bytes(b)
        return rng.choice((node[: len(node) // 2], node * 2, *_EXTREME))
    return rng.choice(_EXTREME)


def _mutate_bytes(data: bytes, rng: random.Random) -> bytes:
    b = bytearray(data)
    for _ in range(1 + rng.randrange(4)):
        op = rng.randrange(6)
        if op == 0 and b:
            b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
        elif op == 1 and b:
            b[rng.randrange(len(b))] = rng.choice((0x00, 0xFF, 0x7F, 0x80, 0xC0, 0xC1, 0xDC, 0xDF))
        elif op == 2:
            b.insert(rng.randrange(len(b) + 1), rng.randrange(256))
        elif op == 3 and b:
            del b[rng.randrange(len(b))]
        elif op == 4:
            b = b[: rng.randrange(len(b) + 1)]
        else:
            i = rng.randrange(len(b) + 1)
            b[i:i] = rng.randbytes(rng.randrange(1, 16))
    return bytes(b)


# --------------------------------------------------------------------------- fuzz corpus


def capture_corpus(
    scenario: Scenario | None = None, *, until: float = 20.0
) -> tuple[dict[str, list[bytes]], dict[str, Node]]:
    """Genuine datagrams by message type, and every node, from a run stopped at ``until``.

    The default scenario (three vehicles, an operator, a three-phase mission
    plus a retracted and a modified task) leaves the nodes in a realistic
    state: they know tasks, are assigned, and one leads.  Challenges (which
    need a silent assignee) are made from a captured status report.  Its
    nodes have no per-sender rate limit: fuzzers feed thousands of datagrams
    from one sender at one instant, and must reach the handlers, not the bucket.
    """
    from collabtask.protocol import Award, Challenge, Status

    if scenario is None:
        scenario = Scenario(
            name="fuzz-corpus",
            duration=until,
            config={"sender_rate": 0.0},
            network=Network(loss=0.0, delay=0.01),
            vehicles=tuple(
                Vehicle(id=f"v{i}", kind="rotorcraft", at=(300.0 * i, -200.0 * i, 0.0))
                for i in range(1, 4)
            ),
            operators=(Operator(id="op1"),),
            injections=(
                Injection(time=1.0, operator="op1", template="three-phase", at=(500.0, 500.0)),
                Injection(time=1.5, operator="op1", template="verify", at=(0.0, 0.0), name="a"),
                Injection(time=2.0, operator="op1", template="verify", at=(90.0, 0.0), name="b"),
            ),
            retractions=(Retraction(time=6.0, operator="op1", task="a"),),
            modifications=(Modification(time=7.0, operator="op1", task="b", at=(-80.0, 40.0)),),
        )
    corpus: dict[str, list[bytes]] = {}
    nodes: dict[str, Node] = {}

    class _Recorder(Node):
        def messages_to_send(self) -> list[Outgoing]:
            out = super().messages_to_send()
            for o in out:
                corpus.setdefault(o.kind, []).append(o.data)
            return out

    def factory(
        node_id: str,
        config: NodeConfig,
        *,
        bidder: Bidder | None,
        library: TaskLibrary | None,
        rng: random.Random,
    ) -> NodeLike:
        node = _Recorder(node_id, config, bidder=bidder, library=library, rng=rng)
        nodes[node_id] = node
        return node

    Simulation(scenario, node_factory=factory, log_events=False).run()
    for data in corpus.get("Status", [])[:8]:
        env = decode(data)
        assert isinstance(env.body, Status)
        challenge = Challenge(env.body.record, env.body.index)
        corpus.setdefault("Challenge", []).append(
            encode(msgspec.structs.replace(env, sender="v9", body=challenge))
        )
    for data in corpus.get("Award", [])[:4]:
        env = decode(data)
        assert isinstance(env.body, Award)
        rec = env.body.record
        for item in env.body.items:
            done = Complete(
                rec.group,
                rec.epoch,
                item.index,
                item.epoch,
                item.vehicle,
                item.values.get("time", 0),
            )
            corpus.setdefault("Complete", []).append(
                encode(msgspec.structs.replace(env, sender=item.vehicle, body=done))
            )
    return corpus, nodes
