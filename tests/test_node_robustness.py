"""``Node.receive`` and ``Node.handle_timer`` never raise, whatever arrives (issue 11 item 3).

Bad input from the network is dropped and counted by reason; a bug of the node
itself (a guard disagreeing with a state table) is counted as ``error.internal``
and logged; only misuse of the public commands raises, to their caller.
"""

from __future__ import annotations

import logging
import random
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from _harness import Net
from collabtask.costs import CostFunction, decode_cost
from collabtask.protocol import (
    MAX_DATAGRAM,
    PROTOCOL_VERSION,
    Bid,
    Envelope,
    GridTooLarge,
    GroupRecord,
    LocalProtocolError,
    Node,
    NodeConfig,
    Solicitation,
    Status,
    TaskRequest,
    check_grid,
    decode,
    encode,
)
from collabtask.protocol._wire import WireAxis, WireRequest, WireTask, axes_from_wire
from collabtask.sim._hostile import capture_corpus, mutate
from collabtask.tasks import Commitment, ExecutableTask, GridSpec, TaskLibrary
from collabtask.vehicles import PAPER_TARGET, paper_vehicles


class BrokenNode(Node):
    """A node one of whose handlers trips over its own state table."""

    def _status(self, m: Status, sender: str, now: float) -> None:
        raise LocalProtocolError("assignee: no transition from released on 'challenged'")

    def _boom(self, now: float) -> None:
        raise LocalProtocolError("lead: no transition from done on 'reply_by_passed'")

    def _after(self, now: float) -> None:
        self.stats["test.after_fired"] += 1

    HANDLER_OVERRIDES: ClassVar[Mapping[Any, Callable[..., None]]] = {
        Status: _status,
        "boom": _boom,
        "after": _after,
    }


def _status_datagram() -> bytes:
    net = Net()
    for vid, s in paper_vehicles().items():
        net.vehicle(vid, s.x, s.y, s.heading)
    net.console("op")
    net.inject("op", "verify", PAPER_TARGET)
    net.run_until(20.0)
    sender = next(s for s in net.sent if s.kind == "Status" and s.dest is None)
    node = net.nodes[sender.sender]
    # Re-send that node's latest report to capture its bytes.
    node._send(sender.body)
    return node.messages_to_send()[-1].data


def test_an_internal_error_in_a_message_handler_is_counted_not_raised(
    caplog: pytest.LogCaptureFixture,
) -> None:
    node = BrokenNode("v9", NodeConfig(), rng=random.Random(0))
    with caplog.at_level(logging.WARNING, logger="collabtask.protocol"):
        node.receive(_status_datagram(), 21.0)
    assert node.stats["error.internal"] == 1
    assert node.stats["recv.Status"] == 0
    assert any("internal error" in r.message for r in caplog.records)


def test_an_internal_error_in_a_timer_handler_is_counted_and_later_timers_still_fire(
    caplog: pytest.LogCaptureFixture,
) -> None:
    node = BrokenNode("v9", NodeConfig(), rng=random.Random(0))
    node._set_timer(("boom",), 1.0)
    node._set_timer(("after",), 2.0)
    with caplog.at_level(logging.WARNING, logger="collabtask.protocol"):
        node.handle_timer(3.0)
    assert node.stats["error.internal"] == 1
    assert node.stats["test.after_fired"] == 1
    assert node.get_timer() is None
    assert any("internal error in timer boom" in r.message for r in caplog.records)


def test_caller_misuse_of_the_public_commands_still_raises() -> None:
    node = Node("op", NodeConfig(), rng=random.Random(0))
    with pytest.raises(LocalProtocolError, match="unknown template"):
        node.inject(TaskRequest("no-such-template", (0.0, 0.0)), 0.0)
    gid = node.inject(TaskRequest("verify", (0.0, 0.0)), 0.0)
    node.retract(gid, 1.0)
    with pytest.raises(LocalProtocolError, match="retracted"):
        node.modify(gid, TaskRequest("verify", (5.0, 0.0)), 2.0)


def _hostile_solicitation(times: int, headings: int, *, as_template: bool = True) -> bytes:
    """An unauthenticated Solicitation, built by hand, asking for a times x headings grid.

    Well-formed in every other respect (a group id its issuer can have made, and,
    ``as_template``, the task its template makes), so that only its grid is hostile.
    """
    axes = (
        WireAxis("time", 0, 1, times, False),
        WireAxis("heading", 0, 360 // headings, headings, True),
    )
    if as_template:
        task = WireTask("verify", 500, 500, axes, ("sensor",), priority=5, name="verify")
    else:  # the 121-byte datagram: no role name, priority 0
        task = WireTask("verify", 500, 500, axes, ("sensor",))
    request = WireRequest("verify", 500, 500, issuer="e")
    record = GroupRecord("e#0001.1", request, 0, "e", (task,))
    return encode(Envelope(PROTOCOL_VERSION, "e", 1, 0.0, Solicitation(record, (0,), 0, 5.0)))


def _bids(node: Node) -> list[Bid]:
    out = []
    for o in node.messages_to_send():
        assert len(o.data) <= MAX_DATAGRAM
        body = decode(o.data).body
        if isinstance(body, Bid):
            out.append(body)
    return out


def test_solicitation_of_121_bytes_asking_100x8_grid_does_not_raise() -> None:
    data = _hostile_solicitation(100, 8, as_template=False)
    assert len(data) <= 121 + 2  # (+2: the request's empty seal field, added since)
    node = Net().vehicle("v1", 0.0, 0.0, 45.0)
    node.messages_to_send()
    node.receive(data, 0.0)  # raised LocalProtocolError from _split_bid before the fix
    # Its task is not what its template makes (no role name, priority 0): refused.
    assert node.stats["drop.bad_record"] == 1 and not _bids(node)


def test_a_template_solicitation_asking_100x8_grid_is_answered_in_a_compact_encoding() -> None:
    data = _hostile_solicitation(100, 8)
    node = Net().vehicle("v1", 0.0, 0.0, 45.0)
    node.messages_to_send()
    node.receive(data, 0.0)
    assert node.stats["recv.Solicitation"] == 1
    assert node.stats["bid.too_large"] == 0
    (bid,) = _bids(node)
    (wc,) = bid.costs
    assert wc.encoding in ("pwl16", "grid8")  # grid16 (1,600 bytes) cannot fit
    axes = axes_from_wire(_solicited_axes(100, 8))
    cf = decode_cost(axes, wc.data, wc.encoding)  # as the lead decodes it
    assert cf.shape == (100, 8)
    assert cf.feasible()


def _solicited_axes(times: int, headings: int) -> tuple[WireAxis, ...]:
    return (
        WireAxis("time", 0, 1, times, False),
        WireAxis("heading", 0, 360 // headings, headings, True),
    )


def test_solicitation_of_a_grid_no_datagram_holds_is_declined_and_counted() -> None:
    node = Net().vehicle("v1", 0.0, 0.0, 45.0)
    node.messages_to_send()
    # 200 x 8 samples: plausible to admission control, but 1,608 bytes even in grid8.
    node.receive(_hostile_solicitation(200, 8), 0.0)
    assert node.stats["recv.Solicitation"] == 1
    assert node.stats["bid.too_large"] == 1
    assert _bids(node) == []


class NoisyBidder:
    """Costs no piecewise-linear curve compresses: only grid8 fits a fine grid."""

    def cost(
        self, task: ExecutableTask, *, now: float, commitments: Sequence[Commitment]
    ) -> CostFunction:
        shape = tuple(a.count for a in task.axes)
        return CostFunction(task.axes, np.random.default_rng(7).uniform(10.0, 500.0, shape))

    def displaced(self, *args: object, **kwargs: object) -> None:
        return None


def test_a_bid_neither_grid16_nor_pwl16_fits_travels_in_grid8_within_its_bound() -> None:
    node = Node("v1", NodeConfig(), bidder=NoisyBidder(), rng=random.Random(0))  # type: ignore[arg-type]
    node.receive(_hostile_solicitation(100, 8), 0.0)
    (bid,) = _bids(node)
    (wc,) = bid.costs
    assert wc.encoding == "grid8"
    assert node.stats["bid.fallback.grid8"] == 1
    axes = axes_from_wire(_solicited_axes(100, 8))
    sent = NoisyBidder().cost(ExecutableTask("verify", (500, 500), axes), now=0.0, commitments=[])
    back = decode_cost(axes, wc.data, "grid8")
    span = float(sent.values.max() - sent.values.min())
    assert np.abs(back.values - sent.values).max() <= span / 508 * (1 + 1e-6)


def test_a_template_horizon_no_bid_could_fit_is_refused_at_injection_and_by_check_grid(
    tmp_path: Path,
) -> None:
    (tmp_path / "long.toml").write_text(
        """
[templates.long-watch]
horizon = 1000
roles = [{ name = "a", kind = "verify" }]
""",
        encoding="utf-8",
    )
    lib = TaskLibrary.default().extended(tmp_path)
    with pytest.raises(GridTooLarge, match=r"'long-watch' cost functions of 201 x 8 = 1608"):
        check_grid(GridSpec(), lib)
    check_grid(GridSpec(), TaskLibrary.default())
    node = Node("op", NodeConfig(), library=lib, rng=random.Random(0))
    with pytest.raises(LocalProtocolError, match="one datagram holds"):
        node.inject(TaskRequest("long-watch", (0.0, 0.0)), 0.0)
    assert node.messages_to_send() == []
    # A vehicle offered it by someone else refuses to claim it (a counted drop).
    vehicle = Net().vehicle("v1", 0.0, 0.0, library=lib)
    offer = _offer_bytes("long-watch")
    vehicle.receive(offer, 0.0)
    assert vehicle.stats["drop.bad_request"] == 1


def _offer_bytes(template: str) -> bytes:
    from collabtask.protocol import TaskOffer

    body = TaskOffer("e#0001.1", WireRequest(template, 0, 0, issuer="e"))
    return encode(Envelope(PROTOCOL_VERSION, "e", 1, 0.0, body))


# ---- every datagram raises exactly one of the receive counters -------------------

_OUTCOMES = ("recv.", "drop.", "reject.", "ignored.", "error.")
_CORPUS, _NODES = capture_corpus()
_GENUINE = [d for kind in sorted(_CORPUS) for d in _CORPUS[kind]]


def _outcomes(node: Node) -> dict[str, int]:
    return {k: v for k, v in node.stats.items() if k.startswith(_OUTCOMES)}


@settings(max_examples=400, deadline=None, derandomize=True, database=None)
@given(
    st.one_of(
        st.builds(
            lambda d, seed: mutate(d, random.Random(seed)),
            st.sampled_from(_GENUINE),
            st.integers(0, 2**32),
        ),
        st.sampled_from(_GENUINE),
        st.binary(max_size=64),
    ),
    st.floats(20.0, 40.0),
)
def test_receive_returns_and_raises_exactly_one_outcome_counter(data: bytes, now: float) -> None:
    node = _NODES["v1"]  # a lead and assignee in mid-mission; shared, it only accumulates
    before = _outcomes(node)
    node.receive(data, now)
    node.messages_to_send()
    while node.next_event() is not None:
        pass
    after = _outcomes(node)
    changed = {k: after[k] - before.get(k, 0) for k in after if after[k] != before.get(k, 0)}
    assert list(changed.values()) == [1], changed
    assert node.stats["error.internal"] == 0
