"""Flight models of vehicles that can stop: rotorcraft and ground vehicles.

* **Rotorcraft** (hovering): turn in place, fly straight to the run-in point
  ``approach_distance`` before the target, turn to the heading, run in.  Spare
  time is absorbed by hovering where it is.
* **Ground**: turn in place and drive straight; its road speed is
  ``max_speed / detour_factor`` along the straight line, and (like its
  estimator) any approach heading will do.

Both wait at the target after a crossing (they rest), and give an award
back as soon as even full speed would be late.
"""

from __future__ import annotations

import math
from typing import ClassVar

from collabtask.vehicles import VehicleKind

from ._model import LATE_OK, Correction, FlightModel, Job
from ._motion import Motion
from ._plan import Plan, Segment, turn, wrap

__all__ = ["GroundFlight", "RotorcraftFlight"]


class RotorcraftFlight(FlightModel):
    """A vehicle that hovers: it turns in place and flies straight, or waits."""

    name: ClassVar[str] = "rotorcraft"
    rests: ClassVar[bool] = True

    def __init__(self, kind: VehicleKind, *, reaction: float) -> None:
        super().__init__(kind, reaction=reaction)
        self.vmax = kind.max_speed
        self.vmin = 0.0
        # Multirotors change speed faster (relative to their range) than jets.
        self.accel = 0.5 * kind.max_speed

    @property
    def start_speed(self) -> float:
        return 0.0

    @property
    def run_in(self) -> float:
        """Straight run-in before the target on the approach heading (m)."""
        return self.kind.approach_distance

    def idle(self, motion: Motion, now: float) -> None:
        motion.set(Plan(motion.plan.pose(), []), 0.0, False)

    def plan(self, motion: Motion, job: Job, now: float) -> tuple[Plan, float]:
        plan = self._straight_plan(motion.plan.pose(), job)
        return plan, self._hover_error(motion, plan, job, now)

    def check(
        self,
        motion: Motion,
        job: Job,
        now: float,
        *,
        metres: float,
        left: float,
        tick: float,
    ) -> Correction:
        if self._hover_error(motion, motion.plan, job, now) > LATE_OK:
            return Correction.GIVE_UP
        return Correction.NONE

    def command(
        self, motion: Motion, plan: Plan, *, metres: float, left: float, tick: float
    ) -> float:
        wanted = super().command(motion, plan, metres=metres, left=left, tick=tick)
        cruise = 0.6 * self.vmax
        # Hover (or wait) here while leaving a tick later, accelerating to a good speed
        # at its limit, still arrives on time.  (Waiting until the speed the distance
        # needs was good ignored the acceleration: a few metres short, a ground
        # vehicle then could not make them and gave the task back, at every re-award.)
        starting = plan.index == 0 and plan.progress == 0
        if wanted < cruise and starting and motion.reach(cruise, left - tick) > metres:
            return 0.0
        return wanted

    def egress(
        self, motion: Motion, job: Job, *, chained: bool
    ) -> tuple[list[Segment], float, float]:
        if chained:
            # It waits at the target (where the chained bid starts).
            return [], self.vmin, job.task.duration
        speed = max(motion.speed, self.vmin, 0.6 * self.vmax)
        length = self.corridor(speed, job.task.duration, self.radius)
        return [Segment("S", length)], speed, length / speed

    def goal_heading(self, start: tuple[float, float, float], job: Job) -> float:
        if job.heading is not None:
            return math.radians(job.heading)
        return self._bearing(start, job)

    @staticmethod
    def _bearing(start: tuple[float, float, float], job: Job) -> float:
        tx, ty = job.task.location
        if math.hypot(tx - start[0], ty - start[1]) < 1e-9:
            return start[2]
        return math.atan2(ty - start[1], tx - start[0])

    def _final(self, h: float, heading: float, rate: float) -> list[Segment]:
        """The end of the approach: turn to the crossing heading ``h``, run in."""
        return [turn(wrap(h - heading), rate), Segment("S", self.run_in)]

    def _straight_plan(self, start: tuple[float, float, float], job: Job) -> Plan:
        tx, ty = job.task.location
        h = self.goal_heading(start, job)
        run_in = self.run_in
        px, py = tx - run_in * math.cos(h), ty - run_in * math.sin(h)
        leg = math.hypot(px - start[0], py - start[1])
        rate = math.radians(self.kind.turn_rate)
        segs: list[Segment] = []
        heading = start[2]
        if leg > 1e-9:
            bearing = math.atan2(py - start[1], px - start[0])
            segs.append(turn(wrap(bearing - heading), rate))
            segs.append(Segment("S", leg))
            heading = bearing
        segs.extend(self._final(h, heading, rate))
        return Plan(start, segs)

    def _hover_error(self, motion: Motion, plan: Plan, job: Job, now: float) -> float:
        """How late (s) a vehicle that can wait would be flat out; 0 if on time or early."""
        if job.time is None:
            return 0.0
        metres, turning = plan.remaining()
        span = job.time - now - turning
        if metres <= 1e-9:
            return max(-span, 0.0)
        if span <= 0:
            return -span + metres / self.vmax
        short = metres - motion.reach(self.vmax, span)
        return max(short / self.vmax, 0.0)


class GroundFlight(RotorcraftFlight):
    """A ground vehicle: a rotorcraft's route at its road speed along the straight line.

    With an ``approach_distance`` it crosses on its awarded heading, like a
    rotorcraft (:class:`~collabtask.vehicles.GroundEstimator` bids so); without
    one it drives straight at the target, on whatever heading that is.
    """

    name: ClassVar[str] = "ground"

    def __init__(self, kind: VehicleKind, *, reaction: float) -> None:
        super().__init__(kind, reaction=reaction)
        self.vmax = kind.max_speed / kind.detour_factor  # its road speed along the line

    def goal_heading(self, start: tuple[float, float, float], job: Job) -> float:
        if self.run_in <= 0:
            return self._bearing(start, job)
        return super().goal_heading(start, job)

    def _final(self, h: float, heading: float, rate: float) -> list[Segment]:
        return [] if self.run_in <= 0 else super()._final(h, heading, rate)
