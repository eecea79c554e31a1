"""The paper's three-phase example (Section 4, Figures 3-7) built in code.

The paper gives the target at map coordinates (31.8, 27.9) and places doug2
lower left, doug3 upper left and doug4 right of it, without a scale.  We take
one map unit = 100 m, which with the UCAV kind (150 m/s) gives earliest
arrivals of about 14 s (doug4 heading 180), 20 s (doug2 heading 45) and
22 s (doug3 heading 270): the paper's award was doug4 at t=15, doug2 at t=20
and doug3 at t=25.  The bid grid is the paper's: 0..100 s every 5 s (21
samples) by 0..315 deg every 45 deg (8 samples).
"""

from __future__ import annotations

from collabtask.costs import Axis
from collabtask.tasks import ExecutableTask

from ._bidder import VehicleState
from ._catalog import vehicle_kind

__all__ = ["PAPER_MAP_UNIT", "PAPER_TARGET", "paper_axes", "paper_task", "paper_vehicles"]

PAPER_MAP_UNIT = 100.0
"""Metres per map unit of the paper's Figure 7."""

PAPER_TARGET = (31.8 * PAPER_MAP_UNIT, 27.9 * PAPER_MAP_UNIT)
"""The bombing target of Figure 3, metres."""


def paper_axes() -> tuple[Axis, Axis]:
    """The paper's bid grid: time 0..100 s every 5 s, heading 0..315 every 45 deg."""
    return (Axis.time(0.0, 100.0, 5.0), Axis.heading(45.0))


def paper_task(
    kind: str = "VerifyTarget", capabilities: frozenset[str] = frozenset({"sensor"})
) -> ExecutableTask:
    """One executable task of the three-phase mission at the paper's target."""
    return ExecutableTask(
        kind=kind, location=PAPER_TARGET, axes=paper_axes(), capabilities=capabilities
    )


def paper_vehicles() -> dict[str, VehicleState]:
    """doug2, doug3 and doug4 (UCAVs) at mission time 0, full tanks."""
    ucav = vehicle_kind("ucav")
    u = PAPER_MAP_UNIT
    return {
        "doug2": VehicleState.full(ucav, 10.8 * u, 6.9 * u, 45.0),
        "doug3": VehicleState.full(ucav, 10.0 * u, 50.0 * u, 0.0),
        "doug4": VehicleState.full(ucav, 53.0 * u, 28.0 * u, 180.0),
    }
