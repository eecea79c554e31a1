"""Commands from a ROS 2 graph, read into the console's command bodies; refusals by reason.

Theory of operation
-------------------
The bridge tasks the team exactly as the web console does: through
:class:`collabtask.console.Console`'s ``inject``/``retract``/``modify``,
which take a JSON-like body (``{"template", "lat", "lon" | "x", "y",
"params"?, "request_id"?}``; ``{"group"}``), check the template, the
parameters and the operating area, and refuse with a message naming the
field.  This module only turns what arrives from the graph -- a
``std_msgs/String`` holding JSON, a ``collabtask_msgs/TaskCommand`` -- into
such a body, or into a :class:`Refusal`.  It does no I/O.

The JSON form (``collabtask/command_json``, ``std_msgs/String``)::

    {"action": "inject", "template": "survey", "lat": 45.5, "lon": 7.2,
     "params": {"deadline": 60}, "request_id": "r1"}
    {"action": "retract", "group": "ros2#1a2b"}
    {"action": "modify", "group": "ros2#1a2b", "lat": 45.6, "lon": 7.2}

``action`` defaults to ``inject``; positions may be ``x``/``y`` metres in
the team's plane instead of ``lat``/``lon``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

from ._types import TaskCommand

__all__ = [
    "ACTIONS",
    "REASONS",
    "Command",
    "Refusal",
    "from_json",
    "from_task_command",
    "reason_of",
]

ACTIONS = ("inject", "retract", "modify")

REASONS = ("json", "action", "template", "params", "area", "position", "group", "refused", "rmf")
"""Refusal reasons, as counted: malformed JSON, an unknown action, an unknown
template, bad parameters, a target outside the operating area, a bad
position, an unknown mission, another refusal by the console, a bad RMF
request."""

_MAX_JSON = 64 * 1024
"""Longest JSON command accepted (bytes of UTF-8): a task needs well under 1 KiB."""


class Refusal(ValueError):
    """A command refused: ``reason`` (one of :data:`REASONS`) and what was wrong."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True, slots=True)
class Command:
    """One command for the console: its action and body."""

    action: str
    body: dict[str, Any]

    @property
    def request_id(self) -> str:
        rid = self.body.get("request_id")
        return rid if isinstance(rid, str) else ""


def reason_of(message: str) -> str:
    """The refusal reason of a console error message (they start with the field)."""
    for prefix, reason in (
        ("template", "template"),
        ("params", "params"),
        ("target", "area"),
        ("lat", "position"),
        ("lon", "position"),
        ("x:", "position"),
        ("y:", "position"),
        ("group", "group"),
    ):
        if message.startswith(prefix):
            return reason
    return "refused"


def from_json(text: str) -> Command:
    """The command a ``std_msgs/String`` carries (the module docstring's form)."""
    if len(text.encode("utf-8", "surrogatepass")) > _MAX_JSON:
        raise Refusal("json", f"command: longer than {_MAX_JSON} bytes")
    try:
        body = json.loads(text)
    except ValueError as exc:
        raise Refusal("json", f"command: malformed JSON: {exc}") from None
    if not isinstance(body, dict):
        raise Refusal("json", f"command: expected a JSON object, got {type(body).__name__}")
    action = body.pop("action", "inject")
    if action not in ACTIONS:
        raise Refusal("action", f"action: expected one of {', '.join(ACTIONS)}, got {action!r}")
    return Command(str(action), body)


def from_task_command(msg: TaskCommand) -> Command:
    """The command a ``collabtask_msgs/TaskCommand`` carries."""
    actions = {TaskCommand.INJECT: "inject", TaskCommand.RETRACT: "retract"}
    actions[TaskCommand.MODIFY] = "modify"
    action = actions.get(int(msg.action))
    if action is None:
        raise Refusal(
            "action", f"action: expected 1 (INJECT), 2 (RETRACT) or 3 (MODIFY), got {msg.action}"
        )
    body: dict[str, Any] = {}
    if msg.request_id:
        body["request_id"] = msg.request_id
    if action != "inject":
        body["group"] = msg.group
    if action == "retract":
        return Command(action, body)
    if msg.template or action == "inject":
        body["template"] = msg.template
    if msg.has_position:
        for name, v in (("lat", msg.latitude), ("lon", msg.longitude)):
            if not math.isfinite(v):
                raise Refusal("position", f"{name}: expected a finite number of degrees, got {v}")
        body["lat"], body["lon"] = float(msg.latitude), float(msg.longitude)
    elif action == "inject":
        raise Refusal("position", "has_position: an injection needs a target")
    names, values = list(msg.param_names), list(msg.param_values)
    if len(names) != len(values):
        raise Refusal("params", f"params: {len(names)} param_names but {len(values)} param_values")
    if names or action == "inject":
        body["params"] = dict(zip(names, (float(v) for v in values), strict=True))
    return Command(action, body)
