"""A MAVLink 2 endpoint for the tests: JSBSim aircraft that behave like ArduPlane in GUIDED.

Run as a process (``python tests/_mavsim.py --ports P1,P2 --starts ...``):
each aircraft is a JSBSim ``c172x`` (real flight dynamics) flown by a small
autopilot of its own, reached over UDP at ``udpout:127.0.0.1:Pi`` -- the
way ArduPilot SITL (or MAVProxy's ``--out``) pushes to a ground station
listening with ``udpin``.  What it implements of ArduPlane, and nothing
more, is what the executor relies on:

* HEARTBEAT at 1 Hz: MAV_TYPE_FIXED_WING, MAV_AUTOPILOT_ARDUPILOTMEGA,
  armed, ArduPlane's custom modes (GUIDED = 15, LOITER = 12, RTL = 11...).
* No telemetry until asked: MAV_CMD_SET_MESSAGE_INTERVAL (COMMAND_ACK) or
  REQUEST_DATA_STREAM; then GLOBAL_POSITION_INT, VFR_HUD, ATTITUDE,
  SYS_STATUS, BATTERY_STATUS at the rates asked.
* MAV_CMD_DO_REPOSITION in a COMMAND_INT, and MISSION_ITEM_INT with
  ``current = 2`` (MISSION_ACK), accepted in GUIDED only: it flies straight
  at the point along the line from where it was when told (L1 guidance),
  and circles it once there (WP_LOITER_RAD).
* MAV_CMD_DO_CHANGE_SPEED: the airspeed it holds (clamped to 30..48 m/s),
  or -- ``ignore-speed`` -- acknowledged and ignored (it keeps its trim).
* MAV_CMD_DO_SET_MODE; anything else is MAV_RESULT_UNSUPPORTED.

Test hooks, one per line on standard input (``I`` is the aircraft index):
``cut I`` (the link goes silent both ways), ``mode I NAME`` (a person
switches mode), ``nack I MAV_CMD_NAME N`` (refuse the next N such commands
with MAV_RESULT_DENIED), ``ignore-speed I``, ``battery I PCT``, ``quit``.
It prints ``ready`` once every aircraft flies, and with ``--track FILE``
writes ``t,i,x,y`` rows every second.
"""

from __future__ import annotations

import argparse
import math
import os
import select
import sys
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

import jsbsim
import pymap3d
from pymavlink import mavutil

FT = 0.3048
KT = 0.514444
GUIDED, LOITER, RTL = 15, 12, 11
MODES = {"MANUAL": 0, "CIRCLE": 1, "FBWA": 5, "AUTO": 10, "RTL": 11, "LOITER": 12, "GUIDED": 15}
CMD_NAMES = {176: "MAV_CMD_DO_SET_MODE", 178: "MAV_CMD_DO_CHANGE_SPEED", 192: "MAV_CMD_DO_REPOSITION",
             511: "MAV_CMD_SET_MESSAGE_INTERVAL"}  # fmt: skip
STREAM_MSGS = {6: (33,), 10: (30,), 11: (74,), 2: (1, 147)}
"""REQUEST_DATA_STREAM stream id -> message ids (as ArduPilot groups them)."""
L1 = 110.0
BANK_MAX = math.radians(45.0)
LOITER_RADIUS = 80.0


class Aircraft:
    """One JSBSim aircraft, its small autopilot and its MAVLink link."""

    def __init__(self, i: int, port: int, origin: tuple[float, float, float],
                 start: tuple[float, float, float], alt: float, speed: float) -> None:  # fmt: skip
        self.i = i
        self.origin = origin
        self.home_alt = origin[2]
        x, y, bearing = start
        lat, lon, _ = pymap3d.enu2geodetic(x, y, 0.0, *origin)
        fdm = jsbsim.FGFDMExec(None)
        fdm.set_debug_level(0)
        fdm.load_model("c172x")
        fdm.disable_output()  # the model's own CSV logging: nothing written to the cwd
        fdm["ic/h-sl-ft"] = (self.home_alt + alt) / FT
        fdm["ic/vc-kts"] = speed / KT
        fdm["ic/psi-true-deg"] = bearing
        fdm["ic/lat-geod-deg"] = lat
        fdm["ic/long-gc-deg"] = lon
        fdm.run_ic()
        fdm["propulsion/set-running"] = -1
        fdm["fcs/mixture-cmd-norm"] = 1.0
        fdm["ap/altitude_setpoint"] = (self.home_alt + alt) / FT
        fdm["ap/altitude_hold"] = 1
        self.fdm = fdm
        self.dt = fdm.get_delta_t()
        self.t = 0.0
        self.speed_sp = speed
        self.trim = speed
        self.ie = 0.0
        self.roll_i = 0.0
        self.mode = GUIDED
        self.target: tuple[float, float] | None = None
        self.track_from: tuple[float, float] = (x, y)
        self.target_alt = alt
        self.battery = 100.0
        self.cut = False
        self.ignore_speed = False
        self.nacks: dict[str, int] = {}
        self.intervals: dict[int, float] = {}
        self.next_send: dict[int, float] = {}
        self.next_hb = 0.0
        self.conn = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=i + 1, source_component=1,
            dialect="ardupilotmega",
        )  # fmt: skip
        self.commands = 0

    # -------------------------------------------------------------- physics

    def local(self) -> tuple[float, float]:
        e, n, _ = pymap3d.geodetic2enu(
            self.fdm["position/lat-geod-deg"], self.fdm["position/long-gc-deg"], 0.0,
            self.origin[0], self.origin[1], 0.0,
        )  # fmt: skip
        return float(e), float(n)

    def velocity(self) -> tuple[float, float]:
        return self.fdm["velocities/v-east-fps"] * FT, self.fdm["velocities/v-north-fps"] * FT

    def step(self) -> None:
        fdm = self.fdm
        v = fdm["velocities/vc-kts"] * KT
        err = self.speed_sp - v
        self.ie = min(max(self.ie + err * self.dt, -40.0), 40.0)
        fdm["fcs/throttle-cmd-norm"] = min(1.0, max(0.0, 0.55 + 0.08 * err + 0.02 * self.ie))
        phi_cmd = self.bank_command()
        phi = fdm["attitude/phi-rad"]
        e = phi_cmd - phi
        self.roll_i = min(max(self.roll_i + e * self.dt, -0.5), 0.5)
        ail = 2.0 * e + 0.6 * self.roll_i - 0.3 * fdm["velocities/p-rad_sec"]
        fdm["fcs/aileron-cmd-norm"] = max(-1.0, min(1.0, ail))
        fdm["ap/altitude_setpoint"] = (self.home_alt + self.target_alt) / FT
        fdm.run()
        self.t += self.dt
        self.battery = max(self.battery - 0.002 * self.dt, 0.0)

    def bank_command(self) -> float:
        """L1 guidance to the guided target along the line from where it was set; circle it."""
        x, y = self.local()
        ve, vn = self.velocity()
        gs = max(math.hypot(ve, vn), 1.0)
        if self.mode == RTL:
            tx, ty = 0.0, 0.0
        elif self.target is None:
            return 0.0
        else:
            tx, ty = self.target
        if self.mode in (RTL, LOITER) or math.hypot(tx - x, ty - y) < LOITER_RADIUS * 1.05:
            # Circle the point: aim at a point on the circle a lookahead ahead (clockwise).
            r = math.hypot(x - tx, y - ty)
            if r > LOITER_RADIUS * 1.5:
                aim = (tx, ty)
            else:
                a = math.atan2(y - ty, x - tx) - L1 / LOITER_RADIUS * 0.6
                aim = (tx + LOITER_RADIUS * math.cos(a), ty + LOITER_RADIUS * math.sin(a))
        else:
            ax, ay = self.track_from
            dx, dy = tx - ax, ty - ay
            d = math.hypot(dx, dy)
            if d < 1.0:
                aim = (tx, ty)
            else:
                ux, uy = dx / d, dy / d
                s = (x - ax) * ux + (y - ay) * uy
                px, py = ax + s * ux, ay + s * uy
                cross = math.hypot(x - px, y - py)
                ahead = math.sqrt(max(L1 * L1 - cross * cross, 0.0))
                s_aim = min(s + ahead, d)
                aim = (ax + s_aim * ux, ay + s_aim * uy)
                if math.hypot(aim[0] - x, aim[1] - y) < 1.0:
                    aim = (tx, ty)
        eta = math.atan2(aim[1] - y, aim[0] - x) - math.atan2(vn, ve)
        eta = (eta + math.pi) % (2 * math.pi) - math.pi
        dist = max(math.hypot(aim[0] - x, aim[1] - y), 1.0)
        lat_acc = 2.0 * gs * gs * math.sin(eta) / max(dist, L1 * 0.5)
        # Positive lateral acceleration is to the left (counter-clockwise): bank left = negative phi.
        return max(-BANK_MAX, min(BANK_MAX, -math.atan(lat_acc / 9.81)))

    # -------------------------------------------------------------- MAVLink

    def boot_ms(self) -> int:
        return int(self.t * 1000)

    def send_telemetry(self) -> None:
        if self.cut:
            return
        mav = self.conn.mav
        if self.t >= self.next_hb:
            self.next_hb = self.t + 1.0
            base = 1 | 128 | 16 | (8 if self.mode == GUIDED else 0)
            mav.heartbeat_send(1, 3, base, self.mode, 4)
        for msg_id, interval in self.intervals.items():
            if interval <= 0 or self.t < self.next_send.get(msg_id, 0.0):
                continue
            self.next_send[msg_id] = self.t + interval
            self.emit(msg_id)

    def emit(self, msg_id: int) -> None:
        mav, fdm = self.conn.mav, self.fdm
        ve, vn = self.velocity()
        vd = -fdm["velocities/h-dot-fps"] * FT
        alt = fdm["position/h-sl-ft"] * FT
        yaw = fdm["attitude/psi-rad"]
        if msg_id == 33:
            mav.global_position_int_send(
                self.boot_ms(), round(fdm["position/lat-geod-deg"] * 1e7),
                round(fdm["position/long-gc-deg"] * 1e7), round(alt * 1000),
                round((alt - self.home_alt) * 1000), round(vn * 100), round(ve * 100),
                round(vd * 100), round(math.degrees(yaw) % 360 * 100),
            )  # fmt: skip
        elif msg_id == 74:
            mav.vfr_hud_send(
                fdm["velocities/vc-kts"] * KT, math.hypot(ve, vn), round(math.degrees(yaw) % 360),
                round(fdm["fcs/throttle-cmd-norm"] * 100), alt, -vd,
            )  # fmt: skip
        elif msg_id == 30:
            mav.attitude_send(
                self.boot_ms(), fdm["attitude/phi-rad"], fdm["attitude/theta-rad"],
                (yaw + math.pi) % (2 * math.pi) - math.pi, fdm["velocities/p-rad_sec"],
                fdm["velocities/q-rad_sec"], fdm["velocities/r-rad_sec"],
            )  # fmt: skip
        elif msg_id == 1:
            mav.sys_status_send(0, 0, 0, 100, 12600, 1000, round(self.battery), 0, 0, 0, 0, 0, 0)
        elif msg_id == 147:
            mav.battery_status_send(
                0, 0, 0, 2500, [4200, 4200, 4200] + [65535] * 7, 1000, -1, -1, round(self.battery)
            )

    def receive(self) -> None:
        while True:
            msg = self.conn.recv_match(blocking=False)
            if msg is None:
                return
            if self.cut:
                continue
            kind = msg.get_type()
            if kind == "COMMAND_LONG":
                self.command(int(msg.command), msg, long=True)
            elif kind == "COMMAND_INT":
                self.command(int(msg.command), msg, long=False)
            elif kind == "MISSION_ITEM_INT":
                self.mission_item(msg)
            elif kind == "REQUEST_DATA_STREAM":
                for mid in STREAM_MSGS.get(int(msg.req_stream_id), ()):
                    rate = int(msg.req_message_rate)
                    self.intervals[mid] = 1.0 / rate if rate > 0 and msg.start_stop else 0.0

    def refuse(self, name: str) -> bool:
        left = self.nacks.get(name, 0)
        if left > 0:
            self.nacks[name] = left - 1
            print(f"nacked {self.i} {name}", flush=True)
            return True
        return False

    def command(self, cmd: int, msg: object, *, long: bool) -> None:
        name = CMD_NAMES.get(cmd, str(cmd))
        self.commands += 1
        ack = self.conn.mav.command_ack_send
        if self.refuse(name):
            ack(cmd, 2)  # MAV_RESULT_DENIED
            return
        p = msg  # fields param1.. (and x, y, z for COMMAND_INT)
        if cmd == 511 and long:
            interval = float(p.param2)  # type: ignore[attr-defined]
            self.intervals[int(p.param1)] = interval / 1e6 if interval > 0 else 0.0  # type: ignore[attr-defined]
            ack(cmd, 0)
        elif cmd == 176:
            self.mode = int(p.param2)  # type: ignore[attr-defined]
            self.entered_mode()
            ack(cmd, 0)
        elif cmd == 178:
            if not self.ignore_speed and float(p.param2) > 0:  # type: ignore[attr-defined]
                self.speed_sp = min(max(float(p.param2), 30.0), 48.0)  # type: ignore[attr-defined]
            ack(cmd, 0)
        elif cmd == 192 and not long:
            flags = int(p.param2)  # type: ignore[attr-defined]
            if self.mode != GUIDED and not flags & 1:
                ack(cmd, 4)  # MAV_RESULT_FAILED: not in GUIDED
                return
            self.mode = GUIDED
            self.set_target(p.x / 1e7, p.y / 1e7, float(p.z))  # type: ignore[attr-defined]
            ack(cmd, 0)
        else:
            ack(cmd, 3)  # MAV_RESULT_UNSUPPORTED

    def mission_item(self, msg: object) -> None:
        m = msg
        if int(m.current) != 2 or self.mode != GUIDED or self.refuse("MISSION_ITEM_INT"):  # type: ignore[attr-defined]
            self.conn.mav.mission_ack_send(255, 191, 1)  # MAV_MISSION_ERROR
            return
        self.set_target(m.x / 1e7, m.y / 1e7, float(m.z))  # type: ignore[attr-defined]
        self.conn.mav.mission_ack_send(255, 191, 0)

    def set_target(self, lat: float, lon: float, alt: float) -> None:
        e, n, _ = pymap3d.geodetic2enu(lat, lon, 0.0, self.origin[0], self.origin[1], 0.0)
        self.track_from = self.local()
        self.target = (float(e), float(n))
        self.target_alt = alt

    def entered_mode(self) -> None:
        if self.mode == GUIDED:
            # ArduPlane: entering GUIDED, the target is where it is (it circles there).
            self.target = self.local()
            self.track_from = self.target
        elif self.mode == LOITER:
            self.target = self.local()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--ports", required=True, help="UDP port of each aircraft's ground station")
    p.add_argument("--starts", required=True, help="X,Y,BEARING;... local start of each")
    p.add_argument("--origin", default="47.0,8.0,400")
    p.add_argument("--alt", type=float, default=300.0)
    p.add_argument("--speed", type=float, default=36.0)
    p.add_argument("--ignore-speed", default="", help="indices that ignore DO_CHANGE_SPEED")
    p.add_argument("--track", type=Path)
    p.add_argument("--duration", type=float, default=600.0)
    args = p.parse_args(argv)
    origin = tuple(float(v) for v in args.origin.split(","))
    ports = [int(v) for v in args.ports.split(",")]
    starts = [tuple(float(v) for v in s.split(",")) for s in args.starts.split(";")]
    planes = [
        Aircraft(i, port, origin, start, args.alt, args.speed)  # type: ignore[arg-type]
        for i, (port, start) in enumerate(zip(ports, starts, strict=True))
    ]
    for k in (int(v) for v in args.ignore_speed.split(",") if v):
        planes[k].ignore_speed = True
    track = args.track.open("w") if args.track else None
    print("ready", flush=True)
    wall0 = time.monotonic()
    sim_t = 0.0
    next_track = 0.0
    dt = planes[0].dt
    while sim_t < args.duration:
        now = time.monotonic() - wall0
        while sim_t < now:
            for a in planes:
                a.step()
            sim_t += dt
        for a in planes:
            a.receive()
            a.send_telemetry()
        if track is not None and sim_t >= next_track:
            next_track = sim_t + 1.0
            for a in planes:
                x, y = a.local()
                track.write(f"{sim_t:.2f},{a.i},{x:.1f},{y:.1f}\n")
            track.flush()
        r, _, _ = select.select([sys.stdin], [], [], 0.01)
        if r:
            line = sys.stdin.readline()
            if not line or line.strip() == "quit":
                break
            words = line.split()
            if len(words) >= 2:
                a = planes[int(words[1])]
                if words[0] == "cut":
                    a.cut = True
                elif words[0] == "mode":
                    a.mode = MODES[words[2]]
                    a.entered_mode()
                elif words[0] == "nack":
                    a.nacks[words[2]] = int(words[3])
                elif words[0] == "ignore-speed":
                    a.ignore_speed = True
                elif words[0] == "battery":
                    a.battery = float(words[2])
                print(f"done {line.strip()}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
