"""The ``--mavlink`` options of ``collabtask node --executor mavlink`` (docs/autopilot.md)."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["add_mavlink_args", "mavlink_executor_factory"]


def add_mavlink_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("MAVLink autopilot (--executor mavlink; docs/autopilot.md)")
    g.add_argument(
        "--mavlink",
        metavar="URL",
        help="the autopilot's link: udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or a "
        "serial device (/dev/ttyACM0[,BAUD])",
    )
    g.add_argument(
        "--mav-alt", metavar="M", help="altitude above home of every target (default: hold)"
    )
    g.add_argument(
        "--mav-floor", default="30", metavar="M", help="altitude floor above home (default 30)"
    )
    g.add_argument(
        "--mav-fence",
        default="5000",
        metavar="M",
        help="fence radius about the origin (default 5000)",
    )
    g.add_argument(
        "--mav-min-battery",
        default="25",
        metavar="PCT",
        help="give tasks back below this (default 25)",
    )
    g.add_argument(
        "--mav-link-timeout", default="3", metavar="S", help="link lost after S s without HEARTBEAT"
    )
    g.add_argument(
        "--mav-turn-radius", metavar="M", help="turn radius bids and the approach assume"
    )
    g.add_argument(
        "--mav-cruise",
        metavar="M/S",
        help="speed it plans on (default: the autopilot's AIRSPEED_CRUISE, else the kind's)",
    )
    g.add_argument(
        "--mav-max-speed",
        metavar="M/S",
        help="fastest it asks for (default: the autopilot's AIRSPEED_MAX, else 1.25 x cruise)",
    )
    g.add_argument(
        "--mav-min-speed",
        metavar="M/S",
        help="slowest it asks for (default: the autopilot's AIRSPEED_MIN, else the kind's)",
    )
    g.add_argument("--mav-run-in", default="300", metavar="M", help="straight run-in (default 300)")
    g.add_argument(
        "--mav-mission-item",
        action="store_true",
        help="send guided targets as MISSION_ITEM_INT current=2 (default DO_REPOSITION)",
    )
    g.add_argument(
        "--mav-take-guided",
        action="store_true",
        help="switch the autopilot into guided mode for an award (default: a person does)",
    )


def _number(
    args: argparse.Namespace, name: str, *, low: float = 0.0, positive: bool = True
) -> float | None:
    from ._options import UsageError, parse_floats

    text = getattr(args, name.replace("-", "_"))
    if text is None:
        return None
    value = parse_floats(text, 1, f"--{name}", name.upper())[0]
    if value < low or (positive and value <= 0):
        raise UsageError(
            f"--{name}: expected a number {'>' if positive else '>='} {low:g}, got {text!r}"
        )
    return value


def mavlink_executor_factory(args: argparse.Namespace, origin: Any) -> Any:
    """The body factory of ``--executor mavlink`` (``origin``: the team's GeoPoint)."""
    from collabtask.execution import LinkConfig, MavlinkConfig, mavlink_factory

    from ._options import UsageError

    if not args.mavlink:
        raise UsageError("--executor mavlink: needs --mavlink URL (e.g. udpin:127.0.0.1:14550)")
    link_timeout = _number(args, "mav-link-timeout")
    floor = _number(args, "mav-floor", positive=False)
    fence = _number(args, "mav-fence")
    battery = _number(args, "mav-min-battery", positive=False)
    run_in = _number(args, "mav-run-in")
    assert link_timeout is not None and floor is not None and fence is not None
    assert battery is not None and run_in is not None
    config = MavlinkConfig(
        origin=origin,
        altitude=_number(args, "mav-alt", positive=False),
        floor=floor,
        fence=fence,
        min_battery=battery,
        link=LinkConfig(link_timeout=link_timeout),
        turn_radius=_number(args, "mav-turn-radius"),
        cruise=_number(args, "mav-cruise"),
        max_speed=_number(args, "mav-max-speed"),
        min_speed=_number(args, "mav-min-speed"),
        run_in=run_in,
        mission_item=bool(args.mav_mission_item),
        take_guided=bool(args.mav_take_guided),
    )
    return mavlink_factory(config, args.mavlink)
