"""Draw docs/img/autopilot-approach.png: one timed approach of the MAVLink body's ETA controller.

A kinematic stand-in for an autopilot in guided mode (it turns at a fixed
radius towards the target it was sent, at the speed asked) flies an award
20 s later than it could make it: the controller lengthens the path with
its approach point, then comes through the gate and crosses on time.  Run:
``PYTHONPATH=src python3 docs/img/autopilot_approach.py``.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from collabtask.execution import EtaConfig, EtaController, EtaFix, Phase

OUT = Path(__file__).with_name("autopilot-approach.png")


def main() -> None:
    config = EtaConfig(turn_radius=110.0, cruise=30.0, max_speed=36.0, min_speed=22.0, run_in=250.0)
    x, y, course, speed = 2000.0, 300.0, math.pi, 30.0
    heading = 90.0  # cross northbound (paper's convention: 90 = +y)
    probe = EtaController(config, (0.0, 0.0), heading, 0.0)
    fix = EtaFix(x, y, course, speed)
    shortest = min(float(probe.approach_points(fix)[2].min()), probe.direct_length(fix))
    when = 1.1 * shortest / speed + 20.0
    ctl = EtaController(config, (0.0, 0.0), heading, when)
    now, dt = 0.0, 0.05
    track, times, errors, phases, wps, slacks = [], [], [], [], [], []
    target: tuple[float, float] = (x, y)
    ask = speed
    crossed = None
    while now < when + 20.0 and crossed is None:
        if abs(now / 0.5 - round(now / 0.5)) < 1e-6:
            f = EtaFix(x, y, course, speed)
            slack = when - now - float(ctl.approach_points(f)[2].min()) / max(speed, 1.0)
            g = ctl.update(now, f)
            slacks.append(slack)
            target, ask = g.send or g.waypoint, g.speed
            times.append(now)
            errors.append(g.eta_error)
            phases.append(g.phase)
            wps.append(g.waypoint)
        speed += max(min(ask - speed, 2.0 * dt), -2.0 * dt)
        want = math.atan2(target[1] - y, target[0] - x)
        err = (want - course + math.pi) % (2 * math.pi) - math.pi
        course += max(min(err, speed / config.turn_radius * dt), -speed / config.turn_radius * dt)
        a0 = ctl.along(x, y)
        x, y = x + speed * dt * math.cos(course), y + speed * dt * math.sin(course)
        now = round(now + dt, 6)
        track.append((x, y))
        if ctl.phase is Phase.RUN_IN and a0 < 0.0 <= ctl.along(x, y):
            crossed = now
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.6))
    ax.plot([p[0] for p in track], [p[1] for p in track], lw=1.5, label="flown")
    ax.plot([w[0] for w in wps], [w[1] for w in wps], ".", ms=3, alpha=0.4, label="point flown to")
    ax.plot(*ctl.pre_gate, "s", label="Q (upstream on the line)")
    ax.plot(*ctl.gate, "^", label="gate")
    ax.plot(0, 0, "r*", ms=14, label="target")
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title("Timed approach: cross northbound (000°T) at the assigned time")
    ax.legend(fontsize=8, loc="upper right")
    # Up to a second before the time (at the line itself the error is 0 / 0).
    keep = [i for i, t in enumerate(times) if t < when - 1.0]
    bx.plot(
        [times[i] for i in keep],
        [slacks[i] for i in keep],
        lw=1.2,
        label="time to lose: time left - shortest path / speed",
    )
    bx.plot(
        [times[i] for i in keep],
        [errors[i] for i in keep],
        lw=1.2,
        label="predicted arrival - assigned, on the path chosen",
    )
    bx.legend(fontsize=8)
    for i in keep[1:]:
        if phases[i] != phases[i - 1]:
            bx.axvline(times[i], color="grey", lw=0.5, ls=":")
            bx.text(times[i], 0.0, f" {phases[i]}", fontsize=7, rotation=90, va="bottom")
    bx.axhline(0.0, color="k", lw=0.5)
    bx.set_xlabel("mission time (s)")
    bx.set_ylabel("seconds")
    label = f"crossed {crossed - when:+.2f} s from its time" if crossed else "did not cross"
    bx.set_title(f"Each control period ({label})")
    fig.tight_layout()
    fig.savefig(OUT, dpi=110)
    print(f"{OUT}: {label}")


if __name__ == "__main__":
    main()
