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
* MAV_CMD_DO_CHANGE_SPEED (airspeed): the airspeed it holds, refused
  (MAV_RESULT_FAILED) outside AIRSPEED_MIN..AIRSPEED_MAX as ArduPlane does, or
  -- ``ignore-speed`` -- acknowledged and ignored (it keeps its trim).
* PARAM_REQUEST_READ by name: PARAM_VALUE for the parameters in
  :data:`PARAMS` (ArduPlane 4.5's names; ``--old-params``: 4.4's), nothing
  for any other (as ArduPilot).
* Its own small autopilot: L1 guidance to the target, a TECS-like energy
  control (throttle for total energy, elevator for its balance) holding the
  airspeed and altitude it was given.
* MAV_CMD_DO_SET_MODE; anything else is MAV_RESULT_UNSUPPORTED.

Test hooks, one per line on standard input (``I`` is the aircraft index):
``cut I`` (the link goes silent both ways), ``mode I NAME`` (a person
switches mode), ``nack I MAV_CMD_NAME N`` (refuse the next N such commands
with MAV_RESULT_DENIED), ``ignore-speed I``, ``battery I PCT``, ``quit``.
It prints ``ready`` once every aircraft flies, and with ``--track FILE``
writes ``t,i,x,y,airspeed,set point,throttle,bank,altitude,lag`` rows every
half second (``lag``: how far its simulation time is behind the wall clock;
JSBSim is stepped by the wall clock elapsed, so it catches up after a stall).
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
"""Lookahead (m) when circling."""
NAVL1_PERIOD = 17.0
NAVL1_DAMPING = 0.75
"""ArduPlane's L1 controller parameters (its defaults)."""
BANK_MAX = math.radians(45.0)
LOITER_RADIUS = 80.0
G = 9.81
PARAMS = {
    "AIRSPEED_MIN": 30.0, "AIRSPEED_MAX": 45.0, "AIRSPEED_CRUISE": 36.0,
    "TECS_TIME_CONST": 5.0, "ROLL_LIMIT_DEG": 45.0, "WP_LOITER_RAD": LOITER_RADIUS,
}  # fmt: skip
"""The parameters it answers PARAM_REQUEST_READ for (ArduPlane 4.5 and later names)."""
PARAMS_OLD = {
    "ARSPD_FBW_MIN": 30.0, "ARSPD_FBW_MAX": 45.0, "TRIM_ARSPD_CM": 3600.0,
    "TECS_TIME_CONST": 5.0, "LIM_ROLL_CD": 4500.0, "WP_LOITER_RAD": LOITER_RADIUS,
}  # fmt: skip
"""The same under the names of ArduPlane 4.4 and earlier (``--old-params``)."""


class Aircraft:
    """One JSBSim aircraft, its small autopilot and its MAVLink link."""

    def __init__(self, i: int, port: int, origin: tuple[float, float, float],
                 start: tuple[float, float, float], alt: float, speed: float, *,
                 old_params: bool = False) -> None:  # fmt: skip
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
        fdm["ap/altitude_hold"] = 0  # its own energy control flies the elevator
        self.fdm = fdm
        self.dt = fdm.get_delta_t()
        self.t = 0.0
        self.speed_sp = speed
        self.trim = speed
        self.thr_i = 0.0
        self.pitch_i = 0.0
        self.vdot = 0.0
        self.v_prev: float | None = None
        self.roll_i = 0.0
        self.params = dict(PARAMS_OLD if old_params else PARAMS)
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
        self.entered_mode()  # in GUIDED from the start: it circles where it is until told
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
        self.energy_control()
        phi_cmd = self.bank_command()
        phi = fdm["attitude/phi-rad"]
        e = phi_cmd - phi
        self.roll_i = min(max(self.roll_i + e * self.dt, -0.5), 0.5)
        ail = 2.0 * e + 0.6 * self.roll_i - 0.3 * fdm["velocities/p-rad_sec"]
        fdm["fcs/aileron-cmd-norm"] = max(-1.0, min(1.0, ail))
        fdm.run()
        self.t += self.dt
        self.battery = max(self.battery - 0.002 * self.dt, 0.0)

    def energy_control(self) -> None:
        """ArduPlane's TECS in miniature: throttle holds the total energy, pitch its balance.

        The airspeed it holds (calibrated, as ArduPlane's target) approaches the
        set point with about TECS_TIME_CONST seconds' lag, at most 1 m/s^2; the
        altitude is held within a few metres, in turns too.
        """
        fdm, dt = self.fdm, self.dt
        v = fdm["velocities/vc-kts"] * KT
        h = fdm["position/h-sl-ft"] * FT
        hdot = fdm["velocities/h-dot-fps"] * FT
        if self.v_prev is None:
            self.v_prev = v
        self.vdot += ((v - self.v_prev) / dt - self.vdot) * min(1.0, dt / 0.3)
        self.v_prev = v
        hdot_dem = max(-4.0, min(4.0, (self.home_alt + self.target_alt - h) / 5.0))
        vdot_dem = max(-1.0, min(1.0, (self.speed_sp - v) / 4.0))
        # Total energy rate error (throttle) and balance rate error (pitch), per unit mass.
        ste = (G * hdot_dem + v * vdot_dem) - (G * hdot + v * self.vdot)
        seb = (G * hdot_dem - v * vdot_dem) - (G * hdot - v * self.vdot)
        phi = fdm["attitude/phi-rad"]
        ff = 0.55 + 0.5 * (1.0 / max(math.cos(phi), 0.5) - 1.0)
        u = ff + 0.2 * ste / G + self.thr_i
        if (u < 1.0 or ste < 0.0) and (u > 0.0 or ste > 0.0):  # no wind-up when saturated
            self.thr_i = max(-0.5, min(0.5, self.thr_i + 0.1 * ste / G * dt))
        fdm["fcs/throttle-cmd-norm"] = max(0.0, min(1.0, ff + 0.2 * ste / G + self.thr_i))
        self.pitch_i = max(-0.3, min(0.3, self.pitch_i + 0.3 * seb / (v * G) * dt))
        theta_dem = max(-0.25, min(0.3, self.pitch_i + 1.5 * seb / (v * G)))
        elev = -(4.0 * (theta_dem - fdm["attitude/theta-rad"]) - 0.5 * fdm["velocities/q-rad_sec"])
        fdm["fcs/elevator-cmd-norm"] = max(-1.0, min(1.0, elev))

    def bank_command(self) -> float:
        """ArduPlane's L1 guidance (AP_L1_Control) along the line from where it was when told
        to the guided target, or around the point it circles."""
        x, y = self.local()
        ve, vn = self.velocity()
        gs = max(math.hypot(ve, vn), 1.0)
        if self.mode == RTL:
            tx, ty = 0.0, 0.0
        elif self.target is None:
            return 0.0
        else:
            tx, ty = self.target
        # L1 distance = damping * period * ground speed / pi (NAVL1_DAMPING, NAVL1_PERIOD).
        l1 = NAVL1_DAMPING * NAVL1_PERIOD * gs / math.pi
        course = math.atan2(vn, ve)
        if self.mode in (RTL, LOITER) or math.hypot(tx - x, ty - y) < LOITER_RADIUS * 1.05:
            # Circle the point: aim at a point on the circle a lookahead ahead (clockwise).
            r = math.hypot(x - tx, y - ty)
            if r > LOITER_RADIUS * 1.5:
                aim = (tx, ty)
            else:
                a = math.atan2(y - ty, x - tx) - L1 / LOITER_RADIUS * 0.6
                aim = (tx + LOITER_RADIUS * math.cos(a), ty + LOITER_RADIUS * math.sin(a))
            nu = math.atan2(aim[1] - y, aim[0] - x) - course
            nu = (nu + math.pi) % (2 * math.pi) - math.pi
            dist = max(math.hypot(aim[0] - x, aim[1] - y), 1.0)
            lat_acc = 2.0 * gs * gs * math.sin(nu) / max(dist, L1 * 0.5)
        else:
            ax, ay = self.track_from
            dx, dy = tx - ax, ty - ay
            d = math.hypot(dx, dy)
            to_a = math.hypot(x - ax, y - ay)
            if d < 1.0:
                nu = math.atan2(ty - y, tx - x) - course
            else:
                ux, uy = dx / d, dy / d
                along = (x - ax) * ux + (y - ay) * uy
                if to_a > l1 and along < -0.7071 * to_a:
                    nu = math.atan2(ay - y, ax - x) - course  # behind the line's start: to it
                elif along > d + 3.0 * gs:
                    nu = math.atan2(ty - y, tx - x) - course  # past the target: back to it
                else:
                    # Left of the line and heading left of it: both turn it right (< 0).
                    cross = ux * (y - ay) - uy * (x - ax)
                    nu2 = math.atan2(ux * vn - uy * ve, ux * ve + uy * vn)
                    nu1 = math.asin(max(-0.7071, min(0.7071, cross / max(l1, 0.1))))
                    nu = -(nu1 + nu2)
            nu = (nu + math.pi) % (2 * math.pi) - math.pi
            nu = max(-math.pi / 2, min(math.pi / 2, nu))
            lat_acc = 4.0 * NAVL1_DAMPING**2 * gs * gs / l1 * math.sin(nu)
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
            elif kind == "PARAM_REQUEST_READ":
                self.param_request(msg)
            elif kind == "REQUEST_DATA_STREAM":
                for mid in STREAM_MSGS.get(int(msg.req_stream_id), ()):
                    rate = int(msg.req_message_rate)
                    self.intervals[mid] = 1.0 / rate if rate > 0 and msg.start_stop else 0.0

    def speed_range(self) -> tuple[float, float]:
        p = self.params
        return p.get("AIRSPEED_MIN", p.get("ARSPD_FBW_MIN", 0.0)), p.get(
            "AIRSPEED_MAX", p.get("ARSPD_FBW_MAX", 0.0)
        )

    def param_request(self, msg: object) -> None:
        """PARAM_REQUEST_READ by name (param_index -1): PARAM_VALUE if it has it, else
        nothing (as ArduPilot)."""
        name = str(msg.param_id).rstrip("\x00")  # type: ignore[attr-defined]
        if int(msg.param_index) != -1 or name not in self.params:  # type: ignore[attr-defined]
            return
        index = sorted(self.params).index(name)
        self.conn.mav.param_value_send(
            name.encode(), self.params[name], 9, len(self.params), index
        )  # MAV_PARAM_TYPE_REAL32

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
            # ArduPlane (do_change_speed): an airspeed outside AIRSPEED_MIN..AIRSPEED_MAX
            # is not applied and the command fails.
            want = float(p.param2)  # type: ignore[attr-defined]
            lo, hi = self.speed_range()
            if int(p.param1) == 0 and not lo <= want <= hi:  # type: ignore[attr-defined]
                ack(cmd, 4)  # MAV_RESULT_FAILED
                return
            if not self.ignore_speed and int(p.param1) == 0:  # type: ignore[attr-defined]
                self.speed_sp = want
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
    p.add_argument("--old-params", default="", help="indices with ArduPlane 4.4's names")
    p.add_argument("--track", type=Path)
    p.add_argument("--duration", type=float, default=600.0)
    args = p.parse_args(argv)
    origin = tuple(float(v) for v in args.origin.split(","))
    ports = [int(v) for v in args.ports.split(",")]
    starts = [tuple(float(v) for v in s.split(",")) for s in args.starts.split(";")]
    old = {int(v) for v in args.old_params.split(",") if v}
    planes = [
        Aircraft(i, port, origin, start, args.alt, args.speed, old_params=i in old)  # type: ignore[arg-type]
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
            next_track = sim_t + 0.5
            lag = time.monotonic() - wall0 - sim_t
            for a in planes:
                x, y = a.local()
                f = a.fdm
                track.write(
                    f"{sim_t:.2f},{a.i},{x:.1f},{y:.1f},{f['velocities/vc-kts'] * KT:.1f},"
                    f"{a.speed_sp:.1f},{f['fcs/throttle-cmd-norm']:.2f},{f['attitude/phi-deg']:.0f},"
                    f"{f['position/h-sl-ft'] * FT - a.home_alt:.0f},{lag:.3f}\n"
                )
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
