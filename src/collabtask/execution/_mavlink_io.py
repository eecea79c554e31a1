"""The pymavlink port of the MAVLink body, and its factory for ``collabtask node``.

pymavlink is optional (the ``mavlink`` extra): importing it happens when a
port is opened, and a missing install is a :class:`MavlinkUnavailable`
naming the extra.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

from ._body import ExecutorHost
from ._mavlink import MavlinkConfig, MavlinkExecutor
from ._mavlink_link import Outgoing
from ._vehicle import Vehicle

__all__ = ["MavlinkUnavailable", "PymavlinkPort", "mavlink_factory"]

URL_PREFIXES = ("udpin:", "udpout:", "udp:", "tcp:", "tcpin:", "serial:", "/dev/", "COM")
"""What ``--mavlink`` takes: pymavlink connection strings (a serial device as its path,
``/dev/ttyACM0`` or ``/dev/ttyUSB0,57600`` with a baud rate)."""


class MavlinkUnavailable(RuntimeError):
    """pymavlink is not installed, or the connection cannot be opened."""


class PymavlinkPort:
    """A MAVLink 2 connection through pymavlink (``udpin:HOST:PORT``, ``tcp:...``, a device)."""

    def __init__(self, url: str, *, source_system: int = 255, source_component: int = 191) -> None:
        if not url.startswith(URL_PREFIXES):
            raise MavlinkUnavailable(
                f"--mavlink: expected udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or a "
                f"serial device, got {url!r}"
            )
        os.environ.setdefault("MAVLINK20", "1")  # pymavlink reads it when it picks a dialect
        try:
            from pymavlink import mavutil
        except ImportError:
            raise MavlinkUnavailable(
                "the mavlink executor needs pymavlink: pip install 'collabtask[mavlink]'"
            ) from None
        device, baud = url, 57600
        if url.startswith("serial:"):
            device = url[len("serial:") :]
        if "," in device and not device.startswith(("udp", "tcp")):
            device, b = device.rsplit(",", 1)
            baud = int(b)
        try:
            self._conn: Any = mavutil.mavlink_connection(
                device,
                baud=baud,
                source_system=source_system,
                source_component=source_component,
                dialect="ardupilotmega",
                autoreconnect=True,
            )
        except (OSError, ValueError) as exc:
            raise MavlinkUnavailable(f"--mavlink {url}: {exc}") from None
        self.url = url

    def receive(self) -> list[Any]:
        out = []
        for _ in range(500):
            msg = self._conn.recv_match(blocking=False)
            if msg is None:
                break
            out.append(msg)
        return out

    def send(self, message: Outgoing) -> None:
        send: Callable[..., None] = getattr(self._conn.mav, message.name.lower() + "_send")
        send(**message.fields)

    def close(self) -> None:
        self._conn.close()


def mavlink_factory(
    config: MavlinkConfig, url: str
) -> Callable[[Vehicle, ExecutorHost], MavlinkExecutor]:
    """The :data:`~collabtask.execution.ExecutorFactory` of a body on the autopilot at ``url``."""

    def build(vehicle: Vehicle, host: ExecutorHost) -> MavlinkExecutor:
        return MavlinkExecutor(vehicle, host, config, PymavlinkPort(url))

    return build
