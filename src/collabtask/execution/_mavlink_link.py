"""The MAVLink conversation with one autopilot, sans-IO: what it says, what we ask, every answer.

Theory of operation
-------------------
:class:`AutopilotLink` reads decoded MAVLink 2 messages (any object with
``get_type()`` and the message's fields as attributes, as pymavlink decodes
them) with the time they arrived, and queues the messages to send as
:class:`Outgoing` (a message name and its fields, as pymavlink's
``<name>_send`` takes them).  It reads no clock and opens no socket: the
executor's adapter (:mod:`._mavlink`) feeds it and drains it.

* **Who.**  The autopilot is the first system whose HEARTBEAT names an
  autopilot (not ``MAV_AUTOPILOT_INVALID``) from component 1; every
  command targets it.  Its HEARTBEAT gives the autopilot type
  (ArduPilot, PX4), the vehicle type (fixed wing, multirotor), the armed
  flag, the system status and the mode, named through :data:`MODES`.
* **Telemetry.**  GLOBAL_POSITION_INT (position, velocity), VFR_HUD
  (airspeed, ground speed), ATTITUDE (yaw), SYS_STATUS and BATTERY_STATUS
  (battery remaining) fill :class:`Telemetry`.  When the link comes up the
  link asks for each stream with MAV_CMD_SET_MESSAGE_INTERVAL; an autopilot
  that refuses it, or never answers, is asked with REQUEST_DATA_STREAM.
* **Commands.**  Every COMMAND_LONG / COMMAND_INT waits for its
  COMMAND_ACK and every MISSION_ITEM_INT for its MISSION_ACK; one not
  answered within ``ack_timeout`` is sent again (COMMAND_LONG with its
  ``confirmation`` counted up), ``retries`` times, and then reported as
  unanswered.  A newer command of the same kind replaces a pending one.
  Each result is a :class:`CommandResult` the executor collects with
  :meth:`AutopilotLink.results`; a refusal is a NACK.
* **Parameters.**  :meth:`AutopilotLink.read_param` asks for one
  parameter by name (PARAM_REQUEST_READ, ``param_index`` -1), sent again
  like a command until its PARAM_VALUE arrives; an autopilot without that
  parameter does not answer (ArduPilot), which after every retry is a
  :class:`CommandResult` ``PARAM:<name>`` with ``NO_ACK``.  Values land in
  :attr:`AutopilotLink.params`.
* **Link loss.**  No HEARTBEAT for ``link_timeout`` seconds: the link is
  down (:attr:`AutopilotLink.up` false) and pending commands are dropped;
  the next HEARTBEAT brings it up again and asks for the streams anew.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = [
    "ACK_RESULTS",
    "CMD",
    "MODES",
    "AutopilotLink",
    "CommandResult",
    "LinkConfig",
    "Outgoing",
    "Telemetry",
    "mode_name",
]

# MAVLink common.xml enums used here (values from the message definitions).
CMD = {
    "MAV_CMD_NAV_WAYPOINT": 16,
    "MAV_CMD_DO_SET_MODE": 176,
    "MAV_CMD_DO_CHANGE_SPEED": 178,
    "MAV_CMD_DO_REPOSITION": 192,
    "MAV_CMD_SET_MESSAGE_INTERVAL": 511,
}
CMD_NAMES = {v: k for k, v in CMD.items()}
ACK_RESULTS = {
    0: "ACCEPTED",
    1: "TEMPORARILY_REJECTED",
    2: "DENIED",
    3: "UNSUPPORTED",
    4: "FAILED",
    5: "IN_PROGRESS",
    6: "CANCELLED",
}
"""MAV_RESULT names."""
MISSION_RESULTS = {
    0: "ACCEPTED",
    1: "ERROR",
    2: "UNSUPPORTED_FRAME",
    3: "UNSUPPORTED",
    4: "NO_SPACE",
    5: "INVALID",
    10: "DENIED",
    11: "OPERATION_CANCELLED",
    13: "INVALID_SEQUENCE",
}
"""MAV_MISSION_RESULT names (those an autopilot is documented to send)."""

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_INVALID = 8
MAV_AUTOPILOT_PX4 = 12
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_STATE_CRITICAL = 5
MAV_STATE_EMERGENCY = 6
MAV_TYPE_FIXED_WING = 1
MAV_TYPE_GCS = 6
MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
"""Altitude above home; x = latitude * 1e7, y = longitude * 1e7 (degE7)."""
_ROTORCRAFT_TYPES = frozenset({2, 3, 4, 13, 14, 15, 29})
"""MAV_TYPE: quadrotor, coaxial, helicopter, hexa-, octo-, tricopter, dodecarotor."""

ARDUPLANE_MODES = {
    0: "MANUAL", 1: "CIRCLE", 2: "STABILIZE", 3: "TRAINING", 4: "ACRO", 5: "FBWA",
    6: "FBWB", 7: "CRUISE", 8: "AUTOTUNE", 10: "AUTO", 11: "RTL", 12: "LOITER",
    13: "TAKEOFF", 14: "AVOID_ADSB", 15: "GUIDED", 17: "QSTABILIZE", 18: "QHOVER",
    19: "QLOITER", 20: "QLAND", 21: "QRTL", 22: "QAUTOTUNE", 23: "QACRO", 24: "THERMAL",
    25: "LOITER_ALT_QLAND",
}  # fmt: skip
ARDUCOPTER_MODES = {
    0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL",
    7: "CIRCLE", 9: "LAND", 11: "DRIFT", 13: "SPORT", 14: "FLIP", 15: "AUTOTUNE",
    16: "POSHOLD", 17: "BRAKE", 18: "THROW", 19: "AVOID_ADSB", 20: "GUIDED_NOGPS",
    21: "SMART_RTL", 22: "FLOWHOLD", 23: "FOLLOW", 24: "ZIGZAG", 25: "SYSTEMID",
    26: "AUTOROTATE", 27: "AUTO_RTL",
}  # fmt: skip
PX4_MAIN = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD",
            7: "STABILIZED", 8: "RATTITUDE"}  # fmt: skip
PX4_AUTO = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND",
            8: "FOLLOW_TARGET", 9: "PRECLAND"}  # fmt: skip

MODES = {"ArduPlane": ARDUPLANE_MODES, "ArduCopter": ARDUCOPTER_MODES}
"""ArduPilot custom_mode numbers by firmware (PX4 packs main/sub modes: :func:`mode_name`)."""

GUIDED = {"ArduPlane": "GUIDED", "ArduCopter": "GUIDED", "PX4": "AUTO.LOITER"}
"""The mode each firmware flies position targets in (PX4: Hold, which DO_REPOSITION uses)."""
FAILSAFE_MODES = frozenset(
    {"RTL", "QRTL", "QLAND", "LAND", "SMART_RTL", "AUTO_RTL", "AUTO.RTL", "AUTO.LAND"}
)
"""Modes an autopilot's failsafe switches to."""

STREAMS = {33: 10.0, 74: 4.0, 30: 10.0, 1: 1.0, 147: 1.0}
"""Messages asked for (id: Hz): GLOBAL_POSITION_INT, VFR_HUD, ATTITUDE, SYS_STATUS,
BATTERY_STATUS."""
DATA_STREAMS = {6: 10, 10: 10, 11: 4, 2: 1}
"""The REQUEST_DATA_STREAM fallback (stream id: Hz): POSITION (GLOBAL_POSITION_INT),
EXTRA1 (ATTITUDE), EXTRA2 (VFR_HUD), EXTENDED_STATUS (SYS_STATUS, BATTERY_STATUS)."""


def firmware(autopilot: int, vehicle_type: int) -> str:
    """``"ArduPlane"``, ``"ArduCopter"``, ``"PX4"`` or ``"unknown"`` from a HEARTBEAT."""
    if autopilot == MAV_AUTOPILOT_PX4:
        return "PX4"
    if autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
        if vehicle_type == MAV_TYPE_FIXED_WING or 19 <= vehicle_type <= 25:
            return "ArduPlane"
        if vehicle_type in _ROTORCRAFT_TYPES:
            return "ArduCopter"
    return "unknown"


def mode_name(fw: str, custom_mode: int) -> str:
    """The name of a HEARTBEAT ``custom_mode`` for firmware ``fw`` (``"MODE(n)"`` if unknown)."""
    if fw == "PX4":
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        name = PX4_MAIN.get(main, f"MODE({main})")
        return f"{name}.{PX4_AUTO.get(sub, sub)}" if main == 4 else name
    return MODES.get(fw, {}).get(custom_mode, f"MODE({custom_mode})")


@dataclass(frozen=True, slots=True)
class LinkConfig:
    """Timeouts and identities of the link."""

    link_timeout: float = 3.0
    """Seconds without HEARTBEAT after which the link is lost."""
    ack_timeout: float = 1.0
    """Seconds to wait for a COMMAND_ACK / MISSION_ACK before sending again."""
    retries: int = 3
    """Times a command is sent again before it is reported unanswered."""
    heartbeat: float = 1.0
    """Our own HEARTBEAT period (s): the autopilot's GCS failsafe watches it."""

    def __post_init__(self) -> None:
        for name in ("link_timeout", "ack_timeout", "heartbeat"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: expected a number > 0, got {v!r}")
        if self.retries < 0:
            raise ValueError(f"retries: expected >= 0, got {self.retries}")


@dataclass(frozen=True, slots=True)
class Outgoing:
    """One message to send: its MAVLink name and fields (pymavlink ``<name>_send`` kwargs)."""

    name: str
    fields: dict[str, Any]


@dataclass(frozen=True, slots=True)
class CommandResult:
    """The answer to one command: accepted, refused (a NACK), or none after every retry."""

    key: str
    """Which command (``"MAV_CMD_DO_REPOSITION"``, ``"MISSION_ITEM_INT"``, ...)."""
    ok: bool
    result: str
    """``"ACCEPTED"``, a MAV_RESULT / MAV_MISSION_RESULT name, or ``"NO_ACK"``."""
    attempts: int
    time: float

    @property
    def nack(self) -> bool:
        return not self.ok and self.result != "NO_ACK"


@dataclass(slots=True)
class Telemetry:
    """What the autopilot last said of itself (``None``: not heard yet)."""

    firmware: str = "unknown"
    vehicle_type: int = 0
    armed: bool = False
    mode: str = ""
    system_status: int = 0
    heartbeat_at: float = -math.inf
    lat: float | None = None
    lon: float | None = None
    alt: float | None = None
    """Altitude above mean sea level (m)."""
    relative_alt: float | None = None
    """Altitude above home (m)."""
    vn: float = 0.0
    ve: float = 0.0
    """Velocity north and east (m/s)."""
    position_at: float = -math.inf
    """Mission time of the position (mapped from the autopilot's ``time_boot_ms``)."""
    yaw: float | None = None
    """Yaw (radians, clockwise from north) from ATTITUDE."""
    airspeed: float | None = None
    groundspeed: float | None = None
    battery: float | None = None
    """Battery remaining (percent)."""

    @property
    def course(self) -> float | None:
        """True course over ground (degrees clockwise from north), else yaw; None: unknown."""
        if math.hypot(self.vn, self.ve) > 1.0:
            return math.degrees(math.atan2(self.ve, self.vn)) % 360.0
        if self.yaw is not None:
            return math.degrees(self.yaw) % 360.0
        return None


@dataclass(slots=True)
class _Pending:
    key: str
    message: Outgoing
    sent_at: float
    attempts: int = 1


@dataclass(slots=True)
class _Clock:
    """Maps the autopilot's boot time to mission time by the least-delayed arrival seen."""

    offset: float = math.inf
    last_boot: float = -math.inf

    def map(self, boot: float, now: float) -> float:
        if boot < self.last_boot - 1.0:
            self.offset = math.inf  # the autopilot rebooted
        self.last_boot = boot
        self.offset = min(self.offset, now - boot)
        return boot + self.offset


class AutopilotLink:
    """One autopilot's conversation (see the module doc)."""

    def __init__(
        self, config: LinkConfig | None = None, *, log: Callable[[str, str], None] | None = None
    ) -> None:
        self.config = config or LinkConfig()
        self.telemetry = Telemetry()
        self.target: tuple[int, int] | None = None
        """(system, component) of the autopilot, from its first HEARTBEAT."""
        self.up = False
        self._out: list[Outgoing] = []
        self._pending: dict[str, _Pending] = {}
        self._results: list[CommandResult] = []
        self._clock = _Clock()
        self._next_heartbeat = -math.inf
        self._interval_refused = False
        self._log = log or (lambda level, text: None)
        self.params: dict[str, float] = {}
        """Parameters the autopilot answered for (name -> value)."""
        self.statustext: list[tuple[int, str]] = []
        """(severity, text) of every STATUSTEXT the autopilot sent (newest last, 20 kept)."""

    # ------------------------------------------------------------------ inputs

    def receive(self, msg: Any, now: float) -> None:
        """One decoded message from the autopilot (others' messages are ignored)."""
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return
        src = (int(msg.get_srcSystem()), int(msg.get_srcComponent()))
        if kind == "HEARTBEAT":
            self._heartbeat(msg, src, now)
            return
        if self.target is None or src[0] != self.target[0]:
            return
        handler = _HANDLERS.get(kind)
        if handler is not None:
            handler(self, msg, now)

    def handle_timer(self, now: float) -> None:
        """Retries, our heartbeat, the link timeout (call every few tenths of a second)."""
        t = self.telemetry
        if self.up and now - t.heartbeat_at > self.config.link_timeout:
            self.up = False
            self._log("error", f"link lost: no HEARTBEAT for {now - t.heartbeat_at:.1f} s")
            self._pending.clear()
        if now >= self._next_heartbeat:
            self._next_heartbeat = now + self.config.heartbeat
            self._out.append(
                Outgoing(
                    "HEARTBEAT",
                    {
                        "type": MAV_TYPE_ONBOARD_CONTROLLER,
                        "autopilot": MAV_AUTOPILOT_INVALID,
                        "base_mode": 0,
                        "custom_mode": 0,
                        "system_status": 4,
                    },
                )
            )
        for key, p in list(self._pending.items()):
            if now - p.sent_at < self.config.ack_timeout:
                continue
            if p.attempts > self.config.retries:
                del self._pending[key]
                self._finish(key, False, "NO_ACK", p.attempts, now)
                continue
            p.attempts += 1
            p.sent_at = now
            msg = p.message
            if msg.name == "COMMAND_LONG":
                msg = Outgoing(msg.name, {**msg.fields, "confirmation": p.attempts - 1})
            self._out.append(msg)

    # ------------------------------------------------------------------ outputs

    def messages_to_send(self) -> list[Outgoing]:
        out, self._out = self._out, []
        return out

    def results(self) -> list[CommandResult]:
        """Command outcomes since the last call."""
        out, self._results = self._results, []
        return out

    def pending(self, key: str) -> bool:
        return key in self._pending

    # ------------------------------------------------------------------ commands

    def command_long(self, cmd: str, params: tuple[float, ...], now: float) -> None:
        """Send ``cmd`` (a :data:`CMD` name) in a COMMAND_LONG, acknowledged and retried."""
        p = (*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)[:7]
        fields: dict[str, Any] = {
            **self._target_fields(),
            "command": CMD[cmd],
            "confirmation": 0,
            **{f"param{i + 1}": float(v) for i, v in enumerate(p)},
        }
        self._send(cmd, Outgoing("COMMAND_LONG", fields), now)

    def command_int(
        self, cmd: str, params: tuple[float, float, float, float], lat: float, lon: float,
        alt: float, now: float,
    ) -> None:  # fmt: skip
        """Send ``cmd`` in a COMMAND_INT at (lat, lon, alt above home), acknowledged and retried."""
        fields: dict[str, Any] = {
            **self._target_fields(),
            "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            "command": CMD[cmd],
            "current": 0,
            "autocontinue": 0,
            **{f"param{i + 1}": float(v) for i, v in enumerate(params)},
            "x": round(lat * 1e7),
            "y": round(lon * 1e7),
            "z": float(alt),
        }
        self._send(cmd, Outgoing("COMMAND_INT", fields), now)

    def guided_waypoint(self, lat: float, lon: float, alt: float, now: float) -> None:
        """A guided-mode "goto": MISSION_ITEM_INT, MAV_CMD_NAV_WAYPOINT, ``current = 2``."""
        fields: dict[str, Any] = {
            **self._target_fields(),
            "seq": 0,
            "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            "command": CMD["MAV_CMD_NAV_WAYPOINT"],
            "current": 2,
            "autocontinue": 0,
            "param1": 0.0,
            "param2": 0.0,
            "param3": 0.0,
            "param4": 0.0,
            "x": round(lat * 1e7),
            "y": round(lon * 1e7),
            "z": float(alt),
            "mission_type": 0,
        }
        self._send("MISSION_ITEM_INT", Outgoing("MISSION_ITEM_INT", fields), now)

    def read_param(self, name: str, now: float) -> None:
        """Ask for parameter ``name`` (PARAM_REQUEST_READ by id), retried until answered."""
        fields: dict[str, Any] = {
            **self._target_fields(),
            "param_id": name.encode("ascii"),
            "param_index": -1,
        }
        self._send(f"PARAM:{name}", Outgoing("PARAM_REQUEST_READ", fields), now)

    def request_streams(self, now: float) -> None:
        """Ask for every stream the executor reads (SET_MESSAGE_INTERVAL, or the fallback)."""
        if self._interval_refused:
            self._request_data_streams()
            return
        for msg_id, hz in STREAMS.items():
            key = f"MAV_CMD_SET_MESSAGE_INTERVAL:{msg_id}"
            fields: dict[str, Any] = {
                **self._target_fields(),
                "command": CMD["MAV_CMD_SET_MESSAGE_INTERVAL"],
                "confirmation": 0,
                "param1": float(msg_id),
                "param2": 1e6 / hz,
                **{f"param{i}": 0.0 for i in range(3, 8)},
            }
            self._send(key, Outgoing("COMMAND_LONG", fields), now)

    def _request_data_streams(self) -> None:
        # REQUEST_DATA_STREAM has no acknowledgement; the telemetry arriving is its answer.
        for stream, hz in DATA_STREAMS.items():
            self._out.append(
                Outgoing(
                    "REQUEST_DATA_STREAM",
                    {
                        **self._target_fields(),
                        "req_stream_id": stream,
                        "req_message_rate": hz,
                        "start_stop": 1,
                    },
                )
            )

    def _target_fields(self) -> dict[str, int]:
        s, c = self.target if self.target is not None else (1, 1)
        return {"target_system": s, "target_component": c}

    def _send(self, key: str, msg: Outgoing, now: float) -> None:
        self._pending[key] = _Pending(key, msg, now)
        self._out.append(msg)

    def _finish(self, key: str, ok: bool, result: str, attempts: int, now: float) -> None:
        if key.startswith("MAV_CMD_SET_MESSAGE_INTERVAL:"):
            if not ok and not self._interval_refused:
                # Refused or unanswered: older autopilots take REQUEST_DATA_STREAM.
                self._interval_refused = True
                self._log("warning", f"SET_MESSAGE_INTERVAL {result}: using REQUEST_DATA_STREAM")
                self._request_data_streams()
            key = "MAV_CMD_SET_MESSAGE_INTERVAL"
        self._results.append(CommandResult(key, ok, result, attempts, now))

    # ------------------------------------------------------------------ handlers

    def _heartbeat(self, msg: Any, src: tuple[int, int], now: float) -> None:
        if msg.autopilot == MAV_AUTOPILOT_INVALID or msg.type in (MAV_TYPE_GCS, 18):
            return  # a ground station or a companion, not the autopilot
        if self.target is None:
            if src[1] != 1:
                return
            self.target = src
        elif src != self.target:
            return
        t = self.telemetry
        t.vehicle_type = int(msg.type)
        t.firmware = firmware(int(msg.autopilot), int(msg.type))
        t.armed = bool(msg.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
        t.mode = mode_name(t.firmware, int(msg.custom_mode))
        t.system_status = int(msg.system_status)
        t.heartbeat_at = now
        if not self.up:
            self.up = True
            self._log(
                "info", f"link up: {t.firmware} in {t.mode}, {'armed' if t.armed else 'disarmed'}"
            )
            self.request_streams(now)

    def _global_position(self, msg: Any, now: float) -> None:
        t = self.telemetry
        t.lat, t.lon = msg.lat / 1e7, msg.lon / 1e7
        t.alt, t.relative_alt = msg.alt / 1000.0, msg.relative_alt / 1000.0
        t.vn, t.ve = msg.vx / 100.0, msg.vy / 100.0
        t.position_at = self._clock.map(msg.time_boot_ms / 1000.0, now)

    def _vfr_hud(self, msg: Any, now: float) -> None:
        self.telemetry.airspeed = float(msg.airspeed)
        self.telemetry.groundspeed = float(msg.groundspeed)

    def _attitude(self, msg: Any, now: float) -> None:
        self.telemetry.yaw = float(msg.yaw)

    def _battery(self, msg: Any, now: float) -> None:
        if msg.battery_remaining >= 0:
            self.telemetry.battery = float(msg.battery_remaining)

    def _statustext(self, msg: Any, now: float) -> None:
        text = str(msg.text).rstrip("\x00")
        self.statustext = [*self.statustext[-19:], (int(msg.severity), text)]
        if msg.severity <= 4:
            self._log("warning", f"autopilot says: {text}")

    def _command_ack(self, msg: Any, now: float) -> None:
        name = CMD_NAMES.get(int(msg.command), str(msg.command))
        result = ACK_RESULTS.get(int(msg.result), str(msg.result))
        key = name
        if name == "MAV_CMD_SET_MESSAGE_INTERVAL":
            key = next((k for k in self._pending if k.startswith(name + ":")), name)
        p = self._pending.get(key)
        if p is None:
            return  # an answer to a command we no longer wait for
        if result == "IN_PROGRESS":
            p.sent_at = now  # the final answer follows
            return
        del self._pending[key]
        self._finish(key, result == "ACCEPTED", result, p.attempts, now)

    def _param_value(self, msg: Any, now: float) -> None:
        raw = msg.param_id
        name = (raw.decode("ascii", "replace") if isinstance(raw, bytes) else str(raw)).rstrip(
            "\x00"
        )
        value = float(msg.param_value)
        if not math.isfinite(value):
            return
        self.params[name] = value
        p = self._pending.pop(f"PARAM:{name}", None)
        if p is not None:
            self._finish(f"PARAM:{name}", True, "ACCEPTED", p.attempts, now)

    def _mission_ack(self, msg: Any, now: float) -> None:
        p = self._pending.pop("MISSION_ITEM_INT", None)
        if p is None:
            return
        result = MISSION_RESULTS.get(int(msg.type), str(msg.type))
        self._finish("MISSION_ITEM_INT", result == "ACCEPTED", result, p.attempts, now)


_HANDLERS: dict[str, Callable[[AutopilotLink, Any, float], None]] = {
    "GLOBAL_POSITION_INT": AutopilotLink._global_position,
    "VFR_HUD": AutopilotLink._vfr_hud,
    "ATTITUDE": AutopilotLink._attitude,
    "SYS_STATUS": AutopilotLink._battery,
    "BATTERY_STATUS": AutopilotLink._battery,
    "STATUSTEXT": AutopilotLink._statustext,
    "COMMAND_ACK": AutopilotLink._command_ack,
    "MISSION_ACK": AutopilotLink._mission_ack,
    "PARAM_VALUE": AutopilotLink._param_value,
}
"""Message name -> handler (HEARTBEAT is handled first: it names the autopilot)."""
