"""The MAVLink body, sans-IO: the link's message handling, the ETA controller, the executor.

Time is a fake clock throughout; the "autopilot" here is a kinematic
stand-in (a constant-radius turn towards its guided target) that speaks the
messages as pymavlink decodes them.  The JSBSim aircraft fly in
``test_mavlink_team.py``.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from collabtask.execution import (
    AutopilotLink,
    BodyReport,
    Crossing,
    EtaConfig,
    EtaController,
    EtaFix,
    GiveBack,
    LinkConfig,
    MavlinkConfig,
    MavlinkExecutor,
    Outgoing,
    Phase,
    Vehicle,
)
from collabtask.execution._mavlink import BID_MARGIN, BID_SPEED
from collabtask.execution._mavlink_bid import GatedFixedWingEstimator
from collabtask.execution._mavlink_link import mode_name
from collabtask.geo import Frame, GeoPoint
from collabtask.tasks import TaskLibrary
from collabtask.vehicles import Pose, load_vehicle_kinds

ORIGIN = GeoPoint(47.0, 8.0, 400.0)


class Msg:
    """A decoded message as pymavlink gives it: ``get_type()``, source ids, fields."""

    def __init__(self, kind: str, src: tuple[int, int] = (1, 1), **fields: Any) -> None:
        self._kind, self._src = kind, src
        self.__dict__.update(fields)

    def get_type(self) -> str:
        return self._kind

    def get_srcSystem(self) -> int:
        return self._src[0]

    def get_srcComponent(self) -> int:
        return self._src[1]


def heartbeat(mode: int = 15, *, armed: bool = True, autopilot: int = 3, kind: int = 1,
              status: int = 4, src: tuple[int, int] = (1, 1)) -> Msg:  # fmt: skip
    base = 1 | (128 if armed else 0)
    return Msg("HEARTBEAT", src, type=kind, autopilot=autopilot, base_mode=base,
               custom_mode=mode, system_status=status)  # fmt: skip


def ack(command: int, result: int = 0) -> Msg:
    return Msg("COMMAND_ACK", command=command, result=result)


# --------------------------------------------------------------------------- the link


def test_the_first_autopilot_heartbeat_brings_the_link_up_and_asks_for_every_stream() -> None:
    link = AutopilotLink()
    link.receive(heartbeat(src=(255, 190), kind=6, autopilot=8), 0.0)  # a ground station
    assert not link.up and link.target is None
    link.receive(heartbeat(src=(7, 1)), 0.0)
    assert link.up and link.target == (7, 1)
    t = link.telemetry
    assert (t.firmware, t.mode, t.armed) == ("ArduPlane", "GUIDED", True)
    out = link.messages_to_send()
    asks = [m for m in out if m.name == "COMMAND_LONG"]
    assert {int(m.fields["param1"]) for m in asks} == {33, 74, 30, 1, 147}
    assert all(m.fields["command"] == 511 and m.fields["target_system"] == 7 for m in asks)
    assert {m.fields["param2"] for m in asks if m.fields["param1"] == 33} == {1e5}  # 10 Hz


def test_a_refused_set_message_interval_is_a_nack_and_falls_back_on_request_data_stream() -> None:
    link = AutopilotLink()
    link.receive(heartbeat(), 0.0)
    link.messages_to_send()
    link.receive(ack(511, 3), 0.1)  # MAV_RESULT_UNSUPPORTED
    out = link.messages_to_send()
    assert {m.fields["req_stream_id"] for m in out if m.name == "REQUEST_DATA_STREAM"} == {
        6, 10, 11, 2
    }  # fmt: skip
    [result] = link.results()
    assert result.nack and result.key == "MAV_CMD_SET_MESSAGE_INTERVAL"
    assert result.result == "UNSUPPORTED"


def test_an_unanswered_command_is_sent_again_with_its_confirmation_counted_then_reported() -> None:
    link = AutopilotLink(LinkConfig(ack_timeout=1.0, retries=2, link_timeout=100.0))
    link.receive(heartbeat(), 0.0)
    for k in (511,) * 5:
        link.receive(ack(k), 0.0)
    link.results()
    link.messages_to_send()
    link.command_long("MAV_CMD_DO_CHANGE_SPEED", (0.0, 30.0, -1.0), 0.0)
    sent = [m.fields["confirmation"] for m in link.messages_to_send()]
    for now in (1.0, 2.0, 3.0):
        link.handle_timer(now)
        sent += [
            m.fields["confirmation"] for m in link.messages_to_send() if m.name == "COMMAND_LONG"
        ]
    assert sent == [0, 1, 2]
    [result] = link.results()
    assert (result.key, result.ok, result.result, result.attempts) == (
        "MAV_CMD_DO_CHANGE_SPEED", False, "NO_ACK", 3
    )  # fmt: skip
    assert not result.nack


def test_in_progress_waits_for_the_final_answer_and_a_denial_is_a_nack() -> None:
    link = AutopilotLink()
    link.receive(heartbeat(), 0.0)
    link.command_int("MAV_CMD_DO_REPOSITION", (-1.0, 0.0, 0.0, math.nan), 47.0, 8.0, 100.0, 0.0)
    out = [m for m in link.messages_to_send() if m.name == "COMMAND_INT"]
    assert out[0].fields["x"] == 470000000 and out[0].fields["y"] == 80000000
    assert out[0].fields["frame"] == 6  # MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    link.receive(ack(192, 5), 0.5)  # IN_PROGRESS
    assert link.pending("MAV_CMD_DO_REPOSITION") and not link.results()
    link.receive(ack(192, 2), 0.8)  # DENIED
    [r] = [r for r in link.results() if r.key == "MAV_CMD_DO_REPOSITION"]
    assert r.nack and r.result == "DENIED"


def test_a_guided_goto_is_a_mission_item_int_with_current_2_answered_by_mission_ack() -> None:
    link = AutopilotLink()
    link.receive(heartbeat(), 0.0)
    link.messages_to_send()
    link.guided_waypoint(47.0, 8.0, 120.0, 0.0)
    [m] = [m for m in link.messages_to_send() if m.name == "MISSION_ITEM_INT"]
    assert (m.fields["command"], m.fields["current"], m.fields["z"]) == (16, 2, 120.0)
    link.receive(Msg("MISSION_ACK", type=0, mission_type=0), 0.2)
    [r] = [r for r in link.results() if r.key == "MISSION_ITEM_INT"]
    assert r.ok


def test_no_heartbeat_for_the_timeout_loses_the_link_and_the_next_brings_it_back() -> None:
    link = AutopilotLink(LinkConfig(link_timeout=3.0))
    link.receive(heartbeat(), 0.0)
    link.handle_timer(2.9)
    assert link.up
    link.handle_timer(3.1)
    assert not link.up
    link.messages_to_send()
    link.receive(heartbeat(), 4.0)
    assert link.up
    assert any(m.name == "COMMAND_LONG" for m in link.messages_to_send())  # streams again


def test_telemetry_fills_position_speed_course_and_battery() -> None:
    link = AutopilotLink()
    link.receive(heartbeat(), 0.0)
    link.receive(Msg("GLOBAL_POSITION_INT", time_boot_ms=5000, lat=470000000, lon=80000000,
                     alt=500000, relative_alt=100000, vx=0, vy=3000, vz=0, hdg=9000), 1.0)  # fmt: skip
    link.receive(Msg("VFR_HUD", airspeed=31.0, groundspeed=30.0, heading=90, throttle=50,
                     alt=500.0, climb=0.0), 1.0)  # fmt: skip
    link.receive(Msg("BATTERY_STATUS", battery_remaining=64), 1.0)
    t = link.telemetry
    assert (t.lat, t.lon, t.relative_alt, t.battery) == (47.0, 8.0, 100.0, 64.0)
    assert t.course == pytest.approx(90.0)  # east
    assert t.position_at == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("fw", "mode", "name"),
    [("ArduPlane", 15, "GUIDED"), ("ArduPlane", 11, "RTL"), ("ArduCopter", 4, "GUIDED"),
     ("ArduCopter", 6, "RTL"), ("PX4", (4 << 16) | (3 << 24), "AUTO.LOITER"),
     ("PX4", 6 << 16, "OFFBOARD"), ("ArduPlane", 99, "MODE(99)")],
)  # fmt: skip
def test_modes_are_named_per_firmware(fw: str, mode: int, name: str) -> None:
    assert mode_name(fw, mode) == name


# --------------------------------------------------------------------------- the ETA controller


@dataclass
class Kinematic:
    """An aircraft that turns at ``radius`` towards its guided target at the speed asked."""

    x: float
    y: float
    course: float
    speed: float
    radius: float = 100.0
    follows_speed: bool = True
    target: tuple[float, float] | None = None
    ask: float | None = None

    def step(self, dt: float) -> None:
        if self.ask is not None and self.follows_speed:
            self.speed += max(min(self.ask - self.speed, 2.0 * dt), -2.0 * dt)
        if self.target is not None:
            want = math.atan2(self.target[1] - self.y, self.target[0] - self.x)
            err = (want - self.course + math.pi) % (2 * math.pi) - math.pi
            rate = self.speed / self.radius
            self.course += max(min(err, rate * dt), -rate * dt)
        self.x += self.speed * dt * math.cos(self.course)
        self.y += self.speed * dt * math.sin(self.course)


def _fly(
    ctl: EtaController, plane: Kinematic, until: float, *, period: float = 0.5
) -> tuple[float | None, float | None, list[str]]:
    """Fly until the crossing (time, heading) or ``until``; also every give-up reason."""
    now, dt = 0.0, 0.05
    next_control = 0.0
    reasons: list[str] = []
    while now < until:
        if now >= next_control:
            next_control += period
            fix = EtaFix(plane.x, plane.y, plane.course, plane.speed)
            held = None if plane.follows_speed else plane.speed
            g = ctl.update(now, fix, held, held)
            if g.give_up:
                reasons.append(g.give_up)
                return None, None, reasons
            plane.target = g.send or g.waypoint
            plane.ask = g.speed
        a0 = ctl.along(plane.x, plane.y)
        plane.step(dt)
        now += dt
        a1 = ctl.along(plane.x, plane.y)
        if ctl.phase is Phase.RUN_IN and a0 < 0.0 <= a1:
            return now - dt * a1 / (a1 - a0), math.degrees(plane.course) % 360.0, reasons
    return None, None, reasons


CONFIG = EtaConfig(turn_radius=110.0, cruise=30.0, max_speed=36.0, min_speed=22.0, run_in=250.0)


IGNORED = pytest.mark.xfail(
    reason="known limitation: with every speed request ignored, the path model's corner "
    "and pursuit errors are left uncorrected on this geometry (docs/autopilot.md)",
    strict=True,
)
"""Only where it is known to miss: a geometry that starts passing must lose its mark."""

_SIDES = [
    pytest.param(
        follows,
        early,
        heading,
        marks=IGNORED if (not follows, early, heading) == (True, 0.0, 45.0) else (),
    )
    for follows in (True, False)
    for early in (0.0, 20.0)
    for heading in (0.0, 90.0, 180.0, 270.0, 45.0)
]


@pytest.mark.parametrize(("follows_speed", "early", "heading"), _SIDES)
def test_the_controller_crosses_on_time_and_heading_from_any_side(
    heading: float, early: float, follows_speed: bool
) -> None:
    plane = Kinematic(2000.0, 300.0, math.pi, 30.0, follows_speed=follows_speed)
    # The time its bid offers (the body's estimator: turns BID_MARGIN times wider, through
    # the gate), at cruise, plus ``early`` seconds to lose.
    kind = load_vehicle_kinds()["fixed-wing"].replace(
        max_speed=CONFIG.cruise,
        min_turn_radius=BID_MARGIN * CONFIG.turn_radius,
        approach_distance=CONFIG.run_in + 3.0 * CONFIG.turn_radius,
    )
    app = GatedFixedWingEstimator().approach(
        kind=kind, start=Pose(2000.0, 300.0, 180.0), target=(0.0, 0.0),
        headings=np.array([heading]),
    )  # fmt: skip
    when = float(app.min_duration[0]) + early
    ctl = EtaController(CONFIG, (0.0, 0.0), heading, when)
    t, h, reasons = _fly(ctl, plane, when + 30.0)
    assert t is not None and h is not None, reasons
    assert abs(t - when) <= 1.5
    assert abs((h - heading + 180.0) % 360.0 - 180.0) <= 15.0


def test_when_the_time_cannot_be_met_it_gives_the_task_back_well_before_it() -> None:
    plane = Kinematic(3000.0, 0.0, math.pi, 30.0)
    ctl = EtaController(CONFIG, (0.0, 0.0), 0.0, 40.0)  # 3 km and a U-turn in 40 s
    t, _, reasons = _fly(ctl, plane, 60.0)
    assert t is None and reasons and "cannot cross on time" in reasons[0]


def test_early_it_lengthens_the_path_and_very_early_it_loiters() -> None:
    fix = EtaFix(1500.0, 0.0, math.pi, 30.0)
    on_time = EtaController(CONFIG, (0.0, 0.0), 90.0, 60.0)
    on_time.update(0.0, fix)
    early = EtaController(CONFIG, (0.0, 0.0), 90.0, 90.0)
    early.update(0.0, fix)
    assert early.offset > on_time.offset
    hours = EtaController(CONFIG, (0.0, 0.0), 90.0, 3600.0)
    assert hours.update(0.0, fix).phase is Phase.LOITER


def test_a_rotorcraft_holds_at_the_gate_when_early() -> None:
    config = EtaConfig(turn_radius=5.0, cruise=12.0, max_speed=15.0, run_in=60.0, hover=True)
    ctl = EtaController(config, (0.0, 0.0), 0.0, 600.0)
    g = ctl.update(0.0, EtaFix(500.0, 500.0, 0.0, 0.0))
    assert g.phase is Phase.LOITER and g.waypoint == pytest.approx(ctl.gate)


# --------------------------------------------------------------------------- the executor


class FakeHost:
    """A fake clock and the body's reports (an :class:`ExecutorHost`)."""

    def __init__(self) -> None:
        self.now = 0.0
        self.vehicle_id = "v0"
        self.reports: list[BodyReport] = []
        self._queue: list[tuple[float, int, Callable[[float], None]]] = []
        self._seq = itertools.count()

    def call_at(self, when: float, fn: Callable[[float], None]) -> None:
        heapq.heappush(self._queue, (max(when, self.now), next(self._seq), fn))

    def report(self, report: BodyReport) -> None:
        self.reports.append(report)

    def run_until(self, t: float, each: Callable[[float], None] | None = None) -> None:
        while self._queue and self._queue[0][0] <= t:
            when, _, fn = heapq.heappop(self._queue)
            self.now = when
            if each is not None:
                each(when)
            fn(when)
        self.now = t


class FakeAutopilot:
    """ArduPlane in GUIDED as far as the executor can tell: a :class:`MavlinkPort`."""

    def __init__(
        self, host: FakeHost, plane: Kinematic, params: dict[str, float] | None = None
    ) -> None:
        self.host, self.plane = host, plane
        self.params = dict(params or {})
        """What it answers PARAM_REQUEST_READ for (nothing else, as ArduPilot)."""
        self.frame = Frame(ORIGIN)
        self.mode = 15
        self.silent = False
        self.refuse: set[int] = set()
        self.commands: list[Outgoing] = []
        self._inbox: list[Msg] = []
        self._t = 0.0
        self._next_hb = 0.0
        self._next_fix = 0.0

    def advance(self, now: float) -> None:
        while self._t < now:
            self.plane.step(0.05)
            self._t += 0.05
        if self.silent:
            return
        if now >= self._next_hb:
            self._next_hb = now + 1.0
            self._inbox.append(heartbeat(self.mode))
        if now >= self._next_fix:
            self._next_fix = now + 0.1
            p = self.frame.to_geo(self.plane.x, self.plane.y, 100.0)
            v = self.plane.speed
            self._inbox.append(
                Msg("GLOBAL_POSITION_INT", time_boot_ms=int(now * 1000), lat=round(p.lat * 1e7),
                    lon=round(p.lon * 1e7), alt=round(p.alt * 1000), relative_alt=100000,
                    vx=round(v * math.sin(self.plane.course) * 100),
                    vy=round(v * math.cos(self.plane.course) * 100), vz=0, hdg=0)
            )  # fmt: skip
            self._inbox.append(Msg("VFR_HUD", airspeed=v, groundspeed=v, heading=0,
                                   throttle=50, alt=500.0, climb=0.0))  # fmt: skip

    def receive(self) -> list[Any]:
        out, self._inbox = self._inbox, []
        return out

    def send(self, message: Outgoing) -> None:
        self.commands.append(message)
        if self.silent:
            return
        f = message.fields
        if message.name == "PARAM_REQUEST_READ":
            name = f["param_id"].decode()
            if f["param_index"] == -1 and name in self.params:
                self._inbox.append(Msg("PARAM_VALUE", param_id=name, param_value=self.params[name],
                                       param_type=9, param_count=len(self.params), param_index=0))  # fmt: skip
            return
        if message.name in ("COMMAND_LONG", "COMMAND_INT"):
            cmd = int(f["command"])
            if cmd in self.refuse or (cmd == 192 and self.mode != 15):
                self._inbox.append(ack(cmd, 2 if cmd in self.refuse else 4))
                return
            if cmd == 192:
                e, n, _ = self.frame.to_local(GeoPoint(f["x"] / 1e7, f["y"] / 1e7, 0.0))
                self.plane.target = (e, n)
            elif cmd == 178:
                lo = self.params.get("AIRSPEED_MIN", 0.0)
                hi = self.params.get("AIRSPEED_MAX", math.inf)
                if not lo <= float(f["param2"]) <= hi:  # ArduPlane's do_change_speed
                    self._inbox.append(ack(cmd, 4))
                    return
                self.plane.ask = float(f["param2"])
            self._inbox.append(ack(cmd, 0))

    def close(self) -> None:
        pass


def _body(
    params: dict[str, float] | None = None, *, follows_speed: bool = True, **config: Any
) -> tuple[FakeHost, FakeAutopilot, MavlinkExecutor]:
    host = FakeHost()
    plane = Kinematic(1600.0, 200.0, math.pi, 30.0, radius=110.0, follows_speed=follows_speed)
    ap = FakeAutopilot(host, plane, params)
    options: dict[str, Any] = {"turn_radius": 110.0, "cruise": 30.0, "max_speed": 36.0,
                               "run_in": 250.0, **config}  # fmt: skip
    cfg = MavlinkConfig(origin=ORIGIN, **options)
    body = MavlinkExecutor(Vehicle(id="v0", kind="fixed-wing", at=(0.0, 0.0, 0.0)), host, cfg, ap)
    host.run_until(3.0, ap.advance)
    return host, ap, body


def _verify_task() -> Any:
    lib = TaskLibrary.default()
    return lib.decompose("three-phase", (0.0, 0.0), now=0.0).tasks[0]


def test_the_body_reports_pose_from_the_fix_and_bids_only_when_it_can_fly() -> None:
    host, ap, body = _body()
    s = body.state
    assert (s.x, s.y) == pytest.approx((ap.plane.x, ap.plane.y), abs=5.0)  # its last fix
    assert s.heading == pytest.approx(180.0, abs=1.0)  # westbound, paper's convention
    task = _verify_task()
    assert body.bidder is not None
    assert body.bidder.cost(task, now=host.now, commitments=()) is not None
    ap.mode = 12  # LOITER: a person has it
    host.run_until(5.0, ap.advance)
    assert body.unready() == "mode LOITER"
    assert body.bidder.cost(task, now=host.now, commitments=()) is None


def test_the_body_flies_an_award_and_reports_the_crossing_from_its_fix() -> None:
    host, ap, body = _body()
    task = _verify_task()
    when = host.now + 75.0
    body.assigned("g/0", task, {"time": when, "heading": 90.0})
    host.run_until(when + 20.0, ap.advance)
    [c] = host.reports
    assert isinstance(c, Crossing)
    assert abs(c.time - when) <= 1.5 and c.heading is not None
    assert abs((c.heading - 90.0 + 180.0) % 360.0 - 180.0) <= 15.0
    names = {CMD for m in ap.commands if (CMD := int(m.fields.get("command", 0)))}
    assert 192 in names and 178 in names
    assert names <= {192, 178, 511}  # never arms, takes off or changes mode
    assert body.stats["mavlink.speed_ignored"] == 0  # it follows the requests


REFUSED = "autopilot refused MAV_CMD_DO_REPOSITION: FAILED"  # ArduPlane: GUIDED only


@pytest.mark.parametrize(
    ("cut", "why"),
    [
        ("link", ("link lost: no HEARTBEAT for 3 s",)),
        (12, ("autopilot switched out of GUIDED to LOITER", REFUSED)),  # a person
        (11, ("autopilot failsafe: mode RTL", REFUSED)),  # the autopilot's failsafe
    ],
)
def test_a_lost_link_a_mode_change_or_a_failsafe_gives_the_task_back(
    cut: object, why: tuple[str, ...]
) -> None:
    host, ap, body = _body()
    body.assigned("g/0", _verify_task(), {"time": host.now + 75.0, "heading": 90.0})
    host.run_until(20.0, ap.advance)
    if cut == "link":
        ap.silent = True
    else:
        assert isinstance(cut, int)
        ap.mode = cut
        ap._next_hb = 0.0
    host.run_until(30.0, ap.advance)
    [g] = host.reports
    assert isinstance(g, GiveBack) and g.reason in why, g
    assert body.unready() is not None  # and it bids no more


def test_a_refused_reposition_is_an_error_the_operator_sees_and_gives_the_task_back(
    caplog: pytest.LogCaptureFixture,
) -> None:
    host, ap, body = _body()
    ap.refuse.add(192)
    body.assigned("g/0", _verify_task(), {"time": host.now + 75.0, "heading": 90.0})
    with caplog.at_level("ERROR", logger="collabtask.mavlink"):
        host.run_until(10.0, ap.advance)
    [g] = host.reports
    assert isinstance(g, GiveBack) and "refused MAV_CMD_DO_REPOSITION: DENIED" in g.reason
    assert body.stats["mavlink.nack.MAV_CMD_DO_REPOSITION"] == 1
    assert "autopilot refused MAV_CMD_DO_REPOSITION: DENIED" in caplog.text


def test_no_point_it_sends_leaves_the_fence() -> None:
    host, ap, body = _body(fence=1700.0)
    body.assigned("g/0", _verify_task(), {"time": host.now + 200.0, "heading": 90.0})
    host.run_until(60.0, ap.advance)
    frame = Frame(ORIGIN)
    for m in ap.commands:
        if m.name == "COMMAND_INT":
            e, n, _ = frame.to_local(GeoPoint(m.fields["x"] / 1e7, m.fields["y"] / 1e7, 0.0))
            assert math.hypot(e, n) <= 1700.0 + 1.0


# --------------------------------------------------------------------------- speeds


def test_a_parameter_is_read_by_name_and_asked_again_until_answered_or_reported() -> None:
    link = AutopilotLink(LinkConfig(ack_timeout=1.0, retries=2, link_timeout=100.0))
    link.receive(heartbeat(src=(3, 1)), 0.0)
    link.messages_to_send()
    link.read_param("AIRSPEED_MIN", 0.0)
    link.read_param("NO_SUCH", 0.0)
    [a, _] = link.messages_to_send()
    assert a.name == "PARAM_REQUEST_READ" and a.fields["param_id"] == b"AIRSPEED_MIN"
    assert a.fields["param_index"] == -1 and a.fields["target_system"] == 3
    link.receive(Msg("PARAM_VALUE", (3, 1), param_id="AIRSPEED_MIN", param_value=22.0,
                     param_type=9, param_count=900, param_index=12), 0.2)  # fmt: skip
    assert link.params == {"AIRSPEED_MIN": 22.0}
    sent = 0
    for now in (1.0, 2.0, 3.0, 4.0):
        link.handle_timer(now)
        sent += sum(m.name == "PARAM_REQUEST_READ" for m in link.messages_to_send())
    assert sent == 2  # the unanswered one, twice more
    results = {r.key: r for r in link.results() if r.key.startswith("PARAM:")}
    assert results["PARAM:AIRSPEED_MIN"].ok
    assert not results["PARAM:NO_SUCH"].ok and results["PARAM:NO_SUCH"].result == "NO_ACK"


PLANE_PARAMS = {"AIRSPEED_MIN": 24.0, "AIRSPEED_MAX": 34.0, "AIRSPEED_CRUISE": 29.0,
                "TECS_TIME_CONST": 4.0}  # fmt: skip


def test_the_body_reads_the_autopilots_speed_range_and_asks_only_within_it() -> None:
    host, ap, body = _body(PLANE_PARAMS, cruise=None, max_speed=None)
    sp = body.speeds
    assert (sp.air_min, sp.air_max, sp.cruise, sp.lag) == (24.0, 34.0, 29.0, 4.0)
    assert body.kind.max_speed == pytest.approx(BID_SPEED * 29.0)  # what it bids with
    for when, heading in ((host.now + 75.0, 90.0), (host.now + 160.0, 270.0)):
        body.assigned("g/0", _verify_task(), {"time": when, "heading": heading})
        host.run_until(when + 20.0, ap.advance)
        c = host.reports[-1]
        assert isinstance(c, Crossing) and abs(c.time - when) <= 1.5, c
    asked = [float(m.fields["param2"]) for m in ap.commands if m.fields.get("command") == 178]
    assert asked and all(24.0 <= v <= 34.0 for v in asked), asked
    assert body.stats["mavlink.nack.MAV_CMD_DO_CHANGE_SPEED"] == 0


def test_older_parameter_names_are_asked_for_when_the_new_ones_go_unanswered() -> None:
    old = {"ARSPD_FBW_MIN": 24.0, "ARSPD_FBW_MAX": 34.0, "TRIM_ARSPD_CM": 2900.0}  # ArduPlane 4.4
    host, ap, body = _body(old, cruise=None, max_speed=None)
    host.run_until(12.0, ap.advance)
    sp = body.speeds
    assert (sp.air_min, sp.air_max, sp.cruise) == (24.0, 34.0, 29.0)
    assert sp.lag == 5.0 and sp.missing == ["lag"]  # no TECS_TIME_CONST: the default
    asked = [m.fields["param_id"] for m in ap.commands if m.name == "PARAM_REQUEST_READ"]
    assert asked.index(b"AIRSPEED_MIN") < asked.index(b"ARSPD_FBW_MIN")


def test_the_operators_speeds_narrow_the_autopilots_range_and_never_widen_it() -> None:
    _, _, body = _body(PLANE_PARAMS, cruise=None, max_speed=40.0, min_speed=20.0)
    assert (body.speeds.air_min, body.speeds.air_max) == (24.0, 34.0)
    _, _, body = _body(PLANE_PARAMS, cruise=27.0, max_speed=31.0, min_speed=26.0)
    assert (body.speeds.air_min, body.speeds.air_max, body.speeds.cruise) == (26.0, 31.0, 27.0)


def test_a_speed_request_it_does_not_follow_is_noticed_within_a_lag_and_it_counts_on_its_speed(
    caplog: pytest.LogCaptureFixture,
) -> None:
    host, ap, body = _body(PLANE_PARAMS, follows_speed=False, cruise=None, max_speed=None)
    when = host.now + 70.0  # 33 m/s it asks for; the aircraft stays at 30
    body.assigned("g/0", _verify_task(), {"time": when, "heading": 90.0})
    with caplog.at_level("WARNING", logger="collabtask.mavlink"):
        host.run_until(host.now + 15.0, ap.advance)
    assert body.stats["mavlink.speed_ignored"] == 1
    assert "asked for 33.0 m/s, flies 30.0: counting on the speed it holds" in caplog.text
    # At the speed it holds the time cannot be made: given back, with 50 s left for a peer.
    [g] = host.reports
    assert isinstance(g, GiveBack) and "cannot cross on time" in g.reason
    assert when - g.time > 50.0


def test_the_speed_asked_for_leads_the_autopilots_lag() -> None:
    config = EtaConfig(turn_radius=100.0, cruise=30.0, max_speed=40.0, run_in=250.0,
                       speed_lag=5.0)  # fmt: skip
    ctl = EtaController(config, (0.0, 0.0), 0.0, 100.0)
    w, error = ctl.speed_for(330.0, 10.0, 20.0, 40.0, v0=30.0)
    k = 5.0 * (1.0 - math.exp(-2.0))
    assert w > 35.0 and w * (10.0 - k) + 30.0 * k == pytest.approx(330.0)  # on average, 33
    assert error == pytest.approx(0.0)
    w, error = ctl.speed_for(600.0, 10.0, 20.0, 40.0, v0=30.0)
    assert w == 40.0 and error > 600.0 / 40.0 - 10.0  # late, later than at 40 at once
    instant = EtaController(EtaConfig(turn_radius=100.0, cruise=30.0, max_speed=40.0),
                            (0.0, 0.0), 0.0, 100.0)  # fmt: skip
    assert instant.speed_for(330.0, 10.0, 20.0, 40.0, v0=30.0) == pytest.approx((33.0, 0.0))
