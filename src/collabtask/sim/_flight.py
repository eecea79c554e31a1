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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from collabtask.costs import CostFunction, FloatArray
from collabtask.tasks import Bidder, Commitment, ExecutableTask
from collabtask.vehicles import VehicleKind, VehicleState, dubins_lengths, dubins_path
from collabtask.vehicles._dubins import _words

from ._executor import ExecutorHost, default_bidder, vehicle_kind_of
from ._scenario import Vehicle

__all__ = ["REACTION", "TICK", "FlightExecutor", "Segment", "TrackPoint"]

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
REACTION = 1.5
"""Seconds between a bid and the award it may win, as the bid assumes.

The node's lead collects bids for ``NodeConfig.t_bid`` (1 s by default) before
it awards, and the vehicle keeps flying meanwhile.  A bid is computed from the
pose the vehicle will have this long after ``now`` on its current motion (see
:attr:`FlightExecutor.bid_state`); the executor offers that motion as the
first leg of every plan, so the bid's path stays flyable if the award comes
within this time."""
_SPEED_UP_MARGIN = 0.25
# Seconds added to a bid's start on top of the time lost reaching full speed.
_ARC_PHIS = np.linspace(0.0, 2.0 * math.pi, 73)[1:-1]
# Turn-away angles for path stretching (the arc families of the planner).
_STRAIGHTS = 160
# Straight-first distances sampled by the planner (0 .. the longest usable length).
# A plan predicted more than this many seconds late or early is reported as a failure.
_LATE_OK = 0.3
_DRIFT_OK = 1.0
"""Time error (s) a re-plan during the approach flies rather than give the task back."""
_CHAIN_WAIT = 5.0
"""After a bid chained behind its pending tasks, how long a crossing skips the corridor
egress (the award of that bid may still come)."""
_REFINE_PAIRS = 8
"""Neighbouring samples the planner bisects between when no sampled length fits."""
_REFINE_STEPS = 14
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

    def walk(
        self, speed: float, dt: float, start: tuple[int, float] | None = None
    ) -> tuple[int, float, bool]:
        """Cursor after ``dt`` s at ``speed`` from ``start`` (default: the cursor; not applied).

        ``True`` if the end is reached."""
        i, p = (self.index, self.progress) if start is None else start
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


def _dubins_many(
    xs: FloatArray, ys: FloatArray, ths: FloatArray, goal: tuple[float, float, float], r: float
) -> FloatArray:
    """Shortest Dubins length (m) from each start pose to one goal pose (vectorised over starts)."""
    dx, dy = goal[0] - xs, goal[1] - ys
    d = np.hypot(dx, dy) / r
    phi = np.where(d > 0, np.arctan2(dy, dx), 0.0)
    alpha = np.mod(ths - phi, _TWO_PI)
    beta = np.mod(goal[2] - phi, _TWO_PI)
    t, p, q = _words(alpha, beta, d)
    return np.asarray(np.nanmin(t + p + q, axis=0) * r, dtype=np.float64)


def _dubins_segments(
    start: tuple[float, float, float], goal: tuple[float, float, float], r: float
) -> list[Segment]:
    path = dubins_path(start, goal, r)
    return [
        Segment(w, s, r) if w != "S" else Segment("S", s)
        for w, s in zip(path.word, path.segments, strict=True)
    ]


def _poses_along(plan: _Plan, ss: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Poses ``ss`` metres (sorted, >= 0) along a turn-free plan from its cursor, vectorised.

    The same poses as ``_cut(plan, s)[1]`` for each ``s``, one numpy pass per segment
    instead of a Python walk per distance (the planner asks for ~180 of them).
    """
    xs, ys, ths = np.empty_like(ss), np.empty_like(ss), np.empty_like(ss)
    i, p = plan.index, plan.progress
    x, y, th = plan.pose()
    offset = 0.0
    done = 0
    while done < len(ss):
        seg = plan.segments[i]
        size = _size(seg) - p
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
        x, y, th = _advance((x, y, th), seg, size)
        offset += size
        i, p = i + 1, 0.0
    return xs, ys, ths


def _cut(plan: _Plan, metres: float) -> tuple[list[Segment], tuple[float, float, float]]:
    """The first ``metres`` of a (turn-free) plan from its cursor, and the pose there."""
    out: list[Segment] = []
    i, p = plan.index, plan.progress
    left = metres
    while left > 1e-12 and i < len(plan.segments):
        seg = plan.segments[i]
        take = min(_size(seg) - p, left)
        if take > 0:
            out.append(Segment(seg.kind, take, seg.radius))
        left -= take
        if left > 1e-12:
            i, p = i + 1, 0.0
        else:
            p += take
    if i >= len(plan.segments):
        i, p = len(plan.segments) - 1, _size(plan.segments[-1])
    return out, plan.pose_at(i, p)


class FlightExecutor:
    """A simulated vehicle that flies (or drives) its kinematics to hit each assigned time.

    Implements :class:`collabtask.sim.VehicleExecutor`; register it in
    :data:`collabtask.sim.EXECUTORS` or let the simulator use it for every
    packaged kind (its default).  ``reaction`` is how far ahead of ``now`` its
    bids start (:data:`REACTION`).
    """

    def __init__(
        self,
        vehicle: Vehicle,
        host: ExecutorHost,
        *,
        tick: float = TICK,
        reaction: float = REACTION,
    ) -> None:
        kind = vehicle_kind_of(vehicle)
        if kind is None:
            raise ValueError(f"vehicle {vehicle.id!r}: kind {vehicle.kind!r} has no kinematics")
        self.kind: VehicleKind = kind
        self._host = host
        self._tick = tick
        self.reaction = reaction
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
        self._switch: float | None = None
        """When an idle fixed wing slows to ``min_speed`` (end of its hold), if pending."""
        self._egress_end = -math.inf
        self.chained_bid = -math.inf
        """When it last bid from after its pending tasks (the bid assumes no egress)."""
        self._mode = "idle"
        self._job: _Job | None = None
        self._queue: list[_Job] = []
        self._gen = 0
        self._stopped = False
        self.track: list[TrackPoint] = [TrackPoint(self._t0, x, y, h % 360.0)]
        self.crossings: list[tuple[str, float, float, float, float]] = []
        """``(task_id, time, x, y, heading)`` of every crossing performed."""
        self.failures: list[tuple[str, float, str]] = []
        """``(task_id, time, reason)`` of every assignment it gave back (ExecutionFailed)."""
        self._idle()
        estimator = default_bidder(vehicle, lambda: host.now, state=lambda: self.bid_state)
        self._bidder = _FlyableBidder(estimator, self) if self.fixed_wing else estimator
        self._family_cache: tuple[Any, dict[Any, tuple[FloatArray, list[tuple[str, float]]]]] = (
            None,
            {},
        )
        """The last path families :meth:`flyable` sampled (a group's tasks share a target)."""

    # -------------------------------------------------------------- VehicleExecutor

    @property
    def bidder(self) -> Bidder | None:
        return self._bidder

    @property
    def state(self) -> VehicleState:
        """Where the vehicle is now and what it has left."""
        now = self._host.now
        x, y, th = self._pose_at(now)
        fuel = max(self._fuel - self._burn * (now - self._t0), 0.0)
        return VehicleState(x, y, math.degrees(th) % 360.0, fuel, self.payload, time=now)

    @property
    def speed(self) -> float:
        """Its speed now (m/s): 0 while a vehicle that can stop is stopped."""
        if self._switch is not None and self._host.now >= self._switch:
            return self.vmin
        return self._speed

    @property
    def bid_state(self) -> VehicleState:
        """What its bidder reads: where it can start a new task at full speed, and when.

        That is the pose :attr:`reaction` s ahead on the current motion, at
        the time it would have been there at full speed.

        The award comes ``t_bid`` after the bid and the vehicle keeps flying
        meanwhile (a fixed wing cannot stop), so a bid from the pose at
        ``now`` would promise arrivals the vehicle can no longer make.  The
        predicted pose is on the motion the vehicle is committed to (its hold
        and loiter, or its egress), which the planner offers as a prefix of
        every plan (:meth:`_stretch`).  During an egress the vehicle is free
        only at the egress's end.
        """
        now = self._host.now
        t = now + self.reaction
        if self._mode == "egress":
            t = max(t, self._egress_end)
        x, y, th = self._pose_at(min(t, self._egress_end) if self._egress_cap() else t)
        fuel = max(self._fuel - self._burn * (t - self._t0), 0.0)
        # The estimator flies from the state's time at full speed: the state's
        # time is when the vehicle would be there had it been at full speed,
        # i.e. plus the time lost accelerating from the speed it will have.
        if self._mode == "egress" and not self.fixed_wing:
            v = 0.0
        elif self._switch is not None and t > self._switch:
            v = self.vmin
        else:
            v = self._speed
        lag = (self.vmax - v) ** 2 / (2.0 * self.accel * self.vmax) + _SPEED_UP_MARGIN
        return VehicleState(x, y, math.degrees(th) % 360.0, fuel, self.payload, time=t + lag)

    def _egress_cap(self) -> bool:
        # A vehicle that can stop stops at the end of its egress.
        return self._mode == "egress" and not self.fixed_wing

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

    def _cursor_at(self, t: float) -> tuple[int, float]:
        """Plan cursor at ``t`` on the current motion (the idle slow-down included)."""
        plan = self._plan
        start = (plan.index, plan.progress)
        if self._switch is not None and t > self._switch:
            i, p, _ = plan.walk(self._speed, self._switch - self._t0, start)
            i, p, _ = plan.walk(self.vmin, t - self._switch, (i, p))
            return i, p
        i, p, _ = plan.walk(self._speed, t - self._t0, start)
        return i, p

    def _pose_at(self, t: float) -> tuple[float, float, float]:
        return self._plan.pose_at(*self._cursor_at(t))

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
        if self._switch is not None and now >= self._switch:
            # The hold ended: fuel at the moving rate until then, loitering after.
            self._fuel = max(self._fuel - self._burn * (self._switch - self._t0), 0.0)
            self._plan.index, self._plan.progress = self._cursor_at(self._switch)
            self._t0 = self._switch
            self._switch = None
            self._speed = self.vmin
            self._burn = self.kind.burn_idle
            dt = now - self._t0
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
        self._switch = None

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
        # pose), then loiters left on a circle at min speed.  Both are one
        # plan, so a bid's predicted pose lies on the geometry it will fly.
        speed = max(self._speed, self.vmin)
        orbit = Segment("L", 1e15, self.radius)
        if speed > self.vmin:
            self._set_motion(_Plan(pose, [Segment("S", speed * _HOLD), orbit]), speed, True)
            self._switch = self._host.now + _HOLD
        else:
            self._set_motion(_Plan(pose, [orbit]), self.vmin, False)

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
        if self._replan(now):
            self._control(now, self._gen)

    def _replan(self, now: float, *, tolerance: float = _LATE_OK) -> bool:
        """Plan the current job from the current motion; ``False``: it failed instead.

        ``tolerance``: the time error (s) it flies rather than give the job back.
        """
        job = self._job
        assert job is not None
        start = self._plan.pose()
        speed = max(self._speed, self.vmin)
        if self.fixed_wing:
            plan, error = self._fixed_wing_plan(start, job, now)
        else:
            plan = self._straight_plan(start, job)
            error = self._hover_error(plan, job, now)
        if error > tolerance:
            self._fail(now, f"cannot cross on time: {error:.1f} s late")
            return False
        if error < -tolerance:
            self._fail(now, f"cannot lose enough time: {-error:.1f} s early")
            return False
        self._set_motion(plan, speed, True)
        self._gen += 1
        return True

    def _fail(self, now: float, reason: str) -> None:
        """Give the job back (``ExecutionFailed``: the node re-offers it) and move on."""
        job = self._job
        assert job is not None
        self.failures.append((job.task_id, now, reason))
        self._job = None
        self._gen += 1
        self._next()
        fail = getattr(self._host, "fail", None)
        if fail is not None:
            fail(job.task_id, reason)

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

    def _reach(self, v: float, span: float) -> float:
        """Metres covered in ``span`` s changing speed from the current one to ``v`` at the limit."""
        v0 = self._speed
        ramp = abs(v - v0) / self.accel
        if ramp >= span:
            end = v0 + math.copysign(self.accel * span, v - v0)
            return 0.5 * (v0 + end) * span
        return v * span - 0.5 * (v - v0) * ramp

    def _fixed_wing_plan(
        self, start: tuple[float, float, float], job: _Job, now: float
    ) -> tuple[_Plan, float]:
        """The plan to the job's pose, and its predicted time error (s; > 0: late)."""
        tx, ty = job.task.location
        goal = (tx, ty, self._goal_heading(start, job))
        if job.time is None or job.time - now <= 0:
            plan = _Plan(start, _dubins_segments(start, goal, self.radius))
            if job.time is None:
                return plan, 0.0
            # Its time has passed (e.g. queued behind a task at the same time): late.
            return plan, now - job.time + plan.remaining()[0] / self.vmax
        segs, error = self._stretch(start, goal, job.time - now)
        return _Plan(start, segs), error

    def _stretch(
        self, start: tuple[float, float, float], goal: tuple[float, float, float], span: float
    ) -> tuple[list[Segment], float]:
        """A path from ``start`` to ``goal`` whose length can be flown in exactly ``span`` s.

        A fixed wing can fly any length from its shortest Dubins length up
        (the paper's Section 4 controller stretches the path or loiters), but
        not every path family reaches every length: the Dubins length jumps
        where the goal passes from ahead to behind.  So the planner samples
        several one-parameter families -- continue the committed motion (the
        hold or loiter the bid assumed) for ``s`` metres, fly straight for
        ``d``, or turn away left or right by ``phi`` -- each followed by the
        shortest Dubins path, plus whole circles at the start (each returns to
        the start pose), and keeps the length nearest a comfortable cruise
        that the speed limits and acceleration can fly in ``span``.  The
        controller then absorbs the rest by speed.  Returns the segments and
        the predicted time error (0 when some length fits).
        """
        r = self.radius
        circle = _TWO_PI * r
        lmin, lmax, lpref = self._lengths(span)
        base, tags = self._candidates(start, goal, lmax)
        kmin = np.maximum(np.ceil((lmin - base) / circle), 0.0)
        kmax = np.floor((lmax - base) / circle)
        fits = kmin <= kmax
        k = np.clip(np.round((lpref - base) / circle), kmin, np.maximum(kmax, kmin))
        length = base + k * circle
        refined = None if fits.any() else self._refine(start, goal, base, tags, lmin, lmax, lpref)
        if refined is not None:
            # A length between two samples of one family fits: fly that one.
            best = len(tags)
            tags = [*tags, refined[:2]]
            k = np.append(k, refined[2])
            error = 0.0
        elif fits.any():
            score = np.where(fits, np.abs(length - lpref), np.inf)
            best = int(np.argmin(score))
            error = 0.0
        else:
            # Nothing fits: the least-wrong length (too short: early; too long: late).
            short = base + np.maximum(kmin - 1.0, 0.0) * circle
            early = np.where(short < lmin, (lmin - short) / max(self.vmin, 1e-9), np.inf)
            late = (np.maximum(base + np.maximum(kmin, 0.0) * circle, base) - lmax) / self.vmax
            late = np.where(late > 0, late, np.inf)
            best = int(np.argmin(np.minimum(early, late)))
            if early[best] < late[best]:
                k[best] = max(kmin[best] - 1.0, 0.0)
                error = -float(early[best])
            else:
                k[best] = kmin[best]
                error = float(late[best])
        family, amount = tags[best]
        segs: list[Segment] = []
        if k[best] > 0:
            segs.append(Segment("L", float(k[best]) * circle, r))
        if family == "C":
            prefix, pose = _cut(self._plan, amount)
        elif family == "S":
            prefix = [Segment("S", amount)]
            pose = _advance(start, prefix[0], amount)
        else:
            prefix = [Segment(family, amount, r)]
            pose = _advance(start, prefix[0], amount)
        return [*segs, *prefix, *_dubins_segments(pose, goal, r)], error

    def _family_lengths(
        self,
        family: str,
        amounts: FloatArray,
        start: tuple[float, float, float],
        goal: tuple[float, float, float],
    ) -> FloatArray:
        """Lengths (m) of members of one path family: prefix, then the shortest Dubins path."""
        r = self.radius
        x0, y0, th0 = start
        if family == "C":
            order = np.argsort(amounts)
            xs, ys, ths = np.empty_like(amounts), np.empty_like(amounts), np.empty_like(amounts)
            xs[order], ys[order], ths[order] = _poses_along(self._plan, amounts[order])
        elif family == "S":
            xs, ys = x0 + amounts * math.cos(th0), y0 + amounts * math.sin(th0)
            ths = np.full_like(amounts, th0)
        else:
            sign = 1.0 if family == "L" else -1.0
            dth = sign * amounts / r
            xs = x0 + r * sign * (np.sin(th0 + dth) - math.sin(th0))
            ys = y0 + r * sign * (math.cos(th0) - np.cos(th0 + dth))
            ths = th0 + dth
        return amounts + _dubins_many(xs, ys, ths, goal, r)

    def _refine(
        self,
        start: tuple[float, float, float],
        goal: tuple[float, float, float],
        base: FloatArray,
        tags: list[tuple[str, float]],
        lmin: float,
        lmax: float,
        lpref: float,
    ) -> tuple[str, float, float] | None:
        """A family member between two samples whose length fits, by bisection; None if none.

        Each family's length is continuous in its parameter between the jumps
        of the Dubins length, so when the window of lengths that can be flown
        in time lies between two neighbouring samples (modulo whole circles),
        bisecting the parameter finds a member that fits -- unless a jump lies
        between them.  All such pairs of a family are bisected at once.
        Returns ``(family, amount, circles)``.
        """
        circle = _TWO_PI * self.radius
        lo, hi = np.minimum(base[:-1], base[1:]), np.maximum(base[:-1], base[1:])
        families = np.array([t[0] for t in tags])
        amounts = np.array([t[1] for t in tags])
        same = _same_family(tags)
        # Whole circles k so that [lo, hi] + k * circle reaches into [lmin, lmax].
        k = np.maximum(np.ceil((lmin - hi) / circle), 0.0)
        bracket = np.flatnonzero(same & (lo + k * circle <= lmax) & (hi + k * circle >= lmin))
        for family in dict.fromkeys(families[bracket]):
            js = bracket[families[bracket] == family][:_REFINE_PAIRS]
            kk = k[js]
            target = min(max(lpref, lmin), lmax) - kk * circle
            a, b = amounts[js].copy(), amounts[js + 1].copy()
            fa = base[js] - target
            for _ in range(_REFINE_STEPS):
                m = 0.5 * (a + b)
                length = self._family_lengths(str(family), m, start, goal)
                ok = np.flatnonzero((lmin <= length + kk * circle) & (length + kk * circle <= lmax))
                if len(ok):
                    return str(family), float(m[ok[0]]), float(kk[ok[0]])
                low = (length - target) * fa > 0
                a, fa = np.where(low, m, a), np.where(low, length - target, fa)
                b = np.where(low, b, m)
        return None

    def flyable(
        self,
        target: tuple[float, float],
        times: FloatArray,
        headings: FloatArray,
        ask: npt.NDArray[np.bool_] | None = None,
        after: tuple[tuple[float, float, float], float] | None = None,
    ) -> npt.NDArray[np.bool_]:
        """Which (time, heading) crossings of ``target`` its planner can fly, from the bid state.

        A fixed wing cannot fly every length: from close range the shortest
        path to a heading may be too long to fly slowly enough *and* too short
        to stretch without a whole loop, so some times the Dubins estimate
        calls feasible are not.  Only lengths under ``circle * vmin / (vmax -
        vmin)`` can leave such gaps, and only times within one loop of the
        earliest, so only those points are planned (as :meth:`_stretch` would
        when the award comes, from where the bid assumes it starts); a time
        before that start is not flyable.  ``ask`` (same shape as the result)
        limits the planning to those points; the others are returned True.
        ``after``: plan instead from a later start, ``(x, y, heading in
        degrees)`` at a mission time, flying straight on at minimum speed --
        where a vehicle is once it has crossed its last pending task and
        dwelt there (the bid chained behind its pending tasks).
        """
        out = np.ones((len(times), len(headings)), dtype=bool)
        circle = _TWO_PI * self.radius
        gap_below = circle * self.vmin / max(self.vmax - self.vmin, 1e-9)
        now = self._host.now
        t0 = now + self.reaction
        if self._mode == "egress":
            t0 = max(t0, self._egress_end)
        saved_plan, saved = self._plan, (self._plan.index, self._plan.progress, self._speed)
        if after is None:
            index, progress = self._cursor_at(t0)
            speed = self.vmin if self._switch is not None and t0 > self._switch else self._speed
            self._plan.index, self._plan.progress, self._speed = index, progress, speed
        else:
            (ax, ay, ah), t0 = after
            self._plan = _Plan((ax, ay, math.radians(ah)), [Segment("S", 1e7)])
            self._speed = self.vmin
        try:
            start = self._plan.pose()
            shortest = dubins_lengths(start, target, np.radians(headings), self.radius)
            spans = np.asarray(times, dtype=np.float64) - t0
            for j, h in enumerate(headings):
                if not shortest[j] < 1.2 * gap_below:
                    continue
                goal = (target[0], target[1], math.radians(float(h)))
                horizon = (shortest[j] + 1.2 * circle) / self.vmax + 5.0
                wanted = (spans > 0) & (spans <= horizon)
                if ask is not None:
                    wanted &= ask[:, j]
                rows = np.flatnonzero(wanted)
                out[spans <= 0, j] = False
                if not len(rows):
                    continue
                # One sample of every family for all these times (the longest bounds
                # the prefixes), then bisection where none of them fits.
                # The planner's own windows: a point kept is one its plan fits exactly.
                windows = np.array([self._lengths(float(spans[i])) for i in rows])
                # Prefixes up to what can be flown by the horizon: the same families
                # for every task at this target (a group's tasks share it).
                longest = self._lengths(horizon)[1]
                key = (start, goal, longest)
                if self._family_cache[0] != (t0, after):
                    self._family_cache = ((t0, after), {})
                cached = self._family_cache[1].get(key)
                if cached is None:
                    cached = self._family_cache[1][key] = self._candidates(start, goal, longest)
                base, tags = cached
                kmin = np.maximum(np.ceil((windows[:, :1] - base) / circle), 0.0)
                kmax = np.floor((windows[:, 1:2] - base) / circle)
                fits: npt.NDArray[np.bool_] = np.asarray((kmin <= kmax).any(axis=1))
                if fits.all():
                    continue
                # Where none fits, only a window between two neighbours of one family
                # can still be reached (by bisection); most gaps have none.
                lo, hi = np.minimum(base[:-1], base[1:]), np.maximum(base[:-1], base[1:])
                same = _same_family(tags)
                w = windows[~fits]
                k = np.maximum(np.ceil((w[:, :1] - hi) / circle), 0.0)
                reach = same & (lo + k * circle <= w[:, 1:2]) & (hi + k * circle >= w[:, :1])
                pairs = np.asarray(reach.any(axis=1), dtype=bool)
                for i, row, any_pair in zip(rows[~fits], w, pairs, strict=True):
                    found = any_pair and self._refine(start, goal, base, tags, *map(float, row))
                    out[i, j] = bool(found)
        finally:
            self._plan = saved_plan
            self._plan.index, self._plan.progress, self._speed = saved
        return out

    def _lengths(self, span: float) -> tuple[float, float, float]:
        """Shortest, longest and preferred path lengths (m) that can be flown in ``span`` s."""
        width = self.vmax - self.vmin
        lmax = self._reach(self.vmax, span) - 0.005 * width * span
        lmin = self._reach(self.vmin + 0.03 * width, span)
        cruise = min(max(self._speed, self.vmin + 0.25 * width), self.vmax - 0.25 * width)
        return lmin, lmax, self._reach(cruise, span)

    def _candidates(
        self, start: tuple[float, float, float], goal: tuple[float, float, float], lmax: float
    ) -> tuple[FloatArray, list[tuple[str, float]]]:
        """Lengths (m) of the path families :meth:`_stretch` samples, before whole circles.

        ``lmax``, the longest length that can be flown in time, bounds the
        straight and committed-motion prefixes.
        """
        r = self.radius
        x0, y0, th0 = start
        xs: list[FloatArray] = []
        ys: list[FloatArray] = []
        ths: list[FloatArray] = []
        pre: list[FloatArray] = []
        tags: list[tuple[str, float]] = []
        # Committed motion: its first metres (dense: the bid's predicted pose is there).
        committed = self._plan.remaining()[0]
        near = min(committed, (self.reaction + 2.0) * self.vmax, max(lmax, 0.0))
        far = min(committed, max(lmax, 0.0))
        ss = np.unique(np.concatenate([np.linspace(0, near, 121), np.linspace(near, far, 60)]))
        cx, cy, cth = _poses_along(self._plan, ss)
        xs.append(cx)
        ys.append(cy)
        ths.append(cth)
        pre.append(ss)
        tags.extend(("C", float(v)) for v in ss)
        # Straight first.
        ds = np.linspace(0.0, max(lmax, 0.0), _STRAIGHTS)
        xs.append(x0 + ds * math.cos(th0))
        ys.append(y0 + ds * math.sin(th0))
        ths.append(np.full_like(ds, th0))
        pre.append(ds)
        tags.extend(("S", float(d)) for d in ds)
        # Turn away left or right by phi.
        for word, sign in (("L", 1.0), ("R", -1.0)):
            dth = sign * _ARC_PHIS
            xs.append(x0 + r * sign * (np.sin(th0 + dth) - math.sin(th0)))
            ys.append(y0 + r * sign * (math.cos(th0) - np.cos(th0 + dth)))
            ths.append(th0 + dth)
            pre.append(_ARC_PHIS * r)
            tags.extend((word, float(phi) * r) for phi in _ARC_PHIS)
        base = np.concatenate(pre) + _dubins_many(
            np.concatenate(xs), np.concatenate(ys), np.concatenate(ths), goal, r
        )
        return base, tags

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

    def _hover_error(self, plan: _Plan, job: _Job, now: float) -> float:
        """How late (s) a vehicle that can wait would be flat out; 0 if on time or early."""
        if job.time is None:
            return 0.0
        metres, turning = plan.remaining()
        span = job.time - now - turning
        if metres <= 1e-9:
            return max(-span, 0.0)
        if span <= 0:
            return -span + metres / self.vmax
        short = metres - self._reach(self.vmax, span)
        return max(short / self.vmax, 0.0)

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
            if (
                self.fixed_wing
                and left > 2.0 * self._tick
                and not (
                    self._reach(self.vmin, left) - 0.1 * self.vmin
                    <= metres
                    <= self._reach(self.vmax, left) + 0.1 * self.vmax
                )
            ):
                # Drifted out of what speed alone can fix: plan again from here.  Late
                # beats never: this close, a second or so off is flown, not given back.
                if not self._replan(now, tolerance=_DRIFT_OK):
                    return
                gen = self._gen
                plan = self._plan
                metres, turning = plan.remaining()
            elif not self.fixed_wing and self._hover_error(plan, job, now) > _LATE_OK:
                self._fail(now, "fell behind its assigned time")
                return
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
        if self._queue or self._host.now - self.chained_bid <= _CHAIN_WAIT:
            # The next task's bid started from here after this task's duration
            # (VehicleBidder chains commitments): a fixed wing flies on at min
            # speed, a vehicle that can stop waits at the target.  So too when
            # such a bid went out just now: its award may come during the egress.
            speed = self.vmin
            dwell = job.task.duration
            segs = [Segment("S", speed * dwell)] if self.fixed_wing else []
        else:
            speed = max(self._speed, self.vmin, 0.6 * self.vmax if not self.fixed_wing else 0.0)
            length = max(_CORRIDOR_TIME * speed, _CORRIDOR_MIN, 2 * self.radius)
            length = max(length, speed * job.task.duration)
            dwell = length / speed
            # A fixed wing flies on straight after its egress (its idle hold),
            # and its bids during the egress assume so: one straight.
            segs = [Segment("S", length + (1e7 if self.fixed_wing else 0.0))]
        self._set_motion(_Plan((x, y, th), segs), speed, speed > 0)
        self._egress_end = now + dwell
        self._gen += 1
        gen = self._gen
        self._host.call_at(now + dwell, functools.partial(self._egressed, gen=gen))
        self._host.perform(job.task_id, heading=heading)

    def _egressed(self, now: float, gen: int) -> None:
        if gen != self._gen or self._stopped:
            return
        self._sync(now)
        self._next()


def _same_family(tags: list[tuple[str, float]]) -> npt.NDArray[np.bool_]:
    """For each pair of neighbouring path samples: are both of one family?"""
    families = np.array([t[0] for t in tags])
    return np.asarray(families[:-1] == families[1:])


def _when(job: _Job) -> float:
    return job.time if job.time is not None else -math.inf


class _FlyableBidder:
    """The estimator's bids, less the crossings this vehicle's planner cannot fly.

    Used for fixed wings (:meth:`FlightExecutor.flyable`); a bid behind
    pending tasks is planned from after the last of them, where the estimator
    starts it.  Everything else is the estimator's (preferences included).
    """

    def __init__(self, estimator: Bidder, executor: FlightExecutor) -> None:
        self._estimator = estimator
        self._executor = executor

    def cost(
        self, task: ExecutableTask, *, now: float, commitments: Sequence[Commitment]
    ) -> CostFunction | None:
        if commitments:
            self._executor.chained_bid = self._executor._host.now
        options = getattr(self._estimator, "options", None)
        if options is None:
            cf = self._estimator.cost(task, now=now, commitments=commitments)
            return None if cf is None else self._mask(task, cf, commitments)
        # Each way of fitting the task in (after every pending task, or displacing the
        # lower-priority ones) starts from a different place: mask each from its own.
        best: CostFunction | None = None
        for cf, displaced in options(task, now=now, commitments=commitments):
            kept = [c for c in commitments if c.task_id not in displaced]
            masked = self._mask(task, cf, kept)
            best = masked if best is None else best.minimum(masked)
        return best

    def _mask(
        self, task: ExecutableTask, cf: CostFunction, kept: Sequence[Commitment]
    ) -> CostFunction:
        """``cf`` less what the planner cannot fly, starting after the ``kept`` tasks."""
        ex = self._executor
        after = None
        if kept:
            # The estimator starts after the last pending task: so does the planner.
            last = max(kept, key=lambda c: c.values.get("time", math.inf))
            when, heading = last.values.get("time"), last.values.get("heading")
            if when is None or heading is None:
                return cf
            dwell = ex.vmin * last.task.duration
            h = math.radians(heading)
            x, y = last.task.location
            pose = (x + dwell * math.cos(h), y + dwell * math.sin(h), float(heading))
            after = (pose, when + last.task.duration)
        if [a.name for a in cf.axes] != ["time", "heading"]:
            return cf
        time_axis, heading_axis = cf.axes
        ok = ex.flyable(
            task.location,
            time_axis.values(),
            heading_axis.values(),
            np.isfinite(cf.values),
            after=after,
        )
        if ok.all():
            return cf
        return CostFunction(cf.axes, np.where(ok, cf.values, np.inf))

    def displaced(
        self,
        task: ExecutableTask,
        values: Mapping[str, float],
        *,
        commitments: Sequence[Commitment],
    ) -> list[str]:
        return self._estimator.displaced(task, values, commitments=commitments)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._estimator, name)
