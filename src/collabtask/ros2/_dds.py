"""The bridge's DDS participant: a ROS 2 graph member through Cyclone DDS, no ROS installed.

ROS 2 maps a topic ``name`` to the DDS topic ``rt/name`` and a message type
``pkg/msg/Name`` to the DDS type ``pkg::msg::dds_::Name_``; the types are in
:mod:`._types`.  Discovery follows ROS 2's own settings: the domain id
(``ROS_DOMAIN_ID``) and the automatic discovery range
(``ROS_AUTOMATIC_DISCOVERY_RANGE``): ``localhost`` keeps discovery and data on
127.0.0.1 with unicast to the well-known ports (what ROS 2 does for
``LOCALHOST``), ``subnet`` uses DDS's default multicast discovery.  Fast DDS peers are
matched by type name (:data:`_COMPATIBILITY_XML`).  A ``CYCLONEDDS_URI`` in
the environment, when set, is applied after ours and so can override any of
it.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from ._types import Time

__all__ = [
    "COMMAND_QOS",
    "DISCOVERY_RANGES",
    "STATE_QOS",
    "Graph",
    "GraphConfig",
    "stamp",
]

DISCOVERY_RANGES = ("localhost", "subnet")
"""ROS 2's automatic discovery ranges the bridge supports."""

COMMAND_QOS = Qos(
    Policy.Reliability.Reliable(1_000_000_000),
    Policy.Durability.Volatile,
    Policy.History.KeepLast(10),
)
"""Reliable, volatile, keep last 10: ROS 2's default profile (fixes, poses, commands, RMF)."""

STATE_QOS = Qos(
    Policy.Reliability.Reliable(1_000_000_000),
    Policy.Durability.TransientLocal,
    Policy.History.KeepLast(1),
)
"""Reliable, transient local, keep last 1: a late subscriber gets the latest team state."""

_FAST_DDS = "1.15"
"""eProsima Fast DDS's DDSI vendor id (ROS 2's default middleware, rmw_fastrtps_cpp)."""

_COMPATIBILITY_XML = f"""<CycloneDDS><Domain id="any"><Compatibility>
<IgnoreTypeInformation>{_FAST_DDS}</IgnoreTypeInformation></Compatibility></Domain></CycloneDDS>"""
"""Match Fast DDS endpoints by type name, as ROS 2 does, not by their XTypes type objects:
Fast DDS 3 describes fixed-size arrays (``NavSatFix.position_covariance``) in type objects
that Cyclone DDS refuses, and a topic whose remote type cannot be resolved never matches."""

_LOCALHOST_XML = """<CycloneDDS><Domain id="any"><General>
<Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>
<AllowMulticast>false</AllowMulticast></General>
<Discovery><ParticipantIndex>auto</ParticipantIndex>
<MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>
<Peers><Peer address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>"""


@dataclass(frozen=True, slots=True)
class GraphConfig:
    """Where the bridge joins the ROS 2 graph."""

    domain_id: int = 0
    """ROS_DOMAIN_ID: 0..232 (ROS 2's usable range on Linux)."""
    discovery: str = "subnet"
    """One of :data:`DISCOVERY_RANGES`."""

    def __post_init__(self) -> None:
        if not (isinstance(self.domain_id, int) and 0 <= self.domain_id <= 232):
            raise ValueError(f"--ros-domain-id: expected 0..232, got {self.domain_id!r}")
        if self.discovery not in DISCOVERY_RANGES:
            raise ValueError(
                f"--ros-discovery: expected one of {', '.join(DISCOVERY_RANGES)}, "
                f"got {self.discovery!r}"
            )

    @classmethod
    def from_environment(cls, env: dict[str, str] | None = None) -> GraphConfig:
        """ROS 2's own variables (``ROS_DOMAIN_ID``, ``ROS_AUTOMATIC_DISCOVERY_RANGE``)."""
        env = dict(os.environ) if env is None else env
        text = env.get("ROS_DOMAIN_ID", "0") or "0"
        try:
            domain = int(text)
        except ValueError:
            raise ValueError(f"ROS_DOMAIN_ID: expected an integer, got {text!r}") from None
        rng = (env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "") or "subnet").lower()
        return cls(domain, "localhost" if rng == "localhost" else "subnet")


def stamp(unix: float) -> Time:
    """A ``builtin_interfaces/Time`` from UNIX seconds (zero for a non-finite time)."""
    if not math.isfinite(unix) or unix < 0:
        return Time()
    sec = math.floor(unix)
    return Time(int(sec), min(round((unix - sec) * 1e9), 999_999_999))


class Graph:
    """One DDS participant with ROS 2 topic naming; writers and readers by ROS topic name."""

    def __init__(self, config: GraphConfig) -> None:
        self.config = config
        xml = [_COMPATIBILITY_XML]
        if config.discovery == "localhost":
            xml.append(_LOCALHOST_XML)
        user = os.environ.get("CYCLONEDDS_URI", "")
        # Several configurations are merged in order; the user's comes last, so it wins.
        self._domain = Domain(config.domain_id, ",".join([*xml, user] if user else xml))
        self.participant = DomainParticipant(config.domain_id)
        self._topics: dict[str, Topic[Any]] = {}

    def _topic(self, name: str, data_type: type[Any]) -> Topic[Any]:
        topic = self._topics.get(name)
        if topic is None:
            topic = self._topics[name] = Topic(self.participant, f"rt/{name}", data_type)
        return topic

    def writer(self, name: str, data_type: type[Any], qos: Qos = COMMAND_QOS) -> DataWriter[Any]:
        return DataWriter(self.participant, self._topic(name, data_type), qos=qos)

    def reader(self, name: str, data_type: type[Any], qos: Qos = COMMAND_QOS) -> DataReader[Any]:
        return DataReader(self.participant, self._topic(name, data_type), qos=qos)
