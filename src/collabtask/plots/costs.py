"""``collabtask plot costs``: cost functions in the style of the paper's Figures 4-6.

* ``costs_surface_<vehicle>.png`` -- Figure 4: the cost surface in polar form
  (radius = performance time, angle = approach heading, colour = cost;
  infeasible points grey: the "central tower").
* ``costs_min_vs_heading.png`` -- Figure 5: each vehicle's minimum cost over
  time, per approach heading.
* ``costs_vs_time.png`` -- Figure 6: each vehicle's cost against performance
  time along its best heading.

With no ``--scenario`` the vehicles are the paper's doug2, doug3 and doug4
bidding on the VerifyTarget task of the three-phase example (Section 4).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from collabtask._compat import tomllib

__all__ = ["configure", "run"]


class _PlotError(Exception):
    """Bad input: reported as one line, exit code 2."""


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the ``plot costs`` arguments."""
    parser.add_argument("--out", required=True, type=Path, help="directory for the PNG files")
    parser.add_argument(
        "--scenario",
        type=Path,
        help="scenario TOML with [[vehicle]] tables (id, kind, at = [x, y, heading])",
    )
    parser.add_argument("--vehicle", help="only this vehicle id for the surface plot")
    parser.add_argument(
        "--task", default="verify", help="task kind name from the task library (default: verify)"
    )
    parser.add_argument(
        "--target", help="target position X,Y in metres (default: the paper's target)"
    )
    parser.add_argument("--t-max", type=float, default=100.0, help="last time sample, s")
    parser.add_argument("--t-step", type=float, default=5.0, help="time sample spacing, s")
    parser.add_argument(
        "--h-step", type=float, default=45.0, help="heading sample spacing, degrees"
    )


def _parse_target(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    parts = text.split(",")
    try:
        x, y = (float(p) for p in parts)
    except ValueError:
        raise _PlotError(f"--target: expected X,Y in metres, got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise _PlotError(f"--target: coordinates must be finite, got {text!r}")
    return x, y


def _read_scenario(path: Path) -> list[tuple[str, str, tuple[float, float, float], dict[str, Any]]]:
    """The ``[[vehicle]]`` tables of a scenario file: (id, kind, at, extras)."""
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise _PlotError(f"{path}: cannot read: {exc.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise _PlotError(f"{path}: invalid TOML: {exc}") from None
    tables = doc.get("vehicle")
    if not isinstance(tables, list) or not tables:
        raise _PlotError(f"{path}: no [[vehicle]] tables")
    out = []
    for i, t in enumerate(tables):
        where = f"{path}: vehicle[{i}]"
        if not isinstance(t, dict):
            raise _PlotError(f"{where}: expected a table")
        vid = t.get("id")
        if not isinstance(vid, str) or not vid:
            raise _PlotError(f"{where}.id: expected a non-empty string")
        kind = t.get("kind", "fixed-wing")
        if not isinstance(kind, str):
            raise _PlotError(f"{where}.kind: expected a string")
        at = t.get("at")
        if (
            not isinstance(at, list)
            or len(at) != 3
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in at)
            or not all(math.isfinite(float(v)) for v in at)
        ):
            raise _PlotError(f"{where}.at: expected [x, y, heading] as three finite numbers")
        extras = {k: t[k] for k in ("fuel", "payload") if k in t}
        out.append((vid, kind, (float(at[0]), float(at[1]), float(at[2])), extras))
    return out


def _fixed(state: Any) -> Callable[[], Any]:
    """A state callback that always returns ``state`` (a vehicle at rest in time)."""
    return lambda: state


def _build(args: argparse.Namespace) -> tuple[dict[str, Any], Any, str]:
    """Bidders by vehicle id, the task, and a title for the figures."""
    from collabtask.costs import Axis
    from collabtask.tasks import ExecutableTask, TaskLanguageError, TaskLibrary
    from collabtask.vehicles import (
        PAPER_TARGET,
        VehicleBidder,
        VehicleState,
        paper_vehicles,
        vehicle_kind,
    )

    for name in ("t_max", "t_step", "h_step"):
        v = getattr(args, name)
        if not (math.isfinite(v) and v > 0):
            raise _PlotError(f"--{name.replace('_', '-')}: must be a number > 0, got {v}")
    if args.t_max / args.t_step > 2000:
        raise _PlotError("--t-max/--t-step: more than 2000 time samples")
    try:
        h_axis = Axis.heading(args.h_step)
    except ValueError as exc:
        raise _PlotError(f"--h-step: {exc}") from None
    axes = (Axis.time(0.0, args.t_max, args.t_step), h_axis)
    target = _parse_target(args.target) or PAPER_TARGET
    try:
        tk = TaskLibrary.default().kind(args.task)
    except TaskLanguageError as exc:
        raise _PlotError(f"--task: {exc}") from None
    task = ExecutableTask(
        kind=tk.name,
        location=target,
        axes=axes,
        capabilities=tk.capabilities,
        consumes=tk.consumes,
        priority=tk.priority,
        duration=tk.duration,
    )
    bidders: dict[str, Any] = {}
    if args.scenario is None:
        ucav = vehicle_kind("ucav")
        for vid, st in paper_vehicles().items():
            bidders[vid] = VehicleBidder(ucav, _fixed(st))
        title = f"paper three-phase example, {tk.name}"
    else:
        for vid, kname, (x, y, h), extras in _read_scenario(args.scenario):
            try:
                kind = vehicle_kind(kname)
            except KeyError as exc:
                raise _PlotError(f"{args.scenario}: vehicle {vid!r}: {exc.args[0]}") from None
            st = VehicleState.full(kind, x, y, h)
            try:
                if "fuel" in extras or "payload" in extras:
                    st = VehicleState(
                        x,
                        y,
                        h,
                        float(extras.get("fuel", st.fuel)),
                        dict(extras.get("payload", st.payload)),
                    )
            except (TypeError, ValueError) as exc:
                raise _PlotError(f"{args.scenario}: vehicle {vid!r}: {exc}") from None
            bidders[vid] = VehicleBidder(kind, _fixed(st))
        title = f"{args.scenario.name}, {tk.name}"
    if args.vehicle is not None and args.vehicle not in bidders:
        raise _PlotError(f"--vehicle: no vehicle {args.vehicle!r}; known: {sorted(bidders)}")
    return bidders, task, title


def _plots(args: argparse.Namespace) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from collabtask.geo import format_bearing, true_bearing

    bidders, task, title = _build(args)
    costs = {vid: b.cost(task, now=0.0, commitments=[]) for vid, b in bidders.items()}
    args.out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    t_axis, h_axis = task.axes
    times, headings = t_axis.values(), h_axis.values()
    finite = [c.values[np.isfinite(c.values)] for c in costs.values() if c is not None]
    vmax = max((float(f.max()) for f in finite if f.size), default=1.0)
    cmap = plt.get_cmap("viridis").with_extremes(bad="0.8")

    # Figure 4: polar cost surface.
    for vid, cf in costs.items():
        if args.vehicle is not None and vid != args.vehicle:
            continue
        fig = plt.figure(figsize=(6.4, 5.6))
        ax = fig.add_subplot(projection="polar")
        if cf is None:
            ax.set_title(f"{vid}: cannot perform {task.kind} (no bid)")
        else:
            th_edges = np.radians(np.append(headings, headings[-1] + h_axis.step) - h_axis.step / 2)
            r_edges = np.clip(
                np.append(times, times[-1] + t_axis.step) - t_axis.step / 2, 0.0, None
            )
            data = np.ma.masked_invalid(np.where(np.isfinite(cf.values), cf.values, np.nan))
            mesh = ax.pcolormesh(th_edges, r_edges, data, cmap=cmap, vmin=0.0, vmax=vmax)
            fig.colorbar(mesh, ax=ax, pad=0.1, label="cost (grey: infeasible)")
            best = cf.argmin()
            ax.plot([math.radians(best["heading"])], [best["time"]], "r*", markersize=12)
            ax.set_title(
                f"{vid}: {task.kind} cost surface (paper Fig. 4)\n"
                f"radius = performance time (s), angle = approach heading (paper: CCW from +x)\n"
                f"* min {cf.min():.1f} at t={best['time']:g} s, heading {best['heading']:g} "
                f"({format_bearing(true_bearing(best['heading']))})",
                fontsize=9,
            )
        ax.set_ylim(0, times[-1] + t_axis.step / 2)
        path = args.out / f"costs_surface_{vid}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)

    # Figure 5: minimum cost versus heading.
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for vid, cf in costs.items():
        if cf is None:
            continue
        m = cf.min_over("time").values
        ax.plot(headings, np.where(np.isfinite(m), m, np.nan), "o-", label=vid)
    ax.set_xticks(headings)
    ax.set_xlabel("approach heading (deg, 0 = +x, counter-clockwise)")
    ax.set_ylabel("minimum cost over time")
    ax.set_title(f"Minimum cost vs approach heading (paper Fig. 5)\n{title}", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend()
    path = args.out / "costs_min_vs_heading.png"
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)

    # Figure 6: cost versus time along each vehicle's best heading.
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for vid, cf in costs.items():
        if cf is None or not cf.feasible():
            continue
        h = cf.argmin()["heading"]
        s = cf.slice("heading", h).values
        ax.plot(times, np.where(np.isfinite(s), s, np.nan), "o-", label=f"{vid} @ {h:g} deg")
    ax.set_xlabel("performance time (s)")
    ax.set_ylabel("cost")
    ax.set_title(f"Cost vs time along the best heading (paper Fig. 6)\n{title}", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend()
    path = args.out / "costs_vs_time.png"
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)
    return written


def run(args: argparse.Namespace) -> int:
    """Write the figures; bad input is one line on stderr and exit code 2."""
    try:
        written = _plots(args)
    except _PlotError as exc:
        print(f"collabtask plot costs: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"collabtask plot costs: cannot write to {args.out}: {exc.strerror}", file=sys.stderr)
        return 2
    for p in written:
        print(p)
    return 0


def main(argv: Sequence[str] | None = None) -> int:  # pragma: no cover - convenience
    parser = argparse.ArgumentParser(prog="collabtask plot costs")
    configure(parser)
    return run(parser.parse_args(argv))
