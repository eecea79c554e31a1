"""A simulated vehicle's motion: where it is on its plan, how fast, fuel and track.

The vehicle flies its :class:`~._plan.Plan` at :attr:`Motion.speed` from
:attr:`Motion.t0` (the last time the cursor, fuel and track were brought up
to date); between those syncs every pose is computed in closed form.  An idle
fixed wing's *hold* is one more speed change scheduled in the motion
(:attr:`Motion.switch`): at that time it slows to ``vmin`` and burns at the
idle rate.  Fuel burns at ``burn_rate`` while moving and ``burn_idle`` while
loitering or hovering.
"""

from __future__ import annotations

import math

from ._plan import Plan, TrackPoint

__all__ = ["TRACK_STEP", "Motion"]

TRACK_STEP = 1.0
"""Seconds between track samples while no control tick runs (loiter, egress)."""


class Motion:
    """The motion state of one simulated vehicle (see the module doc)."""

    __slots__ = (
        "accel",
        "burn",
        "burn_idle",
        "burn_rate",
        "fuel",
        "plan",
        "speed",
        "switch",
        "t0",
        "track",
        "vmax",
        "vmin",
    )

    def __init__(
        self,
        plan: Plan,
        *,
        t0: float,
        speed: float,
        fuel: float,
        vmin: float,
        vmax: float,
        accel: float,
        burn_rate: float,
        burn_idle: float,
        track: list[TrackPoint],
    ) -> None:
        self.plan = plan
        self.t0 = t0
        self.speed = speed
        self.fuel = fuel
        """Fuel left at :attr:`t0`."""
        self.vmin = vmin
        self.vmax = vmax
        self.accel = accel
        """Acceleration limit (m/s^2): the drift the controller corrects."""
        self.burn_rate = burn_rate
        self.burn_idle = burn_idle
        self.burn = 0.0
        """Fuel per second now."""
        self.switch: float | None = None
        """When an idle fixed wing slows to ``vmin`` (end of its hold), if pending."""
        self.track = track
        """Samples of the flown track (for figures), every :data:`TRACK_STEP` s and at syncs."""

    def cursor_at(self, t: float) -> tuple[int, float]:
        """Plan cursor at ``t`` on the current motion (the idle slow-down included)."""
        plan = self.plan
        start = (plan.index, plan.progress)
        if self.switch is not None and t > self.switch:
            i, p, _ = plan.walk(self.speed, self.switch - self.t0, start)
            i, p, _ = plan.walk(self.vmin, t - self.switch, (i, p))
            return i, p
        i, p, _ = plan.walk(self.speed, t - self.t0, start)
        return i, p

    def pose_at(self, t: float) -> tuple[float, float, float]:
        return self.plan.pose_at(*self.cursor_at(t))

    def fuel_at(self, t: float) -> float:
        """Fuel left at ``t`` on the current motion."""
        return max(self.fuel - self.burn * (t - self.t0), 0.0)

    def speed_at(self, t: float) -> float:
        """Speed at ``t`` on the current motion (``vmin`` once the hold ended)."""
        if self.switch is not None and t >= self.switch:
            return self.vmin
        return self.speed

    def sync(self, now: float) -> None:
        """Move the plan's cursor, fuel and track to ``now``."""
        dt = now - self.t0
        if dt <= 0:
            return
        t = self.track[-1].time + TRACK_STEP
        while t < now - 1e-9:
            x, y, th = self.pose_at(t)
            self.track.append(TrackPoint(t, x, y, math.degrees(th) % 360.0))
            t += TRACK_STEP
        if self.switch is not None and now >= self.switch:
            # The hold ended: fuel at the moving rate until then, loitering after.
            self.fuel = max(self.fuel - self.burn * (self.switch - self.t0), 0.0)
            self.plan.index, self.plan.progress = self.cursor_at(self.switch)
            self.t0 = self.switch
            self.switch = None
            self.speed = self.vmin
            self.burn = self.burn_idle
            dt = now - self.t0
        i, p, _ = self.plan.walk(self.speed, dt)
        self.plan.index, self.plan.progress = i, p
        self.fuel = max(self.fuel - self.burn * dt, 0.0)
        self.t0 = now
        x, y, th = self.plan.pose()
        self.track.append(TrackPoint(now, x, y, math.degrees(th) % 360.0))

    def set(self, plan: Plan, speed: float, moving: bool) -> None:
        """Fly ``plan`` at ``speed`` from the last sync; ``moving`` burns at the moving rate."""
        self.plan = plan
        self.speed = speed
        self.burn = self.burn_rate if moving else self.burn_idle
        self.switch = None

    def reach(self, v: float, span: float) -> float:
        """Metres covered in ``span`` s changing speed from the current one to ``v`` at the limit."""
        v0 = self.speed
        ramp = abs(v - v0) / self.accel
        if ramp >= span:
            end = v0 + math.copysign(self.accel * span, v - v0)
            return 0.5 * (v0 + end) * span
        return v * span - 0.5 * (v - v0) * ramp

    def track_until(self, until: float) -> list[TrackPoint]:
        """The track so far, plus samples of the current motion up to ``until`` (not stored)."""
        extra = []
        t = self.track[-1].time + TRACK_STEP
        while t < until:
            x, y, th = self.pose_at(t)
            extra.append(TrackPoint(t, x, y, math.degrees(th) % 360.0))
            t += TRACK_STEP
        return self.track + extra
