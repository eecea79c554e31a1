"""``collabtask bench costs``: cost-function computation time and encoding sizes.

Two measurements on the estimators' real output:

* **compute** -- wall time of one ``VehicleBidder.cost`` call per vehicle
  kind, at the paper's grid (0..100 s every 5 s x 8 headings = 21 x 8) and a
  fine grid (0..100 s every 1 s x every 5 deg = 101 x 72), free and with two
  pending tasks; median and 90th percentile over random vehicle/target draws.
  The simulator calls this for every solicitation on every vehicle.
* **encoding** -- bytes per cost function for ``grid16`` (the paper's plain
  grid) and the adaptive ``pwl16``, the measured worst reconstruction error
  as a fraction of the function's largest finite cost (pwl16 guarantees
  ``<= 2**-11``), and the median pwl16/grid16 size ratio over many random
  vehicle/target draws.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from typing import Any

from collabtask._output import table_console
from collabtask.argtypes import positive_int

__all__ = ["configure", "run"]

GRIDS = {"paper 21x8": (5.0, 45.0), "fine 101x72": (1.0, 5.0)}
"""Grid name -> (time step s, heading step deg), time 0..100 s."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--draws",
        type=positive_int,
        default=300,
        help="random vehicle/target draws per measurement (default 300)",
    )
    parser.add_argument("--seed", type=int, default=1)


def _draws(kind: Any, n: int, rng: Any, axes: Any) -> list[tuple[Any, Any]]:
    """``n`` (bidder, task) pairs: random pose, target reachable within the grid's horizon."""
    from collabtask.tasks import ExecutableTask
    from collabtask.vehicles import VehicleBidder, VehicleState

    out = []
    for _ in range(n):
        reach = kind.max_speed * 100.0
        dist = rng.uniform(0.1, 0.8) * reach
        bearing = rng.uniform(0, 2 * math.pi)
        x, y = rng.uniform(-reach, reach, 2)
        state = VehicleState.full(kind, float(x), float(y), float(rng.uniform(0, 360)))
        target = (float(x + dist * math.cos(bearing)), float(y + dist * math.sin(bearing)))
        task = ExecutableTask(kind="verify", location=target, axes=axes)
        out.append((VehicleBidder(kind, (lambda s: lambda: s)(state)), task))
    return out


def _pending(task: Any, rng: Any, kind: Any) -> list[Any]:
    from collabtask.tasks import Commitment, ExecutableTask

    out = []
    for i in range(2):
        loc = (
            task.location[0] + float(rng.uniform(-1, 1)) * kind.max_speed * 10,
            task.location[1] + float(rng.uniform(-1, 1)) * kind.max_speed * 10,
        )
        t = ExecutableTask(kind="goto", location=loc, axes=task.axes, duration=2.0)
        out.append(Commitment(f"p{i}", t, {"time": 10.0 + 10.0 * i, "heading": 90.0 * i}))
    return out


def _measure(progress: Any, draws: int, seed: int) -> dict[str, Any]:
    import numpy as np

    from collabtask.costs import Axis, decode_cost, encode_cost
    from collabtask.vehicles import load_vehicle_kinds

    rng = np.random.default_rng(seed)
    kinds = load_vehicle_kinds()
    compute: list[dict[str, Any]] = []
    encoding: list[dict[str, Any]] = []
    total = len(kinds) * len(GRIDS)
    job = progress.add_task("cost functions", total=total)
    sizes: dict[str, dict[str, list[float]]] = {
        g: {"pwl16": [], "ratio": [], "err": [], "enc_us": [], "dec_us": []} for g in GRIDS
    }
    for gname, (t_step, h_step) in GRIDS.items():
        axes = (Axis.time(0.0, 100.0, t_step), Axis.heading(h_step))
        n = draws if t_step >= 5 else max(1, draws // 5)
        for kname, kind in sorted(kinds.items()):
            pairs = _draws(kind, n, rng, axes)
            free: list[float] = []
            busy: list[float] = []
            for bidder, task in pairs:
                pending = _pending(task, rng, kind)
                t0 = time.perf_counter()
                cf = bidder.cost(task, now=0.0, commitments=[])
                t1 = time.perf_counter()
                bidder.cost(task, now=0.0, commitments=pending)
                t2 = time.perf_counter()
                free.append(t1 - t0)
                busy.append(t2 - t1)
                g16 = len(encode_cost(cf, "grid16"))
                t3 = time.perf_counter()
                blob = encode_cost(cf, "pwl16")
                t4 = time.perf_counter()
                back = decode_cost(cf.axes, blob, "pwl16")
                t5 = time.perf_counter()
                fin = np.isfinite(cf.values)
                if not np.array_equal(np.isfinite(back.values), fin):
                    raise AssertionError("pwl16 changed the feasible set")  # pragma: no cover
                err = (
                    float(np.abs(back.values[fin] - cf.values[fin]).max() / cf.values[fin].max())
                    if fin.any() and cf.values[fin].max() > 0
                    else 0.0
                )
                s = sizes[gname]
                s["pwl16"].append(len(blob))
                s["ratio"].append(len(blob) / g16)
                s["err"].append(err)
                s["enc_us"].append((t4 - t3) * 1e6)
                s["dec_us"].append((t5 - t4) * 1e6)
            compute.append(
                {
                    "kind": kname,
                    "grid": gname,
                    "runs": n,
                    "median_us": statistics.median(free) * 1e6,
                    "p90_us": float(np.percentile(free, 90)) * 1e6,
                    "busy_median_us": statistics.median(busy) * 1e6,
                }
            )
            progress.advance(job)
    for gname, (t_step, h_step) in GRIDS.items():
        s = sizes[gname]
        count = (math.floor(100.0 / t_step + 1e-9) + 1) * round(360 / h_step)
        encoding.append(
            {
                "grid": gname,
                "functions": len(s["pwl16"]),
                "grid16_bytes": 2 * count,
                "pwl16_median_bytes": statistics.median(s["pwl16"]),
                "pwl16_max_bytes": max(s["pwl16"]),
                "median_ratio": statistics.median(s["ratio"]),
                "max_ratio": max(s["ratio"]),
                "max_rel_error": max(s["err"]),
                "bound_rel_error": 2.0**-11,
                "pwl16_encode_median_us": statistics.median(s["enc_us"]),
                "pwl16_decode_median_us": statistics.median(s["dec_us"]),
            }
        )
    return {"compute": compute, "encoding": encoding, "draws": draws, "seed": seed}


def run(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.progress import Progress
    from rich.table import Table

    err = Console(stderr=True)
    with Progress(console=err, transient=True) as progress:
        result = _measure(progress, args.draws, args.seed)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    out = table_console()
    t = Table(title="Cost-function computation (VehicleBidder.cost, one call)")
    for col in ("kind", "grid", "runs", "median µs", "p90 µs", "2 pending med µs"):
        t.add_column(col, justify="left" if col in ("kind", "grid") else "right", overflow="fold")
    for r in result["compute"]:
        t.add_row(
            r["kind"],
            r["grid"],
            str(r["runs"]),
            f"{r['median_us']:.0f}",
            f"{r['p90_us']:.0f}",
            f"{r['busy_median_us']:.0f}",
        )
    out.print(t)
    e = Table(title="Encodings on estimator output (random vehicles of every kind, random targets)")
    for col in (
        "grid",
        "n",
        "grid16 B",
        "pwl16 B med/max",
        "ratio med/max",
        "max err",
        "bound",
        "enc/dec µs",
    ):
        e.add_column(col, justify="left" if col == "grid" else "right", overflow="fold")
    for r in result["encoding"]:
        e.add_row(
            r["grid"],
            str(r["functions"]),
            str(r["grid16_bytes"]),
            f"{r['pwl16_median_bytes']:.0f}/{r['pwl16_max_bytes']}",
            f"{r['median_ratio']:.3f}/{r['max_ratio']:.3f}",
            f"{r['max_rel_error']:.2e}",
            f"{r['bound_rel_error']:.2e}",
            f"{r['pwl16_encode_median_us']:.0f}/{r['pwl16_decode_median_us']:.0f}",
        )
    out.print("errors are relative to each function's largest finite cost")
    out.print(e)
    return 0
