"""What speeds an autopilot can be asked for, and what it flies: its own limits, read from it.

Theory of operation
-------------------
A fixed wing's autopilot refuses an airspeed outside its own range
(ArduPlane's ``do_change_speed`` applies a MAV_CMD_DO_CHANGE_SPEED airspeed
only within AIRSPEED_MIN..AIRSPEED_MAX) and reaches a new one with the lag
of its energy controller (TECS_TIME_CONST).  :class:`AutopilotSpeeds` names
the parameters to read for each firmware (:data:`PARAMETERS`: the current
name first, then the older ones, tried in turn when one is not answered),
and turns what was answered, the operator's options and what the aircraft
flies into the speeds the ETA controller plans with:

* the **airspeed range** it may ask for: the autopilot's, narrowed by the
  operator's ``--mav-min-speed`` / ``--mav-max-speed``; without an answer,
  those options, else the vehicle kind's;
* the **cruise** it bids with and flies on time: ``--mav-cruise``, else the
  autopilot's cruise airspeed (AIRSPEED_CRUISE), else the kind's;
* the **lag** of its speed response (s);
* **air to ground**: the speed wanted over the ground becomes the airspeed
  asked for through the observed ratio of airspeed to ground speed
  (smoothed; it carries wind and air density), and the range becomes one
  over the ground the same way;
* the **speed it holds**: the ground speed smoothed over about a lag, what
  the controller counts on when speed requests are not followed.

Pure: the caller passes the time and the telemetry in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["PARAMETERS", "AutopilotSpeeds", "SpeedOptions"]

PARAMETERS: dict[str, dict[str, tuple[tuple[str, float], ...]]] = {
    "ArduPlane": {
        "min": (("AIRSPEED_MIN", 1.0), ("ARSPD_FBW_MIN", 1.0)),
        "max": (("AIRSPEED_MAX", 1.0), ("ARSPD_FBW_MAX", 1.0)),
        "cruise": (("AIRSPEED_CRUISE", 1.0), ("TRIM_ARSPD_CM", 0.01)),
        "lag": (("TECS_TIME_CONST", 1.0),),
    },
    "PX4": {
        "min": (("FW_AIRSPD_MIN", 1.0),),
        "max": (("FW_AIRSPD_MAX", 1.0),),
        "cruise": (("FW_AIRSPD_TRIM", 1.0),),
        "lag": (("FW_T_TIME_CONST", 1.0),),
    },
}
"""Parameters read from a fixed wing's autopilot, by firmware: for each quantity the
names to try in order (ArduPlane 4.5 renamed ARSPD_FBW_MIN/MAX and TRIM_ARSPD_CM, in
cm/s) with the factor to m/s (or s)."""


@dataclass(frozen=True, slots=True)
class SpeedOptions:
    """The operator's word and the fallbacks (m/s of airspeed; s)."""

    cruise: float | None
    min_speed: float | None
    max_speed: float | None
    lag: float | None
    kind_cruise: float
    kind_min: float
    rotor: bool


class AutopilotSpeeds:
    """One autopilot's speed range, lag and air-to-ground ratio (see the module doc)."""

    def __init__(self, options: SpeedOptions) -> None:
        self.options = options
        self.values: dict[str, float] = {}
        """Quantity (``min``, ``max``, ``cruise``, ``lag``) -> value the autopilot gave."""
        self._trying: dict[str, int] = {}
        self.missing: list[str] = []
        """Quantities no name of which was answered."""
        self.ratio = 1.0
        """Airspeed over ground speed, smoothed."""
        self.held: float | None = None
        """Ground speed, smoothed over about a lag (m/s)."""
        self._seen = -math.inf

    # -------------------------------------------------------------- reading

    def to_read(self, firmware: str, vehicle_type: int) -> list[str]:
        """The first name of every quantity to read (none for a rotorcraft or unknown firmware)."""
        table = PARAMETERS.get(firmware)
        if table is None or self.options.rotor or not _fixed_wing(vehicle_type):
            return []
        self._trying = dict.fromkeys(table, 0)
        self._table = table
        return [names[0][0] for names in table.values()]

    def answered(self, params: dict[str, float]) -> None:
        """Take every value the autopilot has answered for."""
        for quantity, k in self._trying.items():
            name, factor = self._table[quantity][k]
            if name in params and math.isfinite(params[name]) and params[name] > 0:
                self.values[quantity] = params[name] * factor

    def unanswered(self, name: str) -> str | None:
        """``name`` got no answer: the next name to try for its quantity (``None``: none)."""
        for quantity, k in self._trying.items():
            names = self._table[quantity]
            if names[k][0] == name:
                if k + 1 < len(names):
                    self._trying[quantity] = k + 1
                    return names[k + 1][0]
                self.missing.append(quantity)
                return None
        return None

    # -------------------------------------------------------------- the speeds

    @property
    def cruise(self) -> float:
        """The airspeed it bids with and flies on time."""
        o = self.options
        v = o.cruise if o.cruise is not None else self.values.get("cruise", o.kind_cruise)
        return min(max(v, self.air_min), self.air_max)

    @property
    def air_min(self) -> float:
        """Slowest airspeed it asks for."""
        o = self.options
        if o.rotor:
            return 0.0
        own = self.values.get("min")
        low = o.min_speed if o.min_speed is not None else (own if own is not None else o.kind_min)
        if own is not None:
            low = max(low, own)
        return low

    @property
    def air_max(self) -> float:
        """Fastest airspeed it asks for."""
        o = self.options
        own = self.values.get("max")
        cruise = o.cruise if o.cruise is not None else self.values.get("cruise", o.kind_cruise)
        high = (
            o.max_speed if o.max_speed is not None else (own if own is not None else 1.25 * cruise)
        )
        if own is not None:
            high = min(high, own)
        return max(high, self.air_min)

    @property
    def lag(self) -> float:
        o = self.options
        if o.lag is not None:
            return o.lag
        return self.values.get("lag", 1.0 if o.rotor else 5.0)

    # -------------------------------------------------------------- air and ground

    def observe(self, now: float, airspeed: float | None, groundspeed: float) -> None:
        """One fix's speeds: the ratio of air to ground speed and the speed it holds."""
        dt = min(max(now - self._seen, 0.0), 5.0) if math.isfinite(self._seen) else 5.0
        self._seen = now
        if self.held is None:
            self.held = groundspeed
        else:
            self.held += (groundspeed - self.held) * min(1.0, dt / max(self.lag, 0.5))
        if airspeed is not None and airspeed > 3.0 and groundspeed > 3.0 and not self.options.rotor:
            r = min(max(airspeed / groundspeed, 0.5), 2.0)
            self.ratio += (r - self.ratio) * min(1.0, dt / 3.0)

    def to_air(self, ground: float) -> float:
        """The airspeed to ask for to fly ``ground`` m/s over the ground."""
        if self.options.rotor:
            return ground  # a rotorcraft is asked for a ground speed
        return min(max(ground * self.ratio, self.air_min), self.air_max)

    def ground_range(self) -> tuple[float, float]:
        """Slowest and fastest ground speed it can be asked for now."""
        if self.options.rotor:
            return 0.0, self.air_max
        return self.air_min / self.ratio, self.air_max / self.ratio


def _fixed_wing(vehicle_type: int) -> bool:
    """MAV_TYPE_FIXED_WING, or a VTOL (MAV_TYPE 19..25), flying as a plane."""
    return vehicle_type == 1 or 19 <= vehicle_type <= 25
