"""Telemetry: a vehicle's fixes out, its peers' fixes in.

In a team with an origin a fix travels as WGS84 and a true heading (the
paper's convention about true north at the vehicle), and each receiver
places it in its own plane, as records are (docs/geography.md).
"""

from __future__ import annotations

import math

from collabtask.geo import math_heading, true_bearing

from . import _state as st
from ._context import Context, RemoteProtocolError
from ._events import (
    VehicleFix,
    VehicleSeen,
)
from ._places import PlaceMismatch
from ._wire import (
    Num,
    Place,
    Telemetry,
    WireGeo,
    compact,
    datagram_tally,
)


class TelemetryRole:
    """Send this vehicle's fixes; turn peers' fixes into events."""

    def __init__(self, ctx: Context) -> None:
        self.ctx = ctx

    def telemetry(self, fix: VehicleFix, now: float) -> None:
        period = self.ctx.config.t_telemetry
        if period is None or now - self.ctx.telemetry_sent < period - 1e-9:
            return
        numbers = [fix.x, fix.y, fix.heading, fix.speed]
        numbers += [v for v in (fix.fuel, fix.capacity) if v is not None]
        if not all(math.isfinite(v) for v in numbers):
            raise ValueError(f"VehicleFix must be finite, got {fix}")
        self.ctx.telemetry_sent = now
        pending = sum(
            1 for g in self.ctx.groups.values() for s in g.slots if s.mine is st.Assignee.ASSIGNED
        )
        accepted, refused, refusal = datagram_tally(self.ctx.stats)
        frame = self.ctx.places.frame
        x: Place
        y: Num
        if frame is None:
            x, y = compact(round(fix.x, 1)), compact(round(fix.y, 1))
            heading = fix.heading
        else:
            here = frame.from_plane(fix.x, fix.y)
            x, y = WireGeo(here.lat, here.lon, compact(round(here.alt, 1))), 0
            heading = math_heading(frame.bearing_at(fix.x, fix.y, fix.heading))
        self.ctx.send(
            Telemetry(
                fix.kind[:64],
                x,
                y,
                compact(round(heading % 360.0, 1)),
                compact(round(max(fix.speed, 0.0), 2)),
                None if fix.fuel is None else compact(round(max(fix.fuel, 0.0), 3)),
                None if fix.capacity is None else compact(fix.capacity),
                min(pending, 255),
                accepted,
                refused,
                refusal,
            )
        )

    def on_Telemetry(self, m: Telemetry, sender: str, now: float) -> None:
        numbers = [m.heading, m.speed]
        numbers += [v for v in (m.fuel, m.capacity) if v is not None]
        if not all(math.isfinite(v) for v in numbers):
            raise RemoteProtocolError("bad_telemetry", "non-finite value")
        try:
            x, y = self.ctx.places.xy(m.x, m.y)
        except PlaceMismatch as exc:
            raise RemoteProtocolError("frame_mismatch", str(exc)) from None
        except ValueError:
            raise RemoteProtocolError("bad_telemetry", "non-finite value") from None
        if m.speed < 0 or (m.fuel is not None and m.fuel < 0):
            raise RemoteProtocolError("bad_telemetry", "negative speed or fuel")
        if m.capacity is not None and not m.capacity > 0:
            raise RemoteProtocolError("bad_telemetry", "capacity must be > 0")
        if sender == self.ctx.id:
            return
        heading = float(m.heading) % 360.0
        frame = self.ctx.places.frame
        if frame is not None:
            heading = frame.grid_heading(x, y, true_bearing(heading))
        self.ctx.events.append(
            VehicleSeen(
                sender,
                m.kind,
                float(x),
                float(y),
                heading,
                float(m.speed),
                None if m.fuel is None else float(m.fuel),
                None if m.capacity is None else float(m.capacity),
                m.tasks,
                now,
                m.accepted,
                m.refused,
                m.refusal,
            )
        )
