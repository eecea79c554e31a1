"""``Node.receive`` and ``Node.handle_timer`` never raise, whatever arrives (issue 11 item 3).

Bad input from the network is dropped and counted by reason; a bug of the node
itself (a guard disagreeing with a state table) is counted as ``error.internal``
and logged; only misuse of the public commands raises, to their caller.
"""

from __future__ import annotations

import logging
import random

import pytest

from _harness import Net
from collabtask.protocol import (
    LocalProtocolError,
    Node,
    NodeConfig,
    Status,
    TaskRequest,
)
from collabtask.vehicles import PAPER_TARGET, paper_vehicles


class BrokenNode(Node):
    """A node one of whose handlers trips over its own state table."""

    def _on_Status(self, m: Status, sender: str, now: float) -> None:
        raise LocalProtocolError("assignee: no transition from released on 'challenged'")

    def _on_timer_boom(self, now: float) -> None:
        raise LocalProtocolError("lead: no transition from done on 'reply_by_passed'")

    def _on_timer_after(self, now: float) -> None:
        self.stats["test.after_fired"] += 1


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
