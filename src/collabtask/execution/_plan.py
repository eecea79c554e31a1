"""Plans: the closed-form motion a simulated vehicle flies.

A plan is a list of segments -- arcs (``L``/``R``, radius ``r``), straights
(``S``) and turns in place (``T``) -- walked at a speed held constant between
control ticks.  Every pose is evaluated in closed form from the segment's
start pose (no integration steps), so the state between ticks is exact.
Angles are radians (mathematical convention).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from collabtask.costs import FloatArray
from collabtask.vehicles import dubins_path

__all__ = [
    "Plan",
    "Segment",
    "TrackPoint",
    "advance",
    "cut",
    "dubins_segments",
    "poses_along",
    "seg_size",
    "turn",
    "wrap",
]


@dataclass(frozen=True, slots=True)
class Segment:
    """One piece of a plan.

    ``L``/``R``: arc of ``length`` metres at ``radius`` (left = counter-clockwise);
    ``S``: straight of ``length`` metres; ``T``: turn in place by ``angle`` radians
    (signed) taking ``duration`` seconds.
    """

    kind: str
    length: float = 0.0
    radius: float = 0.0
    angle: float = 0.0
    duration: float = 0.0


@dataclass(frozen=True, slots=True)
class TrackPoint:
    """One sample of a vehicle's track (for figures)."""

    time: float
    x: float
    y: float
    heading: float
    """Degrees."""


def advance(pose: tuple[float, float, float], seg: Segment, s: float) -> tuple[float, float, float]:
    """Pose after ``s`` (metres, or seconds for ``T``) into ``seg`` from ``pose``."""
    x, y, th = pose
    if seg.kind == "S":
        return x + s * math.cos(th), y + s * math.sin(th), th
    if seg.kind == "T":
        frac = s / seg.duration if seg.duration > 0 else 1.0
        return x, y, th + seg.angle * frac
    sign = 1.0 if seg.kind == "L" else -1.0
    r = seg.radius
    dth = sign * s / r
    return (
        x + r * sign * (math.sin(th + dth) - math.sin(th)),
        y + r * sign * (math.cos(th) - math.cos(th + dth)),
        th + dth,
    )


def seg_size(seg: Segment) -> float:
    """How much of a segment there is: metres, or seconds for a turn in place."""
    return seg.duration if seg.kind == "T" else seg.length


class Plan:
    """Segments with their start poses, and a cursor (segment index, progress)."""

    __slots__ = ("index", "poses", "progress", "segments")

    def __init__(self, start: tuple[float, float, float], segments: list[Segment]) -> None:
        self.segments = [s for s in segments if seg_size(s) > 1e-12] or [Segment("S", 0.0)]
        poses = [start]
        for seg in self.segments[:-1]:
            poses.append(advance(poses[-1], seg, seg_size(seg)))
        self.poses = poses
        self.index = 0
        self.progress = 0.0

    def pose(self) -> tuple[float, float, float]:
        return advance(self.poses[self.index], self.segments[self.index], self.progress)

    def remaining(self) -> tuple[float, float]:
        """(moving metres, turn-in-place seconds) left."""
        metres = seconds = 0.0
        for i in range(self.index, len(self.segments)):
            seg = self.segments[i]
            left = seg_size(seg) - (self.progress if i == self.index else 0.0)
            if seg.kind == "T":
                seconds += left
            else:
                metres += left
        return metres, seconds

    def time_to_end(self, speed: float) -> float:
        metres, seconds = self.remaining()
        if metres <= 1e-9:
            return seconds
        return math.inf if speed <= 0 else seconds + metres / speed

    def walk(
        self, speed: float, dt: float, start: tuple[int, float] | None = None
    ) -> tuple[int, float, bool]:
        """Cursor after ``dt`` s at ``speed`` from ``start`` (default: the cursor; not applied).

        ``True`` if the end is reached."""
        i, p = (self.index, self.progress) if start is None else start
        while dt > 0:
            seg = self.segments[i]
            left = seg_size(seg) - p
            rate = 1.0 if seg.kind == "T" else speed
            if rate <= 0:
                return i, p, False
            need = left / rate
            if need > dt:
                return i, p + dt * rate, False
            dt -= need
            if i + 1 == len(self.segments):
                return i, seg_size(seg), True
            i, p = i + 1, 0.0
        return i, p, False

    def pose_at(self, index: int, progress: float) -> tuple[float, float, float]:
        return advance(self.poses[index], self.segments[index], progress)


def wrap(a: float) -> float:
    """Angle in (-pi, pi]."""
    return math.atan2(math.sin(a), math.cos(a))


def dubins_segments(
    start: tuple[float, float, float], goal: tuple[float, float, float], r: float
) -> list[Segment]:
    path = dubins_path(start, goal, r)
    return [
        Segment(w, s, r) if w != "S" else Segment("S", s)
        for w, s in zip(path.word, path.segments, strict=True)
    ]


def poses_along(plan: Plan, ss: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Poses ``ss`` metres (sorted, >= 0) along a turn-free plan from its cursor, vectorised.

    The same poses as ``cut(plan, s)[1]`` for each ``s``, one numpy pass per segment
    instead of a Python walk per distance (the planner asks for ~180 of them).
    """
    xs, ys, ths = np.empty_like(ss), np.empty_like(ss), np.empty_like(ss)
    i, p = plan.index, plan.progress
    x, y, th = plan.pose()
    offset = 0.0
    done = 0
    while done < len(ss):
        seg = plan.segments[i]
        size = seg_size(seg) - p
        last = i + 1 == len(plan.segments)
        end = len(ss) if last else int(np.searchsorted(ss, offset + size, side="right"))
        d = ss[done:end] - offset
        if seg.kind == "S" or seg.kind == "T":
            xs[done:end] = x + d * math.cos(th)
            ys[done:end] = y + d * math.sin(th)
            ths[done:end] = th
        else:
            sign = 1.0 if seg.kind == "L" else -1.0
            dth = sign * d / seg.radius
            xs[done:end] = x + seg.radius * sign * (np.sin(th + dth) - math.sin(th))
            ys[done:end] = y + seg.radius * sign * (math.cos(th) - np.cos(th + dth))
            ths[done:end] = th + dth
        done = end
        if last:
            break
        x, y, th = advance((x, y, th), seg, size)
        offset += size
        i, p = i + 1, 0.0
    return xs, ys, ths


def cut(plan: Plan, metres: float) -> tuple[list[Segment], tuple[float, float, float]]:
    """The first ``metres`` of a (turn-free) plan from its cursor, and the pose there."""
    out: list[Segment] = []
    i, p = plan.index, plan.progress
    left = metres
    while left > 1e-12 and i < len(plan.segments):
        seg = plan.segments[i]
        take = min(seg_size(seg) - p, left)
        if take > 0:
            out.append(Segment(seg.kind, take, seg.radius))
        left -= take
        if left > 1e-12:
            i, p = i + 1, 0.0
        else:
            p += take
    if i >= len(plan.segments):
        i, p = len(plan.segments) - 1, seg_size(plan.segments[-1])
    return out, plan.pose_at(i, p)


def turn(angle: float, rate: float) -> Segment:
    """A turn in place by ``angle`` radians at ``rate`` rad/s (instant if ``rate`` is 0)."""
    return Segment("T", angle=angle, duration=abs(angle) / rate if rate > 0 else 0.0)
