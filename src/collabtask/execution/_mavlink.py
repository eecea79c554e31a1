"""The MAVLink body: a real (or SITL) autopilot flies the node's awards.

Theory of operation
-------------------
:class:`MavlinkExecutor` implements :class:`~collabtask.execution.VehicleExecutor`
over one MAVLink 2 link (docs/autopilot.md).  It polls its port on the
host's clock (``call_at``, every ``poll`` s), feeds what arrives to the
sans-IO :class:`~._mavlink_link.AutopilotLink` and sends what that queues.

* **Pose.**  GLOBAL_POSITION_INT, converted into local metres of the
  team's :class:`~collabtask.geo.Frame` (east, north), its course over
  ground (or ATTITUDE's yaw when slow) turned from a true bearing into the
  paper's heading; fuel is the battery's percentage of the kind's capacity.
* **Bids.**  The kind's own cost model (:class:`~collabtask.vehicles.VehicleBidder`,
  Dubins paths for fixed wings) prices every bid from that pose, projected
  ``reaction`` s ahead on its course at its ground speed, at
  :data:`BID_SPEED` times the cruise speed.  It does not bid
  while it cannot fly an award (:meth:`MavlinkExecutor.unready`): link
  down, not armed, not in the guided mode, a failsafe, low battery, below
  the altitude floor, or the target outside the fence.
* **Flying.**  One award at a time (others queue by time), each by an
  :class:`~._mavlink_eta.EtaController`: every ``control`` s it picks the
  point to fly to (MAV_CMD_DO_REPOSITION in a COMMAND_INT, or a
  MISSION_ITEM_INT with ``current = 2``) and the speed to ask for
  (MAV_CMD_DO_CHANGE_SPEED).  A speed request the autopilot acknowledges
  but does not follow is noticed (its airspeed stays well off where the lag
  of a following autopilot would have taken it) and the controller then
  counts on the speed it holds.
* **Speeds.**  Once the link is up it reads a fixed wing's own speed range,
  cruise speed and speed lag (PARAM_REQUEST_READ, :mod:`._mavlink_speed`),
  never asks for an airspeed outside that range, and turns the ground
  speed the controller wants into the airspeed to ask for by the ratio the
  autopilot reports (VFR_HUD).
* **Crossing.**  From each fix: when the along-track distance to the
  target changes sign, the crossing time, position and course are
  interpolated between the two fixes (the autopilot's own boot-time
  stamps) and reported (:class:`~collabtask.execution.Crossing`).
* **Giving back** (:class:`~collabtask.execution.GiveBack`): the link is
  lost, the mode leaves guided (a person, or a failsafe), the battery is
  low, a flight command is refused or never acknowledged, or the
  controller predicts it cannot make the time.
* **Safety.**  It never arms, takes off or changes mode on its own (unless
  ``take_guided``), never sends a point beyond ``fence`` metres of the
  origin nor an altitude below ``floor``.

Every refused (NACK) or unanswered command is logged as an error and
counted in :attr:`MavlinkExecutor.stats` (``mavlink.nack.<command>``,
``mavlink.noack.<command>``), which ``collabtask node`` shares with the
node's counters.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

from collabtask.geo import Frame, GeoPoint, math_heading
from collabtask.protocol import VehicleFix
from collabtask.tasks import Bidder, ExecutableTask
from collabtask.vehicles import VehicleBidder, VehicleState

from ._body import Crossing, ExecutorHost, GiveBack
from ._mavlink_bid import GatedBidder, MavlinkBidder
from ._mavlink_eta import EtaConfig, EtaController, EtaFix, Guidance, Phase
from ._mavlink_link import (
    ARDUCOPTER_MODES,
    ARDUPLANE_MODES,
    FAILSAFE_MODES,
    GUIDED,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_STATE_CRITICAL,
    AutopilotLink,
    CommandResult,
    LinkConfig,
    Outgoing,
)
from ._mavlink_speed import AutopilotSpeeds, SpeedOptions
from ._vehicle import Vehicle, vehicle_kind_of

__all__ = ["MavlinkConfig", "MavlinkExecutor", "MavlinkPort"]

log = logging.getLogger("collabtask.mavlink")

BID_MARGIN = 1.25
"""Bids price a fixed wing's turns this much wider than the approach model: an
autopilot's line-following is no Dubins path, and an early arrival can be flown off
(a longer path) where a late one may not (speed requests may be ignored)."""

BID_SPEED = 0.9
"""Bids price the approach at this fraction of the cruise speed: the earliest time it
offers leaves the ETA controller time to take up what the path model and the
autopilot's speed holding get wrong (early, it flies a longer way; late, an autopilot
that ignores speed requests has no remedy)."""

_FLIGHT_COMMANDS = frozenset({"MAV_CMD_DO_REPOSITION", "MISSION_ITEM_INT", "MAV_CMD_DO_SET_MODE"})
"""Commands without which the award cannot be flown: refused or unanswered, it is given back."""


class MavlinkPort(Protocol):
    """A MAVLink connection: decoded messages in, messages out (see :mod:`._mavlink_io`)."""

    def receive(self) -> list[Any]:
        """Every message that arrived since the last call (never blocks)."""
        ...

    def send(self, message: Outgoing) -> None: ...

    def close(self) -> None: ...


@dataclass(frozen=True, slots=True)
class MavlinkConfig:
    """How one autopilot is flown (docs/autopilot.md, "Options").  Defaults are the safe ones."""

    origin: GeoPoint
    """The team's origin: local metres are east-north-up about it."""
    altitude: float | None = None
    """Altitude above home (m) of every point sent; ``None``: the altitude it has when
    the first award is flown."""
    floor: float = 30.0
    """Altitude above home (m) never commanded below; it does not bid while lower."""
    fence: float = 5000.0
    """No point it sends lies farther than this from the origin (m)."""
    min_battery: float = 25.0
    """Battery remaining (%) under which it gives its tasks back and stops bidding."""
    link: LinkConfig = field(default_factory=LinkConfig)
    turn_radius: float | None = None
    """Turn radius (m) the approach model assumes, what the autopilot flies; ``None``:
    the kind's, or a 30-degree banked turn at cruise speed (v^2 / (g tan 30)) for a
    fixed wing, whichever is larger.  Bids assume :data:`BID_MARGIN` times wider."""
    cruise: float | None = None
    """Speed (m/s) it bids with and flies on time; ``None``: the autopilot's cruise
    airspeed (ArduPlane's AIRSPEED_CRUISE), else the kind's max speed."""
    max_speed: float | None = None
    """Fastest speed (m/s) it asks for when late; ``None``: the autopilot's own
    maximum (ArduPlane's AIRSPEED_MAX), else 1.25 x cruise.  Never above the
    autopilot's maximum, nor (``min_speed``) below its minimum."""
    min_speed: float | None = None
    """Slowest speed (m/s) it asks for when early; ``None``: the autopilot's own
    minimum (ArduPlane's AIRSPEED_MIN), else the kind's."""
    speed_lag: float | None = None
    """Time constant (s) of the autopilot's speed response; ``None``: its own
    (ArduPlane's TECS_TIME_CONST, PX4's FW_T_TIME_CONST), else 5 (1 for a rotorcraft)."""
    run_in: float = 300.0
    """Straight run-in to the target on the assigned heading (m)."""
    late_ok: float = 1.0
    """Predicted lateness (s) it tolerates before giving a task back."""
    slack: float = 3.0
    """Seconds early a fixed wing's transit plans to reach the gate leg, which then
    flies them off (:class:`~._mavlink_eta.EtaConfig`)."""
    miss_distance: float = 60.0
    """A crossing farther than this (m) from the target is a miss (the task is given back)."""
    mission_item: bool = False
    """Send guided targets as MISSION_ITEM_INT (current = 2) instead of DO_REPOSITION."""
    take_guided: bool = False
    """Switch the autopilot into its guided mode for an award (default: a person does)."""
    control: float = 0.5
    """Control period (s)."""
    poll: float = 0.02
    """How often the port is read (s)."""
    reaction: float = 1.5
    """How far ahead (s) a bid starts: the award comes about this long after it."""


@dataclass(slots=True)
class _Job:
    task_id: str
    task: ExecutableTask
    time: float
    heading: float
    controller: EtaController | None = None


class MavlinkExecutor:
    """One autopilot as a vehicle body (see the module doc)."""

    def __init__(
        self,
        vehicle: Vehicle,
        host: ExecutorHost,
        config: MavlinkConfig,
        port: MavlinkPort,
    ) -> None:
        kind = vehicle_kind_of(vehicle)
        if kind is None:
            raise ValueError(f"vehicle {vehicle.id!r}: kind {vehicle.kind!r} has no cost model")
        self._vehicle = vehicle
        self._host = host
        self.config = config
        self.frame = Frame(config.origin)
        self._port = port
        self.link = AutopilotLink(config.link, log=self._link_log)
        self.stats: Counter[str] = Counter()
        """Refusals and give-backs by reason (``collabtask node`` shares the node's)."""
        self._kind0 = kind
        self._rotor = kind.min_speed <= 0 or kind.min_turn_radius <= 0
        self.speeds = AutopilotSpeeds(
            SpeedOptions(
                cruise=config.cruise,
                min_speed=config.min_speed,
                max_speed=config.max_speed,
                lag=config.speed_lag,
                kind_cruise=kind.max_speed,
                kind_min=kind.min_speed,
                rotor=self._rotor,
            )
        )
        """The speeds it may ask for and what it flies (the autopilot's own limits, once read)."""
        self._param_wait: set[str] = set()
        self._params_asked = False
        self._bidder = MavlinkBidder(self._inner_bidder(), self.unready, config.fence, self.stats)
        self._fuel0 = kind.fuel_capacity if vehicle.fuel is None else float(vehicle.fuel)
        self.payload: dict[str, float] = dict(vehicle.payload) or dict(
            VehicleState.full(kind, *vehicle.at).payload
        )
        self._job: _Job | None = None
        self._queue: list[_Job] = []
        self._stopped = False
        self._last_wp: tuple[float, float] | None = None
        self._last_wp_at = -math.inf
        self._last_speed: float | None = None
        self._speed_asked_at = -math.inf
        self._speed_refused = False
        self._speed_ignored = False
        self._short_since: float | None = None
        """Since when the airspeed has stayed well off what a following autopilot flies."""
        self._air_model: float | None = None
        self._air_model_at = -math.inf
        self._altitude: float | None = config.altitude
        self._prev_fix: tuple[float, float, float] | None = None
        """(time, x, y) of the previous position fix (crossing interpolation)."""
        self._fix_seen = -math.inf
        self._next_control = -math.inf
        self.crossings: list[tuple[str, float, float, float, float]] = []
        """``(task_id, time, x, y, heading)`` of every crossing it reported."""
        self.failures: list[tuple[str, float, str]] = []
        self.guidance: list[tuple[float, str, Guidance]] = []
        """Every control period's guidance (time, task, guidance), the last 2000 kept."""
        host.call_at(host.now, self._poll)

    def _configure(self) -> None:
        """The approach model and the bid model from the speeds known now."""
        config, kind, sp = self.config, self._kind0, self.speeds
        cruise = sp.cruise
        radius = config.turn_radius
        if radius is None:
            bank = math.tan(math.radians(30.0))
            radius = max(kind.min_turn_radius, 0.0 if self._rotor else cruise**2 / (9.81 * bank))
        self.eta_config = EtaConfig(
            turn_radius=max(radius, 1.0),
            cruise=cruise,
            # Over the ground: the range is passed in every period (wind moves it).
            max_speed=2.0 * max(sp.air_max, cruise),
            min_speed=0.0,
            run_in=config.run_in,
            late_ok=config.late_ok,
            hover=self._rotor,
            fence=config.fence,
            max_offset=min(3000.0, config.fence),
            speed_lag=sp.lag,
            slack=0.0 if self._rotor else config.slack,
        )
        changes: dict[str, object] = {
            "max_speed": BID_SPEED * cruise,
            "min_speed": min(kind.min_speed if self._rotor else sp.air_min, BID_SPEED * cruise),
            "approach_distance": config.run_in,
        }
        if not self._rotor:
            # Its approach comes along the line from Q, three turn radii before the gate.
            changes["approach_distance"] = config.run_in + 3.0 * self.eta_config.turn_radius
            changes["min_turn_radius"] = BID_MARGIN * self.eta_config.turn_radius
        self.kind = kind.replace(**changes)

    def _inner_bidder(self) -> VehicleBidder:
        self._configure()
        bid_state = lambda: self.bid_state  # noqa: E731
        if self._rotor:
            return VehicleBidder(self.kind, bid_state)
        return GatedBidder(self.kind, bid_state)

    # -------------------------------------------------------------- VehicleExecutor

    @property
    def bidder(self) -> Bidder | None:
        return self._bidder

    def _pose(self) -> tuple[float, float, float]:
        """Local (x, y, heading) now: the last fix, else the start pose."""
        t = self.link.telemetry
        if t.lat is None or t.lon is None:
            return self._vehicle.at
        x, y, _ = self.frame.to_local(GeoPoint(t.lat, t.lon, 0.0))
        course = t.course
        heading = self._vehicle.at[2] if course is None else math_heading(course)
        return x, y, heading

    @property
    def state(self) -> VehicleState:
        x, y, heading = self._pose()
        return VehicleState(x, y, heading, self._fuel(), self.payload, time=self._host.now)

    @property
    def speed(self) -> float:
        t = self.link.telemetry
        return float(t.groundspeed if t.groundspeed is not None else math.hypot(t.vn, t.ve))

    def fix(self) -> VehicleFix:
        x, y, heading = self._pose()
        cap = self.kind.fuel_capacity
        return VehicleFix(
            self.kind.name,
            x,
            y,
            heading,
            self.speed,
            self._fuel() if math.isfinite(cap) else None,
            cap if math.isfinite(cap) else None,
        )

    def _fuel(self) -> float:
        battery = self.link.telemetry.battery
        if battery is None or not math.isfinite(self._fuel0):
            return self._fuel0
        return self._fuel0 * battery / 100.0

    @property
    def bid_state(self) -> VehicleState:
        """Where it can start a new task: ``reaction`` s ahead on its course."""
        now = self._host.now
        x, y, heading = self._pose()
        v = self.speed
        th = math.radians(heading)
        ahead = self.config.reaction
        x, y = x + v * ahead * math.cos(th), y + v * ahead * math.sin(th)
        return VehicleState(x, y, heading, self._fuel(), self.payload, time=now + ahead)

    def assigned(self, task_id: str, task: ExecutableTask, values: Mapping[str, float]) -> None:
        when = values.get("time", self._host.now)
        heading = values.get("heading", self._pose()[2])
        job = _Job(task_id, task, float(when), float(heading))
        self._queue = [j for j in self._queue if j.task_id != task_id]
        if self._job is not None and self._job.task_id == task_id:
            self._job = None  # a re-award: fly it anew
        self._queue.append(job)
        self._queue.sort(key=lambda j: j.time)
        if self._job is None:
            self._host.call_at(self._host.now, lambda now: self._next(now))

    def released(self, task_id: str, reason: str) -> None:
        self._queue = [j for j in self._queue if j.task_id != task_id]
        if self._job is not None and self._job.task_id == task_id:
            self._job = None
            self._next(self._host.now)

    def stop(self) -> None:
        self._stopped = True
        self._job = None
        self._queue.clear()
        self._port.close()

    # -------------------------------------------------------------- readiness

    def unready(self) -> str | None:
        """Why it cannot fly an award now (``None``: it can)."""
        t = self.link.telemetry
        if not self.link.up:
            return "link down"
        if t.lat is None or self._host.now - self._fix_seen > 3.0:
            return "no position"
        if not t.armed:
            return "disarmed"
        if t.system_status >= MAV_STATE_CRITICAL:
            return "failsafe"
        guided = GUIDED.get(t.firmware)
        if guided is None:
            return f"unsupported autopilot {t.firmware}"
        if t.mode != guided and not (self.config.take_guided and t.mode not in FAILSAFE_MODES):
            return f"mode {t.mode}"
        if t.battery is not None and t.battery < self.config.min_battery:
            return "low battery"
        if t.relative_alt is not None and t.relative_alt < self.config.floor - 5.0:
            return "below the altitude floor"
        return None

    def _fly_blocker(self) -> str | None:
        """Why the current award must be given back (``None``: fly on)."""
        t = self.link.telemetry
        if not self.link.up:
            return f"link lost: no HEARTBEAT for {self.config.link.link_timeout:g} s"
        if t.system_status >= MAV_STATE_CRITICAL:
            return "autopilot failsafe (system status critical)"
        if t.mode in FAILSAFE_MODES:
            return f"autopilot failsafe: mode {t.mode}"
        if t.mode != GUIDED.get(t.firmware) and not self.config.take_guided:
            return f"autopilot switched out of {GUIDED.get(t.firmware)} to {t.mode}"
        if not t.armed:
            return "autopilot disarmed"
        if t.battery is not None and t.battery < self.config.min_battery:
            return f"low battery: {t.battery:.0f}%"
        return None

    # -------------------------------------------------------------- the loop

    def _poll(self, now: float) -> None:
        if self._stopped:
            return
        try:
            messages = self._port.receive()
        except OSError as exc:
            log.error("%s: mavlink: read failed: %s", self._host.vehicle_id, exc)
            messages = []
        for msg in messages:
            self.link.receive(msg, now)
            if msg.get_type() == "GLOBAL_POSITION_INT" and self.link.telemetry.lat is not None:
                self._fix_seen = now
                self.speeds.observe(now, self.link.telemetry.airspeed, self.speed)
                self._on_fix()
        self._read_params(now)
        self.link.handle_timer(now)
        for result in self.link.results():
            self._on_result(result)
        if self._job is not None:
            why = self._fly_blocker()
            if why is not None:
                self._give_back_all(now, why)
        if now >= self._next_control:
            self._next_control = now + self.config.control
            self._control(now)
        self._flush()
        self._host.call_at(now + self.config.poll, self._poll)

    def _flush(self) -> None:
        for out in self.link.messages_to_send():
            try:
                self._port.send(out)
            except OSError as exc:
                log.error("%s: mavlink: send failed: %s", self._host.vehicle_id, exc)

    def _link_log(self, level: str, text: str) -> None:
        vid = self._host.vehicle_id
        getattr(log, level)("%s: mavlink: %s", vid, text)
        if text.startswith("link lost"):
            self.stats["mavlink.link_lost"] += 1

    def _read_params(self, now: float) -> None:
        """Once the autopilot is known: ask for its speed limits (PARAM_REQUEST_READ)."""
        if not self.link.up:
            if self._param_wait:
                self._params_asked = False  # the link dropped them: ask again when it is back
                self._param_wait.clear()
            return
        if self._params_asked:
            return
        self._params_asked = True
        t = self.link.telemetry
        for name in self.speeds.to_read(t.firmware, t.vehicle_type):
            self._param_wait.add(name)
            self.link.read_param(name, now)

    def _on_param(self, r: CommandResult) -> None:
        name = r.key.split(":", 1)[1]
        self._param_wait.discard(name)
        vid = self._host.vehicle_id
        if r.ok:
            self.stats["mavlink.param"] += 1
            self.speeds.answered(self.link.params)
        else:
            nxt = self.speeds.unanswered(name)
            if nxt is not None:
                log.info("%s: mavlink: autopilot has no %s: asking for %s", vid, name, nxt)
                self._param_wait.add(nxt)
                self.link.read_param(nxt, self._host.now)
                return
            self.stats["mavlink.param_missing"] += 1
            log.warning("%s: mavlink: autopilot answered no %s: using the fallback", vid, name)
        if self._param_wait:
            return
        sp = self.speeds
        self._bidder.inner = self._inner_bidder()
        log.info(
            "%s: mavlink: airspeed %.1f..%.1f m/s, cruise %.1f, lag %.1f s (autopilot: %s)",
            vid, sp.air_min, sp.air_max, sp.cruise, sp.lag,
            ", ".join(f"{k}={v:g}" for k, v in sorted(sp.values.items())) or "none",
        )  # fmt: skip

    def _on_result(self, r: CommandResult) -> None:
        if r.key.startswith("PARAM:"):
            self._on_param(r)
            return
        vid = self._host.vehicle_id
        if r.ok:
            self.stats[f"mavlink.ack.{r.key}"] += 1
            return
        what = "nack" if r.nack else "noack"
        self.stats[f"mavlink.{what}.{r.key}"] += 1
        if r.nack:
            log.error("%s: mavlink: autopilot refused %s: %s", vid, r.key, r.result)
        else:
            log.error("%s: mavlink: %s not acknowledged after %d tries", vid, r.key, r.attempts)
        if r.key == "MAV_CMD_DO_CHANGE_SPEED":
            self._speed_refused = True  # fly on the speed it holds
        elif r.key in _FLIGHT_COMMANDS and self._job is not None:
            self._give_back(
                self._host.now,
                f"autopilot {'refused' if r.nack else 'did not answer'} {r.key}: {r.result}",
            )

    # -------------------------------------------------------------- awards

    def _next(self, now: float) -> None:
        if self._job is not None or self._stopped or not self._queue:
            return
        job = self._queue.pop(0)
        why = self.unready()
        if why is not None:
            self._report_give_back(job, now, f"cannot fly: {why}")
            self._next(now)
            return
        job.controller = EtaController(self.eta_config, job.task.location, job.heading, job.time)
        self._job = job
        self._last_wp = None
        self._last_speed = None
        self._speed_ignored = False
        self._air_model = None
        self._short_since = None
        self._prev_fix = None
        t = self.link.telemetry
        if self._altitude is None:
            self._altitude = t.relative_alt if t.relative_alt is not None else self.config.floor
        if self.config.take_guided and t.mode != GUIDED[t.firmware]:
            self._set_guided(now)
        self._next_control = now  # control at once

    def _set_guided(self, now: float) -> None:
        t = self.link.telemetry
        table = ARDUPLANE_MODES if t.firmware == "ArduPlane" else ARDUCOPTER_MODES
        if t.firmware == "PX4":
            custom = (4 << 16) | (3 << 24)  # AUTO.LOITER
        else:
            custom = next(k for k, v in table.items() if v == "GUIDED")
        self.link.command_long(
            "MAV_CMD_DO_SET_MODE", (float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(custom)), now
        )

    def _give_back_all(self, now: float, why: str) -> None:
        jobs = ([self._job] if self._job is not None else []) + self._queue
        self._job = None
        self._queue = []
        for job in jobs:
            self._report_give_back(job, now, why)

    def _give_back(self, now: float, why: str) -> None:
        job = self._job
        if job is None:
            return
        self._job = None
        self._report_give_back(job, now, why)
        self._next(now)

    def _report_give_back(self, job: _Job, now: float, why: str) -> None:
        self.failures.append((job.task_id, now, why))
        self.stats["mavlink.given_back"] += 1
        self._host.report(GiveBack(job.task_id, now, why))

    # -------------------------------------------------------------- control

    def _eta_fix(self) -> EtaFix:
        x, y, heading = self._pose()
        return EtaFix(x, y, math.radians(heading), self.speed)

    def _speed_range(self, now: float) -> tuple[float, float]:
        """The slowest and fastest ground speeds it can count on: the range it may ask
        for, unless requests fail (then the speed it holds)."""
        t = self.link.telemetry
        held = max(self.speeds.held if self.speeds.held is not None else self.speed, 1.0)
        if self._speed_refused or self._speed_ignored:
            return held, held
        full = self.speeds.ground_range()
        asked = self._last_speed
        if asked is None or t.airspeed is None:
            self._air_model = None
            return full
        # The airspeed a following autopilot would have now: the requests, through the
        # first-order lag of its speed response.
        lag = max(self.speeds.lag, 0.5)
        if self._air_model is None:
            self._air_model = t.airspeed
        else:
            dt = min(max(now - self._air_model_at, 0.0), 5.0)
            self._air_model += (asked - self._air_model) * (1.0 - math.exp(-dt / lag))
        self._air_model_at = now
        if abs(t.airspeed - self._air_model) <= 2.0 or abs(t.airspeed - asked) <= 2.5:
            self._short_since = None
            return full
        if self._short_since is None:
            self._short_since = now
        if now - self._short_since < max(3.0, 0.6 * lag):
            return full
        # Well off where a following autopilot would be, for most of a lag: requests
        # are not followed.
        self._speed_ignored = True
        self.stats["mavlink.speed_ignored"] += 1
        log.warning(
            "%s: mavlink: asked for %.1f m/s, flies %.1f: counting on the speed it holds",
            self._host.vehicle_id, asked, t.airspeed,
        )  # fmt: skip
        return held, held

    def _control(self, now: float) -> None:
        job = self._job
        if job is None or job.controller is None:
            return
        slowest, fastest = self._speed_range(now)
        cruise = self.speeds.cruise / self.speeds.ratio  # over the ground
        g = job.controller.update(now, self._eta_fix(), fastest, slowest, cruise)
        self.guidance = [*self.guidance[-1999:], (now, job.task_id, g)]
        if log.isEnabledFor(logging.DEBUG):
            x, y, h = self._pose()
            log.debug(
                "%s: mavlink: %s t=%.1f left=%.1f %s eta%+.1f path=%.0f to=(%.0f,%.0f) v=%.1f "
                "at=(%.0f,%.0f) hdg=%.0f gs=%.1f off=%.0f",
                self._host.vehicle_id, job.task_id, now, job.time - now, g.phase, g.eta_error,
                g.path, *g.waypoint, g.speed, x, y, h, self.speed, job.controller.offset,
            )  # fmt: skip
        if g.give_up is not None:
            self._give_back(now, g.give_up)
            return
        if now > job.time + 10.0:
            self._give_back(now, f"did not cross {job.time - now:.0f} s after its time")
            return
        self._goto(g, now)
        self._ask_speed(g.speed, now)

    def _goto(self, g: Guidance, now: float) -> None:
        wx, wy = g.send if g.send is not None else g.waypoint
        if math.hypot(wx, wy) > self.config.fence:
            # Never out of the fence: the nearest point on its edge instead.
            k = self.config.fence / math.hypot(wx, wy)
            wx, wy = wx * k, wy * k
        last = self._last_wp
        if last is not None:
            x, y, _ = self._pose()
            moved = math.hypot(wx - last[0], wy - last[1])
            far = math.hypot(wx - x, wy - y)
            if moved < max(15.0, 0.05 * far):
                return  # the same target (every one sent is acknowledged or retried)
        self._last_wp, self._last_wp_at = (wx, wy), now
        p = self.frame.to_geo(wx, wy)
        alt = max(self._altitude if self._altitude is not None else 0.0, self.config.floor)
        if self.config.mission_item:
            self.link.guided_waypoint(p.lat, p.lon, alt, now)
        else:
            # param1 ground speed (-1: default), param2 flags (0: no mode change),
            # param3 loiter radius (0: the autopilot's), param4 yaw (NaN: unchanged).
            self.link.command_int(
                "MAV_CMD_DO_REPOSITION", (-1.0, 0.0, 0.0, math.nan), p.lat, p.lon, alt, now
            )

    def _ask_speed(self, speed: float, now: float) -> None:
        """Ask for the airspeed (a rotorcraft: the ground speed) that flies ``speed`` m/s
        over the ground, within the autopilot's range, when it changes by 0.5 m/s."""
        if self._speed_refused:
            return
        want = round(self.speeds.to_air(speed) * 2.0) / 2.0
        lo, hi = self.speeds.air_min, self.speeds.air_max
        want = min(max(want, math.ceil(lo * 2.0) / 2.0), math.floor(hi * 2.0) / 2.0)
        if self._last_speed is not None and abs(want - self._last_speed) < 0.5:
            return
        self._speed_asked_at = now
        self._last_speed = want
        kind = 1.0 if self.eta_config.hover else 0.0  # ground speed for a copter, else airspeed
        self.link.command_long("MAV_CMD_DO_CHANGE_SPEED", (kind, want, -1.0), now)

    # -------------------------------------------------------------- crossings

    def _on_fix(self) -> None:
        t = self.link.telemetry
        x, y, _ = self._pose()
        when = t.position_at
        prev, self._prev_fix = self._prev_fix, (when, x, y)
        job = self._job
        if job is None or job.controller is None or prev is None:
            return
        ctl = job.controller
        if ctl.phase is not Phase.RUN_IN:
            return
        a0, a1 = ctl.along(prev[1], prev[2]), ctl.along(x, y)
        if not (a0 < 0.0 <= a1):
            return
        f = -a0 / (a1 - a0) if a1 > a0 else 1.0
        tc = prev[0] + f * (when - prev[0])
        xc, yc = prev[1] + f * (x - prev[1]), prev[2] + f * (y - prev[2])
        heading = math.degrees(math.atan2(y - prev[2], x - prev[1])) % 360.0
        if abs((heading - job.heading + 180.0) % 360.0 - 180.0) > 60.0:
            return  # through the line the wrong way: not the crossing
        miss = abs(ctl.across(xc, yc))
        if miss > self.config.miss_distance:
            self._give_back(tc, f"missed the target by {miss:.0f} m")
            return
        self.crossings.append((job.task_id, tc, xc, yc, heading))
        for item, amount in job.task.consumes.items():
            self.payload[item] = self.payload.get(item, 0.0) - amount
        log.info(
            "%s: mavlink: crossed %s at t=%.2f (assigned %.2f, %+.2f s) at (%.0f, %.0f), "
            "%.1f m off, heading %.0f (assigned %.0f)",
            self._host.vehicle_id, job.task_id, tc, job.time, tc - job.time, xc, yc, miss,
            heading, job.heading % 360.0,
        )  # fmt: skip
        self._job = None
        self._host.report(Crossing(job.task_id, tc, xc, yc, heading))
        self._next(self._host.now)
