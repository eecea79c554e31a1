"""The fixed-wing flight model: Dubins paths stretched to the awarded time; it never stops.

Theory of operation
-------------------
The plan to a target pose is the shortest Dubins path.  If even
``min_speed`` would be too early, the path is stretched: the planner samples
several one-parameter families of paths (:meth:`FixedWingFlight._stretch`)
and whole loiter circles, so that the needed speed falls inside
``[min_speed, max_speed]``.  Idle, the aircraft holds its course for
:data:`HOLD` s and then loiters on a circle at ``min_speed``.

Not every crossing its Dubins estimate calls feasible can be flown (from
close range a path may be too long to fly slowly enough and too short to
stretch without a whole loop), so its bidder (:class:`FlyableBidder`)
masks the bids its planner cannot fly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from collabtask.costs import CostFunction, FloatArray
from collabtask.tasks import Bidder, Commitment, ExecutableTask
from collabtask.vehicles import VehicleKind, dubins_lengths, dubins_lengths_from

from ._model import Correction, FlightModel, FlyableBody, Job
from ._motion import Motion
from ._plan import Plan, Segment, advance, cut, dubins_segments, poses_along

__all__ = ["HOLD", "FixedWingFlight", "FlyableBidder"]

HOLD = 10.0
"""An idle fixed wing holds its course this long (s) before it starts to loiter."""
_ARC_PHIS = np.linspace(0.0, 2.0 * math.pi, 73)[1:-1]
# Turn-away angles for path stretching (the arc families of the planner).
_STRAIGHTS = 160
# Straight-first distances sampled by the planner (0 .. the longest usable length).
_REFINE_PAIRS = 8
"""Neighbouring samples the planner bisects between when no sampled length fits."""
_REFINE_STEPS = 14
_FREE_HEADINGS = np.radians(np.arange(0.0, 360.0, 10.0))
_TWO_PI = 2.0 * math.pi


class FixedWingFlight(FlightModel):
    """A vehicle that cannot stop (``min_speed > 0``) and turns on a radius."""

    name: ClassVar[str] = "fixed-wing"
    rests: ClassVar[bool] = False

    def __init__(self, kind: VehicleKind, *, reaction: float) -> None:
        super().__init__(kind, reaction=reaction)
        self.vmax = kind.max_speed
        self.vmin = kind.min_speed
        # Jets change speed slower (relative to their range) than multirotors.
        self.accel = 0.2 * kind.max_speed
        self._family_cache: tuple[Any, dict[Any, tuple[FloatArray, list[tuple[str, float]]]]] = (
            None,
            {},
        )
        """The last path families :meth:`flyable` sampled (a group's tasks share a target)."""

    @property
    def start_speed(self) -> float:
        return self.vmax  # aircraft start en route

    def bidder(self, estimator: Bidder, body: FlyableBody) -> Bidder:
        return FlyableBidder(estimator, body)

    def idle(self, motion: Motion, now: float) -> None:
        # It cannot stop.  It first holds its course at its speed (an aircraft
        # arriving in the area is en route, and its latest bid assumed this
        # pose), then loiters left on a circle at min speed.  Both are one
        # plan, so a bid's predicted pose lies on the geometry it will fly.
        pose = motion.plan.pose()
        speed = max(motion.speed, self.vmin)
        orbit = Segment("L", 1e15, self.radius)
        if speed > self.vmin:
            motion.set(Plan(pose, [Segment("S", speed * HOLD), orbit]), speed, True)
            motion.switch = now + HOLD
        else:
            motion.set(Plan(pose, [orbit]), self.vmin, False)

    def plan(self, motion: Motion, job: Job, now: float) -> tuple[Plan, float]:
        return self._plan_to(motion, motion.plan.pose(), job, now)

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
        if left > 2.0 * tick and not (
            motion.reach(self.vmin, left) - 0.1 * self.vmin
            <= metres
            <= motion.reach(self.vmax, left) + 0.1 * self.vmax
        ):
            # Drifted out of what speed alone can fix: plan again from here.
            return Correction.REPLAN
        return Correction.NONE

    def egress(
        self, motion: Motion, job: Job, *, chained: bool
    ) -> tuple[list[Segment], float, float]:
        if chained:
            # It flies on at min speed for the task's duration (where the
            # chained bid starts).
            speed = self.vmin
            dwell = job.task.duration
            return [Segment("S", speed * dwell)], speed, dwell
        speed = max(motion.speed, self.vmin)
        length = self.corridor(speed, job.task.duration, self.radius)
        # It flies on straight after its egress (its idle hold), and its bids
        # during the egress assume so: one straight.
        return [Segment("S", length + 1e7)], speed, length / speed

    def goal_heading(self, start: tuple[float, float, float], job: Job) -> float:
        if job.heading is not None:
            return math.radians(job.heading)
        tx, ty = job.task.location
        lengths = dubins_lengths(start, (tx, ty), _FREE_HEADINGS, self.radius)
        return float(_FREE_HEADINGS[int(np.argmin(lengths))])

    def _plan_to(
        self, motion: Motion, start: tuple[float, float, float], job: Job, now: float
    ) -> tuple[Plan, float]:
        """The plan to the job's pose, and its predicted time error (s; > 0: late)."""
        tx, ty = job.task.location
        goal = (tx, ty, self.goal_heading(start, job))
        if job.time is None or job.time - now <= 0:
            plan = Plan(start, dubins_segments(start, goal, self.radius))
            if job.time is None:
                return plan, 0.0
            # Its time has passed (e.g. queued behind a task at the same time): late.
            return plan, now - job.time + plan.remaining()[0] / self.vmax
        segs, error = self._stretch(motion, start, goal, job.time - now)
        return Plan(start, segs), error

    def _stretch(
        self,
        motion: Motion,
        start: tuple[float, float, float],
        goal: tuple[float, float, float],
        span: float,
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
        lmin, lmax, lpref = self._lengths(motion, span)
        base, tags = self._candidates(motion, start, goal, lmax)
        kmin = np.maximum(np.ceil((lmin - base) / circle), 0.0)
        kmax = np.floor((lmax - base) / circle)
        fits = kmin <= kmax
        k = np.clip(np.round((lpref - base) / circle), kmin, np.maximum(kmax, kmin))
        length = base + k * circle
        refined = (
            None if fits.any() else self._refine(motion, start, goal, base, tags, lmin, lmax, lpref)
        )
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
            prefix, pose = cut(motion.plan, amount)
        elif family == "S":
            prefix = [Segment("S", amount)]
            pose = advance(start, prefix[0], amount)
        else:
            prefix = [Segment(family, amount, r)]
            pose = advance(start, prefix[0], amount)
        return [*segs, *prefix, *dubins_segments(pose, goal, r)], error

    def _family_lengths(
        self,
        motion: Motion,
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
            xs[order], ys[order], ths[order] = poses_along(motion.plan, amounts[order])
        elif family == "S":
            xs, ys = x0 + amounts * math.cos(th0), y0 + amounts * math.sin(th0)
            ths = np.full_like(amounts, th0)
        else:
            sign = 1.0 if family == "L" else -1.0
            dth = sign * amounts / r
            xs = x0 + r * sign * (np.sin(th0 + dth) - math.sin(th0))
            ys = y0 + r * sign * (math.cos(th0) - np.cos(th0 + dth))
            ths = th0 + dth
        return amounts + dubins_lengths_from(xs, ys, ths, goal, r)

    def _refine(
        self,
        motion: Motion,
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
                length = self._family_lengths(motion, str(family), m, start, goal)
                ok = np.flatnonzero((lmin <= length + kk * circle) & (length + kk * circle <= lmax))
                if len(ok):
                    return str(family), float(m[ok[0]]), float(kk[ok[0]])
                low = (length - target) * fa > 0
                a, fa = np.where(low, m, a), np.where(low, length - target, fa)
                b = np.where(low, b, m)
        return None

    def flyable(
        self,
        motion: Motion,
        t0: float,
        target: tuple[float, float],
        times: FloatArray,
        headings: FloatArray,
        ask: npt.NDArray[np.bool_] | None = None,
        after: tuple[tuple[float, float, float], float] | None = None,
    ) -> npt.NDArray[np.bool_]:
        """Which (time, heading) crossings of ``target`` its planner can fly, from the bid state.

        The bid state is ``motion`` at ``t0`` (when an award can reach it).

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
        saved_plan, saved = motion.plan, (motion.plan.index, motion.plan.progress, motion.speed)
        if after is None:
            index, progress = motion.cursor_at(t0)
            speed = self.vmin if motion.switch is not None and t0 > motion.switch else motion.speed
            motion.plan.index, motion.plan.progress, motion.speed = index, progress, speed
        else:
            (ax, ay, ah), t0 = after
            motion.plan = Plan((ax, ay, math.radians(ah)), [Segment("S", 1e7)])
            motion.speed = self.vmin
        try:
            start = motion.plan.pose()
            if _beyond_gaps(start, target, 1.2 * gap_below):
                return out  # every heading would be skipped below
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
                windows = np.array([self._lengths(motion, float(spans[i])) for i in rows])
                # Prefixes up to what can be flown by the horizon: the same families
                # for every task at this target (a group's tasks share it).
                longest = self._lengths(motion, horizon)[1]
                key = (start, goal, longest)
                if self._family_cache[0] != (t0, after):
                    self._family_cache = ((t0, after), {})
                cached = self._family_cache[1].get(key)
                if cached is None:
                    cached = self._family_cache[1][key] = self._candidates(
                        motion, start, goal, longest
                    )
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
                    found = any_pair and self._refine(
                        motion, start, goal, base, tags, *map(float, row)
                    )
                    out[i, j] = bool(found)
        finally:
            motion.plan = saved_plan
            motion.plan.index, motion.plan.progress, motion.speed = saved
        return out

    def _lengths(self, motion: Motion, span: float) -> tuple[float, float, float]:
        """Shortest, longest and preferred path lengths (m) that can be flown in ``span`` s."""
        width = self.vmax - self.vmin
        lmax = motion.reach(self.vmax, span) - 0.005 * width * span
        lmin = motion.reach(self.vmin + 0.03 * width, span)
        cruise = min(max(motion.speed, self.vmin + 0.25 * width), self.vmax - 0.25 * width)
        return lmin, lmax, motion.reach(cruise, span)

    def _candidates(
        self,
        motion: Motion,
        start: tuple[float, float, float],
        goal: tuple[float, float, float],
        lmax: float,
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
        committed = motion.plan.remaining()[0]
        near = min(committed, (self.reaction + 2.0) * self.vmax, max(lmax, 0.0))
        far = min(committed, max(lmax, 0.0))
        ss = np.unique(np.concatenate([np.linspace(0, near, 121), np.linspace(near, far, 60)]))
        cx, cy, cth = poses_along(motion.plan, ss)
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
        base = np.concatenate(pre) + dubins_lengths_from(
            np.concatenate(xs), np.concatenate(ys), np.concatenate(ths), goal, r
        )
        return base, tags


def _beyond_gaps(
    start: tuple[float, float, float], target: tuple[float, float], gaps: float
) -> bool:
    """Whether every path from ``start`` to ``target`` is at least ``gaps`` metres long.

    No Dubins path is shorter than the straight line, so from farther away
    :meth:`FixedWingFlight.flyable` needs no Dubins lengths at all: most bidders
    of a large team (a fifth of a 1,000-vehicle simulation's bids went to
    them).  The margin is far above the lengths' rounding.
    """
    return math.hypot(target[0] - start[0], target[1] - start[1]) > gaps * (1.0 + 1e-9) + 1e-6


def _same_family(tags: list[tuple[str, float]]) -> npt.NDArray[np.bool_]:
    """For each pair of neighbouring path samples: are both of one family?"""
    families = np.array([t[0] for t in tags])
    return np.asarray(families[:-1] == families[1:])


class FlyableBidder:
    """The estimator's bids, less the crossings this vehicle's planner cannot fly.

    Used for fixed wings (:meth:`FlyableBody.flyable`); a bid behind
    pending tasks is planned from after the last of them, where the estimator
    starts it.  Everything else is the estimator's (preferences included).
    """

    def __init__(self, estimator: Bidder, executor: FlyableBody) -> None:
        self._estimator = estimator
        self._executor = executor

    def cost(
        self, task: ExecutableTask, *, now: float, commitments: Sequence[Commitment]
    ) -> CostFunction | None:
        if commitments:
            self._executor.note_chained_bid()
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
