"""Where wire positions become plane positions: a node's frame at the boundary.

Theory of operation
-------------------
The protocol's arithmetic (decomposition, cost functions, the assigner, the
operating area) is in plane metres.  What travels is either those metres
(a team that declares no origin: nothing changes, nothing is converted) or
WGS84 positions (:class:`~collabtask.protocol.WireGeo`, a team with an
origin), so that nodes that declared *different* origins still name the
same target (docs/geography.md).  :class:`Places` is one node's side of
that: its frame, if any, and the two conversions.

* ``xy`` turns a wire position into this node's plane metres.  Records keep
  the wire form, so the same ``WireGeo`` comes back in every status report:
  conversions are cached per position, and a team without an origin never
  reaches pymap3d at all.
* ``wire`` turns plane metres back into what this node sends.  A task the
  lead decomposed at its request's own position goes out with the
  request's ``WireGeo`` itself, not a round trip through the frame, so the
  operator's coordinates travel bit for bit.

A position in the wrong form for this node (metres reaching a node with an
origin: they are in some unknown frame; or a ``WireGeo`` reaching a node
without one) raises :class:`PlaceMismatch`, which the node counts and drops
(``drop.frame_mismatch``) like any other bad record.

Pure: no clock, no I/O.
"""

from __future__ import annotations

import math

from collabtask.geo import Frame, GeoPoint
from collabtask.tasks import ExecutableTask

from ._wire import Num, Place, WireGeo, WireRequest, WireTask, compact, task_from_wire, task_to_wire

__all__ = ["CACHE_SIZE", "METRES", "PlaceMismatch", "Places"]

CACHE_SIZE = 4096
"""Positions whose plane conversion a node remembers (a few per open group)."""


class PlaceMismatch(ValueError):
    """A wire position this node cannot place: metres with an origin, degrees without one."""


class Places:
    """One node's geography: its frame (None: plane metres only) and the wire conversions."""

    __slots__ = ("_cache", "frame")

    def __init__(self, frame: Frame | None = None) -> None:
        self.frame = frame
        self._cache: dict[WireGeo, tuple[float, float]] = {}

    def xy(self, x: Place, y: Num) -> tuple[float, float]:
        """The plane position of a wire position (raises :class:`PlaceMismatch`, ``ValueError``)."""
        if isinstance(x, WireGeo):
            if self.frame is None:
                raise PlaceMismatch("a geographic position, but this node declares no origin")
            hit = self._cache.get(x)
            if hit is None:
                if len(self._cache) >= CACHE_SIZE:
                    self._cache.clear()
                hit = self._cache[x] = self.frame.to_plane(GeoPoint(x.lat, x.lon, x.alt))
            return hit
        if self.frame is not None:
            raise PlaceMismatch("a position in metres, but this node's team declares an origin")
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError("non-finite target location")
        return x, y

    def request_xy(self, request: WireRequest) -> tuple[float, float]:
        """Where ``request``'s target is in this node's plane."""
        return self.xy(request.x, request.y)

    def wire(
        self, x: float, y: float, *, geo: GeoPoint | None = None, near: WireRequest | None = None
    ) -> tuple[Place, Num]:
        """What this node sends for plane position (x, y).

        ``geo`` is the position as the operator gave it, sent as it is;
        ``near`` a request whose own position is reused when (x, y) is where
        it lies (see the module docstring).
        """
        if self.frame is None:
            return compact(float(x)), compact(float(y))
        if (
            geo is None
            and near is not None
            and isinstance(near.x, WireGeo)
            and self.xy(near.x, near.y) == (x, y)
        ):
            return near.x, 0
        if geo is None:
            alt = near.x.alt if near is not None and isinstance(near.x, WireGeo) else None
            geo = self.frame.from_plane(x, y, alt)
        place = WireGeo(geo.lat, geo.lon, compact(geo.alt))
        self._cache.setdefault(place, self.frame.to_plane(geo))
        return place, 0

    def task_from_wire(self, task: WireTask) -> ExecutableTask:
        """An executable task from the wire, at its place in this node's plane."""
        return task_from_wire(task, self.xy(task.x, task.y))

    def task_to_wire(self, task: ExecutableTask, near: WireRequest | None = None) -> WireTask:
        """``task`` as this node sends it (``near``: its group's request, see :meth:`wire`)."""
        if self.frame is None:
            return task_to_wire(task)
        x, y = task.location
        return task_to_wire(task, self.wire(float(x), float(y), near=near))


METRES = Places()
"""The geography of a node whose team declares no origin (shared: it holds no state)."""
