"""The bridge: a non-bidding team member that is also a ROS 2 graph participant.

Theory of operation
-------------------
The team side is the web console's live binding
(:class:`collabtask.console.LiveBinding`): an operator node with its own
identity, ``can_lead=False``, driven by the net runtime on this process's
asyncio loop, and the console's world model (:class:`collabtask.console.Console`)
over it -- missions, parts, states, assignees, awarded times, true bearings,
alerts.  Nothing of the protocol is decided here.

The graph side (:class:`._dds.Graph`) publishes

* on each vehicle telemetry fix heard (``VehicleSeen``), the vehicle's
  ``sensor_msgs/NavSatFix`` on ``collabtask/vehicles/<id>/fix`` (WGS84; a team
  without an origin has none) and its ``geometry_msgs/PoseStamped`` on
  ``collabtask/vehicles/<id>/pose`` in the ENU frame about the team origin
  (``header.frame_id`` = ``--frame``), stamped with the fix's own time;
* every ``--state-period`` seconds, the ``collabtask_msgs/TeamState`` on
  ``collabtask/state`` (transient local: a late subscriber gets the latest);

and takes commands from ``collabtask/command`` (``collabtask_msgs/TaskCommand``)
and ``collabtask/command_json`` (``std_msgs/String``, :mod:`._commands`),
answering each on ``collabtask/command_result``.  Open-RMF: ``BidNotice`` on
``rmf_task/bid_notice`` is answered on ``rmf_task/bid_response``;
``DispatchCommand`` on ``rmf_task/dispatch_request`` (AWARD injects, REMOVE
retracts) on ``rmf_task/dispatch_ack`` (:mod:`._rmf`).

A refused command is logged, counted by reason (:data:`._commands.REASONS`,
published in ``TeamState``) and answered with the error; it never reaches the
team.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import re
import time
from collections import Counter
from collections.abc import Mapping
from typing import Any

from collabtask.console import Console, ConsoleError, LiveBinding, MapOptions
from collabtask.geo import Frame, GeoPoint, true_bearing
from collabtask.protocol import Event, LocalProtocolError, VehicleSeen

from ._commands import Command, Refusal, from_json, from_task_command, reason_of
from ._dds import STATE_QOS, Graph, stamp
from ._rmf import dry_run, mission_from_request
from ._types import (
    Alert,
    BidNotice,
    BidProposal,
    BidResponse,
    CommandResult,
    DispatchAck,
    DispatchCommand,
    Header,
    Mission,
    NavSatFix,
    NavSatStatus,
    Part,
    Point,
    Pose,
    PoseStamped,
    Quaternion,
    String,
    TaskCommand,
    TeamState,
    Vehicle,
)

__all__ = ["TOPICS", "Bridge", "topic_name"]

log = logging.getLogger("collabtask.ros2")

TOPICS: Mapping[str, str] = {
    "state": "collabtask/state",
    "command": "collabtask/command",
    "command_json": "collabtask/command_json",
    "command_result": "collabtask/command_result",
    "fix": "collabtask/vehicles/{id}/fix",
    "pose": "collabtask/vehicles/{id}/pose",
    "bid_notice": "rmf_task/bid_notice",
    "bid_response": "rmf_task/bid_response",
    "dispatch_request": "rmf_task/dispatch_request",
    "dispatch_ack": "rmf_task/dispatch_ack",
}
"""ROS 2 topic names; ROS sees them as absolute (``/collabtask/state``), no namespace applied."""

_POLL = 0.05
"""Seconds between looks at the graph's readers."""
_NAN = math.nan


def topic_name(vehicle: str) -> str:
    """``vehicle`` as one ROS 2 name token: letters, digits and ``_``, not starting with a digit."""
    token = re.sub(r"[^A-Za-z0-9_]", "_", vehicle)
    token = re.sub(r"__+", "_", token)
    return token if token and not token[0].isdigit() else f"v_{token}"


def _num(v: object, default: float = _NAN) -> float:
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else default


class Bridge:
    """One ``collabtask ros2`` process: the live binding, its console model, the DDS graph."""

    def __init__(
        self,
        binding: LiveBinding,
        graph: Graph,
        *,
        options: MapOptions | None = None,
        frame_id: str = "collabtask_enu",
        fleet: str = "collabtask",
        categories: Mapping[str, str] | None = None,
        places: Mapping[str, GeoPoint] | None = None,
        state_period: float = 1.0,
    ) -> None:
        self.binding = binding
        self.console = Console(binding, options)
        self.graph = graph
        self.frame_id = frame_id
        self.fleet = fleet
        self.categories = dict(categories or {})
        self.places = dict(places or {})
        self.state_period = state_period
        origin = binding.origin
        self.frame = Frame(origin) if origin is not None else None
        self.refusals: Counter[str] = Counter()
        """Refused commands by reason."""
        self._state_w = graph.writer(TOPICS["state"], TeamState, STATE_QOS)
        self._result_w = graph.writer(TOPICS["command_result"], CommandResult)
        self._bid_w = graph.writer(TOPICS["bid_response"], BidResponse)
        self._ack_w = graph.writer(TOPICS["dispatch_ack"], DispatchAck)
        self._json_r = graph.reader(TOPICS["command_json"], String)
        self._command_r = graph.reader(TOPICS["command"], TaskCommand)
        self._notice_r = graph.reader(TOPICS["bid_notice"], BidNotice)
        self._dispatch_r = graph.reader(TOPICS["dispatch_request"], DispatchCommand)
        self._vehicle_w: dict[str, tuple[Any, Any]] = {}
        self._seen: dict[str, VehicleSeen] = {}
        self._rmf_bodies: dict[str, dict[str, Any]] = {}
        """RMF task id -> the mission its bid notice asked for (awardable)."""
        self._rmf_groups: dict[str, str] = {}
        """RMF task id -> the group its award injected."""
        binding.runtime.listeners.append(self._on_event)

    # ---- the team's news

    def _unix(self, mission_time: float) -> float:
        return self.binding.clock.epoch + mission_time

    def _on_event(self, ev: Event) -> None:
        if isinstance(ev, VehicleSeen):
            try:
                self.publish_fix(ev)
            except Exception:  # a broken graph must not stop the team member
                log.exception("ros2: cannot publish %s's fix", ev.vehicle)

    def publish_fix(self, ev: VehicleSeen) -> None:
        """The vehicle's ``NavSatFix`` (geographic teams) and ``PoseStamped``."""
        self._seen[ev.vehicle] = ev
        writers = self._vehicle_w.get(ev.vehicle)
        if writers is None:
            token = topic_name(ev.vehicle)
            fix_w = None
            if self.frame is not None:
                fix_w = self.graph.writer(TOPICS["fix"].format(id=token), NavSatFix)
            pose_w = self.graph.writer(TOPICS["pose"].format(id=token), PoseStamped)
            writers = self._vehicle_w[ev.vehicle] = (fix_w, pose_w)
        when = stamp(self._unix(ev.time))
        yaw = ev.heading
        if self.frame is not None and writers[0] is not None:
            geo = self.frame.from_plane(ev.x, ev.y)
            fix = NavSatFix(
                header=Header(when, ev.vehicle),
                status=NavSatStatus(NavSatStatus.STATUS_FIX, NavSatStatus.SERVICE_GPS),
                latitude=geo.lat,
                longitude=geo.lon,
                altitude=_NAN,  # telemetry carries no altitude (NavSatFix: NaN when unknown)
            )
            writers[0].write(fix)
            # Telemetry headings are about true north at the vehicle; the pose's yaw is
            # about the frame's grid north (the two part by the meridian convergence).
            yaw = self.frame.grid_heading(ev.x, ev.y, true_bearing(ev.heading))
        half = math.radians(yaw) / 2.0
        pose = PoseStamped(
            header=Header(when, self.frame_id),
            pose=Pose(Point(ev.x, ev.y, 0.0), Quaternion(0.0, 0.0, math.sin(half), math.cos(half))),
        )
        writers[1].write(pose)

    def team_state(self) -> TeamState:
        """The console's world frame as a ``collabtask_msgs/TeamState``."""
        frame = self.console.snapshot(since_timeline=2**62)
        origin = self.binding.origin
        missions = [self._mission(g) for g in frame["tasks"]]
        vehicles = [
            Vehicle(
                id=v["id"],
                kind=v["kind"],
                alive=bool(v["alive"]),
                modelled=bool(v["modelled"]),
                task=v["task"] or "",
                fuel=_num(v["fuel"]),
                fuel_capacity=_num(v["fuel_capacity"]),
            )
            for v in frame["vehicles"]
        ]
        alerts = [
            Alert(
                id=a["id"],
                kind=a["kind"],
                severity=a["severity"],
                group=a["group"],
                index=int(a["index"]),
                node=str(a.get("node") or ""),
                mission=str(a.get("mission") or ""),
                detail=str(a.get("detail") or ""),
                count=int(a["count"]),
                last=stamp(self._unix(float(a["last"]))),
                acked=bool(a["acked"]),
            )
            for a in frame["alerts"]
        ]
        reasons = sorted(self.refusals)
        return TeamState(
            header=Header(stamp(time.time()), self.frame_id),
            geographic=origin is not None,
            origin_latitude=origin.lat if origin else _NAN,
            origin_longitude=origin.lon if origin else _NAN,
            origin_altitude=origin.alt if origin else _NAN,
            vehicles=vehicles,
            missions=missions,
            alerts=alerts,
            refused=sum(self.refusals.values()),
            refusal_reasons=reasons,
            refusal_counts=[self.refusals[r] for r in reasons],
        )

    def _mission(self, g: Mapping[str, Any]) -> Mission:
        geographic = self.frame is not None
        parts = []
        for p in g["tasks"]:
            t = p.get("time")
            parts.append(
                Part(
                    id=p["id"],
                    name=p["name"],
                    kind=p["kind"],
                    state=p["state"],
                    assignee=p["assignee"] or "",
                    latitude=float(p["lat"]) if geographic else _NAN,
                    longitude=float(p["lon"]) if geographic else _NAN,
                    x=float(p["x"]),
                    y=float(p["y"]),
                    has_time=t is not None,
                    time=stamp(self._unix(float(t))) if t is not None else stamp(0.0),
                    bearing_deg=_num(p.get("bearing")),
                    duration=float(p["duration"]),
                    failed=str(p.get("failed") or ""),
                )
            )
        finished = g.get("finished_at")
        return Mission(
            group=g["group"],
            mission=g["mission"],
            template=g["template"],
            # Retracted before any lead decomposed it, a mission has no parts to say so.
            state="retracted" if g.get("retracted_at") is not None else g["state"],
            lead=g["lead"] or "",
            issuer=g["issuer"] or "",
            version=int(g["version"]),
            latitude=float(g["lat"]) if geographic else _NAN,
            longitude=float(g["lon"]) if geographic else _NAN,
            x=float(g["x"]),
            y=float(g["y"]),
            injected_at=stamp(self._unix(float(g["injected_at"]))),
            finished=finished is not None,
            finished_at=stamp(self._unix(float(finished))) if finished is not None else stamp(0),
            parts=parts,
        )

    # ---- commands from the graph

    def refuse(self, reason: str, message: str, where: str) -> None:
        """Log and count one refusal."""
        self.refusals[reason] += 1
        log.warning("ros2: refused %s (%s): %s", where, reason, message)

    def execute(self, cmd: Command) -> str:
        """Run one command through the console; returns the group; raises :class:`Refusal`."""
        c = self.console
        fn = {"inject": c.inject, "retract": c.retract, "modify": c.modify}[cmd.action]
        try:
            group: str = c.answer(cmd.action, cmd.body, fn)
        except LookupError as exc:
            msg = str(exc.args[0]) if exc.args else str(exc)
            raise Refusal("group", msg) from None
        except (ValueError, LocalProtocolError, ConsoleError) as exc:
            raise Refusal(reason_of(str(exc)), str(exc)) from None
        return group

    def _command(self, cmd: Command | Refusal, where: str) -> None:
        rid = cmd.request_id if isinstance(cmd, Command) else ""
        try:
            if isinstance(cmd, Refusal):
                raise cmd
            group = self.execute(cmd)
        except Refusal as exc:
            self.refuse(exc.reason, str(exc), where)
            self._result_w.write(CommandResult(rid, False, "", str(exc)))
            return
        log.info("ros2: %s %s from %s", cmd.action, group, where)
        self._result_w.write(CommandResult(rid, True, group, ""))

    def on_json(self, msg: String) -> None:
        try:
            cmd: Command | Refusal = from_json(msg.data)
        except Refusal as exc:
            cmd = exc
        self._command(cmd, TOPICS["command_json"])

    def on_task_command(self, msg: TaskCommand) -> None:
        try:
            cmd: Command | Refusal = from_task_command(msg)
        except Refusal as exc:
            cmd = exc
        self._command(cmd, TOPICS["command"])

    # ---- Open-RMF

    def on_bid_notice(self, msg: BidNotice) -> None:
        """Answer with a proposal priced by a dry-run auction, or the errors (nothing is sent
        to the team)."""
        try:
            body = mission_from_request(
                msg.request,
                library=self.binding.library,
                categories=self.categories,
                places=self.places,
                now_unix=time.time(),
            )
            try:
                self.console.request(body)  # the inject's own checks: template, area, params
            except ValueError as exc:
                raise Refusal(reason_of(str(exc)), str(exc)) from None
            x, y = self.console.map.to_local(body["lat"], body["lon"])
            now = self.binding.clock.now()
            priced = dry_run(
                library=self.binding.library,
                template=body["template"],
                location=(x, y),
                params={k: float(v) for k, v in body["params"].items()},
                now=now,
                grid=self.binding.node.config.grid,
                vehicles=self._pricable(),
                solver=self.binding.node.config.solver,
            )
        except Refusal as exc:
            self.refuse(exc.reason, str(exc), f"{TOPICS['bid_notice']} {msg.task_id}")
            self._bid_w.write(
                BidResponse(task_id=msg.task_id, has_proposal=False, errors=[str(exc)])
            )
            return
        if not msg.dry_run:
            self._rmf_bodies[msg.task_id] = body
        proposal = BidProposal(
            fleet_name=self.fleet,
            expected_robot_name=",".join(dict.fromkeys(priced.vehicles)),
            task_id=msg.task_id,
            prev_cost=0.0,
            new_cost=priced.cost,
            finish_time=stamp(self._unix(priced.finish)),
        )
        log.info("ros2: bid on RMF task %s: cost %.3g", msg.task_id, priced.cost)
        self._bid_w.write(BidResponse(task_id=msg.task_id, has_proposal=True, proposal=proposal))

    def _pricable(self) -> list[VehicleSeen]:
        """Vehicles whose telemetry is current (not lost, not stale): those a dry run asks."""
        alive = {v.id for v in self.binding.vehicles() if v.alive and not v.modelled}
        return [s for vid, s in sorted(self._seen.items()) if vid in alive]

    def on_dispatch(self, msg: DispatchCommand) -> None:
        """AWARD injects the mission bid on; REMOVE retracts it; either is acknowledged."""
        if msg.fleet_name != self.fleet:
            return  # another fleet's dispatch
        where = f"{TOPICS['dispatch_request']} {msg.task_id}"
        try:
            if msg.type == DispatchCommand.TYPE_AWARD:
                body = self._rmf_bodies.get(msg.task_id)
                if body is None:
                    raise Refusal("rmf", f"task {msg.task_id!r}: no bid of ours to award")
                body = {**body, "request_id": f"rmf:{msg.task_id}"}
                self._rmf_groups[msg.task_id] = self.execute(Command("inject", body))
            elif msg.type == DispatchCommand.TYPE_REMOVE:
                group = self._rmf_groups.get(msg.task_id)
                if group is None:
                    raise Refusal("rmf", f"task {msg.task_id!r}: not awarded to this fleet")
                self.execute(Command("retract", {"group": group}))
            else:
                raise Refusal("rmf", f"type: expected 1 (AWARD) or 2 (REMOVE), got {msg.type}")
        except Refusal as exc:
            self.refuse(exc.reason, str(exc), where)
            self._ack_w.write(DispatchAck(msg.dispatch_id, False, [str(exc)]))
            return
        log.info("ros2: RMF %s of %s", "award" if msg.type == 1 else "removal", msg.task_id)
        self._ack_w.write(DispatchAck(msg.dispatch_id, True, []))

    # ---- driving

    def poll(self) -> None:
        """Handle what the graph sent since the last call."""
        for reader, handler in (
            (self._json_r, self.on_json),
            (self._command_r, self.on_task_command),
            (self._notice_r, self.on_bid_notice),
            (self._dispatch_r, self.on_dispatch),
        ):
            for sample in reader.take(16):
                try:
                    handler(sample)
                except Exception:  # one bad sample must not stop the bridge
                    log.exception("ros2: cannot handle %r", sample)

    def publish_state(self) -> None:
        self._state_w.write(self.team_state())

    async def run(self) -> None:
        """Join the team and the graph until cancelled."""
        team = asyncio.create_task(self.binding.run())
        try:
            while not self.binding.running:
                if self.binding.failure:
                    raise ConsoleError(f"cannot join the team: {self.binding.failure}")
                if team.done():
                    await team
                await asyncio.sleep(_POLL)
            log.info(
                "ros2: on the team as %s; ROS 2 domain %s",
                self.binding.node_id,
                self.graph.config.domain_id,
            )
            next_state = 0.0
            while True:
                self.poll()
                now = time.monotonic()
                if now >= next_state:
                    self.publish_state()
                    next_state = now + self.state_period
                await asyncio.sleep(_POLL)
        finally:
            team.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await team
