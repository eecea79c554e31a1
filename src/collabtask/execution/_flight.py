"""Flying vehicles: closed-form kinematics and a time-aware controller executor.

Theory of operation
-------------------
The paper's time-aware behaviour controller (Section 4) flies each vehicle
along its corridor so that it crosses the target at the awarded time on the
awarded heading; its vehicles arrived 1-2 s early with a 1-s controller.
:class:`FlightExecutor` is that controller for one simulated vehicle.

Motion is a **plan** (:mod:`._plan`) walked at a speed held constant between
control ticks, every pose in closed form (:mod:`._motion`), so a tick costs a
few trigonometric calls and the state between ticks (what the bidder reads)
is exact.  How a kind plans, idles and egresses is its flight model
(:mod:`._model`): fixed wings fly stretched Dubins paths and never stop
(:mod:`._fixed_wing`), rotorcraft and ground vehicles turn in place, go
straight and wait (:mod:`._rotorcraft`).

The executor is in one :class:`Mode` at a time: **idle** (the model's idle
motion), **approach** (flying the current award's plan), **egress** (after a
crossing, along the crossing heading for a corridor length, or the task's
duration if longer).  Every control tick (:data:`TICK` s of mission time)
during the approach the controller sets the commanded speed to *remaining
length / remaining time* (less time spent turning in place), as the model
commands it, clamped to the kind's limits and to an acceleration limit; the
acceleration limit is the drift the feedback corrects.  When the end of the
plan falls inside the coming tick the crossing time is computed exactly
(remaining length / speed) and a callback is set at that instant, so the
reported :class:`~collabtask.execution.Crossing` is the crossing's own, not a
tick's.  After the egress it takes the next queued assignment (earliest
time first), or idles.

Fuel burns at ``burn_rate`` while moving and ``burn_idle`` while loitering or
hovering; a task's ``consumes`` leaves the payload when it is performed.
:attr:`FlightExecutor.state` is the live :class:`~collabtask.vehicles.VehicleState`;
its bidder reads :attr:`FlightExecutor.bid_state` at every bid.

Angles inside are radians (mathematical convention); the public API
(``VehicleState``, award values, reports) uses degrees.
"""

from __future__ import annotations

import enum
import functools
import math
from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

from collabtask.costs import FloatArray
from collabtask.protocol import VehicleFix
from collabtask.tasks import Bidder, ExecutableTask
from collabtask.vehicles import VehicleKind, VehicleState

from ._body import Crossing, ExecutorHost, GiveBack
from ._fixed_wing import FixedWingFlight
from ._model import DRIFT_OK, LATE_OK, Correction, FlightModel, Job
from ._motion import Motion
from ._plan import Plan, TrackPoint, seg_size
from ._rotorcraft import GroundFlight, RotorcraftFlight
from ._vehicle import Vehicle, default_bidder, vehicle_kind_of

__all__ = ["FLIGHT_MODELS", "REACTION", "TICK", "FlightExecutor", "Mode", "flight_model"]

TICK = 0.25
"""Control period, seconds of mission time (the paper's controller ran at 1 s)."""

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
_CHAIN_WAIT = 5.0
"""After a bid chained behind its pending tasks, how long a crossing skips the corridor
egress (the award of that bid may still come)."""

FLIGHT_MODELS: dict[str, type[FlightModel]] = {
    m.name: m for m in (FixedWingFlight, RotorcraftFlight, GroundFlight)
}
"""Flight models by name, as :data:`collabtask.vehicles.ESTIMATORS` names estimators."""


def flight_model(kind: VehicleKind, *, reaction: float = REACTION) -> FlightModel:
    """The flight model of ``kind``: a fixed wing if it cannot stop and turns on a
    radius, a ground vehicle if it bids as one, a rotorcraft otherwise."""
    if kind.min_speed > 0 and kind.min_turn_radius > 0:
        name = FixedWingFlight.name
    elif kind.estimator == GroundFlight.name:
        name = GroundFlight.name
    else:
        name = RotorcraftFlight.name
    return FLIGHT_MODELS[name](kind, reaction=reaction)


class Mode(str, enum.Enum):
    """What a :class:`FlightExecutor` is doing (its value is its name in reports)."""

    IDLE = "idle"
    """No award to fly: the model's idle motion (a loiter, a hover, parked)."""
    APPROACH = "approach"
    """Flying the plan to the current award's crossing."""
    EGRESS = "egress"
    """After a crossing, on the crossing heading (the task's corridor or its duration)."""

    def __str__(self) -> str:
        return self.value


def _when(job: Job) -> float:
    return job.time if job.time is not None else -math.inf


class FlightExecutor:
    """A simulated vehicle that flies (or drives) its kinematics to hit each assigned time.

    Implements :class:`collabtask.execution.VehicleExecutor`; the default
    body of every packaged kind (:func:`collabtask.execution.executor_factory`).
    ``reaction`` is how far ahead of ``now`` its bids start (:data:`REACTION`).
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
        self.model = flight_model(kind, reaction=reaction)
        """How this kind flies (:data:`FLIGHT_MODELS`)."""
        full = VehicleState.full(kind, *vehicle.at)
        self.payload: dict[str, float] = (
            dict(vehicle.payload) if vehicle.payload else dict(full.payload)
        )
        x, y, h = vehicle.at
        t0 = host.now
        self.motion = Motion(
            Plan((x, y, math.radians(h)), []),
            t0=t0,
            speed=self.model.start_speed,
            fuel=full.fuel if vehicle.fuel is None else float(vehicle.fuel),
            vmin=self.model.vmin,
            vmax=self.model.vmax,
            accel=self.model.accel,
            burn_rate=kind.burn_rate,
            burn_idle=kind.burn_idle,
            track=[TrackPoint(t0, x, y, h % 360.0)],
        )
        """Where it is on its plan, how fast, its fuel and track."""
        self._egress_end = -math.inf
        self.chained_bid = -math.inf
        """When it last bid from after its pending tasks (the bid assumes no egress)."""
        self._mode = Mode.IDLE
        self._job: Job | None = None
        self._queue: list[Job] = []
        self._gen = 0
        self._stopped = False
        self.crossings: list[tuple[str, float, float, float, float]] = []
        """``(task_id, time, x, y, heading)`` of every crossing performed."""
        self.failures: list[tuple[str, float, str]] = []
        """``(task_id, time, reason)`` of every assignment it gave back (ExecutionFailed)."""
        self._idle()
        estimator = default_bidder(vehicle, lambda: host.now, state=lambda: self.bid_state)
        self._bidder = self.model.bidder(estimator, self)

    # -------------------------------------------------------------- VehicleExecutor

    @property
    def bidder(self) -> Bidder | None:
        return self._bidder

    @property
    def state(self) -> VehicleState:
        """Where the vehicle is now and what it has left."""
        now = self._host.now
        x, y, th = self.motion.pose_at(now)
        fuel = self.motion.fuel_at(now)
        return VehicleState(x, y, math.degrees(th) % 360.0, fuel, self.payload, time=now)

    @property
    def speed(self) -> float:
        """Its speed now (m/s): 0 while a vehicle that can stop is stopped."""
        return self.motion.speed_at(self._host.now)

    def fix(self) -> VehicleFix:
        state = self.state
        fuel = state.fuel if math.isfinite(state.fuel) else None
        capacity = self.kind.fuel_capacity
        cap = capacity if math.isfinite(capacity) else None
        return VehicleFix(
            self.kind.name, state.x, state.y, state.heading, float(self.speed), fuel, cap
        )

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
        every plan.  During an egress the vehicle is free only at the
        egress's end, where a vehicle that rests stops.
        """
        m = self.motion
        t = self._free_at()
        resting = self._mode is Mode.EGRESS and self.model.rests
        x, y, th = m.pose_at(min(t, self._egress_end) if resting else t)
        fuel = m.fuel_at(t)
        # The estimator flies from the state's time at full speed: the state's
        # time is when the vehicle would be there had it been at full speed,
        # i.e. plus the time lost accelerating from the speed it will have.
        if resting:
            v = 0.0
        elif m.switch is not None and t > m.switch:
            v = m.vmin
        else:
            v = m.speed
        lag = (m.vmax - v) ** 2 / (2.0 * m.accel * m.vmax) + _SPEED_UP_MARGIN
        return VehicleState(x, y, math.degrees(th) % 360.0, fuel, self.payload, time=t + lag)

    def _free_at(self) -> float:
        """When an award bid for now can reach it: ``reaction`` ahead, after any egress."""
        t = self._host.now + self.reaction
        if self._mode is Mode.EGRESS:
            t = max(t, self._egress_end)
        return t

    @property
    def mode(self) -> Mode:
        return self._mode

    @property
    def vmin(self) -> float:
        """Its slowest speed while moving (m/s)."""
        return self.motion.vmin

    @property
    def track(self) -> list[TrackPoint]:
        """Samples of the track flown so far (figures)."""
        return self.motion.track

    def assigned(self, task_id: str, task: ExecutableTask, values: Mapping[str, float]) -> None:
        job = Job(task_id, task, values.get("time"), values.get("heading"))
        self._queue = [j for j in self._queue if j.task_id != task_id]
        current = self._job
        if self._mode is Mode.APPROACH and current is not None and current.task_id != task_id:
            if _when(job) < _when(current):  # a more urgent task: fly it first
                self._queue.append(current)
                self._approach(job)
            else:
                self._queue.append(job)
        elif self._mode is Mode.EGRESS:
            self._queue.append(job)
        else:
            self._approach(job)  # idle, or a re-award of the current task (re-plan)
        self._queue.sort(key=_when)

    def released(self, task_id: str, reason: str) -> None:
        self._queue = [j for j in self._queue if j.task_id != task_id]
        if self._mode is Mode.APPROACH and self._job is not None and self._job.task_id == task_id:
            self._next()

    def stop(self) -> None:
        m = self.motion
        m.sync(self._host.now)
        self._stopped = True
        m.set(Plan(m.plan.pose(), []), 0.0, False)
        self._queue.clear()
        self._job = None
        self._gen += 1

    # -------------------------------------------------------------- bids

    def note_chained_bid(self) -> None:
        """Its bidder chained a bid behind the pending tasks: the award may come."""
        self.chained_bid = self._host.now

    def flyable(
        self,
        target: tuple[float, float],
        times: FloatArray,
        headings: FloatArray,
        ask: npt.NDArray[np.bool_] | None = None,
        after: tuple[tuple[float, float, float], float] | None = None,
    ) -> npt.NDArray[np.bool_]:
        """Which (time, heading) crossings of ``target`` it can fly, from the bid state.

        See :meth:`collabtask.execution.FixedWingFlight.flyable`; ``after``
        plans instead from a later start (the bid chained behind its pending
        tasks).
        """
        return self.model.flyable(self.motion, self._free_at(), target, times, headings, ask, after)

    # -------------------------------------------------------------- tracks

    def track_until(self, until: float) -> list[TrackPoint]:
        """The track so far, plus samples of the current motion up to ``until`` (not stored)."""
        if self._stopped:
            return list(self.motion.track)
        return self.motion.track_until(until)

    # -------------------------------------------------------------- modes

    def _idle(self) -> None:
        self._mode = Mode.IDLE
        self._job = None
        self._gen += 1
        self.model.idle(self.motion, self._host.now)

    def _next(self) -> None:
        if self._queue:
            self._approach(self._queue.pop(0))
        else:
            self.motion.sync(self._host.now)
            self._idle()

    def _approach(self, job: Job) -> None:
        now = self._host.now
        self.motion.sync(now)
        self._mode = Mode.APPROACH
        self._job = job
        if self._replan(now):
            self._control(now, self._gen)

    def _replan(self, now: float, *, tolerance: float = LATE_OK) -> bool:
        """Plan the current job from the current motion; ``False``: it failed instead.

        ``tolerance``: the time error (s) it flies rather than give the job back.
        """
        job = self._job
        assert job is not None
        m = self.motion
        speed = max(m.speed, m.vmin)
        plan, error = self.model.plan(m, job, now)
        if error > tolerance:
            self._fail(now, f"cannot cross on time: {error:.1f} s late")
            return False
        if error < -tolerance:
            self._fail(now, f"cannot lose enough time: {-error:.1f} s early")
            return False
        m.set(plan, speed, True)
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
        self._host.report(GiveBack(job.task_id, now, reason))

    def _control(self, now: float, gen: int) -> None:
        """One control tick: set the speed for the coming tick, or time the crossing."""
        if gen != self._gen or self._mode is not Mode.APPROACH or self._stopped:
            return
        m = self.motion
        m.sync(now)
        job = self._job
        assert job is not None
        plan = m.plan
        metres, turning = plan.remaining()
        if metres <= 1e-9 and turning <= 1e-9:
            self._cross(now)
            return
        if job.time is None:
            wanted = m.vmax
        else:
            left = job.time - now - turning
            correction = self.model.check(m, job, now, metres=metres, left=left, tick=self._tick)
            if correction is Correction.REPLAN:
                # Late beats never: this close, a second or so off is flown, not given back.
                if not self._replan(now, tolerance=DRIFT_OK):
                    return
                gen = self._gen
                plan = m.plan
                metres, turning = plan.remaining()
            elif correction is Correction.GIVE_UP:
                self._fail(now, "fell behind its assigned time")
                return
            wanted = self.model.command(m, plan, metres=metres, left=left, tick=self._tick)
        step = m.accel * self._tick
        speed = min(max(wanted, m.vmin), m.vmax)
        speed = min(max(speed, m.speed - step), m.speed + step)
        m.speed = speed
        m.burn = m.burn_rate if speed > 0 else m.burn_idle
        to_end = plan.time_to_end(speed)
        if to_end <= self._tick:
            self._host.call_at(now + to_end, functools.partial(self._arrive, gen=gen))
        else:
            self._host.call_at(now + self._tick, functools.partial(self._control, gen=gen))

    def _arrive(self, now: float, gen: int) -> None:
        if gen != self._gen or self._mode is not Mode.APPROACH or self._stopped:
            return
        self.motion.sync(now)
        plan = self.motion.plan
        # The cursor may stop a hair short of the end in floating point: snap.
        plan.index = len(plan.segments) - 1
        plan.progress = seg_size(plan.segments[-1])
        self._cross(now)

    def _cross(self, now: float) -> None:
        job = self._job
        assert job is not None
        m = self.motion
        x, y, th = m.plan.pose()
        heading = math.degrees(th) % 360.0
        self.crossings.append((job.task_id, now, x, y, heading))
        for item, amount in job.task.consumes.items():
            self.payload[item] = self.payload.get(item, 0.0) - amount
        self._job = None
        self._mode = Mode.EGRESS
        # Chained: the next task's bid started from here after this task's
        # duration (VehicleBidder chains commitments).  So too when such a bid
        # went out just now: its award may come during the egress.
        chained = bool(self._queue) or self._host.now - self.chained_bid <= _CHAIN_WAIT
        segs, speed, dwell = self.model.egress(m, job, chained=chained)
        m.set(Plan((x, y, th), segs), speed, speed > 0)
        self._egress_end = now + dwell
        self._gen += 1
        gen = self._gen
        self._host.call_at(now + dwell, functools.partial(self._egressed, gen=gen))
        self._host.report(Crossing(job.task_id, now, x, y, heading))

    def _egressed(self, now: float, gen: int) -> None:
        if gen != self._gen or self._stopped:
            return
        self.motion.sync(now)
        self._next()
