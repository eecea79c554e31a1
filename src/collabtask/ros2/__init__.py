"""ROS 2 and Open-RMF: ``collabtask ros2``, a team member that a ROS 2 graph can see and task.

The bridge (:class:`Bridge`) is a non-bidding member of the team with its own
identity, as the console's live mode is, and a participant in a ROS 2 graph
through Cyclone DDS (the ``cyclonedds`` package, ``pip install
collabtask[ros2]``; no ROS installation).  See ``docs/ros2.md``.

The names below are loaded on first use, so that ``collabtask --help`` works
without the ``ros2`` extra installed.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "DISCOVERY_RANGES",
    "REASONS",
    "TOPICS",
    "Bridge",
    "Graph",
    "GraphConfig",
    "Refusal",
    "dry_run",
    "mission_from_request",
]

_WHERE = {
    "Bridge": "._bridge",
    "TOPICS": "._bridge",
    "Graph": "._dds",
    "GraphConfig": "._dds",
    "DISCOVERY_RANGES": "._dds",
    "REASONS": "._commands",
    "Refusal": "._commands",
    "dry_run": "._rmf",
    "mission_from_request": "._rmf",
}


def __getattr__(name: str) -> Any:
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(where, __name__), name)
