"""Command-line value parsers shared by the ``collabtask`` subcommands.

Each turns one option's text into a value or raises
``argparse.ArgumentTypeError`` with a message that says what was expected,
so every command rejects a bad value the same way (one line, exit status 2).
"""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from collabtask.geo import GeoPoint

__all__ = ["geo_point", "positive", "positive_int", "probability", "seed"]


def seed(text: str) -> int:
    """An integer seed (decimal, or 0x.. hexadecimal)."""
    try:
        return int(text, 0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer seed, got {text!r}") from None


def positive_int(text: str) -> int:
    """An integer >= 1."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return n


def _port(text: str, lowest: int) -> int:
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not lowest <= port <= 65535:
        any_port = " (0: any free port)" if lowest == 0 else ""
        raise argparse.ArgumentTypeError(
            f"expected a port number in {lowest}..65535{any_port}, got {text!r}"
        )
    return port


def port(text: str) -> int:
    """A UDP or TCP port number, 1..65535."""
    return _port(text, 1)


def port_or_any(text: str) -> int:
    """A port number to listen on, or 0: any free port."""
    return _port(text, 0)


def positive(text: str) -> float:
    """A finite number > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return v


def probability(text: str) -> float:
    """A number in [0, 1]."""
    try:
        p = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a probability, got {text!r}") from None
    if not 0.0 <= p <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a probability in [0, 1], got {text!r}")
    return p


def vehicle_kind(text: str) -> str:
    """The name of a known vehicle kind (``collabtask.execution.known_kinds``)."""
    from collabtask.execution import known_kinds

    kinds = known_kinds()
    if text not in kinds:
        raise argparse.ArgumentTypeError(
            f"unknown vehicle kind {text!r} (known: {', '.join(sorted(kinds))})"
        )
    return text


def geo_point(text: str) -> GeoPoint:
    """A WGS84 position ``LAT,LON[,ALT]`` (degrees, metres above the ellipsoid); ``geo:`` allowed."""
    from collabtask.geo import GEO_PREFIX, parse_geo  # pymap3d: only when a position is given

    body = text.strip()
    if body[: len(GEO_PREFIX)].lower() != GEO_PREFIX:
        body = GEO_PREFIX + body
    try:
        point = parse_geo(body)
    except ValueError as exc:
        msg = str(exc)
        if msg.startswith(("latitude", "longitude", "altitude")):
            raise argparse.ArgumentTypeError(f"{msg} in {text!r}") from None
        raise argparse.ArgumentTypeError(
            f"expected LAT,LON[,ALT] (degrees, degrees, metres), got {text!r}"
        ) from None
    assert point is not None  # the prefix is there
    return point
