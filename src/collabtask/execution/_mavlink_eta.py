"""The timed approach of an autopilot: which point to fly to, and how fast, to cross on time.

Theory of operation
-------------------
An autopilot in guided mode flies straight at one position at a time and
holds a speed it was asked for -- or, as many fixed wings do, keeps its
trim airspeed whatever it was asked.  :class:`EtaController` closes the loop
on the time over target it *observes* (paper Section 4: the time-aware
behaviour controller), every control period, from the aircraft's own fix:

* **Geometry.**  The award is a crossing of target ``T`` at ``time`` moving
  on ``heading`` (unit vector ``u``).  The aircraft crosses on that heading
  because it comes through a *gate* ``G = T - run_in u`` and flies the
  straight ``G -> T``.  Upstream of the gate, on the same line, lies ``Q =
  G - 3R u`` (``R`` the turn radius).
* **Transit.**  It flies first to an *approach point* ``W(h) = Q + h n -
  1.5 h u``, ``h >= 0`` metres sideways of ``Q`` (``n`` across the line, on
  the side whose path is shorter) and half as far again back along it,
  then to the gate.  ``W(0) = Q`` arrives aligned; a larger ``h``
  lengthens the path without bound while the turn at the gate stays under
  34 degrees.  The path length is modelled the way an
  autopilot flies to a guided target (:func:`reach`: a turn of radius
  ``R`` towards the point, then straight at it), with the turns at ``W``
  and at the gate (:func:`corner`), plus the run-in.  Every period the controller picks the ``h``
  whose length equals what the aircraft covers at its observed ground speed
  in the time left: **early**, a larger offset; **late**, the shortest
  path and a request for more speed (MAV_CMD_DO_CHANGE_SPEED is a request:
  the caller passes the fastest speed it can count on).  When no offset is
  long enough a fixed wing **loiters** at ``Q`` (an autopilot circles a
  guided target it reached) and a rotorcraft **holds** at the gate.  When
  the straight way to the gate is not early it goes there directly.
* **Gate and run-in.**  Within reach of ``W``, and not early by more than
  flying slower absorbs, it heads for the gate (still early on the way, by
  a dogleg beside it), then, aligned or at the gate, along the line through
  the target to a point beyond it (so that no autopilot starts circling the
  target itself); from there on only the speed it asks for changes.
* **Giving back.**  Before the run-in, when the shortest path at the
  fastest speed it can count on arrives more than ``late_ok`` seconds late
  (for ``late_hold`` seconds, or three times that at once), the controller
  says so (:attr:`Guidance.give_up`) while a peer still has time to take
  the task over.

The controller is pure: the caller passes the time and the fix in.
Angles inside are radians, mathematical convention (0 = +x/east,
counter-clockwise); positions are local metres (x east, y north).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

__all__ = ["EtaConfig", "EtaController", "EtaFix", "Guidance", "Phase"]

_ANTICIPATE = 90.0
"""Turns up to this many degrees start early, ``R tan(phi / 2)`` before the point."""
_PRE_GATE = 3.0
"""``Q`` lies this many turn radii before the gate: room to finish a turn onto the line."""
_BACK = 1.5
"""How far back along the line an approach point moves per metre sideways."""
_OFFSETS = 48
"""Offsets of the approach point tried each period (from 0 to ``max_offset``)."""


@dataclass(frozen=True, slots=True)
class EtaConfig:
    """How the controller models and commands one aircraft."""

    turn_radius: float
    """Turn radius the path model assumes (m): the autopilot's, with margin."""
    cruise: float
    """Speed it flies when on time (m/s, ground speed with no wind)."""
    max_speed: float
    """Fastest speed it may ask for (m/s)."""
    min_speed: float = 0.0
    """Slowest speed it may ask for (m/s); 0 for a rotorcraft."""
    run_in: float = 300.0
    """Straight run-in from the gate to the target (m)."""
    commit: float = 0.0
    """Distance to the gate (m) inside which the geometry is fixed (0: three turn radii)."""
    late_ok: float = 1.0
    """Predicted lateness (s) before the gate beyond which it gives the task back."""
    max_offset: float = 3000.0
    """Farthest the approach point is moved sideways to lose time (m)."""
    hover: bool = False
    """It can stop and wait (a rotorcraft): early, it holds at the gate."""
    capture: float = 25.0
    """A point within this distance (m) counts as reached."""
    extend: float = 0.0
    """How far past a waypoint (m) the guided target lies (0: two turn radii + 100 m)."""
    fence: float = math.inf
    """No point it is sent to lies farther than this from the frame origin (m)."""
    late_hold: float = 2.0
    """Seconds a lateness beyond ``late_ok`` must last before it gives the task back."""
    slack: float = 0.0
    """Seconds early the transit plans to reach the gate leg: what the path model misses
    of a real autopilot's turns is then early, which the gate leg flies off (slower, or
    by a dogleg), rather than late, which an aircraft ignoring speed requests cannot
    make up."""
    speed_lag: float = 0.0
    """Time constant (s) of the autopilot's speed response (ArduPlane's TECS_TIME_CONST):
    the speed it asks for is led so that the *average* speed over the time left makes
    the time (0: it follows at once)."""

    def __post_init__(self) -> None:
        for name in ("turn_radius", "cruise", "max_speed", "run_in", "capture"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: expected a number > 0, got {v!r}")
        for name in ("speed_lag", "slack"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: expected a number >= 0, got {v!r}")
        if not 0 <= self.min_speed <= self.cruise <= self.max_speed:
            raise ValueError(
                f"speeds: expected 0 <= min_speed <= cruise <= max_speed, got "
                f"{self.min_speed}, {self.cruise}, {self.max_speed}"
            )

    @property
    def commit_distance(self) -> float:
        return self.commit if self.commit > 0 else 3.0 * self.turn_radius

    @property
    def extension(self) -> float:
        return self.extend if self.extend > 0 else 2.0 * self.turn_radius + 100.0


class Phase(str, enum.Enum):
    """Where the aircraft is in its timed approach (its value is its name in logs)."""

    def __str__(self) -> str:
        return str(self.value)

    TRANSIT = "transit"
    """Flying to the approach point, whose offset sets the time it takes."""
    LOITER = "loiter"
    """Too early for any offset: circling upstream of the gate (or holding at it)."""
    GATE = "gate"
    """Committed: flying to the gate."""
    RUN_IN = "run-in"
    """Through the gate, straight at the target."""


@dataclass(frozen=True, slots=True)
class EtaFix:
    """The aircraft now, as the controller reads it (local metres, radians, m/s)."""

    x: float
    y: float
    course: float
    """Course over ground (radians, 0 = +x, counter-clockwise)."""
    ground_speed: float


@dataclass(frozen=True, slots=True)
class Guidance:
    """What to command now."""

    phase: Phase
    waypoint: tuple[float, float]
    """Where it is flying to (local metres)."""
    speed: float
    """Speed to ask for (m/s)."""
    eta_error: float
    """Predicted arrival minus assigned time at the speed it plans on (s; > 0 late)."""
    path: float
    """Modelled length left (m)."""
    give_up: str | None = None
    """Why the task should be given back (``None``: keep flying)."""
    send: tuple[float, float] | None = None
    """The guided target to send (``None``: :attr:`waypoint` itself): a point past the
    waypoint on the line to it, so that the autopilot flies through the waypoint
    rather than slowing for it or circling it."""


class EtaController:
    """Flies one award: crossing ``target`` at ``time`` on ``heading`` (degrees, paper's).

    Call :meth:`update` every control period with the time, the fix, and the
    fastest speed it can count on (its ``max_speed``, or the speed it holds
    when speed requests are ignored).
    """

    def __init__(
        self,
        config: EtaConfig,
        target: tuple[float, float],
        heading: float,
        time: float,
    ) -> None:
        self.config = config
        self.target = (float(target[0]), float(target[1]))
        self.heading = float(heading)
        self.time = float(time)
        th = math.radians(heading)
        self.theta = th
        self._u = (math.cos(th), math.sin(th))
        tx, ty = self.target
        self.gate = (tx - config.run_in * self._u[0], ty - config.run_in * self._u[1])
        beyond = max(2.0 * config.turn_radius, 150.0)
        self.beyond = (tx + beyond * self._u[0], ty + beyond * self._u[1])
        """The point past the target it flies at on the run-in."""
        back = _PRE_GATE * config.turn_radius
        self.pre_gate = (self.gate[0] - back * self._u[0], self.gate[1] - back * self._u[1])
        """``Q``: where the approach points start, upstream of the gate on the line."""
        self.phase = Phase.TRANSIT
        self.offset = 0.0
        """The approach point's offset chosen last (m)."""
        self.approach_point: tuple[float, float] | None = None
        """``W``: the approach point flown to last (``None``: straight to the gate)."""
        self._side = 0.0
        self._late_since: float | None = None
        self._here = self.pre_gate
        self._v0 = config.cruise
        self._cruise = config.cruise
        self._slowest = config.min_speed

    # ------------------------------------------------------------------ geometry

    def along(self, x: float, y: float) -> float:
        """Signed distance (m) of (x, y) past the target along the heading."""
        return (x - self.target[0]) * self._u[0] + (y - self.target[1]) * self._u[1]

    def across(self, x: float, y: float) -> float:
        """Signed distance (m) of (x, y) left of the line through the target."""
        return -(x - self.target[0]) * self._u[1] + (y - self.target[1]) * self._u[0]

    def approach_points(self, fix: EtaFix) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Offsets tried, their approach points ``(x, y)`` and the modelled path lengths."""
        c = self.config
        if self._side == 0.0:
            # The side whose shortest approach is shorter, kept for the whole approach.
            shortest = {}
            for side in (1.0, -1.0):
                self._side = side
                shortest[side] = float(np.min(self.approach_points(fix)[2]))
            self._side = 1.0 if shortest[1.0] <= shortest[-1.0] else -1.0
        nx, ny = -self._u[1] * self._side, self._u[0] * self._side
        qx, qy = self.pre_gate
        hs = np.linspace(0.0, c.max_offset, _OFFSETS)
        # Sideways, and back along the line by 1.5 times as much: the turn onto the
        # gate stays under 34 degrees, however far out the point goes.
        back = _BACK * hs
        wx = qx + hs * nx - back * self._u[0]
        wy = qy + hs * ny - back * self._u[1]
        return hs, np.stack([wx, wy], axis=1), self.lengths_via(fix, wx, wy)

    def lengths_via(self, fix: EtaFix, wx: np.ndarray, wy: np.ndarray) -> np.ndarray:
        """Modelled length (m) through each approach point ``(wx, wy)``, the gate and the run-in."""
        c = self.config
        gx, gy = self.gate
        r = c.turn_radius
        first, course = reach(fix.x, fix.y, fix.course, wx, wy, r)
        into = np.arctan2(gy - wy, gx - wx)
        leg = np.hypot(gx - wx, gy - wy)
        lengths = first + corner(course, into, r) + leg + corner(into, self.theta, r) + c.run_in
        return np.where(np.hypot(wx, wy) > c.fence, np.inf, lengths)

    def direct_length(self, fix: EtaFix) -> float:
        """Modelled length (m) straight to the gate, the turn onto the heading, the run-in."""
        c = self.config
        gx, gy = self.gate
        first, course = reach(
            fix.x, fix.y, fix.course, np.array([gx]), np.array([gy]), c.turn_radius
        )
        turn = corner(course, np.array([self.theta]), c.turn_radius)
        return float(first[0] + turn[0]) + c.run_in

    # ------------------------------------------------------------------ control

    def update(
        self,
        now: float,
        fix: EtaFix,
        fastest: float | None = None,
        slowest: float | None = None,
        cruise: float | None = None,
    ) -> Guidance:
        """The guidance for the coming period (see the module doc).

        ``fastest`` and ``slowest``: the speeds it can count on (default the
        configured ones; the speed it holds when speed requests are ignored);
        ``cruise``: the speed it plans on (default the configured one), all over
        the ground.
        """
        c = self.config
        self._cruise = c.cruise if cruise is None else cruise
        self._here = (fix.x, fix.y)
        self._v0 = fix.ground_speed
        self._slowest = c.min_speed if slowest is None else max(slowest, c.min_speed)
        fastest = c.max_speed if fastest is None else max(min(fastest, c.max_speed), 0.1)
        left = self.time - now
        if self.phase is Phase.GATE and self._through_gate(fix):
            self.phase = Phase.RUN_IN
        if self.phase is Phase.RUN_IN and self.along(fix.x, fix.y) > c.capture:
            # Past the target without crossing its line on the heading: come round again
            # (late, most likely: the caller gives the task back).
            self.phase = Phase.TRANSIT
            self.approach_point = None
        if self.phase is Phase.RUN_IN:
            tx, ty = self.target
            path = float(
                reach(fix.x, fix.y, fix.course, np.array([tx]), np.array([ty]), c.turn_radius)[0][0]
            )
            if self.along(fix.x, fix.y) >= 0.0:
                path = 0.0
            return self._committed(now, left, path, fastest, self._on_line(fix), give_back=False)
        if self.phase is Phase.GATE:
            path = self.direct_length(fix)
            return self._committed(
                now, left, path, fastest, self._dogleg(fix, left, path), give_back=True
            )
        return self._transit(now, left, fix, fastest)

    def _dogleg(self, fix: EtaFix, left: float, path: float) -> tuple[float, float]:
        """To the gate -- or, early beyond what flying slower can absorb and with room
        left, to a point beside the straight way to it, as far out as makes up the time."""
        c = self.config
        gx, gy = self.gate
        d = math.hypot(gx - fix.x, gy - fix.y)
        slow = max(self._slowest, 1.0)
        extra = slow * left - path  # metres it must add even at the slowest speed
        if extra <= slow * min(c.late_ok, 0.25) or d < 2.0 * c.turn_radius:
            return self.gate
        half = d / 2.0
        o = min(math.sqrt(max((half + extra / 2.0) ** 2 - half * half, 0.0)), d)
        nx, ny = -(gy - fix.y) / d, (gx - fix.x) / d
        if (fix.x + nx - self.target[0]) * self._u[1] - (fix.y + ny - self.target[1]) * self._u[
            0
        ] > 0:
            nx, ny = -nx, -ny  # away from the line it will fly on: the turn at the gate stays mild
        return (fix.x + half * (gx - fix.x) / d + o * nx, fix.y + half * (gy - fix.y) / d + o * ny)

    def _through_gate(self, fix: EtaFix) -> bool:
        """At the gate (turn anticipated), or aligned on the line close to it."""
        c = self.config
        gx, gy = self.gate
        to_gate = math.hypot(gx - fix.x, gy - fix.y)
        turn = abs(_wrap(math.atan2(gy - fix.y, gx - fix.x) - self.theta))
        lead = c.turn_radius * math.tan(min(turn, math.radians(_ANTICIPATE)) / 2.0)
        aligned = abs(_wrap(fix.course - self.theta)) < math.radians(45)
        on_line = abs(self.across(fix.x, fix.y)) < c.turn_radius
        along = self.along(fix.x, fix.y)
        near = along > -c.run_in - c.turn_radius
        forward = abs(_wrap(fix.course - self.theta)) < math.radians(90)
        abeam = (
            forward and along > -c.run_in and abs(self.across(fix.x, fix.y)) < 2.0 * c.turn_radius
        )
        return to_gate <= c.capture + lead or (near and aligned and on_line) or abeam

    def _late(self, now: float, late: float) -> bool:
        """Whether a predicted lateness has lasted long enough to give the task back."""
        c = self.config
        if late <= c.late_ok:
            self._late_since = None
            return False
        if self._late_since is None:
            self._late_since = now
        return now - self._late_since >= c.late_hold

    def _committed(
        self,
        now: float,
        left: float,
        path: float,
        fastest: float,
        waypoint: tuple[float, float],
        *,
        give_back: bool,
    ) -> Guidance:
        c = self.config
        slowest = self._slowest
        if c.hover:
            slowest = max(slowest, min(self._cruise, fastest) * 0.25)
        want, error = self.speed_for(path, left, slowest, fastest)
        late = self.speed_for(path, left, fastest, fastest)[1]
        why = None
        if give_back and self._late(now, late):
            why = f"cannot cross on time: {late:.1f} s late at {fastest:.0f} m/s"
        send = waypoint if self.phase is Phase.RUN_IN else self._through(waypoint, self._here)
        return Guidance(self.phase, waypoint, want, error, path, why, send)

    def speed_for(
        self, path: float, left: float, slowest: float, fastest: float, v0: float | None = None
    ) -> tuple[float, float]:
        """The speed to ask for to cover ``path`` m in ``left`` s, within [slowest, fastest],
        and the predicted arrival error (s, > 0 late) when asking for it, flying
        ``v0`` m/s now (default: the last fix's ground speed).

        The autopilot reaches a new speed with a first-order lag (``speed_lag``
        ``tau``): asked for ``w`` from ``v0``, it covers ``w t + (v0 - w) k``
        in ``t`` seconds, ``k = tau (1 - exp(-t / tau))``; the speed asked for
        is the ``w`` that covers the path in the time left.
        """
        v0 = max(self._v0 if v0 is None else v0, 0.0)
        fastest = max(fastest, 1e-3)
        if left <= 0.0:
            return fastest, path / fastest - left
        tau = self.config.speed_lag
        k = tau * (1.0 - math.exp(-left / tau)) if tau > 0 else 0.0
        k = min(k, 0.5 * left)
        w = (path - v0 * k) / (left - k)
        w = min(max(w, slowest), fastest)
        covered = w * (left - k) + v0 * k
        # What is left once the time is up, at the speed it then flies.
        error = (path - covered) / max(w, 1e-3)
        return w, error

    def _transit(self, now: float, left: float, fix: EtaFix, fastest: float) -> Guidance:
        c = self.config
        hs, points, lengths = self.approach_points(fix)
        # In the corridor (upstream of the gate, aligned, on the line) it may go
        # straight to the gate; anywhere else through an approach point.
        corridor = (
            abs(_wrap(fix.course - self.theta)) < math.radians(30)
            and abs(self.across(fix.x, fix.y)) < 0.5 * c.turn_radius
            and -c.run_in - 2.5 * c.turn_radius <= self.along(fix.x, fix.y) <= -c.run_in
        )
        direct = self.direct_length(fix) if corridor else math.inf
        w_last = self.approach_point
        at_w = (
            w_last is not None
            and math.hypot(w_last[0] - fix.x, w_last[1] - fix.y) <= c.capture + c.turn_radius
        )
        if at_w:
            # At the approach point the way on to the gate is one it can take too.
            direct = min(direct, self.direct_length(fix))
        best = int(np.argmin(lengths))
        shortest = min(direct, float(lengths[best]))
        if not math.isfinite(shortest):
            why = "the approach leaves the fence"
            return Guidance(self.phase, self.gate, c.cruise, math.inf, math.inf, why)
        late = self.speed_for(shortest, left, fastest, fastest)[1]
        if self._late(now, late):
            why = f"cannot cross on time: {late:.1f} s late at {fastest:.0f} m/s"
            return Guidance(self.phase, self.gate, fastest, late, shortest, why)
        # It plans on flying the cruise speed (within what it can count on): the speed
        # range either side of it stays for what the path model gets wrong.  ``need``
        # is what it covers in the time left, from the speed it flies now.
        cruise = min(max(self._cruise, self._slowest), fastest)
        v = cruise
        tau = c.speed_lag
        k = min(tau * (1.0 - math.exp(-max(left, 0.0) / tau)), 0.5 * max(left, 0.0)) if tau else 0.0
        need = v * (left - c.slack - k) + max(fix.ground_speed, 0.0) * k
        if corridor and need <= direct + v * c.late_ok:
            # The straight way to the gate is not early: take it.
            self.phase = Phase.GATE
            self.approach_point = None
            path = self.direct_length(fix)
            return self._committed(now, left, path, fastest, self.gate, give_back=True)
        if c.hover and need > shortest + v * c.late_ok:
            # A rotorcraft waits at the gate rather than fly a longer way.
            return self._loiter(left, fix, cruise, v, need, shortest)
        frozen = self.approach_point is not None and self._near(fix, self.approach_point)
        if frozen and self._inside_turn(fix, self.approach_point):
            # Inside its turning circle: the autopilot would fly past it and come back.
            # Pick the approach anew (the point cannot be circled any worse).
            frozen = False
        if frozen:
            # Committed to the approach point: it no longer moves (a point that moves
            # as the aircraft reaches it is one it circles).
            assert self.approach_point is not None
            wp = self.approach_point
            length = float(self.lengths_via(fix, np.array([wp[0]]), np.array([wp[1]]))[0])
        else:
            if need <= float(lengths[best]):
                h = float(hs[best])  # on time or late: the shortest offset, and more speed
            else:
                h_found = self._offset_for(hs, lengths, best, need)
                if h_found is None:
                    return self._loiter(left, fix, cruise, v, need, float(lengths[best]))
                h = h_found
            k = min(int(np.searchsorted(hs, h)), len(hs) - 1)
            j = max(k - 1, 0)
            f = 0.0 if hs[k] == hs[j] else (h - float(hs[j])) / float(hs[k] - hs[j])
            w = points[j] + f * (points[k] - points[j])
            length = float(lengths[j] + f * (lengths[k] - lengths[j]))
            self.offset = h
            wp = (float(w[0]), float(w[1]))
            self.approach_point = wp
        self.phase = Phase.TRANSIT
        want, error = self.speed_for(length, left, min(cruise, fastest), fastest)
        # Within reach of the approach point and not early: on to the gate.
        into = math.atan2(self.gate[1] - wp[1], self.gate[0] - wp[0])
        turn = abs(_wrap(into - fix.course))
        lead = c.turn_radius * math.tan(min(turn, math.radians(_ANTICIPATE)) / 2.0)
        direct = self.direct_length(fix)
        # What flying the rest at the slowest speed it can count on absorbs.
        absorbs = direct / max(self._slowest, 1.0) - direct / v if self._slowest > 0 else math.inf
        if math.hypot(wp[0] - fix.x, wp[1] - fix.y) <= c.capture + lead and need <= direct + v * (
            c.late_ok + absorbs
        ):
            self.phase = Phase.GATE
            path = self.direct_length(fix)
            return self._committed(now, left, path, fastest, self.gate, give_back=True)
        send = self._through(wp, (fix.x, fix.y))
        return Guidance(self.phase, wp, want, error, length, None, send)

    def _inside_turn(self, fix: EtaFix, p: tuple[float, float] | None) -> bool:
        """Whether ``p`` lies inside the circle the aircraft turns on towards it."""
        if p is None:
            return False
        r = self.config.turn_radius
        dx, dy = p[0] - fix.x, p[1] - fix.y
        side = 1.0 if -math.sin(fix.course) * dx + math.cos(fix.course) * dy >= 0.0 else -1.0
        cx = fix.x - side * r * math.sin(fix.course)
        cy = fix.y + side * r * math.cos(fix.course)
        return math.hypot(p[0] - cx, p[1] - cy) < r

    def _near(self, fix: EtaFix, p: tuple[float, float]) -> bool:
        return math.hypot(p[0] - fix.x, p[1] - fix.y) < 2.0 * self.config.turn_radius

    def _offset_for(
        self, hs: np.ndarray, lengths: np.ndarray, best: int, need: float
    ) -> float | None:
        """The offset past the shortest whose modelled length is ``need``, the one nearest
        the offset flown last (so the point does not jump between branches)."""
        found: list[float] = []
        for k in range(best, len(hs) - 1):
            l0, l1 = float(lengths[k]), float(lengths[k + 1])
            if not (math.isfinite(l0) and math.isfinite(l1)):
                continue
            if (l0 - need) * (l1 - need) <= 0.0 and l0 != l1:
                found.append(float(hs[k] + (need - l0) / (l1 - l0) * (hs[k + 1] - hs[k])))
        if not found:
            return None
        if self.approach_point is None:
            return found[0]
        return min(found, key=lambda h: abs(h - self.offset))

    def _on_line(self, fix: EtaFix) -> tuple[float, float]:
        """On the run-in: a point on the line one turn radius ahead of the aircraft's foot
        on it (at most the point beyond the target), so that it converges on the line."""
        c = self.config
        ahead = min(self.along(fix.x, fix.y) + max(c.turn_radius, 100.0), self.along(*self.beyond))
        return self.target[0] + ahead * self._u[0], self.target[1] + ahead * self._u[1]

    def _through(self, p: tuple[float, float], frm: tuple[float, float]) -> tuple[float, float]:
        """A point ``extension`` m past ``p`` on the line from ``frm``."""
        dx, dy = p[0] - frm[0], p[1] - frm[1]
        d = math.hypot(dx, dy)
        if d < 1.0:
            return p
        e = self.config.extension
        return p[0] + e * dx / d, p[1] + e * dy / d

    def _loiter(
        self, left: float, fix: EtaFix, cruise: float, v: float, need: float, longest: float
    ) -> Guidance:
        """Too early for any offset: circle ``Q`` (a fixed wing) or hold at the gate."""
        self.phase = Phase.LOITER
        self.approach_point = None
        wp = self.gate if self.config.hover else self.pre_gate
        return Guidance(self.phase, wp, cruise, -(need - longest) / v, need)


def reach(
    x: float, y: float, course: float, px: np.ndarray, py: np.ndarray, r: float
) -> tuple[np.ndarray, np.ndarray]:
    """Length (m) and final course of turning at radius ``r`` towards each point, then
    flying straight at it -- how an autopilot flies to a guided target.

    A point inside the turning circle takes a circle's worth more (the
    autopilot flies past and comes back).
    """
    dx, dy = px - x, py - y
    # Left turn if the point is to the left of the course.
    side = np.where(-math.sin(course) * dx + math.cos(course) * dy >= 0.0, 1.0, -1.0)
    cx = x - side * r * math.sin(course)
    cy = y + side * r * math.cos(course)
    d = np.hypot(px - cx, py - cy)
    inside = d < r
    d = np.maximum(d, r)
    tangent = np.sqrt(d * d - r * r)
    # Bearing of the point from the centre, less the tangent's angle at the centre.
    to_p = np.arctan2(py - cy, px - cx)
    alpha = np.arccos(np.clip(r / d, -1.0, 1.0))
    touch = to_p - side * alpha
    start = np.arctan2(y - cy, x - cx)
    sweep = np.mod(side * (touch - start), 2.0 * math.pi)
    sweep = np.where(sweep > 2.0 * math.pi - 1e-6, 0.0, sweep)  # straight ahead, in floating point
    final = touch + side * math.pi / 2.0
    length = r * sweep + tangent + np.where(inside, 2.0 * math.pi * r, 0.0)
    return length, final


def corner(incoming: np.ndarray, outgoing: np.ndarray | float, r: float) -> np.ndarray:
    """Length (m) a turn from ``incoming`` to ``outgoing`` course adds at a waypoint.

    Anticipated (the turn starts ``r tan(phi / 2)`` before the point, up to 90
    degrees' worth) it cuts the corner; a sharper turn overshoots and adds.
    """
    phi = np.abs(np.mod(outgoing - incoming + math.pi, 2.0 * math.pi) - math.pi)
    return np.asarray(r * phi - 2.0 * r * np.tan(np.minimum(phi, math.radians(_ANTICIPATE)) / 2.0))


def _wrap(a: float) -> float:
    """An angle folded into [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi
