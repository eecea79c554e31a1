"""Flying vehicles: closed-form kinematics and a time-aware controller executor.

Theory of operation
-------------------
The paper's time-aware behaviour controller (Section 4) flies each vehicle
along its corridor so that it crosses the target at the awarded time on the
awarded heading; its vehicles arrived 1-2 s early with a 1-s controller.
:class:`FlightExecutor` is that controller for one simulated vehicle.

Motion is a **plan**: a list of segments -- arcs (``L``/``R``, radius ``r``),
straights (``S``) and turns in place (``T``) -- walked at a speed held
constant between control ticks.  Every pose is evaluated in closed form from
the segment's start pose (no integration steps), so a tick costs a few
trigonometric calls and the state between ticks (what the bidder reads) is
exact.

* **Fixed wing** (``min_speed > 0``, Dubins estimator): the plan to a target
  pose is the shortest Dubins path.  If even ``min_speed`` would be too early,
  the plan is prefixed with an orbit (a partial turn of angle ``phi`` plus
  whole loiter circles, searched over ``phi`` and both turn directions) so
  that the needed speed falls inside ``[min_speed, max_speed]``.  It never
  stops: idle, it loiters on a circle at ``min_speed``.
* **Rotorcraft** (hovering): turn in place, fly straight to the run-in point
  ``approach_distance`` before the target, turn to the heading, run in.  Spare
  time is absorbed by hovering where it is.
* **Ground**: turn in place and drive straight; its road speed is
  ``max_speed / detour_factor`` along the straight line, and (like its
  estimator) any approach heading will do.

Every control tick (:data:`TICK` s of mission time) the controller sets the
commanded speed to *remaining length / remaining time* (less time spent
turning in place), clamped to the kind's limits and to an acceleration limit;
the acceleration limit is the drift the feedback corrects.  When the end of
the plan falls inside the coming tick the crossing time is computed exactly
(remaining length / speed) and a callback is set at that instant, so the
reported time and heading are the crossing's own, not a tick's.  After the
crossing the vehicle egresses straight along its heading for a corridor
length (or the task's duration, if longer) and then takes the next queued
assignment (earliest time first), or idles.

Fuel burns at ``burn_rate`` while moving and ``burn_idle`` while loitering or
hovering; a task's ``consumes`` leaves the payload when it is performed.
:attr:`FlightExecutor.state` is the live :class:`~collabtask.vehicles.VehicleState`
its bidder reads at every bid.

Angles inside are radians (mathematical convention); the public API
(``VehicleState``, award values, ``perform``) uses degrees.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from collabtask.tasks import Bidder, ExecutableTask
from collabtask.vehicles import VehicleKind, VehicleState, dubins_lengths, dubins_path

from ._executor import ExecutorHost, default_bidder, vehicle_kind_of
from ._scenario import Vehicle

__all__ = ["TICK", "FlightExecutor", "Segment", "TrackPoint"]

TICK = 0.25
"""Control period, seconds of mission time (the paper's controller ran at 1 s)."""

_TRACK_STEP = 1.0
# Seconds between track samples while no control tick runs (loiter, egress).
_HOLD = 10.0
# An idle fixed wing holds its course this long before it starts to loiter.
_CORRIDOR_TIME = 10.0
# Egress straight along the crossing heading: this many seconds of flight ...
_CORRIDOR_MIN = 500.0
# ... and at least this many metres (fixed wings: at least two turn radii).
_ORBIT_PHIS = np.linspace(0.0, 2.0 * math.pi, 36, endpoint=False)
_FREE_HEADINGS = np.radians(np.arange(0.0, 360.0, 10.0))
_TWO_PI = 2.0 * math.pi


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


def _advance(
    pose: tuple[float, float, float], seg: Segment, s: float
) -> tuple[float, float, float]:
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


def _size(seg: Segment) -> float:
    """How much of a segment there is: metres, or seconds for a turn in place."""
    return seg.duration if seg.kind == "T" else seg.length


class _Plan:
    """Segments with their start poses, and a cursor (segment index, progress)."""

    __slots__ = ("index", "poses", "progress", "segments")

    def __init__(self, start: tuple[float, float, float], segments: list[Segment]) -> None:
        self.segments = [s for s in segments if _size(s) > 1e-12] or [Segment("S", 0.0)]
        poses = [start]
        for seg in self.segments[:-1]:
            poses.append(_advance(poses[-1], seg, _size(seg)))
        self.poses = poses
        self.index = 0
        self.progress = 0.0

    def pose(self) -> tuple[float, float, float]:
        return _advance(self.poses[self.index], self.segments[self.index], self.progress)

    def remaining(self) -> tuple[float, float]:
        """(moving metres, turn-in-place seconds) left."""
        metres = seconds = 0.0
        for i in range(self.index, len(self.segments)):
            seg = self.segments[i]
            left = _size(seg) - (self.progress if i == self.index else 0.0)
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

    def walk(self, speed: float, dt: float) -> tuple[int, float, bool]:
        """Cursor after ``dt`` seconds at ``speed`` (not applied); ``True`` if the end is reached."""
        i, p = self.index, self.progress
        while dt > 0:
            seg = self.segments[i]
            left = _size(seg) - p
            rate = 1.0 if seg.kind == "T" else speed
            if rate <= 0:
                return i, p, False
            need = left / rate
            if need > dt:
                return i, p + dt * rate, False
            dt -= need
            if i + 1 == len(self.segments):
                return i, _size(seg), True
            i, p = i + 1, 0.0
        return i, p, False

    def pose_at(self, index: int, progress: float) -> tuple[float, float, float]:
        return _advance(self.poses[index], self.segments[index], progress)


@dataclass(slots=True)
class _Job:
    task_id: str
    task: ExecutableTask
    time: float | None
    heading: float | None
    """Degrees, or ``None``: any."""


def _wrap(a: float) -> float:
    """Angle in (-pi, pi]."""
    return math.atan2(math.sin(a), math.cos(a))


class FlightExecutor:
    """A simulated vehicle that flies (or drives) its kinematics to hit each assigned time.

    Implements :class:`collabtask.sim.VehicleExecutor`; register it in
    :data:`collabtask.sim.EXECUTORS` or let the simulator use it for every
    packaged kind (its default).
    """

    def __init__(self, vehicle: Vehicle, host: ExecutorHost, *, tick: float = TICK) -> None:
        kind = vehicle_kind_of(vehicle)
        if kind is None:
            raise ValueError(f"vehicle {vehicle.id!r}: kind {vehicle.kind!r} has no kinematics")
        self.kind: VehicleKind = kind
        self._host = host
        self._tick = tick
        self.fixed_wing = kind.min_speed > 0 and kind.min_turn_radius > 0
        self.ground = kind.estimator == "ground"
        self.vmax = kind.max_speed / (kind.detour_factor if self.ground else 1.0)
        self.vmin = kind.min_speed if self.fixed_wing else 0.0
        self.radius = kind.min_turn_radius
        # Acceleration limit: jets change speed slower (relative to their range) than multirotors.
        self.accel = (0.2 if self.fixed_wing else 0.5) * kind.max_speed
        full = VehicleState.full(kind, *vehicle.at)
        self._fuel = full.fuel if vehicle.fuel is None else float(vehicle.fuel)
        self.payload: dict[str, float] = (
            dict(vehicle.payload) if vehicle.payload else dict(full.payload)
        )
        x, y, h = vehicle.at
        self._speed = self.vmax if self.fixed_wing else 0.0  # aircraft start en route
        self._t0 = host.now
        self._plan = _Plan((x, y, math.radians(h)), [])
        self._burn = 0.0
        self._mode = "idle"
        self._job: _Job | None = None
        self._queue: list[_Job] = []
        self._gen = 0
        self._stopped = False
        self.track: list[TrackPoint] = [TrackPoint(self._t0, x, y, h % 360.0)]
        self.crossings: list[tuple[str, float, float, float, float]] = []
        """``(task_id, time, x, y, heading)`` of every crossing performed."""
        self._idle()
        self._bidder = default_bidder(vehicle, lambda: host.now, state=lambda: self.state)

    # -------------------------------------------------------------- VehicleExecutor

    @property
    def bidder(self) -> Bidder | None:
        return self._bidder

    @property
    def state(self) -> VehicleState:
        """Where the vehicle is now and what it has left (what its bidder reads)."""
        now = self._host.now
        x, y, th = self._pose_at(now)
        fuel = max(self._fuel - self._burn * (now - self._t0), 0.0)
        return VehicleState(x, y, math.degrees(th) % 360.0, fuel, self.payload, time=now)

    @property
    def mode(self) -> str:
        """``"idle"``, ``"approach"`` or ``"egress"``."""
        return self._mode

    def assigned(self, task_id: str, task: ExecutableTask, values: Mapping[str, float]) -> None:
        job = _Job(task_id, task, values.get("time"), values.get("heading"))
        self._queue = [j for j in self._queue if j.task_id != task_id]
        current = self._job
        if self._mode == "approach" and current is not None and current.task_id != task_id:
            if _when(job) < _when(current):  # a more urgent task: fly it first
                self._queue.append(current)
                self._approach(job)
            else:
                self._queue.append(job)
        elif self._mode == "egress":
            self._queue.append(job)
        else:
            self._approach(job)  # idle, or a re-award of the current task (re-plan)
        self._queue.sort(key=_when)

    def released(self, task_id: str, reason: str) -> None:
        self._queue = [j for j in self._queue if j.task_id != task_id]
        if self._mode == "approach" and self._job is not None and self._job.task_id == task_id:
            self._next()

    def stop(self) -> None:
        self._sync(self._host.now)
        self._stopped = True
        self._set_motion(_Plan(self._plan.pose(), []), 0.0, False)
        self._queue.clear()
        self._job = None
        self._gen += 1

    # -------------------------------------------------------------- tracks

    def track_until(self, until: float) -> list[TrackPoint]:
        """The track so far, plus samples of the current motion up to ``until`` (not stored)."""
        if self._stopped:
            return list(self.track)
        extra = []
        t = self.track[-1].time + _TRACK_STEP
        while t < until:
            x, y, th = self._pose_at(t)
            extra.append(TrackPoint(t, x, y, math.degrees(th) % 360.0))
            t += _TRACK_STEP
        return self.track + extra

    # -------------------------------------------------------------- motion

    def _pose_at(self, t: float) -> tuple[float, float, float]:
        i, p, _ = self._plan.walk(self._speed, t - self._t0)
        return self._plan.pose_at(i, p)

    def _sync(self, now: float) -> None:
        """Move the plan's cursor, fuel and track to ``now``."""
        dt = now - self._t0
        if dt <= 0:
            return
        t = self.track[-1].time + _TRACK_STEP
        while t < now - 1e-9:
            x, y, th = self._pose_at(t)
            self.track.append(TrackPoint(t, x, y, math.degrees(th) % 360.0))
            t += _TRACK_STEP
        i, p, _ = self._plan.walk(self._speed, dt)
        self._plan.index, self._plan.progress = i, p
        self._fuel = max(self._fuel - self._burn * dt, 0.0)
        self._t0 = now
        x, y, th = self._plan.pose()
        self.track.append(TrackPoint(now, x, y, math.degrees(th) % 360.0))

    def _set_motion(self, plan: _Plan, speed: float, moving: bool) -> None:
        self._plan = plan
        self._speed = speed
        self._burn = self.kind.burn_rate if moving else self.kind.burn_idle

    def _idle(self) -> None:
        self._mode = "idle"
        self._job = None
        self._gen += 1
        pose = self._plan.pose()
        if not self.fixed_wing:
            self._set_motion(_Plan(pose, []), 0.0, False)
            return
        # It cannot stop.  It first holds its course at its speed (an aircraft
        # arriving in the area is en route, and its latest bid assumed this
        # pose), then loiters left on a circle at min speed (closed form, no ticks).
        speed = max(self._speed, self.vmin)
        if speed > self.vmin:
            hold = Segment("S", speed * _HOLD)
            self._set_motion(_Plan(pose, [hold]), speed, True)
            gen = self._gen
            self._host.call_at(self._host.now + _HOLD, functools.partial(self._loiter, gen=gen))
        else:
            self._loiter(self._host.now, self._gen)

    def _loiter(self, now: float, gen: int) -> None:
        if gen != self._gen or self._stopped:
            return
        self._sync(now)
        orbit = Segment("L", 1e15, self.radius)
        self._set_motion(_Plan(self._plan.pose(), [orbit]), self.vmin, False)

    def _next(self) -> None:
        if self._queue:
            self._approach(self._queue.pop(0))
        else:
            self._sync(self._host.now)
            self._idle()

    def _approach(self, job: _Job) -> None:
        now = self._host.now
        self._sync(now)
        self._mode = "approach"
        self._job = job
        self._replan(now)
        self._control(now, self._gen)

    def _replan(self, now: float) -> None:
        job = self._job
        assert job is not None
        start = self._plan.pose()
        speed = max(self._speed, self.vmin)
        if self.fixed_wing:
            plan = self._fixed_wing_plan(start, job, now)
        else:
            plan = self._straight_plan(start, job)
        self._set_motion(plan, speed, True)
        self._gen += 1

    def _goal_heading(self, start: tuple[float, float, float], job: _Job) -> float:
        if job.heading is not None and not self.ground:
            return math.radians(job.heading)
        tx, ty = job.task.location
        if self.fixed_wing:
            lengths = dubins_lengths(start, (tx, ty), _FREE_HEADINGS, self.radius)
            return float(_FREE_HEADINGS[int(np.argmin(lengths))])
        if math.hypot(tx - start[0], ty - start[1]) < 1e-9:
            return start[2]
        return math.atan2(ty - start[1], tx - start[0])

    def _fixed_wing_plan(self, start: tuple[float, float, float], job: _Job, now: float) -> _Plan:
        tx, ty = job.task.location
        goal = (tx, ty, self._goal_heading(start, job))
        r = self.radius
        direct = dubins_path(start, goal, r)
        segs = [
            Segment(w, s, r) if w != "S" else Segment("S", s)
            for w, s in zip(direct.word, direct.segments, strict=True)
        ]
        if job.time is None or job.time - now <= 0:
            return _Plan(start, segs)
        span = job.time - now
        # Keep a speed margin either side so the feedback can correct drift.
        lo = self.vmin + 0.05 * (self.vmax - self.vmin)
        hi = self.vmax - 0.02 * (self.vmax - self.vmin)
        if direct.length >= lo * span:
            return _Plan(start, segs)
        # Too early even at min speed: orbit first (a partial turn plus whole
        # circles), choosing the orbit that puts the speed nearest a low cruise.
        prefer = (lo + 0.3 * (hi - lo)) * span
        circle = _TWO_PI * r
        best: tuple[float, str, float, list[Segment]] | None = None
        for word in ("L", "R"):
            for phi in _ORBIT_PHIS:
                pre = Segment(word, float(phi) * r, r)
                pose = _advance(start, pre, pre.length)
                path = dubins_path(pose, goal, r)
                base = pre.length + path.length
                k = max(0, math.ceil((lo * span - base) / circle))
                length = base + k * circle
                if length > hi * span:
                    score = length - hi * span + 1e9  # infeasible: least-too-long
                else:
                    score = abs(length - prefer)
                if best is None or score < best[0]:
                    rest = [
                        Segment(w, s, r) if w != "S" else Segment("S", s)
                        for w, s in zip(path.word, path.segments, strict=True)
                    ]
                    best = (score, word, pre.length + k * circle, rest)
        assert best is not None
        _, word, orbit, rest = best
        return _Plan(start, [Segment(word, orbit, r), *rest])

    def _straight_plan(self, start: tuple[float, float, float], job: _Job) -> _Plan:
        tx, ty = job.task.location
        h = self._goal_heading(start, job)
        run_in = 0.0 if self.ground else self.kind.approach_distance
        px, py = tx - run_in * math.cos(h), ty - run_in * math.sin(h)
        leg = math.hypot(px - start[0], py - start[1])
        rate = math.radians(self.kind.turn_rate)
        segs: list[Segment] = []
        heading = start[2]
        if leg > 1e-9:
            bearing = math.atan2(py - start[1], px - start[0])
            segs.append(self._turn(_wrap(bearing - heading), rate))
            segs.append(Segment("S", leg))
            heading = bearing
        if not self.ground:
            segs.append(self._turn(_wrap(h - heading), rate))
            segs.append(Segment("S", run_in))
        return _Plan(start, segs)

    @staticmethod
    def _turn(angle: float, rate: float) -> Segment:
        return Segment("T", angle=angle, duration=abs(angle) / rate if rate > 0 else 0.0)

    def _control(self, now: float, gen: int) -> None:
        """One control tick: set the speed for the coming tick, or time the crossing."""
        if gen != self._gen or self._mode != "approach" or self._stopped:
            return
        self._sync(now)
        job = self._job
        assert job is not None
        plan = self._plan
        metres, turning = plan.remaining()
        if metres <= 1e-9 and turning <= 1e-9:
            self._cross(now)
            return
        if job.time is None:
            wanted = self.vmax
        else:
            left = job.time - now - turning
            wanted = metres / left if left > 1e-9 else math.inf
            if (
                not self.fixed_wing
                and wanted < 0.6 * self.vmax
                and plan.index == 0
                and plan.progress == 0
            ):
                wanted = 0.0  # hover (or wait) here until flying at a good speed is on time
        step = self.accel * self._tick
        speed = min(max(wanted, self.vmin), self.vmax)
        speed = min(max(speed, self._speed - step), self._speed + step)
        self._speed = speed
        self._burn = self.kind.burn_rate if speed > 0 else self.kind.burn_idle
        to_end = plan.time_to_end(speed)
        if to_end <= self._tick:
            self._host.call_at(now + to_end, functools.partial(self._arrive, gen=gen))
        else:
            self._host.call_at(now + self._tick, functools.partial(self._control, gen=gen))

    def _arrive(self, now: float, gen: int) -> None:
        if gen != self._gen or self._mode != "approach" or self._stopped:
            return
        self._sync(now)
        plan = self._plan
        # The cursor may stop a hair short of the end in floating point: snap.
        plan.index = len(plan.segments) - 1
        plan.progress = _size(plan.segments[-1])
        self._cross(now)

    def _cross(self, now: float) -> None:
        job = self._job
        assert job is not None
        x, y, th = self._plan.pose()
        heading = math.degrees(th) % 360.0
        self.crossings.append((job.task_id, now, x, y, heading))
        for item, amount in job.task.consumes.items():
            self.payload[item] = self.payload.get(item, 0.0) - amount
        self._job = None
        self._mode = "egress"
        speed = max(self._speed, self.vmin, 0.6 * self.vmax if not self.fixed_wing else 0.0)
        length = max(_CORRIDOR_TIME * speed, _CORRIDOR_MIN, 2 * self.radius)
        length = max(length, speed * job.task.duration)
        self._set_motion(_Plan((x, y, th), [Segment("S", length)]), speed, True)
        self._gen += 1
        gen = self._gen
        self._host.call_at(now + length / speed, functools.partial(self._egressed, gen=gen))
        self._host.perform(job.task_id, heading=heading)

    def _egressed(self, now: float, gen: int) -> None:
        if gen != self._gen or self._stopped:
            return
        self._sync(now)
        self._next()


def _when(job: _Job) -> float:
    return job.time if job.time is not None else -math.inf
